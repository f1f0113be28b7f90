"""The task a scenario describes, built in one place: the path and its force direction, the
surface, the arm's models and friction, and where a seven-joint arm starts.

Every consumer (the stations and controllers, the OCP, the force-feasibility check, the
plots, identify, report) builds these from a scenario through :func:`make_task` (the planar
arm) or :func:`make_lwr7_task` (the seven-joint arm) (:func:`scenario_task`: by the
scenario's arm), so that the path, the direction of the admittance (4.23) and the models
cannot drift apart. Both tasks give the OCP (ocp/problem.py's OcpSettings.from_scenario)
the same members: ``robot_model``, ``direction``, ``model_friction``, ``posture``,
``joint_bounds(scenario)`` and ``path_configurations(samples)``. This module depends only
on the scenario schema and the models (no Drake systems), so ``ocp/`` may use it.

The seven-joint start: the arm at rest with the tool on the path at theta_min, found by the
inverse kinematics of lwr7.robot.Lwr7Model (damped least squares on the position, the
redundancy resolved towards the posture q_p by the null-space step), strictly inside every
joint position limit; or the scenario's ``robot.initial_q`` when given, which must then put
the tool on the path as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import ConfigError, RobotConfig, Scenario
from mpfc_drake.config.schema import LWR7_ARM, PLANAR_ARM
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.paths import Ball, Path, Path3D, Table, make_path, make_surface
from mpfc_drake.robot import JointFriction, RobotModel

#: The start's tool point must lie this close to p(theta_min) [m].
START_TOLERANCE_M = 1e-9
#: The start's least distance to a joint position limit [rad] (about 3 deg).
START_LIMIT_MARGIN_RAD = 0.05
#: Points of the path at which g(q) is evaluated for the seven-joint torque bound.
GRAVITY_SAMPLES = 50


def plant_friction(robot: RobotConfig | Scenario) -> JointFriction:
    """The simulated arm's joint friction tau_F(v) of (5.1) (``robot.friction_*`` keys)."""
    r = robot.robot if isinstance(robot, Scenario) else robot
    return JointFriction(np.asarray(r.friction_viscous, dtype=float),
                         np.asarray(r.friction_coulomb, dtype=float),
                         r.friction_smoothing_velocity)


def frictions(robot: RobotConfig) -> tuple[JointFriction, JointFriction | None]:
    """(the plant's joint friction, the controller model's: robot.model_friction_scale times
    the plant's, None when zero) of a robot section, either arm."""
    friction = plant_friction(robot)
    model = friction.scaled(robot.model_friction_scale)
    return friction, None if model.is_zero else model


@dataclass(frozen=True)
class Task:
    """What a planar scenario's controllers and station share (path-plane coordinates, SI)."""

    path: Path
    """The path p(theta) to follow (2.1)."""
    direction: ForceDirection
    """The unit direction d(theta) of the force and of the path update (4.23)."""
    robot: RobotModel
    """The simulated arm, with gravity (the plant side: FRI, inverse kinematics, contact)."""
    robot_model: RobotModel
    """The controller's model: no gravity, the FRI adds g(q) (5.2a)."""
    plant_friction: JointFriction
    """The simulated arm's joint friction (5.1)."""
    model_friction: JointFriction | None
    """The friction the controller's model assumes (``robot.model_friction_scale`` times the
    plant's), None when zero."""
    posture: tuple[float, ...] = ()
    """q_posture [rad] of the OCP's posture rows (controller.posture), or none."""
    initial_q: tuple[float, ...] = ()
    """The start [rad] (robot.initial_q); empty: inverse kinematics to the path."""
    elbow: float = 1.0
    """Sign of q4 of the inverse kinematics (robot.elbow)."""

    def joint_bounds(self, scenario: Scenario) -> tuple[list[float], list[float], list[float]]:
        """(|q_i| [rad], |q'_i| [rad/s], |u_i| [N m]) bounds of the OCP: the controller
        section's q_bound, v_bound and u_bound."""
        c = scenario.controller
        return c.q_bound, c.v_bound, c.u_bound

    def path_configurations(self, samples: int) -> list[np.ndarray]:
        """robot.initial_q (when given), then the inverse kinematics of ``samples`` points
        along the path [rad] (2,) each (a point out of reach skipped)."""
        configurations = [np.asarray(self.initial_q, dtype=float)] if self.initial_q else []
        for point in self.path.sample(samples):
            try:
                configurations.append(self.robot_model.inverse_kinematics(point, self.elbow))
            except ConfigError:  # a point out of reach: the others cover the path
                continue
        return configurations


def make_task(scenario: Scenario) -> Task:
    """The one factory of a planar scenario's (path, direction, robot, friction)."""
    path = make_path(scenario.path)
    a = scenario.admittance
    friction, model_friction = frictions(scenario.robot)
    return Task(path=path,
                direction=ForceDirection(path, a.direction, a.axis),
                robot=RobotModel(scenario.robot.tool_length, with_gravity=True),
                robot_model=RobotModel(scenario.robot.tool_length, with_gravity=False),
                plant_friction=friction,
                model_friction=model_friction,
                posture=tuple(scenario.controller.posture),
                initial_q=tuple(scenario.robot.initial_q), elbow=scenario.robot.elbow)


