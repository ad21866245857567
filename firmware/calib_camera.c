/* calib_camera.c - camera calibration with the arm standing still: exposure
 * and white balance on the grey target, flat field (per-row gain) on the
 * uniform target, vertical scale and camera height on the stripes target. */
#include "firmware/calib.h"
#include "firmware/station_priv.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"

#define CALIB_FRAMES      16	/* frames averaged per measurement */
#define CALIB_FRAME_MS    1000	/* longest wait for one frame */

/* Mean RGB (0..255) of the slit per sensor row over CALIB_FRAMES frames:
 * rgb gets rows * 3 doubles (malloc'd, caller frees). */
static int calib_grab(struct station *st, double **rgb, uint32_t *rows, struct errbuf *eb)
{
	uint32_t n = 0, h = st->cam_info.height;
	double *acc;
	int rc;

	if (h == 0 || h > CALIB_FLAT_MAX)
		return errbuf_set(eb, -EINVAL, "calibration: %u sensor rows (1..%d)", h,
				  CALIB_FLAT_MAX);
	acc = calloc((size_t)h * 3, sizeof(*acc));
	if (!acc)
		return errbuf_set(eb, -ENOMEM, "calibration: out of memory");
	rc = capture_start(st->cam, eb);
	if (rc < 0) {
		free(acc);
		stationd_fault(st, ST_FAULT_CAMERA, "%s", eb->msg);
		return rc;
	}
	while (n < CALIB_FRAMES) {
		struct capture_slit s;

		calib_tick(st, n, CALIB_FRAMES);
		if (calib_cancelled(st)) {
			rc = -ECANCELED;
			break;
		}
		rc = capture_read(st->cam, &s, CALIB_FRAME_MS);
		if (rc == -EAGAIN)
			rc = -ETIMEDOUT;
		if (rc < 0)
			break;
		for (uint32_t y = 0; y < s.rows && y < h; y++)
			for (uint32_t x = 0; x < s.width; x++)
				for (int q = 0; q < 3; q++)
					acc[y * 3 + q] += s.pixels[y * s.stride + x * 3 + q] /
							  (double)s.width;
		n++;
	}
	capture_stop(st->cam);
	if (rc == -ECANCELED) {
		free(acc);
		return errbuf_set(eb, rc, "calibration: stopped before its %d frames", CALIB_FRAMES);
	}
	if (rc < 0) {
		free(acc);
		stationd_fault(st, ST_FAULT_CAMERA, "%s: %s", st->cfg.camera.device,
			      rc == -ENODEV ? "device disappeared" : strerror(-rc));
		return errbuf_set(eb, rc, "calibration: camera: %s", strerror(-rc));
	}
	for (uint32_t i = 0; i < h * 3; i++)
		acc[i] /= n;
	*rgb = acc;
	*rows = h;
	return 0;
}

/* Largest relative standard deviation over the rows of a channel: a grey
 * or uniform target (even with vignetting) stays below CALIB_UNIFORM_MAX. */
#define CALIB_UNIFORM_MAX 0.2

static double calib_row_spread(const double *rgb, uint32_t rows)
{
	double worst = 0;

	for (int q = 0; q < 3; q++) {
		double s = 0, ss = 0;

		for (uint32_t y = 0; y < rows; y++) {
			s += rgb[y * 3 + q];
			ss += rgb[y * 3 + q] * rgb[y * 3 + q];
		}
		s /= rows;
		if (s > 0)
			worst = fmax(worst, sqrt(fmax(ss / rows - s * s, 0)) / s);
	}
	return worst;
}

static int calib_need_uniform(const char *kind, const double *rgb, uint32_t rows,
			      struct errbuf *eb)
{
	double sp = calib_row_spread(rgb, rows);

	if (sp <= CALIB_UNIFORM_MAX)
		return 0;
	return errbuf_set(eb, -EIO, "%s: the view is not uniform (rows vary by %.0f%%, at most "
			  "%.0f%%): place the grey/uniform target", kind, sp * 100,
			  CALIB_UNIFORM_MAX * 100);
}

static void calib_mean(const double *rgb, uint32_t rows, double m[3])
{
	m[0] = m[1] = m[2] = 0;
	for (uint32_t y = 0; y < rows; y++)
		for (int q = 0; q < 3; q++)
			m[q] += rgb[y * 3 + q] / rows;
}

int calib_exposure(struct station *st, const char *params, char *json, size_t len,
		   struct errbuf *eb)
{
	double *rgb, m[3], target, tol, level, want;
	/* The exposure in force (the driver may round the configured one). */
	int cur = st->cam_info.exposure_set ? (int)st->cam_info.exposure_us :
		  st->cfg.camera.exposure_us, rc;
	uint32_t rows;
	bool ok;

