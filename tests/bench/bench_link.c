/* bench_link.c - 256 MiB scan downloads through the link and transfer
 * layers over a pty and over a socketpair, raw and zstd, beside plain bytes
 * through the same path in the same run (on the pty in the link's own mean
 * write size, since a tty's cost is per write; 64 KiB writes reported too);
 * then downloads through the fault
 * relay at byte error rates 1e-4, 1e-3 and 1e-2 (flip + drop + duplicate,
 * each at that rate) as a fraction of the clean relay in the same run, with
 * goals asserted, and per lossy row the window, how long it stood full,
 * the host's acks (count, mean size, share that arrived), the station's
 * wire bytes and the process's CPU time; writes a JSON report.
 * BENCH_LINK_NARROW=1 runs the lossy rows with both ends as 1.2 peers
 * (the 1024-frame window and bitmap acks), for comparison. */
#include <errno.h>
#include <math.h>
#include <fcntl.h>
#include <pthread.h>
#include <pty.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "common/link_trust.h"
#include "common/log.h"
#include "common/sha256.h"
#include "common/transfer.h"
#include "tests/support/pty_relay.h"

#define BENCH_BYTES ((uint64_t)256 << 20)

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

struct raw_arg {
	int fd;
	uint64_t n;
	size_t wsize;		/* bytes per write() */
};

static void *raw_writer(void *p)
{
	struct raw_arg *a = p;
	static uint8_t buf[65536];
	uint64_t done = 0;

	memset(buf, 0x5A, sizeof(buf));
	while (done < a->n) {
		size_t k = a->n - done < a->wsize ? (size_t)(a->n - done) : a->wsize;
		ssize_t w = write(a->fd, buf, k);
		if (w <= 0)
			break;
		done += (uint64_t)w;
	}
	return NULL;
}

/* Plain bytes from wfd to rfd (blocking) in writes of wsize bytes (at most
 * 64 KiB), MiB/s. */
static double raw_speed(int wfd, int rfd, uint64_t n, size_t wsize)
{
	struct raw_arg a = { .fd = wfd, .n = n, .wsize = wsize < 1 ? 1 : wsize > 65536 ? 65536 : wsize };
	static uint8_t buf[65536];
	pthread_t t;
	uint64_t got = 0;
	double t0 = now_s();

	pthread_create(&t, NULL, raw_writer, &a);
	while (got < n) {
		ssize_t k = read(rfd, buf, sizeof(buf));
		if (k <= 0)
			break;
		got += (uint64_t)k;
	}
	pthread_join(t, NULL);
	return got / 1048576.0 / (now_s() - t0);
}

struct result {
	double mib_s;
	double overhead_pct;
	uint64_t retrans, fast;
	double wire_ratio;	/* data blob bytes / file bytes */
	double write_size;	/* the sender's mean bytes per transport write */
};

/* Paired keys: the encrypted runs (issue 11: Noise KK, every message a
 * record) use them when `encrypted` is set. */
static struct link_trust host_trust, station_trust;
static bool encrypted;

