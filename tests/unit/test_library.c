/* test_library.c - the scan library's conformance suite: the same cases run
 * against SQLite (a temporary directory) and a real PostgreSQL server that
 * the suite starts on a Unix socket (tests/support/pg_cluster.sh) and stops;
 * without the server binaries the PostgreSQL cases are reported skipped. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>
#include <libpq-fe.h>

#include "common/scanmeta.h"
#include "common/sha256.h"
#include "host/library/library.h"
#include "host/library/library_db.h"
#include "host/library/library_store.h"

#define PG_SCRIPT "tests/support/pg_cluster.sh"
#define MARKER    "ERASEMARKER7731"	/* a string only the erased subject's rows hold */

static char pg_dir[256];		/* the cluster's directory ("" = none) */
static char pg_base[512];		/* conninfo without dbname */
static char pg_skip[700];		/* why the PostgreSQL cases skip */
static int pg_ndb;

struct fx {
	int pg;
	char dir[256];		/* temporary directory of this case */
	char where[768];	/* library_open's location */
	char store[300];
};

/* ---- fixtures ----------------------------------------------------------- */

static void rm_rf(const char *d)
{
	char cmd[512];

	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", d);
	if (system(cmd) != 0)
		fprintf(stderr, "could not remove %s\n", d);
}

static char pg_script[600];

/* The script in the current directory or above the test program
 * (build/tests/, build/san/tests/). */
static int find_script(void)
{
	char exe[512];
	ssize_t n;

	if (access(PG_SCRIPT, X_OK) == 0) {
		snprintf(pg_script, sizeof(pg_script), "%s", PG_SCRIPT);
		return 0;
	}
	n = readlink("/proc/self/exe", exe, sizeof(exe) - 1);
	if (n <= 0)
		return -1;
	exe[n] = '\0';
	for (int up = 0; up < 5; up++) {
		char *sl = strrchr(exe, '/');

		if (!sl)
			break;
		*sl = '\0';
		snprintf(pg_script, sizeof(pg_script), "%s/%s", exe, PG_SCRIPT);
		if (access(pg_script, X_OK) == 0)
			return 0;
	}
	return -1;
}

static int pg_start(void)
{
	char cmd[1200], line[512] = "";
	FILE *p;
	int st;

	if (find_script() < 0) {
		snprintf(pg_skip, sizeof(pg_skip), "%s not found here or above the test program",
			 PG_SCRIPT);
		return 0;
	}
	snprintf(pg_dir, sizeof(pg_dir), "/tmp/test_library_pg.%d", (int)getpid());
	snprintf(cmd, sizeof(cmd), "%s start %s", pg_script, pg_dir);
	p = popen(cmd, "r");
	if (!p || !fgets(line, sizeof(line), p)) {
		snprintf(pg_skip, sizeof(pg_skip), "%s start printed nothing", pg_script);
		if (p)
			pclose(p);
		pg_dir[0] = '\0';
		return 0;
	}
	st = pclose(p);
	line[strcspn(line, "\n")] = '\0';
	if (st != 0) {
		snprintf(pg_skip, sizeof(pg_skip), "%s", !strncmp(line, "SKIP: ", 6) ? line + 6 : line);
		pg_dir[0] = '\0';
		return 0;
	}
	/* drop "dbname=postgres": each case makes its own database */
	snprintf(pg_base, sizeof(pg_base), "host=%s port=5432 user=postgres", pg_dir);
	printf("PostgreSQL test server: %s\n", line);
	return 0;
}

static int group_setup(void **state)
{
	(void)state;
	return pg_start();
}

static int group_teardown(void **state)
{
	char cmd[1200];

	(void)state;
	if (pg_dir[0]) {
		snprintf(cmd, sizeof(cmd), "%s stop %s", pg_script, pg_dir);
		if (system(cmd) != 0)
			fprintf(stderr, "stopping the test server failed\n");
	}
	return 0;
}

static struct fx *fx_new(int pg)
{
	struct fx *f = calloc(1, sizeof(*f));

	assert_non_null(f);
	f->pg = pg;
	snprintf(f->dir, sizeof(f->dir), "/tmp/test_library.XXXXXX");
	assert_non_null(mkdtemp(f->dir));
	snprintf(f->store, sizeof(f->store), "%s/files", f->dir);
	if (!pg) {
		snprintf(f->where, sizeof(f->where), "%s/%s", f->dir, LIBRARY_DB_NAME);
	} else {
		char ci[600], sql[64];
		PGconn *c;
		PGresult *r;

		snprintf(ci, sizeof(ci), "%s dbname=postgres", pg_base);
		c = PQconnectdb(ci);
		assert_int_equal(PQstatus(c), CONNECTION_OK);
		snprintf(sql, sizeof(sql), "CREATE DATABASE lt%d", ++pg_ndb);
		r = PQexec(c, sql);
		assert_int_equal(PQresultStatus(r), PGRES_COMMAND_OK);
		PQclear(r);
		PQfinish(c);
		snprintf(f->where, sizeof(f->where), "pg:%s dbname=lt%d", pg_base, pg_ndb);
	}
	return f;
}

static int setup_sqlite(void **state)
{
	*state = fx_new(0);
	return 0;
}

static int setup_pg(void **state)
{
	*state = pg_dir[0] ? fx_new(1) : NULL;
	return 0;
}

static int teardown(void **state)
{
	struct fx *f = *state;

	if (f) {
		rm_rf(f->dir);
		free(f);
	}
	return 0;
}

