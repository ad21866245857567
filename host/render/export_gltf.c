/* export_gltf.c - binary glTF 2.0 (.glb) written by us: positions, normals, UVs, indices, embedded PNG texture. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "host/render/export.h"
#include "host/mesh/mesh_io.h"

#define GLB_MAGIC        0x46546C67u	/* "glTF" */
#define GLB_CHUNK_JSON   0x4E4F534Au
#define GLB_CHUNK_BIN    0x004E4942u
#define GL_FLOAT         5126
#define GL_UNSIGNED_INT  5125
#define GL_ARRAY_BUFFER  34962
#define GL_ELEMENT_ARRAY 34963
#define GL_LINEAR        9729
#define GL_CLAMP_TO_EDGE 33071
#define GL_REPEAT        10497

/* The glTF vertex set: a source vertex is split where its corners' UVs differ. */
struct glb_verts {
	uint32_t n;
	uint32_t *src;		/* source vertex of each output vertex */
	float *uv;		/* 2 per output vertex (mesh convention, v up) */
	uint32_t *idx;		/* 3 per triangle */
};

static int split_vertices(const struct mesh *m, int has_uv, struct glb_verts *g)
{
	size_t cap = (size_t)m->nverts + 16;
	uint32_t *first = malloc(((size_t)m->nverts + 1) * sizeof(uint32_t));
	uint32_t *next = malloc(cap * sizeof(uint32_t));

	memset(g, 0, sizeof(*g));
	g->src = malloc(cap * sizeof(uint32_t));
	g->uv = malloc(cap * 2 * sizeof(float));
	g->idx = malloc(((size_t)m->ntris * 3 + 1) * sizeof(uint32_t));
	if (!first || !next || !g->src || !g->uv || !g->idx)
		goto nomem;
	memset(first, 0xff, (size_t)m->nverts * sizeof(uint32_t));
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			uint32_t v = m->tris[3 * t + k], o;
			float uv[2] = { 0, 0 };

			if (has_uv)
				mesh_corner_uv(m, t, k, uv);
			for (o = first[v]; o != UINT32_MAX; o = next[o])
				if (g->uv[2 * o] == uv[0] && g->uv[2 * o + 1] == uv[1])
					break;
			if (o == UINT32_MAX) {
				if (g->n == cap) {
					size_t nc = cap * 2;
					uint32_t *a = realloc(g->src, nc * sizeof(uint32_t));
					uint32_t *b = a ? realloc(next, nc * sizeof(uint32_t)) : NULL;
					float *c = b ? realloc(g->uv, nc * 2 * sizeof(float)) : NULL;

					if (a)
						g->src = a;
					if (b)
						next = b;
					if (!c)
						goto nomem;
					g->uv = c;
					cap = nc;
				}
				o = g->n++;
				g->src[o] = v;
				g->uv[2 * o] = uv[0];
				g->uv[2 * o + 1] = uv[1];
				next[o] = first[v];
				first[v] = o;
			}
			g->idx[3 * t + k] = o;
		}
	free(first);
	free(next);
	return 0;
nomem:
	free(first);
	free(next);
	free(g->src);
	free(g->uv);
	free(g->idx);
	memset(g, 0, sizeof(*g));
	return -ENOMEM;
}

/* PNG bytes of tex through image_save (OIIO) and a temporary file. */
static int texture_png(const char *path, const struct image *tex, char **png, size_t *len,
		       struct errbuf *eb)
{
	char tmp[4096];
	int rc;

	if (export_sibling_path(path, ".tmp-glb-texture.png", tmp, sizeof(tmp)))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", path);
	rc = image_save(tmp, tex, eb);
	if (!rc)
		rc = mesh_io_read_file(tmp, 1ull << 31, png, len, eb);
	unlink(tmp);
	return rc;
}

struct bin {
	uint8_t *d;
	size_t n;
};

/* Appends at a 4-byte aligned offset; returns the offset. */
static size_t bin_add(struct bin *b, const void *p, size_t n)
{
	size_t off = (b->n + 3) & ~(size_t)3;

	memset(b->d + b->n, 0, off - b->n);
	memcpy(b->d + off, p, n);
	b->n = off + n;
	return off;
}

static void add_view(cJSON *views, size_t off, size_t len, int target)
{
	cJSON *v = cJSON_CreateObject();

	cJSON_AddNumberToObject(v, "buffer", 0);
	cJSON_AddNumberToObject(v, "byteOffset", (double)off);
	cJSON_AddNumberToObject(v, "byteLength", (double)len);
	if (target)
		cJSON_AddNumberToObject(v, "target", target);
	cJSON_AddItemToArray(views, v);
}

