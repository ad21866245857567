/* project.c - the metric cylindrical base mapping, its alignment to the
 * model, and a perspective camera fitted by normalised DLT. */
#include "host/geom/project.h"

#include <errno.h>
#include <math.h>
#include <string.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include "host/geom/linalg.h"

#define PROJECT_DEG (180.0 / M_PI)
#define PROJECT_CHUNK 256	/* project_points: points per vectorised chunk */

int project_cylinder_init(struct project *p, const struct scan_meta *meta,
			  double unit_mm, struct errbuf *eb)
{
	memset(p, 0, sizeof(*p));
	if (!meta)
		return errbuf_set(eb, -EINVAL, "projection: no scan metadata");
	if (meta->columns == 0 || meta->rows == 0)
		return errbuf_set(eb, -EINVAL, "projection: texture size %ux%u",
				  meta->columns, meta->rows);
	if (!isfinite(meta->deg_per_column) || meta->deg_per_column <= 0 ||
	    !isfinite(meta->start_deg))
		return errbuf_set(eb, -EINVAL,
				  "projection: deg_per_column %g / start_deg %g unusable",
				  meta->deg_per_column, meta->start_deg);
	if (!isfinite(meta->mm_per_row) || meta->mm_per_row <= 0 ||
	    !isfinite(meta->row0_height_mm))
		return errbuf_set(eb, -EINVAL,
				  "projection: mm_per_row %g / row0_height_mm %g unusable",
				  meta->mm_per_row, meta->row0_height_mm);
	if (meta->columns * meta->deg_per_column > 360.0 + 1e-6)
		return errbuf_set(eb, -EINVAL,
				  "projection: %u columns x %g deg exceed 360 deg",
				  meta->columns, meta->deg_per_column);
	p->kind = PROJECT_CYLINDER;
	p->width = meta->columns;
	p->height = meta->rows;
	p->wraps = fabs(meta->columns * meta->deg_per_column - 360.0) < 1e-6;
	p->start_deg = meta->start_deg;
	p->deg_per_column = meta->deg_per_column;
	p->row0_height_mm = meta->row0_height_mm;
	p->mm_per_row = meta->mm_per_row;
	p->unit_mm = isfinite(unit_mm) && unit_mm > 0 ? unit_mm : 1.0;
	p->height_scale = 1.0;
	if (isfinite(meta->camera.height_mm) && meta->camera.height_mm > 0)
		p->height0_mm = meta->camera.height_mm;
	else
		p->height0_mm = meta->row0_height_mm -
				0.5 * meta->rows * meta->mm_per_row;
	if (isfinite(meta->camera.radius_mm) && meta->camera.radius_mm > 0 &&
	    isfinite(meta->camera.height_mm) && meta->camera.height_mm > 0) {
		p->cam_radius_mm = meta->camera.radius_mm;
		p->cam_height_mm = meta->camera.height_mm;
	}
	p->xc = (p->yaw_deg - p->start_deg) / p->deg_per_column;
	return 0;
}

/* The axis height at which the station camera sees height h_mm at radius
 * r_mm (identity for the orthographic cylinder). */
static inline double project_axis_height(const struct project *p, double r_mm, double h_mm)
{
	double R = p->cam_radius_mm, d;

	if (!(R > 0))
		return h_mm;
	d = R - r_mm;
	if (d < (1 - PROJECT_NEAR_FRAC) * R)
		d = (1 - PROJECT_NEAR_FRAC) * R;
	return p->cam_height_mm + (h_mm - p->cam_height_mm) * R / d;
}

/* atan(t) = t * P(t^2) on [0, 1]: least-squares fit, max error 1.04e-9 rad
 * (2.7e-6 px even for a 16384-column scan); tests/unit/test_project.c checks
 * project_atan2 against atan2. */
static const double project_atan_c[10] = {
	0.99999997789333439, -0.33333164378270469, 0.19996155277064942,
	-0.14244970614907904, 0.10868251660007136, -0.0818892360065058,
	0.054645987081031147, -0.028141419552442516, 0.0093926624450497431,
	-0.0014725286540912264,
};

