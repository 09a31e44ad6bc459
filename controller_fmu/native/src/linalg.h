/*
 * Small dense linear algebra for the native FMUs: the matrix exponential (scaling and
 * squaring with a Pade approximant) and the zero-order-hold discretisation built on it.
 *
 * Matrices are row-major arrays of doubles, at most LINALG_MAX x LINALG_MAX; no
 * allocation, no global state. Portable C99 (libm only).
 */
#ifndef MTN_LINALG_H
#define MTN_LINALG_H

/* largest matrix the routines accept: the prefilter of order 8 gives a 9 x 9 exponent */
#define LINALG_MAX 9

/*
 * e = expm(a) for the n x n matrix a (1 <= n <= LINALG_MAX). Returns 0 on success,
 * -1 if n is out of range or a is not finite, -2 if the Pade denominator is singular.
 */
int linalg_expm(int n, const double *a, double *e);

/*
 * Zero-order-hold discretisation of dx/dt = A x + B u over a step h (exactly what
 * scipy.signal.cont2discrete(..., method="zoh") computes): expm(h [[A, B], [0, 0]]) =
 * [[Ad, Bd], [0, 1]]. a is n x n, b has n entries, n <= LINALG_MAX - 1. Returns as
 * linalg_expm.
 */
int linalg_zoh(int n, const double *a, const double *b, double h, double *ad, double *bd);

/*
 * Solve a x = b for the symmetric positive definite n x n matrix a (any n >= 1) by
 * Cholesky factorisation a = L L^T, as LAPACK's dposv: a is overwritten by L (its lower
 * triangle), b by x. Returns 0, or k > 0 if the leading minor of order k is not positive
 * definite (then b is left unchanged).
 */
int linalg_cholesky_solve(int n, double *a, double *b);

#endif
