/* test_mesh.c - mesh core: allocation limits, copy, validation messages, bounds, scaling, normals. */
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

#include "host/mesh/mesh.h"

/* A unit tetrahedron, counter-clockwise from outside. */
static void make_tet(struct mesh *m)
{
	static const float p[] = { 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	static const uint32_t t[] = { 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3 };

	assert_int_equal(mesh_alloc(m, 4, 4), 0);
	memcpy(m->pos, p, sizeof(p));
	memcpy(m->tris, t, sizeof(t));
}

static void test_alloc_limits(void **state)
{
	struct mesh m;

	(void)state;
	assert_int_equal(mesh_alloc(&m, MESH_MAX_VERTS + 1, 1), -EINVAL);
	assert_int_equal(mesh_alloc(&m, 3, MESH_MAX_TRIS + 1), -EINVAL);
	assert_int_equal(mesh_alloc(&m, 3, 1), 0);
	assert_int_equal(m.nverts, 3);
	assert_true(m.uv == NULL && m.corner_uv == NULL);
	mesh_free(&m);
	mesh_free(NULL);
	printf("checked: counts above %u vertices / %u triangles refused, zeroed alloc\n",
	       MESH_MAX_VERTS, MESH_MAX_TRIS);
}

static void test_validate_messages(void **state)
{
	struct mesh m;
	struct errbuf eb;

	(void)state;
	make_tet(&m);
	assert_int_equal(mesh_validate(&m, &eb), 0);
	m.tris[5] = 7;
	assert_int_equal(mesh_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "triangle 1 index 7 out of range"));
	printf("checked: \"%s\"\n", eb.msg);
	m.tris[5] = 0;
	assert_int_equal(mesh_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "degenerate"));
	printf("checked: \"%s\"\n", eb.msg);
	m.tris[5] = 3;
	m.pos[4] = NAN;
	assert_int_equal(mesh_validate(&m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "vertex 1 has a non-finite coordinate"));
	printf("checked: \"%s\"\n", eb.msg);
	mesh_free(&m);
}

static void test_copy_bounds_scale(void **state)
{
	struct mesh m, c;
	float mn[3], mx[3];

	(void)state;
	make_tet(&m);
	m.uv = calloc(8, sizeof(float));
	m.uv[7] = 0.5f;
	m.unit_mm = 10;
	assert_int_equal(mesh_copy(&c, &m), 0);
	assert_memory_equal(c.pos, m.pos, 12 * sizeof(float));
	assert_memory_equal(c.tris, m.tris, 12 * sizeof(uint32_t));
	assert_true(c.uv != m.uv && c.uv[7] == 0.5f && c.unit_mm == 10);
	assert_int_equal(mesh_scale(&c, 2, 3, 4), 0);
	mesh_bounds(&c, mn, mx);
	assert_true(mn[0] == 0 && mx[0] == 2 && mx[1] == 3 && mx[2] == 4);
	assert_int_equal(mesh_scale(&c, 0, 1, 1), -EINVAL);
	assert_int_equal(mesh_scale(&c, NAN, 1, 1), -EINVAL);
	assert_int_equal(mesh_scale_to(&c, 30, 10), 0);
	mesh_bounds(&c, mn, mx);
	assert_float_equal(mx[1] - mn[1], 30, 1e-4);
	assert_float_equal(mx[0] - mn[0], 10, 1e-4);
	assert_float_equal(mx[2] - mn[2], 4 * 0.5f * (10.0f / 2 + 30.0f / 3), 1e-3);
	printf("checked: deep copy; scale (2,3,4) bounds; scale_to 30 x 10 -> %.3f x %.3f, depth %.3f\n",
	       mx[1] - mn[1], mx[0] - mn[0], mx[2] - mn[2]);
	mesh_free(&c);
	mesh_free(&m);
}

static void test_normals_outward(void **state)
{
	struct mesh m;
	float n[12], c[3] = { 0.25f, 0.25f, 0.25f };
	int out = 0;

	(void)state;
	make_tet(&m);
	mesh_vertex_normals(&m, n);
	for (int v = 0; v < 4; v++) {
		float d = 0, l = 0;

		for (int k = 0; k < 3; k++) {
			d += n[3 * v + k] * (m.pos[3 * v + k] - c[k]);
			l += n[3 * v + k] * n[3 * v + k];
		}
		assert_float_equal(l, 1, 1e-5);
		out += d > 0;
	}
	assert_int_equal(out, 4);
	printf("checked: 4/4 tetrahedron vertex normals unit length and outward\n");
	mesh_free(&m);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_alloc_limits),
		cmocka_unit_test(test_validate_messages),
		cmocka_unit_test(test_copy_bounds_scale),
		cmocka_unit_test(test_normals_outward),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
