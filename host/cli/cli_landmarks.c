/* cli_landmarks.c - scanfit landmarks: suggest the 68 face landmarks on a texture (MediaPipe by default, dlib for comparison). */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cjson/cJSON.h>

#include "common/atomic_file.h"
#include "host/cli/cli.h"
#include "host/landmarks/landmarks.h"
#include "host/session/session.h"

static const char landmarks_usage[] =
	"SYNOPSIS\n"
	"    scanfit landmarks TEXTURE [--meta F | --no-meta] [--detector D] [--out FILE.json]\n\n"
	"    Finds the one face in TEXTURE and prints its 68 landmarks (Multi-PIE\n"
	"    order, texture pixels) with a confidence. The default detector is\n"
	"    MediaPipe's face landmark model (Apache-2.0; `make deps` installs it):\n"
	"    on a 360-degree scan (metadata found beside TEXTURE as for 'fit', or\n"
	"    --meta) it looks at virtual frontal camera views of the scan and maps\n"
	"    the points back to the texture; a photo is used as it is.\n"
	"    Below a confidence of 0.9 the points are flagged as doubtful.\n"
	"    No face, several faces or a too small face: exit 7, no points.\n"
	"    Model or runtime missing: exit 6; mark correspondences by hand.\n"
	"        --meta F       scan metadata JSON; --no-meta: treat TEXTURE as a photo\n"
	"        --detector D   mediapipe (default) or dlib, for comparison only: its\n"
	"                       68-point model's licence excludes commercial use\n"
	"    -o, --out FILE   write the points as a correspondence file\n"
	"                     ({\"correspondences\": [{\"landmark\", \"x\", \"y\"}...]}),\n"
	"                     usable by 'scanfit fit --correspondences'\n";

static char *landmarks_json(const char *tex, const struct image *img,
			    const struct landmarks_result *r, enum landmarks_detector d, double ms)
{
	cJSON *o = cJSON_CreateObject(), *a;
	char *txt;

	if (!o)
		return NULL;
	cJSON_AddStringToObject(o, "detector", landmarks_detector_name(d));
	cJSON_AddStringToObject(o, "source", landmarks_detector_source(d));
	cJSON_AddStringToObject(o, "texture", tex);
	cJSON_AddNumberToObject(o, "width", img->width);
	cJSON_AddNumberToObject(o, "height", img->height);
	cJSON_AddNumberToObject(o, "faces", r->nfaces);
	cJSON_AddNumberToObject(o, "score", r->confidence);
	cJSON_AddNumberToObject(o, "confidence", r->confidence);
	cJSON_AddBoolToObject(o, "low_confidence", r->confidence < LANDMARKS_LOW_CONFIDENCE);
	cJSON_AddNumberToObject(o, "detect_ms", ms);
	a = cJSON_AddArrayToObject(o, "face_box");
	for (int i = 0; a && i < 4; i++)
		cJSON_AddItemToArray(a, cJSON_CreateNumber(r->box[i]));
	a = cJSON_AddArrayToObject(o, "correspondences");
	for (int i = 0; a && i < LANDMARKS_COUNT; i++) {
		cJSON *x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddNumberToObject(x, "landmark", i);
		cJSON_AddNumberToObject(x, "x", r->pts[i][0]);
		cJSON_AddNumberToObject(x, "y", r->pts[i][1]);
	}
	txt = cJSON_Print(o);
	cJSON_Delete(o);
	return txt;
}

static int landmarks_write(const char *path, const char *txt)
{
	struct atomic_file *af = atomic_file_begin(path, 0644);
	int rc;

	if (!af)
		return -errno;
	rc = atomic_file_write(af, txt, strlen(txt));
	if (!rc)
		rc = atomic_file_write(af, "\n", 1);
	if (rc) {
		atomic_file_abort(af);
		return rc;
	}
	return atomic_file_commit(af);
}

