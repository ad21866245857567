/* annot_derive.h - organ contour loops derived from the 68 landmarks along mesh edges.
 *
 * For a model that comes with landmarks only (e.g. the ICT-FaceKit head):
 * each contour is the chain of shortest edge paths (Dijkstra, Euclidean edge
 * lengths) through its landmarks in order:
 *   mouth_upper1  48 49 50 51      mouth_upper2  51 52 53 54
 *   mouth_middle1 60 61 62 63 64   mouth_middle2 64 65 66 67 60
 *   mouth_lower   54 55 56 57 58 59 48
 *   eye_right_upper 36 37 38 39    eye_right_lower 39 40 41 36
 *   eye_left_upper  42 43 44 45    eye_left_lower  45 46 47 42
 * Paths are restricted to stay within a ball around the organ's landmarks so
 * that they cannot escape into the mouth or eye sockets far away.
 * Landmark 36 is the subject's right outer corner: the right eye's loops run
 * outer -> inner (upper) and inner -> outer (lower), like Multi-PIE.
 */
#ifndef HOST_ANNOT_DERIVE_H
#define HOST_ANNOT_DERIVE_H

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"

/* Fills every curve of a from its landmarks (all 68 needed for the curves'
 * landmarks 36..67). Existing curves are replaced. mouth_closed is set when
 * the inner landmarks pairwise coincide (61/67, 62/66, 63/65 same vertex).
 * Returns 0, -EINVAL (missing landmark or no path; eb says which), -ENOMEM. */
int annot_derive_contours(const struct mesh *m, struct annotations *a, struct errbuf *eb);

#endif
