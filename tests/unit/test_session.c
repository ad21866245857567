/* test_session.c - session operations: correspondences, segmented lines, both association modes, picking, checks. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "session_fixture.h"

static int setup(void **state)
{
	struct session *s = session_new();

	if (!s)
		return -1;
	fix_load(s);
	*state = s;
	return 0;
}

static int teardown(void **state)
{
	session_free(*state);
	return 0;
}

static void test_corr_ops(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	uint32_t a, b;

	assert_int_equal(session_corr_add(s, 5, 10, 20, &a, &eb), 0);
	assert_int_equal(session_corr_add(s, 7, 30, 40, &b, &eb), 0);
	assert_int_not_equal(a, b);
	assert_int_equal(session_corr_move(s, a, 11, 21, &eb), 0);
	assert_int_equal(session_corr_set_vertex(s, b, 8, &eb), 0);
	printf("checked: 2 corrs, ids %u %u; moved to (%.0f,%.0f), vertex now %u\n", a, b,
	       s->st.corr[0].x, s->st.corr[0].y, s->st.corr[1].vertex);
	assert_int_equal(s->st.ncorr, 2);
	assert_true(s->st.corr[0].x == 11 && s->st.corr[0].y == 21);
	assert_int_equal(s->st.corr[1].vertex, 8);
	assert_int_equal(session_corr_delete(s, a, &eb), 0);
	assert_int_equal(s->st.ncorr, 1);
	assert_int_equal(s->st.corr[0].id, b);

	/* errors name the problem and change nothing */
	assert_int_equal(session_corr_add(s, 999, 1, 1, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "vertex 999 out of range"));
	assert_int_equal(session_corr_add(s, 1, NAN, 1, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "not a finite number"));
	assert_int_equal(session_corr_add(s, 1, 500, 1, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "outside the 200x100 texture"));
	assert_int_equal(session_corr_move(s, 12345, 1, 1, &eb), -ENOENT);
	assert_int_equal(session_corr_delete(s, a, &eb), -ENOENT);
	printf("checked: %s\n", eb.msg);
	assert_int_equal(s->st.ncorr, 1);
}

