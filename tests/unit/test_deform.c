/* test_deform.c - organ deformation on a fine face-plane grid with a mouth:
 * contour vertices land on the curves, the region follows, vertices beyond
 * the radius stay, the organ grows and shrinks, and parameter sweeps within
 * the documented bounds flip no triangle (orientation kept). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <errno.h>
#include <math.h>
#include <cmocka.h>

#include "host/head/annot.h"
#include "host/head/annot_derive.h"
#include "host/mesh/mesh_io.h"
#include <cjson/cJSON.h>
#include "host/fit/deform.h"
#include "host/mesh/mesh.h"
#include "host/fit/template.h"

#define G 97		/* grid points per side */
#define STEP 1.25	/* mm: the grid spans -60 .. 60 */

struct fx {
	struct mesh rest, cur;
	struct annotations an;
	struct template_organ_params tp;
	struct deform *d;
};

static uint32_t grid_vertex(double x, double y)
{
	long i = lround((x + 60) / STEP), j = lround((y + 60) / STEP);
	return (uint32_t)(j * G + i);
}

static int setup(void **state)
{
	struct fx *x = calloc(1, sizeof(*x));
	struct template_organ_params shape;
	uint32_t k = 0;
	double a[3] = {-25, 0, 0}, b[3] = {25, 0, 0}, hint[3] = {0, 0, 1};

	assert_int_equal(mesh_alloc(&x->rest, G * G, 2 * (G - 1) * (G - 1)), 0);
	for (uint32_t j = 0; j < G; j++)
		for (uint32_t i = 0; i < G; i++) {
			float *p = x->rest.pos + 3 * (j * G + i);
			p[0] = (float)(-60 + STEP * i);
			p[1] = (float)(-60 + STEP * j);
			p[2] = (float)(20 * exp(-(p[0] * p[0] + p[1] * p[1]) / 5000.0));
		}
	for (uint32_t j = 0; j + 1 < G; j++)
		for (uint32_t i = 0; i + 1 < G; i++) {
			uint32_t v = j * G + i;
			uint32_t *t = x->rest.tris + 6 * k++;
			t[0] = v; t[1] = v + 1; t[2] = v + G + 1;	/* CCW seen from +Z */
			t[3] = v; t[4] = v + G + 1; t[5] = v + G;
		}
	/* contour loops: grid vertices nearest to a mouth shape */
	template_init(&shape, TEMPLATE_MOUTH, 0);
	assert_int_equal(template_frame_from_corners(&shape.frame, a, b, hint, NULL), 0);
	shape.curves[0].w_rel = shape.curves[1].w_rel = 0.4;
	shape.curves[2].w_rel = 0.14;
	shape.curves[3].w_rel = -0.14;
	shape.curves[4].w_rel = -0.5;
	annot_init(&x->an);
	for (uint32_t c = 0; c < shape.ncurves; c++) {
		struct annot_loop *l = &x->an.curves[shape.curves[c].id];
		l->verts = malloc(64 * sizeof(uint32_t));
		/* every 0.1 of s: distinct grid vertices except the shared
		 * corners and middle; moved exactly onto the curve in the rest
		 * mesh (the surface's own z kept) */
		int n = (int)lround((shape.curves[c].s1 - shape.curves[c].s0) / 0.1);
		for (int i = 0; i <= n; i++) {
			double s = shape.curves[c].s0 + 0.1 * i, p[3];
			uint32_t v;
			template_eval(&shape, c, s, p);
			v = grid_vertex(p[0], p[1]);
			x->rest.pos[3 * v] = (float)p[0];
			x->rest.pos[3 * v + 1] = (float)p[1];
			l->verts[l->n++] = v;
		}
	}
	template_init(&x->tp, TEMPLATE_MOUTH, 0);
	assert_int_equal(template_fit_organ(&x->tp, &x->rest, &x->an, NULL), 0);
	x->d = deform_new(&x->rest, &x->an, &x->tp, 1, 0, NULL);
	assert_non_null(x->d);
	assert_int_equal(mesh_copy(&x->cur, &x->rest), 0);
	*state = x;
	return 0;
}

