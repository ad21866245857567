/* cli_library_files.c - the file side of "scanfit library": import (scans,
 * sessions, exports, told apart by content), export (a subject's files and a
 * manifest), delete (erasure), verify and gc. */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "host/cli/cli.h"
#include "host/cli/cli_library.h"
#include "host/library/library_store.h"
#include "host/session/session.h"

/* ---- import ------------------------------------------------------------- */

enum kind { K_SCAN, K_META, K_SESSION, K_EXPORT, K_UNKNOWN };

static const char *ext_of(const char *p)
{
	const char *d = strrchr(p, '.'), *s = strrchr(p, '/');

	return d && (!s || d > s) ? d + 1 : "";
}

static int in_list(const char *e, const char *const *l)
{
	for (int i = 0; l[i]; i++)
		if (!strcasecmp(e, l[i]))
			return 1;
	return 0;
}

static enum kind kind_of(const char *path)
{
	static const char *const tex[] = { "ppm", "png", "jpg", "jpeg", "tif", "tiff", "exr", "bmp",
					   NULL };
	static const char *const mod[] = { "glb", "gltf", "obj", "ply", "stl", "fbx", "dae", "3ds",
					   "txt", "mesh", NULL };
	const char *e = ext_of(path);

	if (in_list(e, tex))
		return K_SCAN;
	if (in_list(e, mod))
		return K_EXPORT;
	if (!strcasecmp(e, "json")) {
		char buf[4096];
		FILE *f = fopen(path, "rb");
		size_t n = f ? fread(buf, 1, sizeof(buf) - 1, f) : 0;

		if (f)
			fclose(f);
		buf[n] = '\0';
		return strstr(buf, "\"" SESSION_FORMAT_NAME "\"") ? K_SESSION : K_META;
	}
	return K_UNKNOWN;
}

static size_t stem_len(const char *p)
{
	const char *e = ext_of(p);

	return *e ? (size_t)(e - 1 - p) : strlen(p);
}

/* The texture beside a metadata file: the same name with .ppm / .png. */
static int texture_for_meta(const char *meta, char *out, size_t n)
{
	static const char *const exts[] = { "ppm", "png", "tif", "jpg", NULL };

	for (int i = 0; exts[i]; i++) {
		snprintf(out, n, "%.*s.%s", (int)stem_len(meta), meta, exts[i]);
		if (access(out, R_OK) == 0)
			return 0;
	}
	return -ENOENT;
}

static void json_add(cJSON *a, const char *file, const char *kind, int64_t row, const char *status)
{
	cJSON *o = cJSON_CreateObject();

	cJSON_AddStringToObject(o, "file", file);
	cJSON_AddStringToObject(o, "kind", kind);
	cJSON_AddNumberToObject(o, "row", (double)row);
	cJSON_AddStringToObject(o, "status", status);
	cJSON_AddItemToArray(a, o);
}

