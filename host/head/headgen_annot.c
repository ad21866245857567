/* headgen_annot.c - landmarks, organ contour loops and regions of the generated head. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/head/headgen_priv.h"

/* The jaw rays' forward reach relative to the face's, beside the ears and
 * at the chin. Side: the Multi-PIE jaw line follows the face's outline to
 * in front of the ears, as the ICT-FaceKit head's 68 indices place it
 * (landmark 0 about 5 cm behind the outer eye corner, 56 degrees round
 * from the front); the earlier rule's default landmark 0 sat on the cheek,
 * 2.5 cm behind it. Chin: its lowest front point, where the earlier rule
 * put it. */
#define JAW_REACH_SIDE 0.45f
#define JAW_REACH_CHIN 0.93f

uint32_t headgen_vertex_at(const struct headgen_gen *g, int row, int col)
{
	return g->map[row * g->nc + col];
}

/* Vertex ids along row r from column c0 to c1 (either direction). */
static int row_loop(const struct headgen_gen *g, int r, int c0, int c1, uint32_t *out)
{
	int n = 0, step = c1 >= c0 ? 1 : -1;

	for (int c = c0;; c += step) {
		uint32_t v = headgen_vertex_at(g, r, c);

		if (!n || out[n - 1] != v)
			out[n++] = v;
		if (c == c1)
			break;
	}
	return n;
}

/* The front-facing vertex nearest to (x, y) seen from the front. */
static uint32_t nearest_front(const struct mesh *m, const float *nrm, float x, float y,
			      float min_nz)
{
	uint32_t best = 0;
	float bd = INFINITY;

	for (uint32_t v = 0; v < m->nverts; v++) {
		const float *p = m->pos + 3 * v;
		float d = (p[0] - x) * (p[0] - x) + (p[1] - y) * (p[1] - y);

		if (p[2] > 0 && nrm[3 * v + 2] > min_nz && d < bd) {
			bd = d;
			best = v;
		}
	}
	return best;
}

/* The vertex nearest to point q. */
static uint32_t nearest_vertex(const struct mesh *m, const float q[3])
{
	uint32_t best = 0;
	float bd = INFINITY;

	for (uint32_t v = 0; v < m->nverts; v++) {
		const float *p = m->pos + 3 * v;
		float d = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
			  (p[2] - q[2]) * (p[2] - q[2]);

		if (d < bd) {
			bd = d;
			best = v;
		}
	}
	return best;
}

/* The vertex nearest to where the ray from (0, y, the head's centre depth)
 * along (dx, dy, dz) leaves the head's surface. */
static uint32_t surface_cast(const struct mesh *m, const struct headgen_layout *L, float dx, float y,
			 float dy, float dz)
{
	float o[3] = { 0, y, L->centre[2] }, d[3] = { dx, dy, dz }, hit[3], r;
	float n = sqrtf(dx * dx + dy * dy + dz * dz);

	for (int q = 0; q < 3; q++)
		d[q] /= n;
	r = headgen_cast(L, o, d);
	for (int q = 0; q < 3; q++)
		hit[q] = o[q] + r * d[q];
	return nearest_vertex(m, hit);
}

static int set_loop(struct annotations *a, enum annot_curve c, const uint32_t *v, int n)
{
	return annot_set_curve(a, c, v, (uint32_t)n);
}

static int add_region_where(struct annotations *a, const struct mesh *m, const char *name,
			    int (*in)(const struct headgen_layout *, const float *),
			    const struct headgen_layout *L)
{
	uint32_t *ids = malloc(((size_t)m->nverts + 1) * sizeof(uint32_t)), n = 0;
	int rc;

	if (!ids)
		return -ENOMEM;
	for (uint32_t v = 0; v < m->nverts; v++)
		if (in(L, m->pos + 3 * v))
			ids[n++] = v;
	rc = annot_add_region(a, name, ids, n);
	free(ids);
	return rc;
}

static int in_mouth(const struct headgen_layout *L, const float *p)
{
	return fabsf(p[0]) < L->mouth_hw + 0.5f && p[1] < L->mouth_y + L->lip_up + 0.4f &&
	       p[1] > L->mouth_y - L->lip_down - 0.4f && p[2] > 6.5f;
}

static int in_eye(const struct headgen_layout *L, const float *p, float side)
{
	float dx = (p[0] - side * L->eye_x) / (L->eye_hw + 0.5f), dy = (p[1] - L->eye_y) / 1.1f;

	return dx * dx + dy * dy < 1 && p[2] > 5.5f;
}

static int in_eye_r(const struct headgen_layout *L, const float *p)
{
	return in_eye(L, p, -1);
}

static int in_eye_l(const struct headgen_layout *L, const float *p)
{
	return in_eye(L, p, 1);
}

static int in_nose(const struct headgen_layout *L, const float *p)
{
	return fabsf(p[0]) < L->nose_hw + 0.3f && p[1] < L->nasion_y && p[1] > L->nose_base_y - 0.2f &&
	       p[2] > 8.3f;
}

