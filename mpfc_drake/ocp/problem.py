"""The optimal control problem of predictive path following with force feedback.

One problem object, several solvers (solvers/nlp.py: SNOPT, IPOPT; solvers/rti.py: real-time
iteration; the interface they share: ocp/solution.py). As in acados's AcadosOcp, the problem
is a model, a cost and constraints with explicit parameters p:

- model (ocp/model.py): the augmented system (4.40a), the arm (5.2a) + timing law (2.15) +
  admittance (4.38), one discretization with exact Jacobians (multiple shooting);
- cost (ocp/cost.py): (5.4) as least-squares residuals, J = period * sum_k ||r_k||^2 (4.41a);
- constraints (ocp/constraints.py): boxes on q, q', theta, theta' (nodes 1..N) and on w
  (nodes 0..N-1) (4.41f, 4.41g); x_0 = measured state (4.41b-d) and x_{k+1} = F(x_k, w_k, p)
  are the solvers' equality constraints.

Per-solve parameters p (``parameters``): the measured force, held over the horizon
(Remark 5.1) both as the exerted force f along d (admittance input) and as the joint torque
J(q_0)^T f_tool it puts on the arm (the -J^T F term of (5.2a)); the admittance reference
gamma_d (4.30), which the adaptive admittance moves with the online stiffness estimate; and,
for predictive impedance (3.31) only, the measured depth delta_0 along d. Every evaluation
takes p as an argument: the problem object holds no per-solve state.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import mul, sub

import numpy as np

from mpfc_drake.admittance import Admittance, ForceDirection, make_admittance
from mpfc_drake.config import Scenario
from mpfc_drake.ocp.constraints import OcpConstraints
from mpfc_drake.ocp.cost import OcpCost
from mpfc_drake.ocp.model import OcpModel
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.sensor_noise import scenario_velocity_backoff
from mpfc_drake.task import Lwr7Task, Task, scenario_task


@dataclass(frozen=True)
class OcpSettings:
    """Controller settings, checked by the scenario schema and frozen after setup."""

    period_s: float
    horizon_steps: int
    weights_w: tuple[float, ...]
    """On (e (m), theta - theta_f) (5.4): m + 1 entries."""
    weights_r: tuple[float, ...]
    """On (u (n), v) (5.4): n + 1 entries."""
    q_bound: tuple[float, ...]
    """|q_i| [rad], one a joint."""
    v_bound: tuple[float, ...]
    """|q_i'| [rad/s], one a joint."""
    u_bound: tuple[float, ...]
    """|u_i| [N m], one a joint (without g(q), which the FRI adds)."""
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
    # -- redundancy (ocp/cost.py's OcpCost); empty: no rows, the planar problem unchanged --
    weights_joint_velocity: tuple[float, ...] = ()
    """w_v of the rows sqrt(w_v) q' at every node, one a joint, or none."""
    weights_posture: tuple[float, ...] = ()
    """w_p of the rows sqrt(w_p) (q - posture) at every node, one a joint, or none."""
    posture: tuple[float, ...] = ()
    """q_posture [rad] of those rows (needed with weights_posture)."""
    velocity_backoff: tuple[float, ...] = ()
    """The plan's |q'_i| back-off inside v_bound_i, a fraction, one a joint
    (mpfc_drake.sensor_noise: a noisy force sensor's); empty: VELOCITY_BOUND_BACKOFF."""

    @staticmethod
    def from_scenario(s: Scenario, task: Task | Lwr7Task | None = None
                      ) -> OcpSettings:
        """The settings of a scenario of either arm from its controller section
        (controller.period, horizon_steps, weights_w, weights_r, theta_dot_bounds,
        theta_ddot_bounds, theta_final (None: path.theta_max), integrator_substeps,
        input_cost_reference and the redundancy weights, all zeros: no rows), the path's
        parameter_range(), admittance.gamma_bounds, and the task's (``task``: the
        scenario's, task.scenario_task, unless given) joint bounds, posture and path
        configurations (the noisy force sensor's velocity back-off)."""
        task = scenario_task(s) if task is None else task
        c = s.controller
        q_bound, v_bound, u_bound = task.joint_bounds(s)
        fields = dict(
            period_s=c.period, horizon_steps=c.horizon_steps, weights_w=c.weights_w,
            weights_r=c.weights_r, q_bound=q_bound, v_bound=v_bound, u_bound=u_bound,
            theta_bounds=s.path.parameter_range(), theta_dot_bounds=c.theta_dot_bounds,
            theta_ddot_bounds=c.theta_ddot_bounds, gamma_bounds=s.admittance.gamma_bounds,
            theta_final=s.path.theta_max if c.theta_final is None else c.theta_final,
            substeps=c.integrator_substeps, input_reference=c.input_cost_reference,
            weights_joint_velocity=_rows(c.weights_joint_velocity),
            weights_posture=_rows(c.weights_posture), posture=task.posture,
            velocity_backoff=scenario_velocity_backoff(
                s, v_bound, lambda samples: (task.robot_model,
                                             task.path_configurations(samples))),
            **_predictive_impedance_settings(s))
        return OcpSettings(**{k: v if isinstance(v, (int, float, str)) else tuple(v)
                              for k, v in fields.items()})


