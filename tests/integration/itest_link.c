/* itest_link.c - the link over real ptys through a fault-injecting relay:
 * a 64 MiB download with 1 byte in 1000 corrupted and 3 line cuts must
 * arrive with the same SHA-256; drops, duplicates and delays likewise; a
 * hostile line (flips, drops and duplicates of 1 byte in 1000 each, and
 * cuts) within a time bound, with the error rate the link measured checked
 * against the relay's own count. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/transfer.h"
#include "tests/support/pty_relay.h"

struct run {
	char dir[64], src[128], dst[128];
	struct relay *relay;
	struct link *host, *station;
	struct tstation ts;
	volatile uint64_t done, total;
	volatile bool finished;
	int cuts;
	bool pause;		/* a dead line instead of cuts */
};

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static int progress(const struct transfer_progress *p, void *ctx)
{
	struct run *r = ctx;
	r->done = p->done;
	r->total = p->total;
	return 0;
}

/* Cuts the line when the download passes 1/(n+1), 2/(n+1), ... */
static void *cutter(void *arg)
{
	struct run *r = arg;
	int made = 0;

	while (!r->finished && made < r->cuts) {
		if (r->total && r->done >= r->total * (uint64_t)(made + 1) / (uint64_t)(r->cuts + 1)) {
			if (r->pause) {
				relay_set_paused(r->relay, true);
				usleep(2500 * 1000);	/* > dead_ms: both ends give the session up */
				relay_set_paused(r->relay, false);
			} else {
				relay_cut(r->relay, 200);
			}
			made++;
			printf("cut %d at %llu of %llu bytes\n", made, (unsigned long long)r->done,
			       (unsigned long long)r->total);
		}
		usleep(2000);
	}
	return NULL;
}

/* A hostile line must not take longer than this for 8 MiB (a hang
 * detector, not a speed goal: the speed is make bench-link's). */
#define HOSTILE_LIMIT_S 150.0

static void run_case(const char *label, const struct relay_opts *ro, uint64_t size, int cuts, bool compress,
		     bool pause, double limit_s)
{
	struct run r = { .cuts = cuts, .pause = pause };
	struct errbuf eb = { { 0 } };
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result res;
	struct link_stats hs, ss;
	struct relay_stats rs;
	pthread_t thr;
	double t0, secs;
	char cmd[128];
	uint8_t a[SHA256_BYTES], b[SHA256_BYTES];
	int rc;

	snprintf(r.dir, sizeof(r.dir), "/tmp/itest_link_XXXXXX");
	assert_non_null(mkdtemp(r.dir));
	snprintf(r.src, sizeof(r.src), "%s/scan.ppm", r.dir);
	snprintf(r.dst, sizeof(r.dst), "%s/got.ppm", r.dir);
	assert_int_equal(tfile_make(r.src, size, 42, compress), 0);
	r.relay = relay_new(r.dir, ro, &eb);
	assert_non_null(r.relay);
	hc.caps = sc.caps = compress ? LINK_CAP_ZSTD : 0;
	if (pause)
		hc.dead_ms = sc.dead_ms = 1000;
	r.station = link_open(transport_tty_open(relay_path(r.relay, 0), 3000000, &eb), &sc, &eb);
	assert_non_null(r.station);
	r.host = link_open(transport_tty_open(relay_path(r.relay, 1), 3000000, &eb), &hc, &eb);
	assert_non_null(r.host);
	assert_int_equal(tstation_start(&r.ts, r.station, "scan-pty", r.src), 0);
	t0 = now_s();
	assert_int_equal(link_wait_connected(r.host, 10000, &eb), 0);
	assert_int_equal(pthread_create(&thr, NULL, cutter, &r), 0);
	o.compress = compress;
	o.progress = progress;
	o.ctx = &r;
	o.chunk = 1 << 20;
	rc = transfer_download(r.host, "scan-pty", r.dst, &o, &res, &eb);
	r.finished = true;
	pthread_join(thr, NULL);
	secs = now_s() - t0;
	if (rc < 0)
		printf("download failed: %s\n", eb.msg);
	assert_int_equal(rc, 0);
	link_get_stats(r.host, &hs);
	link_get_stats(r.station, &ss);
	relay_get_stats(r.relay, &rs);
	assert_int_equal(sha256_file(r.src, UINT64_MAX, a), 0);
	assert_int_equal(sha256_file(r.dst, UINT64_MAX, b), 0);
	assert_memory_equal(a, b, SHA256_BYTES);
	printf("checked: %s: %llu bytes, SHA-256 equal (%.16s...), %.1f s (%.2f MiB/s)\n", label,
	       (unsigned long long)res.bytes, res.sha256, secs, res.bytes / 1048576.0 / secs);
	printf("  relay: %llu + %llu bytes, %llu corrupted, %llu dropped, %llu duplicated, %llu delays, %llu cuts\n",
	       (unsigned long long)rs.bytes[0], (unsigned long long)rs.bytes[1],
	       (unsigned long long)rs.corrupted, (unsigned long long)rs.dropped,
	       (unsigned long long)rs.duplicated, (unsigned long long)rs.delays, (unsigned long long)rs.cuts);
	printf("  station->host: %llu frames, %llu retransmissions (%llu fast), final payload %u, srtt %u us; "
	       "host saw %llu bad CRC, %llu resyncs, %llu duplicates dropped, %llu out of window\n",
	       (unsigned long long)ss.frames_sent, (unsigned long long)ss.retransmissions,
	       (unsigned long long)ss.fast_retransmissions, ss.cur_payload, ss.srtt_us,
	       (unsigned long long)hs.bad_crc, (unsigned long long)hs.resyncs,
	       (unsigned long long)hs.duplicates_dropped, (unsigned long long)hs.out_of_window);
	printf("  station wire bytes %llu for %llu payload bytes (%.0f %%)\n", (unsigned long long)ss.bytes_sent,
	       (unsigned long long)ss.payload_sent, 100.0 * ss.payload_sent / (ss.bytes_sent ? ss.bytes_sent : 1));
	printf("  host->station: %llu retransmissions; sessions %llu, reconnects resumed %u, transport reopens %llu+%llu\n",
	       (unsigned long long)hs.retransmissions, (unsigned long long)hs.sessions, res.reconnects,
	       (unsigned long long)hs.reopens, (unsigned long long)ss.reopens);
	if (ro->corrupt_rate > 0) {
		assert_true(rs.corrupted > 0);
		assert_true(hs.bad_crc + ss.bad_crc > 0);
		assert_true(ss.retransmissions > 0);
	}
	if (ro->dup_rate > 0)
		assert_true(rs.duplicated > 0);
	assert_int_equal(rs.cuts, pause ? 0 : (uint64_t)cuts);
	assert_true(hs.sessions >= (uint64_t)cuts + 1);
	if (limit_s > 0) {
		/* the byte errors the relay made, per byte it forwarded, against
		 * what the host's link measured from the frames that failed */
		double truth = (double)(rs.corrupted + rs.dropped + rs.duplicated) /
			       (double)(rs.bytes[0] + rs.bytes[1]);
		printf("checked: %s: %.1f s within the %.0f s bound; the host measured %.3g byte errors per "
		       "byte, the relay made %.3g\n", label, secs, limit_s, hs.line_error_rate, truth);
		assert_true(secs < limit_s);
		assert_true(hs.line_error_rate > 0.5 * truth);
		assert_true(hs.line_error_rate < 2.0 * truth);
	}
	if (pause)
		printf("  dead line: host dropped %llu stale-session frames after it came back\n",
		       (unsigned long long)(hs.stale_session + ss.stale_session));
	tstation_stop(&r.ts);
	link_close(r.host);
	link_close(r.station);
	relay_free(r.relay);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", r.dir);
	assert_int_equal(system(cmd), 0);
}