static int in_ear(const struct headgen_layout *L, const float *p, float side)
{
	return side * p[0] > L->ear_x - 0.9f && fabsf(p[1] - L->ear_y) < L->ear_h / 2 + 0.3f &&
	       fabsf(p[2] - L->ear_z) < 2.4f;
}

static int in_ear_r(const struct headgen_layout *L, const float *p)
{
	return in_ear(L, p, -1);
}

static int in_ear_l(const struct headgen_layout *L, const float *p)
{
	return in_ear(L, p, 1);
}

static int in_face(const struct headgen_layout *L, const float *p)
{
	return p[2] > 3.0f && p[1] < L->brow_y + 2.5f && p[1] > L->chin_y - 0.3f &&
	       fabsf(p[0]) < 6.6f;
}

static int in_forehead(const struct headgen_layout *L, const float *p)
{
	return p[2] > 4.0f && p[1] > L->brow_y + 0.9f && p[1] < L->brow_y + 4.0f &&
	       fabsf(p[0]) < 4.5f;
}

static int in_neck(const struct headgen_layout *L, const float *p)
{
	return p[1] < L->chin_y - 1.2f && !(p[2] > 3.0f && p[1] > L->chin_y - 2.0f);
}

static int in_scalp(const struct headgen_layout *L, const float *p)
{
	return (p[1] > L->brow_y + 4.0f) || (p[2] < -2.0f && p[1] > L->ear_y + L->ear_h / 2);
}

