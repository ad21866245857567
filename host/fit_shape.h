/* fit_shape.h - the second fit stage: the head's shape space, fitted to the marks.
 *
 * The default head is parametric (host/headgen.h), but regenerating it
 * changes its topology (and so the vertex ids that marks refer to), so the
 * shape space is expressed on the loaded mesh itself: each mode is a smooth
 * displacement field, built from the model's own landmarks, that changes one
 * named proportion of headgen.h by one model unit (eye spacing, nose length,
 * nose width and projection, mouth width and height, lip height, brow and eye
 * height, chin height, projection and width, jaw and face width, face depth).
 * Every field has compact support around its feature or a smooth ramp, so the
 * whole head (crown, jaw, nose, ears) follows without folds. It works for any
 * model with the 68 landmarks (the ICT head too): a mode whose landmarks are
 * missing is left out.
 *
 * Fit: with the placement fixed, the mode coefficients minimise the marked
 * vertices' distances to their rays (linear least squares, Huber weights,
 * a weak prior that holds each proportion near the model's own), bounded to
 * +-FIT_SHAPE_BOUND_REL of each proportion (and, for the built-in head, to
 * headgen_params_check's adult ranges).
 *
 * One thread at a time per struct fit_shape.
 */
#ifndef HOST_FIT_SHAPE_H
#define HOST_FIT_SHAPE_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/annot.h"
#include "host/mesh.h"
#include "host/project.h"

#define FIT_SHAPE_MAX_MODES  20
#define FIT_SHAPE_BOUND_REL  0.30
#define FIT_SHAPE_NAME_MAX   24
#define FIT_SHAPE_MIN        6	/* marks the shape fit needs */

struct fit_shape_mode {
	char name[FIT_SHAPE_NAME_MAX];	/* headgen.h's name where there is one */
	double measure;			/* the proportion on the model (model units) */
	double lo, hi;			/* bounds of the coefficient (model units) */
	double sigma;			/* prior standard deviation (model units) */
};

struct fit_shape {
	uint32_t nverts, nmodes;
	struct fit_shape_mode mode[FIT_SHAPE_MAX_MODES];
	float *d;			/* nmodes * 3 * nverts displacements per unit */
};

/* Builds the modes for mesh m with annotations a (landmarks needed: the eye
 * corners and lids 36-47, nose 30/33, mouth 48-59, chin 8, jaw 1/4/12/15;
 * missing ones drop the modes that use them). Returns 0, -EINVAL (no eye
 * landmarks: nothing to build on), -ENOMEM. */
int fit_shape_build(struct fit_shape *fs, const struct mesh *m, const struct annotations *a,
		    struct errbuf *eb);
void fit_shape_free(struct fit_shape *fs);	/* accepts NULL */

/* Fits the coefficients coef[nmodes] (model units) of mesh positions pos
 * (the rest of the modes) to n marks under projection p (pose fixed).
 * Returns 0, -EINVAL (fewer than FIT_SHAPE_MIN marks), -EDOM (a pixel has no
 * ray). */
int fit_shape_solve(const struct fit_shape *fs, const struct project *p, const float *pos,
		    const uint32_t *verts, const double *px, uint32_t n, double huber_mm,
		    double *coef, struct errbuf *eb);

/* pos += sum_k coef[k] * mode k (nverts points). */
void fit_shape_apply(const struct fit_shape *fs, const double *coef, float *pos);

#endif