/* Branch-free atan2 (selects, no table), so the projection loop vectorises. */
static inline double project_atan2_inl(double y, double x)
{
	double ay = fabs(y), ax = fabs(x);
	double mx = ay > ax ? ay : ax, mn = ay > ax ? ax : ay;
	double t = mn / (mx > 0 ? mx : 1.0), s = t * t, s2 = s * s, s4 = s2 * s2;
	const double *c = project_atan_c;
	double r;

	/* Estrin's scheme: short dependency chains, no loop */
	r = ((c[0] + c[1] * s) + (c[2] + c[3] * s) * s2) +
	    ((c[4] + c[5] * s) + (c[6] + c[7] * s) * s2) * s4 +
	    (c[8] + c[9] * s) * (s4 * s4);
	r *= t;
	r = ay > ax ? M_PI_2 - r : r;
	r = x < 0 ? M_PI - r : r;
	return copysign(r, y);
}

#ifdef __SSE2__
/* project_atan2_inl on two lanes, the same operations in the same order
 * (IEEE double in SSE2 as in scalar code): bit-identical results. */
static inline __m128d project_sel(__m128d mask, __m128d a, __m128d b)
{
	return _mm_or_pd(_mm_and_pd(mask, a), _mm_andnot_pd(mask, b));
}

static inline __m128d project_atan2_sse2(__m128d y, __m128d x)
{
	const __m128d sign = _mm_set1_pd(-0.0);
	const double *c = project_atan_c;
	__m128d ay = _mm_andnot_pd(sign, y), ax = _mm_andnot_pd(sign, x);
	__m128d gt = _mm_cmpgt_pd(ay, ax);
	__m128d mx = project_sel(gt, ay, ax), mn = project_sel(gt, ax, ay);
	__m128d den = project_sel(_mm_cmpgt_pd(mx, _mm_setzero_pd()), mx, _mm_set1_pd(1.0));
	__m128d t = _mm_div_pd(mn, den), s = _mm_mul_pd(t, t);
	__m128d s2 = _mm_mul_pd(s, s), s4 = _mm_mul_pd(s2, s2), r;
#define PROJECT_P2(i) _mm_add_pd(_mm_set1_pd(c[i]), _mm_mul_pd(_mm_set1_pd(c[(i) + 1]), s))
	r = _mm_add_pd(_mm_add_pd(_mm_add_pd(PROJECT_P2(0), _mm_mul_pd(PROJECT_P2(2), s2)),
				  _mm_mul_pd(_mm_add_pd(PROJECT_P2(4), _mm_mul_pd(PROJECT_P2(6), s2)), s4)),
		       _mm_mul_pd(PROJECT_P2(8), _mm_mul_pd(s4, s4)));
#undef PROJECT_P2
	r = _mm_mul_pd(r, t);
	r = project_sel(gt, _mm_sub_pd(_mm_set1_pd(M_PI_2), r), r);
	r = project_sel(_mm_cmplt_pd(x, _mm_setzero_pd()), _mm_sub_pd(_mm_set1_pd(M_PI), r), r);
	return _mm_or_pd(_mm_andnot_pd(sign, r), _mm_and_pd(sign, y));	/* copysign */
}
#endif

double project_atan2(double y, double x)
{
	return project_atan2_inl(y, x);
}

static void project_cyl(const struct project *p, const float pos[3],
			double px[2])
{
	float dx = pos[0] - (float)p->axis_x, dz = pos[2] - (float)p->axis_z;
	double a = project_atan2_inl(dx, dz) * PROJECT_DEG;
	double h = p->height0_mm + p->height_scale * pos[1] * p->unit_mm;

	if (p->cam_radius_mm > 0)
		h = project_axis_height(p, p->unit_mm * sqrt((double)dx * dx + (double)dz * dz), h);
	px[0] = p->xc + a / p->deg_per_column;
	px[1] = (p->row0_height_mm - h) / p->mm_per_row;
}

