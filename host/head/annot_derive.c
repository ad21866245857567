/* annot_derive.c - organ contour loops from the 68 landmarks: shortest edge paths through them. */
#include "host/head/annot_derive.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct graph {
	uint32_t *start;	/* nverts + 1 */
	uint32_t *adj;
};

static int graph_build(const struct mesh *m, struct graph *g)
{
	uint32_t *deg = calloc((size_t)m->nverts + 1, sizeof(uint32_t));

	g->start = calloc((size_t)m->nverts + 1, sizeof(uint32_t));
	g->adj = malloc(((size_t)m->ntris * 6 + 1) * sizeof(uint32_t));
	if (!deg || !g->start || !g->adj) {
		free(deg);
		free(g->start);
		free(g->adj);
		return -ENOMEM;
	}
	for (size_t c = 0; c < (size_t)m->ntris * 3; c++)
		deg[m->tris[c]] += 2;
	for (uint32_t v = 0; v < m->nverts; v++)
		g->start[v + 1] = g->start[v] + deg[v];
	memset(deg, 0, (size_t)m->nverts * sizeof(uint32_t));
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			uint32_t a = m->tris[3 * t + k], b = m->tris[3 * t + (k + 1) % 3];

			g->adj[g->start[a] + deg[a]++] = b;
			g->adj[g->start[b] + deg[b]++] = a;
		}
	free(deg);
	return 0;
}

static float dist(const struct mesh *m, uint32_t a, uint32_t b)
{
	const float *p = m->pos + 3 * a, *q = m->pos + 3 * b;
	float dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];

	return sqrtf(dx * dx + dy * dy + dz * dz);
}

struct heap {
	uint32_t *v;
	float *k;
	size_t n;
};

static void heap_push(struct heap *h, uint32_t v, float k)
{
	size_t i = h->n++;

	while (i && h->k[(i - 1) / 2] > k) {
		h->v[i] = h->v[(i - 1) / 2];
		h->k[i] = h->k[(i - 1) / 2];
		i = (i - 1) / 2;
	}
	h->v[i] = v;
	h->k[i] = k;
}

static uint32_t heap_pop(struct heap *h, float *key)
{
	uint32_t top = h->v[0], v = h->v[--h->n];
	float k = h->k[h->n];
	size_t i = 0;

	*key = h->k[0];
	for (;;) {
		size_t c = 2 * i + 1;

		if (c >= h->n)
			break;
		if (c + 1 < h->n && h->k[c + 1] < h->k[c])
			c++;
		if (h->k[c] >= k)
			break;
		h->v[i] = h->v[c];
		h->k[i] = h->k[c];
		i = c;
	}
	if (h->n) {
		h->v[i] = v;
		h->k[i] = k;
	}
	return top;
}

struct work {
	const struct mesh *m;
	struct graph g;
	float *d;
	uint32_t *prev;
	struct heap h;
	float centre[3], radius;
};

static int inside(const struct work *w, uint32_t v)
{
	const float *p = w->m->pos + 3 * v;
	float dx = p[0] - w->centre[0], dy = p[1] - w->centre[1], dz = p[2] - w->centre[2];

	return dx * dx + dy * dy + dz * dz <= w->radius * w->radius;
}

/* Shortest path a -> b; appends it (without a) to out; returns its length or -1. */
static long path(struct work *w, uint32_t a, uint32_t b, uint32_t *out, size_t cap)
{
	const struct mesh *m = w->m;
	long n = 0;

	for (uint32_t v = 0; v < m->nverts; v++) {
		w->d[v] = INFINITY;
		w->prev[v] = UINT32_MAX;
	}
	w->h.n = 0;
	w->d[a] = 0;
	heap_push(&w->h, a, 0);
	while (w->h.n) {
		float k;
		uint32_t u = heap_pop(&w->h, &k);

		if (k > w->d[u])
			continue;
		if (u == b)
			break;
		for (uint32_t e = w->g.start[u]; e < w->g.start[u + 1]; e++) {
			uint32_t v = w->g.adj[e];
			float nd = k + dist(m, u, v);

			if (nd < w->d[v] && inside(w, v)) {
				w->d[v] = nd;
				w->prev[v] = u;
				heap_push(&w->h, v, nd);
			}
		}
	}
	if (!isfinite(w->d[b]))
		return -1;
	for (uint32_t v = b; v != a; v = w->prev[v])
		n++;
	if ((size_t)n > cap)
		return -1;
	long i = n;
	for (uint32_t v = b; v != a; v = w->prev[v])
		out[--i] = v;
	return n;
}

