/* library_sqlite.c - the scan library's embedded backend on libsqlite3: one
 * database file in WAL mode with foreign keys, STRICT tables, secure_delete,
 * a busy timeout for concurrent processes, and cached prepared statements. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "host/library/library_db.h"

#define SQLITE_BUSY_MS   30000
#define SQLITE_CACHE_MAX 64

struct sqlite_cached {
	const char *sql;	/* the static SQL text: its address is the key */
	sqlite3_stmt *stmt;
};

struct lib_sqlite {
	struct lib_db base;
	sqlite3 *db;
	struct sqlite_cached cache[SQLITE_CACHE_MAX];
	int ncache;
};

/* Version 1: the tables. Version 2: the indexes searches and erasure use. */
static const char sqlite_v1[] =
	"CREATE TABLE library_info(key TEXT PRIMARY KEY, value TEXT NOT NULL) STRICT;"
	"CREATE TABLE subjects(id INTEGER PRIMARY KEY, code TEXT NOT NULL UNIQUE,"
	" fields TEXT NOT NULL DEFAULT '{}', created INTEGER NOT NULL) STRICT;"
	"CREATE TABLE scans(id INTEGER PRIMARY KEY,"
	" subject INTEGER NOT NULL REFERENCES subjects(id) ON DELETE CASCADE,"
	" station TEXT NOT NULL, fingerprint TEXT NOT NULL, scan_id TEXT NOT NULL,"
	" time_unix INTEGER NOT NULL, calibration_version INTEGER NOT NULL,"
	" texture_hash TEXT NOT NULL, texture_bytes INTEGER NOT NULL, meta TEXT NOT NULL,"
	" imported INTEGER NOT NULL, UNIQUE(station, scan_id)) STRICT;"
	"CREATE TABLE sessions(id INTEGER PRIMARY KEY,"
	" scan INTEGER NOT NULL REFERENCES scans(id) ON DELETE CASCADE,"
	" hash TEXT NOT NULL, inputs TEXT NOT NULL, report TEXT NOT NULL, rms_px REAL,"
	" who TEXT NOT NULL, created INTEGER NOT NULL, UNIQUE(scan, hash)) STRICT;"
	"CREATE TABLE exports(id INTEGER PRIMARY KEY,"
	" session INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,"
	" format TEXT NOT NULL, hash TEXT NOT NULL, bytes INTEGER NOT NULL,"
	" created INTEGER NOT NULL, UNIQUE(session, hash)) STRICT;";
static const char sqlite_v2[] =
	"CREATE INDEX scans_subject ON scans(subject);"
	"CREATE INDEX scans_time ON scans(time_unix);"
	"CREATE INDEX scans_texture ON scans(texture_hash);"
	"CREATE INDEX sessions_scan ON sessions(scan);"
	"CREATE INDEX exports_session ON exports(session);"
	"CREATE INDEX exports_hash ON exports(hash);"
	"CREATE INDEX sessions_hash ON sessions(hash);";
/* Version 3: the newest scans of a station without sorting all of them. */
static const char sqlite_v3[] = "CREATE INDEX scans_station_time ON scans(station, time_unix);";
static const char *const sqlite_scripts[] = { sqlite_v1, sqlite_v2, sqlite_v3 };

static int sqlite_fail(struct lib_sqlite *s, int rc, struct errbuf *eb)
{
	int ec = sqlite3_extended_errcode(s->db) & 0xff;

	(void)rc;
	if (ec == SQLITE_CONSTRAINT)
		return errbuf_set(eb, -EEXIST, "%s", sqlite3_errmsg(s->db));
	if (ec == SQLITE_BUSY || ec == SQLITE_LOCKED)
		return errbuf_set(eb, -EBUSY, "the library is locked by another process (%s)",
				  sqlite3_errmsg(s->db));
	if (ec == SQLITE_NOTADB || ec == SQLITE_CORRUPT)
		return errbuf_set(eb, -EIO, "damaged library database: %s", sqlite3_errmsg(s->db));
	return errbuf_set(eb, -EIO, "%s", sqlite3_errmsg(s->db));
}

