/* mesh_weld.c - the position -> vertex map behind welding. */
#include "host/mesh/mesh_weld.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

/* FNV-1a over the three coordinates' bit patterns, with a final mix. */
static uint64_t hash_pos(const float *p)
{
	uint32_t b[3];
	uint64_t h = 1469598103934665603ull;

	memcpy(b, p, sizeof(b));
	for (int k = 0; k < 3; k++) {
		h ^= b[k];
		h *= 1099511628211ull;
		h ^= h >> 29;
	}
	return h;
}

int mesh_weld_init(struct mesh_weld *w, size_t max_verts)
{
	size_t cap = 16;

	while (cap < 2 * max_verts)
		cap *= 2;
	w->slot = calloc(cap, sizeof(uint32_t));
	w->mask = cap - 1;
	return w->slot ? 0 : -ENOMEM;
}

uint32_t mesh_weld_vertex(struct mesh_weld *w, float *pos, uint32_t *nv, const float p[3])
{
	size_t i = hash_pos(p) & w->mask;

	while (w->slot[i]) {
		uint32_t v = w->slot[i] - 1;

		if (!memcmp(pos + 3 * (size_t)v, p, 3 * sizeof(float)))
			return v;
		i = (i + 1) & w->mask;
	}
	memcpy(pos + 3 * (size_t)*nv, p, 3 * sizeof(float));
	w->slot[i] = ++*nv;
	return *nv - 1;
}

void mesh_weld_free(struct mesh_weld *w)
{
	free(w->slot);
	w->slot = NULL;
	w->mask = 0;
}
