"""DAQP's factorization of the condensed QP (its update of H and A), vectorized.

DAQP turns min 1/2 x'Hx + f'x s.t. lo <= [I; A] x <= hi into a least-distance problem:
H = R'R (Cholesky, R upper), R^-1 packed, M = A R^-1, each row of R^-1 (the simple bounds)
and of M (the general constraints) normalized to unit length, the norms' inverses in its
``scaling``. Its own loops (daqp_update_ldp with UPDATE_RINV | UPDATE_M) run one dot
product after another; here the same operations, each result summed in DAQP's order and
without fused multiply-adds, run as vectorizable axpys (the outer loops swapped) and skip
the zero entries of the condensed G (node k's rows have none beyond w_k), so the
workspace holds DAQP's numbers to the last bit (tests/test_daqp_factor.py). The cases DAQP
treats specially (a diagonal or singular H, proximal regularization, a zero row with
infeasible bounds, an infeasible box) are left to DAQP's own update: the caller runs it
when ``mpfc_daqp_factor`` returns 0.

The factorization ends as DAQP's update does (reset working set, no proximal directions);
DAQP's next update of the linear terms and the working set (the feedback's) is unchanged.
"""

from __future__ import annotations

import ctypes

import numpy as np

from mpfc_drake.ocp.codegen import load_vectorized_library
from mpfc_drake.solvers.condensing import VECTOR_TYPES_C

#: The DAQPWorkspace fields the C code reads and writes, in the order of its ``offs`` array,
#: then the DAQPSettings fields it reads (solvers/daqp_c.py mirrors both structs).
WORK_FIELDS = ("M", "Rinv", "scaling", "RinvD", "sense", "prox_mask", "n_prox", "sing_ind",
               "n_active", "reuse_ind", "settings", "avi", "eq", "bnb", "state")
SETTINGS_FIELDS = ("zero_tol", "eps_prox", "primal_tol")

