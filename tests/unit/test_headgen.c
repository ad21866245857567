/* test_headgen.c - the default generic head: size, topology, orientation, density, annotations, preview. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <cmocka.h>

#include "host/head/headgen.h"
#include "tests/support/raster.h"

struct head {
	struct mesh m;
	struct annotations a;
};

static int setup(void **state)
{
	struct head *h = calloc(1, sizeof(*h));
	struct headgen_params p;
	struct errbuf eb;

	headgen_params_default(&p);
	if (!h || headgen_build(&p, &h->m, &h->a, &eb)) {
		fprintf(stderr, "headgen_build: %s\n", h ? eb.msg : "no memory");
		free(h);
		return -1;
	}
	*state = h;
	return 0;
}

static int teardown(void **state)
{
	struct head *h = *state;

	mesh_free(&h->m);
	annot_free(&h->a);
	free(h);
	return 0;
}

static int cmp_u64(const void *a, const void *b)
{
	uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;

	return x < y ? -1 : x > y;
}

static void test_size_and_validity(void **state)
{
	struct head *h = *state;
	struct errbuf eb;
	float mn[3], mx[3];

	assert_int_equal(mesh_validate(&h->m, &eb), 0);
	assert_true(h->m.nverts >= 3000);
	assert_true(h->m.unit_mm == 10);
	assert_non_null(h->m.corner_uv);
	mesh_bounds(&h->m, mn, mx);
	/* an adult head and neck in cm: ~15 wide (ears more), ~20 deep, ~30 tall */
	assert_true(mx[0] - mn[0] > 14 && mx[0] - mn[0] < 19);
	assert_true(mx[2] - mn[2] > 18 && mx[2] - mn[2] < 26);
	assert_true(mx[1] > 13 && mx[1] < 16);
	assert_true(fabsf(mx[0] + mn[0]) < 1e-3f);	/* symmetric about x = 0 */
	for (size_t i = 0; i < (size_t)h->m.ntris * 6; i++)
		assert_true(h->m.corner_uv[i] >= 0 && h->m.corner_uv[i] <= 1);
	printf("checked: %u vertices (>= 3000), %u triangles, bounds %.2f x %.2f x %.2f cm, UVs in [0,1]\n",
	       h->m.nverts, h->m.ntris, mx[0] - mn[0], mx[1] - mn[1], mx[2] - mn[2]);
}

/* Every undirected edge is shared by exactly two triangles with opposite
 * directions, except one boundary loop at the bottom of the neck. */
static void test_topology_and_orientation(void **state)
{
	struct head *h = *state;
	const struct mesh *m = &h->m;
	size_t ne = (size_t)m->ntris * 3, nbound = 0, bad = 0, dup = 0;
	uint64_t *dir = malloc(ne * sizeof(uint64_t));
	float mn[3], mx[3], ybound_max = -INFINITY;
	double vol = 0;
	size_t outward = 0;

	mesh_bounds(m, mn, mx);
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++)
			dir[3 * t + k] = (uint64_t)m->tris[3 * t + k] << 32 | m->tris[3 * t + (k + 1) % 3];
	qsort(dir, ne, sizeof(uint64_t), cmp_u64);
	for (size_t i = 0; i < ne; i++) {
		uint64_t rev = dir[i] << 32 | dir[i] >> 32;

		if (i && dir[i] == dir[i - 1])
			dup++;	/* same directed edge twice: inconsistent orientation */
		if (!bsearch(&rev, dir, ne, sizeof(uint64_t), cmp_u64)) {
			uint32_t a = (uint32_t)(dir[i] >> 32);

			nbound++;
			ybound_max = fmaxf(ybound_max, m->pos[3 * a + 1]);
			if (m->pos[3 * a + 1] > mn[1] + 0.01f)
				bad++;
		}
	}
	free(dir);
	for (uint32_t t = 0; t < m->ntris; t++) {
		const float *a = m->pos + 3 * m->tris[3 * t], *b = m->pos + 3 * m->tris[3 * t + 1],
			    *c = m->pos + 3 * m->tris[3 * t + 2];
		double n[3] = { (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]),
				(b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2]),
				(b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) };
		double g[3] = { (a[0] + b[0] + c[0]) / 3, (a[1] + b[1] + c[1]) / 3, (a[2] + b[2] + c[2]) / 3 };
		/* direction from the head's vertical axis (x = 0, z = -0.8) */
		double r[3] = { g[0], g[1] > 2 ? g[1] - 2 : 0, g[2] + 0.8 };

		vol += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
			a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
		outward += n[0] * r[0] + n[1] * r[1] + n[2] * r[2] > 0;
	}
	assert_int_equal(dup, 0);
	assert_int_equal(bad, 0);
	assert_true(nbound > 20);
	assert_true(vol > 2000);	/* litres of a head and neck, positive = outward */
	assert_true(outward > m->ntris * 97 / 100);
	printf("checked: manifold, consistently oriented (0 repeated directed edges); only open boundary: %zu edges at the neck cut y = %.2f; volume %.0f cm^3 > 0; %.1f%% of triangles face away from the axis\n",
	       nbound, ybound_max, vol, 100.0 * outward / m->ntris);
}

