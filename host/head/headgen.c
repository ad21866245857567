/* headgen.c - the default generic head: a ray-cast grid with feature-following rows, welded, annotated. */
#include "host/head/headgen.h"
#include "host/mesh/mesh_weld.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "host/head/headgen_priv.h"

#define DEG ((float)M_PI / 180.0f)

void headgen_params_default(struct headgen_params *p)
{
	p->head_height = 22.5f;
	p->head_width = 15.4f;
	p->head_depth = 19.8f;
	p->face_width = 13.6f;
	p->jaw_width = 10.6f;
	p->chin_width = 3.6f;
	p->eye_spacing = 6.3f;
	p->eye_width = 2.9f;
	p->eye_height = 1.0f;
	p->nose_length = 4.7f;
	p->nose_width = 3.4f;
	p->nose_projection = 2.2f;
	p->mouth_width = 5.0f;
	p->mouth_height = 1.8f;
	p->lip_fullness = 0.8f;
	p->ear_size = 6.2f;
	p->neck_radius = 5.6f;
	p->neck_length = 8.0f;
	p->resolution = 1;
}

#define HG_PARAM(n, lo, hi) { #n, offsetof(struct headgen_params, n), lo, hi }
const struct headgen_param headgen_param_table[HEADGEN_NPARAMS] = {
	HG_PARAM(head_height, 16, 30),
	HG_PARAM(head_width, 11, 20),
	HG_PARAM(head_depth, 15, 25),
	HG_PARAM(face_width, 10, 18),
	HG_PARAM(jaw_width, 7, 16),
	HG_PARAM(chin_width, 1.5f, 7),
	HG_PARAM(eye_spacing, 4.5f, 8.5f),
	HG_PARAM(eye_width, 1.8f, 4),
	HG_PARAM(eye_height, 0.4f, 1.6f),
	HG_PARAM(nose_length, 3, 6.5f),
	HG_PARAM(nose_width, 2.2f, 5.5f),
	HG_PARAM(nose_projection, 1, 3.5f),
	HG_PARAM(mouth_width, 3, 7.5f),
	HG_PARAM(mouth_height, 0.8f, 3),
	HG_PARAM(lip_fullness, 0.3f, 1.4f),
	HG_PARAM(ear_size, 4, 8.5f),
	HG_PARAM(neck_radius, 4, 8),
	HG_PARAM(neck_length, 4, 14),
};

int headgen_params_check(const struct headgen_params *p, struct errbuf *eb)
{
	for (int i = 0; i < HEADGEN_NPARAMS; i++) {
		const struct headgen_param *r = &headgen_param_table[i];
		float v = *(const float *)((const char *)p + r->offset);
		if (!(v >= r->lo && v <= r->hi))
			return errbuf_set(eb, -EINVAL, "headgen: %s = %g cm is outside %g..%g",
					  r->name, v, r->lo, r->hi);
	}
	if (p->resolution < 1 || p->resolution > 4)
		return errbuf_set(eb, -EINVAL, "headgen: resolution %d is outside 1..4", p->resolution);
	if (p->eye_spacing + p->eye_width > p->face_width - 2.5f)
		return errbuf_set(eb, -EINVAL, "headgen: the eyes (spacing %g + width %g) do not fit in the face (width %g)",
				  p->eye_spacing, p->eye_width, p->face_width);
	if (p->eye_width > p->eye_spacing - 1.5f)
		return errbuf_set(eb, -EINVAL, "headgen: eyes %g wide with %g spacing would touch",
				  p->eye_width, p->eye_spacing);
	if (p->mouth_width > p->jaw_width - 2.0f)
		return errbuf_set(eb, -EINVAL, "headgen: mouth %g wider than the jaw %g allows",
				  p->mouth_width, p->jaw_width);
	if (p->jaw_width > p->face_width + 0.5f || p->face_width > p->head_width + 0.5f)
		return errbuf_set(eb, -EINVAL, "headgen: jaw %g / face %g / head %g widths out of order",
				  p->jaw_width, p->face_width, p->head_width);
	return 0;
}

static float theta_of_y(const struct headgen_gen *g, float y, float rho)
{
	return atan2f(rho, y - g->L.centre[1]);
}

static float smooth01(float x)
{
	x = x < 0 ? 0 : x > 1 ? 1 : x;
	return x * x * (3 - 2 * x);
}

