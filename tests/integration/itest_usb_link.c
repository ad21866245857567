/* itest_usb_link.c - the full host stack over emulated USB: libusb transport <-> umockdev station device <-> byte pipe <-> station link; handshake, scan download with identical SHA-256, unplug mid-transfer -> "station unplugged" -> replug -> resumed download. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <linux/usb/functionfs.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/link.h"
#include "common/log.h"
#include "common/transfer.h"
#include "common/transport.h"
#include "firmware/transport_ffs.h"
#include "host/station/usb_transport.h"
#include "tests/support/ffs_emu.h"
#include "tests/support/pty_relay.h"
#include "tests/support/usb_emu.h"

#define SCAN_BYTES (4u * 1024 * 1024 + 4321)

struct fx {
	UMockdevTestbed *tb;
	struct usb_emu *emu;
	struct link *host, *station;
	struct tstation ts;
	char dir[64], src[128], dst[128];
};

static pthread_mutex_t log_mu = PTHREAD_MUTEX_INITIALIZER;
static int unplug_msgs;

static void capture_sink(enum log_level level, const char *msg, void *ctx)
{
	(void)ctx;
	pthread_mutex_lock(&log_mu);
	if (strstr(msg, "station unplugged"))
		unplug_msgs++;
	pthread_mutex_unlock(&log_mu);
	if (level <= LOG_LVL_WARN || getenv("ITEST_USB_DEBUG"))
		fprintf(stderr, "%s: %s\n", log_level_name(level), msg);
}

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static int fx_setup(void **state)
{
	struct fx *f = calloc(1, sizeof(*f));
	struct errbuf eb = { "" };
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct transport *ht;

	if (!f)
		return -1;
	snprintf(f->dir, sizeof(f->dir), "/tmp/itest_usb_link_XXXXXX");
	if (!mkdtemp(f->dir))
		return -1;
	snprintf(f->src, sizeof(f->src), "%s/scan.ppm", f->dir);
	snprintf(f->dst, sizeof(f->dst), "%s/got.ppm", f->dir);
	if (tfile_make(f->src, SCAN_BYTES, 5, false) < 0)
		return -1;
	f->tb = umockdev_testbed_new();
	f->emu = f->tb ? usb_emu_new(f->tb, NULL) : NULL;
	if (!f->emu)
		return -1;
	/* the station end sees the cable pull like the FunctionFS transport does */
	s.reopen_max_ms = 200;
	f->station = link_open(usb_emu_station_transport(f->emu), &s, &eb);
	ht = usb_transport_open(NULL, &eb);
	if (!ht) {
		fprintf(stderr, "usb_transport_open: %s\n", eb.msg);
		return -1;
	}
	h.reopen_max_ms = 200;
	f->host = link_open(ht, &h, &eb);
	if (!f->station || !f->host || tstation_start(&f->ts, f->station, "scan-1", f->src) < 0)
		return -1;
	*state = f;
	return 0;
}

static int fx_teardown(void **state)
{
	struct fx *f = *state;
	char cmd[128];

	tstation_stop(&f->ts);
	link_close(f->host);
	link_close(f->station);
	usb_emu_free(f->emu);
	g_object_unref(f->tb);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", f->dir);
	if (system(cmd) != 0)
		return -1;
	free(f);
	return 0;
}

