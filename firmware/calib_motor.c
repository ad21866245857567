/* calib_motor.c - motor calibration: steps per revolution from successive
 * home-switch rising edges at constant speed, and the home offset from the
 * front marker of the front target seen during one revolution. */
#include "firmware/calib.h"
#include "firmware/station_priv.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"

#define CALIB_EDGES_MAX   64
#define CALIB_TAIL_NS     (60 * 1000000LL)	/* inputs watched after the motion */
#define CALIB_MARKER_DEG  4.0	/* frames within this of the darkest one weigh in */
#define CALIB_MARKER_MIN  0.15	/* least relative depth of the front marker */

struct calib_run {
	int64_t edges[CALIB_EDGES_MAX];	/* rising home edges, step positions */
	int nedges;
	bool capture;
	int64_t *t;		/* frame mid-exposure times */
	float *level;		/* frame mean green level 0..255 */
	size_t n, cap;
};

static void calib_home_inputs(struct station *st, struct calib_run *r)
{
	struct gpio_event ev;
	int64_t tag;

	while (gpio_event_read(st->gpio, PIN_HOME, &ev) == 0)
		debounce_edge(&st->home_db, ev.asserted, ev.t_ns,
			      motor_position_at(st->motor, ev.t_ns));
	if (debounce_poll(&st->home_db, stationd_now_ns(), &tag) == 1 &&
	    r->nedges < CALIB_EDGES_MAX)
		r->edges[r->nedges++] = tag;
}

static int calib_frame(struct calib_run *r, const struct capture_slit *s)
{
	double sum = 0;

	if (r->n == r->cap) {
		size_t cap = r->cap ? r->cap * 2 : 1024;
		int64_t *t = realloc(r->t, cap * sizeof(*t));

		if (!t)
			return -ENOMEM;
		r->t = t;
		float *l = realloc(r->level, cap * sizeof(*l));
		if (!l)
			return -ENOMEM;
		r->level = l;
		r->cap = cap;
	}
	for (uint32_t y = 0; y < s->rows; y++)
		for (uint32_t x = 0; x < s->width; x++)
			sum += s->pixels[y * s->stride + x * 3 + 1];
	r->t[r->n] = s->t_ns;
	r->level[r->n] = (float)(sum / ((double)s->rows * s->width));
	r->n++;
	return 0;
}

/* Moves `steps` at speed sps (steps/s), watching the home switch and, if
 * r->capture, reading frames; the driver is off afterwards. */
static int calib_move(struct station *st, int64_t steps, double sps, struct timeline *tl,
		      struct calib_run *r, struct errbuf *eb)
{
	double acc = st->cfg.motor.accel_dps2 * config_steps_per_deg(&st->cfg);
	struct motor_result res;
	int rc, cam_rc = 0;
	int64_t tail = 0, p0 = motor_position(st->motor);

	if (r->capture && (rc = capture_start(st->cam, eb)) < 0) {
		stationd_fault(st, ST_FAULT_CAMERA, "%s", eb->msg);
		return rc;
	}
	rc = motor_enable(st->motor, true);
	if (rc == 0)
		rc = motor_move(st->motor, steps, sps, acc, tl);
	if (rc < 0) {
		if (r->capture)
			capture_stop(st->cam);
		motor_enable(st->motor, false);
		return errbuf_set(eb, rc, "calibration: cannot move the arm: %s",
				  rc == -EPERM ? "e-stop chain open" : strerror(-rc));
	}
	for (;;) {
		struct pollfd p = { .fd = motor_done_fd(st->motor), .events = POLLIN };
		int ready;

		if (!tail && calib_cancelled(st))
			motor_stop(st->motor);	/* decelerates; a fault has halted it already */

		if (r->capture && !cam_rc) {
			struct capture_slit s;
			int c = capture_read(st->cam, &s, 5);

			if (c == 0)
				cam_rc = calib_frame(r, &s);
			else if (c != -EAGAIN)
				cam_rc = c;
			if (cam_rc)
				motor_halt(st->motor);
		}
		ready = !tail && poll(&p, 1, r->capture && !cam_rc ? 0 : 5) > 0;
		calib_tick(st, (uint32_t)llabs(motor_position(st->motor) - p0), (uint32_t)llabs(steps));
		calib_home_inputs(st, r);
		if (ready) {
			motor_result(st->motor, &res);
			tail = stationd_now_ns() + CALIB_TAIL_NS;
		}
		if (tail && stationd_now_ns() >= tail)
			break;
	}
	if (r->capture)
		capture_stop(st->cam);
	motor_enable(st->motor, false);
	if (cam_rc) {
		if (cam_rc == -ENOMEM)
			return errbuf_set(eb, -ENOMEM, "calibration: out of memory for frames");
		stationd_fault(st, ST_FAULT_CAMERA, "%s: %s", st->cfg.camera.device,
			      cam_rc == -ENODEV ? "device disappeared" : strerror(-cam_rc));
		return errbuf_set(eb, cam_rc, "calibration: camera: %s", strerror(-cam_rc));
	}
	if (res.end == MOTOR_END_HALTED || res.end == MOTOR_END_STOPPED)
		return errbuf_set(eb, -ECANCELED, "calibration: the motion was halted (e-stop?)");
	if (res.end == MOTOR_END_ERROR) {
		stationd_fault(st, ST_FAULT_INTERNAL, "calibration: GPIO write failed: %s",
			      strerror(-res.error));
		return errbuf_set(eb, res.error, "calibration: GPIO write failed");
	}
	return 0;
}

