"""acados SQP_RTI against the project's real-time iteration: the same OCP, the same closed loop.

    python benchmarks/bench_acados.py                              # circle_pf, circle_force, 10 s
    python benchmarks/bench_acados.py --duration 2 --qp-solvers FULL_CONDENSING_QPOASES

The project's OCP (ocp/problem.py's PathFollowingOcp of the scenario) is built in acados from
its own CasADi expressions: the discrete model x_{k+1} = F(x_k, w_k, p) (4.40a) is the
kernel's step (ocp/horizon.py: RK4 of the arm (5.2a) and the timing law (2.15), the
admittance's exact step (4.41d)), the cost (4.41a) the same least-squares residuals
r_x (4.41e, 5.4) and r_w = sqrt(R) (w - w_ref(p)) weighted by 2 period (acados's 1/2 ||r||_W^2
is then period ||r||^2), the bounds the same boxes (4.41f, g), p the same per-solve
parameters held over the horizon. acados solves it as SQP_RTI (one Gauss-Newton QP a sample,
the QP solver warm started), linearized at the plan the NMPC block passes, as the project's
RtiSolver does.

Printed for each scenario, in order:

1. the model and the residuals: acados's expressions against the project's compiled ones at
   random states (max relative difference);
2. identical instances: (x_0, p, guess) recorded in a closed loop of the project's rti (--record
   seconds); one real-time iteration of each solver from the same guess (max |dW|, |dX|), and
   the Gauss-Newton iterated to convergence on the first (cold) instance;
3. the same instances replayed in order, each solver's solve() timed (median), beside the
   solver's own time inside it (the project's feedback + preparation, acados's time_tot);
4. the closed loops (--duration, 10 s): the NMPC block with (a) the project's rti and (b)
   acados in its solver slot, each --repeats times, the order rotated between repeats; the
   update median and p99 over all repeats (the block's ``solve_time``, the first, cold update
   of each run left out), the ratio to rti's, the mean real-time factor, the failures, the
   mean path error and the largest joint difference from the rti loop; then the fastest
   acados that agrees with rti (its one-step solutions not DIFFERENT, its closed loop within
   SAME_LOOP_RAD of rti's) against rti.

acados is called two ways (--interfaces): ``template``, acados_template's AcadosOcpSolver
methods (set_flat, set, solve, get_flat, get_cost), as its examples do; ``direct``, the same
libacados functions bound once on fixed buffers (AcadosRtiSolver). The QP solvers
(--qp-solvers) are acados's qp_solver values; one that this acados was built without is
reported and skipped.

acados is not a PyPI package: build it from its source with its submodules (cmake
-DACADOS_WITH_QPOASES=ON -DACADOS_WITH_DAQP=ON, make install), pip install -e its
interfaces/acados_template, and set ACADOS_SOURCE_DIR (and LD_LIBRARY_PATH to its lib/).
acados_template renders its C templates with the t_renderer binary; where that cannot be
downloaded or built, benchmarks/t_renderer_pytera.py (the same command line, the Tera engine
from the pytera package) copied to $ACADOS_SOURCE_DIR/bin/t_renderer serves instead.

Without acados (``acados_template`` not importable, or its library not found) the script
prints one line saying so and exits 0. acados's generated code goes to --code-dir.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import math
import os
import sys
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import make_diagram
from mpfc_drake.ocp.horizon import _ad_functions, admittance_coefficients
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.ocp.solution import OcpSolution
from mpfc_drake.paths import Circle, Line, Sine
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.rti import RtiSolver

QP_SOLVERS = ("FULL_CONDENSING_QPOASES", "PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM",
              "FULL_CONDENSING_DAQP")
SCENARIOS = ("circle_pf", "circle_force")


def acados_missing() -> str | None:
    """Why acados cannot be used here, or None."""
    try:
        import acados_template  # noqa: F401
    except ImportError as e:
        return f"acados_template not importable ({e})"
    from acados_template.utils import get_acados_path

    with contextlib.redirect_stdout(io.StringIO()):  # its note when ACADOS_SOURCE_DIR is unset
        lib = Path(get_acados_path()) / "lib"
    if not any(lib.glob("libacados.*")):
        return f"no libacados in {lib} (set ACADOS_SOURCE_DIR to an acados install)"
    return None


# -- the project's OCP as CasADi expressions ---------------------------------------------------
def _path_position(path, theta):
    """p(theta) as a CasADi expression, for the planar paths (paths.py's Circle, Sine, Line)."""
    if isinstance(path, Circle):
        (c1, c2), r = path.center, path.radius
        return ca.vertcat(c1 + r * ca.sin(theta), c2 + r * ca.cos(theta))  # (5.5b)
    if isinstance(path, (Sine, Line)) and path.start.size == 2:
        slope = (path.end - path.start) / (path.theta_max - path.theta_min)
        p = ca.DM(path.start) + ca.DM(slope) * (theta - path.theta_min)
        if isinstance(path, Sine):
            p = p + ca.vertcat(path.amplitude * ca.sin(theta), 0.0)  # (5.5a)
        return p
    raise ValueError(f"path: {type(path).__name__} has no CasADi form here (the planar "
                     "circle, sine and line)")


def _path_and_direction(direction, theta):
    """(p(theta), d(theta)) of ForceDirection as CasADi expressions: d the unit tangent
    p'/|p'| (4.5), the normal R(pi/2) t (4.6) or the fixed axis, turned by the sign."""
    p = _path_position(direction.path, theta)
    dp = ca.jacobian(p, theta)
    t = dp / ca.norm_2(dp)
    if direction.kind == "normal":
        d = ca.vertcat(-t[1], t[0])
    elif direction.kind == "tangential":
        d = t
    elif direction.kind == "axis":
        d = ca.DM(direction.axis)
    else:
        raise ValueError(f"admittance.direction: {direction.kind} has no planar CasADi form")
    return p, (-d if direction.sign < 0.0 else d)


def ocp_expressions(ocp: PathFollowingOcp) -> dict:
    """The OCP's model and residuals as CasADi SX: symbols ``x`` (nx), ``u`` = w (nu), ``p``
    (n_param) and ``x_next`` = F(x, w, p) (4.40a), ``r_x`` (x, p) (4.41e, 5.4), ``r_w`` (w, p)
    (5.4), from the kernel's own expressions (ocp/horizon.py) and OcpCost's weights."""
    L, s, cost = ocp.layout, ocp.s, ocp.cost
    if cost.force_residual:
        raise ValueError("controller.kind: predictive_impedance's force row (3.31) is not "
                         "built in acados here")
    _ = ocp.model.kernel  # builds ocp.model.arm
    fns = _ad_functions(ocp.model.arm, L, s.period_s, s.substeps, ocp.model.admittance_step)
    x, u, p = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu), ca.SX.sym("p", L.n_param)
    step = ocp.model.admittance_step  # its numbers are the model's last input, fixed here
    extra = [ca.DM(admittance_coefficients(step))] if step is not None else []
    x_next = fns["step_model"](x, u, p, *extra)  # (4.40a), (4.41d)
    y = ocp.model.arm.tool_position(x[L.q])  # (5.2b)
    theta = x[L.theta]
    pp, d = _path_and_direction(ocp.direction, theta)
    target = pp + d * x[L.gamma] if cost.with_admittance else pp  # (4.39)
    sw = np.sqrt(np.asarray(s.weights_w, dtype=float))
    rows = [ca.DM(sw[:L.m]) * (y - target),  # (4.41e)
            sw[L.m] * (theta - s.theta_final)]  # (5.4)
    red = cost.redundancy
    if red.n_velocity:
        rows.append(ca.DM(red.sqrt_velocity) * x[L.v])
    if red.n_posture:
        rows.append(ca.DM(red.sqrt_posture) * (x[L.q] - ca.DM(red.posture)))
    r_x = ca.vertcat(*rows)
    sr = np.sqrt(np.asarray(s.weights_r, dtype=float))
    r_w = ca.DM(sr) * (u - ca.mtimes(ca.DM(cost.input_reference_jacobian), p))  # (5.4)
    return {"x": x, "u": u, "p": p, "x_next": x_next, "r_x": r_x, "r_w": r_w}


