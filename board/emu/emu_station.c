/* emu_station.c - the emulated station: wires the devices to the arm
 * physics and the subject, runs the operator and fault schedule, keeps the
 * records, writes the daemon's configuration and runs the daemon. */
#include <errno.h>
#include <stdarg.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "board/emu/emu_arm.h"
#include "board/emu/emu_devices.h"
#include "board/emu/emu_pinmap.h"
#include "board/emu/emu_dead_station.h"
#include "board/emu/emu_relay.h"
#include "board/emu/emu_scene.h"
#include "board/emu/emu_station.h"
#include "board/emu/emu_pairing.h"
#include "board/emu/emu_station_conf.h"
#include "common/atomic_file.h"

#define BUTTON_PRESS_NS 150000000	/* a press holds the button 150 ms */

struct station {
	const struct emu_station_config *cfg;
	struct emu_pinmap pm;
	struct emu_bed *bed;
	struct emu_gpio *gpio;
	struct emu_cam *cam;
	struct rusage daemon_ru;	/* the daemon's CPU, filled when it exits */
	struct emu_arm *arm;
	struct emu_subject *subject;
	struct emu_relay *relay;
	struct emu_optics optics;
	struct emu_render_opts ropts;

	FILE *rec;
	pthread_mutex_t lock;		/* rec, rng */
	uint32_t rng;
	int64_t t_start;
	_Atomic int64_t t_scan;		/* first motion after the first press */
	_Atomic bool pressed_once;
	_Atomic int sig_level[EMU_SIG_COUNT];	/* logical levels */
	bool unplugged;
	bool jam_logged;		/* worker thread only */
	_Atomic bool been_ready;	/* the ready LED was on once (homed) */
	_Atomic bool link_cut;		/* --cut-after-scan done */
};

static volatile sig_atomic_t stop_requested;
static volatile sig_atomic_t usr1_count, usr2_count;	/* operator control */

static void on_signal(int sig)
{
	(void)sig;
	stop_requested = 1;
}

/* SIGUSR1: press the scan button; SIGUSR2: toggle the e-stop chain. */
static void on_operator_signal(int sig)
{
	if (sig == SIGUSR1)
		usr1_count++;
	else
		usr2_count++;
}

static void rec(struct station *s, int64_t ts, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));

/* One record line: "SECONDS.NANOS what..." (CLOCK_MONOTONIC). */
static void rec(struct station *s, int64_t ts, const char *fmt, ...)
{
	va_list ap;

	if (!s->rec)
		return;
	pthread_mutex_lock(&s->lock);
	fprintf(s->rec, "%lld.%09lld ", (long long)(ts / 1000000000), (long long)(ts % 1000000000));
	va_start(ap, fmt);
	vfprintf(s->rec, fmt, ap);
	va_end(ap);
	fputc('\n', s->rec);
	fflush(s->rec);
	pthread_mutex_unlock(&s->lock);
}

static int sig_of_line(const struct station *s, unsigned line)
{
	for (int i = 0; i < EMU_SIG_COUNT; i++)
		if (s->pm.line[i] == (int)line)
			return i;
	return -1;
}

/* Drives an input signal at its logical level. */
static void input_set(struct station *s, enum emu_sig sig, int asserted, int64_t ts)
{
	emu_gpio_set(s->gpio, (unsigned)s->pm.line[sig], asserted ^ s->pm.active_low[sig], ts);
}

