/* annot.h - annotations of a model: 68 landmarks, organ contours, regions.
 *
 * Stored as JSON beside the model (<model>.annot.json by default); the
 * format is described in host/head/ANNOTATIONS.md.
 */
#ifndef HOST_ANNOT_H
#define HOST_ANNOT_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

struct mesh;

#define ANNOT_LANDMARKS   68	/* Multi-PIE order, 0-based ids */
#define ANNOT_NO_VERTEX   UINT32_MAX

/* Organ contour curves. The mouth has five: the two halves of the upper
 * outline (upper 1 = subject's right half, upper 2 = left half), the inner
 * upper and inner lower lines (middle 1, middle 2; merged for a closed mouth)
 * and the lower outline. Each eye has an upper and a lower lid. */
enum annot_curve {
	CURVE_MOUTH_UPPER1 = 0,
	CURVE_MOUTH_UPPER2,
	CURVE_MOUTH_MIDDLE1,
	CURVE_MOUTH_MIDDLE2,
	CURVE_MOUTH_LOWER,
	CURVE_EYE_RIGHT_UPPER,	/* subject's right eye (-X side) */
	CURVE_EYE_RIGHT_LOWER,
	CURVE_EYE_LEFT_UPPER,
	CURVE_EYE_LEFT_LOWER,
	CURVE_COUNT
};

/* Ordered vertex ids along one curve, corner to corner. */
struct annot_loop {
	uint32_t n;
	uint32_t *verts;	/* owned */
};

struct annot_region {
	char name[32];
	uint32_t n;
	uint32_t *verts;	/* owned */
};

struct annotations {
	uint32_t landmarks[ANNOT_LANDMARKS];	/* ANNOT_NO_VERTEX if unknown */
	struct annot_loop curves[CURVE_COUNT];
	uint32_t nregions;
	struct annot_region *regions;		/* owned */
	int mouth_closed;			/* middle curves merged */
	double unit_mm;				/* mm per model unit; 0 = not stated */
};

const char *annot_curve_name(enum annot_curve c);	/* "mouth_upper1"... */
void annot_init(struct annotations *a);			/* all unknown, empty */
void annot_free(struct annotations *a);			/* accepts NULL */

/* Curve from its name ("mouth_upper1"...); -1 if unknown. */
int annot_curve_parse(const char *name);
/* Deep copy (dst overwritten, not freed). 0 or -ENOMEM. */
int annot_copy(struct annotations *dst, const struct annotations *src);
/* Replaces curve c by a copy of n ids. 0, -EINVAL, -ENOMEM. */
int annot_set_curve(struct annotations *a, enum annot_curve c, const uint32_t *verts, uint32_t n);
/* Adds (or replaces, same name) a region with a copy of n ids; names are
 * 1..31 characters. 0, -EINVAL, -ENOMEM. */
int annot_add_region(struct annotations *a, const char *name, const uint32_t *verts, uint32_t n);
/* The region called name, or NULL. */
const struct annot_region *annot_find_region(const struct annotations *a, const char *name);
/* Number of landmarks that are known (not ANNOT_NO_VERTEX). */
int annot_landmark_count(const struct annotations *a);
/* Checks every id against m (may be NULL: only structure), loops without
 * repeated consecutive ids and at least 2 ids, loops of one organ meeting:
 * eb names the first problem ("landmark 30: vertex 99999 out of range..."). */
int annot_validate(const struct annotations *a, const struct mesh *m, struct errbuf *eb);

/* JSON (host/head/ANNOTATIONS.md). parse: from memory (need not be NUL-terminated),
 * name used in messages; *a is overwritten (annot_free it after success;
 * on failure it is left empty). load: reads a file (<= 64 MiB). save: atomic
 * (temp + rename). Ids are checked for structure only: call annot_validate
 * with the mesh. */
int annot_json_parse(const char *buf, size_t len, const char *name, struct annotations *a,
		     struct errbuf *eb);
int annot_json_load(const char *path, struct annotations *a, struct errbuf *eb);
int annot_json_save(const char *path, const struct annotations *a, struct errbuf *eb);
/* "<model path>.annot.json" minus the model's extension, e.g. head.obj ->
 * head.annot.json, into out. 0 or -ENAMETOOLONG. */
int annot_path_for_model(const char *model, char *out, size_t outsz);

#endif
