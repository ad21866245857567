/* test_template.c - Equation 2 templates: frames, golden parameter recovery
 * from exact points (3D and back-projected 2D), organ fits from annotation
 * loops, parameter files (defaults, round trip, bad files). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <errno.h>
#include <math.h>
#include <cmocka.h>

#include "host/head/annot.h"
#include "host/mesh/mesh.h"
#include "host/geom/project.h"
#include "host/fit/template.h"
#include "host/fit/deform.h"

static void random_frame(struct template_organ_params *tp, unsigned *seed)
{
	double a[3], b[3], hint[3] = {0.1, -0.05, 1};

	for (int k = 0; k < 3; k++) {
		a[k] = (rand_r(seed) % 1000) / 10.0;
		b[k] = a[k] + (k == 0 ? 40 + rand_r(seed) % 20 : (rand_r(seed) % 100) / 20.0);
	}
	assert_int_equal(template_frame_from_corners(&tp->frame, a, b, hint, NULL), 0);
}

static void test_frame(void **state)
{
	struct template_frame f;
	double a[3] = {-20, 1, 5}, b[3] = {20, 1, 5}, hint[3] = {0, 0, 1}, p[3];
	struct template_organ_params tp;
	struct errbuf eb = {""};

	(void)state;
	assert_int_equal(template_frame_from_corners(&f, a, b, hint, NULL), 0);
	assert_true(fabs(f.L - 20) < 1e-12 && fabs(f.y[1] - 1) < 1e-12 && fabs(f.z[2] - 1) < 1e-12);
	template_init(&tp, TEMPLATE_MOUTH, 0);
	tp.frame = f;
	tp.curves[4].w_rel = -0.5;
	template_eval(&tp, 4, -1, p);	/* passes through the corners */
	assert_true(fabs(p[0] + 20) < 1e-12 && fabs(p[1] - 1) < 1e-12);
	template_eval(&tp, 4, 0, p);	/* middle: y = w = -0.5 L */
	assert_true(fabs(p[1] - (1 - 10)) < 1e-12);
	printf("checked: frame L = %.1f (half of 40), y up, z out; lower curve through both corners, middle at y = 1 - 0.5 L\n", f.L);
	assert_int_equal(template_frame_from_corners(&f, a, a, hint, &eb), -EINVAL);
	printf("checked: coincident corners -> \"%s\"\n", eb.msg);
	hint[0] = 1;
	hint[2] = 0;
	assert_int_equal(template_frame_from_corners(&f, a, b, hint, &eb), -EINVAL);
	printf("checked: normal along the axis -> \"%s\"\n", eb.msg);
	assert_int_equal(tp.ncurves, 5);
	template_init(&tp, TEMPLATE_MOUTH, 1);
	assert_int_equal(tp.ncurves, 4);
	template_init(&tp, TEMPLATE_EYE_LEFT, 0);
	assert_int_equal(tp.ncurves, 2);
}

static void test_golden_fit(void **state)
{
	unsigned seed = 5;
	double maxe = 0;
	struct errbuf eb = {""};

	(void)state;
	for (int trial = 0; trial < 50; trial++) {
		struct template_organ_params tp;
		double pts[3 * 9], w, h;

		template_init(&tp, TEMPLATE_MOUTH, 0);
		random_frame(&tp, &seed);
		for (uint32_t k = 0; k < tp.ncurves; k++) {
			struct template_curve *c = &tp.curves[k];
			c->w_rel = (rand_r(&seed) % 1000) / 1000.0 - 0.5;
			c->h_rel = (rand_r(&seed) % 1000) / 2000.0;
			for (int i = 0; i < 9; i++)
				template_eval(&tp, k, c->s0 + (c->s1 - c->s0) * i / 8.0, pts + 3 * i);
			assert_int_equal(template_fit_curve(&tp.frame, pts, 9, &w, &h, &eb), 0);
			maxe = fmax(maxe, fmax(fabs(w - c->w_rel), fabs(h - c->h_rel)));
		}
	}
	printf("checked: 50 random mouths x 5 curves (partial upper curves included): parameters recovered to %.2g\n", maxe);
	assert_true(maxe < 1e-9);
	{
		struct template_frame f;
		double a[3] = {0, 0, 0}, b[3] = {2, 0, 0}, hint[3] = {0, 0, 1};
		double corners[6] = {0, 0, 0, 2, 0, 0}, w, h, bad[3] = {NAN, 0, 0};
		assert_int_equal(template_frame_from_corners(&f, a, b, hint, NULL), 0);
		assert_int_equal(template_fit_curve(&f, corners, 2, &w, &h, &eb), -EDOM);
		printf("checked: corner-only points -> \"%s\"\n", eb.msg);
		assert_int_equal(template_fit_curve(&f, bad, 1, &w, &h, &eb), -EINVAL);
		printf("checked: NaN point -> \"%s\"\n", eb.msg);
		assert_int_equal(template_fit_curve(&f, bad, 0, &w, &h, &eb), -EINVAL);
	}
}

