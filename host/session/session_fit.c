/* session_fit.c - fitting a session stage by stage: placement and scale, shape space, free-form deformation, templates, then the texture mapping from the improved model's own projection. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"
#include "host/fit/deform.h"
#include "host/fit/fit_place.h"
#include "host/fit/fit_shape.h"
#include "host/fit/freeform.h"
#include "host/geom/project.h"
#include "host/fit/residual.h"
#include "host/session/session.h"
#include "host/fit/template.h"
#include "host/fit/texmap.h"

/* What outlives one fit: the factored free-form deformation of the model,
 * and the placed and shaped mesh with its projection, so that a moved mark
 * is a back-substitution (session_remap). */
struct session_fitcache {
	const float *model_pos;		/* identity of the model it was built for */
	uint32_t nverts;
	struct freeform *ff;
	struct fit_shape shape;		/* the shape modes of the model */
	int have_shape;
	int have_base;
	struct mesh base;		/* after placement and shape */
	struct project proj;
	/* the templates' deformation, built on base (so a remap, which keeps
	 * base, reuses it): the organs' rest parameters fitted to base, their
	 * regions and weights, and a scratch copy of base to apply into */
	struct deform *tdef;
	struct template_organ_params trest[TEMPLATE_ORGANS];
	uint32_t ntrest;
	struct mesh tscratch;
};

/* Forgets the templates' deformation (base changed). */
static void fitcache_drop_templates(struct session_fitcache *fc)
{
	deform_free(fc->tdef);
	fc->tdef = NULL;
	fc->ntrest = 0;
	mesh_free(&fc->tscratch);
}

void session_fitcache_free(struct session_fitcache *fc)
{
	if (!fc)
		return;
	freeform_free(fc->ff);
	fit_shape_free(&fc->shape);
	mesh_free(&fc->base);
	fitcache_drop_templates(fc);
	free(fc);
}

/* The cache for the session's current model (a new one when the model changed). */
static struct session_fitcache *fitcache_get(struct session *s)
{
	struct session_fitcache *fc = s->cache;

	if (fc && (fc->model_pos != s->model.pos || fc->nverts != s->model.nverts)) {
		session_fitcache_free(fc);
		fc = s->cache = NULL;
	}
	if (!fc) {
		fc = calloc(1, sizeof(*fc));
		if (!fc)
			return NULL;
		fc->model_pos = s->model.pos;
		fc->nverts = s->model.nverts;
		s->cache = fc;
	}
	return fc;
}

/* Everything one fit needs, freed together. */
struct fit_ctx {
	struct texmap_feature *f;
	uint32_t nf;
	uint32_t *verts;	/* nf vertex ids */
	double *px;		/* 2 * nf */
	struct project p_rest, p_fit;
	struct template_organ_params rest[TEMPLATE_ORGANS], cur[TEMPLATE_ORGANS];
	uint32_t norgans;
	struct mesh work;	/* the model as the stages improve it */
	struct mesh out;
	double huber;
};

static void fit_ctx_free(struct fit_ctx *c)
{
	free(c->f);
	free(c->verts);
	free(c->px);
	mesh_free(&c->work);
	mesh_free(&c->out);
}

static uint32_t landmark_of(const struct session *s, uint32_t v)
{
	for (uint32_t i = 0; i < ANNOT_LANDMARKS; i++)
		if (s->annot.landmarks[i] == v)
			return i;
	return TEXMAP_NO_LANDMARK;
}

static int fit_features(const struct session *s, struct fit_ctx *c, struct errbuf *eb)
{
	uint32_t n = s->st.ncorr;

	c->f = calloc(n ? n : 1, sizeof(*c->f));
	c->verts = calloc(n ? n : 1, sizeof(uint32_t));
	c->px = calloc(n ? 2 * n : 2, sizeof(double));
	if (!c->f || !c->verts || !c->px)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	for (uint32_t i = 0; i < n; i++) {
		const struct session_corr *k = &s->st.corr[i];
		c->f[i].vertex = c->verts[i] = k->vertex;
		c->f[i].px[0] = c->px[2 * i] = k->x;
		c->f[i].px[1] = c->px[2 * i + 1] = k->y;
		c->f[i].landmark = landmark_of(s, k->vertex);
	}
	c->nf = n;
	return 0;
}

/* The base mapping fitted to the correspondences on mesh m. */
static int fit_project(const struct session *s, const struct fit_ctx *c, const struct mesh *m,
		       struct project *p, struct errbuf *eb)
{
	int rc;

	if (s->has_meta) {
		rc = project_cylinder_init(p, &s->meta, m->unit_mm, eb);
		if (!rc && c->nf >= PROJECT_MIN_ALIGN)
			rc = project_cylinder_align(p, m->pos, c->verts, c->px, c->nf, eb);
		return rc;
	}
	if (c->nf < PROJECT_MIN_DLT)
		return errbuf_set(eb, -EINVAL, "a photo without scan metadata needs at least %d "
				  "correspondences to place the camera (%u given)",
				  PROJECT_MIN_DLT, c->nf);
	return project_perspective_fit(p, (uint32_t)s->texture.width, (uint32_t)s->texture.height,
				       m->pos, c->verts, c->px, c->nf, eb);
}

static int loop_has(const struct annot_loop *l, uint32_t v)
{
	for (uint32_t i = 0; i < l->n; i++)
		if (l->verts[i] == v)
			return 1;
	return 0;
}

static double clampd(double v, double lo, double hi)
{
	return v < lo ? lo : v > hi ? hi : v;
}

