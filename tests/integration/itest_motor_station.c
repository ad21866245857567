/* itest_motor_station.c - the whole daemon core in-process on emulated
 * devices: a simulated arm follows the STEP/DIR lines and drives the home
 * switch; a host link over a pty asks for status, starts a scan confirmed by
 * the scan button, lists, reads the metadata and downloads the texture;
 * then the e-stop latches a fault, a blocked arm is caught as a stall, and
 * a stop request shuts down with the driver disabled. */
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <pty.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>
#include <cmocka.h>

#include "board/emu/emu_devices.h"
#include "board/emu/emu_pairing.h"
#include "common/link.h"
#include "common/link_trust.h"
#include "common/log.h"
#include "common/scanmeta.h"
#include "common/sha256.h"
#include "common/transfer.h"
#include "firmware/stationd.h"

#define SPR 400		/* 200 full steps x 2 microsteps */
#define HOME_WIDTH 12	/* steps the home switch stays closed */

static struct emu_bed *bed;
static struct emu_gpio *chip;
static struct emu_cam *cam;
static atomic_int arm_pos;
static atomic_int arm_blocked;
static atomic_int steps_seen;
static char dir[128], conf[200], store_dir[200], slave[64];
static int master_fd = -1;

/* ---- log capture ------------------------------------------------------- */

static pthread_mutex_t log_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t log_cond = PTHREAD_COND_INITIALIZER;
static char log_text[65536];

static void log_capture(enum log_level level, const char *msg, void *ctx)
{
	(void)ctx;
	fprintf(stderr, "%s: %s\n", log_level_name(level), msg);
	pthread_mutex_lock(&log_lock);
	if (strlen(log_text) + strlen(msg) + 2 < sizeof(log_text)) {
		strcat(log_text, msg);
		strcat(log_text, "\n");
	}
	pthread_cond_broadcast(&log_cond);
	pthread_mutex_unlock(&log_lock);
}

/* Waits until the log contains text; returns the time waited (ms) or -1. */
static int wait_log(const char *text, int timeout_ms)
{
	struct timespec dl;
	int64_t t0 = emu_now_ns();
	int found;

	clock_gettime(CLOCK_REALTIME, &dl);
	dl.tv_sec += timeout_ms / 1000;
	dl.tv_nsec += (timeout_ms % 1000) * 1000000L;
	if (dl.tv_nsec >= 1000000000L) {
		dl.tv_sec++;
		dl.tv_nsec -= 1000000000L;
	}
	pthread_mutex_lock(&log_lock);
	while (!(found = strstr(log_text, text) != NULL))
		if (pthread_cond_timedwait(&log_cond, &log_lock, &dl) == ETIMEDOUT)
			break;
	pthread_mutex_unlock(&log_lock);
	return found ? (int)((emu_now_ns() - t0) / 1000000) : -1;
}

/* Resident set size of this process (kB), from /proc/self/status. */
static long rss_kb(void)
{
	char line[128];
	long kb = -1;
	FILE *f = fopen("/proc/self/status", "r");

	while (f && fgets(line, sizeof(line), f))
		if (sscanf(line, "VmRSS: %ld kB", &kb) == 1)
			break;
	if (f)
		fclose(f);
	return kb;
}

static atomic_long flood_sunk;

static void log_count(enum log_level level, const char *msg, void *ctx)
{
	(void)level;
	(void)msg;
	(void)ctx;
	atomic_fetch_add(&flood_sunk, 1);
}

static void log_clear(void)
{
	pthread_mutex_lock(&log_lock);
	log_text[0] = 0;
	pthread_mutex_unlock(&log_lock);
}

/* ---- the simulated arm -------------------------------------------------- */

static void drive_home(int64_t ts)
{
	int p = ((atomic_load(&arm_pos) % SPR) + SPR) % SPR;

	emu_gpio_set(chip, 3, p < HOME_WIDTH ? 0 : 1, ts);	/* active low */
}

static void on_change(void *ctx, unsigned line, int value, int64_t ts_ns)
{
	(void)ctx;
	if (line != 0 || value != 1)
		return;
	atomic_fetch_add(&steps_seen, 1);
	if (atomic_load(&arm_blocked))
		return;
	atomic_fetch_add(&arm_pos, emu_gpio_get(chip, 1) ? -1 : 1);
	drive_home(ts_ns);
}