static void add_accessor(cJSON *accs, int view, int ctype, uint32_t count, const char *type,
			 const float *mn, const float *mx, int ncomp)
{
	cJSON *a = cJSON_CreateObject();

	cJSON_AddNumberToObject(a, "bufferView", view);
	cJSON_AddNumberToObject(a, "componentType", ctype);
	cJSON_AddNumberToObject(a, "count", count);
	cJSON_AddStringToObject(a, "type", type);
	if (mn) {
		cJSON *jmn = cJSON_AddArrayToObject(a, "min"), *jmx = cJSON_AddArrayToObject(a, "max");

		for (int k = 0; k < ncomp; k++) {
			cJSON_AddItemToArray(jmn, cJSON_CreateNumber(mn[k]));
			cJSON_AddItemToArray(jmx, cJSON_CreateNumber(mx[k]));
		}
	}
	cJSON_AddItemToArray(accs, a);
}

static void put32(uint8_t *p, uint32_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
	p[2] = (uint8_t)(v >> 16);
	p[3] = (uint8_t)(v >> 24);
}

int export_glb(const char *path, const struct mesh *m, const struct image *tex,
	       struct errbuf *eb)
{
	int has_uv = (m->uv || m->corner_uv) && tex, rc;
	struct glb_verts g;
	struct bin b = { 0 };
	char *png = NULL, *json = NULL;
	size_t pnglen = 0;
	float *nrm = NULL, *pos = NULL, *nv = NULL, *tc = NULL, mn[3], mx[3];
	uint8_t *out = NULL;
	cJSON *root = NULL;

	if ((rc = mesh_validate(m, eb)))
		return rc;
	if (!m->ntris)
		return errbuf_set(eb, -EINVAL, "%s: the mesh has no triangles", path);
	if (tex && (rc = texture_png(path, tex, &png, &pnglen, eb)))
		return rc;
	if ((rc = split_vertices(m, has_uv, &g))) {
		free(png);
		return rc;
	}
	rc = -ENOMEM;
	nrm = malloc(((size_t)m->nverts * 3 + 1) * sizeof(float));
	pos = malloc(((size_t)g.n * 3 + 1) * sizeof(float));
	nv = malloc(((size_t)g.n * 3 + 1) * sizeof(float));
	tc = malloc(((size_t)g.n * 2 + 1) * sizeof(float));
	b.d = malloc((size_t)g.n * 32 + (size_t)m->ntris * 12 + pnglen + 64);
	if (!nrm || !pos || !nv || !tc || !b.d)
		goto out;
	mesh_vertex_normals(m, nrm);
	for (int k = 0; k < 3; k++) {
		mn[k] = INFINITY;
		mx[k] = -INFINITY;
	}
	for (uint32_t o = 0; o < g.n; o++) {
		for (int k = 0; k < 3; k++) {
			float x = m->pos[3 * g.src[o] + k];

			pos[3 * o + k] = x;
			nv[3 * o + k] = nrm[3 * g.src[o] + k];
			mn[k] = x < mn[k] ? x : mn[k];
			mx[k] = x > mx[k] ? x : mx[k];
		}
		tc[2 * o] = g.uv[2 * o];
		tc[2 * o + 1] = 1.0f - g.uv[2 * o + 1];	/* glTF: v down */
	}

	root = cJSON_CreateObject();
	cJSON *asset = cJSON_AddObjectToObject(root, "asset");
	cJSON_AddStringToObject(asset, "version", "2.0");
	cJSON_AddStringToObject(asset, "generator", "scanfit");
	cJSON_AddNumberToObject(root, "scene", 0);
	cJSON *scenes = cJSON_AddArrayToObject(root, "scenes"), *sc = cJSON_CreateObject();
	cJSON *sn = cJSON_AddArrayToObject(sc, "nodes");
	cJSON_AddItemToArray(sn, cJSON_CreateNumber(0));
	cJSON_AddItemToArray(scenes, sc);
	cJSON *nodes = cJSON_AddArrayToObject(root, "nodes"), *node = cJSON_CreateObject();
	cJSON_AddNumberToObject(node, "mesh", 0);
	cJSON_AddStringToObject(node, "name", "head");
	cJSON_AddItemToArray(nodes, node);

	cJSON *views = cJSON_AddArrayToObject(root, "bufferViews");
	cJSON *accs = cJSON_AddArrayToObject(root, "accessors");
	size_t off;
	int nview = 0;

	off = bin_add(&b, pos, (size_t)g.n * 12);
	add_view(views, off, (size_t)g.n * 12, GL_ARRAY_BUFFER);
	add_accessor(accs, nview++, GL_FLOAT, g.n, "VEC3", mn, mx, 3);
	off = bin_add(&b, nv, (size_t)g.n * 12);
	add_view(views, off, (size_t)g.n * 12, GL_ARRAY_BUFFER);
	add_accessor(accs, nview++, GL_FLOAT, g.n, "VEC3", NULL, NULL, 0);
	if (has_uv) {
		off = bin_add(&b, tc, (size_t)g.n * 8);
		add_view(views, off, (size_t)g.n * 8, GL_ARRAY_BUFFER);
		add_accessor(accs, nview++, GL_FLOAT, g.n, "VEC2", NULL, NULL, 0);
	}
	off = bin_add(&b, g.idx, (size_t)m->ntris * 12);
	add_view(views, off, (size_t)m->ntris * 12, GL_ELEMENT_ARRAY);
	int idx_acc = nview;
	add_accessor(accs, nview++, GL_UNSIGNED_INT, m->ntris * 3, "SCALAR", NULL, NULL, 0);