static void on_line_change(void *ctx, unsigned line, int value, int64_t ts)
{
	struct station *s = ctx;
	int sig = sig_of_line(s, line);

	if (sig < 0)
		return;
	int logical = value ^ s->pm.active_low[sig];
	atomic_store(&s->sig_level[sig], logical);
	switch (sig) {
	case EMU_SIG_STEP:
		if (!logical)
			return;
		emu_arm_step(s->arm, ts, /* physical DIR level */
			     atomic_load(&s->sig_level[EMU_SIG_DIR]) ^ s->pm.active_low[EMU_SIG_DIR],
			     atomic_load(&s->sig_level[EMU_SIG_ENABLE]));
		if (atomic_load(&s->pressed_once) && !atomic_load(&s->t_scan)) {
			atomic_store(&s->t_scan, ts);
			rec(s, ts, "scan-motion first step after the button");
		}
		input_set(s, EMU_SIG_HOME, emu_arm_home_at(s->arm, emu_arm_angle_at(s->arm, ts)), ts);
		if (!s->jam_logged) {
			struct emu_arm_stats as;
			emu_arm_get_stats(s->arm, &as);
			if (as.jammed) {
				s->jam_logged = true;
				rec(s, ts, "arm stalled angle=%.4f", as.angle_deg);
			}
		}
		return;
	case EMU_SIG_DIR:
		return;
	case EMU_SIG_ENABLE:
		rec(s, ts, "enable line=%d %s", value, logical ? "on" : "off");
		/* the motor released after homing = the end of a scan's motion */
		if (!logical && s->cfg->cut_after_scan_s > 0 && atomic_load(&s->been_ready) &&
		    !atomic_exchange(&s->link_cut, true)) {
			emu_relay_cut(s->relay, s->cfg->cut_after_scan_s);
			rec(s, ts, "link cut for %.3f s (end of scan motion)", s->cfg->cut_after_scan_s);
		}
		return;
	case EMU_SIG_HOME: {
		struct emu_arm_stats st;
		emu_arm_get_stats(s->arm, &st);
		rec(s, ts, "home %s angle=%.4f", logical ? "on" : "off", st.angle_deg);
		return;
	}
	default:
		if (sig == EMU_SIG_LED_READY && logical)
			atomic_store(&s->been_ready, true);
		rec(s, ts, "%s %s", emu_sig_name((enum emu_sig)sig), logical ? "on" : "off");
	}
}

static double arm_angle_cb(void *ctx, int64_t t)
{
	return emu_arm_angle_at(ctx, t);
}

static int frame_cb(void *ctx, uint8_t *rgb, unsigned w, unsigned h, int64_t t0, int64_t t1)
{
	struct station *s = ctx;
	bool drop = false;

	(void)w;
	(void)h;
	if (s->cfg->drop_rate > 0) {
		pthread_mutex_lock(&s->lock);
		s->rng = s->rng * 1664525u + 1013904223u;
		drop = (s->rng >> 8) < s->cfg->drop_rate * 16777216.0;
		pthread_mutex_unlock(&s->lock);
	}
	if (drop)
		return 1;
	/* A linear sensor: light collected over the exposure, full level at
	 * the configured --exposure-us (so other exposures set through V4L2
	 * darken or brighten the frame). */
	struct emu_render_opts r = s->ropts;
	double g = s->cfg->exposure_us ? (t1 - t0) / (s->cfg->exposure_us * 1000.0) : 1;
	bool white = r.illum[0] == 0 && r.illum[1] == 0 && r.illum[2] == 0;

	for (int q = 0; q < 3; q++)
		r.illum[q] = (white ? 1.0 : r.illum[q]) * g;
	emu_render_slit(s->subject, &s->optics, &r, rgb, arm_angle_cb, s->arm, t0, t1);
	return 0;
}

static int64_t when_ns(const struct station *s, const struct emu_when *w)
{
	if (w->t < 0)
		return -1;
	if (w->after_scan) {
		int64_t t = atomic_load(&s->t_scan);
		return t ? t + (int64_t)(w->t * 1e9) : -1;
	}
	return s->t_start + (int64_t)(w->t * 1e9);
}

struct schedule {
	bool unplugged, estopped, released, pressed;
	int64_t release_button_at, next_press;
	sig_atomic_t usr1_seen, usr2_seen;
	bool chain_open;		/* last e-stop level set by the schedule/signals */
};

static void press_button(struct station *s, struct schedule *sc, int64_t now)
{
	input_set(s, EMU_SIG_BUTTON, 1, now);
	atomic_store(&s->pressed_once, true);
	sc->release_button_at = now + BUTTON_PRESS_NS;
}

