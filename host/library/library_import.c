/* library_import.c - the scan library's imports: scans (texture into the
 * store, then its row), fitted sessions (inputs by hash, the fit report) and
 * exports. A file is stored before its row commits: a crash leaves at most
 * an unreferenced file, which library_gc removes. */
#include <ctype.h>
#include <pwd.h>
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "common/scanmeta.h"
#include "common/sha256.h"
#include "host/library/library_priv.h"
#include "host/library/library_store.h"
#include "host/session/session.h"

static const char Q_SCAN_INS[] =
	"INSERT INTO scans(subject, station, fingerprint, scan_id, time_unix, calibration_version,"
	" texture_hash, texture_bytes, meta, imported) VALUES (CAST($1 AS BIGINT), $2, $3, $4,"
	" CAST($5 AS BIGINT), CAST($6 AS BIGINT), $7, CAST($8 AS BIGINT), $9, CAST($10 AS BIGINT))"
	" ON CONFLICT (station, scan_id) DO NOTHING RETURNING id";
static const char Q_SCAN_FIND[] = "SELECT id FROM scans WHERE station = $1 AND scan_id = $2";
static const char Q_SCAN_BY_TEXTURE[] =
	"SELECT id FROM scans WHERE texture_hash = $1 ORDER BY id LIMIT 1";
static const char Q_SESS_INS[] =
	"INSERT INTO sessions(scan, hash, inputs, report, rms_px, who, created) VALUES"
	" (CAST($1 AS BIGINT), $2, $3, $4, CAST($5 AS DOUBLE PRECISION), $6, CAST($7 AS BIGINT))"
	" ON CONFLICT (scan, hash) DO NOTHING RETURNING id";
static const char Q_SESS_FIND[] =
	"SELECT id FROM sessions WHERE scan = CAST($1 AS BIGINT) AND hash = $2";
static const char Q_SESS_EXISTS[] = "SELECT count(*) FROM sessions WHERE id = CAST($1 AS BIGINT)";
static const char Q_EXP_INS[] =
	"INSERT INTO exports(session, format, hash, bytes, created) VALUES (CAST($1 AS BIGINT),"
	" $2, $3, CAST($4 AS BIGINT), CAST($5 AS BIGINT)) ON CONFLICT (session, hash) DO NOTHING"
	" RETURNING id";
static const char Q_EXP_FIND[] =
	"SELECT id FROM exports WHERE session = CAST($1 AS BIGINT) AND hash = $2";

/* Runs an INSERT ... ON CONFLICT DO NOTHING RETURNING id in the caller's
 * transaction: *row is the new id, or the existing one from find with
 * -EEXIST. */
int lib_insert_returning(struct library *lib, const char *ins, int n, const char **p,
			    const char *find, int nf, const char *const *pf, int64_t *row,
			    struct errbuf *eb)
{
	struct lib_rows r;
	int rc = lib_q(lib, ins, n, p, &r, eb);

	if (rc < 0)
		return rc;
	if (r.nrows == 1) {
		*row = lib_cell_i64(&r, 0, 0);
		lib_rows_free(&r);
		return 0;
	}
	lib_rows_free(&r);
	rc = lib_q_i64(lib, find, nf, pf, row, eb);
	return rc < 0 ? rc : -EEXIST;
}

int library_import_scan(struct library *lib, const char *texture_path, const char *meta_path,
			const char *subject, const char *fingerprint, int64_t *scan_row,
			struct errbuf *eb)
{
	struct scan_meta m;
	struct errbuf me = { "" };
	char metabuf[4096], hash[SHA256_HEX];
	const char *expect = NULL, *station;
	uint64_t bytes;
	struct stat st;
	int64_t subj, row = 0;
	char *json;
	int rc;

