/* test_ply_header.c - the PLY check before assimp: count lies, huge counts, truncation, bad faces and words in the data are refused with the place; good files pass. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "host/mesh/ply_header.h"

#define HDR(nv, nf)                                                                  \
	"ply\nformat ascii 1.0\nelement vertex " nv "\nproperty float x\nproperty float y\n" \
	"property float z\nelement face " nf "\nproperty list uchar int vertex_indices\nend_header\n"
#define DATA "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n"

static void expect_refused(const char *text, size_t len, const char *want)
{
	struct errbuf eb = { "" };

	assert_int_equal(ply_check(text, len, "m.ply", &eb), -EINVAL);
	if (!strstr(eb.msg, want) || strncmp(eb.msg, "m.ply", 5))
		fail_msg("want \"%s\" in \"%s\"", want, eb.msg);
	printf("checked: -> \"%s\"\n", eb.msg);
}

static void test_ascii(void **state)
{
	static const char good[] = HDR("4", "2") DATA;
	struct errbuf eb = { "" };
	char buf[512];

	(void)state;
	assert_int_equal(ply_check(good, strlen(good), "m.ply", &eb), 0);
	printf("checked: a 4-vertex 2-face ASCII PLY passes\n");
	expect_refused(HDR("1000000000", "2") DATA, strlen(HDR("1000000000", "2") DATA),
		       "over the limit");
	expect_refused(HDR("100000000", "2") DATA, strlen(HDR("100000000", "2") DATA),
		       "declares at least 600000004 bytes");
	expect_refused(HDR("5", "2") DATA, strlen(HDR("5", "2") DATA),
		       "line 5 (vertex 4) has more values");
	expect_refused(HDR("4", "3") DATA, strlen(HDR("4", "3") DATA), "ends at face 2 of the 3");
	expect_refused(HDR("3", "2") DATA, strlen(HDR("3", "2") DATA), "face 0 has 1 corners");
	expect_refused(HDR("4", "2") DATA "3 0 1", strlen(HDR("4", "2") DATA "3 0 1"),
		       "data after the last PLY element");
	expect_refused(HDR("4", "2") "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3\n",
		       strlen(HDR("4", "2") "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3\n"),
		       "line 6 (face 1) has fewer values");
	snprintf(buf, sizeof(buf), "%s", good);
	*strstr(buf, "3 1 3 2") = '0';
	expect_refused(buf, strlen(buf), "face 1 has 0 corners");
	snprintf(buf, sizeof(buf), "%s", good);
	memcpy(strstr(buf, "1 1 0"), "1 x 0", 5);
	expect_refused(buf, strlen(buf), "'x' is not a number");
	snprintf(buf, sizeof(buf), "%s", good);
	memcpy(strstr(buf, "end_header"), "end_headex", 10);
	expect_refused(buf, strlen(buf), "unknown PLY header keyword");
	expect_refused("plx\n", 4, "not a PLY file");
	expect_refused(HDR("4", "2"), strlen(HDR("4", "2")) - 3, "no end_header");
}

static void test_binary(void **state)
{
	static const char hdr[] = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
				  "property float x\nproperty float y\nproperty float z\n"
				  "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
	char buf[512];
	size_t h = strlen(hdr), n = h + 36 + 13;
	int32_t idx[3] = { 0, 1, 2 };
	struct errbuf eb = { "" };

	(void)state;
	memcpy(buf, hdr, h);
	memset(buf + h, 0, 36);
	buf[h + 36] = 3;
	memcpy(buf + h + 37, idx, 12);
	assert_int_equal(ply_check(buf, n, "m.ply", &eb), 0);
	printf("checked: a 3-vertex 1-face binary PLY passes\n");
	expect_refused(buf, n - 1, "ends inside face 0 of the 1");
	buf[h + 36] = (char)255;
	expect_refused(buf, n, "ends inside face 0");
	buf[h + 36] = 3;
	buf[n] = 0;
	expect_refused(buf, n + 1, "1 bytes after the last PLY element");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_ascii),
		cmocka_unit_test(test_binary),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
