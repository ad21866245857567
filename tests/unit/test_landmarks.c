/* test_landmarks.c - dlib 68-point suggestion on grace_hopper.jpg; missing-model and no-dlib errors. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "host/landmarks/landmarks.h"

#define GRACE "/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg"

static void test_grace_hopper(void **state)
{
	struct image img = { 0 };
	struct landmarks_result r;
	struct errbuf eb = { "" };
	char path[4096];
	int rc, inside = 0;
	double ex = 0, ey = 0, my = 0, ny = 0;

	(void)state;
	if (strcmp(landmarks_backend(), "dlib")) {
		printf("SKIP: built without dlib (backend %s)\n", landmarks_backend());
		skip();
	}
	if (landmarks_model_path(path, sizeof(path), &eb)) {
		printf("SKIP: %s\n", eb.msg);
		skip();
	}
	if (access(GRACE, R_OK)) {
		printf("SKIP: %s missing (python-matplotlib-data)\n", GRACE);
		skip();
	}
	assert_int_equal(image_load(GRACE, &img, &eb), 0);
	rc = landmarks_detect(&img, NULL, &r, &eb);
	if (rc)
		printf("landmarks_detect: %s\n", eb.msg);
	assert_int_equal(rc, 0);
	/* the face of the portrait: box from the detector, grown by 15% */
	double bw = r.box[2] - r.box[0], bh = r.box[3] - r.box[1];
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		double x = r.pts[i][0], y = r.pts[i][1];
		if (x >= r.box[0] - 0.15 * bw && x <= r.box[2] + 0.15 * bw &&
		    y >= r.box[1] - 0.15 * bh && y <= r.box[3] + 0.15 * bh &&
		    x >= 0 && y >= 0 && x < img.width && y < img.height)
			inside++;
	}
	for (int i = 36; i < 48; i++) {
		ex += r.pts[i][0] / 12;
		ey += r.pts[i][1] / 12;
	}
	for (int i = 48; i < 68; i++)
		my += r.pts[i][1] / 20;
	ny = r.pts[30][1];
	printf("checked: %d faces, box %.0f,%.0f-%.0f,%.0f (%.0fx%.0f px, >= 100), "
	       "%d/68 points inside the face\n", r.nfaces, r.box[0], r.box[1], r.box[2],
	       r.box[3], bw, bh, inside);
	printf("checked: eyes y %.0f < nose tip y %.0f < mouth y %.0f; eye centre x %.0f "
	       "within 15%% of nose x %.0f\n", ey, ny, my, ex, r.pts[30][0]);
	assert_int_equal(inside, 68);
	assert_true(bw >= 100 && bh >= 100);
	assert_true(ey < ny && ny < my);
	assert_true(ex > r.pts[30][0] - 0.15 * bw && ex < r.pts[30][0] + 0.15 * bw);
	/* the subject's right eye (points 36-41) is on the image's left */
	assert_true(r.pts[36][0] < r.pts[45][0]);
	image_free(&img);
}

static void test_missing_model(void **state)
{
	struct image img = { 0 };
	struct landmarks_result r;
	struct errbuf eb = { "" };
	int rc;

	(void)state;
	assert_int_equal(image_alloc(&img, 64, 64, 3), 0);
	setenv(LANDMARKS_MODEL_ENV, "/nonexistent/predictor.dat", 1);
	rc = landmarks_detect(&img, NULL, &r, &eb);
	unsetenv(LANDMARKS_MODEL_ENV);
	printf("checked: backend %s, missing model -> %d: %s\n", landmarks_backend(), rc, eb.msg);
	if (!strcmp(landmarks_backend(), "dlib")) {
		assert_int_equal(rc, -ENOENT);
		assert_non_null(strstr(eb.msg, "/nonexistent/predictor.dat"));
	} else {
		assert_int_equal(rc, -ENOTSUP);
		assert_non_null(strstr(eb.msg, "without dlib"));
	}
	image_free(&img);
}

/* A .bz2 predictor is decompressed once into the cache; a garbage model
 * then fails to load with a message naming the file. */
static void test_bz2_cache(void **state)
{
	char dir[] = "/tmp/test_landmarks.XXXXXX", cmd[512], path[4096], want[600];
	struct image img = { 0 };
	struct landmarks_result r;
	struct errbuf eb = { "" };
	int rc;

	(void)state;
	if (strcmp(landmarks_backend(), "dlib")) {
		printf("SKIP: built without dlib (backend %s)\n", landmarks_backend());
		skip();
	}
	assert_non_null(mkdtemp(dir));
	snprintf(cmd, sizeof(cmd), "echo not-a-model > %s/fake.dat && bzip2 %s/fake.dat", dir, dir);
	assert_int_equal(system(cmd), 0);
	snprintf(path, sizeof(path), "%s/fake.dat", dir);
	setenv(LANDMARKS_MODEL_ENV, path, 1);
	setenv("XDG_CACHE_HOME", dir, 1);
	rc = landmarks_model_path(path, sizeof(path), &eb);
	snprintf(want, sizeof(want), "%s/scanfit/fake.dat", dir);
	printf("checked: .bz2 decompressed to %s (rc %d, want %s)\n", path, rc, want);
	assert_int_equal(rc, 0);
	assert_string_equal(path, want);
	assert_int_equal(image_alloc(&img, 32, 32, 3), 0);
	rc = landmarks_detect(&img, NULL, &r, &eb);
	printf("checked: garbage model -> %d: %s\n", rc, eb.msg);
	assert_int_equal(rc, -EINVAL);
	assert_non_null(strstr(eb.msg, "fake.dat"));
	unsetenv(LANDMARKS_MODEL_ENV);
	unsetenv("XDG_CACHE_HOME");
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
	image_free(&img);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_grace_hopper),
		cmocka_unit_test(test_missing_model),
		cmocka_unit_test(test_bz2_cache),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
