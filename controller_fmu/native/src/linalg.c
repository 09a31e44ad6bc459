/*
 * The matrix exponential by scaling and squaring with a diagonal Pade approximant of
 * degree m in {3, 5, 7, 9, 13}, chosen as in Al-Mohy and Higham, "A new scaling and
 * squaring algorithm for the matrix exponential", SIAM J. Matrix Anal. Appl. 31 (2009)
 * 970-989, Algorithm 5.1 (exact 1-norms of the powers of A, as for small matrices):
 *
 *   r_m(A) = (V - U)^-1 (V + U) = I + 2 (V - U)^-1 U,   expm(A) = r_m(A / 2^s)^(2^s).
 *
 * Evaluation order. The controller's reference prefilter feeds a finite-time
 * differentiator whose sign function turns a last-bit change of the prefilter matrices
 * into a different (equally valid) chattering trajectory. So that the native controller
 * can be compared with the Python core sample by sample, every step here is evaluated in
 * the order SciPy's expm (1.17, with OpenBLAS on x86_64) uses: the same choice of m and
 * s, each matrix product element as one fused multiply-add chain over k in ascending
 * order, the Pade denominator factorised by left-looking LU with partial pivoting
 * (dot-product updates, division replaced by the reciprocal of the pivot), the
 * transposed triangular solves in blocks of four rows (the kernels OpenBLAS dispatches
 * to). On that platform the results agree bit for bit for matrices up to 7 x 7 (the
 * plant, and the prefilter up to order 6: the default order n + 1 for every n); larger
 * ones, and other platforms, differ by a few units in the last place, which is all any two
 * expm implementations promise (tests/test_native_fmu.py measures both).
 * fma() is C99 and correctly rounded on every conforming libm.
 */
#include "linalg.h"

#include <math.h>
#include <string.h>

#define NMAX LINALG_MAX
#define SOLVE_BLOCK 4

/* c = a b (row-major n x n); c may not alias a or b */
static void matmul(int n, const double *a, const double *b, double *c) {
    int i, j, k;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc = fma(a[i * n + k], b[k * n + j], acc);
            c[i * n + j] = acc;
        }
    }
}

/* c = a b + beta c as BLAS dgemm with beta != 0 evaluates it for small matrices: the
   product accumulated first, then one fused multiply-add, fma(beta, c, ab) */
static void matmul_beta(int n, const double *a, const double *b, double beta, double *c) {
    int i, j, k;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc = fma(a[i * n + k], b[k * n + j], acc);
            c[i * n + j] = fma(beta, c[i * n + j], acc);
        }
    }
}

/* the 1-norm (largest column sum of absolute values) */
static double norm1(int n, const double *a) {
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double sum = 0.0;
        for (i = 0; i < n; i++) sum += fabs(a[i * n + j]);
        if (sum > best) best = sum;
    }
    return best;
}

/* y = |A|^T x (the column sums weighted by x): one power of the 1-norm estimate */
static void abs_transposed_times(int n, const double *absa, const double *x, double *y) {
    int i, j;
    for (j = 0; j < n; j++) {
        double acc = 0.0;
        for (i = 0; i < n; i++) acc += absa[i * n + j] * x[i];
        y[j] = acc;
    }
}

static double vmax(int n, const double *x) {
    double best = 0.0;
    int i;
    for (i = 0; i < n; i++)
        if (x[i] > best) best = x[i];
    return best;
}

/* ell(A, m) of Al-Mohy & Higham (2009), (5.1): the extra squarings that keep the
   backward error of the Pade approximant below the unit roundoff */
static int ell(double power_norm, double norm_a, double coefficient, double two_m) {
    double lm = ceil(log2(power_norm / norm_a / coefficient) / two_m);
    if (!(lm > 0.0)) return 0;
    return lm > 64.0 ? 64 : (int)lm;
}