/* One download over a connected host/station transport pair. */
static int run_download(struct transport *st_t, struct transport *host_t, const char *src,
			const char *dst, bool compress, struct result *r)
{
	struct errbuf eb = { { 0 } };
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct link *st, *host;
	struct tstation ts;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result res;
	struct link_stats hs, ss;
	double t0;
	int rc;

	hc.caps = sc.caps = LINK_CAP_ZSTD;
	hc.trust = encrypted ? &host_trust : NULL;
	sc.trust = encrypted ? &station_trust : NULL;
	st = link_open(st_t, &sc, &eb);
	host = link_open(host_t, &hc, &eb);
	if (!st || !host || tstation_start(&ts, st, "bench", src) < 0 ||
	    link_wait_connected(host, 5000, &eb) < 0) {
		fprintf(stderr, "bench_link: setup failed: %s\n", eb.msg);
		return -1;
	}
	o.compress = compress;
	o.chunk = 1 << 20;
	t0 = now_s();
	rc = transfer_download(host, "bench", dst, &o, &res, &eb);
	r->mib_s = BENCH_BYTES / 1048576.0 / (now_s() - t0);
	if (rc < 0)
		fprintf(stderr, "bench_link: download failed: %s\n", eb.msg);
	link_get_stats(host, &hs);
	link_get_stats(st, &ss);
	r->retrans = hs.retransmissions + ss.retransmissions;
	r->fast = hs.fast_retransmissions + ss.fast_retransmissions;
	r->wire_ratio = (double)res.wire_data_bytes / BENCH_BYTES;
	r->write_size = ss.writes ? (double)ss.bytes_sent / ss.writes : 0;
	/* framing: every byte on the wire both ways that is not scan data */
	r->overhead_pct = 100.0 * ((double)(ss.bytes_sent + hs.bytes_sent) - (double)res.wire_data_bytes) /
			  (double)res.wire_data_bytes;
	tstation_stop(&ts);
	link_close(host);
	link_close(st);
	unlink(dst);
	return rc;
}

static int pty_pair(struct transport **st, struct transport **host, int *rawm, int *raws)
{
	int m, s;
	char name[64];
	struct errbuf eb = { { 0 } };
	struct termios tio;

	if (openpty(&m, &s, name, NULL, NULL) < 0)
		return -errno;
	if (rawm) {	/* raw path: the same kind of pty, blocking */
		tcgetattr(s, &tio);
		cfmakeraw(&tio);
		tcsetattr(s, TCSANOW, &tio);
		*rawm = m;
		*raws = s;
		return 0;
	}
	*host = transport_tty_open(name, 4000000, &eb);
	close(s);
	*st = transport_fd_new(m, m, "pty-master");
	return *host && *st ? 0 : -EIO;
}

/* ---- lossy line: the fault relay between two ptys ---- */

/* BENCH_LINK_LOSSY_MIB=N shortens the lossy rows (a quick look). */
static uint64_t lossy_mib(uint64_t dflt)
{
	const char *e = getenv("BENCH_LINK_LOSSY_MIB");
	return (e && atoi(e) > 0 ? (uint64_t)atoi(e) : dflt) << 20;
}
#define LOSSY_BYTES        lossy_mib(16)
#define UNUSABLE_BYTES     ((uint64_t)4 << 20)
/* At 1e-2 the run is stopped after this long: it must have progressed by
 * the goal fraction, or the link must have measured the rate it faces. */
#define UNUSABLE_LIMIT_S   30.0

struct lossy_row {
	double rate;		/* flip = drop = duplicate probability per byte */
	double goal;		/* goodput / clean goodput */
	double mib_s, ratio;
	double clean_mib_s;	/* the clean relay just before (machines are shared) */
	double measured;	/* the host's measured byte error rate */
	uint64_t bytes, done;
	double secs;
	double cpu_s;		/* CPU time of the whole process (both links, relay) */
	uint32_t window;	/* the station's negotiated window (frames) */
	double window_full;	/* fraction of the time messages waited for window room */
	uint64_t acks_sent;	/* the host's pure ACK frames (blocks) */
	double ack_bytes;	/* their mean payload */
	double acks_arrived;	/* fraction of them the station received intact */
	uint64_t wire_bytes;	/* the station's bytes on the wire */
	bool finished, ok;
	uint32_t payload;	/* station's frame payload at the end */
	uint64_t retrans, resyncs, bad_crc;
	char verdict[200];
};

/* What the link said about the line (a log tap). */
static pthread_mutex_t said_mu = PTHREAD_MUTEX_INITIALIZER;
static char said[256];
static unsigned said_n;

static void said_tap(enum log_level level, const char *msg, void *ctx)
{
	(void)ctx;
	if (level <= LOG_LVL_WARN && strstr(msg, "line unusable")) {
		pthread_mutex_lock(&said_mu);
		snprintf(said, sizeof(said), "%s", msg);
		said_n++;
		pthread_mutex_unlock(&said_mu);
	}
}

