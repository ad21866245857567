/* mesh_ray.h - where a ray meets a mesh: Moller-Trumbore over every triangle.
 *
 * Both faces count (the user may click the inside of an open mesh). Pure
 * functions; thread-safe.
 */
#ifndef HOST_MESH_RAY_H
#define HOST_MESH_RAY_H

#include <stdint.h>

#include "host/mesh/mesh.h"

/* Distance along dir (not necessarily unit) from o to triangle a b c, or -1
 * when the ray misses it; u, v: barycentric coordinates of the hit. */
double mesh_ray_triangle(const double o[3], const double d[3], const float *a, const float *b,
			 const float *c, double *u, double *v);

/* The first hit of the ray (t > 0) with positions pos of mesh m's triangles:
 * returns the triangle index and sets *t, or -1 when it misses. */
int64_t mesh_ray_first(const struct mesh *m, const float *pos, const double o[3],
		       const double d[3], double *t);

#endif
