/* fit_truth_portrait.c - truth subjects wearing a warped face photo (fit_truth_portrait.h). */
#include "tests/support/fit_truth_portrait.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define TPS_N (ANNOT_LANDMARKS + 3)
#define FRONT_FULL 0.08		/* normal's Z above this: all photo */
#define FRONT_NONE -0.02	/* ... below this: all skin (the back) */

struct tps {
	int n;				/* control points in use */
	double cx[ANNOT_LANDMARKS][2];	/* control points (mm) */
	double w[TPS_N][2];		/* kernel weights, then affine a0 + a1 x + a2 y */
};

#define TPS_FADE_MM 15.0	/* beyond this from every landmark the warp fades to affine */
#define TPS_SAME_MM 0.5	/* landmarks closer than this (a closed mouth's inner lips
			 * share vertices) are one control point, targets averaged */

static double tps_u(double r2)
{
	return r2 > 0 ? r2 * log(r2) * 0.5 : 0;
}

/* Solves A x = b (n x n, 2 right-hand sides) by Gaussian elimination with
 * partial pivoting; A and b are overwritten. */
static int solve(double *A, double (*b)[2], int n)
{
	for (int c = 0; c < n; c++) {
		int p = c;
		for (int r = c + 1; r < n; r++)
			if (fabs(A[r * n + c]) > fabs(A[p * n + c]))
				p = r;
		if (fabs(A[p * n + c]) < 1e-12)
			return -EINVAL;
		if (p != c) {
			for (int k = 0; k < n; k++) {
				double t = A[c * n + k];
				A[c * n + k] = A[p * n + k];
				A[p * n + k] = t;
			}
			for (int k = 0; k < 2; k++) {
				double t = b[c][k];
				b[c][k] = b[p][k];
				b[p][k] = t;
			}
		}
		for (int r = c + 1; r < n; r++) {
			double f = A[r * n + c] / A[c * n + c];
			for (int k = c; k < n; k++)
				A[r * n + k] -= f * A[c * n + k];
			b[r][0] -= f * b[c][0];
			b[r][1] -= f * b[c][1];
		}
	}
	for (int r = n - 1; r >= 0; r--)
		for (int k = 0; k < 2; k++) {
			double s = b[r][k];
			for (int q = r + 1; q < n; q++)
				s -= A[r * n + q] * b[q][k];
			b[r][k] = s / A[r * n + r];
		}
	return 0;
}

static int tps_fit(struct tps *t, const double from[ANNOT_LANDMARKS][2],
		   const double to[ANNOT_LANDMARKS][2])
{
	double tgt[ANNOT_LANDMARKS][2];
	int cnt[ANNOT_LANDMARKS], n = 0, rc, m;

	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		int j;

		for (j = 0; j < n; j++)
			if (hypot(from[i][0] - t->cx[j][0], from[i][1] - t->cx[j][1]) < TPS_SAME_MM)
				break;
		if (j == n) {
			t->cx[n][0] = from[i][0];
			t->cx[n][1] = from[i][1];
			tgt[n][0] = tgt[n][1] = 0;
			cnt[n++] = 0;
		}
		tgt[j][0] += to[i][0];
		tgt[j][1] += to[i][1];
		cnt[j]++;
	}
	t->n = n;
	m = n + 3;
	double *A = calloc((size_t)m * m, sizeof(double));
	if (!A)
		return -ENOMEM;
	for (int i = 0; i < n; i++) {
		for (int j = 0; j < n; j++) {
			double dx = t->cx[i][0] - t->cx[j][0], dy = t->cx[i][1] - t->cx[j][1];
			A[i * m + j] = tps_u(dx * dx + dy * dy);
		}
		double row[3] = { 1, t->cx[i][0], t->cx[i][1] };
		for (int k = 0; k < 3; k++) {
			A[i * m + n + k] = row[k];
			A[(n + k) * m + i] = row[k];
		}
		t->w[i][0] = tgt[i][0] / cnt[i];
		t->w[i][1] = tgt[i][1] / cnt[i];
	}
	for (int k = 0; k < 3; k++)
		t->w[n + k][0] = t->w[n + k][1] = 0;
	rc = solve(A, t->w, m);
	free(A);
	return rc;
}

