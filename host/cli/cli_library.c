/* cli_library.c - scanfit library: its usage, options and dispatch, and the
 * query side (list, search, show); the file side is cli_library_files.c. */
#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "host/cli/cli.h"
#include "host/cli/cli_library.h"
#include "host/library/library.h"
#include "host/library/library_store.h"


static const char library_usage[] =
	"SYNOPSIS\n"
	"    scanfit library [--library WHERE] [--store DIR] [--json] SUBCOMMAND ...\n"
	"    scanfit library list [--limit N]\n"
	"    scanfit library show SCAN\n"
	"    scanfit library search [--subject ID] [--station ID] [--from DATE] [--to DATE]\n"
	"                           [--max-rms PX] [--limit N]\n"
	"    scanfit library import [--subject ID [--fields JSON]] [--fingerprint FP]\n"
	"                           [--session ROW] [--who NAME] FILE...\n"
	"    scanfit library export (--subject ID | --scan ROW) --out DIR\n"
	"    scanfit library delete --subject ID\n"
	"    scanfit library verify\n"
	"    scanfit library gc [--min-age SECONDS]\n\n"
	"DESCRIPTION\n"
	"    The scan library records every subject, scan, fitting session and export\n"
	"    and keeps their files. Subjects are pseudonymous ids (1-63 of A-Z a-z 0-9\n"
	"    . _ -); no name is needed or wanted. The database holds metadata,\n"
	"    provenance and SHA-256 hashes; the files themselves live in a\n"
	"    content-addressed directory, each named by its SHA-256.\n\n"
	"    list      scans, newest first: row, time, subject, station, scan id,\n"
	"              number of fits and the best overall residual (px)\n"
	"    show      one scan (by its library row) with its sessions and exports\n"
	"    search    scans by subject, station, time range and fit quality\n"
	"              (--max-rms: the best fit's overall residual at most PX)\n"
	"    import    adds files: a texture (PPM/PNG/...) with the station's metadata\n"
	"              beside it (same name, .json) is a scan of --subject; a session\n"
	"              file (scanfit fit --out) is a session of the scan whose texture it\n"
	"              used; a model (glb, gltf, obj, ply, stl, ...) is an export of\n"
	"              --session ROW or of the session imported just before it. A scan\n"
	"              metadata JSON whose texture is also named is taken with it. A\n"
	"              texture that is the station's raw file must have the SHA-256 its\n"
	"              metadata says. Files already in the library are skipped.\n"
	"              'scanfit download' output imports as: scanfit library import\n"
	"              --subject ID SCAN.png\n"
	"    export    copies a subject's (or one scan's) files out of the library into\n"
	"              DIR with a manifest.json of every record (a subject's access\n"
	"              request, or moving data to another site)\n"
	"    delete    ERASURE (a subject asks to be forgotten): removes the subject,\n"
	"              all its scans, sessions and exports in one transaction, then\n"
	"              every file no other record uses, then scrubs the database files\n"
	"              (SQLite: deleted content zeroed, the WAL checkpointed and\n"
	"              truncated; PostgreSQL: rows deleted and VACUUMed). Reports what\n"
	"              it removed and lists the station's own copies (station and scan\n"
	"              id) so they can be deleted on the station too. Not reversible.\n"
	"    verify    re-hashes every file the library references and names each\n"
	"              missing or altered one (exit status 1 if any)\n"
	"    gc        removes files nothing references (left by an interrupted import\n"
	"              or an interrupted erasure), older than --min-age (default 3600 s,\n"
	"              so that an import in progress keeps its file). After an erasure\n"
	"              that was interrupted once its rows were deleted, run\n"
	"              'gc --min-age 0' to remove the subject's remaining files.\n\n"
	"OPTIONS\n"
	"    --library WHERE   the library: a SQLite file path, or postgresql://...\n"
	"                      (a libpq URI), or pg:CONNINFO (pg: alone = the standard\n"
	"                      PG* environment). Default: $" LIBRARY_ENV ", else PostgreSQL\n"
	"                      when PGHOST or PGDATABASE is set, else\n"
	"                      $XDG_DATA_HOME/scanfit/" LIBRARY_DB_NAME " (~/.local/share/...)\n"
	"    --store DIR       the file store. Default: '" LIBRARY_STORE_NAME "' beside the SQLite file;\n"
	"                      for PostgreSQL $" LIBRARY_STORE_ENV " (a directory every host\n"
	"                      of the site mounts; required)\n"
	"    --json            machine-readable output on stdout\n"
	"    --subject ID      the subject's pseudonymous id\n"
	"    --fields JSON     import: the subject's optional fields, a JSON object the\n"
	"                      site chooses (e.g. '{\"age_band\": \"30-39\"}'); replaces them\n"
	"    --station ID      the station (board) id of the scan metadata\n"
	"    --from DATE, --to DATE\n"
	"                      YYYY-MM-DD, YYYY-MM-DDTHH:MM:SSZ or unix seconds (UTC);\n"
	"                      a --to date alone means the end of that day\n"
	"    --max-rms PX      best fit residual at most PX pixels\n"
	"    --limit N         at most N scans\n"
	"    --scan ROW        a scan's library row (list shows it)\n"
	"    --session ROW     the session an imported export was made from\n"
	"    --fingerprint FP  the station's key fingerprint, recorded with its scans\n"
	"    --who NAME        who fitted an imported session (default $USER)\n"
	"    --out DIR         export: the directory to write (created)\n"
	"    --min-age S       gc: keep unreferenced files younger than S seconds\n\n"
	"EXIT STATUS\n"
	"    0 done; 1 database trouble (damaged file, server down, newer schema) or\n"
	"    verify found problems; 2 usage; 3 a bad input file or unknown subject,\n"
	"    scan or session; 8 an output cannot be written.\n\n"
	"EXAMPLES\n"
	"    scanfit library import --subject P-0042 20261214T044012Z-0001.png\n"
	"    scanfit library import fit.session.json head.glb\n"
	"    scanfit library search --subject P-0042 --from 2026-12-01 --max-rms 2\n"
	"    scanfit library --library postgresql:///scans --store /srv/scans list --json\n"
	"    scanfit library delete --subject P-0042\n";