def _rows(weights: list[float]) -> list[float]:
    """A redundancy weight vector for the OCP: all zeros means no rows at all."""
    return list(weights) if any(weights) else []


def _predictive_impedance_settings(s: Scenario) -> dict:
    """The force residual's settings for controller.kind predictive_impedance, else none."""
    if s.controller.kind != "predictive_impedance":
        return {}
    return {"force_weight": s.controller.force_weight,
            "desired_force": s.admittance.desired_force,
            "assumed_stiffness": s.assumed_stiffness}


class PathFollowingOcp:
    """Problem (2.26) or, with an admittance, (4.41), for n joints and an m-dimensional tool
    point (the planar LWR IV of the thesis: n = m = 2): ``model``, ``cost``,
    ``constraints``, the settings ``s`` and the index ``layout`` (ocp/layout.py).

    ``robot``, ``direction`` and ``arm``: the protocol of ocp/model.py (``arm`` None: the
    robot's own, ocp/model.py's controller_arm_model)."""

    def __init__(self, robot: RobotModel, direction: ForceDirection, settings: OcpSettings,
                 admittance: Admittance | None = None, friction: JointFriction | None = None,
                 arm=None):
        self.robot = robot
        self.direction = direction
        self.path = direction.path
        self.s = settings
        self.admittance = admittance
        self.friction = friction
        force_residual = settings.force_weight > 0.0
        self.model = OcpModel(robot, friction, admittance, settings.period_s,
                              settings.horizon_steps, settings.substeps, settings.gamma_bounds,
                              depth=force_residual, arm=arm)
        self.layout = self.model.layout
        self.cost = OcpCost(settings, direction, self.model)
        self.constraints = OcpConstraints(settings, admittance is not None, self.layout.n)
        self.nx, self.nu, self.N = self.model.nx, self.model.nu, self.model.N
        #: Length of p: (tau_ext (n), f, gamma_d [, delta_0]) (ocp/layout.py).
        self.n_param = self.model.n_param
        c = self.constraints
        self.x_lower, self.x_upper, self.w_lower, self.w_upper = (c.x_lower, c.x_upper,
                                                                  c.w_lower, c.w_upper)
        # the planar arm's h(q), J(q) in closed form (checked against Pinocchio when built),
        # else the robot's own (Pinocchio): tool_kinematics
        self._planar = robot.closed_form if isinstance(robot, RobotModel) else None
        # (h(q), J(q)) in one kinematics pass where the robot has it (the seven joints)
        self._position_jacobian = getattr(robot, "tool_position_jacobian", None)
        # viable_virtual_state's bounds as Python floats, (lower, upper) a virtual state;
        # gamma's x bounds (+-inf) intersected with the admittance's gamma_bounds (4.41f):
        # one clamp to the intersection is the two clamps in turn
        bounds = list(zip(self.x_lower[self.layout.virtual].tolist(),
                          self.x_upper[self.layout.virtual].tolist(), strict=True))
        if admittance is not None:
            lo, hi = bounds[2]
            g_lo, g_hi = (float(b) for b in settings.gamma_bounds)
            if max(lo, g_lo) > min(hi, g_hi):
                raise ValueError(f"admittance.gamma_bounds: {settings.gamma_bounds} outside "
                                 f"gamma's state bounds [{lo}, {hi}]")
            bounds[2] = (max(lo, g_lo), min(hi, g_hi))
        self._virtual_bounds = tuple(bounds)

    def set_admittance(self, admittance: Admittance) -> None:
        """Solve with another admittance law (4.38) of the OCP's from now on (a drawn
        assumed stiffness: its damping and gamma_d): OcpModel.set_admittance."""
        self.model.set_admittance(admittance)
        self.admittance = admittance

    @staticmethod
    def from_scenario(scenario: Scenario, friction: JointFriction | None = None,
                      task: Task | Lwr7Task | None = None, admittance: Admittance | None = None,
                      settings: OcpSettings | None = None) -> PathFollowingOcp:
        """The OCP the scenario's NMPC block solves (either arm), built without a diagram:
        the task's controller model (no gravity), path and force direction (``task``: the
        scenario's, task.scenario_task, unless given), the admittance (``admittance``:
        another law than the scenario's), ``friction`` (default: the task's model friction,
        as make_diagram gives it) and ``settings`` (default: OcpSettings.from_scenario)."""
        task = scenario_task(scenario) if task is None else task
        if friction is None:
            friction = task.model_friction
        elif friction.is_zero:
            friction = None
        return PathFollowingOcp(
            task.robot_model, task.direction,
            OcpSettings.from_scenario(scenario, task) if settings is None else settings,
            make_admittance(scenario) if admittance is None else admittance, friction)

    # ------------------------------------------------------------------ parameters
    @property
    def nominal_gamma_reference(self) -> float:
        """gamma_d of the scenario's admittance (4.30) [m], 0 without one."""
        return self.admittance.gamma_reference_m if self.admittance is not None else 0.0

    def tool_kinematics(self, q: np.ndarray, position: bool = True):
        """(y = h(q) [m] (5.2b), J = dh/dq [m/rad]) at once: the planar arm's in closed form
        (robot.py's PlanarToolKinematics, checked against Pinocchio when built), the other
        robots' from their own model (Pinocchio; y None if not ``position``)."""
        if self._planar is not None:
            try:
                return self._planar.position_jacobian(q)
            except ValueError:  # math.cos(inf): Pinocchio's NaN (the block's check follows)
                pass
        if position and self._position_jacobian is not None:
            return self._position_jacobian(q)
        return (self.robot.tool_position(q) if position else None), self.robot.tool_jacobian(q)

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """y = h(q) [m] (5.2b), as tool_kinematics gives it."""
        if self._planar is not None:
            try:  # the closed form's y alone
                return np.array(self._planar.scalar(float(q[0]), float(q[1]))[:2])
            except ValueError:  # math.cos(inf): Pinocchio's NaN (the block's check follows)
                pass
        return self.robot.tool_position(q)

    def tool_terms(self, q: list[float], theta: float, position: bool = True):
        """What a sample's parameters need: (y = h(q) [m] (None if not ``position``),
        J = dh/dq [m/rad], d(theta)) in Python floats (J: m rows of n; the planar closed form
        without numpy), J the robot's array for the other robots (J^T f in one numpy call)."""
        if self._planar is not None:
            try:
                y1, y2, j11, j12, j21, j22 = self._planar.scalar(q[0], q[1])
                return [y1, y2], [[j11, j12], [j21, j22]], self.direction.at(theta)
            except ValueError:  # math.cos(inf): Pinocchio's NaN (the block's check follows)
                pass
        y, J = self.tool_kinematics(np.array(q), position)
        return (None if y is None else y.tolist()), J, self.direction.at(theta)

    def depth(self, y, d, theta: float) -> float:
        """The tool's offset along d from the path, d(theta)^T (y - p(theta)) [m] (4.39)
        (y, d: arrays or lists)."""
        p = self.path.position_list(theta)
        if len(p) == 2:  # the planar paths: the two products written out (cheaper)
            return d[0] * (y[0] - p[0]) + d[1] * (y[1] - p[1])
        return sum(map(mul, d, map(sub, y, p)))

    def parameter_list(self, theta0: float, force_on_tool: list[float],
                       gamma_reference: float | None, tool,
                       contact_torque: list[float] | None = None) -> list[float]:
        """parameters' p as a list, from ``tool`` = tool_terms(q_0, theta_0) (y, J, d) and
        the force on the tool [N] in Python floats; ``contact_torque``: J^T f of that force
        (an array J's product, as computed here) when the caller has it."""
        y0, J0, d0 = tool
        f = force_on_tool
        if contact_torque is not None:  # -J^T F of (5.2a)
            p = list(contact_torque)
        elif not isinstance(J0, list):  # -J^T F of (5.2a), J an array
            p = (J0.T @ np.array(f)).tolist()
        elif len(f) == 2:  # the planar arm: the products written out (cheaper)
            f1, f2 = f
            p = [a * f1 + b * f2 for a, b in zip(*J0, strict=True)]
        else:
            p = [sum(map(mul, column, f)) for column in zip(*J0, strict=True)]
        p.append(-sum(map(mul, d0, f)))  # f = d^T f_e, f_e = -f_tool (4.23)
        p.append(self.nominal_gamma_reference if gamma_reference is None
                 else float(gamma_reference))  # gamma_d (4.30)
        if self.cost.force_residual:
            p.append(self.depth(y0, d0, theta0))  # delta_0 of (3.31)
        return p

    def parameters(self, q0: np.ndarray, theta0: float, force_on_tool: np.ndarray,
                   gamma_reference: float | None = None) -> np.ndarray:
        """p of a solve from the measurement at t_k: the force on the tool [N] held over the
        horizon (Remark 5.1) as tau_ext = J(q_0)^T f_tool (-J^T F of (5.2a)) and as the
        exerted force f (4.23); gamma_d [m] (default: the admittance's, (4.30)); for (3.31)
        the depth delta_0 = d^T (h(q_0) - p(theta_0)) [m]."""
        theta0 = float(theta0)
        tool = self.tool_terms(np.asarray(q0, dtype=float).tolist(), theta0,
                               self.cost.force_residual)
        f = np.asarray(force_on_tool, dtype=float).tolist()
        return np.array(self.parameter_list(theta0, f, gamma_reference, tool))

    # ------------------------------------------------------------------ model and cost
    def linearize(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """The multiple-shooting linearization at (X, W) in one call: x_{k+1} = F(x_k, w_k, p)
        (N, nx), A_k = dF/dx (N, nx, nx), B_k = [dF/dw, dF/dp] (N, nx, nu + n_param) for
        k < N, and the node residuals r_x(x_k) (N, n_res) with dr_x/dx (N, n_res, nx) for
        k = 1..N."""
        Xn, A, B, y, Jy = self.model.linearize(X, W, p)
        r, Jr = self.cost.node_residuals(X[1:], y, Jy, p)
        return Xn, A, B, r, Jr

    def step(self, x: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """x_{k+1} = F(x_k, w_k, p) (ocp/model.py)."""
        return self.model.discrete(x, w, p)

    def rollout(self, x0: np.ndarray, W: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self.model.rollout(x0, W, p)

    def shift(self, X: np.ndarray, W: np.ndarray, p: np.ndarray):
        """The warm start for the next sample: drop the first node, repeat the last input."""
        return self.model.shift(X, W, p)

    # ------------------------------------------------------------------ helpers
    def viable_virtual_state(self, z: np.ndarray) -> np.ndarray:
        """The virtual states (theta, theta' [, gamma, gamma']) projected into their bounds
        (4.41f) and, at the path end, onto the states the timing law can stop from: the
        previous plan meets theta <= theta_max and theta' >= 0 only to the QP's tolerance,
        and (theta_max, 1e-8) is infeasible for the next QP, since theta'' = v (2.15) cannot
        both keep theta' >= 0 and stop before theta_max. theta' <= 2 (theta_max - theta) /
        period is the one-period braking condition (theta' <= a_max period); it is inactive
        farther than ~1e-3 from the end."""
        return np.array(self.viable_virtual_list(np.asarray(z, dtype=float).tolist()))

    def viable_virtual_list(self, z: list[float]) -> list[float]:
        """viable_virtual_state on a list of Python floats (changed in place, returned):
        the clamps in scalar arithmetic, np.clip's results (NaN kept)."""
        i = 0
        for lo, hi in self._virtual_bounds:
            value = z[i]
            z[i] = lo if value < lo else (hi if value > hi else value)
            i += 1
        room = 2.0 * (self.s.theta_bounds[1] - z[0]) / self.s.period_s
        z[1] = min(z[1], max(room, 0.0))
        return z

    def fallback_virtual_state(self, x_est: np.ndarray, theta_guess: float) -> np.ndarray:
        """The virtual states re-initialized from the measurement after a failed solve, as
        at the start (2.28): theta the nearest point to the tool (near theta_guess), theta'
        the tool's speed along the path, gamma and gamma' the tool's offset and velocity
        along d (4.39); all projected by viable_virtual_state."""
        q, v = x_est[self.layout.q], x_est[self.layout.v]
        y, J = self.tool_kinematics(q)
        ydot = J @ v
        theta = float(self.path.nearest(y, theta_guess=theta_guess))
        dp = self.path.first(theta)
        z = [theta, float(dp @ ydot) / float(dp @ dp)]
        if self.admittance is not None:
            d = self.direction(theta)
            z += [self.depth(y, d, theta), float(d @ ydot)]
        return self.viable_virtual_state(np.array(z))

    def initial_state(self, x_est: np.ndarray, virtual: np.ndarray) -> np.ndarray:
        """x_0 = (q, v_est, theta, theta' [, gamma, gamma'])."""
        L = self.layout
        x0 = np.empty(self.nx)
        x0[L.arm] = x_est[L.arm]
        x0[L.virtual] = virtual[: L.n_virtual]
        return x0

    def clip_input(self, w: np.ndarray) -> np.ndarray:
        return self.constraints.clip_input(w)