/* Skips a PostgreSQL case without a server, naming the cause. */
static struct fx *need(void **state)
{
	if (!*state) {
		printf("SKIP: PostgreSQL: %s\n", pg_skip);
		skip();
	}
	return *state;
}

static struct library *open_lib(struct fx *f)
{
	struct errbuf eb = { "" };
	struct library *lib = library_open(f->where, f->store, &eb);

	if (!lib)
		fail_msg("library_open(%s): %s", f->where, eb.msg);
	return lib;
}

/* A synthetic scan: a 16x8 PPM texture (bytes from seed) and its metadata
 * (texture_sha256 computed here over the file's bytes). Writes
 * DIR/NAME.ppm and DIR/NAME.json; returns the texture's hex hash. */
static void make_scan(const char *dir, const char *name, const char *scan_id, const char *board,
		      int64_t t, unsigned seed, int bad_hash, char hex[SHA256_HEX])
{
	static const char hdr[] = "P6\n16 8\n255\n";
	uint8_t buf[sizeof(hdr) - 1 + 16 * 8 * 3], d[SHA256_BYTES];
	struct scan_meta m = { 0 };
	char path[512], *json;
	FILE *fp;

	memcpy(buf, hdr, sizeof(hdr) - 1);
	for (size_t i = sizeof(hdr) - 1; i < sizeof(buf); i++)
		buf[i] = (uint8_t)((i * 2654435761u + seed * 40503u) >> 7);
	snprintf(path, sizeof(path), "%s/%s.ppm", dir, name);
	fp = fopen(path, "wb");
	assert_non_null(fp);
	assert_int_equal(fwrite(buf, 1, sizeof(buf), fp), sizeof(buf));
	fclose(fp);
	sha256_buffer(buf, sizeof(buf), d);
	sha256_to_hex(d, hex);
	m.format = SCANMETA_FORMAT;
	snprintf(m.id, sizeof(m.id), "%s", scan_id);
	m.time_unix = t;
	m.range_deg = 360;
	m.columns = 16;
	m.rows = 8;
	m.columns_per_rev = 16;
	m.deg_per_column = 22.5;
	m.row0_height_mm = 1300;
	m.mm_per_row = 1;
	snprintf(m.camera.device, sizeof(m.camera.device), "/dev/video0");
	snprintf(m.camera.pixel_format, sizeof(m.camera.pixel_format), "RGB3");
	m.camera.frame_width = 640;
	m.camera.frame_height = 8;
	m.camera.slit_width = 1;
	m.camera.exposure_us = 1000;
	m.camera.focal_mm = 4;
	m.camera.pixel_pitch_um = 3;
	m.camera.height_mm = 1200;
	m.camera.radius_mm = 500;
	m.motor.steps_per_rev = 3200;
	m.motor.max_speed_dps = 30;
	m.motor.accel_dps2 = 60;
	m.calibration_version = 2;
	snprintf(m.firmware_version, sizeof(m.firmware_version), "0.1.0");
	snprintf(m.board_id, sizeof(m.board_id), "%s", board);
	snprintf(m.texture_file, sizeof(m.texture_file), "%s.ppm", name);
	m.texture_bytes = sizeof(buf);
	snprintf(m.texture_sha256, sizeof(m.texture_sha256), "%s", hex);
	if (bad_hash)
		m.texture_sha256[0] = m.texture_sha256[0] == '0' ? '1' : '0';
	assert_int_equal(scanmeta_to_json(&m, &json), 0);
	snprintf(path, sizeof(path), "%s/%s.json", dir, name);
	fp = fopen(path, "w");
	assert_non_null(fp);
	fputs(json, fp);
	fclose(fp);
	free(json);
}

static int64_t import(struct library *lib, struct fx *f, const char *name, const char *subject)
{
	struct errbuf eb = { "" };
	char tex[512];
	int64_t row = 0;
	int rc;

	snprintf(tex, sizeof(tex), "%s/%s.ppm", f->dir, name);
	rc = library_import_scan(lib, tex, NULL, subject, "fp:test", &row, &eb);
	if (rc)
		fail_msg("import %s: %d %s", name, rc, eb.msg);
	return row;
}

/* A session file fitted to DIR/NAME.ppm with the given overall residual. */
static void make_session(struct fx *f, const char *name, const char *tex, double rms)
{
	char path[512];
	FILE *fp;

	snprintf(path, sizeof(path), "%s/%s", f->dir, name);
	fp = fopen(path, "w");
	assert_non_null(fp);
	fprintf(fp, "{\"format\": \"scanfit-session\", \"version\": 1, \"model\": \"\","
		" \"texture\": \"%s/%s.ppm\", \"meta\": \"%s/%s.json\", \"state\": {},"
		" \"result\": {\"method\": \"test\", \"metric\": true, \"nmapped\": 3,"
		" \"residuals\": [{\"name\": \"mouth\", \"n\": 4, \"rms_px_before\": 9,"
		" \"rms_px_after\": %.3f, \"max_px_after\": 3}, {\"name\": \"overall\", \"n\": 9,"
		" \"rms_px_before\": 8, \"rms_px_after\": %.3f, \"max_px_after\": 4}],"
		" \"nverts\": 3, \"ntris\": 1, \"pos\": [0, 0, 0, 1, 0, 0, 0, 1, 0]}}\n",
		f->dir, tex, f->dir, tex, rms + 1, rms);
	fclose(fp);
}