int cli_library_fail(int rc, const struct errbuf *eb)
{
	int code = rc == -EINVAL || rc == -ENOENT || rc == -EEXIST ? CLI_EXIT_INPUT : CLI_EXIT_FAIL;

	return cli_error(LIB_CMD, code, "%s", eb->msg);
}

static struct library *lib_open(const struct lib_opts *o, int *code)
{
	struct errbuf eb = { "" };
	struct library *lib = library_open(o->where, o->store, &eb);

	if (!lib)
		*code = cli_error(LIB_CMD, CLI_EXIT_FAIL, "%s", eb.msg);
	return lib;
}

/* YYYY-MM-DD[THH:MM:SS[Z]] or unix seconds; end_of_day for a bare --to date. */
static int parse_time(const char *s, int end_of_day, int64_t *out)
{
	struct tm tm = { 0 };
	char *e;
	long long v = strtoll(s, &e, 10);

	if (*s && !*e) {
		*out = v;
		return 0;
	}
	e = strptime(s, "%Y-%m-%d", &tm);
	if (!e)
		return -EINVAL;
	if (*e == 'T' || *e == ' ') {
		e = strptime(e + 1, "%H:%M:%S", &tm);
		if (!e)
			return -EINVAL;
		if (*e == 'Z')
			e++;
		end_of_day = 0;
	}
	if (*e)
		return -EINVAL;
	*out = (int64_t)timegm(&tm) + (end_of_day ? 86399 : 0);
	return 0;
}

static void fmt_time(int64_t t, char buf[32])
{
	time_t tt = (time_t)t;
	struct tm tm;

	gmtime_r(&tt, &tm);
	strftime(buf, 32, "%Y-%m-%dT%H:%M:%SZ", &tm);
}

cJSON *cli_library_scan_json(const struct library_scan *s)
{
	cJSON *o = cJSON_CreateObject();
	char t[32];

	fmt_time(s->time_unix, t);
	cJSON_AddNumberToObject(o, "row", (double)s->id);
	cJSON_AddStringToObject(o, "subject", s->subject);
	cJSON_AddStringToObject(o, "station", s->station);
	cJSON_AddStringToObject(o, "fingerprint", s->fingerprint);
	cJSON_AddStringToObject(o, "scan_id", s->scan_id);
	cJSON_AddNumberToObject(o, "time_unix", (double)s->time_unix);
	cJSON_AddStringToObject(o, "time", t);
	cJSON_AddNumberToObject(o, "calibration_version", s->calibration_version);
	cJSON_AddStringToObject(o, "texture_sha256", s->texture_hash);
	cJSON_AddNumberToObject(o, "texture_bytes", (double)s->texture_bytes);
	cJSON_AddNumberToObject(o, "imported_unix", (double)s->imported);
	cJSON_AddNumberToObject(o, "sessions", s->nsessions);
	if (isnan(s->best_rms_px))
		cJSON_AddNullToObject(o, "best_rms_px");
	else
		cJSON_AddNumberToObject(o, "best_rms_px", s->best_rms_px);
	return o;
}