static double mean_edge(const struct mesh *m, const struct annot_region *r)
{
	uint8_t *in = calloc(m->nverts, 1);
	double sum = 0;
	size_t n = 0;

	for (uint32_t k = 0; k < r->n; k++)
		in[r->verts[k]] = 1;
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			uint32_t a = m->tris[3 * t + k], b = m->tris[3 * t + (k + 1) % 3];
			const float *p = m->pos + 3 * a, *q = m->pos + 3 * b;

			if (in[a] && in[b]) {
				sum += sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
					    (p[2] - q[2]) * (p[2] - q[2]));
				n++;
			}
		}
	free(in);
	return n ? sum / (double)n : NAN;
}

static void test_density(void **state)
{
	struct head *h = *state;
	const char *organs[] = { "eye_right", "eye_left", "mouth", "nose" };
	double fh = mean_edge(&h->m, annot_find_region(&h->a, "forehead"));

	assert_true(fh > 0);
	for (int i = 0; i < 4; i++) {
		const struct annot_region *r = annot_find_region(&h->a, organs[i]);
		double e;

		assert_non_null(r);
		e = mean_edge(&h->m, r);
		assert_true(e < 0.6 * fh);
		printf("checked: mean edge %s %.3f cm vs forehead %.3f cm: ratio %.2f (< 0.6)\n",
		       organs[i], e, fh, e / fh);
	}
}

