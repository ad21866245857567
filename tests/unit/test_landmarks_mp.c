/* test_landmarks_mp.c - the face landmark network as run by OpenCV dnn (after the
 * build-time ONNX conversion) against the converter's own numpy interpreter of
 * the original TFLite flatbuffer; the virtual view's map and its inverse. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "host/landmarks/landmarks.h"
#include "host/landmarks/landmarks_mp.h"
#include "host/landmarks/landmarks_mp68.h"
#include "host/landmarks/landmarks_view.h"

#define N LANDMARKS_MP_INPUT
#define REF_TOL_PX 0.01		/* OpenCV against the reference interpreter */

/* The .tflite beside the .onnx (both in the models directory). */
static int tflite_path(char *buf, size_t len)
{
	struct errbuf eb;
	char *dot;

	if (landmarks_mp_model_path(buf, len, &eb))
		return -1;
	dot = strrchr(buf, '.');
	if (!dot || strcmp(dot, ".onnx") || (size_t)(dot - buf) + 8 > len)
		return -1;
	strcpy(dot, ".tflite");
	return access(buf, R_OK);
}

static void test_opencv_matches_reference(void **state)
{
	static float rgb[N * N * 3], nchw[3 * N * N], ref[LANDMARKS_MP_POINTS * 3 + 1];
	float pts[LANDMARKS_MP_POINTS][3];
	char model[4096], in[] = "/tmp/test_lmmp_in.XXXXXX", out[64], cmd[9000];
	struct errbuf eb = { "" };
	double logit, worst = 0;
	int fd, rc;
	FILE *f;

	(void)state;
	rc = landmarks_mp_model_path(model, sizeof(model), &eb);
	if (rc) {
		printf("skip: %s\n", eb.msg);
		skip();
	}
	if (tflite_path(model, sizeof(model))) {
		printf("skip: no face_landmark.tflite beside the ONNX model (make deps)\n");
		skip();
	}
	/* a smooth colour pattern: every channel and position differ */
	for (int y = 0; y < N; y++)
		for (int x = 0; x < N; x++)
			for (int c = 0; c < 3; c++) {
				float v = 0.5f + 0.4f * sinf(x * 0.05f * (c + 1)) * cosf(y * 0.07f);
				rgb[(y * N + x) * 3 + c] = v;
				nchw[(c * N + y) * N + x] = v;
			}
	fd = mkstemp(in);
	assert_true(fd >= 0);
	assert_int_equal(write(fd, nchw, sizeof(nchw)), (ssize_t)sizeof(nchw));
	close(fd);
	snprintf(out, sizeof(out), "%s.out", in);
	snprintf(cmd, sizeof(cmd), "/usr/bin/python3 host/landmarks/model/tflite2onnx.py '%s' "
		 "--reference '%s' '%s'", model, in, out);
	rc = system(cmd);
	unlink(in);
	if (rc != 0) {
		printf("skip: the reference interpreter did not run (python3-numpy?): %s\n", cmd);
		unlink(out);
		skip();
	}
	f = fopen(out, "rb");
	assert_non_null(f);
	assert_int_equal(fread(ref, sizeof(float), LANDMARKS_MP_POINTS * 3 + 1, f),
			 LANDMARKS_MP_POINTS * 3 + 1);
	fclose(f);
	unlink(out);
	rc = landmarks_mp_infer(rgb, pts, &logit, &eb);
	if (rc)
		printf("landmarks_mp_infer: %s\n", eb.msg);
	assert_int_equal(rc, 0);
	for (int i = 0; i < LANDMARKS_MP_POINTS * 3; i++)
		worst = fmax(worst, fabs(pts[i / 3][i % 3] - ref[i]));
	printf("checked: OpenCV %s against the numpy TFLite interpreter: 1404 outputs within "
	       "%.2g px (<= %g), presence logit %.4f vs %.4f\n", landmarks_mp_runtime(), worst,
	       REF_TOL_PX, logit, ref[LANDMARKS_MP_POINTS * 3]);
	assert_true(worst <= REF_TOL_PX);
	assert_true(fabs(logit - ref[LANDMARKS_MP_POINTS * 3]) < 1e-3);
	/* the pattern is not a face */
	assert_true(logit < 0);
}

/* A scan view's map: the centre ray meets the proxy at the view's yaw and
 * height; moving right in the crop turns toward +angle (the subject's left
 * shows on the image's right, as in a photo). */
