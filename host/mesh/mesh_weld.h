/* mesh_weld.h - welding of vertices with bit-identical positions: an
 * open-addressing map from a position to the vertex that already has it.
 * Used by the importers and the head generator to join split copies. */
#ifndef HOST_MESH_WELD_H
#define HOST_MESH_WELD_H

#include <stddef.h>
#include <stdint.h>

struct mesh_weld {
	uint32_t *slot;		/* vertex id + 1, 0 = empty; owned */
	size_t mask;
};

/* Sizes the map for up to max_verts distinct positions. 0 or -ENOMEM. */
int mesh_weld_init(struct mesh_weld *w, size_t max_verts);
/* Returns the id of the vertex of pos[0 .. 3 * *nv) at p; when there is
 * none, appends p to pos (which must have room) and increments *nv. */
uint32_t mesh_weld_vertex(struct mesh_weld *w, float *pos, uint32_t *nv, const float p[3]);
/* Frees the map; accepts a zeroed struct. */
void mesh_weld_free(struct mesh_weld *w);

#endif
