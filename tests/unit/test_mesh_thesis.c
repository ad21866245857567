/* test_mesh_thesis.c - the thesis text format: round trip, n-gon triangulation, every malformed input named. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "host/mesh/mesh_io.h"

static const char good[] =
	"4\n"
	"4\n"
	"0.770299 -0.387685 2.683797\n"
	"1 0 0\n"
	"0 1 0\n"
	"0 0 1e0\n"
	"3 0 2 1\n"
	"3 0 1 3\n"
	"3 0 3 2\n"
	"3 1 2 3\n";

static void test_parse_good(void **state)
{
	struct mesh m;
	struct errbuf eb = { { 0 } };

	(void)state;
	assert_int_equal(mesh_thesis_parse(good, strlen(good), "good", &m, &eb), 0);
	assert_int_equal(m.nverts, 4);
	assert_int_equal(m.ntris, 4);
	assert_float_equal(m.pos[0], 0.770299f, 1e-7);
	assert_float_equal(m.pos[1], -0.387685f, 1e-7);
	assert_int_equal(m.tris[1], 2);
	assert_int_equal(m.tris[11], 3);
	printf("checked: METHOD.md example style parses: %u vertices, %u triangles\n", m.nverts,
	       m.ntris);
	mesh_free(&m);
}

static void test_ngon_triangulated(void **state)
{
	const char *q = "5\n2\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 2 0\n4 0 1 2 3\r\n3 3 2 4\n";
	struct mesh m;
	struct errbuf eb;

	(void)state;
	assert_int_equal(mesh_thesis_parse(q, strlen(q), "quad", &m, &eb), 0);
	assert_int_equal(m.ntris, 3);
	const uint32_t want[] = { 0, 1, 2, 0, 2, 3, 3, 2, 4 };
	assert_memory_equal(m.tris, want, sizeof(want));
	printf("checked: a quad line became 2 fan triangles (%u triangles from 2 polygon lines)\n",
	       m.ntris);
	mesh_free(&m);
}

struct bad {
	const char *text, *want1, *want2;
};

static const struct bad bads[] = {
	{ "", "bad.txt:1:", "truncated: file ends before the vertex count" },
	{ "4\n", "bad.txt:1:", "vertex count 4 is absurd (limit 0 for this file)" },
	{ "0\n", "bad.txt:2:", "truncated: file ends before the triangle count" },
	{ "0\n0\n", "bad.txt:2:", "0 vertices and 0 triangles: not a mesh" },
	{ "four\n1\n", "bad.txt:1:", "expected the vertex count" },
	{ "3\n1\n0.000000 0.000000 0\n1 0 0\n", "bad.txt:5:", "truncated: file ends after 2 of 3 vertices" },
	{ "3\n2\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "bad.txt:7:", "truncated: file ends after 1 of 2 triangles" },
	{ "3\n1\n0 0 0\n1 zz 0\n0 1 0\n3 0 1 2\n", "bad.txt:4:", "expected 3 numbers" },
	{ "3\n1\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", "bad.txt:4:", "coordinate y is not a finite number" },
	{ "3\n1\n0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n", "bad.txt:4:", "coordinate z is not a finite number" },
	{ "3\n1\n0 0 0\n1 0 1e39\n0 1 0\n3 0 1 2\n", "bad.txt:4:", "not a finite number" },
	{ "3\n1\n0 0 0 7\n1 0 0\n0 1 0\n3 0 1 2\n", "bad.txt:3:", "after \"x y z\"" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "bad.txt:6:", "index 3 out of range (0..2" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "bad.txt:6:", "index -1 out of range" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "bad.txt:6:", "2 corners (need 3.." },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "bad.txt:6:", "corner 2 is not an integer index" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 2\n", "bad.txt:6:", "more data follows" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n", "bad.txt:6:", "repeats a vertex" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", "bad.txt:7:", "unexpected data after the 1 declared" },
	{ "999999999\n1\n0 0 0\n", "bad.txt:1:", "vertex count 999999999 is absurd" },
	{ "3\n4000000000\n0 0 0\n", "bad.txt:2:", "triangle count 4000000000 is absurd" },
	{ "0\n-1\n", "bad.txt:2:", "expected the triangle count" },
	{ "3\n1\n0 0 0\n1 0\0 0\n", "bad.txt:4:", "NUL byte" },
	{ "3\n1\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n", "bad.txt:6:", "not an integer index" },
};

static void test_malformed(void **state)
{
	(void)state;
	for (size_t i = 0; i < sizeof(bads) / sizeof(bads[0]); i++) {
		struct mesh m;
		struct errbuf eb = { { 0 } };
		const char *t = bads[i].text;
		size_t len = strlen(t);
		int rc;

		if (strstr(bads[i].want2, "NUL"))
			len = 22;	/* includes the embedded NUL */
		rc = mesh_thesis_parse(t, len, "bad.txt", &m, &eb);
		if (rc != -EINVAL || !strstr(eb.msg, bads[i].want1) || !strstr(eb.msg, bads[i].want2))
			fail_msg("case %zu: rc %d, message \"%s\", wanted \"%s\" and \"%s\"", i, rc,
				 eb.msg, bads[i].want1, bads[i].want2);
		assert_null(m.pos);
		assert_int_equal(m.nverts, 0);
		printf("checked: case %zu -> \"%s\"\n", i, eb.msg);
	}
}

static void test_roundtrip_file(void **state)
{
	char dir[] = "/tmp/test_thesis_XXXXXX", path[256];
	struct mesh a, b;
	struct errbuf eb;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(path, sizeof(path), "%s/model.txt", dir);
	assert_int_equal(mesh_thesis_parse(good, strlen(good), "good", &a, &eb), 0);
	a.pos[3] = 1.0f / 3.0f;
	assert_int_equal(mesh_thesis_save(path, &a, &eb), 0);
	assert_int_equal(mesh_load(path, &b, &eb), 0);
	assert_int_equal(b.nverts, a.nverts);
	assert_int_equal(b.ntris, a.ntris);
	assert_memory_equal(a.pos, b.pos, a.nverts * 3 * sizeof(float));
	assert_memory_equal(a.tris, b.tris, a.ntris * 3 * sizeof(uint32_t));
	printf("checked: save + load bit-exact (%u vertices incl. 1/3, %u triangles)\n", b.nverts,
	       b.ntris);
	mesh_free(&b);
	assert_int_equal(mesh_load("/nonexistent/x.txt", &b, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, "/nonexistent/x.txt: cannot open"));
	printf("checked: missing file -> \"%s\"\n", eb.msg);
	mesh_free(&a);
	unlink(path);
	rmdir(dir);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_parse_good),
		cmocka_unit_test(test_ngon_triangulated),
		cmocka_unit_test(test_malformed),
		cmocka_unit_test(test_roundtrip_file),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
