/* test_state.c - the station state machine: the scan path, operator
 * confirmation and its timeout, fault latching and reset, refusals, and
 * calibration (CALIBRATING until the procedure has ended). */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "firmware/state.h"

#define MS 1000000LL

struct trace {
	char text[2048];
	int count;
};

static void on_transition(void *ctx, enum st_state from, enum st_state to, const char *reason)
{
	struct trace *t = ctx;

	snprintf(t->text + strlen(t->text), sizeof(t->text) - strlen(t->text), "%s>%s(%s);",
		 st_state_name(from), st_state_name(to), reason);
	t->count++;
}

static void boot_homed(struct st_machine *m, struct trace *t, bool remote)
{
	memset(t, 0, sizeof(*t));
	st_init(m, remote, 30000 * MS, on_transition, t);
	m->estop_closed = true;
	assert_int_equal(st_handle(m, ST_EV_BOOTED, 1, NULL, 0, NULL), ST_ACT_START_HOMING);
	assert_int_equal(st_handle(m, ST_EV_HOMED, 0, NULL, 0, NULL), ST_ACT_DISABLE_DRIVER);
	assert_int_equal(m->state, ST_IDLE);
	assert_true(m->homed);
}

static void test_button_scan_path(void **state)
{
	struct st_machine m;
	struct trace t;
	int act;

	(void)state;
	boot_homed(&m, &t, false);
	act = st_handle(&m, ST_EV_BUTTON, 0, NULL, 0, NULL);
	assert_int_equal(act, ST_ACT_START_SCAN);
	act = st_handle(&m, ST_EV_MOTION_DONE, 0, NULL, 0, NULL);
	assert_int_equal(act, ST_ACT_DISABLE_DRIVER | ST_ACT_START_STITCH);
	assert_int_equal(st_handle(&m, ST_EV_STITCH_DONE, 0, NULL, 0, NULL), 0);
	assert_int_equal(m.state, ST_IDLE);
	assert_string_equal(t.text, "boot>homing(boot: homing the arm);homing>idle(homed);"
			    "idle>scanning(scan button);scanning>stitching(scan motion complete);"
			    "stitching>done(scan stored);done>idle(ready for the next scan);");
	printf("checked: boot->homing->idle->scanning->stitching->done->idle, %d transitions "
	       "with reasons\n", t.count);
}

static void test_remote_scan_waits_for_button(void **state)
{
	struct st_machine m;
	struct trace t;
	const char *why;
	int act;

	(void)state;
	boot_homed(&m, &t, false);
	act = st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 1000 * MS, NULL);
	assert_int_equal(act, ST_ACT_CONFIRM_WAIT);
	assert_int_equal(m.state, ST_ARMED);
	assert_int_equal(m.confirm, ST_CONFIRM_WAITING);
	assert_true(st_confirm_left_ns(&m, 11000 * MS) == 20000 * MS);
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 2000 * MS, &why), -EBUSY);
	assert_int_equal(st_handle(&m, ST_EV_TICK, 0, NULL, 30999 * MS, NULL), 0);
	assert_int_equal(m.state, ST_ARMED);
	act = st_handle(&m, ST_EV_BUTTON, 0, NULL, 31000 * MS - 1, NULL);
	assert_int_equal(act, ST_ACT_CONFIRM_END | ST_ACT_START_SCAN);
	assert_int_equal(m.state, ST_SCANNING);
	assert_int_equal(m.confirm, ST_CONFIRM_CONFIRMED);
	printf("checked: host scan armed, still waiting at 29.999 s, button at 29.999999 s "
	       "starts it (confirm=%d); second request refused: %s\n", m.confirm, why);
}

static void test_confirmation_timeout(void **state)
{
	struct st_machine m;
	struct trace t;
	int act;

	(void)state;
	boot_homed(&m, &t, false);
	st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 5000 * MS, NULL);
	act = st_handle(&m, ST_EV_TICK, 0, NULL, 35000 * MS, NULL);
	assert_int_equal(act, ST_ACT_CONFIRM_END);
	assert_int_equal(m.state, ST_IDLE);
	assert_int_equal(m.confirm, ST_CONFIRM_TIMEOUT);
	assert_non_null(strstr(t.text, "armed>idle(operator confirmation timed out)"));
	/* A press after the timeout starts a local scan, not the stale one. */
	assert_int_equal(st_handle(&m, ST_EV_BUTTON, 0, NULL, 36000 * MS, NULL), ST_ACT_START_SCAN);
	printf("checked: no button for 30 s -> idle with confirm=TIMEOUT\n");
}

static void test_remote_start_allowed(void **state)
{
	struct st_machine m;
	struct trace t;

	(void)state;
	boot_homed(&m, &t, true);
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, NULL), ST_ACT_START_SCAN);
	assert_int_equal(m.state, ST_SCANNING);
	printf("checked: allow_remote_start=yes -> host request scans at once\n");
}

