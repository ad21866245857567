/* deform.c - template-driven organ deformation with a compactly supported
 * falloff around the contour. */
#include "host/fit/deform.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEFORM_NONE UINT32_MAX
#define DEFORM_SOFT 0.01	/* weight softening radius, fraction of R */

struct deform_organ {
	struct template_organ_params rest;
	uint32_t ncont;
	uint32_t *cont;		/* contour vertex ids */
	uint32_t *ccurve;	/* curve index of each */
	double *cs;		/* normalised parameter s of each */
	double *disp;		/* 3 * ncont: scratch displacements */
	uint32_t nreg;		/* other vertices following */
	uint32_t *reg;
	uint32_t *wstart;	/* nreg + 1 */
	uint32_t *widx;		/* contour index */
	float *w;		/* normalised weight x falloff */
	uint32_t *moved;	/* cont then reg */
};

struct deform_heap {
	double key;
	uint32_t v;
};

struct deform {
	uint32_t *adj_start, *adj;	/* vertex adjacency of the rest mesh */
	double *dist;
	uint32_t *reach;
	struct deform_heap *heap;
	double snap;		/* 1: contour onto the curves, 0: offsets kept */
	uint32_t nverts;
	float *rest;		/* 3 * nverts */
	uint32_t norgans;
	struct deform_organ *org;
};

static void deform_organ_free(struct deform_organ *o)
{
	free(o->cont);
	free(o->ccurve);
	free(o->cs);
	free(o->disp);
	free(o->reg);
	free(o->wstart);
	free(o->widx);
	free(o->w);
	free(o->moved);
}

void deform_free(struct deform *d)
{
	if (!d)
		return;
	for (uint32_t k = 0; k < d->norgans; k++)
		deform_organ_free(&d->org[k]);
	free(d->org);
	free(d->rest);
	free(d->adj_start);
	free(d->adj);
	free(d->dist);
	free(d->reach);
	free(d->heap);
	free(d);
}

static double deform_d2(const float *a, const float *b)
{
	double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];

	return dx * dx + dy * dy + dz * dz;
}

static int deform_grow_w(struct deform_organ *o, uint32_t n)
{
	uint32_t *a = realloc(o->widx, n * sizeof(uint32_t));
	float *b;

	if (!a)
		return -ENOMEM;
	o->widx = a;
	b = realloc(o->w, n * sizeof(float));
	if (!b)
		return -ENOMEM;
	o->w = b;
	return 0;
}

/* Vertex adjacency (CSR) of the rest mesh's triangles. */
static int deform_adjacency(struct deform *d, const struct mesh *m)
{
	uint32_t nv = m->nverts, *fill;

	d->adj_start = calloc((size_t)nv + 1, sizeof(uint32_t));
	d->adj = malloc(6 * (size_t)(m->ntris ? m->ntris : 1) * sizeof(uint32_t));
	d->dist = malloc(nv * sizeof(double));
	d->reach = malloc(nv * sizeof(uint32_t));
	d->heap = malloc(6 * (size_t)(m->ntris ? m->ntris : 1) * sizeof(struct deform_heap) + 16);
	fill = malloc((size_t)nv * sizeof(uint32_t));
	if (!d->adj_start || !d->adj || !d->dist || !d->reach || !d->heap || !fill) {
		free(fill);
		return -ENOMEM;
	}
	for (size_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++)
			d->adj_start[m->tris[3 * t + k] + 1] += 2;
	for (uint32_t v = 0; v < nv; v++) {
		d->adj_start[v + 1] += d->adj_start[v];
		d->dist[v] = INFINITY;
	}
	memcpy(fill, d->adj_start, (size_t)nv * sizeof(uint32_t));
	for (size_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			uint32_t a = m->tris[3 * t + k];
			d->adj[fill[a]++] = m->tris[3 * t + (k + 1) % 3];
			d->adj[fill[a]++] = m->tris[3 * t + (k + 2) % 3];
		}
	free(fill);
	return 0;
}

static void deform_heap_push(struct deform *d, uint32_t *n, double key, uint32_t v)
{
	uint32_t i = (*n)++;

	while (i > 0) {
		uint32_t p = (i - 1) / 2;
		if (d->heap[p].key <= key)
			break;
		d->heap[i] = d->heap[p];
		i = p;
	}
	d->heap[i].key = key;
	d->heap[i].v = v;
}

static struct deform_heap deform_heap_pop(struct deform *d, uint32_t *n)
{
	struct deform_heap top = d->heap[0], last = d->heap[--(*n)];
	uint32_t i = 0;

