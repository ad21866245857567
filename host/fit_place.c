/* fit_place.c - placement (yaw, axis, height) and width/height/depth scale of the model by robust Gauss-Newton on mark-to-ray distances. */
#include "host/fit_place.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/linalg.h"

#define NP          7		/* yaw, axis_x, axis_z, height0, 3 log scales */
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

/* A mark's ray in the station's world frame (mm; x, z horizontal with angle
 * atan2(x, z), y the height): it depends on the scan metadata only, not on
 * the pose being fitted. */
struct wray {
	double o[3], d[3];
};

static void world_ray(const struct project *p, const double px[2], struct wray *r)
{
	double a = (p->start_deg + px[0] * p->deg_per_column) * M_PI / 180;
	double h = p->row0_height_mm - px[1] * p->mm_per_row, len;

	if (p->cam_radius_mm > 0) {
		r->o[0] = p->cam_radius_mm * sin(a);
		r->o[1] = p->cam_height_mm;
		r->o[2] = p->cam_radius_mm * cos(a);
		r->d[0] = -r->o[0];
		r->d[1] = h - r->o[1];
		r->d[2] = -r->o[2];
	} else {
		r->o[0] = 0;
		r->o[1] = h;
		r->o[2] = 0;
		r->d[0] = sin(a);
		r->d[1] = 0;
		r->d[2] = cos(a);
	}
	len = sqrt(r->d[0] * r->d[0] + r->d[1] * r->d[1] + r->d[2] * r->d[2]);
	for (int k = 0; k < 3; k++)
		r->d[k] /= len;
}

struct place_prob {
	const struct project *p;
	const float *pos;
	const uint32_t *verts;
	const struct wray *rays;
	uint32_t n;
	double c[3];			/* scale centre */
	double huber;
};

/* Residual vector (mm) of mark i under parameters x. */
static void place_residual(const struct place_prob *pr, const double *x, uint32_t i, double e[3])
{
	const float *v = &pr->pos[3 * pr->verts[i]];
	double cy = cos(x[0]), sy = sin(x[0]), q[3], w[3], u = pr->p->unit_mm, t = 0;

	for (int k = 0; k < 3; k++)
		q[k] = pr->c[k] + exp(x[4 + k]) * (v[k] - pr->c[k]);
	{
		double dx = q[0] - x[1], dz = q[2] - x[2];
		w[0] = u * (cy * dx + sy * dz);
		w[1] = x[3] + u * q[1];
		w[2] = u * (-sy * dx + cy * dz);
	}
	for (int k = 0; k < 3; k++) {
		w[k] -= pr->rays[i].o[k];
		t += w[k] * pr->rays[i].d[k];
	}
	for (int k = 0; k < 3; k++)
		e[k] = w[k] - t * pr->rays[i].d[k];
}

static double place_cost(const struct place_prob *pr, const double *x)
{
	double c = 0;

	for (uint32_t i = 0; i < pr->n; i++) {
		double e[3], r;
		place_residual(pr, x, i, e);
		r = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
		c += r <= pr->huber ? 0.5 * r * r : pr->huber * (r - 0.5 * pr->huber);
	}
	for (int k = 0; k < 3; k++)
		c += 0.5 * SCALE_PRIOR * SCALE_PRIOR * x[4 + k] * x[4 + k];
	return c;
}

static void clamp_scales(double *x)
{
	for (int k = 0; k < 3; k++) {
		if (x[4 + k] < log(FIT_PLACE_SCALE_MIN))
			x[4 + k] = log(FIT_PLACE_SCALE_MIN);
		if (x[4 + k] > log(FIT_PLACE_SCALE_MAX))
			x[4 + k] = log(FIT_PLACE_SCALE_MAX);
	}
}

