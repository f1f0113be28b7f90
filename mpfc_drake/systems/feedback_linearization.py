"""Combined path-following and force control by feedback linearization (Sec. 4.1, [46])."""

from __future__ import annotations

import numpy as np

from mpfc_drake.admittance import Admittance, ForceDirection
from mpfc_drake.ocp.admittance_step import AdmittanceStep
from mpfc_drake.robot import JointFriction, RobotModel
from mpfc_drake.systems.impedance import PathComputedTorque

_FD_STEP = 1e-5  # central-difference step in theta for n'' (enters only as xi n'' s'^2)


class FeedbackLinearizationController(PathComputedTorque):
    """Exact linearization of the path-following error and force dynamics (4.1-4.19).

    The tool position is written in the path coordinates y = p(s) + n(s) xi (4.7) with
    s = theta* the nearest point (4.3), eta = arc length to s (4.4) and xi = n^T (y - p) (4.8).
    Differentiating twice, y'' = A [s''; xi''] + (p'' + n'' xi) s'^2 + 2 n' xi' s' with
    A = [p' + n' xi, n], so the torque

        tau = M(q) J^-1 (y''_des - J' q') + C(q, q') q' + tau_F(q') + J^T f_e      (4.17)

    makes eta'' = u_eta and xi'' = u_xi, two decoupled double integrators (4.16). Tangential:
    eta tracks the arc length eta_d of theta_d(t), which runs at ``path_speed``,
    u_eta = eta_d'' + [B (eta_d' - eta') + K (eta_d - eta)] / M. Transversal: xi tracks
    sigma gamma (sigma = n^T d, the force direction's normal part) where gamma is the virtual
    state of the scenario's desired admittance driven by the measured force,
    m gamma'' + b gamma' + k_d (gamma - gamma_d) = F_d - f (4.19, 4.38);
    u_xi = sigma gamma'' + [B (sigma gamma' - xi') + K (sigma gamma - xi)] / M.
    K, B, M are the motion gains (controller.impedance_*). Nothing here knows the state or
    input bounds: tau is clipped at the torque bounds (each clipped step counted), gamma at
    admittance.gamma_bounds (then gamma' = 0); q and q' are not bounded at all.
    extra state: (gamma, gamma', the previous s: the guess of the nearest point).
    """

    def __init__(self, robot: RobotModel, direction: ForceDirection,
                 admittance: Admittance | None, period_sec: float, u_bound,
                 stiffness_N_per_m: float, damping_ratio: float, mass_kg: float,
                 path_speed: float, theta_max: float, gamma_bounds,
                 friction: JointFriction | None = None, initial_theta: float = 0.0):
        super().__init__(period_sec, robot, direction, u_bound, stiffness_N_per_m,
                         damping_ratio, mass_kg, path_speed, theta_max, friction,
                         extra_state_size=3, initial_reference=[initial_theta, 0.0, 0.0, 0.0],
                         initial_extra=[0.0, 0.0, initial_theta])
        self._adm = admittance
        # the one discrete admittance step (4.38) over a period, gamma kept in its bounds
        self._adm_step = (AdmittanceStep(admittance, period_sec, tuple(gamma_bounds))
                          if admittance is not None else None)
        path = self._path
        grid = np.linspace(path.theta_min, path.theta_max, 4001)
        speed = np.linalg.norm(path.first(grid), axis=1)
        self._grid = grid
        self._arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1])
                                                     * np.diff(grid))])  # (4.4)

    def _arc_length(self, theta: float) -> float:
        """eta = int_{theta_min}^{theta} ||p'(s)|| ds [m] (4.4)."""
        return float(np.interp(theta, self._grid, self._arc))

    def compute(self, t, x_est, f_meas, ref, extra):
        robot, path = self._robot, self._path
        q, v = x_est[:2], x_est[2:]
        gamma, gamma_dot, s_guess = extra
        # Timing reference theta_d(t) at path_speed (as the impedance baseline's).
        theta_d, theta_d_dot = self._timing(ref)
        y = robot.tool_position(q)
        J = robot.tool_jacobian(q)
        y_dot = J @ v
        s = path.nearest(y, s_guess)  # theta* (4.3)
        p, p1, n, n1 = path.frenet(s)
        p2 = path.second(s)
        n2 = (path.normal_derivative(s + _FD_STEP)
              - path.normal_derivative(s - _FD_STEP)) / (2 * _FD_STEP)  # n'' (carries p''')
        xi = float(n @ (y - p))  # (4.8)
        A = np.column_stack([p1 + n1 * xi, n])
        s_dot, xi_dot = np.linalg.solve(A, y_dot)  # (4.10, 4.11)
        norm1 = float(np.linalg.norm(p1))
        eta, eta_dot = self._arc_length(s), norm1 * s_dot  # (4.4, 4.10)
        # Tangential: eta -> eta_d(t).
        nd = float(np.linalg.norm(path.first(theta_d)))
        eta_d, eta_d_dot = self._arc_length(theta_d), nd * theta_d_dot
        eta_d_ddot = float(path.first(theta_d) @ path.second(theta_d)) / nd * theta_d_dot**2
        u_eta = eta_d_ddot + (self._B * (eta_d_dot - eta_dot) + self._K * (eta_d - eta)) / self._M
        # Transversal: the desired admittance's virtual state gamma, then xi -> sigma gamma.
        d = self._dir(s)
        sigma = float(n @ d)
        f_e = -np.asarray(f_meas)  # the force the tool exerts
        f = float(d @ f_e)  # (4.23)
        gamma_ddot = 0.0 if self._adm is None else self._adm.acceleration(gamma, gamma_dot, f)
        u_xi = sigma * gamma_ddot + (self._B * (sigma * gamma_dot - xi_dot)
                                     + self._K * (sigma * gamma - xi)) / self._M
        # (4.16) -> y''_des: eta'' = ||p'|| s'' + (p'^T p'' / ||p'||) s'^2.
        s_ddot = (u_eta - float(p1 @ p2) / norm1 * s_dot**2) / norm1
        y_ddot = A @ np.array([s_ddot, u_xi]) + (p2 + n2 * xi) * s_dot**2 + 2 * n1 * xi_dot * s_dot
        u, saturated = self._torque(q, v, J, y_ddot, f_e)  # (4.17)
        new_ref = np.array([theta_d, theta_d_dot, gamma, gamma_dot])
        # Advance the admittance one period with f held (the OCP's step), gamma in its bounds.
        if self._adm_step is not None:
            (gamma, gamma_dot), _ = self._adm_step(np.array([gamma, gamma_dot]), f,
                                                   self._adm.gamma_reference_m)
        return u, new_ref, np.array([gamma, gamma_dot, s]), {"ok": True, "saturated": saturated}
