"""Condensing of the RTI's multiple-shooting QP, compiled: no Python loop over the nodes.

The linearization dx_{k+1} = A_k dx_k + B_k dw_k + c_k + P_k dp (4.41b-d) is condensed in
the inputs, dX = G dW + E dx_0 + S + S_p dp (rows of node k+1: [G | E | S | S_p] =
A_k [rows of node k] + [B_k e_k | 0 | c_k | P_k]), and the Gauss-Newton QP of (4.41a) is
formed from the residual Jacobians Jr (4.41e):
H = 2 period (JG^T JG + R), b = b_0 + b_E dx_0 + b_P dp. The structure is used: node k's
rows of G have nonzero columns only for w_0..w_k, so G costs O(N^2) and H O(N^3 / 6).

``Condenser`` runs three small C functions (compiled once by ocp/codegen.py, called
through ctypes on preallocated buffers): ``prepare`` (the matrices above), ``feedback``
(b, and the bounds of the QP in DAQP's order: inputs first, then the states, (4.41f, g))
and ``finish`` (the new plan and its Gauss-Newton cost). Without a C compiler the same
formulas run in numpy (``NumpyCondenser``, also the tests' reference). On long states (the
seven-joint arm's) the dense products (the forward rows A_k [rows], the backward recursion's
A^T V A and H's rows) run in register tiles where the CPU has AVX, each entry summed in the
plain loops' order, so the numbers are theirs to the bit (the sparse Jr and B products keep
the loops that skip their zeros: faster).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mpfc_drake.ocp.codegen import load_vectorized_library

#: Bounds beyond this magnitude are infinite for the QP solver (DAQP's DAQP_INF).
QP_INF = 1e30
#: States at least this long (the seven-joint arm's 16 and 18) sum H and b by the backward
#: recursion (mpfc_condense_backward); shorter ones (the planar arm's 6 and 8) row by row,
#: their closed loops unchanged to the bit.
BACKWARD_MIN_STATE = 16

#: The AVX vector types of the hand-written register tiles (the condensing here, DAQP's
#: factorization in daqp_factor.py): one definition, guarded, for the sources compiled
#: alone or together (solvers/preparation.py).
VECTOR_TYPES_C = r"""
#include <string.h>
#ifdef __AVX__
#ifndef MPFC_VECTOR_TYPES
#define MPFC_VECTOR_TYPES
typedef double mpfc_v4 __attribute__((vector_size(32)));
static inline mpfc_v4 mpfc_ld4(const double *p) { mpfc_v4 v; memcpy(&v, p, sizeof v); return v; }
static inline void mpfc_st4(double *p, mpfc_v4 v) { memcpy(p, &v, sizeof v); }
typedef double mpfc_v8 __attribute__((vector_size(64)));
static inline mpfc_v8 mpfc_ld8(const double *p) { mpfc_v8 v; memcpy(&v, p, sizeof v); return v; }
static inline void mpfc_st8(double *p, mpfc_v8 v) { memcpy(p, &v, sizeof v); }
#endif
#endif
"""

#: The C source of the three steps (and of the fused feedback), compiled once.
CONDENSING_C = VECTOR_TYPES_C + r"""
#include <string.h>
#include <time.h>

#ifdef __AVX__
/* The rows i0 .. i0 + nb of C += a B over the columns j0 .. in tiles of 2 W columns, two
   vectors VT (load LD, store ST) a row; the same one product and one sum at a time. */
#define MPFC_GEMM_ROWS(VT, LD, W, COUNT)                                             \
    for (int l = 0; l < inner; ++l) {                                                \
        const double *bl = B + l * ldb + j0;                                         \
        const VT x0 = LD(bl), x1 = LD(bl + (W));                                     \
        for (int q = 0; q < (COUNT); ++q) {                                          \
            const double s = ai[q * ars + l * acs];                                  \
            c0[q] += s * x0;                                                         \
            c1[q] += s * x1;                                                         \
        }                                                                            \
    }
#define MPFC_GEMM_TILES(VT, LD, ST, W)                                               \
    for (; j0 + 2 * (W) <= cols; j0 += 2 * (W)) {                                    \
        VT c0[4], c1[4];                                                             \
        for (int q = 0; q < nb; ++q) {                                               \
            c0[q] = LD(ci + q * ldc + j0);                                           \
            c1[q] = LD(ci + q * ldc + j0 + (W));                                     \
        }                                                                            \
        if (nb == 4) {  /* four rows: a constant trip count the compiler unrolls */  \
            MPFC_GEMM_ROWS(VT, LD, W, 4)                                             \
        } else {                                                                     \
            MPFC_GEMM_ROWS(VT, LD, W, nb)                                            \
        }                                                                            \
        for (int q = 0; q < nb; ++q) {                                               \
            ST(ci + q * ldc + j0, c0[q]);                                            \
            ST(ci + q * ldc + j0 + (W), c1[q]);                                      \
        }                                                                            \
    }
/* C[i][j] += sum_l a(i, l) B[l][j] (i < rows, j < cols), a(i, l) = a[i ars + l acs], each
   entry summed over l ascending, one product and one sum at a time: the plain loops' numbers
   (their skipped zero products add nothing to sums that start at +0), in register tiles of
   four rows by sixteen (then eight, four, one) columns. */
