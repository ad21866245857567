/* bench_download.c - scan download speed (link + transfer layers) over emulated USB and over a pty, beside raw bytes over the same paths in the same run; and a scan-sized download over a paced 921600-baud line, clean and lossy, as a fraction of the line's raw rate. */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <pty.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "common/link.h"
#include "common/link_trust.h"
#include "common/log.h"
#include "common/transfer.h"
#include "common/transport.h"
#include "host/station/usb_transport.h"
#include "tests/support/pty_relay.h"
#include "tests/support/usb_emu.h"

#define BENCH_BYTES   (100u * 1000 * 1000)
#define BENCH_BAUD    4000000u	/* pty: accepted, not enforced; sets the link's frame cap */
#define BENCH_RUNS    3		/* each figure: best of this many (the machine is shared) */
#define SERIAL_BAUD   921600u	/* the station's default line, paced by the relay */
#define SERIAL_BYTES  1572880u	/* a 2048 x 256 RGB scan */
#define SERIAL_LOSS   1e-3	/* lossy line: probability a byte is lost */

/* Paired keys for the encrypted runs (issue 11: Noise KK, every message a
 * record); NULL trusts: the plaintext link. */
static struct link_trust host_trust, station_trust;

/* One download over a relay paced to SERIAL_BAUD (raw: baud / 10 bytes/s
 * each way), uncompressed, with byte loss `loss`. */
struct serial_fig {
	int ok;
	double seconds, goodput_frac;
	uint64_t wire_bytes, retransmissions, dropped;
	uint32_t reconnects;
};

static double now_s(void);

static void bench_serial(const char *dir, const char *src, const char *dst, double loss,
			 bool encrypted, struct serial_fig *f)
{
	struct relay_opts ro = { .rate_bps = SERIAL_BAUD / 10.0, .drop_rate = loss, .seed = 11 };
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { "" };
	struct relay_stats rs;
	struct link_stats hs, ss;
	struct tstation ts;
	struct relay *rel = relay_new(dir, &ro, &eb);
	struct link *sl = NULL, *hl = NULL;
	double t0;

	memset(f, 0, sizeof(*f));
	hc.trust = encrypted ? &host_trust : NULL;
	sc.trust = encrypted ? &station_trust : NULL;
	if (rel) {
		sl = link_open(transport_tty_open(relay_path(rel, 0), SERIAL_BAUD, &eb), &sc, &eb);
		hl = link_open(transport_tty_open(relay_path(rel, 1), SERIAL_BAUD, &eb), &hc, &eb);
	}
	if (!sl || !hl || tstation_start(&ts, sl, "scan-1", src) < 0) {
		fprintf(stderr, "bench serial: setup failed: %s\n", eb.msg);
		goto out;
	}
	o.compress = false;
	o.line_bps = SERIAL_BAUD / 10;
	t0 = now_s();
	if (link_wait_connected(hl, 10000, &eb) == 0 &&
	    transfer_download(hl, "scan-1", dst, &o, &r, &eb) == 0 && !strcmp(r.sha256, ts.sha)) {
		f->ok = 1;
		f->seconds = now_s() - t0;
		f->goodput_frac = SERIAL_BYTES / f->seconds / (SERIAL_BAUD / 10.0);
		f->reconnects = r.reconnects;
	} else {
		fprintf(stderr, "bench serial (loss %g): download failed: %s\n", loss, eb.msg);
	}
	link_get_stats(hl, &hs);
	link_get_stats(sl, &ss);
	relay_get_stats(rel, &rs);
	f->wire_bytes = rs.bytes[0] + rs.bytes[1];
	f->retransmissions = ss.retransmissions;
	f->dropped = rs.dropped;
	(void)hs;
	tstation_stop(&ts);
out:
	unlink(dst);
	link_close(hl);
	link_close(sl);
	relay_free(rel);
}

static void put_serial(FILE *o, const char *name, const struct serial_fig *f, double loss, int last)
{
	fprintf(o, "    \"%s\": { \"ok\": %s, \"baud\": %u, \"byte_loss\": %g, \"bytes\": %u, "
		"\"seconds\": %.3f, \"goodput_fraction_of_raw\": %.3f, \"line_bytes_both_ways\": %llu, "
		"\"bytes_lost\": %llu, \"retransmissions\": %llu, \"reconnects\": %u }%s\n", name,
		f->ok ? "true" : "false", SERIAL_BAUD, loss, SERIAL_BYTES, f->seconds, f->goodput_frac,
		(unsigned long long)f->wire_bytes, (unsigned long long)f->dropped,
		(unsigned long long)f->retransmissions, f->reconnects, last ? "" : ",");
	printf("%-22s %s %7.3f s  goodput %.1f%% of the %u-baud line's raw %.1f kB/s  (%llu bytes lost, "
	       "%llu retransmissions)\n", name, f->ok ? "ok  " : "FAIL", f->seconds, 100 * f->goodput_frac,
	       SERIAL_BAUD, SERIAL_BAUD / 10e3, (unsigned long long)f->dropped,
	       (unsigned long long)f->retransmissions);
}