static int count_files(const char *h, uint64_t b, int64_t a, void *ctx)
{
	(void)h;
	(void)b;
	(void)a;
	(*(int *)ctx)++;
	return 0;
}

static int store_count(struct fx *f)
{
	int n = 0;

	assert_int_equal(store_walk(f->store, count_files, &n, NULL), 0);
	return n;
}

static const char *bk(struct fx *f)
{
	return f->pg ? "postgresql" : "sqlite";
}

/* ---- the conformance cases ---------------------------------------------- */

static void case_open_migrate(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);

	assert_string_equal(library_backend(lib), bk(f));
	assert_int_equal(library_schema_version(lib, &eb), LIBRARY_SCHEMA_VERSION);
	library_close(lib);
	lib = open_lib(f);	/* reopening an up-to-date library changes nothing */
	assert_int_equal(library_schema_version(lib, &eb), LIBRARY_SCHEMA_VERSION);
	library_close(lib);
	printf("checked [%s]: a new library is created at schema version %d and reopens\n", bk(f),
	       LIBRARY_SCHEMA_VERSION);
}

/* Builds a version-1 library through the SQL seam, as an old scanfit left it. */
static struct lib_db *raw_db(struct fx *f)
{
	struct errbuf eb = { "" };
	struct lib_db *db = f->pg ? lib_pg_open(f->where + 3, &eb) : lib_sqlite_open(f->where, &eb);

	if (!db)
		fail_msg("raw open: %s", eb.msg);
	return db;
}

static void case_migrate_from_v1(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct lib_db *db = raw_db(f);
	const char *one[1] = { "1" };
	struct library *lib;
	char hex[SHA256_HEX];
	struct library_scan *v;
	size_t n;

	assert_int_equal(db->ops->exec(db, db->ops->scripts[0], &eb), 0);
	assert_int_equal(db->ops->query(db, "INSERT INTO library_info(key, value) VALUES"
					" ('schema_version', $1)", 1, one, NULL, &eb), 0);
	db->ops->close(db);
	lib = open_lib(f);
	assert_int_equal(library_schema_version(lib, &eb), LIBRARY_SCHEMA_VERSION);
	make_scan(f->dir, "a", "S-1", "st1", 1000, 1, 0, hex);
	import(lib, f, "a", "subj-1");
	assert_int_equal(library_search(lib, &(struct library_query){ .subject = "subj-1" }, &v, &n,
					&eb), 0);
	assert_int_equal(n, 1);
	free(v);
	library_close(lib);
	/* the v2 and v3 indexes exist now: creating them again fails */
	db = raw_db(f);
	assert_true(db->ops->exec(db, "CREATE INDEX scans_subject ON scans(subject)", &eb) < 0);
	assert_true(db->ops->exec(db, "CREATE INDEX scans_station_time ON scans(station, time_unix)",
				  &eb) < 0);
	db->ops->close(db);
	printf("checked [%s]: a version-1 library migrates to %d (the indexes of 2 and 3 made), "
	       "then imports and searches\n", bk(f), LIBRARY_SCHEMA_VERSION);
}

static void case_newer_schema_refused(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	const char *v99[1] = { "99" };
	struct lib_db *db;

	library_close(lib);
	db = raw_db(f);
	assert_int_equal(db->ops->query(db, "UPDATE library_info SET value = $1 WHERE key ="
					" 'schema_version'", 1, v99, NULL, &eb), 0);
	db->ops->close(db);
	lib = library_open(f->where, f->store, &eb);
	assert_null(lib);
	assert_int_equal(errno, EPROTO);
	assert_non_null(strstr(eb.msg, "newer"));
	assert_non_null(strstr(eb.msg, "99"));
	db = raw_db(f);
	{
		struct lib_rows r;

		assert_int_equal(db->ops->query(db, "SELECT value FROM library_info WHERE key ="
						" 'schema_version'", 0, NULL, &r, &eb), 0);
		assert_string_equal(lib_cell(&r, 0, 0), "99");
		lib_rows_free(&r);
	}
	db->ops->close(db);
	printf("checked [%s]: schema 99 refused (\"%s\"), version left at 99\n", bk(f), eb.msg);
}

