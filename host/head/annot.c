/* annot.c - the annotation set of a model: construction, copies, edits and validation. */
#include "host/head/annot.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "host/mesh/mesh.h"

static const char *const curve_names[CURVE_COUNT] = {
	[CURVE_MOUTH_UPPER1] = "mouth_upper1",
	[CURVE_MOUTH_UPPER2] = "mouth_upper2",
	[CURVE_MOUTH_MIDDLE1] = "mouth_middle1",
	[CURVE_MOUTH_MIDDLE2] = "mouth_middle2",
	[CURVE_MOUTH_LOWER] = "mouth_lower",
	[CURVE_EYE_RIGHT_UPPER] = "eye_right_upper",
	[CURVE_EYE_RIGHT_LOWER] = "eye_right_lower",
	[CURVE_EYE_LEFT_UPPER] = "eye_left_upper",
	[CURVE_EYE_LEFT_LOWER] = "eye_left_lower",
};

const char *annot_curve_name(enum annot_curve c)
{
	return (unsigned)c < CURVE_COUNT ? curve_names[c] : "unknown";
}

int annot_curve_parse(const char *name)
{
	for (int c = 0; c < CURVE_COUNT; c++)
		if (!strcmp(name, curve_names[c]))
			return c;
	return -1;
}

void annot_init(struct annotations *a)
{
	memset(a, 0, sizeof(*a));
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		a->landmarks[i] = ANNOT_NO_VERTEX;
}

void annot_free(struct annotations *a)
{
	if (!a)
		return;
	for (int c = 0; c < CURVE_COUNT; c++)
		free(a->curves[c].verts);
	for (uint32_t r = 0; r < a->nregions; r++)
		free(a->regions[r].verts);
	free(a->regions);
	annot_init(a);
}

static uint32_t *dup_ids(const uint32_t *v, uint32_t n)
{
	uint32_t *p = malloc(((size_t)n + 1) * sizeof(*p));

	if (p && n)
		memcpy(p, v, (size_t)n * sizeof(*p));
	return p;
}

int annot_set_curve(struct annotations *a, enum annot_curve c, const uint32_t *verts, uint32_t n)
{
	uint32_t *p;

	if ((unsigned)c >= CURVE_COUNT || (n && !verts))
		return -EINVAL;
	p = n ? dup_ids(verts, n) : NULL;
	if (n && !p)
		return -ENOMEM;
	free(a->curves[c].verts);
	a->curves[c].verts = p;
	a->curves[c].n = n;
	return 0;
}

const struct annot_region *annot_find_region(const struct annotations *a, const char *name)
{
	for (uint32_t r = 0; r < a->nregions; r++)
		if (!strcmp(a->regions[r].name, name))
			return &a->regions[r];
	return NULL;
}

int annot_add_region(struct annotations *a, const char *name, const uint32_t *verts, uint32_t n)
{
	size_t len = strlen(name);
	struct annot_region *r = (struct annot_region *)annot_find_region(a, name);
	uint32_t *p;

	if (!len || len >= sizeof(r->name) || (n && !verts))
		return -EINVAL;
	if (!(p = dup_ids(verts, n)))
		return -ENOMEM;
	if (!r) {
		struct annot_region *nr = realloc(a->regions, (a->nregions + 1) * sizeof(*nr));

		if (!nr) {
			free(p);
			return -ENOMEM;
		}
		a->regions = nr;
		r = &nr[a->nregions++];
		memset(r, 0, sizeof(*r));
		memcpy(r->name, name, len + 1);
	}
	free(r->verts);
	r->verts = p;
	r->n = n;
	return 0;
}

int annot_copy(struct annotations *dst, const struct annotations *src)
{
	annot_init(dst);
	memcpy(dst->landmarks, src->landmarks, sizeof(dst->landmarks));
	dst->mouth_closed = src->mouth_closed;
	dst->unit_mm = src->unit_mm;
	for (int c = 0; c < CURVE_COUNT; c++)
		if (annot_set_curve(dst, c, src->curves[c].verts, src->curves[c].n))
			goto err;
	for (uint32_t r = 0; r < src->nregions; r++)
		if (annot_add_region(dst, src->regions[r].name, src->regions[r].verts,
				     src->regions[r].n))
			goto err;
	return 0;
err:
	annot_free(dst);
	return -ENOMEM;
}