/* Appends n rows evenly from the last row to theta_end. */
static void seg(struct headgen_gen *g, float theta_end, int n)
{
	float a = g->th[g->nr - 1];

	n *= g->res;
	for (int k = 1; k <= n && g->nr < HEADGEN_MAX_ROWS; k++)
		g->th[g->nr++] = a + (theta_end - a) * (float)k / (float)n;
}

static void build_rows(struct headgen_gen *g)
{
	const struct headgen_layout *L = &g->L;
	float ey = L->eye_y, my = L->mouth_y;

	g->rho_e = L->eye_z - L->centre[2];
	g->rho_m = L->mouth_z + 0.8f - L->centre[2];
	g->nr = 1;
	g->th[0] = 0;
	seg(g, theta_of_y(g, L->brow_y + 2.6f, g->rho_e), 9);
	seg(g, theta_of_y(g, ey + L->lid_up + 0.9f, g->rho_e), 4);
	g->r_etop = g->nr - 1;
	seg(g, theta_of_y(g, ey + 0.6f * L->lid_up, g->rho_e), 3);
	g->r_ul = g->nr - 1;
	seg(g, theta_of_y(g, ey - 0.6f * L->lid_down, g->rho_e), 4);
	g->r_ll = g->nr - 1;
	seg(g, theta_of_y(g, ey - L->lid_down - 1.0f, g->rho_e), 4);
	g->r_ebot = g->nr - 1;
	seg(g, theta_of_y(g, my + L->lip_up + 0.6f, g->rho_m), 20);
	g->r_mtop = g->nr - 1;
	seg(g, theta_of_y(g, my + 0.7f * L->lip_up, g->rho_m), 2);
	g->r_uo = g->nr - 1;
	seg(g, theta_of_y(g, my + L->inner_gap, g->rho_m), 3);
	g->r_iu = g->nr - 1;
	/* the lip line and the inner lower line: one row each, whatever res */
	g->th[g->nr++] = theta_of_y(g, my, g->rho_m);
	g->r_mid = g->nr - 1;
	g->th[g->nr++] = theta_of_y(g, my - L->inner_gap, g->rho_m);
	g->r_il = g->nr - 1;
	seg(g, theta_of_y(g, my - 0.7f * L->lip_down, g->rho_m), 3);
	g->r_lo = g->nr - 1;
	seg(g, theta_of_y(g, my - L->lip_down - 0.7f, g->rho_m), 3);
	g->r_mbot = g->nr - 1;
	seg(g, 150 * DEG, 7);
	seg(g, 160 * DEG, 3);
	g->r_switch = g->nr - 1;
	for (int k = 1; k <= 7 * g->res && g->nr < HEADGEN_MAX_ROWS; k++)
		g->th[g->nr++] = 160 * DEG;	/* placeholders: neck rows go by height */
}

static float col_spacing(float a)
{
	a = fabsf(a) / DEG;
	if (a < 9)
		return 1.0f * DEG;	/* the nose */
	if (a < 30)
		return 1.4f * DEG;
	if (a < 55)
		return 2.6f * DEG;
	if (a < 68)
		return 3.5f * DEG;
	if (a < 112)
		return 2.4f * DEG;
	return 5.5f * DEG;
}

static int nearest_col(const struct headgen_gen *g, float ph)
{
	int best = 0;

	for (int i = 1; i < g->nc; i++)
		if (fabsf(g->phi[i] - ph) < fabsf(g->phi[best] - ph))
			best = i;
	return best;
}

