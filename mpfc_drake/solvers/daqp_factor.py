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

#: The DAQPWorkspace fields the C code reads and writes, in the order of its ``offs`` array,
#: then the DAQPSettings fields it reads (solvers/daqp_c.py mirrors both structs).
WORK_FIELDS = ("M", "Rinv", "scaling", "RinvD", "sense", "prox_mask", "n_prox", "sing_ind",
               "n_active", "reuse_ind", "settings", "avi", "eq", "bnb", "state")
SETTINGS_FIELDS = ("zero_tol", "eps_prox", "primal_tol")

DAQP_FACTOR_C = r"""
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

/* Start of row i of an n x n upper triangle packed by rows (DAQP's Rinv). */
static inline int mpfc_pk(int i, int n) { return i * n - i * (i - 1) / 2; }

/* DAQP's update_Rinv (Cholesky H = R'R, then R^-1), update_M (M = A R^-1), normalize_M
   and normalize_Rinv for a dense positive definite H, into DAQP's workspace ``work``:
   H (n, n) and A (m - n, n) row-major (DAQP's problem), blo / bup its current bounds
   (m), P scratch of n (n + 1) / 2. Every entry is summed in DAQP's order, one product and
   one sum at a time. Returns 1 when done, 0 for a case DAQP treats otherwise (then its own
   update must run: the workspace may be half written). */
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
    if (min_pivot <= zero_tol * max_pivot) return 0;  /* DAQP would regularize */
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
    /* normalize_M: unit rows (a zero row: scaling 1, ignored, unless its bounds exclude 0) */
    for (int q = 0; q < mA; ++q) {
        double *mq = M + q * n;
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += mq[j] * mq[j];
        if (s < zero_tol) {
            if (bup[n + q] < -zero_tol || blo[n + q] > zero_tol) return 0;
            scaling[n + q] = -1.0;  /* marked: scaling 1, sense set once all is done */
            continue;
        }
        s = 1 / sqrt(s);
        scaling[n + q] = s;
        for (int j = 0; j < n; ++j) mq[j] *= s;
    }
    for (int i = 0; i < n; ++i) {  /* normalize_Rinv: the simple bounds' rows */
        double *xi = X + mpfc_pk(i, n);
        double s = 0.0;
        for (int j = 0; j < n - i; ++j) s += xi[j] * xi[j];
        s = 1 / sqrt(s);
        scaling[i] = s;
        for (int j = 0; j < n - i; ++j) xi[j] *= s;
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
                 blower: np.ndarray, bupper: np.ndarray):
        lib = factor_library()
        self.available = lib is not None
        n, m = H.shape[0], blower.shape[0]
        self.scratch = np.zeros(n * (n + 1) // 2)
        self.offsets = (ctypes.c_int * len(offsets))(*offsets)
        if not self.available:
            return
        self._fn = lib.mpfc_daqp_factor
        self._args = (ctypes.c_void_p(work_ptr), self.offsets,
                      *(ctypes.c_void_p(a.ctypes.data) for a in (H, A, blower, bupper)),
                      ctypes.c_int(n), ctypes.c_int(m), ctypes.c_void_p(self.scratch.ctypes.data))

    def factor(self) -> bool:
        return self.available and self._fn(*self._args) == 1