DAQP_FACTOR_C = VECTOR_TYPES_C + r"""
#include <math.h>
#include <string.h>

#define MPFC_WF(T, i) (*(T *)((char *)work + offs[i]))
#define MPFC_SF(i) (*(double *)((char *)settings + offs[15 + (i)]))
/* DAQP 0.11.0's marks of a zero row of M in its sense (IMMUTABLE, bit 11, the row's own
   ACTIVE, SOFT and IMMUTABLE bits kept in bits 12-14) and their undoing */
#define MPFC_ZERO_ROW 0x800
static inline int mpfc_unmark(int s)
{
    return (s & 2) | ((s >> 12) & 1) | ((s >> 11) & 0xc);
}
static inline int mpfc_mark(int s)
{
    if (s & MPFC_ZERO_ROW) s = mpfc_unmark(s);
    else if (s & 0x80) s &= ~5;
    return (s & 2) | ((s & 1) << 12) | ((s & 0xc) << 11) | MPFC_ZERO_ROW | 4;
}

#ifdef __AVX__
/* Register tiles (4 rows, 8 or 16 columns) on dense n x ld row-major matrices. Each entry's
   products are summed in DAQP's order (a tile runs over the shared index in that order),
   one product and one sum at a time; the products of a tile's zero entries (below a
   diagonal, A's zeros) add nothing. */

/* H = R'R by rows (update_Rinv's Cholesky): R_ij = (H_ij - sum_k R_ki R_kj) / R_ii, k
   ascending (the rows above a block of four first, in tiles); R's diagonal holds 1 / R_ii,
   its strictly lower part 0. 0 at a pivot <= zero_tol; pivots = (smallest, largest). */
static int mpfc_tiled_cholesky(const double *H, int n, int ld, double zero_tol, double *R,
                               double *pivots)
{
    memset(R, 0, sizeof(double) * n * ld);
    for (int i = 0; i < n; ++i) {
        double *ri = R + i * ld;
        ri[i] = H[i * n + i] + 0.0;
        for (int j = i + 1; j < n; ++j) ri[j] = 0.5 * (H[i * n + j] + H[j * n + i]);
    }
    double min_pivot = 1e30, max_pivot = 0.0;
    for (int i0 = 0; i0 < n; i0 += 4) {
        const int nb = n - i0 < 4 ? n - i0 : 4;
        /* rows i0..i0+nb-1, columns c >= i0: minus the rows k < i0, k ascending */
        if (i0 > 0) {
            for (int c0 = i0; c0 < n; c0 += 16) {
                mpfc_v8 a0[4], a1[4];
                for (int q = 0; q < nb; ++q) {
                    a0[q] = mpfc_ld8(R + (i0 + q) * ld + c0);
                    a1[q] = mpfc_ld8(R + (i0 + q) * ld + c0 + 8);
                }
                if (nb == 4) {
                    for (int k = 0; k < i0; ++k) {
                        const double *rk = R + k * ld;
                        const mpfc_v8 x0 = mpfc_ld8(rk + c0), x1 = mpfc_ld8(rk + c0 + 8);
                        for (int q = 0; q < 4; ++q) {
                            const double a = rk[i0 + q];
                            a0[q] -= a * x0;
                            a1[q] -= a * x1;
                        }
                    }
                } else {
                    for (int k = 0; k < i0; ++k) {
                        const double *rk = R + k * ld;
                        const mpfc_v8 x0 = mpfc_ld8(rk + c0), x1 = mpfc_ld8(rk + c0 + 8);
                        for (int q = 0; q < nb; ++q) {
                            const double a = rk[i0 + q];
                            a0[q] -= a * x0;
                            a1[q] -= a * x1;
                        }
                    }
                }
                for (int q = 0; q < nb; ++q) {
                    double *row = R + (i0 + q) * ld;
                    double t[16];
                    mpfc_st8(t, a0[q]);
                    mpfc_st8(t + 8, a1[q]);
                    const int lo = i0 + q > c0 ? i0 + q : c0;  /* upper part only */
                    const int hi = c0 + 16 < n ? c0 + 16 : n;
                    for (int c = lo; c < hi; ++c) row[c] = t[c - c0];
                }
            }
        }
        for (int i = i0; i < i0 + nb; ++i) {
            double *ri = R + i * ld;
            for (int k = i0; k < i; ++k) {
                const double *rk = R + k * ld;
                const double a = rk[i];
                for (int c = i; c < n; ++c) ri[c] -= a * rk[c];
            }
            double d = ri[i];
            if (d <= zero_tol) return 0;
            if (d < min_pivot) min_pivot = d;
            if (d > max_pivot) max_pivot = d;
            d = 1 / sqrt(d);
            for (int c = i + 1; c < n; ++c) ri[c] *= d;
            ri[i] = d;
        }
    }
    pivots[0] = min_pivot;
    pivots[1] = max_pivot;
    return 1;
}

/* X = R^-1 row by row (update_Rinv's): x_j = R_kj * -(1 / R_kk), then for i > k
   ascending x_i *= 1 / R_ii and x_j -= R_ij x_i (j > i); four rows a tile, the finished
   columns left of a tile first. X's strictly lower part 0. */
static void mpfc_tiled_inverse(const double *R, int n, int ld, double *X)
{
    memset(X, 0, sizeof(double) * n * ld);
    for (int k0 = 0; k0 < n; k0 += 4) {
        const int nb = n - k0 < 4 ? n - k0 : 4;
        for (int j0 = k0; j0 < n; j0 += 16) {
            mpfc_v8 a0[4], a1[4];
            for (int q = 0; q < nb; ++q) {
                const int k = k0 + q;
                const double *rk = R + k * ld;
                const double mdk = -rk[k];
                double t[16];
                for (int l = 0; l < 16; ++l) {
                    const int j = j0 + l;
                    t[l] = (j > k && j < n) ? rk[j] * mdk : 0.0;
                }
                a0[q] = mpfc_ld8(t);
                a1[q] = mpfc_ld8(t + 8);
            }
            /* the finished columns i < j0 (X's entries at i <= k are 0 until the end) */
            if (nb == 4) {
                const double *X0 = X + k0 * ld;
                for (int i = k0 + 1; i < j0; ++i) {
                    const double *ri = R + i * ld;
                    const mpfc_v8 r0 = mpfc_ld8(ri + j0), r1 = mpfc_ld8(ri + j0 + 8);
                    for (int q = 0; q < 4; ++q) {
                        const double x = X0[q * ld + i];
                        a0[q] -= r0 * x;
                        a1[q] -= r1 * x;
                    }
                }
            } else {
                for (int i = k0 + 1; i < j0; ++i) {
                    const double *ri = R + i * ld;
                    const mpfc_v8 r0 = mpfc_ld8(ri + j0), r1 = mpfc_ld8(ri + j0 + 8);
                    for (int q = 0; q < nb; ++q) {
                        const double x = X[(k0 + q) * ld + i];
                        a0[q] -= r0 * x;
                        a1[q] -= r1 * x;
                    }
                }
            }
            /* the tile's own columns, one after another */
            const int hi = j0 + 16 < n ? j0 + 16 : n;
            for (int i = j0; i < hi; ++i) {
                const double *ri = R + i * ld;
                const mpfc_v8 r0 = mpfc_ld8(ri + j0), r1 = mpfc_ld8(ri + j0 + 8);
                const int l = i - j0;
                for (int q = 0; q < nb; ++q) {
                    const int k = k0 + q;
                    if (i <= k) continue;
                    double t[16];
                    mpfc_st8(t, a0[q]);
                    mpfc_st8(t + 8, a1[q]);
                    const double x = t[l] * ri[i];
                    X[k * ld + i] = x;
                    /* lanes <= l are finished: R's zeros below the diagonal and its d_i at l
                       change nothing read later */
                    a0[q] -= r0 * x;
                    a1[q] -= r1 * x;
                }
            }
        }
    }
    for (int k = 0; k < n; ++k) X[k * ld + k] = R[k * ld + k];
}

/* M = A X (update_M): M_qc = sum_{r <= c} A_qr X_rc, r descending, from the last column
   where a block of four rows of A is nonzero (the condensed G's rows of node k end at
   w_k); tiles of four rows by sixteen columns. */

static void mpfc_tiled_m(const double *A, const double *X, int n, int mA, int ld, double *M)
{
    for (int q0 = 0; q0 < mA; q0 += 4) {
        const int nb = mA - q0 < 4 ? mA - q0 : 4;
        int s = 0;  /* the block's columns of A up to its last nonzero */
        for (int q = 0; q < nb; ++q) {
            const double *a = A + (q0 + q) * n;
            int e = n;
            while (e > s && a[e - 1] == 0.0) --e;
            if (e > s) s = e;
        }
        const double *A0 = A + q0 * n;
        for (int c0 = 0; c0 < n; c0 += 16) {
            mpfc_v8 a0[4] = {0}, a1[4] = {0};
            const int top = (c0 + 16 < s ? c0 + 16 : s) - 1;
            if (nb == 4) {
                for (int r = top; r >= 0; --r) {
                    const double *xr = X + r * ld + c0;
                    const mpfc_v8 x0 = mpfc_ld8(xr), x1 = mpfc_ld8(xr + 8);
                    for (int q = 0; q < 4; ++q) {
                        const double a = A0[q * n + r];
                        a0[q] += a * x0;
                        a1[q] += a * x1;
                    }
                }
            } else {
                for (int r = top; r >= 0; --r) {
                    const double *xr = X + r * ld + c0;
                    const mpfc_v8 x0 = mpfc_ld8(xr), x1 = mpfc_ld8(xr + 8);
                    for (int q = 0; q < nb; ++q) {
                        const double a = A0[q * n + r];
                        a0[q] += a * x0;
                        a1[q] += a * x1;
                    }
                }
            }
            const int hi = c0 + 16 < n ? c0 + 16 : n;
            for (int q = 0; q < nb; ++q) {
                double t[16];
                mpfc_st8(t, a0[q]);
                mpfc_st8(t + 8, a1[q]);
                memcpy(M + (q0 + q) * n + c0, t, sizeof(double) * (hi - c0));
            }
        }
    }
}
#endif

/* Where DAQP may regularize H (proximal iterations) instead of using R^-1: a pivot ratio
   at most zero_tol (DAQP's test), or a condition estimate within MPFC_COND_MARGIN of its
   n eps kappa > 0.1 (the margin: DAQP's exact tests are left to it). */
#define MPFC_COND_MARGIN 1e-3
static int mpfc_ill_conditioned(int n, double zero_tol, double min_pivot, double max_pivot)
{
    return min_pivot <= zero_tol * max_pivot
        || (double)n * 2.220446049250313e-16 * (max_pivot / min_pivot) > MPFC_COND_MARGIN;
}

/* Start of row i of an n x n upper triangle packed by rows (DAQP's Rinv). */
static inline int mpfc_pk(int i, int n) { return i * n - i * (i - 1) / 2; }

/* DAQP's update_Rinv (Cholesky H = R'R, then R^-1), update_M (M = A R^-1), normalize_M
   and normalize_Rinv for a dense positive definite H, into DAQP's workspace ``work``:
   H (n, n) and A (m - n, n) row-major (DAQP's problem), blo / bup its current bounds
   (m), P scratch of 2 n (n + 16). Every entry is summed in DAQP's order, one
   product and one sum at a time. Returns 1 when done, 0 for a case DAQP treats otherwise
   (then its own update must run: the workspace may be half written). */
int mpfc_daqp_factor(void *work, const int *offs, const double *H, const double *A,
                     const double *blo, const double *bup, int n, int m, double *P)
{
    const int mA = m - n;
    void *settings = MPFC_WF(void *, 10);
    const double zero_tol = MPFC_SF(0), eps_prox = MPFC_SF(1), primal_tol = MPFC_SF(2);
    double *X = MPFC_WF(double *, 1), *M = MPFC_WF(double *, 0);
    double *scaling = MPFC_WF(double *, 2);
    int *sense = MPFC_WF(int *, 4);
    if (X == NULL || MPFC_WF(double *, 3) != NULL || eps_prox > 0.0 || scaling == NULL
        || MPFC_WF(void *, 11) != NULL || MPFC_WF(void *, 12) != NULL
        || MPFC_WF(void *, 13) != NULL || (MPFC_WF(int, 14) & 0x103f) != 0)
        return 0;  /* (state: deferred updates pending) */
    for (int i = 0; i < m; ++i) {  /* daqp_check_bounds' infeasible box */
        const int si = sense[i] & MPFC_ZERO_ROW ? mpfc_unmark(sense[i]) : sense[i];
        if ((si & 0x84) != 4 && bup[i] - blo[i] < -primal_tol) return 0;
    }
    int diagonal = 1;  /* update_Rinv's test of H's upper triangle */
    for (int i = 0; i < n && diagonal; ++i)
        for (int j = i + 1; j < n; ++j)
            if (H[i * n + j] > zero_tol || H[i * n + j] < -zero_tol) { diagonal = 0; break; }
    if (diagonal) return 0;
#ifdef __AVX__
    const int ld = n + 16;  /* a tile's columns past n: zeros */
    double *Rd = P, *Xd = P + n * ld;
    double pivots[2];
    if (!mpfc_tiled_cholesky(H, n, ld, zero_tol, Rd, pivots)) return 0;
    const double min_pivot = pivots[0], max_pivot = pivots[1];
    if (mpfc_ill_conditioned(n, zero_tol, min_pivot, max_pivot)) return 0;
    mpfc_tiled_inverse(Rd, n, ld, Xd);
    mpfc_tiled_m(A, Xd, n, mA, ld, M);
#else
    for (int i = 0; i < n; ++i) {  /* H symmetrized into the packed triangle */
        double *ri = P + mpfc_pk(i, n);
        ri[0] = H[i * n + i] + 0.0;
        for (int j = i + 1; j < n; ++j) ri[j - i] = 0.5 * (H[i * n + j] + H[j * n + i]);
    }
    /* Cholesky by rows: R_ij = (H_ij - sum_k R_ki R_kj) / R_ii, the sum over k ascending;
       the diagonal holds 1 / R_ii */
    double min_pivot = 1e30, max_pivot = 0.0;
    for (int i = 0; i < n; ++i) {
        double *ri = P + mpfc_pk(i, n);
        double d = ri[0];
        for (int k = 0; k < i; ++k) {
            const double v = P[mpfc_pk(k, n) + i - k];
            d -= v * v;
        }
        if (d <= zero_tol) return 0;
        if (d < min_pivot) min_pivot = d;
        if (d > max_pivot) max_pivot = d;
        d = 1 / sqrt(d);
        const int len = n - i;
        for (int k = 0; k < i; ++k) {
            const double *rk = P + mpfc_pk(k, n) + (i - k);
            const double a = rk[0];
            for (int j = 1; j < len; ++j) ri[j] -= a * rk[j];
        }
        for (int j = 1; j < len; ++j) ri[j] *= d;
        ri[0] = d;
    }
    if (mpfc_ill_conditioned(n, zero_tol, min_pivot, max_pivot)) return 0;
    /* R^-1 row by row (R's rows below k as they are): x_j = -R_kj / R_kk, then for
       i > k: x_i /= R_ii and x_j -= R_ij x_i (j > i) */
    for (int k = 0; k < n; ++k) {
        double *xk = X + mpfc_pk(k, n);
        const double *rk = P + mpfc_pk(k, n);
        const double dk = rk[0];
        xk[0] = dk;
        for (int j = 1; j < n - k; ++j) xk[j] = rk[j] * -dk;
        for (int i = k + 1; i < n; ++i) {
            const double *ri = P + mpfc_pk(i, n);
            double *xi = xk + (i - k);
            const double v = xi[0] * ri[0];
            xi[0] = v;
            for (int j = 1; j < n - i; ++j) xi[j] -= ri[j] * v;
        }
    }
    /* M = A R^-1: M_qc = sum_{r <= c} A_qr X_rc, r descending; A's zeros add nothing */
    for (int q = 0; q < mA; ++q) {
        const double *a = A + q * n;
        double *mq = M + q * n;
        memset(mq, 0, sizeof(double) * n);
        for (int r = n - 1; r >= 0; --r) {
            const double v = a[r];
            if (v == 0.0) continue;
            const double *xr = X + mpfc_pk(r, n) - r;  /* xr[c] = X_rc */
            mq[r] = xr[r] * v;
            for (int c = r + 1; c < n; ++c) mq[c] += xr[c] * v;
        }
    }
#endif
    /* normalize_M: unit rows (a zero row: scaling 1, ignored, unless its bounds exclude 0);
       four rows' sums at a time, each over j ascending */
    for (int q0 = 0; q0 < mA; q0 += 4) {
        const int nb = mA - q0 < 4 ? mA - q0 : 4;
        double s[4] = {0.0, 0.0, 0.0, 0.0};
        if (nb == 4) {
            const double *m0 = M + q0 * n, *m1 = m0 + n, *m2 = m1 + n, *m3 = m2 + n;
            for (int j = 0; j < n; ++j) {
                s[0] += m0[j] * m0[j];
                s[1] += m1[j] * m1[j];
                s[2] += m2[j] * m2[j];
                s[3] += m3[j] * m3[j];
            }
        } else {
            for (int q = 0; q < nb; ++q)
                for (int j = 0; j < n; ++j) s[q] += M[(q0 + q) * n + j] * M[(q0 + q) * n + j];
        }
        for (int q = 0; q < nb; ++q) {
            double *mq = M + (q0 + q) * n;
            if (s[q] < zero_tol) {
                if (bup[n + q0 + q] < -zero_tol || blo[n + q0 + q] > zero_tol) return 0;
                scaling[n + q0 + q] = -1.0;  /* marked: scaling 1, sense set once done */
                continue;
            }
            const double v = 1 / sqrt(s[q]);
            scaling[n + q0 + q] = v;
            for (int j = 0; j < n; ++j) mq[j] *= v;
        }
    }
    /* R^-1's squared row norms (j ascending) into scaling[0..n): DAQP's condition estimate
       kappa = max_i H_ii max_i |row i|^2 (its finish of R^-1) and normalize_Rinv's norms */
    for (int i0 = 0; i0 < n; i0 += 4) {
        const int nb = n - i0 < 4 ? n - i0 : 4;
        double s[4] = {0.0, 0.0, 0.0, 0.0};
#ifdef __AVX__
        /* from the dense R^-1: its zeros below the diagonal come first, adding nothing */
        const double *x0 = Xd + i0 * ld;
        if (nb == 4) {
            for (int j = i0; j < n; ++j) {
                s[0] += x0[j] * x0[j];
                s[1] += x0[ld + j] * x0[ld + j];
                s[2] += x0[2 * ld + j] * x0[2 * ld + j];
                s[3] += x0[3 * ld + j] * x0[3 * ld + j];
            }
        } else {
            for (int q = 0; q < nb; ++q)
                for (int j = i0; j < n; ++j) s[q] += x0[q * ld + j] * x0[q * ld + j];
        }
#else
        for (int q = 0; q < nb; ++q) {
            const double *xi = X + mpfc_pk(i0 + q, n);
            for (int j = 0; j < n - i0 - q; ++j) s[q] += xi[j] * xi[j];
        }
#endif
        for (int q = 0; q < nb; ++q) scaling[i0 + q] = s[q];
    }
    double max_h = 0.0, max_row = 0.0;
    for (int i = 0; i < n; ++i) {
        if (H[i * n + i] > max_h) max_h = H[i * n + i];
        if (scaling[i] > max_row) max_row = scaling[i];
    }
    const double kappa = max_h * max_row;
    if ((double)n * 2.220446049250313e-16 * kappa > MPFC_COND_MARGIN) return 0;
    for (int i = 0; i < n; ++i) {  /* normalize_Rinv: the simple bounds' rows, unit length */
        const double v = 1 / sqrt(scaling[i]);
        double *out = X + mpfc_pk(i, n);
        scaling[i] = v;
#ifdef __AVX__
        const double *xi = Xd + i * ld + i;
        for (int j = 0; j < n - i; ++j) out[j] = xi[j] * v;
#else
        for (int j = 0; j < n - i; ++j) out[j] *= v;
#endif
    }
    for (int q = 0; q < mA; ++q) {  /* the zero rows marked as DAQP's update marks them */
        int *sq = sense + n + q;
        if (scaling[n + q] == -1.0) {
            scaling[n + q] = 1.0;
            *sq = mpfc_mark(*sq);
        } else if (*sq & MPFC_ZERO_ROW) {
            *sq = mpfc_unmark(*sq);
        }
    }
    int *prox_mask = MPFC_WF(int *, 5);
    if (prox_mask != NULL) memset(prox_mask, 0, sizeof(int) * n);
    MPFC_WF(int, 6) = 0;   /* n_prox */
    MPFC_WF(int, 7) = -1;  /* sing_ind: DAQP_EMPTY_IND */
    MPFC_WF(int, 8) = 0;   /* n_active: reset_daqp_workspace */
    MPFC_WF(int, 9) = 0;   /* reuse_ind */
    /* state: R^-1 normalized (0x200), ill-conditioned above 1e6 (0x800), as DAQP sets them */
    MPFC_WF(int, 14) = (MPFC_WF(int, 14) & ~0x1a00) | 0x200 | (kappa > 1e6 ? 0x800 : 0);
    return 1;
}
"""