int headgen_annotate(const struct headgen_gen *g, const struct mesh *m, struct annotations *a)
{
	const struct headgen_layout *L = &g->L;
	uint32_t *buf = malloc(((size_t)g->nc + 1) * sizeof(uint32_t));
	float *nrm = malloc(((size_t)m->nverts * 3 + 1) * sizeof(float));
	uint32_t *lm = a->landmarks;
	int n, rc = -ENOMEM;

	if (!buf || !nrm)
		goto out;
	mesh_vertex_normals(m, nrm);
	a->unit_mm = 10.0;
	a->mouth_closed = 0;

	/* eyes: side 0 = subject's right (-X) */
	for (int s = 0; s < 2; s++) {
		int ci = g->c_ei[s], co = g->c_eo[s];
		enum annot_curve cu = s ? CURVE_EYE_LEFT_UPPER : CURVE_EYE_RIGHT_UPPER;
		enum annot_curve cl = s ? CURVE_EYE_LEFT_LOWER : CURVE_EYE_RIGHT_LOWER;
		int c_start = s ? ci : co, c_end = s ? co : ci;	/* Multi-PIE order */
		int base = s ? 42 : 36;

		/* lid points at a third and two thirds from the outer corner, so
		 * that the two eyes mirror each other */
		n = row_loop(g, g->r_ul, c_start, c_end, buf);
		if ((rc = set_loop(a, cu, buf, n)))
			goto out;
		lm[base] = buf[0];
		lm[base + 3] = buf[n - 1];
		lm[base + 1] = buf[s ? n - 1 - (2 * (n - 1)) / 3 : (n - 1) / 3];
		lm[base + 2] = buf[s ? n - 1 - (n - 1) / 3 : (2 * (n - 1)) / 3];
		n = row_loop(g, g->r_ll, c_end, c_start, buf);
		if ((rc = set_loop(a, cl, buf, n)))
			goto out;
		lm[base + 4] = buf[s ? (n - 1) / 3 : n - 1 - (2 * (n - 1)) / 3];
		lm[base + 5] = buf[s ? (2 * (n - 1)) / 3 : n - 1 - (n - 1) / 3];
	}
	/* mouth */
	{
		int cr = g->c_mc[0], cl = g->c_mc[1], cm = g->c_mid;

		n = row_loop(g, g->r_uo, cr, cm, buf);
		if ((rc = set_loop(a, CURVE_MOUTH_UPPER1, buf, n)))
			goto out;
		lm[48] = buf[0];
		lm[49] = buf[(n - 1) / 3];
		lm[50] = buf[(2 * (n - 1)) / 3];
		lm[51] = buf[n - 1];
		n = row_loop(g, g->r_uo, cm, cl, buf);
		if ((rc = set_loop(a, CURVE_MOUTH_UPPER2, buf, n)))
			goto out;
		lm[52] = buf[n - 1 - (2 * (n - 1)) / 3];
		lm[53] = buf[n - 1 - (n - 1) / 3];
		lm[54] = buf[n - 1];
		n = row_loop(g, g->r_lo, cl, cr, buf);
		if ((rc = set_loop(a, CURVE_MOUTH_LOWER, buf, n)))
			goto out;
		for (int k = 1; k <= 2; k++) {
			lm[54 + k] = buf[(k * (n - 1)) / 6];
			lm[60 - k] = buf[n - 1 - (k * (n - 1)) / 6];
		}
		lm[57] = buf[(n - 1) / 2];
		n = row_loop(g, g->r_iu, cr, cl, buf);
		if ((rc = set_loop(a, CURVE_MOUTH_MIDDLE1, buf, n)))
			goto out;
		lm[60] = buf[1];
		lm[61] = buf[(n - 1) / 4];
		lm[62] = buf[(n - 1) / 2];
		lm[63] = buf[n - 1 - (n - 1) / 4];
		lm[64] = buf[n - 2];
		n = row_loop(g, g->r_il, cl, cr, buf);
		if ((rc = set_loop(a, CURVE_MOUTH_MIDDLE2, buf, n)))
			goto out;
		lm[65] = buf[(n - 1) / 4];
		lm[66] = buf[(n - 1) / 2];
		lm[67] = buf[n - 1 - (n - 1) / 4];
	}
	/* jaw line 0..16, right ear level -> chin -> left: the outline ellipse
	 * seen from the front (x, y of each point) is cast onto the surface along
	 * a ray from the ellipse's centre at the head's centre depth (z gets the
	 * forward reach of the face, from JAW_REACH_SIDE of it at ear level to
	 * JAW_REACH_CHIN at the chin), and
	 * the vertex nearest to the hit is the landmark. (The front-facing vertex
	 * nearest to (x, y) was ill-defined on the steep sides of the face and
	 * under the chin: a 4 % wider face moved landmark 0 by 46 mm, from the
	 * cheek to beside the ear.) */
	for (int k = 0; k <= 16; k++) {
		float t = (float)M_PI * (float)k / 16.0f, y0 = L->eye_y - 1.0f;
		float X = g->p->face_width / 2 - 0.4f, Y = y0 - L->chin_y - 0.1f;
		float zr = (L->eye_z - L->centre[2]) *
			   (JAW_REACH_SIDE + (JAW_REACH_CHIN - JAW_REACH_SIDE) * sinf(t));
		lm[k] = surface_cast(m, L, -X * cosf(t) * (1 - 0.25f * sinf(t)), y0, -Y * sinf(t), zr);
	}
	/* brows 17..21 (right, outer -> inner), 22..26 (left, inner -> outer) */
	for (int k = 0; k < 5; k++) {
		float t = (float)k / 4.0f;
		float x = L->eye_x + L->eye_hw + 0.5f - t * (2 * L->eye_hw + 0.5f);
		float y = L->brow_y - 0.35f + 0.45f * sinf((float)M_PI * (0.2f + 0.7f * t));

		lm[17 + k] = surface_cast(m, L, -x, y, 0.0f, L->eye_z - L->centre[2]);
		lm[26 - k] = surface_cast(m, L, x, y, 0.0f, L->eye_z - L->centre[2]);
	}
	/* nose bridge 27..30 on the middle column, tip = most forward */
	{
		int best = g->r_ebot;
		float bz = -INFINITY;

		for (int r = g->r_etop; r < g->r_mtop; r++) {
			uint32_t v = headgen_vertex_at(g, r, g->c_mid);

			if (m->pos[3 * v + 2] > bz) {
				bz = m->pos[3 * v + 2];
				best = r;
			}
		}
		lm[30] = headgen_vertex_at(g, best, g->c_mid);
		float ytip = m->pos[3 * lm[30] + 1];
		for (int k = 0; k < 3; k++) {
			float y = L->nasion_y + (ytip - L->nasion_y) * (float)k / 3.0f;
			int br = 0;
			float bd = INFINITY;

			for (int r = 1; r < best; r++) {
				float d = fabsf(m->pos[3 * headgen_vertex_at(g, r, g->c_mid) + 1] - y);

				if (d < bd) {
					bd = d;
					br = r;
				}
			}
			lm[27 + k] = headgen_vertex_at(g, br, g->c_mid);
		}
	}
	/* nose base 31..35 */
	for (int k = 0; k < 5; k++) {
		float x = L->nose_hw * 0.62f * ((float)k - 2) / 2.0f;
		float y = L->nose_base_y + (k == 2 ? 0.05f : 0.2f + 0.1f * fabsf((float)k - 2));

		lm[31 + k] = nearest_front(m, nrm, x, y, -0.2f);
	}
	if ((rc = add_region_where(a, m, "face", in_face, L)) ||
	    (rc = add_region_where(a, m, "forehead", in_forehead, L)) ||
	    (rc = add_region_where(a, m, "mouth", in_mouth, L)) ||
	    (rc = add_region_where(a, m, "eye_right", in_eye_r, L)) ||
	    (rc = add_region_where(a, m, "eye_left", in_eye_l, L)) ||
	    (rc = add_region_where(a, m, "nose", in_nose, L)) ||
	    (rc = add_region_where(a, m, "ear_right", in_ear_r, L)) ||
	    (rc = add_region_where(a, m, "ear_left", in_ear_l, L)) ||
	    (rc = add_region_where(a, m, "neck", in_neck, L)) ||
	    (rc = add_region_where(a, m, "scalp", in_scalp, L)))
		goto out;
	rc = 0;
out:
	free(buf);
	free(nrm);
	return rc;
}