static int render(void *ctx, uint8_t *rgb, unsigned w, unsigned h, int64_t t0, int64_t t1)
{
	int a = atomic_load(&arm_pos);

	(void)ctx;
	(void)t0;
	(void)t1;
	for (unsigned i = 0; i < w * h; i++) {
		rgb[3 * i] = (uint8_t)(a * 255 / SPR);
		rgb[3 * i + 1] = (uint8_t)((i / w) * 4);
		rgb[3 * i + 2] = 100;
	}
	return 0;
}

static void button_press(void)
{
	emu_gpio_set(chip, 5, 0, 0);
	usleep(60000);
	emu_gpio_set(chip, 5, 1, 0);
}

/* ---- the daemon in a thread ------------------------------------------- */

static int notify_fd = -1;
static char notify_path[160];

static pthread_t notify_thread;
static pthread_mutex_t notify_lock = PTHREAD_MUTEX_INITIALIZER;
static char notify_text[16384];

/* Reads sd_notify datagrams as systemd would (a full socket would block
 * the daemon's sd_notify). Ends when the socket is shut down. */
static void *notify_reader(void *arg)
{
	char d[512];
	ssize_t n;

	(void)arg;
	while ((n = recv(notify_fd, d, sizeof(d) - 1, 0)) > 0) {
		d[n] = 0;
		pthread_mutex_lock(&notify_lock);
		if (strlen(notify_text) + (size_t)n + 2 < sizeof(notify_text)) {
			strcat(notify_text, d);
			strcat(notify_text, "\n");
		}
		pthread_mutex_unlock(&notify_lock);
	}
	return NULL;
}

static void notify_drain(char *buf, size_t len)
{
	pthread_mutex_lock(&notify_lock);
	snprintf(buf, len, "%s", notify_text);
	pthread_mutex_unlock(&notify_lock);
}

static struct station *station;
static pthread_t station_thread;
static int station_rc;

static void *run_station(void *arg)
{
	struct errbuf eb = { { 0 } };

	(void)arg;
	station_rc = stationd_run(station, &eb);
	return NULL;
}

static int setup(void **state)
{
	struct emu_gpio_config gc = { .chip_name = "gpiochip0", .label = "emu-gpio",
				      .nlines = 16, .on_change = on_change };
	struct emu_cam_config cc = { .dev_name = "video0", .width = 64, .height = 48,
				     .fps = 60, .exposure_us = 1000, .frame = render };
	struct errbuf eb = { { 0 } };
	int sfd;
	FILE *f;

	(void)state;
	snprintf(dir, sizeof(dir), "/tmp/itest_station.XXXXXX");
	if (!mkdtemp(dir))
		return -1;
	snprintf(store_dir, sizeof(store_dir), "%s/scans", dir);
	snprintf(conf, sizeof(conf), "%s/station.conf", dir);
	if (openpty(&master_fd, &sfd, slave, NULL, NULL) < 0)
		return -1;
	close(sfd);
	bed = emu_bed_new(EMU_BED_LOCAL, &eb);
	chip = bed ? emu_gpio_new(bed, &gc, &eb) : NULL;
	cam = chip ? emu_cam_new(bed, &cc, &eb) : NULL;
	if (!cam) {
		printf("emulator: %s\n", eb.msg);
		return -1;
	}
	atomic_store(&arm_pos, SPR / 3);	/* somewhere off home */
	drive_home(0);
	emu_gpio_set(chip, 4, 1, 0);		/* e-stop chain closed */
	emu_gpio_set(chip, 5, 1, 0);		/* button released */
	f = fopen(conf, "w");
	if (!f)
		return -1;
	fprintf(f, "[board]\npinmap = board/boards/emu.conf\nid = itest-station\n"
		"[motor]\nfull_steps_per_rev = 200\nmicrosteps = 2\nmax_speed_dps = 180\n"
		"accel_dps2 = 720\nhome_speed_dps = 90\nstall_tolerance_deg = 9\n"
		"[camera]\nwidth = 64\nheight = 48\nslit_x = 31\nslit_width = 2\n"
		"exposure_us = 1000\n[scan]\ncolumns_per_rev = 128\n"
		"[storage]\ndir = %s\nlimit_mb = 64\n[link]\nbaud = 115200\n"
		"[safety]\nconfirm_timeout_s = 2\n", store_dir);
	fclose(f);
	mkdir(store_dir, 0750);
	{	/* pair the test host user with the station before it starts */
		char xdg[300];
		struct errbuf peb = { { 0 } };

		snprintf(xdg, sizeof(xdg), "%s/xdg", dir);
		setenv("XDG_CONFIG_HOME", xdg, 1);
		if (emu_pair_provision(store_dir, xdg, "itest-station", &peb) < 0) {
			printf("pairing: %s\n", peb.msg);
			return -1;
		}
	}
	/* Stand in for systemd: a notify socket and a 1 s watchdog. */
	{
		struct sockaddr_un sa = { .sun_family = AF_UNIX };

		snprintf(notify_path, sizeof(notify_path), "%s/notify", dir);
		if (strlen(notify_path) >= sizeof(sa.sun_path))
			return -1;
		memcpy(sa.sun_path, notify_path, strlen(notify_path) + 1);
		notify_fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
		if (notify_fd < 0 || bind(notify_fd, (struct sockaddr *)&sa, sizeof(sa)) < 0)
			return -1;
		setenv("NOTIFY_SOCKET", notify_path, 1);
		setenv("WATCHDOG_USEC", "1000000", 1);
		if (pthread_create(&notify_thread, NULL, notify_reader, NULL) != 0)
			return -1;
	}
	log_set_sink(log_capture, NULL);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	log_set_sink(NULL, NULL);
	unsetenv("NOTIFY_SOCKET");
	unsetenv("WATCHDOG_USEC");
	if (notify_fd >= 0) {
		shutdown(notify_fd, SHUT_RDWR);
		pthread_join(notify_thread, NULL);
		close(notify_fd);
	}
	emu_bed_free(bed);
	if (master_fd >= 0)
		close(master_fd);
	{
		char cmd[300];

		snprintf(cmd, sizeof(cmd), "rm -rf '%s'", dir);
		if (system(cmd) != 0)
			printf("note: could not remove %s\n", dir);
	}
	return 0;
}

