/* itest_emu_calib.c - calibration off the daemon's main loop, on the
 * emulated station through its pty link: while steps_per_rev turns the arm
 * the station answers STATUS promptly with state CALIBRATING and sends its
 * log lines; an e-stop then cuts the emulator's motor driver at once (its
 * ENABLE line and the step pulses it still received, from the emulator's
 * records) and the request ends with a FAULT error; after a reset and
 * homing, SCAN_ABORT ends a running calibration with ABORTED and the driver
 * off. Without remote start, a calibration that moves the arm waits for the
 * operator (WAIT_CONFIRM, STATUS answered), an abort then ends it at once,
 * and the scan button starts it (CALIBRATING); a camera fault found by the
 * calibration (unplugged) is latched. The emulator's physics is
 * the truth: the arm turns (STATUS angle), the driver line goes low. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <errno.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/link.h"
#include "common/log.h"
#include "common/msg.h"
#include "common/transport.h"
#include "common/link_trust.h"
#include "tests/support/emu_run.h"

/* Far below the ~13 s the calibration below takes: a daemon that
 * calibrates inside its main loop answers after it (or never). */
#define STATUS_BOUND_MS 1000.0

static double now_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

static void dump(struct emu_run *r)
{
	char *log = emu_read_text(r->log), *rec = emu_read_text(r->record);

	fprintf(stderr, "--- daemon log\n%s\n--- emulator record\n%s\n", log ? log : "",
		rec ? rec : "");
	free(log);
	free(rec);
}

static int status(struct link *l, struct msg **rep, double *ms)
{
	struct msg req = MSG_INIT(STATUS_GET);
	struct errbuf eb = { "" };
	double t0 = now_ms();
	int rc = link_call(l, &req, MSG_STATUS, rep, 15000, &eb);

	*ms = now_ms() - t0;
	if (rc < 0)
		fprintf(stderr, "STATUS: %s\n", eb.msg);
	return rc;
}

/* Sends CALIB_STEP steps_per_rev (3 revolutions at 90 deg/s: ~13 s). */
static uint32_t start_spr(struct link *l)
{
	struct msg req = MSG_INIT(CALIB_STEP);
	struct errbuf eb = { "" };
	uint32_t id = 0;

	req.u.calib_step.kind = "steps_per_rev";
	req.u.calib_step.params = "{\"revolutions\": 3, \"speed_dps\": 90}";
	assert_int_equal(link_request(l, &req, &id, &eb), 0);
	return id;
}

/* STATUS for `for_ms`: every answer within the bound, CALIBRATING, the
 * motor enabled (after 0.5 s) and the arm turning; EV_LOG lines counted
 * meanwhile. */
static void poll_calibrating(struct link *l, uint32_t calib_id, double for_ms, int *answers,
			     double *worst_ms, double *turned_deg, int *calib_logs)
{
	double t0 = now_ms(), t_end = t0 + for_ms, ms;
	int32_t a0 = 0, a1 = 0;
	struct msg *rep, *ev;

	*answers = *calib_logs = 0;
	*worst_ms = 0;
	while (now_ms() < t_end) {
		assert_int_equal(status(l, &rep, &ms), 0);
		*worst_ms = ms > *worst_ms ? ms : *worst_ms;
		if (rep->u.status.state != MSG_STATE_CALIBRATING)
			fprintf(stderr, "state %u %s\n", rep->u.status.state, rep->u.status.state_name);
		assert_int_equal(rep->u.status.state, MSG_STATE_CALIBRATING);
		assert_string_equal(rep->u.status.state_name, "calibrating");
		/* (the worker enables the driver just after the request) */
		if (now_ms() - t0 > 500)
			assert_true(rep->u.status.flags & MSG_STATUS_MOTOR_ENABLED);
		if ((*answers)++ == 0)
			a0 = rep->u.status.angle_mdeg;
		a1 = rep->u.status.angle_mdeg;
		msg_free(rep);
		while (link_recv(l, &ev, 0) == 0) {
			if (ev->type == MSG_EV_LOG && strstr(ev->u.ev_log.text, "calibration steps_per_rev"))
				(*calib_logs)++;
			msg_free(ev);
		}
		/* the calibration has not answered yet */
		assert_int_equal(link_poll_reply(l, calib_id, &rep, 0), -ETIMEDOUT);
		usleep(100000);
	}
	*turned_deg = (a1 - a0) / 1000.0;
}

static struct link *connect_station(const char *port)
{
	struct link_config cfg = LINK_CONFIG_INIT(LINK_ROLE_HOST);
	struct errbuf eb = { "" };
	struct transport *t = NULL;
	struct link_trust tr;
	struct link *l;