int annot_landmark_count(const struct annotations *a)
{
	int n = 0;

	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		n += a->landmarks[i] != ANNOT_NO_VERTEX;
	return n;
}

/* Loops of one organ that must meet end to start, when both are present. */
static const int curve_joins[][2] = {
	{ CURVE_MOUTH_UPPER1, CURVE_MOUTH_UPPER2 },
	{ CURVE_MOUTH_UPPER2, CURVE_MOUTH_LOWER },
	{ CURVE_MOUTH_LOWER, CURVE_MOUTH_UPPER1 },
	{ CURVE_EYE_RIGHT_UPPER, CURVE_EYE_RIGHT_LOWER },
	{ CURVE_EYE_RIGHT_LOWER, CURVE_EYE_RIGHT_UPPER },
	{ CURVE_EYE_LEFT_UPPER, CURVE_EYE_LEFT_LOWER },
	{ CURVE_EYE_LEFT_LOWER, CURVE_EYE_LEFT_UPPER },
};

int annot_validate(const struct annotations *a, const struct mesh *m, struct errbuf *eb)
{
	uint32_t nv = m ? m->nverts : UINT32_MAX;

	if (a->unit_mm < 0 || a->unit_mm != a->unit_mm || a->unit_mm > 1e6)
		return errbuf_set(eb, -EINVAL, "annotations: unit_mm %g is not a plausible scale",
				  a->unit_mm);
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		if (a->landmarks[i] != ANNOT_NO_VERTEX && a->landmarks[i] >= nv)
			return errbuf_set(eb, -EINVAL,
					  "annotations: landmark %d: vertex %u out of range (mesh has %u vertices)",
					  i, a->landmarks[i], nv);
	for (int c = 0; c < CURVE_COUNT; c++) {
		const struct annot_loop *l = &a->curves[c];

		if (l->n == 1)
			return errbuf_set(eb, -EINVAL, "annotations: curve %s has a single vertex",
					  curve_names[c]);
		for (uint32_t k = 0; k < l->n; k++) {
			if (l->verts[k] >= nv)
				return errbuf_set(eb, -EINVAL,
						  "annotations: curve %s point %u: vertex %u out of range (mesh has %u vertices)",
						  curve_names[c], k, l->verts[k], nv);
			if (k && l->verts[k] == l->verts[k - 1])
				return errbuf_set(eb, -EINVAL,
						  "annotations: curve %s repeats vertex %u at point %u",
						  curve_names[c], l->verts[k], k);
		}
	}
	for (size_t j = 0; j < sizeof(curve_joins) / sizeof(curve_joins[0]); j++) {
		const struct annot_loop *x = &a->curves[curve_joins[j][0]];
		const struct annot_loop *y = &a->curves[curve_joins[j][1]];

		if (x->n && y->n && x->verts[x->n - 1] != y->verts[0])
			return errbuf_set(eb, -EINVAL,
					  "annotations: curve %s ends at vertex %u but %s starts at %u",
					  curve_names[curve_joins[j][0]], x->verts[x->n - 1],
					  curve_names[curve_joins[j][1]], y->verts[0]);
	}
	for (uint32_t r = 0; r < a->nregions; r++) {
		const struct annot_region *g = &a->regions[r];

		if (!g->name[0] || memchr(g->name, 0, sizeof(g->name)) == NULL)
			return errbuf_set(eb, -EINVAL, "annotations: region %u has no valid name", r);
		for (uint32_t r2 = 0; r2 < r; r2++)
			if (!strcmp(a->regions[r2].name, g->name))
				return errbuf_set(eb, -EINVAL, "annotations: region \"%s\" appears twice",
						  g->name);
		for (uint32_t k = 0; k < g->n; k++)
			if (g->verts[k] >= nv)
				return errbuf_set(eb, -EINVAL,
						  "annotations: region \"%s\" entry %u: vertex %u out of range (mesh has %u vertices)",
						  g->name, k, g->verts[k], nv);
	}
	return 0;
}
