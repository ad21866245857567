/* test_fit_truth.c - the fit's truth harness against the emulator: each
 * landmark's truth pixel is where the emulator's rendered scan shows its
 * dot, the emulator's own ray through that pixel reaches the landmark, and
 * the subjects and metadata are what they claim. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "tests/support/fit_truth.h"

#define TEX_SIZE 1024		/* the subject's texture here: faster to paint */
#define FACE_HALF_COLUMNS 200	/* columns rendered either side of the face */

struct built {
	char dir[64], obj[96], png[96];
	struct fit_truth_subject s;
	struct emu_subject *subj;
	struct emu_optics o;
	struct emu_render_opts r;
	struct scan_meta m;
	struct fit_truth_landmark lm[ANNOT_LANDMARKS];
};

static void build_headgen(struct built *b, unsigned seed)
{
	struct errbuf eb = { { 0 } };
	struct image tex = { 0 };

	snprintf(b->dir, sizeof(b->dir), "/tmp/test_fit_truth.XXXXXX");
	assert_non_null(mkdtemp(b->dir));
	snprintf(b->obj, sizeof(b->obj), "%s/subject.obj", b->dir);
	snprintf(b->png, sizeof(b->png), "%s/subject.png", b->dir);
	assert_int_equal(fit_truth_subject_headgen(seed, &b->s, &eb), 0);
	assert_int_equal(fit_truth_write_obj(b->obj, &b->s.mesh, &eb), 0);
	assert_int_equal(fit_truth_paint(&b->s, TEX_SIZE, &tex), 0);
	assert_int_equal(image_save(b->png, &tex, &eb), 0);
	image_free(&tex);
	b->subj = emu_subject_mesh_new(b->obj, b->png, 1200, &eb);
	if (!b->subj)
		fprintf(stderr, "%s\n", eb.msg);
	assert_non_null(b->subj);
	fit_truth_station(FIT_TRUTH_COLUMNS, &b->o, &b->r, &b->m);
	fit_truth_project(&b->s, b->subj, &b->o, &b->m, b->lm);
}

static void built_free(struct built *b)
{
	emu_subject_free(b->subj);
	fit_truth_subject_free(&b->s);
	unlink(b->obj);
	unlink(b->png);
	rmdir(b->dir);
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

/* The emulator's ray through the truth pixel passes through the landmark
 * (the optics conventions agree), and its first hit is the landmark itself
 * (the placement in the world is the emulator's). */
static void test_truth_rays(void **state)
{
	struct built b;
	double gaps[ANNOT_LANDMARKS], worst_ray = 0;
	int nvis = 0;

	(void)state;
	build_headgen(&b, 11);
	const double us = b.m.camera.slit_x + b.m.camera.slit_width / 2.0;
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		const struct fit_truth_landmark *l = &b.lm[i];
		double org[3], dir[3], t, q[3], d2 = 0;
		double th = b.m.start_deg + l->px * b.m.deg_per_column;

		/* the angle from the column (metadata), the row from y */
		emu_optics_ray(&b.o, th, us, l->py, org, dir);
		t = 0;
		for (int k = 0; k < 3; k++)
			t += (l->world[k] - org[k]) * dir[k];
		for (int k = 0; k < 3; k++) {
			q[k] = org[k] + t * dir[k] - l->world[k];
			d2 += q[k] * q[k];
		}
		worst_ray = fmax(worst_ray, sqrt(d2));
		if (l->visible)
			gaps[nvis++] = fabs(l->hit_gap_mm);
	}
	qsort(gaps, nvis, sizeof(double), cmp_double);
	printf("checked: headgen seed 11: the emulator's ray through each of the 68 truth pixels "
	       "passes %.2g mm <= 1e-6 mm from the landmark; %d visible >= 60, their first hit "
	       "%.3g mm median <= 0.01 mm from the landmark\n", worst_ray, nvis, gaps[nvis / 2]);
	assert_true(worst_ray <= 1e-6);
	assert_true(nvis >= 60);
	assert_true(gaps[nvis / 2] <= 0.01);
	built_free(&b);
}

/* The rendered scan (the emulator's expected texture, columns around the
 * face) shows each isolated landmark's dot within 1 px of its truth pixel. */
