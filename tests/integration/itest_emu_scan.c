/* itest_emu_scan.c - full 360-degree scans of the calibration cylinders by
 * the real daemon on the emulated station: the stored texture must match
 * the analytic one (PSNR >= 35 dB, column error <= 0.5 px RMS), also with
 * +-5 % speed ripple and 1 % frame drops. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "board/emu/emu_scene.h"
#include "tests/support/emu_compare.h"
#include "tests/support/emu_run.h"

#define TARGET_RADIUS_MM 120.0

static void scan_and_compare(const char *target, bool faults)
{
	const char *args_clean[] = { "--target", target, "--button-at", "1.0", "--max-speed", "60",
				     NULL };
	const char *args_faults[] = { "--target", target, "--button-at", "1.0", "--max-speed", "60",
				      "--ripple", "5",
				      "--drop-rate", "0.01", "--seed", "7", NULL };
	char prog[512], names[4][64];
	struct emu_run r;
	struct scan_meta m;
	struct image tex = { 0 }, exp = { 0 };

	if (!emu_run_program("scanstationd", prog, sizeof(prog)) ||
	    !emu_run_program("scanstation-emu", prog, sizeof(prog))) {
		/* programs of this tree: not built is a failure, not a skip */
		fail_msg("scanstationd or scanstation-emu not built in $BUILDDIR");
	}
	assert_int_equal(emu_run_start(&r, NULL, faults ? args_faults : args_clean), 0);
	bool stored = emu_run_wait_log(&r, "state: stitching -> done", 60);
	char *log = emu_read_text(r.log);
	emu_run_stop(&r);
	if (!stored)
		fprintf(stderr, "daemon log:\n%s\n", log ? log : "(none)");
	free(log);
	assert_true(stored);
	assert_int_equal(emu_list_scans(r.store, names, 4), 1);
	assert_int_equal(emu_load_scan(r.store, names[0], &m, &tex), 0);

	struct emu_subject *s = emu_subject_target_new(
		!strcmp(target, "stripes") ? EMU_TARGET_STRIPES : EMU_TARGET_CHECKER,
		TARGET_RADIUS_MM, 0, 3000);
	assert_non_null(s);
	/* the cylinder spans the whole view: its analytic colour does not
	 * depend on where the emulator cut it off above and below */
	struct emu_optics o = { .focal_mm = m.camera.focal_mm, .pixel_pitch_um = m.camera.pixel_pitch_um,
		.width = m.camera.frame_width, .height = m.camera.frame_height,
		.height_mm = m.camera.height_mm, .radius_mm = m.camera.radius_mm };
	struct emu_render_opts ro = { .slit_x = m.camera.slit_x, .slit_width = m.camera.slit_width,
		.n_sub = 4, .n_time = 4 };
	double blur = m.motor.max_speed_dps * m.camera.exposure_us * 1e-6;
	assert_int_equal(emu_expected_texture(s, &o, &ro, m.columns, m.start_deg, m.deg_per_column,
					      blur, &exp), 0);
	/* the emulator's cylinder is cut at 1.5x the view height: same result */
	double psnr = emu_cmp_psnr(&tex, &exp), rms = 99, mean = 99;
	assert_int_equal(emu_cmp_column_shift(&tex, &exp, 16, &rms, &mean), 0);
	printf("checked: %s%s: %ux%u texture, %u frames (%u dropped): PSNR %.1f dB >= 35, column "
	       "error %.3f px RMS <= 0.5 (mean %+.3f px)\n", target,
	       faults ? " with 5 % ripple and 1 % drops" : "", m.columns, m.rows,
	       m.frames_captured, m.frames_dropped, psnr, rms, mean);
	if (psnr < 35 || rms > 0.5) {
		image_write_pnm("/tmp/itest_emu_scan_got.ppm", &tex, NULL);
		image_write_pnm("/tmp/itest_emu_scan_expected.ppm", &exp, NULL);
		printf("wrote /tmp/itest_emu_scan_got.ppm and /tmp/itest_emu_scan_expected.ppm\n");
	}
	if (faults)
		assert_true(m.frames_dropped > 0);
	assert_true(psnr >= 35);
	assert_true(rms <= 0.5);
	/* Angle 0 at the home edge: the emulator's edge lies half a step
	 * (0.1125 deg = 0.16 px) before the first step that closes the switch;
	 * an origin at that step instead shifted every column by +0.16 px. */
	printf("checked: mean column shift %+.3f px within +-0.08 px (origin at the home edge)\n",
	       mean);
	assert_true(fabs(mean) <= 0.08);
	emu_subject_free(s);
	image_free(&tex);
	image_free(&exp);
	emu_run_free(&r);
}

static void test_stripes(void **state) { (void)state; scan_and_compare("stripes", false); }
static void test_checker(void **state) { (void)state; scan_and_compare("checker", false); }
static void test_stripes_faults(void **state) { (void)state; scan_and_compare("stripes", true); }
static void test_checker_faults(void **state) { (void)state; scan_and_compare("checker", true); }

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_stripes),
		cmocka_unit_test(test_checker),
		cmocka_unit_test(test_stripes_faults),
		cmocka_unit_test(test_checker_faults),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