static struct link *host_link(void)
{
	struct link_config lc = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct errbuf eb = { { 0 } };
	struct termios tio;
	struct link *l;
	int fd = dup(master_fd);

	tcgetattr(fd, &tio);
	cfmakeraw(&tio);
	tcsetattr(fd, TCSANOW, &tio);
	{
		struct link_trust ht;

		assert_int_equal(link_trust_load_host(&ht, NULL, 0, &eb), 0);
		lc.trust = &ht;
		l = link_open(transport_fd_new(fd, fd, "pty-master"), &lc, &eb);
		link_trust_wipe(&ht);
	}
	assert_non_null(l);
	if (link_wait_connected(l, 5000, &eb) < 0)
		printf("host link: %s\n", eb.msg);
	return l;
}

static void test_bad_config_exits_with_line(void **state)
{
	struct stationd_opts o = { .config_path = conf, .link_device = slave };
	struct errbuf eb = { { 0 } };
	char bad[256];
	FILE *f;

	(void)state;
	snprintf(bad, sizeof(bad), "%s/bad.conf", dir);
	f = fopen(bad, "w");
	fprintf(f, "[board]\npinmap = board/boards/emu.conf\n[camera]\ndevice = /dev/video9\n");
	fclose(f);
	o.config_path = bad;
	assert_null(stationd_open(&o, &eb));
	assert_non_null(strstr(eb.msg, "/dev/video9: cannot open"));
	printf("checked: missing camera -> stationd_open fails: \"%s\"\n", eb.msg);
	f = fopen(bad, "w");
	fprintf(f, "[motor]\nmicrosteps = 3\n");
	fclose(f);
	assert_null(stationd_open(&o, &eb));
	assert_non_null(strstr(eb.msg, "bad.conf:2: motor.microsteps: 3 is not a power of two"));
	printf("checked: \"%s\"\n", eb.msg);
}

