/* template.h - deformable 3D curve templates of the organs (Equation 2).
 *
 * In an organ's local frame (origin c midway between the two corners, x along
 * the corner-to-corner axis, z out of the face, y = z cross x, up in the face
 * plane) a curve is, for t in [-L, L]:
 *     x = t,  y = w (1 - (t/L)^2),  z = h (1 - (t/L)^2)
 * L is the HALF-width (half the corner-to-corner distance), so every curve
 * passes through both corners (METHOD.md: the thesis calls L the width, but
 * then the curve would miss the corners). We store w and h relative to L
 * (w_rel = w / L, h_rel = h / L) so that changing L scales an organ without
 * changing its shape, and use the normalised parameter s = t / L in [-1, 1].
 *
 * Mouth open: upper1 (s in [-1, 0], the subject's right half of the upper
 * outline), upper2 (s in [0, 1]), middle1, middle2, lower (s in [-1, 1]).
 * Mouth closed: upper1, upper2, middle (middle1 only), lower. Eye: upper and
 * lower lid. Partial curves are Equation 2 restricted to their half, each
 * with its own w and h.
 *
 * Default parameters live in host/data/templates/{mouth_open,mouth_closed,
 * eye}.json (format: see host/data/templates/README.md). Pure functions;
 * thread-safe.
 */
#ifndef HOST_TEMPLATE_H
#define HOST_TEMPLATE_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"

#define TEMPLATE_MAX_CURVES 5
/* Documented editing bounds (see host/fit/deform.h for the no-flip guarantee). */
#define TEMPLATE_REL_MAX    1.0		/* |w_rel|, |h_rel| <= this */

enum template_organ {
	TEMPLATE_MOUTH = 0,
	TEMPLATE_EYE_RIGHT,	/* subject's right eye (-X side) */
	TEMPLATE_EYE_LEFT,
	TEMPLATE_ORGANS
};

struct template_frame {
	double c[3];		/* centre (model units) */
	double x[3], y[3], z[3];	/* orthonormal axes */
	double L;		/* half-width, model units, > 0 */
};

struct template_curve {
	enum annot_curve id;	/* which annotation loop it follows */
	double s0, s1;		/* span of s: [-1,0], [0,1] or [-1,1] */
	double w_rel, h_rel;	/* w / L, h / L */
};

struct template_organ_params {
	enum template_organ organ;
	int closed;		/* mouth only: middle curves merged */
	struct template_frame frame;
	uint32_t ncurves;
	struct template_curve curves[TEMPLATE_MAX_CURVES];
};

const char *template_organ_name(enum template_organ o);	/* "mouth", ... */

/* Fills the curve list for an organ (ids, spans, zero w/h); frame zeroed. */
void template_init(struct template_organ_params *tp, enum template_organ o,
		   int closed);

/* Builds the frame from the two corners a (the -x end) and b and a face
 * normal hint (e.g. 0,0,1; orthogonalised against the axis). Returns 0 or
 * -EINVAL (corners coincide, non-finite, hint parallel to the axis). */
int template_frame_from_corners(struct template_frame *f, const double a[3],
				const double b[3], const double normal_hint[3],
				struct errbuf *eb);

/* Point of curve k at normalised parameter s (clamped to the curve's span),
 * in model coordinates. */
void template_eval(const struct template_organ_params *tp, uint32_t k,
		   double s, double out[3]);

/* Model point -> local frame coordinates (t, y, z), model units. */
void template_to_local(const struct template_frame *f, const double p[3],
		       double local[3]);

/* Least squares fit of one curve's w_rel and h_rel to n >= 1 model points
 * (3 doubles each) in frame f: minimises the squared distance, per point, of
 * (y, z) to the curve at the point's own t. Points at the corners carry no
 * information; at least one interior point is needed. Returns 0, -EINVAL
 * (n == 0, non-finite), -EDOM (all points at the corners). */
int template_fit_curve(const struct template_frame *f, const double *pts,
		       uint32_t n, double *w_rel, double *h_rel,
		       struct errbuf *eb);

/* Fits a whole organ from the mesh and its annotation loops: the corners are
 * the first and last vertices of the organ's first curve (mouth: upper1's
 * first and upper2's last; eye: upper lid's ends), the normal hint +Z, then
 * every curve. Loops must be non-empty. Returns 0 or negative errno. */
int template_fit_organ(struct template_organ_params *tp, const struct mesh *m,
		       const struct annotations *a, struct errbuf *eb);

/* Fit from 2D texture points: each point's model-space ray (from
 * host/geom/project.h project_ray) is intersected with the plane through the frame
 * centre spanned by frame x and y, and w_rel is fitted to those points; h_rel
 * is kept (depth is not observable in one image). Rays parallel to the plane
 * are rejected with -EDOM. origins/dirs: 3 doubles per point. */
int template_fit_curve_rays(const struct template_frame *f,
			    const double *origins, const double *dirs,
			    uint32_t n, double *w_rel, struct errbuf *eb);

/* Parses a parameter file: {"organ": "mouth"|"eye", "closed": bool,
 * "curves": [{"curve": "mouth_upper1", "w_rel": .., "h_rel": ..}, ...]}.
 * For "eye", pass the wanted organ (right/left) in o; curve names
 * "upper"/"lower" are mapped to that eye. Frame is left zero (fit it, or use
 * the defaults with template_frame_from_corners). Validates names, counts,
 * finite numbers and |value| <= TEMPLATE_REL_MAX. Returns 0 or -EINVAL with
 * the file/field in eb. */
int template_parse_json(const char *json, size_t len, enum template_organ o,
			struct template_organ_params *tp, const char *name,
			struct errbuf *eb);
int template_load(const char *path, enum template_organ o,
		  struct template_organ_params *tp, struct errbuf *eb);

/* Checks one user override of a template parameter (session_set_tparam,
 * --param, session JSON) before it is kept: target is a curve
 * (annot_curve_name: "mouth_upper1" .. "eye_left_lower") with name "w_rel"
 * or "h_rel", value in [-TEMPLATE_REL_MAX, TEMPLATE_REL_MAX], or an organ
 * (template_organ_name: "mouth", "eye_right", "eye_left") with name
 * "l_scale" (half-width factor), value in [DEFORM_BOUND_LMIN,
 * DEFORM_BOUND_LMAX] of host/fit/deform.h. With the loaded annotations a (NULL
 * before a model is loaded) the curve or organ must also be one of the
 * model's templates: its loop present, and no mouth_middle2 on a closed
 * mouth. Returns 0 or -EINVAL: no such curve, organ or parameter (eb
 * lists what exists), or a value out of range or not finite (eb names
 * target.name and the allowed range). */
int template_param_check(const char *target, const char *name, double value,
			 const struct annotations *a, struct errbuf *eb);

/* Serialises to a malloc'd JSON string (caller frees), frame included. */
int template_to_json(const struct template_organ_params *tp, char **out);

#endif
