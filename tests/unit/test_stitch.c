/* test_stitch.c - the stitcher against synthetic scans of an analytic
 * texture: jittered frame times, speed ripple, dropped frames, wrap, 180 deg,
 * negative direction, mirrored camera, line sensor, and its error paths. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "firmware/stitch.h"

/* The subject: smooth, 360-periodic in angle (deg), rows in 0..1. */
static double pattern(int ch, double deg, double y)
{
	double a = deg * M_PI / 180.0;

	return 128 + 50 * sin(7 * a + 1.3 * ch) + 35 * cos(17 * a - 2 * ch) * cos(6 * M_PI * y) +
	       20 * sin(10 * M_PI * y + ch);
}

struct sim {
	uint32_t rows, frame_width, slit_x, slit_width, cpr;
	double range_deg, start_deg;
	double phi0;		/* arm angle when motion starts (deg) */
	double travel_deg;	/* how far the arm turns */
	int motion;		/* +1 steps count up, -1 down */
	int geom_dir;		/* the timeline geometry's direction */
	double speed_dps, fps, ripple, drop, jitter;
	int mirror;
	int ignore_ripple;	/* negative control: timeline of constant speed */
	int portable;		/* force the portable kernel */
	unsigned seed;
};

struct sim_result {
	struct image img;
	struct scan_meta meta;
	struct stitch_stats stats;
	uint32_t dropped_truth, captured_truth;
	double psnr, psnr_seam, wrap_ratio;
	int rc;
};

static double urand(unsigned *s)
{
	*s = *s * 1103515245u + 12345u;
	return ((*s >> 8) & 0xffffff) / 16777216.0;
}

#define RIPPLE_PERIOD_S 1.7
#define RIPPLE_PHASE 0.4

/* Travel (deg) after t seconds of motion at speed v with relative ripple A. */
static double travel_at(const struct sim *s, double t, int ripple)
{
	double A = ripple ? s->ripple : 0, w = 2 * M_PI / RIPPLE_PERIOD_S;

	if (t <= 0)
		return 0;
	return s->speed_dps * (t - A / w * (cos(w * t + RIPPLE_PHASE) - cos(RIPPLE_PHASE)));
}

/* Time at which the travel reaches d (Newton; travel is strictly increasing). */
static double time_of_travel(const struct sim *s, double d, int ripple)
{
	double t = d / s->speed_dps, A = ripple ? s->ripple : 0, w = 2 * M_PI / RIPPLE_PERIOD_S;

	for (int i = 0; i < 30; i++) {
		double f = travel_at(s, t, ripple) - d;
		double fp = s->speed_dps * (1 + A * sin(w * t + RIPPLE_PHASE));

		t -= f / fp;
		if (fabs(f) < 1e-12)
			break;
	}
	return t;
}