static const int curve_lms[CURVE_COUNT][8] = {
	[CURVE_MOUTH_UPPER1] = { 48, 49, 50, 51, -1 },
	[CURVE_MOUTH_UPPER2] = { 51, 52, 53, 54, -1 },
	[CURVE_MOUTH_MIDDLE1] = { 60, 61, 62, 63, 64, -1 },
	[CURVE_MOUTH_MIDDLE2] = { 64, 65, 66, 67, 60, -1 },
	[CURVE_MOUTH_LOWER] = { 54, 55, 56, 57, 58, 59, 48, -1 },
	[CURVE_EYE_RIGHT_UPPER] = { 36, 37, 38, 39, -1 },
	[CURVE_EYE_RIGHT_LOWER] = { 39, 40, 41, 36, -1 },
	[CURVE_EYE_LEFT_UPPER] = { 42, 43, 44, 45, -1 },
	[CURVE_EYE_LEFT_LOWER] = { 45, 46, 47, 42, -1 },
};

/* The landmark range of the organ a curve belongs to (for the ball). */
static void organ_range(int c, int *lo, int *hi)
{
	if (c <= CURVE_MOUTH_LOWER) {
		*lo = 48;
		*hi = 67;
	} else if (c <= CURVE_EYE_RIGHT_LOWER) {
		*lo = 36;
		*hi = 41;
	} else {
		*lo = 42;
		*hi = 47;
	}
}

int annot_derive_contours(const struct mesh *m, struct annotations *a, struct errbuf *eb)
{
	struct work w = { .m = m };
	size_t cap = (size_t)m->nverts + 1;
	uint32_t *buf = malloc(cap * sizeof(uint32_t));
	int rc = -ENOMEM;

	for (int i = 36; i < ANNOT_LANDMARKS; i++)
		if (a->landmarks[i] == ANNOT_NO_VERTEX || a->landmarks[i] >= m->nverts) {
			free(buf);
			return errbuf_set(eb, -EINVAL,
					  "contours: landmark %d is %s (the eye and mouth landmarks 36..67 are needed)",
					  i, a->landmarks[i] == ANNOT_NO_VERTEX ? "unknown" : "out of range");
		}
	w.d = malloc(cap * sizeof(float));
	w.prev = malloc(cap * sizeof(uint32_t));
	w.h.v = malloc(((size_t)m->ntris * 6 + cap) * sizeof(uint32_t));
	w.h.k = malloc(((size_t)m->ntris * 6 + cap) * sizeof(float));
	if (!buf || !w.d || !w.prev || !w.h.v || !w.h.k || graph_build(m, &w.g))
		goto out;
	for (int c = 0; c < CURVE_COUNT; c++) {
		int lo, hi, nl = 0;
		size_t n = 1;
		float far = 0;

		organ_range(c, &lo, &hi);
		memset(w.centre, 0, sizeof(w.centre));
		for (int i = lo; i <= hi; i++)
			for (int k = 0; k < 3; k++)
				w.centre[k] += m->pos[3 * a->landmarks[i] + k] / (float)(hi - lo + 1);
		for (int i = lo; i <= hi; i++) {
			const float *p = m->pos + 3 * a->landmarks[i];
			float dx = p[0] - w.centre[0], dy = p[1] - w.centre[1], dz = p[2] - w.centre[2];

			far = fmaxf(far, sqrtf(dx * dx + dy * dy + dz * dz));
		}
		w.radius = far * 1.25f + 1e-6f;
		buf[0] = a->landmarks[curve_lms[c][0]];
		for (nl = 1; curve_lms[c][nl] >= 0; nl++) {
			uint32_t from = a->landmarks[curve_lms[c][nl - 1]];
			uint32_t to = a->landmarks[curve_lms[c][nl]];
			long got;

			if (from == to)
				continue;
			got = path(&w, from, to, buf + n, cap - n);
			if (got < 0) {
				rc = errbuf_set(eb, -EINVAL,
						"contours: %s: no mesh path from landmark %d (vertex %u) to %d (vertex %u)",
						annot_curve_name(c), curve_lms[c][nl - 1], from,
						curve_lms[c][nl], to);
				goto out;
			}
			n += (size_t)got;
		}
		if ((rc = annot_set_curve(a, c, buf, (uint32_t)n)))
			goto out;
	}
	a->mouth_closed = a->landmarks[61] == a->landmarks[67] &&
			  a->landmarks[62] == a->landmarks[66] && a->landmarks[63] == a->landmarks[65];
	rc = 0;
out:
	free(buf);
	free(w.d);
	free(w.prev);
	free(w.h.v);
	free(w.h.k);
	free(w.g.start);
	free(w.g.adj);
	return rc;
}