static void case_import_search(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	char h1[SHA256_HEX], h2[SHA256_HEX], h3[SHA256_HEX], p[512];
	struct library_scan *v, one;
	int64_t r1, r2, r3;
	size_t n;

	make_scan(f->dir, "a", "S-1", "st1", 1000, 1, 0, h1);
	make_scan(f->dir, "b", "S-2", "st1", 2000, 2, 0, h2);
	make_scan(f->dir, "c", "S-1", "st2", 3000, 3, 0, h3);	/* same scan id, other station */
	r1 = import(lib, f, "a", "subj-1");
	r2 = import(lib, f, "b", "subj-2");
	r3 = import(lib, f, "c", "subj-1");
	assert_true(r1 > 0 && r2 > 0 && r3 > 0 && r1 != r2 && r2 != r3);
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	assert_int_equal(n, 3);
	assert_int_equal(v[0].id, r3);	/* newest first */
	assert_int_equal(v[2].id, r1);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ .subject = "subj-1" }, &v, &n,
					&eb), 0);
	assert_int_equal(n, 2);
	assert_int_equal(v[0].id, r3);
	assert_int_equal(v[1].id, r1);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ .station = "st1" }, &v, &n,
					&eb), 0);
	assert_int_equal(n, 2);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ .from = 1500, .to = 2500 }, &v,
					&n, &eb), 0);
	assert_int_equal(n, 1);
	assert_int_equal(v[0].id, r2);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ .limit = 1 }, &v, &n, &eb), 0);
	assert_int_equal(n, 1);
	free(v);
	assert_int_equal(library_scan_get(lib, r1, &one, &eb), 0);
	assert_string_equal(one.subject, "subj-1");
	assert_string_equal(one.station, "st1");
	assert_string_equal(one.scan_id, "S-1");
	assert_string_equal(one.fingerprint, "fp:test");
	assert_string_equal(one.texture_hash, h1);
	assert_int_equal(one.time_unix, 1000);
	assert_int_equal(one.calibration_version, 2);
	assert_int_equal(one.nsessions, 0);
	assert_true(isnan(one.best_rms_px));
	assert_int_equal(library_scan_get(lib, r3 + 100, &one, &eb), -ENOENT);
	{	/* the site's optional subject fields */
		char *fields = NULL;
		int64_t sid;

		assert_int_equal(library_subject_fields(lib, "subj-1", &fields, &eb), 0);
		assert_string_equal(fields, "{}");
		free(fields);
		assert_int_equal(library_subject_ensure(lib, "subj-1", "{\"age_band\": \"30-39\"}", &sid,
							&eb), 0);
		assert_int_equal(library_subject_fields(lib, "subj-1", &fields, &eb), 0);
		assert_string_equal(fields, "{\"age_band\": \"30-39\"}");
		free(fields);
		assert_int_equal(library_subject_ensure(lib, "subj-1", "[1]", &sid, &eb), -EINVAL);
		assert_int_equal(library_subject_fields(lib, "nobody", &fields, &eb), -ENOENT);
	}
	/* the stored texture is named by the hash of its content */
	store_path(f->store, h1, p, sizeof(p));
	{
		uint8_t d[SHA256_BYTES];
		char got[SHA256_HEX];

		assert_int_equal(sha256_file(p, UINT64_MAX, d), 0);
		sha256_to_hex(d, got);
		assert_string_equal(got, h1);
	}
	assert_int_equal(store_count(f), 3);
	library_close(lib);
	printf("checked [%s]: 3 scans imported; search by subject (2), station (2), date range (1), "
	       "limit (1), newest first; fields round-trip; stored file named by its SHA-256\n", bk(f));
}

static void case_bad_input(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	char h[SHA256_HEX], tex[512];
	struct library_scan *v;
	int64_t row = 0;
	size_t n;

	make_scan(f->dir, "bad", "S-9", "st1", 1000, 9, 1, h);
	snprintf(tex, sizeof(tex), "%s/bad.ppm", f->dir);
	assert_int_equal(library_import_scan(lib, tex, NULL, "subj-1", NULL, &row, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "does not match"));
	printf("checked [%s]: mismatched texture hash refused: %s\n", bk(f), eb.msg);
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	assert_int_equal(n, 0);
	free(v);
	assert_int_equal(store_count(f), 0);
	/* a bad subject code, a missing metadata file */
	make_scan(f->dir, "ok", "S-1", "st1", 1000, 1, 0, h);
	snprintf(tex, sizeof(tex), "%s/ok.ppm", f->dir);
	assert_int_equal(library_import_scan(lib, tex, NULL, "John Smith", NULL, &row, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "subject code"));
	assert_int_equal(library_import_scan(lib, tex, "/nonexistent.json", "s1", NULL, &row, &eb),
			 -ENOENT);
	/* the same scan twice: one row */
	import(lib, f, "ok", "s1");
	assert_int_equal(library_import_scan(lib, tex, NULL, "s1", NULL, &row, &eb), -EEXIST);
	assert_true(row > 0);
	assert_non_null(strstr(eb.msg, "already"));
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	assert_int_equal(n, 1);
	assert_int_equal(v[0].id, row);
	free(v);
	library_close(lib);
	printf("checked [%s]: bad subject code, missing metadata refused; a second import of a scan "
	       "is -EEXIST with the first row's id, one row kept; nothing stored for refused input\n",
	       bk(f));
}