/* x . y over n entries, x with stride incx: OpenBLAS's strided ddot, four at a time into two
   accumulators (each pair as one fused multiply-add), the rest one by one */
static double strided_dot(int n, const double *x, int incx, const double *y) {
    double t1 = 0.0, t2 = 0.0;
    int k = 0;
    for (; k + 4 <= n; k += 4) {
        const double m3 = y[k + 2] * x[(k + 2) * incx], m4 = y[k + 3] * x[(k + 3) * incx];
        t1 += fma(y[k], x[k * incx], m3);
        t2 += fma(y[k + 1], x[(k + 1) * incx], m4);
    }
    for (; k < n; k++) t1 = fma(y[k], x[k * incx], t1);
    return t1 + t2;
}

/* y[0..m) -= A x for the m x nc block A (column-major, leading dimension lda): OpenBLAS's
   dgemv_n, rows in fours updated per group of four, two or one columns; the m % 4 last
   rows as one chain over all columns */
static void gemv_subtract(int m, int nc, const double *a, int lda, const double *x, double *y) {
    const int kernel_rows = m - m % 4;
    int i, k;
    for (i = 0; i < kernel_rows; i++) {
        for (k = 0; k + 4 <= nc; k += 4) {
            double t = fma(a[i + k * lda], x[k], a[i + (k + 1) * lda] * x[k + 1]);
            t = fma(a[i + (k + 2) * lda], x[k + 2], t);
            t = fma(a[i + (k + 3) * lda], x[k + 3], t);
            y[i] = y[i] - t;
        }
        if ((nc - k) & 2) {
            const double t = fma(a[i + k * lda], x[k], a[i + (k + 1) * lda] * x[k + 1]);
            y[i] = y[i] - t;
            k += 2;
        }
        if ((nc - k) & 1) y[i] = y[i] - a[i + k * lda] * x[k];
    }
    for (i = kernel_rows; i < m; i++) {
        double t = 0.0;
        for (k = 0; k < nc; k++) t = fma(a[i + k * lda], x[k], t);
        y[i] = y[i] - t;
    }
}

/*
 * In place, column-major n x n: a = P L U with unit lower L; ipiv 0-based. Left-looking
 * (LAPACK's getf2 as OpenBLAS implements it: the column j is completed from the finished
 * columns by dot products and a matrix-vector product), rows scaled by the reciprocal of
 * the pivot. Returns 0, or -2 if a pivot is exactly zero.
 */
static int lu_factor(int n, double *a, int *ipiv) {
    int i, j, k;
    for (j = 0; j < n; j++) {
        double *b = a + j * n;
        double pivot, biggest, r;
        int jp;
        for (i = 0; i < j; i++) {
            const int ip = ipiv[i];
            if (ip != i) {
                const double t = b[i];
                b[i] = b[ip];
                b[ip] = t;
            }
        }
        for (i = 1; i < j; i++) b[i] -= strided_dot(i, a + i, n, b);
        if (j > 0) gemv_subtract(n - j, j, a + j, n, b, b + j);
        jp = j;
        biggest = fabs(b[j]);
        for (i = j + 1; i < n; i++) {
            if (fabs(b[i]) > biggest) {
                biggest = fabs(b[i]);
                jp = i;
            }
        }
        ipiv[j] = jp;
        pivot = b[jp];
        if (pivot == 0.0) return -2;
        r = 1.0 / pivot;
        if (jp != j) {
            for (k = 0; k <= j; k++) {
                const double t = a[j + k * n];
                a[j + k * n] = a[jp + k * n];
                a[jp + k * n] = t;
            }
        }
        for (i = j + 1; i < n; i++) b[i] *= r;
    }
    return 0;
}

/* The row blocks of the triangular solves: full blocks of SOLVE_BLOCK rows, then the
   rest split into powers of two in decreasing size (5 = 4 + 1, 7 = 4 + 2 + 1). Returns
   the number of blocks; block b covers rows first[b] .. first[b + 1] - 1. */