def expression_check(ocp: PathFollowingOcp, samples: int = 20, seed: int = 0) -> dict:
    """Largest relative differences between ocp_expressions and the project's own model and
    residuals (OcpModel.discrete_jacobians, OcpCost.state_residual, input_residual) at random
    states inside the bounds: x_next, dF/dx, dF/dw, r_x, dr_x/dx, r_w."""
    e = ocp_expressions(ocp)
    x, u, p = e["x"], e["u"], e["p"]
    f = ca.Function("check", [x, u, p],
                    [e["x_next"], ca.jacobian(e["x_next"], x), ca.jacobian(e["x_next"], u),
                     e["r_x"], ca.jacobian(e["r_x"], x), e["r_w"]])
    L = ocp.layout
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(ocp.x_lower), ocp.x_lower, -0.01)
    hi = np.where(np.isfinite(ocp.x_upper), ocp.x_upper, 0.01)
    worst = dict.fromkeys(("x_next", "dF/dx", "dF/dw", "r_x", "dr_x/dx", "r_w"), 0.0)
    for _ in range(samples):
        xs = rng.uniform(lo, hi)
        ws = rng.uniform(ocp.w_lower, ocp.w_upper)
        ps = np.concatenate([rng.uniform(-3.0, 3.0, L.n), rng.uniform(-15.0, 15.0, 1),
                             rng.uniform(-0.005, 0.005, L.n_param - L.n - 1)])
        ours = [np.asarray(v.full()) for v in f(xs, ws, ps)]
        xn, A, B = ocp.model.discrete_jacobians(xs, ws, ps)
        r, Jr = ocp.cost.state_residual(xs, ps)
        rw, _ = ocp.cost.input_residual(ws, ps)
        ref = [xn, A, B[:, :L.nu], r, Jr, rw]
        for key, a, b in zip(worst, ours, ref, strict=True):
            b = np.asarray(b)
            scale = max(1.0, float(np.max(np.abs(b))))
            worst[key] = max(worst[key], float(np.max(np.abs(a.reshape(b.shape) - b))) / scale)
    return worst


