/* project.h - base mappings from model space to texture pixels.
 *
 * Pixel coordinates used throughout the host: x to the right, y down, pixel
 * (i, j) covers [i, i+1) x [j, j+1) so its centre is (i + 0.5, j + 0.5); the
 * image spans [0, width] x [0, height]. Normalised uv: u = x / width,
 * v = 1 - y / height (v up, as host/mesh/mesh.h).
 *
 * Cylinder (a 360 or 180 degree scan, common/scanmeta.h conventions): the
 * model stands with its vertical (+Y) axis on the rotation axis, front (+Z) at
 * angle 0, angle counter-clockwise seen from above, so a model point (x, y, z)
 * relative to the axis has angle atan2(x, z) (+X, the subject's left, is
 * +90 deg). Column x = (angle - start_deg) / deg_per_column (centre of column c
 * at c + 0.5), row y = (row0_height_mm - height_mm) / mm_per_row. For a 360
 * degree scan the angle is taken in [-180, 180) around the front, so x is
 * "unwrapped": continuous across the face wherever the image's own cut is,
 * and may lie outside [0, width); project_wrap_x() folds it into the image.
 * The model-to-cylinder alignment is: axis position (axis_x, axis_z, model
 * units), yaw (added to the model angle), vertical scale and the height in mm
 * of model y = 0; height_mm = height0_mm + height_scale * y * unit_mm.
 *
 * The station's camera (cam_radius_mm > 0, from the scan metadata's
 * camera.radius_mm and camera.height_mm): each column is seen by a camera
 * whose optical centre is cam_radius_mm from the axis at cam_height_mm,
 * turned to the column's angle and looking at the axis; a row's height is
 * where its ray meets the axis (scanmeta.h). A point at radius r (mm) from
 * the axis and height h therefore appears at the row of the axis height
 * cam_height + (h - cam_height) * R / (R - r): perspective in height, while
 * the column is the point's angle. cam_radius_mm = 0 is the orthographic
 * limit (R -> infinity), the plain metric cylinder. Points closer than
 * PROJECT_NEAR_FRAC * R to the camera are clamped there.
 *
 * Perspective (an ordinary photo): a 3x4 camera matrix P fitted to >= 6
 * correspondences by normalised DLT (least squares), pixel = P * (x,y,z,1)
 * dehomogenised. Pure functions on a filled struct; thread-safe.
 */
#ifndef HOST_PROJECT_H
#define HOST_PROJECT_H

#include <stdint.h>

#include "common/errbuf.h"
#include "common/scanmeta.h"

enum project_kind { PROJECT_CYLINDER = 0, PROJECT_PERSPECTIVE };

#define PROJECT_MIN_ALIGN  3	/* correspondences for the cylinder alignment */
#define PROJECT_MIN_DLT    6	/* correspondences for the perspective fit */
#define PROJECT_NEAR_FRAC  0.9	/* nearest a point may come to the station camera, of R */

struct project {
	enum project_kind kind;
	uint32_t width, height;		/* texture size in pixels */
	int wraps;			/* 1: 360 degree cylinder, x wraps */
	/* cylinder */
	double start_deg, deg_per_column;
	double row0_height_mm, mm_per_row;
	double unit_mm;			/* mm per model unit (> 0) */
	double axis_x, axis_z;		/* rotation axis in model units */
	double yaw_deg;
	double height_scale;
	double height0_mm;		/* height of model y = 0 */
	double xc;			/* unwrapped x of the front (angle 0) */
	double cam_radius_mm;		/* station camera radius; 0: orthographic */
	double cam_height_mm;		/* station camera optical centre height */
	/* perspective */
	double P[12];			/* row-major 3x4 */
};

/* A cylinder from validated scan metadata. unit_mm <= 0 means unknown and is
 * taken as 1 (the model is in mm). The alignment starts as: axis at the
 * model's x = z = 0, yaw 0, scale 1, and model y = 0 at the camera's optical
 * height (meta->camera.height_mm, or mid-image if 0). With both
 * camera.radius_mm and camera.height_mm > 0 the station camera's perspective
 * in height is used (cam_radius_mm), else the orthographic cylinder. Returns
 * 0 or -EINVAL (eb says which field is unusable). */
int project_cylinder_init(struct project *p, const struct scan_meta *meta,
			  double unit_mm, struct errbuf *eb);

/* Fits yaw, height_scale and height0_mm of a cylinder to n correspondences:
 * model positions pos[3*verts[i]] and their texture pixels px[2*i] (x in
 * [0, width), y). Linear least squares; the axis stays. Returns 0, -EINVAL
 * for n < PROJECT_MIN_ALIGN or non-finite input, -EDOM if the points do not
 * determine the fit (all at one height). */
int project_cylinder_align(struct project *p, const float *pos,
			   const uint32_t *verts, const double *px, uint32_t n,
			   struct errbuf *eb);

/* Fits a perspective camera for a width x height photo. Same inputs as
 * project_cylinder_align. Returns 0, -EINVAL (n < PROJECT_MIN_DLT, bad
 * numbers), -EDOM (degenerate: e.g. coplanar or collinear model points). */
int project_perspective_fit(struct project *p, uint32_t width, uint32_t height,
			    const float *pos, const uint32_t *verts,
			    const double *px, uint32_t n, struct errbuf *eb);

/* Base mapping of one model point to (unwrapped) pixel coordinates. */
void project_point(const struct project *p, const float pos[3], double px[2]);

/* The same in double precision (for the fits' derivatives); agrees with
 * project_point to float rounding. */
void project_point_d(const struct project *p, const double pos[3], double px[2]);

/* Same for n points (pos 3*n floats, px 2*n doubles). */
void project_points(const struct project *p, const float *pos, uint32_t n,
		    double *px);

/* The atan2 of the cylinder projection: branch-free polynomial, max error
 * 1.04e-9 rad against atan2 (checked by tests/unit/test_project.c); same
 * conventions as atan2 (signed zeros, quadrants, atan2(0, 0) = 0). */
double project_atan2(double y, double x);

/* Folds an unwrapped x into [0, width) for a wrapping cylinder; identity
 * otherwise. */
double project_wrap_x(const struct project *p, double x);

/* Moves a texture x (in [0, width)) by whole turns to the unwrapped copy
 * nearest to ref; identity when the projection does not wrap. */
double project_unwrap_near(const struct project *p, double x, double ref);

/* The model-space ray seen at pixel px: origin and unit direction. For the
 * station camera the ray from the column's camera centre through the axis
 * point of the row's height (pointing inward); for the orthographic cylinder
 * a horizontal ray from the axis outward at that height; for a photo the
 * camera's ray. Every point on it projects back to px. Used to back-project
 * texture points. Returns 0 or -EDOM (no ray: singular camera). */
int project_ray(const struct project *p, const double px[2], double origin[3],
		double dir[3]);

/* Pixel to normalised uv (u = x / width, v = 1 - y / height). */
void project_px_to_uv(const struct project *p, const double px[2], float uv[2]);

#endif