static void mpfc_gemm_acc(int rows, int cols, int inner, const double *a, int ars, int acs,
                          const double *B, int ldb, double *C, int ldc)
{
    for (int i0 = 0; i0 < rows; i0 += 4) {
        const int nb = rows - i0 < 4 ? rows - i0 : 4;
        const double *ai = a + i0 * ars;
        double *ci = C + i0 * ldc;
        int j0 = 0;
        MPFC_GEMM_TILES(mpfc_v8, mpfc_ld8, mpfc_st8, 8)  /* sixteen columns a tile */
        MPFC_GEMM_TILES(mpfc_v4, mpfc_ld4, mpfc_st4, 4)     /* then eight */
        for (; j0 + 4 <= cols; j0 += 4) {
            mpfc_v4 c0[4];
            for (int q = 0; q < nb; ++q) c0[q] = mpfc_ld4(ci + q * ldc + j0);
            for (int l = 0; l < inner; ++l) {
                const mpfc_v4 x0 = mpfc_ld4(B + l * ldb + j0);
                for (int q = 0; q < nb; ++q) c0[q] += ai[q * ars + l * acs] * x0;
            }
            for (int q = 0; q < nb; ++q) mpfc_st4(ci + q * ldc + j0, c0[q]);
        }
        for (; j0 < cols; ++j0) {
            double c[4];
            for (int q = 0; q < nb; ++q) c[q] = ci[q * ldc + j0];
            for (int l = 0; l < inner; ++l) {
                const double x = B[l * ldb + j0];
                for (int q = 0; q < nb; ++q) c[q] += ai[q * ars + l * acs] * x;
            }
            for (int q = 0; q < nb; ++q) ci[q * ldc + j0] = c[q];
        }
    }
}
#endif

/* The Gauss-Newton sums of the condensed QP by a backward recursion over the nodes, from M
   and JM (mpfc_condense's): with V_k = Q_k + A_{k+1}^T V_{k+1} A_{k+1} (Q_k = Jr_k^T Jr_k,
   V_{N-1} = Q_{N-1}) the residuals' curvature from node k+1 on, seen from x_{k+1},
   H_kj = B_k^T V_k G_kj (j <= k), bE_k = B_k^T V_k E_k, and with the vectors
   g_k = Jr_k^T r0_k + A_{k+1}^T g_{k+1} and matrices y_k = Jr_k^T JM_k[S_p] + A_{k+1}^T y_{k+1},
   b0_k = B_k^T g_k, bP_k = B_k^T y_k (before the factor 2 period and R, which the caller
   adds). O(N nx^3 + N^2 nu^2 nx) instead of the rows' O(N^3 nu^2 nr): for the seven-joint
   arm. H's diagonal blocks are symmetrized, its lower triangle is written. */
