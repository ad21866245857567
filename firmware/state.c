/* state.c - transitions of the station state machine. */
#include "firmware/state.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

static const char *const st_names[ST_COUNT] = {
	"boot", "homing", "idle", "armed", "scanning", "stitching", "done", "fault",
	"calibrating",
};

const char *st_state_name(enum st_state s)
{
	return (unsigned)s < ST_COUNT ? st_names[s] : "?";
}

const char *st_fault_name(enum st_fault f)
{
	switch (f) {
	case ST_FAULT_NONE: return "none";
	case ST_FAULT_ESTOP: return "e-stop";
	case ST_FAULT_STALL: return "motor stall";
	case ST_FAULT_HOME_NOT_FOUND: return "home not found";
	case ST_FAULT_CAMERA: return "camera";
	case ST_FAULT_STORAGE: return "storage";
	case ST_FAULT_INTERNAL: return "internal";
	}
	return "?";
}

int st_proto_state_of(enum st_state s, bool homed, enum st_fault fault)
{
	switch (s) {
	case ST_BOOT: return 0;
	case ST_HOMING: return 2;
	case ST_IDLE: return homed ? 3 : 1;
	case ST_ARMED: return 4;
	case ST_SCANNING: return 5;
	case ST_STITCHING: return 6;
	case ST_DONE: return 3;
	case ST_FAULT: return fault == ST_FAULT_ESTOP ? 10 : 9;
	case ST_CALIBRATING: return 8;
	default: return 9;
	}
}

int st_proto_state(const struct st_machine *m)
{
	return st_proto_state_of(m->state, m->homed, m->fault);
}

void st_init(struct st_machine *m, bool allow_remote_start, int64_t confirm_timeout_ns,
	     st_transition_fn fn, void *ctx)
{
	memset(m, 0, sizeof(*m));
	m->state = ST_BOOT;
	m->allow_remote_start = allow_remote_start;
	m->confirm_timeout_ns = confirm_timeout_ns;
	m->on_transition = fn;
	m->ctx = ctx;
}

int64_t st_confirm_left_ns(const struct st_machine *m, int64_t now_ns)
{
	if (m->state != ST_ARMED || m->confirm != ST_CONFIRM_WAITING)
		return 0;
	return m->confirm_deadline_ns > now_ns ? m->confirm_deadline_ns - now_ns : 0;
}

static void st_go(struct st_machine *m, enum st_state to, const char *reason)
{
	enum st_state from = m->state;

	m->state = to;
	if (m->on_transition)
		m->on_transition(m->ctx, from, to, reason);
}

static int st_refuse(const char **why, int code, const char *text)
{
	if (why)
		*why = text;
	return code;
}

/* Motion may start only with the e-stop chain closed and no fault. */
static int st_motion_allowed(const struct st_machine *m, const char **why)
{
	if (!m->estop_closed)
		return st_refuse(why, -EPERM, "the e-stop chain is open");
	return 0;
}

static int st_arm(struct st_machine *m, enum st_pending what, int64_t now_ns)
{
	m->pending = what;
	m->confirm = ST_CONFIRM_WAITING;
	m->confirm_deadline_ns = now_ns + m->confirm_timeout_ns;
	st_go(m, ST_ARMED, what == ST_PENDING_SCAN ?
	      "host requested a scan; waiting for the operator's button" :
	      what == ST_PENDING_CALIB ?
	      "host requested a calibration that moves the arm; waiting for the operator's button" :
	      "host requested homing; waiting for the operator's button");
	return ST_ACT_CONFIRM_WAIT;
}

static int st_fault(struct st_machine *m, int arg, const char *text)
{
	enum st_state from = m->state;
	char reason[320];
	int act = ST_ACT_STOP_MOTION | ST_ACT_DISABLE_DRIVER;

	if (m->state == ST_FAULT)
		return 0;	/* the first cause stays latched */
	m->fault = arg > 0 && arg <= ST_FAULT_INTERNAL ? (enum st_fault)arg : ST_FAULT_INTERNAL;
	snprintf(m->fault_text, sizeof(m->fault_text), "%s", text ? text : "");
	if (from == ST_SCANNING || from == ST_STITCHING)
		act |= ST_ACT_DISCARD_SCAN;
	if (from == ST_ARMED) {
		m->confirm = ST_CONFIRM_DECLINED;
		act |= ST_ACT_CONFIRM_END;
	}
	if (from == ST_CALIBRATING)
		act |= ST_ACT_CANCEL_CALIB;
	/* A motor fault loses the arm's position. */
	if (m->fault == ST_FAULT_ESTOP || m->fault == ST_FAULT_STALL ||
	    m->fault == ST_FAULT_HOME_NOT_FOUND || from == ST_HOMING)
		m->homed = false;
	m->pending = ST_PENDING_NONE;
	snprintf(reason, sizeof(reason), "%s%s%s", st_fault_name(m->fault),
		 m->fault_text[0] ? ": " : "", m->fault_text);
	st_go(m, ST_FAULT, reason);
	return act;
}

