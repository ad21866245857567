/* cli_fit.c - scanfit fit: load model + texture + correspondences, fit, report residuals, save the session. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include <cjson/cJSON.h>

#include "host/cli/cli.h"
#include "host/fit/deform.h"
#include "host/landmarks/landmarks.h"
#include "host/session/session.h"

#define FIT_STR(x) #x
#define FIT_XSTR(x) FIT_STR(x)

static const char fit_usage[] =
	"SYNOPSIS\n"
	"    scanfit fit [--model M [--annotations A]] --texture T [--meta F]\n"
	"                [--correspondences C | --auto [--detector D]] [--param CURVE.NAME=V]...\n"
	"                [--stages LIST] [--huber MM] --out SESSION [--json]\n\n"
	"    Fits the model to the texture and saves the session.\n"
	"    -m, --model M            model file (OBJ, PLY, glTF, thesis .txt...; its\n"
	"                             annotations are read from M.annot.json beside it);\n"
	"                             default: the built-in generic head\n"
	"    -a, --annotations A      annotation file for the model\n"
	"    -t, --texture T          texture image (PNG, JPEG, PPM, TIFF...)\n"
	"        --meta F             scan metadata JSON; default: T with its extension\n"
	"                             replaced by .json, else T.json, else scan.json in\n"
	"                             T's directory (what the station and 'make demo'\n"
	"                             write); without it T is treated as a plain photo\n"
	"        --no-meta            ignore any scan metadata beside T\n"
	"    -c, --correspondences C  correspondence file (format below)\n"
	"        --auto               find the 68 landmarks automatically and use them\n"
	"                             (MediaPipe's Apache-2.0 face landmark model on\n"
	"                             virtual frontal views of a scan; as 'scanfit\n"
	"                             landmarks'); refused (exit 7) below a confidence\n"
	"                             of 0.9: check them with 'scanfit landmarks'\n"
	"        --detector D         mediapipe (default) or dlib: for comparison only,\n"
	"                             its model's licence excludes commercial use\n"
	"    -p, --param CURVE.NAME=V override a template parameter: CURVE is a curve\n"
	"                             (mouth_upper1 .. eye_left_lower) with NAME w_rel or\n"
	"                             h_rel, or an organ (mouth, eye_right, eye_left) with\n"
	"                             NAME l_scale (half-width factor); w_rel and h_rel\n"
	"                             in [-" FIT_XSTR(TEMPLATE_REL_MAX) ", " FIT_XSTR(TEMPLATE_REL_MAX)
	"], l_scale in [" FIT_XSTR(DEFORM_BOUND_LMIN) ", " FIT_XSTR(DEFORM_BOUND_LMAX) "]; anything else\n"
	"                             (a curve the model has not, a NaN) is refused\n"
	"                             (exit 2)\n"
	"        --stages LIST        the fit stages to run, comma-separated, in this\n"
	"                             order whatever the order given: place (yaw, axis,\n"
	"                             height, width/height/depth scale to the marks'\n"
	"                             rays), shape (the head's proportions), deform\n"
	"                             (free-form: the whole mesh follows the marks onto\n"
	"                             their rays), templates (mouth and eye curves),\n"
	"                             all (the default). The texture mapping from the\n"
	"                             fitted model's own projection always follows\n"
	"        --huber MM           robust loss threshold of place and shape: marks\n"
	"                             farther than this from their rays pull less\n"
	"                             (default 3 mm; 0.1..50)\n"
	"    -o, --out SESSION        session file to write (JSON)\n"
	"        --json               print the report as one JSON object (keys include\n"
	"                             rms_px_before, rms_px_after, organs, method,\n"
	"                             stages: per stage the marks' distance to their\n"
	"                             rays in mm (median, max), the residual in px\n"
	"                             (rms_px, and organs_px per organ) and what it\n"
	"                             changed; patch_correction_px: what the\n"
	"                             Delaunay patches still correct, mean and max;\n"
	"                             fit_cpu_s: CPU seconds of the fit itself, not\n"
	"                             loading or saving: all_threads and main_thread)\n"
	"    Without correspondences and without --auto, a texture WITH scan metadata\n"
	"    is mapped by the metric cylinder alone, and the landmark positions it\n"
	"    predicts are listed (and used as the feature points); a plain photo\n"
	"    without correspondences is refused (exit 7).\n"
	"    The report gives, per organ and overall, the RMS distance in texture\n"
	"    pixels between where the model's feature vertices land and the marked\n"
	"    points, before (the model as loaded, in the station's calibrated\n"
	"    placement) and after the fit, and per stage what it did. Each organ's template\n"
	"    change is bounded by the deformation's no-flip limits, and an organ\n"
	"    whose fit would raise its own residual is left at rest (unless a\n"
	"    --param sets it).\n";

struct fit_opts {
	const char *model, *annot, *texture, *meta, *corr, *out, *stages;
	double huber;
	int no_meta, autolm, json;
	enum landmarks_detector detector;
};

/* "mouth_upper1.w_rel=0.3" -> session_set_tparam. */
static int fit_param(struct session *s, const char *arg)
{
	char curve[SESSION_NAME_MAX] = "", name[SESSION_NAME_MAX] = "";
	const char *dot = strchr(arg, '.'), *eq = strchr(arg, '=');
	struct errbuf eb = { "" };
	char *end;
	double v;

	if (!dot || !eq || eq < dot || dot - arg >= SESSION_NAME_MAX ||
	    eq - dot - 1 >= SESSION_NAME_MAX)
		return cli_usage_error("fit", "--param '%s': expected CURVE.NAME=VALUE", arg);
	memcpy(curve, arg, (size_t)(dot - arg));
	memcpy(name, dot + 1, (size_t)(eq - dot - 1));
	v = strtod(eq + 1, &end);
	if (end == eq + 1 || *end || !isfinite(v))
		return cli_usage_error("fit", "--param '%s': '%s' is not a number", arg, eq + 1);
	if (session_set_tparam(s, curve, name, v, &eb))
		return cli_usage_error("fit", "--param '%s': %s", arg, eb.msg);
	return 0;
}

