/* itest_capture.c - the real V4L2 capture (capture_v4l2.c) against an
 * emulated camera: format negotiation (RGB24, YUYV), MMAP streaming, slit
 * pixels, CLOCK_MONOTONIC mid-exposure times, sequence numbers and drops,
 * exposure control, errors, and an unplugged camera reported as -ENODEV. */
#include <errno.h>
#include <linux/videodev2.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "board/emu/emu_devices.h"
#include "firmware/capture.h"

#define W 64
#define H 48
/* A broken capture fails a test within this many 200 ms read timeouts (10 s),
 * not at the runner's 15-minute limit. */
#define MAX_TIMEOUTS 50

/* Counts one read timeout; fails the test once there were too many. */
static void timeout_bound(int *timeouts, const char *loop)
{
	if (++*timeouts > MAX_TIMEOUTS)
		fail_msg("%s: no slit in %d read timeouts of 200 ms: the capture stalled", loop,
			 MAX_TIMEOUTS);
}

static struct emu_bed *bed;
static struct emu_cam *cam;
static atomic_int frame_no;
static atomic_int drop_every;	/* drop every Nth frame (0: none) */
static _Atomic int64_t exp_mid[256];	/* exposure midpoint of frame n & 0xff */

/* Pixel (x, y) of frame n: R = 4x, G = 5y, B = n & 0xff. */
static int render(void *ctx, uint8_t *rgb, unsigned width, unsigned height, int64_t t0_ns,
		  int64_t t1_ns)
{
	int n = atomic_fetch_add(&frame_no, 1);
	int d = atomic_load(&drop_every);

	(void)ctx;
	atomic_store(&exp_mid[n & 0xff], (t0_ns + t1_ns) / 2);
	if (d && n % d == d - 1)
		return 1;
	for (unsigned y = 0; y < height; y++)
		for (unsigned x = 0; x < width; x++) {
			uint8_t *p = rgb + ((size_t)y * width + x) * 3;

			p[0] = (uint8_t)(4 * x);
			p[1] = (uint8_t)(5 * y);
			p[2] = (uint8_t)(n & 0xff);
		}
	return 0;
}

static int setup(void **state)
{
	struct emu_cam_config cc = { .dev_name = "video0", .width = W, .height = H, .fps = 100,
				     .exposure_us = 1000, .frame = render };
	struct errbuf eb = { { 0 } };

	(void)state;
	bed = emu_bed_new(EMU_BED_LOCAL, &eb);
	if (!bed)
		return -1;
	cam = emu_cam_new(bed, &cc, &eb);
	if (!cam)
		printf("emu cam: %s\n", eb.msg);
	return cam ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	emu_bed_free(bed);
	return 0;
}

static struct capture_params params(uint32_t fourcc)
{
	struct capture_params p = { .device = "/dev/video0", .fourcc = fourcc, .width = W,
				    .height = H, .slit_x = 30, .slit_width = 2,
				    .exposure_us = 2000, .buffers = 4 };
	return p;
}

static int64_t now_ns(void)
{
	return emu_now_ns();
}

static void stream_and_check(uint32_t fourcc, int tol)
{
	struct capture_params p = params(fourcc);
	struct errbuf eb = { { 0 } };
	struct capture *c = capture_open(&p, &eb);
	struct capture_info info;
	struct capture_slit s;
	struct emu_cam_stats cs;
	int64_t prev_t = 0, t_start;
	uint32_t prev_seq = 0;
	int got = 0, worst = 0;
	int64_t worst_mid = 0;

	if (!c)
		printf("%s\n", eb.msg);
	assert_non_null(c);
	capture_get_info(c, &info);
	assert_int_equal(info.fourcc, fourcc);
	assert_int_equal(info.width, W);
	assert_true(info.buffers >= 4);
	assert_int_equal(info.exposure_set, 1);
	emu_cam_get_stats(cam, &cs);
	assert_int_equal(cs.exposure_us, 2000);
	t_start = now_ns();
	assert_int_equal(capture_start(c, &eb), 0);
	for (int timeouts = 0; got < 20;) {
		int rc = capture_read(c, &s, 200);
		int64_t now = now_ns();

		if (rc == -EAGAIN) {
			timeout_bound(&timeouts, "20 slits");
			continue;
		}
		assert_int_equal(rc, 0);
		assert_int_equal(s.rows, H);
		assert_int_equal(s.width, 2);
		for (unsigned y = 0; y < H; y++)
			for (unsigned x = 0; x < 2; x++) {
				const uint8_t *px = s.pixels + y * s.stride + x * 3;
				int dr = abs(px[0] - 4 * (30 + (int)x));
				int dg = abs(px[1] - (int)(5 * y));

				if (dr > worst)
					worst = dr;
				if (dg > worst)
					worst = dg;
			}
		assert_true(s.t_ns > t_start - 100000000 && s.t_ns <= now);
		if (fourcc == V4L2_PIX_FMT_RGB24) {
			int64_t d = s.t_ns - atomic_load(&exp_mid[s.pixels[2]]);

			if (llabs(d) > worst_mid)
				worst_mid = llabs(d);
		}
		if (got) {
			assert_true(s.t_ns > prev_t);
			assert_true(s.sequence > prev_seq);
		}
		prev_t = s.t_ns;
		prev_seq = s.sequence;
		got++;
	}
	assert_true(worst <= tol);
	assert_true(worst_mid < 1000000);
	if (fourcc == V4L2_PIX_FMT_RGB24)
		printf("checked: slit time within %.3f ms of the emulated exposure midpoint "
		       "(limit 1 ms)\n", worst_mid / 1e6);
	capture_stop(c);
	capture_close(c);
	printf("checked: %s: %d frames, slit columns 30..31 within %d of the pattern (limit "
	       "%d), times increasing and not in the future, exposure 2000 us applied, "
	       "%u buffers\n", fourcc == V4L2_PIX_FMT_YUYV ? "YUYV" : "RGB3", got, worst, tol,
	       info.buffers);
}