	for (;;) {
		uint32_t c = 2 * i + 1;
		if (c >= *n)
			break;
		if (c + 1 < *n && d->heap[c + 1].key < d->heap[c].key)
			c++;
		if (d->heap[c].key >= last.key)
			break;
		d->heap[i] = d->heap[c];
		i = c;
	}
	if (*n)
		d->heap[i] = last;
	return top;
}

/* Shortest edge-path distances from src up to R: d->dist of the reached
 * vertices (listed in d->reach, *nreach of them; the caller resets dist). */
static int deform_dijkstra(struct deform *d, uint32_t src, double R, uint32_t *nreach)
{
	uint32_t nh = 0, nr = 0;

	d->dist[src] = 0;
	d->reach[nr++] = src;
	deform_heap_push(d, &nh, 0, src);
	while (nh) {
		struct deform_heap h = deform_heap_pop(d, &nh);
		const float *p = d->rest + 3 * (size_t)h.v;

		if (h.key > d->dist[h.v])
			continue;
		for (uint32_t i = d->adj_start[h.v]; i < d->adj_start[h.v + 1]; i++) {
			uint32_t u = d->adj[i];
			double nd = h.key + sqrt(deform_d2(p, d->rest + 3 * (size_t)u));

			if (nd >= R || nd >= d->dist[u])
				continue;
			if (d->dist[u] == INFINITY)
				d->reach[nr++] = u;
			d->dist[u] = nd;
			deform_heap_push(d, &nh, nd, u);
		}
	}
	*nreach = nr;
	return 0;
}


