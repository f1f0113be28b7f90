"""Real-time iteration (RTI) for the same OCP object: one Gauss-Newton SQP step a sample.

Preparation (after u_k is sent, before the next measurement): linearize the multiple-
shooting problem at the shifted plan (X, W) in one compiled call (ocp.linearize: exact
derivatives of the same F), dx_{k+1} = A_k dx_k + B_k dw_k + c_k + P_k dp, and condense it
in the inputs: dX = G dW + E dx_0 + S + S_p dp. The Gauss-Newton Hessian
H = 2 period (G^T Jr^T Jr G + R) and the affine parts of the gradient and of
the state bounds are precomputed.

Feedback (when x_0 and the force are measured): dx_0 = x_0 - X_0 and dp = p - p_prep shift
the gradient and the bounds (matrix-vector products), and the condensed QP
min 1/2 dW^T H dW + b^T dW  s.t.  l <= [G; I] dW <= u  is solved. w_0 = W_0 + dW_0.

The QP: first the equality-constrained QP on a guessed active set (the previous sample's,
shifted by one node; then the empty set), changed a few times as a primal active-set
method would (release the bound of the most negative multiplier, add the most violated
bound), and accepted only when it passes the KKT test (primal feasible, multipliers of the
right sign): then it is *the* optimum of the convex QP, as qpOASES's hot start finds it.
Otherwise Drake's Clarabel (or OSQP) solves the QP, held in one MathematicalProgram whose
coefficients are updated in place. Which way each sample took is counted in ``stats`` and
logged as the ``qp_path`` diagnostic.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions
from scipy.linalg import qr

from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.ocp.solution import QP_PATHS, OcpSolution, Solver

PRIMAL_TOL = 1e-9  # constraint violation accepted by the KKT test [rad, rad/s, N m]
MAX_SET_CHANGES = 6  # active-set changes tried before the library solver
ACTIVE_TOL = 1e-7  # distance to a bound below which a library solution's row is active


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
                 cold_iterations: int = 20):
        self.ocp = ocp
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self.n = N * nu
        self.cold_iterations = cold_iterations
        self.qp = LibraryQp(self.n, N * nx, qp_solver)
        self._prep: dict | None = None
        self._shifted: tuple | None = None
        self.last_feedback_s = 0.0
        self.last_preparation_s = 0.0
        self._x_lo = np.tile(ocp.x_lower, N)
        self._x_hi = np.tile(ocp.x_upper, N)
        self._w_lo = np.tile(ocp.w_lower, N)
        self._w_hi = np.tile(ocp.w_upper, N)
        self._R = np.tile(np.asarray(ocp.s.weights_r, dtype=float), N)
        self._Wref_p = np.tile(ocp.cost.input_reference_jacobian, (N, 1))  # dW_ref/dp
        # Active set of the last QP solution: rows of [G; I] at their lower / upper bound.
        m = N * nx + self.n
        self._active_lo = np.zeros(m, dtype=bool)
        self._active_hi = np.zeros(m, dtype=bool)
        self.stats = dict.fromkeys(QP_PATHS, 0)
        self.last_qp_path = -1
        _ = ocp.model.kernel  # compile (or load) the horizon model now, not in the first sample

    # -- preparation ----------------------------------------------------------------------
    def prepare(self, X: np.ndarray, W: np.ndarray, p: np.ndarray) -> None:
        """Linearize at (X, W) with the parameters p and condense."""
        start = time.perf_counter()
        ocp = self.ocp
        N, nx, nu, n = ocp.N, ocp.nx, ocp.nu, self.n
        Xn, A, B, r, Jr = ocp.linearize(X, W, p)  # (4.41b-d), (4.41e) linearized
        c = Xn - X[1:]
        # Rows of node k+1: [G | E | S | S_p] = A_k [previous rows] + [B_k e_k | 0 | c_k | P_k].
        ncol = n + nx + 1 + ocp.n_param
        M = np.zeros((N, nx, ncol))
        rows = np.zeros((nx, ncol))
        rows[:, n:n + nx] = np.eye(nx)
        for k in range(N):
            rows = A[k] @ rows
            rows[:, k * nu:(k + 1) * nu] += B[k, :, :nu]
            rows[:, n + nx] += c[k]
            rows[:, n + nx + 1:] += B[k, :, nu:]
            M[k] = rows
        JM = (Jr @ M).reshape(N * ocp.cost.n_res_state, ncol)  # Gauss-Newton, nodes 1..N
        if ocp.cost.force_residual:  # (3.31): the force row depends on the measured f, delta_0
            JM[:, n + nx + 1:] += np.tile(ocp.cost.residual_parameter_jacobian, (N, 1))
        JG, JE, JS, JP = JM[:, :n], JM[:, n:n + nx], JM[:, n + nx], JM[:, n + nx + 1:]
        two_dt = 2.0 * ocp.s.period_s
        H = two_dt * (JG.T @ JG + np.diag(self._R))
        L = two_dt * JG.T  # gradient = L (r + Jr dX_affine) + 2 dt R W
        Mf = M.reshape(N * nx, ncol)
        C = np.vstack([Mf[:, :n], np.eye(n)])
        r0 = r.ravel() + JS
        dW_ref = W.ravel() - self._Wref_p @ p  # input cost of (5.4)
        self._prep = {
            "X": X.copy(), "W": W.copy(), "p": np.array(p, dtype=float), "H": H,
            "b0": L @ r0 + two_dt * self._R * dW_ref,
            "bE": L @ JE, "bP": L @ JP - two_dt * self._R[:, None] * self._Wref_p,
            "C": C, "G": C[:N * nx],  # G: a view of the state rows of C = [G; I]
            "E": Mf[:, n:n + nx], "S": Mf[:, n + nx],
            "Sp": Mf[:, n + nx + 1:], "r0": r0, "JG": JG, "JE": JE, "JP": JP,
            # Rows that depend on dW (not the admittance's: the measured force drives it).
            "coupled": np.concatenate([np.any(Mf[:, :n] != 0.0, axis=1), np.ones(n, bool)]),
        }
        self.last_preparation_s = time.perf_counter() - start

    # -- the QP ---------------------------------------------------------------------------
    def _kkt(self, prep, b, lo, hi, act_lo, act_hi):
        """The equality-constrained QP on the active set (act_lo, act_hi) and its KKT test:
        (dW, None) if dW is the optimum of the inequality-constrained QP, else (None, change)
        with the classic active-set change: ("drop", row) for the multiplier of the most
        wrong sign, ("lo" | "hi", row) for the most violated bound, or None if singular.
        [H C^T; C 0] [dW; nu] = [-b; d] is solved by LU (more accurate than through H^-1:
        cond(H) reaches 1e8 with the force weights)."""
        H, n = prep["H"], self.n
        idx = np.flatnonzero(act_lo | act_hi)
        try:
            if idx.size == 0:
                dw = np.linalg.solve(H, -b)
            else:
                C = prep["C"][idx]
                m = idx.size
                K = np.zeros((n + m, n + m))
                K[:n, :n], K[:n, n:], K[n:, :n] = H, C.T, C
                sol = np.linalg.solve(K, np.concatenate([-b, np.where(act_hi[idx], hi[idx],
                                                                      lo[idx])]))
                dw, mult = sol[:n], sol[n:]
                signed = np.where(act_hi[idx], 1.0, -1.0) * mult
                worst = int(np.argmin(signed))
                if signed[worst] < -1e-9 * max(1.0, float(np.max(np.abs(mult)))):
                    return None, ("drop", idx[worst])  # not optimal: release this bound
        except np.linalg.LinAlgError:
            return None, None
        Cdw = prep["C"] @ dw
        below, above = lo - Cdw, Cdw - hi
        i, j = int(np.argmax(below)), int(np.argmax(above))
        if max(below[i], above[j]) <= PRIMAL_TOL:
            return dw, None
        return None, ("lo", i) if below[i] >= above[j] else ("hi", j)

    def _solve_qp(self, prep, b, lo, hi) -> np.ndarray | None:
        N, nx, nu = self.ocp.N, self.ocp.nx, self.ocp.nu
        nxr = N * nx

        def shifted(mask):  # node k+1's rows become node k's; the last node repeats
            xs, ws = mask[:nxr].reshape(N, nx), mask[nxr:].reshape(N, nu)
            return np.concatenate([np.vstack([xs[1:], xs[-1:]]).ravel(),
                                   np.vstack([ws[1:], ws[-1:]]).ravel()])

        coupled = prep["coupled"]
        guesses = [(shifted(self._active_lo) & coupled, shifted(self._active_hi) & coupled)]
        if guesses[0][0].any() or guesses[0][1].any():
            guesses.append((np.zeros_like(coupled), np.zeros_like(coupled)))
        for act_lo, act_hi in guesses:
            act_lo, act_hi = act_lo.copy(), act_hi.copy()
            for _ in range(MAX_SET_CHANGES + 1):
                dw, change = self._kkt(prep, b, lo, hi, act_lo, act_hi)
                if dw is not None:
                    empty = not (act_lo.any() or act_hi.any())
                    self._count("unconstrained" if empty else "warm_active_set")
                    self._active_lo, self._active_hi = act_lo, act_hi
                    return dw
                if change is None:
                    break
                kind, row = change
                if kind == "drop":
                    act_lo[row] = act_hi[row] = False
                elif not coupled[row]:
                    break  # a bound dW cannot move: left to the library solver
                else:
                    (act_lo if kind == "lo" else act_hi)[row] = True
        dw, duals = self.qp.solve(prep["H"], b, prep["G"], lo[:nxr], hi[:nxr], lo[nxr:],
                                  hi[nxr:])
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
        """The library solution's active rows, reduced to linearly independent ones (largest
        multipliers first; e.g. theta >= theta_min and theta' >= 0 at rest are one
        condition on v_0), as the next sample's guess."""
        C = prep["C"]
        Cdw = C @ dw
        at_lo = (Cdw - lo < ACTIVE_TOL) & prep["coupled"]
        at_hi = (hi - Cdw < ACTIVE_TOL) & prep["coupled"]
        rows = np.flatnonzero(at_lo | at_hi)
        keep = np.zeros(C.shape[0], dtype=bool)
        if rows.size:
            weighted = C[rows] * (duals[rows] + 1e-12)[:, None]
            _, R, piv = qr(weighted.T, mode="economic", pivoting=True)
            diag = np.abs(np.diag(R))
            rank = int(np.sum(diag > 1e-9 * diag[0])) if diag.size and diag[0] > 0 else 0
            keep[rows[piv[:rank]]] = True
        self._active_lo, self._active_hi = at_lo & keep, at_hi & keep

    # -- feedback -------------------------------------------------------------------------
    def feedback(self, x0: np.ndarray, p: np.ndarray):
        """One QP with the measured x0 and parameters p; returns (X, W, ok, cost)."""
        prep = self._prep
        ocp = self.ocp
        X, W = prep["X"], prep["W"]
        dx0 = x0 - X[0]
        dp = p - prep["p"]
        b = prep["b0"] + prep["bE"] @ dx0 + prep["bP"] @ dp
        affine = prep["E"] @ dx0 + prep["S"] + prep["Sp"] @ dp
        Xs, Wf = X[1:].ravel(), W.ravel()
        lo = np.concatenate([self._x_lo - Xs - affine, self._w_lo - Wf])  # (4.41f, g)
        hi = np.concatenate([self._x_hi - Xs - affine, self._w_hi - Wf])
        dw = self._solve_qp(prep, b, lo, hi)
        if dw is None:
            return X, W, False, np.nan
        W_new = (Wf + dw).reshape(W.shape)
        dX = prep["G"] @ dw + affine
        X_new = np.vstack([x0, X[1:] + dX.reshape(X[1:].shape)])
        # The Gauss-Newton model of the OCP cost (4.41a) at the new plan.
        res = prep["r0"] + prep["JG"] @ dw + prep["JE"] @ dx0 + prep["JP"] @ dp
        dW_ref = W_new.ravel() - self._Wref_p @ p
        cost = ocp.s.period_s * (float(res @ res) + float(self._R @ dW_ref ** 2))
        return X_new, W_new, True, cost

    # -- the solver interface of the NMPC block ---------------------------------------------
    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """ocp.shift; for the plan of the last solve (and its p) the one already computed."""
        cached = self._shifted
        if (cached is not None and cached[0] is X and cached[1] is W
                and np.array_equal(cached[2], p)):
            return cached[3], cached[4]
        return self.ocp.shift(X, W, p)

    def solve(self, x0: np.ndarray, p: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        """One real-time iteration from the measured x0 with parameters p (cold: Gauss-Newton
        iterated to convergence), then the preparation of the next sample."""
        prep = self._prep
        prepared = (prep is not None and not cold and np.array_equal(prep["X"], X_guess)
                    and np.array_equal(prep["W"], W_guess))
        if not prepared:
            self.prepare(X_guess, W_guess, p)
        start = time.perf_counter()
        X, W, ok, cost = self.feedback(x0, p)
        self.last_feedback_s = time.perf_counter() - start
        iterations = 1
        if cold and ok:
            # No previous plan: iterate the Gauss-Newton step to convergence once.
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
        # Preparation for the next sample, at the plan the NMPC block will pass back.
        self._shifted = None
        if ok:
            Xs, Ws = self.ocp.shift(X, W, p)
            self._shifted = (X, W, np.array(p, dtype=float), Xs, Ws)
            self.prepare(Xs, Ws, p)
        return OcpSolution(X, W, ok, cost if ok else np.nan, iterations,
                           "solved" if ok else "qp_failed")
