/* session_residual.c - what the GUI shows of a fitted result: per-organ residuals in millimetres and the per-vertex residual field. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/fit/fit_place.h"
#include "host/fit/residual.h"
#include "host/session/session.h"

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

static enum residual_group group_of_vertex(const struct session *s, uint32_t v)
{
	for (uint32_t i = 0; s->has_annot && i < ANNOT_LANDMARKS; i++)
		if (s->annot.landmarks[i] == v)
			return residual_group_of(i);
	return RESIDUAL_OTHER;
}

int session_residuals_mm(const struct session *s,
			 struct session_organ_mm out[RESIDUAL_GROUPS + 1], struct errbuf *eb)
{
	const struct session_result *r = &s->result;
	uint32_t n = s->st.ncorr, *verts = NULL;
	double *px = NULL, *dist = NULL, *sorted = NULL;
	double huber = s->st.stages.huber_mm > 0 ? s->st.stages.huber_mm : FIT_HUBER_MM;
	int rc = 0;

	memset(out, 0, sizeof(*out) * (RESIDUAL_GROUPS + 1));
	if (!r->valid || !r->mesh.nverts)
		return errbuf_set(eb, -EINVAL, "not fitted");
	if (!n)
		return 0;
	verts = malloc(n * sizeof(*verts));
	px = malloc(2 * n * sizeof(*px));
	dist = malloc(n * sizeof(*dist));
	sorted = malloc(n * sizeof(*sorted));
	if (!verts || !px || !dist || !sorted) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto out;
	}
	for (uint32_t i = 0; i < n; i++) {
		if (s->st.corr[i].vertex >= r->mesh.nverts) {
			rc = errbuf_set(eb, -EINVAL, "correspondence %u: vertex %u is not in the "
					"fitted mesh", s->st.corr[i].id, s->st.corr[i].vertex);
			goto out;
		}
		verts[i] = s->st.corr[i].vertex;
		px[2 * i] = s->st.corr[i].x;
		px[2 * i + 1] = s->st.corr[i].y;
	}
	{
		struct fit_ray_stats st;
		if (fit_ray_distances(&r->proj, r->mesh.pos, verts, px, n, huber, &st, dist)) {
			rc = errbuf_set(eb, -EDOM, "a mark has no ray");
			goto out;
		}
	}
	for (int g = 0; g <= RESIDUAL_GROUPS; g++) {
		struct session_organ_mm *o = &out[g];
		uint32_t k = 0;
		double ss = 0;
		for (uint32_t i = 0; i < n; i++) {
			if (g < RESIDUAL_GROUPS && group_of_vertex(s, verts[i]) != (enum residual_group)g)
				continue;
			sorted[k++] = dist[i];
			ss += dist[i] * dist[i];
		}
		if (!k)
			continue;
		qsort(sorted, k, sizeof(double), cmp_double);
		o->n = k;
		o->rms_mm = sqrt(ss / k);
		o->median_mm = k % 2 ? sorted[k / 2] : 0.5 * (sorted[k / 2 - 1] + sorted[k / 2]);
		o->max_mm = sorted[k - 1];
	}
out:
	free(verts);
	free(px);
	free(dist);
	free(sorted);
	return rc;
}

int session_residual_field(const struct session *s, double *field, struct errbuf *eb)
{
	const struct session_result *r = &s->result;
	const struct mesh *m = &r->mesh;
	double w = s->texture.width, h = s->texture.height;

	if (!r->valid || !m->nverts || !m->uv || w <= 0 || h <= 0)
		return errbuf_set(eb, -EINVAL, "not fitted");
	for (uint32_t v = 0; v < m->nverts; v++) {
		double q[2], x, y;
		project_point(&r->proj, &m->pos[3 * v], q);
		x = project_unwrap_near(&r->proj, m->uv[2 * v] * w, q[0]);
		y = (1.0 - m->uv[2 * v + 1]) * h;
		field[v] = hypot(x - q[0], y - q[1]);
		if (!isfinite(field[v]))
			field[v] = 0;
	}
	return 0;
}
