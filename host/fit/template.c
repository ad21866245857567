/* template.c - Equation 2 curve templates: frames, evaluation, least
 * squares fitting, parameter files. */
#include "host/fit/template.h"
#include "host/fit/deform.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TEMPLATE_FILE_MAX (1u << 20)

const char *template_organ_name(enum template_organ o)
{
	switch (o) {
	case TEMPLATE_MOUTH: return "mouth";
	case TEMPLATE_EYE_RIGHT: return "eye_right";
	case TEMPLATE_EYE_LEFT: return "eye_left";
	default: return "?";
	}
}

static void tpl_add(struct template_organ_params *tp, enum annot_curve id,
		    double s0, double s1)
{
	struct template_curve *c = &tp->curves[tp->ncurves++];

	c->id = id;
	c->s0 = s0;
	c->s1 = s1;
	c->w_rel = c->h_rel = 0;
}

void template_init(struct template_organ_params *tp, enum template_organ o,
		   int closed)
{
	memset(tp, 0, sizeof(*tp));
	tp->organ = o;
	if (o == TEMPLATE_MOUTH) {
		tp->closed = !!closed;
		tpl_add(tp, CURVE_MOUTH_UPPER1, -1, 0);
		tpl_add(tp, CURVE_MOUTH_UPPER2, 0, 1);
		tpl_add(tp, CURVE_MOUTH_MIDDLE1, -1, 1);
		if (!closed)
			tpl_add(tp, CURVE_MOUTH_MIDDLE2, -1, 1);
		tpl_add(tp, CURVE_MOUTH_LOWER, -1, 1);
	} else if (o == TEMPLATE_EYE_RIGHT) {
		tpl_add(tp, CURVE_EYE_RIGHT_UPPER, -1, 1);
		tpl_add(tp, CURVE_EYE_RIGHT_LOWER, -1, 1);
	} else {
		tpl_add(tp, CURVE_EYE_LEFT_UPPER, -1, 1);
		tpl_add(tp, CURVE_EYE_LEFT_LOWER, -1, 1);
	}
}

static double tpl_dot(const double *a, const double *b)
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

int template_frame_from_corners(struct template_frame *f, const double a[3],
				const double b[3], const double normal_hint[3],
				struct errbuf *eb)
{
	double len, d, zl;

	for (int k = 0; k < 3; k++)
		if (!isfinite(a[k]) || !isfinite(b[k]) || !isfinite(normal_hint[k]))
			return errbuf_set(eb, -EINVAL, "template: non-finite corner or normal");
	for (int k = 0; k < 3; k++) {
		f->c[k] = 0.5 * (a[k] + b[k]);
		f->x[k] = b[k] - a[k];
	}
	len = sqrt(tpl_dot(f->x, f->x));
	if (!(len > 0))
		return errbuf_set(eb, -EINVAL, "template: the two corners coincide");
	for (int k = 0; k < 3; k++)
		f->x[k] /= len;
	d = tpl_dot(normal_hint, f->x);
	for (int k = 0; k < 3; k++)
		f->z[k] = normal_hint[k] - d * f->x[k];
	zl = sqrt(tpl_dot(f->z, f->z));
	if (!(zl > 1e-9 * sqrt(tpl_dot(normal_hint, normal_hint))) || !(zl > 0))
		return errbuf_set(eb, -EINVAL,
				  "template: face normal hint is parallel to the corner axis");
	for (int k = 0; k < 3; k++)
		f->z[k] /= zl;
	f->y[0] = f->z[1] * f->x[2] - f->z[2] * f->x[1];
	f->y[1] = f->z[2] * f->x[0] - f->z[0] * f->x[2];
	f->y[2] = f->z[0] * f->x[1] - f->z[1] * f->x[0];
	f->L = 0.5 * len;
	return 0;
}

