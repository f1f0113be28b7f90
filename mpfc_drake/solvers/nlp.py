"""The OCP as one reused Drake MathematicalProgram, solved by SNOPT or IPOPT.

The program is built once; each solve only updates the bounds of x_0 (the measured state)
and the initial guess (the shifted previous solution). Costs and dynamics constraints are
Python evaluators that return the model's exact derivatives (ocp/model.py: the compiled
closed form and its CasADi derivatives) through AutoDiffXd: when a solver asks for
gradients, the chain rule is applied to the solver's input derivatives, so no AutoDiff runs
through the dynamics. The parameters p of the solve in progress reach the evaluators through
``solve``'s argument (held for the duration of that call only).

Lifted path-error residuals (default, ``lifted=True``): the path-error part of (5.4),
period * ||r_e(x_k)||^2 with r_e = sqrt(w_{1,2}) e(x_k), is written as the convex quadratic
period * ||r_k||^2 of extra variables r_k (m per node, one more with the force row of
predictive impedance (3.31)) with the equality constraints
r_k - r_e(x_k) = 0 (exact Jacobian [I, -dr_e/dx]), and the timing-law term as the quadratic
period w3 (theta_k - theta_f)^2. Same problem, same optimum (x, w). Why: with the weights
w1 = w2 = 5e10 (force scenarios) the cost's curvature in q is 2 period w1 J^T J ~ 5e7 against
~1e-6 in the timing-law input, and SNOPT's and IPOPT's quasi-Newton Hessians (Drake passes no
Hessian to IPOPT) had to learn that spread: measured on warm-started circle_force instances,
SNOPT ~220 major iterations (0.5 s), IPOPT ~250 iterations (6.5 s) or its iteration limit
(42 failures in 100 samples). Lifted, the large factor sqrt(w) sits in the constraint
Jacobian, which both solvers take exactly, the objective's Hessian is the constant
2 period I in r, and the quasi-Newton part only has to capture the small second-order terms
(the step is then close to a Gauss-Newton step, as in the real-time iteration): SNOPT
converges in ~10-40 major iterations, IPOPT in ~30-60.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.ocp.solution import OcpSolution, Solver


def _with_derivatives(z, value: np.ndarray, jacobian: np.ndarray):
    """Return value as AutoDiffXd with d value/d vars = jacobian @ d z/d vars, if z is AutoDiff."""
    if z.dtype != object:
        return value
    return InitializeAutoDiff(value, jacobian @ ExtractGradient(z)).ravel()


def _values(z) -> np.ndarray:
    return ExtractValue(z).ravel() if z.dtype == object else np.asarray(z, dtype=float)


def _solver_options(solver: str, max_iterations: int, warm: bool = True) -> SolverOptions:
    """Tolerances: dynamics defects below 1e-8 (rad, rad/s). SNOPT's optimality tolerance is
    relative (to the multipliers, large here); with the lifted residuals 1e-5 stopped
    warm-started circle_force solves at 7e-5 relative cost above the optimum with u_0 off by
    0.16 N m, 1e-7 stays within ~4e-6 and 5e-3 N m at ~0.1 s (measured). SNOPT's minor (QP)
    feasibility tolerance 1e-10 (default 1e-6): with the residual rows' entries sqrt(w) J
    ~ 1e4-1e5, a QP step satisfying the linearized constraints only to 1e-6 left the dynamics
    defects at 2e-7 and SNOPT exited with "current point cannot be improved" (INFO 41) on
    sine_pf warm starts.

    IPOPT: Drake's wrapper passes no Hessian (nnz_h_lag = 0), so IPOPT runs its
    limited-memory BFGS, and SetVariableScaling does not reach IPOPT (measured: identical
    iterates). Path-error curvature 2 period w1 J^T J ~ 1e6 against 2 period r3 ~ 6e-7 on v:
    with the default history of 6 pairs the quasi-Newton model never catches up (iteration
    limit at every sample). Keeping all pairs of a solve (50 > the ~15-35 iterations used)
    makes it converge; with the lifted residuals (module docstring) the default 6 pairs need
    3-4 times the iterations of 50 (measured, circle_force), so 50 stays. Termination: tol
    1e-8 stays, and an iterate is also accepted once its scaled KKT error is below 1e-6
    with dual infeasibility below 1e-5 (the gradient of the timing-law term is ~0.4 per
    node) and the defects below 1e-9 (not the default 1e-2). Lifted, the objective is no
    longer scaled down by IPOPT's gradient-based scaling, so 1e-6 is tighter than before:
    1e-5 halved the solve time on circle_force but raised sine_pf's closed-loop path error
    from 3.5e-9 to 1.5e-8 m (measured), so 1e-6 stays.
    Warm solves start next to the shifted optimum: bound push 1e-8 (the default 1e-2 moved the
    first iterate to cost 508 and defects 6e-2 against 11.8 and 0 at the warm start) and a
    monotone barrier from mu = 1e-6; a cold start keeps IPOPT's defaults (adaptive mu)."""
    opts = SolverOptions()
    if solver == "snopt":
        sid = SnoptSolver.id()
        opts.SetOption(sid, "Major iterations limit", max_iterations)
        opts.SetOption(sid, "Major feasibility tolerance", 1e-8)
        opts.SetOption(sid, "Major optimality tolerance", 1e-7)
        opts.SetOption(sid, "Minor feasibility tolerance", 1e-10)
    else:
        sid = IpoptSolver.id()
        opts.SetOption(sid, "max_iter", max_iterations)
        opts.SetOption(sid, "tol", 1e-8)
        opts.SetOption(sid, "constr_viol_tol", 1e-10)
        opts.SetOption(sid, "print_level", 0)
        opts.SetOption(sid, "limited_memory_max_history", 50)
        opts.SetOption(sid, "acceptable_tol", 1e-6)
        opts.SetOption(sid, "acceptable_iter", 1)
        opts.SetOption(sid, "acceptable_dual_inf_tol", 1e-5)
        opts.SetOption(sid, "acceptable_constr_viol_tol", 1e-9)
        opts.SetOption(sid, "acceptable_compl_inf_tol", 1e-8)
        if warm:
            opts.SetOption(sid, "bound_push", 1e-8)
            opts.SetOption(sid, "bound_frac", 1e-8)
            opts.SetOption(sid, "mu_strategy", "monotone")
            opts.SetOption(sid, "mu_init", 1e-6)
        else:
            opts.SetOption(sid, "mu_strategy", "adaptive")
    return opts


