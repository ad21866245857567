/* scanmeta.h - the metadata of one stored scan, and its JSON form.
 *
 * A scan is a texture (binary PPM on the station) plus this metadata. The
 * metadata is what makes the host's cylindrical mapping metric: the angle of
 * every texture column and the height of every row come from the station's
 * calibration.
 *
 * Geometry conventions (the contract between station and host):
 * - angle: degrees around the vertical axis of the arm, increasing with the
 *   arm's positive direction (counter-clockwise seen from above); 0 deg is
 *   the subject's front after calibration (home offset applied).
 * - column c (0-based) is centred at angle start_deg + (c + 0.5) * deg_per_column.
 *   A 360-degree scan has columns * deg_per_column == 360 and wraps.
 * - row r (0-based, top row first) is centred at height
 *   row0_height_mm - (r + 0.5) * mm_per_row, measured on the axis of rotation
 *   above the station's floor reference (mm).
 */
#ifndef COMMON_SCANMETA_H
#define COMMON_SCANMETA_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

#define SCANMETA_ID_MAX    48
#define SCANMETA_STR_MAX   64
#define SCANMETA_FORMAT    1	/* "format" field of the JSON */
#define SCANMETA_JSON_MAX  65536	/* longest metadata JSON accepted (bytes) */

struct scan_meta {
	int format;				/* SCANMETA_FORMAT */
	char id[SCANMETA_ID_MAX];		/* e.g. "20261214T044012Z-0001" */
	int64_t time_unix;			/* start of scan, seconds UTC */
	double start_deg;
	double range_deg;			/* 180 or 360 */
	uint32_t columns;			/* texture width */
	uint32_t rows;				/* texture height */
	uint32_t columns_per_rev;
	double deg_per_column;
	double row0_height_mm;
	double mm_per_row;

	struct {
		char device[SCANMETA_STR_MAX];
		char pixel_format[8];		/* fourcc, e.g. "RGB3", "YUYV" */
		uint32_t frame_width, frame_height;
		uint32_t slit_x, slit_width;	/* columns of each frame used */
		double exposure_us;
		double focal_mm;
		double pixel_pitch_um;
		double height_mm;		/* optical centre above floor reference */
		double radius_mm;		/* distance from the rotation axis */
	} camera;

	struct {
		uint32_t steps_per_rev;		/* full steps x microsteps x gear */
		double home_offset_deg;
		double max_speed_dps;
		double accel_dps2;
	} motor;

	uint32_t frames_captured;
	uint32_t frames_dropped;
	uint32_t calibration_version;		/* 0: uncalibrated defaults */
	char firmware_version[SCANMETA_STR_MAX];
	char board_id[SCANMETA_STR_MAX];
	char texture_file[SCANMETA_STR_MAX];	/* name beside the JSON */
	uint64_t texture_bytes;
	char texture_sha256[65];		/* lowercase hex */

	/* Calibration applied to the texture; JSON "calibration": {"wb_gains":
	 * [r, g, b], "flat_field": true|false}, present only when applied. */
	double wb_gains[3];			/* 0, 0, 0: no white balance applied */
	int flat_field;				/* 1: per-row flat-field gains applied */
};

/* Serialises to a malloc'd NUL-terminated JSON string in *out (caller frees). */
int scanmeta_to_json(const struct scan_meta *m, char **out);
/* Parses and validates (sizes bounded, numbers finite, ranges sane). */
int scanmeta_from_json(const char *json, size_t len, struct scan_meta *m,
		       struct errbuf *eb);
int scanmeta_load(const char *path, struct scan_meta *m, struct errbuf *eb);
/* Checks a filled struct with the same rules as scanmeta_from_json (so what
 * passes here round-trips); -EINVAL with the bad field named in eb. */
int scanmeta_validate(const struct scan_meta *m, struct errbuf *eb);

/* Checks a scan id wherever one is taken (command line, protocol, store):
 * 1 to SCANMETA_ID_MAX - 1 (47) characters of A-Z a-z 0-9 '-' '_'. A longer
 * id is refused, never cut. 0 or -EINVAL with eb saying why (eb may be
 * NULL). */
int scanmeta_check_id(const char *id, struct errbuf *eb);

/* Angle (deg) of the centre of column c, height (mm) of the centre of row r. */
double scanmeta_column_deg(const struct scan_meta *m, double c);
double scanmeta_row_mm(const struct scan_meta *m, double r);

#endif