	if (!subject || !lib_valid_code(subject))
		return library_subject_ensure(lib, subject, NULL, &subj, eb);
	if (!meta_path) {
		const char *dot = strrchr(texture_path, '.'), *sl = strrchr(texture_path, '/');
		int n = dot && (!sl || dot > sl) ? (int)(dot - texture_path) : (int)strlen(texture_path);

		snprintf(metabuf, sizeof(metabuf), "%.*s.json", n, texture_path);
		meta_path = metabuf;
	}
	if ((rc = scanmeta_load(meta_path, &m, &me)) < 0)
		return errbuf_set(eb, rc, "scan metadata %s: %s", meta_path, me.msg);
	if (stat(texture_path, &st) < 0)
		return errbuf_set(eb, -errno, "%s: %s", texture_path, strerror(errno));
	/* The station's own file (not a converted copy) must be the one it hashed. */
	if (m.texture_sha256[0] && m.texture_bytes && (uint64_t)st.st_size == m.texture_bytes)
		expect = m.texture_sha256;
	station = m.board_id[0] ? m.board_id : "unknown";
	{	/* already recorded: say so without copying the texture again */
		const char *pf[2] = { station, m.id };

		rc = lib_q_i64(lib, Q_SCAN_FIND, 2, pf, &row, eb);
		if (rc == 0) {
			if (scan_row)
				*scan_row = row;
			return errbuf_set(eb, -EEXIST, "scan %s of station %s is already in the "
					  "library (scan %" PRId64 ")", m.id, station, row);
		}
		if (rc != -ENOENT)
			return rc;
	}
	json = lib_read_text(meta_path, SCANMETA_JSON_MAX, eb);
	if (!json)
		return -EIO;
	if ((rc = store_put(lib->store, texture_path, expect, hash, &bytes, eb)) < 0)
		goto out;
	{
		struct library_scan rec = { 0 };

		snprintf(rec.subject, sizeof(rec.subject), "%s", subject);
		snprintf(rec.station, sizeof(rec.station), "%s", station);
		snprintf(rec.fingerprint, sizeof(rec.fingerprint), "%s", fingerprint ? fingerprint : "");
		snprintf(rec.scan_id, sizeof(rec.scan_id), "%s", m.id);
		rec.time_unix = m.time_unix;
		rec.calibration_version = m.calibration_version;
		memcpy(rec.texture_hash, hash, sizeof(rec.texture_hash));
		rec.texture_bytes = bytes;
		rc = library_record_scan(lib, &rec, json, scan_row, eb);
	}
out:
	free(json);
	return rc;
}

int library_record_scan(struct library *lib, const struct library_scan *rec, const char *meta_json,
			int64_t *scan_row, struct errbuf *eb)
{
	char n1[NUM_MAX], n2[NUM_MAX], n3[NUM_MAX], n4[NUM_MAX], n5[NUM_MAX];
	int64_t subj, row = 0;
	int rc;

	if ((rc = library_begin(lib, eb)) < 0)
		return rc;
	if ((rc = library_subject_ensure(lib, rec->subject, NULL, &subj, eb)) < 0)
		goto err_tx;
	{
		const char *p[10] = { lib_fmt_i64(n1, subj), rec->station, rec->fingerprint, rec->scan_id,
				      lib_fmt_i64(n2, rec->time_unix), lib_fmt_i64(n3, rec->calibration_version),
				      rec->texture_hash, lib_fmt_i64(n4, (int64_t)rec->texture_bytes),
				      meta_json, lib_fmt_i64(n5, time(NULL)) };
		const char *pf[2] = { rec->station, rec->scan_id };

		rc = lib_insert_returning(lib, Q_SCAN_INS, 10, p, Q_SCAN_FIND, 2, pf, &row, eb);
	}
	if (rc == -EEXIST) {
		errbuf_set(eb, -EEXIST, "scan %s of station %s is already in the library (scan %" PRId64
			   ")", rec->scan_id, rec->station, row);
		goto err_tx;
	}
	if (rc < 0)
		goto err_tx;
	if ((rc = library_commit(lib, eb)) < 0)
		return rc;
	if (scan_row)
		*scan_row = row;
	return 0;
err_tx:
	library_rollback(lib);
	if (rc == -EEXIST && scan_row)
		*scan_row = row;
	return rc;
}

