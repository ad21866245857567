/* main.c - scanstation-emu: runs the unmodified station daemon against an
 * emulated station (GPIO chip, camera, arm physics, subject, serial link). */
#include <errno.h>
#include <getopt.h>
#include <libgen.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "board/emu/emu_scene.h"
#include "board/emu/emu_station.h"
#include "common/version.h"

static void usage(FILE *f)
{
	struct emu_station_config d;

	emu_station_config_defaults(&d);
	fprintf(f,
		"Usage: scanstation-emu [OPTION]...\n"
		"Run the station daemon (unmodified) against an emulated station: GPIO chip\n"
		"/dev/gpiochip0 and camera /dev/video0 on umockdev, arm physics, a virtual\n"
		"subject, and the daemon's serial link as a pty. Exits with the daemon's status.\n"
		"Times T are seconds after the daemon started, or scan+T: seconds after the\n"
		"first arm step that follows the first scan-button press.\n\n"
		"Programs and files:\n"
		"  --daemon PATH          daemon binary (default: scanstationd beside this program)\n"
		"  --shim PATH            LD_PRELOAD shim (default: libemu-shim.so beside this program)\n"
		"  --pinmap FILE          pin map (default: board/boards/emu.conf of the source tree\n"
		"                         above this program, else /usr/share/scanstation/boards/)\n"
		"  --storage DIR          scan store (default: a new temp dir)\n"
		"  --workdir DIR          where the daemon config is written (default: a temp dir)\n"
		"  --pair-host XDG_DIR    before start, pair the host user whose XDG_CONFIG_HOME is\n"
		"                         XDG_DIR with the station (keys made if absent), as\n"
		"                         scanfit pair would: tests then run encrypted\n"
		"  --pty-file FILE        write the host side pty path into FILE\n"
		"  --pty-link PATH        make PATH a symlink to the host side pty\n"
		"  --record FILE          emulator records: ENABLE/LED/input changes with CLOCK_MONOTONIC\n"
		"                         times (s.ns), faults, and a summary line at the end\n"
		"  --daemon-log FILE      daemon stdout+stderr (default: this program's stderr)\n"
		"  --daemon-config FILE   give the daemon this config instead of the written one\n"
		"  --set SECTION.KEY=VAL  override a key of the written config (repeatable)\n"
		"  --log-level LEVEL      daemon log level (default info)\n"
		"Motor and arm:\n"
		"  --full-steps N         motor full steps per revolution (default %d)\n"
		"  --microsteps N         microsteps per full step (default %d)\n"
		"  --max-speed DPS        arm speed limit, deg/s (default %g)\n"
		"  --accel DPS2           arm acceleration, deg/s^2 (default %g)\n"
		"  --home-speed DPS       homing speed, deg/s (default %g)\n"
		"  --home-deg DEG         home switch: asserted from DEG to DEG+width (default %g)\n"
		"  --home-width-deg DEG   home switch width (default %g)\n"
		"  --start-deg DEG        arm angle at power-on (default %g)\n"
		"  --dir-positive low|high  DIR level that turns the arm positive (default %s)\n"
		"  --miss-above-dps DPS   steps faster than this are lost (default: never)\n"
		"  --ripple PCT           arm speed ripple, +-%% of speed (default 0)\n"
		"  --ripple-period-deg D  period of the ripple in arm angle (default %g)\n"
		"  --stall-at DEG         the arm jams at this angle; steps continue (default: never).\n"
		"                         The angle is taken modulo 360 and every revolution counts:\n"
		"                         the arm jams the first time it reaches DEG + k*360 for any\n"
		"                         whole k, turning either way (540 and -180 are 180), and\n"
		"                         stays jammed. Angles are the emulator's, home switch at\n"
		"                         --home-deg; from the default start homing turns through\n"
		"                         360, so a 360 scan meets the jam; a 180 scan only if DEG\n"
		"                         lies within 90 of home (it turns from -90 to +90)\n"
		"Camera (frame = sensor) and optics:\n"
		"  --width N --height N   frame size, px (default %ux%u)\n"
		"  --slit-x N --slit-width N   columns rendered and used (default %u, %u)\n"
		"  --exposure-us N        exposure, us (default %u; V4L2 exposure control changes it;\n"
		"                         the sensor is linear: full level at this exposure)\n"
		"  --fps F                frame rate (default %g)\n"
		"  --focal-mm F           focal length, mm (default %g)\n"
		"  --pixel-pitch-um P     pixel pitch, um (default %g)\n"
		"  --camera-height-mm H   optical centre above the floor, mm (default %g)\n"
		"  --camera-radius-mm R   optical centre from the axis, mm (default %g)\n"
		"  --supersample N        NxN samples per pixel footprint (default %u)\n"
		"  --time-samples N       samples over each exposure (default %u)\n"
		"  --columns-per-rev N    texture columns per revolution (default %d)\n"
		"  --yuyv                 the daemon is configured for YUYV (default RGB3)\n"
		"Subject:\n"
		"  --subject MESH --subject-texture IMAGE   a textured mesh (OBJ with UVs, ...)\n"
		"  --portrait IMAGE       portrait on the default generated head\n"
		"                         (default %s)\n"
		"  --target KIND          calibration cylinder with analytic appearance: stripes,\n"
		"                         checker, grey (0.5), uniform (0.75), front (stripes with\n"
		"                         a dark vertical marker at angle 0, the subject's front)\n"
		"  --illuminant-rgb R,G,B light colour (default 1,1,1) for white balance\n"
		"  --vignette PCT         light lost at the top/bottom rows, %% (default 0)\n"
		"  --target-radius-mm R   its radius (default %g)\n"
		"Faults and operator:\n"
		"  --drop-rate P          probability a frame is dropped (default 0)\n"
		"  --corrupt-rate P       probability a link byte gets a flipped bit (default 0)\n"
		"  --line-baud N          the link runs at N baud (N/10 bytes/s each way) like a\n"
		"                         real serial line (default: as fast as the ptys go)\n"
		"  --cut-after-scan S     the link goes dead (bytes lost, no hangup) for S seconds\n"
		"                         when the first scan's motion ends (before it is stored)\n"
		"  --unplug-at T          camera unplugged: every later ioctl fails with ENODEV\n"
		"  --estop-at T           the e-stop chain opens\n"
		"  --estop-release-at T   the e-stop chain closes again\n"
		"  --button-at T          the operator presses the scan button (150 ms)\n"
		"  --button-every S       ... and again every S seconds\n"
		"  SIGUSR1                to this program: the operator presses the scan button\n"
		"                         (150 ms); SIGUSR2: toggles the e-stop chain open/closed\n"
		"  --allow-remote         daemon config allows remote start without the button\n"
		"  --seed N               seed of the random faults (default 1)\n"
		"  -h, --help             show this help and exit\n"
		"  -V, --version          show the version and exit\n",
		d.full_steps, d.microsteps, d.max_speed_dps, d.accel_dps2, d.home_speed_dps,
		d.home_deg, d.home_width_deg, d.start_deg, d.dir_sign > 0 ? "high" : "low", d.ripple_period_deg, d.width, d.height,
		d.slit_x, d.slit_width, d.exposure_us, d.fps, d.focal_mm, d.pitch_um,
		d.cam_height_mm, d.radius_mm, d.n_sub, d.n_time, d.columns_per_rev, d.portrait,
		d.target_radius_mm);
}