void cli_library_print_json(cJSON *j)
{
	char *s = cJSON_Print(j);

	if (s)
		printf("%s\n", s);
	free(s);
	cJSON_Delete(j);
}

static int print_scans(const struct lib_opts *o, const struct library_scan *v, size_t n)
{
	if (o->json) {
		cJSON *a = cJSON_CreateArray();

		for (size_t i = 0; i < n; i++)
			cJSON_AddItemToArray(a, cli_library_scan_json(&v[i]));
		cli_library_print_json(a);
		return CLI_EXIT_OK;
	}
	printf("%6s  %-20s  %-16s  %-16s  %-24s  %4s  %8s\n", "ROW", "TIME (UTC)", "SUBJECT",
	       "STATION", "SCAN ID", "FITS", "BEST RMS");
	for (size_t i = 0; i < n; i++) {
		char t[32], rms[16];

		fmt_time(v[i].time_unix, t);
		if (isnan(v[i].best_rms_px))
			snprintf(rms, sizeof(rms), "-");
		else
			snprintf(rms, sizeof(rms), "%.2f px", v[i].best_rms_px);
		printf("%6" PRId64 "  %-20s  %-16s  %-16s  %-24s  %4d  %8s\n", v[i].id, t, v[i].subject,
		       v[i].station, v[i].scan_id, v[i].nsessions, rms);
	}
	fprintf(stderr, "%zu scan%s\n", n, n == 1 ? "" : "s");
	return CLI_EXIT_OK;
}

static int cmd_search(struct library *lib, const struct lib_opts *o)
{
	struct library_query qr = { .subject = o->subject, .station = o->station, .from = o->from,
				    .to = o->to, .max_rms_px = o->max_rms, .limit = o->limit };
	struct errbuf eb = { "" };
	struct library_scan *v;
	size_t n;
	int rc = library_search(lib, &qr, &v, &n, &eb);

	if (rc)
		return cli_library_fail(rc, &eb);
	rc = print_scans(o, v, n);
	free(v);
	return rc;
}

