"""One dispatch on the scenario's arm: what the hardware-sim and the LCM controller need of
either arm (the planar configuration or the seven-joint LWR IV)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, System

from mpfc_drake.config import Scenario

#: The LWR IV's joints in every lcmt_iiwa_status / lcmt_iiwa_command [-].
LWR_JOINTS = 7
#: The planar configuration's joints in the seven (joints 2 and 4, 0-based indices).
PLANAR_JOINTS = (1, 3)
#: The planar path plane's axes in the base frame (y1 = base x, y2 = base z; robot.py).
PLANAR_FORCE_AXES = (0, 2)
#: The seven-joint arm's force axes: the base frame's x, y, z.
LWR7_FORCE_AXES = (0, 1, 2)


@dataclass
class DeployArm:
    """Either arm, as the deployment sees it.

    station: the station Diagram (input ``u`` [N m], outputs ``state``, ``estimated_state``,
    ``measured_force``, ``contact_force``, ``tool_position``), its default context at rest
    at q0. make_controller(): a new NMPC block of the scenario (ports estimated_state,
    measured_force -> u), the same block as the in-process run's. joints: the arm's joints
    among the LWR's seven (0-based); force_axes: the measured force's components among the
    base frame's (x, y, z). q_bound, v_bound, u_bound: the controller's bounds [rad, rad/s,
    N m] (u without g(q)). robot: tool_position(q), tool_jacobian(q), gravity(q),
    mass_matrix(q).
    summarize(log): the usual metrics of a log with the in-process run's fields.
    """

    scenario: Scenario
    station: Diagram
    make_controller: Callable[[], System]
    joints: tuple[int, ...]
    force_axes: tuple[int, ...]
    q_bound: np.ndarray
    v_bound: np.ndarray
    u_bound: np.ndarray
    robot: object
    q0: np.ndarray
    summarize: Callable[[dict], dict]
    direction: object = None

    @property
    def n(self) -> int:
        """The arm's joint count."""
        return len(self.joints)

    @property
    def m(self) -> int:
        """The measured force's size."""
        return len(self.force_axes)

    @property
    def period(self) -> float:
        """The controller period [s] (the FRI's cycle)."""
        return float(self.scenario.controller.period)

    def brake_torque(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> np.ndarray:
        """The FRI's brake-and-hold, sampled, at (q, q') and t [s] (VelocityGuard.brake):
        every joint loses a share of q' in the period against the arm's own dynamics and the
        contact, so it only ever slows the arm; the station adds g(q)."""
        return self.guard.brake(t, np.asarray(q, dtype=float), np.asarray(v, dtype=float))[0]


    @functools.cached_property
    def guard(self):
        """The station's velocity guard (deploy.velocity_guard.VelocityGuard)."""
        from mpfc_drake.deploy.velocity_guard import VelocityGuard

        return VelocityGuard(self)

    def velocity_limited(self, q: np.ndarray, v: np.ndarray, u: np.ndarray,
                         t: float = 0.0) -> tuple[np.ndarray, bool]:
        """(the torque to apply [N m], whether it was limited): the command u, or where u
        held over the period from t [s] would take some |q'_i| beyond the guard's target,
        the point b + alpha (u - b) between the brake b and u that keeps every target
        (deploy.velocity_guard: an RK4 step of (5.1) with the station's contact law).
        Never more than the controller asked, towards the brake."""
        return self.guard.limited(t, q, v, u)


def deploy_arm(scenario: Scenario) -> DeployArm:
    """The scenario's arm: the seven joints for ``arm: lwr7``, else the planar pair. Bad
    input raises ConfigError here, before anything runs."""
    return _ARMS[scenario.arm](scenario)


def _planar_arm(scenario: Scenario) -> DeployArm:
    from mpfc_drake.diagram import make_controller
    from mpfc_drake.feasibility import force_feasibility
    from mpfc_drake.metrics import summarize
    from mpfc_drake.station import Station

    station = Station(scenario)
    task, c = station.task, station.scenario.controller

    def controller() -> System:
        force_feasibility(station.scenario, task.robot_model, task.path, task.direction)
        return make_controller(station.scenario, task, station.theta0, q0=station.q0)

    return DeployArm(station.scenario, station, controller, PLANAR_JOINTS, PLANAR_FORCE_AXES,
                     np.asarray(c.q_bound, float), np.asarray(c.v_bound, float),
                     np.asarray(c.u_bound, float), task.robot, station.q0,
                     lambda log: summarize(log, station.scenario, task.direction),
                     task.direction)


def _lwr7_arm(scenario: Scenario) -> DeployArm:
    from mpfc_drake.lwr7.controller import joint_bounds, make_lwr7_nmpc
    from mpfc_drake.lwr7.station import Lwr7Station
    from mpfc_drake.metrics import summarize as summarize_lwr7
    from mpfc_drake.task import force_direction
    from mpfc_drake.task import make_lwr7_task as make_task

    task = make_task(scenario)
    station = Lwr7Station(
        task.surface, scenario.environment, q0=task.q0, tool_length=scenario.robot.tool_length,
        plant_config=scenario.simulation.plant, name="station",
        period_s=scenario.controller.period, force_sensor=scenario.force_sensor,
        velocity_estimator=scenario.velocity_estimator, faults=scenario.faults)
    q_bound, v_bound, u_bound = joint_bounds(scenario, task)

    def controller() -> System:
        return make_lwr7_nmpc(scenario, task)

    return DeployArm(scenario, station, controller,
                     tuple(range(LWR_JOINTS)), LWR7_FORCE_AXES, np.asarray(q_bound, float),
                     np.asarray(v_bound, float), np.asarray(u_bound, float), task.robot,
                     task.q0, lambda log: summarize_lwr7(log, scenario, task, "NmpcController"),
                     force_direction(scenario, task.path))


#: arm -> its DeployArm's factory (the scenario's ``arm``).
_ARMS = {"planar": _planar_arm, "lwr7": _lwr7_arm}
