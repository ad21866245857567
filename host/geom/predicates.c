/* predicates.c - robust orientation and incircle tests: a double-precision
 * filter with forward error bounds, exact expansion arithmetic when unsure. */
#include "host/geom/predicates.h"

#include <math.h>
#include <stdatomic.h>

/* Error bound factors of the double-precision evaluation (eps = 2^-53),
 * following the classic analysis of the 2x2 and 3x3 determinants. */
#define PRED_EPS          (0x1p-53)
#define PRED_ORIENT_BOUND ((3.0 + 16.0 * PRED_EPS) * PRED_EPS)
#define PRED_INCIRC_BOUND ((10.0 + 96.0 * PRED_EPS) * PRED_EPS)

/* Largest expansion the exact incircle can produce. */
#define PRED_EXP_MAX 2048

static atomic_ulong pred_exact_count;

unsigned long pred_exact_calls(void)
{
	return atomic_load_explicit(&pred_exact_count, memory_order_relaxed);
}

/* a + b = x + y exactly, |y| <= ulp(x)/2. */
static inline void pred_two_sum(double a, double b, double *x, double *y)
{
	double x0 = a + b;
	double bv = x0 - a;
	double av = x0 - bv;
	*x = x0;
	*y = (a - av) + (b - bv);
}

/* a + b = x + y exactly when |a| >= |b|. */
static inline void pred_fast_two_sum(double a, double b, double *x, double *y)
{
	double x0 = a + b;
	*x = x0;
	*y = b - (x0 - a);
}

/* a * b = x + y exactly (fused multiply-add gives the rounding error). */
static inline void pred_two_prod(double a, double b, double *x, double *y)
{
	double p = a * b;
	*x = p;
	*y = fma(a, b, -p);
}

/* h = e + f; both strongly nonoverlapping, increasing magnitude. Merge by
 * magnitude, then one Two-Sum chain; zero components dropped. Returns the
 * length (>= 1). */
static int pred_exp_sum(const double *e, int ne, const double *f, int nf,
			double *h)
{
	int i = 0, j = 0, k = 0, nh = 0;
	double g[PRED_EXP_MAX];
	double q, qn, hh;

	while (i < ne && j < nf)
		g[k++] = fabs(e[i]) < fabs(f[j]) ? e[i++] : f[j++];
	while (i < ne)
		g[k++] = e[i++];
	while (j < nf)
		g[k++] = f[j++];
	if (k == 0) {
		h[0] = 0.0;
		return 1;
	}
	q = g[0];
	for (i = 1; i < k; i++) {
		if (i == 1)
			pred_fast_two_sum(g[1], q, &qn, &hh);
		else
			pred_two_sum(q, g[i], &qn, &hh);
		q = qn;
		if (hh != 0.0)
			h[nh++] = hh;
	}
	if (q != 0.0 || nh == 0)
		h[nh++] = q;
	return nh;
}

/* h = e * b. Returns the length (>= 1). */
static int pred_exp_scale(const double *e, int ne, double b, double *h)
{
	double q, t, tt, qn, hh;
	int nh = 0;

	pred_two_prod(e[0], b, &q, &hh);
	if (hh != 0.0)
		h[nh++] = hh;
	for (int i = 1; i < ne; i++) {
		pred_two_prod(e[i], b, &t, &tt);
		pred_two_sum(q, tt, &qn, &hh);
		if (hh != 0.0)
			h[nh++] = hh;
		pred_fast_two_sum(t, qn, &q, &hh);
		if (hh != 0.0)
			h[nh++] = hh;
	}
	if (q != 0.0 || nh == 0)
		h[nh++] = q;
	return nh;
}

/* h = e * f (lengths small: at most 16 x 16 here). */
static int pred_exp_mul(const double *e, int ne, const double *f, int nf,
			double *h)
{
	double part[64], acc[PRED_EXP_MAX], tmp[PRED_EXP_MAX];
	int nacc = 1;

	acc[0] = 0.0;
	for (int j = 0; j < nf; j++) {
		int np = pred_exp_scale(e, ne, f[j], part);
		nacc = pred_exp_sum(acc, nacc, part, np, tmp);
		for (int i = 0; i < nacc; i++)
			acc[i] = tmp[i];
	}
	for (int i = 0; i < nacc; i++)
		h[i] = acc[i];
	return nacc;
}

static double pred_exp_sign(const double *e, int ne)
{
	return e[ne - 1];	/* the largest component carries the sign */
}

/* Exact a - b as a two-component expansion (increasing magnitude). */
static int pred_diff(double a, double b, double *h)
{
	double x, y;

	pred_two_sum(a, -b, &x, &y);
	if (y == 0.0) {
		h[0] = x;
		return 1;
	}
	h[0] = y;
	h[1] = x;
	return 2;
}