/* The spline near the landmarks, fading to its affine part away from them
 * (r^2 log r grows without bound: a whole head reaches far past the face). */
static void tps_eval(const struct tps *t, double x, double y, double out[2])
{
	const int n = t->n;
	double bend[2] = { 0, 0 }, dmin = 1e30;

	for (int k = 0; k < 2; k++)
		out[k] = t->w[n][k] + t->w[n + 1][k] * x + t->w[n + 2][k] * y;
	for (int i = 0; i < n; i++) {
		double dx = x - t->cx[i][0], dy = y - t->cx[i][1], d2 = dx * dx + dy * dy;
		double u = tps_u(d2);

		bend[0] += t->w[i][0] * u;
		bend[1] += t->w[i][1] * u;
		dmin = fmin(dmin, d2);
	}
	double fade = dmin <= TPS_FADE_MM * TPS_FADE_MM ? 1
		: exp(-(sqrt(dmin) - TPS_FADE_MM) * (sqrt(dmin) - TPS_FADE_MM) / (TPS_FADE_MM * TPS_FADE_MM));
	out[0] += fade * bend[0];
	out[1] += fade * bend[1];
}

static void photo_sample(const struct image *p, double x, double y, double rgb[3])
{
	double fx = x - 0.5, fy = y - 0.5;
	int x0 = (int)floor(fx), y0 = (int)floor(fy);
	double ax = fx - x0, ay = fy - y0;

	for (int c = 0; c < 3; c++) {
		double v = 0;
		for (int q = 0; q < 4; q++) {
			int xx = x0 + (q & 1), yy = y0 + (q >> 1);
			xx = xx < 0 ? 0 : xx >= p->width ? p->width - 1 : xx;
			yy = yy < 0 ? 0 : yy >= p->height ? p->height - 1 : yy;
			double w = ((q & 1) ? ax : 1 - ax) * ((q >> 1) ? ay : 1 - ay);
			v += w * p->pixels[((size_t)yy * p->width + xx) * p->channels +
					   (p->channels >= 3 ? c : 0)];
		}
		rgb[c] = v;
	}
}

