/* test_project.c - cylinder mapping conventions, alignment recovery, the
 * perspective (DLT) fit, rays, and bad input. */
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

#include "host/geom/project.h"

static void meta360(struct scan_meta *m)
{
	memset(m, 0, sizeof(*m));
	m->columns = 3600;
	m->rows = 1000;
	m->range_deg = 360;
	m->start_deg = 30;	/* the image's cut is not at the back */
	m->deg_per_column = 0.1;
	m->row0_height_mm = 1500;
	m->mm_per_row = 0.5;
	m->camera.height_mm = 1250;
}

static void test_cylinder_conventions(void **state)
{
	struct scan_meta meta;
	struct project p;
	float front[3] = {0, 0, 10}, left[3] = {10, 0, 0}, up[3] = {0, 2, 10};
	double q[2], a[2];

	(void)state;
	meta360(&meta);
	assert_int_equal(project_cylinder_init(&p, &meta, 10.0, NULL), 0);
	project_point(&p, front, q);
	/* angle 0 lies at (0 - 30) / 0.1 = -300 columns: unwrapped */
	assert_true(fabs(q[0] - (-300.0)) < 1e-9);
	assert_true(fabs(project_wrap_x(&p, q[0]) - 3300.0) < 1e-9);
	/* the centre of column c is at angle start + (c + 0.5) * dpc */
	{
		/* a point at the angle of column 3300's centre (30 + 3300.5 * 0.1
		 * = 360.05 deg) lands at x = 3300.5 */
		double ang = (meta.start_deg + 3300.5 * meta.deg_per_column) * M_PI / 180;
		float pc[3] = {(float)(10 * sin(ang)), 0, (float)(10 * cos(ang))};
		double qc[2];
		project_point(&p, pc, qc);
		assert_true(fabs(project_wrap_x(&p, qc[0]) - 3300.5) < 1e-4);
	}
	assert_true(fabs(q[1] - (1500 - 1250) / 0.5) < 1e-9);
	project_point(&p, left, a);	/* +X: subject's left, +90 deg */
	assert_true(fabs((a[0] - q[0]) * 0.1 - 90.0) < 1e-4);
	project_point(&p, up, a);	/* 2 units = 20 mm higher = 40 rows up */
	assert_true(fabs(q[1] - a[1] - 40.0) < 1e-9);
	printf("checked: front -> x %.3f (wrapped %.3f), +X -> +90 deg, +20 mm -> -40 rows, y %.3f\n",
	       q[0], project_wrap_x(&p, q[0]), q[1]);
	assert_true(fabs(project_unwrap_near(&p, 3300, -290) - (-300)) < 1e-9);
}

static void test_cylinder_align(void **state)
{
	struct scan_meta meta;
	struct project truth, p;
	float pos[3 * 20];
	uint32_t verts[20];
	double px[40];
	unsigned seed = 3;
	struct errbuf eb = {""};

	(void)state;
	meta360(&meta);
	assert_int_equal(project_cylinder_init(&truth, &meta, 1.0, NULL), 0);
	truth.yaw_deg = 7.5;
	truth.height_scale = 1.08;
	truth.height0_mm = 1190;
	truth.xc = (truth.yaw_deg - truth.start_deg) / truth.deg_per_column;
	for (int i = 0; i < 20; i++) {
		for (int k = 0; k < 3; k++)
			pos[3 * i + k] = (float)((rand_r(&seed) % 2000) / 10.0 - 100.0);
		pos[3 * i + 2] += 150;	/* in front */
		verts[i] = i;
		project_point(&truth, pos + 3 * i, px + 2 * i);
		px[2 * i] = project_wrap_x(&truth, px[2 * i]);
	}
	assert_int_equal(project_cylinder_init(&p, &meta, 1.0, NULL), 0);
	assert_int_equal(project_cylinder_align(&p, pos, verts, px, 20, &eb), 0);
	printf("checked: alignment recovered yaw %.9f (7.5), scale %.9f (1.08), height0 %.6f (1190)\n",
	       p.yaw_deg, p.height_scale, p.height0_mm);
	assert_true(fabs(p.yaw_deg - 7.5) < 1e-6);
	assert_true(fabs(p.height_scale - 1.08) < 1e-6);
	assert_true(fabs(p.height0_mm - 1190) < 1e-4);
	assert_int_equal(project_cylinder_align(&p, pos, verts, px, 2, &eb), -EINVAL);
	printf("checked: 2 correspondences -> \"%s\"\n", eb.msg);
	for (int i = 0; i < 5; i++)
		pos[3 * i + 1] = 5;
	assert_int_equal(project_cylinder_align(&p, pos, verts, px, 5, &eb), -EDOM);
	printf("checked: all at one height -> \"%s\"\n", eb.msg);
}