static void test_annotations(void **state)
{
	struct head *h = *state;
	const struct annotations *a = &h->a;
	const float *P = h->m.pos;
	struct errbuf eb;
	int dups = 0;

#define X(i) P[3 * a->landmarks[i]]
#define Y(i) P[3 * a->landmarks[i] + 1]
#define Z(i) P[3 * a->landmarks[i] + 2]
	assert_int_equal(annot_validate(a, &h->m, &eb), 0);
	assert_int_equal(annot_landmark_count(a), 68);
	for (int i = 0; i < 68; i++)
		for (int j = 0; j < i; j++)
			dups += a->landmarks[i] == a->landmarks[j];
	assert_int_equal(dups, 0);
	for (int c = 0; c < CURVE_COUNT; c++)
		assert_true(a->curves[c].n >= 4);
	/* subject's right is -X; Multi-PIE order */
	assert_true(X(36) < X(39) && X(39) < 0 && 0 < X(42) && X(42) < X(45));
	assert_true(X(48) < X(51) + 1e-4f && X(51) < X(54));
	assert_true(fabsf(X(30)) < 1e-3f && fabsf(X(8)) < 0.3f);
	for (int i = 0; i < 68; i++)
		assert_true(Z(30) >= Z(i));
	assert_true(Y(19) > Y(37) && Y(37) > Y(30) && Y(30) > Y(51) && Y(51) > Y(62) &&
		    Y(62) > Y(66) && Y(66) > Y(57) && Y(57) > Y(8));
	assert_true(a->curves[CURVE_MOUTH_UPPER1].verts[0] == a->landmarks[48]);
	{
		/* Multi-PIE mirror pairs land on mirrored vertices */
		static const int pairs[][2] = {
			{ 0, 16 }, { 1, 15 }, { 2, 14 }, { 3, 13 }, { 4, 12 }, { 5, 11 }, { 6, 10 },
			{ 7, 9 }, { 17, 26 }, { 18, 25 }, { 19, 24 }, { 20, 23 }, { 21, 22 },
			{ 31, 35 }, { 32, 34 }, { 36, 45 }, { 37, 44 }, { 38, 43 }, { 39, 42 },
			{ 40, 47 }, { 41, 46 }, { 48, 54 }, { 49, 53 }, { 50, 52 }, { 59, 55 },
			{ 58, 56 }, { 60, 64 }, { 61, 63 }, { 67, 65 },
		};
		float worst = 0;

		for (size_t k = 0; k < sizeof(pairs) / sizeof(pairs[0]); k++) {
			int i = pairs[k][0], j = pairs[k][1];
			float d = fmaxf(fabsf(X(i) + X(j)), fmaxf(fabsf(Y(i) - Y(j)), fabsf(Z(i) - Z(j))));

			if (d > 0.02f)
				fail_msg("landmarks %d and %d not mirrored: (%.3f %.3f %.3f) vs (%.3f %.3f %.3f)",
					 i, j, X(i), Y(i), Z(i), X(j), Y(j), Z(j));
			worst = fmaxf(worst, d);
			assert_true(X(i) < 0);
		}
		printf("checked: 29 mirror landmark pairs symmetric within %.4f cm, right side at x < 0\n",
		       worst);
	}
	assert_true(!a->mouth_closed);
	printf("checked: 68 distinct landmarks in Multi-PIE order (eyes %.2f %.2f | %.2f %.2f, nose tip z %.2f the most forward, brow %.2f > eye %.2f > tip %.2f > lip %.2f > chin %.2f), 9 loops >= 4 vertices\n",
	       X(36), X(39), X(42), X(45), Z(30), Y(19), Y(37), Y(30), Y(51), Y(8));
	for (int c = 0; c < CURVE_COUNT; c++)
		printf("checked: %s %u vertices\n", annot_curve_name(c), a->curves[c].n);
	for (uint32_t r = 0; r < a->nregions; r++) {
		assert_true(a->regions[r].n > 0);
		printf("checked: region %s %u vertices\n", a->regions[r].name, a->regions[r].n);
	}
}

static void test_parametric(void **state)
{
	struct headgen_params p;
	struct mesh m;
	struct annotations a;
	struct errbuf eb;
	struct head *h = *state;
	const float *P0 = h->m.pos;
	float w0, w1, e0, e1;

	headgen_params_default(&p);
	p.mouth_width = 6.0f;
	p.eye_spacing = 7.0f;
	p.nose_projection = 2.8f;
	assert_int_equal(headgen_build(&p, &m, &a, &eb), 0);
	assert_int_equal(annot_validate(&a, &m, &eb), 0);
	w0 = P0[3 * h->a.landmarks[54]] - P0[3 * h->a.landmarks[48]];
	w1 = m.pos[3 * a.landmarks[54]] - m.pos[3 * a.landmarks[48]];
	e0 = P0[3 * h->a.landmarks[42]] - P0[3 * h->a.landmarks[39]];
	e1 = m.pos[3 * a.landmarks[42]] - m.pos[3 * a.landmarks[39]];
	assert_true(w1 > w0 + 0.6f);
	assert_true(e1 > e0 + 0.4f);
	printf("checked: mouth_width 5 -> 6 cm: corner distance %.2f -> %.2f; eye_spacing 6.3 -> 7: inner corners %.2f -> %.2f; %u vertices\n",
	       w0, w1, e0, e1, m.nverts);
	mesh_free(&m);
	annot_free(&a);
	headgen_params_default(&p);
	p.eye_width = 5;
	assert_int_equal(headgen_build(&p, &m, &a, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "eye_width = 5 cm is outside"));
	printf("checked: \"%s\"\n", eb.msg);
	headgen_params_default(&p);
	p.mouth_width = 7.4f;
	p.jaw_width = 9;
	assert_int_equal(headgen_build(&p, &m, &a, &eb), -EINVAL);
	printf("checked: \"%s\"\n", eb.msg);
	assert_null(m.pos);
}

