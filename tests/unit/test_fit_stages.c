/* test_fit_stages.c - the fit stages on the built-in head: placement and scale recovered from exact marks, the free-form deformation's contract, and bad input refused with the session unchanged.
 *
 * The marks' pixels are computed here from the station geometry of
 * common/scanmeta.h written out independently (a camera at radius R and
 * height H turned to the point's angle; a row's height is where the ray
 * meets the axis), not with host/geom/project.c.
 */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "host/fit/fit_place.h"
#include "host/fit/freeform.h"
#include "host/head/headgen.h"
#include "host/geom/project.h"
#include "host/session/session.h"
#include "session_fixture.h"

#define TW 1024
#define TH 480
#define CAM_R 500.0
#define CAM_H 1200.0

static void meta_init(struct scan_meta *m)
{
	memset(m, 0, sizeof(*m));
	m->format = SCANMETA_FORMAT;
	m->start_deg = -180;
	m->range_deg = 360;
	m->columns = m->columns_per_rev = TW;
	m->rows = TH;
	m->deg_per_column = 360.0 / TW;
	m->row0_height_mm = CAM_H + TH / 2 * 0.6;
	m->mm_per_row = 0.6;
	m->camera.height_mm = CAM_H;
	m->camera.radius_mm = CAM_R;
}

/* A subject pose: the model scaled about c, turned by yaw about the
 * vertical, its axis point (ax, az) on the station's axis, model y = 0 at
 * height h0; all in model units (cm) except h0 (mm). */
struct pose {
	double s[3], c[3], yaw_deg, ax, az, h0;
};

/* The pixel where the station sees model point v under pose q. */
static void truth_pixel(const struct scan_meta *m, const struct pose *q, const float *v,
			double px[2])
{
	double p[3], dx, dz, a, r, h, hax, y = q->yaw_deg * M_PI / 180;

	for (int k = 0; k < 3; k++)
		p[k] = q->c[k] + q->s[k] * (v[k] - q->c[k]);
	dx = 10 * (p[0] - q->ax);
	dz = 10 * (p[2] - q->az);
	/* the station frame: angle around the axis from the front, counter-clockwise */
	a = atan2(dx * cos(y) + dz * sin(y), -dx * sin(y) + dz * cos(y)) * 180 / M_PI;
	r = hypot(dx, dz);
	h = q->h0 + 10 * p[1];
	hax = CAM_H + (h - CAM_H) * CAM_R / (CAM_R - r);
	px[0] = (a - m->start_deg) / m->deg_per_column;
	px[1] = (m->row0_height_mm - hax) / m->mm_per_row;
}

/* The subject's own shape: the model, or the model with a smooth bump
 * that no proportion of the head expresses (lowered by bump_cm at landmark
 * bump_lm, fading to nothing bump_r_cm away). */
struct bump {
	int lm;
	double cm, r_cm;
};

static void bumped(const struct session *s, const struct bump *b, const float *v, float out[3])
{
	memcpy(out, v, 3 * sizeof(float));
	if (b && b->cm != 0) {
		const float *c = &s->model.pos[3 * s->annot.landmarks[b->lm]];
		double d = sqrt((v[0] - c[0]) * (v[0] - c[0]) + (v[1] - c[1]) * (v[1] - c[1]) +
				(v[2] - c[2]) * (v[2] - c[2])), t = d / b->r_cm;
		if (t < 1)
			out[1] -= (float)(b->cm * (1 - t * t) * (1 - t * t));
	}
}

static struct session *subject_session_bumped(const struct pose *q, const struct bump *b,
					      uint32_t *nmarks)
{
	struct session *s = session_new();
	struct session_corr c[ANNOT_LANDMARKS];
	struct errbuf eb = { "" };
	uint32_t n = 0;

	assert_non_null(s);
	assert_int_equal(session_load_model(s, NULL, NULL, &eb), 0);
	assert_int_equal(image_alloc(&s->texture, TW, TH, 3), 0);
	meta_init(&s->meta);
	s->has_meta = 1;
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t v = s->annot.landmarks[i], j;
		double px[2];
		for (j = 0; j < n && c[j].vertex != v; j++)
			;
		if (j < n)
			continue;
		float tv[3];
		bumped(s, b, &s->model.pos[3 * v], tv);
		truth_pixel(&s->meta, q, tv, px);
		c[n].vertex = v;
		c[n].x = px[0];
		c[n].y = px[1];
		n++;
	}
	assert_int_equal(session_corr_set_all(s, c, n, &eb), 0);
	*nmarks = n;
	return s;
}

