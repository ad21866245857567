/* mesh_io.h - loading and saving meshes in every supported format, chosen by extension.
 *
 * Formats:
 *   .txt .mesh .thesis  the thesis's text format (METHOD.md): vertex count,
 *                       triangle count, "x y z" lines, "3 a b c" lines, 0-based.
 *                       Polygons with more than 3 corners are fan-triangulated.
 *   .obj                Wavefront OBJ, read by our own strict reader
 *                       (host/mesh/mesh_obj.c) so that vertex ids stay the file's
 *                       `v` order (annotations refer to them); polygons
 *                       fan-triangulated; `vt` kept per triangle corner
 *                       (corner_uv) because OBJ seams give one vertex several
 *                       texture coordinates; uv is also filled per vertex
 *                       (the first corner's) for consumers that want one.
 *   anything else       through assimp's C API (PLY, glTF/glb, FBX, 3DS, DAE,
 *                       STL, ...) with aiProcess_Triangulate; assimp gives
 *                       one vertex per face corner, so corners with
 *                       bit-identical positions are welded back into one
 *                       vertex (first-appearance order) and texture
 *                       coordinates are kept per corner. All meshes of the
 *                       scene are concatenated, node transforms applied.
 *                       assimp runs in a sandboxed child process
 *                       (common/sandbox.h) and sends back only a mesh that
 *                       is validated here (host/mesh/mesh_ipc.h); PLY files are
 *                       checked against their header first (host/mesh/ply_header.h);
 *                       a face referencing a missing vertex is refused, and a
 *                       crash, abort, limit or timeout is "FILE: the FMT
 *                       importer failed on this file (crashed) — ...".
 *
 * Every loader validates the result (mesh_validate) and on failure leaves
 * *m zeroed and puts "file:line: problem" (or "file: problem") in eb.
 * The loaded mesh is owned by the caller (mesh_free). unit_mm is 0 (unknown)
 * unless the annotation file says otherwise (see mesh_load_annotated).
 * All functions are reentrant; no global state.
 */
#ifndef HOST_MESH_IO_H
#define HOST_MESH_IO_H

#include <stddef.h>

#include "common/errbuf.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"

enum mesh_format {
	MESH_FMT_UNKNOWN = 0,
	MESH_FMT_THESIS,
	MESH_FMT_OBJ,
	MESH_FMT_PLY,
	MESH_FMT_GLB,
	MESH_FMT_ASSIMP,	/* any other extension: try assimp */
};

/* Format from the file name's extension (case-insensitive). */
enum mesh_format mesh_format_from_path(const char *path);

/* Loads any supported format (see above). Returns 0, -ENOENT/-EIO for
 * files that cannot be read, -EINVAL for malformed content, -ENOMEM. */
int mesh_load(const char *path, struct mesh *m, struct errbuf *eb);

/* Loads the model and, if "<path>.annot.json" or "<path without
 * extension>.annot.json" exists, its annotations (validated against the
 * mesh; m->unit_mm set from them). *has_annot (may be NULL) says whether
 * one was found; without one, *a is annot_init()'ed. */
int mesh_load_annotated(const char *path, struct mesh *m, struct annotations *a,
			int *has_annot, struct errbuf *eb);

/* Thesis text format. parse: from memory (buf need not be NUL-terminated);
 * name is used in messages. save: atomic (temp file + rename), "%.9g". */
int mesh_thesis_parse(const char *buf, size_t len, const char *name, struct mesh *m,
		      struct errbuf *eb);
int mesh_thesis_load(const char *path, struct mesh *m, struct errbuf *eb);
int mesh_thesis_save(const char *path, const struct mesh *m, struct errbuf *eb);

/* Wavefront OBJ reader (our own; keeps vertex order). */
int mesh_obj_parse(const char *buf, size_t len, const char *name, struct mesh *m,
		   struct errbuf *eb);
int mesh_obj_load(const char *path, struct mesh *m, struct errbuf *eb);

/* Through assimp (any format assimp imports, OBJ included). */
int mesh_assimp_load(const char *path, struct mesh *m, struct errbuf *eb);

/* Reads a whole file into a NUL-terminated malloc'ed buffer, refusing files
 * over max_bytes. Returns 0 or negative errno with eb set. Caller frees. */
int mesh_io_read_file(const char *path, size_t max_bytes, char **buf, size_t *len,
		      struct errbuf *eb);

/* A text format's parser (mesh_obj_parse, mesh_thesis_parse). */
typedef int (*mesh_text_parse_fn)(const char *buf, size_t len, const char *name, struct mesh *m,
				  struct errbuf *eb);
/* Reads path (at most MESH_IO_MAX_FILE) and parses it with parse into m
 * (zeroed first; freed on failure). */
int mesh_io_load_text(const char *path, mesh_text_parse_fn parse, struct mesh *m,
		      struct errbuf *eb);

/* Set to "0" to skip the PLY check before assimp (tests of the sandbox only). */
#define MESH_PLY_CHECK_ENV "SCANFIT_PLY_CHECK"

/* Largest model file the text readers accept (1 GiB). */
#define MESH_IO_MAX_FILE  (1024ull * 1024 * 1024)

#endif