void project_point_d(const struct project *p, const double pos[3], double px[2])
{
	if (p->kind == PROJECT_CYLINDER) {
		double dx = pos[0] - p->axis_x, dz = pos[2] - p->axis_z;
		double a = atan2(dx, dz) * PROJECT_DEG;
		double h = p->height0_mm + p->height_scale * pos[1] * p->unit_mm;

		if (p->cam_radius_mm > 0)
			h = project_axis_height(p, p->unit_mm * sqrt(dx * dx + dz * dz), h);
		px[0] = p->xc + a / p->deg_per_column;
		px[1] = (p->row0_height_mm - h) / p->mm_per_row;
	} else {
		const double *P = p->P;
		double w = P[8] * pos[0] + P[9] * pos[1] + P[10] * pos[2] + P[11];

		px[0] = (P[0] * pos[0] + P[1] * pos[1] + P[2] * pos[2] + P[3]) / w;
		px[1] = (P[4] * pos[0] + P[5] * pos[1] + P[6] * pos[2] + P[7]) / w;
	}
}

static void project_persp(const struct project *p, const float pos[3],
			  double px[2])
{
	const double *P = p->P;
	double x = pos[0], y = pos[1], z = pos[2];
	double w = P[8] * x + P[9] * y + P[10] * z + P[11];

	px[0] = (P[0] * x + P[1] * y + P[2] * z + P[3]) / w;
	px[1] = (P[4] * x + P[5] * y + P[6] * z + P[7]) / w;
}

void project_point(const struct project *p, const float pos[3], double px[2])
{
	if (p->kind == PROJECT_CYLINDER)
		project_cyl(p, pos, px);
	else
		project_persp(p, pos, px);
}

void project_points(const struct project *p, const float *pos, uint32_t n,
		    double *px)
{
	if (p->kind == PROJECT_CYLINDER) {
		/* the loop of project_cyl with the divisions hoisted (results
		 * may differ from project_point in the last bit) */
		double kx = PROJECT_DEG / p->deg_per_column, ky = 1.0 / p->mm_per_row;
		double y0 = (p->row0_height_mm - p->height0_mm) * ky;
		double sy = p->height_scale * p->unit_mm * ky;
		float ax = (float)p->axis_x, az = (float)p->axis_z;

		double dxs[PROJECT_CHUNK], dzs[PROJECT_CHUNK], ys[PROJECT_CHUNK], xc = p->xc;

		/* in chunks: the float gathering first, then a pure double loop
		 * that the compiler vectorises */
		for (uint32_t b = 0; b < n; b += PROJECT_CHUNK) {
			uint32_t m = n - b < PROJECT_CHUNK ? n - b : PROJECT_CHUNK;
			const float *q = pos + 3 * (size_t)b;
			double *o = px + 2 * (size_t)b;

			for (uint32_t i = 0; i < m; i++) {
				dxs[i] = q[3 * i] - ax;
				dzs[i] = q[3 * i + 2] - az;
				ys[i] = q[3 * i + 1];
			}
			uint32_t i = 0;
#ifdef __SSE2__
			for (; i + 2 <= m; i += 2) {
				__m128d a = project_atan2_sse2(_mm_loadu_pd(dxs + i),
							       _mm_loadu_pd(dzs + i));
				__m128d x = _mm_add_pd(_mm_set1_pd(xc),
						       _mm_mul_pd(a, _mm_set1_pd(kx)));
				__m128d y = _mm_sub_pd(_mm_set1_pd(y0),
						       _mm_mul_pd(_mm_set1_pd(sy),
								  _mm_loadu_pd(ys + i)));

				_mm_storeu_pd(o + 2 * i, _mm_unpacklo_pd(x, y));
				_mm_storeu_pd(o + 2 * i + 2, _mm_unpackhi_pd(x, y));
			}
#endif
			for (; i < m; i++) {
				o[2 * i] = xc + project_atan2_inl(dxs[i], dzs[i]) * kx;
				o[2 * i + 1] = y0 - sy * ys[i];
			}
			if (p->cam_radius_mm > 0)	/* the station camera's perspective */
				for (i = 0; i < m; i++) {
					double r = p->unit_mm * sqrt(dxs[i] * dxs[i] + dzs[i] * dzs[i]);
					double h = p->height0_mm + p->height_scale * p->unit_mm * ys[i];
					o[2 * i + 1] = (p->row0_height_mm -
							project_axis_height(p, r, h)) * ky;
				}
		}
	} else {
		for (uint32_t i = 0; i < n; i++)
			project_persp(p, pos + 3 * (size_t)i,
				      px + 2 * (size_t)i);
	}
}