static void test_handshake_and_download(void **state)
{
	struct fx *f = *state;
	struct transfer_opts o = TRANSFER_OPTS_INIT;
	struct transfer_result r;
	struct errbuf eb = { "" };
	struct link_peer peer;
	struct usb_emu_stats st;
	double t0 = now_s();

	if (link_wait_connected(f->host, 10000, &eb) < 0)
		fail_msg("handshake over USB: %s", eb.msg);
	assert_int_equal(link_get_peer(f->host, &peer), 0);
	printf("checked: handshake over emulated USB in %.0f ms, peer %s firmware %s, proto %u.%u\n",
	       (now_s() - t0) * 1e3, peer.product, peer.firmware, peer.proto_major, peer.proto_minor);
	assert_int_equal(peer.role, LINK_ROLE_STATION);

	o.compress = false;
	t0 = now_s();
	if (transfer_download(f->host, "scan-1", f->dst, &o, &r, &eb) < 0)
		fail_msg("download: %s", eb.msg);
	double dt = now_s() - t0;

	assert_true(r.bytes == SCAN_BYTES);
	assert_string_equal(r.sha256, f->ts.sha);
	usb_emu_get_stats(f->emu, &st);
	printf("checked: %llu bytes downloaded over USB in %.2f s (%.1f MB/s), SHA-256 %.16s... == station's\n",
	       (unsigned long long)r.bytes, dt, r.bytes / dt / 1e6, r.sha256);
	printf("checked: %llu bulk IN bytes in %llu URBs, %llu OUT bytes in %llu URBs\n",
	       (unsigned long long)st.in_bytes, (unsigned long long)st.in_urbs,
	       (unsigned long long)st.out_bytes, (unsigned long long)st.out_urbs);
	assert_true(st.in_bytes >= SCAN_BYTES);
}

struct dl {
	struct fx *f;
	struct transfer_result r;
	struct errbuf eb;
	int rc;
	volatile int done;
};

static void *download_thread(void *arg)
{
	struct dl *d = arg;
	struct transfer_opts o = TRANSFER_OPTS_INIT;

	o.compress = false;
	o.chunk = 256 * 1024;
	o.reconnect_timeout_ms = 20000;
	d->rc = transfer_download(d->f->host, "scan-1", d->f->dst, &o, &d->r, &d->eb);
	d->done = 1;
	return NULL;
}

static void test_unplug_resume(void **state)
{
	struct fx *f = *state;
	struct dl d = { .f = f };
	struct errbuf eb = { "" };
	struct link_stats ls;
	pthread_t thr;
	int i;

	if (link_wait_connected(f->host, 10000, &eb) < 0)
		fail_msg("handshake over USB: %s", eb.msg);
	log_set_sink(capture_sink, NULL);
	usb_emu_unplug_after(f->emu, SCAN_BYTES / 3);
	assert_int_equal(pthread_create(&thr, NULL, download_thread, &d), 0);
	for (i = 0; i < 2000 && usb_emu_plugged(f->emu) && !d.done; i++)
		usleep(10000);
	assert_false(usb_emu_plugged(f->emu));
	printf("checked: cable pulled by the emulator in the middle of the download\n");
	usleep(500000);	/* stay away a while: the host link retries reopen and fails */
	assert_false(d.done);
	assert_int_equal(usb_emu_plug(f->emu), 0);
	pthread_join(thr, NULL);
	log_set_sink(NULL, NULL);
	if (d.rc < 0) {
		struct usb_emu_stats es;

		link_get_stats(f->host, &ls);
		usb_emu_get_stats(f->emu, &es);
		fprintf(stderr, "host link: frames rx %llu tx %llu, bad crc %llu, bad header %llu, resyncs %llu, "
			"garbage %llu, stale %llu, oversize %llu, sessions %llu, reopens %llu\n",
			(unsigned long long)ls.frames_received, (unsigned long long)ls.frames_sent,
			(unsigned long long)ls.bad_crc, (unsigned long long)ls.bad_header,
			(unsigned long long)ls.resyncs, (unsigned long long)ls.garbage_bytes,
			(unsigned long long)ls.stale_session, (unsigned long long)ls.oversize,
			(unsigned long long)ls.sessions, (unsigned long long)ls.reopens);
		fprintf(stderr, "emu: in %llu B / %llu URBs, out %llu B / %llu URBs, dropped %llu, failed %llu\n",
			(unsigned long long)es.in_bytes, (unsigned long long)es.in_urbs,
			(unsigned long long)es.out_bytes, (unsigned long long)es.out_urbs,
			(unsigned long long)es.dropped_unplugged, (unsigned long long)es.failed_unplug);
		fail_msg("download after replug: %d %s", d.rc, d.eb.msg);
	}
	assert_string_equal(d.r.sha256, f->ts.sha);
	assert_true(d.r.reconnects >= 1);
	assert_true(unplug_msgs >= 1);
	link_get_stats(f->host, &ls);
	printf("checked: \"station unplugged\" logged %d time(s); transport reopened %llu time(s)\n",
	       unplug_msgs, (unsigned long long)ls.reopens);
	printf("checked: download resumed after replug (%u reconnect(s)), %llu bytes, SHA-256 %.16s... == station's\n",
	       d.r.reconnects, (unsigned long long)d.r.bytes, d.r.sha256);
	assert_true(ls.reopens >= 1);
}

