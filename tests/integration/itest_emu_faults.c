/* itest_emu_faults.c - the real daemon on the emulated station under
 * faults: e-stop during a scan, a stalled arm, an unplugged camera, and a
 * bad configuration, pin map or device. Observed through the daemon's log,
 * the emulator's records (CLOCK_MONOTONIC times) and the scan store. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "tests/support/emu_run.h"

static void need_programs(void)
{
	char p[512];

	if (!emu_run_program("scanstationd", p, sizeof(p)) ||
	    !emu_run_program("scanstation-emu", p, sizeof(p))) {
		/* programs of this tree: not built is a failure, not a skip */
		fail_msg("scanstationd or scanstation-emu not built in $BUILDDIR");
	}
}

static void dump_on_failure(struct emu_run *r, bool ok)
{
	if (ok)
		return;
	char *log = emu_read_text(r->log), *rec = emu_read_text(r->record);
	fprintf(stderr, "--- daemon log\n%s\n--- emulator record\n%s\n", log ? log : "", rec ? rec : "");
	free(log);
	free(rec);
}

/* The daemon's log text after the first "-> fault (" line, or NULL. */
static const char *fault_line(const char *log)
{
	return log ? strstr(log, "-> fault (") : NULL;
}

static void test_estop_during_scan(void **state)
{
	const char *args[] = { "--target", "stripes", "--max-speed", "60", "--button-at", "1.0",
			       "--estop-at", "scan+1.0", "--estop-release-at", "scan+2.0",
			       "--button-every", "3.5", NULL };
	struct emu_run r;
	char names[4][64];

	(void)state;
	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool faulted = emu_run_wait_log(&r, "-> fault (", 20);
	/* wait past the release and two more presses of the button */
	sleep(6);
	bool alive = emu_run_alive(&r);
	emu_run_stop(&r);
	dump_on_failure(&r, faulted);
	assert_true(faulted);
	assert_true(alive);

	char *rec = emu_read_text(r.record), *log = emu_read_text(r.log);
	size_t pos = 0;
	double t_estop = 0, t_off = 0, t_on = 0;
	assert_non_null(rec);
	assert_true(emu_record_find(rec, &pos, "estop off", &t_estop));
	size_t after = pos;
	assert_true(emu_record_find(rec, &pos, "enable line=1 off", &t_off));
	double latency_ms = (t_off - t_estop) * 1e3;
	/* the driver never comes back on after the e-stop */
	bool re_enabled = emu_record_find(rec, &after, "enable line=0 on", &t_on);
	const char *fl = fault_line(log);
	char reason[160] = "";
	if (fl)
		sscanf(fl, "-> fault (%159[^)])", reason);
	bool scanning_again = fl && strstr(fl, "-> scanning");
	int nscans = emu_list_scans(r.store, names, 4);
	printf("checked: ENABLE off %.3f ms after the e-stop edge (<= 5 ms), state fault (%s), "
	       "%d scans stored (0), driver re-enabled after the e-stop: %s (no), scan started "
	       "again by the button before a reset: %s (no)\n", latency_ms, reason, nscans,
	       re_enabled ? "yes" : "no", scanning_again ? "yes" : "no");
	assert_true(latency_ms >= 0 && latency_ms <= 5.0);
	assert_non_null(strcasestr(reason, "stop"));
	assert_int_equal(nscans, 0);
	assert_false(re_enabled);
	assert_false(scanning_again);
	free(rec);
	free(log);
	emu_run_free(&r);
}

static void test_stall(void **state)
{
	const char *args[] = { "--target", "stripes", "--max-speed", "60", "--button-at", "1.0",
			       "--stall-at", "150", NULL };
	struct emu_run r;
	char names[4][64];

	(void)state;
	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool faulted = emu_run_wait_log(&r, "-> fault (", 20);
	emu_run_stop(&r);
	dump_on_failure(&r, faulted);
	assert_true(faulted);

	char *rec = emu_read_text(r.record), *log = emu_read_text(r.log);
	size_t pos = 0;
	double t_jam = 0, t_off = 0;
	assert_true(emu_record_find(rec, &pos, "arm stalled", &t_jam));
	assert_true(emu_record_find(rec, &pos, "enable line=1 off", &t_off));
	char reason[160] = "";
	sscanf(fault_line(log), "-> fault (%159[^)])", reason);
	double rev_s = 360.0 / 60.0;
	int nscans = emu_list_scans(r.store, names, 4);
	printf("checked: stall at 150 deg detected %.2f s after the jam (<= one revolution, %.1f s), "
	       "reason \"%s\" names the stall, %d scans stored (0)\n", t_off - t_jam, rev_s, reason,
	       nscans);
	assert_true(t_off - t_jam <= rev_s);
	assert_true(strcasestr(reason, "stall") != NULL);
	assert_int_equal(nscans, 0);
	free(rec);
	free(log);
	emu_run_free(&r);
}