static void mpfc_condense_backward(int N, int nx, int nu, int np, int nr,
                                   const double *A, const double *B, const double *Jr,
                                   const double *M, const double *JM, double *H, double *b0,
                                   double *bE, double *bP, const double *r0)
{
    const int n = N * nu, ncol = n + nx + 1 + np, nb = nu + np;
    const int cE = n, cP = n + nx + 1;
    double V[nx * nx], T[nx * nx], Vn[nx * nx], g[nx], gn[nx], y[nx * np], yn[nx * np];
    double U[nu * nx];
    for (int k = N - 1; k >= 0; --k) {
        const double *J = Jr + k * nr * nx, *JMk = JM + k * nr * ncol, *Bk = B + k * nx * nb;
        const double *Mk = M + k * nx * ncol;
        /* V = Q_k (Jr's zeros skipped), g = Jr_k^T r0_k, y = Jr_k^T JM_k[S_p] */
        memset(V, 0, sizeof(double) * nx * nx);
        memset(g, 0, sizeof(double) * nx);
        memset(y, 0, sizeof(double) * nx * np);
        for (int a = 0; a < nr; ++a) {
            const double *Ja = J + a * nx, *jp = JMk + a * ncol + cP;
            const double ra = r0[k * nr + a];
            for (int l = 0; l < nx; ++l) {
                const double v = Ja[l];
                if (v == 0.0) continue;
                double *Vl = V + l * nx, *yl = y + l * np;
                for (int j = 0; j < nx; ++j) Vl[j] += v * Ja[j];
                for (int q = 0; q < np; ++q) yl[q] += v * jp[q];
                g[l] += v * ra;
            }
        }
        if (k < N - 1) {  /* + A_{k+1}^T (Vn, gn, yn), A's zeros skipped */
            const double *A1 = A + (k + 1) * nx * nx;
#ifdef __AVX__
            memset(T, 0, sizeof(double) * nx * nx);
            mpfc_gemm_acc(nx, nx, nx, Vn, nx, 1, A1, nx, T, nx);       /* T = Vn A_{k+1} */
            mpfc_gemm_acc(nx, nx, nx, A1, 1, nx, T, nx, V, nx);        /* V += A^T T */
            mpfc_gemm_acc(nx, np, nx, A1, 1, nx, yn, np, y, np);       /* y += A^T yn */
            mpfc_gemm_acc(nx, 1, nx, A1, 1, nx, gn, 1, g, 1);          /* g += A^T gn */
#else
            for (int l = 0; l < nx; ++l) {  /* T = Vn A_{k+1} */
                double *Tl = T + l * nx;
                for (int j = 0; j < nx; ++j) Tl[j] = 0.0;
                for (int m = 0; m < nx; ++m) {
                    const double v = Vn[l * nx + m];
                    if (v == 0.0) continue;
                    const double *Am = A1 + m * nx;
                    for (int j = 0; j < nx; ++j) Tl[j] += v * Am[j];
                }
            }
            for (int l = 0; l < nx; ++l) {  /* V += A^T T, g += A^T gn, y += A^T yn */
                const double *Al = A1 + l * nx, *Tl = T + l * nx, *ynl = yn + l * np;
                for (int i = 0; i < nx; ++i) {
                    const double a = Al[i];
                    if (a == 0.0) continue;
                    double *Vi = V + i * nx, *yi = y + i * np;
                    for (int j = 0; j < nx; ++j) Vi[j] += a * Tl[j];
                    for (int q = 0; q < np; ++q) yi[q] += a * ynl[q];
                    g[i] += a * gn[l];
                }
            }
#endif
        }
        /* U = B_k^T V (the inputs' columns of B_k), b0_k, bP_k */
        for (int a = 0; a < nu; ++a) {
            double *Ua = U + a * nx, *bPa = bP + (k * nu + a) * np;
            for (int j = 0; j < nx; ++j) Ua[j] = 0.0;
            for (int q = 0; q < np; ++q) bPa[q] = 0.0;
            double s = 0.0;
            for (int l = 0; l < nx; ++l) {
                const double b = Bk[l * nb + a];
                if (b == 0.0) continue;
                const double *Vl = V + l * nx, *yl = y + l * np;
                for (int j = 0; j < nx; ++j) Ua[j] += b * Vl[j];
                for (int q = 0; q < np; ++q) bPa[q] += b * yl[q];
                s += b * g[l];
            }
            b0[k * nu + a] = s;
        }
        /* H's rows of w_k, columns w_0..w_k: U G_k; bE_k = U E_k */
        const int g_end = (k + 1) * nu;
#ifdef __AVX__
        for (int a = 0; a < nu; ++a) {
            memset(H + (k * nu + a) * n, 0, sizeof(double) * g_end);
            memset(bE + (k * nu + a) * nx, 0, sizeof(double) * nx);
        }
        mpfc_gemm_acc(nu, g_end, nx, U, nx, 1, Mk, ncol, H + k * nu * n, n);
        mpfc_gemm_acc(nu, nx, nx, U, nx, 1, Mk + cE, ncol, bE + k * nu * nx, nx);
#else
        for (int a = 0; a < nu; ++a) {
            double *Hr = H + (k * nu + a) * n, *bEa = bE + (k * nu + a) * nx;
            const double *Ua = U + a * nx;
            for (int j = 0; j < g_end; ++j) Hr[j] = 0.0;
            for (int e = 0; e < nx; ++e) bEa[e] = 0.0;
            for (int l = 0; l < nx; ++l) {
                const double u = Ua[l];
                if (u == 0.0) continue;
                const double *Ml = Mk + l * ncol;
                for (int j = 0; j < g_end; ++j) Hr[j] += u * Ml[j];
                for (int e = 0; e < nx; ++e) bEa[e] += u * Ml[cE + e];
            }
        }
#endif
        for (int a = 0; a < nu; ++a)  /* the diagonal block B_k^T V B_k, symmetric */
            for (int b = 0; b < a; ++b) {
                double *lo = H + (k * nu + a) * n + k * nu + b;
                double *up = H + (k * nu + b) * n + k * nu + a;
                const double mean = 0.5 * (*lo + *up);
                *lo = mean;
                *up = mean;
            }
        memcpy(Vn, V, sizeof(double) * nx * nx);
        memcpy(gn, g, sizeof(double) * nx);
        memcpy(yn, y, sizeof(double) * nx * np);
    }
}

/* Row-major arrays. M: (N nx, ncol) = [G | E | S | S_p], ncol = n + nx + 1 + np.
   backward: the sums of H and b by mpfc_condense_backward, else row by row. */
