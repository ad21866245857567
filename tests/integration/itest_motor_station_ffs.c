/* itest_motor_station_ffs.c - the daemon core with its link on the USB
 * gadget (link.device = ffsemu:MOUNT, the FunctionFS transport) on emulated
 * devices: the host talks over the emulated bulk endpoints, gets the
 * status, starts a remote-start scan and downloads it verified. */
#include <errno.h>
#include <linux/usb/functionfs.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "board/emu/emu_bed_priv.h"
#include "board/emu/emu_devices.h"
#include "board/emu/emu_pairing.h"
#include "common/link.h"
#include "common/link_trust.h"
#include "common/log.h"
#include "common/transfer.h"
#include "firmware/stationd.h"
#include "tests/support/ffs_emu.h"

#define SPR 400

static struct emu_bed *bed;
static struct emu_gpio *chip;
static struct emu_cam *cam;
static struct ffs_emu *ffsemu;
static atomic_int arm_pos;
static char dir[128], conf[200];

static void drive_home(int64_t ts)
{
	int p = ((atomic_load(&arm_pos) % SPR) + SPR) % SPR;

	emu_gpio_set(chip, 3, p < 12 ? 0 : 1, ts);	/* active low */
}

static void on_change(void *ctx, unsigned line, int value, int64_t ts_ns)
{
	(void)ctx;
	if (line != 0 || value != 1)
		return;
	atomic_fetch_add(&arm_pos, emu_gpio_get(chip, 1) ? -1 : 1);
	drive_home(ts_ns);
}

static int setup(void **state)
{
	struct emu_gpio_config gc = { .chip_name = "gpiochip0", .label = "emu-gpio",
				      .nlines = 16, .on_change = on_change };
	struct emu_cam_config cc = { .dev_name = "video0", .width = 32, .height = 24,
				     .fps = 60, .exposure_us = 1000 };
	struct errbuf eb = { { 0 } };
	FILE *f;

	(void)state;
	snprintf(dir, sizeof(dir), "/tmp/itest_station_ffs.XXXXXX");
	if (!mkdtemp(dir))
		return -1;
	snprintf(conf, sizeof(conf), "%s/station.conf", dir);
	bed = emu_bed_new(EMU_BED_LOCAL, &eb);
	chip = bed ? emu_gpio_new(bed, &gc, &eb) : NULL;
	cam = chip ? emu_cam_new(bed, &cc, &eb) : NULL;
	ffsemu = cam ? ffs_emu_new(bed->tb, NULL) : NULL;
	if (!ffsemu) {
		printf("emulator: %s\n", eb.msg);
		return -1;
	}
	atomic_store(&arm_pos, SPR / 2);
	drive_home(0);
	emu_gpio_set(chip, 4, 1, 0);
	emu_gpio_set(chip, 5, 1, 0);
	f = fopen(conf, "w");
	if (!f)
		return -1;
	fprintf(f, "[board]\npinmap = board/boards/emu.conf\nid = ffs-station\n"
		"[motor]\nfull_steps_per_rev = 200\nmicrosteps = 2\nmax_speed_dps = 180\n"
		"accel_dps2 = 720\nhome_speed_dps = 90\nstall_tolerance_deg = 9\n"
		"[camera]\nwidth = 32\nheight = 24\nslit_x = 15\nslit_width = 2\n"
		"[scan]\ncolumns_per_rev = 64\n[storage]\ndir = %s\nlimit_mb = 16\n"
		"[link]\ndevice = ffs:/dev/usb-ffs/scanstation\n"
		"[safety]\nallow_remote_start = yes\n", dir);
	fclose(f);
	{	/* pair the test host user with the station before it starts */
		char xdg[300];
		struct errbuf eb = { { 0 } };

		snprintf(xdg, sizeof(xdg), "%s/xdg", dir);
		setenv("XDG_CONFIG_HOME", xdg, 1);
		if (emu_pair_provision(dir, xdg, "ffs-station", &eb) < 0) {
			printf("pairing: %s\n", eb.msg);
			return -1;
		}
	}
	return 0;
}

