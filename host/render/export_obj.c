/* export_obj.c - Wavefront OBJ + MTL + texture image beside it. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/atomic_file.h"
#include "host/render/export.h"

#define EXPORT_MATERIAL "scanfit_skin"

/* Saves tex as <base>.png atomically (OIIO picks the format by extension,
 * so the temporary name ends in .png too). */
static int save_texture(const char *path, const struct image *tex, char *png, size_t pngsz,
			struct errbuf *eb)
{
	char tmp[4096];
	int rc;

	if (export_sibling_path(path, ".png", png, pngsz) ||
	    export_sibling_path(path, ".tmp-texture.png", tmp, sizeof(tmp)))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", path);
	if ((rc = image_save(tmp, tex, eb))) {
		remove(tmp);
		return rc;
	}
	/* written by name by the image writer: fsync, rename, fsync the directory */
	if ((rc = atomic_file_commit_named(tmp, png)))
		rc = errbuf_set(eb, rc, "%s: %s failed: %s", png, atomic_file_step(), strerror(-rc));
	return rc;
}

int export_texture_png(const char *path, const struct image *tex, struct errbuf *eb)
{
	char png[4096];

	return save_texture(path, tex, png, sizeof(png), eb);
}

static const char *base_name(const char *p)
{
	const char *s = strrchr(p, '/');

	return s ? s + 1 : p;
}

int export_obj(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb)
{
	char mtl[4096], png[4096];
	char *text = NULL;
	size_t len = 0;
	float *nrm;
	FILE *f;
	int rc, has_uv = m->uv || m->corner_uv;

	if ((rc = mesh_validate(m, eb)))
		return rc;
	if (export_sibling_path(path, ".mtl", mtl, sizeof(mtl)))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", path);
	if (tex && (rc = save_texture(path, tex, png, sizeof(png), eb)))
		return rc;
	if (!(nrm = malloc(((size_t)m->nverts * 3 + 1) * sizeof(float))))
		return -ENOMEM;
	mesh_vertex_normals(m, nrm);
	if (!(f = open_memstream(&text, &len))) {
		free(nrm);
		return -ENOMEM;
	}
	fprintf(f, "# scanfit export: %u vertices, %u triangles", m->nverts, m->ntris);
	if (m->unit_mm > 0)
		fprintf(f, ", 1 unit = %g mm", m->unit_mm);
	fprintf(f, "\nmtllib %s\n", base_name(mtl));
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "v %.9g %.9g %.9g\n", m->pos[3 * i], m->pos[3 * i + 1], m->pos[3 * i + 2]);
	if (m->corner_uv)
		for (uint32_t c = 0; c < m->ntris * 3; c++)
			fprintf(f, "vt %.9g %.9g\n", m->corner_uv[2 * c], m->corner_uv[2 * c + 1]);
	else if (m->uv)
		for (uint32_t i = 0; i < m->nverts; i++)
			fprintf(f, "vt %.9g %.9g\n", m->uv[2 * i], m->uv[2 * i + 1]);
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "vn %.6f %.6f %.6f\n", nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]);
	fprintf(f, "usemtl %s\n", EXPORT_MATERIAL);
	for (uint32_t t = 0; t < m->ntris; t++) {
		fputc('f', f);
		for (int k = 0; k < 3; k++) {
			uint32_t v = m->tris[3 * t + k] + 1;

			if (has_uv)
				fprintf(f, " %u/%u/%u", v, m->corner_uv ? 3 * t + k + 1 : v, v);
			else
				fprintf(f, " %u//%u", v, v);
		}
		fputc('\n', f);
	}
	free(nrm);
	if (fclose(f)) {
		free(text);
		return -ENOMEM;
	}
	rc = export_write_atomic(path, text, len, eb);
	free(text);
	if (rc)
		return rc;
	text = NULL;
	if (!(f = open_memstream(&text, &len)))
		return -ENOMEM;
	fprintf(f, "# scanfit material\nnewmtl %s\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nNs 10\nd 1\nillum 1\n",
		EXPORT_MATERIAL);
	if (tex)
		fprintf(f, "map_Kd %s\n", base_name(png));
	if (fclose(f)) {
		free(text);
		return -ENOMEM;
	}
	rc = export_write_atomic(mtl, text, len, eb);
	free(text);
	return rc;
}