void template_eval(const struct template_organ_params *tp, uint32_t k,
		   double s, double out[3])
{
	const struct template_curve *c = &tp->curves[k];
	const struct template_frame *f = &tp->frame;
	double phi, t, y, z;

	if (s < c->s0)
		s = c->s0;
	if (s > c->s1)
		s = c->s1;
	phi = 1.0 - s * s;
	t = s * f->L;
	y = c->w_rel * f->L * phi;
	z = c->h_rel * f->L * phi;
	for (int i = 0; i < 3; i++)
		out[i] = f->c[i] + t * f->x[i] + y * f->y[i] + z * f->z[i];
}

void template_to_local(const struct template_frame *f, const double p[3],
		       double local[3])
{
	double d[3] = {p[0] - f->c[0], p[1] - f->c[1], p[2] - f->c[2]};

	local[0] = tpl_dot(d, f->x);
	local[1] = tpl_dot(d, f->y);
	local[2] = tpl_dot(d, f->z);
}

int template_fit_curve(const struct template_frame *f, const double *pts,
		       uint32_t n, double *w_rel, double *h_rel,
		       struct errbuf *eb)
{
	double sy = 0, sz = 0, spp = 0;

	if (n == 0)
		return errbuf_set(eb, -EINVAL, "template fit: no points");
	if (!(f->L > 0))
		return errbuf_set(eb, -EINVAL, "template fit: frame has no width");
	for (uint32_t i = 0; i < n; i++) {
		double l[3], phi;

		for (int k = 0; k < 3; k++)
			if (!isfinite(pts[3 * i + k]))
				return errbuf_set(eb, -EINVAL,
						  "template fit: point %u is not finite", i);
		template_to_local(f, pts + 3 * i, l);
		phi = 1.0 - (l[0] / f->L) * (l[0] / f->L);
		sy += l[1] * phi;
		sz += l[2] * phi;
		spp += phi * phi;
	}
	if (!(spp > 1e-12 * n))
		return errbuf_set(eb, -EDOM,
				  "template fit: all %u points sit at the corners", n);
	*w_rel = sy / (spp * f->L);
	*h_rel = sz / (spp * f->L);
	return 0;
}

int template_fit_curve_rays(const struct template_frame *f,
			    const double *origins, const double *dirs,
			    uint32_t n, double *w_rel, struct errbuf *eb)
{
	double sy = 0, spp = 0;

	if (n == 0)
		return errbuf_set(eb, -EINVAL, "template fit: no points");
	for (uint32_t i = 0; i < n; i++) {
		const double *o = origins + 3 * i, *d = dirs + 3 * i;
		double dn = tpl_dot(d, f->z), oc[3], lam, p[3], l[3], phi;

		for (int k = 0; k < 3; k++)
			oc[k] = f->c[k] - o[k];
		if (!(fabs(dn) > 1e-9))
			return errbuf_set(eb, -EDOM,
					  "template fit: ray %u is parallel to the organ plane", i);
		lam = tpl_dot(oc, f->z) / dn;
		for (int k = 0; k < 3; k++)
			p[k] = o[k] + lam * d[k];
		template_to_local(f, p, l);
		phi = 1.0 - (l[0] / f->L) * (l[0] / f->L);
		sy += l[1] * phi;
		spp += phi * phi;
	}
	if (!(spp > 1e-12 * n) || !isfinite(sy))
		return errbuf_set(eb, -EDOM,
				  "template fit: all %u points sit at the corners", n);
	*w_rel = sy / (spp * f->L);
	return 0;
}

static void tpl_vertex(const struct mesh *m, uint32_t v, double out[3])
{
	for (int k = 0; k < 3; k++)
		out[k] = m->pos[3 * (size_t)v + k];
}