int fit_truth_paint_portrait(const struct fit_truth_subject *s, const struct image *photo,
			     const double pts[ANNOT_LANDMARKS][2], int size, struct image *tex)
{
	const struct mesh *m = &s->mesh;
	const double skin[3] = { FIT_TRUTH_SKIN_R, FIT_TRUTH_SKIN_G, FIT_TRUTH_SKIN_B };
	double from[ANNOT_LANDMARKS][2];
	struct tps *t = malloc(sizeof(*t));
	int rc;

	if (!t)
		return -ENOMEM;
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		from[i][0] = m->pos[3 * (size_t)s->landmarks[i]] * m->unit_mm;
		from[i][1] = m->pos[3 * (size_t)s->landmarks[i] + 1] * m->unit_mm;
	}
	if ((rc = tps_fit(t, from, pts)) || (rc = image_alloc(tex, size, size, 3))) {
		free(t);
		return rc;
	}
	for (size_t i = 0; i < (size_t)size * size; i++)
		for (int c = 0; c < 3; c++)
			tex->pixels[3 * i + c] = (uint8_t)skin[c];
	for (uint32_t f = 0; f < m->ntris; f++) {
		double p[3][3], uv[3][2], a[3], b[3], nrm[3], len;

		for (int k = 0; k < 3; k++) {
			float u[2];
			uint32_t v = m->tris[3 * f + k];

			for (int q = 0; q < 3; q++)
				p[k][q] = m->pos[3 * (size_t)v + q] * m->unit_mm;
			mesh_corner_uv(m, f, k, u);
			uv[k][0] = u[0] * size;
			uv[k][1] = (1 - u[1]) * size;
		}
		for (int q = 0; q < 3; q++) {
			a[q] = p[1][q] - p[0][q];
			b[q] = p[2][q] - p[0][q];
		}
		nrm[0] = a[1] * b[2] - a[2] * b[1];
		nrm[1] = a[2] * b[0] - a[0] * b[2];
		nrm[2] = a[0] * b[1] - a[1] * b[0];
		len = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
		if (!(len > 0) || nrm[2] / len < FRONT_NONE)
			continue;
		double mix = fmin(1, (nrm[2] / len - FRONT_NONE) / (FRONT_FULL - FRONT_NONE));
		double x0 = fmin(uv[0][0], fmin(uv[1][0], uv[2][0])), x1 = fmax(uv[0][0], fmax(uv[1][0], uv[2][0]));
		double y0 = fmin(uv[0][1], fmin(uv[1][1], uv[2][1])), y1 = fmax(uv[0][1], fmax(uv[1][1], uv[2][1]));
		double det = (uv[1][0] - uv[0][0]) * (uv[2][1] - uv[0][1]) -
			     (uv[2][0] - uv[0][0]) * (uv[1][1] - uv[0][1]);
		if (fabs(det) < 1e-12)
			continue;
		const double e = -1.5 / fmax(1, fmax(x1 - x0, y1 - y0));
		for (int y = (int)fmax(0, floor(y0 - 1)); y <= ceil(y1 + 1) && y < size; y++)
			for (int x = (int)fmax(0, floor(x0 - 1)); x <= ceil(x1 + 1) && x < size; x++) {
				double cx = x + 0.5, cy = y + 0.5;
				double b1 = ((cx - uv[0][0]) * (uv[2][1] - uv[0][1]) -
					     (uv[2][0] - uv[0][0]) * (cy - uv[0][1])) / det;
				double b2 = ((uv[1][0] - uv[0][0]) * (cy - uv[0][1]) -
					     (cx - uv[0][0]) * (uv[1][1] - uv[0][1])) / det;
				double b0 = 1 - b1 - b2, ph[2], rgb[3];

				if (b0 < e || b1 < e || b2 < e)
					continue;
				tps_eval(t, b0 * p[0][0] + b1 * p[1][0] + b2 * p[2][0],
					 b0 * p[0][1] + b1 * p[1][1] + b2 * p[2][1], ph);
				photo_sample(photo, ph[0], ph[1], rgb);
				uint8_t *o = tex->pixels + ((size_t)y * size + x) * 3;
				for (int c = 0; c < 3; c++)
					o[c] = (uint8_t)lround(mix * rgb[c] + (1 - mix) * skin[c]);
			}
	}
	free(t);
	return 0;
}

void fit_truth_turn(struct fit_truth_subject *s, double yaw_deg)
{
	struct mesh *m = &s->mesh;
	double lo[3] = { 1e30, 1e30, 1e30 }, hi[3] = { -1e30, -1e30, -1e30 };
	double c = cos(yaw_deg * M_PI / 180), sn = sin(yaw_deg * M_PI / 180);

	for (uint32_t v = 0; v < m->nverts; v++)
		for (int k = 0; k < 3; k++) {
			lo[k] = fmin(lo[k], m->pos[3 * (size_t)v + k]);
			hi[k] = fmax(hi[k], m->pos[3 * (size_t)v + k]);
		}
	double ox = (lo[0] + hi[0]) / 2, oz = (lo[2] + hi[2]) / 2;
	/* angle = atan2(X, Z): turning by +yaw moves +Z toward +X */
	for (uint32_t v = 0; v < m->nverts; v++) {
		float *p = m->pos + 3 * (size_t)v;
		double x = p[0] - ox, z = p[2] - oz;

		p[0] = (float)(ox + c * x + sn * z);
		p[2] = (float)(oz - sn * x + c * z);
	}
}
