/* cli_export.c - scanfit export: write the fitted model with its texture as OBJ, glb, PLY or the thesis format. */
#include <getopt.h>
#include <stdio.h>

#include "host/cli/cli.h"
#include "host/render/export.h"
#include "host/mesh/mesh_io.h"
#include "host/session/session.h"

static const char export_usage[] =
	"SYNOPSIS\n"
	"    scanfit export SESSION (--obj F | --glb F | --ply F | --thesis F)...\n\n"
	"    Writes the fitted model (deformed, with texture coordinates). Several\n"
	"    formats may be given at once. A session that was not fitted is\n"
	"    fitted first. Every file is written atomically.\n"
	"        --obj F      Wavefront OBJ + F's .mtl + the texture as F's .png\n"
	"        --glb F      binary glTF 2.0 with the texture embedded\n"
	"        --ply F      binary PLY with per-face texture coordinates + .png\n"
	"        --thesis F   the thesis's text format (geometry only)\n";

static int export_run(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "obj", required_argument, NULL, 'o' },
		{ "glb", required_argument, NULL, 'g' },
		{ "ply", required_argument, NULL, 'p' },
		{ "thesis", required_argument, NULL, 't' },
		{ 0 }
	};
	const char *out[16];
	int kind[16], nout = 0, c, rc, code = CLI_EXIT_OK;
	struct errbuf eb = { "" };
	struct session *s;

	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		if (c == '?' || c == ':')
			return cli_usage_error("export", "bad option");
		if (nout == 16)
			return cli_usage_error("export", "at most 16 outputs");
		kind[nout] = c;
		out[nout++] = optarg;
	}
	if (optind + 1 != argc)
		return cli_usage_error("export", "expected exactly one SESSION file");
	if (!nout)
		return cli_usage_error("export", "give at least one of --obj, --glb, --ply, --thesis");
	s = session_new();
	if (!s)
		return cli_error("export", CLI_EXIT_FAIL, "out of memory");
	rc = session_load(s, argv[optind], &eb);
	if (rc) {
		code = cli_error("export", cli_exit_for_input(rc), "%s", eb.msg);
		goto out;
	}
	if (!s->result.valid && (rc = session_fit(s, &eb))) {
		code = cli_error("export", CLI_EXIT_FIT, "the session is not fitted and cannot be: %s",
				 eb.msg);
		goto out;
	}
	for (int i = 0; i < nout; i++) {
		const struct mesh *m = &s->result.mesh;
		rc = kind[i] == 'o' ? export_obj(out[i], m, &s->texture, &eb)
		   : kind[i] == 'g' ? export_glb(out[i], m, &s->texture, &eb)
		   : kind[i] == 'p' ? export_ply(out[i], m, &s->texture, &eb)
		   : mesh_thesis_save(out[i], m, &eb);
		if (rc) {
			code = cli_error("export", CLI_EXIT_OUTPUT, "%s: %s", out[i], eb.msg);
			goto out;
		}
		if (cli_verbosity)
			printf("%s\n", out[i]);
	}
out:
	session_free(s);
	return code;
}

CLI_COMMAND(export, .name = "export", .run = export_run,
	    .summary = "export the fitted model (OBJ, glb, PLY, thesis text)",
	    .usage = export_usage, .order = 50)
