/* fit_shape.h - the second fit stage: the head's shape space, fitted to the marks.
 *
 * The built-in head is parametric (host/head/headgen.h): its 18 proportions (head
 * height, width, depth, face, jaw and chin width, eye spacing, ...). How its
 * 68 landmarks move per centimetre of each is taken from the generator
 * itself at build time (host/head/headgen_basis.h), since regenerating the head
 * at fit time would change its topology and so the vertex ids that marks
 * refer to. Each mode is that landmark motion extended over the whole mesh
 * by the smoothest (biharmonic) field through it (host/fit/freeform.h), so the
 * jaw, the nose, the crown near the face and the ears follow. The same modes
 * serve any model with the 68 landmarks (the ICT head too): scaled by its eye
 * spacing against the built-in head's, a proportion's mode is expressed in
 * the model's units.
 *
 * Fit: with the placement fixed, the mode coefficients minimise the marks'
 * reprojection errors (Gauss-Newton, Huber weights), with a prior of
 * FIT_SHAPE_SIGMA_REL of each proportion, bounded to headgen_params_check's
 * adult ranges.
 *
 * One thread at a time per struct fit_shape.
 */
#ifndef HOST_FIT_SHAPE_H
#define HOST_FIT_SHAPE_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"
#include "host/geom/project.h"

#define FIT_SHAPE_MAX_MODES  20
#define FIT_SHAPE_SIGMA_REL  0.07	/* prior standard deviation of a proportion */
#define FIT_SHAPE_NAME_MAX   24
#define FIT_SHAPE_MIN        6	/* marks the shape fit needs */

struct fit_shape_mode {
	char name[FIT_SHAPE_NAME_MAX];	/* headgen.h's name */
	double measure;			/* the proportion at rest (model units) */
	double lo, hi;			/* bounds of the coefficient (model units) */
	double sigma;			/* prior standard deviation (model units) */
};

struct fit_shape {
	uint32_t nverts, nmodes;
	struct fit_shape_mode mode[FIT_SHAPE_MAX_MODES];
	float *d;			/* nmodes * 3 * nverts displacements per unit */
};

/* Builds the modes for mesh m with annotations a (the eye landmarks 36-47
 * and at least FIT_SHAPE_MIN landmarks needed; the modes move the known
 * ones). Factors a deformation of m: build once per model. Returns 0,
 * -EINVAL (landmarks missing), -EDOM, -ENOMEM. */
int fit_shape_build(struct fit_shape *fs, const struct mesh *m, const struct annotations *a,
		    struct errbuf *eb);
void fit_shape_free(struct fit_shape *fs);	/* accepts NULL */

/* Fits the coefficients coef[nmodes] (model units) of mesh positions pos
 * to n marks under projection p (pose fixed). applied[nmodes] (NULL: none)
 * are the coefficients pos already has (a previous round): the prior and
 * the bounds hold for applied + coef, and coef is the increment.
 * Returns 0, -EINVAL (fewer than FIT_SHAPE_MIN marks), -EDOM (a pixel has no
 * ray). */
int fit_shape_solve(const struct fit_shape *fs, const struct project *p, const float *pos,
		    const uint32_t *verts, const double *px, uint32_t n, double huber_mm,
		    const double *applied, double *coef, struct errbuf *eb);

/* pos += sum_k coef[k] * mode k (nverts points). */
void fit_shape_apply(const struct fit_shape *fs, const double *coef, float *pos);

#endif