struct figure {
	double seconds;
	int ok;
	char sha[SHA256_HEX];
};

/* Keeps the best successful run in best and every run's seconds in all. */
struct series {
	struct figure best;
	double all[BENCH_RUNS];
	int n, failed;
};

static void series_add(struct series *s, const struct figure *f)
{
	s->all[s->n++] = f->ok ? f->seconds : -1;
	if (!f->ok)
		s->failed = 1;
	else if (!s->best.ok || f->seconds < s->best.seconds)
		s->best = *f;
}

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

/* Downloads scan-1 (src) over host/station links; fills f. encrypted: the
 * two links trust each other (KK session, records). */
static void bench_link(struct transport *ht, struct transport *st, const char *src, const char *dst,
		       const char *what, bool encrypted, struct figure *f)
{
	struct link_config hc = LINK_CONFIG_INIT(LINK_ROLE_HOST), sc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	hc.trust = encrypted ? &host_trust : NULL;
	sc.trust = encrypted ? &station_trust : NULL;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { "" };
	struct tstation ts;
	struct link *sl = link_open(st, &sc, &eb), *hl = link_open(ht, &hc, &eb);
	double t0;

	memset(f, 0, sizeof(*f));
	if (!sl || !hl || tstation_start(&ts, sl, "scan-1", src) < 0) {
		fprintf(stderr, "bench %s: setup failed: %s\n", what, eb.msg);
		link_close(hl);
		link_close(sl);
		return;
	}
	struct link_peer peer;

	if (link_wait_connected(hl, 10000, &eb) < 0) {
		fprintf(stderr, "bench %s: no session: %s\n", what, eb.msg);
	} else if (link_get_peer(hl, &peer) < 0 || peer.paired != encrypted) {
		fprintf(stderr, "bench %s: the session is %s\n", what, encrypted ? "not encrypted" : "encrypted");
	} else {
		o.compress = false;	/* the file is incompressible: measure the path, not zstd */
		t0 = now_s();
		if (transfer_download(hl, "scan-1", dst, &o, &r, &eb) == 0 && !strcmp(r.sha256, ts.sha)) {
			f->seconds = now_s() - t0;
			f->ok = 1;
			snprintf(f->sha, sizeof(f->sha), "%s", r.sha256);
		} else {
			fprintf(stderr, "bench %s: download failed: %s\n", what, eb.msg);
		}
	}
	unlink(dst);
	tstation_stop(&ts);
	link_close(hl);
	link_close(sl);
}

struct writer {
	int fd;
	size_t n;
	const uint8_t *src;
};

static void *write_all_thread(void *arg)
{
	struct writer *w = arg;
	size_t off = 0;

	while (off < w->n) {
		struct pollfd p = { .fd = w->fd, .events = POLLOUT };
		ssize_t r;

		if (poll(&p, 1, 5000) <= 0)
			break;
		r = write(w->fd, w->src + (off % (1 << 20)), w->n - off < 65536 ? w->n - off : 65536);
		if (r < 0 && (errno == EAGAIN || errno == EINTR))
			continue;
		if (r <= 0)
			break;
		off += (size_t)r;
	}
	return NULL;
}

/* Raw bytes over the emulated USB: the station end writes, the host's libusb transport reads. */
static void bench_usb_raw(struct usb_emu *emu, const uint8_t *pattern, struct figure *f)
{
	struct errbuf eb = { "" };
	struct transport *t = usb_transport_open(NULL, &eb);
	struct writer w = { .fd = usb_emu_station_fd(emu), .n = BENCH_BYTES, .src = pattern };
	static uint8_t buf[1 << 16];
	pthread_t thr;
	size_t got = 0;
	double t0;

	memset(f, 0, sizeof(*f));
	if (!t) {
		fprintf(stderr, "bench usb raw: %s\n", eb.msg);
		return;
	}
	t0 = now_s();
	pthread_create(&thr, NULL, write_all_thread, &w);
	while (got < BENCH_BYTES) {
		ssize_t r = t->read(t, buf, sizeof(buf), 5000);

		if (r <= 0)
			break;
		got += (size_t)r;
	}
	pthread_join(thr, NULL);
	f->seconds = now_s() - t0;
	f->ok = got == BENCH_BYTES;
	transport_close(t);
}

