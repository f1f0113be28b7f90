"""What the hardware-sim and the LCM controller need of either arm (the planar configuration
or the seven-joint LWR IV), read from the scenario's station and task."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, System

from mpfc_drake.config import Scenario

#: The LWR IV's joints in every lcmt_iiwa_status / lcmt_iiwa_command [-].
LWR_JOINTS = 7
#: The measured force's components among the base frame's (x, y, z), by arm: the planar
#: path plane's y1 = base x, y2 = base z (robot.py); the seven-joint arm's all three.
FORCE_AXES = {"planar": (0, 2), "lwr7": (0, 1, 2)}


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
    """The scenario's arm (either): its station (station.Station), its controller block
    (assembly.scenario_controller, the in-process run's, with its checks), its active
    joints and force axes, the OCP's joint bounds (the task's), its summary. Bad input
    raises ConfigError here, before anything runs."""
    from mpfc_drake.assembly import scenario_controller
    from mpfc_drake.stack import stack_of
    from mpfc_drake.station import Station

    station = Station(scenario)
    s, task = station.scenario, station.task
    q_bound, v_bound, u_bound = (np.asarray(b, dtype=float) for b in task.joint_bounds(s))
    stack = stack_of(s)
    return DeployArm(s, station, lambda: scenario_controller(s, station),
                     tuple(j - 1 for j in s.active_joints), FORCE_AXES[s.arm], q_bound,
                     v_bound, u_bound, task.robot, station.q0,
                     lambda log: stack.summarize_task(log, s, task, "NmpcController"),
                     task.direction)