static void test_perspective(void **state)
{
	/* K [R | t]: f = 1200 px, centre (640, 480), rotated 10 deg about Y,
	 * camera 600 units in front */
	double c = cos(0.1745), s = sin(0.1745), P[12];
	double K[9] = {1200, 0, 640, 0, 1200, 480, 0, 0, 1};
	double Rt[12] = {c, 0, s, 5, 0, 1, 0, -3, -s, 0, c, 600};
	struct project p;
	float pos[3 * 40];
	uint32_t verts[40];
	double px[80], maxe = 0;
	unsigned seed = 11;
	struct errbuf eb = {""};

	(void)state;
	/* looking along -Z at a face at +Z: flip x and z of the camera */
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 4; j++) {
			double t = 0;
			for (int k = 0; k < 3; k++)
				t += K[3 * i + k] * Rt[4 * k + j];
			P[4 * i + j] = t;
		}
	for (int i = 0; i < 40; i++) {
		double w;
		for (int k = 0; k < 3; k++)
			pos[3 * i + k] = (float)((rand_r(&seed) % 2000) / 10.0 - 100.0);
		verts[i] = i;
		w = P[8] * pos[3 * i] + P[9] * pos[3 * i + 1] + P[10] * pos[3 * i + 2] + P[11];
		px[2 * i] = (P[0] * pos[3 * i] + P[1] * pos[3 * i + 1] + P[2] * pos[3 * i + 2] + P[3]) / w;
		px[2 * i + 1] = (P[4] * pos[3 * i] + P[5] * pos[3 * i + 1] + P[6] * pos[3 * i + 2] + P[7]) / w;
	}
	assert_int_equal(project_perspective_fit(&p, 1280, 960, pos, verts, px, 40, &eb), 0);
	for (int i = 0; i < 40; i++) {
		double q[2];
		project_point(&p, pos + 3 * i, q);
		maxe = fmax(maxe, hypot(q[0] - px[2 * i], q[1] - px[2 * i + 1]));
	}
	printf("checked: DLT from 40 exact correspondences: max reprojection error %.3g px\n", maxe);
	assert_true(maxe < 1e-5);
	{
		double o[3], d[3], q[2], len = 250;
		float pt[3];
		assert_int_equal(project_ray(&p, px, o, d), 0);
		for (int k = 0; k < 3; k++)
			pt[k] = (float)(o[k] + len * d[k]);
		project_point(&p, pt, q);
		printf("checked: a point on the ray of pixel (%.2f, %.2f) projects to (%.2f, %.2f)\n",
		       px[0], px[1], q[0], q[1]);
		assert_true(hypot(q[0] - px[0], q[1] - px[1]) < 1e-3);
	}
	assert_int_equal(project_perspective_fit(&p, 1280, 960, pos, verts, px, 5, &eb), -EINVAL);
	printf("checked: 5 correspondences -> \"%s\"\n", eb.msg);
	for (int i = 0; i < 40; i++)
		pos[3 * i + 2] = 3;	/* coplanar */
	assert_int_equal(project_perspective_fit(&p, 1280, 960, pos, verts, px, 40, &eb), -EDOM);
	printf("checked: coplanar model points -> \"%s\"\n", eb.msg);
	px[7] = NAN;
	assert_int_equal(project_perspective_fit(&p, 1280, 960, pos, verts, px, 40, &eb), -EINVAL);
	printf("checked: NaN -> \"%s\"\n", eb.msg);
}

static void test_cylinder_ray(void **state)
{
	struct scan_meta meta;
	struct project p;
	double px[2] = {1234.5, 321.25}, o[3], d[3], q[2];
	float pt[3];

	(void)state;
	meta360(&meta);
	assert_int_equal(project_cylinder_init(&p, &meta, 10.0, NULL), 0);
	p.yaw_deg = 3;
	p.xc = (p.yaw_deg - p.start_deg) / p.deg_per_column;
	assert_int_equal(project_ray(&p, px, o, d), 0);
	for (int k = 0; k < 3; k++)
		pt[k] = (float)(o[k] + 12.0 * d[k]);
	project_point(&p, pt, q);
	q[0] = project_wrap_x(&p, q[0]);
	printf("checked: cylinder ray of (%.2f, %.2f) reprojects to (%.4f, %.4f)\n", px[0], px[1], q[0], q[1]);
	assert_true(fabs(q[0] - px[0]) < 1e-3 && fabs(q[1] - px[1]) < 1e-3);
}

