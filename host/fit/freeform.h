/* freeform.h - the third fit stage: free-form deformation of the whole mesh to the marks.
 *
 * Every marked vertex is pulled to a target (for the fit: the point of its
 * mark's ray nearest to where the vertex is, so the depth the image cannot
 * tell comes from the current surface), and the rest of the mesh follows
 * with the smoothest displacement field: d minimises
 *     d^T L M^-1 L d  +  eps d^T M d  +  sum_marks w |d_i - g_i|^2
 * (L: cotangent Laplacian with weights clamped at 0, M: lumped vertex
 * areas), a biharmonic field of the *displacement*, so the model's own
 * details (lips, lids, nostrils) ride along unchanged where the field is
 * smooth, which the method's organs need; as-rigid-as-possible would be
 * iterative (too slow for the GUI's frame) and a plain Laplacian makes
 * spikes at point constraints. eps sets how far a pull reaches
 * (FREEFORM_REACH_MM): parts far from every mark (the back of the head,
 * separate parts such as eyeballs or teeth without marks) stay. The matrix
 * is built and factored once per mesh and set of marked vertices (SuiteSparse
 * CHOLMOD, supernodal Cholesky); each new set of targets is a
 * back-substitution. Displacement is bounded (FREEFORM_MAX_MM) and no
 * triangle may flip against the base mesh (needles excepted, whose normal
 * turns over under any shear: FREEFORM_SLIVER): where the field folds the
 * mesh (a crease pulled across itself, say) it is damped smoothly to zero
 * around the fold, over a radius that grows for a few rounds; what still
 * folds, or exceeds the bound, scales the whole field back until it holds.
 * The report says which happened, so the marks not reached are known.
 *
 * One thread at a time per struct freeform.
 */
#ifndef HOST_FREEFORM_H
#define HOST_FREEFORM_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/mesh/mesh.h"

#define FREEFORM_REACH_MM  60.0	/* decay length of a pull */
#define FREEFORM_PIN       1e4	/* mark weight against the smoothness */
#define FREEFORM_MAX_MM    40.0	/* largest displacement allowed */
#define FREEFORM_DAMP_MM   8.0	/* the field is damped this near a fold (x round) */
#define FREEFORM_DAMP_ROUNDS 4
#define FREEFORM_SLIVER    0.05	/* altitude / longest edge of a needle */

struct freeform;

struct freeform_report {
	uint32_t nmarks;
	double max_disp_mm, mean_disp_mm;	/* over all vertices */
	double max_mark_err_mm;		/* marked vertex to target after the solve */
	double scale;			/* 1, or < 1 when the field was scaled back */
	uint32_t flipped;		/* triangles that flipped at full weights */
	uint32_t ndamped;		/* damping rounds it took to unfold */
	uint32_t nexamined, ndown;	/* freeform_solve_robust: marks examined, held back */
};

/* Builds the operator for mesh rest (positions copied; unit_mm used for the
 * reach). NULL + errno (EINVAL: empty mesh, ENOMEM), words in eb. */
struct freeform *freeform_new(const struct mesh *rest, struct errbuf *eb);
void freeform_free(struct freeform *f);	/* accepts NULL */

/* Sets the marked vertices (n, ids < nverts, duplicates merged) and factors.
 * Does nothing when the set is the one already factored. Returns 0, -EINVAL,
 * -EDOM (the factorisation failed), -ENOMEM. */
int freeform_set_marks(struct freeform *f, const uint32_t *verts, uint32_t n,
		       struct errbuf *eb);

/* Solves for targets tgt (3 * n model-space points, in the order of the
 * verts given to freeform_set_marks) from base positions base (3 * nverts:
 * the mesh to deform, same topology as rest) into out (3 * nverts; may be
 * base). Returns 0, -EINVAL (no marks set), -EDOM. */
int freeform_solve(struct freeform *f, const float *base, const double *tgt, float *out,
		   struct freeform_report *r, struct errbuf *eb);

/* freeform_solve with a robust weight per mark. Every mark is first pulled
 * all the way; only if that folds the mesh or exceeds the bound, a mark
 * whose pull exceeds c (model units) is compared with where the field of all the other marks
 * puts its vertex (a leave-one-out prediction, from the same factor); one
 * farther than c from it is pulled only c beyond the prediction, towards its
 * target (a Huber weight, omega = c / distance). dir (NULL, or a unit
 * vector per given mark: its ray's direction) makes the distance the one
 * across the ray, the depth along it being what no mark tells; the target
 * then keeps the prediction's depth. Marks that agree with their
 * neighbours, however far they pull, land on their targets; a lone bad mark
 * cannot drag the mesh into a fold. omega (NULL or the given marks' count)
 * receives each mark's weight (1: pulled all the way). Returns as
 * freeform_solve. */
int freeform_solve_robust(struct freeform *f, const float *base, const double *tgt,
			  const double *dir, double c, float *out, struct freeform_report *r,
			  double *omega, struct errbuf *eb);

/* The plain linear solve: no fold or bound checks, weights as they are
 * (for building displacement modes, which are scaled down before use). */
int freeform_solve_linear(struct freeform *f, const float *base, const double *tgt, float *out,
			  struct errbuf *eb);

#endif