# -- acados ---------------------------------------------------------------------------------
def build_acados_solver(ocp: PathFollowingOcp, qp_solver: str, code_dir: Path,
                        warm_start: int = 1):
    """The project's OCP as an acados SQP_RTI solver (AcadosOcpSolver), generated and compiled
    under ``code_dir``; ``warm_start``: acados's qp_solver_warm_start (1 warm, 2 hot)."""
    from acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

    e = ocp_expressions(ocp)
    L, s, N = ocp.layout, ocp.s, ocp.N
    model = AcadosModel()
    model.name = f"mpfc_{L.nx}x{L.nu}p{L.n_param}n{N}"
    model.x, model.u, model.p = e["x"], e["u"], e["p"]
    model.disc_dyn_expr = e["x_next"]  # (4.40a)
    y_stage = ca.vertcat(e["r_x"], e["r_w"])
    model.cost_y_expr_0 = y_stage
    model.cost_y_expr = y_stage
    model.cost_y_expr_e = e["r_x"]
    a = AcadosOcp()
    a.model = model
    a.solver_options.N_horizon = N
    a.solver_options.tf = N * s.period_s
    ny, ny_e = y_stage.shape[0], e["r_x"].shape[0]
    two_dt = 2.0 * s.period_s  # 1/2 r^T (2 period I) r = period ||r||^2 (4.41a)
    for suffix, n_y in (("_0", ny), ("", ny), ("_e", ny_e)):
        setattr(a.cost, f"cost_type{suffix}", "NONLINEAR_LS")
        setattr(a.cost, f"W{suffix}", two_dt * np.eye(n_y))
        setattr(a.cost, f"yref{suffix}", np.zeros(n_y))
    a.solver_options.cost_scaling = np.ones(N + 1)
    a.parameter_values = np.zeros(L.n_param)
    c = a.constraints
    c.x0 = np.zeros(L.nx)  # x_0 = the measured state (4.41b-d), set per solve
    bounded = np.flatnonzero(np.isfinite(ocp.x_lower) | np.isfinite(ocp.x_upper))
    big = 1e9
    c.idxbx = c.idxbx_e = bounded  # (4.41f) at the nodes 1..N
    c.lbx = c.lbx_e = np.maximum(ocp.x_lower[bounded], -big)
    c.ubx = c.ubx_e = np.minimum(ocp.x_upper[bounded], big)
    c.idxbu = np.arange(L.nu)  # (4.41g)
    c.lbu, c.ubu = ocp.w_lower.copy(), ocp.w_upper.copy()
    o = a.solver_options
    o.integrator_type = "DISCRETE"
    o.nlp_solver_type = "SQP_RTI"
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = qp_solver
    o.qp_solver_warm_start = warm_start
    o.nlp_solver_warm_start_first_qp = True
    o.qp_solver_iter_max = 200
    o.print_level = 0
    code_dir.mkdir(parents=True, exist_ok=True)
    a.code_gen_options.code_export_directory = str(code_dir
                                                   / f"{model.name}_{qp_solver.lower()}")
    cwd = os.getcwd()
    try:
        os.chdir(code_dir)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # acados's note on an untested CasADi version
            return AcadosOcpSolver(a, json_file=f"{model.name}_{qp_solver.lower()}.json",
                                   verbose=False)
    finally:
        os.chdir(cwd)