static void test_dots_at_truth(void **state)
{
	struct built b;
	struct image scan = { 0 };
	struct fit_truth_landmark part[ANNOT_LANDMARKS];
	struct fit_truth_dot dots[ANNOT_LANDMARKS];
	double errs[ANNOT_LANDMARKS], worst = 0;
	int worst_id = -1;

	(void)state;
	build_headgen(&b, 12);
	/* columns -FACE_HALF_COLUMNS .. +FACE_HALF_COLUMNS of the full scan's grid */
	double start = b.m.start_deg - FACE_HALF_COLUMNS * b.m.deg_per_column;
	assert_int_equal(emu_expected_texture(b.subj, &b.o, &b.r, 2 * FACE_HALF_COLUMNS, start,
					      b.m.deg_per_column, fit_truth_blur_deg(&b.m), &scan), 0);
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		part[i] = b.lm[i];
		double x = b.lm[i].px > b.m.columns / 2.0 ? b.lm[i].px - b.m.columns : b.lm[i].px;
		part[i].px = x + FACE_HALF_COLUMNS;
	}
	int n = fit_truth_check_dots(&scan, 1u << 20, part, dots), k = 0;
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		if (dots[i].checked) {
			errs[k++] = dots[i].err_px;
			if (dots[i].err_px > worst || worst_id < 0) {
				worst = dots[i].err_px;
				worst_id = i;
			}
		}
	qsort(errs, k, sizeof(double), cmp_double);
	printf("checked: headgen seed 12, rendered scan: %d isolated landmark dots >= 40 found "
	       "%.3f px median, %.3f px max (landmark %d) <= 1 px from the truth pixel\n", n,
	       k ? errs[k / 2] : -1, worst, worst_id);
	assert_true(n >= 40);
	assert_true(worst <= 1.0);
	image_free(&scan);
	built_free(&b);
}

/* The metadata is the station's: heights on the axis at pitch * R / f per
 * row, the view centred on the camera height, 360 degrees over the
 * columns, and it passes the scan format's own validation. */
static void test_metadata(void **state)
{
	struct emu_optics o;
	struct emu_render_opts r;
	struct scan_meta m, back;
	struct errbuf eb = { { 0 } };
	char *json = NULL;

	(void)state;
	fit_truth_station(FIT_TRUTH_COLUMNS, &o, &r, &m);
	assert_float_equal(m.mm_per_row, 0.006 * 500 / 2.5, 1e-12);
	assert_float_equal(m.row0_height_mm, 1200 + 120 * 1.2, 1e-9);
	assert_float_equal(m.deg_per_column * m.columns, 360, 1e-9);
	assert_int_equal(m.rows, o.height);
	/* the tool fills the texture's size and hash once the PNG is written */
	m.texture_bytes = 1;
	memset(m.texture_sha256, 'a', 64);
	m.texture_sha256[64] = 0;
	int rc = scanmeta_validate(&m, &eb);
	if (rc)
		printf("scanmeta_validate: %s\n", eb.msg);
	assert_int_equal(rc, 0);
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	assert_int_equal(scanmeta_from_json(json, strlen(json), &back, &eb), 0);
	assert_float_equal(back.mm_per_row, m.mm_per_row, 1e-12);
	assert_float_equal(back.camera.radius_mm, 500, 0);
	free(json);
	printf("checked: metadata %.4f deg/column, %.2f mm/row, row 0 at %.1f mm, valid and "
	       "round-trips\n", m.deg_per_column, m.mm_per_row, m.row0_height_mm);
}

/* Subjects are what the seed says: deterministic, different per seed, the
 * headgen factors within +-12 %. */
static void test_subjects(void **state)
{
	struct fit_truth_subject a, b, c;
	struct errbuf eb = { { 0 } };
	double d_same = 0, d_other = 0;

	(void)state;
	assert_int_equal(fit_truth_subject_headgen(3, &a, &eb), 0);
	assert_int_equal(fit_truth_subject_headgen(3, &b, &eb), 0);
	assert_int_equal(fit_truth_subject_headgen(4, &c, &eb), 0);
	for (int i = 0; i < a.nfactors; i++) {
		assert_true(fabs(a.factors[i] - 1) <= 0.12 + 1e-12);
		d_same = fmax(d_same, fabs(a.factors[i] - b.factors[i]));
		d_other = fmax(d_other, fabs(a.factors[i] - c.factors[i]));
	}
	assert_true(d_same == 0);
	assert_true(d_other > 0.01);
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		assert_true(a.landmarks[i] < a.mesh.nverts);
	printf("checked: headgen seed 3 twice identical, seed 4 differs by up to %.3f in a factor; "
	       "%d factors within +-12 %%, 68 landmark ids in range\n", d_other, a.nfactors);
	fit_truth_subject_free(&a);
	fit_truth_subject_free(&b);
	fit_truth_subject_free(&c);
}

/* How many texels of an n x n raster of [0, 1)^2 (u taken mod 1, as the
 * emulator samples: board/emu/emu_subject_mesh.c) are covered by triangles
 * of m that put them more than tol_mm apart on the head; *covered: texels
 * covered at all. */