/* The detector's 68 points -> correspondences through the model's landmark
 * ids; doubtful points (low confidence) are refused, not used. */
static int fit_auto(struct session *s, enum landmarks_detector det, struct errbuf *eb)
{
	struct landmarks_result lr;
	struct session_corr c[LANDMARKS_COUNT];
	uint32_t n = 0;
	int rc = landmarks_find(det, &s->texture, s->has_meta ? &s->meta : NULL, &lr, eb);

	if (rc)
		return rc;
	if (det == LANDMARKS_MEDIAPIPE && lr.confidence < LANDMARKS_LOW_CONFIDENCE)
		return errbuf_set(eb, -ESRCH, "the face was found with a confidence of %.2f only "
				  "(< %.2f): check the points of 'scanfit landmarks' and give them "
				  "with --correspondences", lr.confidence, LANDMARKS_LOW_CONFIDENCE);
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		uint32_t v = s->annot.landmarks[i], j;
		if (v == ANNOT_NO_VERTEX)
			continue;
		for (j = 0; j < n && c[j].vertex != v; j++)
			;
		if (j < n)
			continue;	/* closed mouth: inner landmarks share vertices */
		c[n].vertex = v;
		c[n].x = fmin(fmax(lr.pts[i][0], 0), s->texture.width);
		c[n].y = fmin(fmax(lr.pts[i][1], 0), s->texture.height);
		n++;
	}
	if (!n)
		return errbuf_set(eb, -EINVAL, "the model has no landmark annotations for --auto");
	if (cli_verbosity)
		fprintf(stderr, "scanfit fit: %s found %d face(s); %u landmarks used "
			"(confidence %.2f)\n", landmarks_detector_name(det), lr.nfaces, n,
			lr.confidence);
	return session_corr_set_all(s, c, n, eb);
}

static void fit_print_text(const struct session *s, const char *out)
{
	const struct session_result *r = &s->result;

	printf("fitted: %u correspondences, %s\n", s->st.ncorr, r->method);
	printf("texture: %s (%dx%d)%s%s\n", s->texture_path, s->texture.width, s->texture.height,
	       s->has_meta ? ", scan metadata " : ", no scan metadata",
	       s->has_meta ? s->meta_path : "");
	printf("mapped through feature patches: %u of %u vertices; patch correction at the marks "
	       "mean %.2f px, max %.2f px\n", r->nmapped, r->mesh.nverts, r->patch_mean_px,
	       r->patch_max_px);
	if (s->st.ncorr)
		printf("%-10s %11s %10s %8s  %s\n", "stage", "ray_med_mm", "ray_max_mm", "rms_px",
		       "change");
	for (int k = 0; s->st.ncorr && k < SESSION_STAGES; k++)
		if (r->stage[k].ran)
			printf("%-10s %11.2f %10.2f %8.2f  %s\n", session_stage_name((enum session_stage)k),
			       r->stage[k].ray_median_mm, r->stage[k].ray_max_mm, r->stage[k].rms_px,
			       r->stage[k].change);
	if (s->st.ncorr) {
		printf("%-10s", "stage px");
		for (int g = 0; g < RESIDUAL_GROUPS; g++)
			printf(" %10s", residual_group_name((enum residual_group)g));
		printf("\n");
	}
	for (int k = 0; s->st.ncorr && k < SESSION_STAGES; k++) {
		if (!r->stage[k].ran)
			continue;
		printf("%-10s", session_stage_name((enum session_stage)k));
		for (int g = 0; g < RESIDUAL_GROUPS; g++)
			if (r->stage[k].organ_n[g])
				printf(" %10.2f", r->stage[k].organ_rms_px[g]);
			else
				printf(" %10s", "-");
		printf("\n");
	}
	if (r->nres) {
		printf("%-12s %5s %14s %13s %12s\n", "residual", "n", "rms_px_before", "rms_px_after",
		       "max_px_after");
		for (uint32_t i = 0; i < r->nres; i++)
			printf("%-12s %5u %14.2f %13.2f %12.2f\n", r->res[i].name, r->res[i].n,
			       r->res[i].rms_before, r->res[i].rms_after, r->res[i].max_after);
	}
	printf("session: %s\n", out);
}