void mpfc_condense(int N, int nx, int nu, int np, int nr,
                   const double *A, const double *B, const double *c,
                   const double *Jr, const double *r, const double *Jp,
                   const double *Rw, const double *dWref, const double *WrefP, double two_dt,
                   double *M, double *JM, double *H, double *b0, double *bE, double *bP,
                   double *r0, double *coupled, int backward)
{
    const int n = N * nu, ncol = n + nx + 1 + np, nb = nu + np;
    const int cE = n, cS = n + nx, cP = n + nx + 1;
    memset(M, 0, sizeof(double) * N * nx * ncol);
    memset(JM, 0, sizeof(double) * N * nr * ncol);
    memset(H, 0, sizeof(double) * n * n);
    memset(bE, 0, sizeof(double) * n * nx);
    memset(bP, 0, sizeof(double) * n * np);
    for (int k = 0; k < N; ++k) {
        const double *Ak = A + k * nx * nx, *Bk = B + k * nx * nb;
        double *Mk = M + k * nx * ncol;
        const int g_prev = k * nu, g_end = (k + 1) * nu;
        if (k == 0) {
            for (int i = 0; i < nx; ++i)
                for (int j = 0; j < nx; ++j) Mk[i * ncol + cE + j] = Ak[i * nx + j];
        } else {
            const double *Mp = Mk - nx * ncol;
#ifdef __AVX__
            if (backward) {  /* long states: in tiles (the short ones' loops are faster) */
                mpfc_gemm_acc(nx, g_prev, nx, Ak, nx, 1, Mp, ncol, Mk, ncol);
                mpfc_gemm_acc(nx, ncol - cE, nx, Ak, nx, 1, Mp + cE, ncol, Mk + cE, ncol);
            } else
#endif
            for (int i = 0; i < nx; ++i) {
                double *row = Mk + i * ncol;
                for (int l = 0; l < nx; ++l) {
                    const double a = Ak[i * nx + l];
                    const double *prow = Mp + l * ncol;
                    if (a == 0.0) continue;
                    for (int j = 0; j < g_prev; ++j) row[j] += a * prow[j];
                    for (int j = cE; j < ncol; ++j) row[j] += a * prow[j];
                }
            }
        }
        for (int i = 0; i < nx; ++i) {
            double *row = Mk + i * ncol;
            for (int j = 0; j < nu; ++j) row[g_prev + j] += Bk[i * nb + j];
            row[cS] += c[k * nx + i];
            for (int j = 0; j < np; ++j) row[cP + j] += Bk[i * nb + nu + j];
            double any = 0.0;
            for (int j = 0; j < g_end; ++j) if (row[j] != 0.0) { any = 1.0; break; }
            coupled[k * nx + i] = any;
        }
        /* the residual rows of node k + 1: Jr_k [rows] (+ dr/dp) */
        for (int a = 0; a < nr; ++a) {
            double *jrow = JM + (k * nr + a) * ncol;
            for (int l = 0; l < nx; ++l) {
                const double v = Jr[(k * nr + a) * nx + l];
                const double *mrow = Mk + l * ncol;
                if (v == 0.0) continue;
                for (int j = 0; j < g_end; ++j) jrow[j] += v * mrow[j];
                for (int j = cE; j < ncol; ++j) jrow[j] += v * mrow[j];
            }
            for (int j = 0; j < np; ++j) jrow[cP + j] += Jp[a * np + j];
            r0[k * nr + a] = r[k * nr + a] + jrow[cS];
            if (backward) continue;  /* H and b's sums: mpfc_condense_backward below */
            /* H += JG_row^T JG_row (lower triangle), b's sums */
            for (int i = 0; i < g_end; ++i) {
                const double v = jrow[i];
                if (v == 0.0) continue;
                double *Hi = H + i * n;
                for (int j = 0; j <= i; ++j) Hi[j] += v * jrow[j];
                for (int e = 0; e < nx; ++e) bE[i * nx + e] += v * jrow[cE + e];
                for (int q = 0; q < np; ++q) bP[i * np + q] += v * jrow[cP + q];
            }
        }
    }
    if (backward)
        mpfc_condense_backward(N, nx, nu, np, nr, A, B, Jr, M, JM, H, b0, bE, bP, r0);
    for (int i = 0; i < n; ++i) {
        double s = 0.0;
        if (backward) s = b0[i];
        else
            for (int rho = 0; rho < N * nr; ++rho) s += JM[rho * ncol + i] * r0[rho];
        b0[i] = two_dt * (s + Rw[i] * dWref[i]);
        H[i * n + i] += Rw[i];
        for (int j = 0; j <= i; ++j) {
            H[i * n + j] *= two_dt;
            H[j * n + i] = H[i * n + j];
        }
        for (int e = 0; e < nx; ++e) bE[i * nx + e] *= two_dt;
        for (int q = 0; q < np; ++q)
            bP[i * np + q] = two_dt * (bP[i * np + q] - Rw[i] * WrefP[i * np + q]);
    }
}

static double clampinf(double v, double big)
{
    return v > big ? big : (v < -big ? -big : v);
}

/* s[i] += sum_{j < len} A[i lda + j] v[j] (i < rows), j ascending for each row: eight rows'
   sums at a time (independent chains, the same numbers as one row after another). */