static void test_boot_home_scan_download(void **state)
{
	struct stationd_opts o = { .config_path = conf, .link_device = slave };
	struct errbuf eb = { { 0 } };
	struct msg req = MSG_INIT(STATUS_GET), *rep = NULL, *ev;
	struct link *l;
	struct transfer_result tr;
	char dest[256], first_id[64] = "";
	int ms, got_done = 0, ev_logs = 0, ev_log_state = 0, ev_log_flood = 0;

	(void)state;
	station = stationd_open(&o, &eb);
	if (!station)
		printf("stationd_open: %s\n", eb.msg);
	assert_non_null(station);
	assert_int_equal(pthread_create(&station_thread, NULL, run_station, NULL), 0);
	ms = wait_log("state: homing -> idle (homed)", 20000);
	assert_true(ms >= 0);
	assert_int_equal(((atomic_load(&arm_pos) % SPR) + SPR) % SPR, 0);
	for (int i = 0; i < 100 && emu_gpio_get(chip, 2) != 1; i++)
		usleep(1000);	/* the transition is logged before its actions run */
	assert_int_equal(emu_gpio_get(chip, 2), 1);	/* driver off when idle */
	printf("checked: boot -> homing -> idle in %d ms, arm at its home edge, driver "
	       "disabled\n", ms);

	/* A flood of log lines with no host: the logger never waits for the
	 * link and the daemon's copy for the host stays bounded. */
	{
		long rss0 = rss_kb(), rss1;
		int64_t t0 = emu_now_ns();
		double flood_ms;

		log_set_sink(log_count, NULL);	/* keep the test's own log small */
		for (int i = 0; i < 50000; i++)
			log_info("flood %d with no host", i);
		log_set_sink(log_capture, NULL);
		flood_ms = (double)(emu_now_ns() - t0) / 1e6;
		rss1 = rss_kb();
		assert_int_equal(atomic_load(&flood_sunk), 50000);
		assert_true(rss1 - rss0 < 4096);
		usleep(300000);	/* the main loop drains the ring and drops the lines */
		printf("checked: 50000 log lines with no host logged in %.0f ms, resident memory "
		       "%+ld kB (< 4096)\n", flood_ms, rss1 - rss0);
	}

	l = host_link();
	assert_int_equal(link_call(l, &req, MSG_STATUS, &rep, 3000, &eb), 0);
	assert_int_equal(rep->u.status.state, MSG_STATE_READY);
	assert_int_equal(rep->u.status.homed, 1);
	assert_true(rep->u.status.flags & MSG_STATUS_ESTOP_CLOSED);
	assert_true(rep->u.status.flags & MSG_STATUS_NEEDS_CONFIRM);
	printf("checked: STATUS over the link: state %s (%u), homed, e-stop closed\n",
	       rep->u.status.state_name, rep->u.status.state);
	msg_free(rep);

	/* A host scan waits for the operator's button. */
	req = (struct msg)MSG_INIT(SCAN_START);
	req.u.scan_start.range_deg = 360;
	assert_int_equal(link_call(l, &req, MSG_SCAN_ACCEPTED, &rep, 3000, &eb), 0);
	assert_int_equal(rep->u.scan_accepted.confirm, 1);
	msg_free(rep);
	assert_true(wait_log("state: idle -> armed", 2000) >= 0);
	usleep(200000);
	button_press();
	assert_true(wait_log("state: armed -> scanning (operator confirmed the scan)", 3000) >= 0);
	ms = wait_log("state: done -> idle", 30000);
	assert_true(ms >= 0);
	while (link_recv(l, &ev, 500) == 0) {
		if (ev->type == MSG_EV_SCAN_DONE) {
			assert_int_equal(ev->u.ev_scan_done.ok, 1);
			got_done = 1;
		}
		if (ev->type == MSG_EV_LOG) {
			ev_logs++;
			if (ev->u.ev_log.level == LOG_LVL_INFO &&
			    strstr(ev->u.ev_log.text, "state: armed -> scanning (operator confirmed"))
				ev_log_state = 1;
			if (strstr(ev->u.ev_log.text, "with no host"))
				ev_log_flood++;
		}
		msg_free(ev);
	}
	assert_true(got_done);
	assert_true(ev_log_state);
	assert_int_equal(ev_log_flood, 0);
	printf("checked: host received %d EV_LOG lines, among them 'state: armed -> scanning "
	       "(operator confirmed the scan)' at info; %d flood lines from before it "
	       "connected\n", ev_logs, ev_log_flood);
	printf("checked: host scan confirmed by the button, stored %d ms later, EV_SCAN_DONE "
	       "ok\n", ms);

	req = (struct msg)MSG_INIT(SCAN_LIST);
	req.u.scan_list.max = 10;
	assert_int_equal(link_call(l, &req, MSG_SCAN_LIST_REPLY, &rep, 3000, &eb), 0);
	assert_int_equal(rep->u.scan_list_reply.total, 1);
	{
		char id[64];
		struct msg mr = MSG_INIT(SCAN_META), *meta;
		struct scan_meta sm;

		snprintf(id, sizeof(id), "%s", rep->u.scan_list_reply.ids);
		snprintf(first_id, sizeof(first_id), "%s", id);
		msg_free(rep);
		mr.u.scan_meta.scan_id = id;
		assert_int_equal(link_call(l, &mr, MSG_SCAN_META_REPLY, &meta, 3000, &eb), 0);
		assert_int_equal(scanmeta_from_json(meta->u.scan_meta_reply.json,
						    strlen(meta->u.scan_meta_reply.json), &sm, &eb), 0);
		assert_int_equal(sm.columns, 128);
		assert_int_equal(sm.rows, 48);
		assert_int_equal(sm.motor.steps_per_rev, SPR);
		assert_string_equal(sm.board_id, "itest-station");
		printf("checked: SCAN_LIST 1 scan '%s', SCAN_META %ux%u, %u frames captured, "
		       "%llu texture bytes\n", id, sm.columns, sm.rows, sm.frames_captured,
		       (unsigned long long)meta->u.scan_meta_reply.texture_bytes);
		msg_free(meta);
		snprintf(dest, sizeof(dest), "%s/download.ppm", dir);
		assert_int_equal(transfer_download(l, id, dest, NULL, &tr, &eb), 0);
		printf("checked: texture downloaded, %llu bytes, SHA-256 %.16s... verified\n",
		       (unsigned long long)tr.bytes, tr.sha256);
	}
	/* The host cannot allow remote start (station-only key): refused,
	 * nothing saved. A key the host may set is saved, the rest kept. */
	req = (struct msg)MSG_INIT(CONFIG_SET);
	req.u.config_set.key = "safety.allow_remote_start";
	req.u.config_set.value = "yes";
	assert_int_equal(link_call(l, &req, MSG_CONFIG_VALUE, &rep, 3000, &eb), -EACCES);
	assert_non_null(strstr(eb.msg, "DENIED: safety.allow_remote_start is station-only"));
	printf("checked: CONFIG_SET of a safety key refused: %s\n", eb.msg);
	req.u.config_set.key = "storage.limit_mb";
	req.u.config_set.value = "65";
	assert_int_equal(link_call(l, &req, MSG_CONFIG_VALUE, &rep, 3000, &eb), 0);
	assert_string_equal(rep->u.config_value.value, "65");
	assert_string_equal(rep->u.config_value.station_only, "");
	msg_free(rep);
	{
		char text[4096];
		FILE *f = fopen(conf, "r");
		size_t n = fread(text, 1, sizeof(text) - 1, f);

		fclose(f);
		text[n] = 0;
		assert_non_null(strstr(text, "limit_mb = 65\n"));
		assert_non_null(strstr(text, "[safety]\nconfirm_timeout_s = 2\n"));
		assert_null(strstr(text, "allow_remote_start"));
		printf("checked: CONFIG_SET saved into %s, rest of the file kept, the refused "
		       "key not written\n", conf);
	}
	/* A 180 degree scan from the host, confirmed by the operator's button,
	 * centred on the front (from -90 deg). */
	log_clear();
	req = (struct msg)MSG_INIT(SCAN_START);
	req.u.scan_start.range_deg = 180;
	assert_int_equal(link_call(l, &req, MSG_SCAN_ACCEPTED, &rep, 3000, &eb), 0);
	assert_int_equal(rep->u.scan_accepted.confirm, 1);
	msg_free(rep);
	assert_true(wait_log("state: idle -> armed", 3000) >= 0);
	button_press();
	assert_true(wait_log("steps to the start angle -90 deg", 3000) >= 0);
	/* Downloads in small chunks while the arm turns: the reads are served
	 * beside the main loop and the scan still completes. */
	{
		struct transfer_opts to = TRANSFER_OPTS_INIT;
		int n = 0, during = 0;
		int64_t t_scan = emu_now_ns();

		to.chunk = 1024;
		to.inflight = TRANSFER_INFLIGHT_MAX;
		to.compress = false;
		snprintf(dest, sizeof(dest), "%s/during.ppm", dir);
		assert_true(wait_log("state: armed -> scanning (operator confirmed", 3000) >= 0);
		while (wait_log("state: scanning -> ", 0) < 0 && n < 200) {
			assert_int_equal(transfer_download(l, first_id, dest, &to, &tr, &eb), 0);
			n++;
			if (wait_log("state: scanning -> ", 0) < 0)
				during++;
		}
		assert_true(wait_log("state: done -> idle", 30000) >= 0);
		ms = (int)((emu_now_ns() - t_scan) / 1000000);
		assert_true(wait_log("state: scanning -> stitching (scan motion complete)", 0) >= 0);
		assert_true(during >= 1);
		printf("checked: %d verified downloads of %llu bytes in 1 KiB reads (%d of them "
		       "finished while scanning); the scan completed without a fault\n", n,
		       (unsigned long long)tr.bytes, during);
	}
	{
		struct msg ml = MSG_INIT(SCAN_LIST), *lr;
		struct msg mm = MSG_INIT(SCAN_META), *mr;
		struct scan_meta sm;
		char id[64];

		ml.u.scan_list.max = 1;
		assert_int_equal(link_call(l, &ml, MSG_SCAN_LIST_REPLY, &lr, 3000, &eb), 0);
		assert_int_equal(lr->u.scan_list_reply.total, 2);
		snprintf(id, sizeof(id), "%s", lr->u.scan_list_reply.ids);	/* newest */
		msg_free(lr);
		mm.u.scan_meta.scan_id = id;
		assert_int_equal(link_call(l, &mm, MSG_SCAN_META_REPLY, &mr, 3000, &eb), 0);
		assert_int_equal(scanmeta_from_json(mr->u.scan_meta_reply.json,
						    strlen(mr->u.scan_meta_reply.json), &sm, &eb), 0);
		msg_free(mr);
		assert_true(sm.range_deg == 180.0);
		assert_true(sm.start_deg == -90.0);
		assert_int_equal(sm.columns, 64);
		printf("checked: remote start confirmed by the button; 180 deg scan from %.0f deg, "
		       "%u columns, stored in %d ms\n", sm.start_deg, sm.columns, ms);
	}
	req = (struct msg)MSG_INIT(CONFIG_SET);
	req.u.config_set.key = "motor.home_on_boot";
	req.u.config_set.value = "maybe";
	assert_true(link_call(l, &req, MSG_CONFIG_VALUE, &rep, 3000, &eb) < 0);
	assert_non_null(strstr(eb.msg, "is not yes or no"));
	printf("checked: bad CONFIG_SET refused: %s\n", eb.msg);

	req = (struct msg)MSG_INIT(CALIB_STEP);
	req.u.calib_step.kind = "slit";
	req.u.calib_step.params = "{}";
	assert_true(link_call(l, &req, MSG_CALIB_RESULT, &rep, 3000, &eb) < 0);
	/* An unknown kind is refused as UNSUPPORTED, naming the kind. */
	assert_non_null(strstr(eb.msg, "UNSUPPORTED"));
	assert_non_null(strstr(eb.msg, "calibration 'slit'"));
	printf("checked: CALIB_STEP answered with an error: %s\n", eb.msg);

	/* Debug lines reach the host once it asks for them with log.level. */
	{
		int debug_lines = 0, host_lines = 0;

		req = (struct msg)MSG_INIT(CONFIG_SET);
		req.u.config_set.key = "log.level";
		req.u.config_set.value = "debug";
		assert_int_equal(link_call(l, &req, MSG_CONFIG_VALUE, &rep, 3000, &eb), 0);
		msg_free(rep);
		req = (struct msg)MSG_INIT(STATUS_GET);
		assert_int_equal(link_call(l, &req, MSG_STATUS, &rep, 3000, &eb), 0);
		msg_free(rep);
		while (link_recv(l, &ev, 300) == 0) {
			if (ev->type == MSG_EV_LOG && ev->u.ev_log.level == LOG_LVL_DEBUG) {
				debug_lines++;
				if (strstr(ev->u.ev_log.text, "host: STATUS_GET"))
					host_lines++;
			}
			msg_free(ev);
		}
		req = (struct msg)MSG_INIT(CONFIG_SET);
		req.u.config_set.key = "log.level";
		req.u.config_set.value = "info";
		assert_int_equal(link_call(l, &req, MSG_CONFIG_VALUE, &rep, 3000, &eb), 0);
		msg_free(rep);
		assert_true(host_lines >= 1);
		printf("checked: after CONFIG_SET log.level=debug the host got %d debug EV_LOG "
		       "lines, %d naming its STATUS_GET\n", debug_lines, host_lines);
	}
	link_close(l);
}