/* Runs the operator and fault schedule once (called every millisecond). */
static void schedule_tick(struct station *s, struct schedule *sc, int64_t now)
{
	const struct emu_station_config *c = s->cfg;
	int64_t t;

	if (!sc->unplugged && (t = when_ns(s, &c->unplug_at)) >= 0 && now >= t) {
		emu_cam_unplug(s->cam);
		sc->unplugged = true;
		rec(s, now, "camera unplugged");
	}
	if (!sc->estopped && (t = when_ns(s, &c->estop_at)) >= 0 && now >= t) {
		input_set(s, EMU_SIG_ESTOP, 0, now);
		sc->estopped = true;
		sc->chain_open = true;
	}
	if (sc->estopped && !sc->released && (t = when_ns(s, &c->estop_release_at)) >= 0 &&
	    now >= t) {
		input_set(s, EMU_SIG_ESTOP, 1, now);
		sc->released = true;
		sc->chain_open = false;
	}
	if (sc->usr1_seen != usr1_count && !sc->release_button_at) {
		sc->usr1_seen = usr1_count;
		rec(s, now, "operator: scan button (SIGUSR1)");
		press_button(s, sc, now);
	}
	if (sc->usr2_seen != usr2_count) {
		sc->usr2_seen = usr2_count;
		sc->chain_open = !sc->chain_open;
		rec(s, now, "operator: e-stop chain %s (SIGUSR2)", sc->chain_open ? "opened" : "closed");
		input_set(s, EMU_SIG_ESTOP, !sc->chain_open, now);
	}
	if (!sc->pressed && (t = when_ns(s, &c->button_at)) >= 0 && now >= t) {
		sc->pressed = true;
		press_button(s, sc, now);
	}
	if (c->button_every > 0) {
		if (!sc->next_press)
			sc->next_press = s->t_start + (int64_t)(c->button_every * 1e9);
		if (now >= sc->next_press && !sc->release_button_at) {
			press_button(s, sc, now);
			sc->next_press = now + (int64_t)(c->button_every * 1e9);
		}
	}
	if (sc->release_button_at && now >= sc->release_button_at) {
		input_set(s, EMU_SIG_BUTTON, 0, now);
		sc->release_button_at = 0;
	}
}

static int devices_create(struct station *s, struct errbuf *eb)
{
	const struct emu_station_config *c = s->cfg;
	const char *names[EMU_GPIO_MAX_LINES] = { 0 };
	int rc;

	rc = emu_pinmap_load(c->pinmap, &s->pm, eb);
	if (rc)
		return rc;
	for (int i = 0; i < EMU_SIG_COUNT; i++)
		names[s->pm.line[i]] = emu_sig_name((enum emu_sig)i);

	struct emu_arm_config ac = {
		.steps_per_rev = c->full_steps * c->microsteps * c->gear_ratio,
		.dir_sign = c->dir_sign, .start_deg = c->start_deg, .home_deg = c->home_deg,
		.home_width_deg = c->home_width_deg, .miss_above_dps = c->miss_above_dps,
		.ripple_pct = c->ripple_pct, .ripple_period_deg = c->ripple_period_deg,
		.stall_deg = c->stall_deg,
	};
	s->arm = emu_arm_new(&ac);
	if (!s->arm)
		return errbuf_set(eb, -EINVAL, "emu: bad arm figures (steps, ripple, home width)");

	s->bed = emu_bed_new(EMU_BED_REMOTE, eb);
	if (!s->bed)
		return -errno;
	struct emu_gpio_config gc = { .chip_name = "gpiochip0", .label = "emu-station",
		.nlines = s->pm.nlines, .line_names = names, .on_change = on_line_change, .ctx = s };
	s->gpio = emu_gpio_new(s->bed, &gc, eb);
	if (!s->gpio)
		return -errno;
	/* inputs at power-on: e-stop chain closed, button up, home by angle */
	input_set(s, EMU_SIG_ESTOP, 1, 0);
	input_set(s, EMU_SIG_BUTTON, 0, 0);
	input_set(s, EMU_SIG_HOME, emu_arm_home_at(s->arm, c->start_deg), 0);

	s->optics = (struct emu_optics){ .focal_mm = c->focal_mm, .pixel_pitch_um = c->pitch_um,
		.width = c->width, .height = c->height, .height_mm = c->cam_height_mm,
		.radius_mm = c->radius_mm };
	s->ropts = (struct emu_render_opts){ .slit_x = c->slit_x, .slit_width = c->slit_width,
		.n_sub = c->n_sub, .n_time = c->n_time, .vignette = c->vignette_pct / 100,
		.illum = { c->illum[0], c->illum[1], c->illum[2] } };
	struct emu_cam_config cc = { .dev_name = "video0", .width = c->width, .height = c->height,
		.fps = c->fps, .exposure_us = c->exposure_us, .frame = frame_cb, .ctx = s,
		.render_lag_us = 4000 };
	s->cam = emu_cam_new(s->bed, &cc, eb);
	if (!s->cam)
		return -errno;
	return 0;
}

