/* test_delaunay.c - our Delaunay triangulation against qhull and against the
 * invariants (empty circumcircle, hull coverage) on random and degenerate
 * point sets; duplicates, collinear sets and bad input. */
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

#include <libqhull_r/qhull_ra.h>

#include "host/geom/delaunay.h"
#include "host/geom/predicates.h"

/* qhull's Delaunay triangles (sorted vertex triples as 64-bit keys). */
static uint32_t qhull_tris(const double *xy, uint32_t n, uint64_t **keys)
{
	qhT qh_qh, *qh = &qh_qh;
	coordT *pts = malloc(2 * n * sizeof(coordT));
	uint32_t cnt = 0, cap = 4 * n + 16;
	facetT *facet;
	vertexT *vertex, **vertexp;
	int curlong, totlong;
	char opts[] = "qhull d Qt Qbb Qc Qz";

	*keys = malloc(cap * sizeof(uint64_t));
	for (uint32_t i = 0; i < 2 * n; i++)
		pts[i] = xy[i];
	QHULL_LIB_CHECK
	qh_zero(qh, stderr);
	if (qh_new_qhull(qh, 2, (int)n, pts, False, opts, NULL, stderr) == 0) {
		FORALLfacets {
			uint32_t v[3], k = 0;

			if (facet->upperdelaunay)
				continue;
			FOREACHvertex_(facet->vertices)
				if (k < 3)
					v[k++] = (uint32_t)qh_pointid(qh, vertex->point);
			if (k != 3 || cnt == cap)
				continue;
			for (int a = 0; a < 2; a++)
				for (int b = 0; b < 2 - a; b++)
					if (v[b] > v[b + 1]) {
						uint32_t t = v[b];
						v[b] = v[b + 1];
						v[b + 1] = t;
					}
			(*keys)[cnt++] = ((uint64_t)v[0] << 42) | ((uint64_t)v[1] << 21) | v[2];
		}
	}
	qh_freeqhull(qh, !qh_ALL);
	qh_memfreeshort(qh, &curlong, &totlong);
	free(pts);
	return cnt;
}

static int cmp64(const void *a, const void *b)
{
	uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
	return x < y ? -1 : x > y;
}

static uint64_t tri_key(const uint32_t *t)
{
	uint32_t v[3] = {t[0], t[1], t[2]};
	for (int a = 0; a < 2; a++)
		for (int b = 0; b < 2 - a; b++)
			if (v[b] > v[b + 1]) {
				uint32_t x = v[b];
				v[b] = v[b + 1];
				v[b + 1] = x;
			}
	return ((uint64_t)v[0] << 42) | ((uint64_t)v[1] << 21) | v[2];
}

/* Convex hull area by monotone chain with exact orientation. */
static int cmpxy(const void *a, const void *b)
{
	const double *p = a, *q = b;
	if (p[0] != q[0])
		return p[0] < q[0] ? -1 : 1;
	return (p[1] > q[1]) - (p[1] < q[1]);
}

static double hull_area(const double *xy, uint32_t n)
{
	double *s = malloc(2 * n * sizeof(double)), *h = malloc(4 * (n + 1) * sizeof(double));
	uint32_t k = 0;
	double area = 0;

	memcpy(s, xy, 2 * n * sizeof(double));
	qsort(s, n, 2 * sizeof(double), cmpxy);
	for (uint32_t i = 0; i < n; i++) {
		while (k >= 2 && pred_orient2d(h + 2 * (k - 2), h + 2 * (k - 1), s + 2 * i) <= 0)
			k--;
		memcpy(h + 2 * k++, s + 2 * i, 2 * sizeof(double));
	}
	for (uint32_t i = n - 1, t = k + 1; i-- > 0;) {
		while (k >= t && pred_orient2d(h + 2 * (k - 2), h + 2 * (k - 1), s + 2 * i) <= 0)
			k--;
		memcpy(h + 2 * k++, s + 2 * i, 2 * sizeof(double));
	}
	for (uint32_t i = 0; i + 1 < k; i++)
		area += h[2 * i] * h[2 * i + 3] - h[2 * i + 2] * h[2 * i + 1];
	free(s);
	free(h);
	return 0.5 * area;
}