/* Keeps the position within half a revolution of home (as scans do). */
static void calib_wrap_position(struct station *st)
{
	int64_t spr = llround(config_steps_per_rev(&st->cfg));
	int64_t pos = motor_position(st->motor), r = (pos + spr / 2) % spr;

	motor_set_position(st->motor, (r < 0 ? r + spr : r) - spr / 2);
}

int calib_steps_per_rev(struct station *st, const char *params, char *json, size_t len,
			struct errbuf *eb)
{
	struct calib_run r = { .nedges = 0 };
	double spr_cfg = config_steps_per_rev(&st->cfg), revs, dps, mean;
	int64_t dmin = INT64_MAX, dmax = INT64_MIN, measured;
	int rc;

	if ((rc = calib_param(params, "revolutions", 3, 2, 20, &revs, eb)) < 0 ||
	    (rc = calib_param(params, "speed_dps", st->cfg.motor.max_speed_dps, 1, 720, &dps,
			      eb)) < 0)
		return rc;
	revs = floor(revs);
	/* From home (the switch's edge, step 0): every later rising edge. */
	rc = calib_move(st, llround((revs + 0.25) * spr_cfg), dps * spr_cfg / 360, NULL, &r, eb);
	if (rc < 0) {
		calib_wrap_position(st);
		return rc;
	}
	if (r.nedges < 2) {
		stationd_fault(st, ST_FAULT_HOME_NOT_FOUND, "calibration: %d home crossings in %.0f "
			      "revolutions", r.nedges, revs);
		return errbuf_set(eb, -EIO, "steps_per_rev: only %d home-switch crossings in %.0f "
				  "revolutions (expected %.0f)", r.nedges, revs, revs);
	}
	for (int i = 1; i < r.nedges; i++) {
		int64_t d = r.edges[i] - r.edges[i - 1];

		dmin = d < dmin ? d : dmin;
		dmax = d > dmax ? d : dmax;
	}
	mean = (double)(r.edges[r.nedges - 1] - r.edges[0]) / (r.nedges - 1);
	measured = llround(mean);
	log_info("calibration steps_per_rev: %d crossings, steps between them %lld..%lld, "
		 "mean %.3f", r.nedges, (long long)dmin, (long long)dmax, mean);
	calib_lock(st);
	st->calib.has_spr = true;
	st->calib.steps_per_rev = (uint32_t)measured;
	rc = calib_save(st, eb);
	calib_unlock(st);
	calib_wrap_position(st);	/* with the measured revolution once stored */
	if (rc < 0)
		return rc;
	snprintf(json, len, "{\"measured\": %lld, \"configured\": %.0f, \"difference\": %.0f, "
		 "\"units\": \"steps\", \"crossings\": %d, \"min\": %lld, \"max\": %lld, "
		 "\"matches_config\": %s, \"pass\": %s, \"version\": %u}",
		 (long long)measured, st->calib.cfg_spr, measured - st->calib.cfg_spr, r.nedges,
		 (long long)dmin, (long long)dmax,
		 fabs(measured - st->calib.cfg_spr) < 0.5 ? "true" : "false",
		 dmax - dmin <= 1 ? "true" : "false", st->calib.version);
	return 0;
}