static void test_fault_latches_until_reset(void **state)
{
	struct st_machine m;
	struct trace t;
	const char *why;
	int act;

	(void)state;
	boot_homed(&m, &t, true);
	st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, NULL);
	m.estop_closed = false;
	act = st_handle(&m, ST_EV_FAULT, ST_FAULT_ESTOP, "chain opened", 0, NULL);
	assert_int_equal(act, ST_ACT_STOP_MOTION | ST_ACT_DISABLE_DRIVER | ST_ACT_DISCARD_SCAN);
	assert_int_equal(m.state, ST_FAULT);
	assert_false(m.homed);
	assert_int_equal(st_proto_state(&m), 10);
	assert_int_equal(st_proto_state_of(ST_SCANNING, false, ST_FAULT_NONE), 5);
	assert_int_equal(st_proto_state_of(ST_IDLE, false, ST_FAULT_NONE), 1);
	assert_int_equal(st_proto_state_of(ST_ARMED, true, ST_FAULT_NONE), 4);
	/* A later fault does not replace the first cause. */
	st_handle(&m, ST_EV_FAULT, ST_FAULT_CAMERA, "gone", 0, NULL);
	assert_int_equal(m.fault, ST_FAULT_ESTOP);
	/* Everything that would move is refused while latched. */
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, &why), -EPERM);
	assert_int_equal(st_handle(&m, ST_EV_HOME_REQUEST, 0, NULL, 0, NULL), -EPERM);
	assert_int_equal(st_handle(&m, ST_EV_BUTTON, 0, NULL, 0, NULL), 0);
	assert_int_equal(m.state, ST_FAULT);
	/* Reset refused while the chain is still open, accepted once closed. */
	assert_int_equal(st_handle(&m, ST_EV_RESET, 0, NULL, 0, NULL), -EPERM);
	m.estop_closed = true;
	assert_int_equal(m.state, ST_FAULT);
	assert_int_equal(st_handle(&m, ST_EV_RESET, 0, NULL, 0, NULL), ST_ACT_DISABLE_DRIVER);
	assert_int_equal(m.state, ST_IDLE);
	/* Not homed after an e-stop: the scan needs homing first. */
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, NULL), -ENOTCONN);
	assert_non_null(strstr(t.text, "scanning>fault(e-stop: chain opened)"));
	printf("checked: e-stop latched (proto state 10), second fault ignored, requests "
	       "refused (%s), reset refused while open, accepted when closed\n", why);
}

static void test_camera_fault_keeps_home(void **state)
{
	struct st_machine m;
	struct trace t;

	(void)state;
	boot_homed(&m, &t, true);
	st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, NULL);
	st_handle(&m, ST_EV_FAULT, ST_FAULT_CAMERA, "device gone", 0, NULL);
	assert_true(m.homed);
	assert_int_equal(st_proto_state(&m), 9);
	assert_int_equal(st_handle(&m, ST_EV_RESET, 0, NULL, 0, NULL), ST_ACT_DISABLE_DRIVER);
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, NULL), ST_ACT_START_SCAN);
	printf("checked: camera fault keeps the home position; scan possible after reset\n");
}

static void test_boot_with_estop_open_and_refusals(void **state)
{
	struct st_machine m;
	struct trace t = { { 0 }, 0 };
	const char *why;

	(void)state;
	st_init(&m, false, 1000 * MS, on_transition, &t);
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, &why), -EBUSY);
	st_handle(&m, ST_EV_BOOTED, 1, NULL, 0, NULL);
	assert_int_equal(m.state, ST_FAULT);
	assert_int_equal(m.fault, ST_FAULT_ESTOP);
	m.estop_closed = true;
	st_handle(&m, ST_EV_RESET, 0, NULL, 0, NULL);
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, &why), -ENOTCONN);
	/* Button when not homed homes first; host home request waits for it. */
	assert_int_equal(st_handle(&m, ST_EV_HOME_REQUEST, 0, NULL, 0, NULL), ST_ACT_CONFIRM_WAIT);
	assert_int_equal(st_handle(&m, ST_EV_BUTTON, 0, NULL, 1, NULL),
			 ST_ACT_CONFIRM_END | ST_ACT_START_HOMING);
	assert_int_equal(m.state, ST_HOMING);
	assert_int_equal(st_handle(&m, ST_EV_ABORT, 0, NULL, 2, NULL),
			 ST_ACT_STOP_MOTION | ST_ACT_DISABLE_DRIVER);
	m.estop_closed = false;
	assert_int_equal(st_handle(&m, ST_EV_BUTTON, 0, NULL, 3, &why), -EPERM);
	printf("checked: boot with open chain -> fault; unhomed scan refused (%s); host "
	       "homing needs the button; button with open chain refused\n", "not homed");
}