@dataclass(frozen=True)
class Lwr7Task:
    """What a seven-joint run follows and presses on, and where the arm starts.

    robot: the Pinocchio model (the plant's and the controller's, ``robot_model``); path:
    p(theta) with its frame; surface: a Ball, a Table or None; posture: q_p [rad] (7,); q0:
    the start at rest [rad] (7,); theta0 = theta_min; direction: d(theta)
    (:func:`force_direction`)."""

    robot: Lwr7Model
    path: Path3D
    surface: Ball | Table | None
    posture: np.ndarray
    q0: np.ndarray
    theta0: float
    direction: ForceDirection
    plant_friction: JointFriction
    """The simulated arm's joint friction (5.1), one entry a joint."""
    model_friction: JointFriction | None
    """The friction the controller's model assumes (robot.model_friction_scale times the
    plant's), None when zero."""

    @property
    def robot_model(self) -> Lwr7Model:
        """The controller's model: the same Pinocchio model (the FRI adds g(q), (5.2a))."""
        return self.robot

    def path_configurations(self, samples: int):
        """q0, then the inverse kinematics of ``samples`` path points [rad] (7,) each, each
        warm-started at the previous one (the posture the tie-break)."""
        q = self.q0
        yield q
        for point in self.path.sample(samples):
            q = self.robot.inverse_kinematics(point, q, self.posture, tolerance_m=1e-6)
            yield q

    def joint_bounds(self, scenario: Scenario
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(|q_i| [rad], |q'_i| [rad/s], |u_i| [N m]) bounds of the OCP: the URDF's limits
        times controller.limit_fraction; the torque bound on u (without g(q)) is fraction *
        tau_max,i - max |g_i(q)| over path_configurations(GRAVITY_SAMPLES), so that the
        joint's whole torque u + g(q) stays inside tau_max along the path."""
        limits = self.robot.limits
        if not np.allclose(limits.lower_rad, -limits.upper_rad):
            raise ValueError("lwr7: the OCP's |q_i| bound needs symmetric joint limits")
        gravity = np.max([np.abs(self.robot.gravity(q))
                          for q in self.path_configurations(GRAVITY_SAMPLES)], axis=0)
        fraction = scenario.controller.limit_fraction
        u_bound = fraction * limits.effort_N_m - gravity  # u + g(q) inside tau_max (5.1)
        if np.any(u_bound <= 0.0):
            raise ValueError(f"lwr7: g(q) along the path leaves no torque: u bound {u_bound}")
        return fraction * limits.upper_rad, fraction * limits.velocity_rad_per_s, u_bound


def force_direction(scenario: Scenario, path: Path3D) -> ForceDirection:
    """A seven-joint scenario's d(theta) = -a(theta), the tool pressing into the surface.

    ``admittance.direction`` names an axis a of the path's frame (normal, tangential or
    binormal); on the ball (the latitude circle's normal) and on the table (the line's
    binormal) that axis is the surface's outward normal. The tool presses along -a
    (ForceDirection's sign -1), so the force it exerts along d, f = d^T f_e (4.23), is
    positive when it presses, as the admittance's F_d, and the updated path
    p~ = p + d gamma (4.39) lies gamma deep in the surface. Without an admittance: the
    path's normal (it only names the frame; gamma stays 0)."""
    if scenario.admittance.kind == "none":
        return ForceDirection(path, "normal")
    return ForceDirection(path, scenario.admittance.direction, sign=-1.0)


def start_configuration(robot: Lwr7Model, path: Path3D, posture: np.ndarray,
                        initial_q: list[float] | None = None) -> np.ndarray:
    """q0 [rad] (7,): the tool at p(theta_min), at least START_LIMIT_MARGIN_RAD inside
    every joint position limit; by inverse kinematics from the posture (its tie-break)
    unless ``initial_q`` is given. ConfigError naming robot.initial_q / path otherwise."""
    target = path.position(path.theta_min)
    key = "robot.initial_q" if initial_q else "path"
    if initial_q:
        q0 = np.asarray(initial_q, dtype=float)
    else:
        q0 = robot.inverse_kinematics(target, posture, posture)
    error = float(np.linalg.norm(robot.tool_position(q0) - target))
    if error > START_TOLERANCE_M:
        raise ConfigError(f"{key}: the start puts the tool {error:.2e} m from p(theta_min) = "
                          f"{np.round(target, 4).tolist()} (allowed: {START_TOLERANCE_M:g} m)")
    margin = robot.limits.position_margin(q0)
    if margin.min() < START_LIMIT_MARGIN_RAD:
        j = int(np.argmin(margin))
        raise ConfigError(f"{key}: the start has joint {j + 1} at {q0[j]:.3f} rad, "
                          f"{margin[j]:.3f} rad from its limit (needs >= "
                          f"{START_LIMIT_MARGIN_RAD} rad inside)")
    return q0


def make_lwr7_task(scenario: Scenario) -> Lwr7Task:
    """The task of a checked seven-joint scenario; ConfigError if its start cannot be
    reached."""
    robot = Lwr7Model(scenario.robot.tool_length)
    surface = make_surface(scenario.surface)
    path = make_path(scenario.path, surface)
    posture = np.asarray(scenario.robot.posture or POSTURE_RAD, dtype=float)
    margin = robot.limits.position_margin(posture)
    if margin.min() < 0.0:
        raise ConfigError(f"robot.posture: must lie inside the joint limits, got "
                          f"{np.round(posture, 4).tolist()} rad")
    q0 = start_configuration(robot, path, posture, scenario.robot.initial_q)
    return Lwr7Task(robot, path, surface, posture, q0, float(path.theta_min),
                    force_direction(scenario, path), *frictions(scenario.robot))


#: arm -> the factory of its task.
TASKS = {PLANAR_ARM: make_task, LWR7_ARM: make_lwr7_task}


def scenario_task(scenario: Scenario) -> Task | Lwr7Task:
    """The task of a scenario of either arm (``scenario.arm``)."""
    return TASKS[scenario.arm](scenario)