static void mpfc_rows_dot(int rows, const double *A, int lda, const double *v, int len,
                          double *s)
{
    int i = 0;
    for (; i + 8 <= rows; i += 8) {
        const double *a = A + i * lda;
        double t0 = s[i], t1 = s[i + 1], t2 = s[i + 2], t3 = s[i + 3];
        double t4 = s[i + 4], t5 = s[i + 5], t6 = s[i + 6], t7 = s[i + 7];
        for (int j = 0; j < len; ++j) {
            const double x = v[j];
            t0 += a[j] * x;
            t1 += a[lda + j] * x;
            t2 += a[2 * lda + j] * x;
            t3 += a[3 * lda + j] * x;
            t4 += a[4 * lda + j] * x;
            t5 += a[5 * lda + j] * x;
            t6 += a[6 * lda + j] * x;
            t7 += a[7 * lda + j] * x;
        }
        s[i] = t0; s[i + 1] = t1; s[i + 2] = t2; s[i + 3] = t3;
        s[i + 4] = t4; s[i + 5] = t5; s[i + 6] = t6; s[i + 7] = t7;
    }
    for (; i < rows; ++i) {
        const double *a = A + i * lda;
        double t = s[i];
        for (int j = 0; j < len; ++j) t += a[j] * v[j];
        s[i] = t;
    }
}

/* b = b0 + bE dx0 + bP dp; affine = E dx0 + S + S_p dp; the bounds in DAQP's order. */
void mpfc_feedback(int N, int nx, int nu, int np, const double *M, const double *b0,
                   const double *bE, const double *bP, const double *dx0, const double *dp,
                   const double *Xs, const double *Wf, const double *xlo, const double *xhi,
                   const double *wlo, const double *whi, double big,
                   double *b, double *affine, double *lo, double *hi)
{
    const int n = N * nu, ncol = n + nx + 1 + np, cE = n, cS = n + nx, cP = n + nx + 1;
    memcpy(b, b0, sizeof(double) * n);
    mpfc_rows_dot(n, bE, nx, dx0, nx, b);
    mpfc_rows_dot(n, bP, np, dp, np, b);
    for (int i = 0; i < n; ++i) {
        lo[i] = clampinf(wlo[i] - Wf[i], big);
        hi[i] = clampinf(whi[i] - Wf[i], big);
    }
    for (int i = 0; i < N * nx; ++i) affine[i] = M[i * ncol + cS];
    mpfc_rows_dot(N * nx, M + cE, ncol, dx0, nx, affine);
    mpfc_rows_dot(N * nx, M + cP, ncol, dp, np, affine);
    for (int i = 0; i < N * nx; ++i) {
        const double s = affine[i];
        lo[n + i] = clampinf(xlo[i] - Xs[i] - s, big);
        hi[n + i] = clampinf(xhi[i] - Xs[i] - s, big);
    }
}

/* The new plan X = (x0, X[1:] + G dw + affine), W = W + dw, and its Gauss-Newton cost. */
double mpfc_finish(int N, int nx, int nu, int np, int nr, const double *M, const double *JM,
                   const double *r0, const double *dw, const double *dx0, const double *dp,
                   const double *p, const double *affine, const double *x0, const double *Xs,
                   const double *Wf, const double *Rw, const double *WrefP, double period,
                   double *Xnew, double *Wnew)
{
    const int n = N * nu, ncol = n + nx + 1 + np, cE = n, cP = n + nx + 1;
    double cost = 0.0;
    for (int e = 0; e < nx; ++e) Xnew[e] = x0[e];
    double *GdW = Xnew + nx;  /* G dw, then the plan's nodes 1..N */
    memset(GdW, 0, sizeof(double) * N * nx);
    mpfc_rows_dot(N * nx, M, ncol, dw, n, GdW);
    for (int i = 0; i < N * nx; ++i) GdW[i] = Xs[i] + (GdW[i] + affine[i]);
    double res[N * nr];  /* the residuals after the step */
    memcpy(res, r0, sizeof(double) * N * nr);
    mpfc_rows_dot(N * nr, JM, ncol, dw, n, res);
    mpfc_rows_dot(N * nr, JM + cE, ncol, dx0, nx, res);
    mpfc_rows_dot(N * nr, JM + cP, ncol, dp, np, res);
    for (int rho = 0; rho < N * nr; ++rho) cost += res[rho] * res[rho];
    for (int i = 0; i < n; ++i) {
        double wref = 0.0;
        Wnew[i] = Wf[i] + dw[i];
        for (int q = 0; q < np; ++q) wref += WrefP[i * np + q] * p[q];
        cost += Rw[i] * (Wnew[i] - wref) * (Wnew[i] - wref);
    }
    return period * cost;
}

/* DAQPResult of daqp 0.11.0 (solvers/daqp_c.py) and the two DAQP functions called here. */
typedef struct { double *x, *lam; double fval, soft_slack; int exitflag, iter, nodes;
                 double solve_time, setup_time; } mpfc_daqp_result;
typedef int (*mpfc_daqp_update)(int mask, void *work, void *qp);
typedef void (*mpfc_daqp_solve)(mpfc_daqp_result *res, void *work);

/* The feedback phase in one call: dx0 = x0 - X0, dp = p - p_prep, mpfc_feedback (b, lo, hi
   into the buffers DAQP's problem reads), DAQP's update of its linear terms and working set
   (mask v | d | sense, as the wrapper's update(f, bupper, blower, sense)) and its solve,
   whose x is dw; on exit flag 1 mpfc_finish. Returns DAQP's exit flag; cost = (the plan's
   Gauss-Newton cost, the wall time of DAQP's update and solve [s]). */
