/* fit_truth.c - the fit's truth harness: subjects of known geometry, their
 * landmark texture, the perfect station's geometry and metadata, and where
 * the station's optics put each landmark in the scan. Uses only the
 * subject's geometry (host/headgen, host/mesh_io) and board/emu's optics. */
#include "tests/support/fit_truth.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>
#include <zlib.h>

#include "common/version.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh_io.h"

#define HEADGEN_SPREAD	0.12	/* proportions within +-12 % of the default */
#define VISIBLE_TOL_MM	1.0	/* a hit this much nearer than the point hides it */

/* splitmix64: a small, seedable, platform-independent generator */
static uint64_t rng_next(uint64_t *s)
{
	uint64_t z = (*s += 0x9e3779b97f4a7c15ull);

	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
	return z ^ (z >> 31);
}

static double rng_uniform(uint64_t *s)
{
	return ((rng_next(s) >> 11) + 0.5) / 9007199254740992.0;
}

static double rng_normal(uint64_t *s)
{
	double a = rng_uniform(s), b = rng_uniform(s);

	return sqrt(-2 * log(a)) * cos(2 * M_PI * b);
}

void fit_truth_subject_free(struct fit_truth_subject *s)
{
	if (s)
		mesh_free(&s->mesh);
}

static const struct {
	const char *name;
	size_t off;
} headgen_fields[] = {
#define F(n) { #n, offsetof(struct headgen_params, n) }
	F(head_height), F(head_width), F(head_depth), F(face_width), F(jaw_width), F(chin_width),
	F(eye_spacing), F(eye_width), F(eye_height), F(nose_length), F(nose_width),
	F(nose_projection), F(mouth_width), F(mouth_height), F(lip_fullness), F(ear_size),
	F(neck_radius), F(neck_length),
#undef F
};
#define NHEADGEN_FIELDS (int)(sizeof(headgen_fields) / sizeof(headgen_fields[0]))

int fit_truth_subject_headgen(unsigned seed, struct fit_truth_subject *s, struct errbuf *eb)
{
	uint64_t st = 0x1234567ull + seed * 0x10001ull;
	struct headgen_params def, p;
	struct annotations a;
	int rc = -EINVAL;

	memset(s, 0, sizeof(*s));
	s->kind = FIT_TRUTH_HEADGEN;
	s->seed = seed;
	headgen_params_default(&def);
	for (int attempt = 0; attempt < 100; attempt++) {
		p = def;
		for (int i = 0; i < NHEADGEN_FIELDS; i++) {
			double f = 1 + HEADGEN_SPREAD * (2 * rng_uniform(&st) - 1);
			float *v = (float *)((char *)&p + headgen_fields[i].off);

			*v = (float)(*v * f);
			s->factors[i] = f;
			snprintf(s->factor_names[i], sizeof(s->factor_names[i]), "%s",
				 headgen_fields[i].name);
		}
		if (!(rc = headgen_params_check(&p, eb)))
			break;
	}
	if (rc)
		return rc;
	s->nfactors = NHEADGEN_FIELDS;
	if ((rc = headgen_build(&p, &s->mesh, &a, eb)))
		return rc;
	memcpy(s->landmarks, a.landmarks, sizeof(s->landmarks));
	annot_free(&a);
	if (s->mesh.unit_mm <= 0)
		s->mesh.unit_mm = 10;
	return 0;
}

static int ict_file(const char *shared, const char *file, char *out, size_t n)
{
	if (!shared || !*shared)
		shared = getenv("SHARED_DIR");
	if (!shared || !*shared)
		shared = "../shared";
	return snprintf(out, n, "%s/data/ict-facekit/%s", shared, file) >= (int)n ? -ENAMETOOLONG : 0;
}

static int ict_landmarks(const char *path, uint32_t lm[ANNOT_LANDMARKS], uint32_t nverts,
			 struct errbuf *eb)
{
	char *buf;
	size_t len;
	int rc, i = 0;
	const cJSON *e;

	if ((rc = mesh_io_read_file(path, 1 << 20, &buf, &len, eb)))
		return rc;
	cJSON *j = cJSON_ParseWithLength(buf, len);
	free(buf);
	const cJSON *ind = cJSON_GetObjectItemCaseSensitive(j, "indices");
	rc = cJSON_GetArraySize(ind) == ANNOT_LANDMARKS ? 0 : -EINVAL;
	cJSON_ArrayForEach(e, ind) {
		if (!cJSON_IsNumber(e) || e->valuedouble < 0 || e->valuedouble >= nverts)
			rc = -EINVAL;
		else
			lm[i++] = (uint32_t)e->valuedouble;
	}
	cJSON_Delete(j);
	if (rc)
		errbuf_set(eb, rc, "%s: not 68 vertex ids below %u in \"indices\"", path, nverts);
	return rc;
}

