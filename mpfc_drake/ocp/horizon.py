"""The arm and timing law over the whole horizon in one compiled call, with exact Jacobians.

For the real-time iteration: RK4 over each of the N intervals of x_r = (q, q', theta, theta')
with input w = (u, v) and the held contact torque p = tau_ext, and its Jacobians
dF/dx_r, dF/d(w, p) by CasADi's algorithmic differentiation of the closed-form model
(ocp/arm_model.py); plus the tool point h(q) and dh/dq at the nodes 1..N for the cost.
The same interval and output, one node at a time, serve the NLP solvers' evaluators: the
one discretization of the OCP (Pinocchio's RK4 is its oracle in tests/_oracle.py).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mpfc_drake.ocp.admittance_step import AdmittanceStep
from mpfc_drake.ocp.arm_model import PlanarArmModel
from mpfc_drake.ocp.codegen import CompiledFunction


def _rk4_interval(arm: PlanarArmModel, period_s: float, substeps: int):
    x, w, p = ca.SX.sym("x", 6), ca.SX.sym("w", 3), ca.SX.sym("p", 2)

    def f(xr):
        acc = arm.acceleration(xr[0:2], xr[2:4], w[0:2] + p)  # (5.2a), tau_ext of (5.1)
        return ca.vertcat(xr[2:4], acc, xr[5], w[2])  # theta'' = v (2.15)

    h = period_s / substeps
    xr = x
    for _ in range(substeps):
        k1 = f(xr)
        k2 = f(xr + 0.5 * h * k1)
        k3 = f(xr + 0.5 * h * k2)
        k4 = f(xr + h * k3)
        xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x, w, p, xr


def _admittance_interval(step: AdmittanceStep, g, p):
    """(4.41d): the admittance's exact ZOH step (ocp/admittance_step.py) with its anti-windup:
    gamma clipped to its bounds, at rest there (derivatives zero on the bound)."""
    a = step.admittance
    acc = (a.desired_force_N - p[2] + a.stiffness_N_per_m * p[3]) / a.mass_kg  # p: f, gamma_d
    Ad, bd = step.Ad, step.bd
    nxt0 = Ad[0, 0] * g[0] + Ad[0, 1] * g[1] + bd[0] * acc
    nxt1 = Ad[1, 0] * g[0] + Ad[1, 1] * g[1] + bd[1] * acc
    lo, hi = step.gamma_bounds
    saturated = ca.logic_or(nxt0 < lo, nxt0 > hi)
    return ca.vertcat(ca.fmin(ca.fmax(nxt0, lo), hi), ca.if_else(saturated, 0.0, nxt1))


class HorizonKernel:
    """``linearize``: all intervals of the whole model (4.40a) at once, the arm, timing law
    and admittance, laid out as row-major (N, ...) arrays; ``step_model``: one interval of
    it; ``interval``: one arm interval, with derivatives; ``step``: one, without;
    ``output``: h(q) and dh/dq at one node."""

    def __init__(self, arm: PlanarArmModel, horizon_steps: int, period_s: float,
                 substeps: int = 1, compile: bool = True,
                 admittance_step: AdmittanceStep | None = None, n_param: int = 4):
        self.N = horizon_steps
        self.nx = 6 if admittance_step is None else 8
        self.n_param = n_param
        x, w, p, xn = _rk4_interval(arm, period_s, substeps)
        qn = ca.SX.sym("qn", 2)  # the next node's joint positions, for the cost
        y = arm.tool_position(qn)
        dense = ca.densify
        # The whole model: x (nx), w (3), p (n_param): the arm's tau_ext = p[0:2].
        xm, pm = ca.SX.sym("xm", self.nx), ca.SX.sym("pm", n_param)
        arm_next = ca.substitute(xn, ca.vertcat(x, p), ca.vertcat(xm[:6], pm[:2]))
        xm_next = (arm_next if admittance_step is None else
                   ca.vertcat(arm_next, _admittance_interval(admittance_step, xm[6:8], pm)))
        # Jacobians transposed: CasADi's column-major buffers are then row-major (N, ., .).
        model = ca.Function(
            "mpfc_model", [xm, w, pm, qn],
            [dense(xm_next), dense(ca.jacobian(xm_next, xm).T),
             dense(ca.jacobian(xm_next, ca.vertcat(w, pm)).T), dense(y),
             dense(ca.jacobian(y, qn).T)])
        self._lin = CompiledFunction(model.map(f"mpfc_model{self.N}x{self.nx}p{n_param}",
                                               "serial", self.N, [2], []), compile)
        N, nx, nb = self.N, self.nx, 3 + n_param
        flat = [np.reshape(b, -1, order="F") for b in self._lin._out]
        self._views = (flat[0].reshape(N, nx), flat[1].reshape(N, nx, nx),
                       flat[2].reshape(N, nx, nb), flat[3].reshape(N, 2),
                       flat[4].reshape(N, 2, 2))
        self._step_model = CompiledFunction(ca.Function(
            f"mpfc_step_model{self.nx}p{n_param}", [xm, w, pm], [dense(xm_next)]), compile)
        self._step = CompiledFunction(ca.Function("mpfc_step", [x, w, p], [dense(xn)]), compile)
        self._interval = CompiledFunction(ca.Function(
            "mpfc_interval_jac", [x, w, p],
            [dense(xn), dense(ca.jacobian(xn, x)), dense(ca.jacobian(xn, ca.vertcat(w, p)))]),
            compile)
        self._output = CompiledFunction(ca.Function(
            "mpfc_output", [qn], [dense(y), dense(ca.jacobian(y, qn))]), compile)
        self.compiled = all(f.compiled for f in (self._lin, self._step, self._interval,
                                                  self._output, self._step_model))

    def linearize(self, X: np.ndarray, W: np.ndarray, p: np.ndarray, Qn: np.ndarray):
        """X (N, nx) at nodes 0..N-1, W (N, 3), p (n_param,), Qn (N, 2) at nodes 1..N ->
        x_{k+1} (N, nx), A (N, nx, nx), B (N, nx, 3 + n_param) (columns w, p), y (N, 2),
        dy/dq (N, 2, 2): views of the kernel's buffers, overwritten by the next call."""
        out = self._lin(X.T, W.T, p, Qn.T)
        if not self.compiled:  # the VM's fresh arrays
            N, nx = self.N, self.nx
            return tuple(np.reshape(b, -1, order="F").reshape(shape) for b, shape in zip(
                out, [(N, nx), (N, nx, nx), (N, nx, 3 + self.n_param), (N, 2), (N, 2, 2)],
                strict=True))
        return self._views

    def step_model(self, x: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_{k+1} of the whole model (4.40a) over one interval."""
        (xn,) = self._step_model(x, w, p)
        return xn.ravel().copy()

    def step(self, x6: np.ndarray, w: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
        (xn,) = self._step(x6, w, tau_ext)
        return xn.ravel().copy()

    def interval(self, x6: np.ndarray, w: np.ndarray, tau_ext: np.ndarray):
        """x_{k+1} (6,), dF/dx (6, 6), dF/d(w, tau_ext) (6, 5) of one interval."""
        xn, A, B = self._interval(x6, w, tau_ext)
        return xn.ravel().copy(), A.copy(), B.copy()

    def output(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """y = h(q) (2,) (5.2b) and dh/dq (2, 2) at one node."""
        y, J = self._output(q)
        return y.ravel().copy(), J.copy()