double project_wrap_x(const struct project *p, double x)
{
	double w = p->width;

	if (!p->wraps)
		return x;
	if (x >= 0 && x < w)
		return x;
	/* one turn out (the usual case): what fmod gives, without its cost
	 * (fmod(x, w) is x itself for -w < x < 0, and x - w exactly for
	 * w <= x < 2w by Sterbenz' lemma) */
	if (x > -w && x < 0) {
		x += w;
		return x >= w ? x - w : x;
	}
	if (x >= w && x < 2 * w)
		return x - w;
	x = fmod(x, w);
	if (x < 0)
		x += w;
	if (x >= w)
		x -= w;
	return x;
}

double project_unwrap_near(const struct project *p, double x, double ref)
{
	double w = p->width;

	if (!p->wraps)
		return x;
	return x + w * round((ref - x) / w);
}

void project_px_to_uv(const struct project *p, const double px[2], float uv[2])
{
	uv[0] = (float)(px[0] / p->width);
	uv[1] = (float)(1.0 - px[1] / p->height);
}

static int project_check_corr(const float *pos, const uint32_t *verts,
			      const double *px, uint32_t n, uint32_t nmin,
			      const char *what, struct errbuf *eb)
{
	if (n < nmin)
		return errbuf_set(eb, -EINVAL,
				  "%s: %u correspondences, at least %u needed",
				  what, n, nmin);
	for (uint32_t i = 0; i < n; i++) {
		const float *q = pos + 3 * (size_t)verts[i];

		if (!isfinite(px[2 * i]) || !isfinite(px[2 * i + 1]))
			return errbuf_set(eb, -EINVAL,
					  "%s: correspondence %u has a non-finite texture point",
					  what, i);
		if (!isfinite(q[0]) || !isfinite(q[1]) || !isfinite(q[2]))
			return errbuf_set(eb, -EINVAL,
					  "%s: vertex %u of correspondence %u is not finite",
					  what, verts[i], i);
	}
	return 0;
}

int project_cylinder_align(struct project *p, const float *pos,
			   const uint32_t *verts, const double *px, uint32_t n,
			   struct errbuf *eb)
{
	double d0 = 0, dsum = 0, AtA[4] = {0}, Atb[2] = {0}, sol[2];
	int r = project_check_corr(pos, verts, px, n, PROJECT_MIN_ALIGN,
				   "cylinder alignment", eb);

	if (r)
		return r;
	if (p->kind != PROJECT_CYLINDER)
		return errbuf_set(eb, -EINVAL, "cylinder alignment: not a cylinder");
	for (uint32_t i = 0; i < n; i++) {
		const float *q = pos + 3 * (size_t)verts[i];
		double a = atan2(q[0] - p->axis_x, q[2] - p->axis_z) * PROJECT_DEG;
		double tex = p->start_deg + px[2 * i] * p->deg_per_column;
		double d = tex - a, row[2];

		/* differences taken the short way round the first one */
		if (i == 0)
			d0 = d;
		d = d0 + remainder(d - d0, 360.0);
		dsum += d;
		row[0] = 1.0;
		row[1] = q[1] * p->unit_mm;
		linalg_normal_add(AtA, Atb, row,
				  p->row0_height_mm - px[2 * i + 1] * p->mm_per_row,
				  1.0, 2);
	}
	r = linalg_normal_solve(AtA, Atb, sol, 2);
	if (r)
		return errbuf_set(eb, -EDOM,
				  "cylinder alignment: the %u feature vertices do not span a height range",
				  n);
	if (!(sol[1] > 0))
		return errbuf_set(eb, -EDOM,
				  "cylinder alignment: fitted vertical scale %g is not positive",
				  sol[1]);
	p->yaw_deg = remainder(dsum / n, 360.0);
	p->height0_mm = sol[0];
	p->height_scale = sol[1];
	p->xc = (p->yaw_deg - p->start_deg) / p->deg_per_column;
	return 0;
}