static void test_calibration(void **state)
{
	struct st_machine m;
	struct trace t;
	const char *why = NULL;
	int act;

	(void)state;
	/* Camera kind: straight to CALIBRATING, proto state 8, other
	 * requests refused as busy, the end back to idle. */
	boot_homed(&m, &t, false);
	act = st_handle(&m, ST_EV_CALIB_REQUEST, 0, NULL, 0, NULL);
	assert_int_equal(act, ST_ACT_START_CALIB);
	assert_int_equal(m.state, ST_CALIBRATING);
	assert_int_equal(st_proto_state(&m), 8);
	assert_string_equal(st_state_name(m.state), "calibrating");
	assert_int_equal(st_handle(&m, ST_EV_SCAN_REQUEST, 0, NULL, 0, &why), -EBUSY);
	assert_int_equal(st_handle(&m, ST_EV_HOME_REQUEST, 0, NULL, 0, NULL), -EBUSY);
	assert_int_equal(st_handle(&m, ST_EV_CALIB_REQUEST, 0, NULL, 0, NULL), -EBUSY);
	/* Abort asks the procedure to end; the state stays until it has. */
	act = st_handle(&m, ST_EV_ABORT, 0, NULL, 0, NULL);
	assert_int_equal(act, ST_ACT_STOP_MOTION | ST_ACT_CANCEL_CALIB);
	assert_int_equal(m.state, ST_CALIBRATING);
	assert_int_equal(st_handle(&m, ST_EV_CALIB_DONE, 0, "calibration exposure aborted", 0,
				   NULL), ST_ACT_DISABLE_DRIVER);
	assert_int_equal(m.state, ST_IDLE);
	assert_true(m.homed);

	/* A kind that moves the arm waits for the operator, then calibrates. */
	act = st_handle(&m, ST_EV_CALIB_REQUEST, 1, NULL, 0, NULL);
	assert_int_equal(act, ST_ACT_CONFIRM_WAIT);
	assert_int_equal(m.state, ST_ARMED);
	act = st_handle(&m, ST_EV_BUTTON, 0, NULL, 1 * MS, NULL);
	assert_int_equal(act, ST_ACT_CONFIRM_END | ST_ACT_START_CALIB);
	assert_int_equal(m.state, ST_CALIBRATING);
	assert_int_equal(m.confirm, ST_CONFIRM_CONFIRMED);
	/* The button during calibration stops it as it stops a scan. */
	assert_int_equal(st_handle(&m, ST_EV_BUTTON, 0, NULL, 2 * MS, NULL),
			 ST_ACT_STOP_MOTION | ST_ACT_CANCEL_CALIB);
	/* An e-stop latches at once and cancels the procedure. */
	act = st_handle(&m, ST_EV_FAULT, ST_FAULT_ESTOP, "chain opened", 3 * MS, NULL);
	assert_true(act & ST_ACT_STOP_MOTION);
	assert_true(act & ST_ACT_DISABLE_DRIVER);
	assert_true(act & ST_ACT_CANCEL_CALIB);
	assert_int_equal(m.state, ST_FAULT);
	assert_false(m.homed);
	/* Its late end changes nothing. */
	assert_int_equal(st_handle(&m, ST_EV_CALIB_DONE, 0, NULL, 4 * MS, NULL), 0);
	assert_int_equal(m.state, ST_FAULT);

	/* Not homed: a moving kind is refused, a camera kind is not. */
	assert_int_equal(st_handle(&m, ST_EV_RESET, 0, NULL, 5 * MS, NULL), ST_ACT_DISABLE_DRIVER);
	assert_int_equal(st_handle(&m, ST_EV_CALIB_REQUEST, 1, NULL, 5 * MS, &why), -ENOTCONN);
	assert_int_equal(st_handle(&m, ST_EV_CALIB_REQUEST, 0, NULL, 5 * MS, NULL),
			 ST_ACT_START_CALIB);

	/* Remote start allowed: a moving kind starts without the button. */
	boot_homed(&m, &t, true);
	assert_int_equal(st_handle(&m, ST_EV_CALIB_REQUEST, 1, NULL, 0, NULL), ST_ACT_START_CALIB);
	assert_int_equal(m.state, ST_CALIBRATING);
	printf("checked: calibration: camera kind idle->calibrating (proto 8), scan/home/calib "
	       "refused busy, abort keeps calibrating until done, moving kind armed->button->"
	       "calibrating, button and e-stop cancel (fault latched, homed lost), late done "
	       "ignored, unhomed moving kind refused, remote start skips the button\n");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_button_scan_path),
		cmocka_unit_test(test_remote_scan_waits_for_button),
		cmocka_unit_test(test_confirmation_timeout),
		cmocka_unit_test(test_remote_start_allowed),
		cmocka_unit_test(test_fault_latches_until_reset),
		cmocka_unit_test(test_camera_fault_keeps_home),
		cmocka_unit_test(test_boot_with_estop_open_and_refusals),
		cmocka_unit_test(test_calibration),
	};
	return cmocka_run_group_tests_name("state", tests, NULL, NULL);
}
