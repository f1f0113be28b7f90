"""The arm and timing law over the whole horizon in one compiled call, with exact Jacobians.

For the real-time iteration: RK4 over each of the N intervals of x_r = (q, q', theta, theta')
(n joints) with input w = (u, v) and the held contact torque p = tau_ext, and its Jacobians
dF/dx_r, dF/d(w, p) by CasADi; plus the tool point h(q) (m,) and dh/dq (m, n) at the nodes
1..N for the cost. The same interval and output, one node at a time, serve the NLP solvers'
evaluators: the one discretization of the OCP (Pinocchio's RK4 is its oracle in
tests/_oracle.py). Layouts: ocp/layout.py.

Two derivative routes, chosen by the arm model (the protocol of ocp/model.py):

- ``ad``: RK4 inlined into one SX expression and differentiated by CasADi's algorithmic
  differentiation; for the planar closed form (ocp/arm_model.py), whose expression is small;
- ``analytic``: for arms that give ``acceleration_derivatives`` (arm/dynamics.py's
  ArmDynamics, any revolute chain): the arm's RK4 with its sensitivities propagated stage by
  stage (arm/discretization.py's rk4_interval), the timing law's exact step beside it,
  compiled with NATIVE_FLAGS. Inlining and differentiating the seven-joint ABA took 8
  minutes to compile and 0.95 ms a call (arm/discretization.py).

The analytic route's compiler flags, NATIVE_FLAGS: its C is one long straight-line body;
with ``-O3 -march=native`` (vectorized, fused multiply-add) it runs 19 % faster than with
codegen's ``-O2`` (benchmarks/bench_lwr7_model.py: 230 -> 187 us for N = 10), its numbers
equal to rounding (5.9e-14 relative). The build is codegen's (ocp/codegen.py, its ``flags``
argument): cached under a name that hashes the C source, the flags and this machine's CPU (a
-march=native library never loads on another processor); if the flags fail, codegen's own
-O2 build, then CasADi's virtual machine.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mpfc_drake.arm.discretization import rk4_interval
from mpfc_drake.arm.dynamics import ArmDynamics
from mpfc_drake.ocp.admittance_step import AdmittanceStep
from mpfc_drake.ocp.codegen import DEFAULT_FLAGS, CompiledFunction
from mpfc_drake.ocp.layout import OcpLayout

#: The analytic route's C compiler flags (module docstring).
NATIVE_FLAGS = ("-O3", "-march=native")


class NativeCompiledFunction(CompiledFunction):
    """codegen.CompiledFunction (same call, same buffers) built with ``flags``."""

    def __init__(self, function: ca.Function, compile: bool = True,
                 flags: tuple[str, ...] = NATIVE_FLAGS):
        super().__init__(function, compile, flags)


def horizon_function(dynamics: ArmDynamics, horizon_steps: int, period_s: float,
                     substeps: int = 1, compile: bool = True,
                     method: str = "analytic",
                     flags: tuple[str, ...] | None = NATIVE_FLAGS,
                     expand: bool = False) -> CompiledFunction:
    """The arm's ``horizon_steps`` intervals (arm/discretization.py) in one compiled call:
    X (2n, N), U (n, N) -> x_next (2n, N), A (2n, 2n N), B (2n, n N), y (3, N),
    dy/dq (3, n N) (ocp/codegen.py); ``method``: the derivative route of
    ArmDynamics.acceleration_derivatives; ``flags``: the C compiler's flags (module
    docstring), None for codegen's own -O2 build; ``expand``: the interval inlined into one
    SX body (its matrix products unrolled): 21 % faster for the 7 joints (187 -> 148 us,
    N = 10, -O3 -march=native), but its first compilation takes about a minute instead of
    about 10 s (then cached)."""
    interval = rk4_interval(dynamics, period_s, substeps, method)
    if expand:
        interval = interval.expand()
    mapped = interval.map(f"arm{dynamics.n}_horizon{horizon_steps}", "serial", horizon_steps,
                          [], [])
    if flags is None:
        return CompiledFunction(mapped, compile)
    return NativeCompiledFunction(mapped, compile, flags)


def _rk4_interval(arm, layout: OcpLayout, period_s: float, substeps: int):
    """x_r_{k+1} of (q, q', theta, theta') as one SX expression (the ``ad`` route)."""
    n = layout.n
    x, w, p = (ca.SX.sym("x", layout.n_timing), ca.SX.sym("w", layout.nu),
               ca.SX.sym("p", n))

    def f(xr):
        acc = arm.acceleration(xr[0:n], xr[n:2 * n], w[0:n] + p)  # (5.2a), tau_ext of (5.1)
        return ca.vertcat(xr[n:2 * n], acc, xr[2 * n + 1], w[n])  # theta'' = v (2.15)

    h = period_s / substeps
    xr = x
    for _ in range(substeps):
        k1 = f(xr)
        k2 = f(xr + 0.5 * h * k1)
        k3 = f(xr + 0.5 * h * k2)
        k4 = f(xr + h * k3)
        xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x, w, p, xr


#: The admittance step's numbers, an input of the compiled model (admittance_coefficients),
#: so that one compiled model serves every admittance (mass, damping, stiffness, F_d, bounds).
N_ADMITTANCE_COEFFICIENTS = 11


def admittance_coefficients(step: AdmittanceStep) -> np.ndarray:
    """(Ad (2, 2) row-major, bd (2,), F_d / m, -1 / m, k_d / m, gamma_min, gamma_max) of the
    admittance's exact ZOH step (ocp/admittance_step.py): the compiled model's last input."""
    a = step.admittance
    m = a.mass_kg
    return np.array([*step.Ad.ravel(), *step.bd, a.desired_force_N / m, -1.0 / m,
                     a.stiffness_N_per_m / m, *step.gamma_bounds])


def _admittance_interval(c, g, f, gamma_d):
    """(4.41d): the admittance's exact ZOH step (ocp/admittance_step.py) with its anti-windup:
    gamma clipped to its bounds, at rest there (derivatives zero on the bound); ``c`` its
    numbers (admittance_coefficients), a symbolic input."""
    acc = c[6] + c[7] * f + c[8] * gamma_d  # (F_d - f + k_d gamma_d) / m (4.38)
    nxt0 = c[0] * g[0] + c[1] * g[1] + c[4] * acc
    nxt1 = c[2] * g[0] + c[3] * g[1] + c[5] * acc
    lo, hi = c[9], c[10]
    saturated = ca.logic_or(nxt0 < lo, nxt0 > hi)
    return ca.vertcat(ca.fmin(ca.fmax(nxt0, lo), hi), ca.if_else(saturated, 0.0, nxt1))


def _ad_functions(arm, layout: OcpLayout, period_s: float, substeps: int,
                  admittance_step: AdmittanceStep | None):
    """The kernel's functions, derivatives by algorithmic differentiation (``ad`` route)."""
    L, dense = layout, ca.densify
    x, w, p, xn = _rk4_interval(arm, L, period_s, substeps)
    qn = ca.SX.sym("qn", L.n)  # the next node's joint positions, for the cost
    y = arm.tool_position(qn)
    # The whole model: x (nx), w (nu), p (n_param): the arm's tau_ext = p[tau].
    xm, pm = ca.SX.sym("xm", L.nx), ca.SX.sym("pm", L.n_param)
    c = ca.SX.sym("c", N_ADMITTANCE_COEFFICIENTS if admittance_step is not None else 0)
    nt = L.n_timing
    arm_next = ca.substitute(xn, ca.vertcat(x, p), ca.vertcat(xm[:nt], pm[L.tau]))
    xm_next = (arm_next if admittance_step is None else ca.vertcat(
        arm_next, _admittance_interval(c, xm[nt:nt + 2], pm[L.force],
                                       pm[L.gamma_reference])))
    extra = [c] if admittance_step is not None else []
    # Jacobians transposed: CasADi's column-major buffers are then row-major (N, ., .).
    model = ca.Function(
        "mpfc_model", [xm, w, pm, qn, *extra],
        [dense(xm_next), dense(ca.jacobian(xm_next, xm).T),
         dense(ca.jacobian(xm_next, ca.vertcat(w, pm)).T), dense(y),
         dense(ca.jacobian(y, qn).T)])
    suffix = "" if L.n == 2 else f"n{L.n}"  # the planar names (and cached libraries) kept
    output = ca.Function(f"mpfc_output{suffix}", [qn], [dense(y), dense(ca.jacobian(y, qn))])
    return _functions(L, suffix, model, (xm, w, pm, *extra), xm_next, (x, w, p), xn,
                      ca.jacobian(xn, x), ca.jacobian(xn, ca.vertcat(w, p)), output)