static int deform_build_organ(struct deform *d, struct deform_organ *o,
			      const struct annotations *a, double radius_rel,
			      uint8_t *mark, struct errbuf *eb)
{
	const struct template_organ_params *tp = &o->rest;
	uint32_t total = 0, nw = 0, capw;
	double R, R2, soft2;

	if (!(tp->frame.L > 0) || tp->ncurves == 0)
		return errbuf_set(eb, -EINVAL, "deform: %s has no fitted frame",
				  template_organ_name(tp->organ));
	for (uint32_t k = 0; k < tp->ncurves; k++)
		total += a->curves[tp->curves[k].id].n;
	if (total == 0)
		return errbuf_set(eb, -EINVAL, "deform: %s has no contour vertices",
				  template_organ_name(tp->organ));
	o->cont = malloc(total * sizeof(uint32_t));
	o->ccurve = malloc(total * sizeof(uint32_t));
	o->cs = malloc(total * sizeof(double));
	o->disp = malloc(3 * (size_t)total * sizeof(double));
	if (!o->cont || !o->ccurve || !o->cs || !o->disp)
		return -ENOMEM;
	for (uint32_t k = 0; k < tp->ncurves; k++) {
		const struct annot_loop *l = &a->curves[tp->curves[k].id];

		for (uint32_t i = 0; i < l->n; i++) {
			uint32_t v = l->verts[i];
			double p[3], loc[3];

			if (v >= d->nverts)
				return errbuf_set(eb, -EINVAL,
						  "deform: curve %s vertex %u out of range",
						  annot_curve_name(tp->curves[k].id), v);
			if (mark[v])
				continue;	/* shared corner: first curve wins */
			mark[v] = 1;
			for (int j = 0; j < 3; j++)
				p[j] = d->rest[3 * (size_t)v + j];
			template_to_local(&tp->frame, p, loc);
			o->cont[o->ncont] = v;
			o->ccurve[o->ncont] = k;
			o->cs[o->ncont] = fmax(tp->curves[k].s0,
					       fmin(tp->curves[k].s1, loc[0] / tp->frame.L));
			o->ncont++;
		}
	}
	R = radius_rel * tp->frame.L;
	R2 = R * R;
	soft2 = DEFORM_SOFT * DEFORM_SOFT * R2;
	/* region: every other vertex within geodesic distance R (shortest
	 * paths along mesh edges) of a contour vertex; geodesic, so that the
	 * inner surface of one lip does not follow the other lip it touches */
	capw = 1024;
	o->reg = malloc(d->nverts * sizeof(uint32_t));
	o->wstart = malloc(((size_t)d->nverts + 1) * sizeof(uint32_t));
	o->widx = malloc(capw * sizeof(uint32_t));
	o->w = malloc(capw * sizeof(float));
	if (!o->reg || !o->wstart || !o->widx || !o->w)
		return -ENOMEM;
	{
		uint32_t npair = 0, cappair = 4096, *pv = malloc(cappair * sizeof(uint32_t));
		uint32_t *pc = malloc(cappair * sizeof(uint32_t));
		float *pd = malloc(cappair * sizeof(float));
		uint32_t *cnt = calloc((size_t)d->nverts + 1, sizeof(uint32_t));
		uint32_t *ord;
		int r = 0;

		if (!pv || !pc || !pd || !cnt) {
			r = -ENOMEM;
			goto pairs_done;
		}
		for (uint32_t c = 0; c < o->ncont && !r; c++) {
			uint32_t nreach;
			r = deform_dijkstra(d, o->cont[c], R, &nreach);
			for (uint32_t i = 0; i < nreach && !r; i++) {
				uint32_t v = d->reach[i];
				if (mark[v])
					continue;
				if (npair == cappair) {
					uint32_t *a = realloc(pv, 2 * cappair * sizeof(uint32_t));
					uint32_t *b = a ? realloc(pc, 2 * cappair * sizeof(uint32_t)) : NULL;
					float *e = b ? realloc(pd, 2 * cappair * sizeof(float)) : NULL;
					if (a) pv = a;
					if (b) pc = b;
					if (e) pd = e;
					if (!a || !b || !e) {
						r = -ENOMEM;
						break;
					}
					cappair *= 2;
				}
				pv[npair] = v;
				pc[npair] = c;
				pd[npair] = (float)d->dist[v];
				npair++;
				cnt[v + 1]++;
			}
			for (uint32_t i = 0; i < nreach; i++)
				d->dist[d->reach[i]] = INFINITY;
		}
		if (r)
			goto pairs_done;
		for (uint32_t v = 0; v < d->nverts; v++)
			cnt[v + 1] += cnt[v];
		ord = malloc((npair ? npair : 1) * sizeof(uint32_t));
		if (!ord || (npair > capw && (r = deform_grow_w(o, npair)))) {
			free(ord);
			r = r ? r : -ENOMEM;
			goto pairs_done;
		}
		for (uint32_t i = 0; i < npair; i++)
			ord[cnt[pv[i]]++] = i;	/* cnt now holds each row's end */
		for (uint32_t v = 0, i = 0; v < d->nverts; v++) {
			uint32_t first = nw;
			double wsum = 0, dmin = INFINITY;

			for (; i < cnt[v]; i++) {
				uint32_t k = ord[i];
				double r2 = (double)pd[k] * pd[k], q, w;

				if (r2 >= R2)
					continue;
				dmin = fmin(dmin, r2);
				q = 1 - r2 / R2;
				w = q * q / (r2 + soft2);
				o->widx[nw] = pc[k];
				o->w[nw] = (float)w;
				nw++;
				wsum += w;
			}
			if (nw == first)
				continue;
			{
				double q = 1 - dmin / R2, g = q * q;

				for (uint32_t j = first; j < nw; j++)
					o->w[j] = (float)(o->w[j] / wsum * g);
			}
			o->wstart[o->nreg] = first;
			o->reg[o->nreg++] = v;
		}
		free(ord);
pairs_done:
		free(pv);
		free(pc);
		free(pd);
		free(cnt);
		if (r)
			return r;
	}
	o->wstart[o->nreg] = nw;
	o->moved = malloc(((size_t)o->ncont + o->nreg) * sizeof(uint32_t));
	if (!o->moved)
		return -ENOMEM;
	memcpy(o->moved, o->cont, o->ncont * sizeof(uint32_t));
	memcpy(o->moved + o->ncont, o->reg, o->nreg * sizeof(uint32_t));
	/* clear the marks of this organ's contour for the next organ */
	for (uint32_t c = 0; c < o->ncont; c++)
		mark[o->cont[c]] = 0;
	return 0;
}

struct deform *deform_new(const struct mesh *rest, const struct annotations *a,
			  const struct template_organ_params *organs,
			  uint32_t norgans, double radius_rel,
			  struct errbuf *eb)
{
	struct deform *d;
	uint8_t *mark = NULL;
	int r = -ENOMEM;

