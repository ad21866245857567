/* bench_library.c - the scan library's speed on both backends: imports per
 * second (metadata only, one transaction each, synthetic scans) and search
 * latency p50/p95 at 10^3, 10^4 and 10^5 scans; writes a JSON file.
 *
 * usage: bench_library OUT.json [MAX_SCANS]   (default 100000)
 * PostgreSQL runs on a throwaway server (tests/support/pg_cluster.sh, fsync
 * off); without one its entry says why it was skipped. */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "common/sha256.h"
#include "host/library/library.h"

#define PG_SCRIPT  "tests/support/pg_cluster.sh"
#define SUBJECTS   1000
#define STATIONS   10
#define T0         1796000000	/* 2026-11-30 */
#define SCAN_EVERY 60		/* s between synthetic scans */
#define QUERIES    400		/* per level, four kinds in turn */

static const char *const kinds[] = { "subject", "station", "day", "subject+range" };

static double now_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + t.tv_nsec * 1e-9;
}

static int cmp_d(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return x < y ? -1 : x > y;
}

static double pct(double *v, int n, double p)
{
	qsort(v, (size_t)n, sizeof(*v), cmp_d);
	return v[(int)(p * (n - 1) + 0.5)];
}

static int import_to(struct library *lib, int from, int to, struct errbuf *eb)
{
	for (int i = from; i < to; i++) {
		struct library_scan r = { 0 };
		uint8_t d[SHA256_BYTES];

		snprintf(r.subject, sizeof(r.subject), "B-%04d", i % SUBJECTS);
		snprintf(r.station, sizeof(r.station), "st%d", i % STATIONS);
		snprintf(r.scan_id, sizeof(r.scan_id), "S%07d", i);
		r.time_unix = T0 + (int64_t)i * SCAN_EVERY;
		r.calibration_version = 1;
		sha256_buffer(&i, sizeof(i), d);
		sha256_to_hex(d, r.texture_hash);
		r.texture_bytes = 100u << 20;
		if (library_record_scan(lib, &r, "{\"synthetic\": true}", NULL, eb) < 0)
			return -1;
	}
	return 0;
}

static int bench_backend(FILE *out, const char *name, const char *where, const char *store,
			 int max)
{
	struct errbuf eb = { "" };
	struct library *lib = library_open(where, store, &eb);
	unsigned seed = 12345;
	int have = 0, first = 1;
	double prev_p50 = 0, prev_p95 = 0, prev_ips = 0;

	if (!lib) {
		fprintf(stderr, "bench_library: %s: %s\n", name, eb.msg);
		return -1;
	}
	fprintf(out, "    \"%s\": {\"levels\": [", name);
	for (int level = 1000; level <= max; level *= 10) {
		double t = now_s(), ips, lat[QUERIES], bykind[4][QUERIES / 4];
		int nk[4] = { 0 };

		if (import_to(lib, have, level, &eb) < 0) {
			fprintf(stderr, "bench_library: %s import: %s\n", name, eb.msg);
			library_close(lib);
			return -1;
		}
		ips = (level - have) / (now_s() - t);
		have = level;
		for (int qn = 0; qn < QUERIES; qn++) {
			char subj[16], st[16];
			struct library_query q = { 0 };
			struct library_scan *v;
			size_t n;
			int k = qn % 4;
			int64_t day = T0 + (int64_t)(rand_r(&seed) % (level * SCAN_EVERY / 86400 + 1)) * 86400;

			snprintf(subj, sizeof(subj), "B-%04d", (int)(rand_r(&seed) % SUBJECTS));
			snprintf(st, sizeof(st), "st%d", (int)(rand_r(&seed) % STATIONS));
			if (k == 0 || k == 3)
				q.subject = subj;
			if (k == 1) {
				q.station = st;
				q.limit = 50;
			}
			if (k == 2 || k == 3) {
				q.from = day;
				q.to = day + (k == 2 ? 86399 : 30 * 86400);
			}
			t = now_s();
			if (library_search(lib, &q, &v, &n, &eb) < 0) {
				fprintf(stderr, "bench_library: %s search: %s\n", name, eb.msg);
				library_close(lib);
				return -1;
			}
			lat[qn] = (now_s() - t) * 1e3;
			bykind[k][nk[k]++] = lat[qn];
			free(v);
		}
		double p50 = pct(lat, QUERIES, 0.5), p95 = pct(lat, QUERIES, 0.95);

		fprintf(out, "%s\n      {\"scans\": %d, \"imports_per_s\": %.0f, \"search_p50_ms\": %.3f, "
			"\"search_p95_ms\": %.3f, ", first ? "" : ",", level, ips, p50, p95);
		/* growth against the level 10x smaller: 1.0 = flat, 10 = linear */
		if (!first)
			fprintf(out, "\"x_vs_10x_fewer\": {\"imports_per_s\": %.2f, \"search_p50\": %.2f, "
				"\"search_p95\": %.2f}, ", ips / prev_ips, p50 / prev_p50, p95 / prev_p95);
		prev_ips = ips;
		prev_p50 = p50;
		prev_p95 = p95;
		fprintf(out, "\"search_p50_ms_by_kind\": {");
		for (int k = 0; k < 4; k++)
			fprintf(out, "%s\"%s\": %.3f", k ? ", " : "", kinds[k], pct(bykind[k], nk[k], 0.5));
		fprintf(out, "}}");
		printf("%-10s %6d scans: %6.0f imports/s, search p50 %.2f ms, p95 %.2f ms\n", name, level,
		       ips, p50, p95);
		fflush(stdout);
		first = 0;
	}
	fprintf(out, "\n    ]}");
	library_close(lib);
	return 0;
}