static void sqlite_close(struct lib_db *d)
{
	struct lib_sqlite *s = (struct lib_sqlite *)d;

	if (!s)
		return;
	for (int i = 0; i < s->ncache; i++)
		sqlite3_finalize(s->cache[i].stmt);
	sqlite3_close(s->db);
	free(s);
}

static int sqlite_exec(struct lib_db *d, const char *script, struct errbuf *eb)
{
	struct lib_sqlite *s = (struct lib_sqlite *)d;
	int rc = sqlite3_exec(s->db, script, NULL, NULL, NULL);

	return rc == SQLITE_OK ? 0 : sqlite_fail(s, rc, eb);
}

/* The cached statement for sql (*cached = 1), or a fresh one the caller
 * finalises (*cached = 0) once the cache is full. */
static int sqlite_stmt(struct lib_sqlite *s, const char *sql, sqlite3_stmt **st, int *cached,
		       struct errbuf *eb)
{
	int rc;

	for (int i = 0; i < s->ncache; i++)
		if (s->cache[i].sql == sql) {
			*st = s->cache[i].stmt;
			*cached = 1;
			return 0;
		}
	rc = sqlite3_prepare_v3(s->db, sql, -1, SQLITE_PREPARE_PERSISTENT, st, NULL);
	if (rc != SQLITE_OK)
		return sqlite_fail(s, rc, eb);
	*cached = s->ncache < SQLITE_CACHE_MAX;
	if (*cached)
		s->cache[s->ncache++] = (struct sqlite_cached){ sql, *st };
	return 0;
}

static int sqlite_query(struct lib_db *d, const char *sql, int n, const char *const *params,
			struct lib_rows *rows, struct errbuf *eb)
{
	struct lib_sqlite *s = (struct lib_sqlite *)d;
	sqlite3_stmt *st;
	int rc, cap = 0, ncols, cached = 0;
	char name[16];

	rc = sqlite_stmt(s, sql, &st, &cached, eb);
	if (rc < 0)
		return rc;
	for (int i = 0; i < n; i++) {
		int idx;

		snprintf(name, sizeof(name), "$%d", i + 1);
		idx = sqlite3_bind_parameter_index(st, name);
		if (idx <= 0)
			continue;
		if (params[i])
			sqlite3_bind_text(st, idx, params[i], -1, SQLITE_TRANSIENT);
		else
			sqlite3_bind_null(st, idx);
	}
	ncols = sqlite3_column_count(st);
	if (rows) {
		rows->nrows = 0;
		rows->ncols = ncols;
		rows->cell = NULL;
	}
	while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
		if (!rows)
			continue;
		if (rows->nrows == cap) {
			int ncap = cap ? cap * 2 : 16;
			char **c = realloc(rows->cell, sizeof(*c) * (size_t)ncap * (size_t)(ncols ? ncols : 1));

			if (!c) {
				rc = SQLITE_NOMEM;
				break;
			}
			rows->cell = c;
			cap = ncap;
		}
		for (int j = 0; j < ncols; j++) {
			const unsigned char *t = sqlite3_column_text(st, j);

			rows->cell[rows->nrows * ncols + j] = t ? strdup((const char *)t) : NULL;
		}
		rows->nrows++;
	}
	if (rc != SQLITE_DONE) {
		int r = rc == SQLITE_NOMEM ? errbuf_set(eb, -ENOMEM, "out of memory")
					   : sqlite_fail(s, rc, eb);

		sqlite3_reset(st);
		sqlite3_clear_bindings(st);
		if (rows)
			lib_rows_free(rows);
		if (!cached)
			sqlite3_finalize(st);
		return r;
	}
	sqlite3_reset(st);
	sqlite3_clear_bindings(st);
	if (!cached)
		sqlite3_finalize(st);
	return 0;
}