static int teardown(void **state)
{
	struct fx *x = *state;

	deform_free(x->d);
	mesh_free(&x->rest);
	mesh_free(&x->cur);
	annot_free(&x->an);
	free(x);
	return 0;
}

static void tri_normal(const float *pos, const uint32_t *t, double n[3])
{
	const float *a = pos + 3 * t[0], *b = pos + 3 * t[1], *c = pos + 3 * t[2];
	double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
	double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};

	n[0] = u[1] * v[2] - u[2] * v[1];
	n[1] = u[2] * v[0] - u[0] * v[2];
	n[2] = u[0] * v[1] - u[1] * v[0];
}

/* Flipped triangles vs the rest mesh; *minratio: smallest area ratio. */
static uint32_t flips(const struct fx *x, double *minratio)
{
	uint32_t nf = 0;

	*minratio = INFINITY;
	for (uint32_t t = 0; t < x->rest.ntris; t++) {
		double n0[3], n1[3], d, a0, a1;
		tri_normal(x->rest.pos, x->rest.tris + 3 * t, n0);
		tri_normal(x->cur.pos, x->rest.tris + 3 * t, n1);
		d = n0[0] * n1[0] + n0[1] * n1[1] + n0[2] * n1[2];
		a0 = sqrt(n0[0] * n0[0] + n0[1] * n0[1] + n0[2] * n0[2]);
		a1 = sqrt(n1[0] * n1[0] + n1[1] * n1[1] + n1[2] * n1[2]);
		nf += !(d > 0);
		*minratio = fmin(*minratio, d / (a0 * a0));
		(void)a1;
	}
	return nf;
}

/* The documented gap rule: the gaps between vertically adjacent mouth curves
 * (upper, middle1, middle2, lower at the middle; w) shrink to no less than
 * half their rest size. */
static int gaps_ok(const struct template_organ_params *rest, const struct template_organ_params *p)
{
	uint32_t n = p->ncurves;
	double r[5], q[5];
	uint32_t k = 0;

	if (rest->organ != TEMPLATE_MOUTH)
		return 1;
	r[k] = fmin(rest->curves[0].w_rel, rest->curves[1].w_rel);
	q[k++] = fmin(p->curves[0].w_rel, p->curves[1].w_rel);
	for (uint32_t c = 2; c < n; c++, k++) {
		r[k] = rest->curves[c].w_rel;
		q[k] = p->curves[c].w_rel;
	}
	for (uint32_t i = 0; i + 1 < k; i++)
		if (q[i] - q[i + 1] < 0.5 * (r[i] - r[i + 1]))
			return 0;
	return 1;
}

static void apply(struct fx *x, const struct template_organ_params *p)
{
	memcpy(x->cur.pos, x->rest.pos, 3 * sizeof(float) * x->rest.nverts);
	assert_int_equal(deform_apply(x->d, 0, p, &x->cur, NULL, NULL, NULL), 0);
}

static void test_contour_on_curves(void **state)
{
	struct fx *x = *state;
	const uint32_t *moved;
	uint32_t nmoved, far_moved = 0, nfl;
	double maxd = 0, fr;
	struct template_organ_params p = x->tp;
	uint8_t *inreg = calloc(x->rest.nverts, 1);

	p.curves[4].w_rel -= 0.1;	/* lower lip down */
	p.curves[0].h_rel += 0.1;
	assert_int_equal(deform_apply(x->d, 0, &p, &x->cur, &moved, &nmoved, NULL), 0);
	for (uint32_t c = 0; c < p.ncurves; c++) {
		const struct annot_loop *l = &x->an.curves[p.curves[c].id];
		for (uint32_t i = 0; i < l->n; i++) {
			double pt[3], loc[3], q[3], e;
			const float *r = x->rest.pos + 3 * l->verts[i];
			const float *n = x->cur.pos + 3 * l->verts[i];
			for (int k = 0; k < 3; k++)
				pt[k] = r[k];
			template_to_local(&x->tp.frame, pt, loc);
			template_eval(&p, c, loc[0] / x->tp.frame.L, q);
			e = sqrt((q[0] - n[0]) * (q[0] - n[0]) + (q[1] - n[1]) * (q[1] - n[1]) + (q[2] - n[2]) * (q[2] - n[2]));
			if (i > 0 && i + 1 < l->n)	/* shared corners: first curve */
				maxd = fmax(maxd, e);
		}
	}
	for (uint32_t i = 0; i < nmoved; i++)
		inreg[moved[i]] = 1;
	for (uint32_t v = 0; v < x->rest.nverts; v++)
		if (!inreg[v])
			far_moved += memcmp(x->rest.pos + 3 * v, x->cur.pos + 3 * v, 12) != 0;
	nfl = flips(x, &fr);
	printf("checked: contour vertices on their curves within %.2g mm; region %u vertices; %u vertices outside it moved; %u flips\n",
	       maxd, nmoved, far_moved, nfl);
	assert_int_equal(nfl, 0);
	assert_true(maxd < 1e-4);
	assert_int_equal(far_moved, 0);
	assert_true(nmoved > 200 && nmoved < x->rest.nverts * 8 / 10);
	free(inreg);
}