static void test_fit_from_rays(void **state)
{
	struct scan_meta meta;
	struct project p;
	struct template_organ_params tp;
	double a[3] = {-25, 0, 90}, b[3] = {25, 0, 90}, hint[3] = {0, 0, 1};
	double o[3 * 11], d[3 * 11], w;

	(void)state;
	memset(&meta, 0, sizeof(meta));
	meta.columns = 3600;
	meta.rows = 1000;
	meta.start_deg = -180;
	meta.deg_per_column = 0.1;
	meta.row0_height_mm = 500;
	meta.mm_per_row = 0.5;
	meta.camera.height_mm = 250;
	assert_int_equal(project_cylinder_init(&p, &meta, 1, NULL), 0);
	template_init(&tp, TEMPLATE_MOUTH, 0);
	assert_int_equal(template_frame_from_corners(&tp.frame, a, b, hint, NULL), 0);
	tp.curves[4].w_rel = -0.42;
	for (int i = 0; i < 11; i++) {
		double pt[3], px[2];
		float pf[3];
		template_eval(&tp, 4, -1 + i / 5.0, pt);
		for (int k = 0; k < 3; k++)
			pf[k] = (float)pt[k];
		project_point(&p, pf, px);
		assert_int_equal(project_ray(&p, px, o + 3 * i, d + 3 * i), 0);
	}
	assert_int_equal(template_fit_curve_rays(&tp.frame, o, d, 11, &w, NULL), 0);
	printf("checked: lower lip w_rel from 11 back-projected texture points: %.6f (true -0.42)\n", w);
	assert_true(fabs(w + 0.42) < 1e-4);
}

static void test_fit_organ(void **state)
{
	struct template_organ_params truth, fit;
	struct annotations an;
	struct mesh m;
	uint32_t nv = 0;
	unsigned seed = 77;
	double maxe = 0;

	(void)state;
	template_init(&truth, TEMPLATE_MOUTH, 0);
	{
		/* the organ fit takes +Z as the face normal hint */
		double a[3] = {-23, 4, 80}, b[3] = {24, 6, 77}, hint[3] = {0, 0, 1};
		(void)seed;
		assert_int_equal(template_frame_from_corners(&truth.frame, a, b, hint, NULL), 0);
	}
	annot_init(&an);
	assert_int_equal(mesh_alloc(&m, 5 * 7, 1), 0);
	for (uint32_t k = 0; k < truth.ncurves; k++) {
		struct template_curve *c = &truth.curves[k];
		struct annot_loop *l = &an.curves[c->id];
		c->w_rel = 0.1 * k - 0.2;
		c->h_rel = 0.05 * k;
		l->n = 7;
		l->verts = malloc(7 * sizeof(uint32_t));
		for (int i = 0; i < 7; i++) {
			double pt[3];
			template_eval(&truth, k, c->s0 + (c->s1 - c->s0) * i / 6.0, pt);
			for (int j = 0; j < 3; j++)
				m.pos[3 * nv + j] = (float)pt[j];
			l->verts[i] = nv++;
		}
	}
	template_init(&fit, TEMPLATE_MOUTH, 0);
	assert_int_equal(template_fit_organ(&fit, &m, &an, NULL), 0);
	for (uint32_t k = 0; k < fit.ncurves; k++)
		maxe = fmax(maxe, fmax(fabs(fit.curves[k].w_rel - truth.curves[k].w_rel),
				       fabs(fit.curves[k].h_rel - truth.curves[k].h_rel)));
	printf("checked: mouth fitted from annotation loops on a mesh: L %.6f (true %.6f), max parameter error %.2g\n",
	       fit.frame.L, truth.frame.L, maxe);
	assert_true(fabs(fit.frame.L - truth.frame.L) < 1e-4 * truth.frame.L);
	assert_true(maxe < 1e-4);	/* float vertex positions */
	annot_free(&an);
	mesh_free(&m);
}

