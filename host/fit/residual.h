/* residual.h - the feedback figure: how far, in texture pixels, each model
 * feature vertex lands by the base mapping from its marked texture point.
 *
 * Per correspondence the distance |project(vertex) - texture point| (the x
 * difference taken the short way round for a wrapping cylinder); RMS per
 * organ (by Multi-PIE landmark id: jaw 0-16, brows 17-26, nose 27-35, right
 * eye 36-41, left eye 42-47, mouth 48-67; others "other") and overall.
 * Compute before and after a template fit to compare. Pure; thread-safe.
 */
#ifndef HOST_RESIDUAL_H
#define HOST_RESIDUAL_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/mesh/mesh.h"
#include "host/geom/project.h"
#include "host/fit/texmap.h"

enum residual_group {
	RESIDUAL_JAW = 0, RESIDUAL_BROWS, RESIDUAL_NOSE, RESIDUAL_EYE_RIGHT,
	RESIDUAL_EYE_LEFT, RESIDUAL_MOUTH, RESIDUAL_OTHER, RESIDUAL_GROUPS
};

struct residual_report {
	uint32_t n;
	double *px;			/* n residuals in pixels, owned */
	double rms[RESIDUAL_GROUPS];	/* 0 where count is 0 */
	uint32_t count[RESIDUAL_GROUPS];
	double rms_all, max_all;
};

const char *residual_group_name(enum residual_group g);	/* "mouth", ... */
enum residual_group residual_group_of(uint32_t landmark);

/* Fills r (overwritten; free with residual_free). Returns 0, -EINVAL (n == 0,
 * vertex out of range, non-finite), -ENOMEM. */
int residual_compute(const struct project *p, const struct mesh *m,
		     const struct texmap_feature *f, uint32_t n,
		     struct residual_report *r, struct errbuf *eb);
void residual_free(struct residual_report *r);	/* accepts NULL */

#endif