/* The ray of a marked point hits the plane through q with normal n. */
static int ray_plane(const double q[3], const double n[3], const double o[3], const double d[3],
		     double hit[3])
{
	double dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2], t;

	if (fabs(dn) < 1e-9)
		return -EDOM;
	t = ((q[0] - o[0]) * n[0] + (q[1] - o[1]) * n[1] + (q[2] - o[2]) * n[2]) / dn;
	for (int k = 0; k < 3; k++)
		hit[k] = o[k] + t * d[k];
	return 0;
}

/* Where feature i's ray meets the organ-frame plane through its own rest
 * vertex (the depth the image cannot tell is taken from the model). */
static int feature_hit(const struct session *s, const struct fit_ctx *c, uint32_t i,
		       const struct template_frame *f, double hit[3])
{
	const float *v = &c->work.pos[3 * c->f[i].vertex];
	double q[3] = { v[0], v[1], v[2] }, o[3], d[3];

	(void)s;
	if (project_ray(&c->p_fit, c->f[i].px, o, d))
		return -EDOM;
	return ray_plane(q, f->z, o, d, hit);
}

/* The user's override of one parameter, if any. */
static int tparam_get(const struct session *s, const char *curve, const char *name, double *v)
{
	for (uint32_t i = 0; i < s->st.ntparams; i++)
		if (!strcmp(s->st.tparams[i].curve, curve) && !strcmp(s->st.tparams[i].name, name)) {
			*v = s->st.tparams[i].value;
			return 1;
		}
	return 0;
}

/* Index of the curve following annotation loop id in tp, or -1. */
static int curve_index(const struct template_organ_params *tp, enum annot_curve id)
{
	for (uint32_t j = 0; j < tp->ncurves; j++)
		if (tp->curves[j].id == id)
			return (int)j;
	return -1;
}

/* Keeps fitted parameters inside host/fit/deform.h's no-flip conditions: the
 * two upper lip halves differ by at most DEFORM_BOUND_HALVES more than at
 * rest (they meet in the middle only while they agree); the inner lip lines,
 * which run along the fold into the mouth on real heads, move by at most
 * half of DEFORM_BOUND_REL; every gap between vertically adjacent curves
 * (upper, middle1, middle2, lower; an eye's upper and lower lid), measured
 * by w at the middle, keeps at least half its rest size. */
static void organ_constrain(struct template_organ_params *tp,
			    const struct template_organ_params *rp)
{
	int order[4], n = 0;

	if (tp->organ == TEMPLATE_MOUTH) {
		int u1 = curve_index(tp, CURVE_MOUTH_UPPER1), u2 = curve_index(tp, CURVE_MOUTH_UPPER2);
		int m1 = curve_index(tp, CURVE_MOUTH_MIDDLE1), m2 = curve_index(tp, CURVE_MOUTH_MIDDLE2);
		int lo = curve_index(tp, CURVE_MOUTH_LOWER);
		if (u1 >= 0 && u2 >= 0) {
			double rest_d = rp->curves[u1].w_rel - rp->curves[u2].w_rel;
			double d = tp->curves[u1].w_rel - tp->curves[u2].w_rel, excess = 0;
			if (d - rest_d > DEFORM_BOUND_HALVES)
				excess = d - rest_d - DEFORM_BOUND_HALVES;
			else if (d - rest_d < -DEFORM_BOUND_HALVES)
				excess = d - rest_d + DEFORM_BOUND_HALVES;
			tp->curves[u1].w_rel -= excess / 2;
			tp->curves[u2].w_rel += excess / 2;
			order[n++] = u1;
		}
		for (int k = 0; k < 2; k++) {
			int m = k ? m2 : m1;
			if (m < 0)
				continue;
			tp->curves[m].w_rel = clampd(tp->curves[m].w_rel,
						     rp->curves[m].w_rel - DEFORM_BOUND_REL / 2,
						     rp->curves[m].w_rel + DEFORM_BOUND_REL / 2);
			order[n++] = m;
		}
		if (lo >= 0)
			order[n++] = lo;
	} else {
		for (uint32_t j = 0; j < tp->ncurves && n < 2; j++)
			order[n++] = (int)j;	/* upper lid, then lower lid */
	}
	for (int i = 0; i + 1 < n; i++) {
		int a = order[i], b = order[i + 1];
		double rest_gap = rp->curves[a].w_rel - rp->curves[b].w_rel;
		double gap = tp->curves[a].w_rel - tp->curves[b].w_rel;
		if (rest_gap > 0 && gap < 0.5 * rest_gap) {
			double push = (0.5 * rest_gap - gap) / 2;
			tp->curves[a].w_rel += push;
			tp->curves[b].w_rel -= push;
			if (a == order[0] && tp->organ == TEMPLATE_MOUTH) {
				int u2 = curve_index(tp, CURVE_MOUTH_UPPER2);
				if (u2 >= 0 && u2 != a)
					tp->curves[u2].w_rel += push;
			}
		}
	}
}

/* Fits organ k's curves to the marked points. The deformation keeps each
 * contour vertex's rest offset from its curve (snap 0), so what is fitted
 * is the change: for the marked vertices of a curve, at their rest s, the
 * vertical displacement (organ frame y) from the rest vertex to where the
 * mark's ray meets the vertex's plane; least squares of
 * dw (1 - s^2) L = dy gives the change of w_rel. The half-width L follows
 * the two corners' marks likewise. Each change is bounded as deform.h's
 * no-flip conditions say (organ_constrain). */
