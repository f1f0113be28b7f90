"""A joint-space PD on the seven-joint station: a real controller for scripts and tests of the
station's wiring (not the scenarios' controller: that is the n-joint NMPC)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mpfc_drake.lwr7.robot import Lwr7Model


class JointPd(LeafSystem):
    """u = Kp (q_d - q) - Kd q' [N m], clipped to the URDF's effort limits (the FRI adds
    g(q) on top). Kp = w^2 diag M(q_d), Kd = 2 zeta w diag M(q_d): each joint a decoupled
    second-order system of natural frequency w [rad/s] and damping ratio zeta.

    .. pydrake_system::

        name: JointPd
        input_ports:
        - state
        output_ports:
        - u

    state: (q, q') [rad, rad/s] (2n); u: the commanded torque [N m] (n,).
    """

    def __init__(self, robot: Lwr7Model, q_d: np.ndarray, frequency_hz: float,
                 damping_ratio: float):
        super().__init__()
        m = np.diag(robot.mass_matrix(q_d))
        w = 2 * np.pi * frequency_hz
        self._q_d, self._kp, self._kd = np.asarray(q_d, float), w**2 * m, 2 * damping_ratio * w * m
        self._effort = robot.limits.effort_N_m
        n = robot.nq
        self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("u", n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self.get_input_port(0).Eval(context)
        n = len(self._q_d)
        u = self._kp * (self._q_d - x[:n]) - self._kd * x[n:]
        output.SetFromVector(np.clip(u, -self._effort, self._effort))
