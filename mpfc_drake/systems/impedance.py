"""Computed-torque impedance control along a path, the baseline controller (Sec. 3.2)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.systems.controller_base import ControllerBase


class PathComputedTorque(ControllerBase):
    """A computed-torque controller along the path (the impedance baseline, the feedback
    linearization): its robot model, force direction d(theta) and path, the motion gains K
    [N/m], M [kg] and B = 2 zeta sqrt(K M) [N s/m] (controller.impedance_*), the torque bound
    [N m], the timing reference's speed [1/s] up to theta_max and the friction model."""

    def __init__(self, period_sec: float, robot: RobotModel, direction: ForceDirection,
                 u_bound, stiffness_N_per_m: float, damping_ratio: float, mass_kg: float,
                 path_speed: float, theta_max: float, friction: JointFriction | None,
                 **controller_base):
        super().__init__(period_sec, **controller_base)
        self._robot = robot
        self._dir = direction
        self._path = direction.path
        self._u_bound = np.asarray(u_bound, dtype=float)
        self._K = stiffness_N_per_m
        self._M = mass_kg
        self._B = 2.0 * damping_ratio * np.sqrt(stiffness_N_per_m * mass_kg)
        self._speed = path_speed
        self._theta_max = theta_max
        self._friction = friction

    def _timing(self, ref) -> tuple[float, float]:
        """(theta_d, theta_d') one period on from the reference ``ref`` used at t_{k-1}
        (none at k = 0): theta_d runs at path_speed and stops at theta_max."""
        theta = min(ref[0] + ref[1] * self.period, self._theta_max)
        return theta, (self._speed if theta < self._theta_max else 0.0)

    def _torque(self, q, v, J, y_ddot, f_e) -> tuple[np.ndarray, bool]:
        """(u [N m], whether it was clipped): tau = M(q) J^-1 (y'' - J' q') + C(q, q') q'
        + tau_F(q') + J^T f_e (3.12, 4.17) for the desired tool acceleration ``y_ddot``
        [m/s^2] and the force the tool exerts ``f_e`` [N], no gravity term (the FRI adds
        g(q)), clipped at the torque bound."""
        robot = self._robot
        pin.forwardKinematics(robot.model, robot.data, q, v, np.zeros(2))
        acc = pin.getFrameClassicalAcceleration(robot.model, robot.data, robot.tool_frame,
                                                pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        qdd = np.linalg.solve(J, y_ddot - acc)
        tau = pin.rnea(robot.model, robot.data, q, v, qdd)  # M q'' + C q' (no gravity: FRI)
        if self._friction is not None:
            tau = tau + self._friction.torque(v)
        tau = tau + J.T @ f_e  # (3.12): + J^T f_e
        u = np.clip(tau, -self._u_bound, self._u_bound)
        return u, bool(np.any(u != tau))


class ImpedanceController(PathComputedTorque):
    """Task-space computed-torque impedance control (3.12, 3.16) moving along the path.

    The reference y_d = p(theta) + d(theta) gamma_i runs along the path at a constant speed
    theta' and is pushed along the force direction d by an integral of the force error,
    gamma_i' = k_i (F_d - f), so the desired force is reached in steady state whatever the
    stiffness. With e = y_d - y and E_f = F^d - f_e, F^d = F_d d:

        u_c = y_d'' + M_d^-1 [B_d e' + K_d e + E_f]                        (3.16)
        tau = M(q) J^-1 (u_c - J' q') + C(q, q') q' + tau_F(q') + J^T f_e  (3.12)

    with f_e = -force_on_tool the force the tool exerts, f = d^T f_e (4.23), no gravity term
    (the FRI block adds g(q)). tau is saturated at the torque bounds; each saturated step is
    counted in the diagnostics. With k_i = 0 (``controller.impedance_force_gain: 0``) gamma_i
    stays 0, y_d = p(theta), and the law is exactly (3.12, 3.16): on a spring k_e whose
    surface is the path the steady state is (3.27), f = F_d k_e / (K_d + k_e) at the depth
    F_d / (K_d + k_e) (see static_impedance).
    """

    def __init__(self, robot: RobotModel, direction: ForceDirection, desired_force_N: float,
                 period_sec: float, u_bound, stiffness_N_per_m: float, damping_ratio: float,
                 mass_kg: float, force_gain: float, path_speed: float, theta_max: float,
                 friction: JointFriction | None = None, initial_theta: float = 0.0):
        super().__init__(period_sec, robot, direction, u_bound, stiffness_N_per_m,
                         damping_ratio, mass_kg, path_speed, theta_max, friction,
                         extra_state_size=1, initial_reference=[initial_theta, 0.0, 0.0, 0.0])
        self._Fd = desired_force_N
        self._ki = force_gain

    def compute(self, t, x_est, f_meas, ref, extra):
        robot = self._robot
        q, v = x_est[:2], x_est[2:]
        theta, theta_dot = self._timing(ref)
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
        f_e = -np.asarray(f_meas)  # the force the tool exerts
        E_f = self._Fd * d - f_e  # E_f = F^d - f_e (3.15)
        u_c = yd_ddot + (self._B * (yd_dot - y_dot) + self._K * (y_d - y) + E_f) / self._M  # (3.16)
        u, saturated = self._torque(q, v, J, u_c, f_e)  # (3.12)
        gamma_dot = self._ki * (self._Fd - f)
        new_ref = np.array([theta, theta_dot, gamma, gamma_dot])
        gamma = gamma + self.period * gamma_dot
        return u, new_ref, np.array([gamma]), {"ok": True, "saturated": saturated}


# -- the static trade-off of impedance control (Sec. 3.6, Fig. 3.4) ----------------------------

def static_impedance(desired_force_N, k_env, k_d, y_d_m=0.0):
    """Steady (y, f_e) of (3.15) against a spring k_e with its surface at y = 0 (3.27):
    y = (f_d + k_d y_d) / (k_d + k_e) [m], f_e = k_e y [N]. (The thesis's (3.26) carries the
    opposite sign of K_d; (3.27) follows (3.15): f_d - f_e = K_d (y - y_d).)"""
    y = (desired_force_N + k_d * y_d_m) / (k_d + k_env)  # (3.27a)
    return y, k_env * y  # (3.27b)


def optimal_locus(desired_force_N, y_d_m, k_mod, k_env):
    """Fig. 3.4: the optimal (y, f_e) over the environment stiffnesses k_env [N/m], with the
    cost (3.25) at c = k_mod^2 minimized by k_d = c / k_e (3.29)."""
    k_env = np.asarray(k_env, dtype=float)
    return static_impedance(desired_force_N, k_env, k_mod**2 / k_env, y_d_m)