	/* the test host user emu_run_start paired with the station */
	if (link_trust_load_host(&tr, NULL, 0, &eb) < 0)
		fail_msg("host trust: %s", eb.msg);
	cfg.trust = &tr;
	for (int i = 0; i < 100 && !t; i++) {
		t = transport_tty_open(port, 115200, &eb);
		if (!t)
			usleep(100000);
	}
	if (!t)
		fail_msg("%s: %s", port, eb.msg);
	l = link_open(t, &cfg, &eb);
	link_trust_wipe(&tr);
	assert_non_null(l);
	if (link_wait_connected(l, 10000, &eb) < 0)
		fail_msg("no session: %s", eb.msg);
	return l;
}

static void sanitizer_check(struct emu_run *run);

/* Stopped by the teardown too, so that a failed check leaves no emulator. */
static struct emu_run r;
static char port[320];

static int teardown(void **state)
{
	(void)state;
	if (r.pid > 0 && emu_run_alive(&r)) {
		emu_run_stop(&r);
		dump(&r);
	}
	if (r.dir[0])
		emu_run_free(&r);
	unlink(port);
	memset(&r, 0, sizeof(r));
	r.pid = -1;
	return 0;
}

static void test_calibration_off_the_main_loop(void **state)
{
	const char *args[] = { "--target", "front", "--max-speed", "360", "--home-speed", "90",
			       "--accel", "2000", "--supersample", "1", "--time-samples", "1",
			       "--allow-remote", "--pty-link", port, NULL };
	struct link *l;
	struct msg *rep;
	int answers, logs;
	double worst, turned, ms;
	uint32_t id;

	(void)state;
	if (!emu_run_program("scanstationd", port, sizeof(port)) ||
	    !emu_run_program("scanstation-emu", port, sizeof(port)))
		fail_msg("scanstationd or scanstation-emu not built in $BUILDDIR (a fault of this "
			 "tree, not a skip)");
	snprintf(port, sizeof(port), "/tmp/itest-calib-port-%d", (int)getpid());
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool homed = emu_run_wait_log(&r, "-> idle (homed)", 40);
	if (!homed)
		dump(&r);
	assert_true(homed);
	l = connect_station(port);

	/* 1. STATUS and log lines while the arm turns for the calibration. */
	id = start_spr(l);
	poll_calibrating(l, id, 2500, &answers, &worst, &turned, &logs);
	printf("checked: during steps_per_rev %d STATUS answers in 2.5 s, all CALIBRATING "
	       "(\"calibrating\", motor enabled), slowest %.1f ms (<= %.0f), arm turned %.1f deg "
	       "meanwhile (>= 90), %d calibration log lines as EV_LOG (>= 1) before its reply\n",
	       answers, worst, STATUS_BOUND_MS, turned, logs);
	assert_true(answers >= 10);
	assert_true(worst <= STATUS_BOUND_MS);
	assert_true(turned >= 90);
	assert_true(logs >= 1);

	/* 2. E-stop (SIGUSR2 opens the emulator's chain) during it. */
	double t_sig = now_ms();
	assert_int_equal(kill(r.pid, SIGUSR2), 0);
	int rc = link_wait_reply(l, id, &rep, 5000);
	double reply_ms = now_ms() - t_sig;
	assert_int_equal(rc, 0);
	printf("calibration reply after the e-stop: %s %s\n", msg_type_name(rep->type),
	       rep->type == MSG_ERROR ? rep->u.error.text : "");
	assert_int_equal(rep->type, MSG_ERROR);
	assert_int_equal(rep->u.error.code, MSG_ERR_FAULT);
	msg_free(rep);
	assert_int_equal(status(l, &rep, &ms), 0);
	int32_t ang0 = rep->u.status.angle_mdeg;
	int st_after = rep->u.status.state;
	bool enabled = rep->u.status.flags & MSG_STATUS_MOTOR_ENABLED;
	msg_free(rep);
	usleep(300000);
	assert_int_equal(status(l, &rep, &ms), 0);
	int32_t ang1 = rep->u.status.angle_mdeg;
	msg_free(rep);

	char *rec = emu_read_text(r.record);
	size_t pos = 0, after;
	double t_estop = 0, t_off = 0, t_on = 0;
	assert_non_null(rec);
	bool opened = emu_record_find(rec, &pos, "estop off", &t_estop);
	after = pos;
	bool off = opened && emu_record_find(rec, &pos, "enable line=1 off", &t_off);
	bool re_on = emu_record_find(rec, &after, "enable line=0 on", &t_on);
	if (!opened || !off)
		dump(&r);
	assert_true(opened && off);
	printf("checked: e-stop during the calibration: ENABLE off %.3f ms after the chain "
	       "opened (<= 5 ms), driver on again: %s (no), request answered FAULT %.0f ms after "
	       "the signal, STATUS state %d (10 ESTOP), motor enabled: %s (no), angle still "
	       "(%.3f -> %.3f deg)\n", (t_off - t_estop) * 1e3, re_on ? "yes" : "no", reply_ms,
	       st_after, enabled ? "yes" : "no", ang0 / 1e3, ang1 / 1e3);
	assert_true(t_off >= t_estop && (t_off - t_estop) * 1e3 <= 5.0);
	assert_false(re_on);
	assert_int_equal(st_after, MSG_STATE_ESTOP);
	assert_false(enabled);
	assert_int_equal(ang0, ang1);
	free(rec);

	/* 3. Close the chain, reset, home; SCAN_ABORT ends a calibration. */
	struct errbuf eb = { "" };
	struct msg req = MSG_INIT(FAULT_RESET);
	assert_int_equal(kill(r.pid, SIGUSR2), 0);
	usleep(300000);
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 5000, &eb), 0);
	req.type = MSG_HOME;
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 30000, &eb), 0);
	id = start_spr(l);
	poll_calibrating(l, id, 1000, &answers, &worst, &turned, &logs);
	req.type = MSG_SCAN_ABORT;
	double t_abort = now_ms();
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 5000, &eb), 0);
	double abort_ms = now_ms() - t_abort;
	rc = link_wait_reply(l, id, &rep, 5000);
	double end_ms = now_ms() - t_abort;
	assert_int_equal(rc, 0);
	printf("calibration reply after the abort: %s %s\n", msg_type_name(rep->type),
	       rep->type == MSG_ERROR ? rep->u.error.text : "");
	bool aborted = rep->type == MSG_ERROR && rep->u.error.code == MSG_ERR_ABORTED;
	msg_free(rep);
	assert_int_equal(status(l, &rep, &ms), 0);
	st_after = rep->u.status.state;
	enabled = rep->u.status.flags & MSG_STATUS_MOTOR_ENABLED;
	msg_free(rep);
	rec = emu_read_text(r.record);
	pos = 0;
	int n_off = 0;
	while (emu_record_find(rec, &pos, "enable line=1 off", &t_off))
		n_off++;
	double t_last_off = t_off;
	pos = 0;
	double t_last_on = 0;
	while (emu_record_find(rec, &pos, "enable line=0 on", &t_on))
		t_last_on = t_on;
	printf("checked: abort during a second calibration: OK in %.1f ms, the calibration "
	       "answered ABORTED %.0f ms after it (<= 2000): %s, STATUS state %d (3 READY), motor "
	       "enabled: %s (no), emulator's driver line last off after last on: %s\n", abort_ms,
	       end_ms, aborted ? "yes" : "no", st_after, enabled ? "yes" : "no",
	       t_last_off > t_last_on ? "yes" : "no");
	assert_true(aborted);
	assert_true(end_ms <= 2000);
	assert_int_equal(st_after, MSG_STATE_READY);
	assert_false(enabled);
	assert_true(n_off >= 1 && t_last_off > t_last_on);
	free(rec);

	link_close(l);
	int est = emu_run_stop(&r);
	/* The emulator's count of step pulses its driver got while disabled:
	 * a step thread that kept pulsing after the e-stop (driver cut, motion
	 * not halted) shows here. */
	rec = emu_read_text(r.record);
	pos = 0;
	double t_sum;
	unsigned long long pulses_disabled = ~0ull;
	assert_true(emu_record_find(rec, &pos, "summary ", &t_sum));
	const char *d = strstr(rec, "summary ");
	d = d ? strstr(d, " disabled=") : NULL;
	if (d)
		pulses_disabled = strtoull(d + 10, NULL, 10);
	free(rec);
	printf("checked: emulator exit status %d (0), step pulses while the driver was off %llu "
	       "(<= 2: the motion halted with the e-stop)\n", est, pulses_disabled);
	assert_int_equal(est, 0);
	assert_true(pulses_disabled <= 2);
	sanitizer_check(&r);
}

