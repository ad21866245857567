/* station_priv.h - the station's shared state between its source files
 * (stationd.c main loop, station_home.c, station_scan.c, station_serve.c,
 * estop.c). Internal to the daemon. */
#ifndef FIRMWARE_STATION_PRIV_H
#define FIRMWARE_STATION_PRIV_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "common/identity.h"
#include "common/keylist.h"
#include "common/link.h"
#include "common/scanmeta.h"
#include "firmware/calib.h"
#include "firmware/capture.h"
#include "firmware/config.h"
#include "firmware/debounce.h"
#include "firmware/gpio.h"
#include "firmware/motor.h"
#include "firmware/pinmap.h"
#include "firmware/stall.h"
#include "firmware/state.h"
#include "firmware/stitch.h"
#include "firmware/store.h"
#include "firmware/timeline.h"

enum home_phase { HOME_NONE = 0, HOME_BACKOFF, HOME_SEEK, HOME_RETURN };

struct estop_watch {
	pthread_t thread;
	bool running;
	int quit_fd;		/* eventfd: ends the thread */
	int notify_fd;		/* eventfd: the main loop re-reads the chain */
	struct gpio *gpio;
	struct motor *motor;
	atomic_llong trips;
	atomic_llong last_trip_ns;
};

/* The running calibration (calibrate.c). The main thread owns it except
 * rc, json, eb, fault, fault_text: the worker's until it is joined. */
struct calib_job {
	uint32_t req_id;	/* CALIB_STEP to answer (0: none) */
	size_t kind;		/* index into calibrate.c's table */
	char *params;
	bool running;		/* the worker thread exists (not yet joined) */
	pthread_t thread;
	int done_fd;		/* eventfd: the worker ended */
	atomic_bool cancel;	/* abort, operator's button or fault */
	char cancel_why[96];
	pthread_mutex_t lock;	/* st->calib and the calibrated st->cfg values */
	int64_t next_progress_ns;
	int rc;
	char json[1024];
	struct errbuf eb;
	enum st_fault fault;	/* deferred stationd_fault of the worker */
	char fault_text[256];
};

struct station {
	struct station_config cfg;	/* in force (calibration applied) */
	struct station_config cfg_next;	/* station.conf + the host's changes:
					 * what applies at the next start */
	char config_path[CONFIG_PATH_MAX];
	struct pinmap pm;
	struct gpio *gpio;
	struct motor *motor;
	struct capture *cam;
	struct capture_info cam_info;
	struct store *store;
	struct noise_keypair identity;	/* the station's static key (station_identity.c) */
	struct keylist allow;		/* paired host users (issue 11) */
	char allow_path[CONFIG_PATH_MAX + 64];
	char fingerprint[IDENTITY_FPR_LEN];
	struct link *link;
	struct timeline *tl;
	struct stitch *stitch;
	struct stitch_config stitch_cfg;
	struct st_machine sm;
	struct estop_watch estop;
	long long estop_trips_seen;

	int stop_fd;		/* eventfd: stationd_request_stop */
	int signal_fd;
	int64_t t_open_ns;

	/* Operator inputs. */
	struct debounce home_db, button_db;

	/* Homing. */
	enum home_phase home_phase;
	bool home_edge_seen;
	bool home_released;	/* BACKOFF: the switch opened */
	int64_t home_edge_pos;
	uint32_t home_req_id;	/* HOME request answered when homing ends */
	bool disable_when_stopped;	/* driver off once the decelerating move ends */

	/* Scanning. */
	struct stall stall;
	bool stall_armed;
	int64_t scan_steps;	/* planned steps of the running scan */
	bool scan_prepos;	/* moving to the scan's start angle first */
	double scan_start_deg;	/* arm angle (home = 0) where the scan starts */
	int64_t scan_start_pos;
	int scan_range_deg;
	int scan_columns_per_rev;
	int64_t scan_time_unix;
	pthread_t cap_thread;
	bool cap_running;
	atomic_bool cap_run;
	atomic_int cap_error;
	atomic_uint cap_slits;
	int cap_fd;		/* eventfd: the capture thread hit an error */
	pthread_t stitch_thread;
	bool stitch_running;
	int stitch_fd;		/* eventfd: the stitch worker finished */
	int stitch_rc;
	char stitch_text[512];
	struct scan_meta scan_meta;
	char last_scan_id[SCANMETA_ID_MAX];
	int64_t next_progress_ns;