static void run_sim(const struct sim *s, struct sim_result *res)
{
	const uint32_t spr = 6400;
	const double step_deg = 360.0 / spr;
	struct stitch_config cfg = {
		.rows = s->rows, .frame_width = s->frame_width, .slit_x = s->slit_x,
		.slit_width = s->slit_width, .columns_per_rev = s->cpr,
		.start_deg = s->start_deg, .range_deg = s->range_deg,
		.geom = { .steps_per_rev = spr, .direction = s->geom_dir, .deg_at_step0 = s->phi0 },
		.focal_mm = 4, .pixel_pitch_um = 3, .radius_mm = 500, .height_mm = 1200,
		.mirror = s->mirror, .portable_kernel = s->portable,
	};
	double duration = time_of_travel(s, s->travel_deg, 1);
	uint32_t nframes = (uint32_t)((duration + 0.05) * s->fps) + 1;
	uint32_t nsteps = (uint32_t)(s->travel_deg / step_deg);
	/* The arm's sense of rotation in angle: motion direction x geometry. */
	double sense = s->motion * s->geom_dir;
	struct errbuf eb = { "" };
	struct timeline *tl;
	struct stitch *st;
	uint8_t *slit;
	unsigned seed = s->seed;
	double dpsc;

	memset(res, 0, sizeof(*res));
	cfg.max_slits = nframes;
	st = stitch_new(&cfg, &eb);
	assert_non_null(st);
	tl = timeline_new(nsteps + 2);
	assert_non_null(tl);
	for (uint32_t k = 0; k <= nsteps; k++)
		assert_int_equal(timeline_append(tl, s->motion * (int64_t)k,
			(int64_t)llround(time_of_travel(s, k * step_deg, !s->ignore_ripple) * 1e9)), 0);
	dpsc = (500.0 - 90.0) * 3e-3 / (4.0 * 90.0) * 180.0 / M_PI;
	slit = malloc((size_t)s->rows * s->slit_width * 3);
	for (uint32_t i = 0; i < nframes; i++) {
		/* Frames start 50 ms before motion: those are off the timeline. */
		double t = -0.05 + (i + s->jitter * (urand(&seed) - 0.5)) / s->fps;
		double arm = s->phi0 + sense * travel_at(s, t, 1);

		if (t > duration)
			break;
		if (urand(&seed) < s->drop) {
			res->dropped_truth++;
			continue;
		}
		for (uint32_t k = 0; k < s->slit_width; k++) {
			double d = s->slit_x + k + 0.5 - s->frame_width / 2.0;
			double deg = arm + (s->mirror ? -1 : 1) * d * dpsc;

			for (uint32_t r = 0; r < s->rows; r++)
				for (int ch = 0; ch < 3; ch++) {
					double v = pattern(ch, deg, (r + 0.5) / s->rows);

					slit[(r * s->slit_width + k) * 3 + ch] =
						(uint8_t)lround(v < 0 ? 0 : v > 255 ? 255 : v);
				}
		}
		assert_int_equal(stitch_add_slit(st, slit, s->slit_width * 3,
						 (int64_t)llround(t * 1e9), 1000 + i), 0);
		res->captured_truth++;
	}
	/* Dropped frames at the very end are invisible to sequence numbers. */
	res->rc = stitch_finish(st, tl, &res->img, &res->meta, &res->stats, &eb);
	if (res->rc)
		printf("stitch_finish: %s\n", eb.msg);
	free(slit);
	stitch_free(st);
	timeline_free(tl);
	if (res->rc)
		return;

	/* Compare with the analytic texture at every output pixel centre. */
	double se = 0, se_seam = 0;
	size_t n_seam = 0;
	uint32_t cols = (uint32_t)res->img.width;
	double seam_deg = s->phi0;	/* where the first revolution's samples meet */

	for (uint32_t r = 0; r < s->rows; r++)
		for (uint32_t c = 0; c < cols; c++) {
			double deg = scanmeta_column_deg(&res->meta, c);
			double dseam = fmod(fabs(deg - seam_deg), 360.0);

			for (int ch = 0; ch < 3; ch++) {
				double want = pattern(ch, deg, (r + 0.5) / s->rows);
				double e = res->img.pixels[((size_t)r * cols + c) * 3 + ch] - want;

				se += e * e;
				if (dseam < 3 || dseam > 357) {
					se_seam += e * e;
					n_seam++;
				}
			}
		}
	res->psnr = 10 * log10(255.0 * 255.0 / (se / ((double)s->rows * cols * 3)));
	res->psnr_seam = n_seam ? 10 * log10(255.0 * 255.0 / (se_seam / n_seam)) : INFINITY;

	/* Wrap: the step from the last column to the first against the
	 * analytic step there (both should be the texture's own gradient). */
	double got = 0, want = 0;

	for (uint32_t r = 0; r < s->rows; r++)
		for (int ch = 0; ch < 3; ch++) {
			const uint8_t *p = res->img.pixels + (size_t)r * cols * 3;

			got += fabs((double)p[ch] - p[(cols - 1) * 3 + ch]);
			want += fabs(pattern(ch, scanmeta_column_deg(&res->meta, 0), (r + 0.5) / s->rows) -
				     pattern(ch, scanmeta_column_deg(&res->meta, cols - 1), (r + 0.5) / s->rows));
		}
	res->wrap_ratio = got / (want + s->rows * 3 * 0.5);	/* + quantisation allowance */
}

static const struct sim base = {
	.rows = 96, .frame_width = 640, .slit_x = 319, .slit_width = 2, .cpr = 2048,
	.range_deg = 360, .start_deg = 0, .phi0 = 20, .travel_deg = 366, .motion = 1,
	.geom_dir = 1, .speed_dps = 30, .fps = 80, .ripple = 0.05, .drop = 0.01,
	.jitter = 0.2, .seed = 1,
};

static void report(const char *what, const struct sim_result *r)
{
	printf("checked: %s: PSNR %.1f dB >= 40 (seam +-3 deg: %.1f dB), wrap step ratio %.2f%s, "
	       "%u frames captured, %u dropped (truth %u), %u off the timeline, %u samples, "
	       "max gap %.3f deg, covered %.1f deg, %u columns clamped\n", what, r->psnr, r->psnr_seam,
	       r->wrap_ratio, r->meta.range_deg == 360 ? " <= 1.5" : " (no wrap)", r->stats.frames_captured, r->stats.frames_dropped, r->dropped_truth,
	       r->stats.slits_unplaced, r->stats.samples_used, r->stats.max_gap_deg,
	       r->stats.covered_deg, r->stats.columns_clamped);
}