class AcadosRtiSolver:
    """acados SQP_RTI in the NMPC block's solver slot (ocp/solution.py's Solver protocol): the
    block's plan (X_guess, W_guess) is the linearization point, p is set on every node, x_0
    fixed by its bounds; one SQP_RTI call a sample (preparation and feedback), Gauss-Newton
    iterated on a cold solve as RtiSolver does.

    ``direct``: the same calls of libacados (ocp_nlp_set_all, ocp_nlp_constraints_model_set,
    the generated solve, ocp_nlp_get_all, the cost) bound once on fixed buffers, without
    acados_template's per-call checks and conversions; False: acados_template's AcadosOcpSolver
    methods (set_flat, set, solve, get_flat, get_cost)."""

    last_feedback_s = None  # the whole solve is timed by the block
    last_qp_path = -1

    def __init__(self, ocp: PathFollowingOcp, qp_solver: str, code_dir: Path,
                 cold_iterations: int = 20, warm_start: int = 1, direct: bool = False,
                 acados=None):
        """``acados``: an AcadosOcpSolver of this OCP already built (else built here)."""
        self.ocp = ocp
        self.qp_solver = qp_solver
        self.direct = direct
        self.name = f"acados_{qp_solver.lower()}" + ("_direct" if direct else "")
        self.acados = (build_acados_solver(ocp, qp_solver, code_dir, warm_start)
                       if acados is None else acados)
        self.cold_iterations = cold_iterations
        self.stats: dict[str, int] = {"ok": 0, "failed": 0}
        N, nx, nu = ocp.N, ocp.nx, ocp.nu
        self._shape_x, self._shape_w = (N + 1, nx), (N, nu)
        if direct:
            self._bind(N, nx, nu, ocp.n_param)

    def _bind(self, N: int, nx: int, nu: int, n_param: int) -> None:
        """The libacados calls of solve() with their arguments, on fixed buffers."""
        s = self.acados
        lib = s._AcadosOcpSolver__acados_lib
        self._P, self._X, self._W = np.zeros((N + 1, n_param)), np.zeros(N * nx + nx), \
            np.zeros(N * nu)
        self._x0, self._Xo, self._Wo, self._c = (np.zeros(nx), np.zeros(N * nx + nx),
                                                 np.zeros(N * nu), np.zeros(1))
        ptr = {k: ctypes.c_void_p(a.ctypes.data) for k, a in (
            ("p", self._P), ("x", self._X), ("u", self._W), ("x0", self._x0),
            ("xo", self._Xo), ("uo", self._Wo), ("c", self._c))}
        nlp = (s.nlp_solver, s.nlp_in, s.nlp_out)
        model = (s.nlp_config, s.nlp_dims, s.nlp_in, s.nlp_out, ctypes.c_int(0))
        solve = getattr(s.shared_lib, f"{s.ocp.name}_acados_solve")
        self._before = [(lib.ocp_nlp_set_all, (*nlp, b"p", ptr["p"])),
                        (lib.ocp_nlp_set_all, (*nlp, b"x", ptr["x"])),
                        (lib.ocp_nlp_set_all, (*nlp, b"u", ptr["u"])),
                        (lib.ocp_nlp_constraints_model_set, (*model, b"lbx", ptr["x0"])),
                        (lib.ocp_nlp_constraints_model_set, (*model, b"ubx", ptr["x0"]))]
        self._solve_call = (solve, (s.capsule,))
        self._after = [(lib.ocp_nlp_get_all, (*nlp, b"x", ptr["xo"])),
                       (lib.ocp_nlp_get_all, (*nlp, b"u", ptr["uo"]))]
        self._cost = [(lib.ocp_nlp_eval_cost, nlp),
                      (lib.ocp_nlp_get, (s.nlp_solver, b"cost_value", ptr["c"]))]

    def reset(self, ocp: PathFollowingOcp | None = None) -> None:
        """Forget the iterate and the QP solver's memory (a new run); ``ocp``: the OCP object
        the new run's NMPC block holds (the same problem), for shift."""
        self.acados.reset()
        if ocp is not None:
            self.ocp = ocp
        self.stats = {"ok": 0, "failed": 0}

    def _iterate(self) -> int:
        if self.direct:
            f, a = self._solve_call
            return int(f(*a))
        return self.acados.solve()

    def _load(self, x0, p, X_guess, W_guess) -> None:
        if self.direct:
            self._P[...] = p
            self._X[...] = X_guess.ravel()
            self._W[...] = W_guess.ravel()
            self._x0[...] = x0
            for f, a in self._before:
                f(*a)
            return
        s = self.acados
        s.set_flat("p", np.tile(p, self.ocp.N + 1))
        s.set_flat("x", X_guess.ravel())
        s.set_flat("u", W_guess.ravel())
        s.set(0, "lbx", x0)
        s.set(0, "ubx", x0)

    def _plan(self, cost: bool):
        """(X, W, cost) of the current iterate (cost NaN unless ``cost``)."""
        if self.direct:
            for f, a in self._after:
                f(*a)
            c = np.nan
            if cost:
                for f, a in self._cost:
                    f(*a)
                c = float(self._c[0])
            return (self._Xo.reshape(self._shape_x).copy(),
                    self._Wo.reshape(self._shape_w).copy(), c)
        s = self.acados
        return (s.get_flat("x").reshape(self._shape_x), s.get_flat("u").reshape(self._shape_w),
                s.get_cost() if cost else np.nan)

    def solve(self, x0: np.ndarray, p: np.ndarray, X_guess: np.ndarray, W_guess: np.ndarray,
              cold: bool = False) -> OcpSolution:
        self._load(x0, p, X_guess, W_guess)
        status = self._iterate()
        iterations = 1
        if cold and status == 0:
            W = self._plan(False)[1]
            for _ in range(self.cold_iterations - 1):
                status = self._iterate()
                iterations += 1
                W2 = self._plan(False)[1]
                step = float(np.max(np.abs(W2 - W)))
                W = W2
                if status != 0 or step < 1e-8:
                    break
        ok = status == 0
        self.stats["ok" if ok else "failed"] += 1
        X, W, cost = self._plan(ok)
        return OcpSolution(X, W, ok, cost, iterations, "solved" if ok else f"acados {status}")

    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        return self.ocp.shift(X, W, p)