struct lossy_ctx {
	double t0, limit;
	volatile uint64_t done;
	volatile bool over;		/* the limit passed: figures taken */
	volatile bool finished;
	struct relay *relay;
	struct link *host;
	struct link_stats hs;		/* at the limit */
	double secs;
};

/* Takes the figures when the limit passes and silences the line so that
 * the download gives up within its (short) reply and reconnect timeouts. */
static void *lossy_watchdog(void *arg)
{
	struct lossy_ctx *c = arg;

	while (!c->finished && now_s() - c->t0 < c->limit)
		usleep(20000);
	if (c->finished)
		return NULL;
	link_get_stats(c->host, &c->hs);
	c->secs = now_s() - c->t0;
	c->over = true;
	relay_set_paused(c->relay, true);
	return NULL;
}

static int lossy_progress(const struct transfer_progress *p, void *ctx)
{
	struct lossy_ctx *c = ctx;

	if (!c->over)
		c->done = p->done;
	return c->over;
}

/* Downloads `bytes` of src through a relay with the given rates; a limit
 * > 0 cancels the download after that many seconds. */
static int lossy_run(const char *src, const char *dst, double rate, uint64_t bytes, double limit,
		     struct lossy_row *row)
{
	char dir[64] = "/tmp/bench_link_XXXXXX", cmd[128];
	struct relay_opts ro = { .corrupt_rate = rate, .drop_rate = rate, .dup_rate = rate, .seed = 11 };
	struct errbuf eb = { { 0 } };
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result res = { 0 };
	struct lossy_ctx c = { .limit = limit };
	struct link_stats hs, ss;
	struct tstation ts;
	struct relay *r;
	struct link *st, *host;
	pthread_t wd;
	int rc;

