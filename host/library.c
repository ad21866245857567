/* library.c - the scan library's logic over its SQL seam (host/library_db.h):
 * opening and migrating, imports, searches, erasure, verify and gc. The SQL
 * here is written once for both backends (CAST(... AS type) on parameters,
 * ON CONFLICT, RETURNING). */
#include <ctype.h>
#include <pwd.h>
#include <errno.h>
#include <inttypes.h>
#include <limits.h>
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
#include "host/library.h"
#include "host/library_db.h"
#include "host/library_store.h"
#include "host/session.h"

struct library {
	struct lib_db *db;
	char location[4096];
	char store[4096];
	int in_tx;
};

#define NUM_MAX 32	/* a formatted integer or double parameter */

static const char Q_VERSION[] = "SELECT value FROM library_info WHERE key = 'schema_version'";
static const char Q_VERSION_INIT[] =
	"INSERT INTO library_info(key, value) VALUES ('schema_version', $1)";
static const char Q_VERSION_SET[] =
	"UPDATE library_info SET value = $1 WHERE key = 'schema_version'";
static const char Q_SUBJ_INS[] =
	"INSERT INTO subjects(code, fields, created) VALUES ($1, $2, CAST($3 AS BIGINT))"
	" ON CONFLICT (code) DO NOTHING";
static const char Q_SUBJ_UPSERT[] =
	"INSERT INTO subjects(code, fields, created) VALUES ($1, $2, CAST($3 AS BIGINT))"
	" ON CONFLICT (code) DO UPDATE SET fields = excluded.fields";
static const char Q_SUBJ_ID[] = "SELECT id FROM subjects WHERE code = $1";
static const char Q_SUBJ_FIELDS[] = "SELECT fields FROM subjects WHERE code = $1";
static const char Q_SCAN_INS[] =
	"INSERT INTO scans(subject, station, fingerprint, scan_id, time_unix, calibration_version,"
	" texture_hash, texture_bytes, meta, imported) VALUES (CAST($1 AS BIGINT), $2, $3, $4,"
	" CAST($5 AS BIGINT), CAST($6 AS BIGINT), $7, CAST($8 AS BIGINT), $9, CAST($10 AS BIGINT))"
	" ON CONFLICT (station, scan_id) DO NOTHING RETURNING id";
static const char Q_SCAN_FIND[] = "SELECT id FROM scans WHERE station = $1 AND scan_id = $2";
static const char Q_SCAN_BY_TEXTURE[] =
	"SELECT id FROM scans WHERE texture_hash = $1 ORDER BY id LIMIT 1";
/* Searches: one statement per leading filter, so that each can use its
 * index (scans_subject via subjects.code, the (station, scan_id) key,
 * scans_time); the other filters are the "$N IS NULL OR ..." tail. */
#define SEARCH_SELECT								\
	"SELECT sc.id, su.code, sc.station, sc.fingerprint, sc.scan_id, sc.time_unix,"	\
	" sc.calibration_version, sc.texture_hash, sc.texture_bytes, sc.imported,"	\
	" (SELECT count(*) FROM sessions se WHERE se.scan = sc.id),"		\
	" (SELECT min(se.rms_px) FROM sessions se WHERE se.scan = sc.id)"		\
	" FROM scans sc JOIN subjects su ON su.id = sc.subject WHERE "
#define SEARCH_TAIL								\
	" AND (CAST($1 AS TEXT) IS NULL OR su.code = CAST($1 AS TEXT))"		\
	" AND (CAST($2 AS TEXT) IS NULL OR sc.station = CAST($2 AS TEXT))"		\
	" AND (CAST($3 AS BIGINT) IS NULL OR sc.time_unix >= CAST($3 AS BIGINT))"	\
	" AND (CAST($4 AS BIGINT) IS NULL OR sc.time_unix <= CAST($4 AS BIGINT))"	\
	" AND (CAST($5 AS DOUBLE PRECISION) IS NULL OR (SELECT min(se.rms_px) FROM sessions se" \
	" WHERE se.scan = sc.id) <= CAST($5 AS DOUBLE PRECISION))"			\
	" AND (CAST($6 AS BIGINT) IS NULL OR sc.id = CAST($6 AS BIGINT))"		\
	" ORDER BY sc.time_unix DESC, sc.id DESC LIMIT CAST($7 AS BIGINT)"