static int subject_create(struct station *s, struct errbuf *eb)
{
	const struct emu_station_config *c = s->cfg;
	/* taller than the view at the cylinder's front */
	double dist = c->radius_mm - c->target_radius_mm;
	double half = 1.5 * c->height / 2.0 * c->pitch_um * 1e-3 * dist / c->focal_mm + 10;

	if (c->target >= 0) {
		s->subject = emu_subject_target_new((enum emu_target)c->target, c->target_radius_mm,
						    c->cam_height_mm - half, c->cam_height_mm + half);
		return s->subject ? 0 : errbuf_set(eb, -EINVAL, "emu: bad target radius");
	}
	if (c->subject_mesh)
		s->subject = emu_subject_mesh_new(c->subject_mesh, c->subject_texture,
						  c->cam_height_mm, eb);
	else
		s->subject = emu_subject_head_new(c->portrait, c->cam_height_mm, eb);
	return s->subject ? 0 : -errno;
}

void emu_station_config_defaults(struct emu_station_config *c)
{
	memset(c, 0, sizeof(*c));
	c->full_steps = 200;
	c->microsteps = 8;
	c->gear_ratio = 1.0;
	c->max_speed_dps = 120;
	c->accel_dps2 = 720;
	c->home_speed_dps = 60;
	c->home_deg = 0;
	c->home_width_deg = 3;
	/* half a step off the step grid: the home edge falls between two
	 * steps, as a real switch does (its expected position) */
	c->start_deg = 342.1125;
	/* firmware/motor.c drives DIR low for positive steps */
	c->dir_sign = -1;
	c->miss_above_dps = 0;
	c->ripple_pct = 0;
	c->ripple_period_deg = 14.4;
	c->stall_deg = NAN;
	c->width = 320;
	c->height = 240;
	c->slit_x = 159;
	c->slit_width = 2;
	c->exposure_us = 1000;
	c->fps = 200;
	c->focal_mm = 2.5;
	c->pitch_um = 6.0;
	c->cam_height_mm = 1200;
	c->radius_mm = 500;
	c->n_sub = 2;
	c->n_time = 2;
	c->columns_per_rev = 512;
	c->portrait = "/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg";
	c->target = -1;
	c->target_radius_mm = 120;
	c->unplug_at = c->estop_at = c->estop_release_at = c->button_at = (struct emu_when){ -1, false };
	c->seed = 1;
}

static int mkdir_temp(char *buf, size_t len, const char *what, struct errbuf *eb)
{
	const char *t = getenv("TMPDIR");

	snprintf(buf, len, "%s/scanstation-emu-%s-XXXXXX", t && *t ? t : "/tmp", what);
	if (!mkdtemp(buf))
		return errbuf_set(eb, -errno, "emu: cannot create a temp dir %s: %s", buf,
				  strerror(errno));
	return 0;
}

static int write_text(const char *path, const char *text)
{
	char *line = NULL;
	int n = asprintf(&line, "%s\n", text), rc;

	if (n < 0)
		return -ENOMEM;
	rc = atomic_file_save(path, line, (size_t)n, 0644);
	free(line);
	return rc;
}

static int spawn_daemon(struct station *s, const char *conf, pid_t *pid, struct errbuf *eb)
{
	const struct emu_station_config *c = s->cfg;
	posix_spawn_file_actions_t fa;
	char *argv[] = { (char *)c->daemon, "--config", (char *)conf, NULL };
	char **env = emu_bed_child_env(s->bed, c->shim);
	int rc;

	if (!env)
		return errbuf_set(eb, -errno, "emu: cannot build the daemon's environment");
	posix_spawn_file_actions_init(&fa);
	if (c->daemon_log) {
		posix_spawn_file_actions_addopen(&fa, 1, c->daemon_log, O_WRONLY | O_CREAT | O_APPEND, 0644);
		posix_spawn_file_actions_adddup2(&fa, 1, 2);
	}
	rc = posix_spawn(pid, c->daemon, &fa, NULL, argv, env);
	posix_spawn_file_actions_destroy(&fa);
	emu_bed_env_free(env);
	if (rc)
		return errbuf_set(eb, -rc, "emu: cannot start the daemon %s: %s", c->daemon, strerror(rc));
	return 0;
}