static void fit_organ(const struct session *s, struct fit_ctx *c, uint32_t k)
{
	struct template_organ_params *tp = &c->cur[k];
	const struct template_organ_params *rp = &c->rest[k];
	const struct template_frame *f = &rp->frame;
	const struct annotations *a = &s->annot;
	double v;

	for (uint32_t j = 0; j < tp->ncurves; j++) {
		const struct annot_loop *l = &a->curves[tp->curves[j].id];
		const char *cname = annot_curve_name(tp->curves[j].id);
		double num = 0, den = 0;
		uint32_t n = 0;

		for (uint32_t i = 0; i < c->nf; i++) {
			const float *pv = &c->work.pos[3 * c->f[i].vertex];
			double hit[3], rest[3] = { pv[0], pv[1], pv[2] }, lh[3], lr[3], sv, wgt;
			if (!loop_has(l, c->f[i].vertex) || feature_hit(s, c, i, f, hit))
				continue;
			template_to_local(f, rest, lr);
			template_to_local(f, hit, lh);
			sv = clampd(lr[0] / f->L, -1, 1);
			wgt = (1 - sv * sv) * f->L;
			num += wgt * (lh[1] - lr[1]);
			den += wgt * wgt;
			n++;
		}
		if (den > 1e-12)
			tp->curves[j].w_rel = rp->curves[j].w_rel +
				clampd(num / den, -DEFORM_BOUND_REL, DEFORM_BOUND_REL);
		log_debug("session: %s: %u marked points, w_rel %.4f -> %.4f", cname, n,
			  rp->curves[j].w_rel, tp->curves[j].w_rel);
		if (tparam_get(s, cname, "w_rel", &v))
			tp->curves[j].w_rel = clampd(v, -TEMPLATE_REL_MAX, TEMPLATE_REL_MAX);
		if (tparam_get(s, cname, "h_rel", &v))
			tp->curves[j].h_rel = clampd(v, -TEMPLATE_REL_MAX, TEMPLATE_REL_MAX);
	}
	organ_constrain(tp, rp);
	/* corners: the first curve's ends (mouth: upper1's first, upper2's last) */
	{
		const struct annot_loop *l0 = &a->curves[tp->curves[0].id];
		const struct annot_loop *l1 = &a->curves[tp->curves[tp->organ == TEMPLATE_MOUTH &&
							  tp->ncurves > 1 ? 1 : 0].id];
		uint32_t ca = l0->n ? l0->verts[0] : UINT32_MAX;
		uint32_t cb = l1->n ? l1->verts[l1->n - 1] : UINT32_MAX;
		double ha[3], hb[3];
		int got = 0;

		for (uint32_t i = 0; i < c->nf; i++) {
			if (c->f[i].vertex != ca && c->f[i].vertex != cb)
				continue;
			if (feature_hit(s, c, i, f, c->f[i].vertex == ca ? ha : hb))
				continue;
			got |= c->f[i].vertex == ca ? 1 : 2;
		}
		if (got == 3 && ca != cb) {
			const float *pa = &c->work.pos[3 * ca], *pb = &c->work.pos[3 * cb];
			double rd = 0, hd = 0;
			for (int q = 0; q < 3; q++) {
				rd += (pb[q] - pa[q]) * f->x[q];	/* along the organ axis */
				hd += (hb[q] - ha[q]) * f->x[q];
			}
			if (rd > 1e-9)
				tp->frame.L = f->L * clampd(hd / rd, DEFORM_BOUND_LMIN,
							    DEFORM_BOUND_LMAX);
		}
		log_debug("session: %s corners %s, L %.4f -> %.4f", template_organ_name(tp->organ),
			  got == 3 ? "marked" : "not marked", f->L, tp->frame.L);
		if (tparam_get(s, template_organ_name(tp->organ), "l_scale", &v))
			tp->frame.L = f->L * clampd(v, DEFORM_BOUND_LMIN, DEFORM_BOUND_LMAX);
	}
}

/* Rest parameters of every organ the annotations describe. */
static void fit_rest_organs(const struct session *s, struct fit_ctx *c)
{
	static const enum template_organ organs[] = { TEMPLATE_MOUTH, TEMPLATE_EYE_RIGHT,
						      TEMPLATE_EYE_LEFT };
	struct errbuf e2;

	c->norgans = 0;
	if (!s->has_annot)
		return;
	for (size_t i = 0; i < sizeof(organs) / sizeof(organs[0]); i++) {
		struct template_organ_params *tp = &c->rest[c->norgans];
		template_init(tp, organs[i], organs[i] == TEMPLATE_MOUTH && s->annot.mouth_closed);
		if (template_fit_organ(tp, &c->work, &s->annot, &e2)) {
			log_info("session: no %s template: %s", template_organ_name(organs[i]), e2.msg);
			continue;
		}
		c->cur[c->norgans] = *tp;
		c->norgans++;
	}
}

/* The templates' deformation on fc->base: rest parameters of every organ
 * fitted to base, regions and weights measured on it (geodesics: the costly
 * part, done once per placement and shape, not per remap). */
static int fitcache_templates(const struct session *s, struct session_fitcache *fc,
			      struct errbuf *eb)
{
	static const enum template_organ organs[] = { TEMPLATE_MOUTH, TEMPLATE_EYE_RIGHT,
						      TEMPLATE_EYE_LEFT };
	struct errbuf e2;
	int rc;

	if (fc->tdef)
		return 0;
	if (!fc->have_base)
		return errbuf_set(eb, -EINVAL, "templates: no placed model to deform");
	fc->ntrest = 0;
	for (size_t i = 0; i < sizeof(organs) / sizeof(organs[0]); i++) {
		struct template_organ_params *tp = &fc->trest[fc->ntrest];
		template_init(tp, organs[i], organs[i] == TEMPLATE_MOUTH && s->annot.mouth_closed);
		if (!template_fit_organ(tp, &fc->base, &s->annot, &e2))
			fc->ntrest++;
	}
	if (!fc->ntrest)
		return 0;
	fc->tdef = deform_new(&fc->base, &s->annot, fc->trest, fc->ntrest, 0, eb);
	if (!fc->tdef)
		return -errno;
	/* contours keep their rest offsets from the fitted rest curves: the rest
	 * parameters reproduce the model, and on real meshes (whose contours
	 * are not exactly parabolas) snapping them on could fold triangles */
	rc = deform_set_snap(fc->tdef, 0);
	if (!rc && mesh_copy(&fc->tscratch, &fc->base))
		rc = errbuf_set(eb, -ENOMEM, "templates: out of memory");
	if (rc)
		fitcache_drop_templates(fc);
	return rc;
}