int template_fit_organ(struct template_organ_params *tp, const struct mesh *m,
		       const struct annotations *a, struct errbuf *eb)
{
	const struct annot_loop *cl;
	double ca[3], cb[3], hint[3] = {0, 0, 1};
	int r;

	/* corners: the ends of the organ's complete curve (mouth lower, eye
	 * upper lid), the -X one first */
	cl = &a->curves[tp->curves[tp->ncurves - 1].id];
	if (tp->organ != TEMPLATE_MOUTH)
		cl = &a->curves[tp->curves[0].id];
	if (cl->n < 2)
		return errbuf_set(eb, -EINVAL, "template: %s curve %s has %u vertices",
				  template_organ_name(tp->organ),
				  annot_curve_name(tp->curves[0].id), cl->n);
	for (uint32_t k = 0; k < tp->ncurves; k++) {
		const struct annot_loop *l = &a->curves[tp->curves[k].id];

		if (l->n == 0)
			return errbuf_set(eb, -EINVAL, "template: curve %s is empty",
					  annot_curve_name(tp->curves[k].id));
		for (uint32_t i = 0; i < l->n; i++)
			if (l->verts[i] >= m->nverts)
				return errbuf_set(eb, -EINVAL,
						  "template: curve %s vertex %u out of range",
						  annot_curve_name(tp->curves[k].id), l->verts[i]);
	}
	tpl_vertex(m, cl->verts[0], ca);
	tpl_vertex(m, cl->verts[cl->n - 1], cb);
	if (ca[0] > cb[0]) {
		double t[3];
		memcpy(t, ca, sizeof(t));
		memcpy(ca, cb, sizeof(t));
		memcpy(cb, t, sizeof(t));
	}
	r = template_frame_from_corners(&tp->frame, ca, cb, hint, eb);
	if (r)
		return r;
	for (uint32_t k = 0; k < tp->ncurves; k++) {
		const struct annot_loop *l = &a->curves[tp->curves[k].id];
		double *pts = malloc(3 * (size_t)l->n * sizeof(double));

		if (!pts)
			return errbuf_set(eb, -ENOMEM, "template: out of memory");
		for (uint32_t i = 0; i < l->n; i++)
			tpl_vertex(m, l->verts[i], pts + 3 * i);
		r = template_fit_curve(&tp->frame, pts, l->n,
				       &tp->curves[k].w_rel, &tp->curves[k].h_rel, eb);
		free(pts);
		if (r == -EDOM) {	/* a curve through the corners only: flat */
			tp->curves[k].w_rel = tp->curves[k].h_rel = 0;
			r = 0;
		}
		if (r)
			return r;
	}
	return 0;
}

/* Maps a file's curve name to the curve index in tp. */
static int tpl_curve_index(const struct template_organ_params *tp,
			   const char *name)
{
	for (uint32_t k = 0; k < tp->ncurves; k++) {
		const char *full = annot_curve_name(tp->curves[k].id);
		const char *tail = strrchr(full, '_');

		if (!strcmp(name, full))
			return (int)k;
		if (tp->organ != TEMPLATE_MOUTH && tail && !strcmp(name, tail + 1))
			return (int)k;
		if (tp->organ == TEMPLATE_MOUTH && tp->closed &&
		    tp->curves[k].id == CURVE_MOUTH_MIDDLE1 &&
		    !strcmp(name, "mouth_middle"))
			return (int)k;
	}
	return -1;
}

static int tpl_num(const cJSON *o, const char *key, double *out, int required,
		   const char *name, const char *ctx, struct errbuf *eb)
{
	const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);

	if (!v) {
		if (required)
			return errbuf_set(eb, -EINVAL, "%s: %s: missing \"%s\"", name,
					  ctx, key);
		return 1;
	}
	if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble))
		return errbuf_set(eb, -EINVAL, "%s: %s: \"%s\" is not a finite number",
				  name, ctx, key);
	*out = v->valuedouble;
	return 0;
}

static int tpl_vec(const cJSON *o, const char *key, double *out,
		   const char *name, struct errbuf *eb)
{
	const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);

	if (!cJSON_IsArray(v) || cJSON_GetArraySize(v) != 3)
		return errbuf_set(eb, -EINVAL, "%s: frame.%s must be 3 numbers",
				  name, key);
	for (int k = 0; k < 3; k++) {
		const cJSON *e = cJSON_GetArrayItem(v, k);
		if (!cJSON_IsNumber(e) || !isfinite(e->valuedouble))
			return errbuf_set(eb, -EINVAL, "%s: frame.%s[%d] is not a finite number",
					  name, key, k);
		out[k] = e->valuedouble;
	}
	return 0;
}

