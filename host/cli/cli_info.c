/* cli_info.c - scanfit info: what a model, texture, scan metadata or session file holds. */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "host/cli/cli.h"
#include "host/mesh/mesh_io.h"
#include "host/session/session.h"

static const char info_usage[] =
	"SYNOPSIS\n"
	"    scanfit info FILE\n\n"
	"    FILE is a model (counts, bounds, units, texture coordinates,\n"
	"    annotations: landmarks, contour curves, regions), a texture (size,\n"
	"    channels and the scan metadata found beside it), a scan metadata JSON,\n"
	"    or a session (inputs, correspondences, lines, template parameters,\n"
	"    fit result and residuals). The kind is told from the content.\n";

static const char *ext_of(const char *p)
{
	const char *d = strrchr(p, '.'), *s = strrchr(p, '/');

	return d && (!s || d > s) ? d + 1 : "";
}

static int is_image_ext(const char *e)
{
	static const char *const exts[] = { "png", "jpg", "jpeg", "ppm", "pgm", "pnm", "tif",
					    "tiff", "bmp", "exr", "gif", "webp", NULL };

	for (int i = 0; exts[i]; i++)
		if (!strcasecmp(e, exts[i]))
			return 1;
	return 0;
}

/* First bytes of a JSON file decide session vs scan metadata. */
static int json_kind(const char *path)
{
	char buf[4096];
	size_t n;
	FILE *f = fopen(path, "rb");

	if (!f)
		return 0;
	n = fread(buf, 1, sizeof(buf) - 1, f);
	fclose(f);
	buf[n] = '\0';
	if (strstr(buf, "\"" SESSION_FORMAT_NAME "\""))
		return 's';
	if (strstr(buf, "\"deg_per_column\"") || strstr(buf, "\"columns_per_rev\""))
		return 'm';
	return 0;
}

static void print_meta(const struct scan_meta *m)
{
	printf("  scan id:        %s\n", m->id);
	printf("  range:          %.1f deg from %.1f deg, %.4f deg/column\n", m->range_deg,
	       m->start_deg, m->deg_per_column);
	printf("  size:           %u columns x %u rows (%u columns per revolution)\n", m->columns,
	       m->rows, m->columns_per_rev);
	printf("  rows:           row 0 at %.1f mm, %.4f mm/row\n", m->row0_height_mm, m->mm_per_row);
	printf("  camera:         %s %s %ux%u, slit %u+%u, radius %.1f mm, height %.1f mm\n",
	       m->camera.device, m->camera.pixel_format, m->camera.frame_width,
	       m->camera.frame_height, m->camera.slit_x, m->camera.slit_width,
	       m->camera.radius_mm, m->camera.height_mm);
	printf("  frames:         %u captured, %u dropped\n", m->frames_captured, m->frames_dropped);
	printf("  calibration:    version %u; firmware %s; board %s\n", m->calibration_version,
	       m->firmware_version, m->board_id);
	if (m->texture_file[0])
		printf("  texture file:   %s (%llu bytes, sha256 %s)\n", m->texture_file,
		       (unsigned long long)m->texture_bytes, m->texture_sha256);
}

static void print_model(const struct mesh *m, const struct annotations *a, int has_annot)
{
	float mn[3], mx[3];

	mesh_bounds(m, mn, mx);
	printf("  vertices:       %u\n  triangles:      %u\n", m->nverts, m->ntris);
	printf("  bounds:         x %.3f..%.3f  y %.3f..%.3f  z %.3f..%.3f\n", mn[0], mx[0], mn[1],
	       mx[1], mn[2], mx[2]);
	if (m->unit_mm > 0)
		printf("  units:          %g mm per unit (height %.1f mm)\n", m->unit_mm,
		       (mx[1] - mn[1]) * m->unit_mm);
	else
		printf("  units:          unknown\n");
	printf("  texture coords: %s\n", m->corner_uv ? "per corner" : m->uv ? "per vertex" : "none");
	if (!has_annot) {
		printf("  annotations:    none\n");
		return;
	}
	printf("  landmarks:      %d of %d\n", annot_landmark_count(a), ANNOT_LANDMARKS);
	for (int c = 0; c < CURVE_COUNT; c++)
		if (a->curves[c].n)
			printf("  curve %-16s %u vertices\n", annot_curve_name((enum annot_curve)c),
			       a->curves[c].n);
	printf("  mouth:          %s\n", a->mouth_closed ? "closed" : "open");
	for (uint32_t r = 0; r < a->nregions; r++)
		printf("  region %-15s %u vertices\n", a->regions[r].name, a->regions[r].n);
}