/* A session's path names: absolute, or relative to the session file. */
static void resolve_beside(const char *base, const char *p, char *out, size_t n)
{
	const char *sl = strrchr(base, '/');

	if (p[0] == '/' || !sl)
		snprintf(out, n, "%s", p);
	else
		snprintf(out, n, "%.*s/%s", (int)(sl - base), base, p);
}

static int hash_input(cJSON *inputs, const char *key, const char *base, const char *p,
		      struct errbuf *eb)
{
	char path[4096], hex[SHA256_HEX];
	uint8_t d[SHA256_BYTES];
	int rc;

	if (!p || !*p) {
		cJSON_AddNullToObject(inputs, key);	/* the built-in default */
		return 0;
	}
	resolve_beside(base, p, path, sizeof(path));
	if ((rc = sha256_file(path, UINT64_MAX, d)) < 0)
		return errbuf_set(eb, rc, "the session's %s %s: %s", key, path, strerror(-rc));
	sha256_to_hex(d, hex);
	cJSON_AddStringToObject(inputs, key, hex);
	return 0;
}

int library_import_session(struct library *lib, const char *session_path, const char *who,
			   int64_t *session_row, struct errbuf *eb)
{
	char *text, *inputs_s = NULL, *report_s = NULL, hash[SHA256_HEX], n1[NUM_MAX], n2[NUM_MAX],
		n3[NUM_MAX];
	cJSON *root, *fmt, *tex, *inputs = NULL, *report = NULL, *res;
	const char *texture_hash;
	double rms = NAN;
	int64_t scan, row = 0;
	uint64_t bytes;
	int rc;

	text = lib_read_text(session_path, 512u << 20, eb);
	if (!text)
		return -EIO;
	root = cJSON_Parse(text);
	free(text);
	fmt = root ? cJSON_GetObjectItemCaseSensitive(root, "format") : NULL;
	tex = root ? cJSON_GetObjectItemCaseSensitive(root, "texture") : NULL;
	if (!cJSON_IsString(fmt) || strcmp(fmt->valuestring, SESSION_FORMAT_NAME) ||
	    !cJSON_IsString(tex)) {
		cJSON_Delete(root);
		return errbuf_set(eb, -EINVAL, "%s: not a scanfit session file", session_path);
	}
	inputs = cJSON_CreateObject();
	rc = inputs ? 0 : errbuf_set(eb, -ENOMEM, "out of memory");
	rc = rc ? rc : hash_input(inputs, "texture", session_path, tex->valuestring, eb);
	if (!rc) {
		cJSON *x;

		x = cJSON_GetObjectItemCaseSensitive(root, "meta");
		rc = hash_input(inputs, "meta", session_path, cJSON_IsString(x) ? x->valuestring : "", eb);
		x = cJSON_GetObjectItemCaseSensitive(root, "model");
		rc = rc ? rc : hash_input(inputs, "model", session_path,
					  cJSON_IsString(x) ? x->valuestring : "", eb);
		x = cJSON_GetObjectItemCaseSensitive(root, "annotations");
		rc = rc ? rc : hash_input(inputs, "annotations", session_path,
					  cJSON_IsString(x) ? x->valuestring : "", eb);
	}
	if (rc)
		goto out_json;
	texture_hash = cJSON_GetObjectItemCaseSensitive(inputs, "texture")->valuestring;
	/* The fit report: the result without the mesh arrays. */
	res = cJSON_GetObjectItemCaseSensitive(root, "result");
	report = res ? cJSON_Duplicate(res, 1) : cJSON_CreateObject();
	if (report) {
		cJSON *r;

		cJSON_DeleteItemFromObject(report, "pos");
		cJSON_DeleteItemFromObject(report, "uv");
		cJSON_DeleteItemFromObject(report, "corner_uv");
		cJSON_ArrayForEach(r, cJSON_GetObjectItemCaseSensitive(report, "residuals")) {
			cJSON *nm = cJSON_GetObjectItemCaseSensitive(r, "name");
			cJSON *v = cJSON_GetObjectItemCaseSensitive(r, "rms_px_after");

			if (cJSON_IsString(nm) && !strcmp(nm->valuestring, "overall") &&
			    cJSON_IsNumber(v))
				rms = v->valuedouble;
		}
	}
	inputs_s = cJSON_PrintUnformatted(inputs);
	report_s = report ? cJSON_PrintUnformatted(report) : NULL;
	if (!inputs_s || !report_s) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto out_json;
	}
	{
		const char *p[1] = { texture_hash };

		rc = lib_q_i64(lib, Q_SCAN_BY_TEXTURE, 1, p, &scan, eb);
		if (rc == -ENOENT)
			rc = errbuf_set(eb, -ENOENT, "%s: its texture (SHA-256 %s) is not in the "
					"library: import the scan first", session_path, texture_hash);
		if (rc)
			goto out_json;
	}
	if ((rc = store_put(lib->store, session_path, NULL, hash, &bytes, eb)) < 0)
		goto out_json;
	if (!who || !*who)
		who = getenv("USER");
	if (!who || !*who) {
		struct passwd *pw = getpwuid(getuid());

		who = pw ? pw->pw_name : "";
	}
	if ((rc = library_begin(lib, eb)) < 0)
		goto out_json;
	{
		const char *p[7] = { lib_fmt_i64(n1, scan), hash, inputs_s, report_s, lib_fmt_dbl(n2, rms),
				     who ? who : "", lib_fmt_i64(n3, time(NULL)) };
		const char *pf[2] = { n1, hash };

		rc = lib_insert_returning(lib, Q_SESS_INS, 7, p, Q_SESS_FIND, 2, pf, &row, eb);
	}
	if (rc == -EEXIST)
		errbuf_set(eb, -EEXIST, "%s is already in the library (session %" PRId64 ")",
			   session_path, row);
	if (rc < 0)
		library_rollback(lib);
	else
		rc = library_commit(lib, eb);
	if ((rc == 0 || rc == -EEXIST) && session_row)
		*session_row = row;
