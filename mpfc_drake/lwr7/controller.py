"""The seven-joint scenarios' controller: the n-joint NMPC block (systems/nmpc.py) on the OCP
(4.41) of ocp/problem.py, set up from an Lwr7Scenario.

- The model: arm/dynamics.py's ArmDynamics of the URDF (ocp/model.py's
  controller_arm_model) (the controller's model (5.1)
  without g(q), which the FRI adds), the numeric robot lwr7/robot.py's Lwr7Model.
- The bounds: the URDF's joint limits (lwr7/robot.py JointLimits, one source) times
  ``controller.limit_fraction``: |q_i| and |q'_i| directly; the torque bound on u (without
  g(q)) is fraction * tau_max,i - max |g_i(q)| over the path's inverse kinematics, so that
  the joint's whole torque u + g(q) stays inside tau_max along the path.
- The force direction d(theta) = -a(theta), into the surface (task.py's force_direction).
- The redundancy: ``controller.weights_joint_velocity`` on q' and
  ``controller.weights_posture`` on q - robot.posture (ocp/cost.py's rows); a vector of
  zeros drops its rows (``--set "controller.weights_posture=[0,0,0,0,0,0,0]"``).
- The force sensor's delay: ``force_sensor.delay_steps``, ``controller.delay_compensation``
  (Sec. 2.3.2) and the held contact torque's low-pass ``controller.contact_torque_lowpass``
  (5.2a; mpfc_drake.admittance), as on the planar arm.

One construction path for both arms: the OCP's settings from the sections both schemas
share (``OcpSettings.from_shared``) with the bounds resolved here, the block's own settings by
systems/nmpc_settings.py's ``nmpc_settings``, the block by ``NmpcController.from_ocp``.
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import Admittance, make_admittance
from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.robot import JointFriction
from mpfc_drake.sensor_noise import scenario_velocity_backoff
from mpfc_drake.systems.nmpc import NmpcController
from mpfc_drake.systems.nmpc_settings import nmpc_settings
from mpfc_drake.task import Lwr7Task, force_direction

#: Points of the path at which g(q) is evaluated for the torque bound.
GRAVITY_SAMPLES = 50


def path_configurations(task: Lwr7Task, samples: int):
    """q0, then the inverse kinematics of ``samples`` path points [rad] (7,) each, each
    warm-started at the previous one (the posture the tie-break)."""
    robot, q = task.robot, task.q0
    yield q
    for point in task.path.sample(samples):
        q = robot.inverse_kinematics(point, q, task.posture, tolerance_m=1e-6)
        yield q


def path_gravity_N_m(task: Lwr7Task, samples: int = GRAVITY_SAMPLES) -> np.ndarray:
    """max |g_i(q)| [N m] (7,) over q0 and the inverse kinematics of ``samples`` path
    points (path_configurations)."""
    g = None
    for q in path_configurations(task, samples):
        gq = np.abs(task.robot.gravity(q))
        g = gq if g is None else np.maximum(g, gq)
    return g


def joint_bounds(scenario: Lwr7Scenario, task: Lwr7Task
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(|q_i| [rad], |q'_i| [rad/s], |u_i| [N m]) bounds of the OCP (module docstring)."""
    limits = task.robot.limits
    if not np.allclose(limits.lower_rad, -limits.upper_rad):
        raise ValueError("lwr7: the OCP's |q_i| bound needs symmetric joint limits")
    fraction = scenario.controller.limit_fraction
    u_bound = fraction * limits.effort_N_m - path_gravity_N_m(task)
    if np.any(u_bound <= 0.0):
        raise ValueError(f"lwr7: g(q) along the path leaves no torque: u bound {u_bound}")
    return fraction * limits.upper_rad, fraction * limits.velocity_rad_per_s, u_bound


def ocp_settings(scenario: Lwr7Scenario, task: Lwr7Task) -> OcpSettings:
    """The OCP's settings of the scenario (module docstring; one lap of the path)."""
    c = scenario.controller
    q_bound, v_bound, u_bound = joint_bounds(scenario, task)
    return OcpSettings.from_shared(
        scenario, q_bound=q_bound, v_bound=v_bound, u_bound=u_bound,
        theta_final=scenario.path.theta_max if c.theta_final is None else c.theta_final,
        substeps=c.integrator_substeps, input_reference=c.input_cost_reference,
        weights_joint_velocity=_rows(c.weights_joint_velocity),
        weights_posture=_rows(c.weights_posture), posture=task.posture,
        velocity_backoff=scenario_velocity_backoff(
            scenario, v_bound, lambda samples: (task.robot, path_configurations(task, samples))))


def _rows(weights: list[float]) -> list[float]:
    """A redundancy weight vector for the OCP: all zeros means no rows at all."""
    return list(weights) if any(weights) else []


def make_lwr7_ocp(scenario: Lwr7Scenario, task: Lwr7Task, friction: JointFriction | None = None,
                  admittance: Admittance | None = None,
                  settings: OcpSettings | None = None) -> PathFollowingOcp:
    """The OCP (4.41) of the scenario; ``friction``: the controller model's joint friction
    (none in the scenario files); ``admittance``: another law than the scenario's;
    ``settings``: ocp_settings(scenario, task), if the caller has it already."""
    if admittance is None:
        admittance = make_admittance(scenario)
    if settings is None:
        settings = ocp_settings(scenario, task)
    return PathFollowingOcp(task.robot, force_direction(scenario, task.path), settings,
                            admittance, friction)


def make_lwr7_nmpc(scenario: Lwr7Scenario, task: Lwr7Task,
                   admittance: Admittance | None = None,
                   settings: OcpSettings | None = None) -> NmpcController:
    """The NMPC block of the scenario (``admittance``: another law than the scenario's;
    ``settings``: its OCP's settings, if the caller has them), its default context at
    theta_0 = theta_min, its first OCP solved at the start task.q0
    (NmpcController.warm_start)."""
    ocp = make_lwr7_ocp(scenario, task, admittance=admittance, settings=settings)
    block = NmpcController.from_ocp(ocp, nmpc_settings(scenario, task.theta0))
    block.warm_start(task.q0)
    return block
