/* scanfit.c - the host command-line tool: global options, help, and dispatch through the command table (host/cli/cli.h). */
#include <getopt.h>
#include <stdio.h>
#include <string.h>

#include "common/log.h"
#include "common/version.h"
#include "host/cli/cli.h"
#include "host/cli/cli_device.h"
#include "host/landmarks/landmarks.h"
#include "host/landmarks/landmarks_mp.h"

static void scanfit_help(FILE *f)
{
	const struct cli_command *const *cmds;
	unsigned n;

	cmds = cli_commands(&n);
	fprintf(f,
		"NAME\n"
		"    scanfit - fit a generic 3D head model to a 360-degree scan texture\n\n"
		"SYNOPSIS\n"
		"    scanfit [-v|-q] COMMAND [OPTION]... [ARG]...\n"
		"    scanfit COMMAND --help\n"
		"    scanfit --help | --version\n\n"
		"DESCRIPTION\n"
		"    scanfit works on sessions: a model (mesh + annotations), a texture\n"
		"    (with the scan metadata the station wrote beside it, or a plain\n"
		"    photo), correspondences between model vertices and texture pixels,\n"
		"    and template parameters. 'fit' fits the mouth and eye curve\n"
		"    templates, deforms the model, maps the texture by the metric\n"
		"    cylindrical projection corrected by Delaunay/barycentric feature\n"
		"    patches, reports the residuals and saves the session; 'render' and\n"
		"    'export' use the saved session.\n\n"
		"COMMANDS\n");
	for (unsigned i = 0; i < n; i++)
		fprintf(f, "    %-12s %s\n", cmds[i]->name, cmds[i]->summary);
	fprintf(f,
		"    devices, status, home, logs, config, scans, scan, download, abort,\n"
		"    reset, calibrate, unpair: the station commands (STATION COMMANDS below)\n"
		"\n    Each command's options: scanfit COMMAND --help (all listed below).\n\n"
		"GLOBAL OPTIONS\n"
		"    -h, --help       show this help and exit\n"
		"    -V, --version    show the version and exit\n"
		"    -v, --verbose    more messages on stderr (repeat for debug)\n"
		"    -q, --quiet      only errors on stderr\n\n");
	for (unsigned i = 0; i < n; i++)
		fprintf(f, "COMMAND %s - %s\n%s\n", cmds[i]->name, cmds[i]->summary, cmds[i]->usage);
	fprintf(f, "STATION COMMANDS\n");
	cli_device_usage(f);
	fprintf(f,
		"\nCORRESPONDENCE FILES\n"
		"    JSON: a list, or an object with a \"correspondences\" list, of\n"
		"        {\"vertex\": V, \"x\": X, \"y\": Y}    a model vertex id, or\n"
		"        {\"landmark\": L, \"x\": X, \"y\": Y}  a 68-point (Multi-PIE, 0-based)\n"
		"                                           landmark of the model's annotations\n"
		"    X, Y are texture pixels (x right, y down, (0,0) the top-left corner).\n"
		"    At least 3 points, not collinear; a photo without scan metadata\n"
		"    needs at least 6. 'scanfit landmarks --out' writes this format.\n\n"
		"AUTOMATIC LANDMARKS\n"
		"    'landmarks' and 'fit --auto' use MediaPipe's face landmark model\n"
		"    (Apache-2.0; `make deps` installs it, runtime: %s; another ONNX\n"
		"    file can be named with $%s) on virtual frontal camera views of\n"
		"    a scan. --detector dlib uses dlib's face detector and 68-point\n"
		"    shape predictor instead, for comparison only (%s; this build: %s).\n"
		"    NOTE: %s, so it must not be used commercially. Everything works\n"
		"    without either: give correspondences by hand. Another dlib\n"
		"    predictor file can be named with $%s.\n\n"
		"EXIT STATUS\n"
		"    0  success\n"
		"    1  failure not covered below (out of memory, internal error, a\n"
		"       transfer that failed verification)\n"
		"    2  usage error (unknown command or option, missing argument)\n"
		"    3  an input file is missing, unreadable or invalid: malformed,\n"
		"       truncated, over a limit (below), or it crashed its importer\n"
		"    4  no station found, or the link to it failed (station commands)\n"
		"    5  the station refused (fault latched, denied, busy)\n"
		"    6  a feature is not available: built without dlib, its model file\n"
		"       is missing, or no headless GL (EGL) for rendering\n"
		"    7  cannot fit: too few or degenerate correspondences, no face found,\n"
		"       a plain photo without correspondences\n"
		"    8  an output file cannot be written (download: also an --out or\n"
		"       --meta that is a directory, a device or the same file, an unknown\n"
		"       extension, too little free space, or a .part another download holds)\n\n"
		"UNTRUSTED FILES AND LIMITS\n"
		"    Models read through assimp (PLY, glTF, FBX, ...) and every image are\n"
		"    decoded in a child process with no other files open, a 6 GiB address\n"
		"    space, 60 s of CPU, a system-call allow-list and a 90 s timeout\n"
		"    ($SCANFIT_IMPORT_TIMEOUT seconds); a crash there is reported as\n"
		"    'FILE: the PLY importer failed on this file (crashed)', exit 3.\n"
		"    PLY counts are checked against the data before import. Faces that\n"
		"    reference missing vertices are refused with the first one. Images\n"
		"    over 65536 pixels a side or 2^28 pixels are refused before decoding;\n"
		"    truncated images (missing scanlines or tiles) are refused.\n\n"
		"EXAMPLES\n"
		"    scanfit info scan/texture.png\n"
		"    scanfit landmarks scan/texture.png --out marks.json\n"
		"    scanfit fit --texture scan/texture.png --correspondences marks.json \\\n"
		"            --out s.session.json --json\n"
		"    scanfit fit --model head.obj --texture photo.jpg --auto --out s.session.json\n"
		"    scanfit render s.session.json --out views --overlay\n"
		"    scanfit export s.session.json --glb head.glb --obj head.obj\n\n"
		"VERSION\n"
		"    scanfit %s (%s)\n",
		landmarks_mp_runtime(), LANDMARKS_MP_MODEL_ENV,
		LANDMARKS_DEFAULT_MODEL, landmarks_backend(), LANDMARKS_LICENCE_NOTE,
		LANDMARKS_MODEL_ENV, HOST_VERSION, PRODUCT_NAME);
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "help", no_argument, NULL, 'h' },
		{ "version", no_argument, NULL, 'V' },
		{ "verbose", no_argument, NULL, 'v' },
		{ "quiet", no_argument, NULL, 'q' },
		{ 0 }
	};
	const struct cli_command *cmd;
	int c;

	while ((c = getopt_long(argc, argv, "+hVvq", opts, NULL)) != -1) {
		switch (c) {
		case 'h':
			scanfit_help(stdout);
			return CLI_EXIT_OK;
		case 'V':
			printf("scanfit %s\n", HOST_VERSION);
			return CLI_EXIT_OK;
		case 'v':
			cli_verbosity++;
			break;
		case 'q':
			cli_verbosity = 0;
			break;
		default:
			fprintf(stderr, "Try 'scanfit --help'.\n");
			return CLI_EXIT_USAGE;
		}
	}
	log_set_level(cli_verbosity == 0 ? LOG_LVL_ERROR : cli_verbosity == 1 ? LOG_LVL_WARN
			: cli_verbosity == 2 ? LOG_LVL_INFO : LOG_LVL_DEBUG);
	if (optind >= argc) {
		fprintf(stderr, "scanfit: no command given\nTry 'scanfit --help'.\n");
		return CLI_EXIT_USAGE;
	}
	if (!strcmp(argv[optind], "help")) {
		if (optind + 1 < argc && (cmd = cli_find(argv[optind + 1]))) {
			cli_usage(cmd, stdout);
			return CLI_EXIT_OK;
		}
		if (optind + 1 < argc && cli_device_is_command(argv[optind + 1])) {
			cli_device_usage(stdout);
			return CLI_EXIT_OK;
		}
		scanfit_help(stdout);
		return CLI_EXIT_OK;
	}
	cmd = cli_find(argv[optind]);
	if (!cmd && cli_device_is_command(argv[optind]))
		return cli_device_main(argc - optind, argv + optind);
	if (!cmd) {
		fprintf(stderr, "scanfit: unknown command '%s'\nTry 'scanfit --help'.\n",
			argv[optind]);
		return CLI_EXIT_USAGE;
	}
	argv += optind;
	argc -= optind;
	optind = 0;	/* GNU getopt: full re-initialisation for the command */
	for (int i = 1; i < argc; i++)
		if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
			cli_usage(cmd, stdout);
			return CLI_EXIT_OK;
		}
	{
		/* getopt's own messages then read "scanfit fit: unrecognized option" */
		static char name[64];
		snprintf(name, sizeof(name), "scanfit %s", cmd->name);
		argv[0] = name;
	}
	return cmd->run(argc, argv);
}