static void case_sessions_exports(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	char h[SHA256_HEX], h2[SHA256_HEX], path[512];
	struct library_session *ss;
	struct library_export *xs;
	struct library_scan *v;
	int64_t scan, sess = 0, sess2 = 0, ex = 0;
	size_t n;
	FILE *fp;

	make_scan(f->dir, "a", "S-1", "st1", 1000, 1, 0, h);
	make_scan(f->dir, "b", "S-2", "st1", 1100, 2, 0, h2);
	scan = import(lib, f, "a", "subj-1");
	import(lib, f, "b", "subj-1");
	make_session(f, "a.session.json", "a", 1.25);
	snprintf(path, sizeof(path), "%s/a.session.json", f->dir);
	assert_int_equal(library_import_session(lib, path, "tester", &sess, &eb), 0);
	assert_int_equal(library_import_session(lib, path, "tester", &sess2, &eb), -EEXIST);
	assert_int_equal(sess2, sess);
	assert_int_equal(library_sessions(lib, scan, &ss, &n, &eb), 0);
	assert_int_equal(n, 1);
	assert_int_equal(ss[0].id, sess);
	assert_true(fabs(ss[0].rms_px - 1.25) < 1e-12);
	assert_string_equal(ss[0].who, "tester");
	assert_non_null(strstr(ss[0].inputs, h));		/* the texture by hash */
	assert_non_null(strstr(ss[0].report, "\"overall\""));
	assert_null(strstr(ss[0].report, "\"pos\""));		/* no mesh arrays */
	library_sessions_free(ss, n);
	/* fit quality: only scan a has a fit of rms <= 2 */
	assert_int_equal(library_search(lib, &(struct library_query){ .max_rms_px = 2 }, &v, &n, &eb), 0);
	assert_int_equal(n, 1);
	assert_int_equal(v[0].id, scan);
	assert_int_equal(v[0].nsessions, 1);
	assert_true(fabs(v[0].best_rms_px - 1.25) < 1e-12);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ .max_rms_px = 1 }, &v, &n, &eb), 0);
	assert_int_equal(n, 0);
	free(v);
	/* an export of that session */
	snprintf(path, sizeof(path), "%s/head.glb", f->dir);
	fp = fopen(path, "w");
	assert_non_null(fp);
	fputs("glTF-binary-test-content", fp);
	fclose(fp);
	assert_int_equal(library_import_export(lib, path, sess, &ex, &eb), 0);
	assert_int_equal(library_exports(lib, sess, &xs, &n, &eb), 0);
	assert_int_equal(n, 1);
	assert_int_equal(xs[0].id, ex);
	assert_string_equal(xs[0].format, "glb");
	assert_int_equal(xs[0].bytes, strlen("glTF-binary-test-content"));
	free(xs);
	assert_int_equal(library_import_export(lib, path, sess + 99, &ex, &eb), -ENOENT);
	/* a session whose texture is not in the library */
	make_scan(f->dir, "z", "S-3", "st1", 1200, 7, 0, h);
	make_session(f, "z.session.json", "z", 1);
	snprintf(path, sizeof(path), "%s/z.session.json", f->dir);
	assert_int_equal(library_import_session(lib, path, NULL, &sess2, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, "import the scan first"));
	library_close(lib);
	printf("checked [%s]: session recorded with inputs by hash, report without mesh, rms 1.25, "
	       "who; search by fit quality (<= 2: 1 scan, <= 1: none); export glb recorded; unknown "
	       "session / texture refused\n", bk(f));
}

/* 1 if the marker occurs in the file's bytes. */
static int file_has(const char *path, const char *marker)
{
	FILE *fp = fopen(path, "rb");
	size_t ml = strlen(marker), n, cap = 1 << 20, len = 0;
	char *buf;
	int found = 0;

	if (!fp)
		return 0;
	buf = malloc(cap);
	assert_non_null(buf);
	while ((n = fread(buf + len, 1, cap - len, fp)) > 0) {
		len += n;
		if (len == cap) {
			cap *= 2;
			buf = realloc(buf, cap);
			assert_non_null(buf);
		}
	}
	fclose(fp);
	for (size_t i = 0; i + ml <= len && !found; i++)
		found = !memcmp(buf + i, marker, ml);
	free(buf);
	return found;
}

static int db_files_have(struct fx *f, const char *marker)
{
	char p[sizeof(f->where) + 8];

	snprintf(p, sizeof(p), "%s-wal", f->where);
	return file_has(f->where, marker) + file_has(p, marker);
}

static void case_erasure(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	char ha[SHA256_HEX], hb[SHA256_HEX], hk[SHA256_HEX], path[512], sp[512];
	struct library_erasure rep;
	struct library_scan *v;
	int64_t sess = 0, ex = 0;
	int checked = 0;
	size_t n;
	FILE *fp;

	make_scan(f->dir, "a", MARKER "-S1", "st1", 1000, 1, 0, ha);
	make_scan(f->dir, "b", MARKER "-S2", "st2", 1100, 2, 0, hb);
	make_scan(f->dir, "k", "KEEP-S3", "st1", 1200, 3, 0, hk);
	import(lib, f, "a", MARKER);
	import(lib, f, "b", MARKER);
	{
		int64_t sid;

		assert_int_equal(library_subject_ensure(lib, MARKER, "{\"note\": \"" MARKER "-field\"}",
							&sid, &eb), 0);
	}
	import(lib, f, "k", "keeper");
	make_session(f, "a.session.json", "a", 1.5);
	snprintf(path, sizeof(path), "%s/a.session.json", f->dir);
	assert_int_equal(library_import_session(lib, path, NULL, &sess, &eb), 0);
	snprintf(path, sizeof(path), "%s/a.obj", f->dir);
	fp = fopen(path, "w");
	assert_non_null(fp);
	fputs("# " MARKER " export\nv 0 0 0\n", fp);
	fclose(fp);
	assert_int_equal(library_import_export(lib, path, sess, &ex, &eb), 0);
	assert_int_equal(store_count(f), 5);
	if (!f->pg) /* the negative control: before the erasure the marker is in the files */
		assert_true(db_files_have(f, MARKER) > 0);
	assert_int_equal(library_delete_subject(lib, MARKER, &rep, &eb), 0);
	assert_int_equal(rep.scans, 2);
	assert_int_equal(rep.sessions, 1);
	assert_int_equal(rep.exports, 1);
	assert_int_equal(rep.files_removed, 4);
	assert_int_equal(rep.nstation_copies, 2);
	assert_string_equal(rep.station_copies[0], "st1 " MARKER "-S1");
	assert_string_equal(rep.station_copies[1], "st2 " MARKER "-S2");
	printf("erasure [%s]: %d scans, %d sessions, %d exports, %d files (%llu bytes); %s\n", bk(f),
	       rep.scans, rep.sessions, rep.exports, rep.files_removed,
	       (unsigned long long)rep.bytes_removed, rep.scrub);
	library_erasure_free(&rep);
	store_path(f->store, ha, sp, sizeof(sp));
	assert_int_not_equal(access(sp, F_OK), 0);
	store_path(f->store, hk, sp, sizeof(sp));
	assert_int_equal(access(sp, F_OK), 0);
	assert_int_equal(store_count(f), 1);
	assert_int_equal(library_search(lib, &(struct library_query){ .subject = MARKER }, &v, &n,
					&eb), 0);
	assert_int_equal(n, 0);
	free(v);
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	assert_int_equal(n, 1);
	assert_string_equal(v[0].subject, "keeper");
	free(v);
	assert_int_equal(library_verify(lib, NULL, NULL, &checked, &eb), 0);
	assert_int_equal(checked, 1);
	if (!f->pg) {	/* while the library is still open: closing checkpoints anyway */
		char wal[sizeof(f->where) + 8];
		struct stat st;

		assert_int_equal(db_files_have(f, MARKER), 0);
		snprintf(wal, sizeof(wal), "%s-wal", f->where);
		assert_int_equal(stat(wal, &st), 0);
		printf("checked [sqlite]: marker \"%s\" in %s and its WAL before the erasure, in "
		       "neither after, library still open (WAL %lld bytes)\n", MARKER, f->where,
		       (long long)st.st_size);
	}
	assert_int_equal(library_delete_subject(lib, MARKER, &rep, &eb), -ENOENT);
	library_erasure_free(&rep);
	library_close(lib);
	printf("checked [%s]: subject erased in one transaction: its rows and 4 files gone, its 2 "
	       "station copies listed, the other subject's scan and file intact, verify clean\n",
	       bk(f));
}

