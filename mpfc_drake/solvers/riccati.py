"""The RTI's QP for long horizons, not condensed: a Riccati recursion, O(N) per solve.

The Gauss-Newton QP of (4.41) in the multiple-shooting variables (dx_1..dx_N, dw_0..dw_N-1):
min sum_k 1/2 dx_k^T Q_k dx_k + q_k^T dx_k + 1/2 dw_k^T R dw_k + r_k^T dw_k with
Q_k = 2 period Jr_k^T Jr_k (4.41e), s.t. dx_{k+1} = A_k dx_k + B_k dw_k + c_k, dx_0 given
(4.41b-d), and the boxes (4.41f, g). A primal active-set method: each candidate active set
is an equality-constrained LQ problem solved by one backward Riccati pass and one forward
pass, in compiled C. An active bound is a stage constraint D dw_k + C dx_k = d of the stage
whose input moves it: an input bound of w_k (D = e_j), a state bound of x_{k+1}
(D = B_k's row, C = A_k's row, d = bound - c_k); the stage's multipliers are those of the
whole QP (dynamic programming). The set starts from the previous sample's, shifted by one
node, and changes as a primal active-set method's (release the multipliers of the wrong
sign, add the most violated bound of each stage) until the KKT test passes: the exact optimum,
as the dense path's, at O(N) cost a pass instead of the condensed QP's O(N^3).
"""

from __future__ import annotations

import ctypes

import numpy as np

from mpfc_drake.ocp.codegen import load_vectorized_library
from mpfc_drake.solvers.qp import PRIMAL_TOL

MAX_PASSES = 20  # Riccati passes (active-set changes + 1) before the dense path
#: RiccatiQp.inputs, in mpfc_riccati_pass's order
_INPUTS = ("A", "B", "c", "Q", "q", "Rd", "rg", "dx0", "lo", "hi")

