"""The OCP's model: the augmented system (4.40a) discretized once, with exact Jacobians.

For n joints and an m-dimensional tool point (ocp/layout.py): state
x = (q (n), q' (n), theta, theta' [, gamma, gamma']), input w = (u (n), v), parameters
p = (tau_ext (n), f, gamma_d [, delta_0]) (ocp/problem.py, parameters):

- the arm (5.2a) without gravity (the FRI adds g(q)), with the held contact torque
  tau_ext = J(q_0)^T f_tool (the -J^T F term), and the timing law theta'' = v (2.15): RK4
  over each period on the compiled CasADi model (ocp/horizon.py), its Jacobians exact;
- the admittance (4.38) driven by the exerted force f and the reference gamma_d: its exact
  zero-order-hold step with anti-windup (ocp/admittance_step.py);
- the output y = h(q), the tool point (5.2b), and dh/dq, for the cost.

Every evaluation takes p as an argument: the model holds no per-solve state.

The protocol the OCP takes (three objects, no robot-specific code in ocp/):

- the **arm model** (``arm``): ``n`` joints, ``m`` outputs, and CasADi expressions
  ``acceleration(q, v, tau)`` -> q'' (n,) of (5.1) without g(q), friction included, and
  ``tool_position(q)`` -> y (m,) (5.2b); optionally ``acceleration_derivatives(q, v, tau)``
  -> (q'', dq''/d(q, q'), dq''/dtau), which selects the stage-wise sensitivity route of
  ocp/horizon.py. Implementations: ocp/arm_model.py's PlanarArmModel (the planar LWR IV,
  n = m = 2, path-plane coordinates) and arm/dynamics.py's ArmDynamics (any revolute
  chain from Pinocchio, m = 3, base frame); :func:`controller_arm_model` picks one;
- the **numeric robot** (``robot``): ``nq`` = n, ``tool_position(q)`` (m,) and
  ``tool_jacobian(q)`` (m, n) in the same coordinates as the arm model's output (robot.py's
  RobotModel, lwr7/robot.py's Lwr7Model), for the parameters and the re-initialization;
- the **force direction** (``direction``, admittance.py's ForceDirection): ``path``,
  d(theta), ``path_terms(theta)`` -> (p, dp/dtheta, d, dd/dtheta) each (K, m),
  ``exerted_force(theta, f_tool)`` and ``updated_path(theta, gamma)`` (4.39); for a 3-D path
  (lwr7/paths.py's Path3D) d is a unit axis of its frame (normal, binormal, tangent) or a
  fixed axis (a table's normal).
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import Admittance
from mpfc_drake.ocp.admittance_step import AdmittanceStep
from mpfc_drake.ocp.layout import OcpLayout
from mpfc_drake.robot import JointFriction

#: The planar layout's (n = m = 2) entries of p, kept for existing callers; n-joint code
#: reads them from the problem's ``layout`` (ocp/layout.py).
_PLANAR = OcpLayout.make(2, 2, True, depth=True)
P_TAU = _PLANAR.tau  # tau_ext = J(q_0)^T f_tool [N m] (5.2a)
P_FORCE = _PLANAR.force  # f, the exerted force along d [N] (4.23)
P_GAMMA_REF = _PLANAR.gamma_reference  # gamma_d [m] (4.30)
P_DEPTH = _PLANAR.depth  # delta_0, the measured depth along d [m] ((3.31) only)


def controller_arm_model(robot, friction: JointFriction | None):
    """The arm model of the protocol for a numeric robot: the planar closed form for the
    planar LWR IV (robot.py's RobotModel), else arm/dynamics.py's ArmDynamics built from
    the robot's Pinocchio ``model`` and ``tool_frame`` (gravity ignored: the FRI adds it)."""
    from mpfc_drake.robot import RobotModel

    if isinstance(robot, RobotModel):
        from mpfc_drake.ocp.arm_model import PlanarArmModel

        return PlanarArmModel(robot, friction)
    from mpfc_drake.arm.dynamics import ArmDynamics

    return ArmDynamics(robot.model, robot.tool_frame, friction)


class OcpModel:
    """x_{k+1} = F(x_k, w_k, p) of (4.40a) over one period, and its derivatives.

    ``arm``: the arm model (module docstring); None: :func:`controller_arm_model` of
    ``robot`` and ``friction``, built with the compiled kernel on first use."""

    def __init__(self, robot, friction: JointFriction | None,
                 admittance: Admittance | None, period_s: float, horizon_steps: int,
                 substeps: int, gamma_bounds: tuple[float, float], depth: bool = False,
                 arm=None):
        self.robot = robot
        self.friction = friction
        self.admittance = admittance
        self.period_s = period_s
        self.N = horizon_steps
        self.substeps = substeps
        self.arm = arm
        n = robot.nq if arm is None else arm.n
        m = (len(robot.tool_position(np.zeros(n))) if arm is None else arm.m)
        self.layout = L = OcpLayout.make(n, m, admittance is not None, depth)
        self.nx, self.nu, self.n_param = L.nx, L.nu, L.n_param
        self.admittance_step = (AdmittanceStep(admittance, period_s, gamma_bounds)
                                if admittance is not None else None)
        self._kernel = None

    def set_admittance(self, admittance: Admittance) -> None:
        """Another admittance law (4.38) from now on (its mass, damping, stiffness, F_d,
        gamma_d; the same bounds): its exact step, and the compiled model's numbers (an
        input of the generated code: nothing compiles)."""
        if self.admittance_step is None:
            raise ValueError("set_admittance: the model was built without an admittance")
        self.admittance = admittance
        self.admittance_step = AdmittanceStep(admittance, self.period_s,
                                              self.admittance_step.gamma_bounds)
        if self._kernel is not None:
            self._kernel.set_admittance(self.admittance_step)

    @property
    def kernel(self):
        """The compiled model (ocp/horizon.py), built (and checked) on first use."""
        if self._kernel is None:
            from mpfc_drake.ocp.horizon import HorizonKernel

            if self.arm is None:
                self.arm = controller_arm_model(self.robot, self.friction)
            self._kernel = HorizonKernel(self.arm, self.N, self.period_s, self.substeps,
                                         admittance_step=self.admittance_step,
                                         layout=self.layout)
        return self._kernel

    def _admittance(self, G: np.ndarray, p: np.ndarray):
        L = self.layout
        return self.admittance_step(G, float(p[L.force]),
                                    float(p[L.gamma_reference]))  # (4.41d)

    # -- one interval -----------------------------------------------------------------------
    def discrete(self, x: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_{k+1} = F(x_k, w_k, p)."""
        L = self.layout
        nt = L.n_timing
        xr = self.kernel.step(x[:nt], w, p[L.tau])
        if self.admittance is None:
            return xr
        return np.concatenate([xr, self._admittance(x[nt:nt + 2], p)[0]])

    def discrete_jacobians(self, x: np.ndarray, w: np.ndarray, p: np.ndarray):
        """(x_{k+1}, dF/dx (nx, nx), [dF/dw, dF/dp] (nx, nu + n_param))."""
        L = self.layout
        nx, nu, nt = self.nx, self.nu, L.n_timing
        xr, Ar, Br = self.kernel.interval(x[:nt], w, p[L.tau])
        A = np.zeros((nx, nx))
        B = np.zeros((nx, nu + self.n_param))
        A[:nt, :nt] = Ar
        B[:nt, :nu + L.n] = Br  # columns w, then tau_ext (p's first entries)
        if self.admittance is None:
            return xr, A, B
        g, saturated = self._admittance(x[nt:nt + 2], p)
        self._admittance_jacobians(A[None], B[None], ~np.atleast_1d(saturated))
        return np.concatenate([xr, g]), A, B

    def _admittance_jacobians(self, A: np.ndarray, B: np.ndarray, free: np.ndarray) -> None:
        """The admittance rows of dF/dx (K, nx, nx) and dF/d(w, p) (K, nx, nu + n_param) of
        the nodes ``free`` (K,) where the step is not saturated (zero where it is)."""
        step, nu, L = self.admittance_step, self.nu, self.layout
        g = slice(L.gamma, L.gamma_dot + 1)
        A[free, g, g] = step.Ad
        B[free, g, nu + L.force] = step.d_force
        B[free, g, nu + L.gamma_reference] = step.d_reference

    # -- the horizon ------------------------------------------------------------------------
    def linearize(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """All N intervals at (X, W) in one compiled call (the arm, the timing law and the
        admittance): x_{k+1} (N, nx), A_k (N, nx, nx), B_k = [dF/dw, dF/dp]
        (N, nx, nu + n_param), and the output at the nodes 1..N: y (N, m), dy/dq (N, m, n)."""
        return tuple(v.copy() for v in self.kernel.linearize(X[:self.N], W, p,
                                                             X[1:, self.layout.q]))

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
