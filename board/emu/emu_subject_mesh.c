/* emu_subject_mesh.c - textured mesh subjects: loading, placement in the
 * world, a median-split BVH, ray casting with texture lookup, and the
 * default head with a portrait projected onto its face. */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "board/emu/emu_scene_priv.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_io.h"
#ifdef EMU_HAVE_HEADGEN
#include "host/head/headgen.h"
#endif

#define BVH_LEAF 4

struct bvh_node {
	float lo[3], hi[3];
	uint32_t first, count;		/* leaf: triangles [first, first+count) */
	uint32_t left, right;		/* inner: children (count == 0) */
};

struct emu_mesh_subject {
	uint32_t ntris;
	float *v;			/* 9 floats per triangle, world mm */
	float *uv;			/* 6 floats per triangle */
	uint32_t *order;
	struct bvh_node *nodes;
	uint32_t nnodes;
	struct image tex;
	/* portrait projection (default head): front-facing planar map */
	bool portrait;
	double p_scale, p_cx, p_cz;	/* px per mm, portrait centre (px) at y=0, z=p_cz */
};

void emu_mesh_subject_free(struct emu_mesh_subject *m)
{
	if (!m)
		return;
	free(m->v);
	free(m->uv);
	free(m->order);
	free(m->nodes);
	image_free(&m->tex);
	free(m);
}

static void tri_bounds(const struct emu_mesh_subject *m, uint32_t t, float lo[3], float hi[3])
{
	const float *p = m->v + 9 * (size_t)t;

	for (int k = 0; k < 3; k++) {
		lo[k] = fminf(p[k], fminf(p[3 + k], p[6 + k]));
		hi[k] = fmaxf(p[k], fmaxf(p[3 + k], p[6 + k]));
	}
}

static float tri_centre(const struct emu_mesh_subject *m, uint32_t t, int axis)
{
	const float *p = m->v + 9 * (size_t)t;

	return p[axis] + p[3 + axis] + p[6 + axis];
}

struct sort_ctx {
	const struct emu_mesh_subject *m;
	int axis;
};

static int cmp_centre(const void *a, const void *b, void *arg)
{
	const struct sort_ctx *sc = arg;
	float ca = tri_centre(sc->m, *(const uint32_t *)a, sc->axis);
	float cb = tri_centre(sc->m, *(const uint32_t *)b, sc->axis);

	return (ca > cb) - (ca < cb);
}

static uint32_t bvh_build(struct emu_mesh_subject *m, uint32_t first, uint32_t count)
{
	uint32_t id = m->nnodes++;
	struct bvh_node *n = &m->nodes[id];
	float lo[3] = { FLT_MAX, FLT_MAX, FLT_MAX }, hi[3] = { -FLT_MAX, -FLT_MAX, -FLT_MAX };

	for (uint32_t i = first; i < first + count; i++) {
		float a[3], b[3];

		tri_bounds(m, m->order[i], a, b);
		for (int k = 0; k < 3; k++) {
			lo[k] = fminf(lo[k], a[k]);
			hi[k] = fmaxf(hi[k], b[k]);
		}
	}
	memcpy(n->lo, lo, sizeof(lo));
	memcpy(n->hi, hi, sizeof(hi));
	if (count <= BVH_LEAF) {
		n->first = first;
		n->count = count;
		return id;
	}
	int axis = 0;
	for (int k = 1; k < 3; k++)
		if (hi[k] - lo[k] > hi[axis] - lo[axis])
			axis = k;
	struct sort_ctx sc = { m, axis };
	qsort_r(m->order + first, count, sizeof(uint32_t), cmp_centre, &sc);
	uint32_t half = count / 2;
	uint32_t l = bvh_build(m, first, half);
	uint32_t r = bvh_build(m, first + half, count - half);
	n = &m->nodes[id];
	n->count = 0;
	n->left = l;
	n->right = r;
	return id;
}