_SOURCE = r"""
#include <math.h>
#include <string.h>

/* Cholesky in place of the leading m x m block of a (row stride ld); 0 if not pos. def. */
static int chol(double *a, int m, int ld)
{
    for (int j = 0; j < m; ++j) {
        double s = a[j * ld + j];
        for (int l = 0; l < j; ++l) s -= a[j * ld + l] * a[j * ld + l];
        if (!(s > 1e-300)) return 0;
        s = sqrt(s);
        a[j * ld + j] = s;
        for (int i = j + 1; i < m; ++i) {
            double t = a[i * ld + j];
            for (int l = 0; l < j; ++l) t -= a[i * ld + l] * a[j * ld + l];
            a[i * ld + j] = t / s;
        }
    }
    return 1;
}

/* Solve (L L^T) X = Bm in place, Bm m x ncol (row stride ldb). */
static void cholsolve(const double *L, int m, int ld, double *Bm, int ncol, int ldb)
{
    for (int c = 0; c < ncol; ++c) {
        for (int i = 0; i < m; ++i) {
            double t = Bm[i * ldb + c];
            for (int l = 0; l < i; ++l) t -= L[i * ld + l] * Bm[l * ldb + c];
            Bm[i * ldb + c] = t / L[i * ld + i];
        }
        for (int i = m - 1; i >= 0; --i) {
            double t = Bm[i * ldb + c];
            for (int l = i + 1; l < m; ++l) t -= L[l * ld + i] * Bm[l * ldb + c];
            Bm[i * ldb + c] = t / L[i * ld + i];
        }
    }
}

#define MX 32  /* largest nx + 1 and nu handled (the seven-joint arm: 19, 8) */

/* act: N x (nu + nx) in {-1, 0, 1}: lower / none / upper bound of w_k (first nu) and of
   x_{k+1} (next nx) active. bnd: N x (nu + nx) the bound's value (deviation variables).
   The backward pass starts at stage ``start`` from (Pall, pall)[start], the cost-to-go
   entering it that an earlier pass stored (its stages after ``start`` and their policies
   unchanged), or at stage N - 1 from node N's cost; it stores each stage's for later passes.
   Returns 0, or 1 + k for a stage k whose active rows are dependent or too many. */
int mpfc_riccati(int N, int nx, int nu, int nb, const double *A, const double *B,
                 const double *c, const double *Q, const double *q, const double *Rd,
                 const double *rg, const double *dx0, const int *act, const double *bnd,
                 double *Kall, double *kall, double *Nall, double *nall, int *mall,
                 double *dx, double *du, double *mult, int start, double *Pall,
                 double *pall)
{
    const int nr = nu + nx;
    double P[MX * MX], p[MX], PA[MX * MX], PB[MX * MX], Pc[MX];
    double Huu[MX * MX], Hux[MX * MX], hu[MX], Hxx[MX * MX], hx[MX];
    double D[MX * MX], Cm[MX * MX], d[MX], Y[MX * MX], S[MX * MX], K0[MX * MX], k0[MX];
    double T[MX * MX], L[MX * MX];
    if (nx + 1 > MX || nu > MX) return -1;
    if (start < 0) {  /* no stage changed: the stored policies stand */
    } else if (start < N - 1) {  /* the stored cost-to-go entering stage start */
        memcpy(P, Pall + start * nx * nx, sizeof(double) * nx * nx);
        memcpy(p, pall + start * nx, sizeof(double) * nx);
    } else {  /* P_N, p_N: node N's cost */
        start = N - 1;
        memcpy(P, Q + (N - 1) * nx * nx, sizeof(double) * nx * nx);
        memcpy(p, q + (N - 1) * nx, sizeof(double) * nx);
    }
    for (int k = start; k >= 0; --k) {
        const double *Ak = A + k * nx * nx, *Bk = B + k * nx * nb, *ck = c + k * nx;
        memcpy(Pall + k * nx * nx, P, sizeof(double) * nx * nx);
        memcpy(pall + k * nx, p, sizeof(double) * nx);
        /* The products row by row (a row += a scalar times a row: vectorized), each entry's
           sum in the order of l as an inner product's, so the numbers are those of the
           inner products. */
        for (int i = 0; i < nx; ++i) {
            double s = p[i];
            for (int l = 0; l < nx; ++l) s += P[i * nx + l] * ck[l];
            Pc[i] = s;
            double *pa = PA + i * nx, *pb = PB + i * nu;
            for (int j = 0; j < nx; ++j) pa[j] = 0.0;
            for (int j = 0; j < nu; ++j) pb[j] = 0.0;
            for (int l = 0; l < nx; ++l) {
                const double a = P[i * nx + l], *al = Ak + l * nx, *bl = Bk + l * nb;
                for (int j = 0; j < nx; ++j) pa[j] += a * al[j];
                for (int j = 0; j < nu; ++j) pb[j] += a * bl[j];
            }
        }
        for (int i = 0; i < nu; ++i) {
            double *huu = Huu + i * nu, *hux = Hux + i * nx;
            for (int j = 0; j < nu; ++j) huu[j] = (i == j) ? Rd[k * nu + i] : 0.0;
            for (int j = 0; j < nx; ++j) hux[j] = 0.0;
            double t = rg[k * nu + i];
            for (int l = 0; l < nx; ++l) {
                const double b = Bk[l * nb + i], *pbl = PB + l * nu, *pal = PA + l * nx;
                for (int j = 0; j < nu; ++j) huu[j] += b * pbl[j];
                for (int j = 0; j < nx; ++j) hux[j] += b * pal[j];
                t += b * Pc[l];
            }
            hu[i] = t;
        }
        for (int i = 0; i < nx; ++i) {
            double *hxx = Hxx + i * nx;
            for (int j = 0; j < nx; ++j) hxx[j] = (k > 0) ? Q[(k - 1) * nx * nx + i * nx + j] : 0.0;
            double t = (k > 0) ? q[(k - 1) * nx + i] : 0.0;
            for (int l = 0; l < nx; ++l) {
                const double a = Ak[l * nx + i], *pal = PA + l * nx;
                for (int j = 0; j < nx; ++j) hxx[j] += a * pal[j];
                t += a * Pc[l];
            }
            hx[i] = t;
        }
        /* unconstrained policy: K0 = -Huu^-1 Hux, k0 = -Huu^-1 hu */
        memcpy(L, Huu, sizeof(double) * nu * nu);
        if (!chol(L, nu, nu)) return 1 + k;
        for (int i = 0; i < nu; ++i) {
            for (int j = 0; j < nx; ++j) K0[i * (nx + 1) + j] = -Hux[i * nx + j];
            K0[i * (nx + 1) + nx] = -hu[i];
        }
        cholsolve(L, nu, nu, K0, nx + 1, nx + 1);
        /* the stage's active rows */
        int m = 0;
        const int *ak = act + k * nr;
        for (int r = 0; r < nr; ++r) {
            if (!ak[r]) continue;
            if (m == nu) return 1 + k;
            const double b = bnd[k * nr + r];
            for (int j = 0; j < nu; ++j)
                D[m * nu + j] = (r < nu) ? (j == r ? 1.0 : 0.0) : Bk[(r - nu) * nb + j];
            for (int j = 0; j < nx; ++j) Cm[m * nx + j] = (r < nu) ? 0.0 : Ak[(r - nu) * nx + j];
            d[m] = (r < nu) ? b : b - ck[r - nu];
            ++m;
        }
        mall[k] = m;
        double *Kk = Kall + k * nu * nx, *kk = kall + k * nu;
        double *Nk = Nall + k * nu * nx, *nk = nall + k * nu;
        if (m == 0) {
            for (int i = 0; i < nu; ++i) {
                for (int j = 0; j < nx; ++j) Kk[i * nx + j] = K0[i * (nx + 1) + j];
                kk[i] = K0[i * (nx + 1) + nx];
            }
        } else {
            /* Y = Huu^-1 D^T (nu x m), S = D Y (m x m) */
            for (int i = 0; i < nu; ++i)
                for (int j = 0; j < m; ++j) Y[i * nu + j] = D[j * nu + i];
            cholsolve(L, nu, nu, Y, m, nu);
            for (int i = 0; i < m; ++i)
                for (int j = 0; j < m; ++j) {
                    double t = 0.0;
                    for (int l = 0; l < nu; ++l) t += D[i * nu + l] * Y[l * nu + j];
                    S[i * nu + j] = t;
                }
            /* nu_mult = S^-1 (D [K0 k0] + [C -d]) = [Nx nk] */
            for (int i = 0; i < m; ++i) {
                for (int j = 0; j <= nx; ++j) {
                    double t = (j < nx) ? Cm[i * nx + j] : -d[i];
                    for (int l = 0; l < nu; ++l) t += D[i * nu + l] * K0[l * (nx + 1) + j];
                    T[i * (nx + 1) + j] = t;
                }
            }
            double Sc[MX * MX];
            memcpy(Sc, S, sizeof(double) * m * nu);  /* S's m rows (row stride nu) */
            if (!chol(Sc, m, nu)) return 1 + k;
            cholsolve(Sc, m, nu, T, nx + 1, nx + 1);
            for (int i = 0; i < m; ++i) {
                for (int j = 0; j < nx; ++j) Nk[i * nx + j] = T[i * (nx + 1) + j];
                nk[i] = T[i * (nx + 1) + nx];
            }
            /* u = (K0 - Y Nx) x + (k0 - Y nk) */
            for (int i = 0; i < nu; ++i) {
                for (int j = 0; j <= nx; ++j) {
                    double t = K0[i * (nx + 1) + j];
                    for (int l = 0; l < m; ++l) t -= Y[i * nu + l] * T[l * (nx + 1) + j];
                    if (j < nx) Kk[i * nx + j] = t; else kk[i] = t;
                }
            }
        }
        if (k == 0) break;
        /* P = Hxx + Hux^T K + K^T Hux + K^T Huu K, p = hx + Hux^T kk + K^T hu + K^T Huu kk */
        double HK[MX * MX], Hk[MX];
        for (int i = 0; i < nu; ++i) {
            double *hk = HK + i * nx;
            for (int j = 0; j < nx; ++j) hk[j] = 0.0;
            double t = 0.0;
            for (int l = 0; l < nu; ++l) {
                const double h = Huu[i * nu + l], *kl = Kk + l * nx;
                for (int j = 0; j < nx; ++j) hk[j] += h * kl[j];
                t += h * kk[l];
            }
            Hk[i] = t;
        }
        for (int i = 0; i < nx; ++i) {
            double *pr = P + i * nx;  /* row i up to the diagonal, then mirrored */
            for (int j = 0; j <= i; ++j) pr[j] = Hxx[i * nx + j];
            for (int l = 0; l < nu; ++l) {
                const double hli = Hux[l * nx + i], kli = Kk[l * nx + i];
                const double *hl = Hux + l * nx, *kl = Kk + l * nx, *hkl = HK + l * nx;
                for (int j = 0; j <= i; ++j) pr[j] += hli * kl[j] + kli * hl[j] + kli * hkl[j];
            }
            for (int j = 0; j < i; ++j) P[j * nx + i] = pr[j];
            double t = hx[i];
            for (int l = 0; l < nu; ++l)
                t += Hux[l * nx + i] * kk[l] + Kk[l * nx + i] * (hu[l] + Hk[l]);
            p[i] = t;
        }
    }
    /* forward */
    memcpy(dx, dx0, sizeof(double) * nx);
    for (int k = 0; k < N; ++k) {
        const double *Ak = A + k * nx * nx, *Bk = B + k * nx * nb, *ck = c + k * nx;
        const double *xk = dx + k * nx;
        const double *Kk = Kall + k * nu * nx, *kk = kall + k * nu;
        const double *Nk = Nall + k * nu * nx, *nk = nall + k * nu;
        double *uk = du + k * nu;
        for (int i = 0; i < nu; ++i) {
            double t = kk[i];
            for (int j = 0; j < nx; ++j) t += Kk[i * nx + j] * xk[j];
            uk[i] = t;
        }
        for (int r = 0; r < nr; ++r) mult[k * nr + r] = 0.0;
        int m = 0;
        for (int r = 0; r < nr; ++r) {
            if (!act[k * nr + r]) continue;
            double t = nk[m];
            for (int j = 0; j < nx; ++j) t += Nk[m * nx + j] * xk[j];
            mult[k * nr + r] = t;
            ++m;
        }
        double *xn = dx + (k + 1) * nx;
        for (int i = 0; i < nx; ++i) {
            double t = ck[i];
            for (int j = 0; j < nx; ++j) t += Ak[i * nx + j] * xk[j];
            for (int j = 0; j < nu; ++j) t += Bk[i * nb + j] * uk[j];
            xn[i] = t;
        }
    }
    return 0;
}

/* One pass of RiccatiQp.solve_inputs in one call: the active bounds' values (bnd = hi where
   act > 0, else lo), mpfc_riccati, and the test of its answer. Returns mpfc_riccati's
   1 + k for a stage k whose active rows are dependent; -1 when some multipliers have the
   wrong sign (signed multiplier < -1e-9 max(1, max |mult|): their bounds are released in
   act); -2 when some bound is violated by more than tol[0] (or a NaN); -3 for dimensions
   beyond MX; 0: the KKT point.
   Within one solve (memo[0] = 0 before its first pass) a pass redoes the backward
   recursion only from the last stage whose active rows changed since the previous pass
   (prev: that pass's act; memo[1]: the first stage it left consistent), the stages after it
   being the same numbers.
   dims = (N, nx, nu, nb); a = (A, B, c, Q, q, Rd, rg, dx0, act, lo, hi, bnd, Kall, kall,
   Nall, nall, mall, dx, du, mult, Pall, pall, prev, memo). */
int mpfc_riccati_pass(const int *dims, const double *tol, void **a)
{
    const int N = dims[0], nx = dims[1], nu = dims[2], nb = dims[3], nr = nu + nx;
    int *act = a[8], *prev = a[22], *memo = a[23];
    const double *lo = a[9], *hi = a[10];
    double *bnd = a[11], *dx = a[17], *du = a[18], *mult = a[19];
    for (int i = 0; i < N * nr; ++i) bnd[i] = act[i] > 0 ? hi[i] : lo[i];
    int start = N - 1;
    if (memo[0]) {  /* the last stage whose active rows changed, or an inconsistent one */
        start = memo[1] - 1;
        for (int k = N - 1; k > start; --k)
            if (memcmp(act + k * nr, prev + k * nr, sizeof(int) * nr) != 0) { start = k; break; }
    }
    memcpy(prev, act, sizeof(int) * N * nr);
    const int status = mpfc_riccati(N, nx, nu, nb, a[0], a[1], a[2], a[3], a[4], a[5], a[6],
                                    a[7], act, bnd, a[12], a[13], a[14], a[15], a[16], dx, du,
                                    mult, start, a[20], a[21]);
    /* consistent afterwards: every stage, or those after the one that failed */
    memo[0] = status >= 0;
    memo[1] = status > 0 ? status : 0;
    if (status != 0) return status > 0 ? status : -3;  /* -3: nx + 1 or nu beyond MX */
    double big = 1.0;
    int nan = 0;
    for (int i = 0; i < N * nr; ++i) {
        const double v = fabs(mult[i]);
        if (v != v) nan = 1; else if (v > big) big = v;
    }
    const double threshold = -1e-9 * (nan ? 1.0 : big);
    int wrong = 0;
    for (int i = 0; i < N * nr; ++i) {
        const double signed_mult = act[i] > 0 ? mult[i] : -mult[i];
        if (signed_mult < threshold) { act[i] = 0; wrong = 1; }
    }
    if (wrong) return -1;
    for (int k = 0; k < N; ++k)
        for (int r = 0; r < nr; ++r) {
            const int i = k * nr + r;
            const double z = r < nu ? du[k * nu + r] : dx[(k + 1) * nx + r - nu];
            const double below = lo[i] - z, above = z - hi[i];
            const double v = below != below || above != above ? below + above
                             : (below > above ? below : above);
            if (!(v <= tol[0])) return -2;
        }
    return 0;
}

/* The sparse QP's stage data from one linearization (RtiSolver's preparation): with
   dims = (N, nx, nu, np, nres), nb = nu + np, nr = nu + nx, two_dt = 2 period,
   a = (A_in, B_in, Xn, X, W, p, r, Jr, Rpj, WrefP, wlo, whi, xlo, xhi,
        A, B, Q, qb, qP, c, Bp, coupled, dWref, lo, hi):
   Q_k = 2 period Jr_k^T Jr_k, qb_k = 2 period Jr_k^T r_k, qP_k = 2 period Jr_k^T Rpj (4.41e);
   c_k = F(x_k, w_k) - x_{k+1}; Bp_k the parameters' columns of B_k; coupled: the bounds an
   input moves; dWref = W - WrefP p (5.4); lo, hi the boxes (4.41f, g) on (dw_k, dx_{k+1}). */
void mpfc_sparse_prepare(const int *dims, double two_dt, void **a)
{
    const int N = dims[0], nx = dims[1], nu = dims[2], np = dims[3], nres = dims[4];
    const int nb = nu + np, nr = nu + nx;
    const double *Ai = a[0], *Bi = a[1], *Xn = a[2], *X = a[3], *W = a[4], *p = a[5];
    const double *r = a[6], *Jr = a[7], *Rpj = a[8], *WrefP = a[9];
    const double *wlo = a[10], *whi = a[11], *xlo = a[12], *xhi = a[13];
    double *A = a[14], *B = a[15], *Q = a[16], *qb = a[17], *qP = a[18], *c = a[19];
    double *Bp = a[20], *dWref = a[22], *lo = a[23], *hi = a[24];
    unsigned char *coupled = a[21];
    memcpy(A, Ai, sizeof(double) * N * nx * nx);
    memcpy(B, Bi, sizeof(double) * N * nx * nb);
    for (int k = 0; k < N; ++k) {
        const double *J = Jr + k * nres * nx, *rk = r + k * nres, *Bk = Bi + k * nx * nb;
        double *Qk = Q + k * nx * nx, *qPk = qP + k * nx * np;
        /* row by row over the residuals, skipping Jr's zeros (most of it): each entry's
           sum in the order of l, as the inner products' */
        double *qacc = qb + k * nx;  /* Jr^T r, then times 2 period */
        memset(Qk, 0, sizeof(double) * nx * nx);
        memset(qPk, 0, sizeof(double) * nx * np);
        memset(qacc, 0, sizeof(double) * nx);
        for (int l = 0; l < nres; ++l) {
            const double *Jl = J + l * nx, *Rl = Rpj + l * np;
            for (int i = 0; i < nx; ++i) {
                const double g = Jl[i];
                if (g == 0.0) continue;
                const double g2 = two_dt * g;
                double *Qi = Qk + i * nx, *qPi = qPk + i * np;
                for (int j = 0; j < nx; ++j) Qi[j] += g2 * Jl[j];
                for (int q = 0; q < np; ++q) qPi[q] += g2 * Rl[q];
                qacc[i] += g * rk[l];
            }
        }
        for (int i = 0; i < nx; ++i) {
            qacc[i] *= two_dt;
            c[k * nx + i] = Xn[k * nx + i] - X[(k + 1) * nx + i];
            int moved = 0;
            for (int j = 0; j < nu; ++j) moved |= Bk[i * nb + j] != 0.0;
            coupled[k * nr + nu + i] = (unsigned char)moved;
            for (int q = 0; q < np; ++q) Bp[(k * nx + i) * np + q] = Bk[i * nb + nu + q];
            lo[k * nr + nu + i] = xlo[k * nx + i] - X[(k + 1) * nx + i];
            hi[k * nr + nu + i] = xhi[k * nx + i] - X[(k + 1) * nx + i];
        }
        for (int i = 0; i < nu; ++i) {
            const int w = k * nu + i;
            double s = 0.0;
            for (int q = 0; q < np; ++q) s += WrefP[w * np + q] * p[q];
            dWref[w] = W[w] - s;
            coupled[k * nr + i] = 1;
            lo[k * nr + i] = wlo[w] - W[w];
            hi[k * nr + i] = whi[w] - W[w];
        }
    }
}

/* The feedback's shifts of the prepared stage data by the measurement: dims as above,
   a = (x0, X, dp, Bp, c_prep, qP, qb, WrefP, dWref_prep, Rd, dx0, c, q, rg, dWref):
   dx0 = x0 - X_0, c = c_prep + Bp dp (the held parameters' columns P_k dp),
   q = qb + qP dp, dWref = dWref_prep - WrefP dp (5.4), rg = Rd dWref. */
void mpfc_sparse_feedback(const int *dims, void **a)
{
    const int N = dims[0], nx = dims[1], nu = dims[2], np = dims[3];
    const double *x0 = a[0], *X = a[1], *dp = a[2], *Bp = a[3], *cp = a[4], *qP = a[5];
    const double *qb = a[6], *WrefP = a[7], *dWp = a[8], *Rd = a[9];
    double *dx0 = a[10], *c = a[11], *q = a[12], *rg = a[13], *dWref = a[14];
    for (int i = 0; i < nx; ++i) dx0[i] = x0[i] - X[i];
    for (int i = 0; i < N * nx; ++i) {
        double s = 0.0, t = 0.0;
        for (int j = 0; j < np; ++j) {
            s += Bp[i * np + j] * dp[j];
            t += qP[i * np + j] * dp[j];
        }
        c[i] = cp[i] + s;
        q[i] = qb[i] + t;
    }
    for (int i = 0; i < N * nu; ++i) {
        double s = 0.0;
        for (int j = 0; j < np; ++j) s += WrefP[i * np + j] * dp[j];
        dWref[i] = dWp[i] - s;
        rg[i] = Rd[i] * dWref[i];
    }
}
"""


