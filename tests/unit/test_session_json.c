/* test_session_json.c - session JSON: round trip in memory and through files; every bad input gives a clear error. */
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

#include "host/mesh/mesh_io.h"
#include "session_fixture.h"

/* A state touching every field: corrs, two lines (one pairing), pending
 * picks, template overrides, sides mode. */
static void fill_state(struct session *s)
{
	struct errbuf eb;

	assert_int_equal(session_corr_add(s, 3, 10.25, 20.5, NULL, &eb), 0);
	assert_int_equal(session_corr_add(s, 40, 110.125, 70, NULL, &eb), 0);
	assert_int_equal(session_line_add_point(s, 5, 6, NULL, NULL, &eb), 0);
	assert_int_equal(session_pick_vertex(s, 7, &eb), 0);	/* pairs with (5,6) */
	assert_int_equal(session_line_finish(s, 15, 16, &eb), 0);
	assert_int_equal(session_set_assoc_mode(s, SESSION_ASSOC_SIDES, &eb), 0);
	assert_int_equal(session_line_add_point(s, 150, 60, NULL, NULL, &eb), 0);
	assert_int_equal(session_pick_vertex(s, 8, &eb), 0);
	assert_int_equal(session_set_tparam(s, "mouth_lower", "w_rel", -0.125, &eb), 0);
}

static void test_round_trip_memory(void **state)
{
	struct session *a = session_new(), *b = session_new();
	struct errbuf eb = { "" };
	char *json = NULL;

	(void)state;
	fix_load(a);
	fix_load(b);
	fill_state(a);
	assert_int_equal(session_to_json(a, &json, &eb), 0);
	assert_int_equal(session_state_from_json(b, json, strlen(json), "mem", &eb), 0);
	printf("checked: %zu bytes of JSON; state equal after the round trip: corrs %u, "
	       "lines %u, pending %u, tparams %u, mode %d\n", strlen(json), b->st.ncorr,
	       b->st.nlines, b->st.npending, b->st.ntparams, b->st.assoc);
	assert_true(fix_state_equal(&a->st, &b->st));
	/* a new correspondence after loading gets a fresh id */
	assert_int_equal(session_corr_add(b, 1, 1, 1, NULL, &eb), 0);
	assert_true(b->st.corr[b->st.ncorr - 1].id > a->st.next_id - 1);
	free(json);
	session_free(a);
	session_free(b);
}