static void test_360_overrun(void **state)
{
	struct sim_result r;

	(void)state;
	run_sim(&base, &r);
	assert_int_equal(r.rc, 0);
	report("360 deg, +5% ripple, 1% drops, jittered times, 6 deg overrun", &r);
	assert_true(r.psnr >= 40);
	assert_true(r.psnr_seam >= 40);
	assert_true(r.wrap_ratio <= 1.5);
	assert_int_equal(r.img.width, 2048);
	assert_int_equal(r.img.height, 96);
	assert_int_equal(r.meta.columns, 2048);
	assert_int_equal(r.meta.rows, 96);
	assert_true(fabs(r.meta.deg_per_column - 360.0 / 2048) < 1e-15);
	assert_true(r.meta.range_deg == 360 && r.meta.start_deg == 0);
	assert_int_equal(r.stats.frames_captured, r.captured_truth);
	assert_int_equal(r.meta.frames_captured, r.captured_truth);
	assert_true(r.stats.frames_dropped <= r.dropped_truth &&
		    r.stats.frames_dropped + 2 >= r.dropped_truth);
	assert_true(r.dropped_truth >= 3);
	assert_true(r.stats.slits_unplaced >= 3);	/* the 50 ms before motion */
	assert_true(r.meta.mm_per_row == 500 * 3e-3 / 4);
	assert_true(fabs(r.meta.row0_height_mm - (1200 + 48 * 0.375)) < 1e-9);
	image_free(&r.img);
}

static void test_360_no_overrun(void **state)
{
	struct sim s = base;
	struct sim_result r;

	(void)state;
	s.travel_deg = 359.6;	/* the wrap interpolates from the last to the first sample */
	s.seed = 2;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("360 deg ending 0.4 deg short of a revolution", &r);
	assert_true(r.psnr >= 40);
	assert_true(r.psnr_seam >= 35);
	assert_true(r.wrap_ratio <= 1.5);
	image_free(&r.img);
}

static void test_180(void **state)
{
	struct sim s = base;
	struct sim_result r;

	(void)state;
	s.range_deg = 180;
	s.start_deg = -90;
	s.phi0 = -92;
	s.travel_deg = 184;
	s.seed = 3;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("180 deg from -90", &r);
	assert_true(r.psnr >= 40);
	assert_int_equal(r.img.width, 1024);
	assert_true(r.meta.range_deg == 180 && r.meta.start_deg == -90);
	assert_int_equal(r.stats.columns_clamped, 0);
	image_free(&r.img);

	/* A 180 deg scan that falls 1 deg short: the edge columns clamp. */
	s.phi0 = -89;
	s.travel_deg = 178;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	assert_true(r.stats.columns_clamped >= 8 && r.stats.columns_clamped <= 16);
	printf("checked: 180 deg scan covering 178.x deg: %u edge columns clamped (expected ~11)\n",
	       r.stats.columns_clamped);
	image_free(&r.img);
}

static void test_negative_direction_and_mirror(void **state)
{
	struct sim s = base;
	struct sim_result r;

	(void)state;
	s.motion = -1;		/* steps count down: the arm turns to negative angles */
	s.phi0 = 200;
	s.seed = 4;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("360 deg, arm turning negative", &r);
	assert_true(r.psnr >= 40);
	assert_true(r.psnr_seam >= 40);
	image_free(&r.img);

	s.motion = 1;
	s.geom_dir = -1;	/* motor wired the other way: same arm motion */
	s.mirror = 1;
	s.seed = 5;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("360 deg, geometry direction -1, mirrored camera", &r);
	assert_true(r.psnr >= 40);
	image_free(&r.img);
}

static void test_line_sensor_and_wide_slit(void **state)
{
	struct sim s = base;
	struct sim_result r;

	(void)state;
	s.frame_width = 1;
	s.slit_x = 0;
	s.slit_width = 1;
	s.fps = 180;
	s.seed = 6;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("line sensor (1-column frames), 180 fps", &r);
	assert_true(r.psnr >= 40);
	image_free(&r.img);

	s = base;
	s.slit_x = 316;
	s.slit_width = 8;	/* slits overlap: columns interleave in angle */
	s.fps = 60;
	s.seed = 7;
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	report("8-column slits overlapping", &r);
	assert_true(r.psnr >= 40);
	image_free(&r.img);
}