# -- identical instances -----------------------------------------------------------------------
class RecordingSolver:
    """A solver that records each call's (x0, p, X_guess, W_guess, cold) and passes it on."""

    def __init__(self, solver):
        self.solver = solver
        self.calls: list[tuple] = []

    def __getattr__(self, name):
        return getattr(self.solver, name)

    def solve(self, x0, p, X_guess, W_guess, cold=False):
        self.calls.append((x0.copy(), p.copy(), X_guess.copy(), W_guess.copy(), cold))
        return self.solver.solve(x0, p, X_guess, W_guess, cold)


def record_instances(scenario, duration: float) -> list[tuple]:
    """The instances the project's rti is handed in a closed loop of ``duration`` seconds."""
    parts = make_diagram(scenario)
    rec = RecordingSolver(parts.controller.solver)
    parts.controller.solver = rec
    simulate(scenario, duration=duration, parts=parts)
    return rec.calls


def compare_instances(ocp, calls, acados_solver, picks: int = 25) -> dict:
    """One real-time iteration of the project's rti and of acados on the recorded instances
    (a fresh RtiSolver each, so both linearize at the recorded guess): max |dW|, |dX| and how
    many of them had an active bound; plus the cold solve of the first one (iterated
    Gauss-Newton)."""
    warm = [c for c in calls if not c[4]]
    idx = np.unique(np.linspace(0, len(warm) - 1, picks).astype(int))
    dW = dX = scale = 0.0
    active = 0
    acados_solver.reset()
    for i in idx:
        x0, p, Xg, Wg, _ = warm[i]
        a = RtiSolver(ocp).solve(x0, p, Xg, Wg)
        b = acados_solver.solve(x0, p, Xg, Wg)
        dW = max(dW, float(np.max(np.abs(a.W - b.W))))
        scale = max(scale, float(np.max(np.abs(a.W))))
        dX = max(dX, float(np.max(np.abs(a.X - b.X))))
        on_bound = (np.any(a.W <= ocp.w_lower + 1e-9) or np.any(a.W >= ocp.w_upper - 1e-9)
                    or np.any(a.X[1:] <= ocp.x_lower + 1e-9)
                    or np.any(a.X[1:] >= ocp.x_upper - 1e-9))
        active += int(on_bound)
    x0, p, Xg, Wg, _ = calls[0]
    a = RtiSolver(ocp).solve(x0, p, Xg, Wg, cold=True)
    b = acados_solver.solve(x0, p, Xg, Wg, cold=True)
    return {"instances": len(idx), "with_active_bound": active, "dW": dW, "dX": dX,
            "W_scale": scale,
            "cold_dW": float(np.max(np.abs(a.W - b.W))),
            "cold_dX": float(np.max(np.abs(a.X - b.X))),
            "cold_iterations": (a.iterations, b.iterations)}


