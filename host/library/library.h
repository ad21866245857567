/* library.h - the scan library: every subject, scan, fitting session and
 * export kept and findable, in SQLite (one host) or PostgreSQL (a site).
 *
 * The database holds metadata, provenance and SHA-256 hashes; the files
 * themselves (textures, session files, exports) live in a content-addressed
 * directory (host/library/library_store.h) named by their hash. Writes that add a
 * file put it in the store first and commit the rows after, so a crash
 * leaves at most an unreferenced file (removed by library_gc), never a row
 * without its file.
 *
 * Functions return 0 or a negative errno-style code and describe the
 * problem in eb: -EINVAL bad input (hash mismatch, malformed file), -ENOENT
 * not found, -EEXIST already recorded, -EPROTO a schema newer than this
 * program, -EIO database trouble (damaged file, server down), -ENOMEM.
 * A library handle is used by one thread at a time.
 */
#ifndef HOST_LIBRARY_H
#define HOST_LIBRARY_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

#define LIBRARY_SCHEMA_VERSION 3	/* the schema this program writes */
#define LIBRARY_CODE_MAX       64	/* longest subject code + 1 */
#define LIBRARY_STR_MAX        128
#define LIBRARY_DB_NAME        "library.sqlite"
#define LIBRARY_STORE_NAME     "files"
#define LIBRARY_STORE_ENV      "SCANFIT_LIBRARY_STORE"	/* site file directory for PostgreSQL */
#define LIBRARY_ENV            "SCANFIT_LIBRARY"	/* default location */

struct library;

struct library_scan {
	int64_t id;				/* library row id */
	char subject[LIBRARY_CODE_MAX];		/* pseudonymous subject code */
	char station[LIBRARY_STR_MAX];		/* station (board) id */
	char fingerprint[LIBRARY_STR_MAX];	/* station key fingerprint, "" unknown */
	char scan_id[LIBRARY_STR_MAX];		/* the station's scan id */
	int64_t time_unix;
	uint32_t calibration_version;
	char texture_hash[65];
	uint64_t texture_bytes;
	int64_t imported;			/* unix time */
	int nsessions;
	double best_rms_px;			/* best overall fit residual; NAN: no fit */
};

struct library_session {
	int64_t id, scan;
	char hash[65];				/* of the session file */
	double rms_px;				/* overall residual after the fit; NAN none */
	char who[LIBRARY_STR_MAX];
	int64_t created;
	char *inputs;				/* JSON {"texture": hash, "meta": ..., "model": ...} (owned) */
	char *report;				/* JSON fit report (owned) */
};

struct library_export {
	int64_t id, session;
	char format[16];
	char hash[65];
	uint64_t bytes;
	int64_t created;
};

/* Search filters; a NULL / zero field does not filter. */
struct library_query {
	const char *subject;		/* exact subject code */
	const char *station;		/* exact station id */
	int64_t from, to;		/* scan time range [from, to], unix s; 0 = open */
	double max_rms_px;		/* best fit at most this; 0 = any, with or without a fit */
	int64_t limit;			/* 0 = no limit */
};

/* What an erasure removed. */
struct library_erasure {
	int scans, sessions, exports;
	int files_removed;		/* store files deleted */
	uint64_t bytes_removed;
	char **station_copies;		/* "STATION SCAN_ID" of each scan (owned) */
	int nstation_copies;
	char scrub[256];		/* what the backend did to its files */
};

/* Opens (creating and migrating as needed) the library at `where`:
 * - "postgresql://..." or "postgres://..." or "pg:" + a libpq conninfo
 *   ("pg:" alone = the standard PG* environment): PostgreSQL; its file store
 *   is store_dir, else $SCANFIT_LIBRARY_STORE (one of them is required);
 * - anything else is the SQLite database file; its store is store_dir or
 *   the "files" directory beside it;
 * - NULL: $SCANFIT_LIBRARY if set, else the PG* environment if PGDATABASE or
 *   PGHOST is set, else $XDG_DATA_HOME/scanfit/library.sqlite (default
 *   ~/.local/share/scanfit/).
 * A schema newer than LIBRARY_SCHEMA_VERSION fails with -EPROTO and changes
 * nothing. Returns NULL on failure (errno and eb set). Free with library_close. */
struct library *library_open(const char *where, const char *store_dir, struct errbuf *eb);
void library_close(struct library *lib);	/* accepts NULL */
const char *library_backend(const struct library *lib);	/* "sqlite" / "postgresql" */
const char *library_location(const struct library *lib);	/* the db path or conninfo */
const char *library_store_dir(const struct library *lib);
int library_schema_version(struct library *lib, struct errbuf *eb);

