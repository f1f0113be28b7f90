"""Real-time iteration (RTI) for the same OCP object: one Gauss-Newton SQP step a sample.

Preparation (after u_k is sent, before the next measurement): linearize the multiple-
shooting problem at the shifted plan (X, W) in one compiled call (ocp.linearize: exact
derivatives of the same F), dx_{k+1} = A_k dx_k + B_k dw_k + c_k + P_k dp, and condense it
in the inputs, dX = G dW + E dx_0 + S + S_p dp, in compiled C (solvers/condensing.py): the
Gauss-Newton Hessian H = 2 period (G^T Jr^T Jr G + R) and the affine parts of the gradient
and of the state bounds; H and G are handed to the QP solver, which factorizes them now.

Feedback (when x_0 and the force are measured): dx_0 = x_0 - X_0 and dp = p - p_prep shift
the gradient and the bounds (one compiled call), and the condensed QP
min 1/2 dW^T H dW + b^T dW  s.t.  l <= [I; G] dW <= u  is solved by DAQP (solvers/qp.py), a
dual active-set method hot-started from the previous sample's active set shifted by one
node (then cold): its answer is *the* optimum of the convex QP, as qpOASES's hot start
finds it. If DAQP fails, Drake's Clarabel (or OSQP) solves the QP, held in one
MathematicalProgram whose coefficients are updated in place. Which way each sample took
is counted in ``stats`` and logged as the ``qp_path`` diagnostic (unconstrained: the
optimum has no active bound; warm_active_set: DAQP with active bounds; library: Clarabel,
or on the Riccati path the active set failed and the QP, condensed, was solved
from cold by DAQP, else Clarabel).

The Riccati path (horizons longer than DAQP_MAX_HORIZON, and any horizon with
``sparse=True``: solvers/riccati.py) condenses nothing: the preparation writes each stage's
Q_k = 2 period Jr_k^T Jr_k and gradient, the feedback shifts them by dx_0 and dp and solves
the sparse QP by an active set of Riccati passes, three compiled calls.
"""

from __future__ import annotations

import ctypes
import time

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions
from scipy.linalg import qr

from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.ocp.solution import QP_PATHS, OcpSolution, Solver
from mpfc_drake.solvers.condensing import QP_INF, Condenser, NumpyCondenser
from mpfc_drake.solvers.preparation import RtiPreparation, SparsePreparation, preparation_library
from mpfc_drake.solvers.qp import DaqpQp
from mpfc_drake.solvers.riccati import RiccatiQp, riccati_available

#: Longest horizon condensed (in C) and solved by DAQP, whose costs grow as N^3; longer ones
#: are solved by the Riccati recursion, O(N) (benchmarks/bench_rti_breakdown.py).
DAQP_MAX_HORIZON = 20
#: Passes of the Riccati path's active set at a short horizon (``sparse=True``, N <=
#: DAQP_MAX_HORIZON) from the shifted active set before its fallback, the compiled condensing
#: and DAQP from cold (no second try from an empty one). On the seven joints at N = 10 the
#: passes cost less than condensing the 80-input QP and DAQP's factorization of it
#: (benchmarks/bench_rti_breakdown.py), but where the commands act late (the LCM loop, a
#: missed deadline) the active set can fail to converge, and the fallback then costs about
#: one condensed update.
SHORT_MAX_PASSES = 8
ACTIVE_TOL = 1e-7  # distance to a bound below which a library solution's row is active


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    """np.array_equal for two float arrays, with fewer Python calls."""
    return a.shape == b.shape and bool((a == b).all())


