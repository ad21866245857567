/* fit_place.h - the first fit stage: placement and scale of the model from marked points.
 *
 * The method's model scaling, made automatic: the model is turned about the
 * station's axis (yaw), moved (axis position and height) and scaled about
 * the centroid of its marked vertices, so that every marked vertex lies as close as possible to
 * the ray of its mark (host/geom/project.h, project_ray): the distance in
 * millimetres as reprojection errors (pixels converted to mm at the face,
 * FIT_FACE_RADIUS_MM from the axis), minimised by Gauss-Newton with a Huber loss (iteratively
 * reweighted), so that a few bad marks pull less. The scales are bounded to
 * [FIT_PLACE_SCALE_MIN, FIT_PLACE_SCALE_MAX] and weakly held at 1.
 *
 * One scale, not separate width, height and depth scales: a slit scan sees
 * angles, so a scale of width and depth about the axis changes no column and
 * rows only through the camera's perspective (4 % of width and depth moved
 * the reprojection by less than 0.25 px on the built-in head); the rows
 * measure height in millimetres and so fix the one scale. Fitted separately
 * (held together by priors), the three scales doubled the 3D landmark error
 * of the built-in head on the ICT truth subjects of make bench-fit (median
 * 8.5 -> 4.3 mm with one scale). Width and depth follow the subject in the
 * shape stage instead (host/fit/fit_shape.h: head, face and jaw width, head
 * depth), where the landmarks' own layout tells them.
 *
 * A plain photo has no station geometry: its camera (DLT) is fitted instead
 * and the scale stays 1 (a single photo cannot separate scale from depth).
 *
 * Pure functions; thread-safe.
 */
#ifndef HOST_FIT_PLACE_H
#define HOST_FIT_PLACE_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/geom/project.h"

#define FIT_PLACE_MIN        4	/* marks the placement needs */
#define FIT_PLACE_SCALE_MIN  0.7
#define FIT_PLACE_SCALE_MAX  1.4
#define FIT_HUBER_MM         3.0	/* default Huber threshold */
#define FIT_FACE_RADIUS_MM   90.0	/* where pixel errors are converted to mm */

/* Distances (mm) of the marked vertices to their rays. */
struct fit_ray_stats {
	uint32_t n;
	double median_mm, max_mm, rms_mm;
	uint32_t worst;			/* index of the largest */
	uint32_t nsuspect;		/* farther than 3 Huber thresholds */
};

struct fit_place_result {
	double scale[3];		/* width, height, depth factors (one scale: equal) */
	double centre[3];		/* model point they act about */
	double yaw_deg, axis_x, axis_z, height0_mm;
	int iterations;
	struct fit_ray_stats before, after;
};

/* Fits placement and scale. p: a cylinder from project_cylinder_init (its
 * pose is overwritten with the fit); pos: model positions (model units);
 * verts/px: n marked vertices and their texture pixels. huber_mm <= 0 takes
 * FIT_HUBER_MM. Returns 0, -EINVAL (fewer than FIT_PLACE_MIN marks, a
 * non-finite number, a projection that is not a cylinder), -EDOM (the marks
 * do not determine the fit: all on one spot or one vertical line). On error
 * p and r are unchanged. */
int fit_place(struct project *p, const float *pos, const uint32_t *verts, const double *px,
	      uint32_t n, double huber_mm, struct fit_place_result *r, struct errbuf *eb);

/* Applies r's scale to positions in place (nverts points). */
void fit_place_apply_scale(const struct fit_place_result *r, float *pos, uint32_t nverts);

/* The distances of the n marked vertices (positions pos) to their rays
 * under projection p. huber_mm as above (only for nsuspect). Returns 0 or
 * -EDOM (a pixel has no ray). */
int fit_ray_distances(const struct project *p, const float *pos, const uint32_t *verts,
		      const double *px, uint32_t n, double huber_mm, struct fit_ray_stats *st,
		      double *dist_mm);

/* Millimetres at the face per texture pixel in x (k[0]) and y (k[1]). */
void fit_px_to_mm(const struct project *p, double k[2]);

/* The point of the ray (origin o, unit direction d) nearest to q. */
void fit_ray_closest(const double o[3], const double d[3], const double q[3], double out[3]);

#endif