static void test_lines(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	uint32_t l, i;

	assert_int_equal(session_set_assoc_mode(s, SESSION_ASSOC_SIDES, &eb), 0);
	assert_int_equal(session_line_add_point(s, 10, 10, &l, &i, &eb), 0);
	assert_true(l == 0 && i == 0);
	assert_int_equal(session_line_add_point(s, 20, 10, &l, &i, &eb), 0);
	assert_true(l == 0 && i == 1);
	assert_int_equal(session_line_finish(s, 30, 15, &eb), 0);
	assert_int_equal(session_line_add_point(s, 50, 50, &l, &i, &eb), 0);
	printf("checked: lines %u (first %u points, finished %d), new line index %u\n",
	       s->st.nlines, s->st.lines[0].n, s->st.lines[0].finished, l);
	assert_int_equal(s->st.nlines, 2);
	assert_int_equal(s->st.lines[0].n, 3);
	assert_true(s->st.lines[0].finished && !s->st.lines[1].finished);
	assert_int_equal(l, 1);
	assert_int_equal(session_line_move_point(s, 0, 1, 22, 12, &eb), 0);
	assert_true(s->st.lines[0].pts[1].x == 22 && s->st.lines[0].pts[1].y == 12);
	assert_int_equal(session_line_delete_point(s, 1, 0, &eb), 0);
	assert_int_equal(s->st.nlines, 1);	/* the emptied line went away */
	assert_int_equal(session_line_move_point(s, 0, 7, 1, 1, &eb), -ENOENT);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "line 0 has no point 7"));
	assert_int_equal(session_line_add_point(s, -1, 5, NULL, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
}

/* Mode (a): all model points, then all texture points in the same order. */
static void test_assoc_sides(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };

	assert_int_equal(session_set_assoc_mode(s, SESSION_ASSOC_SIDES, &eb), 0);
	assert_int_equal(session_pick_vertex(s, 3, &eb), 0);
	assert_int_equal(session_pick_vertex(s, 4, &eb), 0);
	assert_int_equal(session_pick_vertex(s, 5, &eb), 0);
	assert_int_equal(session_line_add_point(s, 10, 10, NULL, NULL, &eb), 0);
	assert_int_equal(session_line_finish(s, 20, 30, &eb), 0);
	assert_int_equal(session_associate(s, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "3 model point(s) with 2 texture point(s)"));
	assert_int_equal(session_line_add_point(s, 40, 50, NULL, NULL, &eb), 0);
	assert_int_equal(session_associate(s, &eb), 0);
	printf("checked: sides mode: %u corrs: v%u->(%.0f,%.0f) v%u->(%.0f,%.0f) v%u->(%.0f,%.0f), "
	       "pending %u\n", s->st.ncorr, s->st.corr[0].vertex, s->st.corr[0].x, s->st.corr[0].y,
	       s->st.corr[1].vertex, s->st.corr[1].x, s->st.corr[1].y, s->st.corr[2].vertex,
	       s->st.corr[2].x, s->st.corr[2].y, s->st.npending);
	assert_int_equal(s->st.ncorr, 3);
	assert_int_equal(s->st.npending, 0);
	assert_true(s->st.corr[0].vertex == 3 && s->st.corr[0].x == 10);
	assert_true(s->st.corr[1].vertex == 4 && s->st.corr[1].x == 20);
	assert_true(s->st.corr[2].vertex == 5 && s->st.corr[2].x == 40);
	/* the line points know their correspondences: dragging one moves it */
	assert_int_equal(session_line_move_point(s, 0, 1, 25, 35, &eb), 0);
	assert_true(s->st.corr[1].x == 25 && s->st.corr[1].y == 35);
	/* deleting the correspondence removes its line point */
	assert_int_equal(session_corr_delete(s, s->st.corr[0].id, &eb), 0);
	assert_int_equal(s->st.lines[0].n, 1);
	assert_int_equal(session_associate(s, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
}

/* Mode (b): one point and at once its counterpart, either side first. */
static void test_assoc_pairwise(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };

	assert_int_equal(s->st.assoc, SESSION_ASSOC_PAIRWISE);
	assert_int_equal(session_pick_vertex(s, 12, &eb), 0);
	assert_int_equal(s->st.ncorr, 0);
	assert_int_equal(session_line_add_point(s, 10, 10, NULL, NULL, &eb), 0);
	assert_int_equal(s->st.ncorr, 1);
	assert_int_equal(session_line_add_point(s, 60, 70, NULL, NULL, &eb), 0);
	assert_int_equal(s->st.ncorr, 1);
	assert_int_equal(session_pick_vertex(s, 13, &eb), 0);
	printf("checked: pairwise: %u corrs (v%u at %.0f,%.0f; v%u at %.0f,%.0f), pending %u\n",
	       s->st.ncorr, s->st.corr[0].vertex, s->st.corr[0].x, s->st.corr[0].y,
	       s->st.corr[1].vertex, s->st.corr[1].x, s->st.corr[1].y, s->st.npending);
	assert_int_equal(s->st.ncorr, 2);
	assert_true(s->st.corr[0].vertex == 12 && s->st.corr[0].x == 10);
	assert_true(s->st.corr[1].vertex == 13 && s->st.corr[1].x == 60);
	assert_int_equal(s->st.npending, 0);
	assert_int_equal(session_pick_vertex(s, 500, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_pick_vertex(s, 14, &eb), 0);
	assert_int_equal(session_pick_undo_last(s, &eb), 0);
	assert_int_equal(s->st.npending, 0);
}

static void test_pick_ray(void **state)
{
	struct session *s = *state;
	double o[3] = { 1.3, -2.2, 10 }, d[3] = { 0, 0, -1 }, t = 0;
	uint32_t v = 0;

	assert_int_equal(session_pick_ray(s, o, d, &v, &t), 0);
	/* nearest grid vertex to (1.3, -2.2) is (1, -2): i = 6, j = 3 */
	printf("checked: ray at (1.3,-2.2) picks vertex %u (want %u) at t %.2f (want 10)\n", v,
	       3 * FIX_N + 6, t);
	assert_int_equal(v, 3 * FIX_N + 6);
	assert_true(fabs(t - 10) < 1e-9);
	/* from behind, slanted: hits (4.6, 4.6) -> vertex (5, 5) */
	{
		double o2[3] = { 4.6 - 2, 4.6, -2 }, d2[3] = { 1 / sqrt(2), 0, 1 / sqrt(2) };
		assert_int_equal(session_pick_ray(s, o2, d2, &v, NULL), 0);
		printf("checked: slanted ray picks vertex %u (want %u)\n", v, 10 * FIX_N + 10);
		assert_int_equal(v, 10 * FIX_N + 10);
	}
	o[0] = 50;
	assert_int_equal(session_pick_ray(s, o, d, &v, NULL), -ENOENT);
	printf("checked: a ray beside the mesh misses (-ENOENT)\n");
}

static void test_check_corr(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	struct session_corr c[4] = { { 0, 0, 10, 10 }, { 0, 1, 20, 20 }, { 0, 2, 30, 30 },
				     { 0, 3, 40, 12 } };

	assert_int_equal(session_corr_set_all(s, c, 2, &eb), 0);
	assert_int_equal(session_check_corr(s, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "at least 3"));
	assert_int_equal(session_corr_set_all(s, c, 3, &eb), 0);
	assert_int_equal(session_check_corr(s, &eb), -EDOM);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "collinear"));
	assert_int_equal(session_corr_set_all(s, c, 4, &eb), 0);
	assert_int_equal(session_check_corr(s, &eb), 0);
	printf("checked: 4 non-collinear points accepted\n");
	s->st.corr[3].x = NAN;	/* as if it came from elsewhere */
	assert_int_equal(session_check_corr(s, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "not a finite number"));
	s->st.corr[3].x = 40;
	s->st.corr[3].vertex = 1;
	assert_int_equal(session_check_corr(s, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "same vertex"));
	c[0].x = INFINITY;
	assert_int_equal(session_corr_set_all(s, c, 4, &eb), -EINVAL);
	printf("checked: set_all refuses: %s\n", eb.msg);
}