/* Adds w * (identity - generic) to pos from the gzipped identity OBJ. */
static int ict_add_mode(const char *path, const float *generic, float *pos, uint32_t nverts,
			double w, struct errbuf *eb)
{
	gzFile g = gzopen(path, "rb");
	char line[256];
	uint32_t i = 0;

	if (!g)
		return errbuf_set(eb, -ENOENT, "%s: cannot open", path);
	while (gzgets(g, line, sizeof(line))) {
		float x, y, z;

		if (line[0] != 'v' || line[1] != ' ')
			continue;
		if (sscanf(line + 2, "%f %f %f", &x, &y, &z) != 3 || i >= nverts) {
			gzclose(g);
			return errbuf_set(eb, -EINVAL, "%s: vertex %u unreadable or beyond the "
					  "generic mesh's %u", path, i, nverts);
		}
		pos[3 * i] += (float)(w * (x - generic[3 * i]));
		pos[3 * i + 1] += (float)(w * (y - generic[3 * i + 1]));
		pos[3 * i + 2] += (float)(w * (z - generic[3 * i + 2]));
		i++;
	}
	gzclose(g);
	if (i != nverts)
		return errbuf_set(eb, -EINVAL, "%s: %u vertices, the generic mesh has %u", path, i,
				  nverts);
	return 0;
}

/* Marks in mask[nverts] the vertices of every ICT-FaceKit part in
 * regions.json's list `list` ("parts", "eyeball_details") whose lower-cased
 * name contains one of words[n]. */
static int ict_part_mask(const char *regions, const char *list, const struct mesh *m,
			 const char *const *words, size_t nwords, uint8_t *mask, struct errbuf *eb)
{
	char *buf;
	size_t len;
	int rc, nparts = 0;
	const cJSON *e;

	if ((rc = mesh_io_read_file(regions, 1 << 22, &buf, &len, eb)))
		return rc;
	cJSON *j = cJSON_ParseWithLength(buf, len);
	free(buf);
	cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(j, list)) {
		const cJSON *n = cJSON_GetObjectItemCaseSensitive(e, "name");
		const cJSON *r = cJSON_GetObjectItemCaseSensitive(e, "vertices");
		char lower[64] = "";

		if (!cJSON_IsString(n) || cJSON_GetArraySize(r) != 2)
			continue;
		nparts++;
		for (size_t i = 0; n->valuestring[i] && i < sizeof(lower) - 1; i++)
			lower[i] = (char)tolower((unsigned char)n->valuestring[i]);
		bool hit = false;
		for (size_t k = 0; k < nwords; k++)
			hit = hit || strstr(lower, words[k]);
		double a = cJSON_GetArrayItem(r, 0)->valuedouble, b = cJSON_GetArrayItem(r, 1)->valuedouble;
		for (double v = a; hit && v <= b && v < m->nverts; v++)
			mask[(uint32_t)v] = 1;
	}
	cJSON_Delete(j);
	if (nparts < 2)
		return errbuf_set(eb, -EINVAL, "%s: no \"%s\" with vertex ranges", regions, list);
	return 0;
}

/* Drops the triangles of ICT-FaceKit's rendering aids (lacrimal fluid, eye
 * blend, eye occlusion shells and eyelashes: see regions.json), which would
 * be opaque to the emulator's camera; vertex ids stay as they are. */
static int ict_drop_aids(const char *regions, struct mesh *m, struct errbuf *eb)
{
	static const char *const aids[] = { "lacrimal", "blend", "occlusion", "eyelash" };
	uint8_t *drop = calloc((size_t)m->nverts + 1, 1);
	int rc;

	if (!drop)
		return -ENOMEM;
	if ((rc = ict_part_mask(regions, "parts", m, aids, sizeof(aids) / sizeof(aids[0]), drop,
				eb))) {
		free(drop);
		return rc;
	}
	uint32_t n = 0;
	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *c = m->tris + 3 * (size_t)t;

		if (drop[c[0]] || drop[c[1]] || drop[c[2]])
			continue;
		memmove(m->tris + 3 * (size_t)n, c, 3 * sizeof(uint32_t));
		if (m->corner_uv)
			memmove(m->corner_uv + 6 * (size_t)n, m->corner_uv + 6 * (size_t)t,
				6 * sizeof(float));
		n++;
	}
	m->ntris = n;
	free(drop);
	return 0;
}

/* ICT-FaceKit gives each material its own texture, laid out as UDIM-like
 * tiles: u in [0, 1) the face, [1, 2) head, neck, mouth and eye sockets,
 * [2, 3) gums and tongue, [3, 4) teeth, and the scleras and irises of both
 * eyes in [0, 1) again, on top of the face and of each other. One subject
 * texture wrapped over all of them (the emulator takes u mod 1) put the
 * face's paint on the neck and the eyes' over the face. The tiles (each
 * sclera and iris one of its own) are packed into [0, 1)^2 so that every
 * texel belongs to one place on the head: the face, which the detectors and
 * the dots need sharp, on the left half, the other seven in a 2 x 4 grid on
 * the right half (ict_tile_box). */
#define ICT_TILES 8
#define ICT_EYE_TILE 4	/* sclera left, iris left, sclera right, iris right */

