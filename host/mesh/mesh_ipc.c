/* mesh_ipc.c - encoding a mesh for the importer pipe and decoding it without trusting the sender. */
#include "host/mesh/mesh_ipc.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#define IPC_HDR 16
#define IPC_UV 1u
#define IPC_CORNER_UV 2u

static size_t ipc_len(uint64_t nv, uint64_t nt, uint32_t flags)
{
	return IPC_HDR + nv * 12 + nt * 12 + ((flags & IPC_UV) ? nv * 8 : 0) +
	       ((flags & IPC_CORNER_UV) ? nt * 24 : 0);
}

size_t mesh_ipc_max_len(void)
{
	return ipc_len(MESH_MAX_VERTS, MESH_MAX_TRIS, IPC_UV | IPC_CORNER_UV);
}

int mesh_ipc_encode(const struct mesh *m, uint8_t **buf, size_t *len)
{
	uint32_t flags = (m->uv ? IPC_UV : 0) | (m->corner_uv ? IPC_CORNER_UV : 0);
	uint32_t hdr[3] = { m->nverts, m->ntris, flags };
	size_t n = ipc_len(m->nverts, m->ntris, flags);
	uint8_t *p = malloc(n), *w;

	if (!(*buf = p))
		return -ENOMEM;
	memcpy(p, "SFM1", 4);
	memcpy(p + 4, hdr, sizeof(hdr));
	w = p + IPC_HDR;
	memcpy(w, m->pos, (size_t)m->nverts * 12);
	w += (size_t)m->nverts * 12;
	memcpy(w, m->tris, (size_t)m->ntris * 12);
	w += (size_t)m->ntris * 12;
	if (m->uv) {
		memcpy(w, m->uv, (size_t)m->nverts * 8);
		w += (size_t)m->nverts * 8;
	}
	if (m->corner_uv)
		memcpy(w, m->corner_uv, (size_t)m->ntris * 24);
	*len = n;
	return 0;
}

int mesh_ipc_encode_error(const char *msg, uint8_t **buf, size_t *len)
{
	size_t n = strnlen(msg, MESH_IPC_MAX_MSG);

	if (!(*buf = malloc(4 + n)))
		return -ENOMEM;
	memcpy(*buf, "SFE1", 4);
	memcpy(*buf + 4, msg, n);
	*len = 4 + n;
	return 0;
}

/* Copies the message, keeping printable ASCII only (it is shown to people). */
static void clean_msg(char *dst, const uint8_t *src, size_t n)
{
	size_t i;

	for (i = 0; i < n && i < MESH_IPC_MAX_MSG; i++)
		dst[i] = src[i] >= 0x20 && src[i] < 0x7f ? (char)src[i] : ' ';
	while (i > 0 && dst[i - 1] == ' ')
		i--;
	dst[i] = 0;
}

int mesh_ipc_decode(const uint8_t *buf, size_t len, const char *name, struct mesh *m,
		    struct errbuf *eb)
{
	uint32_t hdr[3];
	const uint8_t *r;
	int rc;

	memset(m, 0, sizeof(*m));
	if (len >= 4 && !memcmp(buf, "SFE1", 4)) {
		char msg[MESH_IPC_MAX_MSG + 1];

		if (len - 4 > MESH_IPC_MAX_MSG)
			return errbuf_set(eb, -EINVAL, "%s: the importer sent an oversized message",
					  name);
		clean_msg(msg, buf + 4, len - 4);
		return errbuf_set(eb, -EPROTO, "%s: cannot import: %s", name,
				  *msg ? msg : "no reason given");
	}
	if (len < IPC_HDR || memcmp(buf, "SFM1", 4))
		return errbuf_set(eb, -EINVAL, "%s: the importer sent no mesh (%zu bytes)", name, len);
	memcpy(hdr, buf + 4, sizeof(hdr));
	if (hdr[0] > MESH_MAX_VERTS || hdr[1] > MESH_MAX_TRIS || hdr[2] & ~(IPC_UV | IPC_CORNER_UV))
		return errbuf_set(eb, -EINVAL, "%s: impossible mesh from the importer (%u vertices, "
				  "%u triangles, flags %#x)", name, hdr[0], hdr[1], hdr[2]);
	if (!hdr[0] || !hdr[1])
		return errbuf_set(eb, -EINVAL, "%s: no triangle mesh (%u vertices, %u triangles)",
				  name, hdr[0], hdr[1]);
	if (len != ipc_len(hdr[0], hdr[1], hdr[2]))
		return errbuf_set(eb, -EINVAL, "%s: the importer's mesh is %zu bytes, not %zu", name,
				  len, ipc_len(hdr[0], hdr[1], hdr[2]));
	if ((rc = mesh_alloc(m, hdr[0], hdr[1])))
		return errbuf_set(eb, rc, "%s: out of memory for %u vertices", name, hdr[0]);
	r = buf + IPC_HDR;
	memcpy(m->pos, r, (size_t)m->nverts * 12);
	r += (size_t)m->nverts * 12;
	memcpy(m->tris, r, (size_t)m->ntris * 12);
	r += (size_t)m->ntris * 12;
	if (hdr[2] & IPC_UV) {
		if (!(m->uv = malloc((size_t)m->nverts * 8)))
			goto nomem;
		memcpy(m->uv, r, (size_t)m->nverts * 8);
		r += (size_t)m->nverts * 8;
	}
	if (hdr[2] & IPC_CORNER_UV) {
		if (!(m->corner_uv = malloc((size_t)m->ntris * 24)))
			goto nomem;
		memcpy(m->corner_uv, r, (size_t)m->ntris * 24);
	}
	if ((rc = mesh_validate(m, eb))) {
		if (eb) {
			char why[sizeof(eb->msg)];

			memcpy(why, eb->msg, sizeof(why));
			errbuf_set(eb, rc, "%s: %s", name, why);
		}
		mesh_free(m);
		return rc;
	}
	return 0;
nomem:
	mesh_free(m);
	return errbuf_set(eb, -ENOMEM, "%s: out of memory", name);
}