static void verify_cb(const char *hash, const char *what, const char *kind, void *ctx)
{
	char *out = ctx;

	snprintf(out + strlen(out), 512 - strlen(out), "%.8s:%s:%s ", hash, what, kind);
}

static void case_verify_gc(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	char h1[SHA256_HEX], h2[SHA256_HEX], h3[SHA256_HEX], orphan[SHA256_HEX], p[512],
		probs[512] = "", want[512];
	uint64_t bytes = 0, ob;
	int checked = 0, removed = -1;
	FILE *fp;

	make_scan(f->dir, "a", "S-1", "st1", 1000, 1, 0, h1);
	make_scan(f->dir, "b", "S-2", "st1", 1100, 2, 0, h2);
	make_scan(f->dir, "c", "S-3", "st1", 1200, 3, 0, h3);
	import(lib, f, "a", "s1");
	import(lib, f, "b", "s1");
	import(lib, f, "c", "s1");
	assert_int_equal(library_verify(lib, verify_cb, probs, &checked, &eb), 0);
	assert_int_equal(checked, 3);
	/* alter one stored file, remove another */
	store_path(f->store, h1, p, sizeof(p));
	fp = fopen(p, "r+b");
	assert_non_null(fp);
	fseek(fp, 20, SEEK_SET);
	fputc('X' ^ fgetc(fp), fp);
	fclose(fp);
	store_path(f->store, h2, p, sizeof(p));
	assert_int_equal(unlink(p), 0);
	assert_int_equal(library_verify(lib, verify_cb, probs, &checked, &eb), 2);
	snprintf(want, sizeof(want), "%.8s:altered:texture", h1);
	assert_non_null(strstr(probs, want));
	snprintf(want, sizeof(want), "%.8s:missing:texture", h2);
	assert_non_null(strstr(probs, want));
	printf("checked [%s]: verify names the altered and the missing file: %s\n", bk(f), probs);
	/* an orphan (as a crash between store and commit leaves) */
	snprintf(p, sizeof(p), "%s/orphan.bin", f->dir);
	fp = fopen(p, "w");
	assert_non_null(fp);
	fputs("nothing references me", fp);
	fclose(fp);
	assert_int_equal(store_put(f->store, p, NULL, orphan, &ob, &eb), 0);
	assert_int_equal(store_count(f), 3);
	assert_int_equal(library_gc(lib, 3600, &removed, &bytes, &eb), 0);
	assert_int_equal(removed, 0);	/* too young: could be an import in progress */
	assert_int_equal(library_gc(lib, 0, &removed, &bytes, &eb), 0);
	assert_int_equal(removed, 1);
	assert_int_equal(bytes, strlen("nothing references me"));
	store_path(f->store, orphan, p, sizeof(p));
	assert_int_not_equal(access(p, F_OK), 0);
	store_path(f->store, h3, p, sizeof(p));
	assert_int_equal(access(p, F_OK), 0);
	library_close(lib);
	printf("checked [%s]: gc keeps a young orphan, then removes it (%llu bytes) and only it\n",
	       bk(f), (unsigned long long)bytes);
}


/* ---- processes at once, and killed ------------------------------------- */

#define CONC_WORKERS   4
#define CONC_SCANS_PER_S 30	/* prepared per importer and second */
#define CONC_SECONDS_DEFAULT 2	/* LIBRARY_CONC_SECONDS=30 for the soak */

static double now_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + t.tv_nsec * 1e-9;
}

/* Child: imports w's nscans scans until the deadline; exit status =
 * failures, the number imported written to fd; a byte to ready_fd (if >= 0)
 * once the library is open. */