/* Where tile t goes in [0, 1)^2: u0, v0 (its lower left corner), width, height. */
static void ict_tile_box(int t, double box[4])
{
	if (t == 0) {
		box[0] = 0, box[1] = 0, box[2] = 0.5, box[3] = 1;
		return;
	}
	box[0] = 0.5 + 0.25 * ((t - 1) % 2);
	box[1] = 0.25 * ((t - 1) / 2);
	box[2] = 0.25;
	box[3] = 0.25;
}

static int ict_pack_tiles(const char *regions, struct mesh *m, struct errbuf *eb)
{
	static const char *const eyes[] = { "sclera left", "iris left", "sclera right",
					     "iris right" };
	uint8_t *eye = calloc((size_t)m->nverts + 1, 1);
	int rc = -ENOMEM;

	if (!eye)
		goto out;
	for (int k = 0; k < 4; k++) {
		uint8_t *mk = calloc((size_t)m->nverts + 1, 1);

		if (!mk) {
			rc = -ENOMEM;
			goto out;
		}
		rc = ict_part_mask(regions, "eyeball_details", m, &eyes[k], 1, mk, eb);
		for (uint32_t v = 0; !rc && v < m->nverts; v++)
			if (mk[v])
				eye[v] = (uint8_t)(1 + k);
		free(mk);
		if (rc)
			goto out;
	}
	if (!m->corner_uv) {
		m->corner_uv = malloc(6 * sizeof(float) * (m->ntris ? m->ntris : 1));
		if (!m->corner_uv) {
			rc = -ENOMEM;
			goto out;
		}
		for (uint32_t t = 0; t < m->ntris; t++)
			for (int k = 0; k < 3; k++)
				mesh_corner_uv(m, t, k, m->corner_uv + 6 * (size_t)t + 2 * k);
	}
	for (uint32_t t = 0; t < m->ntris; t++) {
		float *uv = m->corner_uv + 6 * (size_t)t;
		double umin = fmin(uv[0], fmin(uv[2], uv[4]));
		uint32_t v0 = m->tris[3 * t];
		int tile = eye[v0] ? ICT_EYE_TILE + eye[v0] - 1 : (int)floor(umin);

		if (tile < 0 || tile >= ICT_TILES || (tile >= ICT_EYE_TILE && !eye[v0])) {
			rc = errbuf_set(eb, -EINVAL, "ICT-FaceKit triangle %u: u %.3f outside the "
					"4 material tiles", t, umin);
			goto out;
		}
		double box[4];

		ict_tile_box(tile, box);
		for (int k = 0; k < 3; k++) {
			double u = uv[2 * k] - floor(umin), v = uv[2 * k + 1];

			uv[2 * k] = (float)(box[0] + u * box[2]);
			uv[2 * k + 1] = (float)(box[1] + v * box[3]);
		}
	}
	rc = 0;
out:
	free(eye);
	return rc;
}

int fit_truth_subject_ict(unsigned seed, const char *shared_dir, struct fit_truth_subject *s,
			  struct errbuf *eb)
{
	uint64_t st = 0x7777ull + seed * 0x10001ull;
	char path[4096];
	float *generic = NULL;
	int rc;

	memset(s, 0, sizeof(*s));
	s->kind = FIT_TRUTH_ICT;
	s->seed = seed;
	if ((rc = ict_file(shared_dir, "generic_neutral_mesh.obj", path, sizeof(path))))
		return errbuf_set(eb, rc, "ICT-FaceKit path too long");
	FILE *f = fopen(path, "r");
	if (!f)
		return errbuf_set(eb, -ENOENT, "ICT-FaceKit data not found (%s); set SHARED_DIR to "
				  "the directory holding data/ict-facekit", path);
	fclose(f);
	if ((rc = mesh_load(path, &s->mesh, eb)))
		return rc;
	s->mesh.unit_mm = 10;
	if ((rc = ict_file(shared_dir, "regions.json", path, sizeof(path))) ||
	    (rc = ict_drop_aids(path, &s->mesh, eb)) ||
	    (rc = ict_pack_tiles(path, &s->mesh, eb)))
		goto err;
	if ((rc = ict_file(shared_dir, "landmarks68.json", path, sizeof(path))) ||
	    (rc = ict_landmarks(path, s->landmarks, s->mesh.nverts, eb)))
		goto err;
	generic = malloc(sizeof(float) * 3 * s->mesh.nverts);
	if (!generic) {
		rc = -ENOMEM;
		goto err;
	}
	memcpy(generic, s->mesh.pos, sizeof(float) * 3 * s->mesh.nverts);
	for (int k = 0; k < FIT_TRUTH_ICT_MODES; k++) {
		char name[32];

		s->factors[k] = rng_normal(&st);
		snprintf(s->factor_names[k], sizeof(s->factor_names[k]), "identity%03d", k);
		snprintf(name, sizeof(name), "identity%03d.obj.gz", k);
		if ((rc = ict_file(shared_dir, name, path, sizeof(path))) ||
		    (rc = ict_add_mode(path, generic, s->mesh.pos, s->mesh.nverts, s->factors[k], eb)))
			goto err;
	}
	s->nfactors = FIT_TRUTH_ICT_MODES;
	free(generic);
	return 0;
err:
	free(generic);
	mesh_free(&s->mesh);
	return rc;
}