int cli_library_import(struct library *lib, const struct lib_opts *o, int n, char **files)
{
	cJSON *out = cJSON_CreateArray();
	int64_t session = o->session;
	int code = CLI_EXIT_OK, imported = 0, skipped = 0;

	if (n == 0 && !o->fields) {
		cJSON_Delete(out);
		return cli_usage_error(LIB_CMD, "import: name at least one FILE");
	}
	if (o->fields) {
		struct errbuf eb = { "" };
		int64_t id;
		int rc;

		if (!o->subject) {
			cJSON_Delete(out);
			return cli_usage_error(LIB_CMD, "import: --fields needs --subject ID");
		}
		if ((rc = library_subject_ensure(lib, o->subject, o->fields, &id, &eb)) < 0) {
			cJSON_Delete(out);
			return cli_library_fail(rc, &eb);
		}
	}
	for (int i = 0; i < n; i++) {
		const char *f = files[i], *kname = "?";
		char tex[4096];
		struct errbuf eb = { "" };
		enum kind k = kind_of(f);
		int64_t row = 0;
		int rc = 0, taken = 0;

		switch (k) {
		case K_META:	/* taken with its texture when that is named too */
			for (int j = 0; j < n; j++)
				taken |= kind_of(files[j]) == K_SCAN && stem_len(files[j]) == stem_len(f) &&
					 !strncmp(files[j], f, stem_len(f));
			if (taken)
				continue;
			if (texture_for_meta(f, tex, sizeof(tex)) < 0) {
				rc = errbuf_set(&eb, -ENOENT, "%s: scan metadata without its texture beside "
						"it (.ppm or .png of the same name)", f);
				break;
			}
			/* fall through */
		case K_SCAN:
			kname = "scan";
			if (!o->subject) {
				cJSON_Delete(out);
				return cli_usage_error(LIB_CMD, "import: %s is a scan: give --subject ID "
						       "(the subject's pseudonymous id)", f);
			}
			rc = library_import_scan(lib, k == K_META ? tex : f, k == K_META ? f : NULL,
						 o->subject, o->fingerprint, &row, &eb);
			break;
		case K_SESSION:
			kname = "session";
			rc = library_import_session(lib, f, o->who, &row, &eb);
			if (rc == 0 || rc == -EEXIST)
				session = row;
			break;
		case K_EXPORT:
			kname = "export";
			if (!session) {
				rc = errbuf_set(&eb, -EINVAL, "%s: an export needs --session ROW (or a "
						"session file before it)", f);
				break;
			}
			rc = library_import_export(lib, f, session, &row, &eb);
			break;
		case K_UNKNOWN:
			rc = errbuf_set(&eb, -EINVAL, "%s: not a texture, scan metadata, session or model "
					"file (by its extension)", f);
			break;
		}
		if (rc == -EEXIST) {
			skipped++;
			if (!o->json)
				printf("skipped %s: %s\n", f, eb.msg);
			json_add(out, f, kname, row, "exists");
		} else if (rc < 0) {
			code = cli_library_fail(rc, &eb);
			json_add(out, f, kname, 0, "error");
			if (rc != -EINVAL && rc != -ENOENT)
				break;	/* database trouble: stop */
		} else {
			imported++;
			if (!o->json)
				printf("imported %s as %s %" PRId64 "\n", f, kname, row);
			json_add(out, f, kname, row, "imported");
		}
	}
	if (o->json)
		cli_library_print_json(out);
	else
		cJSON_Delete(out);
	if (cli_verbosity > 0)
		fprintf(stderr, "%d imported, %d already in the library\n", imported, skipped);
	return code;
}

/* ---- export (copy out) --------------------------------------------------- */

static const char *texture_ext(const char *path)
{
	unsigned char m[4] = { 0 };
	FILE *f = fopen(path, "rb");

	if (f) {
		if (fread(m, 1, 4, f) != 4)
			m[0] = 0;
		fclose(f);
	}
	if (m[0] == 'P' && m[1] == '6')
		return "ppm";
	if (m[0] == 0x89 && m[1] == 'P' && m[2] == 'N' && m[3] == 'G')
		return "png";
	if (m[0] == 0xff && m[1] == 0xd8)
		return "jpg";
	return "bin";
}

static int copy_out(struct library *lib, const char *dir, const char *hash, const char *ext,
		    cJSON *rec, struct errbuf *eb)
{
	char dst[4096], name[128];

	snprintf(name, sizeof(name), "%s.%s", hash, ext);
	snprintf(dst, sizeof(dst), "%s/%s", dir, name);
	cJSON_AddStringToObject(rec, "file", name);
	return library_file_copy(lib, hash, dst, eb);
}