def riccati_available() -> bool:
    """Whether the Riccati recursion compiles here (a C compiler)."""
    return load_vectorized_library("mpfc_riccati", _SOURCE) is not None


class RiccatiQp:
    """The sparse QP of one preparation (``prepare``) solved for each feedback
    (``solve_inputs``) by the active-set Riccati method; ``lam`` holds the multipliers of the
    last solution (N, nu + nx): of w_k's bounds and of x_{k+1}'s, > 0 at an upper bound."""

    def __init__(self, N: int, nx: int, nu: int, n_param: int):
        lib = load_vectorized_library("mpfc_riccati", _SOURCE)
        if lib is None:
            raise RuntimeError("the Riccati QP needs a C compiler")
        self.N, self.nx, self.nu, self.nb = N, nx, nu, nu + n_param
        self._pass = lib.mpfc_riccati_pass
        self._pass.restype = ctypes.c_int
        self.prepare_fn, self.feedback_fn = lib.mpfc_sparse_prepare, lib.mpfc_sparse_feedback
        self.prepare_fn.restype = self.feedback_fn.restype = None
        nr = nu + nx
        self.act = np.zeros((N, nr), dtype=np.int32)
        self.lam = np.zeros((N, nr))
        self._work = [np.zeros(N * nu * nx), np.zeros(N * nu), np.zeros(N * nu * nx),
                      np.zeros(N * nu), np.zeros(N, dtype=np.int32)]
        self.dx = np.zeros((N + 1, nx))
        self.du = np.zeros((N, nu))
        self.iterations = 0
        self.max_passes = MAX_PASSES  # passes a solve before it gives up (the dense path)
        # mpfc_riccati_pass's arguments: the QP's data (inputs), the active set it edits, the
        # bounds' values, the work arrays and the answer, one pointer array for every solve
        self._act, self._bnd = np.zeros((N, nr), dtype=np.int32), np.zeros((N, nr))
        self._dims = (ctypes.c_int * 4)(N, nx, nu, self.nb)
        self._tol = (ctypes.c_double * 1)(PRIMAL_TOL)
        #: the QP's data, written in place by the caller for ``solve_inputs``
        self.inputs = {name: np.zeros(shape) for name, shape in zip(_INPUTS, (
            (N, nx, nx), (N, nx, self.nb), (N, nx), (N, nx, nx), (N, nx), (N, nu), (N, nu),
            (nx,), (N, nr), (N, nr)), strict=True)}
        inp = self.inputs
        # the stages' cost-to-go (P_k, p_k), the last pass's act and whether they are valid
        self._memo = [np.zeros((N, nx, nx)), np.zeros((N, nx)),
                      np.zeros((N, nr), dtype=np.int32), np.zeros(2, dtype=np.int32)]
        pointers = [*(inp[name].ctypes.data for name in _INPUTS[:8]), self._act.ctypes.data,
                    inp["lo"].ctypes.data, inp["hi"].ctypes.data, self._bnd.ctypes.data,
                    *(w.ctypes.data for w in self._work), self.dx.ctypes.data,
                    self.du.ctypes.data, self.lam.ctypes.data,
                    *(m.ctypes.data for m in self._memo)]
        self._args = (ctypes.c_void_p * len(pointers))(*pointers)

    def shifted_active_set(self, coupled: np.ndarray) -> np.ndarray:
        """The last active set shifted by one node (stage k+1's rows become stage k's, the
        last stage repeats), only on rows an input moves (``coupled`` (N, nu + nx)). A bound
        active up to the next-to-last stage but not at the last (the last input has no future
        to serve: theta' at its bound on the sphere) stays so at the end of the shifted set:
        shifted, it cost two more passes a sample (mean passes 2.59 -> 1.32 on
        lwr7_sphere_force, 1.89 -> 1.43 on lwr7_helix)."""
        act = np.vstack([self.act[1:], self.act[-1:]])
        if self.N > 2:
            old = self.act
            end = (old[-2] != 0) & (old[-1] == 0)
            act[-2] = np.where(end, old[-2], act[-2])
        return np.where(coupled, act, 0).astype(np.int32)

    def solve_inputs(self, act, coupled):
        """(dx (N+1, nx), dw (N, nu)) of the QP written into ``inputs`` (no copies) with
        bounds lo <= (dw_k, dx_{k+1}) <= hi (N, nu + nx) from the active set ``act``, or None
        (no KKT point within max_passes passes, or dependent active rows: the caller's dense
        path). A pass releases the bounds whose multipliers have the wrong sign, or adds the
        most violated bound of every stage (a bound that makes its stage's rows dependent is
        left out)."""
        self._act[...] = act
        act = self._act  # edited in place by the passes (mpfc_riccati_pass)
        lo, hi = self.inputs["lo"], self.inputs["hi"]
        args = self._args
        self._memo[3][0] = 0  # new data: the first pass recurses over every stage
        blocked = ~coupled  # bounds no input moves, and those found dependent below
        added = None  # the stages and rows added by the last pass
        for it in range(self.max_passes):
            status = self._pass(self._dims, self._tol, args)
            self.iterations = it + 1
            if status > 0:  # stage status - 1: its active rows are dependent
                k = status - 1
                if added is None or k not in added[0]:
                    return None
                row = added[1][list(added[0]).index(k)]
                act[k, row], blocked[k, row] = 0, True  # without it, and never again
                added = None
                continue
            added = None
            if status == -3:  # a state or input longer than the C code's MX
                return None
            if status == -1:  # not optimal: the wrong-signed bounds were released
                continue
            if status == 0:  # the KKT point
                self.act = act.copy()
                return self.dx, self.du
            z = np.concatenate([self.du, self.dx[1:]], axis=1)
            viol = np.maximum(lo - z, z - hi)  # > 0: violated
            # the most violated bound of each stage that has one joins the set
            viol[blocked] = -np.inf
            stages = np.flatnonzero(np.max(viol, axis=1) > PRIMAL_TOL)
            if stages.size == 0:
                return None  # only blocked bounds are violated
            rows = np.argmax(viol[stages], axis=1)
            act[stages, rows] = np.where(z[stages, rows] > hi[stages, rows], 1, -1)
            added = (stages, rows)
        return None

    def forget(self) -> None:
        self.act[...] = 0