/* Says how the daemon ended (stderr and records); an unrequested end
 * while a host is on the link leaves a stand-in that tells it for a while. */
static void report_death(struct station *s, pid_t pid, int status)
{
	char why[200];
	struct errbuf eb = { "" };

	if (WIFSIGNALED(status))
		snprintf(why, sizeof(why), "station daemon stopped: pid %d killed by signal %d (SIG%s)%s",
			 (int)pid, WTERMSIG(status), sigabbrev_np(WTERMSIG(status)) ?
			 sigabbrev_np(WTERMSIG(status)) : "?", WCOREDUMP(status) ? ", core dumped" : "");
	else
		snprintf(why, sizeof(why), "station daemon stopped: pid %d exited with status %d%s",
			 (int)pid, WEXITSTATUS(status), stop_requested ? " (on request)" : "");
	fprintf(stderr, "scanstation-emu: %s\n", why);
	rec(s, emu_now_ns(), "daemon stopped pid=%d %s=%d requested=%d", (int)pid,
	    WIFSIGNALED(status) ? "signal" : "status",
	    WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status), stop_requested ? 1 : 0);
	/* only a host that is talking to the station needs telling (a host
	 * link sends at least every second while its session is up) */
	if (stop_requested || !emu_relay_host_active(s->relay, 3.0))
		return;
	fprintf(stderr, "scanstation-emu: telling hosts on the link for %.0f s (SIGTERM ends it)\n",
		EMU_DEAD_STATION_S);
	if (emu_dead_station_serve(emu_relay_daemon_path(s->relay), 921600, why, EMU_DEAD_STATION_S,
				   &stop_requested, &eb) < 0)
		fprintf(stderr, "scanstation-emu: stand-in link: %s\n", eb.msg);
}

