/* test_session_fit.c - fitting, remapping, template overrides, picking and undo on the default head with a metric scan. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "host/geom/project.h"
#include "host/session/session.h"

#define TW 1024
#define TH 512

static void meta_init(struct scan_meta *m)
{
	memset(m, 0, sizeof(*m));
	m->format = SCANMETA_FORMAT;
	m->start_deg = -180;
	m->range_deg = 360;
	m->columns = m->columns_per_rev = TW;
	m->rows = TH;
	m->deg_per_column = 360.0 / TW;
	m->row0_height_mm = 1400;
	m->mm_per_row = 0.8;
	m->camera.height_mm = 1400 - TH / 2 * 0.8;
	m->camera.radius_mm = 600;
}

/* A session on the built-in head with a metric scan and 68 landmark
 * correspondences: the model's own projections, the lower lip 4 px lower. */
static struct session *make_session(void)
{
	struct session *s = session_new();
	struct session_corr c[68];
	struct project p;
	struct errbuf eb = { "" };
	uint32_t n = 0;

	assert_non_null(s);
	assert_int_equal(session_load_model(s, NULL, NULL, &eb), 0);
	assert_int_equal(image_alloc(&s->texture, TW, TH, 3), 0);
	meta_init(&s->meta);
	s->has_meta = 1;
	assert_int_equal(project_cylinder_init(&p, &s->meta, s->model.unit_mm, &eb), 0);
	for (int i = 0; i < 68; i++) {
		uint32_t v = s->annot.landmarks[i], j;
		double px[2];
		for (j = 0; j < n && c[j].vertex != v; j++)
			;
		if (j < n)
			continue;
		project_point(&p, &s->model.pos[3 * v], px);
		c[n].vertex = v;
		c[n].x = project_wrap_x(&p, px[0]);
		c[n].y = px[1] + (i >= 55 && i <= 59 ? 4 : 0);
		n++;
	}
	assert_int_equal(session_corr_set_all(s, c, n, &eb), 0);
	return s;
}

static const struct session_residual *res_of(const struct session *s, const char *name)
{
	for (uint32_t i = 0; i < s->result.nres; i++)
		if (!strcmp(s->result.res[i].name, name))
			return &s->result.res[i];
	return NULL;
}