def _functions(L: OcpLayout, suffix: str, model, model_args, xm_next, arm_args, xn, A_r,
               B_r, output) -> dict:
    """The kernel's named functions from a route's expressions: the mapped ``model``, one
    interval of it (``step_model``), the arm's interval without and with its Jacobians
    (``step``, ``interval``), and the ``output`` h(q), dh/dq."""
    dense = ca.densify
    return {
        "model": model,
        "step_model": ca.Function(f"mpfc_step_model{L.nx}p{L.n_param}{suffix}",
                                  list(model_args), [dense(xm_next)]),
        "step": ca.Function(f"mpfc_step{suffix}", list(arm_args), [dense(xn)]),
        "interval": ca.Function(f"mpfc_interval_jac{suffix}", list(arm_args),
                                [dense(xn), dense(A_r), dense(B_r)]),
        "output": output,
    }


def _analytic_functions(arm, layout: OcpLayout, period_s: float, substeps: int,
                        admittance_step: AdmittanceStep | None):
    """The kernel's functions from the arm's own derivatives (``analytic`` route): the arm's
    RK4 with stage-wise sensitivities (arm/discretization.py), the timing law's exact step
    (RK4 is exact for theta'' = v held, so the two agree to rounding), the admittance's
    step."""
    L, dense, n, nt, nu = layout, ca.densify, layout.n, layout.n_timing, layout.nu
    arm_rk4 = rk4_interval(arm, period_s, substeps)  # (x (2n), u (n)) -> (x+, A, B, y, J)
    x, w, tau = ca.MX.sym("x", nt), ca.MX.sym("w", nu), ca.MX.sym("p", n)
    xa, Aa, Ba, _, _ = arm_rk4(x[:2 * n], w[:n] + tau)  # (5.2a), tau_ext of (5.1)
    h, v = period_s, w[n]
    xn = ca.vertcat(xa, x[2 * n] + h * x[2 * n + 1] + 0.5 * h * h * v,
                    x[2 * n + 1] + h * v)  # theta'' = v (2.15)
    timing_A = ca.DM([[1.0, h], [0.0, 1.0]])
    timing_B = ca.DM([[0.5 * h * h], [h]])
    A_r = ca.vertcat(ca.horzcat(Aa, ca.MX(2 * n, 2)), ca.horzcat(ca.MX(2, 2 * n), timing_A))
    B_r = ca.vertcat(ca.horzcat(Ba, ca.MX(2 * n, 1), Ba),  # columns u, v, tau_ext
                     ca.horzcat(ca.MX(2, n), timing_B, ca.MX(2, n)))
    interval = ca.Function(f"mpfc_interval_n{n}", [x, w, tau], [xn, A_r, B_r])
    qs = ca.SX.sym("q", n)
    ys = arm.tool_position(qs)
    output = ca.Function(f"mpfc_output_n{n}", [qs], [dense(ys), dense(ca.jacobian(ys, qs))])

    xm, wm, pm, qn = (ca.MX.sym("xm", L.nx), ca.MX.sym("wm", nu),
                      ca.MX.sym("pm", L.n_param), ca.MX.sym("qn", n))
    extra = [ca.MX.sym("c", N_ADMITTANCE_COEFFICIENTS)] if admittance_step is not None else []
    xr_next, Ar, Br = interval(xm[:nt], wm, pm[L.tau])
    rest = L.n_param - n  # (f, gamma_d [, delta_0])
    A_rows = [ca.horzcat(Ar, ca.MX(nt, L.nx - nt))]
    B_rows = [ca.horzcat(Br, ca.MX(nt, rest))]  # p = (tau_ext, f, gamma_d [, delta_0])
    parts = [xr_next]
    if admittance_step is not None:
        g, fg = ca.SX.sym("g", 2), ca.SX.sym("fg", 2)  # (gamma, gamma'), (f, gamma_d)
        c = ca.SX.sym("c", N_ADMITTANCE_COEFFICIENTS)
        gn = _admittance_interval(c, g, fg[0], fg[1])
        adm = ca.Function(f"mpfc_admittance_n{n}", [g, fg, c],
                          [gn, ca.jacobian(gn, g), ca.jacobian(gn, fg)])
        gnext, Ag, Bg = adm(xm[nt:nt + 2], ca.vertcat(pm[L.force], pm[L.gamma_reference]),
                            extra[0])
        parts.append(gnext)
        A_rows.append(ca.horzcat(ca.MX(2, nt), Ag))
        B_rows.append(ca.horzcat(ca.MX(2, nu + n), Bg, ca.MX(2, rest - 2)))
    xm_next = ca.vertcat(*parts)
    A, B = ca.vertcat(*A_rows), ca.vertcat(*B_rows)
    y, Jy = output(qn)
    model = ca.Function(f"mpfc_model_n{n}", [xm, wm, pm, qn, *extra],
                        [dense(xm_next), dense(A.T), dense(B.T), dense(y), dense(Jy.T)])
    return _functions(L, f"n{n}", model, (xm, wm, pm, *extra), xm_next, (x, w, tau), xn,
                      A_r, B_r, output)


