"""The RTI's preparation phase in two compiled calls: no numpy between them but
the path terms.

After a feedback, the next sample's QP is prepared at the shifted plan (solvers/rti.py). Step by
step in Python that is about twenty numpy and ctypes calls: the shift (ocp/model.py), the
horizon's linearization (ocp/horizon.py), the node residuals (ocp/cost.py), the condensing
(solvers/condensing.py), DAQP's factorization of H and G and the shifted working set
(solvers/qp.py), each copying its inputs into its own buffers. Here the same C functions run on
one set of buffers, in two calls:

1. ``mpfc_rti_shift``: the shifted plan (drop node 0, repeat the last input, x_N+1 by the
   model's compiled step (4.40a)) and theta at its nodes 1..N;
2. (Python: the path terms p, p', d, d' at those theta, ``ForceDirection.path_terms``; any
   path, so the paths stay Python);
3. ``mpfc_rti_prepare``: the compiled linearization of the N intervals (4.41b-d), the node
   residuals (4.41e), the condensing, the copy of H and G into DAQP's workspace, DAQP's
   factorization (solvers/daqp_factor.py, else DAQP's update(H, A)) and the shifted working
   set.

The operations and their order are those of the step-by-step route (same C code, same
DAQP calls), so the plans are the same to the last bit (tests/test_rti.py). Used
when every piece is compiled (C compiler, DAQP's C API) and the cost has no predictive-
impedance force row (its rows are numpy); otherwise RtiSolver prepares step by step.

The Riccati path (solvers/riccati.py) has its own two calls (SparsePreparation): the same
``mpfc_rti_shift`` into its plan buffers, the path terms, then ``mpfc_sparse_linearize``: the
compiled linearization, the node residuals and the sparse QP's stage data
(``mpfc_sparse_prepare``), the step-by-step route's numbers to the bit.
"""

from __future__ import annotations

import ctypes

import numpy as np

from mpfc_drake.ocp.codegen import load_vectorized_library
from mpfc_drake.ocp.cost import NODE_RESIDUALS_C
from mpfc_drake.solvers.condensing import CONDENSING_C
from mpfc_drake.solvers.daqp_c import UPDATE_M, UPDATE_RINV, UPDATE_SENSE
from mpfc_drake.solvers.daqp_factor import DAQP_FACTOR_C
from mpfc_drake.solvers.qp import ACTIVE, LOWER