int st_handle(struct st_machine *m, enum st_event ev, int arg, const char *text,
	      int64_t now_ns, const char **why)
{
	int rc;

	if (why)
		*why = NULL;
	if (ev == ST_EV_FAULT)
		return st_fault(m, arg, text);
	if (m->state == ST_FAULT) {
		if (ev == ST_EV_RESET) {
			if (!m->estop_closed)
				return st_refuse(why, -EPERM, "the e-stop chain is still open");
			m->fault = ST_FAULT_NONE;
			m->fault_text[0] = 0;
			st_go(m, ST_IDLE, m->homed ? "fault reset" : "fault reset; arm not homed");
			return ST_ACT_DISABLE_DRIVER;
		}
		if (ev == ST_EV_TICK || ev == ST_EV_HOMED || ev == ST_EV_MOTION_DONE ||
		    ev == ST_EV_STITCH_DONE || ev == ST_EV_ABORT || ev == ST_EV_BUTTON ||
		    ev == ST_EV_CALIB_DONE)
			return 0;	/* late completions of what the fault stopped */
		return st_refuse(why, -EPERM, "a fault is latched; reset it first");
	}
	if (ev == ST_EV_RESET)
		return 0;	/* nothing latched: a reset is harmless */

	switch (m->state) {
	case ST_BOOT:
		if (ev != ST_EV_BOOTED)
			return ev == ST_EV_TICK ? 0 : st_refuse(why, -EBUSY, "the station is starting");
		if (!m->estop_closed)
			return st_fault(m, ST_FAULT_ESTOP, "chain open at start");
		if (arg) {
			st_go(m, ST_HOMING, "boot: homing the arm");
			return ST_ACT_START_HOMING;
		}
		st_go(m, ST_IDLE, "boot: arm not homed");
		return ST_ACT_DISABLE_DRIVER;

	case ST_IDLE:
	case ST_DONE:
		switch (ev) {
		case ST_EV_BUTTON:
			if ((rc = st_motion_allowed(m, why)) < 0)
				return rc;
			if (!m->homed) {
				st_go(m, ST_HOMING, "scan button: homing first");
				return ST_ACT_START_HOMING;
			}
			st_go(m, ST_SCANNING, "scan button");
			return ST_ACT_START_SCAN;
		case ST_EV_HOME_REQUEST:
			if ((rc = st_motion_allowed(m, why)) < 0)
				return rc;
			if (!m->allow_remote_start)
				return st_arm(m, ST_PENDING_HOME, now_ns);
			st_go(m, ST_HOMING, "host requested homing");
			return ST_ACT_START_HOMING;
		case ST_EV_SCAN_REQUEST:
			if ((rc = st_motion_allowed(m, why)) < 0)
				return rc;
			if (!m->homed)
				return st_refuse(why, -ENOTCONN, "the arm is not homed");
			if (!m->allow_remote_start)
				return st_arm(m, ST_PENDING_SCAN, now_ns);
			st_go(m, ST_SCANNING, "host started a scan (remote start allowed)");
			return ST_ACT_START_SCAN;
		case ST_EV_CALIB_REQUEST:
			if (arg) {
				if ((rc = st_motion_allowed(m, why)) < 0)
					return rc;
				if (!m->homed)
					return st_refuse(why, -ENOTCONN, "the arm is not homed");
				if (!m->allow_remote_start)
					return st_arm(m, ST_PENDING_CALIB, now_ns);
			}
			st_go(m, ST_CALIBRATING, arg ? "host started a calibration (remote start "
			      "allowed)" : "host started a camera calibration");
			return ST_ACT_START_CALIB;
		case ST_EV_ABORT:
		case ST_EV_TICK:
			return 0;
		default:
			return st_refuse(why, -EBUSY, "nothing is running");
		}

	case ST_ARMED:
		switch (ev) {
		case ST_EV_BUTTON:
			if ((rc = st_motion_allowed(m, why)) < 0)
				return rc;
			m->confirm = ST_CONFIRM_CONFIRMED;
			if (m->pending == ST_PENDING_HOME) {
				m->pending = ST_PENDING_NONE;
				st_go(m, ST_HOMING, "operator confirmed homing");
				return ST_ACT_CONFIRM_END | ST_ACT_START_HOMING;
			}
			if (m->pending == ST_PENDING_CALIB) {
				m->pending = ST_PENDING_NONE;
				st_go(m, ST_CALIBRATING, "operator confirmed the calibration");
				return ST_ACT_CONFIRM_END | ST_ACT_START_CALIB;
			}
			m->pending = ST_PENDING_NONE;
			st_go(m, ST_SCANNING, "operator confirmed the scan");
			return ST_ACT_CONFIRM_END | ST_ACT_START_SCAN;
		case ST_EV_TICK:
			if (now_ns < m->confirm_deadline_ns)
				return 0;
			m->confirm = ST_CONFIRM_TIMEOUT;
			m->pending = ST_PENDING_NONE;
			st_go(m, ST_IDLE, "operator confirmation timed out");
			return ST_ACT_CONFIRM_END;
		case ST_EV_ABORT:
			m->confirm = ST_CONFIRM_DECLINED;
			m->pending = ST_PENDING_NONE;
			st_go(m, ST_IDLE, "aborted by the host before confirmation");
			return ST_ACT_CONFIRM_END;
		default:
			return st_refuse(why, -EBUSY, "waiting for the operator's confirmation");
		}

	case ST_HOMING:
		switch (ev) {
		case ST_EV_HOMED:
			m->homed = true;
			st_go(m, ST_IDLE, "homed");
			return ST_ACT_DISABLE_DRIVER;
		case ST_EV_ABORT:
			m->homed = false;
			st_go(m, ST_IDLE, "homing aborted");
			return ST_ACT_STOP_MOTION | ST_ACT_DISABLE_DRIVER;
		case ST_EV_TICK:
			return 0;
		default:
			return st_refuse(why, -EBUSY, "homing is in progress");
		}

	case ST_SCANNING:
		switch (ev) {
		case ST_EV_MOTION_DONE:
			st_go(m, ST_STITCHING, "scan motion complete");
			return ST_ACT_DISABLE_DRIVER | ST_ACT_START_STITCH;
		case ST_EV_ABORT:
		case ST_EV_BUTTON:
			st_go(m, ST_IDLE, ev == ST_EV_ABORT ? "scan aborted by the host" :
			      "scan aborted by the operator");
			return ST_ACT_STOP_MOTION | ST_ACT_DISABLE_DRIVER | ST_ACT_DISCARD_SCAN;
		case ST_EV_TICK:
			return 0;
		default:
			return st_refuse(why, -EBUSY, "a scan is in progress");
		}

	case ST_STITCHING:
		switch (ev) {
		case ST_EV_STITCH_DONE:
			st_go(m, ST_DONE, "scan stored");
			st_go(m, ST_IDLE, "ready for the next scan");
			return 0;
		case ST_EV_ABORT:
			st_go(m, ST_IDLE, "stitching aborted by the host");
			return ST_ACT_DISCARD_SCAN;
		case ST_EV_TICK:
		case ST_EV_BUTTON:
			return 0;
		default:
			return st_refuse(why, -EBUSY, "the scan is being stitched");
		}

	case ST_CALIBRATING:
		/* The state stays until the procedure has ended (its motion
		 * stopped, its devices released): only then may anything else
		 * start. An abort or the operator's button asks it to end. */
		switch (ev) {
		case ST_EV_CALIB_DONE:
			st_go(m, ST_IDLE, text && text[0] ? text : "calibration ended");
			return ST_ACT_DISABLE_DRIVER;
		case ST_EV_ABORT:
		case ST_EV_BUTTON:
			return ST_ACT_STOP_MOTION | ST_ACT_CANCEL_CALIB;
		case ST_EV_TICK:
			return 0;
		default:
			return st_refuse(why, -EBUSY, "a calibration is in progress");
		}

	default:
		return st_refuse(why, -EBUSY, "unexpected state");
	}
}