/* c->out = c->work with each organ's template change applied. The change
 * of every parameter from the organ's rest (fitted to c->work) is carried
 * over to the same organ's rest on base, deformed there, and the resulting
 * displacement added to c->work: contour vertices follow the parameter
 * change (snap 0) and the region around them the falloff. */
static int fit_deform(const struct session *s, struct fit_ctx *c, struct errbuf *eb)
{
	struct session_fitcache *fc = s->cache;
	int rc = mesh_copy(&c->out, &c->work);

	if (rc)
		return errbuf_set(eb, rc, "out of memory for the fitted mesh");
	if (!c->norgans)
		return 0;
	if (!fc)
		return errbuf_set(eb, -ENOMEM, "templates: out of memory");
	rc = fitcache_templates(s, fc, eb);
	for (uint32_t k = 0; !rc && k < c->norgans; k++) {
		const struct template_organ_params *rw = &c->rest[k], *cw = &c->cur[k];
		struct template_organ_params p;
		const uint32_t *moved;
		uint32_t nmoved, j;

		for (j = 0; j < fc->ntrest && fc->trest[j].organ != rw->organ; j++)
			;
		if (j == fc->ntrest || fc->trest[j].ncurves != rw->ncurves)
			continue;	/* no template on base: left as it is */
		p = fc->trest[j];
		for (uint32_t q = 0; q < p.ncurves; q++) {
			p.curves[q].w_rel += cw->curves[q].w_rel - rw->curves[q].w_rel;
			p.curves[q].h_rel += cw->curves[q].h_rel - rw->curves[q].h_rel;
		}
		p.frame.L *= rw->frame.L > 0 ? cw->frame.L / rw->frame.L : 1;
		rc = deform_apply(fc->tdef, j, &p, &fc->tscratch, &moved, &nmoved, eb);
		for (uint32_t i = 0; !rc && i < nmoved; i++) {
			size_t o = 3 * (size_t)moved[i];
			for (int q = 0; q < 3; q++) {
				c->out.pos[o + q] = c->work.pos[o + q] +
					(fc->tscratch.pos[o + q] - fc->base.pos[o + q]);
				fc->tscratch.pos[o + q] = fc->base.pos[o + q];
			}
		}
	}
	return rc;
}

static void fill_residuals(struct session_result *r, const struct fit_ctx *c,
			   const struct residual_report *b, const struct residual_report *a)
{
	double gmax[RESIDUAL_GROUPS] = { 0 };

	for (uint32_t i = 0; i < a->n && i < c->nf; i++) {
		int g = (int)residual_group_of(c->f[i].landmark);
		if (g >= 0 && g < RESIDUAL_GROUPS && a->px[i] > gmax[g])
			gmax[g] = a->px[i];
	}
	r->nres = 0;
	for (int g = 0; g < RESIDUAL_GROUPS; g++) {
		if (!a->count[g])
			continue;
		struct session_residual *q = &r->res[r->nres++];
		snprintf(q->name, sizeof(q->name), "%s", residual_group_name((enum residual_group)g));
		q->n = a->count[g];
		q->rms_before = b->rms[g];
		q->rms_after = a->rms[g];
		q->max_after = gmax[g];
	}
	struct session_residual *q = &r->res[r->nres++];
	snprintf(q->name, sizeof(q->name), "overall");
	q->n = a->n;
	q->rms_before = b->rms_all;
	q->rms_after = a->rms_all;
	q->max_after = a->max_all;
}

int session_predict_landmarks(const struct session *s, double px[][2], int *known,
			      struct errbuf *eb)
{
	struct project p;
	int rc, n = 0;

	if (!s->has_meta)
		return errbuf_set(eb, -EINVAL, "no scan metadata: landmarks cannot be predicted");
	rc = project_cylinder_init(&p, &s->meta, s->model.unit_mm, eb);
	if (rc)
		return rc;
	for (uint32_t i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t v = s->annot.landmarks[i];
		known[i] = v != ANNOT_NO_VERTEX && v < s->model.nverts;
		if (!known[i])
			continue;
		project_point(&p, &s->model.pos[3 * v], px[i]);
		px[i][0] = project_wrap_x(&p, px[i][0]);
		n++;
	}
	return n;
}

/* Metric fallback: the 68 landmarks where the metric cylinder puts them. */
static int fit_predicted_features(const struct session *s, struct fit_ctx *c, struct errbuf *eb)
{
	int rc = project_cylinder_init(&c->p_rest, &s->meta, s->model.unit_mm, eb);

	if (rc)
		return rc;
	c->nf = 0;
	free(c->f);
	c->f = calloc(ANNOT_LANDMARKS, sizeof(*c->f));
	if (!c->f)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	for (uint32_t i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t v = s->annot.landmarks[i], j;
		double px[2];
		if (v == ANNOT_NO_VERTEX)
			continue;
		for (j = 0; j < c->nf && c->f[j].vertex != v; j++)
			;
		if (j < c->nf)
			continue;	/* a closed mouth shares inner landmarks */
		project_point(&c->p_rest, &s->model.pos[3 * v], px);
		c->f[c->nf].vertex = v;
		c->f[c->nf].px[0] = project_wrap_x(&c->p_rest, px[0]);
		c->f[c->nf].px[1] = px[1];
		c->f[c->nf].landmark = i;
		c->nf++;
	}
	if (c->nf < 3)
		return errbuf_set(eb, -EINVAL, "the model has fewer than 3 landmarks: cannot map "
				  "without correspondences");
	c->p_fit = c->p_rest;
	return 0;
}