class HorizonKernel:
    """``linearize``: all intervals of the whole model (4.40a) at once, the arm, timing law
    and admittance, laid out as row-major (N, ...) arrays; ``step_model``: one interval of
    it; ``interval``: one arm interval, with derivatives; ``step``: one, without;
    ``output``: h(q) and dh/dq at one node. ``arm``: the arm model of ocp/model.py's
    protocol; the route (module docstring) is ``analytic`` when it has
    ``acceleration_derivatives``, else ``ad``."""

    def __init__(self, arm, horizon_steps: int, period_s: float, substeps: int = 1,
                 compile: bool = True, admittance_step: AdmittanceStep | None = None,
                 layout: OcpLayout | None = None):
        if layout is None:  # without the depth delta_0 of (3.31)
            layout = OcpLayout.make(arm.n, arm.m, admittance_step is not None)
        self.layout = L = layout
        self.N = horizon_steps
        self.nx, self.nu, self.n_param = L.nx, L.nu, L.n_param
        self.route = "analytic" if hasattr(arm, "acceleration_derivatives") else "ad"
        build = _analytic_functions if self.route == "analytic" else _ad_functions
        fns = build(arm, L, period_s, substeps, admittance_step)
        flags = DEFAULT_FLAGS
        if self.route == "analytic":
            flags = NATIVE_FLAGS  # one long straight-line body: -O3 -march=native
        model = fns["model"]
        name = (f"mpfc_model{self.N}x{self.nx}p{self.n_param}"
                + ("" if L.n == 2 and self.route == "ad" else f"n{L.n}{self.route}"))
        # p and the admittance's coefficients are the same for every interval
        shared = [2, 4] if admittance_step is not None else [2]
        self._lin = CompiledFunction(model.map(name, "serial", self.N, shared, []), compile,
                                     flags)
        N, nx, nb, m, n = self.N, self.nx, self.nu + self.n_param, L.m, L.n
        self._shapes = [(N, nx), (N, nx, nx), (N, nx, nb), (N, m), (N, m, n)]
        flat = [np.reshape(b, -1, order="F") for b in self._lin._out]
        self._views = tuple(f.reshape(s) for f, s in zip(flat, self._shapes, strict=True))
        self._step_model = CompiledFunction(fns["step_model"], compile, flags)
        self._step = CompiledFunction(fns["step"], compile, flags)
        self._step_inputs = tuple(self._step.input_buffer(i) for i in range(3))  # arm_steps
        self._interval = CompiledFunction(fns["interval"], compile, flags)
        self._output = CompiledFunction(fns["output"], compile, flags)
        self.compiled = all(f.compiled for f in (self._lin, self._step, self._interval,
                                                  self._output, self._step_model))
        self._coefficients: tuple[np.ndarray, ...] = ()
        if admittance_step is not None:
            self.set_admittance(admittance_step)

    def set_admittance(self, step: AdmittanceStep) -> None:
        """The admittance (its step's numbers) the model (4.41d) uses from now on: an input
        of the compiled code, no compile. Written into the functions' own input buffers too,
        which C code that calls them itself (solvers/preparation.py) reads."""
        if not self.layout.admittance:
            raise ValueError("set_admittance: the model was built without an admittance")
        c = admittance_coefficients(step)
        self._coefficients = (c,)
        for f, i in ((self._lin, 4), (self._step_model, 3)):
            f.set_input(i, c)

    @property
    def compiled_functions(self) -> tuple[CompiledFunction, CompiledFunction]:
        """(step_model, linearize) as compiled functions, for C code that calls them itself
        (solvers/preparation.py; CompiledFunction.c_entry). linearize's inputs: X (N, nx),
        W (N, nu), p, Qn (N, n), row-major; its outputs: those of ``linearize``."""
        return self._step_model, self._lin

    def linearize(self, X: np.ndarray, W: np.ndarray, p: np.ndarray, Qn: np.ndarray):
        """X (N, nx) at nodes 0..N-1, W (N, nu), p (n_param,), Qn (N, n) at nodes 1..N ->
        x_{k+1} (N, nx), A (N, nx, nx), B (N, nx, nu + n_param) (columns w, p), y (N, m),
        dy/dq (N, m, n): views of the kernel's buffers, overwritten by the next call."""
        out = self._lin(X.T, W.T, p, Qn.T, *self._coefficients)
        if not self.compiled:  # the VM's fresh arrays
            return tuple(np.reshape(b, -1, order="F").reshape(shape) for b, shape in zip(
                out, self._shapes, strict=True))
        return self._views

    def step_model(self, x: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_{k+1} of the whole model (4.40a) over one interval."""
        (xn,) = self._step_model(x, w, p, *self._coefficients)
        return xn.ravel().copy()

    def step(self, xr: np.ndarray, w: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        """x_r_{k+1} of (q, q', theta, theta') over one interval."""
        (xn,) = self._step(xr, w, tau_ext)
        return xn.ravel().copy()

    def arm_steps(self, xr: np.ndarray, torques: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        """x_r after :meth:`step` under each row u (n,) of ``torques`` in turn, the rest of w
        (the timing input) 0 and the contact torque tau_ext held: the compiled step on its
        own input buffers, each interval's x_r_{k+1} copied into them, the same numbers as
        the steps one call each."""
        f, n = self._step, self.layout.n
        x_in, w_in, tau_in = self._step_inputs
        x_in[...] = np.reshape(xr, x_in.shape, order="F")
        w_in[...] = 0.0
        tau_in[...] = np.reshape(tau_ext, tau_in.shape, order="F")
        for u in torques:
            w_in[:n, 0] = u
            (xn,) = f.evaluate()
            x_in[...] = xn
        return x_in.ravel().copy()

    def interval(self, xr: np.ndarray, w: np.ndarray, tau_ext: np.ndarray):
        """x_r_{k+1} (2n + 2,), dF/dx_r (2n + 2, 2n + 2), dF/d(w, tau_ext) (2n + 2, 2n + 1)
        of one interval."""
        xn, A, B = self._interval(xr, w, tau_ext)
        return xn.ravel().copy(), A.copy(), B.copy()

    def output(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """y = h(q) (m,) (5.2b) and dh/dq (m, n) at one node."""
        y, J = self._output(q)
        return y.ravel().copy(), J.copy()
