/* test_annot.c - annotations: JSON round trip, malformed files named, validation against a mesh, ICT contours. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "host/head/annot.h"
#include "host/head/annot_derive.h"
#include "host/mesh/mesh_io.h"
#include "tests/support/ict.h"

static void fill(struct annotations *a)
{
	uint32_t loop[] = { 5, 6, 7 }, back[] = { 7, 8, 5 }, reg[] = { 1, 2, 3, 4 };

	annot_init(a);
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		a->landmarks[i] = (uint32_t)(i * 3);
	a->landmarks[20] = ANNOT_NO_VERTEX;
	a->unit_mm = 10;
	assert_int_equal(annot_set_curve(a, CURVE_EYE_LEFT_UPPER, loop, 3), 0);
	assert_int_equal(annot_set_curve(a, CURVE_EYE_LEFT_LOWER, back, 3), 0);
	assert_int_equal(annot_add_region(a, "nose", reg, 4), 0);
	assert_int_equal(annot_add_region(a, "face", reg, 2), 0);
}

static void test_json_roundtrip(void **state)
{
	char dir[] = "/tmp/test_annot_XXXXXX", path[256];
	struct annotations a, b;
	struct errbuf eb;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(path, sizeof(path), "%s/head.annot.json", dir);
	fill(&a);
	assert_int_equal(annot_json_save(path, &a, &eb), 0);
	assert_int_equal(annot_json_load(path, &b, &eb), 0);
	assert_memory_equal(a.landmarks, b.landmarks, sizeof(a.landmarks));
	assert_int_equal(b.curves[CURVE_EYE_LEFT_UPPER].n, 3);
	assert_int_equal(b.curves[CURVE_EYE_LEFT_LOWER].verts[1], 8);
	assert_int_equal(b.nregions, 2);
	assert_int_equal(annot_find_region(&b, "nose")->n, 4);
	assert_true(b.unit_mm == 10 && !b.mouth_closed);
	assert_int_equal(annot_landmark_count(&b), 67);
	printf("checked: save/load keeps 67 landmarks + 1 unknown, 2 curves, 2 regions, unit_mm %.0f\n",
	       b.unit_mm);
	annot_free(&a);
	annot_free(&b);
	unlink(path);
	rmdir(dir);
	assert_int_equal(annot_path_for_model("dir.x/head.obj", path, sizeof(path)), 0);
	assert_string_equal(path, "dir.x/head.annot.json");
	assert_int_equal(annot_path_for_model("dir.x/head", path, sizeof(path)), 0);
	assert_string_equal(path, "dir.x/head.annot.json");
	printf("checked: annotation path beside the model: %s\n", path);
}

struct bad {
	const char *text, *want;
};

static const struct bad bads[] = {
	{ "{\"landmarks\": [1, 2,\n 3", "bad.json:2: not valid JSON" },
	{ "[1, 2]", "top level must be an object" },
	{ "{\"format\": \"other\"}", "\"format\" must be \"scanfit-annotations\"" },
	{ "{\"version\": 7}", "unsupported \"version\"" },
	{ "{\"index_base\": 1}", "\"index_base\" must be 0" },
	{ "{\"unit_mm\": -3}", "\"unit_mm\" must be a number > 0" },
	{ "{\"landmarks\": [1, 2, 3]}", "\"landmarks\" must be an array of 68 ids" },
	{ "{\"curves\": {\"nose_tip\": [1, 2]}}", "unknown curve \"nose_tip\"" },
	{ "{\"curves\": {\"mouth_lower\": [1, -2]}}", "curve mouth_lower entry 1: not a vertex id" },
	{ "{\"curves\": {\"mouth_lower\": [1, 2.5]}}", "curve mouth_lower entry 1: not a vertex id" },
	{ "{\"curves\": {\"mouth_lower\": [4]}}", "curve mouth_lower has a single vertex" },
	{ "{\"curves\": {\"mouth_lower\": [4, 4, 5]}}", "curve mouth_lower repeats vertex 4" },
	{ "{\"curves\": {\"eye_left_upper\": [1, 2], \"eye_left_lower\": [3, 1]}}", "eye_left_upper ends at vertex 2 but eye_left_lower starts at 3" },
	{ "{\"regions\": {\"face\": {\"ranges\": [[5, 2]]}}}", "a range must be [first, last]" },
	{ "{\"regions\": {\"face\": {\"ranges\": [[0, 4000000000]]}}}", "more than" },
	{ "{\"regions\": {\"face\": \"all\"}}", "region face: expected an array of vertex ids" },
	{ "{\"regions\": {\"a_name_that_is_far_too_long_for_us\": [1]}}", "must be 1..31 characters" },
	{ "{\"mouth_closed\": 1}", "\"mouth_closed\" must be true or false" },
};

static void test_json_malformed(void **state)
{
	(void)state;
	for (size_t i = 0; i < sizeof(bads) / sizeof(bads[0]); i++) {
		struct annotations a;
		struct errbuf eb = { { 0 } };
		int rc = annot_json_parse(bads[i].text, strlen(bads[i].text), "bad.json", &a, &eb);

		if (rc != -EINVAL || !strstr(eb.msg, bads[i].want))
			fail_msg("case %zu: rc %d \"%s\", wanted \"%s\"", i, rc, eb.msg, bads[i].want);
		assert_null(a.regions);
		printf("checked: case %zu -> \"%s\"\n", i, eb.msg);
	}
}

static void test_ranges_and_validate(void **state)
{
	const char *t = "{\"format\": \"scanfit-annotations\", \"version\": 1, \"unit_mm\": 10,"
			" \"regions\": {\"face\": {\"ranges\": [[0, 3], [10, 11]]}}}";
	struct annotations a;
	struct mesh m;
	struct errbuf eb;

	(void)state;
	assert_int_equal(annot_json_parse(t, strlen(t), "r.json", &a, &eb), 0);
	assert_int_equal(a.regions[0].n, 6);
	assert_int_equal(a.regions[0].verts[5], 11);
	assert_int_equal(mesh_alloc(&m, 11, 0), 0);
	assert_int_equal(annot_validate(&a, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "region \"face\" entry 5: vertex 11 out of range (mesh has 11 vertices)"));
	printf("checked: ranges expand to 6 ids; against an 11-vertex mesh: \"%s\"\n", eb.msg);
	a.landmarks[30] = 99;
	assert_int_equal(annot_validate(&a, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "landmark 30: vertex 99 out of range"));
	printf("checked: \"%s\"\n", eb.msg);
	mesh_free(&m);
	annot_free(&a);
}

static void test_ict_annotations(void **state)
{
	char path[4096];
	struct mesh m;
	struct annotations a, b;
	struct errbuf eb;
	int has;

	(void)state;
	if (ict_path("generic_neutral_mesh.obj", path, sizeof(path))) {
		printf("SKIP: ICT-FaceKit data not found at %s\n", path);
		skip();
	}
	if (ict_load(&m, &a, &eb))
		fail_msg("ict_load: %s", eb.msg);
	assert_int_equal(annot_landmark_count(&a), 68);
	assert_int_equal(a.landmarks[30], 4857);
	assert_non_null(annot_find_region(&a, "face"));
	assert_int_equal(annot_find_region(&a, "face")->n, 9409);
	for (int c = 0; c < CURVE_COUNT; c++) {
		const struct annot_loop *l = &a.curves[c];
		double len = 0;

		assert_true(l->n >= 3);
		for (uint32_t k = 1; k < l->n; k++) {
			const float *p = m.pos + 3 * l->verts[k - 1], *q = m.pos + 3 * l->verts[k];

			len += sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
				    (p[2] - q[2]) * (p[2] - q[2]));
		}
		/* every curve is an organ outline: between 1 and 8 cm long */
		assert_true(len > 0.5 && len < 8);
		printf("checked: ICT %s: %u vertices, %.2f cm\n", annot_curve_name(c), l->n, len);
	}
	assert_int_equal(a.curves[CURVE_MOUTH_UPPER1].verts[0], a.landmarks[48]);
	assert_int_equal(a.curves[CURVE_EYE_RIGHT_LOWER].verts[a.curves[CURVE_EYE_RIGHT_LOWER].n - 1],
			 a.landmarks[36]);
	/* the file beside a copy of the model is found and validated */
	char dir[] = "/tmp/test_annot_ict_XXXXXX", model[256], ap[256];
	assert_non_null(mkdtemp(dir));
	snprintf(model, sizeof(model), "%s/ict.txt", dir);
	assert_int_equal(mesh_thesis_save(model, &m, &eb), 0);
	assert_int_equal(annot_path_for_model(model, ap, sizeof(ap)), 0);
	assert_int_equal(annot_json_save(ap, &a, &eb), 0);
	mesh_free(&m);
	assert_int_equal(mesh_load_annotated(model, &m, &b, &has, &eb), 0);
	assert_true(has);
	assert_true(m.unit_mm == 10);
	assert_memory_equal(a.landmarks, b.landmarks, sizeof(a.landmarks));
	printf("checked: ICT annotation written beside the model and found by mesh_load_annotated (unit_mm %.0f)\n",
	       m.unit_mm);
	annot_free(&b);
	mesh_free(&m);
	/* annotations that do not fit the model are refused with the reason */
	a.landmarks[8] = 26719;
	assert_int_equal(annot_json_save(ap, &a, &eb), 0);
	snprintf(model, sizeof(model), "%s/ict.txt", dir);
	assert_int_equal(mesh_load_annotated(model, &m, &b, &has, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "landmark 8: vertex 26719 out of range"));
	printf("checked: \"%s\"\n", eb.msg);
	unlink(model);
	unlink(ap);
	rmdir(dir);
	annot_free(&a);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_json_roundtrip),
		cmocka_unit_test(test_json_malformed),
		cmocka_unit_test(test_ranges_and_validate),
		cmocka_unit_test(test_ict_annotations),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