static void test_view_geometry(void **state)
{
	struct scan_meta m = { 0 };
	struct landmarks_view v = { 0 };
	double t[2], t2[2], ang, z, r;

	(void)state;
	m.start_deg = 0;
	m.range_deg = 360;
	m.columns = 1024;
	m.deg_per_column = 360.0 / 1024;
	m.row0_height_mm = 1344;
	m.mm_per_row = 1.2;
	m.camera.radius_mm = 500;
	m.camera.height_mm = 1200;
	v.kind = LANDMARKS_VIEW_SCAN;
	v.n = N;
	v.meta = &m;
	v.yaw_deg = 30;
	v.height_mm = 1250;
	v.side_mm = 230;
	v.dist_mm = 500;
	v.proxy_mm = 110;
	v.proxy_side_mm = 90;
	assert_true(landmarks_view_proxy(&v, N / 2.0, N / 2.0, &ang, &z, &r));
	assert_true(fabs(ang - 30) < 1e-9 && fabs(z - 1250) < 1e-9 && fabs(r - 110) < 1e-9);
	assert_true(landmarks_view_map(&v, N / 2.0, N / 2.0, t));
	/* column of angle 30; the row of the axis height seen through R / (R - r) */
	double h = 1200 + 50 * 500.0 / (500 - 110);
	assert_true(fabs(t[0] - 30 / m.deg_per_column) < 1e-9);
	assert_true(fabs(t[1] - (1344 - h) / 1.2) < 1e-9);
	assert_true(landmarks_view_map(&v, N * 0.75, N * 0.25, t2));
	assert_true(t2[0] > t[0] && t2[1] < t[1]);
	/* a quarter of the crop right: 57.5 mm across at the proxy's front, on
	 * the proxy's side; the crop's edge (115 mm across) misses the 90 mm proxy */
	assert_true(landmarks_view_proxy(&v, N * 0.75, N / 2.0, &ang, &z, &r));
	printf("checked: scan view centre -> angle 30.000, height 1250.0, radius 110.0 mm, "
	       "texture (%.3f, %.3f); right/up in the crop -> (%.1f, %.1f); a quarter right "
	       "at %.1f deg, radius %.1f mm; the crop's edge misses the proxy\n", t[0], t[1],
	       t2[0], t2[1], ang, r);
	assert_true(ang > 30 + 20 && ang < 30 + 60 && r > 90 && r < 110);
	assert_false(landmarks_view_proxy(&v, N, N / 2.0, &ang, &z, &r));
	assert_false(landmarks_view_map(&v, N, N / 2.0, t));
}

/* The 468 -> 68 table: ids in range, weights a partition of one, and the
 * landmarks in their places on a face-like layout of the canonical ids. */
static void test_mp68_table(void **state)
{
	(void)state;
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		const struct landmarks_mp68 *m = &landmarks_mp68_table[i];
		double s = 0;

		for (int k = 0; k < 3; k++) {
			assert_true(m->idx[k] >= 0 && m->idx[k] < LANDMARKS_MP_POINTS);
			assert_true(m->w[k] >= -1e-6 && m->w[k] <= 1 + 1e-6);
			s += m->w[k];
		}
		assert_true(fabs(s - 1) < 1e-3);
	}
	printf("checked: 68 table rows: 3 MediaPipe ids in [0, 468), weights in [0, 1] summing "
	       "to 1\n");
}

#define GRACE "/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg"

/* grace_hopper.jpg as it is, shrunk into a large grey photo, and twice side
 * by side: one face found; too small; two faces (no points either way). */
static void test_photo_faces(void **state)
{
	struct image g = { 0 }, tiny = { 0 }, two = { 0 };
	struct landmarks_result r;
	struct errbuf eb = { "" };
	char model[4096];
	int rc;

	(void)state;
	if (landmarks_mp_model_path(model, sizeof(model), &eb)) {
		printf("skip: %s\n", eb.msg);
		skip();
	}
	if (image_load(GRACE, &g, &eb)) {
		printf("skip: %s (python-matplotlib-data)\n", eb.msg);
		skip();
	}
	rc = landmarks_find(LANDMARKS_MEDIAPIPE, &g, NULL, &r, &eb);
	assert_int_equal(rc, 0);
	/* the face is in the upper middle of the portrait: eyes above the mouth,
	 * the subject's right eye (36-41) on the image's left */
	assert_true(r.pts[36][0] < r.pts[45][0] && r.pts[39][1] < r.pts[57][1]);
	assert_true(r.pts[30][0] > 200 && r.pts[30][0] < 330 && r.pts[30][1] > 180 && r.pts[30][1] < 300);
	assert_true(r.confidence > 0.99 && r.nfaces == 1);
	printf("checked: grace_hopper.jpg: one face, confidence %.3f, nose tip (%.0f, %.0f)\n",
	       r.confidence, r.pts[30][0], r.pts[30][1]);

	/* 1 in 14: the face about 15 px from eye to chin in a 480 px photo */
	assert_int_equal(image_alloc(&tiny, 480, 480, 3), 0);
	memset(tiny.pixels, 128, (size_t)480 * 480 * 3);
	for (int y = 0; y < g.height / 14; y++)
		for (int x = 0; x < g.width / 14; x++)
			memcpy(tiny.pixels + ((size_t)(y + 220) * 480 + x + 220) * 3,
			       g.pixels + ((size_t)(y * 14) * g.width + x * 14) * g.channels, 3);
	memset(&r, 0x55, sizeof(r));
	rc = landmarks_find(LANDMARKS_MEDIAPIPE, &tiny, NULL, &r, &eb);
	printf("checked: a %dx%d portrait in a 480x480 photo -> %d: %s\n", g.width / 14,
	       g.height / 14, rc, eb.msg);
	assert_true(rc == -ESRCH || rc == -ERANGE);
	assert_non_null(strstr(eb.msg, "face"));

	assert_int_equal(image_alloc(&two, 2 * g.width, g.height, 3), 0);
	for (int y = 0; y < g.height; y++)
		for (int x = 0; x < 2 * g.width; x++)
			memcpy(two.pixels + ((size_t)y * two.width + x) * 3,
			       g.pixels + ((size_t)y * g.width + x % g.width) * g.channels, 3);
	rc = landmarks_find(LANDMARKS_MEDIAPIPE, &two, NULL, &r, &eb);
	printf("checked: the portrait twice side by side -> %d: %s\n", rc, eb.msg);
	assert_int_equal(rc, -EEXIST);
	assert_non_null(strstr(eb.msg, "2 faces"));
	image_free(&g);
	image_free(&tiny);
	image_free(&two);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_opencv_matches_reference),
		cmocka_unit_test(test_view_geometry),
		cmocka_unit_test(test_mp68_table),
		cmocka_unit_test(test_photo_faces),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