	/* Calibration (calib.h). */
	struct calib_data calib;
	struct calib_job cal;

	/* SCAN_READ worker (station_reader.c). */
	struct reader *reader;

	/* Log lines for the host (station_log.c). */
	struct logring *logring;
	uint64_t log_drops_told;	/* ring drops already reported to the host */

	/* LEDs and watchdog. */
	int led_state[PIN_COUNT];
	uint64_t watchdog_usec;
	int64_t next_watchdog_ns;
};

int64_t stationd_now_ns(void);

/* stationd.c */
void stationd_fault(struct station *st, enum st_fault f, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
/* Feeds an event to the state machine and performs its actions; why gets
 * the refusal sentence. */
int stationd_event(struct station *st, enum st_event ev, int arg, const char *text,
		  const char **why);
void stationd_send(struct station *st, const struct msg *m);

/* station_home.c */
int home_start(struct station *st);
void home_on_edge(struct station *st, int64_t pos);
void home_on_release(struct station *st);
void home_on_motor_done(struct station *st, const struct motor_result *r);
/* Arm angle (deg) at step 0: home_offset_deg plus half a step (the home
 * edge lies between step 0 and the step before it). */
double home_deg_at_step0(const struct station *st);
/* Answers a waiting HOME request: code MSG_ERR_NONE is OK. */
void home_reply(struct station *st, int code, const char *text);

/* station_scan.c */
int scan_start(struct station *st);
void scan_on_motor_done(struct station *st, const struct motor_result *r);
void scan_on_capture_error(struct station *st);
void scan_on_stitch_done(struct station *st);
void scan_discard(struct station *st);
int scan_stitch_start(struct station *st);
void scan_tick(struct station *st, int64_t now);
void scan_join_threads(struct station *st);

/* station_serve.c */
void serve_request(struct station *st, const struct msg *m);

/* station_reader.c: SCAN_READ served by a worker thread from a bounded
 * queue. reader_queue (main loop) copies the request and its file path;
 * a full queue is answered BUSY (-EBUSY); -ENOTCONN without a worker. */
#define READER_PATH_MAX (CONFIG_PATH_MAX + 2 * SCANMETA_ID_MAX)
struct reader;
int reader_start(struct station *st, struct errbuf *eb);
int reader_queue(struct station *st, const struct msg *m, const char *path);
void reader_stop(struct station *st);

/* station_log.c: the log tap into a ring, drained by the main loop into
 * EV_LOG events (no host: dropped). */
struct logring;
int station_log_open(struct station *st, struct errbuf *eb);
void station_log_drain(struct station *st);
void station_log_close(struct station *st);

/* estop.c */
int estop_start(struct estop_watch *w, struct gpio *g, struct motor *m, struct errbuf *eb);
void estop_stop(struct estop_watch *w);

/* calibrate.c. calibrate_request checks a CALIB_STEP and starts it (or
 * arms the operator's confirmation); 0: the reply comes when it ends,
 * else negative errno + eb (answer it now). calib_start (the state
 * machine's ST_ACT_START_CALIB) runs the worker; calib_cancel asks it to
 * end; calib_finish (main loop, cal.done_fd readable) joins it, latches
 * its deferred fault, ends CALIBRATING and answers the request.
 * calib_confirm_ended answers a request whose confirmation ended without
 * a start (timeout, abort, fault). While the worker runs, calib_in_worker
 * is true on its thread and stationd_fault defers through
 * calib_defer_fault. */
int calibrate_request(struct station *st, uint32_t req_id, const char *kind,
		      const char *params, struct errbuf *eb);
int calib_start(struct station *st);
void calib_cancel(struct station *st, const char *why);
void calib_finish(struct station *st);
void calib_confirm_ended(struct station *st, enum st_state to, const char *reason);
bool calib_in_worker(const struct station *st);
void calib_defer_fault(struct station *st, enum st_fault f, const char *text);

/* station_serve.c: puts a live key's new value (already in st->cfg) into
 * force where the running station does not read it at each use (camera
 * exposure, debounce, log level). 0 or negative errno + eb. */
int station_config_live(struct station *st, const char *key, struct errbuf *eb);

/* station_serve.c: answers CALIB_STEP req_id: CALIB_RESULT with json (rc
 * 0) or the ERROR for rc with text. */
void serve_calib_reply(struct station *st, uint32_t req_id, const char *kind, int rc,
		       const char *text);

#endif