static void build_cols(struct headgen_gen *g)
{
	const struct headgen_layout *L = &g->L;
	float keys[16], half[HEADGEN_MAX_COLS / 2];
	int nk = 0, nh = 0;

	g->ph_ei = atan2f(L->eye_x - L->eye_hw, L->eye_z + 0.1f - L->centre[2]);
	g->ph_eo = atan2f(L->eye_x + L->eye_hw, L->eye_z - 0.9f - L->centre[2]);
	g->ph_mc = atan2f(L->mouth_hw, L->mouth_z - 0.6f - L->centre[2]);
	/* keep the mouth corner off the eye corners' columns */
	for (int it = 0; it < 2; it++) {
		if (fabsf(g->ph_mc - g->ph_ei) < 0.6f * DEG)
			g->ph_mc = g->ph_ei + (g->ph_mc >= g->ph_ei ? 0.6f : -0.6f) * DEG;
		if (fabsf(g->ph_mc - g->ph_eo) < 0.6f * DEG)
			g->ph_mc = g->ph_eo + (g->ph_mc >= g->ph_eo ? 0.6f : -0.6f) * DEG;
	}
	keys[nk++] = 0;
	keys[nk++] = g->ph_ei;
	keys[nk++] = g->ph_eo;
	keys[nk++] = g->ph_mc;
	keys[nk++] = 32 * DEG;
	keys[nk++] = 55 * DEG;
	keys[nk++] = 68 * DEG;
	keys[nk++] = 112 * DEG;
	keys[nk++] = 180 * DEG;
	for (int i = 1; i < nk; i++)	/* insertion sort */
		for (int j = i; j > 0 && keys[j] < keys[j - 1]; j--) {
			float t = keys[j];

			keys[j] = keys[j - 1];
			keys[j - 1] = t;
		}
	half[nh++] = 0;
	for (int k = 1; k < nk; k++) {
		float a = keys[k - 1], b = keys[k];
		int n = (int)ceilf((b - a) / col_spacing(0.5f * (a + b)) * (float)g->res);

		if (b - a < 1e-6f)
			continue;
		n = n < 1 ? 1 : n;
		for (int j = 1; j <= n && nh < HEADGEN_MAX_COLS / 2 - 1; j++)
			half[nh++] = j == n ? b : a + (b - a) * (float)j / (float)n;
	}
	/* full circle: -pi (= pi) ... -small, 0, small ... < pi */
	g->nc = 0;
	for (int k = nh - 1; k >= 1; k--)
		g->phi[g->nc++] = -half[k];
	for (int k = 0; k < nh - 1; k++)
		g->phi[g->nc++] = half[k];
	g->c_mid = nearest_col(g, 0);
	g->c_ei[0] = nearest_col(g, -g->ph_ei);
	g->c_ei[1] = nearest_col(g, g->ph_ei);
	g->c_eo[0] = nearest_col(g, -g->ph_eo);
	g->c_eo[1] = nearest_col(g, g->ph_eo);
	g->c_mc[0] = nearest_col(g, -g->ph_mc);
	g->c_mc[1] = nearest_col(g, g->ph_mc);
	/* the corner columns carry the exact key values */
	g->phi[g->c_ei[0]] = -g->ph_ei;
	g->phi[g->c_ei[1]] = g->ph_ei;
	g->phi[g->c_eo[0]] = -g->ph_eo;
	g->phi[g->c_eo[1]] = g->ph_eo;
	g->phi[g->c_mc[0]] = -g->ph_mc;
	g->phi[g->c_mc[1]] = g->ph_mc;
}

/* Polar angle of a lid line at azimuth a (any sign), which: +1 upper, -1 lower. */
static float lid_theta(const struct headgen_gen *g, float a, int which, float base)
{
	const struct headgen_layout *L = &g->L;
	float aa = fabsf(a), yi = L->eye_y - 0.05f, yo = L->eye_y + 0.12f;
	float off = which > 0 ? L->lid_up : -L->lid_down;

	if (aa >= g->ph_ei && aa <= g->ph_eo) {
		float s = 2 * (aa - g->ph_ei) / (g->ph_eo - g->ph_ei) - 1;
		float line = yi + (yo - yi) * (s + 1) * 0.5f;
		float bump = 1 - s * s;

		if (which > 0)	/* the upper lid peaks a little toward the nose */
			bump *= 1 - 0.25f * s;
		return theta_of_y(g, line + off * bump, g->rho_e);
	}
	float corner = aa < g->ph_ei ? g->ph_ei : g->ph_eo;
	float ramp = aa < g->ph_ei ? g->ph_ei : 8 * DEG;
	float tc = theta_of_y(g, aa < g->ph_ei ? yi : yo, g->rho_e);
	float w = smooth01(fabsf(aa - corner) / ramp);

	return tc + (base - tc) * w;
}

/* Polar angle of a mouth line: 0 upper outline, 1 inner upper, 2 lip line,
 * 3 inner lower, 4 lower outline. */
