/* delaunay.h - 2D Delaunay triangulation of a small point set (feature points).
 *
 * Incremental Bowyer-Watson insertion with ghost triangles (no super-triangle)
 * and the exact predicates of host/geom/predicates.h, so duplicates, collinear and
 * cocircular inputs are handled exactly. Exact duplicates are merged: each
 * input point has a representative (the first of its duplicates), reported in
 * rep[]. Cocircular sets have several valid triangulations; one of them is
 * returned, deterministically for a given input order.
 *
 * Cost O(n^2) worst case for n points (meant for tens to a few thousand
 * points). Not thread-safe on the same struct; separate structs are
 * independent.
 */
#ifndef HOST_DELAUNAY_H
#define HOST_DELAUNAY_H

#include <stdint.h>

#include "common/errbuf.h"

#define DELAUNAY_MAX_POINTS  (1u << 20)

struct delaunay {
	uint32_t npoints;	/* number of input points */
	uint32_t ntris;
	uint32_t *tris;		/* 3 * ntris input indices, counter-clockwise
				 * (x right, y up); only representatives appear */
	uint32_t *rep;		/* npoints: representative of each input point
				 * (rep[i] == i unless i duplicates an earlier one) */
	uint32_t nmerged;	/* inputs that were merged into an earlier one */
	uint32_t nhull;
	uint32_t *hull;		/* nhull input indices: the convex hull boundary,
				 * counter-clockwise, collinear boundary points
				 * included; hull edge k is hull[k] -> hull[k+1] */
};

/* Triangulates n points xy[2*i], xy[2*i+1] into d (overwritten; free with
 * delaunay_free). Returns 0; -EINVAL (eb says why) for n < 3, n too large,
 * a non-finite coordinate, or fewer than 3 distinct points; -EDOM when all
 * distinct points are collinear (no triangle exists); -ENOMEM. On error d is
 * left empty (safe to free). */
int delaunay_build(struct delaunay *d, const double *xy, uint32_t n,
		   struct errbuf *eb);

/* Frees the arrays and zeroes d; accepts NULL and empty structs. */
void delaunay_free(struct delaunay *d);

#endif