static const char Q_SEARCH_SUBJECT[] = SEARCH_SELECT "su.code = CAST($1 AS TEXT)" SEARCH_TAIL;
static const char Q_SEARCH_STATION[] = SEARCH_SELECT "sc.station = CAST($2 AS TEXT)" SEARCH_TAIL;
static const char Q_SEARCH_TIME[] =
	SEARCH_SELECT "sc.time_unix BETWEEN CAST($8 AS BIGINT) AND CAST($9 AS BIGINT)" SEARCH_TAIL;
static const char Q_SEARCH_ID[] = SEARCH_SELECT "sc.id = CAST($6 AS BIGINT)" SEARCH_TAIL;
static const char Q_SEARCH_ALL[] = SEARCH_SELECT "1 = 1" SEARCH_TAIL;
static const char Q_SESS_INS[] =
	"INSERT INTO sessions(scan, hash, inputs, report, rms_px, who, created) VALUES"
	" (CAST($1 AS BIGINT), $2, $3, $4, CAST($5 AS DOUBLE PRECISION), $6, CAST($7 AS BIGINT))"
	" ON CONFLICT (scan, hash) DO NOTHING RETURNING id";
static const char Q_SESS_FIND[] =
	"SELECT id FROM sessions WHERE scan = CAST($1 AS BIGINT) AND hash = $2";
static const char Q_SESS_EXISTS[] = "SELECT count(*) FROM sessions WHERE id = CAST($1 AS BIGINT)";
static const char Q_SESS_LIST[] =
	"SELECT id, scan, hash, rms_px, who, created, inputs, report FROM sessions"
	" WHERE scan = CAST($1 AS BIGINT) ORDER BY id";
static const char Q_EXP_INS[] =
	"INSERT INTO exports(session, format, hash, bytes, created) VALUES (CAST($1 AS BIGINT),"
	" $2, $3, CAST($4 AS BIGINT), CAST($5 AS BIGINT)) ON CONFLICT (session, hash) DO NOTHING"
	" RETURNING id";
static const char Q_EXP_FIND[] =
	"SELECT id FROM exports WHERE session = CAST($1 AS BIGINT) AND hash = $2";
static const char Q_EXP_LIST[] =
	"SELECT id, session, format, hash, bytes, created FROM exports"
	" WHERE session = CAST($1 AS BIGINT) ORDER BY id";
static const char Q_REFERENCED[] =
	"SELECT texture_hash, 'texture' FROM scans UNION SELECT hash, 'session' FROM sessions"
	" UNION SELECT hash, 'export' FROM exports";
static const char Q_REFCOUNT[] =
	"SELECT (SELECT count(*) FROM scans WHERE texture_hash = $1)"
	" + (SELECT count(*) FROM sessions WHERE hash = $1)"
	" + (SELECT count(*) FROM exports WHERE hash = $1)";
static const char Q_SUBJ_HASHES[] =
	"SELECT sc.texture_hash FROM scans sc WHERE sc.subject = CAST($1 AS BIGINT)"
	" UNION SELECT se.hash FROM sessions se JOIN scans sc ON sc.id = se.scan"
	" WHERE sc.subject = CAST($1 AS BIGINT)"
	" UNION SELECT ex.hash FROM exports ex JOIN sessions se ON se.id = ex.session"
	" JOIN scans sc ON sc.id = se.scan WHERE sc.subject = CAST($1 AS BIGINT)";
static const char Q_SUBJ_COUNTS[] =
	"SELECT (SELECT count(*) FROM scans WHERE subject = CAST($1 AS BIGINT)),"
	" (SELECT count(*) FROM sessions se JOIN scans sc ON sc.id = se.scan"
	" WHERE sc.subject = CAST($1 AS BIGINT)),"
	" (SELECT count(*) FROM exports ex JOIN sessions se ON se.id = ex.session"
	" JOIN scans sc ON sc.id = se.scan WHERE sc.subject = CAST($1 AS BIGINT))";
static const char Q_SUBJ_COPIES[] =
	"SELECT station, scan_id FROM scans WHERE subject = CAST($1 AS BIGINT) ORDER BY id";
static const char Q_SUBJ_DEL[] = "DELETE FROM subjects WHERE id = CAST($1 AS BIGINT)";

/* ---- helpers ------------------------------------------------------------ */

static const char *fmt_i64(char buf[NUM_MAX], int64_t v)
{
	snprintf(buf, NUM_MAX, "%" PRId64, v);
	return buf;
}