static void test_tparams(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };

	assert_int_equal(session_set_tparam(s, "mouth_upper1", "w_rel", 0.3, &eb), 0);
	assert_int_equal(session_set_tparam(s, "mouth_upper1", "w_rel", 0.35, &eb), 0);
	assert_int_equal(session_set_tparam(s, "mouth", "l_scale", 1.1, &eb), 0);
	assert_int_equal(s->st.ntparams, 2);
	assert_true(s->st.tparams[0].value == 0.35);
	assert_int_equal(session_set_tparam(s, "mouth_upper1", "w_rel", NAN, &eb), 0);
	assert_int_equal(s->st.ntparams, 1);
	assert_int_equal(session_set_tparam(s, "Mouth!", "w", 1, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_set_tparam(s, "mouth", "w", INFINITY, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_set_tparam(s, "eye", "w", NAN, &eb), -ENOENT);
	/* refused against the templates and their ranges, nothing kept */
	assert_int_equal(session_set_tparam(s, "nose", "w_rel", 0.1, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "'nose' does not exist"));
	assert_int_equal(session_set_tparam(s, "mouth", "l_scale", 1e308, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "mouth.l_scale: 1e+308 is outside the allowed range"));
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_set_tparam(s, "mouth_lower", "h", 0.1, &eb), -EINVAL);
	assert_int_equal(s->st.ntparams, 1);
	assert_true(s->st.tparams[0].value == 1.1);
	/* with the model's annotations: a closed mouth has no mouth_middle2 */
	annot_init(&s->annot);
	for (int c = CURVE_MOUTH_UPPER1; c <= CURVE_EYE_LEFT_LOWER; c++)
		if (c != CURVE_MOUTH_MIDDLE2)
			assert_int_equal(annot_set_curve(&s->annot, (enum annot_curve)c,
							 (const uint32_t[]){ 1, 2, 3 }, 3), 0);
	s->annot.mouth_closed = 1;
	s->has_annot = 1;
	assert_int_equal(session_set_tparam(s, "mouth_middle1", "w_rel", -0.2, &eb), 0);
	assert_int_equal(session_set_tparam(s, "mouth_middle2", "w_rel", -0.2, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "not in the loaded model's templates"));
	printf("checked: %s\n", eb.msg);
	assert_int_equal(s->st.ntparams, 2);
	printf("checked: template overrides set/replace/remove; unknown curve, parameter, "
	       "absurd value and a curve the model has not refused; %u left\n", s->st.ntparams);
}

/* The model's scale is kept among the overrides (target "model"), checked
 * on its own range, undone like any override, and read back from JSON. */