static void test_fit_remap_undo(void **state)
{
	struct session *s = make_session();
	struct errbuf eb = { "" };
	const struct session_residual *m, *all;
	float *pos_fit, u_before;
	uint32_t lip = s->annot.landmarks[57];
	int k;

	(void)state;
	assert_int_equal(session_fit(s, &eb), 0);
	m = res_of(s, "mouth");
	all = res_of(s, "overall");
	assert_non_null(m);
	assert_non_null(all);
	printf("checked: fit valid %d, %u mapped vertices, mouth rms %.2f -> %.2f px, overall "
	       "%.2f -> %.2f px (lower lip marked 4 px low)\n", s->result.valid, s->result.nmapped,
	       m->rms_before, m->rms_after, all->rms_before, all->rms_after);
	assert_true(s->result.valid);
	assert_true(s->result.nmapped > 100);
	assert_non_null(s->result.mesh.uv);
	assert_true(m->rms_before > 0.5 && m->rms_after < m->rms_before);
	pos_fit = malloc(s->model.nverts * 3 * sizeof(float));
	memcpy(pos_fit, s->result.mesh.pos, s->model.nverts * 3 * sizeof(float));
	{
		double d = fabs(pos_fit[3 * lip + 1] - s->model.pos[3 * lip + 1]);
		printf("checked: lower lip vertex %u moved %.3f units in y by the fit (> 0.01)\n",
		       lip, d);
		assert_true(d > 0.01);
	}

	/* moving a point makes the result stale; remap re-solves the free-form
	 * deformation, so the model itself follows the mark */
	k = 0;
	while (s->st.corr[k].vertex != s->annot.landmarks[30])
		k++;
	u_before = s->result.mesh.uv[2 * s->st.corr[k].vertex];
	{
		double q0[2], q1[2];
		uint32_t v = s->st.corr[k].vertex;
		project_point(&s->result.proj, &s->result.mesh.pos[3 * v], q0);
		assert_int_equal(session_corr_move(s, s->st.corr[k].id, s->st.corr[k].x + 6,
						   s->st.corr[k].y, &eb), 0);
		assert_false(s->result.valid);
		assert_int_equal(session_remap(s, &eb), 0);
		assert_true(s->result.valid);
		project_point(&s->result.proj, &s->result.mesh.pos[3 * v], q1);
		float du = (s->result.mesh.uv[2 * v] - u_before) * TW;
		int same = !memcmp(pos_fit, s->result.mesh.pos, s->model.nverts * 3 * sizeof(float));
		printf("checked: nose tip moved 6 px: its u moved %.2f px (want 6), the model's own "
		       "projection of it moved %.2f px (want 6: the geometry follows), mesh changed %d, "
		       "patch correction max %.3f px\n", du, q1[0] - q0[0], !same,
		       s->result.patch_max_px);
		assert_true(fabs(du - 6) < 0.01);
		assert_true(fabs((q1[0] - q0[0]) - 6) < 0.5);
		assert_false(same);
		assert_true(s->result.patch_max_px < 0.5);
	}
	assert_int_equal(session_undo(s, NULL), 0);
	assert_false(s->result.valid);
	printf("checked: undo of the move marks the result stale\n");

	/* a template override changes the lower lip */
	assert_int_equal(session_set_tparam(s, "mouth_lower", "w_rel", -0.3, &eb), 0);
	assert_int_equal(session_fit(s, &eb), 0);
	{
		double d = fabs(s->result.mesh.pos[3 * lip + 1] - pos_fit[3 * lip + 1]);
		printf("checked: mouth_lower.w_rel override moves the lower lip %.3f units (> 0.01)\n", d);
		assert_true(d > 0.01);
	}

	/* a click in front of the nose tip picks a vertex next to it */
	{
		const float *t = &s->result.mesh.pos[3 * s->annot.landmarks[30]];
		double o[3] = { t[0], t[1], t[2] + 50 }, dir[3] = { 0, 0, -1 };
		uint32_t v;
		assert_int_equal(session_pick_ray(s, o, dir, &v, NULL), 0);
		const float *q = &s->result.mesh.pos[3 * v];
		double dist = sqrt((q[0] - t[0]) * (q[0] - t[0]) + (q[1] - t[1]) * (q[1] - t[1]) +
				   (q[2] - t[2]) * (q[2] - t[2]));
		printf("checked: pick in front of the nose tip: vertex %u, %.3f units from it (< 0.5)\n",
		       v, dist);
		assert_true(dist < 0.5);
	}
	free(pos_fit);
	session_free(s);
}

/* The per-stage, per-organ residuals: placement alone leaves the lower lip's
 * 4 px in the mouth and nothing elsewhere; the stages after it take the
 * mouth's down. With placement alone, its mouth figure is the RMS, computed
 * here, of the mouth marks (landmarks 48-67) against the placed model. */
