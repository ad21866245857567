/* bench_stitch.c - stitcher throughput (output MiB/s) for a 4096 x 8192 RGB
 * scan from recorded slits and timeline, beside memcpy of the same bytes.
 * BENCH_EMULATOR=NAME says the program runs under an emulator (the arm64
 * build under qemu-aarch64): fewer repeats, and the JSON marks its figures
 * as emulated, information only. */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "firmware/stitch.h"

#define ROWS      4096
#define COLUMNS   8192
#define REPEATS   9
#define REPEATS_EMULATED 2
#if defined(__x86_64__)
#define BENCH_ARCH "x86_64"
#elif defined(__aarch64__)
#define BENCH_ARCH "aarch64"
#else
#define BENCH_ARCH "other"
#endif
#define SPR       25600		/* steps per arm revolution */
#define SPEED_DPS 30.0
#define RIPPLE    0.05

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Arm travel (deg) after t s: 30 deg/s with a 5 % ripple. */
static double travel(double t)
{
	return SPEED_DPS * (t - RIPPLE / 3.0 * (cos(3.0 * t) - 1.0));
}

int main(int argc, char **argv)
{
	const char *out_path = argc > 1 ? argv[1] : "stitch.json";
	const uint32_t slit_width = 2;
	/* A 16 mm lens puts slit columns 0.049 deg apart on the subject; the frame
	 * rate makes the slits tile (0.9 samples per output column). */
	const double focal_mm = 16, deg_per_slit_column = (500.0 - 90.0) * 3e-3 / (focal_mm * 90.0) *
		180.0 / M_PI;
	const double fps = SPEED_DPS / (slit_width * deg_per_slit_column);
	const double duration = 366.0 / SPEED_DPS;
	const uint32_t nslits = (uint32_t)(duration * fps);
	struct stitch_config cfg = {
		.rows = ROWS, .frame_width = 640, .slit_x = 319, .slit_width = slit_width,
		.columns_per_rev = COLUMNS, .start_deg = 0, .range_deg = 360,
		.geom = { .steps_per_rev = SPR, .direction = 1, .deg_at_step0 = 0 },
		.focal_mm = focal_mm, .pixel_pitch_um = 3, .radius_mm = 500, .height_mm = 1200,
		.max_slits = nslits,
	};
	struct errbuf eb = { "" };
	struct image img = { 0 };
	struct stitch_stats stats, pstats;
	struct stitch *st;
	struct timeline *tl;
	uint8_t *slit, *src, *dst;
	size_t bytes = (size_t)ROWS * COLUMNS * 3;
	double mib = bytes / 1048576.0, t0, best_stitch = 1e9, best_memcpy = 1e9, best_portable = 1e9, cold, add_s;
	unsigned sum = 0;
	const char *emulator = getenv("BENCH_EMULATOR");
	int repeats = emulator && *emulator ? REPEATS_EMULATED : REPEATS;
	FILE *f;
	int rc;

	st = stitch_new(&cfg, &eb);
	tl = timeline_new((size_t)(duration * SPEED_DPS / 360.0 * SPR) + 16);
	slit = malloc((size_t)ROWS * slit_width * 3);
	src = malloc(bytes);
	dst = malloc(bytes);
	if (!st || !tl || !slit || !src || !dst) {
		fprintf(stderr, "bench_stitch: setup failed: %s\n", eb.msg[0] ? eb.msg : strerror(errno));
		return 1;
	}
	/* The recorded timeline: one point per step. */
	for (uint32_t k = 0;; k++) {
		double d = k * 360.0 / SPR, t = d / SPEED_DPS;

		for (int i = 0; i < 20; i++)	/* invert travel() by Newton */
			t -= (travel(t) - d) / (SPEED_DPS * (1 + RIPPLE * sin(3.0 * t)));
		if (t > duration + 0.01)
			break;
		timeline_append(tl, k, (int64_t)llround(t * 1e9));
	}
	/* The recorded slits, with 1 % dropped frames; adding them is the
	 * capture-time part (the transposition into rows). */
	add_s = 0;
	for (uint32_t i = 0; i < nslits; i++) {
		if (i % 100 == 37)
			continue;
		for (size_t j = 0; j < (size_t)ROWS * slit_width * 3; j++)
			slit[j] = (uint8_t)((j * 31 + i * 7) >> 2);
		t0 = now_s();
		stitch_add_slit(st, slit, slit_width * 3, (int64_t)llround(i / fps * 1e9), i);
		add_s += now_s() - t0;
	}
	/* First finish allocates and faults in the texture. */
	t0 = now_s();
	rc = stitch_finish(st, tl, &img, NULL, &stats, &eb);
	cold = now_s() - t0;
	if (rc) {
		fprintf(stderr, "bench_stitch: %s\n", eb.msg);
		return 1;
	}
	memset(dst, 1, bytes);
	memset(src, 2, bytes);
	for (int r = 0; r < repeats; r++) {
		t0 = now_s();
		stitch_finish(st, tl, &img, NULL, &stats, &eb);
		t0 = now_s() - t0;
		if (t0 < best_stitch)
			best_stitch = t0;
		sum += img.pixels[(size_t)r * 99991 % bytes];
		t0 = now_s();
		memcpy(dst, src, bytes);
		t0 = now_s() - t0;
		if (t0 < best_memcpy)
			best_memcpy = t0;
		sum += dst[(size_t)r * 99991 % bytes];
		src[r] ^= 1;
	}
	/* The portable kernel, for comparison (what an ARM station runs). */
	{
		struct stitch *pst;

		cfg.portable_kernel = true;
		pst = stitch_new(&cfg, &eb);
		if (!pst)
			return 1;
		stitch_free(st);
		st = NULL;
		for (uint32_t i = 0; i < nslits; i++) {
			if (i % 100 == 37)
				continue;
			for (size_t j = 0; j < (size_t)ROWS * slit_width * 3; j++)
				slit[j] = (uint8_t)((j * 31 + i * 7) >> 2);
			stitch_add_slit(pst, slit, slit_width * 3, (int64_t)llround(i / fps * 1e9), i);
		}
		for (int r = 0; r < 2; r++) {
			t0 = now_s();
			stitch_finish(pst, tl, &img, NULL, &pstats, &eb);
			t0 = now_s() - t0;
			if (t0 < best_portable)
				best_portable = t0;
		}
		stitch_free(pst);
	}
	f = fopen(out_path, "w");
	if (!f) {
		fprintf(stderr, "bench_stitch: %s: %s\n", out_path, strerror(errno));
		return 1;
	}
	fprintf(f, "{\n  \"stitch_mib_s\": %.1f,\n  \"memcpy_mib_s\": %.1f,\n  \"ratio\": %.3f,\n"
		"  \"goal_ratio\": 0.3,\n  \"stitch_cold_mib_s\": %.1f,\n  \"add_slits_mib_s\": %.1f,\n"
		"  \"rows\": %d,\n  \"columns\": %d,\n  \"slits\": %u,\n  \"slit_width\": %u,\n"
		"  \"frames_dropped\": %u,\n  \"timeline_points\": %zu,\n  \"repeats\": %d,\n"
		"  \"kernel\": \"%s\",\n  \"simd_share\": %.3f,\n  \"portable_mib_s\": %.1f,\n"
		"  \"with_add_mib_s\": %.1f,\n  \"with_add_ratio\": %.3f,\n"
		"  \"arch\": \"%s\",\n  \"emulated\": %s%s%s,\n  \"information_only\": %s\n}\n",
		mib / best_stitch, mib / best_memcpy, best_memcpy / best_stitch, mib / cold,
		(double)stats.frames_captured * ROWS * slit_width * 3 / 1048576.0 / add_s,
		ROWS, COLUMNS, stats.frames_captured, slit_width, stats.frames_dropped,
		timeline_count(tl), repeats, stats.kernel, stats.simd_share, mib / best_portable,
		mib / (add_s + best_stitch), best_memcpy / (add_s + best_stitch), BENCH_ARCH,
		emulator && *emulator ? "\"" : "", emulator && *emulator ? emulator : "null",
		emulator && *emulator ? "\"" : "", emulator && *emulator ? "true" : "false");
	fclose(f);
	printf("bench-stitch%s%s%s: %dx%d RGB from %u slits: stitch %.0f MiB/s (%s, %.1f%% SIMD; cold %.0f; "
	       "portable %.0f), memcpy %.0f MiB/s, ratio %.2f (goal >= 0.3); adding slits %.0f MiB/s; "
	       "adding + stitching %.0f MiB/s, ratio %.2f [%u]\n",
	       emulator && *emulator ? " (" BENCH_ARCH " under " : "",
	       emulator && *emulator ? emulator : "", emulator && *emulator ? ", information only)" : "",
	       ROWS, COLUMNS, stats.frames_captured, mib / best_stitch, stats.kernel,
	       100 * stats.simd_share, mib / cold, mib / best_portable, mib / best_memcpy,
	       best_memcpy / best_stitch,
	       (double)stats.frames_captured * ROWS * slit_width * 3 / 1048576.0 / add_s,
	       mib / (add_s + best_stitch), best_memcpy / (add_s + best_stitch), sum & 1);
	image_free(&img);
	stitch_free(st);
	timeline_free(tl);
	free(slit);
	free(src);
	free(dst);
	return 0;
}
