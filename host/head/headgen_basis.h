/* headgen_basis.h - how the built-in head's landmarks move with each headgen proportion (generated at build time).
 *
 * headgen_basis_rest: the default head's 68 landmarks (cm); headgen_basis_d:
 * their displacement per centimetre of each proportion of
 * headgen_param_table, a central difference of regenerated heads
 * (host/head/gen/headgen_basis_gen.c writes $(BUILDDIR)/gen/headgen_basis.c).
 * The shape stage (host/fit/fit_shape.h) fits these proportions.
 */
#ifndef HOST_HEADGEN_BASIS_H
#define HOST_HEADGEN_BASIS_H

#include "host/head/annot.h"
#include "host/head/headgen.h"

extern const float headgen_basis_rest[ANNOT_LANDMARKS][3];
extern const float headgen_basis_d[HEADGEN_NPARAMS][ANNOT_LANDMARKS][3];

#endif