static const char *fmt_dbl(char buf[NUM_MAX], double v)
{
	if (!isfinite(v))
		return NULL;
	snprintf(buf, NUM_MAX, "%.17g", v);
	return buf;
}

static int64_t cell_i64(const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	return c ? strtoll(c, NULL, 10) : 0;
}

static double cell_dbl(const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	return c ? strtod(c, NULL) : NAN;
}

static void cell_copy(char *dst, size_t n, const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	snprintf(dst, n, "%s", c ? c : "");
}

static int q(struct library *lib, const char *sql, int n, const char *const *p,
	     struct lib_rows *rows, struct errbuf *eb)
{
	return lib->db->ops->query(lib->db, sql, n, p, rows, eb);
}

/* One integer from a one-row result; -ENOENT when there is no row. */
static int q_i64(struct library *lib, const char *sql, int n, const char *const *p,
		 int64_t *out, struct errbuf *eb)
{
	struct lib_rows r;
	int rc = q(lib, sql, n, p, &r, eb);

	if (rc)
		return rc;
	if (r.nrows < 1 || !lib_cell(&r, 0, 0))
		rc = -ENOENT;
	else
		*out = cell_i64(&r, 0, 0);
	lib_rows_free(&r);
	return rc;
}

static char *read_text(const char *path, size_t max, struct errbuf *eb)
{
	FILE *f = fopen(path, "rb");
	char *buf;
	size_t n;

	if (!f) {
		errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
		return NULL;
	}
	buf = malloc(max + 1);
	if (!buf) {
		fclose(f);
		errbuf_set(eb, -ENOMEM, "out of memory");
		return NULL;
	}
	n = fread(buf, 1, max + 1, f);
	fclose(f);
	if (n > max) {
		free(buf);
		errbuf_set(eb, -EINVAL, "%s: larger than %zu bytes", path, max);
		return NULL;
	}
	buf[n] = '\0';
	return buf;
}

static int valid_code(const char *c)
{
	size_t n = strlen(c);

	if (n < 1 || n >= LIBRARY_CODE_MAX)
		return 0;
	for (size_t i = 0; i < n; i++)
		if (!isalnum((unsigned char)c[i]) && c[i] != '.' && c[i] != '_' && c[i] != '-')
			return 0;
	return 1;
}

static int mkdir_parents(const char *path)
{
	char buf[4096];

	snprintf(buf, sizeof(buf), "%s", path);
	for (char *p = buf + 1; *p; p++)
		if (*p == '/') {
			*p = '\0';
			if (mkdir(buf, 0700) < 0 && errno != EEXIST)
				return -errno;
			*p = '/';
		}
	return 0;
}

/* ---- open and migrate --------------------------------------------------- */

static int is_pg(const char *w)
{
	return !strncmp(w, "postgresql://", 13) || !strncmp(w, "postgres://", 11) ||
	       !strncmp(w, "pg:", 3);
}

static int read_version(struct library *lib, int *v, struct errbuf *eb)
{
	int64_t x = 0;
	int rc = lib->db->ops->has_table(lib->db, "library_info", eb);

	if (rc < 0)
		return rc;
	if (rc == 0) {
		*v = 0;
		return 0;
	}
	rc = q_i64(lib, Q_VERSION, 0, NULL, &x, eb);
	if (rc == -ENOENT)
		return errbuf_set(eb, -EIO, "the library has no schema version (damaged?)");
	*v = (int)x;
	return rc;
}

static int migrate(struct library *lib, struct errbuf *eb)
{
	const struct lib_db_ops *o = lib->db->ops;
	int v = 0, rc;

	if ((rc = read_version(lib, &v, eb)) < 0)
		return rc;
	while (v != LIBRARY_SCHEMA_VERSION) {
		char num[NUM_MAX];
		const char *p[1];

		if (v > LIBRARY_SCHEMA_VERSION)
			return errbuf_set(eb, -EPROTO, "the library's schema is version %d, newer than "
					  "this scanfit's %d: use a newer scanfit (nothing was changed)",
					  v, LIBRARY_SCHEMA_VERSION);
		if ((rc = o->begin(lib->db, eb)) < 0)
			return rc;
		if ((rc = o->lock_schema(lib->db, eb)) < 0 || (rc = read_version(lib, &v, eb)) < 0)
			goto err_tx;
		if (v >= LIBRARY_SCHEMA_VERSION) {	/* another process migrated it */
			o->rollback(lib->db);
			continue;
		}
		if (v >= o->nscripts) {
			rc = errbuf_set(eb, -EPROTO, "no migration from schema version %d", v);
			goto err_tx;
		}
		if ((rc = o->exec(lib->db, o->scripts[v], eb)) < 0)
			goto err_tx;
		p[0] = fmt_i64(num, v + 1);
		if ((rc = q(lib, v == 0 ? Q_VERSION_INIT : Q_VERSION_SET, 1, p, NULL, eb)) < 0)
			goto err_tx;
		if ((rc = o->commit(lib->db, eb)) < 0)
			goto err_tx;
		v++;
	}
	return 0;
err_tx:
	o->rollback(lib->db);
	return rc;
}

