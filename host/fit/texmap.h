/* texmap.h - texture coordinates: base mapping + Delaunay/barycentric
 * correction inside the feature patch, with incremental updates.
 *
 * METHOD.md steps 1-6: every vertex is projected by the base mapping
 * (host/geom/project.h) into pixel space; the projected feature (marked) vertices
 * are Delaunay-triangulated there; each projected vertex is located in its
 * Delaunay triangle with a uniform grid of triangle buckets; a feature vertex
 * gets exactly its marked texture position, any other inside vertex the
 * barycentric combination of its triangle's corners' texture positions.
 * Outside the Delaunay hull, within a band of band_px pixels, the correction
 * fades out: with q the nearest point on the hull and D(q) the correction
 * (texture - projection) interpolated along that hull edge, the vertex gets
 * projection + D(q) * f(s / band_px), f(s) = (1 - s^2)^2, continuous with the
 * inside at the hull. Farther out the base mapping alone.
 *
 * Seam: for a wrapping cylinder, pixel x is folded into [0, width); a mesh
 * triangle whose corners span more than half the width straddles the cut and
 * gets per-corner coordinates unwrapped to the side of its first corner
 * (u may exceed 1 or be below 0: sample with wrap/repeat). If any such triangle
 * exists, mesh->corner_uv is allocated and filled for every triangle (copies of
 * the vertex uv elsewhere); texmap_seam_tris() lists them for exporters that
 * split instead.
 *
 * Incremental: per Delaunay triangle a list of the vertices inside is kept
 * (built, with a vertex grid, by the first incremental call after a full
 * pass: texmap_full alone does not pay for them).
 * After a feature's texture position changes, only its incident triangles'
 * vertices (and, for a hull feature, the band next to its hull edges) are
 * recomputed. After vertices move (a deformation, a feature's model vertex
 * changed), those vertices are reprojected; the feature set is
 * re-triangulated (tens of points: microseconds) and the new triangulation is
 * compared with the old one triangle by triangle: unchanged triangles keep
 * their identity and vertex lists, only the vertices of removed and added
 * triangles are relocated and recomputed.
 *
 * Threads: a struct texmap is used by one thread at a time; texmap_full may
 * use up to params.threads worker threads internally.
 */
#ifndef HOST_TEXMAP_H
#define HOST_TEXMAP_H

#include <stdint.h>

#include "common/errbuf.h"
#include "host/mesh/mesh.h"
#include "host/geom/project.h"

#define TEXMAP_NO_LANDMARK  UINT32_MAX
#define TEXMAP_MAX_FEATURES 4096

/* One correspondence: a model vertex and its marked texture position. */
struct texmap_feature {
	uint32_t vertex;	/* mesh vertex id */
	double px[2];		/* texture pixel (x in [0, width), y down) */
	uint32_t landmark;	/* 0..67 Multi-PIE id, or TEXMAP_NO_LANDMARK */
};

struct texmap_params {
	double band_px;		/* blend band width outside the hull; 0: none */
	int threads;		/* worker threads for texmap_full (1..8) */
};

/* Figures of the last update, for tests, benchmarks and the CLI. */
struct texmap_stats {
	uint32_t nfeatures, nmerged;	/* merged: duplicate projections */
	uint32_t ndelaunay;		/* Delaunay triangles */
	uint32_t ninside, nband;	/* vertices inside the hull / in the band */
	uint32_t nseam;			/* mesh triangles across the cut */
	uint32_t tris_changed;		/* last incremental: triangles removed+added */
	uint32_t verts_recomputed;	/* last update: vertices recomputed */
};

struct texmap;

/* Defaults: band 0.04 * texture width (at least 8 px), 2 threads. */
void texmap_params_default(struct texmap_params *tp, const struct project *p);

/* Creates a mapper for mesh m (which must stay alive and keep its topology;
 * its positions may change between calls) and projection p (copied). Builds
 * the topology-derived tables once. Returns NULL and sets errno (EINVAL,
 * ENOMEM), eb says why. Free with texmap_free. */
struct texmap *texmap_new(const struct mesh *m, const struct project *p,
			  const struct texmap_params *tp, struct errbuf *eb);
void texmap_free(struct texmap *tm);	/* accepts NULL */

/* Replaces the projection (e.g. after re-alignment); takes effect at the
 * next texmap_full. */
void texmap_set_project(struct texmap *tm, const struct project *p);

/* Sets the correspondences (copied). Validated: at least 3, vertex ids in
 * range, finite pixels, no vertex twice. Takes effect at the next
 * texmap_full. Returns 0 or -EINVAL (eb names the bad entry). */
int texmap_set_features(struct texmap *tm, const struct texmap_feature *f,
			uint32_t n, struct errbuf *eb);

/* Full recomputation from the mesh positions: projection, triangulation,
 * location, coordinates. Writes m->uv (allocated if NULL, 2 * nverts) and
 * m->corner_uv when seam triangles exist. Returns 0; -EINVAL (no features,
 * collinear or duplicate-only feature projections, eb says), -ENOMEM. */
int texmap_full(struct texmap *tm, struct mesh *m, struct errbuf *eb);

/* Incremental: feature idx gets texture position px and/or model vertex
 * (pass vertex = its current id to keep it). Requires a previous successful
 * texmap_full. Returns 0 or negative errno as texmap_full; on error the
 * previous mapping is kept. */
int texmap_move_feature(struct texmap *tm, struct mesh *m, uint32_t idx,
			const double px[2], uint32_t vertex,
			struct errbuf *eb);

/* Incremental: the listed vertices moved (m->pos changed there). */
int texmap_update_vertices(struct texmap *tm, struct mesh *m,
			   const uint32_t *verts, uint32_t n,
			   struct errbuf *eb);

/* Deferred per-corner coordinates (default off: texmap_full and the
 * incremental updates keep m->corner_uv filled whenever seam triangles
 * exist, as described above). With defer != 0, texmap_full does not write
 * m->corner_uv (the largest single cost on big meshes): it frees a present
 * one and leaves it NULL, so consumers see the per-vertex m->uv, correct
 * everywhere except on the seam triangles (texmap_seam_tris); the
 * incremental updates keep a present corner_uv up to date. Call
 * texmap_write_corner_uv before exporting or rendering. */
void texmap_set_defer_corner_uv(struct texmap *tm, int defer);

/* Fills m->corner_uv from the current mapping, exactly as a non-deferred
 * texmap_full would (allocated if NULL and seam triangles exist; nothing to
 * do when neither). Returns 0, -EINVAL (no mapping yet, mesh changed size),
 * -ENOMEM. */
int texmap_write_corner_uv(struct texmap *tm, struct mesh *m, struct errbuf *eb);

/* Per-vertex pixel coordinates (2 * nverts, x folded into the image for a
 * wrapping cylinder), valid until the next call on tm. */
const double *texmap_pixels(const struct texmap *tm);

/* Per-vertex projected (base, unwrapped) pixel coordinates, 2 * nverts. */
const double *texmap_projected(const struct texmap *tm);

/* The current Delaunay triangulation over the features: *ntris triangles of
 * feature indices (3 each); NULL before texmap_full. */
const uint32_t *texmap_delaunay(const struct texmap *tm, uint32_t *ntris);

/* Mesh triangles across the cylinder cut, *n of them. */
const uint32_t *texmap_seam_tris(const struct texmap *tm, uint32_t *n);

void texmap_get_stats(const struct texmap *tm, struct texmap_stats *st);

#endif