static void summary(struct station *s, int status)
{
	struct emu_arm_stats as;
	struct emu_cam_stats cs;
	uint64_t th = 0, td = 0, corrupt = 0;
	struct rusage ru;
	double daemon_cpu;

	emu_arm_get_stats(s->arm, &as);
	emu_cam_get_stats(s->cam, &cs);
	emu_relay_counts(s->relay, &th, &td, &corrupt);
	getrusage(RUSAGE_SELF, &ru);
	/* the daemon's whole run (boot, homing, scans, serving) over the frames
	 * it captured: an upper bound of its CPU time per captured line */
	daemon_cpu = s->daemon_ru.ru_utime.tv_sec + s->daemon_ru.ru_stime.tv_sec +
		     (s->daemon_ru.ru_utime.tv_usec + s->daemon_ru.ru_stime.tv_usec) / 1e6;
	rec(s, emu_now_ns(), "summary angle=%.4f steps=%llu missed=%llu disabled=%llu stalled=%llu "
	    "frames=%llu dropped=%llu render_us_per_frame=%.1f gpio_ioctls=%llu cam_ioctls=%llu "
	    "link_to_host=%llu link_to_daemon=%llu corrupted=%llu emu_cpu_s=%.3f daemon_cpu_s=%.3f "
	    "daemon_cpu_us_per_frame=%.1f daemon_status=%d",
	    as.angle_deg, (unsigned long long)as.steps, (unsigned long long)as.missed,
	    (unsigned long long)as.disabled, (unsigned long long)as.stalled,
	    (unsigned long long)cs.frames, (unsigned long long)cs.dropped,
	    cs.frames + cs.dropped ? cs.render_ns / 1e3 / (double)(cs.frames + cs.dropped) : 0.0,
	    (unsigned long long)emu_gpio_ioctl_count(s->gpio), (unsigned long long)cs.ioctls,
	    (unsigned long long)th, (unsigned long long)td, (unsigned long long)corrupt,
	    ru.ru_utime.tv_sec + ru.ru_stime.tv_sec + (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e6,
	    daemon_cpu, cs.frames ? daemon_cpu * 1e6 / (double)cs.frames : 0.0, status);
}

int emu_station_run(const struct emu_station_config *c, struct errbuf *eb)
{
	struct station st = { .cfg = c, .rng = c->seed ? c->seed : 1 };
	struct station *s = &st;
	char work[512], store[512], conf[700];
	struct schedule sc = { 0 };
	pid_t pid = -1;
	int rc, status = 0, result;

	pthread_mutex_init(&s->lock, NULL);
	/* The daemon's step thread runs SCHED_FIFO; the emulated hardware must
	 * not fall behind it on a loaded machine. Threads created from here on
	 * (umockdev's worker, camera, relay) inherit this. Best effort. */
	struct sched_param sp = { .sched_priority = 40 };
	if (sched_setscheduler(0, SCHED_FIFO, &sp) < 0)
		fprintf(stderr, "scanstation-emu: running without SCHED_FIFO (%s); frame and step "
			"timing may suffer under load\n", strerror(errno));
	if (c->record && !(s->rec = fopen(c->record, "w"))) {
		rc = errbuf_set(eb, -errno, "emu: %s: %s", c->record, strerror(errno));
		goto out;
	}
	if (c->workdir)
		snprintf(work, sizeof(work), "%s", c->workdir);
	else if ((rc = mkdir_temp(work, sizeof(work), "work", eb)) < 0)
		goto out;
	if (c->storage)
		snprintf(store, sizeof(store), "%s", c->storage);
	else if ((rc = mkdir_temp(store, sizeof(store), "store", eb)) < 0)
		goto out;
	if (c->pair_host && (rc = emu_pair_provision(store, c->pair_host, EMU_BOARD_ID, eb)) < 0)
		goto out;
	if ((rc = subject_create(s, eb)) < 0 || (rc = devices_create(s, eb)) < 0)
		goto out;
	s->relay = emu_relay_new(c->corrupt_rate, c->seed, eb);
	if (!s->relay) {
		rc = -errno;
		goto out;
	}
	if (c->line_baud)
		emu_relay_set_line_rate(s->relay, c->line_baud / 10.0);
	if (c->daemon_config) {
		snprintf(conf, sizeof(conf), "%s", c->daemon_config);
	} else {
		snprintf(conf, sizeof(conf), "%s/station.conf", work);
		rc = emu_station_conf_write(c, conf, emu_relay_daemon_path(s->relay), store, eb);
		if (rc < 0)
			goto out;
	}
	const char *host = emu_relay_host_path(s->relay);
	if (c->pty_file && (rc = write_text(c->pty_file, host)) < 0) {
		errbuf_set(eb, rc, "emu: %s: %s", c->pty_file, strerror(-rc));
		goto out;
	}
	if (c->pty_link) {
		unlink(c->pty_link);
		if (symlink(host, c->pty_link) < 0) {
			rc = errbuf_set(eb, -errno, "emu: symlink %s: %s", c->pty_link, strerror(errno));
			goto out;
		}
	}
	printf("scanstation-emu: link %s\nscanstation-emu: config %s\nscanstation-emu: storage %s\n",
	       host, conf, store);
	fflush(stdout);

	struct sigaction sa = { .sa_handler = on_signal };
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	struct sigaction so = { .sa_handler = on_operator_signal };
	sigaction(SIGUSR1, &so, NULL);
	sigaction(SIGUSR2, &so, NULL);
	s->t_start = emu_now_ns();
	if ((rc = spawn_daemon(s, conf, &pid, eb)) < 0)
		goto out;
	rec(s, s->t_start, "daemon started pid=%d", (int)pid);

	bool term_sent = false;
	int64_t term_at = 0;
	for (;;) {
		pid_t w = wait4(pid, &status, WNOHANG, &s->daemon_ru);
		if (w == pid)
			break;
		int64_t now = emu_now_ns();
		if (stop_requested && !term_sent) {
			kill(pid, SIGTERM);
			term_sent = true;
			term_at = now;
		}
		if (term_sent && now - term_at > 5000000000LL)
			kill(pid, SIGKILL);
		schedule_tick(s, &sc, now);
		nanosleep(&(struct timespec){ 0, 1000000 }, NULL);
	}
	result = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
	rec(s, emu_now_ns(), "daemon exited status=%d", result);
	report_death(s, pid, status);
	summary(s, result);
	rc = result;
out:
	if (c->pty_link)
		unlink(c->pty_link);
	emu_relay_free(s->relay);
	emu_bed_free(s->bed);
	emu_arm_free(s->arm);
	emu_subject_free(s->subject);
	if (s->rec)
		fclose(s->rec);
	pthread_mutex_destroy(&s->lock);
	return rc;
}