	if (!mkdtemp(dir) || !(r = relay_new(dir, &ro, &eb)))
		return -1;
	/* BENCH_LINK_NARROW=1: both ends as 1.2 peers (the 1024-frame window) */
	hc.test_narrow_window = sc.test_narrow_window = getenv("BENCH_LINK_NARROW") != NULL;
	st = link_open(transport_tty_open(relay_path(r, 0), 4000000, &eb), &sc, &eb);
	host = link_open(transport_tty_open(relay_path(r, 1), 4000000, &eb), &hc, &eb);
	if (!st || !host || tstation_start(&ts, st, "bench", src) < 0) {
		fprintf(stderr, "bench_link: lossy setup failed: %s\n", eb.msg);
		link_close(host);
		link_close(st);
		relay_free(r);
		return -1;
	}
	/* at 1e-2 the handshake itself may not get through: the download's
	 * own wait is then bounded by the limit like the rest */
	if (limit <= 0 && link_wait_connected(host, 20000, &eb) < 0) {
		fprintf(stderr, "bench_link: lossy setup failed: %s\n", eb.msg);
		tstation_stop(&ts);
		link_close(host);
		link_close(st);
		relay_free(r);
		return -1;
	}
	o.compress = false;
	o.chunk = 1 << 20;
	if (limit > 0) {	/* progress in small steps; give up soon once silenced */
		o.chunk = 64 << 10;
		o.stall_timeout_ms = 5000;
		/* the first session may take long to come up on such a line;
		 * once silenced at the limit, the download ends within this */
		o.reconnect_timeout_ms = 15000;
		o.max_reconnects = 4;
	}
	o.progress = lossy_progress;
	o.ctx = &c;
	c.relay = r;
	c.host = host;
	c.t0 = now_s();
	struct rusage ru0, ru1;
	getrusage(RUSAGE_SELF, &ru0);
	if (limit > 0)
		pthread_create(&wd, NULL, lossy_watchdog, &c);
	rc = transfer_download(host, "bench", dst, &o, &res, &eb);
	c.finished = true;
	if (limit > 0)
		pthread_join(wd, NULL);
	row->secs = c.over ? c.secs : now_s() - c.t0;
	getrusage(RUSAGE_SELF, &ru1);
	row->cpu_s = (ru1.ru_utime.tv_sec - ru0.ru_utime.tv_sec) + (ru1.ru_stime.tv_sec - ru0.ru_stime.tv_sec) +
		     ((ru1.ru_utime.tv_usec - ru0.ru_utime.tv_usec) + (ru1.ru_stime.tv_usec - ru0.ru_stime.tv_usec)) / 1e6;
	row->bytes = bytes;
	row->finished = rc == 0 && !c.over;
	row->done = row->finished ? bytes : c.done;
	row->mib_s = row->done / 1048576.0 / row->secs;
	if (c.over || (limit > 0 && rc < 0)) {
		/* stopped at the limit, or gave up on its own within it: the
		 * figures say how far it got and what the link measured */
		if (rc < 0 && !c.over)
			fprintf(stderr, "bench_link: lossy download at %g gave up: %s\n", rate, eb.msg);
		rc = 0;
	}
	if (rc < 0)
		fprintf(stderr, "bench_link: lossy download at %g failed: %s\n", rate, eb.msg);
	link_get_stats(host, &hs);
	if (c.over)
		hs = c.hs;
	link_get_stats(st, &ss);
	row->measured = hs.line_error_rate;
	row->payload = ss.cur_payload;
	row->retrans = ss.retransmissions + hs.retransmissions;
	row->window = ss.window ? ss.window : hs.window;
	row->window_full = row->secs > 0 ? ss.window_full_us / 1e6 / row->secs : 0;
	row->acks_sent = hs.acks_sent;
	row->ack_bytes = hs.acks_sent ? (double)hs.ack_payload_bytes / hs.acks_sent : 0;
	row->acks_arrived = hs.acks_sent ? (double)ss.acks_received / hs.acks_sent : 0;
	row->wire_bytes = ss.bytes_sent;
	row->resyncs = hs.resyncs;
	row->bad_crc = hs.bad_crc;
	if (getenv("BENCH_LINK_DEBUG"))
		fprintf(stderr, "  rate %g: %.2f s, cpu %.2f s; station retrans %llu (fast %llu) frames_sent %llu bytes_sent %llu; host retrans %llu "
			"frames_sent %llu frames_rx %llu dup %llu oow %llu resyncs %llu badcrc %llu garbage %llu; st badcrc %llu resyncs %llu frames_rx %llu; probes %llu/%llu stalls %llu/%llu srtt %u/%u; window full %.0f ms of %.0f, spare copies %llu; window %u/%u frames, acks %llu/%llu sent (mean %.0f/%.0f payload bytes), %llu/%llu received, %llu/%llu undecodable; writes %llu/%llu; station repeats %llu bytes, %llu pieces\n",
			rate, row->secs, row->cpu_s, (unsigned long long)ss.retransmissions, (unsigned long long)ss.fast_retransmissions,
			(unsigned long long)ss.frames_sent, (unsigned long long)ss.bytes_sent,
			(unsigned long long)hs.retransmissions, (unsigned long long)hs.frames_sent,
			(unsigned long long)hs.frames_received, (unsigned long long)hs.duplicates_dropped,
			(unsigned long long)hs.out_of_window, (unsigned long long)hs.resyncs,
			(unsigned long long)hs.bad_crc, (unsigned long long)hs.garbage_bytes,
			(unsigned long long)ss.bad_crc, (unsigned long long)ss.resyncs,
			(unsigned long long)ss.frames_received, (unsigned long long)ss.probes,
			(unsigned long long)hs.probes, (unsigned long long)ss.stalled_frames,
			(unsigned long long)hs.stalled_frames, ss.srtt_us, hs.srtt_us,
			ss.window_full_us / 1e3, row->secs * 1e3, (unsigned long long)ss.spare_copies,
			ss.window, hs.window, (unsigned long long)ss.acks_sent, (unsigned long long)hs.acks_sent,
			ss.acks_sent ? (double)ss.ack_payload_bytes / ss.acks_sent : 0,
			hs.acks_sent ? (double)hs.ack_payload_bytes / hs.acks_sent : 0,
			(unsigned long long)ss.acks_received, (unsigned long long)hs.acks_received,
			(unsigned long long)ss.bad_acks, (unsigned long long)hs.bad_acks,
			(unsigned long long)ss.writes, (unsigned long long)hs.writes,
			(unsigned long long)ss.retrans_bytes, (unsigned long long)ss.piece_frames);
	tstation_stop(&ts);
	link_close(host);
	link_close(st);
	relay_free(r);
	unlink(dst);
	snprintf(cmd, sizeof(cmd), "rm -rf %s %s.part %s.part.json", dir, dst, dst);
	if (system(cmd) != 0)
		fprintf(stderr, "bench_link: cannot clean %s\n", dir);
	return rc == 0 ? 0 : -1;
}