static void importer(struct fx *f, int w, int nscans, double deadline, int fd, int ready_fd)
{
	struct errbuf eb = { "" };
	struct library *lib = library_open(f->where, f->store, &eb);
	int done = 0, bad = 0;
	char subj[32];

	if (!lib) {
		fprintf(stderr, "importer %d: %s\n", w, eb.msg);
		_exit(100);
	}
	snprintf(subj, sizeof(subj), "conc-%d", w);
	if (ready_fd >= 0 && write(ready_fd, "r", 1) != 1)
		_exit(100);
	for (int i = 0; i < nscans && now_s() < deadline; i++) {
		char tex[512];
		int64_t row;
		int rc;

		snprintf(tex, sizeof(tex), "%s/w%d-%d.ppm", f->dir, w, i);
		rc = library_import_scan(lib, tex, NULL, subj, NULL, &row, &eb);
		if (rc == -EEXIST && ready_fd >= 0)
			continue;	/* resuming after the previous kill */
		if (rc) {
			fprintf(stderr, "importer %d scan %d: %s\n", w, i, eb.msg);
			bad++;
		} else {
			done++;
		}
	}
	library_close(lib);
	if (write(fd, &done, sizeof(done)) != sizeof(done))
		bad++;
	_exit(bad > 99 ? 99 : bad);
}

static void searcher(struct fx *f, int w, double deadline, int fd)
{
	struct errbuf eb = { "" };
	struct library *lib = library_open(f->where, f->store, &eb);
	int done = 0, bad = 0;
	char st[32];

	if (!lib) {
		fprintf(stderr, "searcher %d: %s\n", w, eb.msg);
		_exit(100);
	}
	snprintf(st, sizeof(st), "st-w%d", w);
	while (now_s() < deadline) {
		struct library_scan *v;
		size_t n;

		if (library_search(lib, &(struct library_query){ .station = st }, &v, &n, &eb)) {
			fprintf(stderr, "searcher %d: %s\n", w, eb.msg);
			bad++;
			continue;
		}
		for (size_t i = 0; i < n; i++)
			bad += strcmp(v[i].station, st) != 0;
		free(v);
		done++;
	}
	library_close(lib);
	if (write(fd, &done, sizeof(done)) != sizeof(done))
		bad++;
	_exit(bad > 99 ? 99 : bad);
}

static void case_concurrency(void **state)
{
	struct fx *f = need(state);
	const char *env = getenv("LIBRARY_CONC_SECONDS");
	double secs = env ? atof(env) : CONC_SECONDS_DEFAULT, deadline;
	int nscans = (int)(secs * CONC_SCANS_PER_S) + 1;
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);	/* created before the workers start */
	pid_t pid[2 * CONC_WORKERS];
	int fds[2 * CONC_WORKERS][2], imported = 0, searches = 0, failures = 0, checked = 0;
	struct library_scan *v;
	char hex[SHA256_HEX];
	size_t n;

	for (int w = 0; w < CONC_WORKERS; w++)
		for (int i = 0; i < nscans; i++) {
			char name[32], id[32], st[32];

			snprintf(name, sizeof(name), "w%d-%d", w, i);
			snprintf(id, sizeof(id), "C-%d-%d", w, i);
			snprintf(st, sizeof(st), "st-w%d", w);
			make_scan(f->dir, name, id, st, 5000 + w * 100 + i, (unsigned)(w * 1000 + i), 0, hex);
		}
	deadline = now_s() + secs;
	for (int k = 0; k < 2 * CONC_WORKERS; k++) {
		assert_int_equal(pipe(fds[k]), 0);
		pid[k] = fork();
		assert_true(pid[k] >= 0);
		if (pid[k] == 0) {
			close(fds[k][0]);
			if (k < CONC_WORKERS)
				importer(f, k, nscans, deadline, fds[k][1], -1);
			else
				searcher(f, k - CONC_WORKERS, deadline, fds[k][1]);
		}
		close(fds[k][1]);
	}
	for (int k = 0; k < 2 * CONC_WORKERS; k++) {
		int st = 0, got = 0;

		assert_int_equal(read(fds[k][0], &got, sizeof(got)), sizeof(got));
		close(fds[k][0]);
		assert_int_equal(waitpid(pid[k], &st, 0), pid[k]);
		assert_true(WIFEXITED(st));
		failures += WEXITSTATUS(st);
		if (k < CONC_WORKERS)
			imported += got;
		else
			searches += got;
	}
	assert_int_equal(failures, 0);
	assert_true(imported > 0);
	assert_true(searches > 0);
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	assert_int_equal(n, (size_t)imported);	/* none lost, none duplicated */
	for (size_t i = 1; i < n; i++)
		for (size_t j = 0; j < i; j++)
			assert_false(!strcmp(v[i].scan_id, v[j].scan_id) && !strcmp(v[i].station, v[j].station));
	free(v);
	assert_int_equal(library_verify(lib, NULL, NULL, &checked, &eb), 0);
	assert_int_equal(checked, imported);
	assert_int_equal(store_count(f), imported);	/* every file referenced exactly once */
	library_close(lib);
	printf("checked [%s]: %d importers + %d searchers for %.0f s: %d scans imported, %d searches, "
	       "no error, rows = imports, no duplicate, %d files = rows, verify clean\n", bk(f),
	       CONC_WORKERS, CONC_WORKERS, secs, imported, searches, store_count(f));
}

#define KILL_ROUNDS   10
#define KILL_ROUNDS_S "10"

