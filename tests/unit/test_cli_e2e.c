/* test_cli_e2e.c - scanfit end to end: synthetic scan of the default head and of the ICT head, fit, render, export, info, errors. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>
#include <cjson/cJSON.h>

#include "common/image.h"
#include "common/scanmeta.h"
#include "host/head/annot.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh_io.h"
#include "host/geom/project.h"

#define TEX_W 1024
#define TEX_H 512
#define BG_R 41		/* scanfit render's background, 0.16 * 255 */

static char tmpdir[] = "/tmp/test_cli_e2e.XXXXXX";
static char scanfit[1024];

static int setup(void **state)
{
	const char *b = getenv("BUILDDIR");

	(void)state;
	snprintf(scanfit, sizeof(scanfit), "%s/scanfit", b ? b : "build");
	if (access(scanfit, X_OK)) {
		printf("no %s (set BUILDDIR)\n", scanfit);
		return -1;
	}
	return mkdtemp(tmpdir) ? 0 : -1;
}

static int teardown(void **state)
{
	char cmd[256];

	(void)state;
	if (getenv("KEEP_TEST_DIR")) {
		printf("kept %s\n", tmpdir);
		return 0;
	}
	snprintf(cmd, sizeof(cmd), "rm -rf %s", tmpdir);
	return system(cmd) == 0 ? 0 : -1;
}

/* Runs a shell command, stdout into *out (malloc'ed, may be NULL), stderr
 * into *err; returns the exit status. */
