/* library_priv.h - what the scan library's files (host/library*.c) share:
 * the handle, and small helpers over the SQL seam. Not for other modules. */
#ifndef HOST_LIBRARY_PRIV_H
#define HOST_LIBRARY_PRIV_H

#include <stddef.h>
#include <stdint.h>

#include "host/library/library.h"
#include "host/library/library_db.h"

struct library {
	struct lib_db *db;
	char location[4096];	/* the SQLite path or the conninfo */
	char store[4096];	/* the content-addressed file directory */
	int in_tx;
};

#define NUM_MAX 32	/* a formatted integer or double parameter */

/* SELECT id FROM subjects WHERE code = $1 (one statement, one cache entry). */
extern const char LIB_Q_SUBJ_ID[];

/* Text parameters: the number in buf; NULL (SQL NULL) for a non-finite double. */
const char *lib_fmt_i64(char buf[NUM_MAX], int64_t v);
const char *lib_fmt_dbl(char buf[NUM_MAX], double v);
/* Cells as numbers (0 / NAN for SQL NULL) or copied into dst ("" for NULL). */
int64_t lib_cell_i64(const struct lib_rows *r, int row, int col);
double lib_cell_dbl(const struct lib_rows *r, int row, int col);
void lib_cell_copy(char *dst, size_t n, const struct lib_rows *r, int row, int col);
/* Runs a statement; lib_q_i64 reads one integer (-ENOENT: no row). */
int lib_q(struct library *lib, const char *sql, int n, const char *const *p,
	  struct lib_rows *rows, struct errbuf *eb);
int lib_q_i64(struct library *lib, const char *sql, int n, const char *const *p, int64_t *out,
	      struct errbuf *eb);
/* A whole text file of at most max bytes (malloc'd), or NULL with eb set. */
char *lib_read_text(const char *path, size_t max, struct errbuf *eb);
/* 1 if c is a valid subject code. */
int lib_valid_code(const char *c);
/* INSERT ... ON CONFLICT DO NOTHING RETURNING id: *row the new id, or the
 * existing one (found by find) with -EEXIST. */
int lib_insert_returning(struct library *lib, const char *ins, int n, const char **p,
			 const char *find, int nf, const char *const *pf, int64_t *row,
			 struct errbuf *eb);

#endif