/* Transactions (the import and delete calls make their own). */
int library_begin(struct library *lib, struct errbuf *eb);
int library_commit(struct library *lib, struct errbuf *eb);
void library_rollback(struct library *lib);

/* Subjects: code is a pseudonymous id ([A-Za-z0-9._-], 1..63 chars; no name
 * needed); fields_json (or NULL) a JSON object of fields the site chooses.
 * Adds it if absent, and replaces its fields when fields_json is given;
 * *id receives the row id. */
int library_subject_ensure(struct library *lib, const char *code, const char *fields_json,
			   int64_t *id, struct errbuf *eb);
/* The subject's fields as a JSON object in *fields_json (caller frees). */
int library_subject_fields(struct library *lib, const char *code, char **fields_json,
			   struct errbuf *eb);

/* Imports a scan: texture_path (the station's PPM or a converted image) and
 * meta_path (the station's metadata JSON; NULL: the texture's name with
 * .json). When the texture is the station's raw file (its size is the
 * metadata's texture_bytes) its SHA-256 must equal texture_sha256. The
 * texture is copied into the store; subject is the subject code (required);
 * fingerprint the station's key fingerprint or NULL. A scan already in the
 * library (same station and scan id) gives -EEXIST with *scan_row set.
 * This is the call a download makes after its file is verified. */
int library_import_scan(struct library *lib, const char *texture_path, const char *meta_path,
			const char *subject, const char *fingerprint, int64_t *scan_row,
			struct errbuf *eb);
/* Records a scan whose texture is already in the store under
 * rec->texture_hash (library_import_scan's second half; the benchmark's
 * metadata-only imports). Uses rec's subject, station, fingerprint, scan_id,
 * time_unix, calibration_version, texture_hash and texture_bytes;
 * meta_json is the station's metadata kept with it. -EEXIST as above. */
int library_record_scan(struct library *lib, const struct library_scan *rec, const char *meta_json,
			int64_t *scan_row, struct errbuf *eb);
/* Imports a saved session file (scanfit fit --out): the scan it fitted is
 * found by its texture's hash (import the scan first); records its inputs by
 * hash, its fit report and residual, who (NULL: $USER) and when. */
int library_import_session(struct library *lib, const char *session_path, const char *who,
			   int64_t *session_row, struct errbuf *eb);
/* Imports an exported model (glb, gltf, obj, ply, ...) made from session_row. */
int library_import_export(struct library *lib, const char *path, int64_t session_row,
			  int64_t *export_row, struct errbuf *eb);

/* Scans matching q, newest first: *out (malloc'd array, caller frees) and *n. */
int library_search(struct library *lib, const struct library_query *q,
		   struct library_scan **out, size_t *n, struct errbuf *eb);
int library_scan_get(struct library *lib, int64_t id, struct library_scan *s,
		     struct errbuf *eb);
/* Sessions of a scan / exports of a session, oldest first (caller frees
 * with library_sessions_free / free). */
int library_sessions(struct library *lib, int64_t scan, struct library_session **out,
		     size_t *n, struct errbuf *eb);
void library_sessions_free(struct library_session *s, size_t n);
int library_exports(struct library *lib, int64_t session, struct library_export **out,
		    size_t *n, struct errbuf *eb);

/* Erasure: removes the subject and all its scans, sessions and exports in
 * one transaction, then every store file no longer referenced, then scrubs
 * the database files (library_db.h). -ENOENT: no such subject. Free the
 * report with library_erasure_free. */
int library_delete_subject(struct library *lib, const char *code, struct library_erasure *rep,
			   struct errbuf *eb);
void library_erasure_free(struct library_erasure *rep);

/* Re-hashes every referenced file; calls problem() for each missing or
 * altered one ("missing" / "altered"). Returns the number of problems (>= 0)
 * or a negative error; *checked receives the number of files checked. */
int library_verify(struct library *lib,
		   void (*problem)(const char *hash, const char *what, const char *kind, void *ctx),
		   void *ctx, int *checked, struct errbuf *eb);
/* Removes store files nothing references that are older than min_age_s
 * (an import in progress has put its file but not committed yet). */
int library_gc(struct library *lib, int64_t min_age_s, int *removed, uint64_t *bytes,
	       struct errbuf *eb);
/* Copies the stored file with this hash to dest (atomically). */
int library_file_copy(struct library *lib, const char *hash, const char *dest,
		      struct errbuf *eb);

#endif