/* ---- both real transports: libusb host <-> usbfs emu | relay | FunctionFS emu <-> station ---- */

struct wire {
	int a, b;		/* usb_emu station end, ffs_emu host end */
	volatile int stop;
	uint64_t bytes;
	pthread_t thr;
};

/* Moves bytes both ways between the two emulators (the cable's far side). */
static void *wire_thread(void *arg)
{
	struct wire *w = arg;
	static uint8_t buf[2][65536];
	size_t len[2] = { 0, 0 }, off[2] = { 0, 0 };
	int from[2] = { w->a, w->b }, to[2] = { w->b, w->a };

	while (!w->stop) {
		struct pollfd p[2] = { { .fd = w->a }, { .fd = w->b } };

		for (int d = 0; d < 2; d++) {
			if (len[d] == off[d])
				p[d].events |= POLLIN;	/* p[d] is from[d] */
			else
				p[d == 0 ? 1 : 0].events |= POLLOUT;
		}
		if (poll(p, 2, 20) <= 0)
			continue;
		for (int d = 0; d < 2; d++) {
			ssize_t n;

			if (len[d] == off[d]) {
				n = recv(from[d], buf[d], sizeof(buf[d]), MSG_DONTWAIT);
				if (n > 0) {
					len[d] = (size_t)n;
					off[d] = 0;
				}
			}
			if (len[d] > off[d]) {
				n = send(to[d], buf[d] + off[d], len[d] - off[d], MSG_DONTWAIT | MSG_NOSIGNAL);
				if (n > 0) {
					off[d] += (size_t)n;
					w->bytes += (uint64_t)n;
				}
			}
		}
	}
	return NULL;
}

