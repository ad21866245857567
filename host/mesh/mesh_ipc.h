/* mesh_ipc.h - the mesh an isolated importer child sends back to its parent, and its strict decoder.
 *
 * Wire format (native byte order; parent and child are the same program):
 *   "SFM1" u32 nverts u32 ntris u32 flags (1 = uv, 2 = corner_uv)
 *   f32 pos[3 nverts]  u32 tris[3 ntris]  [f32 uv[2 nverts]]  [f32 corner_uv[6 ntris]]
 * or, when the importer refused the file:
 *   "SFE1" then a message (at most MESH_IPC_MAX_MSG bytes, no NUL needed).
 * The decoder trusts nothing: exact length, counts within MESH_MAX_*,
 * finite numbers, indices in range (mesh_validate).
 */
#ifndef HOST_MESH_IPC_H
#define HOST_MESH_IPC_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "host/mesh/mesh.h"

#define MESH_IPC_MAX_MSG 400

/* Serialises m into a malloc'ed buffer (caller frees). 0 or -ENOMEM. */
int mesh_ipc_encode(const struct mesh *m, uint8_t **buf, size_t *len);
/* Serialises an importer's refusal. */
int mesh_ipc_encode_error(const char *msg, uint8_t **buf, size_t *len);
/* Decodes buf into *m (zeroed first; caller owns it, mesh_free). Returns 0;
 * -EINVAL with eb "name: ..." for anything malformed or invalid; -EPROTO
 * for a refusal message, put in eb as "name: cannot import: MSG". */
int mesh_ipc_decode(const uint8_t *buf, size_t len, const char *name, struct mesh *m,
		    struct errbuf *eb);
/* The largest encoding mesh_ipc_decode accepts (for the pipe reader). */
size_t mesh_ipc_max_len(void);

#endif