static void test_stage_organs(void **state)
{
	struct session *s = make_session();
	struct errbuf eb = { "" };
	const struct session_stage_report *pl, *tp;
	uint32_t total = 0, nm = 0;
	double ss = 0;

	(void)state;
	assert_int_equal(session_fit(s, &eb), 0);
	pl = &s->result.stage[SESSION_STAGE_PLACE];
	tp = &s->result.stage[SESSION_STAGE_TEMPLATES];
	assert_true(pl->ran && tp->ran);
	for (int g = 0; g < RESIDUAL_GROUPS; g++)
		total += pl->organ_n[g];
	printf("checked: place: mouth %.2f px, jaw %.2f px, nose %.2f px over %u marks (%u set)\n",
	       pl->organ_rms_px[RESIDUAL_MOUTH], pl->organ_rms_px[RESIDUAL_JAW],
	       pl->organ_rms_px[RESIDUAL_NOSE], total, s->st.ncorr);
	assert_int_equal(total, s->st.ncorr);
	/* 5 of the 20 mouth marks 4 px off: an exact placement leaves
	 * 4 * sqrt(5/20) = 2 px, a robust one about that */
	assert_true(pl->organ_rms_px[RESIDUAL_MOUTH] > 1.2 && pl->organ_rms_px[RESIDUAL_MOUTH] < 3);
	assert_true(pl->organ_rms_px[RESIDUAL_JAW] < 1.0 && pl->organ_rms_px[RESIDUAL_NOSE] < 0.5);
	printf("checked: templates stage: mouth %.2f px (< half of place's)\n",
	       tp->organ_rms_px[RESIDUAL_MOUTH]);
	assert_true(tp->organ_rms_px[RESIDUAL_MOUTH] < 0.5 * pl->organ_rms_px[RESIDUAL_MOUTH]);
	assert_int_equal(session_set_stages(s, 1u << SESSION_STAGE_PLACE, 0, &eb), 0);
	assert_int_equal(session_fit(s, &eb), 0);
	assert_false(s->result.stage[SESSION_STAGE_TEMPLATES].ran);
	for (uint32_t k = 0; k < s->st.ncorr; k++) {
		int lm = -1;
		double q[2], dx, dy;
		for (int i = 0; i < 68 && lm < 0; i++)
			if (s->annot.landmarks[i] == s->st.corr[k].vertex)
				lm = i;
		if (lm < 48)
			continue;
		project_point(&s->result.proj, &s->result.mesh.pos[3 * s->st.corr[k].vertex], q);
		dx = project_unwrap_near(&s->result.proj, s->st.corr[k].x, q[0]) - q[0];
		dy = s->st.corr[k].y - q[1];
		ss += dx * dx + dy * dy;
		nm++;
	}
	printf("checked: place only: mouth %.4f px over %u marks = %.4f px recomputed here\n",
	       pl->organ_rms_px[RESIDUAL_MOUTH], pl->organ_n[RESIDUAL_MOUTH], sqrt(ss / nm));
	assert_int_equal(pl->organ_n[RESIDUAL_MOUTH], nm);
	assert_true(fabs(pl->organ_rms_px[RESIDUAL_MOUTH] - sqrt(ss / nm)) < 1e-3);
	session_free(s);
}

/* Largest distance (model units) between two meshes' positions, and where. */
static double mesh_maxdiff(const struct mesh *a, const float *b, uint32_t *at)
{
	double mx = 0;

	for (uint32_t v = 0; v < a->nverts; v++) {
		double d2 = 0;
		for (int k = 0; k < 3; k++) {
			double d = a->pos[3 * v + k] - b[3 * v + k];
			d2 += d * d;
		}
		if (d2 > mx * mx) {
			mx = sqrt(d2);
			if (at)
				*at = v;
		}
	}
	return mx;
}

/* session.h: the remapped result reflects the current state, templates
 * included. A template override set after a fit shows at the next remap
 * exactly as a full fit of the same state shows it, and it stays when an
 * unrelated mark moves (remap re-fits the templates on the re-solved mesh). */