/* Checks: CCW, empty circumcircles (exact), area sum == hull area. */
static void check_invariants(const struct delaunay *d, const double *xy,
			     uint32_t n, const char *what)
{
	double area = 0, ha = hull_area(xy, n);
	uint32_t bad_ccw = 0, bad_circle = 0;

	for (uint32_t t = 0; t < d->ntris; t++) {
		const double *a = xy + 2 * d->tris[3 * t], *b = xy + 2 * d->tris[3 * t + 1],
			     *c = xy + 2 * d->tris[3 * t + 2];
		double o = pred_orient2d(a, b, c);

		bad_ccw += !(o > 0);
		area += 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
		for (uint32_t i = 0; i < n; i++)
			bad_circle += pred_incircle(a, b, c, xy + 2 * i) > 0;
	}
	printf("checked: %s: %u triangles, %u not CCW, %u circumcircles containing a point, area %.9g vs hull %.9g\n",
	       what, d->ntris, bad_ccw, bad_circle, area, ha);
	assert_int_equal(bad_ccw, 0);
	assert_int_equal(bad_circle, 0);
	assert_true(fabs(area - ha) <= 1e-9 * fabs(ha));
}

static void test_random_vs_qhull(void **state)
{
	uint32_t n = 2000;
	double *xy = malloc(2 * n * sizeof(double));
	struct delaunay d;
	uint64_t *qk, *ok;
	uint32_t nq, same = 0;
	unsigned seed = 7;

	(void)state;
	for (uint32_t i = 0; i < 2 * n; i++)
		xy[i] = (double)rand_r(&seed) / RAND_MAX * 1000.0;
	assert_int_equal(delaunay_build(&d, xy, n, NULL), 0);
	nq = qhull_tris(xy, n, &qk);
	ok = malloc(d.ntris * sizeof(uint64_t));
	for (uint32_t t = 0; t < d.ntris; t++)
		ok[t] = tri_key(d.tris + 3 * t);
	qsort(ok, d.ntris, sizeof(uint64_t), cmp64);
	qsort(qk, nq, sizeof(uint64_t), cmp64);
	for (uint32_t t = 0; t < d.ntris && t < nq; t++)
		same += ok[t] == qk[t];
	printf("checked: 2000 random points: %u triangles, qhull %u, %u identical\n",
	       d.ntris, nq, same);
	assert_int_equal(d.ntris, nq);
	assert_int_equal(same, nq);
	check_invariants(&d, xy, n, "random 2000");
	delaunay_free(&d);
	free(qk);
	free(ok);
	free(xy);
}

static void test_grid_cocircular(void **state)
{
	uint32_t g = 20, n = g * g, nq;
	double *xy = malloc(2 * n * sizeof(double));
	struct delaunay d;
	uint64_t *qk;

	(void)state;
	for (uint32_t i = 0; i < n; i++) {
		xy[2 * i] = 0.1 * (i % g);	/* 0.1 is inexact: harder */
		xy[2 * i + 1] = 0.1 * (i / g);
	}
	assert_int_equal(delaunay_build(&d, xy, n, NULL), 0);
	nq = qhull_tris(xy, n, &qk);
	printf("checked: 20x20 grid: %u triangles (2 (g-1)^2 = %u), qhull %u, hull %u points\n",
	       d.ntris, 2 * (g - 1) * (g - 1), nq, d.nhull);
	assert_int_equal(d.ntris, 2 * (g - 1) * (g - 1));
	assert_int_equal(d.ntris, nq);
	assert_int_equal(d.nhull, 4 * (g - 1));
	check_invariants(&d, xy, n, "grid 20x20");
	delaunay_free(&d);
	free(qk);
	free(xy);
}

static void test_circle_points(void **state)
{
	uint32_t n = 64;
	double xy[2 * 65];
	struct delaunay d;

	(void)state;
	/* integer points exactly on x^2 + y^2 = 5^2 * 13^2 ... use a few exact
	 * ones, plus many rounded ones on a circle */
	for (uint32_t i = 0; i < n; i++) {
		xy[2 * i] = cos(2 * M_PI * i / n);
		xy[2 * i + 1] = sin(2 * M_PI * i / n);
	}
	xy[2 * n] = 0;
	xy[2 * n + 1] = 0;
	assert_int_equal(delaunay_build(&d, xy, n, NULL), 0);
	assert_int_equal(d.ntris, n - 2);
	check_invariants(&d, xy, n, "64 points on a circle");
	delaunay_free(&d);
	assert_int_equal(delaunay_build(&d, xy, n + 1, NULL), 0);
	assert_int_equal(d.ntris, n);
	check_invariants(&d, xy, n + 1, "circle + centre");
	delaunay_free(&d);
}

