/* test_emu_scene.c - the emulated camera's model: lens rays, the target
 * cylinders' analytic appearance, slit rendering integrated over exposure
 * and footprint, and a textured mesh seen through the BVH. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "board/emu/emu_scene.h"

static const struct emu_optics optics = { .focal_mm = 4, .pixel_pitch_um = 6, .width = 64,
	.height = 48, .height_mm = 1200, .radius_mm = 500 };

static void test_rays(void **state)
{
	double o[3], d[3];

	(void)state;
	/* the centre of the sensor looks at the axis */
	emu_optics_ray(&optics, 90, 32, 24, o, d);
	assert_float_equal(o[0], 0, 1e-9);
	assert_float_equal(o[1], 500, 1e-9);
	assert_float_equal(d[0], 0, 1e-12);
	assert_float_equal(d[1], -1, 1e-12);
	/* the top edge of the sensor reaches 1200 + 24 px * 6 um / 4 mm * 500 mm at the axis */
	emu_optics_ray(&optics, 0, 32, 0, o, d);
	double t = -o[0] / d[0], z = o[2] + t * d[2];
	assert_float_equal(z, 1200 + 24 * 0.006 / 4 * 500, 1e-6);
	printf("checked: centre ray meets the axis, top row at %.2f mm on the axis\n", z);
}

static double fixed_angle(void *ctx, int64_t t)
{
	(void)t;
	return *(double *)ctx;
}

struct sweep {
	double a0, a1;
	int64_t t0, t1;
};

static double sweep_angle(void *ctx, int64_t t)
{
	struct sweep *s = ctx;

	return s->a0 + (s->a1 - s->a0) * (double)(t - s->t0) / (double)(s->t1 - s->t0);
}

static void test_target_render_matches_expected(void **state)
{
	struct emu_subject *s = emu_subject_target_new(EMU_TARGET_STRIPES, 120, 0, 3000);
	struct emu_render_opts ro = { .slit_x = 31, .slit_width = 2, .n_sub = 3, .n_time = 4 };
	uint8_t *rgb = calloc(64 * 48 * 3, 1);
	struct image exp = { 0 };
	int maxd = 0;

	(void)state;
	assert_non_null(s);
	/* the centre ray at arm angle 37 sees the cylinder's colour at 37 deg */
	double o[3], d[3];
	float c[3], a[3];
	emu_optics_ray(&optics, 37, 32, 24, o, d);
	assert_true(emu_subject_shade(s, o, d, c));
	assert_true(emu_target_color(s, 37, 1200, a));
	for (int q = 0; q < 3; q++)
		assert_float_equal(c[q], a[q], 1e-5);

	/* a frame exposed while the arm turns from 36.9 to 37.1 deg equals the
	 * analytic column at 37 deg with 0.2 deg of blur */
	struct sweep sw = { 36.9, 37.1, 1000000, 2000000 };
	emu_render_slit(s, &optics, &ro, rgb, sweep_angle, &sw, sw.t0, sw.t1);
	assert_int_equal(emu_expected_texture(s, &optics, &ro, 1, 37 - 0.5, 1.0, 0.2, &exp), 0);
	for (int y = 0; y < 48; y++)
		for (int q = 0; q < 3; q++) {
			int avg = (rgb[(y * 64 + 31) * 3 + q] + rgb[(y * 64 + 32) * 3 + q] + 1) / 2;
			int dd = abs(avg - exp.pixels[y * 3 + q]);
			maxd = dd > maxd ? dd : maxd;
		}
	assert_true(maxd <= 1);
	/* columns outside the slit stay black */
	assert_int_equal(rgb[(10 * 64 + 5) * 3], 0);

	/* the footprint integrates: the 11-cycle grating loses contrast with a
	 * wide slit, as a real pixel does */
	double ang = 0;
	struct emu_render_opts wide = { .slit_x = 0, .slit_width = 64, .n_sub = 2, .n_time = 1 };
	emu_render_slit(s, &optics, &wide, rgb, fixed_angle, &ang, 0, 1);
	image_free(&exp);
	assert_int_equal(emu_expected_texture(s, &optics, &wide, 1, -0.5, 1.0, 0, &exp), 0);
	float pt[3];
	emu_target_color(s, 0, 1200, pt);
	int mean_b = exp.pixels[24 * 3 + 2];
	assert_true(abs(mean_b - 128) < abs((int)emu_encode(pt[2]) - 128));

	/* cost of one 240-row, 2-column slit frame with 2x2 footprint, 2 times */
	struct emu_optics big = optics;
	big.width = 320;
	big.height = 240;
	uint8_t *frame = calloc(320 * 240 * 3, 1);
	struct emu_render_opts def = { .slit_x = 159, .slit_width = 2, .n_sub = 2, .n_time = 2 };
	struct timespec t0, t1;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	for (int i = 0; i < 20; i++)
		emu_render_slit(s, &big, &def, frame, fixed_angle, &ang, 0, 1000);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	double us = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / 20e3;
	printf("checked: centre ray colour = analytic colour; swept frame = expected column with "
	       "0.2 deg blur within %d LSB (<= 1); wide footprint lowers the fine grating's "
	       "contrast; %.0f us per 320x240 frame slit render\n", maxd, us);
	free(frame);
	free(rgb);
	image_free(&exp);
	emu_subject_free(s);
}

