/* cli_render.c - scanfit render: front, three-quarter and profile PNGs of a fitted session, headless. */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "host/cli/cli.h"
#include "host/render/render.h"
#include "host/session/session.h"

static const char render_usage[] =
	"SYNOPSIS\n"
	"    scanfit render SESSION --out DIR [--overlay] [--size WxH]\n\n"
	"    Renders the fitted, textured model (headless: EGL surfaceless) into\n"
	"    DIR/front.png, DIR/three_quarter.png (camera toward the subject's\n"
	"    left) and DIR/profile.png (the subject's left side). A session that\n"
	"    was not fitted is fitted first.\n"
	"    -o, --out DIR        output directory (created)\n"
	"        --overlay        draw the feature points (red) and the organ\n"
	"                         template curves (green)\n"
	"    -s, --size WxH       image size in pixels (default 600x750)\n";

/* Overlay data from the session: marked vertices and annotation loops. */
struct render_overlay {
	float *pts;
	uint32_t npts;
	float *cpts;
	uint32_t starts[CURVE_COUNT + 1];
	struct render_polylines lines;
};

static int overlay_build(const struct session *s, const struct mesh *m, struct render_overlay *o)
{
	uint32_t total = 0;

	memset(o, 0, sizeof(*o));
	o->pts = malloc((s->st.ncorr + 1) * 3 * sizeof(float));
	for (int c = 0; c < CURVE_COUNT; c++)
		total += s->annot.curves[c].n;
	o->cpts = malloc((total + 1) * 3 * sizeof(float));
	if (!o->pts || !o->cpts)
		return -ENOMEM;
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		memcpy(&o->pts[3 * o->npts++], &m->pos[3 * s->st.corr[i].vertex], 3 * sizeof(float));
	total = 0;
	for (int c = 0; c < CURVE_COUNT; c++) {
		const struct annot_loop *l = &s->annot.curves[c];
		o->starts[c] = total;
		for (uint32_t i = 0; i < l->n; i++)
			if (l->verts[i] < m->nverts)
				memcpy(&o->cpts[3 * total++], &m->pos[3 * l->verts[i]], 3 * sizeof(float));
	}
	o->starts[CURVE_COUNT] = total;
	o->lines.nstrips = CURVE_COUNT;
	o->lines.starts = o->starts;
	o->lines.pts = o->cpts;
	return 0;
}

static int render_run(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "out", required_argument, NULL, 'o' },
		{ "overlay", no_argument, NULL, 'O' },
		{ "size", required_argument, NULL, 's' },
		{ 0 }
	};
	static const struct { const char *file; double az; } views[] = {
		{ "front.png", RENDER_AZ_FRONT },
		{ "three_quarter.png", RENDER_AZ_THREE_QUARTER },
		{ "profile.png", RENDER_AZ_PROFILE },
	};
	const char *dir = NULL;
	int overlay = 0, w = 600, h = 750, c, rc, code = CLI_EXIT_OK;
	struct errbuf eb = { "" };
	struct session *s;
	struct render_egl *e = NULL;
	struct render_overlay ov = { 0 };

	while ((c = getopt_long(argc, argv, "o:s:", opts, NULL)) != -1) {
		switch (c) {
		case 'o': dir = optarg; break;
		case 'O': overlay = 1; break;
		case 's':
			if (sscanf(optarg, "%dx%d", &w, &h) != 2 || w < 16 || h < 16 || w > 8192 ||
			    h > 8192)
				return cli_usage_error("render", "--size '%s': expected WxH, 16..8192",
						       optarg);
			break;
		default:
			return cli_usage_error("render", "bad option");
		}
	}
	if (optind + 1 != argc)
		return cli_usage_error("render", "expected exactly one SESSION file");
	if (!dir)
		return cli_usage_error("render", "--out DIR is required");
	s = session_new();
	if (!s)
		return cli_error("render", CLI_EXIT_FAIL, "out of memory");
	rc = session_load(s, argv[optind], &eb);
	if (rc) {
		code = cli_error("render", cli_exit_for_input(rc), "%s", eb.msg);
		goto out;
	}
	if (!s->result.valid && (rc = session_fit(s, &eb))) {
		code = cli_error("render", CLI_EXIT_FIT, "the session is not fitted and cannot be: %s",
				 eb.msg);
		goto out;
	}
	if (mkdir(dir, 0755) && errno != EEXIST) {
		code = cli_error("render", CLI_EXIT_OUTPUT, "%s: cannot create: %s", dir,
				 strerror(errno));
		goto out;
	}
	e = render_egl_open(w, h, &eb);
	if (!e) {
		code = cli_error("render", CLI_EXIT_UNAVAILABLE, "%s", eb.msg);
		goto out;
	}
	{
		struct render_scene sc = { .mesh = &s->result.mesh, .texture = &s->texture };
		if (overlay) {
			if (overlay_build(s, &s->result.mesh, &ov)) {
				code = cli_error("render", CLI_EXIT_FAIL, "out of memory");
				goto out;
			}
			sc.points = ov.pts;
			sc.npoints = ov.npts;
			sc.curves = &ov.lines;
		}
		rc = render_gl_set_scene(render_egl_gl(e), &sc, &eb);
		if (rc) {
			code = cli_error("render", CLI_EXIT_FAIL, "%s", eb.msg);
			goto out;
		}
	}
	for (size_t i = 0; i < sizeof(views) / sizeof(views[0]); i++) {
		struct render_view v = { .azimuth_deg = views[i].az, .elevation_deg = 5,
					 .background = { 0.16f, 0.18f, 0.21f } };
		struct image img = { 0 };
		char path[4096];

		snprintf(path, sizeof(path), "%s/%s", dir, views[i].file);
		rc = render_egl_snapshot(e, &v, &img, &eb);
		if (!rc)
			rc = image_save(path, &img, &eb);
		image_free(&img);
		if (rc) {
			code = cli_error("render", CLI_EXIT_OUTPUT, "%s: %s", path, eb.msg);
			goto out;
		}
		if (cli_verbosity)
			printf("%s\n", path);
	}
out:
	free(ov.pts);
	free(ov.cpts);
	render_egl_close(e);
	session_free(s);
	return code;
}

CLI_COMMAND(render, .name = "render", .run = render_run,
	    .summary = "render front, three-quarter and profile views of a session",
	    .usage = render_usage, .order = 40)