static int solve_blocks(int n, int first[NMAX + 1]) {
    int count = 0, row = 0, size;
    while (row + SOLVE_BLOCK <= n) {
        first[count++] = row;
        row += SOLVE_BLOCK;
    }
    for (size = SOLVE_BLOCK / 2; size > 0; size /= 2) {
        if ((n - row) & size) {
            first[count++] = row;
            row += size;
        }
    }
    first[count] = n;
    return count;
}

/* Solve A^T x = c in place for A = P L U from lu_factor (column-major), one vector. */
static void lu_solve_transposed(int n, const double *a, const int *ipiv, double *c) {
    int first[NMAX + 1];
    const int blocks = solve_blocks(n, first);
    int i, k, i0, i1, block;
    /* U^T y = c: forward, (U^T)[i][k] = a[k + i n] */
    for (block = 0; block < blocks; block++) {
        i0 = first[block];
        i1 = first[block + 1];
        for (i = i0; i < i1 && i0 > 0; i++) {
            double dot = 0.0;
            for (k = 0; k < i0; k++) dot = fma(a[k + i * n], c[k], dot);
            c[i] = c[i] - dot;
        }
        for (i = i0; i < i1; i++) {
            const double y = c[i] * (1.0 / a[i + i * n]);
            c[i] = y;
            for (k = i + 1; k < i1; k++) c[k] = fma(-y, a[i + k * n], c[k]);
        }
    }
    /* L^T z = y: backward, unit diagonal, (L^T)[i][k] = a[k + i n] for k > i */
    for (block = blocks - 1; block >= 0; block--) {
        i0 = first[block];
        i1 = first[block + 1];
        for (i = i0; i < i1 && i1 < n; i++) {
            double dot = 0.0;
            for (k = i1; k < n; k++) dot = fma(a[k + i * n], c[k], dot);
            c[i] = c[i] - dot;
        }
        for (i = i1 - 1; i >= i0; i--) {
            const double z = c[i];
            for (k = i0; k < i; k++) c[k] = fma(-z, a[i + k * n], c[k]);
        }
    }
    /* x = P z: the interchanges in reverse order */
    for (i = n - 1; i >= 0; i--) {
        const int ip = ipiv[i];
        if (ip != i) {
            const double t = c[i];
            c[i] = c[ip];
            c[ip] = t;
        }
    }
}