static bool box_hit(const struct bvh_node *n, const double o[3], const double inv[3], double tmax)
{
	double t0 = 0, t1 = tmax;

	for (int k = 0; k < 3; k++) {
		double a = (n->lo[k] - o[k]) * inv[k], b = (n->hi[k] - o[k]) * inv[k];

		if (a > b) {
			double x = a;
			a = b;
			b = x;
		}
		t0 = a > t0 ? a : t0;
		t1 = b < t1 ? b : t1;
		if (t0 > t1)
			return false;
	}
	return true;
}

/* Moller-Trumbore; returns t > 0 or -1, barycentrics in bu, bv. */
static double tri_hit(const float *p, const double o[3], const double d[3], double *bu, double *bv)
{
	double e1[3], e2[3], pv[3], tv[3], qv[3], det, inv;

	for (int k = 0; k < 3; k++) {
		e1[k] = p[3 + k] - p[k];
		e2[k] = p[6 + k] - p[k];
		tv[k] = o[k] - p[k];
	}
	pv[0] = d[1] * e2[2] - d[2] * e2[1];
	pv[1] = d[2] * e2[0] - d[0] * e2[2];
	pv[2] = d[0] * e2[1] - d[1] * e2[0];
	det = e1[0] * pv[0] + e1[1] * pv[1] + e1[2] * pv[2];
	if (fabs(det) < 1e-12)
		return -1;
	inv = 1 / det;
	*bu = (tv[0] * pv[0] + tv[1] * pv[1] + tv[2] * pv[2]) * inv;
	if (*bu < 0 || *bu > 1)
		return -1;
	qv[0] = tv[1] * e1[2] - tv[2] * e1[1];
	qv[1] = tv[2] * e1[0] - tv[0] * e1[2];
	qv[2] = tv[0] * e1[1] - tv[1] * e1[0];
	*bv = (d[0] * qv[0] + d[1] * qv[1] + d[2] * qv[2]) * inv;
	if (*bv < 0 || *bu + *bv > 1)
		return -1;
	double t = (e2[0] * qv[0] + e2[1] * qv[1] + e2[2] * qv[2]) * inv;
	return t > 1e-6 ? t : -1;
}

static void tex_sample(const struct image *img, double u, double v, float rgb[3])
{
	double x = (u - floor(u)) * img->width - 0.5, y = (1 - (v - floor(v))) * img->height - 0.5;
	int x0 = (int)floor(x), y0 = (int)floor(y);
	double fx = x - x0, fy = y - y0;

	for (int q = 0; q < 3; q++)
		rgb[q] = 0;
	for (int j = 0; j < 2; j++)
		for (int i = 0; i < 2; i++) {
			int xi = x0 + i, yj = y0 + j;
			double w = (i ? fx : 1 - fx) * (j ? fy : 1 - fy);

			xi = xi < 0 ? 0 : xi >= img->width ? img->width - 1 : xi;
			yj = yj < 0 ? 0 : yj >= img->height ? img->height - 1 : yj;
			const uint8_t *p = img->pixels + ((size_t)yj * img->width + xi) * img->channels;
			for (int q = 0; q < 3; q++)
				rgb[q] += (float)(w * p[img->channels >= 3 ? q : 0] / 255.0);
		}
}

/* Nearest triangle hit along the ray: its index (UINT32_MAX if none),
 * distance in *t and barycentrics in *bu, *bv. */
static uint32_t mesh_nearest(const struct emu_mesh_subject *m, const double o[3], const double d[3],
			     double *t, double *bu, double *bv)
{
	uint32_t stack[64], sp = 0, best = UINT32_MAX;
	double inv[3], tbest = DBL_MAX;

	if (!m || !m->nnodes)
		return UINT32_MAX;
	for (int k = 0; k < 3; k++)
		inv[k] = 1 / (fabs(d[k]) > 1e-12 ? d[k] : 1e-12);
	stack[sp++] = 0;
	while (sp) {
		const struct bvh_node *n = &m->nodes[stack[--sp]];

		if (!box_hit(n, o, inv, tbest))
			continue;
		if (n->count) {
			for (uint32_t i = n->first; i < n->first + n->count; i++) {
				double u, v, th = tri_hit(m->v + 9 * (size_t)m->order[i], o, d, &u, &v);

				if (th > 0 && th < tbest) {
					tbest = th;
					best = m->order[i];
					*bu = u;
					*bv = v;
				}
			}
		} else if (sp + 2 <= 64) {
			stack[sp++] = n->left;
			stack[sp++] = n->right;
		}
	}
	*t = tbest;
	return best;
}