static uint32_t uv_conflicts(const struct mesh *m, int n, double tol_mm, uint32_t *covered)
{
	float *at = malloc(sizeof(float) * 3 * (size_t)n * n);
	uint8_t *set = calloc((size_t)n * n, 1);
	uint32_t bad = 0, cov = 0;

	assert_non_null(at);
	assert_non_null(set);
	for (uint32_t t = 0; t < m->ntris; t++) {
		double uv[3][2], p[3][3];

		for (int k = 0; k < 3; k++) {
			float u[2];

			mesh_corner_uv(m, t, k, u);
			uv[k][0] = u[0] * n;
			uv[k][1] = u[1] * n;
			for (int q = 0; q < 3; q++)
				p[k][q] = m->pos[3 * (size_t)m->tris[3 * t + k] + q] * m->unit_mm;
		}
		double sh = floor(fmin(uv[0][0], fmin(uv[1][0], uv[2][0])) / n) * n;
		for (int k = 0; k < 3; k++)
			uv[k][0] -= sh;
		double det = (uv[1][0] - uv[0][0]) * (uv[2][1] - uv[0][1]) -
			     (uv[2][0] - uv[0][0]) * (uv[1][1] - uv[0][1]);
		if (fabs(det) < 1e-12)
			continue;
		int x0 = (int)floor(fmin(uv[0][0], fmin(uv[1][0], uv[2][0])));
		int x1 = (int)ceil(fmax(uv[0][0], fmax(uv[1][0], uv[2][0])));
		int y0 = (int)floor(fmin(uv[0][1], fmin(uv[1][1], uv[2][1])));
		int y1 = (int)ceil(fmax(uv[0][1], fmax(uv[1][1], uv[2][1])));
		for (int y = y0 < 0 ? 0 : y0; y <= y1 && y < n; y++)
			for (int x = x0 < 0 ? 0 : x0; x <= x1 && x < n; x++) {
				double cx = x + 0.5, cy = y + 0.5, q[3];
				double b1 = ((cx - uv[0][0]) * (uv[2][1] - uv[0][1]) -
					     (uv[2][0] - uv[0][0]) * (cy - uv[0][1])) / det;
				double b2 = ((uv[1][0] - uv[0][0]) * (cy - uv[0][1]) -
					     (cx - uv[0][0]) * (uv[1][1] - uv[0][1])) / det;
				double b0 = 1 - b1 - b2;
				size_t i = (size_t)y * n + x;

				if (b0 < 0 || b1 < 0 || b2 < 0)
					continue;
				for (int k = 0; k < 3; k++)
					q[k] = b0 * p[0][k] + b1 * p[1][k] + b2 * p[2][k];
				if (!set[i]) {
					set[i] = 1;
					cov++;
					for (int k = 0; k < 3; k++)
						at[3 * i + k] = (float)q[k];
					continue;
				}
				double d2 = 0;
				for (int k = 0; k < 3; k++)
					d2 += (q[k] - at[3 * i + k]) * (q[k] - at[3 * i + k]);
				if (d2 > tol_mm * tol_mm && set[i] == 1) {
					set[i] = 2;	/* counted once */
					bad++;
				}
			}
	}
	free(at);
	free(set);
	*covered = cov;
	return bad;
}

static void test_ict_subject(void **state)
{
	struct fit_truth_subject a, g;
	struct errbuf eb = { { 0 } };
	int rc;

	(void)state;
	rc = fit_truth_subject_ict(1, NULL, &a, &eb);
	if (rc == -ENOENT) {
		printf("SKIP: %s\n", eb.msg);
		skip();
	}
	assert_int_equal(rc, 0);
	/* the same seed, no weights: compare against the mix's definition by
	 * rebuilding with seed 1 and checking the displacement is the size of
	 * the published modes (RMS 0.07..0.38 cm each, w ~ N(0,1)) */
	assert_int_equal(fit_truth_subject_ict(1, NULL, &g, &eb), 0);
	double same = 0;
	for (uint32_t i = 0; i < 3 * a.mesh.nverts; i++)
		same = fmax(same, fabs(a.mesh.pos[i] - g.mesh.pos[i]));
	assert_true(same == 0);
	fit_truth_subject_free(&g);
	assert_int_equal(fit_truth_subject_ict(2, NULL, &g, &eb), 0);
	double rms = 0;
	for (uint32_t i = 0; i < a.mesh.nverts; i++)
		for (int k = 0; k < 3; k++) {
			double d = (a.mesh.pos[3 * i + k] - g.mesh.pos[3 * i + k]) * 10;
			rms += d * d;
		}
	rms = sqrt(rms / a.mesh.nverts);
	printf("checked: ICT seeds 1 and 2: %u vertices, deterministic, %.2f mm RMS apart "
	       "(in 1..15 mm)\n", a.mesh.nverts, rms);
	assert_true(rms > 1 && rms < 15);
	/* ICT-FaceKit's material tiles (face, head, gums, teeth; eyeballs over
	 * the face) share one subject texture only once packed apart: else the
	 * face's paint also lands on the neck and the eyeballs' on the face */
	uint32_t covered, bad = uv_conflicts(&a.mesh, 512, 5.0, &covered);
	printf("checked: ICT subject texture: %u of %u covered texels (512 x 512, u mod 1) map to "
	       "places on the head more than 5 mm apart (0 allowed)\n", bad, covered);
	assert_true(covered > 512 * 512 / 4);
	assert_int_equal(bad, 0);
	fit_truth_subject_free(&a);
	fit_truth_subject_free(&g);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_metadata),
		cmocka_unit_test(test_subjects),
		cmocka_unit_test(test_truth_rays),
		cmocka_unit_test(test_dots_at_truth),
		cmocka_unit_test(test_ict_subject),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