static void test_corrupt_and_cut(void **state)
{
	struct relay_opts ro = { .corrupt_rate = getenv("ITEST_LINK_CORRUPT") ? atof(getenv("ITEST_LINK_CORRUPT")) : 1e-3, .seed = 1 };
	uint64_t mib = getenv("ITEST_LINK_MIB") ? strtoull(getenv("ITEST_LINK_MIB"), NULL, 10) : 64;

	(void)state;
	int cuts = getenv("ITEST_LINK_CUTS") ? atoi(getenv("ITEST_LINK_CUTS")) : 3;

	run_case("1/1000 corrupted bytes, 3 cuts", &ro, mib << 20, cuts, false, false, 0);
}

static void test_drop_dup_delay(void **state)
{
	struct relay_opts ro = { .drop_rate = 2e-4, .dup_rate = 2e-4, .corrupt_rate = 2e-4,
				 .delay_rate = 0.01, .delay_us = 20000, .seed = 7 };

	(void)state;
	run_case("dropped, duplicated, corrupted bytes and delays, zstd, 1 cut", &ro, 8u << 20, 1, true, false, 0);
}

static void test_dead_line(void **state)
{
	struct relay_opts ro = { .seed = 9 };

	(void)state;
	run_case("line silent for 2.5 s (no hangup), sessions time out and reopen", &ro, 8u << 20, 1, false, true, 0);
}

static void test_hostile_line(void **state)
{
	struct relay_opts ro = { .corrupt_rate = 1e-3, .drop_rate = 1e-3, .dup_rate = 1e-3, .seed = 23 };

	(void)state;
	run_case("hostile line: 1/1000 bytes flipped + 1/1000 dropped + 1/1000 duplicated, 2 cuts", &ro,
		 8u << 20, 2, false, false, HOSTILE_LIMIT_S);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_corrupt_and_cut),
		cmocka_unit_test(test_drop_dup_delay),
		cmocka_unit_test(test_dead_line),
		cmocka_unit_test(test_hostile_line),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