static void test_round_trip_files(void **state)
{
	char dir[] = "/tmp/test_session_json.XXXXXX", model[128], tex[128], path[128], cmd[200];
	struct session *a = session_new(), *b = session_new();
	struct errbuf eb = { "" };
	struct mesh m = { 0 };

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(model, sizeof(model), "%s/grid.txt", dir);
	snprintf(tex, sizeof(tex), "%s/tex.png", dir);
	snprintf(path, sizeof(path), "%s/s.session.json", dir);
	fix_load(a);
	assert_int_equal(mesh_thesis_save(model, &a->model, &eb), 0);
	assert_int_equal(image_save(tex, &a->texture, &eb), 0);
	assert_int_equal(session_load_model(a, model, NULL, &eb), 0);
	assert_int_equal(session_load_texture(a, tex, NULL, &eb), 0);
	fill_state(a);
	/* a result (as after a fit) is saved with its positions and uv */
	assert_int_equal(mesh_copy(&a->result.mesh, &a->model), 0);
	a->result.mesh.uv = calloc(2 * a->model.nverts, sizeof(float));
	for (uint32_t v = 0; v < a->model.nverts; v++) {
		a->result.mesh.pos[3 * v + 2] = 0.1f * (float)v;
		a->result.mesh.uv[2 * v] = (float)v / 1000.0f;
	}
	a->result.valid = 1;
	a->result.nres = 1;
	snprintf(a->result.res[0].name, sizeof(a->result.res[0].name), "overall");
	a->result.res[0].n = 3;
	a->result.res[0].rms_before = 4.5;
	a->result.res[0].rms_after = 1.25;
	snprintf(a->result.method, sizeof(a->result.method), "test");
	assert_int_equal(session_save(a, path, &eb), 0);
	assert_int_equal(session_load(b, path, &eb), 0);
	printf("checked: saved and loaded %s: model %u vertices, texture %dx%d, state equal %d, "
	       "result valid %d rms %.2f -> %.2f, z[120] %.2f, u[120] %.3f\n", path,
	       b->model.nverts, b->texture.width, b->texture.height,
	       fix_state_equal(&a->st, &b->st), b->result.valid, b->result.res[0].rms_before,
	       b->result.res[0].rms_after, b->result.mesh.pos[3 * 120 + 2], b->result.mesh.uv[240]);
	assert_int_equal(b->model.nverts, FIX_N * FIX_N);
	assert_int_equal(b->texture.width, FIX_TEX_W);
	assert_true(fix_state_equal(&a->st, &b->st));
	assert_true(b->result.valid);
	assert_true(b->result.res[0].rms_after == 1.25);
	assert_true(b->result.mesh.pos[3 * 120 + 2] == a->result.mesh.pos[3 * 120 + 2]);
	assert_true(b->result.mesh.uv[240] == a->result.mesh.uv[240]);
	/* a missing input file is named */
	unlink(tex);
	assert_int_not_equal(session_load(b, path, &eb), 0);
	printf("checked: texture gone: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "tex.png"));
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
	mesh_free(&m);
	session_free(a);
	session_free(b);
}

#define HDR "{\"format\":\"scanfit-session\",\"version\":1,"
#define ST(x) "\"state\":{\"assoc\":\"pairwise\",\"next_id\":5,\"correspondences\":[" x "]}}"

static void test_bad_inputs(void **state)
{
	static const struct {
		const char *what, *json, *want;
	} bad[] = {
		{ "truncated", HDR "\"state\":{\"assoc\":\"pair", "not valid JSON" },
		{ "garbage", "\x01\x02 hello", "not valid JSON" },
		{ "empty", "", "not valid JSON" },
		{ "not an object", "[1,2]", "not a JSON object" },
		{ "wrong format", "{\"format\":\"other\",\"version\":1}", "not a scanfit session" },
		{ "wrong version", "{\"format\":\"scanfit-session\",\"version\":2,\"state\":{}}",
		  "version 2 is not supported" },
		{ "missing version", "{\"format\":\"scanfit-session\"}", "version: missing field" },
		{ "missing state", HDR "\"x\":1}", "state: missing field" },
		{ "missing corrs", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":1}}",
		  "state.correspondences: missing field" },
		{ "bad assoc", HDR "\"state\":{\"assoc\":\"both\",\"next_id\":1,\"correspondences\":[]}}",
		  "must be \"pairwise\" or \"sides\"" },
		{ "corr not object", HDR ST("3"), "correspondences[0]: not an object" },
		{ "corr missing x", HDR ST("{\"id\":1,\"vertex\":2,\"y\":3}"),
		  "correspondences[0].x: missing field" },
		{ "corr x string", HDR ST("{\"id\":1,\"vertex\":2,\"x\":\"a\",\"y\":3}"),
		  "correspondences[0].x: not a number" },
		{ "corr infinite", HDR ST("{\"id\":1,\"vertex\":2,\"x\":1e999,\"y\":3}"),
		  "not a finite number" },
		{ "NaN literal", HDR ST("{\"id\":1,\"vertex\":2,\"x\":NaN,\"y\":3}"), "not valid JSON" },
		{ "vertex range", HDR ST("{\"id\":1,\"vertex\":121,\"x\":1,\"y\":3}"),
		  "vertex: 121 out of range (model has 121 vertices)" },
		{ "vertex negative", HDR ST("{\"id\":1,\"vertex\":-1,\"x\":1,\"y\":3}"),
		  "is not an integer" },
		{ "id twice", HDR ST("{\"id\":1,\"vertex\":1,\"x\":1,\"y\":3},"
				     "{\"id\":1,\"vertex\":2,\"x\":1,\"y\":3}"), "used twice" },
		{ "id past next_id", HDR ST("{\"id\":9,\"vertex\":1,\"x\":1,\"y\":3}"),
		  "not in 1..next_id" },
		{ "line to missing corr", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":1,"
		  "\"correspondences\":[],\"lines\":[{\"finished\":true,\"points\":[{\"x\":1,\"y\":2,"
		  "\"corr\":4}]}]}}", "no correspondence 4" },
		{ "empty line", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":1,"
		  "\"correspondences\":[],\"lines\":[{\"finished\":true,\"points\":[]}]}}",
		  "1 to 1024 points" },
		{ "pending range", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":1,"
		  "\"correspondences\":[],\"pending\":[5000]}}", "not a vertex id" },
		{ "result size", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":0,"
		  "\"correspondences\":[]},\"result\":{\"method\":\"m\",\"residuals\":[],"
		  "\"nverts\":3,\"ntris\":1,\"pos\":[]}}", "made for a mesh of 3 vertices" },
		{ "result pos short", HDR "\"state\":{\"assoc\":\"pairwise\",\"next_id\":0,"
		  "\"correspondences\":[]},\"result\":{\"method\":\"m\",\"residuals\":[],"
		  "\"nverts\":121,\"ntris\":200,\"pos\":[1,2]}}", "2 numbers, expected 363" },
	};
	struct session *s = session_new();
	struct errbuf eb;

	(void)state;
	fix_load(s);
	assert_int_equal(session_corr_add(s, 1, 2, 3, NULL, &eb), 0);
	for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
		int rc;
		eb.msg[0] = '\0';
		rc = session_state_from_json(s, bad[i].json, strlen(bad[i].json), "t.json", &eb);
		printf("checked: %-20s -> %d: %s\n", bad[i].what, rc, eb.msg);
		assert_int_equal(rc, -EINVAL);
		if (!strstr(eb.msg, bad[i].want))
			fail_msg("%s: message lacks \"%s\"", bad[i].what, bad[i].want);
		assert_non_null(strstr(eb.msg, "t.json"));
		/* nothing changed */
		assert_int_equal(s->st.ncorr, 1);
	}
	session_free(s);
}

static void test_load_missing_file(void **state)
{
	struct session *s = session_new();
	struct errbuf eb = { "" };

	(void)state;
	assert_int_equal(session_load(s, "/nonexistent/x.json", &eb), -ENOENT);
	printf("checked: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "/nonexistent/x.json"));
	session_free(s);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_round_trip_memory),
		cmocka_unit_test(test_round_trip_files),
		cmocka_unit_test(test_bad_inputs),
		cmocka_unit_test(test_load_missing_file),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
