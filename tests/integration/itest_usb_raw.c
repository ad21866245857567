/* itest_usb_raw.c - the host's libusb transport and discovery against emulated USB stations (umockdev): raw bytes both ways, unplug -> clear error -> replug -> reopen. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/sha256.h"
#include "common/transport.h"
#include "common/version.h"
#include "host/station/usb_discover.h"
#include "host/station/usb_transport.h"
#include "tests/support/usb_emu.h"

#define RAW_BYTES (3u * 1024 * 1024)

static UMockdevTestbed *tb;
static struct usb_emu *emu;

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

static void fill_pattern(uint8_t *p, size_t n, uint32_t seed)
{
	for (size_t i = 0; i < n; i++) {
		seed = seed * 1103515245u + 12345u;
		p[i] = (uint8_t)(seed >> 16);
	}
}

static int setup(void **state)
{
	struct usb_emu_config cfg = { .serial = "EMU0001" };

	(void)state;
	tb = umockdev_testbed_new();
	if (!tb)
		return -1;
	emu = usb_emu_new(tb, &cfg);
	return emu ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	usb_emu_free(emu);
	emu = NULL;
	g_object_unref(tb);
	tb = NULL;
	return 0;
}

static void test_discover(void **state)
{
	struct usb_emu_config c2 = { .serial = "EMU0002", .busnum = 3, .devnum = 7 };
	struct usb_emu_config other = { .vid = 0x1d6b, .pid = 0x0002, .busnum = 2, .devnum = 1 };
	struct usb_emu *e2, *e3;
	struct usb_station_info *list;
	struct errbuf eb = { "" };
	size_t n;
	char line[160];
	int seen1 = 0, seen2 = 0;

	(void)state;
	e2 = usb_emu_new(tb, &c2);
	e3 = usb_emu_new(tb, &other);
	assert_non_null(e2);
	assert_non_null(e3);
	assert_int_equal(usb_discover_list(0, 0, &list, &n, &eb), 0);
	for (size_t i = 0; i < n; i++) {
		printf("found: %s\n", usb_discover_format(&list[i], line, sizeof(line)));
		assert_int_equal(list[i].vid, STATION_USB_VID);
		assert_true(list[i].has_iface);
		if (!strcmp(list[i].serial, "EMU0001") && list[i].busnum == 1 && list[i].devnum == 2)
			seen1 = 1;
		if (!strcmp(list[i].serial, "EMU0002") && list[i].busnum == 3 && list[i].devnum == 7)
			seen2 = 1;
	}
	assert_int_equal(n, 2);
	assert_true(seen1 && seen2);
	assert_string_equal(list[0].product, PRODUCT_NAME);
	printf("checked: %zu stations listed with bus/address/serial, the %04x:%04x device ignored\n",
	       n, other.vid, other.pid);
	free(list);

	/* a serial selects the station */
	struct usb_transport_opts o = { .serial = "EMU0002" };
	struct transport *t = usb_transport_open(&o, &eb);

	assert_non_null(t);
	assert_non_null(strstr(t->name, "003-007"));
	printf("checked: serial EMU0002 opened %s\n", t->name);
	transport_close(t);
	o.serial = "NOPE";
	t = usb_transport_open(&o, &eb);
	assert_null(t);
	assert_int_equal(errno, ENOENT);
	assert_non_null(strstr(eb.msg, "NOPE"));
	printf("checked: unknown serial -> ENOENT \"%s\"\n", eb.msg);
	/* nothing with that identity: an empty list, and a clear ENOENT */
	assert_int_equal(usb_discover_list(0x1234, 0x5678, &list, &n, &eb), 0);
	assert_int_equal(n, 0);
	assert_null(list);
	struct usb_transport_opts none = { .vid = 0x1234, .pid = 0x5678 };

	t = usb_transport_open(&none, &eb);
	assert_null(t);
	assert_int_equal(errno, ENOENT);
	assert_string_equal(eb.msg, "usb: no station 1234:5678 connected");
	printf("checked: no device 1234:5678 -> empty list, open ENOENT \"%s\"\n", eb.msg);
	usb_emu_free(e3);
	usb_emu_free(e2);
}

static void test_wrong_interface(void **state)
{
	struct usb_emu_config c = { .serial = "BAD", .busnum = 4, .devnum = 9, .interface_class = 0x08 };
	struct usb_emu *e = usb_emu_new(tb, &c);
	struct usb_transport_opts o = { .serial = "BAD" };
	struct errbuf eb = { "" };
	struct transport *t;

	(void)state;
	assert_non_null(e);
	t = usb_transport_open(&o, &eb);
	assert_null(t);
	assert_int_equal(errno, ENOENT);
	assert_non_null(strstr(eb.msg, "no station interface"));
	printf("checked: a %04x:%04x device without the vendor interface is refused: \"%s\"\n",
	       STATION_USB_VID, STATION_USB_PID, eb.msg);
	usb_emu_free(e);
}