static int teardown(void **state)
{
	char cmd[200];

	(void)state;
	ffs_emu_free(ffsemu);
	emu_bed_free(bed);
	snprintf(cmd, sizeof(cmd), "rm -rf '%s'", dir);
	if (system(cmd) != 0)
		printf("note: could not remove %s\n", dir);
	return 0;
}

static struct station *station;
static pthread_t station_thread;

static void *run_station(void *arg)
{
	struct errbuf eb = { { 0 } };

	(void)arg;
	stationd_run(station, &eb);
	return NULL;
}

static void test_scan_over_usb(void **state)
{
	struct stationd_opts o = { .config_path = conf };
	struct link_config lc = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct errbuf eb = { { 0 } };
	struct msg req = MSG_INIT(STATUS_GET), *rep, *ev;
	struct transfer_result tr;
	struct link *l;
	char id[64] = "", dest[256];
	int fd, homed = 0;

	(void)state;
	station = stationd_open(&o, &eb);
	if (!station)
		printf("stationd_open: %s\n", eb.msg);
	assert_non_null(station);
	/* The daemon wrote its descriptors: the gadget can be bound. */
	assert_int_equal(ffs_emu_wait_ready(ffsemu, 2000), 0);
	assert_int_equal(ffs_emu_event(ffsemu, FUNCTIONFS_BIND, NULL), 0);
	assert_int_equal(ffs_emu_event(ffsemu, FUNCTIONFS_ENABLE, NULL), 0);
	assert_int_equal(pthread_create(&station_thread, NULL, run_station, NULL), 0);

	fd = dup(ffs_emu_host_fd(ffsemu));
	{
		struct link_trust ht;

		assert_int_equal(link_trust_load_host(&ht, NULL, 0, &eb), 0);
		lc.trust = &ht;
		l = link_open(transport_fd_new(fd, fd, "ffs-host"), &lc, &eb);
		link_trust_wipe(&ht);
	}
	assert_non_null(l);
	assert_int_equal(link_wait_connected(l, 5000, &eb), 0);
	for (int i = 0; i < 200 && !homed; i++) {
		assert_int_equal(link_call(l, &req, MSG_STATUS, &rep, 3000, &eb), 0);
		homed = rep->u.status.homed && rep->u.status.state == MSG_STATE_READY;
		msg_free(rep);
		if (!homed)
			usleep(100000);
	}
	assert_true(homed);
	printf("checked: STATUS over FunctionFS bulk endpoints: homed and ready\n");

	req = (struct msg)MSG_INIT(SCAN_START);
	req.u.scan_start.range_deg = 360;
	assert_int_equal(link_call(l, &req, MSG_SCAN_ACCEPTED, &rep, 3000, &eb), 0);
	assert_int_equal(rep->u.scan_accepted.confirm, 0);
	msg_free(rep);
	for (int i = 0; i < 300 && !id[0]; i++) {
		if (link_recv(l, &ev, 100) != 0)
			continue;
		if (ev->type == MSG_EV_SCAN_DONE) {
			assert_int_equal(ev->u.ev_scan_done.ok, 1);
			snprintf(id, sizeof(id), "%s", ev->u.ev_scan_done.scan_id);
		}
		msg_free(ev);
	}
	assert_true(id[0] != 0);
	snprintf(dest, sizeof(dest), "%s/dl.ppm", dir);
	assert_int_equal(transfer_download(l, id, dest, NULL, &tr, &eb), 0);
	printf("checked: remote scan %s over USB, EV_SCAN_DONE, %llu-byte texture downloaded "
	       "and SHA-256 verified\n", id, (unsigned long long)tr.bytes);
	link_close(l);
	stationd_request_stop(station);
	pthread_join(station_thread, NULL);
	stationd_close(station);
	assert_int_equal(emu_gpio_get(chip, 2), 1);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_scan_over_usb),
	};
	return cmocka_run_group_tests_name("itest_motor_station_ffs", tests, setup, teardown);
}