static double pred_orient_exact(const double a[2], const double b[2],
				const double c[2])
{
	double acx[2], acy[2], bcx[2], bcy[2], l[8], r[8], det[16];
	int nacx = pred_diff(a[0], c[0], acx), nacy = pred_diff(a[1], c[1], acy);
	int nbcx = pred_diff(b[0], c[0], bcx), nbcy = pred_diff(b[1], c[1], bcy);
	int nl = pred_exp_mul(acx, nacx, bcy, nbcy, l);
	int nr = pred_exp_mul(acy, nacy, bcx, nbcx, r);

	for (int i = 0; i < nr; i++)
		r[i] = -r[i];
	return pred_exp_sign(det, pred_exp_sum(l, nl, r, nr, det));
}

double pred_orient2d(const double a[2], const double b[2], const double c[2])
{
	double l = (a[0] - c[0]) * (b[1] - c[1]);
	double r = (a[1] - c[1]) * (b[0] - c[0]);
	double det = l - r;
	double bound = PRED_ORIENT_BOUND * (fabs(l) + fabs(r));

	if (det > bound || -det > bound || !isfinite(det))
		return det;
	if (l == 0.0 && r == 0.0)
		return 0.0;
	atomic_fetch_add_explicit(&pred_exact_count, 1, memory_order_relaxed);
	return pred_orient_exact(a, b, c);
}

/* One term lift(p) * (q x r) of the incircle determinant, exactly. */
static int pred_incircle_term(const double *px, int npx, const double *py,
			      int npy, const double *qx, int nqx,
			      const double *qy, int nqy, const double *rx,
			      int nrx, const double *ry, int nry, double *out)
{
	double xx[16], yy[16], lift[32], l[64], r[64], cr[128];
	int nxx = pred_exp_mul(px, npx, px, npx, xx);
	int nyy = pred_exp_mul(py, npy, py, npy, yy);
	int nlift = pred_exp_sum(xx, nxx, yy, nyy, lift);
	int nl = pred_exp_mul(qx, nqx, ry, nry, l);
	int nr = pred_exp_mul(qy, nqy, rx, nrx, r);
	int ncr;

	for (int i = 0; i < nr; i++)
		r[i] = -r[i];
	ncr = pred_exp_sum(l, nl, r, nr, cr);
	return pred_exp_mul(lift, nlift, cr, ncr, out);
}

static double pred_incircle_exact(const double a[2], const double b[2],
				  const double c[2], const double d[2])
{
	double ax[2], ay[2], bx[2], by[2], cx[2], cy[2];
	static _Thread_local double t1[PRED_EXP_MAX], t2[PRED_EXP_MAX],
		t3[PRED_EXP_MAX], s[PRED_EXP_MAX], det[PRED_EXP_MAX];
	int nax = pred_diff(a[0], d[0], ax), nay = pred_diff(a[1], d[1], ay);
	int nbx = pred_diff(b[0], d[0], bx), nby = pred_diff(b[1], d[1], by);
	int ncx = pred_diff(c[0], d[0], cx), ncy = pred_diff(c[1], d[1], cy);
	int n1 = pred_incircle_term(ax, nax, ay, nay, bx, nbx, by, nby, cx, ncx,
				    cy, ncy, t1);
	int n2 = pred_incircle_term(bx, nbx, by, nby, cx, ncx, cy, ncy, ax, nax,
				    ay, nay, t2);
	int n3 = pred_incircle_term(cx, ncx, cy, ncy, ax, nax, ay, nay, bx, nbx,
				    by, nby, t3);
	int ns = pred_exp_sum(t1, n1, t2, n2, s);

	return pred_exp_sign(det, pred_exp_sum(s, ns, t3, n3, det));
}

double pred_incircle(const double a[2], const double b[2], const double c[2],
		     const double d[2])
{
	double adx = a[0] - d[0], ady = a[1] - d[1];
	double bdx = b[0] - d[0], bdy = b[1] - d[1];
	double cdx = c[0] - d[0], cdy = c[1] - d[1];
	double bc1 = bdx * cdy, bc2 = cdx * bdy;
	double ca1 = cdx * ady, ca2 = adx * cdy;
	double ab1 = adx * bdy, ab2 = bdx * ady;
	double alift = adx * adx + ady * ady;
	double blift = bdx * bdx + bdy * bdy;
	double clift = cdx * cdx + cdy * cdy;
	double det = alift * (bc1 - bc2) + blift * (ca1 - ca2) +
		     clift * (ab1 - ab2);
	double perm = (fabs(bc1) + fabs(bc2)) * alift +
		      (fabs(ca1) + fabs(ca2)) * blift +
		      (fabs(ab1) + fabs(ab2)) * clift;
	double bound = PRED_INCIRC_BOUND * perm;

	if (det > bound || -det > bound || !isfinite(det))
		return det;
	if (perm == 0.0)
		return 0.0;
	atomic_fetch_add_explicit(&pred_exact_count, 1, memory_order_relaxed);
	return pred_incircle_exact(a, b, c, d);
}
