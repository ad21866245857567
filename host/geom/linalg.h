/* linalg.h - tiny dense linear algebra for the fits (3 to 16 unknowns).
 *
 * Row-major double matrices, caller-owned storage, no allocation. Pure
 * functions, thread-safe.
 */
#ifndef HOST_LINALG_H
#define HOST_LINALG_H

#include <stdint.h>

#define LINALG_MAX_N 24

/* Solves the symmetric positive definite system A x = b (n x n, n <=
 * LINALG_MAX_N) by Cholesky; A and b are not modified. Returns 0, -EINVAL for
 * bad n, -EDOM if A is not (numerically) positive definite, i.e. the problem
 * is degenerate. */
int linalg_cholesky_solve(const double *A, const double *b, double *x,
			  uint32_t n);

/* Accumulates one weighted row r (length n) with right-hand side y into the
 * normal equations AtA (n x n) and Atb (n): AtA += w r r^T, Atb += w r y. */
void linalg_normal_add(double *AtA, double *Atb, const double *r, double y,
		       double w, uint32_t n);

/* Least squares solution of the accumulated normal equations with column
 * scaling (Jacobi preconditioning) for conditioning. Returns as
 * linalg_cholesky_solve. */
int linalg_normal_solve(const double *AtA, const double *Atb, double *x,
			uint32_t n);

#endif