/* The SIMD kernel this build must select; without one the comparison below
 * would set the portable loop against itself. */
#if defined(__x86_64__) || defined(__i386__)
#define SIMD_KERNEL "ssse3"
#elif defined(__aarch64__)
#define SIMD_KERNEL "neon"
#else
#error "test_stitch: no SIMD stitch kernel known for this CPU; name the one it selects"
#endif

/* The SIMD and portable kernels give the same bytes, where the SIMD path
 * applies (about one sample per column) and where it falls back (4 samples
 * per column). The SIMD run must really have used the SIMD kernel, and with
 * one sample per column for most of the bytes. */
static void test_kernels_agree(void **state)
{
	struct sim s = base;
	struct sim_result simd, port;

	(void)state;
	for (int k = 0; k < 2; k++) {
		s.cpr = k == 0 ? 2048 : 512;
		s.portable = 0;
		run_sim(&s, &simd);
		s.portable = 1;
		run_sim(&s, &port);
		assert_int_equal(simd.rc, 0);
		assert_int_equal(port.rc, 0);
		assert_string_equal(port.stats.kernel, "portable");
		assert_string_equal(simd.stats.kernel, SIMD_KERNEL);
		if (k == 0)
			assert_true(simd.stats.simd_share >= 0.9);
		assert_int_equal(simd.img.width, port.img.width);
		assert_memory_equal(simd.img.pixels, port.img.pixels,
				    (size_t)simd.img.width * simd.img.height * 3);
		assert_true(simd.psnr >= 40);
		printf("checked: %u columns: kernel %s (%.1f%% of bytes by SIMD) == portable, "
		       "byte for byte; PSNR %.1f dB\n", s.cpr, simd.stats.kernel,
		       100 * simd.stats.simd_share, simd.psnr);
		image_free(&simd.img);
		image_free(&port.img);
	}
}

static void test_negative_control(void **state)
{
	struct sim s = base;
	struct sim_result r;

	(void)state;
	s.ignore_ripple = 1;	/* the timeline lies: constant speed */
	run_sim(&s, &r);
	assert_int_equal(r.rc, 0);
	printf("checked: negative control: a timeline without the 5%% ripple (0.4 deg error) gives "
	       "PSNR %.1f dB < 40 (the metric sees angle errors)\n", r.psnr);
	assert_true(r.psnr < 40);
	image_free(&r.img);
}

static void test_errors(void **state)
{
	struct stitch_config cfg = {
		.rows = 4, .frame_width = 8, .slit_x = 3, .slit_width = 2, .columns_per_rev = 16,
		.range_deg = 360, .geom = { .steps_per_rev = 16, .direction = 1 },
		.focal_mm = 4, .pixel_pitch_um = 3, .radius_mm = 500, .max_slits = 3,
	};
	struct stitch_config bad;
	struct errbuf eb = { "" };
	struct image img = { 0 };
	struct timeline *tl = timeline_new(4);
	uint8_t px[4 * 6] = { 0 };
	struct stitch *st;

	(void)state;
#define BAD(field, value, text) do { \
		bad = cfg; bad.field = value; \
		assert_null(stitch_new(&bad, &eb)); \
		assert_int_equal(errno, EINVAL); \
		if (!strstr(eb.msg, text)) fail_msg("%s: \"%s\"", #field, eb.msg); \
	} while (0)
	BAD(rows, 0, "rows 0");
	BAD(slit_width, 0, "slit_width 0");
	BAD(slit_x, 7, "slit_x 7 + slit_width 2 exceed frame_width 8");
	BAD(columns_per_rev, 1, "columns_per_rev 1");
	BAD(range_deg, 90, "range_deg 90");
	BAD(start_deg, NAN, "start_deg");
	BAD(geom.steps_per_rev, 0, "geom.steps_per_rev");
	BAD(geom.direction, 0, "geom.direction 0");
	BAD(focal_mm, 0, "focal_mm 0");
	BAD(pixel_pitch_um, -1, "pixel_pitch_um -1");
	BAD(radius_mm, 50, "subject_radius_mm 90 not in (0, radius_mm 50)");
	BAD(max_slits, 1, "max_slits 1");
	BAD(max_slits, 100000000, "too large");
	bad = cfg;
	bad.range_deg = 180;
	bad.columns_per_rev = 15;
	assert_null(stitch_new(&bad, &eb));
	assert_non_null(strstr(eb.msg, "must be even"));

	st = stitch_new(&cfg, &eb);
	assert_non_null(st);
	assert_int_equal(stitch_finish(st, tl, &img, NULL, NULL, &eb), -ENODATA);
	assert_non_null(strstr(eb.msg, "0 slits captured"));
	assert_int_equal(stitch_add_slit(st, NULL, 6, 0, 0), -EINVAL);
	assert_int_equal(stitch_add_slit(st, px, 5, 0, 0), -EINVAL);
	for (int i = 0; i < 3; i++)
		assert_int_equal(stitch_add_slit(st, px, 6, i * 1000, (uint32_t)i), 0);
	assert_int_equal(stitch_add_slit(st, px, 6, 4000, 4), -ENOSPC);
	assert_int_equal(stitch_count(st), 3);
	/* No timeline points: nothing can be placed. */
	assert_int_equal(stitch_finish(st, tl, &img, NULL, NULL, &eb), -ENODATA);
	assert_non_null(strstr(eb.msg, "outside the motor timeline"));
	assert_null(img.pixels);
	/* The arm did not move. */
	timeline_append(tl, 5, 0);
	timeline_append(tl, 5, 10000);
	assert_int_equal(stitch_finish(st, tl, &img, NULL, NULL, &eb), -ENODATA);
	stitch_reset(st);
	assert_int_equal(stitch_count(st), 0);
	stitch_free(st);
	stitch_free(NULL);
	timeline_free(tl);
	printf("checked: 14 bad configurations refused naming the field; NULL/short-stride slits "
	       "-> EINVAL; 4th slit of 3 -> ENOSPC; no slits, empty timeline and a still arm -> "
	       "ENODATA\n");
}

