/* delaunay.c - Bowyer-Watson Delaunay triangulation with ghost triangles
 * and exact predicates. */
#include "host/geom/delaunay.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/geom/predicates.h"

#define DT_GHOST UINT32_MAX
#define DT_NONE  UINT32_MAX

struct dt_tri {
	uint32_t v[3];		/* vertices, CCW; a ghost has v[2] == DT_GHOST */
	uint32_t n[3];		/* n[i]: neighbour across the edge opposite v[i] */
	uint32_t mark;		/* insertion stamp of the last conflict test */
	uint8_t alive, conflict;
};

struct dt {
	const double *xy;
	struct dt_tri *t;
	uint32_t nt, cap, nfree;
	uint32_t *freel;
	uint32_t *stack, *cavity, *bnd;		/* work lists, 3 * cap */
	uint32_t *start;			/* per vertex (+1 for ghost) */
};

static const double *dt_pt(const struct dt *d, uint32_t v)
{
	return d->xy + 2 * (size_t)v;
}

static int dt_grow(struct dt *d)
{
	uint32_t ncap = d->cap ? d->cap * 2 : 64;
	struct dt_tri *t = realloc(d->t, ncap * sizeof(*t));
	uint32_t *f, *s, *c, *b;

	if (!t)
		return -ENOMEM;
	d->t = t;
	f = realloc(d->freel, ncap * sizeof(*f));
	if (!f)
		return -ENOMEM;
	d->freel = f;
	s = realloc(d->stack, ncap * sizeof(*s));
	if (!s)
		return -ENOMEM;
	d->stack = s;
	c = realloc(d->cavity, ncap * sizeof(*c));
	if (!c)
		return -ENOMEM;
	d->cavity = c;
	b = realloc(d->bnd, 3 * ncap * sizeof(*b));
	if (!b)
		return -ENOMEM;
	d->bnd = b;
	d->cap = ncap;
	return 0;
}

static int dt_new_tri(struct dt *d, uint32_t a, uint32_t b, uint32_t c,
		      uint32_t *id)
{
	uint32_t i;
	struct dt_tri *t;

	/* Rotate so that a ghost vertex, if any, is last. */
	while (a == DT_GHOST || b == DT_GHOST) {
		uint32_t x = a;
		a = b;
		b = c;
		c = x;
	}
	if (d->nfree) {
		i = d->freel[--d->nfree];
	} else {
		if (d->nt == d->cap && dt_grow(d))
			return -ENOMEM;
		i = d->nt++;
	}
	t = &d->t[i];
	t->v[0] = a;
	t->v[1] = b;
	t->v[2] = c;
	t->n[0] = t->n[1] = t->n[2] = DT_NONE;
	t->mark = 0;
	t->alive = 1;
	t->conflict = 0;
	*id = i;
	return 0;
}

/* Is p in conflict with triangle t (strictly inside its circumcircle; for a
 * ghost: strictly outside its hull edge, or on the open edge)? */
static int dt_conflict(const struct dt *d, const struct dt_tri *t,
		       const double *p)
{
	const double *a = dt_pt(d, t->v[0]), *b = dt_pt(d, t->v[1]);
	double o;

	if (t->v[2] != DT_GHOST)
		return pred_incircle(a, b, dt_pt(d, t->v[2]), p) > 0;
	o = pred_orient2d(a, b, p);
	if (o > 0)
		return 1;
	if (o < 0)
		return 0;
	/* collinear: inside the open segment a-b? */
	return (p[0] - a[0]) * (p[0] - b[0]) + (p[1] - a[1]) * (p[1] - b[1]) <
	       0;
}

/* Links two triangles sharing the edge a-b. */
static void dt_link(struct dt *d, uint32_t t1, uint32_t t2, uint32_t a,
		    uint32_t b)
{
	struct dt_tri *x = &d->t[t1], *y = &d->t[t2];

	for (int i = 0; i < 3; i++) {
		if (x->v[i] != a && x->v[i] != b)
			x->n[i] = t2;
		if (y->v[i] != a && y->v[i] != b)
			y->n[i] = t1;
	}
}

