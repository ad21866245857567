/* test_predicates.c - orientation and incircle signs against exact integer
 * arithmetic on inputs where plain double evaluation fails. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <cmocka.h>

#include "host/geom/predicates.h"

typedef __int128 i128;

static int sgn128(i128 v)
{
	return (v > 0) - (v < 0);
}

static int sgnd(double v)
{
	return (v > 0) - (v < 0);
}

/* Points 0.5 + i*2^-53 near the line y = x: the classic failure case. */
static void test_orient_near_collinear(void **state)
{
	const double eps = 0x1p-53;
	double q[2] = {12, 12}, r[2] = {24, 24};
	int wrong = 0, naive_wrong = 0, n = 0;

	(void)state;
	for (int i = 0; i < 64; i++)
		for (int j = 0; j < 64; j++) {
			double p[2] = {0.5 + i * eps, 0.5 + j * eps};
			/* exact: scale by 2^54 to integers */
			i128 px = (i128)(p[0] * 0x1p54), py = (i128)(p[1] * 0x1p54);
			i128 qx = (i128)(q[0] * 0x1p54), qy = (i128)(q[1] * 0x1p54);
			i128 rx = (i128)(r[0] * 0x1p54), ry = (i128)(r[1] * 0x1p54);
			i128 det = (px - rx) * (qy - ry) - (py - ry) * (qx - rx);
			double naive = (p[0] - r[0]) * (q[1] - r[1]) -
				       (p[1] - r[1]) * (q[0] - r[0]);

			wrong += sgnd(pred_orient2d(p, q, r)) != sgn128(det);
			naive_wrong += sgnd(naive) != sgn128(det);
			n++;
		}
	printf("checked: orient2d on %d near-collinear triples: %d wrong (naive double: %d wrong), %lu exact fallbacks\n",
	       n, wrong, naive_wrong, pred_exact_calls());
	assert_int_equal(wrong, 0);
	assert_true(naive_wrong > 0);	/* the set really is hard */
}

/* Near-cocircular points with coordinates k * 2^-20 (k < 2^31): exact in
 * 128-bit integers, rounded in double. */
