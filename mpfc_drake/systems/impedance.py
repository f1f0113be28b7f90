"""Computed-torque impedance control along a path, the baseline controller (Sec. 3.2)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.systems.controller_base import ControllerBase


class ImpedanceController(ControllerBase):
    """Task-space computed-torque impedance control (3.12, 3.16) moving along the path.

    The reference y_d = p(theta) + d(theta) gamma_i runs along the path at a constant speed
    theta' and is pushed along the force direction d by an integral of the force error,
    gamma_i' = k_i (F_d - f), so the desired force is reached in steady state whatever the
    stiffness. With e = y_d - y:

        u_c = y_d'' + M_d^-1 [B_d e' + K_d e + d (F_d - f)]               (3.16)
        tau = M(q) J^-1 (u_c - J' q') + C(q, q') q' + tau_F(q') + J^T f_e  (3.12)

    with f_e = -force_on_tool the force the tool exerts, f = d^T f_e (4.23), no gravity term
    (the FRI block adds g(q)). tau is saturated at the torque bounds; each saturated step is
    counted in the diagnostics.
    """

    def __init__(self, robot: RobotModel, direction: ForceDirection, desired_force_N: float,
                 period_sec: float, u_bound, stiffness_N_per_m: float, damping_ratio: float,
                 mass_kg: float, force_gain: float, path_speed: float, theta_max: float,
                 friction: JointFriction | None = None):
        super().__init__(period_sec, extra_state_size=1)
        self._robot = robot
        self._dir = direction
        self._path = direction.path
        self._Fd = desired_force_N
        self._u_bound = np.asarray(u_bound, dtype=float)
        self._K = stiffness_N_per_m
        self._M = mass_kg
        self._B = 2.0 * damping_ratio * np.sqrt(stiffness_N_per_m * mass_kg)
        self._ki = force_gain
        self._speed = path_speed
        self._theta_max = theta_max
        self._friction = friction

    def compute(self, t, x_est, f_meas, ref, extra):
        robot = self._robot
        q, v = x_est[:2], x_est[2:]
        # ref holds the reference used at t_{k-1}: advance it one period (none at k = 0).
        theta = min(ref[0] + ref[1] * self.period, self._theta_max)
        theta_dot = self._speed if theta < self._theta_max else 0.0
        f = self._dir.exerted_force(theta, f_meas)  # (4.23)
        gamma = extra[0]
        d, dd = self._dir(theta), self._dir.derivative(theta)
        p1, p2 = self._path.first(theta), self._path.second(theta)
        y_d = self._path.position(theta) + d * gamma
        yd_dot = (p1 + dd * gamma) * theta_dot
        yd_ddot = p2 * theta_dot**2
        y = robot.tool_position(q)
        J = robot.tool_jacobian(q)
        y_dot = J @ v
        u_c = yd_ddot + (self._B * (yd_dot - y_dot) + self._K * (y_d - y)
                         + d * (self._Fd - f)) / self._M  # (3.16)
        pin.forwardKinematics(robot.model, robot.data, q, v, np.zeros(2))
        acc = pin.getFrameClassicalAcceleration(robot.model, robot.data, robot.tool_frame,
                                                pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        qdd_d = np.linalg.solve(J, u_c - acc)
        tau = pin.rnea(robot.model, robot.data, q, v, qdd_d)  # M q'' + C q' (no gravity)
        if self._friction is not None:
            tau = tau + self._friction.torque(v)
        tau = tau + J.T @ (-np.asarray(f_meas))  # (3.12): + J^T f_e
        u = np.clip(tau, -self._u_bound, self._u_bound)
        saturated = bool(np.any(u != tau))
        gamma_dot = self._ki * (self._Fd - f)
        new_ref = np.array([theta, theta_dot, gamma, gamma_dot])
        gamma = gamma + self.period * gamma_dot
        return u, new_ref, np.array([gamma]), {"ok": True, "saturated": saturated}