/* Levenberg-Marquardt with Huber weights (IRLS) from x; returns the cost. */
static double place_solve(const struct place_prob *pr, double *x, int *iters)
{
	const double steps[NP] = { 1e-5, 1e-4, 1e-4, 1e-3, 1e-6, 1e-6, 1e-6 };
	double cost = place_cost(pr, x), mu = 1e-3;
	int it = 0;

	for (it = 0; it < ITER_MAX; it++) {
		double A[NP * NP] = { 0 }, b[NP] = { 0 }, dx[NP], xn[NP], step = 0, cn;

		for (uint32_t i = 0; i < pr->n; i++) {
			double e[3], J[3][NP], r, w;
			place_residual(pr, x, i, e);
			for (int j = 0; j < NP; j++) {
				double xp[NP], ep[3], em[3];
				memcpy(xp, x, sizeof(xp));
				xp[j] += steps[j];
				place_residual(pr, xp, i, ep);
				xp[j] -= 2 * steps[j];
				place_residual(pr, xp, i, em);
				for (int k = 0; k < 3; k++)
					J[k][j] = (ep[k] - em[k]) / (2 * steps[j]);
			}
			r = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
			w = r <= pr->huber ? 1.0 : pr->huber / r;
			for (int k = 0; k < 3; k++)
				linalg_normal_add(A, b, J[k], -e[k], w, NP);
		}
		for (int k = 0; k < 3; k++) {
			double row[NP] = { 0 };
			row[4 + k] = SCALE_PRIOR;
			linalg_normal_add(A, b, row, -SCALE_PRIOR * x[4 + k], 1.0, NP);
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
	struct place_prob pr = { p, pos, verts, NULL, n, { 0 }, huber_mm > 0 ? huber_mm : FIT_HUBER_MM };
	struct wray *rays;
	double best[NP] = { 0 }, bestc = INFINITY, hmean = 0, ymin = INFINITY, ymax = -INFINITY;
	int iters = 0;
	struct project q;

	if (p->kind != PROJECT_CYLINDER)
		return errbuf_set(eb, -EINVAL, "placement: needs scan metadata (a station scan)");
	if (n < FIT_PLACE_MIN)
		return errbuf_set(eb, -EINVAL, "placement: needs at least %d marks, %u given",
				  FIT_PLACE_MIN, n);
	rays = calloc(n, sizeof(*rays));
	if (!rays)
		return errbuf_set(eb, -ENOMEM, "placement: out of memory");
	for (uint32_t i = 0; i < n; i++) {
		const float *v = &pos[3 * verts[i]];
		if (!isfinite(px[2 * i]) || !isfinite(px[2 * i + 1]) || !isfinite(v[0]) ||
		    !isfinite(v[1]) || !isfinite(v[2])) {
			free(rays);
			return errbuf_set(eb, -EINVAL, "placement: mark %u (vertex %u) is not a finite "
					  "number", i, verts[i]);
		}
		world_ray(p, &px[2 * i], &rays[i]);
		for (int k = 0; k < 3; k++)
			pr.c[k] += v[k] / n;
		hmean += (p->row0_height_mm - px[2 * i + 1] * p->mm_per_row) / n;
		ymin = fmin(ymin, v[1]);
		ymax = fmax(ymax, v[1]);
	}
	if (!((ymax - ymin) * p->unit_mm > 1.0)) {
		free(rays);
		return errbuf_set(eb, -EDOM, "placement: the marked vertices all lie at one height: "
				  "they do not determine the height scale");
	}
	pr.rays = rays;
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
	if (!isfinite(bestc)) {
		free(rays);
		return errbuf_set(eb, -EDOM, "placement: the marks do not determine the placement "
				  "(degenerate: too few distinct or all on one line)");
	}
	memset(r, 0, sizeof(*r));
	q = *p;
	fit_ray_distances(&q, pos, verts, px, n, pr.huber, &r->before, NULL);
	for (int k = 0; k < 3; k++) {
		r->scale[k] = exp(best[4 + k]);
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
	free(rays);
	return 0;
}