static int info_session(const char *path)
{
	struct errbuf eb = { "" };
	struct session *s = session_new();
	int rc;

	if (!s)
		return cli_error("info", CLI_EXIT_FAIL, "out of memory");
	rc = session_load(s, path, &eb);
	if (rc) {
		session_free(s);
		return cli_error("info", cli_exit_for_input(rc), "%s", eb.msg);
	}
	printf("%s: scanfit session (format version %d)\n", path, SESSION_FORMAT_VERSION);
	printf("  model:          %s\n", *s->model_path ? s->model_path : "(built-in generic head)");
	printf("  texture:        %s (%dx%d)\n", s->texture_path, s->texture.width, s->texture.height);
	printf("  scan metadata:  %s\n", *s->meta_path ? s->meta_path : "none (plain photo)");
	printf("  correspondences: %u\n  lines:          %u\n  pending picks:  %u\n",
	       s->st.ncorr, s->st.nlines, s->st.npending);
	printf("  association:    %s\n", s->st.assoc == SESSION_ASSOC_SIDES ? "sides" : "pairwise");
	for (uint32_t i = 0; i < s->st.ntparams; i++)
		printf("  template %s.%s = %g\n", s->st.tparams[i].curve, s->st.tparams[i].name,
		       s->st.tparams[i].value);
	if (!s->result.valid) {
		printf("  fit:            not fitted\n");
	} else {
		printf("  fit:            %s; %u vertices mapped through feature patches\n",
		       s->result.method, s->result.nmapped);
		for (uint32_t i = 0; i < s->result.nres; i++)
			printf("  residual %-10s n %3u  rms %.2f px -> %.2f px (max %.2f)\n",
			       s->result.res[i].name, s->result.res[i].n, s->result.res[i].rms_before,
			       s->result.res[i].rms_after, s->result.res[i].max_after);
	}
	session_free(s);
	return CLI_EXIT_OK;
}

static int info_texture(const char *path)
{
	struct errbuf eb = { "" };
	struct session *s = session_new();
	int rc;

	if (!s)
		return cli_error("info", CLI_EXIT_FAIL, "out of memory");
	rc = session_load_texture(s, path, NULL, &eb);
	if (rc) {
		session_free(s);
		return cli_error("info", cli_exit_for_input(rc), "%s", eb.msg);
	}
	printf("%s: texture %dx%d, %d channel(s)\n", path, s->texture.width, s->texture.height,
	       s->texture.channels);
	if (s->has_meta) {
		printf("  scan metadata:  %s\n", s->meta_path);
		print_meta(&s->meta);
	} else {
		printf("  scan metadata:  none found (a plain photo: fitting needs correspondences)\n");
	}
	session_free(s);
	return CLI_EXIT_OK;
}

static int info_run(int argc, char **argv)
{
	const char *path;
	struct errbuf eb = { "" };
	int rc, kind;

	if (getopt_long(argc, argv, "", (const struct option[]){ { 0 } }, NULL) != -1)
		return cli_usage_error("info", "bad option");
	if (optind + 1 != argc)
		return cli_usage_error("info", "expected exactly one FILE");
	path = argv[optind];
	if (is_image_ext(ext_of(path)))
		return info_texture(path);
	kind = !strcasecmp(ext_of(path), "json") ? json_kind(path) : 0;
	if (kind == 's')
		return info_session(path);
	if (kind == 'm') {
		struct scan_meta m;
		memset(&m, 0, sizeof(m));
		rc = scanmeta_load(path, &m, &eb);
		if (rc)
			return cli_error("info", cli_exit_for_input(rc), "%s", eb.msg);
		printf("%s: scan metadata (format %d)\n", path, m.format);
		print_meta(&m);
		return CLI_EXIT_OK;
	}
	if (!strcasecmp(ext_of(path), "json"))
		return cli_error("info", CLI_EXIT_INPUT, "%s: neither a session nor scan metadata", path);
	{
		struct session *s = session_new();
		if (!s)
			return cli_error("info", CLI_EXIT_FAIL, "out of memory");
		rc = session_load_model(s, path, NULL, &eb);
		if (rc) {
			session_free(s);
			return cli_error("info", cli_exit_for_input(rc), "%s", eb.msg);
		}
		printf("%s: model\n", path);
		print_model(&s->model, &s->annot, s->has_annot);
		session_free(s);
	}
	return CLI_EXIT_OK;
}

CLI_COMMAND(info, .name = "info", .run = info_run,
	    .summary = "describe a model, texture, scan metadata or session file",
	    .usage = info_usage, .order = 10)