/* BENCH_LINK_LOSSY_RATES="0.001 0.01" runs only those lossy rows. */
static bool rate_listed(double rate)
{
	char buf[128], *save = NULL;

	snprintf(buf, sizeof(buf), "%s", getenv("BENCH_LINK_LOSSY_RATES"));
	for (char *t = strtok_r(buf, " ,", &save); t; t = strtok_r(NULL, " ,", &save))
		if (fabs(strtod(t, NULL) - rate) < 1e-9)
			return true;
	return false;
}

/* Fills rows[0..2] (1e-4, 1e-3, 1e-2) and *clean; returns 0 when every goal is met. */
static int lossy_bench(const char *dir, struct lossy_row rows[3], double *clean)
{
	char src[256], dst[256];
	struct lossy_row c = { 0 };
	static const double rates[3] = { 1e-4, 1e-3, 1e-2 };
	static const double goals[3] = { 0.7, 0.3, 0.02 };
	int bad = 0;

	log_set_tap(said_tap, NULL);
	snprintf(src, sizeof(src), "%s/bench_lossy_%d.src", dir, (int)getpid());
	snprintf(dst, sizeof(dst), "%s/bench_lossy_%d.dst", dir, (int)getpid());
	if (tfile_make(src, LOSSY_BYTES, 5, false) < 0)
		return -1;
	*clean = 0;
	for (int i = 0; i < 3; i++) {
		struct lossy_row *w = &rows[i];
		memset(w, 0, sizeof(*w));
		w->rate = rates[i];
		w->goal = goals[i];
		if (getenv("BENCH_LINK_LOSSY_RATES") && !rate_listed(rates[i])) {
			w->ok = true;	/* not asked for: not judged */
			snprintf(w->verdict, sizeof(w->verdict), "not run (BENCH_LINK_LOSSY_RATES)");
			continue;
		}
		if (i == 2)
			truncate(src, UNUSABLE_BYTES);
		/* the clean line right before and after each lossy one: the
		 * ratio compares runs under the same load (machines are shared) */
		bool need_clean = i < 2 || rows[1].clean_mib_s <= 0;
		if (need_clean && (lossy_run(src, dst, 0, LOSSY_BYTES, 0, &c) < 0 || !c.finished)) {
			unlink(src);
			return -1;
		}
		w->clean_mib_s = need_clean ? c.mib_s : rows[1].clean_mib_s;
		said_n = 0;
		if (lossy_run(src, dst, w->rate, i == 2 ? UNUSABLE_BYTES : LOSSY_BYTES,
			      i == 2 ? UNUSABLE_LIMIT_S : 0, w) < 0) {
			snprintf(w->verdict, sizeof(w->verdict), "download failed");
			bad = 1;
			continue;
		}
		if (i < 2) {
			if (lossy_run(src, dst, 0, LOSSY_BYTES, 0, &c) < 0 || !c.finished) {
				unlink(src);
				return -1;
			}
			w->clean_mib_s = (w->clean_mib_s + c.mib_s) / 2;
			*clean += w->clean_mib_s / 2;
		}
		w->ratio = w->mib_s / w->clean_mib_s;
		if (w->ratio >= w->goal && (w->finished || i == 2)) {
			w->ok = true;
			snprintf(w->verdict, sizeof(w->verdict), "goodput %.3f of the clean line (goal %.2f)",
				 w->ratio, w->goal);
		} else if (i == 2 && w->measured >= 0.5 * w->rate && said_n) {
			/* the line is unusable and the link said so, naming the rate */
			w->ok = true;
			snprintf(w->verdict, sizeof(w->verdict),
				 "line unusable (within %.0f s): the link measured %.2g byte errors per byte "
				 "and said so %u times (goodput %.3f)", w->secs, w->measured, said_n, w->ratio);
			printf("  the link said: %s\n", said);
		} else {
			snprintf(w->verdict, sizeof(w->verdict), "GOAL MISSED: goodput %.3f of the clean line, "
				 "goal %.2f (measured error rate %.2g)", w->ratio, w->goal, w->measured);
			bad = 1;
		}
		printf("lossy %g: %.2f MiB/s (clean %.2f), %s; payload %u, %llu retransmissions, %llu resyncs; "
		       "window %u frames, full %.0f %% of the time; %llu acks of %.0f bytes, %.0f %% arrived; "
		       "%.1f MB on the wire, cpu %.2f s\n",
		       w->rate, w->mib_s, w->clean_mib_s, w->verdict, w->payload, (unsigned long long)w->retrans,
		       (unsigned long long)w->resyncs, w->window, 100 * w->window_full,
		       (unsigned long long)w->acks_sent, w->ack_bytes, 100 * w->acks_arrived, w->wire_bytes / 1e6,
		       w->cpu_s);
	}
	unlink(src);
	return bad;
}