int mpfc_feedback_solve(int N, int nx, int nu, int np, int nr, const double *M,
                        const double *JM, const double *r0, const double *b0,
                        const double *bE, const double *bP, const double *x0,
                        const double *X0, const double *p, const double *pprep, double *dx0,
                        double *dp, const double *Xs, const double *Wf, const double *xlo,
                        const double *xhi, const double *wlo, const double *whi, double big,
                        double *b, double *affine, double *lo, double *hi, const double *Rw,
                        const double *WrefP, double period, double *Xnew, double *Wnew,
                        mpfc_daqp_update update, mpfc_daqp_solve solve, void *work, void *qp,
                        mpfc_daqp_result *res, double *cost)
{
    struct timespec t0, t1;
    for (int e = 0; e < nx; ++e) dx0[e] = x0[e] - X0[e];
    for (int q = 0; q < np; ++q) dp[q] = p[q] - pprep[q];
    mpfc_feedback(N, nx, nu, np, M, b0, bE, bP, dx0, dp, Xs, Wf, xlo, xhi, wlo, whi, big,
                  b, affine, lo, hi);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    update(4 | 8 | 16, work, qp);
    solve(res, work);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    cost[1] = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    if (res->exitflag == 1)
        cost[0] = mpfc_finish(N, nx, nu, np, nr, M, JM, r0, res->x, dx0, dp, p, affine, x0,
                              Xs, Wf, Rw, WrefP, period, Xnew, Wnew);
    return res->exitflag;
}

/* mpfc_feedback_solve with its arguments packed (one ctypes argument each: a call with
   forty converts them one by one, ~0.2 us each): dims = (N, nx, nu, np, nr),
   scalars = (big, period), a = the pointers in the order of the signature. */