static void default_sqlite_path(char *out, size_t n)
{
	const char *x = getenv("XDG_DATA_HOME"), *h = getenv("HOME");

	if (x && *x)
		snprintf(out, n, "%s/scanfit/%s", x, LIBRARY_DB_NAME);
	else
		snprintf(out, n, "%s/.local/share/scanfit/%s", h && *h ? h : ".", LIBRARY_DB_NAME);
}

struct library *library_open(const char *where, const char *store_dir, struct errbuf *eb)
{
	struct library *lib = calloc(1, sizeof(*lib));
	int rc;

	if (!lib) {
		errbuf_set(eb, -ENOMEM, "out of memory");
		errno = ENOMEM;
		return NULL;
	}
	if (!where || !*where)
		where = getenv(LIBRARY_ENV);
	if (!where || !*where) {
		const char *pd = getenv("PGDATABASE"), *ph = getenv("PGHOST");

		if ((pd && *pd) || (ph && *ph))
			where = "pg:";
	}
	if (where && *where)
		snprintf(lib->location, sizeof(lib->location), "%s", where);
	else
		default_sqlite_path(lib->location, sizeof(lib->location));
	if (is_pg(lib->location)) {
		const char *env = getenv(LIBRARY_STORE_ENV);
		const char *ci = !strncmp(lib->location, "pg:", 3) ? lib->location + 3 : lib->location;

		if (!store_dir || !*store_dir)
			store_dir = env;
		if (!store_dir || !*store_dir) {
			rc = errbuf_set(eb, -EINVAL, "a PostgreSQL library needs a site file directory: "
					"--store DIR or $%s", LIBRARY_STORE_ENV);
			goto err_free;
		}
		lib->db = lib_pg_open(ci, eb);
	} else {
		if ((rc = mkdir_parents(lib->location)) < 0) {
			errbuf_set(eb, rc, "%s: cannot create its directory: %s", lib->location,
				   strerror(-rc));
			goto err_free;
		}
		lib->db = lib_sqlite_open(lib->location, eb);
	}
	if (!lib->db) {
		rc = -EIO;
		goto err_free;
	}
	if (store_dir && *store_dir) {
		snprintf(lib->store, sizeof(lib->store), "%s", store_dir);
	} else {
		const char *slash = strrchr(lib->location, '/');
		int dl = slash ? (int)(slash - lib->location) : 1;

		snprintf(lib->store, sizeof(lib->store), "%.*s/%s", dl,
			 slash ? lib->location : ".", LIBRARY_STORE_NAME);
	}
	if ((rc = migrate(lib, eb)) < 0)
		goto err_db;
	if ((rc = store_init(lib->store, eb)) < 0)
		goto err_db;
	return lib;

err_db:
	lib->db->ops->close(lib->db);
err_free:
	free(lib);
	errno = -rc;
	return NULL;
}

void library_close(struct library *lib)
{
	if (!lib)
		return;
	if (lib->in_tx)
		lib->db->ops->rollback(lib->db);
	lib->db->ops->close(lib->db);
	free(lib);
}

const char *library_backend(const struct library *lib) { return lib->db->ops->name; }
const char *library_location(const struct library *lib) { return lib->location; }
const char *library_store_dir(const struct library *lib) { return lib->store; }

int library_schema_version(struct library *lib, struct errbuf *eb)
{
	int v = 0, rc = read_version(lib, &v, eb);

	return rc < 0 ? rc : v;
}

int library_begin(struct library *lib, struct errbuf *eb)
{
	int rc = lib->db->ops->begin(lib->db, eb);

	lib->in_tx = rc == 0;
	return rc;
}