enum {
	O_DAEMON = 1000, O_SHIM, O_PINMAP, O_STORAGE, O_WORKDIR, O_PTY_FILE, O_PTY_LINK, O_RECORD,
	O_DAEMON_LOG, O_DAEMON_CONFIG, O_SET, O_LOG_LEVEL, O_FULL_STEPS, O_MICROSTEPS, O_MAX_SPEED,
	O_ACCEL, O_HOME_SPEED, O_HOME_DEG, O_HOME_WIDTH, O_START_DEG, O_DIR_POS, O_MISS, O_RIPPLE,
	O_RIPPLE_PERIOD, O_STALL, O_WIDTH, O_HEIGHT, O_SLIT_X, O_SLIT_W, O_EXPOSURE, O_FPS, O_FOCAL,
	O_PITCH, O_CAM_H, O_CAM_R, O_SUPER, O_TIME_SAMPLES, O_COLUMNS, O_YUYV, O_SUBJECT,
	O_SUBJECT_TEX, O_PORTRAIT, O_TARGET, O_TARGET_R, O_DROP, O_CORRUPT, O_UNPLUG, O_ESTOP,
	O_ESTOP_REL, O_BUTTON, O_BUTTON_EVERY, O_ALLOW_REMOTE, O_PAIR_HOST, O_LINE_BAUD, O_CUT_AFTER_SCAN, O_SEED, O_ILLUM, O_VIGNETTE,
};