/* CPU time of the fit alone (issue 8's goal is on it, not on loading the
 * files): every thread of the process (the mapping uses two on large
 * meshes), and the calling thread's own. */
struct fit_cpu {
	double all_s, main_s;
};

static void fit_cpu_now(struct fit_cpu *t)
{
	struct rusage ru;
	struct timespec ts;

	getrusage(RUSAGE_SELF, &ru);
	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
	t->all_s = (double)ru.ru_utime.tv_sec + ru.ru_utime.tv_usec / 1e6 +
		   (double)ru.ru_stime.tv_sec + ru.ru_stime.tv_usec / 1e6;
	t->main_s = (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static int fit_print_json(const struct session *s, const char *out, const double (*pred)[2],
			  const int *known, const struct fit_cpu *cpu)
{
	const struct session_result *r = &s->result;
	const struct session_residual *all = r->nres ? &r->res[r->nres - 1] : NULL;
	cJSON *o = cJSON_CreateObject(), *a;
	char *txt;

	if (!o)
		return CLI_EXIT_FAIL;
	cJSON_AddStringToObject(o, "session", out);
	cJSON_AddStringToObject(o, "model", *s->model_path ? s->model_path : "(built-in head)");
	cJSON_AddStringToObject(o, "texture", s->texture_path);
	cJSON_AddStringToObject(o, "meta", s->meta_path);
	cJSON_AddBoolToObject(o, "metric", r->metric);
	cJSON_AddStringToObject(o, "method", r->method);
	cJSON_AddNumberToObject(o, "correspondences", s->st.ncorr);
	cJSON_AddNumberToObject(o, "vertices", r->mesh.nverts);
	cJSON_AddNumberToObject(o, "mapped_vertices", r->nmapped);
	a = cJSON_AddObjectToObject(o, "fit_cpu_s");
	cJSON_AddNumberToObject(a, "all_threads", cpu->all_s);
	cJSON_AddNumberToObject(a, "main_thread", cpu->main_s);
	if (all) {
		cJSON_AddNumberToObject(o, "rms_px_before", all->rms_before);
		cJSON_AddNumberToObject(o, "rms_px_after", all->rms_after);
		cJSON_AddNumberToObject(o, "max_px_after", all->max_after);
	} else {
		cJSON_AddNullToObject(o, "rms_px_before");
		cJSON_AddNullToObject(o, "rms_px_after");
	}
	if (s->st.ncorr) {
		cJSON *pc = cJSON_AddObjectToObject(o, "patch_correction_px"), *b;
		cJSON_AddNumberToObject(pc, "mean", r->patch_mean_px);
		cJSON_AddNumberToObject(pc, "max", r->patch_max_px);
		b = cJSON_AddObjectToObject(o, "unfitted");
		cJSON_AddNumberToObject(b, "ray_median_mm", r->ray_median_mm_before);
		cJSON_AddNumberToObject(b, "ray_max_mm", r->ray_max_mm_before);
		a = cJSON_AddArrayToObject(o, "stages");
		for (int k = 0; k < SESSION_STAGES; k++) {
			cJSON *x = cJSON_CreateObject();
			cJSON_AddItemToArray(a, x);
			cJSON_AddStringToObject(x, "name", session_stage_name((enum session_stage)k));
			cJSON_AddBoolToObject(x, "ran", r->stage[k].ran);
			if (!r->stage[k].ran)
				continue;
			session_stage_to_json(x, &r->stage[k]);
		}
	}
	a = cJSON_AddArrayToObject(o, "organs");
	for (uint32_t i = 0; a && i + 1 < r->nres; i++) {
		cJSON *x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddStringToObject(x, "name", r->res[i].name);
		cJSON_AddNumberToObject(x, "n", r->res[i].n);
		cJSON_AddNumberToObject(x, "rms_px_before", r->res[i].rms_before);
		cJSON_AddNumberToObject(x, "rms_px_after", r->res[i].rms_after);
		cJSON_AddNumberToObject(x, "max_px_after", r->res[i].max_after);
	}
	if (pred) {
		a = cJSON_AddArrayToObject(o, "predicted_landmarks");
		for (int i = 0; a && i < ANNOT_LANDMARKS; i++) {
			if (!known[i])
				continue;
			cJSON *x = cJSON_CreateObject();
			cJSON_AddItemToArray(a, x);
			cJSON_AddNumberToObject(x, "landmark", i);
			cJSON_AddNumberToObject(x, "x", pred[i][0]);
			cJSON_AddNumberToObject(x, "y", pred[i][1]);
		}
	}
	txt = cJSON_Print(o);
	cJSON_Delete(o);
	if (!txt)
		return CLI_EXIT_FAIL;
	printf("%s\n", txt);
	free(txt);
	return CLI_EXIT_OK;
}

static int fit_parse(int argc, char **argv, struct fit_opts *o, struct session *s)
{
	static const struct option opts[] = {
		{ "model", required_argument, NULL, 'm' },
		{ "annotations", required_argument, NULL, 'a' },
		{ "texture", required_argument, NULL, 't' },
		{ "meta", required_argument, NULL, 'M' },
		{ "no-meta", no_argument, NULL, 'N' },
		{ "correspondences", required_argument, NULL, 'c' },
		{ "auto", no_argument, NULL, 'A' },
		{ "detector", required_argument, NULL, 'D' },
		{ "param", required_argument, NULL, 'p' },
		{ "out", required_argument, NULL, 'o' },
		{ "json", no_argument, NULL, 'j' },
		{ "stages", required_argument, NULL, 'S' },
		{ "huber", required_argument, NULL, 'H' },
		{ 0 }
	};
	int c, rc;

	/* --param needs the session; collect the others first */
	while ((c = getopt_long(argc, argv, "m:a:t:c:p:o:", opts, NULL)) != -1) {
		switch (c) {
		case 'm': o->model = optarg; break;
		case 'a': o->annot = optarg; break;
		case 't': o->texture = optarg; break;
		case 'M': o->meta = optarg; break;
		case 'N': o->no_meta = 1; break;
		case 'c': o->corr = optarg; break;
		case 'A': o->autolm = 1; break;
		case 'D':
			if (landmarks_detector_parse(optarg, &o->detector))
				return cli_usage_error("fit", "--detector: 'mediapipe' or 'dlib'");
			break;
		case 'o': o->out = optarg; break;
		case 'j': o->json = 1; break;
		case 'S': o->stages = optarg; break;
		case 'H': {
			char *end;
			o->huber = strtod(optarg, &end);
			if (end == optarg || *end || !isfinite(o->huber) || o->huber < 0.1 ||
			    o->huber > 50)
				return cli_usage_error("fit", "--huber takes millimetres from 0.1 to 50, "
						       "not '%s'", optarg);
			break;
		}
		case 'p':
			if ((rc = fit_param(s, optarg)))
				return rc;
			break;
		default:
			return cli_usage_error("fit", "bad option");
		}
	}
	if (optind < argc)
		return cli_usage_error("fit", "unexpected argument '%s'", argv[optind]);
	if (!o->texture)
		return cli_usage_error("fit", "--texture is required");
	if (!o->out)
		return cli_usage_error("fit", "--out SESSION is required");
	if (o->corr && o->autolm)
		return cli_usage_error("fit", "--correspondences and --auto exclude each other");
	if (o->meta && o->no_meta)
		return cli_usage_error("fit", "--meta and --no-meta exclude each other");
	if (o->annot && !o->model)
		return cli_usage_error("fit", "--annotations needs --model");
	return 0;
}

static int fit_run(int argc, char **argv)
{
	struct fit_opts o = { 0 };
	struct errbuf eb = { "" };
	struct session *s = session_new();
	double (*pred)[2] = NULL;
	struct fit_cpu t0, t1, cpu = { 0, 0 };
	int known[ANNOT_LANDMARKS] = { 0 };
	int rc, code = CLI_EXIT_OK;
	struct session_tparam *keep = NULL;
	uint32_t nkeep = 0;

	if (!s)
		return cli_error("fit", CLI_EXIT_FAIL, "out of memory");
	/* parameters given before the model is loaded are kept across the load */
	code = fit_parse(argc, argv, &o, s);
	if (code)
		goto out;
	nkeep = s->st.ntparams;
	keep = s->st.tparams;
	s->st.tparams = NULL;
	s->st.ntparams = 0;
	rc = session_load_model(s, o.model, o.annot, &eb);
	if (rc) {
		code = cli_error("fit", cli_exit_for_input(rc), "model: %s", eb.msg);
		goto out;
	}
	/* now checked against the model's own templates too */
	for (uint32_t i = 0; i < nkeep; i++)
		if (session_set_tparam(s, keep[i].curve, keep[i].name, keep[i].value, &eb)) {
			code = cli_usage_error("fit", "--param '%s.%s=%g': %s", keep[i].curve,
					       keep[i].name, keep[i].value, eb.msg);
			goto out;
		}
	if (o.stages || o.huber > 0) {
		uint32_t mask = SESSION_STAGES_DEFAULT;
		rc = o.stages ? session_stages_parse(o.stages, &mask, &eb) : 0;
		if (!rc)
			rc = session_set_stages(s, mask, o.huber, &eb);
		if (rc) {
			code = cli_usage_error("fit", "--stages: %s", eb.msg);
			goto out;
		}
	}
	rc = session_load_texture(s, o.texture, o.no_meta ? "" : o.meta, &eb);
	if (rc) {
		code = cli_error("fit", cli_exit_for_input(rc), "%s", eb.msg);
		goto out;
	}
	if (o.corr) {
		rc = session_corr_load(s, o.corr, &eb);
		if (rc) {
			code = cli_error("fit", cli_exit_for_input(rc), "%s", eb.msg);
			goto out;
		}
	} else if (o.autolm) {
		rc = fit_auto(s, o.detector, &eb);
		if (rc) {
			code = cli_error("fit", rc == -ENOTSUP || rc == -ENOENT ? CLI_EXIT_UNAVAILABLE
					 : rc == -ESRCH || rc == -EEXIST || rc == -ERANGE ? CLI_EXIT_FIT
					 : CLI_EXIT_INPUT,
					 "--auto: %s%s", eb.msg, rc == -ENOTSUP || rc == -ENOENT
					 ? "; give --correspondences FILE instead" : "");
			goto out;
		}
	} else if (s->has_meta) {
		pred = calloc(ANNOT_LANDMARKS, sizeof(*pred));
		if (!pred || session_predict_landmarks(s, pred, known, &eb) < 0) {
			free(pred);
			pred = NULL;
		}
		if (cli_verbosity)
			fprintf(stderr, "scanfit fit: no correspondences: mapping by the metric "
				"cylinder of the scan metadata alone; the landmark positions are "
				"predicted by it, not measured\n");
	} else {
		code = cli_error("fit", CLI_EXIT_FIT, "%s has no scan metadata (a plain photo): give "
				 "correspondences with --correspondences FILE (see 'scanfit --help', "
				 "CORRESPONDENCE FILES) or --auto", o.texture);
		goto out;
	}
	fit_cpu_now(&t0);
	rc = session_fit(s, &eb);
	fit_cpu_now(&t1);
	cpu.all_s = t1.all_s - t0.all_s;
	cpu.main_s = t1.main_s - t0.main_s;
	if (rc) {
		code = cli_error("fit", rc == -ENOMEM ? CLI_EXIT_FAIL : CLI_EXIT_FIT,
				 "cannot fit: %s", eb.msg);
		goto out;
	}
	rc = session_save(s, o.out, &eb);
	if (rc) {
		code = cli_error("fit", CLI_EXIT_OUTPUT, "%s", eb.msg);
		goto out;
	}
	if (o.json) {
		code = fit_print_json(s, o.out, (const double (*)[2])pred, known, &cpu);
	} else {
		fit_print_text(s, o.out);
		if (pred) {
			printf("predicted landmarks (metric cylinder, not measured):\n");
			for (int i = 0; i < ANNOT_LANDMARKS; i++)
				if (known[i])
					printf("  %2d %8.1f %8.1f\n", i, pred[i][0], pred[i][1]);
		}
	}
out:
	free(keep);
	free(pred);
	session_free(s);
	return code;
}

CLI_COMMAND(fit, .name = "fit", .run = fit_run,
	    .summary = "fit the model to a texture and save the session",
	    .usage = fit_usage, .order = 30)
