/* itest_link_soak.c - reconnect soak: the link between a station and a
 * host over real ptys through the relay, with PINGs of up to 60 KB in
 * flight both ways, is broken again and again at random points in three
 * ways: the line cut (both ends hang up, new ptys), a host that goes away
 * and comes back as a new program while the station is mid-frame (the
 * station sees "peer opened a new session"), and a line that goes dead for
 * longer than the host's dead time but shorter than the station's (the
 * host opens a new session while the station still has the old one and
 * bytes of it queued in the line). After each, the session must be up on
 * both ends (a PING answered) within RECONNECT_LIMIT_S; a reconnect that
 * is not is a stuck session. LINK_SOAK_N sets the count (make test: 12;
 * make soak: 500), LINK_SOAK_SEED the random seed (printed). */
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

#include "common/link.h"
#include "common/log.h"
#include "tests/support/pty_relay.h"

/* A reconnect slower than this is stuck (the link's own bounds: reopen
 * back-off <= 1 s, SYN every 250 ms, dead time 3 s). */
#define RECONNECT_LIMIT_S 8.0
#define HOST_DEAD_MS      600
#define STATION_DEAD_MS   3000

enum cut_kind { CUT_LINE, CUT_HOST_RESTART, CUT_HOST_DEAD, CUT_KINDS };
static const char *const kind_name[CUT_KINDS] = { "line cut", "host restarted", "host timed out first" };

struct soak {
	struct relay *relay;
	struct link *station, *host;
	struct tstation ts;
	pthread_mutex_t mu;
	pthread_t traffic;
	volatile bool traffic_stop;
	uint64_t rng;
	unsigned pings_ok;
};

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static uint32_t rnd(uint64_t *s)
{
	*s ^= *s << 13;
	*s ^= *s >> 7;
	*s ^= *s << 17;
	return (uint32_t)(*s >> 11);
}

/* A PING with a pad of `pad` bytes, answered within timeout_ms: 0 or -errno. */
static int ping(struct link *l, uint32_t pad, int timeout_ms)
{
	static uint8_t buf[60000];
	struct msg req = MSG_INIT(PING), *rep = NULL;
	struct errbuf eb = { { 0 } };
	int rc;

	req.u.ping.nonce = 0x5eed0000u + pad;
	req.u.ping.pad.data = buf;
	req.u.ping.pad.len = pad;
	rc = link_call(l, &req, MSG_PONG, &rep, timeout_ms, &eb);
	if (rc == 0 && (rep->u.pong.nonce != req.u.ping.nonce || rep->u.pong.pad.len != pad))
		rc = -EBADMSG;
	msg_free(rep);
	return rc;
}

/* Keeps PINGs of random sizes in flight so that every cut lands in the
 * middle of something (frames of up to 64 KiB in both directions). */
static void *traffic_main(void *arg)
{
	struct soak *s = arg;
	uint64_t rng = s->rng ^ 0x9e3779b97f4a7c15ull;

	while (!s->traffic_stop) {
		if (ping(s->host, rnd(&rng) % 60000, 2000) == 0)
			s->pings_ok++;
		else
			usleep(5000);
	}
	return NULL;
}

static void traffic_start(struct soak *s)
{
	s->traffic_stop = false;
	assert_int_equal(pthread_create(&s->traffic, NULL, traffic_main, s), 0);
}

static void traffic_stop(struct soak *s)
{
	s->traffic_stop = true;
	pthread_join(s->traffic, NULL);
}

static struct link *host_open(struct soak *s)
{
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct errbuf eb = { { 0 } };
	struct link *l;

	hc.caps = 0;
	hc.dead_ms = HOST_DEAD_MS;
	l = link_open(transport_tty_open(relay_path(s->relay, 1), 3000000, &eb), &hc, &eb);
	if (!l)
		fail_msg("host link: %s", eb.msg);
	return l;
}

/* Up on both ends: the host has a session and the station answers on it. */
static bool both_up(struct soak *s, double limit_s, double *took)
{
	double t0 = now_s();
	struct errbuf eb = { { 0 } };

	while (now_s() - t0 < limit_s) {
		int left = (int)((limit_s - (now_s() - t0)) * 1000);
		if (left <= 0 || link_wait_connected(s->host, left, &eb) < 0)
			break;
		if (ping(s->host, 100, 1000) == 0) {
			*took = now_s() - t0;
			return true;
		}
	}
	*took = now_s() - t0;
	return false;
}