class LibraryQp:
    """The condensed QP in one Drake MathematicalProgram, built once, coefficients updated."""

    def __init__(self, n: int, m_state: int, solver: str):
        prog = MathematicalProgram()
        self.dw = prog.NewContinuousVariables(n, "dw")
        self._cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), self.dw, is_convex=True)
        self._lin = prog.AddLinearConstraint(np.zeros((m_state, n)), np.full(m_state, -np.inf),
                                             np.full(m_state, np.inf), self.dw)
        self._box = prog.AddBoundingBoxConstraint(np.zeros(n), np.zeros(n), self.dw)
        self.prog = prog
        self.options = SolverOptions()
        if solver == "osqp":
            self.solver = OsqpSolver()
            sid = OsqpSolver.id()
            for key, value in (("eps_abs", 1e-9), ("eps_rel", 1e-9), ("polishing", 1),
                               ("max_iter", 20000), ("verbose", 0), ("adaptive_rho", 1)):
                self.options.SetOption(sid, key, value)
        elif solver == "clarabel":
            self.solver = ClarabelSolver()
        else:
            raise ValueError(f"controller.qp_solver: {solver!r} is not osqp | clarabel")

    def solve(self, H, b, G, lo_x, hi_x, lo_w, hi_w):
        """(dW, |multipliers| of the rows of [G; I]), or (None, None) if the solve failed."""
        self._cost.evaluator().UpdateCoefficients(H, b)
        self._lin.evaluator().UpdateCoefficients(G, lo_x, hi_x)
        self._box.evaluator().set_bounds(lo_w, hi_w)
        result = self.solver.Solve(self.prog, None, self.options)
        if not result.is_success():
            return None, None
        try:
            duals = np.abs(np.concatenate([result.GetDualSolution(self._lin),
                                           result.GetDualSolution(self._box)]))
        except RuntimeError:
            duals = np.ones(G.shape[0] + G.shape[1])
        return result.GetSolution(self.dw), duals