int mpfc_feedback_solve_packed(const int *dims, const double *scalars, void **a)
{
    return mpfc_feedback_solve(dims[0], dims[1], dims[2], dims[3], dims[4], a[0], a[1], a[2],
                               a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12],
                               a[13], a[14], a[15], a[16], a[17], scalars[0], a[18], a[19],
                               a[20], a[21], a[22], a[23], scalars[1], a[24], a[25],
                               (mpfc_daqp_update)a[26], (mpfc_daqp_solve)a[27], a[28], a[29],
                               a[30], a[31]);
}
"""


class NumpyCondenser:
    """The condensing, feedback and finish in numpy (the reference; no C compiler; long
    horizons, where BLAS beats the plain loops)."""

    compiled = False

    def __init__(self, N: int, nx: int, nu: int, n_param: int, n_res: int, R: np.ndarray,
                 Wref_p: np.ndarray, Jp: np.ndarray, period_s: float):
        self.N, self.nx, self.nu, self.np, self.nr = N, nx, nu, n_param, n_res
        self.n = N * nu
        self.ncol = self.n + nx + 1 + n_param
        self.R, self.Wref_p, self.Jp, self.period_s = R, Wref_p, Jp, period_s
        #: H and b summed by the backward recursion (compiled only; BACKWARD_MIN_STATE)
        self.backward = nx >= BACKWARD_MIN_STATE

    def prepare(self, A, B, c, Jr, r, dW_ref) -> dict:
        """The condensed QP's matrices from the linearization: M = [G|E|S|S_p], JM, H,
        b_0, b_E, b_P, r_0, and the state rows that depend on dW (``coupled``)."""
        N, nx, nu, n, ncol = self.N, self.nx, self.nu, self.n, self.ncol
        M = np.zeros((N, nx, ncol))
        rows = np.zeros((nx, ncol))
        rows[:, n:n + nx] = np.eye(nx)
        for k in range(N):
            rows = A[k] @ rows
            rows[:, k * nu:(k + 1) * nu] += B[k, :, :nu]
            rows[:, n + nx] += c[k]
            rows[:, n + nx + 1:] += B[k, :, nu:]
            M[k] = rows
        JM = (Jr @ M).reshape(N * self.nr, ncol)  # Gauss-Newton, nodes 1..N
        JM[:, n + nx + 1:] += np.tile(self.Jp, (N, 1))  # (3.31): dr/dp of the force row
        JG = JM[:, :n]
        two_dt = 2.0 * self.period_s
        Mf = M.reshape(N * nx, ncol)
        r0 = r.ravel() + JM[:, n + nx]
        return {"M": Mf, "JM": JM, "H": two_dt * (JG.T @ JG + np.diag(self.R)),
                "b0": two_dt * (JG.T @ r0 + self.R * dW_ref),
                "bE": two_dt * JG.T @ JM[:, n:n + nx],
                "bP": two_dt * (JG.T @ JM[:, n + nx + 1:] - self.R[:, None] * self.Wref_p),
                "r0": r0, "coupled": np.any(Mf[:, :n] != 0.0, axis=1)}

    def feedback(self, prep, dx0, dp, Xs, Wf, x_lo, x_hi, w_lo, w_hi):
        """(b, affine, lo, hi): the QP's gradient and bounds, inputs first (DAQP's order)."""
        n, nx, M = self.n, self.nx, prep["M"]
        b = prep["b0"] + prep["bE"] @ dx0 + prep["bP"] @ dp
        affine = M[:, n + nx] + M[:, n:n + nx] @ dx0 + M[:, n + nx + 1:] @ dp
        lo = np.clip(np.concatenate([w_lo - Wf, x_lo - Xs - affine]), -QP_INF, QP_INF)
        hi = np.clip(np.concatenate([w_hi - Wf, x_hi - Xs - affine]), -QP_INF, QP_INF)
        return b, affine, lo, hi

    def finish(self, prep, dw, dx0, dp, p, affine, x0, Xs, Wf):
        """(X_new (N+1, nx), W_new (N, nu), cost): the plan after the step, its GN cost."""
        n, nx, M, JM = self.n, self.nx, prep["M"], prep["JM"]
        X_new = np.concatenate([x0, Xs + (M[:, :n] @ dw + affine)]).reshape(-1, nx)
        W_new = Wf + dw
        res = prep["r0"] + JM[:, :n] @ dw + JM[:, n:n + nx] @ dx0 + JM[:, n + nx + 1:] @ dp
        dW_ref = W_new - self.Wref_p @ p
        cost = self.period_s * (float(res @ res) + float(self.R @ dW_ref ** 2))
        return X_new, W_new.reshape(self.N, self.nu), cost


class Condenser(NumpyCondenser):
    """The same three steps in compiled C on preallocated buffers (``compiled`` False: the
    numpy ones)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        N, nx, nu, n, ncol = self.N, self.nx, self.nu, self.n, self.ncol
        lib = load_vectorized_library("mpfc_condense", CONDENSING_C)
        self.compiled = lib is not None
        if not self.compiled:
            return
        self._buf = {name: np.zeros(shape) for name, shape in (
            ("M", (N * nx, ncol)), ("JM", (N * self.nr, ncol)), ("H", (n, n)), ("b0", n),
            ("bE", (n, nx)), ("bP", (n, self.np)), ("r0", N * self.nr),
            ("coupled", N * nx), ("b", n), ("affine", N * nx), ("lo", n + N * nx),
            ("hi", n + N * nx), ("X", (N + 1, nx)), ("W", (N, nu)))}
        # Inputs are copied into fixed buffers: every call passes the same pointers.
        for name, shape in (("A", (N, nx, nx)), ("B", (N, nx, nu + self.np)), ("c", (N, nx)),
                            ("Jr", (N, self.nr, nx)), ("r", (N, self.nr)), ("dW_ref", n),
                            ("dx0", nx), ("dp", self.np), ("p", self.np), ("x0", nx),
                            ("Wf", n), ("dw", n), ("Jp", (self.nr, self.np)),
                            ("R", n), ("Wref_p", (n, self.np)), ("x_lo", N * nx),
                            ("x_hi", N * nx), ("w_lo", n), ("w_hi", n),
                            ("p_prep", self.np), ("cost", 2), ("Xplan", (N + 1, nx))):
            self._buf[name] = np.zeros(shape)
        b = self._buf
        # The prepared plan's X in one buffer: X0 its node 0, Xs its nodes 1..N (views).
        b["X0"], b["Xs"] = b["Xplan"][0], b["Xplan"][1:].reshape(-1)
        b["Jp"][...], b["R"][...], b["Wref_p"][...] = self.Jp, self.R, self.Wref_p
        ptr = {key: ctypes.c_void_p(a.ctypes.data) for key, a in b.items()}
        dims = [ctypes.c_int(v) for v in (N, nx, nu, self.np, self.nr)]
        dbl = ctypes.c_double

        def args(*items):
            return tuple(ptr[i] if isinstance(i, str) else i for i in items)

        self._condense = (lib.mpfc_condense, args(
            *dims, "A", "B", "c", "Jr", "r", "Jp", "R", "dW_ref", "Wref_p",
            dbl(2.0 * self.period_s), "M", "JM", "H", "b0", "bE", "bP", "r0", "coupled",
            ctypes.c_int(int(self.backward))))
        self._feedback = (lib.mpfc_feedback, args(
            *dims[:4], "M", "b0", "bE", "bP", "dx0", "dp", "Xs", "Wf", "x_lo", "x_hi", "w_lo",
            "w_hi", dbl(QP_INF), "b", "affine", "lo", "hi"))
        lib.mpfc_finish.restype = dbl
        self._finish = (lib.mpfc_finish, args(
            *dims, "M", "JM", "r0", "dw", "dx0", "dp", "p", "affine", "x0", "Xs", "Wf", "R",
            "Wref_p", dbl(self.period_s), "X", "W"))
        self._prep = {key: b[key] for key in ("M", "JM", "H", "b0", "bE", "bP", "r0")}
        self._bounds_set = False
        self._plan = (None, None)  # the Xs, Wf arrays in the buffers
        self._lib, self._ptr, self._args, self._solve = lib, ptr, args, None

    @property
    def buffers(self) -> dict[str, np.ndarray]:
        """The C code's arrays by name (inputs, the condensed QP, the plan; compiled only)."""
        return self._buf

    def qp_buffers(self) -> dict[str, np.ndarray] | None:
        """The buffers of b, lo, hi and dW (names of the QP: f, blower, bupper, x), for a DAQP
        workspace bound to them (None: not compiled)."""
        if not self.compiled:
            return None
        b = self._buf
        return {"f": b["b"], "blower": b["lo"], "bupper": b["hi"], "x": b["dw"]}

    def bind_daqp(self, workspace, x_lo, x_hi, w_lo, w_hi) -> None:
        """Run ``feedback_solve`` on this DAQP workspace (daqp_c.CWorkspace built on
        ``qp_buffers()``), with the boxes of (4.41f, g)."""
        b = self._buf
        b["x_lo"][...], b["x_hi"][...], b["w_lo"][...], b["w_hi"][...] = x_lo, x_hi, w_lo, w_hi
        self._bounds_set = True
        pointers = [self._ptr[k].value for k in (
            "M", "JM", "r0", "b0", "bE", "bP", "x0", "X0", "p", "p_prep", "dx0", "dp", "Xs",
            "Wf", "x_lo", "x_hi", "w_lo", "w_hi", "b", "affine", "lo", "hi", "R", "Wref_p",
            "X", "W")] + [h.value for h in workspace.c_handles()] + [self._ptr["cost"].value]
        self._packed = ((ctypes.c_int * 5)(self.N, self.nx, self.nu, self.np, self.nr),
                        (ctypes.c_double * 2)(QP_INF, self.period_s),
                        (ctypes.c_void_p * len(pointers))(*pointers))
        self._solve = (self._lib.mpfc_feedback_solve_packed, self._packed)

    def set_plan(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> None:
        """The plan (X, W) and parameters p of the last preparation, for feedback_solve."""
        b = self._buf
        b["X0"][...], b["Xs"][...] = X[0], X[1:].ravel()
        b["Wf"][...], b["p_prep"][...] = W.ravel(), p
        self._plan = (None, None)

    def feedback_solve(self, x0: np.ndarray, p: np.ndarray) -> int:
        """feedback, DAQP's solve from the working set it was given and finish, in one C
        call (after bind_daqp and set_plan); returns DAQP's exit flag. On 1 the new plan
        and its cost are ``plan()``; else ``last_feedback()`` holds this sample's QP."""
        b = self._buf
        b["x0"][...], b["p"][...] = x0, p
        f, args = self._solve
        return f(*args)

    def last_feedback(self) -> tuple[np.ndarray, ...]:
        """(b, affine, lo, hi, dx0, dp) of the last feedback_solve (the buffers)."""
        b = self._buf
        return b["b"], b["affine"], b["lo"], b["hi"], b["dx0"], b["dp"]

    @property
    def last_qp_s(self) -> float:
        """Wall time [s] of DAQP's update and solve in the last feedback_solve."""
        return float(self._buf["cost"][1])

    def plan(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(X_new, W_new, cost) of the last successful feedback_solve."""
        b = self._buf
        return b["X"].copy(), b["W"].copy(), float(b["cost"][0])

    def prepare(self, A, B, c, Jr, r, dW_ref) -> dict:
        if not self.compiled:
            return super().prepare(A, B, c, Jr, r, dW_ref)
        b = self._buf
        b["A"][...], b["B"][...], b["c"][...] = A, B, c
        b["Jr"][...], b["r"][...], b["dW_ref"][...] = Jr, r, dW_ref
        f, args = self._condense
        f(*args)
        prep = dict(self._prep)
        prep["coupled"] = b["coupled"] != 0.0
        return prep

    def feedback(self, prep, dx0, dp, Xs, Wf, x_lo, x_hi, w_lo, w_hi):
        """As NumpyCondenser.feedback, on the preparation's own buffers (``prep`` must be
        the last ``prepare``'s); the box bounds are copied once."""
        if not self.compiled:
            return super().feedback(prep, dx0, dp, Xs, Wf, x_lo, x_hi, w_lo, w_hi)
        b = self._buf
        if not self._bounds_set:
            b["x_lo"][...], b["x_hi"][...], b["w_lo"][...], b["w_hi"][...] = (x_lo, x_hi,
                                                                              w_lo, w_hi)
            self._bounds_set = True
        b["dx0"][...], b["dp"][...] = dx0, dp
        if Xs is not self._plan[0] or Wf is not self._plan[1]:  # once a preparation
            b["Xs"][...], b["Wf"][...] = Xs, Wf
            self._plan = (Xs, Wf)
        f, args = self._feedback
        f(*args)
        return b["b"], b["affine"], b["lo"], b["hi"]

    def finish(self, prep, dw, dx0, dp, p, affine, x0, Xs, Wf):
        """As NumpyCondenser.finish; dx0, dp, affine, Xs and Wf are the last feedback's."""
        if not self.compiled:
            return super().finish(prep, dw, dx0, dp, p, affine, x0, Xs, Wf)
        b = self._buf
        b["dw"][...], b["p"][...], b["x0"][...] = dw, p, x0
        f, args = self._finish
        cost = f(*args)
        return b["X"].copy(), b["W"].copy(), float(cost)