int cli_library_export(struct library *lib, const struct lib_opts *o)
{
	struct library_query qr = { .subject = o->subject };
	struct errbuf eb = { "" };
	struct library_scan *v = NULL, one;
	char path[4096];
	size_t n = 0;
	cJSON *man, *scans;
	int rc, files = 0;
	char *txt;
	FILE *f;

	if (!o->out || (!o->subject == !o->scan))
		return cli_usage_error(LIB_CMD, "export: give --out DIR and one of --subject ID, --scan ROW");
	if (o->scan) {
		if ((rc = library_scan_get(lib, o->scan, &one, &eb)))
			return cli_library_fail(rc, &eb);
		v = malloc(sizeof(*v));
		if (!v)
			return cli_error(LIB_CMD, CLI_EXIT_FAIL, "out of memory");
		v[0] = one;
		n = 1;
	} else if ((rc = library_search(lib, &qr, &v, &n, &eb))) {
		return cli_library_fail(rc, &eb);
	}
	if (n == 0) {
		free(v);
		return cli_error(LIB_CMD, CLI_EXIT_INPUT, "no scans of subject '%s' in the library",
				 o->subject);
	}
	if (mkdir(o->out, 0700) < 0 && errno != EEXIST) {
		free(v);
		return cli_error(LIB_CMD, CLI_EXIT_OUTPUT, "%s: %s", o->out, strerror(errno));
	}
	man = cJSON_CreateObject();
	cJSON_AddStringToObject(man, "format", "scanfit-library-export");
	cJSON_AddNumberToObject(man, "version", 1);
	if (o->subject)
		cJSON_AddStringToObject(man, "subject", o->subject);
	scans = cJSON_AddArrayToObject(man, "scans");
	rc = 0;
	for (size_t i = 0; i < n && !rc; i++) {
		cJSON *sj = cli_library_scan_json(&v[i]), *sa;
		struct library_session *ss = NULL;
		size_t ns = 0;

		cJSON_AddItemToArray(scans, sj);
		store_path(library_store_dir(lib), v[i].texture_hash, path, sizeof(path));
		rc = copy_out(lib, o->out, v[i].texture_hash, texture_ext(path), sj, &eb);
		files += !rc;
		if (!rc)
			rc = library_sessions(lib, v[i].id, &ss, &ns, &eb);
		sa = cJSON_AddArrayToObject(sj, "session_list");
		for (size_t k = 0; k < ns && !rc; k++) {
			cJSON *x = cJSON_CreateObject(), *xa;
			struct library_export *xs = NULL;
			size_t nx = 0;

			cJSON_AddItemToArray(sa, x);
			cJSON_AddNumberToObject(x, "row", (double)ss[k].id);
			cJSON_AddStringToObject(x, "who", ss[k].who);
			cJSON_AddNumberToObject(x, "created_unix", (double)ss[k].created);
			cJSON_AddItemToObject(x, "inputs", cJSON_Parse(ss[k].inputs));
			cJSON_AddItemToObject(x, "report", cJSON_Parse(ss[k].report));
			rc = copy_out(lib, o->out, ss[k].hash, "session.json", x, &eb);
			files += !rc;
			if (!rc)
				rc = library_exports(lib, ss[k].id, &xs, &nx, &eb);
			xa = cJSON_AddArrayToObject(x, "exports");
			for (size_t m = 0; m < nx && !rc; m++) {
				cJSON *y = cJSON_CreateObject();

				cJSON_AddItemToArray(xa, y);
				cJSON_AddStringToObject(y, "format", xs[m].format);
				cJSON_AddNumberToObject(y, "bytes", (double)xs[m].bytes);
				rc = copy_out(lib, o->out, xs[m].hash, xs[m].format, y, &eb);
				files += !rc;
			}
			free(xs);
		}
		library_sessions_free(ss, ns);
	}
	free(v);
	if (rc) {
		cJSON_Delete(man);
		return cli_error(LIB_CMD, CLI_EXIT_OUTPUT, "%s", eb.msg);
	}
	txt = cJSON_Print(man);
	cJSON_Delete(man);
	snprintf(path, sizeof(path), "%s/manifest.json", o->out);
	f = txt ? fopen(path, "w") : NULL;
	if (!f || fputs(txt, f) < 0 || fclose(f) != 0) {
		free(txt);
		return cli_error(LIB_CMD, CLI_EXIT_OUTPUT, "%s: cannot write", path);
	}
	free(txt);
	if (o->json)
		printf("{\"out\": \"%s\", \"scans\": %zu, \"files\": %d}\n", o->out, n, files);
	else
		printf("exported %zu scan%s, %d files and manifest.json to %s\n", n, n == 1 ? "" : "s",
		       files, o->out);
	return CLI_EXIT_OK;
}

/* ---- delete, verify, gc -------------------------------------------------- */