static struct session *subject_session(const struct pose *q, uint32_t *nmarks)
{
	return subject_session_bumped(q, NULL, nmarks);
}

static void test_place_recovers_pose(void **state)
{
	struct pose q = { { 1.04, 1.04, 1.04 }, { 0, 0, 0 }, 4.0, 0.3, -1.1, 1180 };
	uint32_t n, *verts;
	struct session *s;
	struct project p;
	struct fit_place_result r;
	struct errbuf eb = { "" };
	double *px, maxe = 0;
	float *pos;

	(void)state;
	s = subject_session(&q, &n);
	verts = malloc(n * sizeof(*verts));
	px = malloc(2 * n * sizeof(*px));
	for (uint32_t i = 0; i < n; i++) {
		verts[i] = s->st.corr[i].vertex;
		px[2 * i] = s->st.corr[i].x;
		px[2 * i + 1] = s->st.corr[i].y;
	}
	/* the scale centre is the marks' centroid: put the truth's there too */
	for (uint32_t i = 0; i < n; i++)
		for (int k = 0; k < 3; k++)
			q.c[k] += s->model.pos[3 * verts[i] + k] / n;
	for (uint32_t i = 0; i < n; i++)
		truth_pixel(&s->meta, &q, &s->model.pos[3 * verts[i]], &px[2 * i]);
	assert_int_equal(project_cylinder_init(&p, &s->meta, s->model.unit_mm, &eb), 0);
	assert_int_equal(fit_place(&p, s->model.pos, verts, px, n, 0, &r, &eb), 0);
	pos = malloc(3 * sizeof(float) * s->model.nverts);
	memcpy(pos, s->model.pos, 3 * sizeof(float) * s->model.nverts);
	fit_place_apply_scale(&r, pos, s->model.nverts);
	for (uint32_t i = 0; i < n; i++) {
		double e[2];
		project_point(&p, &pos[3 * verts[i]], e);
		maxe = fmax(maxe, hypot(project_unwrap_near(&p, px[2 * i], e[0]) - e[0],
					e[1] - px[2 * i + 1]));
	}
	printf("checked: placement from %u exact marks: scale %.4f %.4f %.4f (true 1.04 1.04 1.04), "
	       "yaw %.3f deg (4), axis (%.3f, %.3f) cm (0.3, -1.1), height %.2f mm (1180); "
	       "reprojection max %.4f px; ray distance before %.1f mm, after %.3f mm\n", n,
	       r.scale[0], r.scale[1], r.scale[2], r.yaw_deg, r.axis_x, r.axis_z, r.height0_mm,
	       maxe, r.before.median_mm, r.after.median_mm);
	/* a slit scan sees angles: width and depth are held to the height
	 * (fit_place.h), so an isotropic truth is what is recoverable */
	assert_true(fabs(r.scale[1] - 1.04) < 0.005);
	assert_true(fabs(r.scale[0] - 1.04) < 0.01 && fabs(r.scale[2] - 1.04) < 0.01);
	assert_true(fabs(r.yaw_deg - 4.0) < 0.1);
	assert_true(fabs(r.height0_mm - 1180) < 2.0);
	assert_true(maxe < 0.1);
	assert_true(r.before.median_mm > 10 * r.after.median_mm);
	free(pos);
	free(verts);
	free(px);
	session_free(s);
}

