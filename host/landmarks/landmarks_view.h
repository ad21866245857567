/* landmarks_view.h - the picture a face detector is shown: a crop of a photo,
 * or a virtual camera's perspective view of a 360-degree scan.
 *
 * A view maps each crop pixel (u, v) (x right, y down, the crop spanning
 * [0, n]^2) to a texture pixel; rendering samples the texture there and a
 * point found in the crop goes back to the texture through the same map, so
 * the way back is the exact inverse of the way in.
 *
 * Scan views: a virtual pinhole camera dist_mm from the rotation axis at
 * height_mm, turned to yaw_deg (0: the subject's front, the scan's angle 0),
 * looking horizontally at the axis, its crop side_mm wide at the proxy's
 * front. The scanned surface's depth is not in a texture, so the view is of
 * a proxy: a vertical elliptic cylinder on the axis, radius proxy_mm toward
 * the camera and proxy_side_mm across (a head is flatter across its face
 * than a circle). A proxy point at angle a, radius r and height z is where
 * the station's camera (scan metadata: camera.radius_mm R, camera.height_mm
 * H) saw it: column a, axis height H + (z - H) * R / (R - r)
 * (host/geom/project.h's model).
 */
#ifndef HOST_LANDMARKS_VIEW_H
#define HOST_LANDMARKS_VIEW_H

#include <stdbool.h>

#include "common/image.h"
#include "common/scanmeta.h"

enum landmarks_view_kind { LANDMARKS_VIEW_PHOTO, LANDMARKS_VIEW_SCAN };

struct landmarks_view {
	enum landmarks_view_kind kind;
	int n;				/* crop side, px */
	/* photo: axis-aligned square crop */
	double cx, cy, side;		/* centre and side, texture px */
	/* scan */
	const struct scan_meta *meta;
	double yaw_deg, height_mm, side_mm, dist_mm;
	double proxy_mm, proxy_side_mm;	/* proxy's front and side radii (0: = front) */
};

/* Texture pixel (x may be unwrapped for a 360-degree scan) seen at crop
 * pixel (u, v). False when the ray misses the proxy (scan views). */
bool landmarks_view_map(const struct landmarks_view *v, double u, double w, double out[2]);

/* Proxy point (angle deg, height mm, radius mm or r_mm NULL) seen at crop
 * pixel (u, v) (scan views). */
bool landmarks_view_proxy(const struct landmarks_view *v, double u, double w, double *angle_deg,
			  double *z_mm, double *r_mm);

/* Renders the view of img (1, 3 or 4 channels, 8-bit) into rgb (n * n * 3
 * floats in [0, 1], RGB, row-major), bilinear; outside the texture or the
 * proxy: black. */
void landmarks_view_render(const struct landmarks_view *v, const struct image *img, float *rgb);

/* Folds an unwrapped texture x into [0, width) for 360-degree scans. */
double landmarks_view_wrap_x(const struct landmarks_view *v, const struct image *img, double x);

#endif