static void test_duplicates(void **state)
{
	uint32_t n = 300, m = 400;
	double *xy = malloc(2 * m * sizeof(double));
	struct delaunay a, b;
	unsigned seed = 99;
	uint64_t *ka, *kb;
	uint32_t same = 0, nq;
	uint64_t *qk;

	(void)state;
	for (uint32_t i = 0; i < 2 * n; i++)
		xy[i] = rand_r(&seed) % 1000;	/* integer: many cocircular too */
	for (uint32_t i = n; i < m; i++) {	/* exact copies */
		uint32_t j = rand_r(&seed) % n;
		xy[2 * i] = xy[2 * j];
		xy[2 * i + 1] = xy[2 * j + 1];
	}
	assert_int_equal(delaunay_build(&a, xy, n, NULL), 0);
	assert_int_equal(delaunay_build(&b, xy, m, NULL), 0);
	printf("checked: 300 points + 100 copies: merged %u (first set merged %u), triangles %u vs %u\n",
	       b.nmerged, a.nmerged, b.ntris, a.ntris);
	assert_int_equal(b.nmerged - a.nmerged, m - n);
	for (uint32_t i = n; i < m; i++) {
		uint32_t r = b.rep[i];
		assert_true(r < i && xy[2 * r] == xy[2 * i] && xy[2 * r + 1] == xy[2 * i + 1]);
		assert_int_equal(b.rep[r], r);
	}
	assert_int_equal(a.ntris, b.ntris);
	ka = malloc(a.ntris * sizeof(uint64_t));
	kb = malloc(b.ntris * sizeof(uint64_t));
	for (uint32_t t = 0; t < a.ntris; t++) {
		ka[t] = tri_key(a.tris + 3 * t);
		kb[t] = tri_key(b.tris + 3 * t);
	}
	qsort(ka, a.ntris, 8, cmp64);
	qsort(kb, b.ntris, 8, cmp64);
	for (uint32_t t = 0; t < a.ntris; t++)
		same += ka[t] == kb[t];
	assert_int_equal(same, a.ntris);
	nq = qhull_tris(xy, n, &qk);
	printf("checked: integer set: %u triangles, qhull %u\n", a.ntris, nq);
	assert_int_equal(a.ntris, nq);
	check_invariants(&b, xy, m, "with duplicates");
	delaunay_free(&a);
	delaunay_free(&b);
	free(ka);
	free(kb);
	free(qk);
	free(xy);
}

static void test_collinear(void **state)
{
	double xy[2 * 12];
	struct delaunay d;
	struct errbuf eb = {""};

	(void)state;
	/* exactly collinear: multiples of (1,3) */
	for (int i = 0; i < 11; i++) {
		xy[2 * i] = i;
		xy[2 * i + 1] = 3 * i;
	}
	assert_int_equal(delaunay_build(&d, xy, 11, &eb), -EDOM);
	printf("checked: 11 collinear points -> -EDOM \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "collinear"));
	xy[22] = 5;
	xy[23] = 0;	/* one point off the line */
	assert_int_equal(delaunay_build(&d, xy, 12, NULL), 0);
	assert_int_equal(d.ntris, 10);
	check_invariants(&d, xy, 12, "line + 1 point");
	delaunay_free(&d);
	/* collinear points first, then off-line points; plus points on hull edges */
	{
		double s[] = {0, 0, 1, 0, 2, 0, 3, 0, 0, 1, 3, 1, 1.5, 0.5, 1.5, 1, 4, 0, -1, 0};
		assert_int_equal(delaunay_build(&d, s, 10, NULL), 0);
		check_invariants(&d, s, 10, "collinear runs on the hull");
		assert_int_equal(d.nhull, 9);	/* 6 on the bottom, (1.5,1) on the top */
		delaunay_free(&d);
	}
}

static void test_bad_input(void **state)
{
	double xy[8] = {0, 0, 1, 0, 0, 1, NAN, 2};
	double same[6] = {1, 1, 1, 1, 1, 1};
	struct delaunay d;
	struct errbuf eb = {""};

	(void)state;
	assert_int_equal(delaunay_build(&d, xy, 2, &eb), -EINVAL);
	printf("checked: 2 points -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "at least 3"));
	assert_int_equal(delaunay_build(&d, xy, 4, &eb), -EINVAL);
	printf("checked: NaN -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "point 3"));
	assert_int_equal(delaunay_build(&d, same, 3, &eb), -EINVAL);
	printf("checked: 3 identical points -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "distinct"));
	delaunay_free(&d);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_random_vs_qhull),
		cmocka_unit_test(test_grid_cocircular),
		cmocka_unit_test(test_circle_points),
		cmocka_unit_test(test_duplicates),
		cmocka_unit_test(test_collinear),
		cmocka_unit_test(test_bad_input),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