static const struct option opts[] = {
	{ "daemon", required_argument, NULL, O_DAEMON },
	{ "shim", required_argument, NULL, O_SHIM },
	{ "pinmap", required_argument, NULL, O_PINMAP },
	{ "storage", required_argument, NULL, O_STORAGE },
	{ "workdir", required_argument, NULL, O_WORKDIR },
	{ "pty-file", required_argument, NULL, O_PTY_FILE },
	{ "pty-link", required_argument, NULL, O_PTY_LINK },
	{ "record", required_argument, NULL, O_RECORD },
	{ "daemon-log", required_argument, NULL, O_DAEMON_LOG },
	{ "daemon-config", required_argument, NULL, O_DAEMON_CONFIG },
	{ "set", required_argument, NULL, O_SET },
	{ "log-level", required_argument, NULL, O_LOG_LEVEL },
	{ "full-steps", required_argument, NULL, O_FULL_STEPS },
	{ "microsteps", required_argument, NULL, O_MICROSTEPS },
	{ "max-speed", required_argument, NULL, O_MAX_SPEED },
	{ "accel", required_argument, NULL, O_ACCEL },
	{ "home-speed", required_argument, NULL, O_HOME_SPEED },
	{ "home-deg", required_argument, NULL, O_HOME_DEG },
	{ "home-width-deg", required_argument, NULL, O_HOME_WIDTH },
	{ "start-deg", required_argument, NULL, O_START_DEG },
	{ "dir-positive", required_argument, NULL, O_DIR_POS },
	{ "miss-above-dps", required_argument, NULL, O_MISS },
	{ "ripple", required_argument, NULL, O_RIPPLE },
	{ "ripple-period-deg", required_argument, NULL, O_RIPPLE_PERIOD },
	{ "stall-at", required_argument, NULL, O_STALL },
	{ "width", required_argument, NULL, O_WIDTH },
	{ "height", required_argument, NULL, O_HEIGHT },
	{ "slit-x", required_argument, NULL, O_SLIT_X },
	{ "slit-width", required_argument, NULL, O_SLIT_W },
	{ "exposure-us", required_argument, NULL, O_EXPOSURE },
	{ "fps", required_argument, NULL, O_FPS },
	{ "focal-mm", required_argument, NULL, O_FOCAL },
	{ "pixel-pitch-um", required_argument, NULL, O_PITCH },
	{ "camera-height-mm", required_argument, NULL, O_CAM_H },
	{ "camera-radius-mm", required_argument, NULL, O_CAM_R },
	{ "supersample", required_argument, NULL, O_SUPER },
	{ "time-samples", required_argument, NULL, O_TIME_SAMPLES },
	{ "columns-per-rev", required_argument, NULL, O_COLUMNS },
	{ "yuyv", no_argument, NULL, O_YUYV },
	{ "subject", required_argument, NULL, O_SUBJECT },
	{ "subject-texture", required_argument, NULL, O_SUBJECT_TEX },
	{ "portrait", required_argument, NULL, O_PORTRAIT },
	{ "target", required_argument, NULL, O_TARGET },
	{ "target-radius-mm", required_argument, NULL, O_TARGET_R },
	{ "illuminant-rgb", required_argument, NULL, O_ILLUM },
	{ "vignette", required_argument, NULL, O_VIGNETTE },
	{ "drop-rate", required_argument, NULL, O_DROP },
	{ "corrupt-rate", required_argument, NULL, O_CORRUPT },
	{ "line-baud", required_argument, NULL, O_LINE_BAUD },
	{ "cut-after-scan", required_argument, NULL, O_CUT_AFTER_SCAN },
	{ "unplug-at", required_argument, NULL, O_UNPLUG },
	{ "estop-at", required_argument, NULL, O_ESTOP },
	{ "estop-release-at", required_argument, NULL, O_ESTOP_REL },
	{ "button-at", required_argument, NULL, O_BUTTON },
	{ "button-every", required_argument, NULL, O_BUTTON_EVERY },
	{ "allow-remote", no_argument, NULL, O_ALLOW_REMOTE },
	{ "pair-host", required_argument, NULL, O_PAIR_HOST },
	{ "seed", required_argument, NULL, O_SEED },
	{ "help", no_argument, NULL, 'h' },
	{ "version", no_argument, NULL, 'V' },
	{ 0 }
};