int fit_truth_write_obj(const char *path, const struct mesh *m, struct errbuf *eb)
{
	FILE *f = fopen(path, "w");

	if (!f)
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	fprintf(f, "# fit_truth subject: %u vertices, %u triangles, 1 unit = %g mm\n", m->nverts,
		m->ntris, m->unit_mm);
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "v %.9g %.9g %.9g\n", m->pos[3 * i], m->pos[3 * i + 1], m->pos[3 * i + 2]);
	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			float uv[2];

			mesh_corner_uv(m, t, k, uv);
			fprintf(f, "vt %.9g %.9g\n", uv[0], uv[1]);
		}
	for (uint32_t t = 0; t < m->ntris; t++)
		fprintf(f, "f %u/%u %u/%u %u/%u\n", m->tris[3 * t] + 1, 3 * t + 1,
			m->tris[3 * t + 1] + 1, 3 * t + 2, m->tris[3 * t + 2] + 1, 3 * t + 3);
	if (fclose(f))
		return errbuf_set(eb, -EIO, "%s: write failed", path);
	return 0;
}

/* ---- texture ------------------------------------------------------------ */

/* contour polylines drawn as lines: [first, last] landmarks, closed */
static const int contour_ranges[][2] = { { 36, 41 }, { 42, 47 }, { 48, 59 }, { 60, 67 } };

static double dist2(const double a[3], const double b[3])
{
	double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];

	return dx * dx + dy * dy + dz * dz;
}

static double seg_dist2(const double p[3], const double a[3], const double b[3])
{
	double ab[3], ap[3], l2 = 0, t = 0, q[3];

	for (int k = 0; k < 3; k++) {
		ab[k] = b[k] - a[k];
		ap[k] = p[k] - a[k];
		l2 += ab[k] * ab[k];
		t += ab[k] * ap[k];
	}
	t = l2 > 0 ? t / l2 : 0;
	t = t < 0 ? 0 : t > 1 ? 1 : t;
	for (int k = 0; k < 3; k++)
		q[k] = a[k] + t * ab[k];
	return dist2(p, q);
}

static void model_mm(const struct mesh *m, uint32_t v, double out[3])
{
	for (int k = 0; k < 3; k++)
		out[k] = m->pos[3 * v + k] * m->unit_mm;
}

#define DOTS_PER_TRI 4

/* Area-weighted (unnormalised) normal of triangle t. */
static void tri_normal(const struct mesh *m, uint32_t t, double n[3])
{
	double p[3][3], a[3], b[3];

	for (int k = 0; k < 3; k++)
		model_mm(m, m->tris[3 * t + k], p[k]);
	for (int q = 0; q < 3; q++) {
		a[q] = p[1][q] - p[0][q];
		b[q] = p[2][q] - p[0][q];
	}
	n[0] = a[1] * b[2] - a[2] * b[1];
	n[1] = a[2] * b[0] - a[0] * b[2];
	n[2] = a[0] * b[1] - a[1] * b[0];
}

static double unit_dot(const double a[3], const double b[3])
{
	double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
	double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);

	return la > 0 && lb > 0 ? (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (la * lb) : 0;
}

static void tri_sphere(const struct mesh *m, uint32_t t, double ctr[3], double *rad)
{
	double p[3][3];

	ctr[0] = ctr[1] = ctr[2] = 0;
	for (int k = 0; k < 3; k++) {
		model_mm(m, m->tris[3 * t + k], p[k]);
		for (int q = 0; q < 3; q++)
			ctr[q] += p[k][q] / 3;
	}
	*rad = 0;
	for (int k = 0; k < 3; k++)
		*rad = fmax(*rad, sqrt(dist2(p[k], ctr)));
}

/* Marks in tri_dots (DOTS_PER_TRI landmark ids + 1 per triangle, 0 = none)
 * the triangles of each landmark's dot, a decal on the skin around it:
 * those reached from the landmark's vertex across shared vertices while
 * they touch the dot's sphere and face within DECAL_MAX_DEG of the
 * landmark's normal. Other surfaces near the landmark in space (the other
 * lip, the eyeball) and folds (a lid's margin turning into the socket) stay
 * unmarked, so the dot's centroid is the landmark's. */