static int sqlite_begin(struct lib_db *d, struct errbuf *eb)
{
	/* IMMEDIATE: take the write lock now, so that two writers wait for each
	 * other (busy timeout) instead of one failing at its first write. */
	return sqlite_exec(d, "BEGIN IMMEDIATE", eb);
}

static int sqlite_commit(struct lib_db *d, struct errbuf *eb)
{
	return sqlite_exec(d, "COMMIT", eb);
}

static int sqlite_rollback(struct lib_db *d)
{
	struct errbuf eb = { "" };

	return sqlite_exec(d, "ROLLBACK", &eb);
}

static int sqlite_has_table(struct lib_db *d, const char *name, struct errbuf *eb)
{
	static const char sql[] = "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = $1";
	struct lib_rows r;
	int rc = sqlite_query(d, sql, 1, &name, &r, eb), has;

	if (rc)
		return rc;
	has = r.nrows == 1 && r.cell[0] && atoi(r.cell[0]) > 0;
	lib_rows_free(&r);
	return has;
}

static int sqlite_lock_schema(struct lib_db *d, struct errbuf *eb)
{
	(void)d;
	(void)eb;
	return 0;	/* BEGIN IMMEDIATE already holds the only write lock */
}

/* secure_delete (set at open) zeroes deleted cells and freed pages in the
 * new page images; the old images may still sit in the WAL, so copy the WAL
 * into the database and truncate it to 0 bytes. */
static int sqlite_scrub(struct lib_db *d, char *note, size_t notesz, struct errbuf *eb)
{
	struct lib_sqlite *s = (struct lib_sqlite *)d;
	int log = -1, done = -1;
	int rc = sqlite3_wal_checkpoint_v2(s->db, NULL, SQLITE_CHECKPOINT_TRUNCATE, &log, &done);

	if (rc != SQLITE_OK) {
		snprintf(note, notesz, "WAL checkpoint incomplete (%s): another process holds the "
			 "library open; run 'scanfit library gc' when it is closed",
			 sqlite3_errmsg(s->db));
		return sqlite_fail(s, rc, eb);
	}
	snprintf(note, notesz, "deleted content zeroed (secure_delete), WAL checkpointed and "
		 "truncated");
	return 0;
}

static const struct lib_db_ops sqlite_ops = {
	.name = "sqlite",
	.close = sqlite_close,
	.exec = sqlite_exec,
	.query = sqlite_query,
	.begin = sqlite_begin,
	.commit = sqlite_commit,
	.rollback = sqlite_rollback,
	.has_table = sqlite_has_table,
	.lock_schema = sqlite_lock_schema,
	.scrub = sqlite_scrub,
	.scripts = sqlite_scripts,
	.nscripts = (int)(sizeof(sqlite_scripts) / sizeof(sqlite_scripts[0])),
};

struct lib_db *lib_sqlite_open(const char *path, struct errbuf *eb)
{
	struct lib_sqlite *s = calloc(1, sizeof(*s));
	struct errbuf why = { "" };
	int rc;

	if (!s) {
		errbuf_set(eb, -ENOMEM, "out of memory");
		return NULL;
	}
	s->base.ops = &sqlite_ops;
	rc = sqlite3_open_v2(path, &s->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE |
			     SQLITE_OPEN_NOMUTEX, NULL);
	if (rc != SQLITE_OK) {
		errbuf_set(eb, -EIO, "%s: %s", path, s->db ? sqlite3_errmsg(s->db) : "cannot open");
		sqlite_close(&s->base);
		return NULL;
	}
	sqlite3_busy_timeout(s->db, SQLITE_BUSY_MS);
	sqlite3_extended_result_codes(s->db, 1);
	/* journal_mode reads the file header: a damaged file fails here. */
	if ((rc = sqlite_exec(&s->base, "PRAGMA foreign_keys = ON; PRAGMA secure_delete = ON;"
			      " PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL;", &why)) < 0) {
		errbuf_set(eb, rc, "%s: %s", path, why.msg);
		sqlite_close(&s->base);
		return NULL;
	}
	return &s->base;
}