int library_commit(struct library *lib, struct errbuf *eb)
{
	int rc = lib->db->ops->commit(lib->db, eb);

	if (rc < 0)
		lib->db->ops->rollback(lib->db);
	lib->in_tx = 0;
	return rc;
}

void library_rollback(struct library *lib)
{
	lib->db->ops->rollback(lib->db);
	lib->in_tx = 0;
}

/* ---- subjects and imports ----------------------------------------------- */

int library_subject_ensure(struct library *lib, const char *code, const char *fields_json,
			   int64_t *id, struct errbuf *eb)
{
	char now[NUM_MAX];
	const char *p[3] = { code, fields_json ? fields_json : "{}", fmt_i64(now, time(NULL)) };
	int rc;

	if (!code || !valid_code(code))
		return errbuf_set(eb, -EINVAL, "subject code '%s': use 1 to %d of A-Z a-z 0-9 . _ - "
				  "(a pseudonymous id, not a name)", code ? code : "",
				  LIBRARY_CODE_MAX - 1);
	if (fields_json) {
		cJSON *j = cJSON_Parse(fields_json);
		int ok = j && cJSON_IsObject(j);

		cJSON_Delete(j);
		if (!ok)
			return errbuf_set(eb, -EINVAL, "subject fields: not a JSON object");
	}
	if ((rc = q(lib, fields_json ? Q_SUBJ_UPSERT : Q_SUBJ_INS, 3, p, NULL, eb)) < 0)
		return rc;
	return q_i64(lib, Q_SUBJ_ID, 1, p, id, eb);
}

int library_subject_fields(struct library *lib, const char *code, char **fields_json,
			   struct errbuf *eb)
{
	const char *p[1] = { code };
	struct lib_rows r;
	int rc = q(lib, Q_SUBJ_FIELDS, 1, p, &r, eb);

	if (rc)
		return rc;
	if (r.nrows != 1) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOENT, "no subject '%s' in the library", code);
	}
	*fields_json = strdup(lib_cell(&r, 0, 0) ? lib_cell(&r, 0, 0) : "{}");
	lib_rows_free(&r);
	return *fields_json ? 0 : errbuf_set(eb, -ENOMEM, "out of memory");
}

/* Runs an INSERT ... ON CONFLICT DO NOTHING RETURNING id in its own
 * transaction (after pre, which may add rows it needs): *row is the new id,
 * or the existing one from find with -EEXIST. */
static int insert_returning(struct library *lib, const char *ins, int n, const char **p,
			    const char *find, int nf, const char *const *pf, int64_t *row,
			    struct errbuf *eb)
{
	struct lib_rows r;
	int rc = q(lib, ins, n, p, &r, eb);

	if (rc < 0)
		return rc;
	if (r.nrows == 1) {
		*row = cell_i64(&r, 0, 0);
		lib_rows_free(&r);
		return 0;
	}
	lib_rows_free(&r);
	rc = q_i64(lib, find, nf, pf, row, eb);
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

	if (!subject || !valid_code(subject))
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

		rc = q_i64(lib, Q_SCAN_FIND, 2, pf, &row, eb);
		if (rc == 0) {
			if (scan_row)
				*scan_row = row;
			return errbuf_set(eb, -EEXIST, "scan %s of station %s is already in the "
					  "library (scan %" PRId64 ")", m.id, station, row);
		}
		if (rc != -ENOENT)
			return rc;
	}
	json = read_text(meta_path, SCANMETA_JSON_MAX, eb);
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
		const char *p[10] = { fmt_i64(n1, subj), rec->station, rec->fingerprint, rec->scan_id,
				      fmt_i64(n2, rec->time_unix), fmt_i64(n3, rec->calibration_version),
				      rec->texture_hash, fmt_i64(n4, (int64_t)rec->texture_bytes),
				      meta_json, fmt_i64(n5, time(NULL)) };
		const char *pf[2] = { rec->station, rec->scan_id };

		rc = insert_returning(lib, Q_SCAN_INS, 10, p, Q_SCAN_FIND, 2, pf, &row, eb);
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

	text = read_text(session_path, 512u << 20, eb);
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

		rc = q_i64(lib, Q_SCAN_BY_TEXTURE, 1, p, &scan, eb);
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
		const char *p[7] = { fmt_i64(n1, scan), hash, inputs_s, report_s, fmt_dbl(n2, rms),
				     who ? who : "", fmt_i64(n3, time(NULL)) };
		const char *pf[2] = { n1, hash };

		rc = insert_returning(lib, Q_SESS_INS, 7, p, Q_SESS_FIND, 2, pf, &row, eb);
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
		const char *p[1] = { fmt_i64(n1, session_row) };

		if ((rc = q_i64(lib, Q_SESS_EXISTS, 1, p, &have, eb)) < 0)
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
		const char *p[5] = { n1, fmt, hash, fmt_i64(n2, (int64_t)bytes),
				     fmt_i64(n3, time(NULL)) };
		const char *pf[2] = { n1, hash };

		rc = insert_returning(lib, Q_EXP_INS, 5, p, Q_EXP_FIND, 2, pf, &row, eb);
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

