/* test_mesh_ipc.c - the importer pipe's mesh encoding: round trip, and every lie a child could tell refused. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "host/mesh/mesh_ipc.h"

static void make_quad(struct mesh *m)
{
	static const float p[] = { 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0 };
	static const uint32_t t[] = { 0, 1, 2, 0, 2, 3 };

	assert_int_equal(mesh_alloc(m, 4, 2), 0);
	memcpy(m->pos, p, sizeof(p));
	memcpy(m->tris, t, sizeof(t));
	m->corner_uv = calloc(12, sizeof(float));
	assert_non_null(m->corner_uv);
	m->corner_uv[5] = 0.75f;
}

static void expect_refused(const uint8_t *buf, size_t len, const char *want)
{
	struct mesh m;
	struct errbuf eb = { "" };

	assert_int_not_equal(mesh_ipc_decode(buf, len, "x.ply", &m, &eb), 0);
	assert_null(m.pos);
	if (!strstr(eb.msg, want) || strncmp(eb.msg, "x.ply: ", 7))
		fail_msg("want \"%s\" in \"%s\"", want, eb.msg);
	printf("checked: -> \"%s\"\n", eb.msg);
}

static void test_round_trip_and_lies(void **state)
{
	struct mesh m, back;
	struct errbuf eb = { "" };
	uint8_t *buf;
	size_t len;
	float nan = NAN;
	uint32_t big = MESH_MAX_VERTS + 1, oob = 4;

	(void)state;
	make_quad(&m);
	assert_int_equal(mesh_ipc_encode(&m, &buf, &len), 0);
	assert_int_equal(len, 16 + 4 * 12 + 2 * 12 + 2 * 24);
	assert_int_equal(mesh_ipc_decode(buf, len, "x.ply", &back, &eb), 0);
	assert_int_equal(back.nverts, 4);
	assert_int_equal(back.ntris, 2);
	assert_memory_equal(back.pos, m.pos, 48);
	assert_memory_equal(back.tris, m.tris, 24);
	assert_null(back.uv);
	assert_true(back.corner_uv[5] == 0.75f);
	mesh_free(&back);
	printf("checked: a quad with corner uvs round-trips (%zu bytes)\n", len);

	expect_refused(buf, len - 1, "is 135 bytes, not 136");
	memcpy(buf + 16 + 4, &nan, 4);		/* vertex 0 y */
	expect_refused(buf, len, "vertex 0 has a non-finite coordinate");
	memcpy(buf + 16 + 4, m.pos + 1, 4);
	memcpy(buf + 16 + 48 + 20, &oob, 4);	/* triangle 1 corner 2 */
	expect_refused(buf, len, "triangle 1 index 4 out of range");
	memcpy(buf + 16 + 48 + 20, m.tris + 5, 4);
	memcpy(buf + 16 + 48 + 24 + 4, &nan, 4);
	expect_refused(buf, len, "triangle 0 has a non-finite corner uv");
	memcpy(buf + 4, &big, 4);
	expect_refused(buf, len, "impossible mesh");
	expect_refused((const uint8_t *)"SFM2", 4, "sent no mesh");
	free(buf);
	assert_int_equal(mesh_ipc_encode_error("bad \x01header\n", &buf, &len), 0);
	assert_int_equal(mesh_ipc_decode(buf, len, "x.ply", &back, &eb), -EPROTO);
	assert_string_equal(eb.msg, "x.ply: cannot import: bad  header");
	printf("checked: the importer's refusal, control bytes blanked -> \"%s\"\n", eb.msg);
	free(buf);
	mesh_free(&m);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_round_trip_and_lies),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