#define DECAL_MAX_DEG 60.0
static int mark_dot_triangles(const struct mesh *m, const uint32_t lmv[ANNOT_LANDMARKS],
			      const double lm[ANNOT_LANDMARKS][3], double rd, uint8_t *tri_dots)
{
	uint32_t *start = calloc((size_t)m->nverts + 1, sizeof(uint32_t));
	uint32_t *vt = malloc(sizeof(uint32_t) * 3 * (size_t)m->ntris + 1);
	uint32_t *queue = malloc(sizeof(uint32_t) * (size_t)m->ntris + 1);
	uint8_t *seen = calloc((size_t)m->ntris + 1, 1);
	int rc = -ENOMEM;

	if (!start || !vt || !queue || !seen)
		goto out;
	for (uint32_t c = 0; c < 3 * m->ntris; c++)
		start[m->tris[c] + 1]++;
	for (uint32_t v = 0; v < m->nverts; v++)
		start[v + 1] += start[v];
	{
		uint32_t *fill = calloc((size_t)m->nverts + 1, sizeof(uint32_t));
		if (!fill)
			goto out;
		for (uint32_t c = 0; c < 3 * m->ntris; c++) {
			uint32_t v = m->tris[c];
			vt[start[v] + fill[v]++] = c / 3;
		}
		free(fill);
	}
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t head = 0, tail = 0, v0 = lmv[i];

		double nl[3] = { 0, 0, 0 };

		memset(seen, 0, m->ntris);
		for (uint32_t k = start[v0]; k < start[v0 + 1]; k++) {
			double n[3];

			tri_normal(m, vt[k], n);
			for (int q = 0; q < 3; q++)
				nl[q] += n[q];
			seen[vt[k]] = 1;
			queue[tail++] = vt[k];
		}
		while (head < tail) {
			uint32_t t = queue[head++];
			uint8_t *d = tri_dots + (size_t)t * DOTS_PER_TRI;

			for (int q = 0; q < DOTS_PER_TRI; q++)
				if (!d[q]) {
					d[q] = (uint8_t)(i + 1);
					break;
				}
			for (int c = 0; c < 3; c++) {
				uint32_t v = m->tris[3 * t + c];

				for (uint32_t k = start[v]; k < start[v + 1]; k++) {
					uint32_t u = vt[k];
					double ctr[3], rad, n[3];

					if (seen[u])
						continue;
					seen[u] = 1;
					tri_sphere(m, u, ctr, &rad);
					tri_normal(m, u, n);
					if (dist2(lm[i], ctr) < (rad + rd) * (rad + rd) &&
					    unit_dot(n, nl) > cos(DECAL_MAX_DEG * M_PI / 180))
						queue[tail++] = u;
				}
			}
		}
	}
	rc = 0;
out:
	free(start);
	free(vt);
	free(queue);
	free(seen);
	return rc;
}