struct pump {
	int fd;
	const uint8_t *src;
	size_t n;
	uint8_t *dst;		/* station reads into dst if not NULL */
	size_t got;
};

/* Station side: writes src to the pipe (or reads n bytes into dst). */
static void *station_pump(void *arg)
{
	struct pump *p = arg;
	size_t off = 0;

	while (off < p->n) {
		struct pollfd pfd = { .fd = p->fd, .events = p->dst ? POLLIN : POLLOUT };
		ssize_t r;

		if (poll(&pfd, 1, 5000) <= 0)
			break;
		if (p->dst)
			r = read(p->fd, p->dst + off, p->n - off);
		else
			r = write(p->fd, p->src + off, p->n - off > 100000 ? 100000 : p->n - off);
		if (r <= 0)
			break;
		off += (size_t)r;
	}
	p->got = off;
	return NULL;
}

static void test_raw_both_ways(void **state)
{
	struct errbuf eb = { "" };
	struct transport *t = usb_transport_open(NULL, &eb);
	uint8_t *src = malloc(RAW_BYTES), *dst = malloc(RAW_BYTES);
	uint8_t d1[SHA256_BYTES], d2[SHA256_BYTES];
	char h1[SHA256_HEX], h2[SHA256_HEX];
	struct usb_emu_stats st;
	pthread_t thr;
	double t0;
	size_t off;

	(void)state;
	if (!t)
		fail_msg("open: %s", eb.msg);
	assert_non_null(src);
	assert_non_null(dst);

	/* host -> station */
	fill_pattern(src, RAW_BYTES, 1);
	struct pump p = { .fd = usb_emu_station_fd(emu), .n = RAW_BYTES, .dst = dst };

	assert_int_equal(pthread_create(&thr, NULL, station_pump, &p), 0);
	t0 = now_s();
	assert_int_equal(transport_write_all(t, src, RAW_BYTES, 20000), 0);
	pthread_join(thr, NULL);
	double dt_out = now_s() - t0;

	assert_int_equal(p.got, RAW_BYTES);
	sha256_buffer(src, RAW_BYTES, d1);
	sha256_buffer(dst, RAW_BYTES, d2);
	sha256_to_hex(d1, h1);
	sha256_to_hex(d2, h2);
	assert_string_equal(h1, h2);
	printf("checked: host->station %u bytes over bulk OUT, SHA-256 %.16s... identical, %.2f MB/s\n",
	       RAW_BYTES, h1, RAW_BYTES / dt_out / 1e6);

	/* station -> host */
	fill_pattern(src, RAW_BYTES, 2);
	memset(dst, 0, RAW_BYTES);
	struct pump q = { .fd = usb_emu_station_fd(emu), .src = src, .n = RAW_BYTES };

	assert_int_equal(pthread_create(&thr, NULL, station_pump, &q), 0);
	t0 = now_s();
	for (off = 0; off < RAW_BYTES;) {
		ssize_t r = t->read(t, dst + off, RAW_BYTES - off, 5000);

		if (r <= 0)
			fail_msg("read returned %zd at %zu", r, off);
		off += (size_t)r;
	}
	double dt_in = now_s() - t0;

	pthread_join(thr, NULL);
	sha256_buffer(src, RAW_BYTES, d1);
	sha256_buffer(dst, RAW_BYTES, d2);
	sha256_to_hex(d1, h1);
	sha256_to_hex(d2, h2);
	assert_string_equal(h1, h2);
	usb_emu_get_stats(emu, &st);
	printf("checked: station->host %u bytes over bulk IN, SHA-256 %.16s... identical, %.2f MB/s\n",
	       RAW_BYTES, h1, RAW_BYTES / dt_in / 1e6);
	printf("checked: %llu IN + %llu OUT URBs, up to %d in flight (>= 2), %llu ioctls\n",
	       (unsigned long long)st.in_urbs, (unsigned long long)st.out_urbs, st.max_in_flight,
	       (unsigned long long)st.ioctls);
	assert_true(st.max_in_flight >= 2);

	/* nothing pending: read times out with 0 */
	t0 = now_s();
	assert_int_equal(t->read(t, dst, 16, 50), 0);
	printf("checked: idle read returned 0 after %.0f ms (timeout 50)\n", (now_s() - t0) * 1e3);
	transport_close(t);
	usb_emu_get_stats(emu, &st);
	printf("checked: close cancelled the pending IN URBs (%llu discarded)\n", (unsigned long long)st.discarded);
	assert_true(st.discarded >= 1);
	free(src);
	free(dst);
}