class NlpSolver(Solver):
    """SNOPT / IPOPT on the multiple-shooting transcription of the OCP."""

    last_feedback_s: float | None = None  # the whole solve is the feedback
    last_qp_path: int = -1  # no QP of its own

    def __init__(self, ocp: PathFollowingOcp, solver: str = "snopt", max_iterations: int = 100,
                 lifted: bool = True):
        self.ocp = ocp
        _ = ocp.model.kernel  # compile (or load) the horizon model now, not in the first sample
        nx, nu, N = ocp.nx, ocp.nu, ocp.N
        L = ocp.layout
        # lifted: the path error rows e (m) of state_residual and, for predictive impedance
        # (3.31), its force row; the timing-law and redundancy rows are quadratics of x
        cost = ocp.cost
        self._lifted_rows = np.r_[np.arange(L.m),
                                  [cost.force_row] if cost.force_residual else []].astype(int)
        nr = len(self._lifted_rows)
        self._nr = nr
        prog = MathematicalProgram()
        self.X = prog.NewContinuousVariables(N + 1, nx, "x")
        self.W = prog.NewContinuousVariables(N, nu, "w")
        self.lifted = lifted
        self.R = prog.NewContinuousVariables(N, nr, "r") if lifted else None
        self._input_costs = []
        self._x0 = prog.AddBoundingBoxConstraint(np.zeros(nx), np.zeros(nx), self.X[0])
        for k in range(1, N + 1):
            prog.AddBoundingBoxConstraint(ocp.x_lower, ocp.x_upper, self.X[k])  # (4.41f, g)
        for k in range(N):
            prog.AddBoundingBoxConstraint(ocp.w_lower, ocp.w_upper, self.W[k])
            prog.AddConstraint(self._defect, np.zeros(nx), np.zeros(nx),
                               np.concatenate([self.X[k], self.W[k], self.X[k + 1]]),
                               description=f"dynamics_{k}")  # (4.41b-d)
            # Input part of (5.4): period (w - w_ref)^T R (w - w_ref), w_ref set per solve.
            self._input_costs.append(prog.AddQuadraticCost(
                2.0 * ocp.s.period_s * np.diag(ocp.s.weights_r), np.zeros(nu), self.W[k],
                is_convex=True))
        for k in range(1, N + 1):
            if lifted:
                prog.AddConstraint(self._residual, np.zeros(nr), np.zeros(nr),
                                   np.concatenate([self.X[k], self.R[k - 1]]),
                                   description=f"residual_{k}")
                prog.AddQuadraticCost(2.0 * ocp.s.period_s * np.eye(nr), np.zeros(nr),
                                      self.R[k - 1], is_convex=True)
                c3 = ocp.s.period_s * ocp.s.weights_w[L.m]
                tf = ocp.s.theta_final
                prog.AddQuadraticCost(np.array([[2.0 * c3]]), np.array([-2.0 * c3 * tf]),
                                      c3 * tf * tf, self.X[k, L.theta:L.theta + 1],
                                      is_convex=True)
                self._add_redundancy_costs(prog, self.X[k])
            else:
                prog.AddCost(self._node_cost, self.X[k], description=f"path_error_{k}")  # (5.4)
        self.prog = prog
        self.evaluations = 0
        self.jacobian_evaluations = 0
        if solver not in ("snopt", "ipopt"):
            raise ValueError(f"controller.solver: {solver!r} is not an NLP solver")
        self.solver = SnoptSolver() if solver == "snopt" else IpoptSolver()
        if not self.solver.available():
            raise RuntimeError(f"controller.solver: {solver} is not available in this Drake")
        self.options = _solver_options(solver, max_iterations)
        # A cold start (no previous plan) gets ten times the iteration budget.
        self.cold_options = _solver_options(solver, 10 * max_iterations, warm=False)
        self.name = solver
        self.stats: dict[str, int] = {}
        self._p = np.zeros(ocp.n_param)  # p of the solve in progress (solve sets it)

    def _add_redundancy_costs(self, prog: MathematicalProgram, x) -> None:
        """The redundancy rows of r_x (ocp/cost.py) as the quadratics they are, lifted:
        period w_v q'^2 and period w_p (q - q_posture)^2."""
        ocp, red, L = self.ocp, self.ocp.cost.redundancy, self.ocp.layout
        dt = ocp.s.period_s
        if red.n_velocity:
            wv = red.sqrt_velocity ** 2
            prog.AddQuadraticCost(2.0 * dt * np.diag(wv), np.zeros(L.n), x[L.v],
                                       is_convex=True)
        if red.n_posture:
            wp, qp = red.sqrt_posture ** 2, red.posture
            prog.AddQuadraticCost(2.0 * dt * np.diag(wp), -2.0 * dt * wp * qp,
                                       dt * float(wp @ qp ** 2), x[L.q], is_convex=True)

    def update_parameters(self, p: np.ndarray) -> None:
        """Hold p for the evaluators and move the input cost to the input reference
        w_ref(p) (5.4)."""
        self._p = np.array(p, dtype=float)
        Q = 2.0 * self.ocp.s.period_s * np.diag(self.ocp.s.weights_r)
        w_ref = self.ocp.cost.input_reference(p)
        for binding in self._input_costs:
            binding.evaluator().UpdateCoefficients(Q, -Q @ w_ref, 0.5 * w_ref @ Q @ w_ref)

    # -- evaluators -------------------------------------------------------------------
    def _defect(self, z):
        """F(x_k, w_k) - x_{k+1} = 0, with d/d(x_k, w_k, x_{k+1}) = [A, B, -I]."""
        ocp = self.ocp
        nx, nu = ocp.nx, ocp.nu
        v = _values(z)
        x, w, xn = v[:nx], v[nx:nx + nu], v[nx + nu:]
        self.evaluations += 1
        if z.dtype != object:
            return ocp.model.discrete(x, w, self._p) - xn
        self.jacobian_evaluations += 1
        x1, A, B = ocp.model.discrete_jacobians(x, w, self._p)
        return _with_derivatives(z, x1 - xn, np.hstack([A, B[:, :nu], -np.eye(nx)]))

    def _residual(self, z):
        """r_k - r_x(x_k) = 0, with d/d(x_k, r_k) = [-dr/dx, I]."""
        ocp = self.ocp
        nx = ocp.nx
        v = _values(z)
        x, r = v[:nx], v[nx:]
        nr = self._nr
        if z.dtype != object:
            return r - ocp.cost.state_residual(x, self._p, jacobian=False)[self._lifted_rows]
        rx, Jr = ocp.cost.state_residual(x, self._p)
        rows = self._lifted_rows
        return _with_derivatives(z, r - rx[rows], np.hstack([-Jr[rows], np.eye(nr)]))

    def _node_cost(self, z):
        """period * ||r_x(x_k)||^2 with gradient 2 period r^T dr/dx."""
        ocp = self.ocp
        x = _values(z)
        if z.dtype != object:
            r = ocp.cost.state_residual(x, self._p, jacobian=False)
            return ocp.s.period_s * float(r @ r)
        r, Jr = ocp.cost.state_residual(x, self._p)
        val = np.array([ocp.s.period_s * float(r @ r)])
        return _with_derivatives(z, val, (2.0 * ocp.s.period_s * r @ Jr)[None, :])[0]

    # -- solve ------------------------------------------------------------------------
    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """The warm start for the next sample (PathFollowingOcp.shift)."""
        return self.ocp.shift(X, W, p)

    def solve(self, x0: np.ndarray, p: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        """Solve from the measured x0 with parameters p, warm-started at (X_guess, W_guess)."""
        self._x0.evaluator().set_bounds(x0, x0)
        self.update_parameters(p)
        guess = np.zeros(self.prog.num_vars())
        X_guess = X_guess.copy()
        X_guess[0] = x0
        self.prog.SetDecisionVariableValueInVector(self.X, X_guess, guess)
        self.prog.SetDecisionVariableValueInVector(self.W, W_guess, guess)
        if self.lifted:
            R_guess = np.array([self.ocp.cost.state_residual(x, self._p,
                                                             jacobian=False)[self._lifted_rows]
                                for x in X_guess[1:]])
            self.prog.SetDecisionVariableValueInVector(self.R, R_guess, guess)
        self.evaluations = 0
        self.jacobian_evaluations = 0
        result = self.solver.Solve(self.prog, guess,
                                   self.cold_options if cold else self.options)
        X = result.GetSolution(self.X)
        W = result.GetSolution(self.W)
        ok = bool(result.is_success()) and bool(np.all(np.isfinite(W)))
        status = self._status(result)
        if not ok and self._cannot_be_improved(result) and self._feasible(X, W, self._p):
            # SNOPT's INFO 41 at a verified feasible point: at the path end (theta at its
            # bound, theta' -> 0, weights 5e10) SNOPT stops there on 9 of 2000 warm samples
            # (circle_force, measured); the point is the optimum to working precision.
            ok, status = True, status + ": feasible, accepted"
        return OcpSolution(X, W, ok, float(result.get_optimal_cost()),
                           self.evaluations // max(self.ocp.N, 1), status)

    def _cannot_be_improved(self, result) -> bool:
        return self.name == "snopt" and getattr(result.get_solver_details(), "info", 0) == 41

    def _feasible(self, X: np.ndarray, W: np.ndarray, p: np.ndarray, tol: float = 1e-8) -> bool:
        """Dynamics defects and bounds (4.41b-g) of a returned plan within ``tol``."""
        ocp = self.ocp
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(W))):
            return False
        defects = max(float(np.max(np.abs(ocp.model.discrete(X[k], W[k], p) - X[k + 1])))
                      for k in range(ocp.N))
        return defects <= tol and ocp.constraints.feasible(X, W, tol)

    def _status(self, result) -> str:
        """The solution result, with SNOPT's INFO code or IPOPT's status where there is one."""
        text = str(result.get_solution_result())
        details = result.get_solver_details()
        code = getattr(details, "info", getattr(details, "status", None))
        return text if code is None else f"{text} ({self.name} {code})"


def reference_solver(ocp: PathFollowingOcp, optimality_tolerance: float = 1e-9,
                     iterations: int = 2000) -> NlpSolver:
    """The reference of the benchmarks and tests: SNOPT on the plain (not lifted)
    transcription, converged tightly (optimality 1e-9, feasibility 1e-10)."""
    ref = NlpSolver(ocp, "snopt", iterations, lifted=False)
    opts = SolverOptions()
    sid = SnoptSolver.id()
    opts.SetOption(sid, "Major optimality tolerance", optimality_tolerance)
    opts.SetOption(sid, "Major feasibility tolerance", 1e-10)
    opts.SetOption(sid, "Major iterations limit", iterations)
    ref.options = ref.cold_options = opts
    return ref