static void test_files(void **state)
{
	struct template_organ_params tp, back;
	struct errbuf eb = {""};
	char *js;
	FILE *f = fopen("host/data/templates/mouth_open.json", "r");

	(void)state;
	if (!f)	/* the tree's own file: missing is a failure, not a skip */
		fail_msg("cannot open host/data/templates/mouth_open.json (run from the top of the tree)");
	fclose(f);
	assert_int_equal(template_load("host/data/templates/mouth_open.json", TEMPLATE_MOUTH, &tp, &eb), 0);
	assert_int_equal(tp.ncurves, 5);
	assert_true(tp.curves[0].w_rel > 0 && tp.curves[4].w_rel < 0);
	assert_int_equal(template_load("host/data/templates/mouth_closed.json", TEMPLATE_MOUTH, &tp, &eb), 0);
	assert_int_equal(tp.ncurves, 4);
	assert_int_equal(tp.closed, 1);
	assert_int_equal(template_load("host/data/templates/eye.json", TEMPLATE_EYE_LEFT, &tp, &eb), 0);
	assert_int_equal(tp.curves[0].id, CURVE_EYE_LEFT_UPPER);
	printf("checked: default files mouth_open (5 curves), mouth_closed (4), eye (2) load\n");
	tp.frame.L = 12.5;
	tp.frame.x[0] = tp.frame.y[1] = tp.frame.z[2] = 1;
	assert_int_equal(template_to_json(&tp, &js), 0);
	assert_int_equal(template_parse_json(js, strlen(js), TEMPLATE_EYE_LEFT, &back, "rt", &eb), 0);
	assert_true(back.frame.L == 12.5 && back.curves[1].w_rel == tp.curves[1].w_rel);
	printf("checked: round trip %s\n", js);
	free(js);
	{
		static const struct { const char *json, *want; } bad[] = {
			{"{\"organ\":\"mouth\",\"curves\":[]}", "must list 5"},
			{"{\"organ\":\"nose\",\"curves\":[]}", "\"organ\" must be"},
			{"{\"organ\":\"mouth\",\"closed\":1}", "\"closed\" must be"},
			{"{\"organ\":\"mouth\",\"closed\":true,\"curves\":[{\"curve\":\"mouth_upper1\",\"w_rel\":0.1,\"h_rel\":0},{\"curve\":\"mouth_upper1\",\"w_rel\":0.1,\"h_rel\":0},{\"curve\":\"mouth_middle\",\"w_rel\":0.1,\"h_rel\":0},{\"curve\":\"mouth_lower\",\"w_rel\":0.1,\"h_rel\":0}]}", "given twice"},
			{"{\"organ\":\"eye\",\"curves\":[{\"curve\":\"upper\",\"w_rel\":3,\"h_rel\":0},{\"curve\":\"lower\",\"w_rel\":0,\"h_rel\":0}]}", "<= 1"},
			{"{\"organ\":\"eye\",\"curves\":[{\"curve\":\"upper\",\"h_rel\":0},{\"curve\":\"lower\",\"w_rel\":0,\"h_rel\":0}]}", "missing \"w_rel\""},
			{"{\"organ\":\"eye\",\"curves\":[{\"curve\":\"upper\",\"w_rel\":\"x\",\"h_rel\":0},{\"curve\":\"lower\",\"w_rel\":0,\"h_rel\":0}]}", "not a finite number"},
			{"{\"organ\":\"eye\",\"curves\":[{\"curve\":\"iris\",\"w_rel\":0,\"h_rel\":0},{\"curve\":\"lower\",\"w_rel\":0,\"h_rel\":0}]}", "unknown"},
			{"{\"organ\":\"eye\",\"curves\":[{\"curve\":\"upper\",\"w_rel\":0,\"h_rel\":0},{\"curve\":\"lower\",\"w_rel\":0,\"h_rel\":0}],\"frame\":{\"c\":[0,0,0],\"x\":[1,0,0],\"y\":[1,0,0],\"z\":[0,0,1],\"L\":1}}", "orthonormal"},
			{"{\"organ\":", "not valid JSON"},
		};
		for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
			enum template_organ o = strstr(bad[i].json, "eye") ? TEMPLATE_EYE_RIGHT : TEMPLATE_MOUTH;
			int r = template_parse_json(bad[i].json, strlen(bad[i].json), o, &tp, "bad.json", &eb);
			printf("checked: bad file %zu -> %d \"%s\"\n", i, r, eb.msg);
			assert_int_equal(r, -EINVAL);
			assert_non_null(strstr(eb.msg, bad[i].want));
		}
	}
	assert_int_equal(template_load("/nonexistent/t.json", TEMPLATE_MOUTH, &tp, &eb), -ENOENT);
	printf("checked: missing file -> \"%s\"\n", eb.msg);
}

