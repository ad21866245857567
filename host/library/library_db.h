/* library_db.h - the SQL seam under the scan library: one small statement
 * interface (host/library/library.c) with a SQLite and a PostgreSQL implementation.
 *
 * Private to host/library*.c. Every data statement is a prepared statement
 * with $1..$N parameters passed as text (NULL = SQL NULL); the SQL text is a
 * static string whose address keys the per-connection statement cache, so a
 * statement is prepared once per connection. Results are read in full into
 * a lib_rows (text cells; NULL for SQL NULL), which keeps the two backends'
 * row lifetimes out of the library's logic.
 */
#ifndef HOST_LIBRARY_DB_H
#define HOST_LIBRARY_DB_H

#include <stdint.h>

#include "common/errbuf.h"

struct lib_rows {
	int nrows, ncols;
	char **cell;		/* nrows * ncols; NULL = SQL NULL (owned) */
};

struct lib_db;

struct lib_db_ops {
	const char *name;	/* "sqlite", "postgresql" */
	void (*close)(struct lib_db *db);
	/* Runs a script of statements without parameters (schema migrations). */
	int (*exec)(struct lib_db *db, const char *script, struct errbuf *eb);
	/* Runs the prepared statement sql with n text parameters (those past
	 * the highest $N it uses are ignored); rows (may be
	 * NULL when none are wanted) receives the result. 0, -EEXIST for a
	 * unique or foreign-key violation, -EBUSY when locked, -EIO otherwise. */
	int (*query)(struct lib_db *db, const char *sql, int n, const char *const *params,
		     struct lib_rows *rows, struct errbuf *eb);
	int (*begin)(struct lib_db *db, struct errbuf *eb);	/* a write transaction */
	int (*commit)(struct lib_db *db, struct errbuf *eb);
	int (*rollback)(struct lib_db *db);
	/* 1 if the table exists, 0 if not, < 0 on error (a damaged file). */
	int (*has_table)(struct lib_db *db, const char *name, struct errbuf *eb);
	/* Serialises migrations between processes (inside a transaction). */
	int (*lock_schema)(struct lib_db *db, struct errbuf *eb);
	/* After an erasure: make deleted rows unrecoverable from the database
	 * files as far as the backend allows; describes what it did in note. */
	int (*scrub)(struct lib_db *db, char *note, size_t notesz, struct errbuf *eb);
	/* The schema scripts: scripts[v - 1] takes version v - 1 to v. */
	const char *const *scripts;
	int nscripts;
};

struct lib_db {
	const struct lib_db_ops *ops;
};

/* Backends. where: a file path / a connection string ("" = the PG* environment). */
struct lib_db *lib_sqlite_open(const char *path, struct errbuf *eb);
struct lib_db *lib_pg_open(const char *conninfo, struct errbuf *eb);

void lib_rows_free(struct lib_rows *r);
static inline const char *lib_cell(const struct lib_rows *r, int row, int col)
{
	return r->cell[row * r->ncols + col];
}
/* Fills r with nrows x ncols empty cells (used by the backends). */
int lib_rows_init(struct lib_rows *r, int nrows, int ncols);

#endif