/* The output image is reused when its size matches, and the sequence
 * counter wraps without counting a drop. */
static void test_reuse_and_sequence_wrap(void **state)
{
	struct stitch_config cfg = {
		.rows = 2, .frame_width = 1, .slit_x = 0, .slit_width = 1, .columns_per_rev = 8,
		.range_deg = 360, .geom = { .steps_per_rev = 8, .direction = 1 },
		.focal_mm = 4, .pixel_pitch_um = 3, .radius_mm = 500, .max_slits = 16,
	};
	struct errbuf eb = { "" };
	struct image img = { 0 };
	struct stitch_stats stats;
	struct timeline *tl = timeline_new(16);
	struct stitch *st = stitch_new(&cfg, &eb);
	uint8_t *first;

	(void)state;
	for (int k = 0; k <= 9; k++)
		timeline_append(tl, k, k * 1000);
	/* Slit k at step k, value 20 k (rows 0 and 1 differ by 1). */
	for (int k = 0; k <= 8; k++) {
		uint8_t px[6] = { (uint8_t)(20 * k), (uint8_t)(20 * k), (uint8_t)(20 * k),
				  (uint8_t)(20 * k + 1), (uint8_t)(20 * k + 1), (uint8_t)(20 * k + 1) };
		uint32_t seq = UINT32_MAX - 3 + (uint32_t)k + (k >= 6 ? 1 : 0);	/* one drop */

		assert_int_equal(stitch_add_slit(st, px, 3, k * 1000, seq), 0);
	}
	assert_int_equal(stitch_finish(st, tl, &img, NULL, &stats, &eb), 0);
	assert_int_equal(stats.frames_dropped, 1);
	first = img.pixels;
	/* Column c at (c + 0.5) * 45 deg = step c + 0.5: halfway between slits c and c + 1. */
	for (int c = 0; c < 8; c++) {
		assert_int_equal(img.pixels[c * 3], 20 * c + 10);
		assert_int_equal(img.pixels[(8 + c) * 3 + 2], 20 * c + 11);
	}
	assert_int_equal(stitch_finish(st, tl, &img, NULL, &stats, &eb), 0);
	assert_ptr_equal(img.pixels, first);
	image_free(&img);
	stitch_free(st);
	timeline_free(tl);
	printf("checked: exact midpoints 10, 30, ..., 150 on an 8-column grid; sequence wrap at "
	       "2^32 with one gap counts 1 drop; the output buffer is reused\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_360_overrun),
		cmocka_unit_test(test_360_no_overrun),
		cmocka_unit_test(test_180),
		cmocka_unit_test(test_negative_direction_and_mirror),
		cmocka_unit_test(test_line_sensor_and_wide_slit),
		cmocka_unit_test(test_kernels_agree),
		cmocka_unit_test(test_negative_control),
		cmocka_unit_test(test_errors),
		cmocka_unit_test(test_reuse_and_sequence_wrap),
	};
	return cmocka_run_group_tests_name("stitch", tests, NULL, NULL);
}