static void test_estop_latches(void **state)
{
	int ms;

	(void)state;
	log_clear();
	/* A pulse: open and closed again at once still latches the fault. */
	emu_gpio_set(chip, 4, 0, 0);
	emu_gpio_set(chip, 4, 1, 0);
	ms = wait_log("state: idle -> fault (e-stop", 2000);
	assert_true(ms >= 0);
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	emu_gpio_set(chip, 4, 0, 0);	/* and now it stays open a while */
	usleep(100000);
	emu_gpio_set(chip, 4, 1, 0);
	usleep(100000);
	button_press();
	usleep(200000);
	assert_true(wait_log("-> scanning", 100) < 0);	/* still latched */
	printf("checked: e-stop pulse (open+closed at once) in idle -> fault latched in %d ms; "
	       "button ignored while latched\n", ms);
}

static void test_reset_then_stall(void **state)
{
	struct link *l = host_link();
	struct msg req = MSG_INIT(FAULT_RESET);
	struct errbuf eb = { { 0 } };
	int ms;

	(void)state;
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 3000, &eb), 0);
	assert_true(wait_log("state: fault -> idle (fault reset; arm not homed)", 2000) >= 0);
	log_clear();
	button_press();		/* not homed: the button homes first */
	assert_true(wait_log("state: homing -> idle (homed)", 20000) >= 0);
	atomic_store(&arm_blocked, 1);
	log_clear();
	button_press();
	ms = wait_log("-> fault (motor stall", 20000);
	assert_true(ms >= 0);
	for (int i = 0; i < 100 && emu_gpio_get(chip, 2) != 1; i++)
		usleep(1000);	/* the transition is logged before its actions run */
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	atomic_store(&arm_blocked, 0);
	printf("checked: FAULT_RESET OK, button homes, blocked arm -> stall fault %d ms into "
	       "the scan, driver off\n", ms);
	/* The arm stands on the switch: homing backs off first. */
	req = (struct msg)MSG_INIT(FAULT_RESET);
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 3000, &eb), 0);
	log_clear();
	req = (struct msg)MSG_INIT(HOME);
	{
		uint32_t id;
		struct msg *rep;

		/* HOME waits for the button, and is answered when homed. */
		assert_int_equal(link_request(l, &req, &id, &eb), 0);
		assert_true(wait_log("state: idle -> armed (host requested homing", 3000) >= 0);
		button_press();
		assert_true(wait_log("homing: on the home switch; backing off", 3000) >= 0);
		assert_int_equal(link_wait_reply(l, id, &rep, 20000), 0);
		assert_int_equal(rep->type, MSG_OK);
		msg_free(rep);
	}
	assert_true(wait_log("state: homing -> idle (homed)", 100) >= 0);
	assert_int_equal(((atomic_load(&arm_pos) % SPR) + SPR) % SPR, 0);
	printf("checked: HOME request confirmed by the button, backs off the switch, replied OK "
	       "when homed; arm at its home edge\n");
	link_close(l);
}

