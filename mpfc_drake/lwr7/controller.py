"""The seven-joint scenarios' controller: the n-joint NMPC block (systems/nmpc.py) on the OCP
(4.41) of ocp/problem.py, set up from a seven-joint Scenario.

- The model: arm/dynamics.py's ArmDynamics of the URDF (ocp/model.py's
  controller_arm_model) (the controller's model (5.1)
  without g(q), which the FRI adds), the numeric robot lwr7/robot.py's Lwr7Model.
- The bounds: the URDF's joint limits (lwr7/robot.py JointLimits, one source) times
  ``controller.limit_fraction``: |q_i| and |q'_i| directly; the torque bound on u (without
  g(q)) is fraction * tau_max,i - max |g_i(q)| over the path's inverse kinematics, so that
  the joint's whole torque u + g(q) stays inside tau_max along the path (task.py's
  Lwr7Task.joint_bounds).
- The force direction d(theta) = -a(theta), into the surface (task.py's force_direction).
- The redundancy: ``controller.weights_joint_velocity`` on q' and
  ``controller.weights_posture`` on q - robot.posture (ocp/cost.py's rows); a vector of
  zeros drops its rows (``--set "controller.weights_posture=[0,0,0,0,0,0,0]"``).
- The force sensor's delay: ``force_sensor.delay_steps``, ``controller.delay_compensation``
  (Sec. 2.3.2) and the held contact torque's low-pass ``controller.contact_torque_lowpass``
  (5.2a; mpfc_drake.admittance), as on the planar arm.

One construction path for both arms: the block by assembly.py's ``make_controller`` (the
OCP's settings by ``OcpSettings.from_scenario`` from the controller section and the task's
joint bounds and posture, the OCP by ``PathFollowingOcp.from_scenario``, the block's own
settings by systems/nmpc_settings.py's ``nmpc_settings``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mpfc_drake.admittance import Admittance
from mpfc_drake.config import Scenario
from mpfc_drake.task import Lwr7Task

if TYPE_CHECKING:
    from mpfc_drake.ocp.problem import OcpSettings
    from mpfc_drake.systems.nmpc import NmpcController


def joint_bounds(scenario: Scenario, task: Lwr7Task
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(|q_i| [rad], |q'_i| [rad/s], |u_i| [N m]) bounds of the OCP (Lwr7Task.joint_bounds)."""
    return task.joint_bounds(scenario)


def make_lwr7_nmpc(scenario: Scenario, task: Lwr7Task,
                   admittance: Admittance | None = None,
                   settings: OcpSettings | None = None) -> NmpcController:
    """The NMPC block of the scenario (``admittance``: another law than the scenario's;
    ``settings``: its OCP's settings, if the caller has them), its default context at
    theta_0 = theta_min, its first OCP solved at the start task.q0
    (NmpcController.warm_start): assembly.make_controller."""
    from mpfc_drake.assembly import make_controller

    return make_controller(scenario, task, task.theta0, admittance, task.q0, settings)