/* pw[0..3] = A, A^2, A^4, A^6 (and pw[4] scratch); chooses the degree m and squarings s */
static void pade_structure(int n, double pw[5][NMAX * NMAX], int *m, int *s) {
    static const double theta[5] = {1.495585217958292e-002, 2.539398330063230e-001,
                                    9.504178996162932e-001, 2.097847961257068e+000,
                                    4.250000000000000e+000};
    /* u / |c_{2m+1}|, c_{2m+1} = (m!)^2 / ((2m)! (2m+1)!), u = 2^-53 */
    static const double coeff[5] = {1.1191048088221578e-11, 1.1167770708198077e-06,
                                    4.9826124310493469e-01, 6.5662862500000000e+05,
                                    1.2573361865339437e+19};
    double absa[NMAX * NMAX], w0[NMAX], w1[NMAX];
    double norm_a, d4, d6, d8, d10, eta0, eta2, eta4, scale;
    int i, lm;
    const int n2 = n * n;

    for (i = 0; i < n2; i++) absa[i] = fabs(pw[0][i]);
    for (i = 0; i < n; i++) w0[i] = 1.0;
    abs_transposed_times(n, absa, w0, w1);
    norm_a = vmax(n, w1);

    matmul(n, pw[0], pw[0], pw[1]);
    matmul(n, pw[1], pw[1], pw[2]);
    matmul(n, pw[1], pw[2], pw[3]); /* A^6 = A^2 A^4 */
    d4 = pow(norm1(n, pw[2]), 0.25);
    d6 = pow(norm1(n, pw[3]), 1.0 / 6.0);
    eta0 = fmax(d4, d6);
    *s = 0;

    /* |A|^7 */
    for (i = 0; i < 3; i++) {
        abs_transposed_times(n, absa, w1, w0);
        abs_transposed_times(n, absa, w0, w1);
    }
    lm = ell(vmax(n, w1), norm_a, coeff[0], 6.0);
    if (eta0 < theta[0] && lm == 0) {
        *m = 3;
        return;
    }
    /* |A|^11 */
    for (i = 0; i < 2; i++) {
        abs_transposed_times(n, absa, w1, w0);
        abs_transposed_times(n, absa, w0, w1);
    }
    lm = ell(vmax(n, w1), norm_a, coeff[1], 10.0);
    if (eta0 < theta[1] && lm == 0) {
        *m = 5;
        return;
    }
    matmul(n, pw[2], pw[2], pw[4]); /* A^8 */
    d8 = pow(norm1(n, pw[4]), 0.125);
    eta2 = fmax(d6, d8);
    /* |A|^15 */
    for (i = 0; i < 2; i++) {
        abs_transposed_times(n, absa, w1, w0);
        abs_transposed_times(n, absa, w0, w1);
    }
    lm = ell(vmax(n, w1), norm_a, coeff[2], 14.0);
    if (eta2 < theta[2] && lm == 0) {
        *m = 7;
        return;
    }
    /* |A|^19 */
    for (i = 0; i < 2; i++) {
        abs_transposed_times(n, absa, w1, w0);
        abs_transposed_times(n, absa, w0, w1);
    }
    lm = ell(vmax(n, w1), norm_a, coeff[3], 18.0);
    if (eta2 < theta[3] && lm == 0) {
        *m = 9; /* pw[4] holds A^8 */
        return;
    }
    matmul(n, pw[2], pw[3], pw[4]); /* A^10 = A^4 A^6 */
    d10 = pow(norm1(n, pw[4]), 0.1);
    eta4 = fmin(eta2, fmax(d8, d10));
    if (eta4 > 0.0) {
        const double sv = ceil(log2(eta4 / theta[4]));
        *s = sv > 0.0 ? (sv > 1000.0 ? 1000 : (int)sv) : 0;
    }
    if (*s != 0) {
        scale = pow(2.0, -(*s));
        for (i = 0; i < n2; i++) absa[i] *= scale;
        scale = pow(2.0, -19.0 * (*s));
        for (i = 0; i < n; i++) w1[i] *= scale;
        norm_a *= pow(2.0, -(*s));
    }
    /* |A|^27 */
    for (i = 0; i < 4; i++) {
        abs_transposed_times(n, absa, w1, w0);
        abs_transposed_times(n, absa, w0, w1);
    }
    *s += ell(vmax(n, w1), norm_a, coeff[4], 26.0);
    *m = 13;
    if (*s != 0) {
        const double s0 = pow(2.0, -(*s)), s1 = pow(4.0, -(*s));
        const double s2 = pow(16.0, -(*s)), s3 = pow(64.0, -(*s));
        for (i = 0; i < n2; i++) {
            pw[0][i] *= s0;
            pw[1][i] *= s1;
            pw[2][i] *= s2;
            pw[3][i] *= s3;
        }
    }
}

/* exp of the diagonal of a triangular matrix and of its first off-diagonal (Higham,
   Functions of Matrices, (10.42)), at the scale 2^-i; lower: below the diagonal */
static void triangular_band(int n, const double *a, double scale, int lower, double *e) {
    double x[NMAX], ex[NMAX];
    int i;
    for (i = 0; i < n; i++) {
        x[i] = a[i * n + i] * scale;
        ex[i] = exp(x[i]);
        e[i * n + i] = ex[i];
    }
    for (i = 0; i + 1 < n; i++) {
        const double off = lower ? a[(i + 1) * n + i] : a[i * n + i + 1];
        const double dx = x[i + 1] - x[i];
        const double sinch = dx == 0.0 ? exp(x[i]) : (ex[i + 1] - ex[i]) / dx;
        if (lower)
            e[(i + 1) * n + i] = sinch * (off * scale);
        else
            e[i * n + i + 1] = sinch * (off * scale);
    }
}

