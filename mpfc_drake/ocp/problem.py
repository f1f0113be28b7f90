"""The optimal control problem of predictive path following with force feedback.

One problem object, several solvers (ocp/nlp.py: SNOPT, IPOPT; ocp/rti.py: real-time
iteration). The problem is split into model, cost and constraints:

- model: the augmented system (4.40a) with state
  x = (q2, q4, q2', q4', theta, theta' [, gamma, gamma']) and input w = (u2, u4, v):
  the arm (5.2a) without gravity (the FRI adds g(q)) from Pinocchio, the timing law
  theta'' = v (2.15), the admittance (4.38); the arm and timing law discretized by RK4
  over each period with exact Jacobians from Pinocchio's analytical ABA derivatives, the
  linear admittance by its exact zero-order-hold solution (multiple shooting).
- cost: (5.4) at the shooting nodes, as least-squares residuals r_k so that Gauss-Newton
  (RTI) and the NLP solvers share it: J = period * sum_k ||r_k||^2 (4.41a).
- constraints: x_0 = measured state (4.41b-d), x_{k+1} = F(x_k, w_k), boxes on q, q',
  theta, theta', gamma (nodes 1..N) and on w (nodes 0..N-1) (4.41f, 4.41g).

Per-solve parameters: the measured force, held over the horizon (Remark 5.1) both as the
exerted force f along d (admittance input) and as the joint torque J(q_0)^T f_tool it
puts on the arm (the -J^T F term of (5.2a)); and the admittance reference gamma_d (4.30),
which the adaptive admittance moves with the online stiffness estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from mpfc_drake.admittance import Admittance, ForceDirection, make_admittance
from mpfc_drake.config import Scenario
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.task import make_task


@dataclass(frozen=True)
class OcpSettings:
    """Controller settings, checked by the scenario schema and frozen after setup."""

    period_s: float
    horizon_steps: int
    weights_w: tuple[float, float, float]
    weights_r: tuple[float, float, float]
    q_bound: tuple[float, float]
    v_bound: tuple[float, float]
    u_bound: tuple[float, float]
    theta_bounds: tuple[float, float]
    theta_dot_bounds: tuple[float, float]
    theta_ddot_bounds: tuple[float, float]
    gamma_bounds: tuple[float, float]
    theta_final: float
    substeps: int = 1
    input_reference: str = "held_force"
    """What the input cost of (5.4) is measured from: ``held_force`` (u + J(q_0)^T f, the
    torque beyond what holds the measured force, Remark 5.1) or ``zero`` (the literal u)."""
    # -- predictive impedance (3.31) only; force_weight 0: the problem above, unchanged --
    force_weight: float = 0.0
    """w_f of the force-error residual sqrt(w_f) (F_d - f^_k) at every node (3.31)."""
    desired_force: float = 0.0
    """F_d of that residual [N]."""
    assumed_stiffness: float = 0.0
    """k^_e of the force prediction f^_k [N/m]."""

    @staticmethod
    def from_scenario(s: Scenario) -> OcpSettings:
        c = s.controller
        return OcpSettings(
            period_s=c.period, horizon_steps=c.horizon_steps,
            weights_w=tuple(c.weights_w), weights_r=tuple(c.weights_r),
            q_bound=tuple(c.q_bound), v_bound=tuple(c.v_bound), u_bound=tuple(c.u_bound),
            theta_bounds=s.path.parameter_range(),
            theta_dot_bounds=tuple(c.theta_dot_bounds),
            theta_ddot_bounds=tuple(c.theta_ddot_bounds),
            gamma_bounds=tuple(s.admittance.gamma_bounds),
            theta_final=s.path.theta_max if c.theta_final is None else c.theta_final,
            substeps=c.integrator_substeps, input_reference=c.input_cost_reference,
            **_predictive_impedance_settings(s))


def _predictive_impedance_settings(s: Scenario) -> dict:
    """The force residual's settings for controller.kind predictive_impedance, else none."""
    if s.controller.kind != "predictive_impedance":
        return {}
    return {"force_weight": s.controller.force_weight,
            "desired_force": s.admittance.desired_force,
            "assumed_stiffness": s.assumed_stiffness}