static void test_mesh_subject(void **state)
{
	char obj[] = "/tmp/test_emu_scene_XXXXXX.obj", tex[] = "/tmp/test_emu_scene_XXXXXX.ppm";
	int fo = mkstemps(obj, 4), ft = mkstemps(tex, 4);
	struct image img = { 0 };
	struct errbuf eb = { "" };

	(void)state;
	assert_true(fo >= 0 && ft >= 0);
	close(ft);
	/* a 20 cm square facing +Z (model units cm), left half red, right half blue */
	const char *text = "v -10 -10 0\nv 10 -10 0\nv 10 10 0\nv -10 10 0\n"
			   "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
	assert_true(write(fo, text, strlen(text)) == (ssize_t)strlen(text));
	close(fo);
	assert_int_equal(image_alloc(&img, 20, 1, 3), 0);
	for (int x = 0; x < 20; x++)
		img.pixels[x * 3 + (x < 10 ? 0 : 2)] = 255;
	assert_int_equal(image_write_pnm(tex, &img, NULL), 0);
	image_free(&img);

	struct emu_subject *s = emu_subject_mesh_new(obj, tex, 1200, &eb);
	if (!s)
		fprintf(stderr, "%s\n", eb.msg);
	assert_non_null(s);
	double o[3], d[3];
	float c[3];
	/* at arm angle 0 the camera faces the square's front; image x runs
	 * along +y, which is the model's +X (the right half, blue) */
	emu_optics_ray(&optics, 0, 32 + 8, 24, o, d);
	assert_true(emu_subject_shade(s, o, d, c));
	assert_true(c[2] > 0.9f && c[0] < 0.1f);
	emu_optics_ray(&optics, 0, 32 - 8, 24, o, d);
	assert_true(emu_subject_shade(s, o, d, c));
	assert_true(c[0] > 0.9f && c[2] < 0.1f);
	/* above the square (it spans 1100..1300 mm): nothing */
	double o2[3] = { 500, 0, 1350 }, d2[3] = { -1, 0, 0 };
	assert_false(emu_subject_shade(s, o2, d2, c));
	/* the hit distance: the square stands on the axis, 500 mm from the camera */
	double t = 0;
	emu_optics_ray(&optics, 0, 32, 24, o, d);
	assert_true(emu_subject_hit(s, o, d, &t));
	assert_float_equal(t, 500, 1e-6);
	double t_centre = t;
	assert_false(emu_subject_hit(s, o2, d2, &t));
	struct emu_subject *cyl = emu_subject_target_new(EMU_TARGET_GREY, 100, 0, 3000);
	assert_non_null(cyl);
	assert_false(emu_subject_hit(cyl, o, d, &t));
	emu_subject_free(cyl);
	printf("checked: emu_subject_hit: the square at %.6f mm (500 +- 1e-6) on the centre ray, no hit "
	       "above it, false for a target cylinder (not a mesh)\n", t_centre);
	emu_subject_free(s);
	assert_null(emu_subject_mesh_new("/nonexistent.obj", tex, 1200, &eb));
	assert_true(strstr(eb.msg, "nonexistent") != NULL);
	printf("checked: OBJ quad through the BVH: right half blue, left half red, miss above; "
	       "a missing mesh is named: %s\n", eb.msg);
	unlink(obj);
	unlink(tex);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_rays),
		cmocka_unit_test(test_target_render_matches_expected),
		cmocka_unit_test(test_mesh_subject),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