static int run(const char *cmd, char **out, char **err)
{
	char full[4096], errf[600];
	FILE *p;
	size_t n = 0, cap = 1 << 16;
	char *buf = malloc(cap);
	int st;

	snprintf(errf, sizeof(errf), "%s/stderr.txt", tmpdir);
	snprintf(full, sizeof(full), "%s 2>%s", cmd, errf);
	p = popen(full, "r");
	assert_non_null(p);
	for (;;) {
		if (n + 4096 > cap)
			buf = realloc(buf, cap *= 2);
		size_t r = fread(buf + n, 1, 4096, p);
		n += r;
		if (!r)
			break;
	}
	buf[n] = '\0';
	st = pclose(p);
	if (out)
		*out = buf;
	else
		free(buf);
	if (err) {
		FILE *f = fopen(errf, "r");
		*err = calloc(1, 8192);
		if (f) {
			size_t r = fread(*err, 1, 8191, f);
			(*err)[r] = '\0';
			fclose(f);
		}
	}
	return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

/* The scan metadata of a 360-degree synthetic scan, front at the centre. */
static void make_meta(struct scan_meta *m)
{
	memset(m, 0, sizeof(*m));
	m->format = SCANMETA_FORMAT;
	snprintf(m->id, sizeof(m->id), "20261214T050000Z-0001");
	m->time_unix = 1797224400;
	m->start_deg = -180;
	m->range_deg = 360;
	m->columns = TEX_W;
	m->rows = TEX_H;
	m->columns_per_rev = TEX_W;
	m->deg_per_column = 360.0 / TEX_W;
	m->row0_height_mm = 1400;
	m->mm_per_row = 0.8;
	snprintf(m->camera.device, sizeof(m->camera.device), "/dev/video0");
	snprintf(m->camera.pixel_format, sizeof(m->camera.pixel_format), "RGB3");
	m->camera.frame_width = 640;
	m->camera.frame_height = 480;
	m->camera.slit_x = 320;
	m->camera.slit_width = 1;
	m->camera.exposure_us = 1000;
	m->camera.focal_mm = 4;
	m->camera.pixel_pitch_um = 3;
	m->camera.height_mm = 1400 - TEX_H / 2 * 0.8;
	m->camera.radius_mm = 600;
	m->motor.steps_per_rev = 3200;
	m->motor.max_speed_dps = 30;
	m->motor.accel_dps2 = 30;
	m->frames_captured = TEX_W;
	snprintf(m->firmware_version, sizeof(m->firmware_version), "0.1.0");
	snprintf(m->board_id, sizeof(m->board_id), "emu");
	snprintf(m->texture_file, sizeof(m->texture_file), "texture.png");
	memset(m->texture_sha256, '0', 64);
}

/* Where the "person's" landmarks are: the model's, projected by the metric
 * cylinder, with the lips 15% fuller (taller), the mouth 4% wider and the
 * eyes 15% more open than the model's, and the rest moved by a
 * deterministic +-1.5 px. */
static void person_landmarks(const struct mesh *m, const struct annotations *a,
			     const struct scan_meta *meta, double px[68][2])
{
	struct project p;
	double mc[2] = { 0 }, ec[2][2] = { { 0 } };

	assert_int_equal(project_cylinder_init(&p, meta, m->unit_mm, NULL), 0);
	for (int i = 0; i < 68; i++) {
		project_point(&p, &m->pos[3 * a->landmarks[i]], px[i]);
		px[i][0] = project_wrap_x(&p, px[i][0]);
	}
	for (int i = 48; i < 68; i++)
		for (int k = 0; k < 2; k++)
			mc[k] += px[i][k] / 20;
	for (int e = 0; e < 2; e++)
		for (int i = 36 + 6 * e; i < 42 + 6 * e; i++)
			for (int k = 0; k < 2; k++)
				ec[e][k] += px[i][k] / 6;
	for (int i = 0; i < 68; i++) {
		if (i >= 48) {
			px[i][0] = mc[0] + 1.04 * (px[i][0] - mc[0]);
			px[i][1] = mc[1] + 1.15 * (px[i][1] - mc[1]);
		} else if (i >= 36) {
			int e = i >= 42;
			px[i][1] = ec[e][1] + 1.15 * (px[i][1] - ec[e][1]);
		} else {
			px[i][0] += 1.5 * sin(i * 1.7);
			px[i][1] += 1.5 * cos(i * 2.3);
		}
	}
}

static int inside_poly(double x, double y, double (*pts)[2], const int *idx, int n)
{
	int in = 0;

	for (int i = 0, j = n - 1; i < n; j = i++) {
		double xi = pts[idx[i]][0], yi = pts[idx[i]][1], xj = pts[idx[j]][0], yj = pts[idx[j]][1];
		if ((yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi)
			in = !in;
	}
	return in;
}

/* Skin everywhere, red lips, dark eyes and brows at the person's landmarks,
 * a grey meridian every 30 degrees. */
static void paint_texture(struct image *img, double px[68][2])
{
	static const int lips[12] = { 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59 };
	static const int eye_r[6] = { 36, 37, 38, 39, 40, 41 }, eye_l[6] = { 42, 43, 44, 45, 46, 47 };

	assert_int_equal(image_alloc(img, TEX_W, TEX_H, 3), 0);
	for (int y = 0; y < TEX_H; y++)
		for (int x = 0; x < TEX_W; x++) {
			uint8_t *p = &img->pixels[(y * TEX_W + x) * 3];
			double cx = x + 0.5, cy = y + 0.5;
			uint8_t c[3] = { 214, 168, 140 };
			if (x % (TEX_W / 12) == 0)
				c[0] = c[1] = c[2] = 120;
			if (inside_poly(cx, cy, px, lips, 12)) {
				c[0] = 205; c[1] = 35; c[2] = 45;
			}
			if (inside_poly(cx, cy, px, eye_r, 6) || inside_poly(cx, cy, px, eye_l, 6)) {
				c[0] = 35; c[1] = 30; c[2] = 30;
			}
			for (int b = 17; b < 26; b++) {
				if (b == 21)
					continue;
				double ax = px[b][0], ay = px[b][1], bx = px[b + 1][0], by = px[b + 1][1];
				double t = ((cx - ax) * (bx - ax) + (cy - ay) * (by - ay)) /
					   ((bx - ax) * (bx - ax) + (by - ay) * (by - ay) + 1e-9);
				t = t < 0 ? 0 : t > 1 ? 1 : t;
				double dx = cx - ax - t * (bx - ax), dy = cy - ay - t * (by - ay);
				if (dx * dx + dy * dy < 9) {
					c[0] = 90; c[1] = 60; c[2] = 40;
				}
			}
			memcpy(p, c, 3);
		}
}

static void write_file(const char *path, const char *text)
{
	FILE *f = fopen(path, "w");

	assert_non_null(f);
	assert_true(fputs(text, f) >= 0);
	assert_int_equal(fclose(f), 0);
}

static void write_corr(const char *path, double px[68][2], int n)
{
	cJSON *a = cJSON_CreateArray();
	char *t;

	for (int i = 0; i < n; i++) {
		cJSON *o = cJSON_CreateObject();
		cJSON_AddNumberToObject(o, "landmark", i);
		cJSON_AddNumberToObject(o, "x", px[i][0]);
		cJSON_AddNumberToObject(o, "y", px[i][1]);
		cJSON_AddItemToArray(a, o);
	}
	t = cJSON_Print(a);
	write_file(path, t);
	free(t);
	cJSON_Delete(a);
}

/* Writes texture.png + scan.json + corr.json into dir for the given head. */
static void make_scan(const char *dir, const struct mesh *m, const struct annotations *a)
{
	struct scan_meta meta;
	struct image img = { 0 };
	double px[68][2];
	char path[512], *json = NULL;

	mkdir(dir, 0755);
	make_meta(&meta);
	person_landmarks(m, a, &meta, px);
	paint_texture(&img, px);
	snprintf(path, sizeof(path), "%s/texture.png", dir);
	assert_int_equal(image_save(path, &img, NULL), 0);
	image_free(&img);
	assert_int_equal(scanmeta_to_json(&meta, &json), 0);
	snprintf(path, sizeof(path), "%s/scan.json", dir);
	write_file(path, json);
	free(json);
	snprintf(path, sizeof(path), "%s/corr.json", dir);
	write_corr(path, px, 68);
	snprintf(path, sizeof(path), "%s/corr2.json", dir);
	write_corr(path, px, 2);
}

struct view_stats {
	double cover, skin, red, red_cx, red_cy, dark_cy;
};

static struct view_stats view_stats(const char *path)
{
	struct image img = { 0 };
	struct view_stats s = { 0 };
	double n = 0, nr = 0, nd = 0;

	assert_int_equal(image_load(path, &img, NULL), 0);
	for (int y = 0; y < img.height; y++)
		for (int x = 0; x < img.width; x++) {
			const uint8_t *p = &img.pixels[((size_t)y * img.width + x) * img.channels];
			if (abs(p[0] - BG_R) <= 2 && abs(p[1] - 46) <= 2 && abs(p[2] - 54) <= 2)
				continue;
			n++;
			/* skin: r > g > b, warm (any lighting) */
			if (p[0] > p[1] && p[1] > p[2] && p[0] > 60 && p[0] - p[2] > 25)
				s.skin++;
			if (p[0] > 80 && p[0] > 3 * p[1] && p[0] > 3 * p[2]) {
				nr++;
				s.red_cx += (double)x / img.width;
				s.red_cy += (double)y / img.height;
			}
			if (p[0] < 40 && p[1] < 40 && p[2] < 40) {
				nd++;
				s.dark_cy += (double)y / img.height;
			}
		}
	s.cover = n / ((double)img.width * img.height);
	s.skin = n ? s.skin / n : 0;
	s.red = n ? nr / n : 0;
	s.red_cx = nr ? s.red_cx / nr : -1;
	s.red_cy = nr ? s.red_cy / nr : -1;
	s.dark_cy = nd ? s.dark_cy / nd : -1;
	image_free(&img);
	return s;
}

/* fit --json, then checks of the report, render and export. */
static void fit_render_export(const char *dir, const char *model_args, const char *label)
{
	char cmd[16384], path[600];
	char *out = NULL, *err = NULL;
	cJSON *rep;
	int rc;

	snprintf(cmd, sizeof(cmd), "%s fit %s --texture %s/texture.png --correspondences "
		 "%s/corr.json --out %s/s.session.json --json", scanfit, model_args, dir, dir, dir);
	rc = run(cmd, &out, &err);
	if (rc)
		printf("%s\nstdout: %s\nstderr: %s\n", cmd, out, err);
	assert_int_equal(rc, 0);
	rep = cJSON_Parse(out);
	assert_non_null(rep);
	{
		const cJSON *b = cJSON_GetObjectItem(rep, "rms_px_before");
		const cJSON *a = cJSON_GetObjectItem(rep, "rms_px_after");
		const cJSON *org = cJSON_GetObjectItem(rep, "organs"), *o;
		double mb = -1, ma = -1;
		assert_true(cJSON_IsNumber(b) && cJSON_IsNumber(a));
		cJSON_ArrayForEach(o, org)
			if (!strcmp(cJSON_GetObjectItem(o, "name")->valuestring, "mouth")) {
				mb = cJSON_GetObjectItem(o, "rms_px_before")->valuedouble;
				ma = cJSON_GetObjectItem(o, "rms_px_after")->valuedouble;
			}
		printf("checked: %s fit: rms %.2f -> %.2f px overall, mouth %.2f -> %.2f px "
		       "(after < before), metric %d, %d corrs\n", label, b->valuedouble,
		       a->valuedouble, mb, ma, cJSON_IsTrue(cJSON_GetObjectItem(rep, "metric")),
		       cJSON_GetObjectItem(rep, "correspondences")->valueint);
		assert_true(isfinite(b->valuedouble) && isfinite(a->valuedouble));
		assert_true(b->valuedouble > 0.5);	/* the person differs from the model */
		assert_true(mb > 0 && ma < 0.6 * mb);
		cJSON_ArrayForEach(o, org)
			if (!strncmp(cJSON_GetObjectItem(o, "name")->valuestring, "eye_", 4)) {
				double eb_ = cJSON_GetObjectItem(o, "rms_px_before")->valuedouble;
				double ea = cJSON_GetObjectItem(o, "rms_px_after")->valuedouble;
				printf("checked: %s %s %.2f -> %.2f px (after < 0.7 before)\n", label,
				       cJSON_GetObjectItem(o, "name")->valuestring, eb_, ea);
				assert_true(ea < 0.7 * eb_);
			}
		assert_true(a->valuedouble < b->valuedouble);
		assert_true(cJSON_IsTrue(cJSON_GetObjectItem(rep, "metric")));
	}
	cJSON_Delete(rep);
	free(out);
	free(err);

	snprintf(cmd, sizeof(cmd), "%s render %s/s.session.json --out %s/views --overlay "
		 "--size 400x500", scanfit, dir, dir);
	rc = run(cmd, NULL, &err);
	if (rc)
		printf("%s\nstderr: %s\n", cmd, err);
	free(err);
	assert_int_equal(rc, 0);
	{
		static const char *views[3] = { "front", "three_quarter", "profile" };
		for (int i = 0; i < 3; i++) {
			struct view_stats s;
			snprintf(path, sizeof(path), "%s/views/%s.png", dir, views[i]);
			s = view_stats(path);
			printf("checked: %s %s.png: head covers %.2f (0.15..0.85), skin %.2f of it "
			       "(>= 0.4), red lips %.3f at x %.2f y %.2f, dark eyes at y %.2f\n", label,
			       views[i], s.cover, s.skin, s.red, s.red_cx, s.red_cy, s.dark_cy);
			assert_true(s.cover > 0.15 && s.cover < 0.85);
			assert_true(s.skin >= 0.4);
			if (i == 0) {
				/* front: the lips in the middle, below the eyes */
				assert_true(s.red > 0.002);
				assert_true(s.red_cx > 0.4 && s.red_cx < 0.6);
				assert_true(s.dark_cy > 0 && s.dark_cy < s.red_cy);
			}
			if (i == 2)	/* profile from +X: the face is on the left */
				assert_true(s.red_cx < 0.5);
		}
	}
	snprintf(cmd, sizeof(cmd), "%s export %s/s.session.json --glb %s/h.glb --obj %s/h.obj "
		 "--ply %s/h.ply --thesis %s/h.txt", scanfit, dir, dir, dir, dir, dir);
	rc = run(cmd, NULL, &err);
	if (rc)
		printf("%s\nstderr: %s\n", cmd, err);
	free(err);
	assert_int_equal(rc, 0);
	{
		static const char *ext[] = { "glb", "obj", "ply", "txt", "png", "mtl" };
		for (int i = 0; i < 6; i++) {
			struct stat st;
			snprintf(path, sizeof(path), "%s/h.%s", dir, ext[i]);
			assert_int_equal(stat(path, &st), 0);
			printf("checked: %s export h.%s: %lld bytes (> %d)\n", label, ext[i],
			       (long long)st.st_size, i == 5 ? 20 : 1000);
			assert_true(st.st_size > (i == 5 ? 20 : 1000));
		}
	}
	snprintf(cmd, sizeof(cmd), "%s info %s/s.session.json", scanfit, dir);
	rc = run(cmd, &out, NULL);
	assert_int_equal(rc, 0);
	printf("checked: %s info on the session names its fit: %s\n", label,
	       strstr(out, "residual overall") ? "yes" : "no");
	assert_non_null(strstr(out, "residual overall"));
	free(out);
}

static void test_default_head(void **state)
{
	struct headgen_params hp;
	struct mesh m = { 0 };
	struct annotations a;
	char dir[600], cmd[16384], *out = NULL, *err = NULL;
	int rc;

	(void)state;
	headgen_params_default(&hp);
	assert_int_equal(headgen_build(&hp, &m, &a, NULL), 0);
	snprintf(dir, sizeof(dir), "%s/default", tmpdir);
	make_scan(dir, &m, &a);
	fit_render_export(dir, "", "default head");

	/* info on the texture finds scan.json beside it */
	snprintf(cmd, sizeof(cmd), "%s info %s/texture.png", scanfit, dir);
	assert_int_equal(run(cmd, &out, NULL), 0);
	printf("checked: info texture: metadata found: %s\n", strstr(out, "scan.json") ? "yes" : "no");
	assert_non_null(strstr(out, "1024x512"));
	assert_non_null(strstr(out, "scan.json"));
	free(out);

	/* no correspondences + metadata: the metric fallback, said so */
	snprintf(cmd, sizeof(cmd), "%s fit --texture %s/texture.png --out %s/m.session.json --json",
		 scanfit, dir, dir);
	rc = run(cmd, &out, &err);
	printf("checked: metric fallback exit %d, stderr says \"%.60s\"\n", rc, err);
	assert_int_equal(rc, 0);
	assert_non_null(strstr(err, "metric cylinder"));
	assert_non_null(strstr(out, "predicted_landmarks"));
	free(out);
	free(err);

	/* errors: exit codes and messages */
	snprintf(cmd, sizeof(cmd), "%s fit --texture %s/nope.png --out %s/x.json", scanfit, dir, dir);
	rc = run(cmd, NULL, &err);
	printf("checked: missing texture -> exit %d: %s", rc, err);
	assert_int_equal(rc, 3);
	assert_non_null(strstr(err, "nope.png"));
	free(err);
	snprintf(cmd, sizeof(cmd), "%s fit --texture %s/texture.png --correspondences %s/corr2.json "
		 "--out %s/x.json", scanfit, dir, dir, dir);
	rc = run(cmd, NULL, &err);
	printf("checked: 2 correspondences -> exit %d: %s", rc, err);
	assert_int_equal(rc, 7);
	assert_non_null(strstr(err, "at least 3"));
	free(err);
	snprintf(cmd, sizeof(cmd), "cp %s/texture.png %s/photo.png && %s fit --texture "
		 "%s/photo.png --no-meta --out %s/x.json", dir, dir, scanfit, dir, dir);
	rc = run(cmd, NULL, &err);
	printf("checked: plain photo without correspondences -> exit %d: %s", rc, err);
	assert_int_equal(rc, 7);
	assert_non_null(strstr(err, "--correspondences"));
	free(err);
	snprintf(cmd, sizeof(cmd), "echo '[{\"vertex\": 1, \"x\": 3}' > %s/bad.json && %s fit "
		 "--texture %s/texture.png --correspondences %s/bad.json --out %s/x.json", dir, scanfit,
		 dir, dir, dir);
	rc = run(cmd, NULL, &err);
	printf("checked: truncated correspondence file -> exit %d: %s", rc, err);
	assert_int_equal(rc, 3);
	assert_non_null(strstr(err, "bad.json"));
	free(err);
	snprintf(cmd, sizeof(cmd), "head -c 300 %s/s.session.json > %s/t.session.json && %s render "
		 "%s/t.session.json --out %s/v2", dir, dir, scanfit, dir, dir);
	rc = run(cmd, NULL, &err);
	printf("checked: truncated session -> exit %d: %s", rc, err);
	assert_int_equal(rc, 3);
	assert_non_null(strstr(err, "not valid JSON"));
	free(err);
	assert_false(access("/nonexistent", F_OK) == 0);
	mesh_free(&m);
	annot_free(&a);
}

/* The ICT-FaceKit head (real third-party data), its 68 landmarks written as
 * our annotation file, correspondences from projecting them. */
static void test_ict_head(void **state)
{
	const char *sh = getenv("SHARED_DIR");
	char ict[600], path[700], dir[600], args[1500], *buf = NULL;
	struct mesh m = { 0 };
	struct annotations a;
	struct errbuf eb = { "" };
	size_t len = 0;
	cJSON *lj, *idx, *it;
	int i = 0;

	(void)state;
	snprintf(ict, sizeof(ict), "%s/data/ict-facekit", sh ? sh : "../shared");
	snprintf(path, sizeof(path), "%s/generic_neutral_mesh.obj", ict);
	if (access(path, R_OK)) {
		printf("SKIP: %s absent\n", path);
		skip();
	}
	assert_int_equal(mesh_load(path, &m, &eb), 0);
	m.unit_mm = 10;
	snprintf(path, sizeof(path), "%s/landmarks68.json", ict);
	assert_int_equal(mesh_io_read_file(path, 1 << 20, &buf, &len, &eb), 0);
	lj = cJSON_Parse(buf);
	free(buf);
	idx = cJSON_GetObjectItem(lj, "indices");
	assert_int_equal(cJSON_GetArraySize(idx), 68);
	annot_init(&a);
	cJSON_ArrayForEach(it, idx)
		a.landmarks[i++] = (uint32_t)it->valueint;
	cJSON_Delete(lj);
	a.unit_mm = 10;
	snprintf(dir, sizeof(dir), "%s/ict", tmpdir);
	mkdir(dir, 0755);
	snprintf(path, sizeof(path), "%s/ict.annot.json", dir);
	assert_int_equal(annot_json_save(path, &a, &eb), 0);
	make_scan(dir, &m, &a);
	snprintf(args, sizeof(args), "--model %s/generic_neutral_mesh.obj --annotations %s", ict, path);
	fit_render_export(dir, args, "ICT head");
	mesh_free(&m);
	annot_free(&a);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_default_head),
		cmocka_unit_test(test_ict_head),
	};
	return cmocka_run_group_tests(tests, setup, teardown);
}
