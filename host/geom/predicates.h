/* predicates.h - robust 2D geometric predicates (orientation, incircle).
 *
 * Both predicates first evaluate in double precision with a forward error
 * bound; when the sign is not certain they recompute the determinant exactly
 * with floating-point expansion arithmetic, so the sign returned is always the
 * sign of the exact determinant of the (finite) double inputs. Pure functions,
 * thread-safe. Inputs must be finite (callers validate; NaN gives NaN).
 */
#ifndef HOST_PREDICATES_H
#define HOST_PREDICATES_H

/* > 0 if a, b, c are in counter-clockwise order (x right, y up), < 0 if
 * clockwise, exactly 0 if collinear. The magnitude is twice the signed area
 * when the fast path decides, otherwise only the sign is meaningful. */
double pred_orient2d(const double a[2], const double b[2], const double c[2]);

/* For a, b, c counter-clockwise: > 0 if d lies strictly inside their
 * circumcircle, < 0 if strictly outside, exactly 0 if cocircular. The sign
 * flips for clockwise a, b, c. Only the sign is meaningful. */
double pred_incircle(const double a[2], const double b[2], const double c[2],
		     const double d[2]);

/* How many calls fell back to exact arithmetic since start (all threads,
 * approximate under concurrency); for tests and statistics. */
unsigned long pred_exact_calls(void);

#endif