DIFFERENT = "DIFFERENT solution"
#: Largest joint difference [rad] from the rti closed loop for "the same closed loop".
SAME_LOOP_RAD = 1e-6


def agreement_of(c: dict) -> str:
    """How an acados variant's one-step solutions on the identical instances agree with the
    project's rti: equal (|dW| <= 1e-8 |W|), within its QP solver's tolerance (<= 1e-3 |W|,
    an interior-point QP solved to acados's default tolerances), or DIFFERENT."""
    scale = max(c["W_scale"], 1e-12)
    if c["dW"] <= 1e-8 * scale:
        return "equal to 1e-8"
    if c["dW"] <= 1e-3 * scale:
        return "within 1e-3 (QP tolerance)"
    return DIFFERENT


def replay_times(calls, solver) -> tuple[np.ndarray, np.ndarray]:
    """Each recorded instance solved in order by ``solver`` (plan, warm start as in the loop):
    its solve() timed [s], and the solver's own time inside it [s] (the project's feedback +
    preparation, acados's time_tot); the first (cold) one left out."""
    times, inside = [], []
    is_acados = isinstance(solver, AcadosRtiSolver)
    for x0, p, Xg, Wg, cold in calls:
        start = time.perf_counter()
        solver.solve(x0, p, Xg, Wg, cold)
        times.append(time.perf_counter() - start)
        inside.append(float(solver.acados.get_stats("time_tot")) if is_acados
                      else solver.last_feedback_s + solver.last_preparation_s)
    return np.array(times[1:]), np.array(inside[1:])


