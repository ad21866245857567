/* export.c - export dispatch by extension and the atomic-write helpers every exporter uses. */
#include "host/render/export.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "host/mesh/mesh_io.h"

int export_write_atomic(const char *path, const void *data, size_t len, struct errbuf *eb)
{
	struct atomic_file *af = atomic_file_begin(path, 0644);
	int rc;

	if (!af)
		return errbuf_set(eb, -errno, "%s: cannot create: %s", path, strerror(errno));
	/* 0644 whatever the umask, as before */
	rc = fchmod(atomic_file_fd(af), 0644) ? -errno : atomic_file_write(af, data, len);
	if (rc)
		atomic_file_abort(af);
	else
		rc = atomic_file_commit(af);
	if (rc)
		return errbuf_set(eb, rc, "%s: %s failed: %s", path, atomic_file_step(),
				  strerror(-rc));
	return 0;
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