	if ((rc = calib_param(params, "target_level", 0.5, 0.05, 0.95, &target, eb)) < 0 ||
	    (rc = calib_param(params, "tolerance", 0.1, 0.01, 0.5, &tol, eb)) < 0 ||
	    (rc = calib_grab(st, &rgb, &rows, eb)) < 0)
		return rc;
	rc = calib_need_uniform("exposure", rgb, rows, eb);
	calib_mean(rgb, rows, m);
	free(rgb);
	if (rc < 0)
		return rc;
	level = (m[0] + m[1] + m[2]) / 3 / 255;
	if (level < 0.01)
		return errbuf_set(eb, -EIO, "exposure: the image is black (level %.3f): place the "
				  "grey target and light it", level);
	ok = fabs(level / target - 1) <= tol;
	/* Linear sensor: the exposure that brings the grey to the target level. */
	want = cur * target / level;
	calib_lock(st);
	st->calib.has_exposure = true;
	st->calib.exposure_us = ok ? cur : (int)lround(fmin(fmax(want, 1), 1e7));
	rc = calib_save(st, eb);
	calib_unlock(st);
	if (rc == 0)
		snprintf(json, len, "{\"measured\": %.4f, \"target\": %.3f, \"difference\": %.4f, "
			 "\"units\": \"level 0..1\", \"configured_exposure_us\": %d, "
			 "\"exposure_us\": %d, \"pass\": %s, \"version\": %u, \"note\": \"%s\"}",
			 level, target, level - target, st->calib.cfg_exposure_us,
			 st->calib.exposure_us, ok ? "true" : "false", st->calib.version,
			 ok ? "level within tolerance: exposure kept" :
			 "new exposure in force");
	return rc;
}

int calib_white_balance(struct station *st, const char *params, char *json, size_t len,
			struct errbuf *eb)
{
	double *rgb, m[3], g[3], dev = 0;
	uint32_t rows;
	int rc;

	(void)params;
	if ((rc = calib_grab(st, &rgb, &rows, eb)) < 0)
		return rc;
	rc = calib_need_uniform("white_balance", rgb, rows, eb);
	calib_mean(rgb, rows, m);
	free(rgb);
	if (rc < 0)
		return rc;
	if (m[0] < 2 || m[1] < 2 || m[2] < 2)
		return errbuf_set(eb, -EIO, "white_balance: a channel is black (%.1f %.1f %.1f): "
				  "place the grey target", m[0], m[1], m[2]);
	for (int q = 0; q < 3; q++) {
		g[q] = m[1] / m[q];	/* green is the reference */
		dev = fmax(dev, fabs(g[q] - 1));
	}
	if (g[0] > 4 || g[2] > 4 || g[0] < 0.25 || g[2] < 0.25)
		return errbuf_set(eb, -ERANGE, "white_balance: gains %.2f %.2f %.2f beyond 0.25..4: "
				  "is the target grey?", g[0], g[1], g[2]);
	calib_lock(st);
	st->calib.has_wb = true;
	memcpy(st->calib.wb, g, sizeof(g));
	rc = calib_save(st, eb);
	calib_unlock(st);
	if (rc == 0)
		snprintf(json, len, "{\"measured\": [%.2f, %.2f, %.2f], \"gains\": [%.4f, %.4f, %.4f], "
			 "\"configured\": [1, 1, 1], \"difference\": %.4f, \"units\": \"gain\", "
			 "\"pass\": true, \"version\": %u}", m[0], m[1], m[2], g[0], g[1], g[2], dev,
			 st->calib.version);
	return rc;
}

int calib_flat_field(struct station *st, const char *params, char *json, size_t len,
		     struct errbuf *eb)
{
	double *rgb, mean = 0, lo = INFINITY, hi = 0;
	uint32_t rows;
	int rc;

	(void)params;
	if ((rc = calib_grab(st, &rgb, &rows, eb)) < 0)
		return rc;
	if ((rc = calib_need_uniform("flat_field", rgb, rows, eb)) < 0) {
		free(rgb);
		return rc;
	}
	for (uint32_t y = 0; y < rows; y++)
		mean += (rgb[y * 3] + rgb[y * 3 + 1] + rgb[y * 3 + 2]) / 3 / rows;
	for (uint32_t y = 0; y < rows && mean >= 2; y++) {
		double v = (rgb[y * 3] + rgb[y * 3 + 1] + rgb[y * 3 + 2]) / 3;

		if (v < mean * 0.25) {
			free(rgb);
			return errbuf_set(eb, -EIO, "flat_field: row %u is %.0f%% of the mean: is the "
					  "uniform target filling the view?", y, 100 * v / mean);
		}
		st->calib.flat[y] = (float)(mean / v);
		lo = fmin(lo, mean / v);
		hi = fmax(hi, mean / v);
	}
	free(rgb);
	if (mean < 2)
		return errbuf_set(eb, -EIO, "flat_field: the image is black: place the uniform target");
	calib_lock(st);
	st->calib.flat_rows = rows;
	rc = calib_save(st, eb);
	calib_unlock(st);
	if (rc == 0)
		snprintf(json, len, "{\"measured\": {\"rows\": %u, \"gain_min\": %.4f, \"gain_max\": "
			 "%.4f}, \"configured\": \"none\", \"difference\": %.4f, \"units\": \"gain\", "
			 "\"pass\": true, \"version\": %u}", rows, lo, hi, hi - lo, st->calib.version);
	return rc;
}