static int bad(const char *opt, const char *arg, const char *want)
{
	fprintf(stderr, "scanstation-emu: --%s %s: expected %s\n", opt, arg, want);
	return -1;
}

static int num(const char *opt, const char *arg, double lo, double hi, double *out)
{
	char *end;
	double v;

	errno = 0;
	v = strtod(arg, &end);
	if (end == arg || *end || errno || !isfinite(v) || v < lo || v > hi) {
		char want[96];
		snprintf(want, sizeof(want), "a number in [%g, %g]", lo, hi);
		return bad(opt, arg, want);
	}
	*out = v;
	return 0;
}

static int unum(const char *opt, const char *arg, double lo, double hi, unsigned *out)
{
	double v;

	if (num(opt, arg, lo, hi, &v) < 0)
		return -1;
	if (v != floor(v))
		return bad(opt, arg, "an integer");
	*out = (unsigned)v;
	return 0;
}

static int when(const char *opt, const char *arg, struct emu_when *w)
{
	const char *p = arg;

	w->after_scan = strncmp(arg, "scan+", 5) == 0;
	if (w->after_scan)
		p += 5;
	return num(opt, p, 0, 1e6, &w->t) < 0 ? -1 : 0;
}

static int parse(int argc, char **argv, struct emu_station_config *c)
{
	int o, idx;
	unsigned u;
	double d;

	while ((o = getopt_long(argc, argv, "hV", opts, &idx)) != -1) {
		const char *n = o >= 1000 ? opts[idx].name : "";
		int r = 0;

		switch (o) {
		case 'h': usage(stdout); exit(0);
		case 'V': printf("scanstation-emu %s\n", FIRMWARE_VERSION); exit(0);
		case O_DAEMON: c->daemon = optarg; break;
		case O_SHIM: c->shim = optarg; break;
		case O_PINMAP: c->pinmap = optarg; break;
		case O_STORAGE: c->storage = optarg; break;
		case O_WORKDIR: c->workdir = optarg; break;
		case O_PTY_FILE: c->pty_file = optarg; break;
		case O_PTY_LINK: c->pty_link = optarg; break;
		case O_RECORD: c->record = optarg; break;
		case O_DAEMON_LOG: c->daemon_log = optarg; break;
		case O_DAEMON_CONFIG: c->daemon_config = optarg; break;
		case O_SET:
			if (c->nsets >= sizeof(c->sets) / sizeof(c->sets[0]))
				r = bad(n, optarg, "at most 32 --set options");
			else
				c->sets[c->nsets++] = optarg;
			break;
		case O_LOG_LEVEL: c->log_level = optarg; break;
		case O_FULL_STEPS: r = unum(n, optarg, 4, 100000, &u); c->full_steps = (int)u; break;
		case O_MICROSTEPS: r = unum(n, optarg, 1, 256, &u); c->microsteps = (int)u; break;
		case O_MAX_SPEED: r = num(n, optarg, 0.1, 720, &c->max_speed_dps); break;
		case O_ACCEL: r = num(n, optarg, 0.1, 10000, &c->accel_dps2); break;
		case O_HOME_SPEED: r = num(n, optarg, 0.1, 720, &c->home_speed_dps); break;
		case O_HOME_DEG: r = num(n, optarg, -360, 360, &c->home_deg); break;
		case O_HOME_WIDTH: r = num(n, optarg, 0.01, 90, &c->home_width_deg); break;
		case O_START_DEG: r = num(n, optarg, -360, 360, &c->start_deg); break;
		case O_DIR_POS:
			if (!strcmp(optarg, "low") || !strcmp(optarg, "high"))
				c->dir_sign = optarg[0] == 'h' ? 1 : -1;
			else
				r = bad(n, optarg, "low or high");
			break;
		case O_MISS: r = num(n, optarg, 0, 1e5, &c->miss_above_dps); break;
		case O_RIPPLE: r = num(n, optarg, 0, 50, &c->ripple_pct); break;
		case O_RIPPLE_PERIOD: r = num(n, optarg, 0.1, 360, &c->ripple_period_deg); break;
		case O_STALL: r = num(n, optarg, -720, 720, &c->stall_deg); break;
		case O_WIDTH: r = unum(n, optarg, 2, 8192, &c->width); break;
		case O_HEIGHT: r = unum(n, optarg, 1, 8192, &c->height); break;
		case O_SLIT_X: r = unum(n, optarg, 0, 8191, &c->slit_x); break;
		case O_SLIT_W: r = unum(n, optarg, 1, 64, &c->slit_width); break;
		case O_EXPOSURE: r = unum(n, optarg, 1, 1e7, &c->exposure_us); break;
		case O_FPS: r = num(n, optarg, 1, 1000, &c->fps); break;
		case O_FOCAL: r = num(n, optarg, 0.1, 1000, &c->focal_mm); break;
		case O_PITCH: r = num(n, optarg, 0.1, 100, &c->pitch_um); break;
		case O_CAM_H: r = num(n, optarg, 0, 5000, &c->cam_height_mm); break;
		case O_CAM_R: r = num(n, optarg, 1, 5000, &c->radius_mm); break;
		case O_SUPER: r = unum(n, optarg, 1, 8, &c->n_sub); break;
		case O_TIME_SAMPLES: r = unum(n, optarg, 1, 16, &c->n_time); break;
		case O_COLUMNS: r = unum(n, optarg, 16, 65536, &u); c->columns_per_rev = (int)u; break;
		case O_YUYV: c->yuyv = true; break;
		case O_SUBJECT: c->subject_mesh = optarg; break;
		case O_SUBJECT_TEX: c->subject_texture = optarg; break;
		case O_PORTRAIT: c->portrait = optarg; break;
		case O_TARGET:
			if (!strcmp(optarg, "stripes"))
				c->target = EMU_TARGET_STRIPES;
			else if (!strcmp(optarg, "checker"))
				c->target = EMU_TARGET_CHECKER;
			else if (!strcmp(optarg, "grey"))
				c->target = EMU_TARGET_GREY;
			else if (!strcmp(optarg, "uniform"))
				c->target = EMU_TARGET_UNIFORM;
			else if (!strcmp(optarg, "front"))
				c->target = EMU_TARGET_FRONT;
			else
				r = bad(n, optarg, "stripes, checker, grey, uniform or front");
			break;
		case O_ILLUM: {
			double g[3];
			int used = 0;

			if (sscanf(optarg, "%lf,%lf,%lf%n", &g[0], &g[1], &g[2], &used) != 3 ||
			    optarg[used] || !(g[0] > 0 && g[0] <= 4 && g[1] > 0 && g[1] <= 4 &&
					      g[2] > 0 && g[2] <= 4))
				r = bad(n, optarg, "R,G,B with each in (0, 4]");
			else
				memcpy(c->illum, g, sizeof(g));
			break;
		}
		case O_VIGNETTE: r = num(n, optarg, 0, 90, &c->vignette_pct); break;
		case O_TARGET_R: r = num(n, optarg, 1, 5000, &c->target_radius_mm); break;
		case O_DROP: r = num(n, optarg, 0, 1, &c->drop_rate); break;
		case O_CORRUPT: r = num(n, optarg, 0, 1, &c->corrupt_rate); break;
		case O_LINE_BAUD: {
			double baud = 0;
			r = num(n, optarg, 300, 12000000, &baud);
			c->line_baud = (uint32_t)baud;
			break;
		}
		case O_CUT_AFTER_SCAN: r = num(n, optarg, 0, 600, &c->cut_after_scan_s); break;
		case O_UNPLUG: r = when(n, optarg, &c->unplug_at); break;
		case O_ESTOP: r = when(n, optarg, &c->estop_at); break;
		case O_ESTOP_REL: r = when(n, optarg, &c->estop_release_at); break;
		case O_BUTTON: r = when(n, optarg, &c->button_at); break;
		case O_BUTTON_EVERY: r = num(n, optarg, 0.01, 1e6, &c->button_every); break;
		case O_ALLOW_REMOTE: c->allow_remote = true; break;
		case O_PAIR_HOST: c->pair_host = optarg; break;
		case O_SEED: r = num(n, optarg, 0, 4294967295.0, &d); c->seed = (uint32_t)d; break;
		default: usage(stderr); return -1;
		}
		if (r < 0)
			return -1;
	}
	if (optind < argc) {
		fprintf(stderr, "scanstation-emu: unexpected argument '%s' (see --help)\n", argv[optind]);
		return -1;
	}
	if (c->subject_mesh && !c->subject_texture) {
		fprintf(stderr, "scanstation-emu: --subject needs --subject-texture IMAGE\n");
		return -1;
	}
	if (c->slit_x + c->slit_width > c->width) {
		fprintf(stderr, "scanstation-emu: the slit (--slit-x %u --slit-width %u) is outside "
			"the %u px wide frame\n", c->slit_x, c->slit_width, c->width);
		return -1;
	}
	return 0;
}

