/* stationd.c - opening the station, its main loop, state-machine actions,
 * LEDs, events to the host and the watchdog. */
#include "firmware/stationd.h"
#include "firmware/station_priv.h"

#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <systemd/sd-daemon.h>
#include <time.h>
#include <unistd.h>

#include "common/log.h"
#include "common/version.h"
#include "firmware/logring.h"
#include "firmware/station_identity.h"
#include "common/link_trust.h"
#include "firmware/transport_ffs.h"

#define TICK_BUSY_MS 10
#define TICK_IDLE_MS 100
#define BLINK_FAULT_NS 250000000	/* fault LED: 2 Hz */
#define BLINK_ARMED_NS 500000000	/* ready LED while waiting for the button: 1 Hz */

int64_t stationd_now_ns(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

void stationd_send(struct station *st, const struct msg *m)
{
	if (st->link)
		link_send(st->link, m, NULL);	/* no host: the event is dropped */
}

static void on_transition(void *ctx, enum st_state from, enum st_state to, const char *reason)
{
	struct station *st = ctx;
	struct msg m = MSG_INIT(EV_STATE);

	log_info("state: %s -> %s (%s)", st_state_name(from), st_state_name(to), reason);
	m.u.ev_state.state = (uint8_t)st_proto_state(&st->sm);
	m.u.ev_state.prev = (uint8_t)st_proto_state_of(from, st->sm.homed, st->sm.fault);
	m.u.ev_state.state_name = st_state_name(to);
	m.u.ev_state.reason = reason;
	stationd_send(st, &m);
	sd_notifyf(0, "STATUS=%s: %s", st_state_name(to), reason);

	/* A waiting HOME request learns how it ended. */
	if (st->home_req_id) {
		if (to == ST_IDLE && from == ST_HOMING && st->sm.homed)
			home_reply(st, MSG_ERR_NONE, NULL);
		else if (to == ST_FAULT)
			home_reply(st, MSG_ERR_FAULT, reason);
		else if (to == ST_IDLE && st->sm.confirm == ST_CONFIRM_TIMEOUT)
			home_reply(st, MSG_ERR_TIMEOUT, reason);
		else if (to == ST_IDLE)
			home_reply(st, MSG_ERR_ABORTED, reason);
	}
	/* A calibration that waited for the operator and did not start. */
	if (from == ST_ARMED)
		calib_confirm_ended(st, to, reason);
}

static void send_confirm(struct station *st)
{
	struct msg m = MSG_INIT(EV_CONFIRM);
	int64_t left = st_confirm_left_ns(&st->sm, stationd_now_ns());

	m.u.ev_confirm.confirm = (uint8_t)st->sm.confirm;
	m.u.ev_confirm.scan_id = "";
	m.u.ev_confirm.timeout_ms = (uint32_t)(left / 1000000);
	m.u.ev_confirm.text = st->sm.confirm == ST_CONFIRM_WAITING ?
		"press the scan button on the station to start" :
		st->sm.confirm == ST_CONFIRM_CONFIRMED ? "confirmed by the operator" :
		st->sm.confirm == ST_CONFIRM_TIMEOUT ? "the operator did not confirm in time" :
		"not confirmed";
	stationd_send(st, &m);
}

int stationd_event(struct station *st, enum st_event ev, int arg, const char *text,
		  const char **why)
{
	int act;

	if (ev == ST_EV_RESET && st->cal.running) {
		/* The fault is latched until the calibration's thread is gone. */
		if (why)
			*why = "the interrupted calibration is still stopping; try again";
		return -EBUSY;
	}
	act = st_handle(&st->sm, ev, arg, text, stationd_now_ns(), why);
	if (act <= 0)
		return act;
	if (act & ST_ACT_CANCEL_CALIB)
		calib_cancel(st, st->sm.state == ST_FAULT ? st->sm.fault_text :
			     ev == ST_EV_BUTTON ? "the operator pressed the scan button" :
			     "aborted by the host");
	if (act & ST_ACT_STOP_MOTION) {
		if (st->sm.state == ST_FAULT)
			motor_halt(st->motor);
		else if (motor_busy(st->motor))
			motor_stop(st->motor);
	}
	if (act & ST_ACT_DISABLE_DRIVER) {
		if (st->sm.state != ST_FAULT && motor_busy(st->motor))
			st->disable_when_stopped = true;	/* after the deceleration */
		else
			motor_enable(st->motor, false);
	}
	if (act & ST_ACT_DISCARD_SCAN)
		scan_discard(st);
	if (act & ST_ACT_CONFIRM_WAIT) {
		log_info("waiting %d s for the operator's scan button",
			 st->cfg.safety.confirm_timeout_s);
		send_confirm(st);
	}
	if (act & ST_ACT_CONFIRM_END)
		send_confirm(st);
	if (act & ST_ACT_START_HOMING) {
		int rc = home_start(st);

		if (rc < 0 && st->sm.state != ST_FAULT)
			stationd_fault(st, rc == -EPERM ? ST_FAULT_ESTOP : ST_FAULT_INTERNAL,
				      "cannot start homing: %s", strerror(-rc));
	}
	if (act & ST_ACT_START_SCAN) {
		int rc = scan_start(st);

		if (rc == -EPERM && st->sm.state != ST_FAULT)
			stationd_fault(st, ST_FAULT_ESTOP, "cannot start the scan: e-stop open");
	}
	if (act & ST_ACT_START_STITCH)
		scan_stitch_start(st);
	if (act & ST_ACT_START_CALIB)
		calib_start(st);
	return act;
}

void stationd_fault(struct station *st, enum st_fault f, const char *fmt, ...)
{
	struct msg m = MSG_INIT(EV_FAULT);
	char text[256];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(text, sizeof(text), fmt, ap);
	va_end(ap);
	if (calib_in_worker(st)) {
		/* The state machine is the main thread's: it latches this when
		 * the worker has ended (the worker has stopped its motion). */
		log_error("fault: %s: %s (latched when the calibration has stopped)",
			  st_fault_name(f), text);
		calib_defer_fault(st, f, text);
		return;
	}
	if (st->sm.state == ST_FAULT) {
		log_warn("fault (%s) while already latched: %s", st_fault_name(f), text);
		return;
	}
	log_error("fault: %s: %s", st_fault_name(f), text);
	stationd_event(st, ST_EV_FAULT, f, text, NULL);
	m.u.ev_fault.fault = (uint16_t)st->sm.fault;
	m.u.ev_fault.latched = 1;
	m.u.ev_fault.text = text;
	stationd_send(st, &m);
}

/* ---- LEDs ---------------------------------------------------------------- */

static void led_set(struct station *st, enum pin_signal s, int on)
{
	if (st->led_state[s] == on)
		return;
	if (gpio_set(st->gpio, s, on) == 0)
		st->led_state[s] = on;
}

static void leds_update(struct station *st, int64_t now)
{
	enum st_state s = st->sm.state;
	int fault = s == ST_FAULT && (now / BLINK_FAULT_NS) % 2 == 0;
	int ready = (s == ST_IDLE && st->sm.homed) ||
		    (s == ST_ARMED && (now / BLINK_ARMED_NS) % 2 == 0);
	int busy = s == ST_HOMING || s == ST_ARMED || s == ST_SCANNING || s == ST_STITCHING ||
		   s == ST_BOOT || s == ST_CALIBRATING;

	led_set(st, PIN_LED_READY, ready);
	led_set(st, PIN_LED_BUSY, busy);
	led_set(st, PIN_LED_FAULT, fault);
}

/* ---- inputs -------------------------------------------------------------- */

static void home_input(struct station *st)
{
	struct gpio_event ev;

	while (gpio_event_read(st->gpio, PIN_HOME, &ev) == 0)
		debounce_edge(&st->home_db, ev.asserted, ev.t_ns,
			      motor_position_at(st->motor, ev.t_ns));
}

static void button_input(struct station *st)
{
	struct gpio_event ev;

	while (gpio_event_read(st->gpio, PIN_SCAN_BUTTON, &ev) == 0)
		debounce_edge(&st->button_db, ev.asserted, ev.t_ns, 0);
}

static void inputs_poll(struct station *st, int64_t now)
{
	int64_t tag;
	int lvl;

	/* The calibration's worker reads the home switch itself. */
	lvl = st->cal.running ? -1 : debounce_poll(&st->home_db, now, &tag);
	if (lvl == 1) {
		if (st->home_phase == HOME_SEEK)
			home_on_edge(st, tag);
		else if (st->sm.state == ST_SCANNING && st->stall_armed &&
			 stall_home_edge(&st->stall, tag) < 0)
			stationd_fault(st, ST_FAULT_STALL, "%s", st->stall.detail);
	} else if (lvl == 0 && st->home_phase == HOME_BACKOFF) {
		home_on_release(st);
	} else if (lvl == 0 && st->sm.state == ST_SCANNING && st->stall_armed) {
		stall_home_release(&st->stall, tag);
	}
	lvl = debounce_poll(&st->button_db, now, &tag);
	if (lvl == 1) {
		const char *why = NULL;

		log_info("operator: scan button pressed");
		if (st->sm.state == ST_IDLE || st->sm.state == ST_DONE)
			st->scan_range_deg = st->scan_columns_per_rev = 0;	/* defaults */
		if (stationd_event(st, ST_EV_BUTTON, 0, NULL, &why) < 0)
			log_warn("operator: scan button ignored: %s", why);
	}
}

static void estop_changed(struct station *st)
{
	uint64_t v;
	long long trips;
	bool closed;

	if (read(st->estop.notify_fd, &v, sizeof(v)) < 0)
		return;
	/* Any trip since the last look is a fault, even if the chain has
	 * closed again in between: the driver was cut and motion halted. */
	trips = atomic_load(&st->estop.trips);
	closed = gpio_get(st->gpio, PIN_ESTOP) == 1;
	if (closed && motor_estop_open(st->motor))
		motor_estop(st->motor, false);	/* motion allowed again after a reset */
	if (closed != st->sm.estop_closed)
		log_info("e-stop chain %s", closed ? "closed" : "opened");
	st->sm.estop_closed = closed && !motor_estop_open(st->motor);
	if (trips != st->estop_trips_seen) {
		st->estop_trips_seen = trips;
		stationd_fault(st, ST_FAULT_ESTOP, "e-stop chain opened%s",
			       closed ? " (closed again since)" : "");
	}
}

static void motor_done(struct station *st)
{
	struct motor_result r;

	if (motor_result(st->motor, &r) < 0)
		return;
	if (st->disable_when_stopped) {
		st->disable_when_stopped = false;
		motor_enable(st->motor, false);
	}
	if (st->home_phase != HOME_NONE)
		home_on_motor_done(st, &r);
	else if (st->sm.state == ST_SCANNING || st->cap_running)
		scan_on_motor_done(st, &r);
	if (st->sm.state == ST_IDLE || st->sm.state == ST_FAULT)
		motor_enable(st->motor, false);	/* the driver is off when idle */
}

static void link_input(struct station *st)
{
	struct msg *m;

	while (link_recv(st->link, &m, 0) == 0) {
		serve_request(st, m);
		msg_free(m);
	}
}

/* ---- open / run / close -------------------------------------------------- */

static int stationd_open_link(struct station *st, struct errbuf *eb)
{
	struct link_config lc = LINK_CONFIG_INIT(LINK_ROLE_STATION);
	struct link_trust tr;
	struct transport *t;
	const char *dev = st->cfg.link.device;
	int rc;

	/* issue 11: only hosts on the allow-list get a session (Noise KK) */
	memset(&tr, 0, sizeof(tr));
	if ((rc = station_allowlist_load(&st->cfg, &st->allow, st->allow_path, sizeof(st->allow_path),
					 eb)) < 0)
		return rc;
	tr.self = st->identity;
	tr.peers = st->allow;
	log_info("pairing: %zu paired host%s (%s)", tr.peers.n, tr.peers.n == 1 ? "" : "s",
		 st->allow_path);

	if (strncmp(dev, "ffs:", 4) == 0)	/* USB gadget: FunctionFS mount point */
		t = transport_ffs_open(dev[4] ? dev + 4 : NULL, eb);
	else
		t = transport_tty_open(dev, (uint32_t)st->cfg.link.baud, eb);
	if (!t) {
		link_trust_wipe(&tr);
		return -errno;
	}
	lc.board_id = st->cfg.board.id;
	lc.firmware = FIRMWARE_VERSION;
	lc.caps = LINK_CAP_ZSTD;
	lc.trust = &tr;
	st->link = link_open(t, &lc, eb);
	link_trust_wipe(&tr);
	if (!st->link)
		return -errno;
	return 0;
}

static void station_rt_memory(const struct stationd_opts *o)
{
#if defined(__SANITIZE_ADDRESS__)
	(void)o;
	log_warn("memory locking skipped: sanitizer build");
#else
	if (o->rt_priority <= 0)
		return;
	if (mlockall(MCL_CURRENT | MCL_FUTURE) < 0)
		log_warn("mlockall: %s; page faults may delay steps", strerror(errno));
#endif
}

struct station *stationd_open(const struct stationd_opts *o, struct errbuf *eb)
{
	struct station *st = calloc(1, sizeof(*st));
	struct capture_params cp;
	sigset_t sigs;
	int rc, lvl, created = 0;

	if (!st) {
		errno = ENOMEM;
		return NULL;
	}
	st->stop_fd = st->signal_fd = st->cap_fd = st->stitch_fd = st->cal.done_fd = -1;
	pthread_mutex_init(&st->cal.lock, NULL);
	st->estop.quit_fd = st->estop.notify_fd = -1;
	st->t_open_ns = stationd_now_ns();
	for (int s = 0; s < PIN_COUNT; s++)
		st->led_state[s] = -1;

	/* Signals are taken by the main loop's signalfd; every thread made
	 * from here on inherits the mask. */
	sigemptyset(&sigs);
	sigaddset(&sigs, SIGTERM);
	sigaddset(&sigs, SIGINT);
	pthread_sigmask(SIG_BLOCK, &sigs, NULL);
	signal(SIGPIPE, SIG_IGN);

	snprintf(st->config_path, sizeof(st->config_path), "%s",
		 o->config_path ? o->config_path : CONFIG_DEFAULT_PATH);
	config_defaults(&st->cfg);
	rc = config_load(st->config_path, &st->cfg, eb);
	if (rc < 0)
		goto err;
	if (o->link_device && (rc = config_set(&st->cfg, "link.device", o->link_device, eb)) < 0)
		goto err;
	if (o->storage_dir && (rc = config_set(&st->cfg, "storage.dir", o->storage_dir, eb)) < 0)
		goto err;
	if (o->log_level && (rc = config_set(&st->cfg, "log.level", o->log_level, eb)) < 0)
		goto err;
	st->cfg_next = st->cfg;	/* before the calibration changes st->cfg */
	lvl = log_level_parse(st->cfg.log.level);
	log_set_level(lvl < 0 ? LOG_LVL_INFO : (enum log_level)lvl);
	log_info("scanstationd %s starting (config %s%s)", FIRMWARE_VERSION, st->config_path,
		 o->foreground ? ", foreground" : "");

	if (calib_load(st, eb) < 0)	/* before the camera opens: exposure */
		log_error("%s; running uncalibrated", eb->msg);
	/* Device and path values are checked as each is first used. */
	if ((rc = config_check_path(&st->cfg, "board.pinmap", eb)) < 0)
		goto err;
	rc = pinmap_load(st->cfg.board.pinmap, &st->pm, eb);
	if (rc < 0)
		goto err;
	station_rt_memory(o);
	st->gpio = gpio_gpiod_open(&st->pm, "scanstationd", eb);
	if (!st->gpio) {
		rc = -errno;
		goto err;
	}
	st->motor = motor_new(st->gpio, o->rt_priority, eb);
	if (!st->motor) {
		rc = -errno;
		goto err;
	}
	motor_enable(st->motor, false);
	rc = estop_start(&st->estop, st->gpio, st->motor, eb);
	if (rc < 0)
		goto err;

	memset(&cp, 0, sizeof(cp));
	cp.device = st->cfg.camera.device;
	cp.fourcc = capture_fourcc_parse(st->cfg.camera.pixel_format);
	cp.width = (uint32_t)st->cfg.camera.width;
	cp.height = (uint32_t)st->cfg.camera.height;
	cp.slit_x = (uint32_t)st->cfg.camera.slit_x;
	cp.slit_width = (uint32_t)st->cfg.camera.slit_width;
	cp.exposure_us = (uint32_t)st->cfg.camera.exposure_us;
	cp.buffers = (uint32_t)st->cfg.camera.buffers;
	if ((rc = config_check_path(&st->cfg, "camera.device", eb)) < 0)
		goto err;
	st->cam = capture_open(&cp, eb);
	if (!st->cam) {
		rc = -errno;
		goto err;
	}
	capture_get_info(st->cam, &st->cam_info);
	log_info("camera: %s (%s) %ux%u, %u buffers, exposure %s", st->cfg.camera.device,
		 st->cam_info.card, st->cam_info.width, st->cam_info.height, st->cam_info.buffers,
		 st->cam_info.exposure_set ? "set" : "not adjustable");

	if ((rc = config_check_path(&st->cfg, "storage.dir", eb)) < 0)
		goto err;
	st->store = store_open(st->cfg.storage.dir, (uint64_t)st->cfg.storage.limit_mb << 20, eb);
	if (!st->store) {
		rc = -errno;
		goto err;
	}
	if ((rc = station_identity_load(&st->cfg, &st->identity, st->fingerprint, &created, eb)) < 0)
		goto err;
	log_info("identity: station key fingerprint %s%s", st->fingerprint,
		 created ? " (new key: put this on the station's label)" : "");
	if ((rc = config_check_path(&st->cfg, "link.device", eb)) < 0)
		goto err;
	rc = stationd_open_link(st, eb);
	if (rc < 0)
		goto err;
	rc = station_log_open(st, eb);
	if (rc < 0)
		goto err;
	rc = reader_start(st, eb);
	if (rc < 0)
		goto err;

	st->stop_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
	st->cap_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
	st->stitch_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
	st->cal.done_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
	st->signal_fd = signalfd(-1, &sigs, SFD_CLOEXEC | SFD_NONBLOCK);
	if (st->stop_fd < 0 || st->cap_fd < 0 || st->stitch_fd < 0 || st->cal.done_fd < 0 ||
	    st->signal_fd < 0) {
		rc = errbuf_set(eb, -errno, "eventfd/signalfd: %s", strerror(errno));
		goto err;
	}

	st_init(&st->sm, st->cfg.safety.allow_remote_start,
		(int64_t)st->cfg.safety.confirm_timeout_s * 1000000000, on_transition, st);
	st->sm.estop_closed = !motor_estop_open(st->motor) && gpio_get(st->gpio, PIN_ESTOP) == 1;
	debounce_init(&st->home_db, gpio_get(st->gpio, PIN_HOME) == 1,
		      (int64_t)st->cfg.motor.debounce_ms * 1000000);
	debounce_init(&st->button_db, gpio_get(st->gpio, PIN_SCAN_BUTTON) == 1,
		      (int64_t)st->cfg.motor.debounce_ms * 1000000 + 10000000);
	if (sd_watchdog_enabled(0, &st->watchdog_usec) <= 0)
		st->watchdog_usec = 0;
	return st;
err:
	stationd_close(st);
	errno = -rc;
	return NULL;
}

void stationd_request_stop(struct station *st)
{
	uint64_t one = 1;

	if (write(st->stop_fd, &one, sizeof(one)) < 0) {
		/* eventfd with room: cannot fail */
	}
}

enum { PFD_SIGNAL, PFD_STOP, PFD_MOTOR, PFD_ESTOP, PFD_HOME, PFD_BUTTON, PFD_CAP,
       PFD_STITCH, PFD_LINK, PFD_LOG, PFD_CALIB, PFD_COUNT };

int stationd_run(struct station *st, struct errbuf *eb)
{
	struct pollfd pfd[PFD_COUNT];
	bool running = true;

	(void)eb;
	pfd[PFD_SIGNAL].fd = st->signal_fd;
	pfd[PFD_STOP].fd = st->stop_fd;
	pfd[PFD_MOTOR].fd = motor_done_fd(st->motor);
	pfd[PFD_ESTOP].fd = st->estop.notify_fd;
	pfd[PFD_HOME].fd = gpio_event_fd(st->gpio, PIN_HOME);
	pfd[PFD_BUTTON].fd = gpio_event_fd(st->gpio, PIN_SCAN_BUTTON);
	pfd[PFD_CAP].fd = st->cap_fd;
	pfd[PFD_STITCH].fd = st->stitch_fd;
	pfd[PFD_LINK].fd = st->link ? link_event_fd(st->link) : -1;
	pfd[PFD_LOG].fd = st->logring ? logring_fd(st->logring) : -1;
	pfd[PFD_CALIB].fd = st->cal.done_fd;
	for (int i = 0; i < PFD_COUNT; i++)
		pfd[i].events = POLLIN;

	stationd_event(st, ST_EV_BOOTED, st->cfg.motor.home_on_boot, NULL, NULL);
	sd_notify(0, "READY=1");
	while (running) {
		int64_t now = stationd_now_ns(), w;
		int timeout = st->sm.state == ST_IDLE ? TICK_IDLE_MS : TICK_BUSY_MS;

		/* While the calibration's worker runs, the motor's completions
		 * and the home switch are its own (poll skips fd -1). */
		pfd[PFD_MOTOR].fd = st->cal.running ? -1 : motor_done_fd(st->motor);
		pfd[PFD_HOME].fd = st->cal.running ? -1 : gpio_event_fd(st->gpio, PIN_HOME);

		w = st->cal.running ? -1 : debounce_wait_ns(&st->home_db, now);
		if (w >= 0 && w / 1000000 + 1 < timeout)
			timeout = (int)(w / 1000000) + 1;
		w = debounce_wait_ns(&st->button_db, now);
		if (w >= 0 && w / 1000000 + 1 < timeout)
			timeout = (int)(w / 1000000) + 1;
		if (poll(pfd, PFD_COUNT, timeout) < 0 && errno != EINTR) {
			log_error("poll: %s", strerror(errno));
			break;
		}
		if (pfd[PFD_ESTOP].revents)
			estop_changed(st);
		if (pfd[PFD_HOME].revents)
			home_input(st);
		if (pfd[PFD_BUTTON].revents)
			button_input(st);
		now = stationd_now_ns();
		inputs_poll(st, now);
		if (pfd[PFD_MOTOR].revents)
			motor_done(st);
		if (pfd[PFD_CAP].revents)
			scan_on_capture_error(st);
		if (pfd[PFD_STITCH].revents)
			scan_on_stitch_done(st);
		if (pfd[PFD_CALIB].revents)
			calib_finish(st);
		if (pfd[PFD_LINK].revents)
			link_input(st);
		scan_tick(st, now);
		stationd_event(st, ST_EV_TICK, 0, NULL, NULL);
		leds_update(st, now);
		if (pfd[PFD_LOG].revents)
			station_log_drain(st);
		if (st->watchdog_usec && now >= st->next_watchdog_ns) {
			sd_notify(0, "WATCHDOG=1");
			st->next_watchdog_ns = now + (int64_t)st->watchdog_usec * 1000 / 3;
		}
		if (pfd[PFD_SIGNAL].revents) {
			struct signalfd_siginfo si;

			if (read(st->signal_fd, &si, sizeof(si)) == sizeof(si))
				log_info("signal %s: stopping", strsignal((int)si.ssi_signo));
			running = false;
		}
		if (pfd[PFD_STOP].revents)
			running = false;
	}
	sd_notify(0, "STOPPING=1");
	return 0;
}

void stationd_close(struct station *st)
{
	bool opened;

	if (!st)
		return;
	opened = st->gpio != NULL;
	if (st->motor) {
		motor_halt(st->motor);
		motor_enable(st->motor, false);
	}
	if (st->cal.running) {
		calib_cancel(st, "the daemon is stopping");
		pthread_join(st->cal.thread, NULL);
		st->cal.running = false;
	}
	free(st->cal.params);
	scan_join_threads(st);
	estop_stop(&st->estop);
	reader_stop(st);	/* its replies go through the link */
	station_log_close(st);	/* the tap goes before the link */
	link_close(st->link);
	motor_free(st->motor);	/* joins the step thread, driver off */
	if (st->gpio) {
		gpio_set(st->gpio, PIN_LED_READY, 0);
		gpio_set(st->gpio, PIN_LED_BUSY, 0);
		gpio_set(st->gpio, PIN_LED_FAULT, 0);
		gpio_set(st->gpio, PIN_ENABLE, 0);
	}
	capture_close(st->cam);
	gpio_close(st->gpio);
	store_close(st->store);
	stitch_free(st->stitch);
	timeline_free(st->tl);
	if (st->stop_fd >= 0)
		close(st->stop_fd);
	if (st->signal_fd >= 0)
		close(st->signal_fd);
	if (st->cap_fd >= 0)
		close(st->cap_fd);
	if (st->stitch_fd >= 0)
		close(st->stitch_fd);
	if (st->cal.done_fd >= 0)
		close(st->cal.done_fd);
	pthread_mutex_destroy(&st->cal.lock);
	if (opened)
		log_info("scanstationd stopped: driver disabled, devices and files closed");
	noise_keypair_wipe(&st->identity);
	free(st);
}