static float mouth_theta(const struct headgen_gen *g, float a, int which, float base)
{
	const struct headgen_layout *L = &g->L;
	float aa = fabsf(a);

	if (aa <= g->ph_mc) {
		float s = aa / g->ph_mc, q = 1 - s * s, y = L->mouth_y;

		switch (which) {
		case 0:
			y += L->lip_up * powf(q, 0.6f) * (1 - 0.16f * expf(-s * s / 0.02f));
			break;
		case 1:
			y += L->inner_gap * q;
			break;
		case 3:
			y -= L->inner_gap * q;
			break;
		case 4:
			y -= L->lip_down * powf(q, 0.75f);
			break;
		default:
			break;
		}
		return theta_of_y(g, y, g->rho_m);
	}
	float tc = theta_of_y(g, L->mouth_y, g->rho_m);
	float w = smooth01((aa - g->ph_mc) / (9 * DEG));

	return tc + (base - tc) * w;
}

/* Polar angle of row j at azimuth a, following the feature lines. */
static float row_theta(const struct headgen_gen *g, int j, float a)
{
	const float *th = g->th;

	if (j > g->r_etop && j < g->r_ebot) {
		float ul = lid_theta(g, a, 1, th[g->r_ul]), ll = lid_theta(g, a, -1, th[g->r_ll]);

		if (j <= g->r_ul)
			return th[g->r_etop] + (ul - th[g->r_etop]) * (float)(j - g->r_etop) /
						       (float)(g->r_ul - g->r_etop);
		if (j <= g->r_ll)
			return ul + (ll - ul) * (float)(j - g->r_ul) / (float)(g->r_ll - g->r_ul);
		return ll + (th[g->r_ebot] - ll) * (float)(j - g->r_ll) / (float)(g->r_ebot - g->r_ll);
	}
	if (j > g->r_mtop && j < g->r_mbot) {
		int kr[7] = { g->r_mtop, g->r_uo, g->r_iu, g->r_mid, g->r_il, g->r_lo, g->r_mbot };
		float kv[7];
		int k;

		kv[0] = th[g->r_mtop];
		for (k = 0; k < 5; k++)
			kv[k + 1] = mouth_theta(g, a, k, th[kr[k + 1]]);
		kv[6] = th[g->r_mbot];
		for (k = 0; k < 6; k++)
			if (j <= kr[k + 1]) {
				if (j == kr[k + 1])
					return kv[k + 1];
				return kv[k] + (kv[k + 1] - kv[k]) * (float)(j - kr[k]) /
						       (float)(kr[k + 1] - kr[k]);
			}
	}
	return th[j];
}

static int cast_grid(struct headgen_gen *g)
{
	const struct headgen_layout *L = &g->L;
	int nneck = g->nr - 1 - g->r_switch;

	g->pos = malloc((size_t)g->nr * g->nc * 3 * sizeof(float));
	if (!g->pos)
		return -ENOMEM;
	for (int j = 0; j <= g->r_switch; j++)
		for (int i = 0; i < g->nc; i++) {
			float a = g->phi[i], t = row_theta(g, j, a);
			float d[3] = { sinf(t) * sinf(a), cosf(t), sinf(t) * cosf(a) };
			float r = headgen_cast(L, L->centre, d), *q = g->pos + 3 * (j * g->nc + i);

			for (int k = 0; k < 3; k++)
				q[k] = L->centre[k] + r * d[k] + 0.0f;
		}
	for (int i = 0; i < g->nc; i++) {
		float y0 = g->pos[3 * (g->r_switch * g->nc + i) + 1];
		float d[3] = { sinf(g->phi[i]), 0, cosf(g->phi[i]) };

		for (int k = 1; k <= nneck; k++) {
			int j = g->r_switch + k;
			float o[3] = { L->centre[0], y0 + (L->neck_bottom_y - y0) * (float)k / (float)nneck,
				       L->centre[2] };
			float r = headgen_cast(L, o, d), *q = g->pos + 3 * (j * g->nc + i);

			for (int c = 0; c < 3; c++)
				q[c] = o[c] + r * d[c] + 0.0f;
		}
	}
	return 0;
}

/* Welds bit-identical grid points (the crown, the organ corners) and builds
 * the mesh with cylindrical corner UVs. */