bool emu_mesh_hit(const struct emu_mesh_subject *m, const double o[3], const double d[3],
		  double *t)
{
	double bu, bv;

	return mesh_nearest(m, o, d, t, &bu, &bv) != UINT32_MAX;
}

bool emu_mesh_shade(const struct emu_mesh_subject *m, const double o[3], const double d[3],
		    float rgb[3])
{
	double tbest = 0, bu = 0, bv = 0;
	uint32_t best = mesh_nearest(m, o, d, &tbest, &bu, &bv);

	if (best == UINT32_MAX)
		return false;
	double hit[3];
	for (int k = 0; k < 3; k++)
		hit[k] = o[k] + tbest * d[k];
	if (m->portrait && hit[0] > 0) {
		/* orthographic projection along the face direction (+x) */
		struct image const *img = &m->tex;
		double px = m->p_cx - hit[1] * m->p_scale, py = m->p_cz - hit[2] * m->p_scale;
		tex_sample(img, (px + 0.5) / img->width, 1 - (py + 0.5) / img->height, rgb);
		/* fade to skin tone at the sides */
		double w = hit[0] / sqrt(hit[0] * hit[0] + hit[1] * hit[1]);
		w = w < 0.3 ? 0 : w > 0.6 ? 1 : (w - 0.3) / 0.3;
		const float skin[3] = { 0.62f, 0.48f, 0.40f };
		for (int q = 0; q < 3; q++)
			rgb[q] = (float)(w * rgb[q] + (1 - w) * skin[q]);
		return true;
	}
	if (m->portrait) {
		rgb[0] = 0.35f;
		rgb[1] = 0.30f;
		rgb[2] = 0.28f;
		return true;
	}
	const float *uv = m->uv + 6 * (size_t)best;
	double u = (1 - bu - bv) * uv[0] + bu * uv[2] + bv * uv[4];
	double v = (1 - bu - bv) * uv[1] + bu * uv[3] + bv * uv[5];
	tex_sample(&m->tex, u, v, rgb);
	return true;
}

/* Places the mesh: model (X, Y up, Z face) -> world (x = Z, y = X, z = Y)
 * in mm, centred on the axis, its middle at centre_z. */
static struct emu_mesh_subject *mesh_subject_build(const struct mesh *mesh, double centre_z,
						   struct errbuf *eb)
{
	struct emu_mesh_subject *m = calloc(1, sizeof(*m));
	double u = mesh->unit_mm > 0 ? mesh->unit_mm : 10;
	float lo[3], hi[3];

	if (!m) {
		errbuf_set(eb, -ENOMEM, "emu subject: out of memory");
		errno = ENOMEM;
		return NULL;
	}
	if (!mesh->ntris) {
		free(m);
		errbuf_set(eb, -EINVAL, "emu subject: mesh has no triangles");
		errno = EINVAL;
		return NULL;
	}
	mesh_bounds(mesh, lo, hi);
	m->ntris = mesh->ntris;
	m->v = malloc(sizeof(float) * 9 * m->ntris);
	m->uv = malloc(sizeof(float) * 6 * m->ntris);
	m->order = malloc(sizeof(uint32_t) * m->ntris);
	m->nodes = malloc(sizeof(struct bvh_node) * 2 * m->ntris);
	if (!m->v || !m->uv || !m->order || !m->nodes) {
		emu_mesh_subject_free(m);
		errbuf_set(eb, -ENOMEM, "emu subject: out of memory for %u triangles", mesh->ntris);
		errno = ENOMEM;
		return NULL;
	}
	double cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2, cz = (lo[2] + hi[2]) / 2;
	for (uint32_t t = 0; t < m->ntris; t++) {
		for (int k = 0; k < 3; k++) {
			const float *p = mesh->pos + 3 * (size_t)mesh->tris[3 * t + k];
			float *w = m->v + 9 * (size_t)t + 3 * k;

			w[0] = (float)((p[2] - cz) * u);
			w[1] = (float)((p[0] - cx) * u);
			w[2] = (float)((p[1] - cy) * u + centre_z);
			mesh_corner_uv(mesh, t, k, m->uv + 6 * (size_t)t + 2 * k);
		}
		m->order[t] = t;
	}
	bvh_build(m, 0, m->ntris);
	return m;
}