static void test_rgb24(void **state)
{
	(void)state;
	stream_and_check(V4L2_PIX_FMT_RGB24, 0);
}

static void test_yuyv(void **state)
{
	(void)state;
	/* YUYV: chroma shared by pixel pairs and rounding in both directions. */
	stream_and_check(V4L2_PIX_FMT_YUYV, 12);
}

static void test_dropped_frames_counted(void **state)
{
	struct capture_params p = params(V4L2_PIX_FMT_RGB24);
	struct errbuf eb = { { 0 } };
	struct capture *c = capture_open(&p, &eb);
	struct capture_slit s;
	uint64_t frames, dropped;
	uint32_t gaps = 0;

	(void)state;
	assert_non_null(c);
	atomic_store(&drop_every, 3);
	assert_int_equal(capture_start(c, &eb), 0);
	for (int got = 0, timeouts = 0; got < 12;) {
		int rc = capture_read(c, &s, 200);

		if (rc == -EAGAIN) {
			timeout_bound(&timeouts, "12 slits with drops");
			continue;
		}
		assert_int_equal(rc, 0);
		if (got)
			gaps += s.dropped;
		got++;
	}
	atomic_store(&drop_every, 0);
	capture_counts(c, &frames, &dropped);
	capture_close(c);
	assert_true(gaps >= 4);
	assert_int_equal(dropped, gaps);
	printf("checked: every 3rd frame dropped -> %u sequence gaps over 12 frames, counted "
	       "%llu\n", gaps, (unsigned long long)dropped);
}

static void test_bad_requests(void **state)
{
	struct capture_params p = params(V4L2_PIX_FMT_RGB24);
	struct errbuf eb = { { 0 } };

	(void)state;
	p.slit_x = W - 1;
	assert_null(capture_open(&p, &eb));
	assert_non_null(strstr(eb.msg, "slit columns 63..64 outside the negotiated width 64"));
	printf("checked: \"%s\"\n", eb.msg);
	p = params(V4L2_PIX_FMT_RGB24);
	p.device = "/dev/video7";
	assert_null(capture_open(&p, &eb));
	assert_non_null(strstr(eb.msg, "/dev/video7: cannot open"));
	printf("checked: \"%s\"\n", eb.msg);
}

/* Last: the camera stays unplugged. */
static void test_unplug_is_enodev(void **state)
{
	struct capture_params p = params(V4L2_PIX_FMT_RGB24);
	struct errbuf eb = { { 0 } };
	struct capture *c = capture_open(&p, &eb);
	struct capture_slit s;
	int rc = -EAGAIN, got = 0, tries = 0;

	(void)state;
	assert_non_null(c);
	assert_int_equal(capture_start(c, &eb), 0);
	for (int timeouts = 0; got < 3;) {
		rc = capture_read(c, &s, 200);
		if (rc == 0)
			got++;
		else if (rc == -EAGAIN)
			timeout_bound(&timeouts, "3 slits before the unplug");
		else
			fail_msg("capture_read before the unplug: %d", rc);
	}
	emu_cam_unplug(cam);
	do
		rc = capture_read(c, &s, 100);
	while ((rc == 0 || rc == -EAGAIN) && ++tries < 50);
	assert_int_equal(rc, -ENODEV);
	capture_close(c);
	printf("checked: unplugged after %d frames -> capture_read -ENODEV after %d more "
	       "reads, closed without crash\n", got, tries);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_rgb24),
		cmocka_unit_test(test_yuyv),
		cmocka_unit_test(test_dropped_frames_counted),
		cmocka_unit_test(test_bad_requests),
		cmocka_unit_test(test_unplug_is_enodev),
	};
	return cmocka_run_group_tests_name("itest_capture", tests, setup, teardown);
}