int main(int argc, char **argv)
{
	const char *out = argc > 1 ? argv[1] : "link.json";
	const char *dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
	char src[256], dst[256];
	struct result pr, pz, sr, sz, pe, se;
	struct lossy_row lr[3];
	double lossy_clean = 0;
	int lossy_bad;
	double pty_raw, pty_raw64k, sock_raw;
	int sv[2], m, s, rc = 0;
	FILE *f;

	setvbuf(stdout, NULL, _IOLBF, 0);
	log_set_level(LOG_LVL_WARN);
	if (noise_keypair_generate(&host_trust.self) < 0 || noise_keypair_generate(&station_trust.self) < 0 ||
	    keylist_add(&host_trust.peers, station_trust.self.pub, "bench-station") < 0 ||
	    keylist_add(&station_trust.peers, host_trust.self.pub, "bench-host") < 0)
		return 1;
	snprintf(src, sizeof(src), "%s/bench_link_%d.src", dir, (int)getpid());
	snprintf(dst, sizeof(dst), "%s/bench_link_%d.dst", dir, (int)getpid());
	if (tfile_make(src, BENCH_BYTES, 3, true) < 0) {
		fprintf(stderr, "bench_link: cannot write %s\n", src);
		return 1;
	}

	if (getenv("BENCH_LINK_LOSSY_ONLY")) {	/* a quicker run while working on the link */
		unlink(src);
		lossy_bad = lossy_bench(dir, lr, &lossy_clean);
		f = fopen(out, "w");
		if (!f)
			return 1;
		fprintf(f, "{\n  \"lossy_clean_mib_s\": %.2f,\n  \"lossy_ok\": %s\n}\n", lossy_clean,
			lossy_bad ? "false" : "true");
		fclose(f);
		return lossy_bad ? 1 : 0;
	}
	/* pty: the link, then plain bytes in the link's own write sizes (like
	 * with like: a tty's cost is per write), and in 64 KiB writes */
	struct transport *a, *b;
	if (pty_pair(&a, &b, NULL, NULL) < 0)
		return 1;
	rc |= run_download(a, b, src, dst, false, &pr);
	pty_pair(NULL, NULL, &m, &s);
	pty_raw = raw_speed(m, s, BENCH_BYTES, (size_t)(pr.write_size + 0.5));
	close(m);
	close(s);
	pty_pair(NULL, NULL, &m, &s);
	pty_raw64k = raw_speed(m, s, BENCH_BYTES, 65536);
	close(m);
	close(s);
	pty_pair(&a, &b, NULL, NULL);
	rc |= run_download(a, b, src, dst, true, &pz);
	encrypted = true;	/* the same download between paired links */
	pty_pair(&a, &b, NULL, NULL);
	rc |= run_download(a, b, src, dst, false, &pe);
	encrypted = false;

	/* socketpair */
	socketpair(AF_UNIX, SOCK_STREAM, 0, sv);
	sock_raw = raw_speed(sv[0], sv[1], BENCH_BYTES, 65536);
	close(sv[0]);
	close(sv[1]);
	socketpair(AF_UNIX, SOCK_STREAM, 0, sv);
	rc |= run_download(transport_fd_new(sv[0], sv[0], "station"), transport_fd_new(sv[1], sv[1], "host"),
			   src, dst, false, &sr);
	socketpair(AF_UNIX, SOCK_STREAM, 0, sv);
	rc |= run_download(transport_fd_new(sv[0], sv[0], "station"), transport_fd_new(sv[1], sv[1], "host"),
			   src, dst, true, &sz);
	encrypted = true;
	socketpair(AF_UNIX, SOCK_STREAM, 0, sv);
	rc |= run_download(transport_fd_new(sv[0], sv[0], "station"), transport_fd_new(sv[1], sv[1], "host"),
			   src, dst, false, &se);
	encrypted = false;
	unlink(src);

	lossy_bad = lossy_bench(dir, lr, &lossy_clean);

	f = fopen(out, "w");
	if (!f) {
		fprintf(stderr, "bench_link: %s: %s\n", out, strerror(errno));
		return 1;
	}
	fprintf(f, "{\n  \"bytes\": %llu,\n", (unsigned long long)BENCH_BYTES);
	fprintf(f, "  \"pty_mib_s\": %.1f,\n  \"pty_raw_mib_s\": %.1f,\n  \"pty_ratio\": %.3f,\n",
		pr.mib_s, pty_raw, pr.mib_s / pty_raw);
	fprintf(f, "  \"pty_raw_write_bytes\": %.0f,\n  \"pty_raw_64k_mib_s\": %.1f,\n",
		pr.write_size, pty_raw64k);
	fprintf(f, "  \"socket_mib_s\": %.1f,\n  \"socket_raw_mib_s\": %.1f,\n  \"socket_ratio\": %.3f,\n",
		sr.mib_s, sock_raw, sr.mib_s / sock_raw);
	fprintf(f, "  \"overhead_pct\": %.3f,\n  \"socket_overhead_pct\": %.3f,\n", pr.overhead_pct, sr.overhead_pct);
	fprintf(f, "  \"pty_zstd_mib_s\": %.1f,\n  \"pty_zstd_wire_ratio\": %.3f,\n", pz.mib_s, pz.wire_ratio);
	fprintf(f, "  \"socket_zstd_mib_s\": %.1f,\n  \"socket_zstd_wire_ratio\": %.3f,\n", sz.mib_s, sz.wire_ratio);
	fprintf(f, "  \"pty_encrypted_mib_s\": %.1f,\n  \"pty_encrypted_over_plain\": %.3f,\n",
		pe.mib_s, pe.mib_s / pr.mib_s);
	fprintf(f, "  \"socket_encrypted_mib_s\": %.1f,\n  \"socket_encrypted_over_plain\": %.3f,\n",
		se.mib_s, se.mib_s / sr.mib_s);
	fprintf(f, "  \"retransmissions\": %llu,\n  \"fast_retransmissions\": %llu,\n",
		(unsigned long long)(pr.retrans + pz.retrans + sr.retrans + sz.retrans),
		(unsigned long long)(pr.fast + pz.fast + sr.fast + sz.fast));
	/* The socket's raw path is a kernel memcpy (GB/s); a download also
	 * reads, SHA-256-hashes and writes every byte, so it is CPU-bound there. */
	fprintf(f, "  \"goal_ratio\": 0.8,\n  \"goal_overhead_pct\": 2.0,\n");
	fprintf(f, "  \"lossy_clean_mib_s\": %.2f,\n  \"lossy\": [\n", lossy_clean);
	for (int i = 0; i < 3; i++)
		fprintf(f, "    { \"flip_drop_dup_rate\": %g, \"mib_s\": %.3f, \"ratio\": %.4f, \"goal_ratio\": %g, "
			"\"clean_mib_s\": %.3f, \"bytes\": %llu, \"done\": %llu, \"seconds\": %.1f, \"finished\": %s, "
			"\"measured_error_rate\": %.3g, \"final_payload\": %u, \"retransmissions\": %llu, "
			"\"host_resyncs\": %llu, \"window_frames\": %u, \"window_full_fraction\": %.3f, "
			"\"host_acks\": %llu, \"ack_mean_bytes\": %.1f, \"acks_arrived_fraction\": %.3f, "
			"\"station_wire_bytes\": %llu, \"cpu_s\": %.2f, \"ok\": %s, \"verdict\": \"%s\" }%s\n",
			lr[i].rate, lr[i].mib_s, lr[i].ratio, lr[i].goal, lr[i].clean_mib_s,
			(unsigned long long)lr[i].bytes,
			(unsigned long long)lr[i].done, lr[i].secs, lr[i].finished ? "true" : "false",
			lr[i].measured, lr[i].payload, (unsigned long long)lr[i].retrans,
			(unsigned long long)lr[i].resyncs, lr[i].window, lr[i].window_full,
			(unsigned long long)lr[i].acks_sent, lr[i].ack_bytes, lr[i].acks_arrived,
			(unsigned long long)lr[i].wire_bytes, lr[i].cpu_s, lr[i].ok ? "true" : "false", lr[i].verdict,
			i < 2 ? "," : "");
	fprintf(f, "  ],\n  \"lossy_ok\": %s,\n", lossy_bad ? "false" : "true");
	fprintf(f, "  \"pty_ok\": %s,\n  \"socket_ok\": %s,\n  \"overhead_ok\": %s,\n  \"errors\": %d\n}\n",
		pr.mib_s >= 0.8 * pty_raw ? "true" : "false", sr.mib_s >= 0.8 * sock_raw ? "true" : "false",
		pr.overhead_pct <= 2.0 && sr.overhead_pct <= 2.0 ? "true" : "false", rc ? 1 : 0);
	fclose(f);
	printf("pty %.1f MiB/s (raw in its %.0f-byte writes %.1f, %.2f; in 64 KiB writes %.1f), socket %.1f MiB/s (raw %.1f, %.2f), overhead %.3f %%, "
	       "zstd: pty %.1f socket %.1f MiB/s (wire %.2f)\n", pr.mib_s, pr.write_size, pty_raw,
	       pr.mib_s / pty_raw, pty_raw64k,
	       sr.mib_s, sock_raw, sr.mib_s / sock_raw, pr.overhead_pct, pz.mib_s, sz.mib_s, pz.wire_ratio);
	printf("encrypted (paired links): pty %.1f MiB/s (%.2f of plaintext), socket %.1f MiB/s (%.2f)\n",
	       pe.mib_s, pe.mib_s / pr.mib_s, se.mib_s, se.mib_s / sr.mib_s);
	if (lossy_bad)
		fprintf(stderr, "bench_link: lossy-line goal missed (or a lossy run failed): see %s\n", out);
	return rc || lossy_bad ? 1 : 0;
}