/* The landmarks are well-defined: a small change of a proportion moves each
 * by little. On the steep sides of the face and the temples, the nearest
 * front-facing vertex to a fixed (x, y) jumped: a 4 % wider face moved
 * landmark 0 by 46 mm (cheek -> beside the ear), a 4 % narrower head the
 * outer brow ends by 22 mm. Bound per landmark: the 4 % of the proportion
 * plus the longest mesh edge at the landmark's vertex (it may step to a
 * neighbouring vertex, no farther). */
static void test_landmarks_continuous(void **state)
{
	static const char *names[] = { "face_width", "head_width", "head_depth", "jaw_width" };
	struct head *h = *state;
	double edge[ANNOT_LANDMARKS] = { 0 }, worst = 0, worst_bound = 0;
	int worst_lm = -1, over = 0;
	const char *worst_p = "";

	for (size_t t = 0; t < h->m.ntris; t++)
		for (int e = 0; e < 3; e++) {
			uint32_t u = h->m.tris[3 * t + e], v = h->m.tris[3 * t + (e + 1) % 3];
			const float *pu = &h->m.pos[3 * u], *pv = &h->m.pos[3 * v];
			double len = 10 * sqrt((pu[0] - pv[0]) * (pu[0] - pv[0]) + (pu[1] - pv[1]) *
					       (pu[1] - pv[1]) + (pu[2] - pv[2]) * (pu[2] - pv[2]));
			for (int l = 0; l < ANNOT_LANDMARKS; l++)
				if ((h->a.landmarks[l] == u || h->a.landmarks[l] == v) && len > edge[l])
					edge[l] = len;
		}
	for (size_t q = 0; q < sizeof(names) / sizeof(names[0]); q++) {
		int k = -1;
		for (int i = 0; i < HEADGEN_NPARAMS; i++)
			if (!strcmp(headgen_param_table[i].name, names[q]))
				k = i;
		assert_true(k >= 0);
		for (int sgn = -1; sgn <= 1; sgn += 2) {
			struct headgen_params p;
			struct mesh m;
			struct annotations a;
			struct errbuf eb;
			double change;

			headgen_params_default(&p);
			change = 10 * 0.04 * *headgen_param_ref(&p, k);	/* mm */
			*headgen_param_ref(&p, k) *= 1 + 0.04f * sgn;
			assert_int_equal(headgen_build(&p, &m, &a, &eb), 0);
			for (int l = 0; l < ANNOT_LANDMARKS; l++) {
				const float *u = &h->m.pos[3 * h->a.landmarks[l]];
				const float *v = &m.pos[3 * a.landmarks[l]];
				double d = 10 * sqrt((u[0] - v[0]) * (u[0] - v[0]) + (u[1] - v[1]) *
						     (u[1] - v[1]) + (u[2] - v[2]) * (u[2] - v[2]));
				if (d > change + edge[l])
					over++;
				if (d - change - edge[l] > worst - worst_bound || worst_lm < 0) {
					worst = d;
					worst_bound = change + edge[l];
					worst_lm = l;
					worst_p = names[q];
				}
			}
			mesh_free(&m);
			annot_free(&a);
		}
	}
	printf("checked: face, head and jaw width, head depth +-4 %%: %d landmark moves beyond "
	       "4 %% of the proportion + the longest edge at the landmark (want 0); closest to "
	       "its bound: landmark %d, %s, %.1f mm (bound %.1f mm)\n", over, worst_lm, worst_p,
	       worst, worst_bound);
	assert_int_equal(over, 0);
}

/* Open boundary edges and repeated directed edges of a mesh. */
static void edge_stats(const struct mesh *m, size_t *nbound, size_t *dup)
{
	size_t ne = (size_t)m->ntris * 3;
	uint64_t *d = malloc(ne * sizeof(uint64_t));

	*nbound = *dup = 0;
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++)
			d[3 * t + k] = (uint64_t)m->tris[3 * t + k] << 32 | m->tris[3 * t + (k + 1) % 3];
	qsort(d, ne, sizeof(uint64_t), cmp_u64);
	for (size_t i = 0; i < ne; i++) {
		uint64_t rev = d[i] << 32 | d[i] >> 32;

		*dup += i && d[i] == d[i - 1];
		*nbound += !bsearch(&rev, d, ne, sizeof(uint64_t), cmp_u64);
	}
	free(d);
}

