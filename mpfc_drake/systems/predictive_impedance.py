"""Predictive impedance control (Sec. 3.6.1, (3.31)): the force error in the NMPC's cost.

The same NMPC block and real-time iteration as ``controller.kind: nmpc``, on the problem
without the admittance state (2.26, nx = 6) whose cost gains one residual row a node,
sqrt(w_f) (F_d - f^_k) (ocp/cost.py, _force_rows): the predicted force from the measured
one along the spring model. Position and force now compete in the cost, so the steady force
is the trade-off of (3.25): F_d w_f k^_e k_e / (w_1 + w_f k^_e k_e) on a wall of stiffness
k_e at the path, which is what the thesis avoids by making the admittance a constraint (4.41d).
"""

from __future__ import annotations

from mpfc_drake.config import Scenario
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.task import Task


def make_predictive_impedance(scenario: Scenario, task: Task, initial_theta: float = 0.0):
    """The NMPC block on the force-error problem: no admittance state, the force is in the
    cost (3.31); of the admittance section only its desired force and direction are used."""
    from mpfc_drake.systems.nmpc import NmpcController
    from mpfc_drake.systems.nmpc_settings import nmpc_settings

    ocp = PathFollowingOcp(task.robot_model, task.direction,
                           OcpSettings.from_scenario(scenario, task), None, task.model_friction)
    return NmpcController(ocp, nmpc_settings(scenario, initial_theta))