static void case_kill9(void **state)
{
	struct fx *f = need(state);
	struct errbuf eb = { "" };
	struct library *lib = open_lib(f);
	struct library_scan *v;
	int checked = 0, removed = 0, mid = 0;
	size_t n = 0, before;
	char hex[SHA256_HEX], seen[256] = "";
	unsigned seed = (unsigned)getpid();

	library_close(lib);
	/* fresh scans for every round, so each kill can land inside an import
	 * (SQLite imports 60 in a few milliseconds: a round that only met
	 * scans already imported was never killed mid-run) */
	for (int r = 0; r < KILL_ROUNDS; r++)
		for (int i = 0; i < 60; i++) {
			char name[32], id[32];

			snprintf(name, sizeof(name), "w%d-%d", r, i);
			snprintf(id, sizeof(id), "K-%d-%d", r, i);
			make_scan(f->dir, name, id, "st-kill", 7000 + 60 * r + i,
				  (unsigned)(60 * r + i), 0, hex);
		}
	for (int round = 0; round < KILL_ROUNDS; round++) {
		int fd[2], st;
		pid_t p;
		char r;

		assert_int_equal(pipe(fd), 0);
		p = fork();
		assert_true(p >= 0);
		if (p == 0) {
			close(fd[0]);
			importer(f, round, 60, now_s() + 60, -1, fd[1]);
		}
		close(fd[1]);
		assert_int_equal(read(fd[0], &r, 1), 1);	/* importing from now on */
		usleep((useconds_t)(rand_r(&seed) % 30000));
		kill(p, SIGKILL);
		assert_int_equal(waitpid(p, &st, 0), p);
		close(fd[0]);
		mid += WIFSIGNALED(st);
		lib = open_lib(f);	/* opens cleanly after every kill */
		assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
		free(v);
		snprintf(seen + strlen(seen), sizeof(seen) - strlen(seen), " %zu", n);
		library_close(lib);
	}
	lib = open_lib(f);
	assert_int_equal(library_verify(lib, NULL, NULL, &checked, &eb), 0);	/* no row without its file */
	assert_int_equal(library_search(lib, &(struct library_query){ 0 }, &v, &n, &eb), 0);
	free(v);
	before = (size_t)store_count(f);
	assert_true(before >= n);
	assert_int_equal(library_gc(lib, 0, &removed, NULL, &eb), 0);
	assert_int_equal(store_count(f), (int)n);	/* orphans only until gc */
	assert_true(mid > 0);
	library_close(lib);
	printf("checked [%s]: %d of " KILL_ROUNDS_S " imports killed by SIGKILL mid-run (rows after each:%s): "
	       "opens cleanly, verify clean, %zu files for %zu rows before gc, %d orphan(s) removed\n",
	       bk(f), mid, seen, before, n, removed);
}

/* ---- backend-specific bad input ----------------------------------------- */

static void test_sqlite_damaged_file(void **state)
{
	struct fx *f = *state;
	struct errbuf eb = { "" };
	char junk[4096], back[4096];
	FILE *fp;

	for (size_t i = 0; i < sizeof(junk); i++)
		junk[i] = (char)(i * 131 + 7);
	fp = fopen(f->where, "wb");
	assert_non_null(fp);
	fwrite(junk, 1, sizeof(junk), fp);
	fclose(fp);
	assert_null(library_open(f->where, f->store, &eb));
	assert_non_null(strstr(eb.msg, "not a database"));
	fp = fopen(f->where, "rb");
	assert_non_null(fp);
	assert_int_equal(fread(back, 1, sizeof(back), fp), sizeof(back));
	fclose(fp);
	assert_memory_equal(junk, back, sizeof(junk));
	printf("checked [sqlite]: a damaged database file is refused (\"%s\") and left unchanged\n",
	       eb.msg);
}

static void test_pg_server_down(void **state)
{
	struct errbuf eb = { "" };
	char where[300], store[300];

	(void)state;
	snprintf(where, sizeof(where), "pg:host=/tmp/test_library_no_server.%d port=5432 "
		 "user=postgres dbname=x connect_timeout=2", (int)getpid());
	snprintf(store, sizeof(store), "/tmp/test_library_no_store.%d", (int)getpid());
	assert_null(library_open(where, store, &eb));
	assert_non_null(strstr(eb.msg, "cannot connect"));
	assert_int_not_equal(access(store, F_OK), 0);	/* nothing made */
	printf("checked [postgresql]: a server that is down: \"%s\"; no store made\n", eb.msg);
	unsetenv(LIBRARY_STORE_ENV);
	assert_null(library_open("postgresql:///x", NULL, &eb));
	assert_non_null(strstr(eb.msg, LIBRARY_STORE_ENV));
	printf("checked [postgresql]: no site file directory: \"%s\"\n", eb.msg);
}

/* Each case twice, named by its backend ("sqlite: case_erasure"). */
#define BOTH(fn)                                                  \
	{ "sqlite: " #fn, fn, setup_sqlite, teardown, NULL },     \
	{ "postgresql: " #fn, fn, setup_pg, teardown, NULL }

int main(void)
{
	const struct CMUnitTest tests[] = {
		BOTH(case_open_migrate),
		BOTH(case_migrate_from_v1),
		BOTH(case_newer_schema_refused),
		BOTH(case_import_search),
		BOTH(case_bad_input),
		BOTH(case_sessions_exports),
		BOTH(case_erasure),
		BOTH(case_verify_gc),
		BOTH(case_concurrency),
		BOTH(case_kill9),
		{ "sqlite: test_sqlite_damaged_file", test_sqlite_damaged_file, setup_sqlite, teardown,
		  NULL },
		{ "postgresql: test_pg_server_down", test_pg_server_down, NULL, NULL, NULL },
	};

	return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