static int tpl_parse_frame(const cJSON *fr, struct template_frame *f,
			   const char *name, struct errbuf *eb)
{
	int r;

	if ((r = tpl_vec(fr, "c", f->c, name, eb)) ||
	    (r = tpl_vec(fr, "x", f->x, name, eb)) ||
	    (r = tpl_vec(fr, "y", f->y, name, eb)) ||
	    (r = tpl_vec(fr, "z", f->z, name, eb)) ||
	    (r = tpl_num(fr, "L", &f->L, 1, name, "frame", eb)))
		return r;
	if (!(f->L > 0))
		return errbuf_set(eb, -EINVAL, "%s: frame.L must be > 0", name);
	if (fabs(tpl_dot(f->x, f->x) - 1) > 1e-6 || fabs(tpl_dot(f->y, f->y) - 1) > 1e-6 ||
	    fabs(tpl_dot(f->z, f->z) - 1) > 1e-6 || fabs(tpl_dot(f->x, f->y)) > 1e-6 ||
	    fabs(tpl_dot(f->x, f->z)) > 1e-6 || fabs(tpl_dot(f->y, f->z)) > 1e-6)
		return errbuf_set(eb, -EINVAL, "%s: frame axes are not orthonormal", name);
	return 0;
}

int template_parse_json(const char *json, size_t len, enum template_organ o,
			struct template_organ_params *tp, const char *name,
			struct errbuf *eb)
{
	cJSON *root;
	const cJSON *org, *closed, *curves, *c, *fr;
	int r = 0, seen[TEMPLATE_MAX_CURVES] = {0}, i = 0;

	if (!name)
		name = "template";
	if (o >= TEMPLATE_ORGANS)
		return errbuf_set(eb, -EINVAL, "%s: bad organ", name);
	if (len > TEMPLATE_FILE_MAX)
		return errbuf_set(eb, -EINVAL, "%s: %zu bytes, too large", name, len);
	root = cJSON_ParseWithLength(json, len);
	if (!root)
		return errbuf_set(eb, -EINVAL, "%s: not valid JSON (near byte %ld)",
				  name, (long)(cJSON_GetErrorPtr() ?
					       cJSON_GetErrorPtr() - json : 0));
	org = cJSON_GetObjectItemCaseSensitive(root, "organ");
	if (!cJSON_IsString(org) ||
	    strcmp(org->valuestring, o == TEMPLATE_MOUTH ? "mouth" : "eye")) {
		r = errbuf_set(eb, -EINVAL, "%s: \"organ\" must be \"%s\"", name,
			       o == TEMPLATE_MOUTH ? "mouth" : "eye");
		goto out;
	}
	closed = cJSON_GetObjectItemCaseSensitive(root, "closed");
	if (closed && !cJSON_IsBool(closed)) {
		r = errbuf_set(eb, -EINVAL, "%s: \"closed\" must be true or false", name);
		goto out;
	}
	template_init(tp, o, closed && cJSON_IsTrue(closed));
	curves = cJSON_GetObjectItemCaseSensitive(root, "curves");
	if (!cJSON_IsArray(curves) ||
	    cJSON_GetArraySize(curves) != (int)tp->ncurves) {
		r = errbuf_set(eb, -EINVAL, "%s: \"curves\" must list %u curves", name,
			       tp->ncurves);
		goto out;
	}
	cJSON_ArrayForEach(c, curves) {
		const cJSON *cn = cJSON_GetObjectItemCaseSensitive(c, "curve");
		char ctx[48];
		int k;
		double w, h;

		snprintf(ctx, sizeof(ctx), "curves[%d]", i++);
		if (!cJSON_IsString(cn) || (k = tpl_curve_index(tp, cn->valuestring)) < 0) {
			r = errbuf_set(eb, -EINVAL, "%s: %s: unknown or missing \"curve\"",
				       name, ctx);
			goto out;
		}
		if (seen[k]++) {
			r = errbuf_set(eb, -EINVAL, "%s: %s: curve \"%s\" given twice",
				       name, ctx, cn->valuestring);
			goto out;
		}
		if ((r = tpl_num(c, "w_rel", &w, 1, name, ctx, eb)) ||
		    (r = tpl_num(c, "h_rel", &h, 1, name, ctx, eb)))
			goto out;
		if (fabs(w) > TEMPLATE_REL_MAX || fabs(h) > TEMPLATE_REL_MAX) {
			r = errbuf_set(eb, -EINVAL,
				       "%s: %s: |w_rel|, |h_rel| must be <= %g", name, ctx,
				       TEMPLATE_REL_MAX);
			goto out;
		}
		tp->curves[k].w_rel = w;
		tp->curves[k].h_rel = h;
	}
	fr = cJSON_GetObjectItemCaseSensitive(root, "frame");
	if (fr && (r = tpl_parse_frame(fr, &tp->frame, name, eb)))
		goto out;
out:
	cJSON_Delete(root);
	return r;
}