static void test_reconnect_soak(void **state)
{
	struct soak s = { 0 };
	struct relay_opts ro = { .seed = 7 };
	struct link_config sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct errbuf eb = { { 0 } };
	char dir[64] = "/tmp/itest_link_soak_XXXXXX", src[128], cmd[160];
	const char *e = getenv("LINK_SOAK_N");
	unsigned n = e && atoi(e) > 0 ? (unsigned)atoi(e) : 12;
	unsigned done[CUT_KINDS] = { 0 }, stuck[CUT_KINDS] = { 0 };
	double worst[CUT_KINDS] = { 0 }, took, t_start = now_s();
	uint64_t seed;
	struct link_stats hs, ss;

	(void)state;
	e = getenv("LINK_SOAK_SEED");
	s.rng = e ? strtoull(e, NULL, 0) : (uint64_t)time(NULL) * 2654435761u;
	if (!s.rng)
		s.rng = 1;
	seed = s.rng;
	printf("soak: %u reconnects, seed %llu (LINK_SOAK_SEED to repeat)\n", n, (unsigned long long)seed);
	assert_non_null(mkdtemp(dir));
	snprintf(src, sizeof(src), "%s/scan.bin", dir);
	assert_int_equal(tfile_make(src, 4096, 1, false), 0);
	s.relay = relay_new(dir, &ro, &eb);
	assert_non_null(s.relay);
	sc.caps = 0;
	sc.dead_ms = STATION_DEAD_MS;
	s.station = link_open(transport_tty_open(relay_path(s.relay, 0), 3000000, &eb), &sc, &eb);
	assert_non_null(s.station);
	assert_int_equal(tstation_start(&s.ts, s.station, "soak", src), 0);
	s.host = host_open(&s);
	if (!both_up(&s, RECONNECT_LIMIT_S, &took))
		fail_msg("the first session did not come up");

	for (unsigned i = 0; i < n; i++) {
		enum cut_kind k = (enum cut_kind)(rnd(&s.rng) % CUT_KINDS);
		unsigned at_us = rnd(&s.rng) % 150000;	/* into the traffic */

		traffic_start(&s);
		usleep(at_us);
		switch (k) {
		case CUT_LINE:
			relay_cut(s.relay, (int)(rnd(&s.rng) % 100));
			traffic_stop(&s);
			break;
		case CUT_HOST_RESTART:
			traffic_stop(&s);
			link_close(s.host);	/* the program exits mid-transfer ... */
			s.host = host_open(&s);	/* ... and is started again */
			break;
		case CUT_HOST_DEAD:
			relay_set_paused(s.relay, true);
			usleep((HOST_DEAD_MS + 200 + rnd(&s.rng) % 400) * 1000);
			relay_set_paused(s.relay, false);
			traffic_stop(&s);
			break;
		default:
			break;
		}
		done[k]++;
		if (!both_up(&s, RECONNECT_LIMIT_S, &took)) {
			stuck[k]++;
			link_get_stats(s.host, &hs);
			link_get_stats(s.station, &ss);
			printf("STUCK: reconnect %u (%s, %u us into the traffic): no session on both ends "
			       "within %.0f s; host sessions %llu stalled frames %llu, station sessions %llu\n",
			       i + 1, kind_name[k], at_us, RECONNECT_LIMIT_S, (unsigned long long)hs.sessions,
			       (unsigned long long)hs.stalled_frames, (unsigned long long)ss.sessions);
			/* start over cleanly so the next rounds still count */
			link_close(s.host);
			s.host = host_open(&s);
			if (!both_up(&s, RECONNECT_LIMIT_S, &took))
				fail_msg("no session even after a fresh host link");
			continue;
		}
		if (took > worst[k])
			worst[k] = took;
	}
	link_get_stats(s.station, &ss);
	for (int k = 0; k < CUT_KINDS; k++)
		printf("checked: %u x %s: %u stuck, slowest back up on both ends in %.2f s (limit %.0f)\n",
		       done[k], kind_name[k], stuck[k], worst[k], RECONNECT_LIMIT_S);
	printf("checked: %u reconnects in %.0f s, station sessions %llu (>= %u); "
	       "%u PINGs of up to 60 KB answered in between (information)\n", n, now_s() - t_start,
	       (unsigned long long)ss.sessions, n + 1, s.pings_ok);
	if ((e = getenv("LINK_SOAK_JSON"))) {	/* make soak's report */
		FILE *f = fopen(e, "w");
		assert_non_null(f);
		fprintf(f, "{\n  \"reconnects\": %u,\n  \"seed\": %llu,\n  \"seconds\": %.1f,\n  \"kinds\": [\n", n,
			(unsigned long long)seed, now_s() - t_start);
		for (int k = 0; k < CUT_KINDS; k++)
			fprintf(f, "    { \"kind\": \"%s\", \"count\": %u, \"stuck\": %u, \"slowest_s\": %.3f }%s\n",
				kind_name[k], done[k], stuck[k], worst[k], k + 1 < CUT_KINDS ? "," : "");
		fprintf(f, "  ],\n  \"limit_s\": %.1f\n}\n", RECONNECT_LIMIT_S);
		fclose(f);
	}
	for (int k = 0; k < CUT_KINDS; k++)
		assert_int_equal(stuck[k], 0);
	/* every round opened a new session on the station (a cut that did not
	 * break anything would prove nothing) */
	assert_true(ss.sessions >= n + 1);
	link_close(s.host);
	tstation_stop(&s.ts);
	link_close(s.station);
	relay_free(s.relay);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_reconnect_soak),
	};
	log_set_level(LOG_LVL_ERROR);
	return cmocka_run_group_tests(tests, NULL, NULL);
}
