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


class HorizonKernel:
    """``linearize``: all intervals at once; ``interval``: one, with derivatives; ``step``:
    one, without; ``output``: h(q) and dh/dq at one node."""

    def __init__(self, arm: PlanarArmModel, horizon_steps: int, period_s: float,
                 substeps: int = 1, compile: bool = True):
        self.N = horizon_steps
        x, w, p, xn = _rk4_interval(arm, period_s, substeps)
        qn = ca.SX.sym("qn", 2)  # the next node's joint positions, for the cost
        y = arm.tool_position(qn)
        dense = ca.densify
        interval = ca.Function(
            "mpfc_interval", [x, w, p, qn],
            [dense(xn), dense(ca.jacobian(xn, x)), dense(ca.jacobian(xn, ca.vertcat(w, p))),
             dense(y), dense(ca.jacobian(y, qn))])
        self._lin = CompiledFunction(interval.map(f"mpfc_horizon{self.N}", "serial", self.N,
                                                  [], []), compile)
        self._step = CompiledFunction(ca.Function("mpfc_step", [x, w, p], [dense(xn)]), compile)
        self._interval = CompiledFunction(ca.Function(
            "mpfc_interval_jac", [x, w, p],
            [dense(xn), dense(ca.jacobian(xn, x)), dense(ca.jacobian(xn, ca.vertcat(w, p)))]),
            compile)
        self._output = CompiledFunction(ca.Function(
            "mpfc_output", [qn], [dense(y), dense(ca.jacobian(y, qn))]), compile)
        self.compiled = all(f.compiled for f in (self._lin, self._step, self._interval,
                                                  self._output))

    def linearize(self, X6: np.ndarray, W: np.ndarray, tau_ext: np.ndarray, Qn: np.ndarray):
        """X6 (N, 6) at nodes 0..N-1, W (N, 3), tau_ext (2,), Qn (N, 2) at nodes 1..N ->
        x_{k+1} (N, 6), A (N, 6, 6), B (N, 6, 5) (columns w, tau_ext), y (N, 2), dy/dq (N, 2, 2)."""
        N = self.N
        P = np.broadcast_to(np.asarray(tau_ext, dtype=float)[:, None], (2, N))
        xn, A, B, y, J = self._lin(X6.T, W.T, P, Qn.T)
        return (xn.T.copy(), A.T.reshape(N, 6, 6).transpose(0, 2, 1).copy(),
                B.T.reshape(N, 5, 6).transpose(0, 2, 1).copy(), y.T.copy(),
                J.T.reshape(N, 2, 2).transpose(0, 2, 1).copy())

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