/* ---- queries ------------------------------------------------------------ */

static int search(struct library *lib, const struct library_query *qr, int64_t id,
		  struct library_scan **out, size_t *n, struct errbuf *eb)
{
	char a[NUM_MAX], b[NUM_MAX], c[NUM_MAX], d[NUM_MAX], e[NUM_MAX], f[NUM_MAX], g[NUM_MAX];
	const char *p[9] = {
		qr->subject, qr->station, qr->from ? fmt_i64(a, qr->from) : NULL,
		qr->to ? fmt_i64(b, qr->to) : NULL, qr->max_rms_px > 0 ? fmt_dbl(c, qr->max_rms_px) : NULL,
		id ? fmt_i64(d, id) : NULL, fmt_i64(e, qr->limit > 0 ? qr->limit : INT64_MAX),
		fmt_i64(f, qr->from ? qr->from : INT64_MIN), fmt_i64(g, qr->to ? qr->to : INT64_MAX)
	};
	const char *sql = id ? Q_SEARCH_ID : qr->subject ? Q_SEARCH_SUBJECT : qr->station ?
		Q_SEARCH_STATION : qr->from || qr->to ? Q_SEARCH_TIME : Q_SEARCH_ALL;
	struct lib_rows r;
	struct library_scan *s;
	int rc = q(lib, sql, 9, p, &r, eb);

	if (rc)
		return rc;
	s = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*s));
	if (!s) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		s[i].id = cell_i64(&r, i, 0);
		cell_copy(s[i].subject, sizeof(s[i].subject), &r, i, 1);
		cell_copy(s[i].station, sizeof(s[i].station), &r, i, 2);
		cell_copy(s[i].fingerprint, sizeof(s[i].fingerprint), &r, i, 3);
		cell_copy(s[i].scan_id, sizeof(s[i].scan_id), &r, i, 4);
		s[i].time_unix = cell_i64(&r, i, 5);
		s[i].calibration_version = (uint32_t)cell_i64(&r, i, 6);
		cell_copy(s[i].texture_hash, sizeof(s[i].texture_hash), &r, i, 7);
		s[i].texture_bytes = (uint64_t)cell_i64(&r, i, 8);
		s[i].imported = cell_i64(&r, i, 9);
		s[i].nsessions = (int)cell_i64(&r, i, 10);
		s[i].best_rms_px = cell_dbl(&r, i, 11);
	}
	*out = s;
	*n = (size_t)r.nrows;
	lib_rows_free(&r);
	return 0;
}

int library_search(struct library *lib, const struct library_query *qr,
		   struct library_scan **out, size_t *n, struct errbuf *eb)
{
	return search(lib, qr, 0, out, n, eb);
}

int library_scan_get(struct library *lib, int64_t id, struct library_scan *s, struct errbuf *eb)
{
	struct library_query none = { 0 };
	struct library_scan *v;
	size_t n;
	int rc = search(lib, &none, id, &v, &n, eb);

	if (rc)
		return rc;
	if (n == 1)
		*s = v[0];
	free(v);
	return n == 1 ? 0 : errbuf_set(eb, -ENOENT, "no scan %" PRId64 " in the library", id);
}

int library_sessions(struct library *lib, int64_t scan, struct library_session **out,
		     size_t *n, struct errbuf *eb)
{
	char a[NUM_MAX];
	const char *p[1] = { fmt_i64(a, scan) };
	struct library_session *s;
	struct lib_rows r;
	int rc = q(lib, Q_SESS_LIST, 1, p, &r, eb);

	if (rc)
		return rc;
	s = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*s));
	if (!s) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		s[i].id = cell_i64(&r, i, 0);
		s[i].scan = cell_i64(&r, i, 1);
		cell_copy(s[i].hash, sizeof(s[i].hash), &r, i, 2);
		s[i].rms_px = cell_dbl(&r, i, 3);
		cell_copy(s[i].who, sizeof(s[i].who), &r, i, 4);
		s[i].created = cell_i64(&r, i, 5);
		s[i].inputs = strdup(lib_cell(&r, i, 6) ? lib_cell(&r, i, 6) : "{}");
		s[i].report = strdup(lib_cell(&r, i, 7) ? lib_cell(&r, i, 7) : "{}");
	}
	*out = s;
	*n = (size_t)r.nrows;
	lib_rows_free(&r);
	return 0;
}