static void test_model_scale(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	const char *label = NULL;
	char *json = NULL;

	assert_true(session_scale(s, 1) == 1);
	assert_int_equal(session_set_tparam(s, SESSION_SCALE_TARGET, "height", 1.1, &eb), 0);
	assert_true(session_scale(s, 1) == 1.1);
	assert_true(session_scale(s, 0) == 1 && session_scale(s, 2) == 1);
	assert_string_equal(session_scale_name(2), "depth");
	assert_null(session_scale_name(3));
	assert_int_equal(session_set_tparam(s, "model", "depth", 1.3, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "model scale depth: 1.3 is outside the allowed range [0.8, 1.25]"));
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_set_tparam(s, "model", "size", 1.0, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "no parameter 'size'"));
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_set_tparam(s, "model", "width", NAN, &eb), -ENOENT);
	assert_int_equal(s->st.ntparams, 1);
	/* through the session's JSON and back */
	assert_int_equal(session_set_tparam(s, "model", "width", 0.9, &eb), 0);
	assert_int_equal(session_to_json(s, &json, &eb), 0);
	{
		struct session *t = session_new();
		assert_non_null(t);
		fix_load(t);
		assert_int_equal(session_state_from_json(t, json, strlen(json), "t", &eb), 0);
		assert_true(session_scale(t, 0) == 0.9 && session_scale(t, 1) == 1.1);
		session_free(t);
	}
	free(json);
	assert_int_equal(session_set_tparam(s, "mouth", "l_scale", 1.05, &eb), 0);
	assert_int_equal(session_reset_tparams(s, &eb), 0);
	assert_int_equal(s->st.ntparams, 0);
	assert_int_equal(session_reset_tparams(s, &eb), -ENOENT);
	assert_int_equal(session_undo(s, &label), 0);
	assert_string_equal(label, "reset parameters");
	assert_int_equal(s->st.ntparams, 3);
	assert_int_equal(session_undo(s, &label), 0);	/* the l_scale */
	assert_int_equal(session_undo(s, &label), 0);
	assert_string_equal(label, "set model scale");
	assert_true(session_scale(s, 0) == 1 && session_scale(s, 1) == 1.1);
	assert_int_equal(session_undo(s, &label), 0);
	assert_true(session_scale(s, 1) == 1);
	printf("checked: model scale set, refused out of range and by name, JSON round trip, "
	       "every override reset in one step, undone step by step\n");
}

/* Many correspondences in one undo step; one bad one refuses them all. */
static void test_corr_add_many(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	struct session_corr c[3] = { { 0, 5, 10, 10 }, { 0, 17, 50, 20 }, { 0, 30, 90, 60 } };
	uint32_t ids[3];
	const char *label = NULL;

	assert_int_equal(session_corr_add_many(s, c, 3, ids, &eb), 0);
	assert_int_equal(s->st.ncorr, 3);
	assert_true(ids[0] && ids[1] == ids[0] + 1 && ids[2] == ids[1] + 1);
	assert_int_equal(s->st.corr[2].vertex, 30);
	assert_true(s->st.corr[1].x == 50 && s->st.corr[1].y == 20);
	c[1].x = FIX_TEX_W + 5;		/* outside the texture */
	assert_int_equal(session_corr_add_many(s, c, 3, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	c[1].x = 50;
	c[2].vertex = FIX_N * FIX_N;	/* not a vertex */
	assert_int_equal(session_corr_add_many(s, c, 3, NULL, &eb), -EINVAL);
	printf("checked: %s\n", eb.msg);
	assert_int_equal(session_corr_add_many(s, c, 0, NULL, &eb), -EINVAL);
	assert_int_equal(s->st.ncorr, 3);
	assert_int_equal(session_undo(s, &label), 0);
	assert_string_equal(label, "add correspondences");
	assert_int_equal(s->st.ncorr, 0);
	printf("checked: 3 correspondences added as 1 undo step, a bad point or vertex refuses all\n");
}

static void test_fit_refuses(void **state)
{
	struct session *s = *state;
	struct errbuf eb = { "" };
	struct session_corr c[2] = { { 0, 0, 10, 10 }, { 0, 1, 20, 30 } };

	assert_int_not_equal(session_fit(s, &eb), 0);
	printf("checked: no corrs, no metadata: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "needs correspondences"));
	assert_int_equal(session_corr_set_all(s, c, 2, &eb), 0);
	assert_int_equal(session_fit(s, &eb), -EINVAL);
	printf("checked: 2 corrs: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "at least 3"));
	assert_false(s->result.valid);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_corr_ops, setup, teardown),
		cmocka_unit_test_setup_teardown(test_lines, setup, teardown),
		cmocka_unit_test_setup_teardown(test_assoc_sides, setup, teardown),
		cmocka_unit_test_setup_teardown(test_assoc_pairwise, setup, teardown),
		cmocka_unit_test_setup_teardown(test_pick_ray, setup, teardown),
		cmocka_unit_test_setup_teardown(test_check_corr, setup, teardown),
		cmocka_unit_test_setup_teardown(test_tparams, setup, teardown),
		cmocka_unit_test_setup_teardown(test_model_scale, setup, teardown),
		cmocka_unit_test_setup_teardown(test_corr_add_many, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fit_refuses, setup, teardown),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