class PathFollowingOcp:
    """Problem (2.26) or, with an admittance, (4.41), for the planar LWR IV."""

    def __init__(self, robot: RobotModel, direction: ForceDirection, settings: OcpSettings,
                 admittance: Admittance | None = None, friction: JointFriction | None = None):
        self.robot = robot
        self.direction = direction
        self.path = direction.path
        self.s = settings
        self.admittance = admittance
        self.friction = friction
        self.nx = 8 if admittance is not None else 6
        self.nu = 3
        self.N = settings.horizon_steps
        self.h = settings.period_s / settings.substeps
        # Parameters of the current solve (set by set_parameters).
        self.f_exerted = 0.0
        self.tau_ext = np.zeros(2)
        self.gamma_reference = admittance.gamma_reference_m if admittance is not None else 0.0
        s = settings
        inf = np.inf
        lo = [-s.q_bound[0], -s.q_bound[1], -s.v_bound[0], -s.v_bound[1],
              s.theta_bounds[0], s.theta_dot_bounds[0]]
        hi = [s.q_bound[0], s.q_bound[1], s.v_bound[0], s.v_bound[1],
              s.theta_bounds[1], s.theta_dot_bounds[1]]
        if admittance is not None:
            # gamma's bounds (4.41f) are kept by the admittance step's anti-windup
            # (admittance_step): gamma does not depend on w, so as QP rows they could only
            # make the QP infeasible (issue 18: a soft wall or lost contact drove every QP
            # after the first failure infeasible).
            lo += [-inf, -inf]
            hi += [inf, inf]
        self.x_lower, self.x_upper = np.array(lo), np.array(hi)
        self.w_lower = np.array([-s.u_bound[0], -s.u_bound[1], s.theta_ddot_bounds[0]])
        self.w_upper = np.array([s.u_bound[0], s.u_bound[1], s.theta_ddot_bounds[1]])
        self._sqrt_w = np.sqrt(np.asarray(s.weights_w, dtype=float))
        self._sqrt_r = np.sqrt(np.asarray(s.weights_r, dtype=float))
        self.n_res_state = 3  # (e1, e2, theta - theta_f)
        self.n_res_input = 3  # (u2, u4, v)
        # Parameters p = (tau_ext2, tau_ext4, f, gamma_d): discrete() also returns dF/dp, so
        # that the real-time iteration can update a linearization for a new measurement.
        self.n_param = 4
        # Input reference w_ref = S_ref p of the input cost (input_residual).
        self.input_reference_jacobian = np.zeros((self.nu, self.n_param))
        if settings.input_reference == "held_force":
            self.input_reference_jacobian[0:2, 0:2] = -np.eye(2)  # u_ref = -tau_ext
        elif settings.input_reference != "zero":
            raise ValueError(f"input_reference: {settings.input_reference!r} is not "
                             "held_force | zero")
        if admittance is not None:
            self._Ad, self._bd = self._admittance_zoh()
        self._kernel = None
        # Predictive impedance (3.31): one more residual row a node, the force error.
        self.force_residual = settings.force_weight > 0.0
        #: d r_x / d p of every node (the force row depends on the measured f directly).
        self.residual_parameter_jacobian = np.zeros((self.n_res_state, self.n_param))
        if self.force_residual:
            if admittance is not None:
                raise ValueError("the force-error residual (3.31) replaces the admittance")
            self.n_res_state = 4  # (e1, e2, theta - theta_f, F_d - f^)
            self._sqrt_wf = float(np.sqrt(settings.force_weight))
            self._depth0 = 0.0
            self.residual_parameter_jacobian = np.zeros((4, self.n_param))
            self.residual_parameter_jacobian[3, 2] = -self._sqrt_wf  # d r_f / d f

    @staticmethod
    def from_scenario(scenario: Scenario, friction: JointFriction | None = None):
        """The OCP the scenario's NMPC block solves, built without a diagram: the
        controller's model (no gravity), the path and force direction, the admittance, and
        ``friction`` (default: the scenario's model friction, as make_diagram gives it)."""
        task = make_task(scenario)
        if friction is None:
            friction = task.model_friction
        elif friction.is_zero:
            friction = None
        return PathFollowingOcp(task.robot_model, task.direction,
                                OcpSettings.from_scenario(scenario), make_admittance(scenario),
                                friction)

    # ------------------------------------------------------------------ parameters
    def set_parameters(self, q0: np.ndarray, theta0: float, force_on_tool: np.ndarray) -> None:
        """Hold the measured force over the horizon (Remark 5.1)."""
        f_tool = np.asarray(force_on_tool, dtype=float)
        self.tau_ext = self.robot.tool_jacobian(q0).T @ f_tool  # -J^T F of (5.2a)
        self.f_exerted = self.direction.exerted_force(theta0, f_tool)  # (4.23)
        if self.force_residual:
            self._depth0 = float(self.direction(theta0) @ (self.robot.tool_position(q0)
                                                           - self.path.position(theta0)))

    # ------------------------------------------------------------------ model
    @property
    def parameters(self) -> np.ndarray:
        return np.array([self.tau_ext[0], self.tau_ext[1], self.f_exerted,
                         self.gamma_reference])

    def continuous(self, x: np.ndarray, w: np.ndarray, jacobians: bool = True):
        """Arm and timing law, x_r' = f_r(x_r, w) for x_r = x[:6], and if asked
        (df_r/dx_r, [df_r/dw, df_r/dtau_ext]). The admittance is handled in discrete()."""
        q, v = x[0:2], x[2:4]
        tau = w[0:2] + self.tau_ext
        if self.friction is not None:
            tau = tau - self.friction.torque(v)
        xdot = np.empty(6)
        xdot[0:2] = v
        xdot[4] = x[5]  # timing law (2.15): theta'' = v
        xdot[5] = w[2]
        if not jacobians:
            xdot[2:4] = self.robot.acceleration(q, v, tau)  # (5.2a)
            return xdot
        a, da_dq, da_dv, Minv = self.robot.acceleration_derivatives(q, v, tau)
        xdot[2:4] = a  # (5.2a)
        fx = np.zeros((6, 6))
        fw = np.zeros((6, self.nu + 2))
        fx[0, 2] = fx[1, 3] = 1.0
        fx[2:4, 0:2] = da_dq
        fx[2:4, 2:4] = da_dv
        if self.friction is not None:
            fx[2:4, 2:4] -= Minv * self.friction.derivative(v)[None, :]
        fw[2:4, 0:2] = Minv
        fw[2:4, 3:5] = Minv  # the held contact torque enters like u
        fx[4, 5] = 1.0
        fw[5, 2] = 1.0
        return xdot, fx, fw

    def _admittance_zoh(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact discretization of the linear admittance (4.38) over one period:
        (gamma, gamma')_{k+1} = Ad (gamma, gamma')_k + bd a, a = (F_d - f + k_d gamma_d) / m.
        Exact (no RK4 stability limit: b/m reaches 4.6e3 1/s in the stiffness sweep)."""
        a = self.admittance
        d_g, d_gd, _ = a.partials
        M = np.zeros((3, 3))
        M[0, 1] = 1.0
        M[1, 0], M[1, 1], M[1, 2] = d_g, d_gd, 1.0
        E = expm(M * self.s.period_s)
        return E[:2, :2], E[:2, 2]

    def _admittance_input(self) -> float:
        a = self.admittance
        return (a.desired_force_N - self.f_exerted
                + a.stiffness_N_per_m * self.gamma_reference) / a.mass_kg  # (4.26) / (4.37)

    @property
    def _d_input_d_gamma_reference(self) -> float:
        return self.admittance.stiffness_N_per_m / self.admittance.mass_kg

    def admittance_step(self, g: np.ndarray):
        """(gamma, gamma')_{k+1} = Ad (gamma, gamma')_k + bd a (4.38, 4.41d), one period, for
        one node (2,) or many (K, 2); with anti-windup at the bounds of gamma (4.41f): a step
        that would leave them ends on the bound at rest (gamma' = 0), and its derivatives
        are zero. Returns (next, saturated)."""
        nxt = g @ self._Ad.T + self._bd * self._admittance_input()
        lo, hi = self.s.gamma_bounds
        saturated = (nxt[..., 0] < lo) | (nxt[..., 0] > hi)
        if np.any(saturated):
            nxt[..., 0] = np.clip(nxt[..., 0], lo, hi)
            nxt[..., 1] = np.where(saturated, 0.0, nxt[..., 1])
        return nxt, saturated

    def discrete(self, x: np.ndarray, w: np.ndarray, jacobians: bool = True):
        """x_{k+1} = F(x_k, w_k): RK4 over one period for the arm and timing law, the exact
        zero-order-hold solution for the admittance; with (dF/dx, [dF/dw, dF/dp]) if asked."""
        h = self.h
        xr = x[:6]
        if not jacobians:
            for _ in range(self.s.substeps):
                k1 = self.continuous(xr, w, False)
                k2 = self.continuous(xr + 0.5 * h * k1, w, False)
                k3 = self.continuous(xr + 0.5 * h * k2, w, False)
                k4 = self.continuous(xr + h * k3, w, False)
                xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            if self.admittance is None:
                return xr
            return np.concatenate([xr, self.admittance_step(x[6:8])[0]])
        eye = np.eye(6)
        A = eye.copy()
        B = np.zeros((6, self.nu + 2))
        for _ in range(self.s.substeps):
            k1, a1, b1 = self.continuous(xr, w)
            k2, a2, b2 = self.continuous(xr + 0.5 * h * k1, w)
            K2x = a2 @ (eye + 0.5 * h * a1)
            K2w = a2 @ (0.5 * h * b1) + b2
            k3, a3, b3 = self.continuous(xr + 0.5 * h * k2, w)
            K3x = a3 @ (eye + 0.5 * h * K2x)
            K3w = a3 @ (0.5 * h * K2w) + b3
            k4, a4, b4 = self.continuous(xr + h * k3, w)
            K4x = a4 @ (eye + h * K3x)
            K4w = a4 @ (h * K3w) + b4
            xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            Ax = eye + h / 6.0 * (a1 + 2 * K2x + 2 * K3x + K4x)
            Bw = h / 6.0 * (b1 + 2 * K2w + 2 * K3w + K4w)
            A, B = Ax @ A, Ax @ B + Bw
        if self.admittance is None:
            return xr, A, np.hstack([B, np.zeros((6, 2))])
        nx = self.nx
        Af = np.zeros((nx, nx))
        Bf = np.zeros((nx, self.nu + self.n_param))
        g, saturated = self.admittance_step(x[6:8])
        Af[:6, :6] = A
        Bf[:6, :self.nu + 2] = B
        if not saturated:
            Af[6:8, 6:8] = self._Ad
            Bf[6:8, self.nu + 2] = self._bd * self.admittance.partials[2]  # d/df
            Bf[6:8, self.nu + 3] = self._bd * self._d_input_d_gamma_reference  # d/dgamma_d
        return np.concatenate([xr, g]), Af, Bf

    # ------------------------------------------------------------------ whole horizon
    @property
    def kernel(self):
        """The compiled closed form of discrete() over the horizon (ocp/horizon.py), built
        (and checked against Pinocchio) on first use."""
        if self._kernel is None:
            from mpfc_drake.ocp.arm_model import PlanarArmModel
            from mpfc_drake.ocp.horizon import HorizonKernel

            self._kernel = HorizonKernel(PlanarArmModel(self.robot, self.friction), self.N,
                                         self.s.period_s, self.s.substeps)
        return self._kernel

    def linearize(self, X: np.ndarray, W: np.ndarray):
        """The multiple-shooting linearization at (X, W) in one call: x_{k+1} = F(x_k, w_k)
        (N, nx), A_k = dF/dx (N, nx, nx), B_k = [dF/dw, dF/dp] (N, nx, nu + n_param) for
        k < N, and the node residuals r_x(x_k) (N, 3) with dr_x/dx (N, 3, nx) for k = 1..N."""
        N, nx, nu = self.N, self.nx, self.nu
        xr, Ar, Br, y, Jy = self.kernel.linearize(X[:N, :6], W, self.tau_ext, X[1:, 0:2])
        if self.admittance is None:
            Xn, A = xr, Ar
            B = np.concatenate([Br, np.zeros((N, 6, 2))], axis=2)
        else:
            Xn = np.empty((N, nx))
            Xn[:, :6] = xr
            Xn[:, 6:8], saturated = self.admittance_step(X[:N, 6:8])
            free = ~saturated
            A = np.zeros((N, nx, nx))
            A[:, :6, :6] = Ar
            A[free, 6:8, 6:8] = self._Ad
            B = np.zeros((N, nx, nu + self.n_param))
            B[:, :6, :nu + 2] = Br
            B[free, 6:8, nu + 2] = self._bd * self.admittance.partials[2]
            B[free, 6:8, nu + 3] = self._bd * self._d_input_d_gamma_reference
        r, Jr = self._node_residuals(X[1:], y, Jy)
        return Xn, A, B, r, Jr

    def _node_residuals(self, Xk: np.ndarray, y: np.ndarray, Jy: np.ndarray):
        """state_residual() at many nodes at once, from h(q) and dh/dq given."""
        theta = Xk[:, 4]
        sw = self._sqrt_w
        K = len(Xk)
        r = np.empty((K, self.n_res_state))
        Jr = np.zeros((K, self.n_res_state, self.nx))
        if self.admittance is None:
            target, de_dtheta = self.path.position(theta), -self.path.first(theta)
        else:
            gamma = Xk[:, 6, None]
            p, dp, d, dd = self.direction.path_terms(theta)
            target = p + d * gamma  # (4.39)
            de_dtheta = -(dp + dd * gamma)
            Jr[:, 0:2, 6] = -sw[0:2] * d
        r[:, 0:2] = sw[0:2] * (y - target)  # (4.41e)
        r[:, 2] = sw[2] * (theta - self.s.theta_final)  # (5.4)
        Jr[:, 0:2, 0:2] = sw[0:2, None] * Jy
        Jr[:, 0:2, 4] = sw[0:2] * de_dtheta
        Jr[:, 2, 4] = sw[2]
        if self.force_residual:
            self._force_rows(theta, y, Jy, r, Jr)
        return r, Jr

    def _force_rows(self, theta, y, Jy, r, Jr) -> None:
        """Predictive impedance (3.31): r_f = sqrt(w_f) (F_d - f^_k), the force predicted by
        the spring model from the measured one, f^_k = f + k^_e (delta_k - delta_0), with
        delta = d(theta)^T (h(q) - p(theta)) the depth along d (delta_0 at the measurement).
        With the path-error rows, the steady state trades force against position as (3.25):
        f = F_d w_f k^_e k_e / (w_1 + w_f k^_e k_e) on a spring k_e whose surface is the path."""
        s, sf = self.s, self._sqrt_wf
        p, dp, d, dd = self.direction.path_terms(theta)
        off = y - p
        depth = np.sum(d * off, axis=1)
        k = s.assumed_stiffness
        r[:, 3] = sf * (s.desired_force - self.f_exerted - k * (depth - self._depth0))
        Jr[:, 3, 0:2] = -sf * k * np.einsum("ki,kij->kj", d, Jy)
        Jr[:, 3, 4] = -sf * k * (np.sum(dd * off, axis=1) - np.sum(d * dp, axis=1))

    def step(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """discrete(x, w, jacobians=False) through the compiled kernel."""
        xr = self.kernel.step(x[:6], w, self.tau_ext)
        if self.admittance is None:
            return xr
        return np.concatenate([xr, self.admittance_step(x[6:8])[0]])

    # ------------------------------------------------------------------ cost (5.4)
    def path_error(self, x: np.ndarray) -> np.ndarray:
        """e = h(q) - p~(theta, gamma) (4.41e); gamma = 0 without admittance (2.26)."""
        gamma = x[6] if self.admittance is not None else 0.0
        return self.robot.tool_position(x[0:2]) - self.direction.updated_path(x[4], gamma)

    def state_residual(self, x: np.ndarray, jacobian: bool = True):
        """r_x = (sqrt(w1) e1, sqrt(w2) e2, sqrt(w3) (theta - theta_f)) and dr_x/dx at one
        node, with Pinocchio's kinematics (the horizon's nodes: linearize)."""
        q = x[0:2]
        Jy = self.robot.tool_jacobian(q) if jacobian else np.zeros((2, 2))
        r, Jr = self._node_residuals(x[None], self.robot.tool_position(q)[None], Jy[None])
        return (r[0], Jr[0]) if jacobian else r[0]

    def input_reference(self) -> np.ndarray:
        """w_ref = (u_ref, 0) of the input cost for the current parameters. ``held_force``:
        u_ref = -J(q_0)^T f, the torque that holds the measured force (Remark 5.1). Measured
        from u = 0 (``zero``, the literal (5.4)), the held torque's share of R makes every
        path acceleration whose torque adds to it cost at first order, while the timing-law
        term gains only at second order over the short horizon: on circle_force the tool
        brakes to rest at theta = -5.46 and stays there (issue 11)."""
        return self.input_reference_jacobian @ self.parameters

    def input_residual(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r_w = sqrt(R) (w - w_ref) and its (constant) Jacobian (5.4)."""
        return self._sqrt_r * (w - self.input_reference()), np.diag(self._sqrt_r)

    def cost(self, X: np.ndarray, W: np.ndarray) -> float:
        """J = period * (sum_{k=0}^{N} ||r_x(x_k)||^2 + sum_{k=0}^{N-1} ||r_w(w_k)||^2)."""
        total = sum(float(np.sum(self.state_residual(x, False) ** 2)) for x in X)
        total += float(np.sum((self._sqrt_r * (W - self.input_reference())) ** 2))
        return self.s.period_s * total

    # ------------------------------------------------------------------ helpers
    def viable_virtual_state(self, z: np.ndarray) -> np.ndarray:
        """The virtual states (theta, theta' [, gamma, gamma']) projected into their bounds
        (4.41f) and, at the path end, onto the states the timing law can stop from: the
        previous plan meets theta <= theta_max and theta' >= 0 only to the QP's tolerance,
        and (theta_max, 1e-8) is infeasible for the next QP, since theta'' = v (2.15) cannot
        both keep theta' >= 0 and stop before theta_max. theta' <= 2 (theta_max - theta) /
        period is the one-period braking condition (theta' <= a_max period); it is inactive
        farther than ~1e-3 from the end."""
        z = np.clip(z, self.x_lower[4:], self.x_upper[4:])
        if self.admittance is not None:
            z[2] = np.clip(z[2], *self.s.gamma_bounds)
        room = 2.0 * (self.s.theta_bounds[1] - z[0]) / self.s.period_s
        z[1] = min(z[1], max(room, 0.0))
        return z

    def fallback_virtual_state(self, x_est: np.ndarray, theta_guess: float) -> np.ndarray:
        """The virtual states re-initialized from the measurement after a failed solve, as
        at the start (2.28): theta the nearest point to the tool (near theta_guess), theta'
        the tool's speed along the path, gamma and gamma' the tool's offset and velocity
        along d (4.39); all projected by viable_virtual_state."""
        q, v = x_est[0:2], x_est[2:4]
        y = self.robot.tool_position(q)
        ydot = self.robot.tool_jacobian(q) @ v
        theta = float(self.path.nearest(y, theta_guess=theta_guess))
        dp = self.path.first(theta)
        z = [theta, float(dp @ ydot) / float(dp @ dp)]
        if self.admittance is not None:
            d = self.direction(theta)
            z += [float(d @ (y - self.path.position(theta))), float(d @ ydot)]
        return self.viable_virtual_state(np.array(z))

    def initial_state(self, x_est: np.ndarray, virtual: np.ndarray) -> np.ndarray:
        """x_0 = (q, v_est, theta, theta' [, gamma, gamma'])."""
        return np.concatenate([x_est[:4], virtual[: self.nx - 4]])

    def rollout(self, x0: np.ndarray, W: np.ndarray) -> np.ndarray:
        X = np.empty((len(W) + 1, self.nx))
        X[0] = x0
        for k, w in enumerate(W):
            X[k + 1] = self.discrete(X[k], w, jacobians=False)
        return X

    def shift(self, X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The warm start for the next sample: drop the first node, repeat the last input."""
        X_next = np.vstack([X[1:], self.discrete(X[-1], W[-1], jacobians=False)])
        return X_next, np.vstack([W[1:], W[-1:]])

    def clip_input(self, w: np.ndarray) -> np.ndarray:
        return np.clip(w, self.w_lower, self.w_upper)
