/* mesh_io.c - choosing the mesh reader by extension, whole-file reads, models with annotations beside them. */
#include "host/mesh/mesh_io.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

enum mesh_format mesh_format_from_path(const char *path)
{
	const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');

	if (!dot || (slash && dot < slash))
		return MESH_FMT_UNKNOWN;
	dot++;
	if (!strcasecmp(dot, "txt") || !strcasecmp(dot, "mesh") || !strcasecmp(dot, "thesis"))
		return MESH_FMT_THESIS;
	if (!strcasecmp(dot, "obj"))
		return MESH_FMT_OBJ;
	if (!strcasecmp(dot, "ply"))
		return MESH_FMT_PLY;
	if (!strcasecmp(dot, "glb"))
		return MESH_FMT_GLB;
	return MESH_FMT_ASSIMP;
}

int mesh_io_read_file(const char *path, size_t max_bytes, char **buf, size_t *len,
		      struct errbuf *eb)
{
	struct stat st;
	size_t got = 0;
	char *p;
	int fd = open(path, O_RDONLY | O_CLOEXEC), rc;

	*buf = NULL;
	*len = 0;
	if (fd < 0)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	if (fstat(fd, &st) || !S_ISREG(st.st_mode)) {
		close(fd);
		return errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
	}
	if ((unsigned long long)st.st_size > max_bytes) {
		close(fd);
		return errbuf_set(eb, -EFBIG, "%s: %lld bytes, more than the %zu accepted", path,
				  (long long)st.st_size, max_bytes);
	}
	if (!(p = malloc((size_t)st.st_size + 1))) {
		close(fd);
		return -ENOMEM;
	}
	while (got < (size_t)st.st_size) {
		ssize_t n = read(fd, p + got, (size_t)st.st_size - got);

		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0) {
			rc = n < 0 ? -errno : -EIO;
			free(p);
			close(fd);
			return errbuf_set(eb, rc, "%s: read failed after %zu bytes", path, got);
		}
		got += (size_t)n;
	}
	close(fd);
	p[got] = 0;
	*buf = p;
	*len = got;
	return 0;
}

int mesh_load(const char *path, struct mesh *m, struct errbuf *eb)
{
	memset(m, 0, sizeof(*m));
	switch (mesh_format_from_path(path)) {
	case MESH_FMT_THESIS:
		return mesh_thesis_load(path, m, eb);
	case MESH_FMT_OBJ:
		return mesh_obj_load(path, m, eb);
	case MESH_FMT_UNKNOWN:
		return errbuf_set(eb, -EINVAL, "%s: no file extension to tell the model format", path);
	default:
		if (access(path, R_OK))
			return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
		return mesh_assimp_load(path, m, eb);
	}
}

int mesh_load_annotated(const char *path, struct mesh *m, struct annotations *a,
			int *has_annot, struct errbuf *eb)
{
	char ap[4096];
	int rc;

	annot_init(a);
	if (has_annot)
		*has_annot = 0;
	if ((rc = mesh_load(path, m, eb)))
		return rc;
	if (snprintf(ap, sizeof(ap), "%s.annot.json", path) >= (int)sizeof(ap))
		goto toolong;
	if (access(ap, F_OK) && annot_path_for_model(path, ap, sizeof(ap)))
		goto toolong;
	if (access(ap, F_OK))
		return 0;
	if ((rc = annot_json_load(ap, a, eb)) || (rc = annot_validate(a, m, eb))) {
		if (eb && rc) {
			char why[sizeof(eb->msg)];

			memcpy(why, eb->msg, sizeof(why));
			if (strstr(why, ap))
				errbuf_set(eb, rc, "%s (annotations of %s)", why, path);
			else
				errbuf_set(eb, rc, "%s: %s (annotations of %s)", ap, why, path);
		}
		annot_free(a);
		mesh_free(m);
		return rc;
	}
	if (a->unit_mm > 0)
		m->unit_mm = a->unit_mm;
	if (has_annot)
		*has_annot = 1;
	return 0;
toolong:
	mesh_free(m);
	return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", path);
}

int mesh_io_load_text(const char *path, mesh_text_parse_fn parse, struct mesh *m,
		      struct errbuf *eb)
{
	char *buf;
	size_t len;
	int rc;

	memset(m, 0, sizeof(*m));
	if ((rc = mesh_io_read_file(path, MESH_IO_MAX_FILE, &buf, &len, eb)))
		return rc;
	rc = parse(buf, len, path, m, eb);
	free(buf);
	return rc;
}
