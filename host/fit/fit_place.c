/* fit_place.c - placement (yaw, axis, height) and width/height/depth scale of the model by robust Gauss-Newton on mark-to-ray distances. */
#include "host/fit/fit_place.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/geom/linalg.h"

#define NP          5		/* yaw, axis_x, axis_z, height0, log scale */
#define ITER_MAX    60
#define SCALE_PRIOR 10.0	/* mm of residual per unit of log scale */
#define START_TRIES 11		/* axis depth starts tried */
#define START_SPAN_MM 160.0	/* ... over this span behind the marks */

void fit_ray_closest(const double o[3], const double d[3], const double q[3], double out[3])
{
	double t = (q[0] - o[0]) * d[0] + (q[1] - o[1]) * d[1] + (q[2] - o[2]) * d[2];

	for (int k = 0; k < 3; k++)
		out[k] = o[k] + t * d[k];
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

int fit_ray_distances(const struct project *p, const float *pos, const uint32_t *verts,
		      const double *px, uint32_t n, double huber_mm, struct fit_ray_stats *st,
		      double *dist_mm)
{
	double unit = p->kind == PROJECT_CYLINDER ? p->unit_mm : 1.0;
	double *d = dist_mm ? dist_mm : malloc((n ? n : 1) * sizeof(double)), ss = 0;
	double *sorted;

	if (!d)
		return -ENOMEM;
	if (huber_mm <= 0)
		huber_mm = FIT_HUBER_MM;
	memset(st, 0, sizeof(*st));
	for (uint32_t i = 0; i < n; i++) {
		double o[3], dir[3], q[3], c[3], e = 0;
		const float *v = &pos[3 * verts[i]];
		if (project_ray(p, &px[2 * i], o, dir)) {
			if (!dist_mm)
				free(d);
			return -EDOM;
		}
		for (int k = 0; k < 3; k++)
			q[k] = v[k];
		fit_ray_closest(o, dir, q, c);
		for (int k = 0; k < 3; k++)
			e += (q[k] - c[k]) * (q[k] - c[k]);
		d[i] = sqrt(e) * unit;
		ss += d[i] * d[i];
		if (d[i] > st->max_mm) {
			st->max_mm = d[i];
			st->worst = i;
		}
		if (d[i] > 3 * huber_mm)
			st->nsuspect++;
	}
	st->n = n;
	st->rms_mm = n ? sqrt(ss / n) : 0;
	sorted = malloc((n ? n : 1) * sizeof(double));
	if (sorted && n) {
		memcpy(sorted, d, n * sizeof(double));
		qsort(sorted, n, sizeof(double), cmp_double);
		st->median_mm = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
	}
	free(sorted);
	if (!dist_mm)
		free(d);
	return 0;
}

void fit_px_to_mm(const struct project *p, double k[2])
{
	double R = p->cam_radius_mm;

	k[0] = p->deg_per_column * M_PI / 180 * FIT_FACE_RADIUS_MM;
	k[1] = p->mm_per_row * (R > 0 ? (R - FIT_FACE_RADIUS_MM) / R : 1.0);
}

struct place_prob {
	const struct project *p;
	const float *pos;
	const uint32_t *verts;
	const double *px;
	uint32_t n;
	double c[3];			/* scale centre */
	double huber;
	double k[2];			/* mm per px at the face */
};

/* The projection with pose x (yaw in radians, axis, height of y = 0). */
static void place_pose(const struct place_prob *pr, const double *x, struct project *q)
{
	*q = *pr->p;
	q->yaw_deg = x[0] * 180 / M_PI;
	q->axis_x = x[1];
	q->axis_z = x[2];
	q->height0_mm = x[3];
	q->height_scale = 1.0;
	q->xc = (q->yaw_deg - q->start_deg) / q->deg_per_column;
}

/* Reprojection error (px, scaled to mm at the face) of mark i under x:
 * pixels, not distance to the ray, because every ray of a column passes
 * through the axis and a model shrunk onto the axis would be "near" all of
 * them. */
static void place_residual(const struct place_prob *pr, const double *x, uint32_t i, double e[2])
{
	const float *v = &pr->pos[3 * pr->verts[i]];
	struct project q;
	double m[3], px[2];

	place_pose(pr, x, &q);
	for (int k = 0; k < 3; k++)
		m[k] = pr->c[k] + exp(x[4]) * (v[k] - pr->c[k]);
	project_point_d(&q, m, px);
	px[0] = project_unwrap_near(&q, pr->px[2 * i], px[0]) - px[0];
	e[0] = -px[0] * pr->k[0];
	e[1] = (px[1] - pr->px[2 * i + 1]) * pr->k[1];
}

static double place_cost(const struct place_prob *pr, const double *x)
{
	double c = 0;

	for (uint32_t i = 0; i < pr->n; i++) {
		double e[2], r;
		place_residual(pr, x, i, e);
		r = sqrt(e[0] * e[0] + e[1] * e[1]);
		c += r <= pr->huber ? 0.5 * r * r : pr->huber * (r - 0.5 * pr->huber);
	}
	c += 0.5 * SCALE_PRIOR * SCALE_PRIOR * x[4] * x[4];
	return c;
}

static void clamp_scales(double *x)
{
	if (x[4] < log(FIT_PLACE_SCALE_MIN))
		x[4] = log(FIT_PLACE_SCALE_MIN);
	if (x[4] > log(FIT_PLACE_SCALE_MAX))
		x[4] = log(FIT_PLACE_SCALE_MAX);
}

/* Levenberg-Marquardt with Huber weights (IRLS) from x; returns the cost. */
static double place_solve(const struct place_prob *pr, double *x, int *iters)
{
	const double steps[NP] = { 1e-5, 1e-4, 1e-4, 1e-3, 1e-6 };
	double cost = place_cost(pr, x), mu = 1e-3;
	int it = 0;

	for (it = 0; it < ITER_MAX; it++) {
		double A[NP * NP] = { 0 }, b[NP] = { 0 }, dx[NP], xn[NP], step = 0, cn;

		for (uint32_t i = 0; i < pr->n; i++) {
			double e[2], J[2][NP], r, w;
			place_residual(pr, x, i, e);
			for (int j = 0; j < NP; j++) {
				double xp[NP], ep[2], em[2];
				memcpy(xp, x, sizeof(xp));
				xp[j] += steps[j];
				place_residual(pr, xp, i, ep);
				xp[j] -= 2 * steps[j];
				place_residual(pr, xp, i, em);
				for (int k = 0; k < 2; k++)
					J[k][j] = (ep[k] - em[k]) / (2 * steps[j]);
			}
			r = sqrt(e[0] * e[0] + e[1] * e[1]);
			w = r <= pr->huber ? 1.0 : pr->huber / r;
			for (int k = 0; k < 2; k++)
				linalg_normal_add(A, b, J[k], -e[k], w, NP);
		}
		{
			double row[NP] = { 0 };
			row[4] = SCALE_PRIOR;
			linalg_normal_add(A, b, row, -SCALE_PRIOR * x[4], 1.0, NP);
		}
		for (;;) {
			double Ad[NP * NP];
			memcpy(Ad, A, sizeof(Ad));
			for (int j = 0; j < NP; j++)
				Ad[j * NP + j] += mu * (A[j * NP + j] + 1e-9);
			if (linalg_cholesky_solve(Ad, b, dx, NP))
				return INFINITY;
			for (int j = 0; j < NP; j++)
				xn[j] = x[j] + dx[j];
			clamp_scales(xn);
			cn = place_cost(pr, xn);
			if (cn <= cost || mu > 1e8)
				break;
			mu *= 10;
		}
		if (cn > cost)
			break;
		for (int j = 0; j < NP; j++)
			step += fabs(xn[j] - x[j]);
		memcpy(x, xn, sizeof(xn));
		cost = cn;
		mu = mu > 1e-6 ? mu * 0.3 : mu;
		if (step < 1e-9)
			break;
	}
	*iters = it;
	return cost;
}

void fit_place_apply_scale(const struct fit_place_result *r, float *pos, uint32_t nverts)
{
	for (uint32_t i = 0; i < nverts; i++)
		for (int k = 0; k < 3; k++)
			pos[3 * i + k] = (float)(r->centre[k] +
						 r->scale[k] * (pos[3 * i + k] - r->centre[k]));
}

int fit_place(struct project *p, const float *pos, const uint32_t *verts, const double *px,
	      uint32_t n, double huber_mm, struct fit_place_result *r, struct errbuf *eb)
{
	struct place_prob pr = { p, pos, verts, px, n, { 0 }, huber_mm > 0 ? huber_mm : FIT_HUBER_MM,
				 { 0, 0 } };
	double best[NP] = { 0 }, bestc = INFINITY, hmean = 0, ymin = INFINITY, ymax = -INFINITY;
	int iters = 0;
	struct project q;

	if (p->kind != PROJECT_CYLINDER)
		return errbuf_set(eb, -EINVAL, "placement: needs scan metadata (a station scan)");
	if (n < FIT_PLACE_MIN)
		return errbuf_set(eb, -EINVAL, "placement: needs at least %d marks, %u given",
				  FIT_PLACE_MIN, n);
	fit_px_to_mm(p, pr.k);
	for (uint32_t i = 0; i < n; i++) {
		const float *v = &pos[3 * verts[i]];
		if (!isfinite(px[2 * i]) || !isfinite(px[2 * i + 1]) || !isfinite(v[0]) ||
		    !isfinite(v[1]) || !isfinite(v[2]))
			return errbuf_set(eb, -EINVAL, "placement: mark %u (vertex %u) is not a finite "
					  "number", i, verts[i]);
		for (int k = 0; k < 3; k++)
			pr.c[k] += v[k] / n;
		hmean += (p->row0_height_mm - px[2 * i + 1] * p->mm_per_row) / n;
		ymin = fmin(ymin, v[1]);
		ymax = fmax(ymax, v[1]);
	}
	if (!((ymax - ymin) * p->unit_mm > 1.0))
		return errbuf_set(eb, -EDOM, "placement: the marked vertices all lie at one height: "
				  "they do not determine the height scale");
	/* the axis somewhere behind the marks: try depths, keep the best */
	for (int t = 0; t < START_TRIES; t++) {
		double x[NP] = { 0 }, c;
		int it = 0;
		x[1] = pr.c[0];
		x[2] = pr.c[2] - (START_SPAN_MM * t / (START_TRIES - 1)) / p->unit_mm;
		x[3] = hmean - p->unit_mm * pr.c[1];
		c = place_solve(&pr, x, &it);
		if (c < bestc) {
			bestc = c;
			memcpy(best, x, sizeof(best));
			iters = it;
		}
	}
	if (!isfinite(bestc))
		return errbuf_set(eb, -EDOM, "placement: the marks do not determine the placement "
				  "(degenerate: too few distinct or all on one line)");
	memset(r, 0, sizeof(*r));
	q = *p;
	fit_ray_distances(&q, pos, verts, px, n, pr.huber, &r->before, NULL);
	for (int k = 0; k < 3; k++) {
		r->scale[k] = exp(best[4]);
		r->centre[k] = pr.c[k];
	}
	r->yaw_deg = best[0] * 180 / M_PI;
	r->axis_x = best[1];
	r->axis_z = best[2];
	r->height0_mm = best[3];
	r->iterations = iters;
	q.yaw_deg = r->yaw_deg;
	q.axis_x = r->axis_x;
	q.axis_z = r->axis_z;
	q.height0_mm = r->height0_mm;
	q.height_scale = 1.0;
	q.xc = (q.yaw_deg - q.start_deg) / q.deg_per_column;
	{
		float *sp = malloc(3 * sizeof(float) * n);
		uint32_t *iv = malloc(sizeof(uint32_t) * n);
		if (sp && iv) {
			for (uint32_t i = 0; i < n; i++) {
				for (int k = 0; k < 3; k++)
					sp[3 * i + k] = (float)(r->centre[k] + r->scale[k] *
								(pos[3 * verts[i] + k] - r->centre[k]));
				iv[i] = i;
			}
			fit_ray_distances(&q, sp, iv, px, n, pr.huber, &r->after, NULL);
		}
		free(sp);
		free(iv);
	}
	*p = q;
	return 0;
}
