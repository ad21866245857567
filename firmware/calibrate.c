/* calibrate.c - the technician's calibration steps (CALIB_STEP): routes
 * each kind to its procedure after the safety checks, runs it off the main
 * loop and answers the request when it ends.
 *
 * Safety (the same rules as a scan): no latched fault, e-stop chain closed,
 * arm homed, nothing else running (state idle/ready). Kinds that move the
 * arm (steps_per_rev, home_offset) need the operator's scan button within
 * safety.confirm_timeout_s unless safety.allow_remote_start is set: a
 * remote calibration request moves the arm only with someone at the
 * station. Camera kinds do not move the arm and need no confirmation.
 *
 * The confirmation is the state machine's (ARMED, as for a host-started
 * scan); the procedure itself runs in a worker thread while the station is
 * CALIBRATING, so the main loop keeps answering STATUS, logs and every
 * other request, and latches an e-stop at once (the e-stop thread has cut
 * the driver before that). While the worker runs it owns the motor's
 * completions, the home switch's events and the camera; the main loop
 * leaves them alone. SCAN_ABORT or the operator's button ask it to end
 * (the motion decelerates, a frame grab stops at the next frame); the
 * state stays CALIBRATING until it has. A fault the worker finds is latched
 * by the main loop when the worker has ended (stationd_fault defers it). */
#include "firmware/calib.h"
#include "firmware/station_priv.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <string.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "common/log.h"
#include "common/version.h"

int calib_param(const char *params, const char *key, double def, double lo, double hi,
		double *out, struct errbuf *eb)
{
	cJSON *o, *v;
	int rc = 0;

	*out = def;
	if (!params || !params[0])
		return 0;
	o = cJSON_Parse(params);
	if (!cJSON_IsObject(o)) {
		cJSON_Delete(o);
		return errbuf_set(eb, -EINVAL, "calibration params: not a JSON object: %.80s",
				  params);
	}
	v = cJSON_GetObjectItemCaseSensitive(o, key);
	if (v && (!cJSON_IsNumber(v) || !(v->valuedouble >= lo && v->valuedouble <= hi)))
		rc = errbuf_set(eb, -EINVAL, "calibration params: \"%s\" must be a number in "
				"[%g, %g]", key, lo, hi);
	else if (v)
		*out = v->valuedouble;
	cJSON_Delete(o);
	return rc;
}

bool calib_cancelled(struct station *st)
{
	return atomic_load(&st->cal.cancel);
}

void calib_lock(struct station *st)
{
	pthread_mutex_lock(&st->cal.lock);
}

void calib_unlock(struct station *st)
{
	pthread_mutex_unlock(&st->cal.lock);
}

void calib_tick(struct station *st, uint32_t done, uint32_t total)
{
	int64_t now = stationd_now_ns();

	if (now >= st->cal.next_progress_ns) {
		struct msg m = MSG_INIT(EV_PROGRESS);

		m.u.ev_progress.op = "calib";
		m.u.ev_progress.scan_id = "";
		m.u.ev_progress.done = done;
		m.u.ev_progress.total = total;
		stationd_send(st, &m);
		st->cal.next_progress_ns = now + 250000000;
	}
}

static int calib_ready(struct station *st, const char *kind, bool moves, struct errbuf *eb)
{
	if (st->sm.state == ST_FAULT)
		return errbuf_set(eb, -EPERM, "calibration %s: a fault is latched (%s); reset first",
				  kind, st_fault_name(st->sm.fault));
	if (!st->sm.estop_closed || motor_estop_open(st->motor))
		return errbuf_set(eb, -EPERM, "calibration %s: e-stop chain open", kind);
	if (st->sm.state != ST_IDLE && st->sm.state != ST_DONE)
		return errbuf_set(eb, -EBUSY, "calibration %s: the station is %s", kind,
				  st_state_name(st->sm.state));
	if (moves && !st->sm.homed)
		return errbuf_set(eb, -ENOTCONN, "calibration %s: the arm is not homed; home first",
				  kind);
	return 0;
}