_DRIVER = r"""
typedef int (*mpfc_casadi_fn)(const double **arg, double **res, long long *iw, double *w,
                              int mem);
typedef int (*mpfc_daqp_update_fn)(int mask, void *work, void *qp);

/* dims = (N, nx, nu, np, nr, n, m, ith, ig, adm, off_v, nv, off_p, npos, sense_offset,
   backward);
   a = the pointers, in the order of RtiPreparation.__init__. */
int mpfc_rti_shift(const int *dims, void **a)
{
    const int N = dims[0], nx = dims[1], nu = dims[2], ith = dims[7];
    const double *X = a[0], *W = a[1];
    double *Xs = a[3], *Ws = a[4], *theta = a[5];
    const double **arg = (const double **)a[7];
    double **res = (double **)a[8];
    memcpy(Xs, X + nx, sizeof(double) * N * nx);
    memcpy(Ws, W + nu, sizeof(double) * (N - 1) * nu);
    memcpy(Ws + (N - 1) * nu, W + (N - 1) * nu, sizeof(double) * nu);
    arg[0] = X + N * nx;                 /* x_N+1 = F(x_N, w_N-1 repeated, p) (4.40a) */
    arg[1] = W + (N - 1) * nu;
    arg[2] = a[2];
    res[0] = Xs + N * nx;
    if (((mpfc_casadi_fn)a[6])(arg, res, a[9], a[10], 0) != 0) return 1;
    for (int k = 0; k < N; ++k) theta[k] = Xs[(k + 1) * nx + ith];
    return 0;
}

/* The linearization of the N intervals at (Xs, Ws) (4.41b-d) with h(q) at the nodes 1..N
   (q: the first n entries of x, ocp/layout.py), then the node residuals (4.41e).
   dims = (N, nx, nu, np, nr, n, m, ith, ig, adm, off_v, nv, off_p, npos);
   a = (Xs, Ws, p, kernel fn, arg, res, iw, w, Qn, Xn, A, B, y, Jy);
   cost = (T, sw, sv, sp, qp, r, Jr). */
static int mpfc_linearize_nodes(const int *dims, double theta_final, void **a, void **cost)
{
    const int N = dims[0], nx = dims[1], n = dims[5];
    const double *Xs = a[0];
    const double **arg = (const double **)a[4];
    double **res = (double **)a[5];
    double *Qn = a[8];
    for (int k = 0; k < N; ++k)
        for (int j = 0; j < n; ++j) Qn[k * n + j] = Xs[(k + 1) * nx + j];
    arg[0] = Xs; arg[1] = a[1]; arg[2] = a[2]; arg[3] = Qn;
    res[0] = a[9]; res[1] = a[10]; res[2] = a[11]; res[3] = a[12]; res[4] = a[13];
    if (((mpfc_casadi_fn)a[3])(arg, res, a[6], a[7], 0) != 0) return -100;
    mpfc_node_residuals(N, nx, dims[4], dims[9], n, dims[6], dims[7], dims[8], dims[10],
                        dims[11], dims[12], dims[13], Xs + nx, a[12], a[13], cost[0],
                        cost[1], cost[2], cost[3], cost[4], theta_final, cost[5], cost[6]);
    return 0;
}

int mpfc_rti_prepare(const int *dims, const double *scal, void **a)
{
    const int N = dims[0], nx = dims[1], nu = dims[2], np = dims[3], nr = dims[4];
    const int nw = N * nu, ncol = nw + nx + 1 + np, mq = nw + N * nx;
    const double *Xs = a[0], *Ws = a[1], *p = a[2];
    double *Xn = a[9], *A = a[10], *B = a[11];
    double *c = a[14], *dWref = a[15];
    const double *WrefP = a[16];
    double *M = a[26], *H = a[28], *coupled = a[33];
    if (mpfc_linearize_nodes(dims, scal[1], a, a + 17) != 0) return -100;  /* (4.41b-e) */
    for (int i = 0; i < N * nx; ++i) c[i] = Xn[i] - Xs[nx + i];
    for (int i = 0; i < nw; ++i) {               /* the input cost's reference (5.4) */
        double s = 0.0;
        for (int q = 0; q < np; ++q) s += WrefP[i * np + q] * p[q];
        dWref[i] = Ws[i] - s;
    }
    mpfc_condense(N, nx, nu, np, nr, A, B, c, a[23], a[22], a[24], a[25], dWref, WrefP,
                  scal[0], M, a[27], H, a[29], a[30], a[31], a[32], coupled, dims[15]);
    /* DAQP: H and G into its problem, its factorization by mpfc_daqp_factor (DAQP's
       numbers), else by its update(H, A) from the last solve's working set (the
       wrapper's); then the working set shifted by one node for the next solve */
    double *dH = a[34], *dA = a[35];
    memcpy(dH, H, sizeof(double) * nw * nw);
    for (int i = 0; i < N * nx; ++i) memcpy(dA + i * nw, M + i * ncol, sizeof(double) * nw);
    int flag = 0;
    if (!mpfc_daqp_factor(a[40], a[44], dH, dA, a[45], a[46], nw, mq, a[47])) {
        void **slot = (void **)((char *)a[41] + dims[14]);
        void *own = *slot;
        *slot = a[42];
        flag = ((mpfc_daqp_update_fn)a[39])(UPDATE_RINV | UPDATE_M | UPDATE_SENSE, a[40],
                                            a[41]);
        *slot = own;
    }
    const double *lam = a[36];
    const int *shift = a[37];
    int *sense = a[38];
    for (int i = 0; i < mq; ++i) {
        const double l = lam[shift[i]];
        const int keep = i < nw ? 1 : coupled[i - nw] != 0.0;
        sense[i] = keep ? ACTIVE_BIT * (l != 0.0) + LOWER_BIT * (l < 0.0) : 0;
    }
    memcpy(a[43], p, sizeof(double) * np);       /* the preparation's p */
    return flag;
}

typedef void (*mpfc_sparse_prepare_fn)(const int *dims, double two_dt, void **a);

/* The Riccati path's preparation after mpfc_rti_shift and the path terms, in one call:
   mpfc_linearize_nodes at the shifted plan and the sparse QP's stage data
   (solvers/riccati.py's mpfc_sparse_prepare, its pointer a[21], its dims a[22] and pointer
   array a[23]). dims: mpfc_linearize_nodes'; scal = (2 period, theta_final); a = (Xs, Ws,
   p, kernel fn, arg, res, iw, w, Qn, Xn, A, B, y, Jy, T, sw, sv, sp, qp, r, Jr, ...). */
int mpfc_sparse_linearize(const int *dims, const double *scal, void **a)
{
    if (mpfc_linearize_nodes(dims, scal[1], a, a + 14) != 0) return -100;
    ((mpfc_sparse_prepare_fn)a[21])(a[22], scal[0], a[23]);
    return 0;
}
"""