static void test_both_transports(void **state)
{
	struct link_config h = LINK_CONFIG_INIT(LINK_ROLE_HOST), s = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	char dir[64] = "/tmp/itest_usb_both_XXXXXX", src[128], dst[128], cmd[160];
	struct errbuf eb = { "" };
	struct ffs_emu_stats fs;
	struct tstation ts;
	struct link_stats hs, ss;
	struct wire w = { 0 };
	struct dl d;
	struct fx f = { 0 };
	pthread_t thr;
	int i;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(src, sizeof(src), "%s/scan.ppm", dir);
	snprintf(dst, sizeof(dst), "%s/got.ppm", dir);
	assert_int_equal(tfile_make(src, SCAN_BYTES, 6, false), 0);
	UMockdevTestbed *tb = umockdev_testbed_new();
	struct usb_emu *ue = usb_emu_new(tb, NULL);
	struct ffs_emu *fe = ffs_emu_new(tb, NULL);

	assert_non_null(ue);
	assert_non_null(fe);
	w.a = usb_emu_station_fd(ue);
	w.b = ffs_emu_host_fd(fe);
	assert_int_equal(pthread_create(&w.thr, NULL, wire_thread, &w), 0);

	/* station: FunctionFS transport, configured by the (emulated) host */
	struct transport *st = transport_ffs_open(NULL, &eb);

	if (!st)
		fail_msg("ffs open: %s", eb.msg);
	assert_int_equal(ffs_emu_wait_ready(fe, 2000), 0);
	ffs_emu_event(fe, FUNCTIONFS_BIND, NULL);
	ffs_emu_event(fe, FUNCTIONFS_ENABLE, NULL);
	s.reopen_max_ms = 200;
	h.reopen_max_ms = 200;
	struct link *sl = link_open(st, &s, &eb);
	struct transport *ht = usb_transport_open(NULL, &eb);

	if (!ht)
		fail_msg("usb open: %s", eb.msg);
	struct link *hl = link_open(ht, &h, &eb);

	assert_non_null(sl);
	assert_non_null(hl);
	assert_int_equal(tstation_start(&ts, sl, "scan-1", src), 0);
	if (link_wait_connected(hl, 10000, &eb) < 0)
		fail_msg("handshake libusb <-> FunctionFS: %s", eb.msg);
	printf("checked: handshake between the libusb host transport and the FunctionFS station transport\n");

	/* download; pull the cable in the middle: host sees the unplug, station a DISABLE */
	f.host = hl;
	snprintf(f.dst, sizeof(f.dst), "%s", dst);
	memset(&d, 0, sizeof(d));
	d.f = &f;
	log_set_sink(capture_sink, NULL);
	unplug_msgs = 0;
	usb_emu_unplug_after(ue, SCAN_BYTES / 2);
	assert_int_equal(pthread_create(&thr, NULL, download_thread, &d), 0);
	for (i = 0; i < 2000 && usb_emu_plugged(ue) && !d.done; i++)
		usleep(10000);
	assert_false(usb_emu_plugged(ue));
	ffs_emu_event(fe, FUNCTIONFS_DISABLE, NULL);
	usleep(400000);
	assert_int_equal(transport_ffs_state(st), TRANSPORT_FFS_DISABLED);
	assert_int_equal(usb_emu_plug(ue), 0);
	ffs_emu_event(fe, FUNCTIONFS_ENABLE, NULL);
	pthread_join(thr, NULL);
	log_set_sink(NULL, NULL);
	if (d.rc < 0)
		fail_msg("download across the pull: %d %s", d.rc, d.eb.msg);
	assert_string_equal(d.r.sha256, ts.sha);
	assert_true(unplug_msgs >= 1);
	link_get_stats(hl, &hs);
	link_get_stats(sl, &ss);
	ffs_emu_get_stats(fe, &fs);
	printf("checked: cable pulled at %u bytes: host \"station unplugged\", station DISABLE; after replug + "
	       "ENABLE the download resumed (%u reconnect(s), host reopens %llu, station reopens %llu)\n",
	       SCAN_BYTES / 2, d.r.reconnects, (unsigned long long)hs.reopens, (unsigned long long)ss.reopens);
	printf("checked: %llu bytes, SHA-256 %.16s... == station's; %llu bytes through ep1, %llu through ep2\n",
	       (unsigned long long)d.r.bytes, d.r.sha256, (unsigned long long)fs.to_host,
	       (unsigned long long)fs.from_host);
	assert_true(d.r.reconnects >= 1);
	assert_true(ss.reopens >= 1);

	tstation_stop(&ts);
	link_close(hl);
	ffs_emu_event(fe, FUNCTIONFS_DISABLE, NULL);
	link_close(sl);
	w.stop = 1;
	pthread_join(w.thr, NULL);
	ffs_emu_free(fe);
	usb_emu_free(ue);
	g_object_unref(tb);
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	assert_int_equal(system(cmd), 0);
}

int main(void)
{
	if (getenv("ITEST_USB_DEBUG"))
		log_set_level(LOG_LVL_DEBUG);
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_handshake_and_download, fx_setup, fx_teardown),
		cmocka_unit_test_setup_teardown(test_unplug_resume, fx_setup, fx_teardown),
		cmocka_unit_test(test_both_transports),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