/* Raw bytes through a pty: the master writes, the raw-mode slave reads. */
static void bench_pty_raw(const uint8_t *pattern, struct figure *f)
{
	int m, s;
	struct termios tio;
	struct writer w;
	static uint8_t buf[1 << 16];
	pthread_t thr;
	size_t got = 0;
	double t0;

	memset(f, 0, sizeof(*f));
	if (openpty(&m, &s, NULL, NULL, NULL) < 0)
		return;
	tcgetattr(s, &tio);
	cfmakeraw(&tio);
	tcsetattr(s, TCSANOW, &tio);
	w = (struct writer){ .fd = m, .n = BENCH_BYTES, .src = pattern };
	t0 = now_s();
	pthread_create(&thr, NULL, write_all_thread, &w);
	while (got < BENCH_BYTES) {
		struct pollfd p = { .fd = s, .events = POLLIN };
		ssize_t r;

		if (poll(&p, 1, 5000) <= 0)
			break;
		r = read(s, buf, sizeof(buf));
		if (r <= 0)
			break;
		got += (size_t)r;
	}
	pthread_join(thr, NULL);
	f->seconds = now_s() - t0;
	f->ok = got == BENCH_BYTES;
	close(m);
	close(s);
}

static void put_fig(FILE *o, const char *name, const struct series *s, int last)
{
	const struct figure *f = &s->best;
	int ok = f->ok && !s->failed;
	double mbs = ok && f->seconds > 0 ? BENCH_BYTES / f->seconds / 1e6 : 0.0;

	fprintf(o, "    \"%s\": { \"ok\": %s, \"seconds\": %.3f, \"mb_per_s\": %.2f, \"runs_s\": [", name,
		ok ? "true" : "false", f->seconds, mbs);
	for (int i = 0; i < s->n; i++)
		fprintf(o, "%s%.3f", i ? ", " : "", s->all[i]);
	fprintf(o, "] }%s\n", last ? "" : ",");
	printf("%-22s %s best %7.3f s %8.2f MB/s  (runs:", name, ok ? "ok  " : "FAIL", f->seconds, mbs);
	for (int i = 0; i < s->n; i++)
		printf(" %.3f", s->all[i]);
	printf(")\n");
}