def preparation_source() -> str:
    """The C source of the shift-and-prepare: the condensing, the node residuals, the driver."""
    defines = {"ACTIVE_BIT": ACTIVE, "LOWER_BIT": LOWER, "UPDATE_RINV": UPDATE_RINV,
               "UPDATE_M": UPDATE_M, "UPDATE_SENSE": UPDATE_SENSE}
    return "\n".join([*(f"#define {k} {v}" for k, v in defines.items()),
                      CONDENSING_C, DAQP_FACTOR_C, NODE_RESIDUALS_C, _DRIVER])


def preparation_library():
    """The compiled shift-and-prepare (loaded from the cache, compiled on a cold one), or
    None without a C compiler. RtiSolver loads it when built, so that no sample compiles."""
    return load_vectorized_library("mpfc_rti_prepare", preparation_source())


def _address(x, keep: list) -> int:
    """The address the C code gets of an array (kept referenced in ``keep``), a ctypes
    pointer or an address."""
    if isinstance(x, np.ndarray):
        keep.append(x)
        return x.ctypes.data
    return x.value if isinstance(x, ctypes.c_void_p) else x


def _entry(f, keep: list) -> list[int]:
    """(entry, own arg and res pointer arrays, the function's iw and w) of a compiled
    CasADi function; the args the C code does not set (the admittance's coefficients)
    point at f's own inputs."""
    address, n_arg, n_res, iw, w = f.c_entry()
    arrs = ((ctypes.c_void_p * n_arg)(*f.input_addresses()[:n_arg]), (ctypes.c_void_p * n_res)())
    keep.extend(arrs)
    return [_address(v, keep) for v in (address, ctypes.addressof(arrs[0]),
                                         ctypes.addressof(arrs[1]), iw, w)]


def _node_dims(ocp) -> tuple[int, ...]:
    """dims of mpfc_linearize_nodes: (N, nx, nu, np, nr, n, m, ith, ig, adm, off_v, nv,
    off_p, npos)."""
    L, cost = ocp.layout, ocp.cost
    red = cost.redundancy
    return (ocp.N, ocp.nx, ocp.nu, ocp.n_param, cost.n_res_state, L.n, L.m, L.theta,
            L.gamma if L.admittance else 0, int(L.admittance), red.velocity_row,
            red.n_velocity, red.posture_row, red.n_posture)


def _compiled(solver, route: bool):
    """The compiled library when ``route`` (the solver's QP route) and every piece of the
    preparation is compiled and the cost has no force row of (3.31), else None."""
    kernel, cost = solver.ocp.model.kernel, solver.ocp.cost
    if not (route and kernel.compiled and cost.compiled_residuals is not None
            and not cost.force_residual):
        return None
    return preparation_library()


class _Preparation:
    """The shift (mpfc_rti_shift into the plan buffers), then, in :meth:`prepare`, the path
    terms at the shifted nodes and one compiled preparation call (``_prepare_fn``, -100: the
    linearization failed)."""

    def _shift(self) -> None:
        if self._shift_fn(self._dims, self._shift_args) != 0:
            raise RuntimeError("the compiled model step failed (mpfc_rti_shift)")

    def prepare(self) -> None:
        """The QP of the next sample prepared at the last ``shift``'s plan (the solver's
        buffers)."""
        T = self._T
        for i, term in enumerate(self._path_terms(self.theta)):  # at the nodes 1..N
            T[i] = term
        if self._prepare_fn(self._dims, self._scal, self._prepare_args) == -100:
            raise RuntimeError("the compiled linearization failed "
                               f"({self._prepare_fn.__name__})")