static int landmarks_run(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "out", required_argument, NULL, 'o' },
		{ "meta", required_argument, NULL, 'M' },
		{ "no-meta", no_argument, NULL, 'N' },
		{ "detector", required_argument, NULL, 'D' },
		{ 0 }
	};
	const char *out = NULL, *meta = NULL;
	int no_meta = 0;
	enum landmarks_detector det = LANDMARKS_DETECTOR_DEFAULT;
	struct session *s;
	struct landmarks_result r;
	struct image img = { 0 };
	struct errbuf eb = { "" };
	char *txt;
	int c, rc;

	while ((c = getopt_long(argc, argv, "o:", opts, NULL)) != -1) {
		if (c == 'o')
			out = optarg;
		else if (c == 'M')
			meta = optarg;
		else if (c == 'N')
			no_meta = 1;
		else if (c == 'D') {
			if (landmarks_detector_parse(optarg, &det))
				return cli_usage_error("landmarks", "--detector: 'mediapipe' or 'dlib'");
		} else
			return cli_usage_error("landmarks", "bad option");
	}
	if (optind + 1 != argc)
		return cli_usage_error("landmarks", "expected exactly one TEXTURE");
	if (det == LANDMARKS_DLIB && !strcmp(landmarks_backend(), "none"))
		return cli_error("landmarks", CLI_EXIT_UNAVAILABLE, "automatic landmarks are not "
				 "available: this scanfit was built without dlib (WITH_DLIB=0 or "
				 "libdlib-dev missing); mark correspondences by hand");
	s = session_new();
	if (!s)
		return cli_error("landmarks", CLI_EXIT_FAIL, "out of memory");
	rc = session_load_texture(s, argv[optind], no_meta ? "" : meta, &eb);
	if (rc) {
		session_free(s);
		return cli_error("landmarks", cli_exit_for_input(rc), "%s", eb.msg);
	}
	struct timespec t0, t1;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	rc = landmarks_find(det, &s->texture, s->has_meta ? &s->meta : NULL, &r, &eb);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	img = s->texture;
	memset(&s->texture, 0, sizeof(s->texture));
	session_free(s);
	if (rc) {
		image_free(&img);
		return cli_error("landmarks", rc == -ENOENT || rc == -ENOTSUP ? CLI_EXIT_UNAVAILABLE
				 : rc == -ESRCH || rc == -EEXIST || rc == -ERANGE ? CLI_EXIT_FIT
				 : CLI_EXIT_FAIL, "%s", eb.msg);
	}
	if (r.confidence < LANDMARKS_LOW_CONFIDENCE)
		fprintf(stderr, "scanfit landmarks: warning: low confidence %.2f (< %.2f): check "
			"every point before using them\n", r.confidence, LANDMARKS_LOW_CONFIDENCE);
	txt = landmarks_json(argv[optind], &img, &r, det, (t1.tv_sec - t0.tv_sec) * 1e3 +
			     (t1.tv_nsec - t0.tv_nsec) / 1e6);
	image_free(&img);
	if (!txt)
		return cli_error("landmarks", CLI_EXIT_FAIL, "out of memory");
	if (out) {
		rc = landmarks_write(out, txt);
		if (rc) {
			free(txt);
			return cli_error("landmarks", CLI_EXIT_OUTPUT, "%s: cannot write: %s", out,
					 strerror(-rc));
		}
		if (cli_verbosity)
			printf("%d landmarks written to %s (%d face(s), score %.2f)\n",
			       LANDMARKS_COUNT, out, r.nfaces, r.confidence);
	} else {
		printf("%s\n", txt);
	}
	free(txt);
	return CLI_EXIT_OK;
}

CLI_COMMAND(landmarks, .name = "landmarks", .run = landmarks_run,
	    .summary = "suggest the 68 face landmarks on a texture (MediaPipe; dlib to compare)",
	    .usage = landmarks_usage, .order = 20)