/* Maps the texture onto c->out and fills the result. */
static int fit_map(struct session *s, struct fit_ctx *c, const struct residual_report *rb,
		   const struct residual_report *ra, const char *method, struct errbuf *eb)
{
	struct texmap_params tp;
	struct texmap_stats ts;
	struct texmap *tm;
	int rc;

	texmap_params_default(&tp, &c->p_fit);
	tm = texmap_new(&c->out, &c->p_fit, &tp, eb);
	if (!tm)
		return -errno;
	rc = texmap_set_features(tm, c->f, c->nf, eb);
	if (!rc)
		rc = texmap_full(tm, &c->out, eb);
	texmap_get_stats(tm, &ts);
	texmap_free(tm);
	if (rc)
		return rc;
	session_result_clear(&s->result);
	s->result.mesh = c->out;
	memset(&c->out, 0, sizeof(c->out));
	if (rb && ra)
		fill_residuals(&s->result, c, rb, ra);
	s->result.metric = s->has_meta;
	s->result.nmapped = ts.ninside + ts.nband;
	snprintf(s->result.method, sizeof(s->result.method), "%s", method);
	s->result.valid = 1;
	return 0;
}

static enum residual_group organ_group(enum template_organ o)
{
	return o == TEMPLATE_MOUTH ? RESIDUAL_MOUTH
		: o == TEMPLATE_EYE_RIGHT ? RESIDUAL_EYE_RIGHT : RESIDUAL_EYE_LEFT;
}

/* Puts back at rest every organ whose residual the fit raised, unless the
 * user set one of its parameters, and names them in rested (the stage
 * report's change text: a debug log, not an info line, since the GUI's every
 * remap comes here). Returns how many were put back. */
static int organs_keep_better(const struct session *s, struct fit_ctx *c,
			      const struct residual_report *rb, const struct residual_report *ra,
			      char *rested, size_t rested_len)
{
	size_t o = 0;
	int n = 0;

	*rested = 0;

	for (uint32_t k = 0; k < c->norgans; k++) {
		enum residual_group g = organ_group(c->rest[k].organ);
		const char *on = template_organ_name(c->rest[k].organ);
		int user = 0;
		for (uint32_t i = 0; i < s->st.ntparams; i++)
			if (!strncmp(s->st.tparams[i].curve, on, strlen(on)))
				user = 1;
		if (user || !ra->count[g] || ra->rms[g] <= rb->rms[g])
			continue;
		log_debug("session: %s left at rest: its template fit raised its residual "
			  "%.2f -> %.2f px", on, rb->rms[g], ra->rms[g]);
		if (o < rested_len)
			o += (size_t)snprintf(rested + o, rested_len - o, "%s%s (%.2f -> %.2f px)",
					      n ? ", " : "", on, rb->rms[g], ra->rms[g]);
		c->cur[k] = c->rest[k];
		n++;
	}
	return n;
}

/* One stage's figures: ray distances and the residual, overall and per
 * organ, on mesh m. */
static void stage_report(struct session_stage_report *r, const struct fit_ctx *c,
			 const struct project *p, const struct mesh *m)
{
	struct fit_ray_stats st;
	struct residual_report rr = { 0 };

	r->ran = 1;
	if (!fit_ray_distances(p, m->pos, c->verts, c->px, c->nf, c->huber, &st, NULL)) {
		r->ray_median_mm = st.median_mm;
		r->ray_max_mm = st.max_mm;
		r->nsuspect = st.nsuspect;
	}
	if (!residual_compute(p, m, c->f, c->nf, &rr, NULL)) {
		r->rms_px = rr.rms_all;
		for (int g = 0; g < RESIDUAL_GROUPS; g++) {
			r->organ_rms_px[g] = rr.rms[g];
			r->organ_n[g] = rr.count[g];
		}
	}
	residual_free(&rr);
}

/* A mark whose ray comes from the other side of the axis than its vertex
 * after placement is a mark on the wrong side of the head. */
static int check_sides(const struct fit_ctx *c, const struct project *p, const struct mesh *m,
		       struct errbuf *eb)
{
	if (p->kind != PROJECT_CYLINDER)
		return 0;
	for (uint32_t i = 0; i < c->nf; i++) {
		double q[2], d;
		project_point(p, &m->pos[3 * c->verts[i]], q);
		d = fabs(project_unwrap_near(p, c->px[2 * i], q[0]) - q[0]) * p->deg_per_column;
		if (d > 90)
			return errbuf_set(eb, -EINVAL, "place: mark %u (vertex %u%s) is %.0f degrees "
					  "around the head from where its vertex is: a mark on the "
					  "wrong side of the head?", i, c->verts[i],
					  c->f[i].landmark != TEXMAP_NO_LANDMARK ? ", a landmark" : "", d);
	}
	return 0;
}

static int stage_place(struct session *s, struct fit_ctx *c, struct project *p,
		       struct session_stage_report *r, struct errbuf *eb)
{
	struct fit_place_result pr;
	struct errbuf e2;
	int rc;

