/* mesh_ray.c - ray-triangle intersection and a ray's first hit on a mesh. */
#include "host/mesh/mesh_ray.h"

#include <math.h>

double mesh_ray_triangle(const double o[3], const double d[3], const float *a, const float *b,
			 const float *c, double *u, double *v)
{
	double e1[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] };
	double e2[3] = { c[0] - a[0], c[1] - a[1], c[2] - a[2] };
	double p[3] = { d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2],
			d[0] * e2[1] - d[1] * e2[0] };
	double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2], inv, t[3], q[3];

	if (fabs(det) < 1e-14)
		return -1;
	inv = 1 / det;
	t[0] = o[0] - a[0];
	t[1] = o[1] - a[1];
	t[2] = o[2] - a[2];
	*u = (t[0] * p[0] + t[1] * p[1] + t[2] * p[2]) * inv;
	if (*u < 0 || *u > 1)
		return -1;
	q[0] = t[1] * e1[2] - t[2] * e1[1];
	q[1] = t[2] * e1[0] - t[0] * e1[2];
	q[2] = t[0] * e1[1] - t[1] * e1[0];
	*v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) * inv;
	if (*v < 0 || *u + *v > 1)
		return -1;
	return (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) * inv;
}

int64_t mesh_ray_first(const struct mesh *m, const float *pos, const double o[3],
		       const double d[3], double *tout)
{
	double best = INFINITY;
	int64_t bt = -1;

	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *tr = &m->tris[3 * t];
		double u, v, h = mesh_ray_triangle(o, d, &pos[3 * tr[0]], &pos[3 * tr[1]],
						   &pos[3 * tr[2]], &u, &v);
		if (h > 0 && h < best) {
			best = h;
			bt = t;
		}
	}
	if (bt >= 0 && tout)
		*tout = best;
	return bt;
}
