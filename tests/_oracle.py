"""Pinocchio's RK4 of the OCP's arm and timing law, with hand-chained exact Jacobians: the test
oracle of the one discretization the solvers use (the compiled closed form, ocp/model.py).
Built from Pinocchio's ABA and its analytical derivatives, independent of the CasADi model."""

import numpy as np

from mpfc_drake.ocp.model import P_TAU


def _continuous(ocp, x, w, tau_ext, jacobians):
    """x_r' = f_r(x_r, w) for x_r = x[:6] (5.2a, 2.15) and (df_r/dx_r, [df_r/dw, df_r/dtau])."""
    q, v = x[0:2], x[2:4]
    tau = w[0:2] + tau_ext
    if ocp.friction is not None:
        tau = tau - ocp.friction.torque(v)
    xdot = np.empty(6)
    xdot[0:2] = v
    xdot[4] = x[5]  # timing law (2.15): theta'' = v
    xdot[5] = w[2]
    if not jacobians:
        xdot[2:4] = ocp.robot.acceleration(q, v, tau)  # (5.2a)
        return xdot
    a, da_dq, da_dv, Minv = ocp.robot.acceleration_derivatives(q, v, tau)
    xdot[2:4] = a  # (5.2a)
    fx = np.zeros((6, 6))
    fw = np.zeros((6, ocp.nu + 2))
    fx[0, 2] = fx[1, 3] = 1.0
    fx[2:4, 0:2] = da_dq
    fx[2:4, 2:4] = da_dv
    if ocp.friction is not None:
        fx[2:4, 2:4] -= Minv * ocp.friction.derivative(v)[None, :]
    fw[2:4, 0:2] = Minv
    fw[2:4, 3:5] = Minv  # the held contact torque enters like u
    fx[4, 5] = 1.0
    fw[5, 2] = 1.0
    return xdot, fx, fw


def pinocchio_discrete(ocp, x, w, p, jacobians=False):
    """x_{k+1} = F(x_k, w_k, p): RK4 on Pinocchio for the arm and timing law, the OCP's
    admittance step; with (dF/dx, [dF/dw, dF/dp]) if asked."""
    tau_ext = np.asarray(p)[P_TAU]
    h = ocp.s.period_s / ocp.s.substeps
    xr = x[:6]
    model = ocp.model
    if not jacobians:
        for _ in range(ocp.s.substeps):
            k1 = _continuous(ocp, xr, w, tau_ext, False)
            k2 = _continuous(ocp, xr + 0.5 * h * k1, w, tau_ext, False)
            k3 = _continuous(ocp, xr + 0.5 * h * k2, w, tau_ext, False)
            k4 = _continuous(ocp, xr + h * k3, w, tau_ext, False)
            xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if ocp.admittance is None:
            return xr
        return np.concatenate([xr, model._admittance(x[6:8], p)[0]])
    eye = np.eye(6)
    A = eye.copy()
    B = np.zeros((6, ocp.nu + 2))
    for _ in range(ocp.s.substeps):
        k1, a1, b1 = _continuous(ocp, xr, w, tau_ext, True)
        k2, a2, b2 = _continuous(ocp, xr + 0.5 * h * k1, w, tau_ext, True)
        K2x = a2 @ (eye + 0.5 * h * a1)
        K2w = a2 @ (0.5 * h * b1) + b2
        k3, a3, b3 = _continuous(ocp, xr + 0.5 * h * k2, w, tau_ext, True)
        K3x = a3 @ (eye + 0.5 * h * K2x)
        K3w = a3 @ (0.5 * h * K2w) + b3
        k4, a4, b4 = _continuous(ocp, xr + h * k3, w, tau_ext, True)
        K4x = a4 @ (eye + h * K3x)
        K4w = a4 @ (h * K3w) + b4
        xr = xr + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        Ax = eye + h / 6.0 * (a1 + 2 * K2x + 2 * K3x + K4x)
        Bw = h / 6.0 * (b1 + 2 * K2w + 2 * K3w + K4w)
        A, B = Ax @ A, Ax @ B + Bw
    nx = ocp.nx
    Af = np.zeros((nx, nx))
    Bf = np.zeros((nx, ocp.nu + ocp.n_param))
    Af[:6, :6] = A
    Bf[:6, :ocp.nu + 2] = B
    if ocp.admittance is None:
        return xr, Af, Bf
    g, saturated = model._admittance(x[6:8], p)
    model._admittance_jacobians(Af[None], Bf[None], ~np.atleast_1d(saturated))
    return np.concatenate([xr, g]), Af, Bf


def pinocchio_state_residual(ocp, x, p):
    """r_x and dr_x/dx at one node with Pinocchio's kinematics h(q), dh/dq."""
    q = x[0:2]
    r, Jr = ocp.cost.node_residuals(x[None], ocp.robot.tool_position(q)[None],
                                    ocp.robot.tool_jacobian(q)[None], p)
    return r[0], Jr[0]