/* The projection's polynomial atan2 against libm over all quadrants, the
 * axes, octant borders and signed zeros; its error in pixels at the widest
 * scan we expect (16384 columns per turn). */
static void test_atan2(void **state)
{
	double maxerr = 0, px_per_rad = 16384 / (2 * M_PI);
	uint32_t n = 0, special = 0;
	const double sp[][2] = {{0, 1}, {0, -1}, {-0.0, -1}, {1, 0}, {-1, 0}, {0, 0},
				{-0.0, 0}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}, {1e-300, 1},
				{1, 1e-300}, {3e38, 2e38}};

	(void)state;
	for (uint32_t i = 0; i < 2000000; i++) {
		double a = 2 * M_PI * i / 2000000 - M_PI, r = 0.1 + 100.0 * (i % 7);
		double y = r * sin(a), x = r * cos(a);

		maxerr = fmax(maxerr, fabs(project_atan2(y, x) - atan2(y, x)));
		n++;
	}
	for (size_t i = 0; i < sizeof(sp) / sizeof(sp[0]); i++) {
		double e = fabs(project_atan2(sp[i][0], sp[i][1]) - atan2(sp[i][0], sp[i][1]));

		maxerr = fmax(maxerr, e);
		special += signbit(project_atan2(sp[i][0], sp[i][1])) ==
			   signbit(atan2(sp[i][0], sp[i][1]));
	}
	printf("checked: project_atan2 vs atan2 on %u angles + %u special cases: max err %.3g rad (%.3g px at 16384 columns) <= 1.1e-9 rad; %u/%zu signs agree\n",
	       n, (uint32_t)(sizeof(sp) / sizeof(sp[0])), maxerr, maxerr * px_per_rad, special,
	       sizeof(sp) / sizeof(sp[0]));
	assert_true(maxerr <= 1.1e-9);
	assert_true(maxerr * px_per_rad < 1e-3);
	assert_int_equal(special, sizeof(sp) / sizeof(sp[0]));
}

/* project_wrap_x's one-turn shortcut gives bit for bit what the fmod
 * formula gives, over several turns either way and at the borders. */
static void test_wrap_exact(void **state)
{
	struct project p;
	uint32_t n = 0, same = 0;

	(void)state;
	memset(&p, 0, sizeof(p));
	p.width = 4096;
	p.wraps = 1;
	for (int i = -400000; i <= 400000; i++) {
		double x = i * (3.0 * 4096 / 400000) + (i % 13) * 1e-7, r;
		double xs[3] = {x, nextafter(-4096.0, 0), nextafter(8192.0, 0)};

		for (int k = 0; k < (i == 0 ? 3 : 1); k++) {
			r = fmod(xs[k], 4096.0);
			if (r < 0)
				r += 4096.0;
			if (r >= 4096.0)
				r -= 4096.0;
			if (xs[k] >= 0 && xs[k] < 4096.0)
				r = xs[k];
			same += memcmp(&r, &(double){project_wrap_x(&p, xs[k])}, sizeof(r)) == 0;
			n++;
		}
	}
	printf("checked: project_wrap_x bit-identical to the fmod formula for %u/%u x in [-3, 3] turns\n",
	       same, n);
	assert_int_equal(same, n);
}

static void test_bad_meta(void **state)
{
	struct scan_meta meta;
	struct project p;
	struct errbuf eb = {""};

	(void)state;
	meta360(&meta);
	meta.deg_per_column = NAN;
	assert_int_equal(project_cylinder_init(&p, &meta, 1, &eb), -EINVAL);
	printf("checked: NaN deg_per_column -> \"%s\"\n", eb.msg);
	meta360(&meta);
	meta.columns = 4000;
	assert_int_equal(project_cylinder_init(&p, &meta, 1, &eb), -EINVAL);
	printf("checked: 4000 x 0.1 deg -> \"%s\"\n", eb.msg);
	meta360(&meta);
	meta.range_deg = 180;
	meta.columns = 1800;
	assert_int_equal(project_cylinder_init(&p, &meta, 1, &eb), 0);
	assert_int_equal(p.wraps, 0);
	assert_true(project_wrap_x(&p, -5.0) == -5.0);
	printf("checked: 180 deg scan does not wrap\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_cylinder_conventions),
		cmocka_unit_test(test_cylinder_align),
		cmocka_unit_test(test_perspective),
		cmocka_unit_test(test_cylinder_ray),
		cmocka_unit_test(test_atan2),
		cmocka_unit_test(test_wrap_exact),
		cmocka_unit_test(test_bad_meta),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
