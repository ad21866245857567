/* calib.h - the technician's calibration: the stored result (one JSON file
 * per version under STORAGE/calibration/), how it is applied to the
 * configuration and to every later scan, and the procedures behind each
 * CALIB_STEP kind. Internal to the daemon.
 *
 * Files: STORAGE/calibration/calibration.json is the current version,
 * STORAGE/calibration/calibration-vNNNNNN.json every version ever written
 * (history). Each is written atomically (temp + fsync + rename + fsync of
 * the directory). Format: {"format":1,"version":N,"time_unix":T, and per
 * calibrated kind: "steps_per_rev":u, "home_offset_deg":d, "mm_per_row":d,
 * "camera_height_mm":d, "exposure_us":i, "wb_gains":[r,g,b],
 * "flat_field":[gain per sensor row]}; kinds never calibrated are absent.
 */
#ifndef FIRMWARE_CALIB_H
#define FIRMWARE_CALIB_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"

#define CALIB_FORMAT      1
#define CALIB_DIR         "calibration"
#define CALIB_FILE        "calibration.json"
#define CALIB_FLAT_MAX    4096	/* sensor rows a flat field may have */

struct calib_data {
	bool loaded;		/* calib_load ran (file or defaults) */
	uint32_t version;	/* 0: never calibrated */
	int64_t time_unix;
	bool has_spr, has_home, has_scale, has_exposure, has_wb;
	uint32_t steps_per_rev;
	double home_offset_deg;
	double mm_per_row;	/* on the axis of rotation */
	double camera_height_mm;
	int exposure_us;
	double wb[3];
	uint32_t flat_rows;	/* 0: no flat field */
	float flat[CALIB_FLAT_MAX];
	/* The configuration's own values, before calibration replaced them. */
	double cfg_spr, cfg_home_offset_deg, cfg_height_mm;
	int cfg_exposure_us;
};

struct station;

/* calib_store.c. Loads STORAGE/calibration/calibration.json if present and
 * applies it to st->cfg (gear ratio from steps_per_rev, home offset, camera
 * height, exposure). A missing file is version 0 (returns 0); a bad file
 * is -EINVAL with the file and problem in eb (the station runs uncalibrated). */
int calib_load(struct station *st, struct errbuf *eb);
/* Increments the version and writes the current and history files
 * atomically; applies to st->cfg. Returns 0 or negative errno + eb. */
int calib_save(struct station *st, struct errbuf *eb);
/* Applies the calibration to a stitched scan (stitch thread; reads only
 * st->calib, which the main thread does not change while a scan runs):
 * white balance and flat field on img, calibration_version, mm_per_row,
 * row0_height_mm and camera height in m. No-op at version 0. */
void calib_apply_scan(const struct station *st, struct image *img, struct scan_meta *m);

/* The procedures below run in the calibration worker thread (calibrate.c)
 * and fill json (a JSON object). They end early, with an error, once
 * calib_cancelled is true. They change st->calib and the calibrated
 * st->cfg values only between calib_lock and calib_unlock (the main loop
 * reads them meanwhile for STATUS and CONFIG_GET). */
bool calib_cancelled(struct station *st);
void calib_lock(struct station *st);
void calib_unlock(struct station *st);

/* calib_motor.c: the arm moves. */
int calib_steps_per_rev(struct station *st, const char *params, char *json, size_t len,
			struct errbuf *eb);
int calib_home_offset(struct station *st, const char *params, char *json, size_t len,
		      struct errbuf *eb);

/* calib_camera.c: the arm stands still. */
int calib_exposure(struct station *st, const char *params, char *json, size_t len,
		   struct errbuf *eb);
int calib_white_balance(struct station *st, const char *params, char *json, size_t len,
			struct errbuf *eb);
int calib_flat_field(struct station *st, const char *params, char *json, size_t len,
		     struct errbuf *eb);
int calib_vertical_scale(struct station *st, const char *params, char *json, size_t len,
			 struct errbuf *eb);

/* calibrate.c: called often from the procedures' loops: sends EV_PROGRESS
 * op "calib" (done of total) every quarter second (the main loop keeps the
 * systemd watchdog fed meanwhile). */
void calib_tick(struct station *st, uint32_t done, uint32_t total);
/* calibrate.c: a number from the params JSON object, or def if absent;
 * -EINVAL + eb if params is not an object or the value is not a number
 * within [lo, hi]. */
int calib_param(const char *params, const char *key, double def, double lo, double hi,
		double *out, struct errbuf *eb);

#endif
