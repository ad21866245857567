/* export.h - writing a (fitted) mesh with its texture for other programs.
 *
 * Formats, by the output name's extension:
 *   .obj   OBJ + MTL (<base>.mtl) + the texture as <base>.png beside it
 *   .glb   binary glTF 2.0: positions, normals, UVs, indices, texture
 *          embedded as PNG (passes the Khronos glTF-Validator with 0 errors,
 *          0 warnings); vertices are split where corner UVs differ
 *   .ply   binary little-endian PLY: vertices, faces, per-face texcoord
 *          lists when UVs exist (the texture as <base>.png beside it)
 *   .txt .mesh .thesis   the thesis text format (geometry only)
 * Every file is written atomically (temp file + rename). The texture may be
 * NULL (no material / no image). Ownership: nothing is kept. Reentrant.
 */
#ifndef HOST_EXPORT_H
#define HOST_EXPORT_H

#include "common/errbuf.h"
#include "common/image.h"
#include "host/mesh/mesh.h"

/* Dispatch by extension. Returns 0, -EINVAL (unknown extension or invalid
 * mesh; eb says), -EIO/-errno on write failures. */
int export_mesh(const char *path, const struct mesh *m, const struct image *tex,
		struct errbuf *eb);

int export_obj(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb);
int export_glb(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb);
int export_ply(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb);

/* Helpers shared by the exporters (export.c). */
/* Writes len bytes to path atomically (path.tmpXXXXXX + fsync + rename). */
int export_write_atomic(const char *path, const void *data, size_t len, struct errbuf *eb);
/* Saves tex as "<path without extension>.png" atomically. */
int export_texture_png(const char *path, const struct image *tex, struct errbuf *eb);
/* "dir/base.obj" -> "dir/base" + suffix, into out. 0 or -ENAMETOOLONG. */
int export_sibling_path(const char *path, const char *suffix, char *out, size_t outsz);

#endif