/* Similarity normalisation: centroid to 0, mean distance to sqrt(dim). */
static void project_norm(const double *pts, uint32_t n, int dim, double *c,
			 double *s)
{
	double md = 0;

	for (int k = 0; k < dim; k++) {
		c[k] = 0;
		for (uint32_t i = 0; i < n; i++)
			c[k] += pts[dim * i + k];
		c[k] /= n;
	}
	for (uint32_t i = 0; i < n; i++) {
		double d = 0;
		for (int k = 0; k < dim; k++)
			d += (pts[dim * i + k] - c[k]) * (pts[dim * i + k] - c[k]);
		md += sqrt(d);
	}
	md /= n;
	*s = md > 0 ? sqrt((double)dim) / md : 1.0;
}

int project_perspective_fit(struct project *p, uint32_t width, uint32_t height,
			    const float *pos, const uint32_t *verts,
			    const double *px, uint32_t n, struct errbuf *eb)
{
	double AtA[121] = {0}, Atb[11] = {0}, x[11], c3[3], s3, c2[2], s2;
	double X[3 * 512] = {0}, U[2 * 512] = {0};
	int r = project_check_corr(pos, verts, px, n, PROJECT_MIN_DLT,
				   "perspective fit", eb);

	if (r)
		return r;
	if (width == 0 || height == 0)
		return errbuf_set(eb, -EINVAL, "perspective fit: image size %ux%u",
				  width, height);
	if (n > 512)
		return errbuf_set(eb, -EINVAL,
				  "perspective fit: %u correspondences, at most 512", n);
	for (uint32_t i = 0; i < n; i++) {
		for (int k = 0; k < 3; k++)
			X[3 * i + k] = pos[3 * (size_t)verts[i] + k];
		U[2 * i] = px[2 * i];
		U[2 * i + 1] = px[2 * i + 1];
	}
	project_norm(X, n, 3, c3, &s3);
	project_norm(U, n, 2, c2, &s2);
	for (uint32_t i = 0; i < n; i++) {
		double a[3], u, v, row[11];

		for (int k = 0; k < 3; k++)
			a[k] = (X[3 * i + k] - c3[k]) * s3;
		u = (U[2 * i] - c2[0]) * s2;
		v = (U[2 * i + 1] - c2[1]) * s2;
		/* P34 = 1 in normalised coordinates (the centroid is in front) */
		memset(row, 0, sizeof(row));
		row[0] = a[0]; row[1] = a[1]; row[2] = a[2]; row[3] = 1;
		row[8] = -u * a[0]; row[9] = -u * a[1]; row[10] = -u * a[2];
		linalg_normal_add(AtA, Atb, row, u, 1.0, 11);
		memset(row, 0, sizeof(row));
		row[4] = a[0]; row[5] = a[1]; row[6] = a[2]; row[7] = 1;
		row[8] = -v * a[0]; row[9] = -v * a[1]; row[10] = -v * a[2];
		linalg_normal_add(AtA, Atb, row, v, 1.0, 11);
	}
	if (linalg_normal_solve(AtA, Atb, x, 11))
		return errbuf_set(eb, -EDOM,
				  "perspective fit: the %u model points are degenerate (coplanar or collinear)",
				  n);
	{
		/* P = T2^-1 * Pn * T3 */
		double Pn[12], T3[16] = {0}, P1[12], Ti[9] = {0};

		memcpy(Pn, x, 11 * sizeof(double));
		Pn[11] = 1.0;
		T3[0] = T3[5] = T3[10] = s3;
		T3[3] = -s3 * c3[0];
		T3[7] = -s3 * c3[1];
		T3[11] = -s3 * c3[2];
		T3[15] = 1;
		for (int i = 0; i < 3; i++)
			for (int j = 0; j < 4; j++) {
				double t = 0;
				for (int k = 0; k < 4; k++)
					t += Pn[4 * i + k] * T3[4 * k + j];
				P1[4 * i + j] = t;
			}
		Ti[0] = Ti[4] = 1.0 / s2;
		Ti[2] = c2[0];
		Ti[5] = c2[1];
		Ti[8] = 1;
		memset(p, 0, sizeof(*p));
		for (int i = 0; i < 3; i++)
			for (int j = 0; j < 4; j++) {
				double t = 0;
				for (int k = 0; k < 3; k++)
					t += Ti[3 * i + k] * P1[4 * k + j];
				p->P[4 * i + j] = t;
			}
	}
	p->kind = PROJECT_PERSPECTIVE;
	p->width = width;
	p->height = height;
	p->unit_mm = 1.0;
	p->height_scale = 1.0;
	return 0;
}

