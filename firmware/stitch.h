/* stitch.h - the stitcher: captured slits + the motor timeline -> one
 * texture resampled onto a uniform angular grid.
 *
 * Use: stitch_new once per scan configuration; during the scan the capture
 * thread calls stitch_add_slit for every frame (it copies the slit, in
 * capture order); after the scan stitch_finish turns the slits into a
 * texture; stitch_reset readies the same object for the next scan.
 *
 * Geometry (conventions of common/scanmeta.h):
 * - each slit's arm angle comes from its exposure-midpoint timestamp through
 *   the timeline (timeline_angle_at with cfg.geom);
 * - a slit column at frame column x (pixel centre x + 0.5) lies d = x + 0.5 -
 *   frame_width / 2 pixels from the principal point. Columns are treated as
 *   adjacent angular samples of the subject, deg_per_slit_column apart:
 *   a column d pixels off the axis sees, on a subject surface at radius
 *   subject_radius_mm (camera at radius_mm looking at the axis), the lateral
 *   offset (radius_mm - subject_radius_mm) * d * pitch / focal, i.e. the
 *   angle about the axis deg(that / subject_radius_mm). Its sample angle is
 *   arm angle + d * deg_per_slit_column. This is the small-angle model; it
 *   is exact for the centre of the slit and slits are a few columns wide.
 * - with an upright, unmirrored camera looking at the axis, frame x to the
 *   right is the direction of increasing arm angle; set cfg.mirror for a
 *   mirrored image. Frame row 0 (top) becomes texture row 0 (top).
 * - the output grid: column c is centred at start_deg + (c + 0.5) * 360 /
 *   columns_per_rev; range_deg 360 gives columns_per_rev columns and wraps
 *   continuously (the columns between the last sample of the first
 *   revolution and the first sample interpolate across 0/360, using the
 *   first sample past one revolution if the scan overran); range_deg 180
 *   gives columns_per_rev / 2 columns, edges clamp to the nearest sample.
 * - every output column is the linear interpolation between the two samples
 *   that bracket its angle (weights in 1/128 steps); dropped frames (gaps in
 *   V4L2 sequence numbers) are bridged by the same interpolation and counted.
 *
 * Speed: slits are stored transposed (row r of every slit in one stored row;
 * they are staged 16 at a time and moved in row-wise, into memory advised
 * to use huge pages); the source offsets and weights of every output column
 * are computed once per scan, and each texture row is then one sequential
 * pass (SSSE3 byte shuffles on x86 where the samples of 8 output bytes lie
 * within 16 bytes, i.e. up to about one sample per output column; byte-wise
 * elsewhere; a portable loop on other CPUs, giving identical bytes).
 *
 * Thread context: one object is used by one thread at a time (the capture
 * thread adds, then the scan thread finishes); the timeline may still be
 * appended to by the motor thread during stitch_finish.
 */
#ifndef FIRMWARE_STITCH_H
#define FIRMWARE_STITCH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"
#include "firmware/timeline.h"

struct stitch_config {
	uint32_t rows;			/* slit height = frame height = texture rows */
	uint32_t frame_width;		/* frame width (principal point at width / 2) */
	uint32_t slit_x;		/* first frame column of the slit */
	uint32_t slit_width;		/* columns per slit (>= 1) */
	uint32_t columns_per_rev;	/* output columns per 360 deg (>= 2) */
	double start_deg;		/* left edge of output column 0 */
	double range_deg;		/* 360 or 180 */
	struct timeline_geom geom;	/* steps -> arm angle */
	double focal_mm;		/* lens focal length */
	double pixel_pitch_um;		/* sensor pixel pitch */
	double radius_mm;		/* camera distance from the rotation axis */
	double height_mm;		/* optical centre above the floor reference */
	double subject_radius_mm;	/* nominal head radius; 0 -> STITCH_SUBJECT_RADIUS_MM */
	bool mirror;			/* frame x right = decreasing angle */
	uint32_t max_slits;		/* capacity: slits one scan may add */
	bool portable_kernel;		/* tests/benchmarks: skip the SIMD kernel */
};

/* Nominal radius of a head's surface about the rotation axis (mm). */
#define STITCH_SUBJECT_RADIUS_MM  90.0

/* What stitch_finish found, for the daemon's log and its accept decision. */
struct stitch_stats {
	uint32_t frames_captured;	/* slits added */
	uint32_t frames_dropped;	/* missing V4L2 sequence numbers */
	uint32_t slits_unplaced;	/* outside the timeline, not used */
	uint32_t samples_used;		/* slit columns placed on the grid */
	uint32_t columns_clamped;	/* 180 deg: output columns outside the samples */
	double max_gap_deg;		/* widest angular gap between used samples */
	double covered_deg;		/* angular travel the used samples span */
	double deg_per_slit_column;	/* from the optics (see above) */
	const char *kernel;		/* resampling kernel used: "ssse3", "neon", "portable" */
	double simd_share;		/* share of output bytes the SIMD kernel made */
};

struct stitch;

/* Validates cfg (errbuf names the bad field) and preallocates room for
 * cfg->max_slits slits (rows x max_slits x slit_width RGB). Returns NULL with
 * errno EINVAL (bad config, eb says which field) or ENOMEM. */
struct stitch *stitch_new(const struct stitch_config *cfg, struct errbuf *eb);
/* Frees everything; accepts NULL. */
void stitch_free(struct stitch *st);
/* Forgets the slits added so far (next scan, same configuration). */
void stitch_reset(struct stitch *st);

/* Capture thread. Copies one slit: `rows` rows of slit_width RGB24 pixels,
 * row r starting at pixels + r * stride (so a frame can be passed directly:
 * frame + slit_x * 3 with stride = bytesperline). t_ns is the exposure
 * midpoint (CLOCK_MONOTONIC), sequence the V4L2 buffer sequence number.
 * Returns 0, -ENOSPC when max_slits are stored (the slit is not kept),
 * -EINVAL if pixels is NULL or stride < slit_width * 3. Does not log. */
int stitch_add_slit(struct stitch *st, const uint8_t *pixels, size_t stride,
		    int64_t t_ns, uint32_t sequence);
/* Slits added since the last reset. */
size_t stitch_count(const struct stitch *st);

/* Resamples the slits into *out (RGB, columns x rows). *out must be empty
 * (zeroed) or an image from image_alloc: it is reused if its size matches,
 * otherwise freed and reallocated; the caller owns it (image_free). Fills,
 * in *meta (may be NULL), columns, rows, columns_per_rev, deg_per_column,
 * start_deg, range_deg, frames_captured, frames_dropped, and the uncalibrated
 * row heights (mm_per_row = radius * pitch / focal, the scale on the axis;
 * row0_height_mm = height_mm + rows / 2 * mm_per_row) which calibration may
 * replace; other fields are left alone. *stats (may be NULL) gets
 * the figures above. Returns 0; -ENODATA if fewer than 2 slits could be
 * placed on the timeline; -ENOMEM. errbuf says why. */
int stitch_finish(struct stitch *st, const struct timeline *tl, struct image *out,
		  struct scan_meta *meta, struct stitch_stats *stats, struct errbuf *eb);

#endif
