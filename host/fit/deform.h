/* deform.h - organ deformation: contour vertices onto the template curves,
 * the adjacent region following with a smooth compactly supported falloff.
 *
 * Built once from the rest mesh, the annotation loops and the rest (fitted)
 * parameters of each organ. Each contour vertex keeps its normalised
 * parameter s = t / L along its organ's axis (rest frame); after a parameter
 * change it moves to the curve point at s, so changing L grows or shrinks the
 * organ. Every other vertex within radius R = radius_rel * L of the organ's
 * contour (geodesic: shortest paths along the rest mesh's edges, so one lip
 * does not drag the other lip it touches) moves by the Shepard average of
 * the contour displacements with weights (1 - (r/R)^2)^2 / (r^2 + (0.01 R)^2),
 * times the falloff (1 - (r_min/R)^2)^2 of its nearest contour distance. The result is always
 * computed from the rest positions (no drift).
 *
 * No-flip bounds (checked by tests/unit/test_deform.c on sweeps): from the rest
 * parameters, each w_rel and h_rel changed by at most DEFORM_BOUND_REL, L
 * scaled within [DEFORM_BOUND_LMIN, DEFORM_BOUND_LMAX], with each gap between
 * vertically adjacent mouth curves (upper, middle1, middle2, lower: their w at
 * the middle) shrinking to no less than half its rest size (a closed mouth's
 * touching inner lines must move together) and the two upper halves differing
 * from each other by at most DEFORM_BOUND_HALVES more than at rest (Equation
 * 2's partial curves meet at the middle only when their w and h agree, so a
 * larger difference puts a step into the lip outline), gives no triangle
 * normal flip against the rest mesh for the default radius. Measured limit:
 * on the ICT-FaceKit head the inner lip lines (middle curves) run along the
 * fold into the mouth cavity and a change of 0.1 L there folds 2-4 small
 * triangles (reported by the test); the outer curves and L keep the bounds.
 * One thread at a time per struct deform.
 */
#ifndef HOST_DEFORM_H
#define HOST_DEFORM_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"
#include "host/fit/template.h"

#define DEFORM_BOUND_REL   0.10
#define DEFORM_BOUND_LMIN  0.90
#define DEFORM_BOUND_LMAX  1.10
#define DEFORM_BOUND_HALVES 0.03
#define DEFORM_RADIUS_REL  1.5		/* default R / L */

struct deform;

/* rest: the undeformed mesh (positions copied); organs: rest parameters of
 * norgans organs (their frames define s); radius_rel <= 0 takes the default.
 * Contour vertex ids must be in range. Returns NULL and sets errno (EINVAL,
 * ENOMEM), eb says why. */
struct deform *deform_new(const struct mesh *rest, const struct annotations *a,
			  const struct template_organ_params *organs,
			  uint32_t norgans, double radius_rel,
			  struct errbuf *eb);
void deform_free(struct deform *d);	/* accepts NULL */

/* Computes positions for the current parameters of organ index k (same order
 * as given to deform_new) into out->pos (out has the rest mesh's vertex
 * count). Only vertices of that organ's region are written (others are left as
 * they are). *moved / *nmoved (if not NULL) receive the region's vertex ids
 * (owned by d, valid until the next call). Returns 0 or -EINVAL (organ index,
 * mismatched curve layout, non-finite parameters). */
int deform_apply(struct deform *d, uint32_t k,
		 const struct template_organ_params *params, struct mesh *out,
		 const uint32_t **moved, uint32_t *nmoved, struct errbuf *eb);

/* How far contour vertices go onto the curves: 1 (the default, METHOD.md:
 * each contour vertex gets the curve point at its s) or 0 (each keeps its
 * rest offset from the rest curve and follows only the parameter change, so
 * the rest parameters reproduce the rest mesh), or in between. With 1, a
 * contour that deviates from its fitted curve is pulled onto it at the first
 * apply; on a real mesh (the ICT head's derived mouth loops) that pull alone
 * can fold triangles next to the contour, so the no-flip bounds above are
 * stated for snap 0 on real meshes (tests/unit/test_deform.c measures both).
 * Returns 0 or -EINVAL for snap outside [0, 1]. */
int deform_set_snap(struct deform *d, double snap);

/* Number of vertices in organ k's region (contour included). */
uint32_t deform_region_size(const struct deform *d, uint32_t k);

#endif