/* Lost steps, not a jam: the emulated driver loses every step faster than
 * 45 deg/s (--miss-above-dps), so a scan at 60 deg/s turns the arm far less
 * than the daemon counts. Its stall check (the home mark not crossed where
 * the step count says, within motor.stall_tolerance_deg) must catch it
 * within a revolution of the scan's start, stop the driver and store
 * nothing; the emulator's own count of missed steps proves they were lost. */
static void test_missed_steps(void **state)
{
	/* homing at 20 deg/s loses nothing; the button once it is done */
	const char *args[] = { "--target", "stripes", "--max-speed", "60", "--button-at", "4.0",
			       "--home-speed", "20", "--miss-above-dps", "45", NULL };
	struct emu_run r;
	char names[4][64];

	(void)state;
	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool faulted = emu_run_wait_log(&r, "-> fault (", 30);
	emu_run_stop(&r);
	dump_on_failure(&r, faulted);
	assert_true(faulted);

	char *rec = emu_read_text(r.record), *log = emu_read_text(r.log);
	size_t pos = 0;
	double t_button = 0, t_off = 0;
	unsigned long long missed = 0;
	const char *sum = rec ? strstr(rec, "summary ") : NULL;
	char reason[160] = "";

	assert_non_null(rec);
	assert_true(emu_record_find(rec, &pos, "scan_button on", &t_button));
	assert_true(emu_record_find(rec, &pos, "enable line=1 off", &t_off));
	assert_non_null(sum);
	assert_non_null(strstr(sum, "missed="));
	sscanf(strstr(sum, "missed="), "missed=%llu", &missed);
	sscanf(fault_line(log), "-> fault (%159[^)])", reason);
	int nscans = emu_list_scans(r.store, names, 4);
	printf("checked: %llu steps lost above 45 deg/s -> fault \"%s\" %.2f s after the button "
	       "(<= one revolution at 60 deg/s + 2 s of start), driver off, %d scans stored (0)\n",
	       missed, reason, t_off - t_button, nscans);
	assert_true(missed > 100);
	assert_true(strcasestr(reason, "stall") != NULL);
	assert_true(t_off - t_button <= 360.0 / 60.0 + 2.0);
	assert_int_equal(nscans, 0);
	free(rec);
	free(log);
	emu_run_free(&r);
}

/* One microstep per full step (200 steps per revolution): a healthy
 * revolution is not taken for a stall at its closing home crossing. */
static void test_full_steps_no_false_stall(void **state)
{
	const char *args[] = { "--target", "stripes", "--microsteps", "1", "--button-at", "1.0",
			       NULL };
	struct emu_run r;
	char names[4][64];

	(void)state;
	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool stored = emu_run_wait_log(&r, "-> done (scan stored)", 25);
	emu_run_stop(&r);
	dump_on_failure(&r, stored);
	char *log = emu_read_text(r.log);
	assert_non_null(log);
	const char *fl = fault_line(log);
	const char *cross = strstr(log, " home crossings");
	int ncross = -1, nscans = emu_list_scans(r.store, names, 4);
	while (cross && cross > log && cross[-1] != ' ')
		cross--;
	if (cross)
		ncross = atoi(cross);
	printf("checked: microsteps 1: scan stored: %s, fault: %s, %d home crossing(s) seen (1), "
	       "%d scans stored (1)\n", stored ? "yes" : "no", fl ? fl : "none", ncross, nscans);
	assert_true(stored);
	assert_null(fl);
	assert_int_equal(ncross, 1);
	assert_int_equal(nscans, 1);
	free(log);
	emu_run_free(&r);
}

static void test_camera_unplug(void **state)
{
	const char *args[] = { "--target", "stripes", "--max-speed", "60", "--button-at", "1.0",
			       "--unplug-at", "scan+1.0", NULL };
	struct emu_run r;
	char names[4][64];

	(void)state;
	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool faulted = emu_run_wait_log(&r, "-> fault (", 20);
	sleep(2);
	bool alive = emu_run_alive(&r);
	emu_run_stop(&r);
	dump_on_failure(&r, faulted);
	assert_true(faulted);

	char *log = emu_read_text(r.log);
	char reason[160] = "";
	sscanf(fault_line(log), "-> fault (%159[^)])", reason);
	int nscans = emu_list_scans(r.store, names, 4);
	printf("checked: camera unplugged during the scan: fault (%s) names the camera, daemon "
	       "still serving 2 s later: %s, %d scans listed (0)\n", reason, alive ? "yes" : "no",
	       nscans);
	assert_true(strcasestr(reason, "camera") != NULL);
	assert_true(alive);
	assert_int_equal(nscans, 0);
	free(log);
	emu_run_free(&r);
}

/* The daemon documents exit status 1 for a configuration, pin map or device
 * it cannot use (scanstationd --help). The emulator exits with the daemon's
 * status (128 + signal for a crash); its record says it was the daemon's. */
#define DAEMON_EXIT_CONFIG 1

static bool daemon_exited_with(const struct emu_run *r, int code)
{
	char want[48];
	char *rec = emu_read_text(r->record);
	bool ok;

	snprintf(want, sizeof(want), "daemon exited status=%d", code);
	ok = rec && strstr(rec, want);
	free(rec);
	return ok;
}