static void test_unplug_replug(void **state)
{
	struct errbuf eb = { "" };
	struct transport *t = usb_transport_open(NULL, &eb);
	uint8_t buf[4096];
	ssize_t r = 0;
	int i, rc;
	double t0;

	(void)state;
	if (!t)
		fail_msg("open: %s", eb.msg);
	/* data flows, then the cable is pulled while reads wait */
	assert_int_equal(write(usb_emu_station_fd(emu), "hello", 5), 5);
	assert_int_equal(t->read(t, buf, sizeof(buf), 2000), 5);
	assert_memory_equal(buf, "hello", 5);
	assert_int_equal(usb_transport_unplugged(t), 0);
	t0 = now_s();
	assert_int_equal(usb_emu_unplug(emu), 0);
	for (i = 0; i < 50 && (r = t->read(t, buf, sizeof(buf), 100)) == 0; i++)
		;
	assert_int_equal(r, -ENODEV);
	assert_int_equal(usb_transport_unplugged(t), 1);
	assert_int_equal(t->write(t, "x", 1, 100), -ENODEV);
	printf("checked: unplug -> read -ENODEV (device gone, not end of stream) after %.0f ms, "
	       "usb_transport_unplugged=1, write -ENODEV\n",
	       (now_s() - t0) * 1e3);

	/* reopen fails clearly while the station is away */
	rc = t->reopen(t, &eb);
	assert_int_equal(rc, -ENOENT);
	assert_non_null(strstr(eb.msg, "EMU0001"));
	printf("checked: reopen while unplugged -> -ENOENT \"%s\"\n", eb.msg);

	/* replug: reopen succeeds (libusb may need a moment for the uevent) */
	assert_int_equal(usb_emu_plug(emu), 0);
	for (i = 0; i < 100 && (rc = t->reopen(t, &eb)) == -ENOENT; i++)
		usleep(20000);
	if (rc != 0)
		fail_msg("reopen after replug: %d %s", rc, eb.msg);
	assert_int_equal(usb_transport_unplugged(t), 0);
	assert_int_equal(transport_write_all(t, "again", 5, 2000), 0);
	struct pollfd pfd = { .fd = usb_emu_station_fd(emu), .events = POLLIN };

	assert_int_equal(poll(&pfd, 1, 2000), 1);
	assert_int_equal(read(usb_emu_station_fd(emu), buf, sizeof(buf)), 5);
	assert_memory_equal(buf, "again", 5);
	printf("checked: replug -> reopen 0 after %d retries, bytes flow again (%s)\n", i, t->name);

	/* automatic unplug in the middle of a bulk stream */
	static uint8_t big[1 << 20];
	size_t got = 0;

	fill_pattern(big, sizeof(big), 3);
	usb_emu_unplug_after(emu, 200000);
	struct pump q = { .fd = usb_emu_station_fd(emu), .src = big, .n = sizeof(big) };
	pthread_t thr;

	assert_int_equal(pthread_create(&thr, NULL, station_pump, &q), 0);
	for (;;) {
		r = t->read(t, buf, sizeof(buf), 2000);
		if (r <= 0)
			break;
		got += (size_t)r;
	}
	/* the pull happens after the IN URB that crosses 200000 bytes has
	 * completed, and one URB carries up to 64 KiB: a loaded machine lets
	 * the station fill whole URBs, so up to 200000 + 65536 arrive. On a
	 * failure the pump is joined first: q lives in this frame, which a
	 * failed cmocka assertion leaves (the pump then wrote from a stale
	 * pointer: memory dumped into the test's output) */
	if (r != -ENODEV || got < 150000 || got > 200000 + 65536) {
		pthread_join(thr, NULL);	/* gone: the emulator drains the pipe */
		fail_msg("cable pulled mid-stream: read ended %zd (want -ENODEV) after %zu bytes "
			 "(want 150000..265536)", r, got);
	}
	assert_int_equal(usb_transport_unplugged(t), 1);
	printf("checked: cable pulled mid-stream after %zu of %zu bytes (150000..265536) -> -ENODEV\n", got, sizeof(big));
	assert_int_equal(usb_emu_plug(emu), 0);
	for (i = 0; i < 100 && (rc = t->reopen(t, &eb)) == -ENOENT; i++)
		usleep(20000);
	assert_int_equal(rc, 0);
	/* drain what the station still sends */
	while (got < sizeof(big) && (r = t->read(t, buf, sizeof(buf), 2000)) > 0)
		got += (size_t)r;
	pthread_join(thr, NULL);
	printf("checked: after replug the stream continued: %zu of %zu bytes arrived in total\n", got, sizeof(big));
	transport_close(t);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_discover, setup, teardown),
		cmocka_unit_test_setup_teardown(test_wrong_interface, setup, teardown),
		cmocka_unit_test_setup_teardown(test_raw_both_ways, setup, teardown),
		cmocka_unit_test_setup_teardown(test_unplug_replug, setup, teardown),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