/* Inverse of a 3x3 matrix; 0 or -EDOM. */
static int project_inv3(const double m[9], double inv[9])
{
	double det = m[0] * (m[4] * m[8] - m[5] * m[7]) -
		     m[1] * (m[3] * m[8] - m[5] * m[6]) +
		     m[2] * (m[3] * m[7] - m[4] * m[6]);

	if (!isfinite(det) || fabs(det) < 1e-300)
		return -EDOM;
	inv[0] = (m[4] * m[8] - m[5] * m[7]) / det;
	inv[1] = (m[2] * m[7] - m[1] * m[8]) / det;
	inv[2] = (m[1] * m[5] - m[2] * m[4]) / det;
	inv[3] = (m[5] * m[6] - m[3] * m[8]) / det;
	inv[4] = (m[0] * m[8] - m[2] * m[6]) / det;
	inv[5] = (m[2] * m[3] - m[0] * m[5]) / det;
	inv[6] = (m[3] * m[7] - m[4] * m[6]) / det;
	inv[7] = (m[1] * m[6] - m[0] * m[7]) / det;
	inv[8] = (m[0] * m[4] - m[1] * m[3]) / det;
	return 0;
}

int project_ray(const struct project *p, const double px[2], double origin[3],
		double dir[3])
{
	if (p->kind == PROJECT_CYLINDER) {
		double a = (p->start_deg + px[0] * p->deg_per_column -
			    p->yaw_deg) / PROJECT_DEG;
		double h = p->row0_height_mm - px[1] * p->mm_per_row;

		if (p->cam_radius_mm > 0) {
			/* from the column's camera centre through the row's axis point */
			double su = p->height_scale * p->unit_mm, R = p->cam_radius_mm / p->unit_mm;
			double ay = (h - p->height0_mm) / su, cy = (p->cam_height_mm - p->height0_mm) / su;
			double len;

			origin[0] = p->axis_x + R * sin(a);
			origin[1] = cy;
			origin[2] = p->axis_z + R * cos(a);
			dir[0] = p->axis_x - origin[0];
			dir[1] = ay - cy;
			dir[2] = p->axis_z - origin[2];
			len = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
			for (int k = 0; k < 3; k++)
				dir[k] /= len;
			return 0;
		}
		origin[0] = p->axis_x;
		origin[1] = (h - p->height0_mm) / (p->height_scale * p->unit_mm);
		origin[2] = p->axis_z;
		dir[0] = sin(a);
		dir[1] = 0;
		dir[2] = cos(a);
		return 0;
	} else {
		double M[9], Mi[9], v[3] = {px[0], px[1], 1}, len = 0;

		for (int i = 0; i < 3; i++)
			for (int j = 0; j < 3; j++)
				M[3 * i + j] = p->P[4 * i + j];
		if (project_inv3(M, Mi))
			return -EDOM;
		for (int i = 0; i < 3; i++) {
			origin[i] = -(Mi[3 * i] * p->P[3] + Mi[3 * i + 1] * p->P[7] +
				      Mi[3 * i + 2] * p->P[11]);
			dir[i] = Mi[3 * i] * v[0] + Mi[3 * i + 1] * v[1] +
				 Mi[3 * i + 2] * v[2];
			len += dir[i] * dir[i];
		}
		len = sqrt(len);
		if (!(len > 0))
			return -EDOM;
		for (int i = 0; i < 3; i++)
			dir[i] /= len;
		return 0;
	}
}