int main(int argc, char **argv)
{
	char dir[] = "/tmp/bench_library.XXXXXX", pgdir[64], where[512], store[512], cmd[600],
		line[512] = "";
	int max = argc > 2 ? atoi(argv[2]) : 100000, rc = 0, pg_ok = 0;
	FILE *out, *p;

	if (argc < 2 || max < 1000) {
		fprintf(stderr, "usage: bench_library OUT.json [MAX_SCANS >= 1000]\n");
		return 2;
	}
	if (!mkdtemp(dir)) {
		perror("mkdtemp");
		return 1;
	}
	out = fopen(argv[1], "w");
	if (!out) {
		perror(argv[1]);
		return 1;
	}
	fprintf(out, "{\n  \"what\": \"scan library: metadata-only imports (one transaction each) and "
		"searches by subject, station (limit 50), one day, subject + 30 days\",\n"
		"  \"subjects\": %d, \"stations\": %d, \"queries_per_level\": %d,\n"
		"  \"postgresql_server\": \"throwaway, Unix socket, fsync=off\",\n  \"backends\": {\n",
		SUBJECTS, STATIONS, QUERIES);
	snprintf(where, sizeof(where), "%s/library.sqlite", dir);
	snprintf(store, sizeof(store), "%s/files", dir);
	rc |= bench_backend(out, "sqlite", where, store, max);
	snprintf(pgdir, sizeof(pgdir), "/tmp/bench_library_pg.%d", (int)getpid());
	snprintf(cmd, sizeof(cmd), "%s start %s", PG_SCRIPT, pgdir);
	p = popen(cmd, "r");
	if (p && fgets(line, sizeof(line), p) && pclose(p) == 0) {
		line[strcspn(line, "\n")] = '\0';
		pg_ok = 1;
		snprintf(where, sizeof(where), "pg:%s", line);
		snprintf(store, sizeof(store), "%s/pgfiles", dir);
		fprintf(out, ",\n");
		rc |= bench_backend(out, "postgresql", where, store, max);
	} else {
		line[strcspn(line, "\n")] = '\0';
		fprintf(out, ",\n    \"postgresql\": {\"skipped\": \"%s\"}", line);
		printf("SKIP: postgresql: %s\n", line);
	}
	fprintf(out, "\n  }\n}\n");
	fclose(out);
	if (pg_ok) {
		snprintf(cmd, sizeof(cmd), "%s stop %s", PG_SCRIPT, pgdir);
		if (system(cmd) != 0)
			fprintf(stderr, "bench_library: stopping the server failed\n");
	}
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	if (system(cmd) != 0)
		fprintf(stderr, "bench_library: could not remove %s\n", dir);
	return rc ? 1 : 0;
}