static void test_place_bad_input(void **state)
{
	struct session *s;
	struct project p;
	struct fit_place_result r;
	struct errbuf eb = { "" };
	struct pose q = { { 1, 1, 1 }, { 0, 0, 0 }, 0, 0, 0, 1200 };
	uint32_t n, verts[8];
	double px[16];

	(void)state;
	s = subject_session(&q, &n);
	assert_int_equal(project_cylinder_init(&p, &s->meta, s->model.unit_mm, &eb), 0);
	for (int i = 0; i < 8; i++) {
		verts[i] = s->st.corr[i].vertex;
		px[2 * i] = s->st.corr[i].x;
		px[2 * i + 1] = s->st.corr[i].y;
	}
	assert_int_equal(fit_place(&p, s->model.pos, verts, px, 3, 0, &r, &eb), -EINVAL);
	printf("checked: 3 marks -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "at least 4"));
	px[5] = NAN;
	assert_int_equal(fit_place(&p, s->model.pos, verts, px, 8, 0, &r, &eb), -EINVAL);
	printf("checked: NaN -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "mark 2"));
	/* jaw 0..7 lie at different heights; four vertices of one row do not */
	for (int i = 0; i < 4; i++)
		verts[i] = s->annot.landmarks[48 + 6 * (i & 1)];
	px[5] = 100;
	assert_int_equal(fit_place(&p, s->model.pos, verts, px, 4, 0, &r, &eb), -EDOM);
	printf("checked: marks at one height -> \"%s\"\n", eb.msg);
	session_free(s);
}

static void test_freeform_contract(void **state)
{
	struct headgen_params hp;
	struct mesh m = { 0 };
	struct annotations a;
	struct errbuf eb = { "" };
	struct freeform *f;
	struct freeform_report r;
	uint32_t verts[6];
	double tgt[18], maxe = 0, back = 0;
	float *out;
	uint32_t far_v = 0;

	(void)state;
	headgen_params_default(&hp);
	assert_int_equal(headgen_build(&hp, &m, &a, &eb), 0);
	f = freeform_new(&m, &eb);
	assert_non_null(f);
	const int lms[6] = { 30, 36, 45, 48, 54, 8 };
	for (int i = 0; i < 6; i++) {
		verts[i] = a.landmarks[lms[i]];
		for (int k = 0; k < 3; k++)
			tgt[3 * i + k] = m.pos[3 * verts[i] + k] + (k == 2 ? 0.2 : k == 0 ? 0.1 * (i - 2) : 0);
	}
	/* the vertex farthest behind the face */
	for (uint32_t v = 0; v < m.nverts; v++)
		if (m.pos[3 * v + 2] < m.pos[3 * far_v + 2])
			far_v = v;
	assert_int_equal(freeform_set_marks(f, verts, 6, &eb), 0);
	out = malloc(3 * sizeof(float) * m.nverts);
	assert_int_equal(freeform_solve(f, m.pos, tgt, out, &r, &eb), 0);
	for (int i = 0; i < 6; i++)
		for (int k = 0; k < 3; k++)
			maxe = fmax(maxe, fabs(out[3 * verts[i] + k] - tgt[3 * i + k]) * 10);
	for (int k = 0; k < 3; k++)
		back = fmax(back, fabs(out[3 * far_v + k] - m.pos[3 * far_v + k]) * 10);
	printf("checked: 6 marks pulled 1-3 mm: each within %.4f mm of its target, the back of the "
	       "head (~200 mm away, reach %.0f mm) moved %.4f mm (< 0.25), %u folds, scale %.2f\n",
	       maxe, FREEFORM_REACH_MM, back, r.flipped, r.scale);
	assert_true(maxe < 0.05);
	assert_true(back < 0.25);
	assert_int_equal(r.flipped, 0);
	assert_true(r.scale == 1.0);
	/* one target moved: a back-substitution follows it */
	tgt[0] += 0.15;
	assert_int_equal(freeform_set_marks(f, verts, 6, &eb), 0);
	assert_int_equal(freeform_solve(f, m.pos, tgt, out, &r, &eb), 0);
	printf("checked: moved target: the nose tip follows to %.4f mm\n",
	       fabs(out[3 * verts[0]] - tgt[0]) * 10);
	assert_true(fabs(out[3 * verts[0]] - tgt[0]) * 10 < 0.05);
	verts[2] = m.nverts;
	assert_int_equal(freeform_set_marks(f, verts, 6, &eb), -EINVAL);
	printf("checked: a vertex out of range -> \"%s\"\n", eb.msg);
	free(out);
	freeform_free(f);
	mesh_free(&m);
	annot_free(&a);
}

/* A mark set changed by a few vertices (rank-1 updates and downdates of the
 * factor) solves as a fresh factorisation of that set does: the reference is
 * a second free-form object that only ever saw the final set. */
static void test_freeform_modified_marks(void **state)
{
	struct headgen_params hp;
	struct mesh m = { 0 };
	struct annotations a;
	struct errbuf eb = { "" };
	struct freeform *f, *g;
	const int first[6] = { 30, 36, 45, 48, 54, 8 };
	const int then[7] = { 30, 45, 48, 8, 17, 26, 57 };	/* 36, 54 out; 17, 26, 57 in */
	uint32_t v1[6], v2[7];
	double t1[18], t2[21], maxd = 0, moved = 0;
	float *out_f, *out_g;

	(void)state;
	headgen_params_default(&hp);
	assert_int_equal(headgen_build(&hp, &m, &a, &eb), 0);
	f = freeform_new(&m, &eb);
	g = freeform_new(&m, &eb);
	assert_non_null(f);
	assert_non_null(g);
	for (int i = 0; i < 6; i++) {
		v1[i] = a.landmarks[first[i]];
		for (int k = 0; k < 3; k++)
			t1[3 * i + k] = m.pos[3 * v1[i] + k] + (k == 2 ? 0.2 : 0);
	}
	for (int i = 0; i < 7; i++) {
		v2[i] = a.landmarks[then[i]];
		for (int k = 0; k < 3; k++)
			t2[3 * i + k] = m.pos[3 * v2[i] + k] + (k == 1 ? -0.15 : k == 0 ? 0.05 * i : 0);
	}
	out_f = malloc(3 * sizeof(float) * m.nverts);
	out_g = malloc(3 * sizeof(float) * m.nverts);
	assert_int_equal(freeform_set_marks(f, v1, 6, &eb), 0);
	assert_int_equal(freeform_solve_linear(f, m.pos, t1, out_f, &eb), 0);
	assert_int_equal(freeform_set_marks(f, v2, 7, &eb), 0);	/* modified in place */
	assert_int_equal(freeform_solve_linear(f, m.pos, t2, out_f, &eb), 0);
	assert_int_equal(freeform_set_marks(g, v2, 7, &eb), 0);	/* factored afresh */
	assert_int_equal(freeform_solve_linear(g, m.pos, t2, out_g, &eb), 0);
	for (uint32_t i = 0; i < 3 * m.nverts; i++) {
		maxd = fmax(maxd, fabs((double)out_f[i] - out_g[i]) * 10);
		moved = fmax(moved, fabs((double)out_g[i] - m.pos[i]) * 10);
	}
	printf("checked: 2 marks out and 3 in by up/downdates of the factor: the field differs "
	       "from a fresh factorisation of the new set by at most %.2g mm (moves up to %.2f mm)\n",
	       maxd, moved);
	assert_true(moved > 1.0);
	assert_true(maxd < 1e-4);
	free(out_f);
	free(out_g);
	freeform_free(f);
	freeform_free(g);
	mesh_free(&m);
	annot_free(&a);
}

/* The robust pull's cached columns of A^-1 (kept while the factor is)
 * give what a fresh object computes: the second solve of f reuses them,
 * g solves the same targets from nothing. */
static void test_freeform_robust_cache(void **state)
{
	struct headgen_params hp;
	struct mesh m = { 0 };
	struct annotations a;
	struct errbuf eb = { "" };
	struct freeform *f, *g;
	struct freeform_report rf, rg;
	const uint32_t nose = 30;	/* the nose tip's landmark */
	uint32_t verts[ANNOT_LANDMARKS];
	double tgt[3 * ANNOT_LANDMARKS], maxd = 0, moved = 0;
	float *of, *og;

	(void)state;
	headgen_params_default(&hp);
	assert_int_equal(headgen_build(&hp, &m, &a, &eb), 0);
	f = freeform_new(&m, &eb);
	g = freeform_new(&m, &eb);
	assert_non_null(f);
	assert_non_null(g);
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		verts[i] = a.landmarks[i];
		for (int k = 0; k < 3; k++)
			tgt[3 * i + k] = m.pos[3 * verts[i] + k] + (k == 1 ? 0.1 : 0);
	}
	tgt[3 * nose] += 4.0;	/* the nose tip 40 mm aside: folds when pulled all the way */
	of = malloc(3 * sizeof(float) * m.nverts);
	og = malloc(3 * sizeof(float) * m.nverts);
	assert_int_equal(freeform_set_marks(f, verts, ANNOT_LANDMARKS, &eb), 0);
	assert_int_equal(freeform_solve_robust(f, m.pos, tgt, NULL, 0.9, of, &rf, NULL, &eb), 0);
	assert_int_equal(rf.ndown, 1);
	tgt[3 * nose + 1] += 0.3;	/* a drag, and a mouth corner 20 mm aside: one cached column, one new */
	tgt[3 * 48] -= 2.0;
	assert_int_equal(freeform_set_marks(f, verts, ANNOT_LANDMARKS, &eb), 0);
	assert_int_equal(freeform_solve_robust(f, m.pos, tgt, NULL, 0.9, of, &rf, NULL, &eb), 0);
	assert_int_equal(freeform_set_marks(g, verts, ANNOT_LANDMARKS, &eb), 0);
	assert_int_equal(freeform_solve_robust(g, m.pos, tgt, NULL, 0.9, og, &rg, NULL, &eb), 0);
	for (uint32_t i = 0; i < 3 * m.nverts; i++) {
		maxd = fmax(maxd, fabs((double)of[i] - og[i]) * 10);
		moved = fmax(moved, fabs((double)og[i] - m.pos[i]) * 10);
	}
	printf("checked: nose tip pulled 40 mm aside among 68 marks: held back; then with a mouth "
	       "corner 20 mm aside too (%u of %u examined held back), moves up to %.2f mm; the solve "
	       "with a cached column differs from a fresh one by %.2g mm (< 1e-4)\n", rg.ndown,
	       rf.nexamined, moved, maxd);
	assert_int_equal(rf.nexamined, 2);
	assert_int_equal(rg.ndown, 2);
	assert_true(moved > 1.0);
	assert_true(maxd < 1e-4);
	free(of);
	free(og);
	freeform_free(f);
	freeform_free(g);
	mesh_free(&m);
	annot_free(&a);
}

/* Bad marks are refused naming the stage and the mark; the session, its
 * state and its last result, stay as they were. */
static void test_fit_bad_marks(void **state)
{
	struct pose q = { { 1.03, 1.0, 0.98 }, { 0, 0, 0 }, 2.0, 0.1, -0.5, 1190 };
	struct session_state before = { 0 };
	struct errbuf eb = { "" };
	struct session *s;
	uint32_t n, id36 = 0;
	double x0;
	float *pos0;

	(void)state;
	s = subject_session(&q, &n);
	assert_int_equal(session_fit(s, &eb), 0);
	assert_true(s->result.valid);
	printf("checked: fit of a posed subject: overall %.2f -> %.3f px, patch correction max %.3f px\n",
	       s->result.res[s->result.nres - 1].rms_before, s->result.res[s->result.nres - 1].rms_after,
	       s->result.patch_max_px);
	assert_true(s->result.res[s->result.nres - 1].rms_after < 0.1 *
		    s->result.res[s->result.nres - 1].rms_before);
	pos0 = malloc(3 * sizeof(float) * s->result.mesh.nverts);
	memcpy(pos0, s->result.mesh.pos, 3 * sizeof(float) * s->result.mesh.nverts);

	/* the right outer eye corner marked on the back of the head */
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (s->st.corr[i].vertex == s->annot.landmarks[36])
			id36 = s->st.corr[i].id;
	x0 = s->st.corr[session_corr_find(s, id36)].x;
	assert_int_equal(session_corr_move(s, id36, fmod(x0 + TW / 2.0, TW),
					   s->st.corr[session_corr_find(s, id36)].y, &eb), 0);
	assert_int_equal(session_state_copy(&before, &s->st), 0);
	assert_int_equal(session_fit(s, &eb), -EINVAL);
	printf("checked: eye corner marked half a turn away -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "place:"));
	assert_non_null(strstr(eb.msg, "wrong side"));
	assert_true(fix_state_equal(&before, &s->st));
	assert_false(s->result.valid);	/* stale since the move, and still the old mesh */
	assert_memory_equal(pos0, s->result.mesh.pos, 3 * sizeof(float) * s->result.mesh.nverts);
	session_state_free(&before);
	assert_int_equal(session_undo(s, NULL), 0);

	/* one vertex marked at two places far apart */
	{
		uint32_t id;
		const struct session_corr *c0 = &s->st.corr[0];
		assert_int_equal(session_corr_add(s, c0->vertex, c0->x + 40, c0->y, &id, &eb), 0);
		assert_int_equal(session_fit(s, &eb), -EINVAL);
		printf("checked: one vertex marked twice 40 px apart -> \"%s\"\n", eb.msg);
		assert_non_null(strstr(eb.msg, "same vertex"));
		assert_int_equal(session_undo(s, NULL), 0);
	}
	/* stages: only some run, undoably */
	assert_int_equal(session_set_stages(s, 1u << SESSION_STAGE_PLACE, 0, &eb), 0);
	assert_int_equal(session_fit(s, &eb), 0);
	printf("checked: place only: place ran %d, deform ran %d, overall after %.3f px\n",
	       s->result.stage[SESSION_STAGE_PLACE].ran, s->result.stage[SESSION_STAGE_DEFORM].ran,
	       s->result.res[s->result.nres - 1].rms_after);
	assert_true(s->result.stage[SESSION_STAGE_PLACE].ran);
	assert_false(s->result.stage[SESSION_STAGE_DEFORM].ran);
	assert_int_equal(session_set_stages(s, 0, 0, &eb), -EINVAL);
	assert_int_equal(session_undo(s, NULL), 0);
	assert_int_equal(s->st.stages.mask, 0);
	{
		uint32_t mask;
		assert_int_equal(session_stages_parse("deform,place", &mask, &eb), 0);
		assert_int_equal(mask, (1u << SESSION_STAGE_PLACE) | (1u << SESSION_STAGE_DEFORM));
		assert_int_equal(session_stages_parse("place,nose", &mask, &eb), -EINVAL);
		printf("checked: --stages place,nose -> \"%s\"\n", eb.msg);
		assert_non_null(strstr(eb.msg, "\"nose\""));
	}
	free(pos0);
	session_free(s);
}

/* Triangles of the fitted mesh whose normal turned over against the model
 * (needles, altitude under FREEFORM_SLIVER of the longest edge, excepted). */
static uint32_t fitted_flips(const struct session *s)
{
	const struct mesh *a = &s->model, *b = &s->result.mesh;
	uint32_t nf = 0;

	for (uint32_t t = 0; t < a->ntris; t++) {
		const uint32_t *tr = &a->tris[3 * t];
		double na[3], nb[3], l2 = 0, u[3], w[3];
		for (int m = 0; m < 2; m++) {
			const float *p = m ? b->pos : a->pos;
			for (int k = 0; k < 3; k++) {
				u[k] = p[3 * tr[1] + k] - p[3 * tr[0] + k];
				w[k] = p[3 * tr[2] + k] - p[3 * tr[0] + k];
			}
			double *n = m ? nb : na;
			n[0] = u[1] * w[2] - u[2] * w[1];
			n[1] = u[2] * w[0] - u[0] * w[2];
			n[2] = u[0] * w[1] - u[1] * w[0];
		}
		for (int e = 0; e < 3; e++) {
			const float *p = &a->pos[3 * tr[e]], *q = &a->pos[3 * tr[(e + 1) % 3]];
			double d = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
				   (p[2] - q[2]) * (p[2] - q[2]);
			l2 = fmax(l2, d);
		}
		if (na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2] < 0 &&
		    sqrt(na[0] * na[0] + na[1] * na[1] + na[2] * na[2]) >= FREEFORM_SLIVER * l2)
			nf++;
	}
	return nf;
}

/* Pixel distance of each mark from where the fitted mesh projects its vertex. */
static void mark_px(const struct session *s, double *err)
{
	for (uint32_t i = 0; i < s->st.ncorr; i++) {
		const struct session_corr *c = &s->st.corr[i];
		double q[2], dx;
		project_point(&s->result.proj, &s->result.mesh.pos[3 * c->vertex], q);
		dx = fabs(q[0] - c->x);
		dx = fmin(dx, TW - dx);
		err[i] = hypot(dx, q[1] - c->y);
	}
}

/* Exact marks of a subject the head's proportions cannot follow (a jaw
 * lowered 20 mm on one side) are still far from their rays after place and
 * shape; the free-form stage pulls every one onto its ray. */
static void test_fit_far_exact_marks(void **state)
{
	struct pose q = { { 1.0, 1.0, 1.0 }, { 0, 0, 0 }, 4.0, 0.0, -0.4, 1195 };
	struct bump b = { 4, 2.0, 5.0 };
	struct errbuf eb = { "" };
	struct session *s;
	double err[ANNOT_LANDMARKS], mx = 0;
	uint32_t n;

	(void)state;
	s = subject_session_bumped(&q, &b, &n);
	assert_int_equal(session_fit(s, &eb), 0);
	mark_px(s, err);
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		mx = fmax(mx, err[i]);
	printf("checked: jaw lowered 20 mm on one side: after shape the marks are up to %.1f mm "
	       "from their rays (> 9); after deform %.3f mm, every mark within %.3f px of its "
	       "pixel (< 0.1), %u folded triangles; deform: %s\n",
	       s->result.stage[SESSION_STAGE_SHAPE].ray_max_mm,
	       s->result.stage[SESSION_STAGE_DEFORM].ray_max_mm, mx, fitted_flips(s),
	       s->result.stage[SESSION_STAGE_DEFORM].change);
	assert_true(s->result.stage[SESSION_STAGE_SHAPE].ray_max_mm > 9);
	assert_true(s->result.stage[SESSION_STAGE_DEFORM].ray_max_mm < 0.1);
	assert_true(mx < 0.1);
	assert_int_equal(fitted_flips(s), 0);
	session_free(s);
}

/* One mark far off (the nose tip marked 60 px, about 35 mm, to the side: a
 * bad automatic landmark) would fold the mesh if pulled all the way (about
 * 60 triangles, then damped around the fold, which loosens its neighbours'
 * marks by up to 0.45 px): it is held back, nothing folds, and every other
 * mark lands exactly. */
static void test_fit_bad_mark_held_back(void **state)
{
	struct pose q = { { 1.03, 1.0, 0.98 }, { 0, 0, 0 }, 2.0, 0.1, -0.5, 1190 };
	struct errbuf eb = { "" };
	struct session *s;
	double err[ANNOT_LANDMARKS + 1], mx = 0;
	uint32_t n, bad = 0;

	(void)state;
	s = subject_session(&q, &n);
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (s->st.corr[i].vertex == s->annot.landmarks[30])
			bad = i;
	assert_int_equal(session_corr_move(s, s->st.corr[bad].id, s->st.corr[bad].x + 60,
					   s->st.corr[bad].y, &eb), 0);
	assert_int_equal(session_fit(s, &eb), 0);
	mark_px(s, err);
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (i != bad)
			mx = fmax(mx, err[i]);
	printf("checked: nose tip marked 60 px aside: %u folded triangles (0), none damped, the "
	       "other %u marks within %.3f px (< 0.05), the bad one %.1f px off (held back: > 5); "
	       "deform: %s\n",
	       fitted_flips(s), s->st.ncorr - 1, mx, err[bad],
	       s->result.stage[SESSION_STAGE_DEFORM].change);
	assert_int_equal(fitted_flips(s), 0);
	assert_null(strstr(s->result.stage[SESSION_STAGE_DEFORM].change, "damping"));
	assert_true(mx < 0.05);
	assert_true(err[bad] > 5);
	session_free(s);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_place_recovers_pose),
		cmocka_unit_test(test_place_bad_input),
		cmocka_unit_test(test_freeform_contract),
		cmocka_unit_test(test_freeform_modified_marks),
		cmocka_unit_test(test_freeform_robust_cache),
		cmocka_unit_test(test_fit_bad_marks),
		cmocka_unit_test(test_fit_far_exact_marks),
		cmocka_unit_test(test_fit_bad_mark_held_back),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
