/* library.c - the scan library's core: opening, creating and migrating the
 * database, transactions, subjects, and the helpers the other library_*.c
 * files share (host/library/library_priv.h). The SQL of every library file is
 * written once for both backends (CAST(... AS type) on parameters, ON
 * CONFLICT, RETURNING) and run through the SQL seam (host/library/library_db.h). */
#include <ctype.h>
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include <cjson/cJSON.h>

#include "host/library/library_priv.h"
#include "host/library/library_store.h"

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
const char LIB_Q_SUBJ_ID[] = "SELECT id FROM subjects WHERE code = $1";
static const char Q_SUBJ_FIELDS[] = "SELECT fields FROM subjects WHERE code = $1";

/* ---- helpers ------------------------------------------------------------ */

const char *lib_fmt_i64(char buf[NUM_MAX], int64_t v)
{
	snprintf(buf, NUM_MAX, "%" PRId64, v);
	return buf;
}

const char *lib_fmt_dbl(char buf[NUM_MAX], double v)
{
	if (!isfinite(v))
		return NULL;
	snprintf(buf, NUM_MAX, "%.17g", v);
	return buf;
}

int64_t lib_cell_i64(const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	return c ? strtoll(c, NULL, 10) : 0;
}

double lib_cell_dbl(const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	return c ? strtod(c, NULL) : NAN;
}

void lib_cell_copy(char *dst, size_t n, const struct lib_rows *r, int row, int col)
{
	const char *c = lib_cell(r, row, col);

	snprintf(dst, n, "%s", c ? c : "");
}

int lib_q(struct library *lib, const char *sql, int n, const char *const *p,
	     struct lib_rows *rows, struct errbuf *eb)
{
	return lib->db->ops->query(lib->db, sql, n, p, rows, eb);
}

/* One integer from a one-row result; -ENOENT when there is no row. */
int lib_q_i64(struct library *lib, const char *sql, int n, const char *const *p,
		 int64_t *out, struct errbuf *eb)
{
	struct lib_rows r;
	int rc = lib_q(lib, sql, n, p, &r, eb);

	if (rc)
		return rc;
	if (r.nrows < 1 || !lib_cell(&r, 0, 0))
		rc = -ENOENT;
	else
		*out = lib_cell_i64(&r, 0, 0);
	lib_rows_free(&r);
	return rc;
}

char *lib_read_text(const char *path, size_t max, struct errbuf *eb)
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

int lib_valid_code(const char *c)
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
	rc = lib_q_i64(lib, Q_VERSION, 0, NULL, &x, eb);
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
		p[0] = lib_fmt_i64(num, v + 1);
		if ((rc = lib_q(lib, v == 0 ? Q_VERSION_INIT : Q_VERSION_SET, 1, p, NULL, eb)) < 0)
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
	const char *p[3] = { code, fields_json ? fields_json : "{}", lib_fmt_i64(now, time(NULL)) };
	int rc;

	if (!code || !lib_valid_code(code))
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
	if ((rc = lib_q(lib, fields_json ? Q_SUBJ_UPSERT : Q_SUBJ_INS, 3, p, NULL, eb)) < 0)
		return rc;
	return lib_q_i64(lib, LIB_Q_SUBJ_ID, 1, p, id, eb);
}

int library_subject_fields(struct library *lib, const char *code, char **fields_json,
			   struct errbuf *eb)
{
	const char *p[1] = { code };
	struct lib_rows r;
	int rc = lib_q(lib, Q_SUBJ_FIELDS, 1, p, &r, eb);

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