static struct emu_subject *subject_wrap(struct emu_mesh_subject *m)
{
	struct emu_subject *s = calloc(1, sizeof(*s));

	if (!s) {
		emu_mesh_subject_free(m);
		errno = ENOMEM;
		return NULL;
	}
	s->kind = SUBJ_MESH;
	s->mesh = m;
	return s;
}

/* Builds the subject from mesh (always freed here) with the image at
 * texture_path as its texture. NULL + errno, words in eb. */
static struct emu_mesh_subject *subject_with_texture(struct mesh *mesh, const char *texture_path,
						     double centre_z_mm, struct errbuf *eb)
{
	struct emu_mesh_subject *m;
	struct image tex = { 0 };
	int rc;

	rc = image_load(texture_path, &tex, eb);
	if (rc) {
		mesh_free(mesh);
		errno = -rc;
		return NULL;
	}
	m = mesh_subject_build(mesh, centre_z_mm, eb);
	mesh_free(mesh);
	if (!m) {
		image_free(&tex);
		return NULL;
	}
	m->tex = tex;
	return m;
}

struct emu_subject *emu_subject_mesh_new(const char *mesh_path, const char *texture_path,
					 double centre_z_mm, struct errbuf *eb)
{
	struct mesh mesh = { 0 };
	struct emu_mesh_subject *m;
	int rc;

	rc = mesh_load(mesh_path, &mesh, eb);
	if (rc) {
		errno = -rc;
		return NULL;
	}
	if (!mesh.uv && !mesh.corner_uv) {
		mesh_free(&mesh);
		errbuf_set(eb, -EINVAL, "%s: the mesh has no texture coordinates", mesh_path);
		errno = EINVAL;
		return NULL;
	}
	m = subject_with_texture(&mesh, texture_path, centre_z_mm, eb);
	return m ? subject_wrap(m) : NULL;
}

struct emu_subject *emu_subject_head_new(const char *portrait_path, double centre_z_mm,
					 struct errbuf *eb)
{
#ifdef EMU_HAVE_HEADGEN
	struct headgen_params p;
	struct mesh mesh = { 0 };
	struct emu_mesh_subject *m;
	int rc;

	headgen_params_default(&p);
	/* the emulated person is not the host's generic model */
	p.mouth_width *= 1.12f;
	p.eye_spacing *= 1.05f;
	p.nose_length *= 0.92f;
	p.nose_width *= 1.08f;
	p.face_width *= 1.06f;
	rc = headgen_params_check(&p, eb);
	if (!rc)
		rc = headgen_build(&p, &mesh, NULL, eb);
	if (rc) {
		errno = -rc;
		return NULL;
	}
	m = subject_with_texture(&mesh, portrait_path, centre_z_mm, eb);
	if (!m)
		return NULL;
	m->portrait = true;
	/* the portrait's face (about 40 % of its width, centred, eyes at 38 %
	 * of its height) onto the head's face (about 140 mm wide) */
	m->p_scale = 0.40 * m->tex.width / 140.0;
	m->p_cx = m->tex.width / 2.0;
	m->p_cz = 0.45 * m->tex.height + centre_z_mm * m->p_scale;
	return subject_wrap(m);
#else
	(void)portrait_path;
	(void)centre_z_mm;
	errbuf_set(eb, -ENOSYS, "emu subject: the generated head (host/head/headgen.c) is not built in; "
		   "use --subject MESH --subject-texture IMAGE or --target");
	errno = ENOSYS;
	return NULL;
#endif
}