static void test_remap_keeps_templates(void **state)
{
	struct session *s = make_session();
	struct errbuf eb = { "" };
	size_t sz = s->model.nverts * 3 * sizeof(float);
	float *fit_plain = malloc(sz), *fit_over = malloc(sz), *remap_over = malloc(sz);
	uint32_t lip = s->annot.landmarks[57], at = 0;
	double d_fit, d_remap, d_same, d_keep;
	int k = 0, ran;

	(void)state;
	assert_non_null(fit_plain);
	assert_non_null(fit_over);
	assert_non_null(remap_over);
	assert_int_equal(session_fit(s, &eb), 0);
	memcpy(fit_plain, s->result.mesh.pos, sz);

	/* the override, then a remap (the GUI's path) and a full fit */
	assert_int_equal(session_set_tparam(s, "mouth_lower", "w_rel", -0.3, &eb), 0);
	assert_int_equal(session_remap(s, &eb), 0);
	ran = s->result.stage[SESSION_STAGE_TEMPLATES].ran;
	memcpy(remap_over, s->result.mesh.pos, sz);
	assert_int_equal(session_fit(s, &eb), 0);
	memcpy(fit_over, s->result.mesh.pos, sz);
	d_fit = fabs(fit_over[3 * lip + 1] - fit_plain[3 * lip + 1]);
	d_remap = fabs(remap_over[3 * lip + 1] - fit_plain[3 * lip + 1]);
	d_same = mesh_maxdiff(&s->result.mesh, remap_over, &at);
	printf("checked: mouth_lower.w_rel -0.3 after a fit: the lower lip moves %.4f units by "
	       "remap, %.4f by a full fit (> 0.01 both); remap and fit meshes differ by at most "
	       "%.2g units (vertex %u; < 1e-3)\n", d_remap, d_fit, d_same, at);
	printf("checked: the remap's templates stage ran: %d\n", ran);
	assert_true(ran);
	assert_true(d_fit > 0.01);
	assert_true(d_remap > 0.01);
	assert_true(d_same < 1e-3);

	/* an unrelated mark (nose tip) moves: the override's deformation stays */
	while (s->st.corr[k].vertex != s->annot.landmarks[30])
		k++;
	assert_int_equal(session_corr_move(s, s->st.corr[k].id, s->st.corr[k].x + 2,
					   s->st.corr[k].y, &eb), 0);
	assert_int_equal(session_remap(s, &eb), 0);
	memcpy(remap_over, s->result.mesh.pos, sz);
	assert_int_equal(session_set_tparam(s, "mouth_lower", "w_rel", NAN, &eb), 0);
	assert_int_equal(session_remap(s, &eb), 0);
	d_keep = fabs(remap_over[3 * lip + 1] - s->result.mesh.pos[3 * lip + 1]);
	printf("checked: nose tip moved 2 px and remapped: the override still moves the lower lip "
	       "%.4f units against the same state without it (the fit's %.4f, within 10%%)\n",
	       d_keep, d_fit);
	assert_true(fabs(d_keep - d_fit) < 0.1 * d_fit);
	free(fit_plain);
	free(fit_over);
	free(remap_over);
	session_free(s);
}

static void test_metric_fallback(void **state)
{
	struct session *s = make_session();
	struct errbuf eb = { "" };
	double pred[68][2];
	int known[68], n;

	(void)state;
	assert_int_equal(session_corr_set_all(s, NULL, 0, &eb), 0);
	assert_int_equal(session_fit(s, &eb), 0);
	n = session_predict_landmarks(s, pred, known, &eb);
	printf("checked: no correspondences: fit \"%s\", %d landmarks predicted, nose tip at "
	       "(%.1f, %.1f) near the texture's centre column %d\n", s->result.method, n,
	       pred[30][0], pred[30][1], TW / 2);
	assert_true(s->result.valid);
	assert_non_null(strstr(s->result.method, "metric station projection only"));
	assert_int_equal(n, 68);
	assert_true(fabs(pred[30][0] - TW / 2) < 20);
	s->has_meta = 0;
	assert_int_equal(session_fit(s, &eb), -EINVAL);
	printf("checked: without metadata: %s\n", eb.msg);
	session_free(s);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_fit_remap_undo),
		cmocka_unit_test(test_stage_organs),
		cmocka_unit_test(test_remap_keeps_templates),
		cmocka_unit_test(test_metric_fallback),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
