/* library_search.c - the scan library's queries: scans by subject, station,
 * time range and fit quality, one scan, its sessions and their exports. */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/library/library_priv.h"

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
static const char Q_SESS_LIST[] =
	"SELECT id, scan, hash, rms_px, who, created, inputs, report FROM sessions"
	" WHERE scan = CAST($1 AS BIGINT) ORDER BY id";
static const char Q_EXP_LIST[] =
	"SELECT id, session, format, hash, bytes, created FROM exports"
	" WHERE session = CAST($1 AS BIGINT) ORDER BY id";

/* ---- queries ------------------------------------------------------------ */

static int search(struct library *lib, const struct library_query *qr, int64_t id,
		  struct library_scan **out, size_t *n, struct errbuf *eb)
{
	char a[NUM_MAX], b[NUM_MAX], c[NUM_MAX], d[NUM_MAX], e[NUM_MAX], f[NUM_MAX], g[NUM_MAX];
	const char *p[9] = {
		qr->subject, qr->station, qr->from ? lib_fmt_i64(a, qr->from) : NULL,
		qr->to ? lib_fmt_i64(b, qr->to) : NULL, qr->max_rms_px > 0 ? lib_fmt_dbl(c, qr->max_rms_px) : NULL,
		id ? lib_fmt_i64(d, id) : NULL, lib_fmt_i64(e, qr->limit > 0 ? qr->limit : INT64_MAX),
		lib_fmt_i64(f, qr->from ? qr->from : INT64_MIN), lib_fmt_i64(g, qr->to ? qr->to : INT64_MAX)
	};
	const char *sql = id ? Q_SEARCH_ID : qr->subject ? Q_SEARCH_SUBJECT : qr->station ?
		Q_SEARCH_STATION : qr->from || qr->to ? Q_SEARCH_TIME : Q_SEARCH_ALL;
	struct lib_rows r;
	struct library_scan *s;
	int rc = lib_q(lib, sql, 9, p, &r, eb);

	if (rc)
		return rc;
	s = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*s));
	if (!s) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		s[i].id = lib_cell_i64(&r, i, 0);
		lib_cell_copy(s[i].subject, sizeof(s[i].subject), &r, i, 1);
		lib_cell_copy(s[i].station, sizeof(s[i].station), &r, i, 2);
		lib_cell_copy(s[i].fingerprint, sizeof(s[i].fingerprint), &r, i, 3);
		lib_cell_copy(s[i].scan_id, sizeof(s[i].scan_id), &r, i, 4);
		s[i].time_unix = lib_cell_i64(&r, i, 5);
		s[i].calibration_version = (uint32_t)lib_cell_i64(&r, i, 6);
		lib_cell_copy(s[i].texture_hash, sizeof(s[i].texture_hash), &r, i, 7);
		s[i].texture_bytes = (uint64_t)lib_cell_i64(&r, i, 8);
		s[i].imported = lib_cell_i64(&r, i, 9);
		s[i].nsessions = (int)lib_cell_i64(&r, i, 10);
		s[i].best_rms_px = lib_cell_dbl(&r, i, 11);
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
	const char *p[1] = { lib_fmt_i64(a, scan) };
	struct library_session *s;
	struct lib_rows r;
	int rc = lib_q(lib, Q_SESS_LIST, 1, p, &r, eb);

	if (rc)
		return rc;
	s = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*s));
	if (!s) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		s[i].id = lib_cell_i64(&r, i, 0);
		s[i].scan = lib_cell_i64(&r, i, 1);
		lib_cell_copy(s[i].hash, sizeof(s[i].hash), &r, i, 2);
		s[i].rms_px = lib_cell_dbl(&r, i, 3);
		lib_cell_copy(s[i].who, sizeof(s[i].who), &r, i, 4);
		s[i].created = lib_cell_i64(&r, i, 5);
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
	const char *p[1] = { lib_fmt_i64(a, session) };
	struct library_export *x;
	struct lib_rows r;
	int rc = lib_q(lib, Q_EXP_LIST, 1, p, &r, eb);

	if (rc)
		return rc;
	x = calloc(r.nrows ? (size_t)r.nrows : 1, sizeof(*x));
	if (!x) {
		lib_rows_free(&r);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	for (int i = 0; i < r.nrows; i++) {
		x[i].id = lib_cell_i64(&r, i, 0);
		x[i].session = lib_cell_i64(&r, i, 1);
		lib_cell_copy(x[i].format, sizeof(x[i].format), &r, i, 2);
		lib_cell_copy(x[i].hash, sizeof(x[i].hash), &r, i, 3);
		x[i].bytes = (uint64_t)lib_cell_i64(&r, i, 4);
		x[i].created = lib_cell_i64(&r, i, 5);
	}
	*out = x;
	*n = (size_t)r.nrows;
	lib_rows_free(&r);
	return 0;
}
