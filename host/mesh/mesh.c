/* mesh.c - allocation, copying, validation, bounds, scaling and normals of the triangle mesh. */
#include "host/mesh/mesh.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int mesh_alloc(struct mesh *m, uint32_t nverts, uint32_t ntris)
{
	memset(m, 0, sizeof(*m));
	if (nverts > MESH_MAX_VERTS || ntris > MESH_MAX_TRIS)
		return -EINVAL;
	m->pos = calloc((size_t)nverts * 3 + 1, sizeof(float));
	m->tris = calloc((size_t)ntris * 3 + 1, sizeof(uint32_t));
	if (!m->pos || !m->tris) {
		mesh_free(m);
		return -ENOMEM;
	}
	m->nverts = nverts;
	m->ntris = ntris;
	return 0;
}

void mesh_free(struct mesh *m)
{
	if (!m)
		return;
	free(m->pos);
	free(m->tris);
	free(m->uv);
	free(m->corner_uv);
	memset(m, 0, sizeof(*m));
}

static void *dup_array(const void *src, size_t bytes)
{
	void *p = malloc(bytes ? bytes : 1);

	if (p && bytes)
		memcpy(p, src, bytes);
	return p;
}

int mesh_copy(struct mesh *dst, const struct mesh *src)
{
	int rc = mesh_alloc(dst, src->nverts, src->ntris);

	if (rc)
		return rc;
	memcpy(dst->pos, src->pos, (size_t)src->nverts * 3 * sizeof(float));
	memcpy(dst->tris, src->tris, (size_t)src->ntris * 3 * sizeof(uint32_t));
	dst->unit_mm = src->unit_mm;
	if (src->uv && !(dst->uv = dup_array(src->uv, (size_t)src->nverts * 2 * sizeof(float))))
		goto err;
	if (src->corner_uv &&
	    !(dst->corner_uv = dup_array(src->corner_uv, (size_t)src->ntris * 6 * sizeof(float))))
		goto err;
	return 0;
err:
	mesh_free(dst);
	return -ENOMEM;
}

int mesh_validate(const struct mesh *m, struct errbuf *eb)
{
	if (m->nverts > MESH_MAX_VERTS || m->ntris > MESH_MAX_TRIS)
		return errbuf_set(eb, -EINVAL, "mesh: impossible counts (%u vertices, %u triangles)",
				  m->nverts, m->ntris);
	if ((m->nverts && !m->pos) || (m->ntris && !m->tris))
		return errbuf_set(eb, -EINVAL, "mesh: missing arrays");
	for (uint32_t i = 0; i < m->nverts * 3; i++)
		if (!isfinite(m->pos[i]))
			return errbuf_set(eb, -EINVAL, "mesh: vertex %u has a non-finite coordinate",
					  i / 3);
	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *v = m->tris + 3 * t;

		for (int k = 0; k < 3; k++)
			if (v[k] >= m->nverts)
				return errbuf_set(eb, -EINVAL,
						  "mesh: triangle %u index %u out of range (%u vertices)",
						  t, v[k], m->nverts);
		if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
			return errbuf_set(eb, -EINVAL, "mesh: triangle %u is degenerate (%u %u %u)",
					  t, v[0], v[1], v[2]);
	}
	if (m->uv)
		for (uint32_t i = 0; i < m->nverts * 2; i++)
			if (!isfinite(m->uv[i]))
				return errbuf_set(eb, -EINVAL, "mesh: vertex %u has a non-finite uv", i / 2);
	if (m->corner_uv)
		for (uint32_t i = 0; i < m->ntris * 6; i++)
			if (!isfinite(m->corner_uv[i]))
				return errbuf_set(eb, -EINVAL, "mesh: triangle %u has a non-finite corner uv",
						  i / 6);
	return 0;
}

void mesh_bounds(const struct mesh *m, float min[3], float max[3])
{
	for (int k = 0; k < 3; k++) {
		min[k] = m->nverts ? INFINITY : 0;
		max[k] = m->nverts ? -INFINITY : 0;
	}
	for (uint32_t i = 0; i < m->nverts; i++)
		for (int k = 0; k < 3; k++) {
			float x = m->pos[3 * i + k];

			if (x < min[k])
				min[k] = x;
			if (x > max[k])
				max[k] = x;
		}
}

int mesh_scale(struct mesh *m, float sx, float sy, float sz)
{
	float s[3] = { sx, sy, sz };

	for (int k = 0; k < 3; k++)
		if (!isfinite(s[k]) || s[k] <= 0)
			return -EINVAL;
	for (uint32_t i = 0; i < m->nverts; i++)
		for (int k = 0; k < 3; k++)
			m->pos[3 * i + k] *= s[k];
	return 0;
}

int mesh_scale_to(struct mesh *m, float height, float width)
{
	float mn[3], mx[3], sx = 1, sy = 1;

	if (!m->nverts)
		return -EINVAL;
	mesh_bounds(m, mn, mx);
	if (width > 0) {
		if (!(mx[0] - mn[0] > 0))
			return -EINVAL;
		sx = width / (mx[0] - mn[0]);
	}
	if (height > 0) {
		if (!(mx[1] - mn[1] > 0))
			return -EINVAL;
		sy = height / (mx[1] - mn[1]);
	}
	return mesh_scale(m, sx, sy, 0.5f * (sx + sy));
}

void mesh_vertex_normals(const struct mesh *m, float *out)
{
	memset(out, 0, (size_t)m->nverts * 3 * sizeof(float));
	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *v = m->tris + 3 * t;
		const float *a = m->pos + 3 * v[0], *b = m->pos + 3 * v[1], *c = m->pos + 3 * v[2];
		float e1[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] };
		float e2[3] = { c[0] - a[0], c[1] - a[1], c[2] - a[2] };
		float n[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
			       e1[0] * e2[1] - e1[1] * e2[0] };

		for (int k = 0; k < 3; k++)
			for (int j = 0; j < 3; j++)
				out[3 * v[k] + j] += n[j];
	}
	for (uint32_t i = 0; i < m->nverts; i++) {
		float *n = out + 3 * i;
		float l = sqrtf(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);

		if (l > 0 && isfinite(l)) {
			n[0] /= l;
			n[1] /= l;
			n[2] /= l;
		} else {
			n[0] = 0;
			n[1] = 0;
			n[2] = 1;
		}
	}
}

void mesh_corner_uv(const struct mesh *m, uint32_t t, int k, float out[2])
{
	if (m->corner_uv) {
		out[0] = m->corner_uv[6 * t + 2 * k];
		out[1] = m->corner_uv[6 * t + 2 * k + 1];
	} else if (m->uv) {
		uint32_t v = m->tris[3 * t + k];

		out[0] = m->uv[2 * v];
		out[1] = m->uv[2 * v + 1];
	} else {
		out[0] = 0;
		out[1] = 0;
	}
}