def factor_library() -> ctypes.CDLL | None:
    """The compiled factorization (None without a C compiler)."""
    return load_vectorized_library("mpfc_daqp_factor", DAQP_FACTOR_C)


class Factorizer:
    """``mpfc_daqp_factor`` bound to one DAQP workspace and its problem's H, A and bounds:
    ``factor()`` is True when the workspace holds the factorization, False when DAQP's own
    update must run (or the C code is not compiled)."""

    def __init__(self, work_ptr: int, offsets: tuple[int, ...], H: np.ndarray, A: np.ndarray,
                 blower: np.ndarray, bupper: np.ndarray, library: ctypes.CDLL | None = None):
        """``library``: a build of DAQP_FACTOR_C (by default factor_library())."""
        lib = library or factor_library()
        self.available = lib is not None
        n, m = H.shape[0], blower.shape[0]
        self.offsets = (ctypes.c_int * len(offsets))(*offsets)
        self.scratch = np.zeros(2 * n * (n + 16))  # (either build's: the tiles' dense R, R^-1)
        if not self.available:
            return
        self._fn = lib.mpfc_daqp_factor
        self._args = (ctypes.c_void_p(work_ptr), self.offsets,
                      *(ctypes.c_void_p(a.ctypes.data) for a in (H, A, blower, bupper)),
                      ctypes.c_int(n), ctypes.c_int(m), ctypes.c_void_p(self.scratch.ctypes.data))

    def factor(self) -> bool:
        return self.available and self._fn(*self._args) == 1
