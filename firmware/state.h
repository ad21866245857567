/* state.h - the station's state machine: pure logic, no I/O, no clock.
 *
 *   boot -> homing -> idle -> armed -> scanning -> stitching -> done -> idle
 *   idle -> (armed ->) calibrating -> idle   (CALIB_STEP; the procedure runs
 *   off the main loop and ends with ST_EV_CALIB_DONE)
 *   any -> fault (e-stop, stall, home not found, camera, storage), latched
 *   until a deliberate reset whose cause is gone.
 *
 * The caller feeds events with the current time and performs the actions
 * returned (start homing, start a scan, stop motion, ...). Every transition
 * is reported through the callback with a reason, which the daemon logs as
 * "state: OLD -> NEW (reason)" and sends to the host as EV_STATE.
 * Not thread-safe: the daemon's main thread owns it.
 */
#ifndef FIRMWARE_STATE_H
#define FIRMWARE_STATE_H

#include <stdbool.h>
#include <stdint.h>

enum st_state {
	ST_BOOT = 0,
	ST_HOMING,
	ST_IDLE,
	ST_ARMED,	/* a host request waits for the operator's button */
	ST_SCANNING,
	ST_STITCHING,
	ST_DONE,
	ST_FAULT,
	ST_CALIBRATING,	/* a calibration procedure runs (its worker thread) */
	ST_COUNT
};

/* Fault causes; the numbers are the protocol's MSG_FAULT_* codes. */
enum st_fault {
	ST_FAULT_NONE = 0,
	ST_FAULT_ESTOP = 1,
	ST_FAULT_STALL = 2,
	ST_FAULT_HOME_NOT_FOUND = 3,
	ST_FAULT_CAMERA = 4,
	ST_FAULT_STORAGE = 5,
	ST_FAULT_INTERNAL = 6,
};

enum st_event {
	ST_EV_BOOTED,		/* devices open; arg: home now (1) or stay unhomed */
	ST_EV_HOME_REQUEST,	/* from the host */
	ST_EV_SCAN_REQUEST,	/* from the host */
	ST_EV_BUTTON,		/* operator's scan button pressed (debounced) */
	ST_EV_TICK,		/* time passed (timeouts) */
	ST_EV_HOMED,		/* homing finished */
	ST_EV_MOTION_DONE,	/* scan motion and capture finished */
	ST_EV_STITCH_DONE,	/* texture stored */
	ST_EV_ABORT,		/* host abort */
	ST_EV_FAULT,		/* arg: enum st_fault */
	ST_EV_RESET,		/* deliberate fault reset */
	ST_EV_CALIB_REQUEST,	/* from the host; arg: the kind moves the arm (1) */
	ST_EV_CALIB_DONE,	/* the calibration procedure ended (any outcome) */
};

/* Actions for the caller (bit mask). */
enum st_action {
	ST_ACT_START_HOMING = 1u << 0,
	ST_ACT_START_SCAN = 1u << 1,
	ST_ACT_STOP_MOTION = 1u << 2,	/* decelerate or (fault) stop at once */
	ST_ACT_DISABLE_DRIVER = 1u << 3,
	ST_ACT_START_STITCH = 1u << 4,
	ST_ACT_DISCARD_SCAN = 1u << 5,
	ST_ACT_CONFIRM_WAIT = 1u << 6,	/* tell the host: waiting for the operator */
	ST_ACT_CONFIRM_END = 1u << 7,	/* confirmation resolved (see st.confirm) */
	ST_ACT_START_CALIB = 1u << 8,	/* start the calibration worker */
	ST_ACT_CANCEL_CALIB = 1u << 9,	/* ask the running calibration to end */
};

/* Confirmation state; the numbers are the protocol's confirm codes. */
enum st_confirm {
	ST_CONFIRM_NONE = 0, ST_CONFIRM_WAITING, ST_CONFIRM_CONFIRMED,
	ST_CONFIRM_DECLINED, ST_CONFIRM_TIMEOUT,
};

enum st_pending { ST_PENDING_NONE = 0, ST_PENDING_HOME, ST_PENDING_SCAN, ST_PENDING_CALIB };

typedef void (*st_transition_fn)(void *ctx, enum st_state from, enum st_state to,
				 const char *reason);

struct st_machine {
	enum st_state state;
	bool homed;
	bool estop_closed;	/* input, kept current by the caller */
	bool allow_remote_start;
	int64_t confirm_timeout_ns;
	enum st_pending pending;
	enum st_confirm confirm;
	int64_t confirm_deadline_ns;
	enum st_fault fault;
	char fault_text[256];
	st_transition_fn on_transition;
	void *ctx;
};

/* Starts in ST_BOOT, not homed, e-stop assumed open until told. */
void st_init(struct st_machine *m, bool allow_remote_start, int64_t confirm_timeout_ns,
	     st_transition_fn fn, void *ctx);

/* Handles one event at time now_ns. arg: see enum st_event; text: detail
 * for faults (copied). Returns the actions (>= 0), or refuses:
 * -EBUSY (not in a state that allows it), -EPERM (fault latched or e-stop
 * open), -ENOTCONN (arm not homed); *why (if not NULL) gets a sentence. */
int st_handle(struct st_machine *m, enum st_event ev, int arg, const char *text,
	      int64_t now_ns, const char **why);

/* Names: "boot", "homing", ... / "e-stop", "motor stall", ... */
const char *st_state_name(enum st_state s);
const char *st_fault_name(enum st_fault f);
/* The protocol's STATUS/EV_STATE state code (MSG_STATE_*) for the machine's
 * state, or for a given state (homed, fault as it was then). */
int st_proto_state(const struct st_machine *m);
int st_proto_state_of(enum st_state s, bool homed, enum st_fault fault);
/* Time left for the operator's confirmation (0 if not waiting). */
int64_t st_confirm_left_ns(const struct st_machine *m, int64_t now_ns);

#endif