void library_sessions_free(struct library_session *s, size_t n)
{
	for (size_t i = 0; s && i < n; i++) {
		free(s[i].inputs);
		free(s[i].report);
	}
	free(s);
}

int library_exports(struct library *lib, int64_t session, struct library_export **out,
		    size_t *n, struct errbuf *eb)
{
	char a[NUM_MAX];
	const char *p[1] = { fmt_i64(a, session) };
	struct library_export *x;
	struct lib_rows r;
	int rc = q(lib, Q_EXP_LIST, 1, p, &r, eb);

	if (rc)
		return rc;
	x = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*x));
	if (!x) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		x[i].id = cell_i64(&r, i, 0);
		x[i].session = cell_i64(&r, i, 1);
		cell_copy(x[i].format, sizeof(x[i].format), &r, i, 2);
		cell_copy(x[i].hash, sizeof(x[i].hash), &r, i, 3);
		x[i].bytes = (uint64_t)cell_i64(&r, i, 4);
		x[i].created = cell_i64(&r, i, 5);
	}
	*out = x;
	*n = (size_t)r.nrows;
	lib_rows_free(&r);
	return 0;
}

/* ---- erasure ------------------------------------------------------------ */

void library_erasure_free(struct library_erasure *rep)
{
	for (int i = 0; rep && i < rep->nstation_copies; i++)
		free(rep->station_copies[i]);
	if (rep)
		free(rep->station_copies);
}

int library_delete_subject(struct library *lib, const char *code, struct library_erasure *rep,
			   struct errbuf *eb)
{
	struct lib_rows hashes = { 0 }, cnt = { 0 }, cp = { 0 };
	char idn[NUM_MAX], **gone = NULL;
	int ngone = 0, rc;
	int64_t id;

	memset(rep, 0, sizeof(*rep));
	if ((rc = library_begin(lib, eb)) < 0)
		return rc;
	{
		const char *p[1] = { code };

		rc = q_i64(lib, Q_SUBJ_ID, 1, p, &id, eb);
		if (rc == -ENOENT)
			errbuf_set(eb, -ENOENT, "no subject '%s' in the library (nothing deleted)", code);
		if (rc)
			goto err_tx;
	}
	{
		const char *p[1] = { fmt_i64(idn, id) };

		if ((rc = q(lib, Q_SUBJ_HASHES, 1, p, &hashes, eb)) < 0 ||
		    (rc = q(lib, Q_SUBJ_COUNTS, 1, p, &cnt, eb)) < 0 ||
		    (rc = q(lib, Q_SUBJ_COPIES, 1, p, &cp, eb)) < 0 ||
		    (rc = q(lib, Q_SUBJ_DEL, 1, p, NULL, eb)) < 0)
			goto err_tx;
	}
	gone = calloc((size_t)hashes.nrows + 1, sizeof(*gone));
	rep->station_copies = calloc((size_t)cp.nrows + 1, sizeof(char *));
	if (!gone || !rep->station_copies) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto err_tx;
	}
	/* Files another subject's rows still use (the same export imported twice) stay. */
	for (int i = 0; i < hashes.nrows; i++) {
		const char *p[1] = { lib_cell(&hashes, i, 0) };
		int64_t refs = 0;

		if ((rc = q_i64(lib, Q_REFCOUNT, 1, p, &refs, eb)) < 0)
			goto err_tx;
		if (refs == 0)
			gone[ngone++] = (char *)p[0];
	}
	if ((rc = library_commit(lib, eb)) < 0)
		goto out;
	rep->scans = (int)cell_i64(&cnt, 0, 0);
	rep->sessions = (int)cell_i64(&cnt, 0, 1);
	rep->exports = (int)cell_i64(&cnt, 0, 2);
	for (int i = 0; i < cp.nrows; i++) {
		char buf[2 * LIBRARY_STR_MAX + 2];

		snprintf(buf, sizeof(buf), "%s %s", lib_cell(&cp, i, 0), lib_cell(&cp, i, 1));
		rep->station_copies[rep->nstation_copies++] = strdup(buf);
	}
	for (int i = 0; i < ngone; i++) {
		uint64_t b = 0;

		if (store_remove(lib->store, gone[i], &b) == 0) {
			rep->files_removed++;
			rep->bytes_removed += b;
		}
	}
	rc = lib->db->ops->scrub(lib->db, rep->scrub, sizeof(rep->scrub), eb);
	goto out;