static int cmp_float(const void *a, const void *b)
{
	float x = *(const float *)a, y = *(const float *)b;

	return (x > y) - (x < y);
}

int calib_home_offset(struct station *st, const char *params, char *json, size_t len,
		      struct errbuf *eb)
{
	struct calib_run r = { .capture = true };
	double spr = config_steps_per_rev(&st->cfg), dps, bg, sw = 0, ss = 0, depth, off;
	int64_t steps = llround(1.1 * spr);
	struct timeline *tl;
	double *step = NULL;
	float *sorted = NULL;
	size_t peak = 0, hint = 0;
	int64_t p0;
	int rc;

	if ((rc = calib_param(params, "speed_dps", st->cfg.motor.home_speed_dps, 1, 720, &dps,
			      eb)) < 0)
		return rc;
	calib_wrap_position(st);
	p0 = motor_position(st->motor);
	tl = timeline_new((size_t)steps + 16);
	if (!tl)
		return errbuf_set(eb, -ENOMEM, "home_offset: timeline of %lld steps",
				  (long long)steps);
	rc = calib_move(st, steps, dps * spr / 360, tl, &r, eb);
	if (rc < 0)
		goto out;
	step = calloc(r.n ? r.n : 1, sizeof(*step));
	sorted = calloc(r.n ? r.n : 1, sizeof(*sorted));
	if (!step || !sorted) {
		rc = errbuf_set(eb, -ENOMEM, "home_offset: out of memory");
		goto out;
	}
	for (size_t i = 0; i < r.n; i++) {
		if (timeline_step_at(tl, r.t[i], &step[i], &hint) < 0)
			step[i] = NAN;
		sorted[i] = r.level[i];
	}
	if (r.n < 16) {
		rc = errbuf_set(eb, -EIO, "home_offset: only %zu frames in a revolution", r.n);
		goto out;
	}
	qsort(sorted, r.n, sizeof(*sorted), cmp_float);
	bg = sorted[r.n / 2];
	peak = r.n;	/* the darkest frame of the first revolution */
	for (size_t i = 0; i < r.n; i++)
		if (isfinite(step[i]) && step[i] < p0 + spr &&
		    (peak == r.n || r.level[i] < r.level[peak]))
			peak = i;
	if (peak == r.n) {
		rc = errbuf_set(eb, -EIO, "home_offset: no frame placed on the motion's timeline");
		goto out;
	}
	depth = bg > 0 ? (bg - r.level[peak]) / bg : 0;
	if (depth < CALIB_MARKER_MIN) {
		rc = errbuf_set(eb, -ENOENT, "home_offset: no front marker seen (darkest %.0f%% "
				"below the target's level; need %.0f%%): place the front target",
				depth * 100, CALIB_MARKER_MIN * 100);
		goto out;
	}
	for (size_t i = 0; i < r.n; i++) {
		double d = bg - r.level[i];

		if (!isfinite(step[i]) || fabs(step[i] - step[peak]) > CALIB_MARKER_DEG * spr / 360 ||
		    d <= 0)
			continue;
		sw += d;
		ss += d * step[i];
	}
	/* The camera faces angle 0 (the front) at step ss / sw. */
	off = -(ss / sw) * 360 / spr;
	off = fmod(off, 360);
	off = off > 180 ? off - 360 : off <= -180 ? off + 360 : off;
	log_info("calibration home_offset: %zu frames, marker at step %.2f (depth %.0f%%)", r.n,
		 ss / sw, depth * 100);
	calib_lock(st);
	st->calib.has_home = true;
	st->calib.home_offset_deg = off;
	rc = calib_save(st, eb);
	calib_unlock(st);
	if (rc == 0)
		snprintf(json, len, "{\"measured\": %.4f, \"configured\": %.4f, \"difference\": "
			 "%.4f, \"units\": \"deg\", \"marker_step\": %.3f, \"marker_depth\": %.3f, "
			 "\"frames\": %zu, \"pass\": true, \"version\": %u}", off,
			 st->calib.cfg_home_offset_deg, off - st->calib.cfg_home_offset_deg,
			 ss / sw, depth, r.n, st->calib.version);
out:
	calib_wrap_position(st);
	timeline_free(tl);
	free(step);
	free(sorted);
	free(r.t);
	free(r.level);
	return rc;
}