	if (p->kind != PROJECT_CYLINDER) {
		/* a photo: the camera is the placement (fitted by fit_project) */
		rc = fit_project(s, c, &c->work, p, eb);
		if (!rc) {
			stage_report(r, c, p, &c->work);
			snprintf(r->change, sizeof(r->change), "perspective camera (DLT) fitted to %u "
				 "marks; scale 1 (one photo cannot separate scale from depth)", c->nf);
		}
		return rc;
	}
	rc = fit_place(p, c->work.pos, c->verts, c->px, c->nf, c->huber, &pr, &e2);
	if (rc)
		return errbuf_set(eb, rc, "%s", e2.msg);
	fit_place_apply_scale(&pr, c->work.pos, c->work.nverts);
	rc = check_sides(c, p, &c->work, eb);
	if (rc)
		return rc;
	stage_report(r, c, p, &c->work);
	snprintf(r->change, sizeof(r->change), "yaw %.2f deg, axis at (%.2f, %.2f), height %.1f mm; "
		 "scale width %.3f, height %.3f, depth %.3f; %u of %u marks beyond %.0f mm "
		 "(suspect)", pr.yaw_deg, pr.axis_x, pr.axis_z, pr.height0_mm, pr.scale[0],
		 pr.scale[1], pr.scale[2], pr.after.nsuspect, c->nf, 3 * c->huber);
	return 0;
}

static int cmp_abs_desc(const void *a, const void *b, void *ctx)
{
	const double *v = ctx;
	double x = fabs(v[*(const int *)a]), y = fabs(v[*(const int *)b]);
	return (x < y) - (x > y);
}

static int stage_shape(struct session *s, struct fit_ctx *c, struct project *p, int place,
			struct session_stage_report *r, struct errbuf *eb)
{
	struct session_fitcache *fc = fitcache_get(s);
	struct fit_shape *fs;
	double coef[FIT_SHAPE_MAX_MODES], total[FIT_SHAPE_MAX_MODES] = { 0 };
	struct errbuf e2;
	int rc = 0, order[FIT_SHAPE_MAX_MODES];
	size_t o = 0;

	if (!s->has_annot)
		return errbuf_set(eb, -EINVAL, "shape: the model has no annotations (landmarks)");
	if (!fc)
		return errbuf_set(eb, -ENOMEM, "shape: out of memory");
	if (!fc->have_shape) {
		rc = fit_shape_build(&fc->shape, &s->model, &s->annot, &e2);
		if (rc)
			return errbuf_set(eb, rc, "%s", e2.msg);
		fc->have_shape = 1;
	}
	fs = &fc->shape;
	for (int round = 0; round < 2 && !rc; round++) {
		rc = fit_shape_solve(fs, p, c->work.pos, c->verts, c->px, c->nf, c->huber, total, coef,
				     &e2);
		if (rc) {
			errbuf_set(eb, rc, "%s", e2.msg);
			break;
		}
		fit_shape_apply(fs, coef, c->work.pos);
		for (uint32_t k = 0; k < fs->nmodes; k++)
			total[k] += coef[k];
		if (place && p->kind == PROJECT_CYLINDER) {
			struct fit_place_result pr;
			rc = fit_place(p, c->work.pos, c->verts, c->px, c->nf, c->huber, &pr, &e2);
			if (rc)
				errbuf_set(eb, rc, "%s", e2.msg);
			else
				fit_place_apply_scale(&pr, c->work.pos, c->work.nverts);
		}
	}
	if (!rc) {
		double unit = c->work.unit_mm > 0 ? c->work.unit_mm : 1;
		stage_report(r, c, p, &c->work);
		for (uint32_t k = 0; k < fs->nmodes; k++)
			order[k] = (int)k;
		qsort_r(order, fs->nmodes, sizeof(int), cmp_abs_desc, total);
		o = (size_t)snprintf(r->change, sizeof(r->change), "%u proportions; largest:",
				     fs->nmodes);
		for (uint32_t k = 0; k < fs->nmodes && k < 5 && o < sizeof(r->change); k++)
			o += (size_t)snprintf(r->change + o, sizeof(r->change) - o, " %s %+.1f mm",
					      fs->mode[order[k]].name, total[order[k]] * unit);
	}
	return rc;
}

/* Every marked vertex to the point of its ray nearest to where it is (the
 * depth the image cannot tell comes from the current surface); the mesh
 * follows. (Tried: the ray's first hit on the current surface instead; on
 * the truth subjects of make bench-fit it raised the median landmark error
 * 0.90 -> 1.33 mm.) */
static int stage_deform(struct session *s, struct fit_ctx *c, const struct project *p,
			struct session_stage_report *r, struct errbuf *eb)
{
	struct session_fitcache *fc = fitcache_get(s);
	struct freeform_report fr;
	double *tgt, unit;
	int rc;

