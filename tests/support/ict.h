/* ict.h - test helper: the ICT-FaceKit head in $SHARED_DIR/data/ict-facekit with annotations built from its published landmarks. */
#ifndef TESTS_SUPPORT_ICT_H
#define TESTS_SUPPORT_ICT_H

#include <stddef.h>

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"

#define ICT_NVERTS 26719u

/* Path of a file in the ICT directory ($SHARED_DIR or ../shared). Returns 0
 * if it exists, -ENOENT otherwise (tests then skip). */
int ict_path(const char *file, char *out, size_t outsz);
/* Loads generic_neutral_mesh.obj and builds its annotations: landmarks from
 * landmarks68.json "indices", regions from regions.json "parts" (inclusive
 * ranges; names lower-cased with '_' for spaces), contour loops derived by
 * annot_derive_contours, unit_mm 10. Either output may be NULL. */
int ict_load(struct mesh *m, struct annotations *a, struct errbuf *eb);
/* Builds only the annotations (needs the mesh for the contours). */
int ict_annotations(const struct mesh *m, struct annotations *a, struct errbuf *eb);

#endif
