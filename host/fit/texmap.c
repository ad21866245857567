/* texmap.c - texture coordinates by base projection + Delaunay/barycentric
 * correction of the feature patch, blended at its edge; full and
 * incremental updates. */
#include "host/fit/texmap.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "host/geom/delaunay.h"

#define TM_NONE     UINT32_MAX
#define TM_BAND     (UINT32_MAX - 1)	/* loc[]: in the blend band */
#define TM_OUT      (UINT32_MAX - 2)	/* loc[]: base mapping only */
#define TM_BARY_EPS 1e-9		/* inside tolerance on barycentrics */
#define TM_MAX_THREADS 8


struct tm_slot {
	uint32_t f[3];		/* feature indices, CCW in pixel space (y down) */
	uint64_t key;		/* sorted triple, for comparing triangulations */
	double k[6];		/* lambda1 = k0 x + k1 y + k2, lambda2 = k3.. */
	double bb[4];		/* xmin ymin xmax ymax */
	uint32_t *verts, n, cap;
	uint8_t alive, hull;	/* hull: has an edge on the convex hull */
};

struct tm_hedge {
	double a[2], ab[2], len2, da[2], db[2];
};

struct texmap {
	uint32_t nverts, ntris;
	const uint32_t *mtris;
	struct project p;
	double inv_w, inv_h;		/* 1 / texture size */
	struct texmap_params tp;
	int ready;
	int defer_corners;		/* texmap_set_defer_corner_uv */

	uint32_t nf;
	struct texmap_feature *f;
	double *fproj, *ftex;		/* 2 * nf */
	uint32_t *vfeat;		/* per vertex: feature index or TM_NONE */

	double *proj, *px;		/* 2 * nverts */
	uint32_t *loc, *lpos;		/* per vertex */

	struct tm_slot *slot;
	uint32_t nslot, capslot;
	uint32_t *dtris, ndtris;	/* current triangulation, feature ids */
	uint32_t *hullnext;		/* per feature: next on the hull or NONE */
	uint32_t nhull;
	uint32_t *hull;
	struct tm_hedge *hedge;
	uint32_t nmerged;

	/* one grid over the patch region: triangle and hull-edge buckets
	 * (rebuilt with the triangulation), vertex lists (kept up to date) */
	double gx0, gy0, ginv, gcell;
	uint32_t gw, gh;
	uint32_t *ct_start, *ct_list, nct;	/* cell -> slots */
	uint32_t *ch_start, *ch_list, nch;	/* cell -> hull edges */
	uint32_t *vhead, *vnext, *vprev, *vcell;

	uint32_t *vt_start, *vt_list;	/* vertex -> mesh triangles */
	uint8_t *seam;
	uint32_t nseam;
	uint32_t *seamlist;

	uint8_t *uq;			/* per vertex: quarter of [0, 1] u is in */
	int linked;			/* slot vertex lists + vertex grid built */
	int link_req;			/* tm_run phase 2: build them */
	uint32_t *stamp, stampv;
	int link_err;
	uint32_t *cand, ncand;
	struct texmap_stats st;
	/* phase 0 work counter, on a cache line of its own */
	char pad0[64];
	uint32_t chunk_next;
	char pad1[64];
};

void texmap_params_default(struct texmap_params *tp, const struct project *p)
{
	double w = p && p->width ? p->width : 1024;

	tp->band_px = fmax(8.0, 0.04 * w);
	tp->threads = 2;
}

static int tm_build_vt(struct texmap *tm)
{
	uint32_t nv = tm->nverts;

	tm->vt_start = calloc((size_t)nv + 1, sizeof(uint32_t));
	tm->vt_list = malloc((size_t)3 * (tm->ntris ? tm->ntris : 1) *
			     sizeof(uint32_t));
	if (!tm->vt_start || !tm->vt_list)
		return -ENOMEM;
	for (size_t i = 0; i < 3 * (size_t)tm->ntris; i++)
		tm->vt_start[tm->mtris[i] + 1]++;
	for (uint32_t v = 0; v < nv; v++)
		tm->vt_start[v + 1] += tm->vt_start[v];
	{
		uint32_t *fill = malloc((size_t)nv * sizeof(uint32_t));

		if (!fill)
			return -ENOMEM;
		memcpy(fill, tm->vt_start, (size_t)nv * sizeof(uint32_t));
		for (size_t i = 0; i < 3 * (size_t)tm->ntris; i++)
			tm->vt_list[fill[tm->mtris[i]]++] = (uint32_t)(i / 3);
		free(fill);
	}
	return 0;
}

struct texmap *texmap_new(const struct mesh *m, const struct project *p,
			  const struct texmap_params *tp, struct errbuf *eb)
{
	struct texmap *tm;
	size_t nv;

	if (!m || !p || m->nverts == 0 || !m->pos || (m->ntris && !m->tris)) {
		errbuf_set(eb, -EINVAL, "texmap: empty mesh");
		errno = EINVAL;
		return NULL;
	}
	if (p->width == 0 || p->height == 0) {
		errbuf_set(eb, -EINVAL, "texmap: texture size %ux%u", p->width,
			   p->height);
		errno = EINVAL;
		return NULL;
	}
	tm = calloc(1, sizeof(*tm));
	if (!tm)
		goto nomem;
	nv = m->nverts;
	tm->nverts = m->nverts;
	tm->ntris = m->ntris;
	tm->mtris = m->tris;
	tm->p = *p;
	tm->inv_w = 1.0 / p->width;
	tm->inv_h = 1.0 / p->height;
	if (tp)
		tm->tp = *tp;
	else
		texmap_params_default(&tm->tp, p);
	if (!(tm->tp.band_px >= 0) || !isfinite(tm->tp.band_px))
		tm->tp.band_px = 0;
	if (tm->tp.threads < 1)
		tm->tp.threads = 1;
	if (tm->tp.threads > TM_MAX_THREADS)
		tm->tp.threads = TM_MAX_THREADS;
	tm->proj = malloc(2 * nv * sizeof(double));
	tm->px = malloc(2 * nv * sizeof(double));
	tm->loc = malloc(nv * sizeof(uint32_t));
	tm->lpos = malloc(nv * sizeof(uint32_t));
	tm->vfeat = malloc(nv * sizeof(uint32_t));
	tm->vnext = malloc(nv * sizeof(uint32_t));
	tm->vprev = malloc(nv * sizeof(uint32_t));
	tm->vcell = malloc(nv * sizeof(uint32_t));
	tm->stamp = calloc(nv, sizeof(uint32_t));
	tm->cand = malloc(nv * sizeof(uint32_t));
	tm->seam = calloc(tm->ntris ? tm->ntris : 1, 1);
	tm->uq = calloc(nv, 1);
	if (!tm->uq || !tm->proj || !tm->px || !tm->loc || !tm->lpos || !tm->vfeat ||
	    !tm->vnext || !tm->vprev || !tm->vcell || !tm->stamp ||
	    !tm->cand || !tm->seam || tm_build_vt(tm))
		goto nomem;
	for (size_t i = 0; i < nv; i++)
		tm->vfeat[i] = TM_NONE;
	return tm;
nomem:
	texmap_free(tm);
	errbuf_set(eb, -ENOMEM, "texmap: out of memory for %u vertices",
		   m->nverts);
	errno = ENOMEM;
	return NULL;
}