static const struct {
	const char *kind;
	bool moves;
	int (*fn)(struct station *, const char *, char *, size_t, struct errbuf *);
} calib_kinds[] = {
	{ "steps_per_rev", true, calib_steps_per_rev },
	{ "home_offset", true, calib_home_offset },
	{ "exposure", false, calib_exposure },
	{ "white_balance", false, calib_white_balance },
	{ "flat_field", false, calib_flat_field },
	{ "vertical_scale", false, calib_vertical_scale },
	{ "camera_height", false, calib_vertical_scale },	/* measured together */
};

/* ---- the worker -------------------------------------------------------- */

/* Set on the worker's own thread (its pthread_t may not be stored yet when
 * it first runs). */
static _Thread_local bool calib_on_worker;

static void *calib_worker(void *arg)
{
	struct station *st = arg;
	struct calib_job *j = &st->cal;
	uint64_t one = 1;

	calib_on_worker = true;
	j->rc = calib_kinds[j->kind].fn(st, j->params, j->json, sizeof(j->json), &j->eb);
	if (j->rc < 0 && atomic_load(&j->cancel) && !j->fault)
		j->rc = errbuf_set(&j->eb, -ECANCELED, "calibration %s: aborted (%s)",
				   calib_kinds[j->kind].kind, j->cancel_why);
	if (write(j->done_fd, &one, sizeof(one)) < 0) {
		/* eventfd with room: cannot fail */
	}
	return NULL;
}

bool calib_in_worker(const struct station *st)
{
	(void)st;
	return calib_on_worker;
}

void calib_defer_fault(struct station *st, enum st_fault f, const char *text)
{
	if (st->cal.fault)
		return;		/* the first cause stays */
	st->cal.fault = f;
	snprintf(st->cal.fault_text, sizeof(st->cal.fault_text), "%s", text);
}

int calib_start(struct station *st)
{
	struct calib_job *j = &st->cal;
	int rc;

	atomic_store(&j->cancel, false);
	j->fault = ST_FAULT_NONE;
	j->fault_text[0] = 0;
	j->json[0] = 0;
	j->eb.msg[0] = 0;
	j->rc = 0;
	j->next_progress_ns = 0;
	log_info("calibration %s: start (params %s)", calib_kinds[j->kind].kind,
		 j->params[0] ? j->params : "{}");
	j->running = true;
	rc = pthread_create(&j->thread, NULL, calib_worker, st);
	if (rc) {
		j->running = false;
		j->rc = errbuf_set(&j->eb, -rc, "calibration: cannot start its thread: %s",
				   strerror(rc));
		calib_finish(st);
		return -rc;
	}
	return 0;
}

void calib_cancel(struct station *st, const char *why)
{
	if (!st->cal.running || atomic_load(&st->cal.cancel))
		return;
	snprintf(st->cal.cancel_why, sizeof(st->cal.cancel_why), "%s", why);
	atomic_store(&st->cal.cancel, true);
	log_info("calibration %s: stopping (%s)", calib_kinds[st->cal.kind].kind, why);
}

