/* mesh.h - the triangle mesh every host module works on.
 *
 * Conventions: right-handed, +Y up, the face looks toward +Z, the subject's
 * left is +X (as the ICT-FaceKit head). Triangles are counter-clockwise seen
 * from outside. Texture coordinates (u, v) are in [0,1] with v = 0 at the
 * bottom of the image (OBJ/GL convention); exporters convert as their format
 * needs. unit_mm says how many millimetres one model unit is (10 for cm).
 */
#ifndef HOST_MESH_H
#define HOST_MESH_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

/* Refused as impossible before allocating. */
#define MESH_MAX_VERTS  (64u * 1024 * 1024)
#define MESH_MAX_TRIS   (128u * 1024 * 1024)

struct mesh {
	uint32_t nverts;
	uint32_t ntris;
	float *pos;		/* 3 * nverts, owned */
	uint32_t *tris;		/* 3 * ntris, owned; every index < nverts */
	float *uv;		/* 2 * nverts or NULL: per-vertex texcoords */
	float *corner_uv;	/* 6 * ntris or NULL: per-corner texcoords; where
				 * present they win over uv (seams) */
	double unit_mm;		/* millimetres per model unit; 0 = unknown */
};

/* Allocates pos and tris (zeroed) for the given counts; uv and corner_uv
 * stay NULL. Returns 0, -EINVAL for impossible counts, -ENOMEM. */
int mesh_alloc(struct mesh *m, uint32_t nverts, uint32_t ntris);
/* Frees everything and zeroes the struct; accepts NULL. */
void mesh_free(struct mesh *m);
/* Deep copy into dst (which is overwritten, not freed). */
int mesh_copy(struct mesh *dst, const struct mesh *src);
/* Checks indices in range, coordinates finite, no degenerate index triple;
 * fills eb with the first problem found. */
int mesh_validate(const struct mesh *m, struct errbuf *eb);
/* Axis-aligned bounds of the positions. */
void mesh_bounds(const struct mesh *m, float min[3], float max[3]);

/* Scales positions about the origin by (sx, sy, sz); every factor must be
 * finite and > 0 (else -EINVAL, mesh unchanged). unit_mm is kept. */
int mesh_scale(struct mesh *m, float sx, float sy, float sz);
/* Scales so that the bounding box is `height` tall (Y) and `width` wide (X),
 * depth (Z) by the mean of the two factors; a target <= 0 keeps that axis
 * (and then its factor is 1). Returns 0 or -EINVAL (empty/flat mesh). */
int mesh_scale_to(struct mesh *m, float height, float width);
/* Area-weighted vertex normals, unit length (0,0,1 for isolated vertices),
 * into out (3 * nverts floats, caller-owned). */
void mesh_vertex_normals(const struct mesh *m, float *out);
/* The texture coordinate of corner k (0..2) of triangle t: corner_uv if
 * present, else uv, else (0,0). */
void mesh_corner_uv(const struct mesh *m, uint32_t t, int k, float out[2]);

#endif