int fit_truth_paint(const struct fit_truth_subject *s, int size, struct image *tex)
{
	const struct mesh *m = &s->mesh;
	double lm[ANNOT_LANDMARKS][3], seg[80][2][3];
	int nseg = 0, rc;
	const double rd = FIT_TRUTH_DOT_MM, rl = FIT_TRUTH_LINE_MM;

	if ((rc = image_alloc(tex, size, size, 3)))
		return rc;
	for (size_t i = 0; i < (size_t)size * size; i++) {
		tex->pixels[3 * i] = FIT_TRUTH_SKIN_R;
		tex->pixels[3 * i + 1] = FIT_TRUTH_SKIN_G;
		tex->pixels[3 * i + 2] = FIT_TRUTH_SKIN_B;
	}
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		model_mm(m, s->landmarks[i], lm[i]);
	for (size_t c = 0; c < sizeof(contour_ranges) / sizeof(contour_ranges[0]); c++)
		for (int i = contour_ranges[c][0]; i <= contour_ranges[c][1]; i++) {
			int j = i == contour_ranges[c][1] ? contour_ranges[c][0] : i + 1;

			memcpy(seg[nseg][0], lm[i], sizeof(lm[i]));
			memcpy(seg[nseg][1], lm[j], sizeof(lm[j]));
			nseg++;
		}
	uint8_t *tri_dots = calloc((size_t)m->ntris + 1, DOTS_PER_TRI);
	if (!tri_dots || mark_dot_triangles(m, s->landmarks, lm, rd, tri_dots)) {
		free(tri_dots);
		image_free(tex);
		return -ENOMEM;
	}
	for (uint32_t t = 0; t < m->ntris; t++) {
		double p[3][3], ctr[3] = { 0, 0, 0 }, rad = 0, uv[3][2];
		int dots[ANNOT_LANDMARKS], nd = 0, segs[80], ns = 0;

		for (int k = 0; k < 3; k++) {
			float u[2];

			model_mm(m, m->tris[3 * t + k], p[k]);
			mesh_corner_uv(m, t, k, u);
			uv[k][0] = u[0] * size;			/* texel x (continuous) */
			uv[k][1] = (1 - u[1]) * size;		/* texel y, down */
			for (int q = 0; q < 3; q++)
				ctr[q] += p[k][q] / 3;
		}
		for (int k = 0; k < 3; k++)
			rad = fmax(rad, sqrt(dist2(p[k], ctr)));
		for (int q = 0; q < DOTS_PER_TRI; q++)
			if (tri_dots[(size_t)t * DOTS_PER_TRI + q])
				dots[nd++] = tri_dots[(size_t)t * DOTS_PER_TRI + q] - 1;
		for (int i = 0; i < nseg; i++)
			if (seg_dist2(ctr, seg[i][0], seg[i][1]) < (rad + rl) * (rad + rl))
				segs[ns++] = i;
		if (!nd && !ns)
			continue;
		double x0 = fmin(uv[0][0], fmin(uv[1][0], uv[2][0])), x1 = fmax(uv[0][0], fmax(uv[1][0], uv[2][0]));
		double y0 = fmin(uv[0][1], fmin(uv[1][1], uv[2][1])), y1 = fmax(uv[0][1], fmax(uv[1][1], uv[2][1]));
		double det = (uv[1][0] - uv[0][0]) * (uv[2][1] - uv[0][1]) -
			     (uv[2][0] - uv[0][0]) * (uv[1][1] - uv[0][1]);
		if (fabs(det) < 1e-12)
			continue;
		int ix0 = (int)floor(x0 - 1), ix1 = (int)ceil(x1 + 1);
		int iy0 = (int)floor(y0 - 1), iy1 = (int)ceil(y1 + 1);
		for (int y = iy0 < 0 ? 0 : iy0; y <= iy1 && y < size; y++)
			for (int x = ix0 < 0 ? 0 : ix0; x <= ix1 && x < size; x++) {
				double cx = x + 0.5, cy = y + 0.5;
				double b1 = ((cx - uv[0][0]) * (uv[2][1] - uv[0][1]) -
					     (uv[2][0] - uv[0][0]) * (cy - uv[0][1])) / det;
				double b2 = ((uv[1][0] - uv[0][0]) * (cy - uv[0][1]) -
					     (cx - uv[0][0]) * (uv[1][1] - uv[0][1])) / det;
				double b0 = 1 - b1 - b2, q[3];
				/* a texel's width beyond the edge: no cracks between triangles */
				const double e = -1.5 / fmax(1, fmax(x1 - x0, y1 - y0));

				if (b0 < e || b1 < e || b2 < e)
					continue;
				for (int k = 0; k < 3; k++)
					q[k] = b0 * p[0][k] + b1 * p[1][k] + b2 * p[2][k];
				uint8_t *px = tex->pixels + ((size_t)y * size + x) * 3;
				bool dot = false;
				for (int i = 0; i < nd && !dot; i++)
					dot = dist2(q, lm[dots[i]]) < rd * rd;
				if (dot) {
					px[1] = FIT_TRUTH_DOT_G;
					continue;
				}
				for (int i = 0; i < ns; i++)
					if (seg_dist2(q, seg[segs[i]][0], seg[segs[i]][1]) < rl * rl &&
					    px[1] != FIT_TRUTH_DOT_G) {
						px[0] = FIT_TRUTH_LINE_R;
						px[2] = FIT_TRUTH_LINE_B;
						break;
					}
			}
	}
	free(tri_dots);
	return 0;
}

/* ---- station ------------------------------------------------------------ */

void fit_truth_station(unsigned columns, struct emu_optics *o, struct emu_render_opts *r,
		       struct scan_meta *m)
{
	/* board/emu/emu_station.c's defaults: the station the emulator runs.
	 * Checked against a real scan (tests/integration/fit_truth.sh): every
	 * geometry, camera and motor field equals the daemon's; only the
	 * provenance differs: id "fit-truth", time 0, board_id "fit-truth",
	 * texture_file texture.png (the daemon stores a .ppm), its size and
	 * hash, frames_captured = columns and none dropped (the daemon counts
	 * the frames it took, ~620 at 120 deg/s and 200 fps, and its drops). */
	*o = (struct emu_optics){ .focal_mm = 2.5, .pixel_pitch_um = 6.0, .width = 320,
		.height = 240, .height_mm = 1200, .radius_mm = 500 };
	*r = (struct emu_render_opts){ .slit_x = 159, .slit_width = 2, .n_sub = 3, .n_time = 2 };
	memset(m, 0, sizeof(*m));
	m->format = SCANMETA_FORMAT;
	snprintf(m->id, sizeof(m->id), "fit-truth");
	m->start_deg = 0;
	m->range_deg = 360;
	m->columns = columns;
	m->rows = o->height;
	m->columns_per_rev = columns;
	m->deg_per_column = 360.0 / columns;
	/* heights on the axis: a row's pixel pitch seen at the axis distance */
	m->mm_per_row = o->pixel_pitch_um * 1e-3 * o->radius_mm / o->focal_mm;
	m->row0_height_mm = o->height_mm + o->height / 2.0 * m->mm_per_row;
	snprintf(m->camera.device, sizeof(m->camera.device), "/dev/video0");
	snprintf(m->camera.pixel_format, sizeof(m->camera.pixel_format), "RGB3");
	m->camera.frame_width = o->width;
	m->camera.frame_height = o->height;
	m->camera.slit_x = r->slit_x;
	m->camera.slit_width = r->slit_width;
	m->camera.exposure_us = 1000;
	m->camera.focal_mm = o->focal_mm;
	m->camera.pixel_pitch_um = o->pixel_pitch_um;
	m->camera.height_mm = o->height_mm;
	m->camera.radius_mm = o->radius_mm;
	m->motor.steps_per_rev = 200 * 8;
	m->motor.home_offset_deg = 0;
	m->motor.max_speed_dps = 120;
	m->motor.accel_dps2 = 720;
	m->frames_captured = columns;
	m->frames_dropped = 0;
	m->calibration_version = 0;
	snprintf(m->firmware_version, sizeof(m->firmware_version), "%s", FIRMWARE_VERSION);
	snprintf(m->board_id, sizeof(m->board_id), "fit-truth");
	snprintf(m->texture_file, sizeof(m->texture_file), "texture.png");
}

