/* config.h - the station configuration (station.conf): defaults, INI
 * loading with file:line errors, and key access by "section.key" name.
 *
 * One table in config.c defines every key (section, name, type, bounds,
 * default): the INI loader, CONFIG_GET/CONFIG_SET from the host and the
 * `--help` text all read it, so a key exists in exactly one place.
 * Each key is live (a new value is in force at once) or applies at the
 * daemon's restart (config_live). Not thread-safe: the daemon's main
 * thread owns the configuration.
 */
#ifndef FIRMWARE_CONFIG_H
#define FIRMWARE_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

#define CONFIG_DEFAULT_PATH "/etc/scanstation/station.conf"
#define CONFIG_PATH_MAX 256
#define CONFIG_STR_MAX 64

struct station_config {
	struct {
		char pinmap[CONFIG_PATH_MAX];
		char id[CONFIG_STR_MAX];
	} board;
	struct {
		int full_steps_per_rev;
		int microsteps;
		double gear_ratio;	/* motor revolutions per arm revolution */
		double max_speed_dps;
		double accel_dps2;
		double home_speed_dps;
		double home_offset_deg;
		double stall_tolerance_deg;
		int debounce_ms;
		bool home_on_boot;
	} motor;
	struct {
		char device[CONFIG_PATH_MAX];
		char pixel_format[8];	/* "RGB3" or "YUYV" */
		int width, height;
		int slit_x, slit_width;
		int exposure_us;
		int buffers;
		double focal_mm, pixel_pitch_um, height_mm, radius_mm;
	} camera;
	struct {
		int columns_per_rev;
		int default_range_deg;	/* 180 or 360 */
	} scan;
	struct {
		char dir[CONFIG_PATH_MAX];
		int limit_mb;
	} storage;
	struct {
		char device[CONFIG_PATH_MAX];
		int baud;
	} link;
	struct {
		bool allow_remote_start;
		int confirm_timeout_s;
	} safety;
	struct {
		char level[8];
	} log;
};

/* Fills every key with its default (the values in station.conf.example). */
void config_defaults(struct station_config *cfg);

/* Loads path over the current contents of cfg (call config_defaults first).
 * Unknown sections or keys, malformed or out-of-range values and
 * inconsistent combinations fail with -EINVAL and eb = "PATH:LINE: problem";
 * a missing or unreadable file gives -errno and "PATH: reason". */
int config_load(const char *path, struct station_config *cfg, struct errbuf *eb);

/* Sets one key ("section.key") from text with the same checks as the
 * loader, then re-checks cross-key constraints; on any error cfg is left
 * unchanged. -ENOENT for an unknown key, -EINVAL for a bad value. */
int config_set(struct station_config *cfg, const char *key, const char *value,
	       struct errbuf *eb);

/* config_set for a request from the host: a station-only key (the safety
 * keys, and the device and path keys that could strand the station: see
 * config_station_only) gives -EACCES and eb "KEY is station-only: it
 * <why>; ..." without looking at the value; otherwise as config_set. */
int config_set_remote(struct station_config *cfg, const char *key, const char *value,
		      struct errbuf *eb);

/* Is key ("section.key") one that only station.conf at the station sets?
 * false for an unknown key. */
bool config_station_only(const char *key);

/* The station-only keys as "section.key" separated by single spaces, in
 * table order; returns the length or -ENOSPC. */
int config_station_only_list(char *buf, size_t len);

/* Does the running station use a new value of key at once (live), or
 * only once the daemon restarts? Station-only keys are never live (only
 * station.conf sets them, read at start). false for an unknown key. */
bool config_live(const char *key);

/* What `config get` shows: the running value of each live key, the
 * configured value (station.conf plus the host's changes) of every other
 * key, i.e. the value that applies at the next start. */
void config_view(struct station_config *view, const struct station_config *running,
		 const struct station_config *next);

/* "section.key=value\n" with the running value of every key that is
 * neither live nor station-only (a host's change applies at restart);
 * returns the length or -ENOSPC. */
int config_restart_dump(const struct station_config *running, char *buf, size_t len);

/* Checks a device or path key's value on this machine before the daemon
 * uses it: board.pinmap a readable regular file; camera.device a V4L2
 * character device (major 81); link.device a character device that is
 * not a memory device (/dev/null, /dev/zero...), or "ffs:DIR" with DIR a
 * directory; storage.dir a directory (or a missing one whose parent is a
 * directory) that is not a system directory (/, /etc, /usr, /bin, /dev,
 * /proc, /sys... or below /etc, /usr, /bin, /sbin, /lib*, /boot, /dev,
 * /proc, /sys). 0 for any other key; -ENOENT, -ENOTDIR, -EISDIR, -ENODEV,
 * -EACCES or -EPERM with eb "KEY: VALUE: problem". (config_paths.c) */
int config_check_path(const struct station_config *cfg, const char *key, struct errbuf *eb);

/* Formats one key's value into buf (NUL-terminated, truncated to len).
 * -ENOENT for an unknown key. */
int config_get(const struct station_config *cfg, const char *key, char *buf, size_t len);

/* Writes every key as "section.key=value\n" into buf; returns the length
 * written or -ENOSPC if buf is too small. */
int config_dump(const struct station_config *cfg, char *buf, size_t len);

/* Writes key ("section.key") = value into the file at path: replaces the
 * key's line if present, else adds it to its section (or a new section),
 * keeping every other line; atomic (temporary file, fsync, rename). The
 * caller checks the value first (config_set). -EINVAL for a value with a
 * control character, ';' or '#'; -errno with eb naming the file. */
int config_save_key(const char *path, const char *key, const char *value, struct errbuf *eb);

/* Cross-key checks (slit within the frame, step rate bounded, ...);
 * eb names the keys involved. */
int config_check(const struct station_config *cfg, struct errbuf *eb);

/* Derived figures. */
double config_steps_per_rev(const struct station_config *cfg);	/* arm revolution */
double config_steps_per_deg(const struct station_config *cfg);

/* Largest step rate the configuration may ask for (steps/s). */
#define CONFIG_MAX_STEP_RATE 50000.0

#endif
