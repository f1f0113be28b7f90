"""Real-time iteration (RTI) for the same OCP object: one Gauss-Newton SQP step a sample.

Preparation (after u_k is sent, before the next measurement): linearize the multiple-
shooting problem at the shifted plan (X, W) with Pinocchio's exact derivatives,
dx_{k+1} = A_k dx_k + B_k dw_k + c_k + P_k dp, and condense it in the inputs:
dX = G dW + E dx_0 + S + S_p dp. The Gauss-Newton Hessian H = 2 period (G^T Jr^T Jr G + R)
and the affine parts of the gradient and of the state bounds are precomputed.

Feedback (when x_0 and the force are measured): dx_0 = x_0 - X_0 and dp = p - p_prep shift
the gradient and bounds (a few matrix-vector products), the condensed QP is solved, and
w_0 = W_0 + dW_0 is applied at once.

The QP is one Drake MathematicalProgram built once; each sample updates the coefficients
of its quadratic cost and linear constraint in place and solves with OSQP (polished) or
Clarabel, both shipped with Drake.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from mpfc_drake.ocp.nlp import OcpSolution
from mpfc_drake.ocp.problem import PathFollowingOcp


class RtiSolver:
    """Gauss-Newton real-time iteration on a condensed QP."""

    def __init__(self, ocp: PathFollowingOcp, qp_solver: str = "osqp",
                 cold_iterations: int = 20):
        self.ocp = ocp
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self.n = N * nu
        self.cold_iterations = cold_iterations
        prog = MathematicalProgram()
        self.dw = prog.NewContinuousVariables(self.n, "dw")
        self._cost = prog.AddQuadraticCost(np.eye(self.n), np.zeros(self.n), self.dw,
                                           is_convex=True)
        self._state_rows = N * nx
        self._lin = prog.AddLinearConstraint(np.zeros((self._state_rows, self.n)),
                                             np.full(self._state_rows, -np.inf),
                                             np.full(self._state_rows, np.inf), self.dw)
        self._box = prog.AddBoundingBoxConstraint(np.zeros(self.n), np.zeros(self.n), self.dw)
        self.prog = prog
        if qp_solver == "osqp":
            self.qp = OsqpSolver()
            self.options = SolverOptions()
            sid = OsqpSolver.id()
            for key, value in (("eps_abs", 1e-9), ("eps_rel", 1e-9), ("polishing", 1),
                               ("max_iter", 20000), ("verbose", 0), ("adaptive_rho", 1)):
                self.options.SetOption(sid, key, value)
        elif qp_solver == "clarabel":
            self.qp = ClarabelSolver()
            self.options = SolverOptions()
        else:
            raise ValueError(f"rti qp_solver: {qp_solver!r} is not osqp | clarabel")
        self._prep: dict | None = None
        self.last_feedback_s = 0.0
        self.last_preparation_s = 0.0
        self._x_lo = np.tile(ocp.x_lower, N)
        self._x_hi = np.tile(ocp.x_upper, N)
        self._w_lo = np.tile(ocp.w_lower, N)
        self._w_hi = np.tile(ocp.w_upper, N)
        self._R = np.tile(np.asarray(ocp.s.weights_r, dtype=float), N)

    # -- preparation ----------------------------------------------------------------------
    def prepare(self, X: np.ndarray, W: np.ndarray) -> None:
        """Linearize at (X, W) with the current parameters and condense."""
        start = time.perf_counter()
        ocp = self.ocp
        N, nx, nu, npar = ocp.N, ocp.nx, ocp.nu, ocp.n_param
        G = np.zeros((N * nx, self.n))
        E = np.zeros((N * nx, nx))
        S = np.zeros(N * nx)
        Sp = np.zeros((N * nx, npar))
        Phi, s, sp = np.eye(nx), np.zeros(nx), np.zeros((nx, npar))
        Gk = np.zeros((nx, self.n))
        for k in range(N):
            x1, A, Bfull = ocp.discrete(X[k], W[k])  # (4.41b-d) linearized
            B, P = Bfull[:, :nu], Bfull[:, nu:]
            c = x1 - X[k + 1]
            Gk = A @ Gk
            Gk[:, k * nu:(k + 1) * nu] = B
            Phi = A @ Phi
            s = A @ s + c
            sp = A @ sp + P
            rows = slice(k * nx, (k + 1) * nx)
            G[rows], E[rows], S[rows], Sp[rows] = Gk, Phi, s, sp
        # Gauss-Newton on the node residuals r_x(x_k), k = 1..N (x_0 is fixed).
        r = np.zeros(N * 3)
        Jr = np.zeros((N * 3, N * nx))
        for k in range(1, N + 1):
            rk, Jk = ocp.state_residual(X[k])
            r[(k - 1) * 3:k * 3] = rk
            Jr[(k - 1) * 3:k * 3, (k - 1) * nx:k * nx] = Jk
        JG = Jr @ G
        two_dt = 2.0 * ocp.s.period_s
        H = two_dt * (JG.T @ JG + np.diag(self._R))
        L = two_dt * JG.T  # gradient = L (r + Jr dX_affine) + 2 dt R W
        self._prep = {
            "X": X.copy(), "W": W.copy(), "p": ocp.parameters.copy(), "H": H,
            "b0": L @ (r + Jr @ S) + two_dt * self._R * W.ravel(),
            "bE": L @ (Jr @ E), "bP": L @ (Jr @ Sp),
            "G": G, "E": E, "S": S, "Sp": Sp,
        }
        self._cost.evaluator().UpdateCoefficients(H, np.zeros(self.n))
        self._lin.evaluator().UpdateCoefficients(
            G, np.full(self._state_rows, -np.inf), np.full(self._state_rows, np.inf))
        self.last_preparation_s = time.perf_counter() - start

    # -- feedback -------------------------------------------------------------------------
    def feedback(self, x0: np.ndarray):
        """One QP with the measured x0 and parameters; returns (X, W, ok, cost)."""
        prep = self._prep
        ocp = self.ocp
        X, W = prep["X"], prep["W"]
        dx0 = x0 - X[0]
        dp = ocp.parameters - prep["p"]
        b = prep["b0"] + prep["bE"] @ dx0 + prep["bP"] @ dp
        affine = prep["E"] @ dx0 + prep["S"] + prep["Sp"] @ dp
        Xs = X[1:].ravel()
        lo = self._x_lo - Xs - affine  # (4.41f, g) on nodes 1..N
        hi = self._x_hi - Xs - affine
        self._cost.evaluator().UpdateCoefficients(prep["H"], b)
        self._lin.evaluator().UpdateCoefficients(prep["G"], lo, hi)
        Wf = W.ravel()
        self._box.evaluator().set_bounds(self._w_lo - Wf, self._w_hi - Wf)
        result = self.qp.Solve(self.prog, None, self.options)
        if not result.is_success():
            return X, W, False, np.nan
        dw = result.GetSolution(self.dw)
        W_new = (Wf + dw).reshape(W.shape)
        dX = prep["G"] @ dw + affine
        X_new = np.vstack([x0, X[1:] + dX.reshape(X[1:].shape)])
        return X_new, W_new, True, float(result.get_optimal_cost())

    # -- the solver interface of the NMPC block ---------------------------------------------
    def solve(self, x0: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        prep = self._prep
        prepared = (prep is not None and not cold and np.array_equal(prep["X"], X_guess)
                    and np.array_equal(prep["W"], W_guess))
        if not prepared:
            self.prepare(X_guess, W_guess)
        start = time.perf_counter()
        X, W, ok, cost = self.feedback(x0)
        self.last_feedback_s = time.perf_counter() - start
        iterations = 1
        if cold and ok:
            # No previous plan: iterate the Gauss-Newton step to convergence once.
            for _ in range(self.cold_iterations - 1):
                self.prepare(X, W)
                X2, W2, ok2, cost = self.feedback(x0)
                iterations += 1
                if not ok2:
                    break
                step = np.max(np.abs(W2 - W))
                X, W = X2, W2
                if step < 1e-8:
                    break
        # Preparation for the next sample, at the plan the NMPC block will pass back.
        if ok:
            self.prepare(*self.ocp.shift(X, W))
        return OcpSolution(X, W, ok, cost if ok else np.nan, iterations,
                           "solved" if ok else "qp_failed")