double fit_truth_blur_deg(const struct scan_meta *m)
{
	return m->motor.max_speed_dps * m->camera.exposure_us * 1e-6;
}

void fit_truth_world(const struct mesh *m, double centre_z_mm, const float p[3], double w[3])
{
	float lo[3], hi[3];
	double u = m->unit_mm > 0 ? m->unit_mm : 10;

	mesh_bounds(m, lo, hi);
	/* the same float arithmetic as emu_subject_mesh.c's placement */
	double cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2, cz = (lo[2] + hi[2]) / 2;
	w[0] = (float)((p[2] - cz) * u);
	w[1] = (float)((p[0] - cx) * u);
	w[2] = (float)((p[1] - cy) * u + centre_z_mm);
}

/* Camera frame at arm angle th (deg): centre, forward, image-x (tangent). */
static void camera_at(const struct emu_optics *o, double th, double c[3], double f[3], double r[3])
{
	double a = th * M_PI / 180;

	c[0] = o->radius_mm * cos(a);
	c[1] = o->radius_mm * sin(a);
	c[2] = o->height_mm;
	f[0] = -cos(a);
	f[1] = -sin(a);
	f[2] = 0;
	r[0] = -sin(a);
	r[1] = cos(a);
	r[2] = 0;
}

/* Sensor x offset (mm from the optical centre) of world point w at angle th. */
static double sensor_x_mm(const struct emu_optics *o, const double w[3], double th)
{
	double c[3], f[3], r[3], d[3];

	camera_at(o, th, c, f, r);
	for (int k = 0; k < 3; k++)
		d[k] = w[k] - c[k];
	return o->focal_mm * (d[0] * r[0] + d[1] * r[1]) / (d[0] * f[0] + d[1] * f[1]);
}

void fit_truth_pixel(const struct emu_optics *o, const struct scan_meta *meta,
		     const double w[3], double *theta_deg, double *row, double *px, double *py)
{
	const double p = o->pixel_pitch_um * 1e-3;
	/* the slit's centre column: the texture samples its mean */
	const double us = meta->camera.slit_x + meta->camera.slit_width / 2.0;
	const double xs = (us - o->width / 2.0) * p;
	/* the angle facing the point, then bisection for an off-centre slit:
	 * sensor x falls as the arm turns past the point */
	double th0 = atan2(w[1], w[0]) * 180 / M_PI;
	double lo = th0 - 45, hi = th0 + 45;

	for (int it = 0; it < 200 && hi - lo > 1e-12; it++) {
		double mid = (lo + hi) / 2;

		if (sensor_x_mm(o, w, mid) - xs > 0)
			lo = mid;
		else
			hi = mid;
	}
	double th = (lo + hi) / 2, c[3], f[3], r[3], d[3];
	camera_at(o, th, c, f, r);
	for (int k = 0; k < 3; k++)
		d[k] = w[k] - c[k];
	double depth = d[0] * f[0] + d[1] * f[1];
	double ys = o->focal_mm * d[2] / depth;
	*theta_deg = fmod(fmod(th, 360) + 360, 360);
	*row = o->height / 2.0 - ys / p;
	double x = (*theta_deg - meta->start_deg) / meta->deg_per_column;
	double span = meta->columns_per_rev ? meta->columns_per_rev : meta->columns;
	*px = fmod(fmod(x, span) + span, span);
	if (*px >= span - 1e-9)
		*px = 0;
	*py = *row;
}

void fit_truth_project(const struct fit_truth_subject *s, const struct emu_subject *subj,
		       const struct emu_optics *o, const struct scan_meta *meta,
		       struct fit_truth_landmark out[ANNOT_LANDMARKS])
{
	const double us = meta->camera.slit_x + meta->camera.slit_width / 2.0;

	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		struct fit_truth_landmark *l = &out[i];