static int dt_insert(struct dt *d, uint32_t pv, uint32_t stamp)
{
	const double *p = dt_pt(d, pv);
	uint32_t seed = DT_NONE, ns = 0, nc = 0, nb = 0;

	for (uint32_t i = 0; i < d->nt; i++) {
		if (d->t[i].alive && dt_conflict(d, &d->t[i], p)) {
			seed = i;
			break;
		}
	}
	if (seed == DT_NONE)
		return -EDOM;	/* cannot happen with exact predicates */
	d->t[seed].mark = stamp;
	d->t[seed].conflict = 1;
	d->stack[ns++] = seed;
	while (ns) {
		uint32_t ti = d->stack[--ns];

		d->cavity[nc++] = ti;
		for (int e = 0; e < 3; e++) {
			uint32_t nj = d->t[ti].n[e];
			struct dt_tri *nt = &d->t[nj];

			if (nt->mark != stamp) {
				nt->mark = stamp;
				nt->conflict = dt_conflict(d, nt, p);
				if (nt->conflict)
					d->stack[ns++] = nj;
			}
			if (!nt->conflict) {
				/* boundary edge v[e+1] -> v[e+2], outside nj */
				d->bnd[3 * nb] = d->t[ti].v[(e + 1) % 3];
				d->bnd[3 * nb + 1] = d->t[ti].v[(e + 2) % 3];
				d->bnd[3 * nb + 2] = nj;
				nb++;
			}
		}
	}
	for (uint32_t i = 0; i < nc; i++) {
		d->t[d->cavity[i]].alive = 0;
		d->freel[d->nfree++] = d->cavity[i];
	}
	/* New triangles (u, v, p); link through their edges at u and v. */
	for (uint32_t i = 0; i < nb; i++) {
		uint32_t u = d->bnd[3 * i], v = d->bnd[3 * i + 1];
		uint32_t out = d->bnd[3 * i + 2], id;
		int r = dt_new_tri(d, u, v, pv, &id);

		if (r)
			return r;
		dt_link(d, id, out, u, v);
		d->bnd[3 * i + 2] = id;
	}
	/* start[u] = new triangle whose boundary edge starts at u. */
	for (uint32_t i = 0; i < nb; i++) {
		uint32_t u = d->bnd[3 * i];
		d->start[u == DT_GHOST ? 0 : u + 1] = d->bnd[3 * i + 2];
	}
	for (uint32_t i = 0; i < nb; i++) {
		uint32_t v = d->bnd[3 * i + 1], id = d->bnd[3 * i + 2];
		uint32_t next = d->start[v == DT_GHOST ? 0 : v + 1];
		dt_link(d, id, next, v, pv);
	}
	return 0;
}

static int dt_cmp_xy_ctx(const void *a, const void *b, void *ctx)
{
	const double *xy = ctx;
	uint32_t i = *(const uint32_t *)a, j = *(const uint32_t *)b;

	if (xy[2 * i] != xy[2 * j])
		return xy[2 * i] < xy[2 * j] ? -1 : 1;
	if (xy[2 * i + 1] != xy[2 * j + 1])
		return xy[2 * i + 1] < xy[2 * j + 1] ? -1 : 1;
	return i < j ? -1 : (i > j);
}

static void dt_release(struct dt *d)
{
	free(d->t);
	free(d->freel);
	free(d->stack);
	free(d->cavity);
	free(d->bnd);
	free(d->start);
}

static int dt_output(struct dt *d, struct delaunay *out, uint32_t n)
{
	uint32_t nreal = 0, nghost = 0, k = 0, *next, first = DT_NONE;

	for (uint32_t i = 0; i < d->nt; i++) {
		if (!d->t[i].alive)
			continue;
		if (d->t[i].v[2] == DT_GHOST)
			nghost++;
		else
			nreal++;
	}
	out->tris = malloc((size_t)3 * (nreal ? nreal : 1) * sizeof(uint32_t));
	out->hull = malloc((nghost ? nghost : 1) * sizeof(uint32_t));
	next = malloc(n * sizeof(uint32_t));
	if (!out->tris || !out->hull || !next) {
		free(next);
		return -ENOMEM;
	}
	for (uint32_t i = 0; i < d->nt; i++) {
		struct dt_tri *t = &d->t[i];

		if (!t->alive)
			continue;
		if (t->v[2] == DT_GHOST) {
			/* ghost a->b: the counter-clockwise hull goes b -> a */
			next[t->v[1]] = t->v[0];
			first = t->v[1];
			continue;
		}
		memcpy(out->tris + 3 * (size_t)k++, t->v, 3 * sizeof(uint32_t));
	}
	out->ntris = nreal;
	for (uint32_t v = first; k < nreal + nghost; ) {
		out->hull[out->nhull++] = v;
		v = next[v];
		k++;
		if (v == first)
			break;
	}
	free(next);
	return 0;
}

