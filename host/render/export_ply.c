/* export_ply.c - binary little-endian PLY with normals, per-vertex and per-corner texture coordinates. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/render/export.h"


static void put(FILE *f, const void *p, size_t n)
{
	fwrite(p, 1, n, f);	/* the host is little-endian (x86-64, aarch64) */
}

int export_ply(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb)
{
	int has_uv = m->uv || m->corner_uv, rc;
	char *text = NULL;
	size_t len = 0;
	float *nrm, *vuv = NULL;
	FILE *f;

	if ((rc = mesh_validate(m, eb)))
		return rc;
	if (tex && (rc = export_texture_png(path, tex, eb)))
		return rc;
	nrm = malloc(((size_t)m->nverts * 3 + 1) * sizeof(float));
	if (has_uv)
		vuv = calloc((size_t)m->nverts * 2 + 1, sizeof(float));
	if (!nrm || (has_uv && !vuv)) {
		free(nrm);
		free(vuv);
		return -ENOMEM;
	}
	mesh_vertex_normals(m, nrm);
	if (has_uv)
		for (uint32_t t = m->ntris; t-- > 0;)
			for (int k = 0; k < 3; k++)
				mesh_corner_uv(m, t, k, vuv + 2 * m->tris[3 * t + k]);
	if (!(f = open_memstream(&text, &len))) {
		free(nrm);
		free(vuv);
		return -ENOMEM;
	}
	fprintf(f, "ply\nformat binary_little_endian 1.0\ncomment scanfit export");
	if (m->unit_mm > 0)
		fprintf(f, ", 1 unit = %g mm", m->unit_mm);
	if (tex) {
		const char *s = strrchr(path, '/');
		char png[4096];

		export_sibling_path(s ? s + 1 : path, ".png", png, sizeof(png));
		fprintf(f, "\ncomment TextureFile %s", png);
	}
	fprintf(f, "\nelement vertex %u\nproperty float x\nproperty float y\nproperty float z\n"
		"property float nx\nproperty float ny\nproperty float nz\n", m->nverts);
	if (has_uv)
		fprintf(f, "property float s\nproperty float t\n");
	fprintf(f, "element face %u\nproperty list uchar int vertex_indices\n", m->ntris);
	if (has_uv)
		fprintf(f, "property list uchar float texcoord\n");
	fprintf(f, "end_header\n");
	for (uint32_t i = 0; i < m->nverts; i++) {
		put(f, m->pos + 3 * i, 12);
		put(f, nrm + 3 * i, 12);
		if (has_uv)
			put(f, vuv + 2 * i, 8);
	}
	for (uint32_t t = 0; t < m->ntris; t++) {
		uint8_t n = 3, n6 = 6;
		int32_t idx[3] = { (int32_t)m->tris[3 * t], (int32_t)m->tris[3 * t + 1],
				   (int32_t)m->tris[3 * t + 2] };

		put(f, &n, 1);
		put(f, idx, 12);
		if (has_uv) {
			float uv[6];

			for (int k = 0; k < 3; k++)
				mesh_corner_uv(m, t, k, uv + 2 * k);
			put(f, &n6, 1);
			put(f, uv, 24);
		}
	}
	free(nrm);
	free(vuv);
	if (fclose(f)) {
		free(text);
		return -ENOMEM;
	}
	rc = export_write_atomic(path, text, len, eb);
	free(text);
	return rc;
}