/* Crossings of the stripes' green profile through its mid level: row
 * coordinate (row centre r + 0.5) by linear interpolation, and whether the
 * level rises with the row. */
static int calib_crossings(const double *rgb, uint32_t rows, double *u, bool *rising, int max)
{
	double lo = INFINITY, hi = -INFINITY, mid;
	int n = 0;

	for (uint32_t y = 0; y < rows; y++) {
		lo = fmin(lo, rgb[y * 3 + 1]);
		hi = fmax(hi, rgb[y * 3 + 1]);
	}
	if (hi - lo < 20)
		return 0;
	mid = (lo + hi) / 2;
	for (uint32_t y = 0; y + 1 < rows && n < max; y++) {
		double a = rgb[y * 3 + 1] - mid, b = rgb[(y + 1) * 3 + 1] - mid;

		if ((a < 0) == (b < 0) || a == b)
			continue;
		u[n] = y + 0.5 + a / (a - b);
		rising[n] = b > a;
		n++;
	}
	return n;
}

int calib_vertical_scale(struct station *st, const char *params, char *json, size_t len,
			 struct errbuf *eb)
{
	double pitch, rt, R = st->cfg.camera.radius_mm, *rgb, u[256], z[256];
	double su = 0, sz = 0, suu = 0, suz = 0, slope, icpt, mm_t, mm_axis, h, k, rms = 0;
	double mm_cfg = R * st->cfg.camera.pixel_pitch_um * 1e-3 / st->cfg.camera.focal_mm;
	bool rising[256];
	uint32_t rows;
	int n, rc;

	if ((rc = calib_param(params, "stripe_pitch_mm", 70, 1, 10000, &pitch, eb)) < 0 ||
	    (rc = calib_param(params, "target_radius_mm", 120, 0, R * 0.99, &rt, eb)) < 0 ||
	    (rc = calib_grab(st, &rgb, &rows, eb)) < 0)
		return rc;
	n = calib_crossings(rgb, rows, u, rising, 256);
	free(rgb);
	if (n < 3)
		return errbuf_set(eb, -EIO, "vertical_scale: %d stripe edges seen (need 3): place the "
				  "stripes target (horizontal stripes, %.1f mm period)", n, pitch);
	/* Green = mid + a cos(2 pi z / pitch): crossings at z = pitch (1/4 + j/2),
	 * rising with the row (z falling) at z = pitch/4 mod pitch. Successive
	 * crossings are half a period lower; the whole period is fixed below. */
	for (int i = 0; i < n; i++) {
		z[i] = (rising[0] ? 0.25 : 0.75) * pitch - i * pitch / 2;
		su += u[i];
		sz += z[i];
		suu += u[i] * u[i];
		suz += u[i] * z[i];
	}
	slope = (n * suz - su * sz) / (n * suu - su * su);
	icpt = (sz - slope * su) / n;
	mm_t = -slope;		/* on the target's surface */
	for (int i = 0; i < n; i++)
		rms += pow(z[i] - (icpt + slope * u[i]), 2) / n;
	rms = sqrt(rms);
	/* The optical axis (sensor centre) is horizontal: the target's height
	 * there is the camera's; the period is resolved with the configured
	 * height (within half a period). */
	h = icpt + slope * rows / 2.0;
	k = round((st->calib.cfg_height_mm - h) / pitch);
	h += k * pitch;
	/* Scale at the axis of rotation: the target is at R - rt from the camera. */
	mm_axis = mm_t * R / (R - rt);
	if (!(mm_t > 0) || rms > pitch / 20)
		return errbuf_set(eb, -EIO, "vertical_scale: stripe edges do not fit a constant "
				  "scale (rms %.2f mm): is this the stripes target?", rms);
	calib_lock(st);
	st->calib.has_scale = true;
	st->calib.mm_per_row = mm_axis;
	st->calib.camera_height_mm = h;
	rc = calib_save(st, eb);
	calib_unlock(st);
	if (rc == 0)
		snprintf(json, len, "{\"measured\": %.6f, \"configured\": %.6f, \"difference\": "
			 "%.6f, \"units\": \"mm/row on the axis\", \"mm_per_row_target\": %.6f, "
			 "\"camera_height_mm\": %.3f, \"configured_height_mm\": %.3f, \"edges\": %d, "
			 "\"fit_rms_mm\": %.4f, \"pass\": %s, \"version\": %u}", mm_axis, mm_cfg,
			 mm_axis - mm_cfg, mm_t, h, st->calib.cfg_height_mm, n, rms,
			 fabs(mm_axis / mm_cfg - 1) < 0.05 ? "true" : "false", st->calib.version);
	return rc;
}
