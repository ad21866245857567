/* session_pick.c - picking a model vertex with a ray: its first hit on the mesh (host/mesh/mesh_ray.h). */
#include <errno.h>
#include <math.h>

#include "host/mesh/mesh_ray.h"
#include "host/session/session.h"

int session_pick_ray(const struct session *s, const double origin[3], const double dir[3],
		     uint32_t *vertex, double *tout)
{
	const struct mesh *m = s->result.mesh.nverts == s->model.nverts && s->result.mesh.pos
		? &s->result.mesh : &s->model;
	double best = INFINITY;
	int64_t bt;

	if (!m->ntris || !isfinite(dir[0] + dir[1] + dir[2] + origin[0] + origin[1] + origin[2]))
		return -ENOENT;
	bt = mesh_ray_first(m, m->pos, origin, dir, &best);
	if (bt < 0)
		return -ENOENT;
	/* the corner nearest to the hit point */
	{
		const uint32_t *tr = &m->tris[3 * bt];
		double hit[3], dmin = INFINITY;
		for (int k = 0; k < 3; k++)
			hit[k] = origin[k] + best * dir[k];
		for (int k = 0; k < 3; k++) {
			const float *p = &m->pos[3 * tr[k]];
			double dx = p[0] - hit[0], dy = p[1] - hit[1], dz = p[2] - hit[2];
			double d2 = dx * dx + dy * dy + dz * dz;
			if (d2 < dmin) {
				dmin = d2;
				*vertex = tr[k];
			}
		}
	}
	if (tout)
		*tout = best;
	return 0;
}