	if (!rest || !rest->pos || rest->nverts == 0 || !a || !organs ||
	    norgans == 0 || norgans > TEMPLATE_ORGANS) {
		errbuf_set(eb, -EINVAL, "deform: no mesh, annotations or organs");
		errno = EINVAL;
		return NULL;
	}
	if (!(radius_rel > 0) || !isfinite(radius_rel))
		radius_rel = DEFORM_RADIUS_REL;
	d = calloc(1, sizeof(*d));
	if (!d)
		goto fail;
	d->snap = 1.0;
	d->nverts = rest->nverts;
	d->rest = malloc(3 * (size_t)rest->nverts * sizeof(float));
	d->org = calloc(norgans, sizeof(*d->org));
	mark = calloc(rest->nverts, 1);
	if (!d->rest || !d->org || !mark)
		goto fail;
	memcpy(d->rest, rest->pos, 3 * (size_t)rest->nverts * sizeof(float));
	if ((rest->ntris && !rest->tris) || (r = deform_adjacency(d, rest))) {
		r = r ? r : -EINVAL;
		goto fail;
	}
	d->norgans = norgans;
	for (uint32_t k = 0; k < norgans; k++) {
		d->org[k].rest = organs[k];
		r = deform_build_organ(d, &d->org[k], a, radius_rel, mark, eb);
		if (r)
			goto fail;
	}
	free(mark);
	return d;
fail:
	if (r == -ENOMEM)
		errbuf_set(eb, r, "deform: out of memory");
	free(mark);
	deform_free(d);
	errno = -r;
	return NULL;
}

int deform_set_snap(struct deform *d, double snap)
{
	if (!(snap >= 0 && snap <= 1))
		return -EINVAL;
	d->snap = snap;
	return 0;
}

uint32_t deform_region_size(const struct deform *d, uint32_t k)
{
	return k < d->norgans ? d->org[k].ncont + d->org[k].nreg : 0;
}

int deform_apply(struct deform *d, uint32_t k,
		 const struct template_organ_params *params, struct mesh *out,
		 const uint32_t **moved, uint32_t *nmoved, struct errbuf *eb)
{
	struct deform_organ *o;

	if (k >= d->norgans)
		return errbuf_set(eb, -EINVAL, "deform: organ %u of %u", k, d->norgans);
	o = &d->org[k];
	if (!out || out->nverts != d->nverts || !out->pos)
		return errbuf_set(eb, -EINVAL, "deform: output mesh has %u vertices, not %u",
				  out ? out->nverts : 0, d->nverts);
	if (params->organ != o->rest.organ || params->ncurves != o->rest.ncurves)
		return errbuf_set(eb, -EINVAL, "deform: parameters of %s do not match its curves",
				  template_organ_name(params->organ));
	for (uint32_t c = 0; c < params->ncurves; c++)
		if (params->curves[c].id != o->rest.curves[c].id ||
		    !isfinite(params->curves[c].w_rel) ||
		    !isfinite(params->curves[c].h_rel))
			return errbuf_set(eb, -EINVAL, "deform: curve %u parameters unusable", c);
	if (!(params->frame.L > 0) || !isfinite(params->frame.L))
		return errbuf_set(eb, -EINVAL, "deform: half-width L %g unusable",
				  params->frame.L);
	for (uint32_t c = 0; c < o->ncont; c++) {
		uint32_t v = o->cont[c];
		double t[3];

		template_eval(params, o->ccurve[c], o->cs[c], t);
		if (d->snap != 1.0) {
			double r[3];

			template_eval(&o->rest, o->ccurve[c], o->cs[c], r);
			for (int j = 0; j < 3; j++)
				t[j] += (1.0 - d->snap) * (d->rest[3 * (size_t)v + j] - r[j]);
		}
		for (int j = 0; j < 3; j++) {
			o->disp[3 * c + j] = t[j] - d->rest[3 * (size_t)v + j];
			out->pos[3 * (size_t)v + j] = (float)t[j];
		}
	}
	for (uint32_t i = 0; i < o->nreg; i++) {
		uint32_t v = o->reg[i];
		double dx = 0, dy = 0, dz = 0;

		for (uint32_t w = o->wstart[i]; w < o->wstart[i + 1]; w++) {
			const double *dc = o->disp + 3 * o->widx[w];
			dx += o->w[w] * dc[0];
			dy += o->w[w] * dc[1];
			dz += o->w[w] * dc[2];
		}
		out->pos[3 * (size_t)v] = (float)(d->rest[3 * (size_t)v] + dx);
		out->pos[3 * (size_t)v + 1] = (float)(d->rest[3 * (size_t)v + 1] + dy);
		out->pos[3 * (size_t)v + 2] = (float)(d->rest[3 * (size_t)v + 2] + dz);
	}
	if (moved)
		*moved = o->moved;
	if (nmoved)
		*nmoved = o->ncont + o->nreg;
	return 0;
}