static void tm_free_slots(struct texmap *tm)
{
	for (uint32_t i = 0; i < tm->nslot; i++)
		free(tm->slot[i].verts);
	free(tm->slot);
	tm->slot = NULL;
	tm->nslot = tm->capslot = 0;
}

static void tm_free_grid(struct texmap *tm)
{
	free(tm->ct_start);
	free(tm->ct_list);
	free(tm->ch_start);
	free(tm->ch_list);
	tm->ct_start = tm->ct_list = tm->ch_start = tm->ch_list = NULL;
}

void texmap_free(struct texmap *tm)
{
	if (!tm)
		return;
	tm_free_slots(tm);
	tm_free_grid(tm);
	free(tm->f);
	free(tm->fproj);
	free(tm->ftex);
	free(tm->vfeat);
	free(tm->proj);
	free(tm->px);
	free(tm->loc);
	free(tm->lpos);
	free(tm->dtris);
	free(tm->hullnext);
	free(tm->hull);
	free(tm->hedge);
	free(tm->vhead);
	free(tm->vnext);
	free(tm->vprev);
	free(tm->vcell);
	free(tm->vt_start);
	free(tm->vt_list);
	free(tm->seam);
	free(tm->uq);
	free(tm->seamlist);
	free(tm->stamp);
	free(tm->cand);
	free(tm);
}

void texmap_set_project(struct texmap *tm, const struct project *p)
{
	tm->p = *p;
	tm->inv_w = 1.0 / p->width;
	tm->inv_h = 1.0 / p->height;
	tm->ready = 0;
}