int delaunay_build(struct delaunay *out, const double *xy, uint32_t n,
		   struct errbuf *eb)
{
	struct dt d = {.xy = xy};
	uint32_t *ord = NULL, a, b = DT_NONE, c = DT_NONE, ndist = 0, t0, g[3];
	uint32_t stamp = 1;
	int r;

	memset(out, 0, sizeof(*out));
	if (n < 3)
		return errbuf_set(eb, -EINVAL,
				  "delaunay: %u points, at least 3 needed", n);
	if (n > DELAUNAY_MAX_POINTS)
		return errbuf_set(eb, -EINVAL, "delaunay: %u points, at most %u",
				  n, DELAUNAY_MAX_POINTS);
	for (uint32_t i = 0; i < 2 * n; i++)
		if (!isfinite(xy[i]))
			return errbuf_set(eb, -EINVAL,
					  "delaunay: point %u has a non-finite coordinate",
					  i / 2);
	out->npoints = n;
	out->rep = malloc(n * sizeof(uint32_t));
	ord = malloc(n * sizeof(uint32_t));
	d.start = malloc((n + 1) * sizeof(uint32_t));
	if (!out->rep || !ord || !d.start) {
		r = -ENOMEM;
		goto fail;
	}
	for (uint32_t i = 0; i < n; i++)
		ord[i] = i;
	qsort_r(ord, n, sizeof(*ord), dt_cmp_xy_ctx, (void *)xy);
	for (uint32_t i = 0; i < n; i++) {
		uint32_t k = ord[i];

		if (i && xy[2 * k] == xy[2 * ord[i - 1]] &&
		    xy[2 * k + 1] == xy[2 * ord[i - 1] + 1]) {
			out->rep[k] = out->rep[ord[i - 1]];
			out->nmerged++;
		} else {
			out->rep[k] = k;
			ndist++;
		}
	}
	free(ord);
	ord = NULL;
	if (ndist < 3) {
		r = errbuf_set(eb, -EINVAL,
			       "delaunay: only %u distinct points (of %u)", ndist, n);
		goto fail;
	}
	a = 0;
	for (uint32_t i = 1; i < n && c == DT_NONE; i++) {
		if (out->rep[i] != i)
			continue;
		if (b == DT_NONE)
			b = i;
		else if (pred_orient2d(dt_pt(&d, a), dt_pt(&d, b),
				       dt_pt(&d, i)) != 0)
			c = i;
	}
	if (c == DT_NONE) {
		r = errbuf_set(eb, -EDOM,
			       "delaunay: all %u distinct points are collinear",
			       ndist);
		goto fail;
	}
	if (pred_orient2d(dt_pt(&d, a), dt_pt(&d, b), dt_pt(&d, c)) < 0) {
		uint32_t x = b;
		b = c;
		c = x;
	}
	if ((r = dt_new_tri(&d, a, b, c, &t0)) ||
	    (r = dt_new_tri(&d, b, a, DT_GHOST, &g[0])) ||
	    (r = dt_new_tri(&d, c, b, DT_GHOST, &g[1])) ||
	    (r = dt_new_tri(&d, a, c, DT_GHOST, &g[2])))
		goto fail;
	dt_link(&d, t0, g[0], a, b);
	dt_link(&d, t0, g[1], b, c);
	dt_link(&d, t0, g[2], c, a);
	dt_link(&d, g[0], g[2], a, DT_GHOST);
	dt_link(&d, g[0], g[1], b, DT_GHOST);
	dt_link(&d, g[1], g[2], c, DT_GHOST);
	for (uint32_t i = 1; i < n; i++) {
		if (out->rep[i] != i || i == b || i == c)
			continue;
		if ((r = dt_insert(&d, i, ++stamp)) == -EDOM) {
			r = errbuf_set(eb, -EDOM, "delaunay: point %u not located", i);
			goto fail;
		} else if (r) {
			goto fail;
		}
	}
	if ((r = dt_output(&d, out, n)))
		goto fail;
	dt_release(&d);
	return 0;
fail:
	if (r == -ENOMEM)
		errbuf_set(eb, r, "delaunay: out of memory");
	free(ord);
	dt_release(&d);
	delaunay_free(out);
	return r;
}

void delaunay_free(struct delaunay *d)
{
	if (!d)
		return;
	free(d->tris);
	free(d->rep);
	free(d->hull);
	memset(d, 0, sizeof(*d));
}