	if (!fc)
		return errbuf_set(eb, -ENOMEM, "deform: out of memory");
	if (!fc->ff) {
		fc->ff = freeform_new(&s->model, eb);
		if (!fc->ff)
			return -errno;
	}
	/* every mark is pulled; one that pulls farther than three Huber
	 * thresholds and disagrees by as much with where the other marks put
	 * its vertex (a bad automatic landmark, a slip of the hand) is pulled
	 * only that far beyond their prediction: the mesh would fold onto it */
	tgt = malloc(6 * sizeof(double) * c->nf);	/* targets, then ray directions */
	if (!tgt)
		return errbuf_set(eb, -ENOMEM, "deform: out of memory");
	for (uint32_t i = 0; i < c->nf; i++) {
		double o[3], *d = &tgt[3 * (c->nf + i)], q[3], l;
		const float *v = &c->work.pos[3 * c->verts[i]];
		if (project_ray(p, &c->px[2 * i], o, d)) {
			free(tgt);
			return errbuf_set(eb, -EDOM, "deform: mark %u has no ray", i);
		}
		for (int k = 0; k < 3; k++)
			q[k] = v[k];
		fit_ray_closest(o, d, q, &tgt[3 * i]);
		l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
		for (int k = 0; k < 3 && l > 0; k++)
			d[k] /= l;
	}
	rc = freeform_set_marks(fc->ff, c->verts, c->nf, eb);
	if (rc) {
		free(tgt);
		return rc;
	}
	unit = c->work.unit_mm > 0 ? c->work.unit_mm : 1;
	rc = freeform_solve_robust(fc->ff, c->work.pos, tgt, tgt + 3 * c->nf, 3 * c->huber / unit,
				   c->work.pos, &fr, NULL, eb);
	free(tgt);
	if (rc)
		return rc;
	if (r) {
		stage_report(r, c, p, &c->work);
		snprintf(r->change, sizeof(r->change), "%u marked vertices pulled onto their rays "
			 "(%u of the %u pulling farther than %.0f mm held back: farther than that "
			 "from where the other marks put them); displacement max %.2f mm, mean "
			 "%.2f mm; %s", fr.nmarks, fr.ndown, fr.nexamined, 3 * c->huber, fr.max_disp_mm,
			 fr.mean_disp_mm, fr.scale < 1 ? "scaled back (flips or bound)" :
			 fr.ndamped ? "no triangle flipped after damping the field near folds" :
			 "no triangle flipped");
		if (fr.ndamped)
			snprintf(r->change + strlen(r->change), sizeof(r->change) - strlen(r->change),
				 " (%u triangles folded undamped; %u rounds, mark error up to %.1f mm)",
				 fr.flipped, fr.ndamped, fr.max_mark_err_mm);
		if (fr.scale < 1)
			snprintf(r->change + strlen(r->change), sizeof(r->change) - strlen(r->change),
				 " x%.2f: %u triangles would flip", fr.scale, fr.flipped);
	}
	return 0;
}

/* The texture pixels of the marks minus where the model projects them: what
 * the Delaunay patches still carry. */
static void patch_correction(const struct residual_report *ra, struct session_result *res)
{
	double sum = 0, mx = 0;

	for (uint32_t i = 0; i < ra->n; i++) {
		sum += ra->px[i];
		mx = fmax(mx, ra->px[i]);
	}
	res->patch_mean_px = ra->n ? sum / ra->n : 0;
	res->patch_max_px = mx;
}

static void template_change(struct session_stage_report *r, const struct fit_ctx *c)
{
	size_t o = 0;
	double mx = 0;

	for (uint32_t i = 0; i < c->work.nverts; i++) {
		double d2 = 0;
		for (int k = 0; k < 3; k++) {
			double d = c->out.pos[3 * i + k] - c->work.pos[3 * i + k];
			d2 += d * d;
		}
		mx = fmax(mx, sqrt(d2));
	}
	o = (size_t)snprintf(r->change, sizeof(r->change), "contour vertices moved up to %.2f mm;",
			     mx * (c->work.unit_mm > 0 ? c->work.unit_mm : 1));
	for (uint32_t k = 0; k < c->norgans && o < sizeof(r->change); k++)
		o += (size_t)snprintf(r->change + o, sizeof(r->change) - o, " %s L x%.3f",
				      template_organ_name(c->cur[k].organ),
				      c->rest[k].frame.L > 0 ? c->cur[k].frame.L / c->rest[k].frame.L : 1);
}

static int stage_templates(struct session *s, struct fit_ctx *c, const struct project *p,
			   struct session_stage_report *r, struct errbuf *eb)
{
	struct residual_report rb = { 0 }, ra = { 0 };
	char rested[SESSION_CHANGE_MAX / 2];
	int rc;

	*rested = 0;
	fit_rest_organs(s, c);
	for (uint32_t k = 0; k < c->norgans; k++)
		fit_organ(s, c, k);
	rc = residual_compute(p, &c->work, c->f, c->nf, &rb, eb);
	if (!rc)
		rc = fit_deform(s, c, eb);
	if (!rc)
		rc = residual_compute(p, &c->out, c->f, c->nf, &ra, eb);
	/* an organ whose fit did not lower its own residual stays at rest (the
	 * marks disagree with what its templates can express); refit once */
	if (!rc && organs_keep_better(s, c, &rb, &ra, rested, sizeof(rested))) {
		mesh_free(&c->out);
		rc = fit_deform(s, c, eb);
	}
	residual_free(&rb);
	residual_free(&ra);
	if (!rc) {
		stage_report(r, c, p, &c->out);
		template_change(r, c);
		if (*rested) {
			size_t o = strlen(r->change);
			snprintf(r->change + o, sizeof(r->change) - o,
				 "; left at rest, their fit raised their residual: %s", rested);
		}
	}
	return rc;
}

/* The user's scale of the model (session_scale), after placement and shape:
 * about the centroid of the marked vertices (the face stays on its marks),
 * or of the mesh's bounds without marks. */
static void apply_user_scale(const struct session *s, const struct fit_ctx *c, struct mesh *m)
{
	double f[SESSION_SCALE_AXES], ctr[3] = { 0, 0, 0 };
	int any = 0;

	for (int k = 0; k < SESSION_SCALE_AXES; k++)
		any |= (f[k] = session_scale(s, k)) != 1;
	if (!any || !m->nverts)
		return;
	if (c->nf) {
		for (uint32_t i = 0; i < c->nf; i++)
			for (int k = 0; k < 3; k++)
				ctr[k] += m->pos[3 * c->verts[i] + k] / (double)c->nf;
	} else {
		float lo[3], hi[3];
		mesh_bounds(m, lo, hi);
		for (int k = 0; k < 3; k++)
			ctr[k] = 0.5 * ((double)lo[k] + hi[k]);
	}
	for (uint32_t i = 0; i < m->nverts; i++)
		for (int k = 0; k < 3; k++)
			m->pos[3 * i + k] = (float)(ctr[k] + f[k] * (m->pos[3 * i + k] - ctr[k]));
}

