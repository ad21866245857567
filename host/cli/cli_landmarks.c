/* cli_landmarks.c - scanfit landmarks: suggest the 68 face landmarks on a texture with dlib (optional). */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "common/atomic_file.h"
#include "host/cli/cli.h"
#include "host/landmarks/landmarks.h"
#include "host/session/session.h"

static const char landmarks_usage[] =
	"SYNOPSIS\n"
	"    scanfit landmarks TEXTURE [--meta F | --no-meta] [--out FILE.json]\n\n"
	"    Detects the most confident face with dlib and prints its 68 landmarks\n"
	"    (Multi-PIE order, texture pixels). Needs a build with dlib and its\n"
	"    68-point model; NOTE: that model's licence excludes commercial use.\n"
	"    Without them: exit 6 and a message; mark correspondences by hand.\n"
	"    On a 360-degree scan (metadata found beside TEXTURE as for 'fit', or\n"
	"    --meta) the subject's front is turned to the middle for detection.\n"
	"        --meta F     scan metadata JSON; --no-meta: treat TEXTURE as a photo\n"
	"    -o, --out FILE   write the points as a correspondence file\n"
	"                     ({\"correspondences\": [{\"landmark\", \"x\", \"y\"}...]}),\n"
	"                     usable by 'scanfit fit --correspondences'\n";

static char *landmarks_json(const char *tex, const struct image *img,
			    const struct landmarks_result *r)
{
	cJSON *o = cJSON_CreateObject(), *a;
	char *txt;

	if (!o)
		return NULL;
	cJSON_AddStringToObject(o, "source", "dlib 68-point shape predictor (non-commercial)");
	cJSON_AddStringToObject(o, "texture", tex);
	cJSON_AddNumberToObject(o, "width", img->width);
	cJSON_AddNumberToObject(o, "height", img->height);
	cJSON_AddNumberToObject(o, "faces", r->nfaces);
	cJSON_AddNumberToObject(o, "score", r->confidence);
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
		{ 0 }
	};
	const char *out = NULL, *meta = NULL;
	int no_meta = 0;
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
		else
			return cli_usage_error("landmarks", "bad option");
	}
	if (optind + 1 != argc)
		return cli_usage_error("landmarks", "expected exactly one TEXTURE");
	if (!strcmp(landmarks_backend(), "none"))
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
	rc = landmarks_detect_scan(&s->texture, s->has_meta ? &s->meta : NULL, NULL, &r, &eb);
	img = s->texture;
	memset(&s->texture, 0, sizeof(s->texture));
	session_free(s);
	if (rc) {
		image_free(&img);
		return cli_error("landmarks", rc == -ENOENT || rc == -ENOTSUP ? CLI_EXIT_UNAVAILABLE
				 : rc == -ESRCH ? CLI_EXIT_FIT : CLI_EXIT_FAIL, "%s", eb.msg);
	}
	txt = landmarks_json(argv[optind], &img, &r);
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
	    .summary = "suggest the 68 face landmarks on a texture (dlib, optional)",
	    .usage = landmarks_usage, .order = 20)