int cli_library_delete(struct library *lib, const struct lib_opts *o)
{
	struct library_erasure rep;
	struct errbuf eb = { "" };
	int rc;

	if (!o->subject)
		return cli_usage_error(LIB_CMD, "delete: give --subject ID");
	rc = library_delete_subject(lib, o->subject, &rep, &eb);
	if (rc == -ENOENT || (rc < 0 && !rep.scans && !rep.files_removed)) {
		library_erasure_free(&rep);
		return cli_library_fail(rc, &eb);
	}
	if (o->json) {
		cJSON *j = cJSON_CreateObject(), *a;

		cJSON_AddStringToObject(j, "subject", o->subject);
		cJSON_AddNumberToObject(j, "scans", rep.scans);
		cJSON_AddNumberToObject(j, "sessions", rep.sessions);
		cJSON_AddNumberToObject(j, "exports", rep.exports);
		cJSON_AddNumberToObject(j, "files_removed", rep.files_removed);
		cJSON_AddNumberToObject(j, "bytes_removed", (double)rep.bytes_removed);
		cJSON_AddStringToObject(j, "database", rep.scrub);
		cJSON_AddBoolToObject(j, "scrubbed", rc == 0);
		a = cJSON_AddArrayToObject(j, "station_copies");
		for (int i = 0; i < rep.nstation_copies; i++) {
			cJSON *x = cJSON_CreateObject();
			char *sp = strchr(rep.station_copies[i], ' ');

			cJSON_AddStringToObject(x, "scan_id", sp ? sp + 1 : "");
			if (sp)
				*sp = '\0';
			cJSON_AddStringToObject(x, "station", rep.station_copies[i]);
			cJSON_AddItemToArray(a, x);
		}
		cli_library_print_json(j);
	} else {
		printf("erased subject %s: %d scan%s, %d session%s, %d export%s; %d file%s removed "
		       "(%" PRIu64 " bytes)\n", o->subject, rep.scans, rep.scans == 1 ? "" : "s",
		       rep.sessions, rep.sessions == 1 ? "" : "s", rep.exports,
		       rep.exports == 1 ? "" : "s", rep.files_removed, rep.files_removed == 1 ? "" : "s",
		       rep.bytes_removed);
		printf("database: %s\n", rep.scrub);
		if (rep.nstation_copies) {
			printf("the stations still hold their own copies; delete them there too:\n");
			for (int i = 0; i < rep.nstation_copies; i++)
				printf("  station %s\n", rep.station_copies[i]);
		}
	}
	library_erasure_free(&rep);
	if (rc < 0)
		return cli_error(LIB_CMD, CLI_EXIT_FAIL, "the rows are deleted but: %s", eb.msg);
	return CLI_EXIT_OK;
}

struct verify_out {
	const struct lib_opts *o;
	cJSON *a;
};

static void verify_problem(const char *hash, const char *what, const char *kind, void *ctx)
{
	struct verify_out *v = ctx;

	if (v->o->json) {
		cJSON *x = cJSON_CreateObject();

		cJSON_AddStringToObject(x, "sha256", hash);
		cJSON_AddStringToObject(x, "kind", kind);
		cJSON_AddStringToObject(x, "problem", what);
		cJSON_AddItemToArray(v->a, x);
	} else {
		printf("%s %s %s\n", what, kind, hash);
	}
}

int cli_library_verify(struct library *lib, const struct lib_opts *o)
{
	struct verify_out v = { o, cJSON_CreateArray() };
	struct errbuf eb = { "" };
	int checked = 0, bad = library_verify(lib, verify_problem, &v, &checked, &eb);

	if (bad < 0) {
		cJSON_Delete(v.a);
		return cli_library_fail(bad, &eb);
	}
	if (o->json) {
		cJSON *j = cJSON_CreateObject();

		cJSON_AddNumberToObject(j, "checked", checked);
		cJSON_AddItemToObject(j, "problems", v.a);
		cli_library_print_json(j);
	} else {
		cJSON_Delete(v.a);
		printf("verified %d file%s: %s\n", checked, checked == 1 ? "" : "s",
		       bad ? "problems above" : "all present and intact");
	}
	if (bad)
		return cli_error(LIB_CMD, CLI_EXIT_FAIL, "%d file%s missing or altered", bad,
				 bad == 1 ? "" : "s");
	return CLI_EXIT_OK;
}

int cli_library_gc(struct library *lib, const struct lib_opts *o)
{
	struct errbuf eb = { "" };
	uint64_t bytes = 0;
	int removed = 0, rc = library_gc(lib, o->min_age, &removed, &bytes, &eb);

	if (rc)
		return cli_library_fail(rc, &eb);
	if (o->json)
		printf("{\"removed\": %d, \"bytes\": %" PRIu64 "}\n", removed, bytes);
	else
		printf("removed %d unreferenced file%s (%" PRIu64 " bytes)\n", removed,
		       removed == 1 ? "" : "s", bytes);
	return CLI_EXIT_OK;
}
