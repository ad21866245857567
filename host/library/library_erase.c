/* library_erase.c - the scan library's erasure of a subject, the re-hash of
 * every referenced file (verify), the removal of unreferenced ones (gc),
 * and copying a stored file out. */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "host/library/library_priv.h"
#include "host/library/library_store.h"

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

		rc = lib_q_i64(lib, LIB_Q_SUBJ_ID, 1, p, &id, eb);
		if (rc == -ENOENT)
			errbuf_set(eb, -ENOENT, "no subject '%s' in the library (nothing deleted)", code);
		if (rc)
			goto err_tx;
	}
	{
		const char *p[1] = { lib_fmt_i64(idn, id) };

		if ((rc = lib_q(lib, Q_SUBJ_HASHES, 1, p, &hashes, eb)) < 0 ||
		    (rc = lib_q(lib, Q_SUBJ_COUNTS, 1, p, &cnt, eb)) < 0 ||
		    (rc = lib_q(lib, Q_SUBJ_COPIES, 1, p, &cp, eb)) < 0 ||
		    (rc = lib_q(lib, Q_SUBJ_DEL, 1, p, NULL, eb)) < 0)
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

		if ((rc = lib_q_i64(lib, Q_REFCOUNT, 1, p, &refs, eb)) < 0)
			goto err_tx;
		if (refs == 0)
			gone[ngone++] = (char *)p[0];
	}
	if ((rc = library_commit(lib, eb)) < 0)
		goto out;
	rep->scans = (int)lib_cell_i64(&cnt, 0, 0);
	rep->sessions = (int)lib_cell_i64(&cnt, 0, 1);
	rep->exports = (int)lib_cell_i64(&cnt, 0, 2);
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
	int rc = lib_q(lib, Q_REFERENCED, 0, NULL, &r, eb), bad = 0;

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
	int rc = lib_q(lib, Q_REFERENCED, 0, NULL, &r, eb);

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
	char src[4096], buf[1 << 16];
	struct atomic_file *af;
	FILE *in;
	size_t n;
	int rc = 0;

	store_path(lib->store, hash, src, sizeof(src));
	in = fopen(src, "rb");
	if (!in)
		return errbuf_set(eb, -errno, "stored file %s: %s", hash, strerror(errno));
	/* through a temporary file and a rename (common/atomic_file), so that
	 * nobody sees half a file, not even after a power cut */
	af = atomic_file_begin(dest, 0644);
	if (!af) {
		rc = errbuf_set(eb, -errno, "%s: cannot create a temporary file: %s", dest,
				strerror(errno));
		fclose(in);
		return rc;
	}
	while (rc == 0 && (n = fread(buf, 1, sizeof(buf), in)) > 0)
		rc = atomic_file_write(af, buf, n);
	if (rc == 0 && ferror(in))
		rc = -EIO;
	fclose(in);
	if (rc)
		atomic_file_abort(af);
	else
		rc = atomic_file_commit(af);
	if (rc)
		return errbuf_set(eb, rc, "%s: write failed: %s", dest, strerror(-rc));
	return 0;
}
