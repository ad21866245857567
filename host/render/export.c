/* export.c - export dispatch by extension and the atomic-write helpers every exporter uses. */
#include "host/render/export.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "host/mesh/mesh_io.h"

int export_write_atomic(const char *path, const void *data, size_t len, struct errbuf *eb)
{
	size_t pl = strlen(path), off = 0;
	char *tmp = malloc(pl + 16);
	int fd, rc = 0;

	if (!tmp)
		return -ENOMEM;
	memcpy(tmp, path, pl);
	memcpy(tmp + pl, ".tmpXXXXXX", 11);
	fd = mkostemp(tmp, O_CLOEXEC);
	if (fd < 0) {
		rc = errbuf_set(eb, -errno, "%s: cannot create: %s", path, strerror(errno));
		free(tmp);
		return rc;
	}
	while (off < len) {
		ssize_t n = write(fd, (const char *)data + off, len - off);

		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0) {
			rc = errbuf_set(eb, n < 0 ? -errno : -EIO, "%s: write failed: %s", path,
					strerror(n < 0 ? errno : EIO));
			break;
		}
		off += (size_t)n;
	}
	if (!rc && fchmod(fd, 0644))
		rc = errbuf_set(eb, -errno, "%s: chmod failed: %s", path, strerror(errno));
	if (!rc && fsync(fd))
		rc = errbuf_set(eb, -errno, "%s: fsync failed: %s", path, strerror(errno));
	if (close(fd) && !rc)
		rc = errbuf_set(eb, -errno, "%s: close failed: %s", path, strerror(errno));
	if (!rc && rename(tmp, path))
		rc = errbuf_set(eb, -errno, "%s: rename failed: %s", path, strerror(errno));
	if (rc)
		unlink(tmp);
	free(tmp);
	return rc;
}

int export_sibling_path(const char *path, const char *suffix, char *out, size_t outsz)
{
	const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');
	size_t base = dot && (!slash || dot > slash) ? (size_t)(dot - path) : strlen(path);
	size_t sl = strlen(suffix);

	if (base + sl + 1 > outsz)
		return -ENAMETOOLONG;
	memcpy(out, path, base);
	memcpy(out + base, suffix, sl + 1);
	return 0;
}

int export_mesh(const char *path, const struct mesh *m, const struct image *tex,
		struct errbuf *eb)
{
	int rc = mesh_validate(m, eb);

	if (rc)
		return rc;
	switch (mesh_format_from_path(path)) {
	case MESH_FMT_THESIS:
		return mesh_thesis_save(path, m, eb);
	case MESH_FMT_OBJ:
		return export_obj(path, m, tex, eb);
	case MESH_FMT_PLY:
		return export_ply(path, m, tex, eb);
	case MESH_FMT_GLB:
		return export_glb(path, m, tex, eb);
	default:
		return errbuf_set(eb, -EINVAL,
				  "%s: unknown export format (use .obj, .glb, .ply or .txt/.mesh for the thesis format)",
				  path);
	}
}