static int session_fit_mode(struct session *s, int full, struct errbuf *eb)
{
	struct fit_ctx c;
	struct residual_report rb = { 0 }, ra = { 0 };
	struct session_stage_report rep[SESSION_STAGES];
	struct fit_ray_stats before = { 0 };
	struct session_fitcache *fc;
	uint32_t mask = s->st.stages.mask ? s->st.stages.mask : SESSION_STAGES_DEFAULT;
	int rc;

	memset(&c, 0, sizeof(c));
	memset(rep, 0, sizeof(rep));
	c.huber = s->st.stages.huber_mm > 0 ? s->st.stages.huber_mm : FIT_HUBER_MM;
	if (!s->model.nverts)
		return errbuf_set(eb, -EINVAL, "no model loaded");
	if (!s->texture.pixels)
		return errbuf_set(eb, -EINVAL, "no texture loaded");
	if (!s->st.ncorr && s->has_meta) {
		rc = fit_predicted_features(s, &c, eb);
		if (!rc)
			rc = mesh_copy(&c.out, &s->model);
		if (!rc)
			apply_user_scale(s, &(struct fit_ctx){ 0 }, &c.out);
		if (!rc)
			rc = fit_map(s, &c, NULL, NULL, "metric station projection only (no "
				     "correspondences; landmarks predicted by the scan metadata)", eb);
		if (!rc)
			s->result.proj = c.p_fit;
		fit_ctx_free(&c);
		return rc;
	}
	if (!s->st.ncorr)
		return errbuf_set(eb, -EINVAL, "no correspondences and no scan metadata: a plain "
				  "photo needs correspondences (--correspondences FILE, or --auto "
				  "with dlib)");
	rc = session_check_corr(s, eb);
	if (!rc)
		rc = fit_features(s, &c, eb);
	/* the unfitted model: the station's calibrated placement (a photo: its
	 * camera fitted to the model as it is) */
	if (!rc) {
		if (s->has_meta)
			rc = project_cylinder_init(&c.p_rest, &s->meta, s->model.unit_mm, eb);
		else
			rc = fit_project(s, &c, &s->model, &c.p_rest, eb);
	}
	if (!rc)
		rc = residual_compute(&c.p_rest, &s->model, c.f, c.nf, &rb, eb);
	if (!rc)
		fit_ray_distances(&c.p_rest, s->model.pos, c.verts, c.px, c.nf, c.huber, &before, NULL);
	fc = rc ? NULL : fitcache_get(s);
	if (!rc && !fc)
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
	if (!rc && !full && fc->have_base && fc->base.nverts == s->model.nverts) {
		/* re-solve: the last placement and shape stay */
		rc = mesh_copy(&c.work, &fc->base);
		c.p_fit = fc->proj;
	} else if (!rc) {
		full = 1;
		c.p_fit = c.p_rest;
		rc = mesh_copy(&c.work, &s->model);
		if (rc)
			errbuf_set(eb, rc, "out of memory for the fitted mesh");
		if (!rc && (mask & (1u << SESSION_STAGE_PLACE)))
			rc = stage_place(s, &c, &c.p_fit, &rep[SESSION_STAGE_PLACE], eb);
		else if (!rc && !s->has_meta)
			rc = fit_project(s, &c, &c.work, &c.p_fit, eb);
		if (!rc && (mask & (1u << SESSION_STAGE_SHAPE)))
			rc = stage_shape(s, &c, &c.p_fit, !!(mask & (1u << SESSION_STAGE_PLACE)),
					 &rep[SESSION_STAGE_SHAPE], eb);
		if (!rc) {
			mesh_free(&fc->base);
			fitcache_drop_templates(fc);
			fc->have_base = !mesh_copy(&fc->base, &c.work);
			fc->proj = c.p_fit;
		}
	}
	if (!rc)
		apply_user_scale(s, &c, &c.work);	/* the cached base stays unscaled */
	if (!rc && (mask & (1u << SESSION_STAGE_DEFORM)))
		rc = stage_deform(s, &c, &c.p_fit, &rep[SESSION_STAGE_DEFORM], eb);
	if (!rc && (mask & (1u << SESSION_STAGE_TEMPLATES)))
		rc = stage_templates(s, &c, &c.p_fit, &rep[SESSION_STAGE_TEMPLATES], eb);
	else if (!rc)
		rc = mesh_copy(&c.out, &c.work);
	if (!rc)
		rc = residual_compute(&c.p_fit, &c.out, c.f, c.nf, &ra, eb);
	if (!rc)
		rc = fit_map(s, &c, &rb, &ra, s->has_meta
			     ? "station projection of the fitted model + Delaunay feature patches"
			     : "perspective camera of the fitted model + Delaunay feature patches",
			     eb);
	if (!rc) {
		memcpy(s->result.stage, rep, sizeof(rep));
		s->result.ray_median_mm_before = before.median_mm;
		s->result.ray_max_mm_before = before.max_mm;
		patch_correction(&ra, &s->result);
		s->result.proj = c.p_fit;
	}
	residual_free(&rb);
	residual_free(&ra);
	fit_ctx_free(&c);
	return rc;
}

int session_fit(struct session *s, struct errbuf *eb)
{
	return session_fit_mode(s, 1, eb);
}

int session_remap(struct session *s, struct errbuf *eb)
{
	return session_fit_mode(s, 0, eb);
}