	cJSON *meshes = cJSON_AddArrayToObject(root, "meshes"), *jm = cJSON_CreateObject();
	cJSON *prims = cJSON_AddArrayToObject(jm, "primitives"), *pr = cJSON_CreateObject();
	cJSON *attr = cJSON_AddObjectToObject(pr, "attributes");
	cJSON_AddNumberToObject(attr, "POSITION", 0);
	cJSON_AddNumberToObject(attr, "NORMAL", 1);
	if (has_uv)
		cJSON_AddNumberToObject(attr, "TEXCOORD_0", 2);
	cJSON_AddNumberToObject(pr, "indices", idx_acc);
	cJSON_AddNumberToObject(pr, "material", 0);
	cJSON_AddNumberToObject(pr, "mode", 4);
	cJSON_AddItemToArray(prims, pr);
	cJSON_AddItemToArray(meshes, jm);

	cJSON *mats = cJSON_AddArrayToObject(root, "materials"), *mat = cJSON_CreateObject();
	cJSON_AddStringToObject(mat, "name", "skin");
	cJSON *pbr = cJSON_AddObjectToObject(mat, "pbrMetallicRoughness");
	cJSON_AddNumberToObject(pbr, "metallicFactor", 0);
	cJSON_AddNumberToObject(pbr, "roughnessFactor", 0.9);
	if (has_uv) {
		cJSON *bct = cJSON_AddObjectToObject(pbr, "baseColorTexture");

		cJSON_AddNumberToObject(bct, "index", 0);
		off = bin_add(&b, png, pnglen);
		add_view(views, off, pnglen, 0);
		cJSON *imgs = cJSON_AddArrayToObject(root, "images"), *im = cJSON_CreateObject();
		cJSON_AddNumberToObject(im, "bufferView", nview++);
		cJSON_AddStringToObject(im, "mimeType", "image/png");
		cJSON_AddItemToArray(imgs, im);
		cJSON *smps = cJSON_AddArrayToObject(root, "samplers"), *sm = cJSON_CreateObject();
		cJSON_AddNumberToObject(sm, "magFilter", GL_LINEAR);
		cJSON_AddNumberToObject(sm, "minFilter", GL_LINEAR);
		cJSON_AddNumberToObject(sm, "wrapS", GL_REPEAT);
		cJSON_AddNumberToObject(sm, "wrapT", GL_CLAMP_TO_EDGE);
		cJSON_AddItemToArray(smps, sm);
		cJSON *texs = cJSON_AddArrayToObject(root, "textures"), *tx = cJSON_CreateObject();
		cJSON_AddNumberToObject(tx, "sampler", 0);
		cJSON_AddNumberToObject(tx, "source", 0);
		cJSON_AddItemToArray(texs, tx);
	}
	cJSON_AddItemToArray(mats, mat);
	size_t binlen = (b.n + 3) & ~(size_t)3;
	memset(b.d + b.n, 0, binlen - b.n);
	cJSON *bufs = cJSON_AddArrayToObject(root, "buffers"), *bf = cJSON_CreateObject();
	cJSON_AddNumberToObject(bf, "byteLength", (double)binlen);
	cJSON_AddItemToArray(bufs, bf);

	if (!(json = cJSON_PrintUnformatted(root)))
		goto out;
	size_t jl = strlen(json), jpad = (jl + 3) & ~(size_t)3;
	size_t total = 12 + 8 + jpad + 8 + binlen;
	if (total > UINT32_MAX) {
		rc = errbuf_set(eb, -EFBIG, "%s: more than 4 GiB, too big for .glb", path);
		goto out;
	}
	if (!(out = malloc(total)))
		goto out;
	put32(out, GLB_MAGIC);
	put32(out + 4, 2);
	put32(out + 8, (uint32_t)total);
	put32(out + 12, (uint32_t)jpad);
	put32(out + 16, GLB_CHUNK_JSON);
	memcpy(out + 20, json, jl);
	memset(out + 20 + jl, ' ', jpad - jl);
	put32(out + 20 + jpad, (uint32_t)binlen);
	put32(out + 24 + jpad, GLB_CHUNK_BIN);
	memcpy(out + 28 + jpad, b.d, binlen);
	rc = export_write_atomic(path, out, total, eb);
out:
	if (rc == -ENOMEM)
		errbuf_set(eb, rc, "%s: out of memory", path);
	cJSON_Delete(root);
	free(json);
	free(out);
	free(b.d);
	free(png);
	free(nrm);
	free(pos);
	free(nv);
	free(tc);
	free(g.src);
	free(g.uv);
	free(g.idx);
	return rc;
}