int linalg_expm(int n, const double *a, double *e) {
    double pw[5][NMAX * NMAX], u[NMAX * NMAX], v[NMAX * NMAX], t[NMAX * NMAX];
    double col[NMAX];
    int ipiv[NMAX];
    int i, j, m, s, diagonal = 1, upper = 1, lower = 1;
    const int n2 = n * n;

    if (n < 1 || n > NMAX) return -1;
    for (i = 0; i < n2; i++) {
        if (!isfinite(a[i])) return -1;
        if (a[i] != 0.0 && i / n != i % n) diagonal = 0;
        if (a[i] != 0.0 && i / n > i % n) upper = 0;
        if (a[i] != 0.0 && i / n < i % n) lower = 0;
    }
    if (diagonal) {
        for (i = 0; i < n2; i++) e[i] = 0.0;
        for (i = 0; i < n; i++) e[i * n + i] = exp(a[i * n + i]);
        return 0;
    }
    memcpy(pw[0], a, sizeof(double) * (size_t)n2);
    pade_structure(n, pw, &m, &s);

    /* U (before the final product with A) in t, V in v */
    if (m == 3) {
        /* U = A A^2 + 60 A */
        memcpy(u, pw[0], sizeof(double) * (size_t)n2);
        matmul_beta(n, pw[0], pw[1], 60.0, u);
        for (i = 0; i < n2; i++) v[i] = 12.0 * pw[1][i];
        for (i = 0; i < n; i++) v[i * n + i] += 120.0;
    } else if (m == 5) {
        for (i = 0; i < n2; i++) t[i] = pw[2][i] + 420.0 * pw[1][i];
        for (i = 0; i < n; i++) t[i * n + i] += 15120.0;
        for (i = 0; i < n2; i++) v[i] = 30.0 * pw[2][i] + 3360.0 * pw[1][i];
        for (i = 0; i < n; i++) v[i * n + i] += 30240.0;
    } else if (m == 7) {
        for (i = 0; i < n2; i++) t[i] = pw[3][i] + 1512.0 * pw[2][i] + 277200.0 * pw[1][i];
        for (i = 0; i < n; i++) t[i * n + i] += 8648640.0;
        for (i = 0; i < n2; i++) v[i] = 56.0 * pw[3][i] + 25200.0 * pw[2][i] + 1995840.0 * pw[1][i];
        for (i = 0; i < n; i++) v[i * n + i] += 17297280.0;
    } else if (m == 9) {
        for (i = 0; i < n2; i++) {
            const double a8 = pw[4][i], a2 = pw[1][i];
            t[i] = a8 + 3960.0 * pw[3][i] + 2162160.0 * pw[2][i] + 302702400.0 * a2;
            v[i] = 90.0 * a8 + 110880.0 * pw[3][i] + 30270240.0 * pw[2][i] + 2075673600.0 * a2;
        }
        for (i = 0; i < n; i++) {
            t[i * n + i] += 8821612800.0;
            v[i * n + i] += 17643225600.0;
        }
    } else {
        double w[NMAX * NMAX], inner[NMAX * NMAX];
        for (i = 0; i < n2; i++) {
            const double a2 = pw[1][i], a4 = pw[2][i], a6 = pw[3][i];
            t[i] = 33522128640.0 * a6 + 10559470521600.0 * a4 + 1187353796428800.0 * a2;
            w[i] = 182.0 * a6 + 960960.0 * a4 + 1323241920.0 * a2;
            v[i] = 670442572800.0 * a6 + 129060195264000.0 * a4 + 7771770303897600.0 * a2;
            inner[i] = a6 + 16380.0 * a4 + 40840800.0 * a2;
        }
        for (i = 0; i < n; i++) {
            t[i * n + i] += 32382376266240000.0;
            v[i * n + i] += 64764752532480000.0;
        }
        matmul_beta(n, pw[3], w, 1.0, v);     /* V = A6 (b12 A6 + b10 A4 + b8 A2) + ... */
        matmul_beta(n, pw[3], inner, 1.0, t); /* A6 (A6 + b11 A4 + b9 A2) + b7 A6 + ... */
    }
    if (m == 13) {
        /* SciPy adds the product to A^6 (BLAS beta = 1 on the buffer that holds it): a
           relative perturbation of U by ~1e-13, kept here for bit-for-bit agreement */
        memcpy(u, pw[3], sizeof(double) * (size_t)n2);
        matmul_beta(n, pw[0], t, 1.0, u);
    } else if (m != 3) {
        matmul(n, pw[0], t, u); /* U = A (...) */
    }

    /* (V - U) X = U, factorised as a column-major array: the transpose of V - U */
    for (i = 0; i < n2; i++) v[i] = v[i] - u[i];
    if (lu_factor(n, v, ipiv) != 0) return -2;
    for (j = 0; j < n; j++) {
        for (i = 0; i < n; i++) col[i] = u[i * n + j];
        lu_solve_transposed(n, v, ipiv, col);
        for (i = 0; i < n; i++) e[i * n + j] = 2.0 * col[i];
    }
    for (i = 0; i < n; i++) e[i * n + i] += 1.0;

    if (s > 0 && (upper || lower)) {
        /* triangular: the diagonal and the first off-diagonal recomputed exactly at every
           squaring (Al-Mohy & Higham 2009, Code Fragment 2.1) */
        triangular_band(n, a, pow(2.0, -s), lower, e);
        for (i = s - 1; i >= 0; i--) {
            matmul(n, e, e, t);
            memcpy(e, t, sizeof(double) * (size_t)n2);
            triangular_band(n, a, pow(2.0, -i), lower, e);
        }
    } else {
        for (; s > 0; s--) {
            matmul(n, e, e, t);
            memcpy(e, t, sizeof(double) * (size_t)n2);
        }
    }
    if (upper || lower) { /* exact zeros outside the triangle */
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++)
                if ((upper && i > j) || (lower && i < j)) e[i * n + j] = 0.0;
    }
    for (i = 0; i < n2; i++)
        if (!isfinite(e[i])) return -2;
    return 0;
}