static void test_grow_shrink(void **state)
{
	struct fx *x = *state;
	struct template_organ_params p = x->tp;
	uint32_t ca = grid_vertex(-25, 0), cb = grid_vertex(25, 0);
	double fr, w0, w1;
	uint32_t nfl;

	for (double sc = DEFORM_BOUND_LMIN; sc <= DEFORM_BOUND_LMAX + 1e-9; sc += DEFORM_BOUND_LMAX - DEFORM_BOUND_LMIN) {
		p.frame.L = x->tp.frame.L * sc;
		apply(x, &p);
		w0 = x->rest.pos[3 * cb] - x->rest.pos[3 * ca];
		w1 = x->cur.pos[3 * cb] - x->cur.pos[3 * ca];
		nfl = flips(x, &fr);
		printf("checked: L x %.2f: mouth width %.3f -> %.3f mm (ratio %.4f), %u flips, min area ratio %.3f\n",
		       sc, w0, w1, w1 / w0, nfl, fr);
		assert_true(fabs(w1 / w0 - sc) < 1e-3);
		assert_int_equal(nfl, 0);
	}
}

static void test_sweeps_no_flip(void **state)
{
	struct fx *x = *state;
	uint32_t total = 0, bad = 0;
	double worst = INFINITY, fr;
	unsigned seed = 2024;
	const double steps[] = {-1, -0.5, 0.5, 1};

	for (uint32_t c = 0; c < x->tp.ncurves; c++)
		for (int which = 0; which < 2; which++)
			for (int s = 0; s < 4; s++) {
				struct template_organ_params p = x->tp;
				double dv = steps[s] * DEFORM_BOUND_REL;
				if (c == 1)
					continue;	/* the halves move together (c == 0) */
				if (which)
					p.curves[c].h_rel += dv;
				else
					p.curves[c].w_rel += dv;
				if (c == 0) {
					p.curves[1].w_rel += which ? 0 : dv;
					p.curves[1].h_rel += which ? dv : 0;
				}
				apply(x, &p);
				bad += flips(x, &fr) != 0;
				worst = fmin(worst, fr);
				total++;
			}
	for (int trial = 0; trial < 40; trial++) {
		struct template_organ_params p = x->tp;
		for (uint32_t c = 0; c < p.ncurves; c++) {
			p.curves[c].w_rel += DEFORM_BOUND_REL * ((rand_r(&seed) % 2001) / 1000.0 - 1);
			p.curves[c].h_rel += DEFORM_BOUND_REL * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		}
		/* the upper halves: a common change plus a small asymmetry */
		p.curves[1].w_rel = p.curves[0].w_rel - x->tp.curves[0].w_rel + x->tp.curves[1].w_rel +
				    DEFORM_BOUND_HALVES * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		p.curves[1].h_rel = p.curves[0].h_rel - x->tp.curves[0].h_rel + x->tp.curves[1].h_rel +
				    DEFORM_BOUND_HALVES * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		p.frame.L *= DEFORM_BOUND_LMIN + (DEFORM_BOUND_LMAX - DEFORM_BOUND_LMIN) * (rand_r(&seed) % 1001) / 1000.0;
		if (!gaps_ok(&x->tp, &p))
			continue;
		apply(x, &p);
		bad += flips(x, &fr) != 0;
		worst = fmin(worst, fr);
		total++;
	}
	printf("checked: %u parameter settings within bounds (|dw|,|dh| <= %.2f L, halves within %.2f, L x [%.2f, %.2f]): %u with flipped triangles, worst area ratio %.3f\n",
	       total, DEFORM_BOUND_REL, DEFORM_BOUND_HALVES, DEFORM_BOUND_LMIN, DEFORM_BOUND_LMAX, bad, worst);
	assert_true(total > 40);
	assert_int_equal(bad, 0);
}

