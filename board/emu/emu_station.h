/* emu_station.h - the whole emulated station: devices with physics behind
 * them, the subject the camera sees, the fault knobs, the records, the
 * daemon's configuration and the daemon process itself.
 *
 * Times given as "T" are seconds after the daemon started; "scan+T" means
 * seconds after the first arm motion that follows the first scan-button
 * press (for faults "during a scan"). The station runs in its own threads;
 * emu_station_run blocks until the daemon exits or emu_station_stop.
 */
#ifndef BOARD_EMU_EMU_STATION_H
#define BOARD_EMU_EMU_STATION_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"

struct emu_when {
	double t;			/* < 0: never */
	bool after_scan;		/* relative to the first scan motion */
};

#define EMU_BOARD_ID "emu-station"	/* board.id of the emulated station */

struct emu_station_config {
	/* programs and files */
	const char *daemon;		/* scanstationd path */
	const char *shim;		/* libemu-shim.so path */
	const char *pinmap;		/* board pin map (emu.conf) */
	const char *storage;		/* scan store dir; NULL: a temp dir */
	const char *workdir;		/* config + temp files; NULL: a temp dir */
	const char *pty_file;		/* write the host pty path here; NULL */
	const char *pty_link;		/* symlink to the host pty; NULL */
	const char *record;		/* emulator records (enable, LEDs, ...); NULL */
	const char *daemon_log;		/* daemon stdout+stderr; NULL: inherit */
	const char *daemon_config;	/* use this config verbatim; NULL: write one */
	const char *sets[32];		/* "section.key=value" overrides */
	unsigned nsets;
	const char *log_level;

	/* motor and arm (also written to the daemon config) */
	int full_steps, microsteps;
	double gear_ratio, max_speed_dps, accel_dps2, home_speed_dps;
	double home_deg, home_width_deg, start_deg;
	int dir_sign;			/* +1: DIR high turns positive; -1: low */
	double miss_above_dps, ripple_pct, ripple_period_deg, stall_deg;

	/* camera */
	unsigned width, height, slit_x, slit_width, exposure_us;
	double fps, focal_mm, pitch_um, cam_height_mm, radius_mm;
	unsigned n_sub, n_time;
	double illum[3];		/* light colour; 0,0,0: white */
	double vignette_pct;		/* light lost at the top/bottom rows, % */
	int columns_per_rev;
	bool yuyv;

	/* subject */
	const char *subject_mesh, *subject_texture, *portrait;
	int target;			/* -1: none, else enum emu_target */
	double target_radius_mm;

	/* faults and operator */
	double drop_rate, corrupt_rate;
	uint32_t line_baud;		/* > 0: the link relay runs at this serial rate */
	double cut_after_scan_s;	/* > 0: the link goes dead this long when a scan's motion ends */
	struct emu_when unplug_at, estop_at, estop_release_at, button_at;
	double button_every;		/* > 0: press every this many seconds */
	uint32_t seed;
	bool allow_remote;
	const char *pair_host;		/* XDG_CONFIG_HOME of a host user to pair before start */
};

void emu_station_config_defaults(struct emu_station_config *c);

/* Builds everything and runs the daemon until it exits (returns its exit
 * status, 128 + signal if killed) or the station is stopped by SIGINT /
 * SIGTERM (the daemon gets SIGTERM; returns its status). Negative errno
 * with eb on setup failure. */
int emu_station_run(const struct emu_station_config *c, struct errbuf *eb);

#endif