/* template_param_check: names against the templates (and the loaded
 * model's), values against the documented ranges; messages name the
 * curve or parameter and the allowed range. */
static void expect_param(const char *t, const char *n, double v, const struct annotations *a,
			 int want, const char *words)
{
	struct errbuf eb = { "" };
	int rc = template_param_check(t, n, v, a, &eb);

	printf("  %s.%s=%g%s: %d %s\n", t, n, v, a ? " (model loaded)" : "", rc,
	       rc ? eb.msg : "(ok)");
	assert_int_equal(rc, want);
	if (want)
		for (const char *w = words; *w; w += strlen(w) + 1)
			assert_non_null(strstr(eb.msg, w));
}

static void test_param_check(void **state)
{
	struct annotations a;
	uint32_t v[3] = { 1, 2, 3 };

	(void)state;
	expect_param("mouth_upper1", "w_rel", 0.3, NULL, 0, "");
	expect_param("mouth_lower", "h_rel", -TEMPLATE_REL_MAX, NULL, 0, "");
	expect_param("eye_left_lower", "h_rel", TEMPLATE_REL_MAX, NULL, 0, "");
	expect_param("mouth", "l_scale", DEFORM_BOUND_LMIN, NULL, 0, "");
	expect_param("eye_right", "l_scale", DEFORM_BOUND_LMAX, NULL, 0, "");
	expect_param("nose", "w_rel", 0.1, NULL, -EINVAL, "'nose' does not exist\0mouth_upper1\0");
	expect_param("nose_tip", "l_scale", 1, NULL, -EINVAL, "'nose_tip' does not exist\0");
	expect_param("mouth_upper1", "w", 0.1, NULL, -EINVAL,
		     "mouth_upper1 has no parameter 'w'\0w_rel, h_rel in [-1, 1]\0");
	expect_param("mouth", "w_rel", 0.1, NULL, -EINVAL,
		     "organ mouth has no parameter 'w_rel'\0l_scale in [0.9, 1.1]\0");
	expect_param("mouth", "l_scale", 1e308, NULL, -EINVAL,
		     "mouth.l_scale: 1e+308 is outside the allowed range [0.9, 1.1]\0");
	expect_param("mouth", "l_scale", 1.1000001, NULL, -EINVAL, "outside\0");
	expect_param("mouth_lower", "w_rel", -1.0000001, NULL, -EINVAL,
		     "mouth_lower.w_rel\0[-1, 1]\0");
	expect_param("mouth_lower", "w_rel", NAN, NULL, -EINVAL, "not a finite number\0[-1, 1]\0");
	expect_param("mouth_lower", "w_rel", INFINITY, NULL, -EINVAL, "not a finite number\0");
	/* A loaded model: closed mouth, no left eye contour. */
	annot_init(&a);
	for (int c = CURVE_MOUTH_UPPER1; c <= CURVE_EYE_RIGHT_LOWER; c++)
		if (c != CURVE_MOUTH_MIDDLE2)
			assert_int_equal(annot_set_curve(&a, (enum annot_curve)c, v, 3), 0);
	a.mouth_closed = 1;
	expect_param("mouth_middle1", "w_rel", 0.1, &a, 0, "");
	expect_param("mouth", "l_scale", 1.0, &a, 0, "");
	expect_param("eye_right_upper", "h_rel", 0.2, &a, 0, "");
	expect_param("mouth_middle2", "w_rel", 0.1, &a, -EINVAL,
		     "mouth_middle2 is not in the loaded model's templates\0closed mouth\0");
	expect_param("eye_left_upper", "w_rel", 0.1, &a, -EINVAL,
		     "eye_left_upper is not in the loaded model's templates\0");
	expect_param("eye_left", "l_scale", 1.0, &a, -EINVAL,
		     "organ eye_left is not in the loaded model's templates (no eye_left_upper\0");
	annot_free(&a);
	printf("checked: 5 valid overrides at the range ends; unknown curve/organ/parameter, "
	       "out of range (1e308, just past each bound), NaN and inf refused naming "
	       "target, parameter and range; against a closed-mouth model without a left eye: "
	       "mouth_middle2, eye_left_upper, eye_left refused\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_frame),
		cmocka_unit_test(test_golden_fit),
		cmocka_unit_test(test_fit_from_rays),
		cmocka_unit_test(test_fit_organ),
		cmocka_unit_test(test_files),
		cmocka_unit_test(test_param_check),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