/* Extreme but allowed proportions still give a valid, closed, annotated head. */
static void test_extremes(void **state)
{
	struct { const char *what; float v[8]; } sets[] = {
		{ "small", { 17, 12.5f, 16, 11.5f, 8.5f, 2, 5, 2 } },
		{ "large", { 28, 19, 24, 17, 14, 6, 7.5f, 3.6f } },
		{ "emulator subject", { 22.5f, 15.4f, 19.8f, 13.6f * 1.06f, 10.6f, 3.6f, 6.3f * 1.05f, 2.9f } },
	};

	(void)state;
	for (size_t i = 0; i < sizeof(sets) / sizeof(sets[0]); i++) {
		struct headgen_params p;
		struct mesh m;
		struct annotations a;
		struct errbuf eb;
		size_t nb, dup;

		headgen_params_default(&p);
		p.head_height = sets[i].v[0];
		p.head_width = sets[i].v[1];
		p.head_depth = sets[i].v[2];
		p.face_width = sets[i].v[3];
		p.jaw_width = sets[i].v[4];
		p.chin_width = sets[i].v[5];
		p.eye_spacing = sets[i].v[6];
		p.eye_width = sets[i].v[7];
		if (i == 0) {
			p.mouth_width = 3.5f;
			p.nose_length = 3.5f;
			p.neck_radius = 4.5f;
		} else if (i == 1) {
			p.mouth_width = 7;
			p.mouth_height = 2.8f;
			p.nose_projection = 3.3f;
			p.ear_size = 8;
		} else {
			p.mouth_width *= 1.12f;
			p.nose_length *= 0.92f;
			p.nose_width *= 1.08f;
		}
		if (headgen_build(&p, &m, &a, &eb))
			fail_msg("%s: %s", sets[i].what, eb.msg);
		edge_stats(&m, &nb, &dup);
		assert_int_equal(dup, 0);
		assert_true(nb > 20 && nb < 400);
		assert_int_equal(annot_validate(&a, &m, &eb), 0);
		assert_int_equal(annot_landmark_count(&a), 68);
		printf("checked: %s proportions: %u vertices, %zu neck boundary edges, 0 repeated edges, annotations valid\n",
		       sets[i].what, m.nverts, nb);
		mesh_free(&m);
		annot_free(&a);
	}
}

static void test_preview(void **state)
{
	struct head *h = *state;
	const char *bd = getenv("BUILDDIR");
	char dir[4096], path[4200];
	const float yaw[3] = { 0, 90, 35 };
	const char *name[3] = { "front", "side", "three_quarter" };
	struct errbuf eb;

	snprintf(dir, sizeof(dir), "%s/preview", bd && *bd ? bd : "build");
	mkdir(dir, 0755);
	for (int i = 0; i < 3; i++) {
		struct image img;
		double cov;

		assert_int_equal(raster_render(&h->m, yaw[i], i == 2 ? 10 : 0, 480, 560,
					       i == 0 ? h->a.landmarks : NULL, i == 0 ? 68 : 0, &img, &cov), 0);
		snprintf(path, sizeof(path), "%s/generic_head_%s.png", dir, name[i]);
		assert_int_equal(image_save(path, &img, &eb), 0);
		image_free(&img);
		/* a head fills a good part of its fitted frame, not a sliver or a block */
		assert_true(cov > 0.25 && cov < 0.8);
		printf("checked: preview %s covers %.0f%% of the frame\n", path, 100 * cov);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_size_and_validity),
		cmocka_unit_test(test_topology_and_orientation),
		cmocka_unit_test(test_density),
		cmocka_unit_test(test_annotations),
		cmocka_unit_test(test_parametric),
		cmocka_unit_test(test_landmarks_continuous),
		cmocka_unit_test(test_extremes),
		cmocka_unit_test(test_preview),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
