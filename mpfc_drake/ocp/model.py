"""The OCP's model: the augmented system (4.40a) discretized once, with exact Jacobians.

State x = (q2, q4, q2', q4', theta, theta' [, gamma, gamma']), input w = (u2, u4, v),
parameters p = (tau_ext2, tau_ext4, f, gamma_d [, delta_0]) (ocp/problem.py, parameters):

- the arm (5.2a) without gravity (the FRI adds g(q)), with the held contact torque
  tau_ext = J(q_0)^T f_tool (the -J^T F term), and the timing law theta'' = v (2.15): RK4
  over each period on the compiled CasADi closed form (ocp/arm_model.py, ocp/horizon.py),
  its Jacobians by algorithmic differentiation;
- the admittance (4.38) driven by the exerted force f and the reference gamma_d: its exact
  zero-order-hold step with anti-windup (ocp/admittance_step.py);
- the output y = h(q), the tool point (5.2b), and dh/dq, for the cost.

Every evaluation takes p as an argument: the model holds no per-solve state.
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import Admittance
from mpfc_drake.ocp.admittance_step import AdmittanceStep
from mpfc_drake.robot import JointFriction, RobotModel

#: Entries of the parameter vector p.
P_TAU = slice(0, 2)  # tau_ext = J(q_0)^T f_tool [N m] (5.2a)
P_FORCE = 2  # f, the exerted force along d [N] (4.23)
P_GAMMA_REF = 3  # gamma_d [m] (4.30)
P_DEPTH = 4  # delta_0, the measured depth along d [m] (predictive impedance (3.31) only)


class OcpModel:
    """x_{k+1} = F(x_k, w_k, p) of (4.40a) over one period, and its derivatives."""

    def __init__(self, robot: RobotModel, friction: JointFriction | None,
                 admittance: Admittance | None, period_s: float, horizon_steps: int,
                 substeps: int, gamma_bounds: tuple[float, float], n_param: int = 4):
        self.robot = robot
        self.friction = friction
        self.admittance = admittance
        self.period_s = period_s
        self.N = horizon_steps
        self.substeps = substeps
        self.nx = 8 if admittance is not None else 6
        self.nu = 3
        self.n_param = n_param
        self.admittance_step = (AdmittanceStep(admittance, period_s, gamma_bounds)
                                if admittance is not None else None)
        self._kernel = None

    @property
    def kernel(self):
        """The compiled closed form (ocp/horizon.py), built (and checked against Pinocchio)
        on first use."""
        if self._kernel is None:
            from mpfc_drake.ocp.arm_model import PlanarArmModel
            from mpfc_drake.ocp.horizon import HorizonKernel

            self._kernel = HorizonKernel(PlanarArmModel(self.robot, self.friction), self.N,
                                         self.period_s, self.substeps,
                                         admittance_step=self.admittance_step,
                                         n_param=self.n_param)
        return self._kernel

    def _admittance(self, G: np.ndarray, p: np.ndarray):
        return self.admittance_step(G, float(p[P_FORCE]), float(p[P_GAMMA_REF]))  # (4.41d)

    # -- one interval -----------------------------------------------------------------------
    def discrete(self, x: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_{k+1} = F(x_k, w_k, p)."""
        xr = self.kernel.step(x[:6], w, p[P_TAU])
        if self.admittance is None:
            return xr
        return np.concatenate([xr, self._admittance(x[6:8], p)[0]])

    def discrete_jacobians(self, x: np.ndarray, w: np.ndarray, p: np.ndarray):
        """(x_{k+1}, dF/dx (nx, nx), [dF/dw, dF/dp] (nx, nu + n_param))."""
        nx, nu = self.nx, self.nu
        xr, Ar, Br = self.kernel.interval(x[:6], w, p[P_TAU])
        A = np.zeros((nx, nx))
        B = np.zeros((nx, nu + self.n_param))
        A[:6, :6] = Ar
        B[:6, :nu + 2] = Br
        if self.admittance is None:
            return xr, A, B
        g, saturated = self._admittance(x[6:8], p)
        self._admittance_jacobians(A[None], B[None], ~np.atleast_1d(saturated))
        return np.concatenate([xr, g]), A, B

    def _admittance_jacobians(self, A: np.ndarray, B: np.ndarray, free: np.ndarray) -> None:
        """The admittance rows of dF/dx (K, nx, nx) and dF/d(w, p) (K, nx, nu + n_param) of
        the nodes ``free`` (K,) where the step is not saturated (zero where it is)."""
        step, nu = self.admittance_step, self.nu
        A[free, 6:8, 6:8] = step.Ad
        B[free, 6:8, nu + P_FORCE] = step.d_force
        B[free, 6:8, nu + P_GAMMA_REF] = step.d_reference

    # -- the horizon ------------------------------------------------------------------------
    def linearize(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """All N intervals at (X, W) in one compiled call (the arm, the timing law and the
        admittance): x_{k+1} (N, nx), A_k (N, nx, nx), B_k = [dF/dw, dF/dp]
        (N, nx, nu + n_param), and the output at the nodes 1..N: y (N, 2), dy/dq (N, 2, 2)."""
        return tuple(v.copy() for v in self.kernel.linearize(X[:self.N], W, p, X[1:, 0:2]))

    def output(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """y = h(q) (5.2b) and dh/dq at one node."""
        return self.kernel.output(q)

    def rollout(self, x0: np.ndarray, W: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The states from x0 under the inputs W (K, nu): (K + 1, nx)."""
        X = np.empty((len(W) + 1, self.nx))
        X[0] = x0
        for k, w in enumerate(W):
            X[k + 1] = self.discrete(X[k], w, p)
        return X

    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """The warm start for the next sample: drop the first node, repeat the last input."""
        Xs, Ws = np.empty_like(X), np.empty_like(W)
        Xs[:-1], Ws[:-1], Ws[-1] = X[1:], W[1:], W[-1]
        Xs[-1] = self.kernel.step_model(X[-1], W[-1], p)  # one compiled call (4.40a)
        return Xs, Ws