/* A sanitizer build's reports land in the daemon's log. */
static void sanitizer_check(struct emu_run *run)
{
	char *log = emu_read_text(run->log);
	bool bad = log && (strstr(log, "Sanitizer") || strstr(log, "runtime error:"));

	printf("checked: sanitizer reports in the daemon log: %s (none)\n", bad ? "yes" : "none");
	if (bad)
		fprintf(stderr, "%s\n", log);
	free(log);
	assert_false(bad);
}

static void test_calibration_waits_for_the_operator(void **state)
{
	const char *args[] = { "--target", "front", "--max-speed", "360", "--home-speed", "90",
			       "--accel", "2000", "--supersample", "1", "--time-samples", "1",
			       "--set", "safety.allow_remote_start=0",
			       "--set", "safety.confirm_timeout_s=20", "--unplug-at", "1",
			       "--pty-link", port, NULL };
	struct errbuf eb = { "" };
	struct msg req = MSG_INIT(SCAN_ABORT), *rep;
	struct link *l;
	double ms, worst = 0, t0;
	uint32_t id;
	int n = 0, rc;

	(void)state;
	snprintf(port, sizeof(port), "/tmp/itest-calib-port-%d", (int)getpid());
	assert_int_equal(emu_run_start(&r, NULL, args), 0);
	bool homed = emu_run_wait_log(&r, "-> idle (homed)", 40);
	if (!homed)
		dump(&r);
	assert_true(homed);
	l = connect_station(port);

	/* Waiting: STATUS answered, WAIT_CONFIRM, confirm WAITING, driver off. */
	id = start_spr(l);
	for (t0 = now_ms(); now_ms() - t0 < 1000; n++) {
		assert_int_equal(status(l, &rep, &ms), 0);
		worst = ms > worst ? ms : worst;
		assert_int_equal(rep->u.status.state, MSG_STATE_WAIT_CONFIRM);
		assert_int_equal(rep->u.status.confirm, 1);
		assert_false(rep->u.status.flags & MSG_STATUS_MOTOR_ENABLED);
		msg_free(rep);
		assert_int_equal(link_poll_reply(l, id, &rep, 0), -ETIMEDOUT);
		usleep(100000);
	}
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 5000, &eb), 0);
	t0 = now_ms();
	rc = link_wait_reply(l, id, &rep, 5000);
	double end_ms = now_ms() - t0;
	assert_int_equal(rc, 0);
	bool aborted = rep->type == MSG_ERROR && rep->u.error.code == MSG_ERR_ABORTED;
	printf("checked: waiting for the operator: %d STATUS answers WAIT_CONFIRM/WAITING, driver "
	       "off, slowest %.1f ms (<= %.0f); abort -> %s '%s' in %.0f ms (ABORTED, <= 1000)\n",
	       n, worst, STATUS_BOUND_MS, msg_type_name(rep->type),
	       rep->type == MSG_ERROR ? rep->u.error.text : "", end_ms);
	msg_free(rep);
	assert_true(n >= 5 && worst <= STATUS_BOUND_MS);
	assert_true(aborted && end_ms <= 1000);

	/* The operator's button starts it. */
	id = start_spr(l);
	usleep(300000);
	assert_int_equal(kill(r.pid, SIGUSR1), 0);
	int state_seen = -1;
	for (t0 = now_ms(); now_ms() - t0 < 3000; usleep(50000)) {
		assert_int_equal(status(l, &rep, &ms), 0);
		state_seen = rep->u.status.state;
		msg_free(rep);
		if (state_seen == MSG_STATE_CALIBRATING)
			break;
	}
	double started_ms = now_ms() - t0;
	assert_int_equal(link_call(l, &req, MSG_OK, NULL, 5000, &eb), 0);
	rc = link_wait_reply(l, id, &rep, 5000);
	assert_int_equal(rc, 0);
	aborted = rep->type == MSG_ERROR && rep->u.error.code == MSG_ERR_ABORTED;
	msg_free(rep);
	printf("checked: scan button (SIGUSR1) -> state %d (8 CALIBRATING) %.0f ms after the "
	       "press (<= 3000), then aborted: %s\n", state_seen, started_ms,
	       aborted ? "yes" : "no");
	assert_int_equal(state_seen, MSG_STATE_CALIBRATING);
	assert_true(aborted);

	/* A fault the worker finds (the camera was unplugged at 1 s) is
	 * latched by the main loop when the worker has ended. */
	struct msg cq = MSG_INIT(CALIB_STEP);
	cq.u.calib_step.kind = "exposure";
	cq.u.calib_step.params = "";
	rc = link_call(l, &cq, MSG_CALIB_RESULT, NULL, 10000, &eb);
	assert_int_equal(status(l, &rep, &ms), 0);
	int fstate = rep->u.status.state, fault = rep->u.status.fault;
	printf("checked: exposure calibration with the camera unplugged: '%s' (ERROR FAULT), then "
	       "STATUS state %d (9 FAULT), fault %d (4 camera): %s\n", rc < 0 ? eb.msg : "ok",
	       fstate, fault, rep->u.status.fault_text);
	msg_free(rep);
	assert_true(rc < 0);
	assert_non_null(strstr(eb.msg, ": FAULT: "));
	assert_int_equal(fstate, MSG_STATE_FAULT);
	assert_int_equal(fault, MSG_FAULT_CAMERA);
	link_close(l);
	assert_int_equal(emu_run_stop(&r), 0);
	sanitizer_check(&r);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_teardown(test_calibration_off_the_main_loop, teardown),
		cmocka_unit_test_teardown(test_calibration_waits_for_the_operator, teardown),
	};

	log_set_level(LOG_LVL_WARN);
	return cmocka_run_group_tests(tests, NULL, NULL);
}