class RtiSolver(Solver):
    """Gauss-Newton real-time iteration on a condensed QP."""

    name = "rti"

    def __init__(self, ocp: PathFollowingOcp, qp_solver: str = "clarabel",
                 cold_iterations: int = 20, sparse: bool | None = None):
        """``sparse``: the Riccati path (True) or the condensed one (False); None: Riccati
        for horizons longer than DAQP_MAX_HORIZON (when a C compiler is there). At short
        horizons the Riccati path is the faster update on long states (the seven joints) but
        the condensed QP the steadier one when commands act late (docs/solvers.md)."""
        self.ocp = ocp
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self.n = N * nu
        self.cold_iterations = cold_iterations
        # Short horizons: the condensed QP (compiled condensing, DAQP); long horizons: Riccati.
        if sparse is None:
            sparse = N > DAQP_MAX_HORIZON
        self.sparse = sparse and riccati_available()
        self.riccati = RiccatiQp(N, nx, nu, ocp.n_param) if self.sparse else None
        # A short sparse horizon: a bounded number of passes, then the compiled condensing.
        self._short_sparse = self.sparse and N <= DAQP_MAX_HORIZON
        if self._short_sparse:
            self.riccati.max_passes = SHORT_MAX_PASSES
        self._sparse: dict[str, np.ndarray] = {}  # the sparse path's buffers
        self.qp_library = LibraryQp(self.n, N * nx, qp_solver)
        self._prep: dict | None = None
        self._shifted: tuple | None = None
        #: Leave the next sample's preparation to prepare_pending (a real-time loop runs it
        #: after sending u: the measurement-to-u latency is then the feedback phase alone).
        self.defer_preparation = False
        self._pending: RtiPreparation | SparsePreparation | tuple | None = None
        self.last_feedback_s = 0.0
        self.last_preparation_s = 0.0
        self._x_lo = np.tile(ocp.x_lower, N)
        self._x_hi = np.tile(ocp.x_upper, N)
        self._w_lo = np.tile(ocp.w_lower, N)
        self._w_hi = np.tile(ocp.w_upper, N)
        self._R = np.tile(np.asarray(ocp.s.weights_r, dtype=float), N)
        self._Wref_p = np.tile(ocp.cost.input_reference_jacobian, (N, 1))  # dW_ref/dp
        self._Rd = 2.0 * ocp.s.period_s * self._R.reshape(N, nu)  # the sparse QP's R_k
        if self.sparse:
            self._bind_sparse()
        self.condenser = (NumpyCondenser if self.sparse and not self._short_sparse
                          else Condenser)(
            N, nx, nu, ocp.n_param, ocp.cost.n_res_state, self._R, self._Wref_p,
            ocp.cost.residual_parameter_jacobian, ocp.s.period_s)
        # Compiled condensing and DAQP's C API: the feedback phase is one C call on shared
        # buffers (Condenser.feedback_solve); else its steps one by one.
        buffers = None if self.sparse else self.condenser.qp_buffers()
        self.qp = DaqpQp(self.n, N * nx, nu, nx, buffers)
        self.fused = buffers is not None and self.qp.c_workspace is not None
        if self.fused:
            self.condenser.bind_daqp(self.qp.c_workspace, self._x_lo, self._x_hi, self._w_lo,
                                     self._w_hi)
        self.stats = dict.fromkeys(QP_PATHS, 0)
        self.last_qp_path = -1
        # The shift and preparation in two C calls (solvers/preparation.py), built once DAQP has
        # been set up and has solved (None: not yet; False: not available).
        self._fast: RtiPreparation | None | bool = None if self.fused else False
        self._fast_prep: dict | None = None
        # The Riccati path's shift and preparation in two C calls (None: not built yet).
        self._sparse_fast: SparsePreparation | None | bool = None if self.sparse else False
        self._sparse_fast_prep: dict | None = None
        _ = ocp.model.kernel  # compile (or load) the horizon model now, not in the first sample
        if self.fused:
            preparation_library()  # and the compiled preparation the first solve sets up

    # -- preparation ----------------------------------------------------------------------
    def prepare(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> None:
        """Linearize at (X, W) with the parameters p, condense (solvers/condensing.py) and pass
        H and G to the QP solver."""
        start = time.perf_counter()
        ocp = self.ocp
        Xn, A, B, r, Jr = ocp.linearize(X, W, p)  # (4.41b-d), (4.41e) linearized
        if self.sparse:
            self._prepare_sparse(X, W, p, Xn, A, B, r, Jr)
            self.last_preparation_s = time.perf_counter() - start
            return
        dW_ref = W.ravel() - self._Wref_p @ p  # input cost of (5.4)
        prep = self.condenser.prepare(A, B, Xn - X[1:], Jr, r, dW_ref)
        prep["G"] = prep["M"][:, :self.n]
        prep["X"], prep["W"], prep["p"] = X.copy(), W.copy(), np.array(p, dtype=float)
        prep["Xs"], prep["Wf"] = prep["X"][1:].ravel(), prep["W"].ravel()
        self.qp.set_matrices(prep["H"], prep["G"])
        prep["sense"] = self.qp.warm_sense(prep["coupled"])  # the last QP's set, shifted
        if self.fused:
            self.qp.stage_sense(prep["sense"])
            self.condenser.set_plan(prep["X"], prep["W"], prep["p"])
        self._prep = prep
        self.last_preparation_s = time.perf_counter() - start

    def _bind_sparse(self) -> None:
        """The sparse path's buffers and the pointer arrays of its two compiled calls
        (solvers/riccati.py: mpfc_sparse_prepare, mpfc_sparse_feedback)."""
        ocp, inp = self.ocp, self.riccati.inputs
        N, nx, nu, n_p = ocp.N, ocp.nx, ocp.nu, ocp.n_param
        inp["Rd"][...] = self._Rd
        sp = self._sparse = {
            "qb": np.zeros((N, nx)), "qP": np.zeros((N, nx, n_p)), "c": np.zeros((N, nx)),
            "Bp": np.zeros((N, nx, n_p)), "dW_ref": np.zeros((N, nu)),
            "dW_now": np.zeros((N, nu)), "coupled": np.ones((N, nu + nx), dtype=bool),
            "Rpj": np.ascontiguousarray(ocp.cost.residual_parameter_jacobian, dtype=float),
            "WrefP": np.ascontiguousarray(self._Wref_p, dtype=float),
            "X": np.zeros((N + 1, nx)), "W": np.zeros((N, nu)), "p": np.zeros(n_p)}
        self._sparse_seen: list = [None] * 8
        self._two_dt = ctypes.c_double(2.0 * ocp.s.period_s)
        self._sparse_dims = (ctypes.c_int * 5)(N, nx, nu, n_p, ocp.cost.n_res_state)
        fixed = [sp["Rpj"], sp["WrefP"], self._w_lo, self._w_hi, self._x_lo, self._x_hi,
                 inp["A"], inp["B"], inp["Q"], sp["qb"], sp["qP"], sp["c"], sp["Bp"],
                 sp["coupled"], sp["dW_ref"], inp["lo"], inp["hi"]]
        self._sparse_args = (ctypes.c_void_p * 25)(
            None, None, None, sp["X"].ctypes.data, sp["W"].ctypes.data, sp["p"].ctypes.data,
            None, None, *(v.ctypes.data for v in fixed))
        fixed = [sp["Bp"], sp["c"], sp["qP"], sp["qb"], sp["WrefP"], sp["dW_ref"], inp["Rd"],
                 inp["dx0"], inp["c"], inp["q"], inp["rg"], sp["dW_now"]]
        self._sparse_feedback_args = (ctypes.c_void_p * 15)(
            None, sp["X"].ctypes.data, None, *(v.ctypes.data for v in fixed))

    def _prepare_sparse(self, X, W, p, Xn, A, B, r, Jr) -> None:
        """The stage data of the sparse QP (solvers/riccati.py) written into its inputs in one
        compiled call (mpfc_sparse_prepare): Q_k = 2 period Jr^T Jr and the gradient's parts,
        per node; nothing is condensed."""
        sp, args = self._sparse, self._sparse_args
        sp["X"][...], sp["W"][...], sp["p"][...] = X, W, p  # the plan, held until the next
        seen = self._sparse_seen  # the linearization's buffers (the same arrays every call)
        for i, v in ((0, A), (1, B), (2, Xn), (6, r), (7, Jr)):
            if v is not seen[i]:
                v = np.ascontiguousarray(v, dtype=float)
                seen[i], args[i] = v, v.ctypes.data
        self.riccati.prepare_fn(self._sparse_dims, self._two_dt, args)
        self._prep = self._sparse_prep_dict(seen[6], seen[7])

    def _sparse_prep_dict(self, r: np.ndarray, Jr: np.ndarray) -> dict:
        """The sparse path's preparation dict: the plan, the stage data on the Riccati QP's
        and the sparse path's buffers, and the linearization's residuals r and Jacobians Jr."""
        inp, sp = self.riccati.inputs, self._sparse
        return {"X": sp["X"], "W": sp["W"], "p": sp["p"], "A": inp["A"], "B": inp["B"],
                "c": sp["c"], "r": r, "Jr": Jr, "coupled": sp["coupled"],
                "dW_ref": sp["dW_ref"]}

    def _feedback_sparse(self, x0: np.ndarray, p: np.ndarray):
        """feedback for the sparse QP: the Riccati active set, else the dense path."""
        prep, ocp, sp = self._prep, self.ocp, self._sparse
        N, nu, dt = ocp.N, ocp.nu, ocp.s.period_s
        X, W = prep["X"], prep["W"]
        rq = self.riccati
        x0 = np.ascontiguousarray(x0, dtype=float)
        dp = p - prep["p"]
        args = self._sparse_feedback_args
        args[0], args[2] = x0.ctypes.data, dp.ctypes.data  # args[1]: the plan X
        rq.feedback_fn(self._sparse_dims, args)  # dx0, c, q, rg and dW_ref of this x0, p
        dW_ref = sp["dW_now"]
        out = None
        tries = (rq.shifted_active_set(prep["coupled"]),) + (() if self._short_sparse
                                                             else (None,))
        for act in tries:
            if act is None:
                act = np.zeros_like(rq.act)
            out = rq.solve_inputs(act, prep["coupled"])
            if out is not None:
                break
        if out is None:
            rq.forget()
            return self._feedback_dense_fallback(x0, p)
        dX, dW = out
        self._count("warm_active_set" if np.any(rq.act) else "unconstrained")
        X_new, W_new = X + dX, W + dW
        X_new[0] = x0
        res = prep["r"] + np.einsum("kij,kj->ki", prep["Jr"], dX[1:])
        res += ocp.cost.residual_parameter_jacobian @ dp
        R = self._R.reshape(N, nu)
        cost = dt * (float(np.sum(res ** 2)) + float(np.sum(R * (W_new - W + dW_ref) ** 2)))
        return X_new, W_new, True, cost

    def _feedback_dense_fallback(self, x0: np.ndarray, p: np.ndarray):
        """The sparse QP condensed (compiled up to DAQP_MAX_HORIZON, numpy beyond) and
        solved from cold: by DAQP, else by the library solver (Drake's Clarabel on the dense
        G took ~260 ms at N = 80, DAQP a few)."""
        prep = self._prep
        X, W = prep["X"], prep["W"]
        dense = self.condenser.prepare(prep["A"], prep["B"], prep["c"], prep["Jr"], prep["r"],
                                       W.ravel() - self._Wref_p @ prep["p"])
        dense["G"] = dense["M"][:, :self.n]
        dx0, dp = x0 - X[0], p - prep["p"]
        Xs, Wf = X[1:].ravel(), W.ravel()
        b, affine, lo, hi = self.condenser.feedback(dense, dx0, dp, Xs, Wf, self._x_lo,
                                                    self._x_hi, self._w_lo, self._w_hi)
        qp = self.qp
        qp.set_matrices(dense["H"], dense["G"])
        qp.forget()
        dw, _ = qp.solve(b, lo, hi, np.zeros(qp.m, dtype=np.int32))
        if dw is not None:
            self._count("library")
            self._seed_riccati(qp.lam, prep["coupled"])
        else:
            dw = self._solve_library(dense, b, lo, hi)
        if dw is None:
            return X, W, False, np.nan
        X_new, W_new, cost = self.condenser.finish(dense, dw, dx0, dp, p, affine, x0, Xs, Wf)
        return X_new, W_new, True, cost

    def _seed_riccati(self, lam: np.ndarray, coupled: np.ndarray) -> None:
        """The dense QP's active bounds (its multipliers' signs: > 0 upper) as the Riccati's
        active set, the next sample's warm start once shifted. Without it, the Riccati
        started the next sample from nothing again: at horizon 80 the start at rest (theta
        on its bound, theta' >= 0) took the dense path for 7 to 80 samples, ~10 ms each,
        depending on round-off."""
        N, nu, n = self.ocp.N, self.ocp.nu, self.n
        act = np.concatenate([np.sign(lam[:n]).reshape(N, nu),
                              np.sign(lam[n:]).reshape(N, -1)], axis=1)
        self.riccati.act[...] = np.where(coupled, act, 0)

    # -- the QP ---------------------------------------------------------------------------
    def _solve_qp(self, prep, b, lo, hi, warm: bool = True) -> np.ndarray | None:
        """dW of the condensed QP, bounds ``lo``, ``hi`` on [I; G] dW (inputs first): DAQP
        from the shifted active set (unless ``warm`` is False: it failed already), then
        cold, else the library solver."""
        qp = self.qp
        for sense in ((prep["sense"], None) if warm else (None,)):
            if sense is None:
                qp.forget()
                sense = np.zeros(qp.m, dtype=np.int32)
            dw, _ = qp.solve(b, lo, hi, sense)
            if dw is not None:
                self._count("warm_active_set" if np.any(qp.lam) else "unconstrained")
                return dw
        return self._solve_library(prep, b, lo, hi)

    def _solve_library(self, prep, b, lo, hi) -> np.ndarray | None:
        """The condensed QP by Drake's Clarabel (or OSQP); its active set the next guess."""
        n = self.n
        unbounded = np.abs(lo) >= QP_INF
        lo_i = np.where(unbounded, -np.inf, lo)
        hi_i = np.where(np.abs(hi) >= QP_INF, np.inf, hi)
        dw, duals = self.qp_library.solve(prep["H"], b, prep["G"], lo_i[n:], hi_i[n:],
                                          lo_i[:n], hi_i[:n])
        if dw is None:
            self._count("failed")
            return None
        self._count("library")
        self._remember_active_set(prep, dw, duals, lo, hi)
        return dw

    def _count(self, path: str) -> None:
        self.stats[path] += 1
        self.last_qp_path = QP_PATHS.index(path)

    def _remember_active_set(self, prep, dw, duals, lo, hi) -> None:
        """The library solution's active rows (of [I; G]), reduced to linearly independent
        ones (largest multipliers first; e.g. theta >= theta_min and theta' >= 0 at rest are
        one condition on v_0), as the next sample's warm start."""
        n = self.n
        C = np.vstack([np.eye(n), prep["G"]])
        duals = np.concatenate([duals[len(duals) - n:], duals[:len(duals) - n]])  # inputs 1st
        Cdw = C @ dw
        coupled = np.concatenate([np.ones(n, bool), prep["coupled"] != 0])
        at_lo = (Cdw - lo < ACTIVE_TOL) & coupled
        at_hi = (hi - Cdw < ACTIVE_TOL) & coupled
        rows = np.flatnonzero(at_lo | at_hi)
        keep = np.zeros(C.shape[0], dtype=bool)
        if rows.size:
            weighted = C[rows] * (duals[rows] + 1e-12)[:, None]
            _, R, piv = qr(weighted.T, mode="economic", pivoting=True)
            diag = np.abs(np.diag(R))
            rank = int(np.sum(diag > 1e-9 * diag[0])) if diag.size and diag[0] > 0 else 0
            keep[rows[piv[:rank]]] = True
        self.qp.lam[...] = np.where(at_hi & keep, 1.0, np.where(at_lo & keep, -1.0, 0.0))

    # -- feedback -------------------------------------------------------------------------
    def feedback(self, x0: np.ndarray, p: np.ndarray):
        """One QP with the measured x0 and parameters p; returns (X, W, ok, cost)."""
        if self.sparse:
            return self._feedback_sparse(x0, p)
        if self.fused:
            return self._feedback_fused(x0, p)
        prep = self._prep
        dx0 = x0 - prep["X"][0]
        dp = p - prep["p"]
        Xs, Wf = prep["Xs"], prep["Wf"]
        b, affine, lo, hi = self.condenser.feedback(prep, dx0, dp, Xs, Wf, self._x_lo,
                                                    self._x_hi, self._w_lo, self._w_hi)
        return self._solve_and_finish(prep, b, affine, lo, hi, dx0, dp, x0, p, warm=True)

    def _solve_and_finish(self, prep, b, affine, lo, hi, dx0, dp, x0, p, warm: bool):
        """The condensed QP (_solve_qp; (4.41f, g) in lo, hi) and the new plan from its dW:
        (X, W, ok, cost), cost the Gauss-Newton model of (4.41a); the prepared plan if the
        QP failed."""
        dw = self._solve_qp(prep, b, lo, hi, warm)
        if dw is None:
            return prep["X"].copy(), prep["W"].copy(), False, np.nan
        X_new, W_new, cost = self.condenser.finish(prep, dw, dx0, dp, p, affine, x0,
                                                   prep["Xs"], prep["Wf"])
        return X_new, W_new, True, cost

    def _feedback_fused(self, x0: np.ndarray, p: np.ndarray):
        """feedback as one C call (the gradient and bounds, DAQP from the shifted active
        set, the new plan); if DAQP fails there, the same QP cold, then the library."""
        prep, cond = self._prep, self.condenser
        cond.feedback_solve(x0, p)
        if self.qp.record_c_solve() == 1:
            self._count("warm_active_set" if self.qp.lam.any() else "unconstrained")
            X_new, W_new, cost = cond.plan()
            return X_new, W_new, True, cost
        b, affine, lo, hi, dx0, dp = cond.last_feedback()
        return self._solve_and_finish(prep, b, affine, lo, hi, dx0, dp, x0, p, warm=False)

    # -- the preparation in two C calls ----------------------------------------------------
    def _fast_preparation(self) -> RtiPreparation | bool:
        """The compiled shift-and-prepare (solvers/preparation.py) once DAQP's workspace is set
        up and has solved (its update starts from DAQP's own working set); else False."""
        if self._fast is None and self.qp.c_workspace.ready:
            fast = RtiPreparation(self)
            self._fast = fast if fast.available else False
        return self._fast or False

    def _prepared_buffers(self) -> dict:
        """The preparation's dict (as prepare() builds it) on the condenser's buffers, which
        the compiled preparation has just filled (one dict, its views made once)."""
        prep = self._fast_prep
        if prep is None:
            b, N, nu = self.condenser.buffers, self.ocp.N, self.ocp.nu
            prep = dict(self.condenser._prep)  # M, JM, H, b0, bE, bP, r0
            prep["G"] = prep["M"][:, :self.n]
            prep["X"], prep["W"], prep["p"] = b["Xplan"], b["Wf"].reshape(N, nu), b["p_prep"]
            prep["Xs"], prep["Wf"] = b["Xs"], b["Wf"]
            prep["sense"] = self.qp.c_workspace.sense  # staged by the C code
            prep["coupled"] = b["coupled"]  # 1.0 / 0.0 (read as != 0 by the fallbacks)
            self._fast_prep = prep
        return prep

    def _sparse_preparation(self) -> SparsePreparation | bool:
        """The Riccati path's compiled shift-and-prepare (solvers/preparation.py), else
        False (the step by step ocp.shift, ocp.linearize, _prepare_sparse)."""
        if self._sparse_fast is None:
            fast = SparsePreparation(self)
            self._sparse_fast = fast if fast.available else False
        return self._sparse_fast

    def _sparse_prepared(self, fast: SparsePreparation) -> dict:
        """The preparation's dict as _prepare_sparse builds it, on the buffers the compiled
        preparation has just filled (one dict, made once: its arrays are written in place)."""
        prep = self._sparse_fast_prep
        if prep is None:
            prep = self._sparse_fast_prep = self._sparse_prep_dict(fast.r, fast.Jr)
        return prep

    def prepare_pending(self) -> None:
        """RTI's preparation phase for the next sample, if the last solve left it pending
        (``defer_preparation``): the linearization at the shifted plan, the condensing and
        the QP's factorization, the same numbers whenever it runs before the next solve."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        start = time.perf_counter()
        try:
            if isinstance(pending, tuple):
                self.prepare(*pending)
            else:
                pending.prepare()
                self._prep = (self._prepared_buffers() if isinstance(pending, RtiPreparation)
                              else self._sparse_prepared(pending))
        except Exception:
            self._prep = None  # half-written buffers: the next solve prepares at its guess
            raise
        self.last_preparation_s = time.perf_counter() - start

    # -- the solver interface of the NMPC block ---------------------------------------------
    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """ocp.shift; for the plan of the last solve (and its p) the one already computed."""
        cached = self._shifted
        if (cached is not None and cached[0] is X and cached[1] is W
                and _equal(cached[2], p)):
            return cached[3], cached[4]
        return self.ocp.shift(X, W, p)

    def solve(self, x0: np.ndarray, p: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        """One real-time iteration from the measured x0 with parameters p (cold: Gauss-Newton
        iterated to convergence), then the preparation of the next sample."""
        self.prepare_pending()  # a deferred preparation the caller has not run yet
        prep = self._prep
        if cold:  # from nothing: no active set of an earlier solve (or run) either
            self.qp.forget()
            if self.riccati is not None:
                self.riccati.forget()
        prepared = (prep is not None and not cold and _equal(prep["X"], X_guess)
                    and _equal(prep["W"], W_guess))
        if not prepared:
            self.prepare(X_guess, W_guess, p)
        start = time.perf_counter()
        X, W, ok, cost = self.feedback(x0, p)
        self.last_feedback_s = time.perf_counter() - start
        iterations = 1
        if cold and ok and np.max(np.abs(W - W_guess)) >= 1e-8:
            # No previous plan: iterate the Gauss-Newton step to convergence once (not
            # when the guess was converged already: its first step below 1e-8).
            for _ in range(self.cold_iterations - 1):
                self.prepare(X, W, p)
                X2, W2, ok2, cost = self.feedback(x0, p)
                iterations += 1
                if not ok2:
                    break
                step = np.max(np.abs(W2 - W))
                X, W = X2, W2
                if step < 1e-8:
                    break
        # Preparation for the next sample, at the plan the NMPC block will pass back: the
        # shift now, the linearization and condensing now or (defer_preparation) when the
        # caller runs prepare_pending, after it has sent u.
        self._shifted = None
        if ok:
            fast = self._fast_preparation()
            sparse_fast = self._sparse_preparation()
            if fast:
                Xs, Ws = fast.shift(X, W, p)
                self._pending = fast
            elif sparse_fast:
                Xs, Ws = sparse_fast.shift(X, W, p)
                self._pending = sparse_fast
            else:
                Xs, Ws = self.ocp.shift(X, W, p)
                self._pending = (Xs, Ws, np.array(p, dtype=float))
            self._shifted = (X, W, np.array(p, dtype=float), Xs, Ws)
            if not self.defer_preparation:
                self.prepare_pending()
        return OcpSolution(X, W, ok, cost if ok else np.nan, iterations,
                           "solved" if ok else "qp_failed")