out_json:
	free(inputs_s);
	free(report_s);
	cJSON_Delete(report);
	cJSON_Delete(inputs);
	cJSON_Delete(root);
	return rc;
}

int library_import_export(struct library *lib, const char *path, int64_t session_row,
			  int64_t *export_row, struct errbuf *eb)
{
	char fmt[16] = "", hash[SHA256_HEX], n1[NUM_MAX], n2[NUM_MAX], n3[NUM_MAX];
	const char *dot = strrchr(path, '.'), *sl = strrchr(path, '/');
	int64_t have = 0, row = 0;
	uint64_t bytes;
	int rc;

	if (dot && (!sl || dot > sl) && strlen(dot + 1) < sizeof(fmt))
		for (size_t i = 0; dot[1 + i]; i++)
			fmt[i] = (char)tolower((unsigned char)dot[1 + i]);
	if (!fmt[0])
		return errbuf_set(eb, -EINVAL, "%s: no file extension to tell the export format", path);
	{
		const char *p[1] = { lib_fmt_i64(n1, session_row) };

		if ((rc = lib_q_i64(lib, Q_SESS_EXISTS, 1, p, &have, eb)) < 0)
			return rc;
		if (!have)
			return errbuf_set(eb, -ENOENT, "no session %" PRId64 " in the library",
					  session_row);
	}
	if ((rc = store_put(lib->store, path, NULL, hash, &bytes, eb)) < 0)
		return rc;
	if ((rc = library_begin(lib, eb)) < 0)
		return rc;
	{
		const char *p[5] = { n1, fmt, hash, lib_fmt_i64(n2, (int64_t)bytes),
				     lib_fmt_i64(n3, time(NULL)) };
		const char *pf[2] = { n1, hash };

		rc = lib_insert_returning(lib, Q_EXP_INS, 5, p, Q_EXP_FIND, 2, pf, &row, eb);
	}
	if (rc == -EEXIST)
		errbuf_set(eb, -EEXIST, "%s is already in the library (export %" PRId64 ")", path, row);
	if (rc < 0)
		library_rollback(lib);
	else
		rc = library_commit(lib, eb);
	if ((rc == 0 || rc == -EEXIST) && export_row)
		*export_row = row;
	return rc;
}