int linalg_zoh(int n, const double *a, const double *b, double h, double *ad, double *bd) {
    double em[NMAX * NMAX], ms[NMAX * NMAX];
    const int k = n + 1;
    int i, j, status;
    if (n < 1 || k > NMAX) return -1;
    for (i = 0; i < k * k; i++) em[i] = 0.0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) em[i * k + j] = h * a[i * n + j];
        em[i * k + n] = h * b[i];
    }
    status = linalg_expm(k, em, ms);
    if (status != 0) return status;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) ad[i * n + j] = ms[i * k + j];
        bd[i] = ms[i * k + n];
    }
    return 0;
}

int linalg_cholesky_solve(int n, double *a, double *b) {
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = a[j * n + j];
        for (k = 0; k < j; k++) d -= a[j * n + k] * a[j * n + k];
        if (!(d > 0.0)) return j + 1;
        d = sqrt(d);
        a[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double v = a[i * n + j];
            for (k = 0; k < j; k++) v -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = v / d;
        }
    }
    /* forward L y = b, then back L^T x = y */
    for (i = 0; i < n; i++) {
        double v = b[i];
        for (k = 0; k < i; k++) v -= a[i * n + k] * b[k];
        b[i] = v / a[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        double v = b[i];
        for (k = i + 1; k < n; k++) v -= a[k * n + i] * b[k];
        b[i] = v / a[i * n + i];
    }
    return 0;
}