err_tx:
	library_rollback(lib);
out:
	free(gone);
	lib_rows_free(&hashes);
	lib_rows_free(&cnt);
	lib_rows_free(&cp);
	return rc;
}

/* ---- verify and gc ------------------------------------------------------ */

int library_verify(struct library *lib,
		   void (*problem)(const char *hash, const char *what, const char *kind, void *ctx),
		   void *ctx, int *checked, struct errbuf *eb)
{
	struct lib_rows r;
	int rc = q(lib, Q_REFERENCED, 0, NULL, &r, eb), bad = 0;

	if (rc)
		return rc;
	for (int i = 0; i < r.nrows; i++) {
		const char *h = lib_cell(&r, i, 0);
		int c = store_check(lib->store, h);

		if (c == 0)
			continue;
		bad++;
		if (problem)
			problem(h, c == -ENOENT ? "missing" : c == -EBADMSG ? "altered" : strerror(-c),
				lib_cell(&r, i, 1), ctx);
	}
	if (checked)
		*checked = r.nrows;
	lib_rows_free(&r);
	return bad;
}

struct gc_ctx {
	const char *store;
	char **refs;
	int nrefs;
	int64_t min_age;
	int removed;
	uint64_t bytes;
};

static int cmp_str(const void *a, const void *b)
{
	return strcmp(*(char *const *)a, *(char *const *)b);
}

static int gc_one(const char *hash, uint64_t bytes, int64_t age, void *vc)
{
	struct gc_ctx *c = vc;
	const char *k = hash;

	if (age < c->min_age || bsearch(&k, c->refs, (size_t)c->nrefs, sizeof(char *), cmp_str))
		return 0;
	if (store_remove(c->store, hash, NULL) == 0) {
		c->removed++;
		c->bytes += bytes;
	}
	return 0;
}

int library_gc(struct library *lib, int64_t min_age_s, int *removed, uint64_t *bytes,
	       struct errbuf *eb)
{
	struct gc_ctx c = { .store = lib->store, .min_age = min_age_s };
	struct lib_rows r;
	int rc = q(lib, Q_REFERENCED, 0, NULL, &r, eb);

	if (rc)
		return rc;
	c.refs = malloc(sizeof(char *) * (size_t)(r.nrows + 1));
	if (!c.refs) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++)
		c.refs[c.nrefs++] = r.cell[i * r.ncols];
	qsort(c.refs, (size_t)c.nrefs, sizeof(char *), cmp_str);
	rc = store_walk(lib->store, gc_one, &c, eb);
	free(c.refs);
	lib_rows_free(&r);
	if (removed)
		*removed = c.removed;
	if (bytes)
		*bytes = c.bytes;
	return rc;
}

int library_file_copy(struct library *lib, const char *hash, const char *dest, struct errbuf *eb)
{
	char src[4096], part[4200], buf[1 << 16];
	FILE *in, *out;
	size_t n;
	int rc;

	store_path(lib->store, hash, src, sizeof(src));
	in = fopen(src, "rb");
	if (!in)
		return errbuf_set(eb, -errno, "stored file %s: %s", hash, strerror(errno));
	/* through DEST.part and a rename, so that nobody sees half a file */
	snprintf(part, sizeof(part), "%s.part", dest);
	out = fopen(part, "wb");
	if (!out) {
		rc = errbuf_set(eb, -errno, "%s: %s", part, strerror(errno));
		fclose(in);
		return rc;
	}
	while ((n = fread(buf, 1, sizeof(buf), in)) > 0)
		if (fwrite(buf, 1, n, out) != n)
			break;
	rc = ferror(in) || ferror(out);
	fclose(in);
	if (fclose(out) != 0 || rc) {
		unlink(part);
		return errbuf_set(eb, -EIO, "%s: write failed", dest);
	}
	if (rename(part, dest) < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", dest, strerror(errno));
		unlink(part);
		return rc;
	}
	return 0;
}
