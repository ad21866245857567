/* linalg.c - Cholesky solves and normal equations for the small fits. */
#include "host/geom/linalg.h"

#include <errno.h>
#include <math.h>

int linalg_cholesky_solve(const double *A, const double *b, double *x,
			  uint32_t n)
{
	double L[LINALG_MAX_N * LINALG_MAX_N], y[LINALG_MAX_N];
	double maxd = 0.0;

	if (n == 0 || n > LINALG_MAX_N)
		return -EINVAL;
	for (uint32_t i = 0; i < n; i++)
		if (A[i * n + i] > maxd)
			maxd = A[i * n + i];
	if (!(maxd > 0.0) || !isfinite(maxd))
		return -EDOM;
	for (uint32_t j = 0; j < n; j++) {
		double s = A[j * n + j];

		for (uint32_t k = 0; k < j; k++)
			s -= L[j * n + k] * L[j * n + k];
		/* relative pivot threshold: a degenerate fit, not noise */
		if (!(s > 1e-12 * maxd))
			return -EDOM;
		L[j * n + j] = sqrt(s);
		for (uint32_t i = j + 1; i < n; i++) {
			double t = A[i * n + j];

			for (uint32_t k = 0; k < j; k++)
				t -= L[i * n + k] * L[j * n + k];
			L[i * n + j] = t / L[j * n + j];
		}
	}
	for (uint32_t i = 0; i < n; i++) {
		double t = b[i];

		for (uint32_t k = 0; k < i; k++)
			t -= L[i * n + k] * y[k];
		y[i] = t / L[i * n + i];
	}
	for (uint32_t i = n; i-- > 0;) {
		double t = y[i];

		for (uint32_t k = i + 1; k < n; k++)
			t -= L[k * n + i] * x[k];
		x[i] = t / L[i * n + i];
	}
	for (uint32_t i = 0; i < n; i++)
		if (!isfinite(x[i]))
			return -EDOM;
	return 0;
}

void linalg_normal_add(double *AtA, double *Atb, const double *r, double y,
		       double w, uint32_t n)
{
	for (uint32_t i = 0; i < n; i++) {
		for (uint32_t j = 0; j < n; j++)
			AtA[i * n + j] += w * r[i] * r[j];
		Atb[i] += w * r[i] * y;
	}
}

int linalg_normal_solve(const double *AtA, const double *Atb, double *x,
			uint32_t n)
{
	double S[LINALG_MAX_N * LINALG_MAX_N], c[LINALG_MAX_N], sc[LINALG_MAX_N];
	int r;

	if (n == 0 || n > LINALG_MAX_N)
		return -EINVAL;
	for (uint32_t i = 0; i < n; i++) {
		double d = AtA[i * n + i];

		if (!(d > 0.0) || !isfinite(d))
			return -EDOM;
		sc[i] = 1.0 / sqrt(d);
	}
	for (uint32_t i = 0; i < n; i++) {
		for (uint32_t j = 0; j < n; j++)
			S[i * n + j] = AtA[i * n + j] * sc[i] * sc[j];
		c[i] = Atb[i] * sc[i];
	}
	r = linalg_cholesky_solve(S, c, x, n);
	if (r)
		return r;
	for (uint32_t i = 0; i < n; i++)
		x[i] *= sc[i];
	return 0;
}