int template_load(const char *path, enum template_organ o,
		  struct template_organ_params *tp, struct errbuf *eb)
{
	FILE *f = fopen(path, "rb");
	char *buf;
	long n;
	int r;

	if (!f)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path,
				  strerror(errno));
	if (fseek(f, 0, SEEK_END) || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET)) {
		fclose(f);
		return errbuf_set(eb, -EIO, "%s: cannot read", path);
	}
	if ((unsigned long)n > TEMPLATE_FILE_MAX) {
		fclose(f);
		return errbuf_set(eb, -EINVAL, "%s: %ld bytes, too large", path, n);
	}
	buf = malloc((size_t)n + 1);
	if (!buf) {
		fclose(f);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	if (fread(buf, 1, (size_t)n, f) != (size_t)n) {
		free(buf);
		fclose(f);
		return errbuf_set(eb, -EIO, "%s: short read", path);
	}
	fclose(f);
	r = template_parse_json(buf, (size_t)n, o, tp, path, eb);
	free(buf);
	return r;
}

static cJSON *tpl_vec_json(const double *v)
{
	return cJSON_CreateDoubleArray(v, 3);
}

int template_to_json(const struct template_organ_params *tp, char **out)
{
	cJSON *root = cJSON_CreateObject(), *curves, *fr;

	*out = NULL;
	if (!root)
		return -ENOMEM;
	cJSON_AddStringToObject(root, "organ",
				tp->organ == TEMPLATE_MOUTH ? "mouth" : "eye");
	if (tp->organ == TEMPLATE_MOUTH)
		cJSON_AddBoolToObject(root, "closed", tp->closed);
	curves = cJSON_AddArrayToObject(root, "curves");
	for (uint32_t k = 0; curves && k < tp->ncurves; k++) {
		cJSON *c = cJSON_CreateObject();
		const char *n = annot_curve_name(tp->curves[k].id);

		if (!c)
			break;
		if (tp->organ != TEMPLATE_MOUTH && strrchr(n, '_'))
			n = strrchr(n, '_') + 1;
		else if (tp->closed && tp->curves[k].id == CURVE_MOUTH_MIDDLE1)
			n = "mouth_middle";
		cJSON_AddStringToObject(c, "curve", n);
		cJSON_AddNumberToObject(c, "w_rel", tp->curves[k].w_rel);
		cJSON_AddNumberToObject(c, "h_rel", tp->curves[k].h_rel);
		cJSON_AddItemToArray(curves, c);
	}
	if (tp->frame.L > 0 && (fr = cJSON_AddObjectToObject(root, "frame"))) {
		cJSON_AddItemToObject(fr, "c", tpl_vec_json(tp->frame.c));
		cJSON_AddItemToObject(fr, "x", tpl_vec_json(tp->frame.x));
		cJSON_AddItemToObject(fr, "y", tpl_vec_json(tp->frame.y));
		cJSON_AddItemToObject(fr, "z", tpl_vec_json(tp->frame.z));
		cJSON_AddNumberToObject(fr, "L", tp->frame.L);
	}
	*out = cJSON_PrintUnformatted(root);
	cJSON_Delete(root);
	return *out ? 0 : -ENOMEM;
}