static int cmd_show(struct library *lib, const struct lib_opts *o, const char *arg)
{
	struct errbuf eb = { "" };
	struct library_scan s;
	struct library_session *ss = NULL;
	size_t ns = 0;
	char *e, path[4096], t[32];
	int64_t id = strtoll(arg, &e, 10);
	cJSON *j, *ja;
	int rc;

	if (*e || id <= 0)
		return cli_usage_error(LIB_CMD, "show: '%s' is not a scan row (see 'list')", arg);
	if ((rc = library_scan_get(lib, id, &s, &eb)) || (rc = library_sessions(lib, id, &ss, &ns, &eb)))
		return cli_library_fail(rc, &eb);
	store_path(library_store_dir(lib), s.texture_hash, path, sizeof(path));
	j = cli_library_scan_json(&s);
	cJSON_AddStringToObject(j, "texture_file", path);
	{
		char *fields = NULL;

		if ((rc = library_subject_fields(lib, s.subject, &fields, &eb))) {
			cJSON_Delete(j);
			library_sessions_free(ss, ns);
			return cli_library_fail(rc, &eb);
		}
		cJSON_AddItemToObject(j, "subject_fields", cJSON_Parse(fields));
		free(fields);
	}
	ja = cJSON_AddArrayToObject(j, "session_list");
	for (size_t i = 0; i < ns; i++) {
		cJSON *x = cJSON_CreateObject(), *xa;
		struct library_export *xs = NULL;
		size_t nx = 0;

		cJSON_AddItemToArray(ja, x);
		cJSON_AddNumberToObject(x, "row", (double)ss[i].id);
		cJSON_AddStringToObject(x, "sha256", ss[i].hash);
		if (isnan(ss[i].rms_px))
			cJSON_AddNullToObject(x, "rms_px");
		else
			cJSON_AddNumberToObject(x, "rms_px", ss[i].rms_px);
		cJSON_AddStringToObject(x, "who", ss[i].who);
		cJSON_AddNumberToObject(x, "created_unix", (double)ss[i].created);
		cJSON_AddItemToObject(x, "inputs", cJSON_Parse(ss[i].inputs));
		cJSON_AddItemToObject(x, "report", cJSON_Parse(ss[i].report));
		xa = cJSON_AddArrayToObject(x, "exports");
		if ((rc = library_exports(lib, ss[i].id, &xs, &nx, &eb))) {
			cJSON_Delete(j);
			library_sessions_free(ss, ns);
			return cli_library_fail(rc, &eb);
		}
		for (size_t k = 0; k < nx; k++) {
			cJSON *y = cJSON_CreateObject();

			cJSON_AddItemToArray(xa, y);
			cJSON_AddNumberToObject(y, "row", (double)xs[k].id);
			cJSON_AddStringToObject(y, "format", xs[k].format);
			cJSON_AddStringToObject(y, "sha256", xs[k].hash);
			cJSON_AddNumberToObject(y, "bytes", (double)xs[k].bytes);
			cJSON_AddNumberToObject(y, "created_unix", (double)xs[k].created);
		}
		free(xs);
	}
	library_sessions_free(ss, ns);
	if (o->json) {
		cli_library_print_json(j);
		return CLI_EXIT_OK;
	}
	fmt_time(s.time_unix, t);
	printf("scan %" PRId64 ": subject %s, station %s%s%s, scan id %s\n", s.id, s.subject,
	       s.station, s.fingerprint[0] ? " fingerprint " : "", s.fingerprint, s.scan_id);
	{
		char *fs = cJSON_PrintUnformatted(cJSON_GetObjectItem(j, "subject_fields"));

		printf("  subject:      %s\n", fs ? fs : "{}");
		free(fs);
	}
	printf("  time:         %s\n  calibration:  version %u\n", t, s.calibration_version);
	printf("  texture:      %s (%" PRIu64 " bytes)\n                %s\n", s.texture_hash,
	       s.texture_bytes, path);
	cJSON_ArrayForEach(ja, cJSON_GetObjectItem(j, "session_list")) {
		cJSON *r = cJSON_GetObjectItem(ja, "rms_px"), *y;

		char rms[64] = "no residual (fitted without correspondences)";

		if (cJSON_IsNumber(r))
			snprintf(rms, sizeof(rms), "overall residual %.3f px", r->valuedouble);
		printf("  session %d: %s, by %s\n              %s\n",
		       cJSON_GetObjectItem(ja, "row")->valueint, rms,
		       cJSON_GetObjectItem(ja, "who")->valuestring,
		       cJSON_GetObjectItem(ja, "sha256")->valuestring);
		cJSON_ArrayForEach(y, cJSON_GetObjectItem(ja, "exports"))
			printf("    export %d: %s %s (%.0f bytes)\n", cJSON_GetObjectItem(y, "row")->valueint,
			       cJSON_GetObjectItem(y, "format")->valuestring,
			       cJSON_GetObjectItem(y, "sha256")->valuestring,
			       cJSON_GetObjectItem(y, "bytes")->valuedouble);
	}
	cJSON_Delete(j);
	return CLI_EXIT_OK;
}

/* ---- dispatch ------------------------------------------------------------ */

static int parse_i64(const char *opt, const char *s, int64_t *out)
{
	char *e;
	long long v = strtoll(s, &e, 10);

	if (!*s || *e || v < 0)
		return cli_usage_error(LIB_CMD, "%s: '%s' is not a non-negative integer", opt, s);
	*out = v;
	return 0;
}