static void test_stop_disables_driver(void **state)
{
	static char notes[16384];
	int pings = 0;
	const char *p;

	(void)state;
	notify_drain(notes, sizeof(notes));
	for (p = notes; (p = strstr(p, "WATCHDOG=1")); p++)
		pings++;
	assert_non_null(strstr(notes, "READY=1"));
	assert_non_null(strstr(notes, "STATUS=idle"));
	assert_true(pings >= 10);
	printf("checked: sd_notify READY=1, STATUS=<state>: <reason>, %d WATCHDOG=1 pings "
	       "with WatchdogSec=1s over the run\n", pings);
	stationd_request_stop(station);
	pthread_join(station_thread, NULL);
	stationd_close(station);
	assert_int_equal(station_rc, 0);
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	assert_int_equal(emu_gpio_get(chip, 8), 0);
	assert_true(wait_log("scanstationd stopped", 100) >= 0);
	printf("checked: stop -> stationd_run 0, driver disabled, LEDs off, %d steps issued "
	       "in all\n", atomic_load(&steps_seen));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_bad_config_exits_with_line),
		cmocka_unit_test(test_boot_home_scan_download),
		cmocka_unit_test(test_estop_latches),
		cmocka_unit_test(test_reset_then_stall),
		cmocka_unit_test(test_stop_disables_driver),
	};
	return cmocka_run_group_tests_name("itest_motor_station", tests, setup, teardown);
}