/* Is curve c one of the loaded model's templates? */
static int tparam_curve_loaded(const struct annotations *a, enum annot_curve c)
{
	if (!a)
		return 1;
	if (c == CURVE_MOUTH_MIDDLE2 && a->mouth_closed)
		return 0;
	return a->curves[c].n > 0;
}

int template_param_check(const char *target, const char *name, double value,
			 const struct annotations *a, struct errbuf *eb)
{
	int c = annot_curve_parse(target);
	double lo, hi;

	if (c >= 0) {
		if (strcmp(name, "w_rel") && strcmp(name, "h_rel"))
			return errbuf_set(eb, -EINVAL, "template curve %s has no parameter '%s' "
					  "(its parameters: w_rel, h_rel in [%g, %g])", target,
					  name, -TEMPLATE_REL_MAX, TEMPLATE_REL_MAX);
		if (!tparam_curve_loaded(a, (enum annot_curve)c))
			return errbuf_set(eb, -EINVAL, "template curve %s is not in the loaded "
					  "model's templates (%s)", target,
					  c == CURVE_MOUTH_MIDDLE2 && a->mouth_closed ?
					  "a closed mouth has one middle curve, mouth_middle1" :
					  "its annotations have no such contour");
		lo = -TEMPLATE_REL_MAX;
		hi = TEMPLATE_REL_MAX;
	} else {
		int o;

		for (o = 0; o < TEMPLATE_ORGANS; o++)
			if (!strcmp(target, template_organ_name((enum template_organ)o)))
				break;
		if (o == TEMPLATE_ORGANS)
			return errbuf_set(eb, -EINVAL, "template '%s' does not exist: a curve "
					  "(mouth_upper1, mouth_upper2, mouth_middle1, "
					  "mouth_middle2, mouth_lower, eye_right_upper, "
					  "eye_right_lower, eye_left_upper, eye_left_lower) with "
					  "w_rel or h_rel, or an organ (mouth, eye_right, eye_left) "
					  "with l_scale", target);
		if (strcmp(name, "l_scale"))
			return errbuf_set(eb, -EINVAL, "template organ %s has no parameter '%s' "
					  "(its parameter: l_scale in [%g, %g]; w_rel and h_rel "
					  "belong to its curves)", target, name, DEFORM_BOUND_LMIN,
					  DEFORM_BOUND_LMAX);
		if (a) {
			struct template_organ_params tp;

			template_init(&tp, (enum template_organ)o, a->mouth_closed);
			for (uint32_t k = 0; k < tp.ncurves; k++)
				if (!tparam_curve_loaded(a, tp.curves[k].id))
					return errbuf_set(eb, -EINVAL, "template organ %s is not in "
							  "the loaded model's templates (no %s "
							  "contour)", target,
							  annot_curve_name(tp.curves[k].id));
		}
		lo = DEFORM_BOUND_LMIN;
		hi = DEFORM_BOUND_LMAX;
	}
	if (!isfinite(value))
		return errbuf_set(eb, -EINVAL, "template %s.%s: %.9g is not a finite number "
				  "(allowed: [%g, %g])", target, name, value, lo, hi);
	if (value < lo || value > hi)
		return errbuf_set(eb, -EINVAL, "template %s.%s: %.9g is outside the allowed range "
				  "[%g, %g]", target, name, value, lo, hi);
	return 0;
}
