/* cli_annotate.c - scanfit annotate: make a model's annotation file from a
 * list of its 68 landmark vertex ids (e.g. ICT-FaceKit's landmarks68.json),
 * deriving the mouth and eye contour loops along mesh edges. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/head/annot.h"
#include "host/head/annot_derive.h"
#include "host/cli/cli.h"
#include "host/mesh/mesh_io.h"

#define LANDMARK_FILE_MAX (1u << 20)

static const char annotate_usage[] =
	"SYNOPSIS\n"
	"    scanfit annotate MODEL --landmarks FILE.json [--unit-mm MM] [--out A]\n\n"
	"    Writes MODEL's annotation file (host/head/ANNOTATIONS.md) from its 68\n"
	"    landmark vertex ids: FILE.json is {\"indices\": [68 ids]} (optionally\n"
	"    with \"index_base\": 0 or 1), as ICT-FaceKit's landmarks68.json, or a\n"
	"    plain JSON array of 68 ids. The mouth and eye contour loops are derived\n"
	"    from the landmarks along shortest mesh-edge paths.\n"
	"        --landmarks FILE  the landmark ids (Multi-PIE order)\n"
	"        --unit-mm MM      millimetres per model unit (default 10: cm)\n"
	"        --out A           output (default MODEL.annot.json beside MODEL,\n"
	"                          where 'scanfit fit --model MODEL' finds it)\n";

/* Reads the 68 ids of a landmark file into a->landmarks. */
static int read_landmarks(const char *path, uint32_t nverts, struct annotations *a,
			  struct errbuf *eb)
{
	const cJSON *arr, *base;
	char *buf;
	size_t len;
	int rc, off = 0, i = 0;
	cJSON *root;

	rc = mesh_io_read_file(path, LANDMARK_FILE_MAX, &buf, &len, eb);
	if (rc)
		return rc;
	root = cJSON_ParseWithLength(buf, len);
	free(buf);
	if (!root)
		return errbuf_set(eb, -EINVAL, "%s: not valid JSON", path);
	arr = cJSON_IsArray(root) ? root : cJSON_GetObjectItemCaseSensitive(root, "indices");
	base = cJSON_IsObject(root) ? cJSON_GetObjectItemCaseSensitive(root, "index_base") : NULL;
	if (base && (!cJSON_IsNumber(base) || (base->valuedouble != 0 && base->valuedouble != 1))) {
		cJSON_Delete(root);
		return errbuf_set(eb, -EINVAL, "%s: \"index_base\" must be 0 or 1", path);
	}
	off = base ? (int)base->valuedouble : 0;
	if (!cJSON_IsArray(arr) || cJSON_GetArraySize(arr) != ANNOT_LANDMARKS) {
		cJSON_Delete(root);
		return errbuf_set(eb, -EINVAL, "%s: expected an array \"indices\" of exactly %d "
				  "vertex ids", path, ANNOT_LANDMARKS);
	}
	for (const cJSON *it = arr->child; it; it = it->next, i++) {
		double v = cJSON_IsNumber(it) ? it->valuedouble - off : -1;

		if (!(v >= 0 && v < nverts && v == (double)(uint32_t)v)) {
			cJSON_Delete(root);
			return errbuf_set(eb, -EINVAL, "%s: landmark %d: not a vertex id of the model "
					  "(0..%u)", path, i, nverts - 1);
		}
		a->landmarks[i] = (uint32_t)v;
	}
	cJSON_Delete(root);
	return 0;
}

static int annotate_run(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "landmarks", required_argument, NULL, 'l' },
		{ "unit-mm", required_argument, NULL, 'u' },
		{ "out", required_argument, NULL, 'o' },
		{ 0 }
	};
	const char *lm = NULL, *out = NULL;
	struct errbuf eb = { "" };
	struct annotations a;
	struct mesh m;
	double unit = 10;
	char outbuf[4096], *end;
	int c, rc, code = CLI_EXIT_OK;

	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		switch (c) {
		case 'l': lm = optarg; break;
		case 'o': out = optarg; break;
		case 'u':
			unit = strtod(optarg, &end);
			if (*end || !(unit > 0 && unit < 1e6))
				return cli_usage_error("annotate", "--unit-mm takes a positive number, "
						       "not '%s'", optarg);
			break;
		default:
			return cli_usage_error("annotate", "bad option");
		}
	}
	if (optind + 1 != argc)
		return cli_usage_error("annotate", "expected exactly one MODEL file");
	if (!lm)
		return cli_usage_error("annotate", "--landmarks FILE is required");
	if (!out) {
		if (annot_path_for_model(argv[optind], outbuf, sizeof(outbuf)) < 0)
			return cli_usage_error("annotate", "model path too long; give --out");
		out = outbuf;
	}
	rc = mesh_load(argv[optind], &m, &eb);
	if (rc)
		return cli_error("annotate", cli_exit_for_input(rc), "%s", eb.msg);
	annot_init(&a);
	a.unit_mm = unit;
	rc = read_landmarks(lm, m.nverts, &a, &eb);
	if (!rc)
		rc = annot_derive_contours(&m, &a, &eb);
	if (!rc)
		rc = annot_validate(&a, &m, &eb);
	if (rc) {
		code = cli_error("annotate", CLI_EXIT_INPUT, "%s", eb.msg);
		goto out;
	}
	rc = annot_json_save(out, &a, &eb);
	if (rc) {
		code = cli_error("annotate", CLI_EXIT_OUTPUT, "%s", eb.msg);
		goto out;
	}
	printf("%s\n", out);
out:
	annot_free(&a);
	mesh_free(&m);
	return code;
}

CLI_COMMAND(annotate, .name = "annotate", .run = annotate_run,
	    .summary = "make a model's annotation file from its 68 landmark ids",
	    .usage = annotate_usage, .order = 15)