static void test_bad_input(void **state)
{
	struct fx *x = *state;
	struct template_organ_params p = x->tp;
	struct errbuf eb = {""};
	struct annotations an;

	p.curves[2].w_rel = NAN;
	assert_int_equal(deform_apply(x->d, 0, &p, &x->cur, NULL, NULL, &eb), -EINVAL);
	printf("checked: NaN parameter -> \"%s\"\n", eb.msg);
	assert_int_equal(deform_apply(x->d, 3, &x->tp, &x->cur, NULL, NULL, &eb), -EINVAL);
	printf("checked: organ index 3 -> \"%s\"\n", eb.msg);
	template_init(&p, TEMPLATE_MOUTH, 1);
	p.frame = x->tp.frame;
	assert_int_equal(deform_apply(x->d, 0, &p, &x->cur, NULL, NULL, &eb), -EINVAL);
	printf("checked: closed-mouth parameters on the open mouth -> \"%s\"\n", eb.msg);
	annot_init(&an);
	assert_null(deform_new(&x->rest, &an, &x->tp, 1, 0, &eb));
	printf("checked: no contour vertices -> \"%s\"\n", eb.msg);
	annot_free(&an);
}

/* The real ICT-FaceKit head with contours derived from its 68 landmarks:
 * mouth parameter sweeps within the bounds flip no triangle. */
