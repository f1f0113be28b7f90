"""The seven-joint scenarios' controller: the n-joint NMPC block (systems/nmpc.py) on the OCP
(4.41) of ocp/problem.py, set up from an Lwr7Scenario.

- The model: arm/dynamics.py's ArmDynamics of the URDF (ocp/model.py's
  controller_arm_model) (the controller's model (5.1)
  without g(q), which the FRI adds), the numeric robot lwr7/robot.py's Lwr7Model.
- The bounds: the URDF's joint limits (lwr7/robot.py JointLimits, one source) times
  ``controller.limit_fraction``: |q_i| and |q'_i| directly; the torque bound on u (without
  g(q)) is fraction * tau_max,i - max |g_i(q)| over the path's inverse kinematics, so that
  the joint's whole torque u + g(q) stays inside tau_max along the path.
- The force direction d(theta) = -a(theta), into the surface (lwr7/direction.py).
- The redundancy: ``controller.weights_joint_velocity`` on q' and
  ``controller.weights_posture`` on q - robot.posture (ocp/cost.py's rows); a vector of
  zeros drops its rows (``--set "controller.weights_posture=[0,0,0,0,0,0,0]"``).
- The force sensor's delay: ``force_sensor.delay_steps``, ``controller.delay_compensation``
  (Sec. 2.3.2) and the held contact torque's low-pass ``controller.contact_torque_lowpass``
  (5.2a; mpfc_drake.force_loop), as on the planar arm.

One construction path for both arms: these settings are written as the n-joint controller
section (the planar schema's ControllerConfig, its bounds resolved here), and the block is
built by the planar ``NmpcController.from_scenario`` and ``OcpSettings.from_scenario``.
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import make_admittance
from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.config.schema import ControllerConfig, PathConfig, Scenario
from mpfc_drake.lwr7.direction import force_direction
from mpfc_drake.lwr7.task import Lwr7Task
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.robot import JointFriction
from mpfc_drake.systems.nmpc import NmpcController

#: Points of the path at which g(q) is evaluated for the torque bound.
GRAVITY_SAMPLES = 50


def path_gravity_N_m(task: Lwr7Task, samples: int = GRAVITY_SAMPLES) -> np.ndarray:
    """max |g_i(q)| [N m] (7,) over the inverse kinematics of ``samples`` path points, each
    warm-started at the previous one from q0 (the posture the tie-break)."""
    robot, q = task.robot, task.q0
    g = np.abs(robot.gravity(q))
    for point in task.path.sample(samples):
        q = robot.inverse_kinematics(point, q, task.posture, tolerance_m=1e-6)
        g = np.maximum(g, np.abs(robot.gravity(q)))
    return g


def nmpc_scenario(scenario: Lwr7Scenario, task: Lwr7Task) -> Scenario:
    """The scenario as the planar blocks read it: the shared sections (environment,
    force_sensor, admittance) as they are, the path's parameter range, and the controller
    section with the bounds of the module docstring (one lap: laps 1)."""
    c, limits = scenario.controller, task.robot.limits
    if not np.allclose(limits.lower_rad, -limits.upper_rad):
        raise ValueError("lwr7: the OCP's |q_i| bound needs symmetric joint limits")
    fraction = c.limit_fraction
    u_bound = fraction * limits.effort_N_m - path_gravity_N_m(task)
    if np.any(u_bound <= 0.0):
        raise ValueError(f"lwr7: g(q) along the path leaves no torque: u bound {u_bound}")
    controller = ControllerConfig(
        kind=c.kind, solver=c.solver, period=c.period, horizon_steps=c.horizon_steps,
        weights_w=list(c.weights_w), weights_r=list(c.weights_r),
        q_bound=list(fraction * limits.upper_rad),
        v_bound=list(fraction * limits.velocity_rad_per_s), u_bound=list(u_bound),
        weights_joint_velocity=_rows(c.weights_joint_velocity),
        weights_posture=_rows(c.weights_posture),
        posture=list(task.posture),
        theta_dot_bounds=list(c.theta_dot_bounds),
        theta_ddot_bounds=list(c.theta_ddot_bounds), max_iterations=c.max_iterations,
        delay_compensation=c.delay_compensation,
        delay_compensation_method=c.delay_compensation_method,
        contact_torque_lowpass=c.contact_torque_lowpass,
        velocity_lag_compensation=c.velocity_lag_compensation)
    return Scenario(name=scenario.name, description=scenario.description,
                    path=PathConfig(theta_min=scenario.path.theta_min,
                                    theta_max=scenario.path.theta_max),
                    environment=scenario.environment, force_sensor=scenario.force_sensor,
                    velocity_estimator=scenario.velocity_estimator,
                    controller=controller, admittance=scenario.admittance,
                    simulation=scenario.simulation)


def ocp_settings(scenario: Lwr7Scenario, task: Lwr7Task) -> OcpSettings:
    """The OCP's settings of the scenario (module docstring)."""
    return OcpSettings.from_scenario(nmpc_scenario(scenario, task))


def _rows(weights: list[float]) -> list[float]:
    """A redundancy weight vector for the OCP: all zeros means no rows at all."""
    return list(weights) if any(weights) else []


def make_lwr7_ocp(scenario: Lwr7Scenario, task: Lwr7Task, friction: JointFriction | None = None
                  ) -> PathFollowingOcp:
    """The OCP (4.41) of the scenario; ``friction``: the controller model's joint friction
    (none in the scenario files)."""
    return PathFollowingOcp(task.robot, force_direction(scenario, task.path),
                            ocp_settings(scenario, task), make_admittance(scenario), friction)


def make_lwr7_nmpc(scenario: Lwr7Scenario, task: Lwr7Task) -> NmpcController:
    """The NMPC block of the scenario, its default context at theta_0 = theta_min."""
    return NmpcController.from_scenario(nmpc_scenario(scenario, task), task.robot, task.path,
                                        force_direction(scenario, task.path), None,
                                        task.theta0)