# -- the closed loop ---------------------------------------------------------------------------
def closed_loop(scenario, duration: float, solver_factory=None):
    """The scenario's closed loop for ``duration`` seconds, the NMPC block's solver replaced by
    solver_factory(ocp) (None: the scenario's rti): (update times [s], summary, log)."""
    parts = make_diagram(scenario)
    if solver_factory is not None:
        parts.controller.solver = solver_factory(parts.controller.ocp)
    run = simulate(scenario, duration=duration, parts=parts)
    return run.log["solve_time"][1:], run.summary, run.log


def _slot(solver: AcadosRtiSolver):
    """The NMPC block's solver slot filled with ``solver``, reset for the new run."""
    def factory(ocp):
        solver.reset(ocp)
        return solver
    return factory


def _us(t) -> str:
    return f"{1e6 * t:7.1f} us"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--duration", type=float, default=10.0, help="closed loop [s]")
    ap.add_argument("--record", type=float, default=1.0,
                    help="closed loop that records the identical instances [s]")
    ap.add_argument("--qp-solvers", nargs="*", default=list(QP_SOLVERS),
                    help="acados qp_solver values")
    ap.add_argument("--interfaces", nargs="*", default=["template", "direct"],
                    choices=["template", "direct"],
                    help="acados called through acados_template's methods, or its library's "
                         "functions bound once (AcadosRtiSolver)")
    ap.add_argument("--warm-start", type=int, default=1,
                    help="acados qp_solver_warm_start (1 warm, 2 hot: not the same solutions here, "
                         "benchmarks/RESULTS.md)")
    ap.add_argument("--repeats", type=int, default=2,
                    help="closed loops of each solver, the order rotated between repeats")
    ap.add_argument("--code-dir", type=Path, default=Path("/tmp/mpfc_acados"))
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    missing = acados_missing()
    if missing:
        print(f"acados not available: {missing}; skipped")
        return
    table = []
    problems = {}
    for name in args.scenarios:  # every scenario checked before any work
        try:
            scenario = load_scenario(name, ["controller.solver=rti", *args.set])
            ocp = PathFollowingOcp.from_scenario(scenario)
            ocp_expressions(ocp)
        except Exception as e:  # noqa: BLE001 (the scenario's own message, one line)
            print(f"error: --scenarios {name}: {e} (the planar circle, sine and line "
                  "scenarios are built in acados here)")
            sys.exit(2)
        problems[name] = (scenario, ocp)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {os.cpu_count()} cores")
    for name, (scenario, ocp) in problems.items():
        print(f"\n== {name}: N = {ocp.N}, period {ocp.s.period_s * 1e3:g} ms, nx {ocp.nx}, "
              f"nu {ocp.nu}, n_param {ocp.n_param}")
        worst = expression_check(ocp)
        print("  expressions vs the project's model and cost (max relative difference): "
              + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
        built = {}
        for q in args.qp_solvers:
            try:
                built[q] = build_acados_solver(ocp, q, args.code_dir, args.warm_start)
            except Exception as e:  # e.g. a QP solver this acados was built without
                print(f"  acados {q}: not available ({type(e).__name__}: {e})")
        acados = {}  # label -> solver; both interfaces share one acados solver a QP solver
        for q, solver in built.items():
            for interface in args.interfaces:
                acados[f"acados {q} ({interface})"] = AcadosRtiSolver(
                    ocp, q, args.code_dir, direct=interface == "direct", acados=solver)
        calls = record_instances(scenario, args.record)
        agreement = {}
        for label, solver in acados.items():
            c = compare_instances(ocp, calls, solver)
            agreement[label] = agreement_of(c)
            print(f"  identical instances, {label} [{agreement[label]}]: one RTI step on "
                  f"{c['instances']} "
                  f"recorded instances ({c['with_active_bound']} with an active bound): max "
                  f"|dW| {c['dW']:.1e} (|W| up to {c['W_scale']:.1e}), |dX| {c['dX']:.1e}; "
                  f"cold solve (Gauss-Newton iterated, "
                  f"{c['cold_iterations'][0]} / {c['cold_iterations'][1]} iterations): "
                  f"|dW| {c['cold_dW']:.1e}, |dX| {c['cold_dX']:.1e}")
        rti = RtiSolver(ocp)
        rti_replay, inside = replay_times(calls, rti)
        med_replay = float(np.median(rti_replay))
        print(f"  replayed {len(rti_replay)} recorded instances in order, solve() median:")
        print(f"    {'rti (project)':48s} {_us(med_replay)}  (feedback + preparation "
              f"{_us(np.median(inside))})")
        for label, solver in acados.items():
            solver.reset()
            t, inside = replay_times(calls, solver)
            print(f"    {label:48s} {_us(np.median(t))}  (acados time_tot "
                  f"{_us(np.median(inside))})  ratio to rti {np.median(t) / med_replay:5.2f}")
        # the closed loops, side by side, the order rotated between repeats
        labels = ["rti (project)", *acados]
        runs: dict[str, list] = {label: [] for label in labels}
        factories = [None, *(_slot(solver) for solver in acados.values())]
        order = list(range(len(labels)))
        for r in range(args.repeats):
            for i in order[r % len(order):] + order[:r % len(order)]:
                runs[labels[i]].append(closed_loop(scenario, args.duration, factories[i]))
        log_rti = runs[labels[0]][0][2]
        n_upd = len(runs[labels[0]][0][0])
        print(f"  closed loop {args.duration:g} s ({n_upd} updates after the cold one) x "
              f"{args.repeats}, update = the NMPC block's solve_time:")
        med_rti = float(np.median(np.concatenate([t for t, _, _ in runs[labels[0]]])))
        best = None
        for label in labels:
            t = np.concatenate([t for t, _, _ in runs[label]])
            med = float(np.median(t))
            rtf = float(np.mean([s["real_time_factor"] for _, s, _ in runs[label]]))
            fails = sum(s["solver_failures"] for _, s, _ in runs[label])
            _, s, log = runs[label][0]
            k = min(len(log["q"]), len(log_rti["q"]))
            dq = float(np.max(np.abs(log["q"][:k] - log_rti["q"][:k])))
            print(f"    {label:48s} update median {_us(med)}  p99 {_us(np.percentile(t, 99))}"
                  f"  ratio to rti {med / med_rti:5.2f}  real-time factor {rtf:5.2f}  "
                  f"failures {fails}  mean path error "
                  f"{s['mean_path_error_after_0.1s_m']:.2e} m  max |q - q_rti| {dq:.1e} rad")
            table.append((name, label, med, rtf, med / med_rti))
            same_loop = dq <= SAME_LOOP_RAD
            if not same_loop:
                print(f"    {'':48s} ^ not the same closed loop (max |q - q_rti| > "
                      f"{SAME_LOOP_RAD:g} rad): left out of the comparison")
            if (label != labels[0] and agreement[label] != DIFFERENT and same_loop
                    and (best is None or med < best[1])):
                best = (label, med)
        if best is not None:
            ratio = best[1] / med_rti
            verdict = (f"rti {ratio:.2f}x faster" if ratio >= 1.0
                       else f"acados {1.0 / ratio:.2f}x faster")
            print(f"  fastest acados that agrees with rti: {best[0]}, update median "
                  f"{_us(best[1])} against rti {_us(med_rti)}: {verdict}")
    load = os.getloadavg()
    print(f"\nload average at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if not all(math.isfinite(r[2]) for r in table):
        sys.exit(1)


if __name__ == "__main__":
    main()