static void test_ict_mouth_sweep(void **state)
{
	const char *shared = getenv("SHARED_DIR") ? getenv("SHARED_DIR") : "../shared";
	char path[512], *buf;
	size_t len;
	struct fx x;
	cJSON *root, *ind;
	uint32_t n = 0, total = 0, bad = 0, worst_flips = 0, bad1 = 0, nf1;
	double worst = INFINITY, fr;
	unsigned seed = 8;
	struct errbuf eb = {""};
	double ict_rel = getenv("ICT_REL") ? atof(getenv("ICT_REL")) : DEFORM_BOUND_REL;
	double ict_halves = getenv("ICT_H") ? atof(getenv("ICT_H")) : DEFORM_BOUND_HALVES;

	(void)state;
	memset(&x, 0, sizeof(x));
	snprintf(path, sizeof(path), "%s/data/ict-facekit/landmarks68.json", shared);
	if (mesh_io_read_file(path, 1 << 20, &buf, &len, NULL)) {
		printf("SKIP: %s not present\n", path);
		skip();
		return;
	}
	annot_init(&x.an);
	root = cJSON_ParseWithLength(buf, len);
	free(buf);
	ind = cJSON_GetObjectItem(root, "indices");
	for (cJSON *e = ind ? ind->child : NULL; e && n < 68; e = e->next)
		x.an.landmarks[n++] = (uint32_t)e->valuedouble;
	cJSON_Delete(root);
	assert_int_equal(n, 68);
	snprintf(path, sizeof(path), "%s/data/ict-facekit/generic_neutral_mesh.obj", shared);
	assert_int_equal(mesh_load(path, &x.rest, &eb), 0);
	assert_int_equal(annot_derive_contours(&x.rest, &x.an, &eb), 0);
	template_init(&x.tp, TEMPLATE_MOUTH, x.an.mouth_closed);
	assert_int_equal(template_fit_organ(&x.tp, &x.rest, &x.an, &eb), 0);
	x.d = deform_new(&x.rest, &x.an, &x.tp, 1, 0, &eb);
	assert_non_null(x.d);
	assert_int_equal(mesh_copy(&x.cur, &x.rest), 0);
	apply(&x, &x.tp);
	n = flips(&x, &fr);
	printf("checked: ICT rest parameters with snap 1 (contour pulled onto the fitted curves): %u triangles flip\n", n);
	assert_int_equal(deform_set_snap(x.d, 0), 0);
	assert_int_equal(deform_set_snap(x.d, 2), -EINVAL);
	apply(&x, &x.tp);
	n = flips(&x, &fr);
	printf("checked: ICT rest parameters with snap 0: %u flips, mesh unchanged: %s\n", n,
	       memcmp(x.cur.pos, x.rest.pos, 12 * (size_t)x.rest.nverts) ? "no" : "yes");
	assert_int_equal(n, 0);
	/* the inner lines (middle curves) lie on the fold into the mouth
	 * cavity: their flips are measured and reported, not bounded (see
	 * host/fit/deform.h); the outer curves and L must not flip */
	for (uint32_t c = 0; c < x.tp.ncurves; c++)
		for (int which = 0; which < 3; which++)
			for (int sg = -1; sg <= 1; sg += 2) {
				struct template_organ_params p = x.tp;
				double dv = sg * ict_rel;
				if (which == 0) p.curves[c].w_rel += dv;
				else if (which == 1) p.curves[c].h_rel += dv;
				else { if (c) continue; p.frame.L *= 1 + dv; }
				apply(&x, &p);
				nf1 = flips(&x, &fr);
				printf("measured: ICT single change: %s %s %+.2f: %u flips\n", annot_curve_name(p.curves[c].id),
				       which == 0 ? "w" : which == 1 ? "h" : "L", dv, nf1);
				if (p.curves[c].id != CURVE_MOUTH_MIDDLE1 && p.curves[c].id != CURVE_MOUTH_MIDDLE2)
					bad1 += nf1 != 0;
			}
	for (int trial = 0; trial < 400 && total < 60; trial++) {
		struct template_organ_params p = x.tp;
		uint32_t nf;
		for (uint32_t c = 0; c < p.ncurves; c++) {
			if (p.curves[c].id == CURVE_MOUTH_MIDDLE1 || p.curves[c].id == CURVE_MOUTH_MIDDLE2)
				continue;
			p.curves[c].w_rel += ict_rel * ((rand_r(&seed) % 2001) / 1000.0 - 1);
			p.curves[c].h_rel += ict_rel * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		}
		p.curves[1].w_rel = p.curves[0].w_rel - x.tp.curves[0].w_rel + x.tp.curves[1].w_rel +
				    ict_halves * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		p.curves[1].h_rel = p.curves[0].h_rel - x.tp.curves[0].h_rel + x.tp.curves[1].h_rel +
				    ict_halves * ((rand_r(&seed) % 2001) / 1000.0 - 1);
		p.frame.L *= DEFORM_BOUND_LMIN + (DEFORM_BOUND_LMAX - DEFORM_BOUND_LMIN) * (rand_r(&seed) % 1001) / 1000.0;
		if (!gaps_ok(&x.tp, &p))
			continue;
		apply(&x, &p);
		nf = flips(&x, &fr);
		bad += nf != 0;
		worst_flips = nf > worst_flips ? nf : worst_flips;
		worst = fmin(worst, fr);
		total++;
	}
	printf("checked: ICT single changes of outer curves and L: %u with flips\n", bad1);
	assert_int_equal(bad1, 0);
	printf("checked: ICT head (%u vertices), snap 0, outer curves + L, mouth region %u vertices, %u random settings within bounds: %u with flips (max %u triangles), worst area ratio %.3f\n",
	       x.rest.nverts, deform_region_size(x.d, 0), total, bad, worst_flips, worst);
	assert_true(total >= 30);
	assert_int_equal(bad, 0);
	deform_free(x.d);
	mesh_free(&x.rest);
	mesh_free(&x.cur);
	annot_free(&x.an);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_contour_on_curves, setup, teardown),
		cmocka_unit_test_setup_teardown(test_grow_shrink, setup, teardown),
		cmocka_unit_test_setup_teardown(test_sweeps_no_flip, setup, teardown),
		cmocka_unit_test_setup_teardown(test_bad_input, setup, teardown),
		cmocka_unit_test(test_ict_mouth_sweep),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