static void test_incircle_near_cocircular(void **state)
{
	int wrong = 0, naive_wrong = 0, zero = 0, n = 0;
	unsigned seed = 12345;

	(void)state;
	for (int trial = 0; trial < 20000; trial++) {
		double pts[4][2];
		int64_t k[4][2];
		double cx = 1000.0 + (rand_r(&seed) % 1000), cy = 700.0,
		       rad = 300.0 + rand_r(&seed) % 100;

		for (int i = 0; i < 4; i++) {
			double a = (rand_r(&seed) % 100000) * 2 * M_PI / 100000;
			for (int c = 0; c < 2; c++) {
				double v = c ? cy + rad * sin(a) : cx + rad * cos(a);
				k[i][c] = (int64_t)llround(v * 0x1p20);
				pts[i][c] = k[i][c] * 0x1p-20;
			}
		}
		{
			i128 adx = k[0][0] - k[3][0], ady = k[0][1] - k[3][1];
			i128 bdx = k[1][0] - k[3][0], bdy = k[1][1] - k[3][1];
			i128 cdx = k[2][0] - k[3][0], cdy = k[2][1] - k[3][1];
			/* lift terms < 2^62, cross terms < 2^62: split the products
			 * to stay within 127 bits */
			i128 al = adx * adx + ady * ady, bl = bdx * bdx + bdy * bdy,
			     cl = cdx * cdx + cdy * cdy;
			i128 bc = bdx * cdy - cdx * bdy, ca = cdx * ady - adx * cdy,
			     ab = adx * bdy - bdx * ady;
			/* |al| < 2^62 and |bc| < 2^63: each product < 2^125 */
			i128 det = al * bc + bl * ca + cl * ab;
			double adxd = pts[0][0] - pts[3][0], adyd = pts[0][1] - pts[3][1];
			double bdxd = pts[1][0] - pts[3][0], bdyd = pts[1][1] - pts[3][1];
			double cdxd = pts[2][0] - pts[3][0], cdyd = pts[2][1] - pts[3][1];
			double naive = (adxd * adxd + adyd * adyd) * (bdxd * cdyd - cdxd * bdyd) +
				       (bdxd * bdxd + bdyd * bdyd) * (cdxd * adyd - adxd * cdyd) +
				       (cdxd * cdxd + cdyd * cdyd) * (adxd * bdyd - bdxd * adyd);
			int s = sgn128(det);

			wrong += sgnd(pred_incircle(pts[0], pts[1], pts[2], pts[3])) != s;
			naive_wrong += sgnd(naive) != s;
			zero += s == 0;
			n++;
		}
	}
	/* integer points of the circle x^2 + y^2 = 25^2 far from the origin,
	 * moved by a few units of 2^-20: near-zero determinants */
	{
		static const int cp[8][2] = {{7, 24}, {15, 20}, {20, 15}, {24, 7},
					     {-7, 24}, {-20, -15}, {25, 0}, {0, -25}};
		for (int trial = 0; trial < 20000; trial++) {
			int64_t k[4][2];
			double pts[4][2];
			for (int i = 0; i < 4; i++) {
				const int *q = cp[(trial / (1 + i * 3) + i * 2) % 8];
				for (int c = 0; c < 2; c++) {
					k[i][c] = ((int64_t)(1 << 27) + q[c]) * (1 << 20) +
						  (int64_t)(rand_r(&seed) % 5) - 2;
					pts[i][c] = k[i][c] * 0x1p-20;
				}
			}
			i128 adx = k[0][0] - k[3][0], ady = k[0][1] - k[3][1];
			i128 bdx = k[1][0] - k[3][0], bdy = k[1][1] - k[3][1];
			i128 cdx = k[2][0] - k[3][0], cdy = k[2][1] - k[3][1];
			i128 det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) +
				   (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy) +
				   (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
			double ax = pts[0][0] - pts[3][0], ay = pts[0][1] - pts[3][1];
			double bx = pts[1][0] - pts[3][0], by = pts[1][1] - pts[3][1];
			double cx = pts[2][0] - pts[3][0], cy = pts[2][1] - pts[3][1];
			double naive = (ax * ax + ay * ay) * (bx * cy - cx * by) +
				       (bx * bx + by * by) * (cx * ay - ax * cy) +
				       (cx * cx + cy * cy) * (ax * by - bx * ay);
			int s = sgn128(det);

			wrong += sgnd(pred_incircle(pts[0], pts[1], pts[2], pts[3])) != s;
			naive_wrong += sgnd(naive) != s;
			zero += s == 0;
			n++;
		}
	}
	printf("checked: incircle on %d near-cocircular quadruples: %d wrong (naive double: %d wrong, %d exactly cocircular)\n",
	       n, wrong, naive_wrong, zero);
	assert_int_equal(wrong, 0);
	assert_true(naive_wrong > 0 && zero > 0);
}

/* Exactly cocircular and collinear integer configurations give exact 0. */
static void test_exact_zero(void **state)
{
	double big = 0x1p40;
	double a[2] = {big + 3, 4}, b[2] = {big - 4, 3}, c[2] = {big + 0, -5},
	       d[2] = {big + 5, 0}, e[2] = {big + 1, 1};
	double l1[2] = {big, big}, l2[2] = {big + 1, big + 1}, l3[2] = {-big, -big};

	(void)state;
	assert_true(pred_incircle(a, b, c, d) == 0);
	assert_true(pred_incircle(a, b, c, e) * pred_orient2d(a, b, c) > 0);
	assert_true(pred_orient2d(l1, l2, l3) == 0);
	assert_true(pred_orient2d(a, b, c) != 0);
	printf("checked: cocircular (3,4),(-4,3),(0,-5),(5,0) at x+2^40 -> incircle 0; inside point > 0; collinear -> orient 0\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_orient_near_collinear),
		cmocka_unit_test(test_incircle_near_cocircular),
		cmocka_unit_test(test_exact_zero),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