int main(int argc, char **argv)
{
	char dir[64] = "/tmp/bench_download_XXXXXX", src[128], dst[128], cmd[160];
	struct series usb_link = { 0 }, usb_raw = { 0 }, pty_link = { 0 }, pty_raw = { 0 };
	struct series usb_enc = { 0 }, pty_enc = { 0 };
	struct serial_fig ser_clean, ser_lossy, ser_enc;
	char ssrc[128];
	struct figure fig;
	struct errbuf eb = { "" };
	uint8_t *pattern = malloc(1 << 20);
	UMockdevTestbed *tb;
	struct usb_emu *emu;
	FILE *o;

	bool serial_only = argc == 3 && !strcmp(argv[2], "--serial-only");

	if ((argc != 2 && !serial_only) || !pattern) {
		fprintf(stderr, "usage: bench_download OUT.json [--serial-only]\n");
		return 2;
	}
	log_set_level(LOG_LVL_WARN);
	if (noise_keypair_generate(&host_trust.self) < 0 || noise_keypair_generate(&station_trust.self) < 0 ||
	    keylist_add(&host_trust.peers, station_trust.self.pub, "bench-station") < 0 ||
	    keylist_add(&station_trust.peers, host_trust.self.pub, "bench-host") < 0)
		return 1;
	for (int i = 0; i < 1 << 20; i++)
		pattern[i] = (uint8_t)(i * 2654435761u >> 24);
	if (!mkdtemp(dir))
		return 1;
	snprintf(src, sizeof(src), "%s/scan.ppm", dir);
	snprintf(dst, sizeof(dst), "%s/got.ppm", dir);
	if (!serial_only && tfile_make(src, BENCH_BYTES, 42, false) < 0)
		return 1;
	if (serial_only)
		goto serial;

	/* emulated USB: libusb host transport <-> umockdev usbfs <-> pipe <-> station link */
	tb = umockdev_testbed_new();
	emu = usb_emu_new(tb, NULL);
	if (!emu)
		return 1;
	for (int run = 0; run < BENCH_RUNS; run++) {
		struct transport *ht = usb_transport_open(NULL, &eb);

		if (!ht) {
			fprintf(stderr, "bench: %s\n", eb.msg);
			return 1;
		}
		bench_link(ht, usb_emu_station_transport(emu), src, dst, "usb", false, &fig);
		series_add(&usb_link, &fig);
		if (!(ht = usb_transport_open(NULL, &eb))) {
			fprintf(stderr, "bench: %s\n", eb.msg);
			return 1;
		}
		bench_link(ht, usb_emu_station_transport(emu), src, dst, "usb encrypted", true, &fig);
		series_add(&usb_enc, &fig);
		bench_usb_raw(emu, pattern, &fig);
		series_add(&usb_raw, &fig);
	}
	usb_emu_free(emu);
	g_object_unref(tb);

	/* pty: station link on the master, host link on the raw slave */
	for (int run = 0; run < BENCH_RUNS; run++) {
		int m, s;
		char slave[64];

		memset(&fig, 0, sizeof(fig));
		if (openpty(&m, &s, slave, NULL, NULL) == 0) {
			struct transport *pt = transport_tty_open(slave, BENCH_BAUD, &eb);

			if (pt)
				bench_link(pt, transport_fd_new(m, m, "pty-master"), src, dst, "pty", false, &fig);
			else
				fprintf(stderr, "bench pty: %s\n", eb.msg);
			close(s);
		}
		series_add(&pty_link, &fig);
		memset(&fig, 0, sizeof(fig));
		if (openpty(&m, &s, slave, NULL, NULL) == 0) {
			struct transport *pt = transport_tty_open(slave, BENCH_BAUD, &eb);

			if (pt)
				bench_link(pt, transport_fd_new(m, m, "pty-master"), src, dst, "pty encrypted",
					   true, &fig);
			else
				fprintf(stderr, "bench pty: %s\n", eb.msg);
			close(s);
		}
		series_add(&pty_enc, &fig);
		bench_pty_raw(pattern, &fig);
		series_add(&pty_raw, &fig);
	}

serial:
	/* a scan-sized download on the station's default serial line */
	snprintf(ssrc, sizeof(ssrc), "%s/serial.ppm", dir);
	if (tfile_make(ssrc, SERIAL_BYTES, 43, false) < 0)
		return 1;
	bench_serial(dir, ssrc, dst, 0, false, &ser_clean);
	bench_serial(dir, ssrc, dst, 0, true, &ser_enc);
	bench_serial(dir, ssrc, dst, SERIAL_LOSS, false, &ser_lossy);

	o = fopen(argv[1], "w");
	if (!o)
		return 1;
	fprintf(o, "{\n  \"bench\": \"download\",\n  \"bytes\": %u,\n", BENCH_BYTES);
	fprintf(o, "  \"note\": \"link+transfer: transfer_download of an incompressible scan, SHA-256 verified; "
		   "raw: plain bytes over the same path in the same run; serial_*: one 1.5 MB uncompressed "
		   "download over a pty relay paced to 921600 baud (92160 bytes/s each way), clean and with "
		   "1e-3 of the bytes lost, seconds from the handshake, goodput = bytes / seconds / 92160\",\n");
	fprintf(o, "  \"runs\": %d,\n  \"sha256\": \"%s\",\n  \"results\": {\n", BENCH_RUNS, usb_link.best.sha);
	if (!serial_only) {
		put_fig(o, "usb_link_transfer", &usb_link, 0);
		put_fig(o, "usb_link_transfer_encrypted", &usb_enc, 0);
		put_fig(o, "usb_raw_bulk", &usb_raw, 0);
		put_fig(o, "pty_link_transfer", &pty_link, 0);
		put_fig(o, "pty_link_transfer_encrypted", &pty_enc, 0);
		put_fig(o, "pty_raw", &pty_raw, 0);
	}
	put_serial(o, "serial_921600_raw", &ser_clean, 0, 0);
	put_serial(o, "serial_921600_encrypted", &ser_enc, 0, 0);
	put_serial(o, "serial_921600_lossy", &ser_lossy, SERIAL_LOSS, 1);
	fprintf(o, "  }");
	if (ser_clean.ok && ser_enc.ok) {
		fprintf(o, ",\n  \"serial_encrypted_over_plain\": %.3f", ser_clean.seconds / ser_enc.seconds);
		printf("serial encrypted / plain throughput: %.3f\n", ser_clean.seconds / ser_enc.seconds);
	}
	if (!serial_only && usb_link.best.seconds > 0 && usb_enc.best.seconds > 0 &&
	    pty_link.best.seconds > 0 && pty_enc.best.seconds > 0) {
		/* issue 11: encrypted download >= 0.8 x unencrypted, same run */
		double ru = usb_link.best.seconds / usb_enc.best.seconds;
		double rp = pty_link.best.seconds / pty_enc.best.seconds;

		fprintf(o, ",\n  \"encrypted_over_plain\": { \"usb\": %.3f, \"pty\": %.3f }", ru, rp);
		printf("encrypted / plain throughput (best runs): usb %.3f, pty %.3f (issue 11 asks >= 0.8)\n",
		       ru, rp);
	}
	fprintf(o, "\n}\n");
	fclose(o);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	if (system(cmd) != 0)
		return 1;
	free(pattern);
	if (serial_only)
		return !ser_clean.ok || !ser_enc.ok || !ser_lossy.ok;
	return usb_link.failed || usb_enc.failed || pty_enc.failed || usb_raw.failed || pty_link.failed || pty_raw.failed || !ser_clean.ok ||
	       !ser_enc.ok || !ser_lossy.ok ? 1 : 0;
}