class RtiPreparation(_Preparation):
    """The shift and the preparation of ``RtiSolver`` in two C calls on the buffers of its
    condenser, cost, kernel and DAQP workspace. ``available`` False: some piece is not
    compiled (or the cost has the force row of (3.31)); RtiSolver prepares step by step."""

    def __init__(self, solver):
        ocp, cond, qp = solver.ocp, solver.condenser, solver.qp
        lib = _compiled(solver, solver.fused)
        self.available = lib is not None
        if lib is None:
            return
        L, N, nx, nu, cost = ocp.layout, ocp.N, ocp.nx, ocp.nu, ocp.cost
        self._path_terms = cost.path_terms
        b = cond.buffers
        self.X, self.W, self.p = np.zeros((N + 1, nx)), np.zeros((N, nu)), np.zeros(ocp.n_param)
        self.theta = np.zeros(N)
        self._Xn, self._Qn = np.zeros((N, nx)), np.zeros((N, L.n))
        self._y, self._Jy = np.zeros((N, L.m)), np.zeros((N, L.m, L.n))  # h(q), dh/dq
        res = cost.compiled_residuals.c_buffers()
        self._T = res["T"]
        work = qp.c_workspace
        step, lin = ocp.model.kernel.compiled_functions
        keep = []  # every buffer the C code sees stays referenced here

        def ptr(x):
            return _address(x, keep)

        shift_ptrs = [ptr(self.X), ptr(self.W), ptr(self.p), ptr(b["Xplan"]), ptr(b["Wf"]),
                      ptr(self.theta), *_entry(step, keep)]
        upd, _, wk, prob, _ = (h.value for h in work.c_handles())
        fac = work.factorizer
        keep.append(fac.offsets)
        prep_ptrs = [  # a[0..47] of mpfc_rti_prepare
            ptr(b["Xplan"]), ptr(b["Wf"]), ptr(self.p),                       # 0-2 plan, p
            *_entry(lin, keep),                                               # 3-7 kernel
            ptr(self._Qn), ptr(self._Xn), ptr(b["A"]), ptr(b["B"]),           # 8-11
            ptr(self._y), ptr(self._Jy), ptr(b["c"]), ptr(b["dW_ref"]),       # 12-15
            ptr(b["Wref_p"]),                                                 # 16
            ptr(res["T"]), ptr(res["sw"]), ptr(res["sv"]), ptr(res["sp"]),    # 17-20 cost
            ptr(res["qp"]), ptr(b["r"]), ptr(b["Jr"]),                        # 21-23
            ptr(b["Jp"]), ptr(b["R"]), ptr(b["M"]), ptr(b["JM"]), ptr(b["H"]),  # 24-28
            ptr(b["b0"]), ptr(b["bE"]), ptr(b["bP"]), ptr(b["r0"]),           # 29-32
            ptr(b["coupled"]),                                                # 33
            ptr(work.H), ptr(work.A), ptr(qp.lam), ptr(qp.shift_rows),        # 34-37 DAQP
            ptr(work.sense), upd, wk, prob, work.work_sense,                  # 38-42
            ptr(b["p_prep"]),                                                 # 43
            ctypes.addressof(fac.offsets), ptr(work.blower), ptr(work.bupper),  # 44-46
            ptr(fac.scratch)]                                                 # 47
        dims = (*_node_dims(ocp), work.sense_offset, int(cond.backward))
        self._dims = (ctypes.c_int * len(dims))(*dims)
        self._scal = (ctypes.c_double * 2)(2.0 * ocp.s.period_s, ocp.s.theta_final)
        self._shift_args = (ctypes.c_void_p * len(shift_ptrs))(*shift_ptrs)
        self._prepare_args = (ctypes.c_void_p * len(prep_ptrs))(*prep_ptrs)
        self._keep = keep
        self._shift_fn, self._prepare_fn = lib.mpfc_rti_shift, lib.mpfc_rti_prepare
        self._Xplan, self._Wf = b["Xplan"], b["Wf"]

    def shift(self, X: np.ndarray, W: np.ndarray,
              p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plan (X, W) shifted (new arrays), the plan :meth:`prepare` linearizes at with
        the parameters p."""
        self.X[...], self.W[...], self.p[...] = X, W, p
        self._shift()
        return self._Xplan.copy(), self._Wf.reshape(W.shape).copy()


class SparsePreparation(_Preparation):
    """The Riccati path's shift and preparation (RtiSolver._prepare_sparse after ocp.shift
    and ocp.linearize) in two C calls around the path terms: mpfc_rti_shift into the sparse
    QP's plan buffers, then mpfc_sparse_linearize (the same compiled model, residuals and
    stage data, so the same numbers to the bit). ``available`` False: some piece is not
    compiled, or the cost has the force row of (3.31); RtiSolver prepares step by step."""

    def __init__(self, solver):
        ocp, rq = solver.ocp, solver.riccati
        lib = _compiled(solver, solver.sparse)
        self.available = lib is not None
        if lib is None:
            return
        L, N, nx, nu, cost = ocp.layout, ocp.N, ocp.nx, ocp.nu, ocp.cost
        sp = solver._sparse
        self._path_terms = cost.path_terms
        self.X, self.W = np.zeros((N + 1, nx)), np.zeros((N, nu))
        self.theta = np.zeros(N)
        nb = nu + ocp.n_param
        self.Xn, self.A, self.B = np.zeros((N, nx)), np.zeros((N, nx, nx)), np.zeros((N, nx, nb))
        self.y, self.Jy, self.Qn = np.zeros((N, L.m)), np.zeros((N, L.m, L.n)), np.zeros((N, L.n))
        self.r, self.Jr = np.zeros((N, cost.n_res_state)), np.zeros((N, cost.n_res_state, nx))
        res = cost.compiled_residuals.c_buffers()
        self._T = res["T"]
        keep = []

        def d(x):
            return _address(x, keep)

        step, lin = ocp.model.kernel.compiled_functions
        shift_ptrs = [d(self.X), d(self.W), d(sp["p"]), d(sp["X"]), d(sp["W"]), d(self.theta),
                      *_entry(step, keep)]
        # mpfc_sparse_prepare's pointers (RtiSolver._bind_sparse) with this linearization's
        sparse = list(solver._sparse_args)
        for i, v in ((0, self.A), (1, self.B), (2, self.Xn), (6, self.r), (7, self.Jr)):
            sparse[i] = d(v)
        self._sparse_args = (ctypes.c_void_p * len(sparse))(*sparse)
        lin_ptrs = [d(sp["X"]), d(sp["W"]), d(sp["p"]), *_entry(lin, keep),
                    d(self.Qn), d(self.Xn), d(self.A), d(self.B), d(self.y), d(self.Jy),
                    d(res["T"]), d(res["sw"]), d(res["sv"]), d(res["sp"]), d(res["qp"]),
                    d(self.r), d(self.Jr),
                    ctypes.cast(rq.prepare_fn, ctypes.c_void_p).value,
                    ctypes.addressof(solver._sparse_dims), ctypes.addressof(self._sparse_args)]
        self._dims = (ctypes.c_int * 15)(*_node_dims(ocp), 0)
        self._scal = (ctypes.c_double * 2)(2.0 * ocp.s.period_s, ocp.s.theta_final)
        self._shift_args = (ctypes.c_void_p * len(shift_ptrs))(*shift_ptrs)
        self._prepare_args = (ctypes.c_void_p * len(lin_ptrs))(*lin_ptrs)
        self._keep = keep
        self._shift_fn, self._prepare_fn = lib.mpfc_rti_shift, lib.mpfc_sparse_linearize
        self._p, self._Xs, self._Ws = sp["p"], sp["X"], sp["W"]

    def shift(self, X: np.ndarray, W: np.ndarray,
              p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plan (X, W) shifted (new arrays), the plan :meth:`prepare` linearizes at with
        the parameters p."""
        self.X[...], self.W[...], self._p[...] = X, W, p
        self._shift()
        return self._Xs.copy(), self._Ws.copy()