static int weld_and_build(struct headgen_gen *g, struct mesh *m)
{
	size_t nraw = (size_t)g->nr * g->nc, ntri = 0;
	struct mesh_weld w = { 0 };
	uint32_t nv = 0;
	float ymin = g->L.neck_bottom_y, ymax = g->L.crown_y + 0.5f;
	int rc;

	g->map = malloc(nraw * sizeof(uint32_t));
	if (!g->map || mesh_weld_init(&w, nraw)) {
		mesh_weld_free(&w);
		return -ENOMEM;
	}
	if ((rc = mesh_alloc(m, (uint32_t)nraw, (uint32_t)(2 * nraw)))) {
		mesh_weld_free(&w);
		return rc;
	}
	for (size_t r = 0; r < nraw; r++)
		g->map[r] = mesh_weld_vertex(&w, m->pos, &nv, g->pos + 3 * r);
	mesh_weld_free(&w);
	m->nverts = nv;
	m->corner_uv = malloc(2 * nraw * 6 * sizeof(float));
	m->uv = malloc((size_t)nv * 2 * sizeof(float));
	if (!m->corner_uv || !m->uv)
		return -ENOMEM;
	for (int j = 0; j + 1 < g->nr; j++)
		for (int i = 0; i < g->nc; i++) {
			int i1 = (i + 1) % g->nc;
			int raw[4] = { j * g->nc + i, j * g->nc + i1, (j + 1) * g->nc + i1,
				       (j + 1) * g->nc + i };	/* a b c d: TL TR BR BL */
			float u[4];
			int tri[2][3];

			u[0] = u[3] = 0.5f + g->phi[i] / (2 * (float)M_PI);
			u[1] = u[2] = 0.5f + g->phi[i1] / (2 * (float)M_PI) + (i1 == 0 ? 1.0f : 0.0f);
			if (g->phi[i] + g->phi[i1] < 0 && i1 != 0) {	/* mirror the diagonal */
				int t0[3] = { 0, 3, 1 }, t1[3] = { 1, 3, 2 };

				memcpy(tri[0], t0, sizeof(t0));
				memcpy(tri[1], t1, sizeof(t1));
			} else {
				int t0[3] = { 0, 3, 2 }, t1[3] = { 0, 2, 1 };

				memcpy(tri[0], t0, sizeof(t0));
				memcpy(tri[1], t1, sizeof(t1));
			}
			for (int t = 0; t < 2; t++) {
				uint32_t v[3];

				for (int k = 0; k < 3; k++)
					v[k] = g->map[raw[tri[t][k]]];
				if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2])
					continue;
				for (int k = 0; k < 3; k++) {
					m->tris[3 * ntri + k] = v[k];
					m->corner_uv[6 * ntri + 2 * k] = u[tri[t][k]];
					m->corner_uv[6 * ntri + 2 * k + 1] =
						(m->pos[3 * v[k] + 1] - ymin) / (ymax - ymin);
				}
				ntri++;
			}
		}
	m->ntris = (uint32_t)ntri;
	for (uint32_t t = m->ntris; t-- > 0;)
		for (int k = 0; k < 3; k++)
			memcpy(m->uv + 2 * m->tris[3 * t + k], m->corner_uv + 6 * t + 2 * k,
			       2 * sizeof(float));
	m->unit_mm = 10.0;
	return 0;
}


int headgen_build(const struct headgen_params *p, struct mesh *m, struct annotations *a,
		  struct errbuf *eb)
{
	struct headgen_gen *g;
	int rc;

	memset(m, 0, sizeof(*m));
	if (a)
		annot_init(a);
	if ((rc = headgen_params_check(p, eb)))
		return rc;
	if (!(g = calloc(1, sizeof(*g))))
		return -ENOMEM;
	g->p = p;
	g->res = p->resolution;
	headgen_layout_make(p, &g->L);
	build_rows(g);
	build_cols(g);
	if (!(rc = cast_grid(g)))
		rc = weld_and_build(g, m);
	if (!rc)
		rc = mesh_validate(m, eb);
	if (!rc && a)
		rc = headgen_annotate(g, m, a);
	if (!rc && a && (rc = annot_validate(a, m, eb)))
		errbuf_set(eb, rc, "headgen: generated annotations invalid");
	if (rc) {
		mesh_free(m);
		if (a)
			annot_free(a);
	}
	free(g->pos);
	free(g->map);
	free(g);
	return rc;
}