/* Runs the daemon with one bad setting; it must exit with status 1 and a
 * message containing every needle. */
static void bad_setting(const char *what, const char *set, const char *const *needles)
{
	const char *args[] = { "--set", set, NULL };
	struct emu_run r;

	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	int st = emu_run_wait_exit(&r, 20);
	if (st == -ETIMEDOUT)
		st = emu_run_stop(&r);
	char *log = emu_read_text(r.log);
	bool all = log != NULL;
	for (int i = 0; needles[i] && all; i++)
		all = strstr(log, needles[i]) != NULL;
	const char *err = log ? strstr(log, "error") : NULL;
	char line[200] = "";
	if (err)
		sscanf(err, "%199[^\n]", line);
	bool own = daemon_exited_with(&r, DAEMON_EXIT_CONFIG);
	printf("checked: %s: exit status %d (%d, the daemon's own per the record: %s), message "
	       "\"%s\" names", what, st, DAEMON_EXIT_CONFIG, own ? "yes" : "no", line);
	for (int i = 0; needles[i]; i++)
		printf(" \"%s\"", needles[i]);
	printf(": %s\n", all ? "yes" : "no");
	dump_on_failure(&r, all && st == DAEMON_EXIT_CONFIG && own);
	assert_int_equal(st, DAEMON_EXIT_CONFIG);
	assert_true(own);
	assert_true(all);
	free(log);
	emu_run_free(&r);
}

static int conf_line_of(const char *path, const char *key)
{
	char *t = emu_read_text(path);
	int line = 1, found = -1;

	for (char *p = t; p && *p; p++) {
		if (p == t || p[-1] == '\n') {
			if (!strncmp(p, key, strlen(key)) && (p[strlen(key)] == ' ' || p[strlen(key)] == '=')) {
				found = line;
				break;
			}
		}
		if (*p == '\n')
			line++;
	}
	free(t);
	return found;
}

static void test_bad_config(void **state)
{
	(void)state;
	/* the written config is in the run dir; the line of microsteps is fixed
	 * by the writer, so find it in a dry copy first */
	const char *args[] = { "--set", "motor.microsteps=many", NULL };
	struct emu_run r;

	need_programs();
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	int st = emu_run_wait_exit(&r, 20);
	if (st == -ETIMEDOUT)
		st = emu_run_stop(&r);
	char conf[400], where[420];
	snprintf(conf, sizeof(conf), "%s/station.conf", r.dir);
	int line = conf_line_of(conf, "microsteps");
	snprintf(where, sizeof(where), "station.conf:%d", line);
	char *log = emu_read_text(r.log);
	bool named = log && strstr(log, where) && strstr(log, "microsteps") && strstr(log, "many");
	bool own = daemon_exited_with(&r, DAEMON_EXIT_CONFIG);
	printf("checked: bad value: exit status %d (%d, the daemon's own per the record: %s), the "
	       "message names %s, the key and the value: %s\n", st, DAEMON_EXIT_CONFIG,
	       own ? "yes" : "no", where, named ? "yes" : "no");
	dump_on_failure(&r, named && st == DAEMON_EXIT_CONFIG && own);
	assert_true(line > 0);
	assert_int_equal(st, DAEMON_EXIT_CONFIG);
	assert_true(own);
	assert_true(named);
	free(log);
	emu_run_free(&r);
}

static void test_bad_pinmap(void **state)
{
	char path[] = "/tmp/itest_emu_badpins_XXXXXX.conf", set[128];
	int fd = mkstemps(path, 5);

	(void)state;
	assert_true(fd >= 0);
	const char *text = "[board]\nname = broken\ngpiochip = /dev/gpiochip0\n\n[pins]\nstep = 0\n"
			   "dir = 0\nenable = 2\nhome = 3\nestop = 4\nscan_button = 5\nled_ready = 6\n"
			   "led_busy = 7\nled_fault = 8\n";
	assert_true(write(fd, text, strlen(text)) == (ssize_t)strlen(text));
	close(fd);
	snprintf(set, sizeof(set), "board.pinmap=%s", path);
	const char *base = strrchr(path, '/') + 1;
	char where[96];
	snprintf(where, sizeof(where), "%s:7", base);	/* dir = 0: line 7 repeats step's line */
	const char *needles[] = { where, "dir", NULL };
	bad_setting("pin map with two signals on one line", set, needles);
	unlink(path);
}

static void test_bad_device(void **state)
{
	const char *needles[] = { "/dev/video7", NULL };

	(void)state;
	bad_setting("camera device that does not exist", "camera.device=/dev/video7", needles);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_estop_during_scan),
		cmocka_unit_test(test_stall),
		cmocka_unit_test(test_missed_steps),
		cmocka_unit_test(test_full_steps_no_false_stall),
		cmocka_unit_test(test_camera_unplug),
		cmocka_unit_test(test_bad_config),
		cmocka_unit_test(test_bad_pinmap),
		cmocka_unit_test(test_bad_device),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