void calib_finish(struct station *st)
{
	struct calib_job *j = &st->cal;
	const char *kind = calib_kinds[j->kind].kind;
	uint64_t v;
	char reason[160];

	if (j->running) {
		pthread_join(j->thread, NULL);
		j->running = false;
		if (read(j->done_fd, &v, sizeof(v)) < 0) {
			/* already drained */
		}
	}
	if (j->fault)
		stationd_fault(st, j->fault, "%s", j->fault_text);
	if (j->fault && j->rc < 0)
		j->rc = -EPERM;	/* the reply says FAULT; eb keeps the cause */
	else if (st->sm.state == ST_FAULT && j->rc == -ECANCELED)
		j->rc = errbuf_set(&j->eb, -EPERM, "calibration %s: stopped by a fault: %s", kind,
				   st->sm.fault_text);
	/* A new exposure is in force at once, as the configuration key's is. */
	if (j->rc == 0 && strcmp(kind, "exposure") == 0 &&
	    st->cfg.camera.exposure_us != (int)st->cam_info.exposure_us &&
	    station_config_live(st, "camera.exposure_us", &j->eb) < 0) {
		log_error("calibration exposure: stored, not in force: %s", j->eb.msg);
		j->rc = -EIO;
	}
	if (j->rc < 0)
		log_warn("calibration %s: %s", kind, j->eb.msg);
	else
		log_info("calibration %s: %s", kind, j->json);
	snprintf(reason, sizeof(reason), "calibration %s %s", kind,
		 j->rc == 0 ? "done" : j->rc == -ECANCELED ? "aborted" : "failed");
	if (st->sm.state == ST_CALIBRATING)
		stationd_event(st, ST_EV_CALIB_DONE, 0, reason, NULL);
	if (j->req_id) {
		serve_calib_reply(st, j->req_id, kind, j->rc, j->rc < 0 ? j->eb.msg : j->json);
		j->req_id = 0;
	}
	free(j->params);
	j->params = NULL;
}

void calib_confirm_ended(struct station *st, enum st_state to, const char *reason)
{
	struct calib_job *j = &st->cal;
	const char *kind = calib_kinds[j->kind].kind;
	char text[320];
	int rc = -ECANCELED;

	if (!j->req_id || j->running || to == ST_CALIBRATING)
		return;
	if (to == ST_IDLE && st->sm.confirm == ST_CONFIRM_TIMEOUT) {
		/* DENIED, not TIMEOUT: hosts read a TIMEOUT error as link trouble. */
		rc = -EACCES;
		snprintf(text, sizeof(text), "calibration %s: the operator did not confirm at the "
			 "station within %d s (press the scan button, or set "
			 "safety.allow_remote_start)", kind, st->cfg.safety.confirm_timeout_s);
	} else {
		if (to == ST_FAULT)
			rc = -EPERM;
		snprintf(text, sizeof(text), "calibration %s: %s", kind, reason);
	}
	log_warn("%s", text);
	serve_calib_reply(st, j->req_id, kind, rc, text);
	j->req_id = 0;
	free(j->params);
	j->params = NULL;
}

int calibrate_request(struct station *st, uint32_t req_id, const char *kind,
		      const char *params, struct errbuf *eb)
{
	const char *why = NULL;
	int rc;

	if (!st->calib.loaded)
		calib_load(st, eb);
	eb->msg[0] = 0;
	for (size_t i = 0; i < sizeof(calib_kinds) / sizeof(calib_kinds[0]); i++) {
		if (!kind || strcmp(kind, calib_kinds[i].kind) != 0)
			continue;
		if (st->cal.running || st->cal.req_id)
			return errbuf_set(eb, -EBUSY, "calibration %s: calibration %s is still "
					  "running", kind, calib_kinds[st->cal.kind].kind);
		rc = calib_ready(st, kind, calib_kinds[i].moves, eb);
		if (rc < 0)
			return rc;
		st->cal.params = strdup(params ? params : "");
		if (!st->cal.params)
			return errbuf_set(eb, -ENOMEM, "calibration: out of memory");
		st->cal.kind = i;
		st->cal.req_id = req_id;
		rc = stationd_event(st, ST_EV_CALIB_REQUEST, calib_kinds[i].moves, NULL, &why);
		if (rc < 0) {
			st->cal.req_id = 0;
			free(st->cal.params);
			st->cal.params = NULL;
			return errbuf_set(eb, rc, "calibration %s: %s", kind, why ? why : "refused");
		}
		if (st->sm.state == ST_ARMED)
			log_info("calibration %s: waiting %d s for the operator's scan button", kind,
				 st->cfg.safety.confirm_timeout_s);
		return 0;
	}
	return errbuf_set(eb, -ENOTSUP, "calibration '%s' is not known to firmware %s (kinds: "
			  "steps_per_rev, home_offset, exposure, white_balance, flat_field, "
			  "vertical_scale)", kind && kind[0] ? kind : "(none)", FIRMWARE_VERSION);
}