		fit_truth_world(&s->mesh, o->height_mm, s->mesh.pos + 3 * (size_t)s->landmarks[i],
				l->world);
		fit_truth_pixel(o, meta, l->world, &l->theta_deg, &l->sensor_row, &l->px, &l->py);
		/* occlusion: the emulator's own ray through that sensor point; a
		 * ray exactly through a vertex or edge (the nose tip on the
		 * symmetry plane) may slip between triangles, so a few rays
		 * 0.02 px around it are cast too and the nearest agreement kept */
		static const double jit[5][2] = { { 0, 0 }, { .02, 0 }, { -.02, 0 }, { 0, .02 },
						  { 0, -.02 } };
		l->hit_gap_mm = INFINITY;
		for (int k = 0; k < 5 && subj; k++) {
			double org[3], dir[3], t = 0;

			emu_optics_ray(o, l->theta_deg, us + jit[k][0], l->sensor_row + jit[k][1], org,
				       dir);
			double dist = sqrt(dist2(l->world, org));
			if (emu_subject_hit(subj, org, dir, &t) &&
			    fabs(dist - t) < fabs(l->hit_gap_mm))
				l->hit_gap_mm = dist - t;
		}
		l->visible = fabs(l->hit_gap_mm) < VISIBLE_TOL_MM;
	}
}

double fit_truth_find_dot(const struct image *tex, double px, double py, double wx, double wy,
			  double *cx, double *cy)
{
	double sw = 0, sx = 0, sy = 0;
	const double g0 = FIT_TRUTH_SKIN_G, g1 = FIT_TRUTH_DOT_G;

	for (int y = (int)floor(py - wy); y <= (int)floor(py + wy); y++) {
		if (y < 0 || y >= tex->height)
			continue;
		for (int x = (int)floor(px - wx); x <= (int)floor(px + wx); x++) {
			int xx = ((x % tex->width) + tex->width) % tex->width;
			double g = tex->pixels[((size_t)y * tex->width + xx) * tex->channels +
					      (tex->channels >= 3 ? 1 : 0)];
			double a = (g - g0) / (g1 - g0);

			if (a <= 0.02)
				continue;
			sw += a;
			sx += a * (x + 0.5);
			sy += a * (y + 0.5);
		}
	}
	if (sw > 0) {
		*cx = sx / sw;
		*cy = sy / sw;
	}
	return sw;
}

int fit_truth_check_dots(const struct image *tex, unsigned columns,
			 const struct fit_truth_landmark lm[ANNOT_LANDMARKS],
			 struct fit_truth_dot out[ANNOT_LANDMARKS])
{
	const double wx = FIT_TRUTH_DOT_WX, wy = FIT_TRUTH_DOT_WY;
	int n = 0;

	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		struct fit_truth_dot *d = &out[i];
		bool isolated = lm[i].visible;

		memset(d, 0, sizeof(*d));
		for (int j = 0; j < ANNOT_LANDMARKS && isolated; j++) {
			double dx = fabs(lm[j].px - lm[i].px);

			dx = fmin(dx, columns - dx);
			if (j != i && dx < wx + 4 && fabs(lm[j].py - lm[i].py) < wy + 3)
				isolated = false;
		}
		if (!isolated)
			continue;
		d->weight = fit_truth_find_dot(tex, lm[i].px, lm[i].py, wx, wy, &d->cx, &d->cy);
		d->checked = true;
		if (d->weight > 0) {
			double dx = fabs(d->cx - lm[i].px);

			dx = fmin(dx, columns - dx);
			d->err_px = hypot(dx, d->cy - lm[i].py);
		} else {
			d->err_px = INFINITY;
		}
		n++;
	}
	return n;
}

int fit_truth_write_oracle(const char *path, const struct fit_truth_subject *s,
			   const struct emu_optics *o, const struct scan_meta *meta,
			   struct errbuf *eb)
{
	const struct mesh *m = &s->mesh;
	double span = meta->columns_per_rev ? meta->columns_per_rev : meta->columns;
	float *uv = malloc(sizeof(float) * 2 * (m->nverts ? m->nverts : 1));
	FILE *f;

	if (!uv)
		return -ENOMEM;
	for (uint32_t v = 0; v < m->nverts; v++) {
		double w[3], th, row, px, py;

		fit_truth_world(m, o->height_mm, m->pos + 3 * (size_t)v, w);
		fit_truth_pixel(o, meta, w, &th, &row, &px, &py);
		uv[2 * v] = (float)(px / span);
		uv[2 * v + 1] = (float)(1 - py / meta->rows);
	}
	if (!(f = fopen(path, "w"))) {
		free(uv);
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	}
	fprintf(f, "# fit_truth oracle: the subject with the station's projection as UVs\n");
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "v %.9g %.9g %.9g\n", m->pos[3 * i], m->pos[3 * i + 1], m->pos[3 * i + 2]);
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "vt %.9g %.9g\n", uv[2 * i], uv[2 * i + 1]);
	for (uint32_t t = 0; t < m->ntris; t++)
		fprintf(f, "f %u/%u %u/%u %u/%u\n", m->tris[3 * t] + 1, m->tris[3 * t] + 1,
			m->tris[3 * t + 1] + 1, m->tris[3 * t + 1] + 1, m->tris[3 * t + 2] + 1,
			m->tris[3 * t + 2] + 1);
	free(uv);
	if (fclose(f))
		return errbuf_set(eb, -EIO, "%s: write failed", path);
	return 0;
}