static int library_run(int argc, char **argv)
{
	enum { O_LIB = 256, O_STORE, O_JSON, O_SUBJ, O_STATION, O_FROM, O_TO, O_RMS, O_LIMIT,
	       O_SCAN, O_SESSION, O_FP, O_WHO, O_OUT, O_AGE, O_FIELDS };
	static const struct option opts[] = {
		{ "library", required_argument, NULL, O_LIB },
		{ "store", required_argument, NULL, O_STORE },
		{ "json", no_argument, NULL, O_JSON },
		{ "subject", required_argument, NULL, O_SUBJ },
		{ "station", required_argument, NULL, O_STATION },
		{ "from", required_argument, NULL, O_FROM },
		{ "to", required_argument, NULL, O_TO },
		{ "max-rms", required_argument, NULL, O_RMS },
		{ "limit", required_argument, NULL, O_LIMIT },
		{ "scan", required_argument, NULL, O_SCAN },
		{ "session", required_argument, NULL, O_SESSION },
		{ "fingerprint", required_argument, NULL, O_FP },
		{ "who", required_argument, NULL, O_WHO },
		{ "out", required_argument, NULL, O_OUT },
		{ "min-age", required_argument, NULL, O_AGE },
		{ "fields", required_argument, NULL, O_FIELDS },
		{ 0 }
	};
	struct lib_opts o = { .min_age = 3600 };
	const char *sub;
	struct library *lib;
	int c, code = 0;
	char *e;

	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		switch (c) {
		case O_LIB: o.where = optarg; break;
		case O_STORE: o.store = optarg; break;
		case O_JSON: o.json = 1; break;
		case O_SUBJ: o.subject = optarg; break;
		case O_STATION: o.station = optarg; break;
		case O_FP: o.fingerprint = optarg; break;
		case O_WHO: o.who = optarg; break;
		case O_OUT: o.out = optarg; break;
		case O_FIELDS: o.fields = optarg; break;
		case O_FROM:
		case O_TO:
			if (parse_time(optarg, c == O_TO, c == O_FROM ? &o.from : &o.to) < 0)
				return cli_usage_error(LIB_CMD, "--%s: '%s' is not YYYY-MM-DD, "
						       "YYYY-MM-DDTHH:MM:SSZ or unix seconds",
						       c == O_FROM ? "from" : "to", optarg);
			break;
		case O_RMS:
			o.max_rms = strtod(optarg, &e);
			if (*e || !(o.max_rms > 0) || !isfinite(o.max_rms))
				return cli_usage_error(LIB_CMD, "--max-rms: '%s' is not a positive number "
						       "of pixels", optarg);
			break;
		case O_LIMIT:
			if ((code = parse_i64("--limit", optarg, &o.limit)))
				return code;
			break;
		case O_SCAN:
			if ((code = parse_i64("--scan", optarg, &o.scan)))
				return code;
			break;
		case O_SESSION:
			if ((code = parse_i64("--session", optarg, &o.session)))
				return code;
			break;
		case O_AGE:
			if ((code = parse_i64("--min-age", optarg, &o.min_age)))
				return code;
			break;
		default:
			return cli_usage_error(LIB_CMD, "bad option");
		}
	}
	if (optind >= argc)
		return cli_usage_error(LIB_CMD, "no subcommand (list, show, search, import, export, "
				       "delete, verify, gc)");
	sub = argv[optind++];
	if (strcmp(sub, "list") && strcmp(sub, "show") && strcmp(sub, "search") &&
	    strcmp(sub, "import") && strcmp(sub, "export") && strcmp(sub, "delete") &&
	    strcmp(sub, "verify") && strcmp(sub, "gc"))
		return cli_usage_error(LIB_CMD, "unknown subcommand '%s'", sub);
	if (strcmp(sub, "import") && strcmp(sub, "show") && optind < argc)
		return cli_usage_error(LIB_CMD, "%s: unexpected argument '%s'", sub, argv[optind]);
	if (!strcmp(sub, "show") && optind + 1 != argc)
		return cli_usage_error(LIB_CMD, "show: give one SCAN row");
	lib = lib_open(&o, &code);
	if (!lib)
		return code;
	if (!strcmp(sub, "list")) {
		struct lib_opts all = o;

		all.subject = all.station = NULL;
		all.from = all.to = 0;
		all.max_rms = 0;
		code = cmd_search(lib, &all);
	} else if (!strcmp(sub, "search")) {
		code = cmd_search(lib, &o);
	} else if (!strcmp(sub, "show")) {
		code = cmd_show(lib, &o, argv[optind]);
	} else if (!strcmp(sub, "import")) {
		code = cli_library_import(lib, &o, argc - optind, argv + optind);
	} else if (!strcmp(sub, "export")) {
		code = cli_library_export(lib, &o);
	} else if (!strcmp(sub, "delete")) {
		code = cli_library_delete(lib, &o);
	} else if (!strcmp(sub, "verify")) {
		code = cli_library_verify(lib, &o);
	} else {
		code = cli_library_gc(lib, &o);
	}
	library_close(lib);
	return code;
}

CLI_COMMAND(library, .name = "library", .run = library_run,
	    .summary = "the scan library: list, search, import, export, erase, verify",
	    .usage = library_usage, .order = 70)