int main(int argc, char **argv)
{
	struct emu_station_config c;
	struct errbuf eb = { "" };
	char self[PATH_MAX], dir[PATH_MAX], daemon[PATH_MAX + 32], shim[PATH_MAX + 32];
	char pinmap[PATH_MAX + 64];
	ssize_t n;
	int rc;

	/* The emulator talks to its peers over ptys and sockets (umockdev's,
	 * the relay's); a peer that goes away must be an error on a write,
	 * not a silent death of the whole station (as the daemon does). */
	signal(SIGPIPE, SIG_IGN);
	emu_station_config_defaults(&c);
	if (parse(argc, argv, &c) < 0)
		return 2;
	n = readlink("/proc/self/exe", self, sizeof(self) - 1);
	self[n > 0 ? n : 0] = 0;
	snprintf(dir, sizeof(dir), "%s", self);
	dirname(dir);
	snprintf(daemon, sizeof(daemon), "%s/scanstationd", dir);
	snprintf(shim, sizeof(shim), "%s/libemu-shim.so", dir);
	/* the source tree's pin map: the build dir may be build/ or nested
	 * (build/san/); an installed emulator uses the installed one */
	for (int up = 1; up <= 4; up++) {
		int len = snprintf(pinmap, sizeof(pinmap), "%s", dir);

		for (int k = 0; k < up; k++)
			len += snprintf(pinmap + len, sizeof(pinmap) - len, "/..");
		snprintf(pinmap + len, sizeof(pinmap) - len, "/board/boards/emu.conf");
		if (access(pinmap, R_OK) == 0)
			break;
		snprintf(pinmap, sizeof(pinmap), "/usr/share/scanstation/boards/emu.conf");
	}
	if (!c.daemon)
		c.daemon = daemon;
	if (!c.shim)
		c.shim = shim;
	if (!c.pinmap) {
		static char abs_pm[PATH_MAX];
		c.pinmap = realpath(pinmap, abs_pm) ? abs_pm : pinmap;
	}
	if (access(c.daemon, X_OK) != 0) {
		fprintf(stderr, "scanstation-emu: daemon %s: %s (see --daemon)\n", c.daemon, strerror(errno));
		return 1;
	}
	if (access(c.shim, R_OK) != 0) {
		fprintf(stderr, "scanstation-emu: shim %s: %s (see --shim)\n", c.shim, strerror(errno));
		return 1;
	}
	rc = emu_station_run(&c, &eb);
	if (rc < 0) {
		fprintf(stderr, "scanstation-emu: %s\n", eb.msg[0] ? eb.msg : strerror(-rc));
		return 1;
	}
	return rc;
}