int texmap_set_features(struct texmap *tm, const struct texmap_feature *f,
			uint32_t n, struct errbuf *eb)
{
	struct texmap_feature *nf;
	double *fp, *ft;
	uint32_t *hn;

	if (n < 3)
		return errbuf_set(eb, -EINVAL,
				  "texmap: %u correspondences, at least 3 needed", n);
	if (n > TEXMAP_MAX_FEATURES)
		return errbuf_set(eb, -EINVAL,
				  "texmap: %u correspondences, at most %u", n,
				  TEXMAP_MAX_FEATURES);
	for (uint32_t i = 0; i < n; i++) {
		if (f[i].vertex >= tm->nverts)
			return errbuf_set(eb, -EINVAL,
					  "texmap: correspondence %u: vertex %u out of range (%u vertices)",
					  i, f[i].vertex, tm->nverts);
		if (!isfinite(f[i].px[0]) || !isfinite(f[i].px[1]))
			return errbuf_set(eb, -EINVAL,
					  "texmap: correspondence %u: texture point is not finite",
					  i);
	}
	for (uint32_t i = 0; i < tm->nf; i++)
		tm->vfeat[tm->f[i].vertex] = TM_NONE;
	for (uint32_t i = 0; i < n; i++) {
		if (tm->vfeat[f[i].vertex] != TM_NONE) {
			uint32_t j = tm->vfeat[f[i].vertex];
			for (uint32_t k = 0; k < n; k++)
				tm->vfeat[f[k].vertex] = TM_NONE;
			return errbuf_set(eb, -EINVAL,
					  "texmap: correspondences %u and %u both use vertex %u",
					  j, i, f[i].vertex);
		}
		tm->vfeat[f[i].vertex] = i;
	}
	nf = malloc(n * sizeof(*nf));
	fp = malloc(2 * n * sizeof(double));
	ft = malloc(2 * n * sizeof(double));
	hn = malloc(n * sizeof(uint32_t));
	if (!nf || !fp || !ft || !hn) {
		free(nf);
		free(fp);
		free(ft);
		free(hn);
		for (uint32_t k = 0; k < n; k++)
			tm->vfeat[f[k].vertex] = TM_NONE;
		tm->nf = 0;
		return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	memcpy(nf, f, n * sizeof(*nf));
	free(tm->f);
	free(tm->fproj);
	free(tm->ftex);
	free(tm->hullnext);
	tm->f = nf;
	tm->fproj = fp;
	tm->ftex = ft;
	tm->hullnext = hn;
	tm->nf = n;
	tm->ready = 0;
	return 0;
}

/* ---- per-vertex evaluation ------------------------------------------- */

static void tm_slot_setup(struct texmap *tm, struct tm_slot *s)
{
	const double *A = tm->fproj + 2 * s->f[0], *B = tm->fproj + 2 * s->f[1],
		     *C = tm->fproj + 2 * s->f[2];
	double bx = B[0] - A[0], by = B[1] - A[1];
	double cx = C[0] - A[0], cy = C[1] - A[1];
	double det = bx * cy - by * cx;
	uint32_t a = s->f[0], b = s->f[1], c = s->f[2], t;

	/* l1 = ((x-Ax) cy - (y-Ay) cx) / det, l2 = (bx (y-Ay) - by (x-Ax)) / det */
	s->k[0] = cy / det;
	s->k[1] = -cx / det;
	s->k[2] = -(A[0] * s->k[0] + A[1] * s->k[1]);
	s->k[3] = -by / det;
	s->k[4] = bx / det;
	s->k[5] = -(A[0] * s->k[3] + A[1] * s->k[4]);
	s->bb[0] = fmin(A[0], fmin(B[0], C[0]));
	s->bb[1] = fmin(A[1], fmin(B[1], C[1]));
	s->bb[2] = fmax(A[0], fmax(B[0], C[0]));
	s->bb[3] = fmax(A[1], fmax(B[1], C[1]));
	if (a > b) { t = a; a = b; b = t; }
	if (b > c) { t = b; b = c; c = t; }
	if (a > b) { t = a; a = b; b = t; }
	s->key = ((uint64_t)a << 42) | ((uint64_t)b << 21) | c;
	s->hull = tm->hullnext[s->f[0]] == s->f[1] ||
		  tm->hullnext[s->f[1]] == s->f[2] ||
		  tm->hullnext[s->f[2]] == s->f[0] ||
		  tm->hullnext[s->f[1]] == s->f[0] ||
		  tm->hullnext[s->f[2]] == s->f[1] ||
		  tm->hullnext[s->f[0]] == s->f[2];
}

static uint32_t tm_cell(const struct texmap *tm, double x, double y)
{
	double fx = (x - tm->gx0) * tm->ginv, fy = (y - tm->gy0) * tm->ginv;

	if (!(fx >= 0 && fy >= 0 && fx < tm->gw && fy < tm->gh))
		return TM_NONE;
	return (uint32_t)fy * tm->gw + (uint32_t)fx;
}

/* Locates (x, y) and writes its corrected pixel; returns the loc value. */
static uint32_t tm_eval(const struct texmap *tm, uint32_t v, uint32_t cell,
			double *out)
{
	const double *q = tm->proj + 2 * (size_t)v;
	double x = q[0], y = q[1], best = INFINITY, bs = 0;
	uint32_t fi = tm->vfeat[v], beste = TM_NONE;

	if (cell == TM_NONE) {
		out[0] = x;
		out[1] = y;
		return TM_OUT;
	}
	for (uint32_t i = tm->ct_start[cell]; i < tm->ct_start[cell + 1]; i++) {
		uint32_t si = tm->ct_list[i];
		const struct tm_slot *s = &tm->slot[si];
		double l1 = s->k[0] * x + s->k[1] * y + s->k[2];
		double l2 = s->k[3] * x + s->k[4] * y + s->k[5];
		double l0 = 1.0 - l1 - l2;

		if (l0 < -TM_BARY_EPS || l1 < -TM_BARY_EPS || l2 < -TM_BARY_EPS)
			continue;
		if (fi != TM_NONE) {
			out[0] = tm->f[fi].px[0];
			out[1] = tm->f[fi].px[1];
		} else {
			const double *A = tm->ftex + 2 * s->f[0],
				     *B = tm->ftex + 2 * s->f[1],
				     *C = tm->ftex + 2 * s->f[2];
			out[0] = l0 * A[0] + l1 * B[0] + l2 * C[0];
			out[1] = l0 * A[1] + l1 * B[1] + l2 * C[1];
		}
		return si;
	}
	if (fi != TM_NONE) {	/* a merged duplicate still gets its mark */
		out[0] = tm->f[fi].px[0];
		out[1] = tm->f[fi].px[1];
		return TM_OUT;
	}
	for (uint32_t i = tm->ch_start[cell]; i < tm->ch_start[cell + 1]; i++) {
		const struct tm_hedge *e = &tm->hedge[tm->ch_list[i]];
		double dx = x - e->a[0], dy = y - e->a[1];
		double s = (dx * e->ab[0] + dy * e->ab[1]) / e->len2, d2;

		s = s < 0 ? 0 : s > 1 ? 1 : s;
		dx -= s * e->ab[0];
		dy -= s * e->ab[1];
		d2 = dx * dx + dy * dy;
		if (d2 < best) {
			best = d2;
			bs = s;
			beste = tm->ch_list[i];
		}
	}
	if (beste != TM_NONE && best < tm->tp.band_px * tm->tp.band_px) {
		const struct tm_hedge *e = &tm->hedge[beste];
		double r = best / (tm->tp.band_px * tm->tp.band_px);
		double w = (1 - r) * (1 - r);

		out[0] = x + w * ((1 - bs) * e->da[0] + bs * e->db[0]);
		out[1] = y + w * ((1 - bs) * e->da[1] + bs * e->db[1]);
		return TM_BAND;
	}
	out[0] = x;
	out[1] = y;
	return TM_OUT;
}

/* ---- triangulation and grid ------------------------------------------ */

static int tm_slot_alloc(struct texmap *tm, uint32_t *id)
{
	for (uint32_t i = 0; i < tm->nslot; i++) {
		if (!tm->slot[i].alive && !tm->slot[i].verts) {
			*id = i;
			return 0;
		}
	}
	if (tm->nslot == tm->capslot) {
		uint32_t nc = tm->capslot ? 2 * tm->capslot : 64;
		struct tm_slot *s = realloc(tm->slot, nc * sizeof(*s));

		if (!s)
			return -ENOMEM;
		tm->slot = s;
		tm->capslot = nc;
	}
	*id = tm->nslot++;
	memset(&tm->slot[*id], 0, sizeof(struct tm_slot));
	return 0;
}

static int tm_slot_push(struct tm_slot *s, uint32_t v, uint32_t *pos)
{
	if (s->n == s->cap) {
		uint32_t nc = s->cap ? 2 * s->cap : 16;
		uint32_t *nv = realloc(s->verts, nc * sizeof(uint32_t));

		if (!nv)
			return -ENOMEM;
		s->verts = nv;
		s->cap = nc;
	}
	*pos = s->n;
	s->verts[s->n++] = v;
	return 0;
}

/* Hull edge data and the per-feature hull successor from d. */
static int tm_set_hull(struct texmap *tm, const struct delaunay *d)
{
	struct tm_hedge *he = malloc(d->nhull * sizeof(*he));
	uint32_t *h = malloc(d->nhull * sizeof(uint32_t));

	if (!he || !h) {
		free(he);
		free(h);
		return -ENOMEM;
	}
	for (uint32_t i = 0; i < tm->nf; i++)
		tm->hullnext[i] = TM_NONE;
	for (uint32_t k = 0; k < d->nhull; k++) {
		uint32_t a = d->hull[k], b = d->hull[(k + 1) % d->nhull];
		const double *A = tm->fproj + 2 * a, *B = tm->fproj + 2 * b;

		h[k] = a;
		tm->hullnext[a] = b;
		he[k].a[0] = A[0];
		he[k].a[1] = A[1];
		he[k].ab[0] = B[0] - A[0];
		he[k].ab[1] = B[1] - A[1];
		he[k].len2 = he[k].ab[0] * he[k].ab[0] + he[k].ab[1] * he[k].ab[1];
		for (int j = 0; j < 2; j++) {
			he[k].da[j] = tm->ftex[2 * a + j] - A[j];
			he[k].db[j] = tm->ftex[2 * b + j] - B[j];
		}
	}
	free(tm->hedge);
	free(tm->hull);
	tm->hedge = he;
	tm->hull = h;
	tm->nhull = d->nhull;
	return 0;
}

/* Cell range of a box, clamped; returns 0 if the box misses the grid. */
static int tm_cells(const struct texmap *tm, const double bb[4], double pad,
		    uint32_t r[4])
{
	double x0 = floor((bb[0] - pad - tm->gx0) * tm->ginv);
	double y0 = floor((bb[1] - pad - tm->gy0) * tm->ginv);
	double x1 = floor((bb[2] + pad - tm->gx0) * tm->ginv);
	double y1 = floor((bb[3] + pad - tm->gy0) * tm->ginv);

	if (x1 < 0 || y1 < 0 || x0 >= tm->gw || y0 >= tm->gh)
		return 0;
	r[0] = x0 < 0 ? 0 : (uint32_t)x0;
	r[1] = y0 < 0 ? 0 : (uint32_t)y0;
	r[2] = x1 >= tm->gw ? tm->gw - 1 : (uint32_t)x1;
	r[3] = y1 >= tm->gh ? tm->gh - 1 : (uint32_t)y1;
	return 1;
}

/* Conservative: can cell (cx, cy) overlap triangle s? (No edge line has
 * the whole cell strictly outside; a small slack keeps it conservative.) */
static int tm_cell_meets_tri(const struct texmap *tm, const struct tm_slot *s,
			     uint32_t cx, uint32_t cy)
{
	double h = 0.5 * tm->gcell;
	double mx = tm->gx0 + (cx + 0.5) * tm->gcell, my = tm->gy0 + (cy + 0.5) * tm->gcell;
	const double *P[3] = {tm->fproj + 2 * s->f[0], tm->fproj + 2 * s->f[1],
			      tm->fproj + 2 * s->f[2]};
	double area = (P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) -
		      (P[1][1] - P[0][1]) * (P[2][0] - P[0][0]);
	double sg = area > 0 ? 1 : -1;

	for (int k = 0; k < 3; k++) {
		const double *a = P[k], *b = P[(k + 1) % 3];
		double ex = b[0] - a[0], ey = b[1] - a[1];
		double val = sg * (ex * (my - a[1]) - ey * (mx - a[0]));
		double reach = (fabs(ex) + fabs(ey)) * h * (1 + 1e-9) + 1e-9 * (fabs(ex) + fabs(ey));

		if (val + reach < 0)
			return 0;
	}
	return 1;
}

/* Conservative: can a point of cell (cx, cy) lie within band of edge e? */
static int tm_cell_near_edge(const struct texmap *tm, const struct tm_hedge *e,
			     uint32_t cx, uint32_t cy, double band)
{
	double mx = tm->gx0 + (cx + 0.5) * tm->gcell, my = tm->gy0 + (cy + 0.5) * tm->gcell;
	double dx = mx - e->a[0], dy = my - e->a[1];
	double s = (dx * e->ab[0] + dy * e->ab[1]) / e->len2, lim;

	s = s < 0 ? 0 : s > 1 ? 1 : s;
	dx -= s * e->ab[0];
	dy -= s * e->ab[1];
	lim = band + 0.7072 * tm->gcell + 1e-9 * band;
	return dx * dx + dy * dy <= lim * lim;
}

/* Rebuilds the cell buckets of triangles and hull edges (tens to hundreds
 * of items: cheap). */
static int tm_bucket(struct texmap *tm)
{
	uint32_t ncell = tm->gw * tm->gh, r[4];
	uint32_t *ts = calloc(ncell + 1, sizeof(uint32_t));
	uint32_t *hs = calloc(ncell + 1, sizeof(uint32_t));
	uint32_t *tl = NULL, *hl = NULL, nt = 0, nh = 0;
	double band = tm->tp.band_px;

	if (!ts || !hs)
		goto nomem;
	for (int pass = 0; pass < 2; pass++) {
		for (uint32_t i = 0; i < tm->nslot; i++) {
			const struct tm_slot *s = &tm->slot[i];

			if (!s->alive || !tm_cells(tm, s->bb, 0, r))
				continue;
			for (uint32_t cy = r[1]; cy <= r[3]; cy++)
				for (uint32_t cx = r[0]; cx <= r[2]; cx++) {
					uint32_t c = cy * tm->gw + cx;
					if (!tm_cell_meets_tri(tm, s, cx, cy))
						continue;
					if (pass == 0)
						ts[c + 1]++;
					else
						tl[ts[c]++] = i;
				}
		}
		for (uint32_t k = 0; band > 0 && k < tm->nhull; k++) {
			const struct tm_hedge *e = &tm->hedge[k];
			double bb[4] = {fmin(e->a[0], e->a[0] + e->ab[0]),
					fmin(e->a[1], e->a[1] + e->ab[1]),
					fmax(e->a[0], e->a[0] + e->ab[0]),
					fmax(e->a[1], e->a[1] + e->ab[1])};

			if (!tm_cells(tm, bb, band, r))
				continue;
			for (uint32_t cy = r[1]; cy <= r[3]; cy++)
				for (uint32_t cx = r[0]; cx <= r[2]; cx++) {
					uint32_t c = cy * tm->gw + cx;
					if (!tm_cell_near_edge(tm, e, cx, cy, band))
						continue;
					if (pass == 0)
						hs[c + 1]++;
					else
						hl[hs[c]++] = k;
				}
		}
		if (pass == 0) {
			for (uint32_t c = 0; c < ncell; c++) {
				ts[c + 1] += ts[c];
				hs[c + 1] += hs[c];
			}
			nt = ts[ncell];
			nh = hs[ncell];
			tl = malloc((nt ? nt : 1) * sizeof(uint32_t));
			hl = malloc((nh ? nh : 1) * sizeof(uint32_t));
			if (!tl || !hl)
				goto nomem;
		}
	}
	/* the fill pass advanced the starts by one cell: shift back */
	memmove(ts + 1, ts, ncell * sizeof(uint32_t));
	memmove(hs + 1, hs, ncell * sizeof(uint32_t));
	ts[0] = hs[0] = 0;
	tm_free_grid(tm);
	tm->ct_start = ts;
	tm->ct_list = tl;
	tm->ch_start = hs;
	tm->ch_list = hl;
	tm->nct = nt;
	tm->nch = nh;
	return 0;
nomem:
	free(ts);
	free(hs);
	free(tl);
	free(hl);
	return -ENOMEM;
}

/* Feature projections and unwrapped texture positions. */
static void tm_feature_proj(struct texmap *tm, const struct mesh *m,
			    uint32_t i)
{
	double *q = tm->fproj + 2 * i;

	project_point(&tm->p, m->pos + 3 * (size_t)tm->f[i].vertex, q);
	tm->ftex[2 * i] = project_unwrap_near(&tm->p, tm->f[i].px[0], q[0]);
	tm->ftex[2 * i + 1] = tm->f[i].px[1];
}

static int tm_triangulate(struct texmap *tm, struct delaunay *d,
			  struct errbuf *eb)
{
	int r = delaunay_build(d, tm->fproj, tm->nf, eb);

	if (r == -EDOM)
		return errbuf_set(eb, -EINVAL,
				  "texmap: the projected feature vertices are collinear");
	if (r == -EINVAL)
		return errbuf_set(eb, -EINVAL,
				  "texmap: fewer than 3 distinct projected feature vertices");
	return r;
}

/* ---- full pass ---------------------------------------------------------- */

struct tm_job {
	struct texmap *tm;
	struct mesh *m;
	uint32_t v0, v1;
	int phase;
	uint32_t nseam;
	uint32_t t0, t1;	/* phase 2: mesh triangles for the seam pass */
	uint32_t nin, nband;	/* phase 0: inside / band vertices */
	int link;		/* phase 2: build the incremental lists too */
} __attribute__((aligned(64)));	/* one cache line per job */

static void tm_write_uv(struct texmap *tm, struct mesh *m, uint32_t v)
{
	double *o = tm->px + 2 * (size_t)v;

	if (tm->p.wraps && !(o[0] >= 0 && o[0] < tm->p.width))
		o[0] = project_wrap_x(&tm->p, o[0]);
	float u = (float)(o[0] * tm->inv_w);
	uint32_t q = (uint32_t)(u * 4.0f);

	m->uv[2 * (size_t)v] = u;
	m->uv[2 * (size_t)v + 1] = (float)(1.0 - o[1] * tm->inv_h);
	tm->uq[v] = (uint8_t)(q > 3 ? 3 : q);
}

/* Seam test of mesh triangle t; with corner_uv present writes its corners. */
static int tm_tri_uv(const struct texmap *tm, struct mesh *m, uint32_t t)
{
	const uint32_t *v = tm->mtris + 3 * (size_t)t;

	if (!m->corner_uv) {
		/* corners in the same or adjacent quarters of [0, 1] are less
		 * than 0.5 apart: the exact test only where the quarters are
		 * farther apart (uq is 1 byte a vertex: stays in cache) */
		int qa = tm->uq[v[0]], qb = tm->uq[v[1]], qc = tm->uq[v[2]];
		int lo = qa < qb ? qa : qb, hi = qa < qb ? qb : qa;

		lo = qc < lo ? qc : lo;
		hi = qc > hi ? qc : hi;
		if (!tm->p.wraps || hi - lo < 2)
			return 0;
	}
	const float *a = m->uv + 2 * (size_t)v[0], *b = m->uv + 2 * (size_t)v[1],
		    *c = m->uv + 2 * (size_t)v[2];
	int seam = tm->p.wraps && (fabsf(a[0] - b[0]) > 0.5f ||
				   fabsf(a[0] - c[0]) > 0.5f ||
				   fabsf(b[0] - c[0]) > 0.5f);

	if (m->corner_uv) {
		float *o = m->corner_uv + 6 * (size_t)t;

		o[0] = a[0]; o[1] = a[1];
		o[2] = b[0]; o[3] = b[1];
		o[4] = c[0]; o[5] = c[1];
		if (seam) {	/* unwrap to the first corner's side */
			o[2] += roundf(a[0] - b[0]);
			o[4] += roundf(a[0] - c[0]);
		}
	}
	return seam;
}

static void tm_vgrid_link(struct texmap *tm, uint32_t v);

/* which == 0: per-triangle vertex lists; which == 1: the vertex grid. */
static void tm_link_all(struct texmap *tm, struct mesh *m, uint32_t which)
{
	const uint32_t *loc = tm->loc;
	uint32_t nv = m->nverts;

	if (which == 1) {
		for (uint32_t v = 0; v < nv; v++) {
			const double *q = tm->proj + 2 * (size_t)v;

			tm->vcell[v] = tm_cell(tm, q[0], q[1]);
			tm_vgrid_link(tm, v);
		}
		return;
	}
	for (uint32_t v = 0; v < nv; v++) {
		uint32_t l = loc[v];

		if (l < TM_OUT && tm_slot_push(&tm->slot[l], v, &tm->lpos[v]))
			tm->link_err = 1;
	}
}

/* Vertices per projection block: projected, then evaluated while the block
 * is still in cache. */
#define TM_BLOCK 512
#define TM_CHUNK (8 * TM_BLOCK)	/* vertices a thread takes at a time */

static void *tm_worker(void *arg)
{
	struct tm_job *j = arg;
	struct texmap *tm = j->tm;
	struct mesh *m = j->m;
	const uint32_t v0 = j->v0, v1 = j->v1;

	if (j->phase == 2) {
		uint8_t *seam = tm->seam;
		uint32_t ns = 0;

		if (j->link)
			tm_link_all(tm, m, v0);
		for (uint32_t t = j->t0; t < j->t1; t++) {
			uint8_t sv = (uint8_t)tm_tri_uv(tm, m, t);

			seam[t] = sv;
			ns += sv;
		}
		j->nseam = ns;
	} else if (j->phase == 0) {
		uint32_t nin = 0, nband = 0;

		/* chunks handed out in turn: the threads finish together even
		 * where the patch (the costly vertices) is unevenly spread */
		for (;;) {
			uint32_t c0 = __atomic_fetch_add(&tm->chunk_next, TM_CHUNK,
							 __ATOMIC_RELAXED);
			uint32_t c1;

			if (c0 < v0 || c0 >= v1)
				break;
			c1 = v1 - c0 < TM_CHUNK ? v1 : c0 + TM_CHUNK;
			for (uint32_t b = c0; b < c1; b += TM_BLOCK) {
				uint32_t e = c1 - b < TM_BLOCK ? c1 : b + TM_BLOCK;

				project_points(&tm->p, m->pos + 3 * (size_t)b, e - b,
					       tm->proj + 2 * (size_t)b);
				for (uint32_t v = b; v < e; v++) {
					const double *q = tm->proj + 2 * (size_t)v;
					uint32_t c = tm_cell(tm, q[0], q[1]);
					uint32_t l = tm_eval(tm, v, c, tm->px + 2 * (size_t)v);

					tm->loc[v] = l;	/* vcell: in tm_link */
					nin += l < TM_OUT;
					nband += l == TM_BAND;
					tm_write_uv(tm, m, v);
				}
			}
		}
		j->nin = nin;
		j->nband = nband;
	} else {
		uint8_t *seam = tm->seam;
		uint32_t ns = 0;	/* local: the job structs share cache lines */

		for (uint32_t t = v0; t < v1; t++) {
			uint8_t sv = (uint8_t)tm_tri_uv(tm, m, t);

			seam[t] = sv;
			ns += sv;
		}
		j->nseam = ns;
	}
	return NULL;
}

/* Phase 0: vertices [0, n) projected and evaluated; phase 1: seam pass
 * over triangles [0, n); phase 2: the incremental lists (if tm->link_req)
 * beside the seam pass over triangles [0, n) (n = 0: lists only). */
static void tm_run(struct texmap *tm, struct mesh *m, int phase, uint32_t n)
{
	struct tm_job jobs[TM_MAX_THREADS];
	pthread_t th[TM_MAX_THREADS];
	int nt = n < 4096 ? 1 : tm->tp.threads, started[TM_MAX_THREADS] = {0};

	if (phase == 2) {
		/* job 0 fills the slot lists, job 1 the vertex grid; each then
		 * does half of the seam pass */
		uint32_t half = n / 2;

		nt = 2;
		jobs[0] = (struct tm_job){tm, m, 0, tm->nverts, phase, 0, 0, half, 0, 0,
					  tm->link_req};
		jobs[1] = (struct tm_job){tm, m, 1, tm->nverts, phase, 0, half, n, 0, 0,
					  tm->link_req};
	} else if (phase == 0) {
		tm->chunk_next = 0;	/* every job takes chunks of [0, n) */
		for (int i = 0; i < nt; i++)
			jobs[i] = (struct tm_job){tm, m, 0, n, phase, 0, 0, 0, 0, 0, 0};
	} else {
		for (int i = 0; i < nt; i++)
			jobs[i] = (struct tm_job){tm, m, (uint32_t)((uint64_t)n * i / nt),
						  (uint32_t)((uint64_t)n * (i + 1) / nt),
						  phase, 0, 0, 0, 0, 0, 0};
	}
	if (tm->tp.threads < 2 || (phase == 2 && !tm->link_req && n < 4096)) {
		for (int i = 0; i < nt; i++)
			tm_worker(&jobs[i]);
	} else {
		for (int i = 1; i < nt; i++)
			started[i] = pthread_create(&th[i], NULL, tm_worker, &jobs[i]) == 0;
		tm_worker(&jobs[0]);
		for (int i = 1; i < nt; i++) {
			if (started[i])
				pthread_join(th[i], NULL);
			else
				tm_worker(&jobs[i]);	/* no thread: do it here */
		}
	}
	if (phase == 0) {
		tm->st.ninside = tm->st.nband = 0;
		for (int i = 0; i < nt; i++) {
			tm->st.ninside += jobs[i].nin;
			tm->st.nband += jobs[i].nband;
		}
	}
	if (phase >= 1 && n) {
		tm->nseam = 0;
		for (int i = 0; i < nt; i++)
			tm->nseam += jobs[i].nseam;
	}
}

static void tm_vgrid_link(struct texmap *tm, uint32_t v)
{
	uint32_t c = tm->vcell[v];

	tm->vprev[v] = TM_NONE;
	if (c == TM_NONE) {
		tm->vnext[v] = TM_NONE;
		return;
	}
	tm->vnext[v] = tm->vhead[c];
	if (tm->vhead[c] != TM_NONE)
		tm->vprev[tm->vhead[c]] = v;
	tm->vhead[c] = v;
}

static void tm_vgrid_unlink(struct texmap *tm, uint32_t v)
{
	uint32_t c = tm->vcell[v];

	if (c == TM_NONE)
		return;
	if (tm->vprev[v] != TM_NONE)
		tm->vnext[tm->vprev[v]] = tm->vnext[v];
	else
		tm->vhead[c] = tm->vnext[v];
	if (tm->vnext[v] != TM_NONE)
		tm->vprev[tm->vnext[v]] = tm->vprev[v];
}

static int tm_install(struct texmap *tm, const struct delaunay *d)
{
	tm_free_slots(tm);
	for (uint32_t t = 0; t < d->ntris; t++) {
		uint32_t id;
		struct tm_slot *s;

		if (tm_slot_alloc(tm, &id))
			return -ENOMEM;
		s = &tm->slot[id];
		s->f[0] = d->tris[3 * t];
		s->f[1] = d->tris[3 * t + 1];
		s->f[2] = d->tris[3 * t + 2];
		s->alive = 1;
		tm_slot_setup(tm, s);
	}
	return 0;
}

int texmap_full(struct texmap *tm, struct mesh *m, struct errbuf *eb)
{
	struct delaunay d;
	double bb[4] = {INFINITY, INFINITY, -INFINITY, -INFINITY}, span, pad;
	uint32_t ncell;
	int r;

	tm->ready = 0;
	if (tm->nf < 3)
		return errbuf_set(eb, -EINVAL, "texmap: no correspondences set");
	if (m->nverts != tm->nverts || m->ntris != tm->ntris)
		return errbuf_set(eb, -EINVAL, "texmap: mesh changed size");
	if (!m->uv) {
		m->uv = malloc(2 * (size_t)m->nverts * sizeof(float));
		if (!m->uv)
			return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	for (uint32_t i = 0; i < tm->nf; i++)
		tm_feature_proj(tm, m, i);
	r = tm_triangulate(tm, &d, eb);
	if (r)
		return r;
	tm->nmerged = d.nmerged;
	if ((r = tm_set_hull(tm, &d)) || (r = tm_install(tm, &d))) {
		delaunay_free(&d);
		return errbuf_set(eb, r, "texmap: out of memory");
	}
	free(tm->dtris);
	tm->dtris = d.tris;
	tm->ndtris = d.ntris;
	d.tris = NULL;
	delaunay_free(&d);
	/* grid over the patch plus band plus room for moving features */
	for (uint32_t i = 0; i < tm->nf; i++) {
		bb[0] = fmin(bb[0], tm->fproj[2 * i]);
		bb[1] = fmin(bb[1], tm->fproj[2 * i + 1]);
		bb[2] = fmax(bb[2], tm->fproj[2 * i]);
		bb[3] = fmax(bb[3], tm->fproj[2 * i + 1]);
	}
	span = fmax(bb[2] - bb[0], bb[3] - bb[1]);
	pad = tm->tp.band_px + 0.25 * span + 1.0;
	tm->gx0 = bb[0] - pad;
	tm->gy0 = bb[1] - pad;
	/* about one cell per 16 vertices (1024 .. 65536 cells): cells small
	 * against the triangles, so most hold one or two candidates */
	{
		double cells = fmin(65536.0, fmax(1024.0, m->nverts / 16.0));
		tm->gcell = sqrt((bb[2] - bb[0] + 2 * pad) * (bb[3] - bb[1] + 2 * pad) / cells);
	}
	tm->ginv = 1.0 / tm->gcell;
	tm->gw = (uint32_t)ceil((bb[2] - bb[0] + 2 * pad) * tm->ginv) + 1;
	tm->gh = (uint32_t)ceil((bb[3] - bb[1] + 2 * pad) * tm->ginv) + 1;
	ncell = tm->gw * tm->gh;
	free(tm->vhead);
	tm->vhead = malloc(ncell * sizeof(uint32_t));
	if (!tm->vhead || tm_bucket(tm))
		return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	for (uint32_t c = 0; c < ncell; c++)
		tm->vhead[c] = TM_NONE;
	tm_run(tm, m, 0, m->nverts);
	/* the seam pass; the per-triangle vertex lists and the vertex grid
	 * that only the incremental updates need wait for their first use */
	if (tm->defer_corners && m->corner_uv) {
		/* not kept up to date by a full pass: drop rather than go stale */
		free(m->corner_uv);
		m->corner_uv = NULL;
	}
	tm->link_req = 0;
	tm->linked = 0;
	tm_run(tm, m, 1, m->ntris);
	if (tm->nseam && !m->corner_uv && !tm->defer_corners) {
		m->corner_uv = malloc(6 * (size_t)m->ntris * sizeof(float));
		if (!m->corner_uv)
			return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
		tm_run(tm, m, 1, m->ntris);
	}
	tm->st.nfeatures = tm->nf;
	tm->st.nmerged = tm->nmerged;
	tm->st.ndelaunay = tm->ndtris;
	tm->st.nseam = tm->nseam;
	tm->st.tris_changed = tm->ndtris;
	tm->st.verts_recomputed = m->nverts;
	tm->ready = 1;
	return 0;
}

/* ---- incremental updates ----------------------------------------------- */

static void tm_cand_add(struct texmap *tm, uint32_t v)
{
	if (tm->stamp[v] != tm->stampv) {
		tm->stamp[v] = tm->stampv;
		tm->cand[tm->ncand++] = v;
	}
}

static void tm_query_box(struct texmap *tm, const double bb[4], double pad)
{
	uint32_t r[4];

	if (!tm_cells(tm, bb, pad, r))
		return;
	for (uint32_t cy = r[1]; cy <= r[3]; cy++)
		for (uint32_t cx = r[0]; cx <= r[2]; cx++)
			for (uint32_t v = tm->vhead[cy * tm->gw + cx]; v != TM_NONE;
			     v = tm->vnext[v])
				tm_cand_add(tm, v);
}

static void tm_slot_remove_vertex(struct texmap *tm, uint32_t v)
{
	uint32_t l = tm->loc[v];
	struct tm_slot *s;
	uint32_t last;

	if (l >= TM_OUT || !tm->slot[l].alive)
		return;
	s = &tm->slot[l];
	last = s->verts[--s->n];
	s->verts[tm->lpos[v]] = last;
	tm->lpos[last] = tm->lpos[v];
	tm->loc[v] = TM_OUT;
}

static void tm_slot_kill(struct texmap *tm, uint32_t i)
{
	struct tm_slot *s = &tm->slot[i];

	for (uint32_t k = 0; k < s->n; k++) {
		tm_cand_add(tm, s->verts[k]);
		tm->loc[s->verts[k]] = TM_OUT;
	}
	if (s->hull)
		tm_query_box(tm, s->bb, tm->tp.band_px);
	free(s->verts);
	s->verts = NULL;
	s->n = s->cap = 0;
	s->alive = 0;
}

static int tm_cmp_u64(const void *a, const void *b)
{
	uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;

	return x < y ? -1 : x > y;
}

/* Do all feature projections stay well inside the grid? */
static int tm_inside_grid(const struct texmap *tm)
{
	double pad = tm->tp.band_px;

	for (uint32_t i = 0; i < tm->nf; i++) {
		double x = tm->fproj[2 * i], y = tm->fproj[2 * i + 1];

		if (x - pad < tm->gx0 || y - pad < tm->gy0 ||
		    x + pad >= tm->gx0 + tm->gw * tm->gcell ||
		    y + pad >= tm->gy0 + tm->gh * tm->gcell)
			return 0;
	}
	return 1;
}

/* Applies a new triangulation d of the (already updated) feature
 * projections; fchanged marks features whose projection or texture changed;
 * extra vertices (moved, or whose marking changed) are recomputed too. */
static int tm_apply(struct texmap *tm, struct mesh *m, struct delaunay *d,
		    const uint8_t *fchanged, const uint32_t *extra,
		    uint32_t nextra)
{
	uint64_t *keys = malloc((d->ntris ? d->ntris : 1) * 2 * sizeof(uint64_t));
	uint8_t *matched = calloc(d->ntris ? d->ntris : 1, 1);
	uint32_t changed = 0;
	int r = -ENOMEM;

	if (!keys || !matched)
		goto out;
	if (++tm->stampv == 0) {
		memset(tm->stamp, 0, tm->nverts * sizeof(uint32_t));
		tm->stampv = 1;
	}
	tm->ncand = 0;
	for (uint32_t i = 0; i < nextra; i++) {
		uint32_t v = extra[i];

		tm_cand_add(tm, v);
		tm_slot_remove_vertex(tm, v);
		tm_vgrid_unlink(tm, v);
		project_point(&tm->p, m->pos + 3 * (size_t)v, tm->proj + 2 * (size_t)v);
		tm->vcell[v] = tm_cell(tm, tm->proj[2 * (size_t)v],
				       tm->proj[2 * (size_t)v + 1]);
		tm_vgrid_link(tm, v);
	}
	for (uint32_t t = 0; t < d->ntris; t++) {
		uint32_t a = d->tris[3 * t], b = d->tris[3 * t + 1],
			 c = d->tris[3 * t + 2], x;
		if (a > b) { x = a; a = b; b = x; }
		if (b > c) { x = b; b = c; c = x; }
		if (a > b) { x = a; a = b; b = x; }
		keys[2 * t] = ((uint64_t)a << 42) | ((uint64_t)b << 21) | c;
		keys[2 * t + 1] = t;
	}
	qsort(keys, d->ntris, 2 * sizeof(uint64_t), tm_cmp_u64);
	for (uint32_t i = 0; i < tm->nslot; i++) {
		struct tm_slot *s = &tm->slot[i];
		uint64_t *hit;
		int keep;

		if (!s->alive)
			continue;
		hit = bsearch(&s->key, keys, d->ntris, 2 * sizeof(uint64_t),
			      tm_cmp_u64);
		keep = hit && !fchanged[s->f[0]] && !fchanged[s->f[1]] &&
		       !fchanged[s->f[2]];
		if (keep) {
			matched[hit[1]] = 1;
		} else {
			tm_slot_kill(tm, i);
			changed++;
		}
	}
	if ((r = tm_set_hull(tm, d)))
		goto out;
	for (uint32_t i = 0; i < tm->nslot; i++)
		if (tm->slot[i].alive)
			tm_slot_setup(tm, &tm->slot[i]);	/* hull flags */
	for (uint32_t t = 0; t < d->ntris; t++) {
		uint32_t id;
		struct tm_slot *s;

		if (matched[t])
			continue;
		if ((r = tm_slot_alloc(tm, &id)))
			goto out;
		s = &tm->slot[id];
		memcpy(s->f, d->tris + 3 * t, 3 * sizeof(uint32_t));
		s->alive = 1;
		tm_slot_setup(tm, s);
		tm_query_box(tm, s->bb, s->hull ? tm->tp.band_px : 0);
		changed++;
	}
	if ((r = tm_bucket(tm)))
		goto out;
	for (uint32_t i = 0; i < tm->ncand; i++) {
		uint32_t v = tm->cand[i], l;

		tm_slot_remove_vertex(tm, v);
		l = tm_eval(tm, v, tm->vcell[v], tm->px + 2 * (size_t)v);
		tm->loc[v] = l;
		if (l < TM_OUT && (r = tm_slot_push(&tm->slot[l], v, &tm->lpos[v]))) {
			tm->loc[v] = TM_OUT;
			goto out;
		}
		tm_write_uv(tm, m, v);
	}
	for (uint32_t i = 0; i < tm->ncand; i++) {
		uint32_t v = tm->cand[i];

		for (uint32_t k = tm->vt_start[v]; k < tm->vt_start[v + 1]; k++) {
			uint32_t t = tm->vt_list[k];
			int s = tm_tri_uv(tm, m, t);

			tm->nseam += (uint32_t)s - tm->seam[t];
			tm->seam[t] = (uint8_t)s;
		}
	}
	if (tm->nseam && !m->corner_uv && !tm->defer_corners) {
		m->corner_uv = malloc(6 * (size_t)m->ntris * sizeof(float));
		if (!m->corner_uv)
			goto out;
		tm_run(tm, m, 1, m->ntris);
	}
	free(tm->dtris);
	tm->dtris = d->tris;
	tm->ndtris = d->ntris;
	d->tris = NULL;
	tm->nmerged = d->nmerged;
	tm->st.ndelaunay = tm->ndtris;
	tm->st.nmerged = tm->nmerged;
	tm->st.nseam = tm->nseam;
	tm->st.tris_changed = changed;
	tm->st.verts_recomputed = tm->ncand;
	r = 0;
out:
	free(keys);
	free(matched);
	if (r)
		tm->ready = 0;	/* inconsistent: the next call must be full */
	return r;
}

/* Builds the per-triangle vertex lists and the vertex grid after a full
 * pass (two serial loops, side by side), once. */
static int tm_link(struct texmap *tm, struct mesh *m, struct errbuf *eb)
{
	if (tm->linked)
		return 0;
	tm->link_err = 0;
	tm->link_req = 1;
	tm_run(tm, m, 2, 0);
	tm->link_req = 0;
	if (tm->link_err) {
		tm->ready = 0;
		return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	tm->linked = 1;
	return 0;
}

int texmap_move_feature(struct texmap *tm, struct mesh *m, uint32_t idx,
			const double px[2], uint32_t vertex, struct errbuf *eb)
{
	struct texmap_feature old;
	double oldp[2], oldt[2];
	struct delaunay d;
	uint8_t *fch;
	uint32_t extra[2];
	int r;

	if (!tm->ready)
		return errbuf_set(eb, -EINVAL, "texmap: no full mapping yet");
	if (idx >= tm->nf)
		return errbuf_set(eb, -EINVAL, "texmap: feature %u of %u", idx,
				  tm->nf);
	if (!isfinite(px[0]) || !isfinite(px[1]))
		return errbuf_set(eb, -EINVAL,
				  "texmap: feature %u: texture point is not finite", idx);
	if (vertex >= tm->nverts)
		return errbuf_set(eb, -EINVAL,
				  "texmap: feature %u: vertex %u out of range", idx,
				  vertex);
	if (vertex != tm->f[idx].vertex && tm->vfeat[vertex] != TM_NONE)
		return errbuf_set(eb, -EINVAL,
				  "texmap: vertex %u is already feature %u", vertex,
				  tm->vfeat[vertex]);
	if ((r = tm_link(tm, m, eb)))
		return r;
	old = tm->f[idx];
	memcpy(oldp, tm->fproj + 2 * idx, sizeof(oldp));
	memcpy(oldt, tm->ftex + 2 * idx, sizeof(oldt));
	tm->f[idx].px[0] = px[0];
	tm->f[idx].px[1] = px[1];
	tm->f[idx].vertex = vertex;
	tm_feature_proj(tm, m, idx);
	if (!tm_inside_grid(tm)) {
		tm->vfeat[old.vertex] = TM_NONE;
		tm->vfeat[vertex] = idx;
		return texmap_full(tm, m, eb);
	}
	r = tm_triangulate(tm, &d, eb);
	if (r) {
		tm->f[idx] = old;
		memcpy(tm->fproj + 2 * idx, oldp, sizeof(oldp));
		memcpy(tm->ftex + 2 * idx, oldt, sizeof(oldt));
		return r;
	}
	fch = calloc(tm->nf, 1);
	if (!fch) {
		delaunay_free(&d);
		return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	fch[idx] = 1;
	tm->vfeat[old.vertex] = TM_NONE;
	tm->vfeat[vertex] = idx;
	extra[0] = vertex;
	extra[1] = old.vertex;
	r = tm_apply(tm, m, &d, fch, extra, vertex == old.vertex ? 1 : 2);
	free(fch);
	delaunay_free(&d);
	if (r)
		return errbuf_set(eb, r, "texmap: out of memory");
	return 0;
}

int texmap_update_vertices(struct texmap *tm, struct mesh *m,
			   const uint32_t *verts, uint32_t n, struct errbuf *eb)
{
	struct delaunay d;
	uint8_t *fch;
	double *saved;
	int r;

	if (!tm->ready)
		return errbuf_set(eb, -EINVAL, "texmap: no full mapping yet");
	for (uint32_t i = 0; i < n; i++) {
		if (verts[i] >= tm->nverts)
			return errbuf_set(eb, -EINVAL,
					  "texmap: moved vertex %u out of range", verts[i]);
		if (!isfinite(m->pos[3 * (size_t)verts[i]]) ||
		    !isfinite(m->pos[3 * (size_t)verts[i] + 1]) ||
		    !isfinite(m->pos[3 * (size_t)verts[i] + 2]))
			return errbuf_set(eb, -EINVAL,
					  "texmap: moved vertex %u is not finite", verts[i]);
	}
	if ((r = tm_link(tm, m, eb)))
		return r;
	fch = calloc(tm->nf, 1);
	saved = malloc(4 * (size_t)tm->nf * sizeof(double));
	if (!fch || !saved) {
		free(fch);
		free(saved);
		return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	memcpy(saved, tm->fproj, 2 * (size_t)tm->nf * sizeof(double));
	memcpy(saved + 2 * tm->nf, tm->ftex, 2 * (size_t)tm->nf * sizeof(double));
	for (uint32_t i = 0; i < n; i++) {
		uint32_t fi = tm->vfeat[verts[i]];

		if (fi != TM_NONE) {
			fch[fi] = 1;
			tm_feature_proj(tm, m, fi);
		}
	}
	if (!tm_inside_grid(tm)) {
		free(fch);
		free(saved);
		return texmap_full(tm, m, eb);
	}
	r = tm_triangulate(tm, &d, eb);
	if (r) {
		memcpy(tm->fproj, saved, 2 * (size_t)tm->nf * sizeof(double));
		memcpy(tm->ftex, saved + 2 * tm->nf,
		       2 * (size_t)tm->nf * sizeof(double));
		free(fch);
		free(saved);
		return r;
	}
	r = tm_apply(tm, m, &d, fch, verts, n);
	delaunay_free(&d);
	free(fch);
	free(saved);
	if (r)
		return errbuf_set(eb, r, "texmap: out of memory");
	return 0;
}

void texmap_set_defer_corner_uv(struct texmap *tm, int defer)
{
	tm->defer_corners = defer != 0;
}

int texmap_write_corner_uv(struct texmap *tm, struct mesh *m, struct errbuf *eb)
{
	if (!tm->ready)
		return errbuf_set(eb, -EINVAL, "texmap: no full mapping yet");
	if (m->ntris != tm->ntris || m->nverts != tm->nverts)
		return errbuf_set(eb, -EINVAL, "texmap: mesh changed size");
	if (!tm->nseam && !m->corner_uv)
		return 0;
	if (!m->corner_uv) {
		m->corner_uv = malloc(6 * (size_t)m->ntris * sizeof(float));
		if (!m->corner_uv)
			return errbuf_set(eb, -ENOMEM, "texmap: out of memory");
	}
	tm_run(tm, m, 1, m->ntris);
	return 0;
}

const double *texmap_pixels(const struct texmap *tm)
{
	return tm->px;
}

const double *texmap_projected(const struct texmap *tm)
{
	return tm->proj;
}

const uint32_t *texmap_delaunay(const struct texmap *tm, uint32_t *ntris)
{
	*ntris = tm->ready ? tm->ndtris : 0;
	return tm->ready ? tm->dtris : NULL;
}

const uint32_t *texmap_seam_tris(const struct texmap *tm, uint32_t *n)
{
	struct texmap *w = (struct texmap *)tm;	/* cache only */
	uint32_t k = 0;

	free(w->seamlist);
	w->seamlist = malloc((tm->nseam ? tm->nseam : 1) * sizeof(uint32_t));
	if (!w->seamlist) {
		*n = 0;
		return NULL;
	}
	for (uint32_t t = 0; t < tm->ntris && k < tm->nseam; t++)
		if (tm->seam[t])
			w->seamlist[k++] = t;
	*n = k;
	return w->seamlist;
}

void texmap_get_stats(const struct texmap *tm, struct texmap_stats *st)
{
	*st = tm->st;
	st->nfeatures = tm->nf;
}
