"""Analytical derivatives of the inverse dynamics, as CasADi expressions (Carpentier and
Mansard, "Analytical Derivatives of Rigid Body Dynamics Algorithms", RSS 2018, Alg. 1).

For ID(q, q', q'') = M(q) q'' + c(q, q') (5.1, no gravity: the FRI adds g(q), SPEC 1) the
recursion gives dID/dq, dID/dq' and M = dID/dq'' in one forward and one backward pass over
the kinematic tree, all quantities in the base ("world", o) frame:

    forward, base to tip:  J_i = oX_i S_i,  v_i = v_p + J_i q'_i,
                           a_i = a_p + J_i q''_i + v_i x (J_i q'_i),
                           Y_i = oX_i* I_i oX_i^-1,  h_i = Y_i v_i,  f_i = Y_i a_i + v_i x* h_i,
                           dJ_i = v_i x J_i,  dV/dq_i = v_p x J_i,
                           dA/dq_i = a_p x J_i + v_p x dV/dq_i,  dA/dv_i = dJ_i + dV/dq_i,
                           B_i = (v_i x*) Y_i - Y_i (v_i x) - [h_i x] (the inertia's variation);
    backward, tip to base, with Y, B, f summed over the subtree:
                           ID_i = J_i^T f_i,  M_{i, sub} = J_i^T Y_sub J_sub,
                           dID/dq_{i, sub} = J_i^T dF/dq_sub,  dF/dq_i = B_i dV/dq_i + Y_i dA/dq_i
                                                                    (+ J_i x* f_i afterwards),
                           dID/dq_{sub, i} = (Y_i J_sub)^T dA/dq_i + (B_i^T J_sub)^T dV/dq_i,
                           dF/dv_i = B_i J_i + Y_i dA/dv_i, the same two rules for dID/dq'.

It is the recursion of Pinocchio's computeRNEADerivatives (rnea-derivatives.hxx), written
again here on SX symbols: for the 7 joints, ID, dID/dq, dID/dq' and M in 7.7k operations,
against 11.6k for CasADi's algorithmic differentiation of the RNEA plus M = dID/dq''
(tests/test_arm_rnea_derivatives.py checks it against Pinocchio to 1e-9;
benchmarks/bench_lwr7_model.py prints both routes' operation counts and timings).
Spatial vectors are (linear; angular), as in Pinocchio and arm/dynamics.py.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mpfc_drake.arm import spatial_algebra as spatial
from mpfc_drake.arm.spatial_algebra import KinematicTree


def _cross_motion_matrix(v):
    """(v x) as a 6 x 6 matrix: v x m = [[w], [v_l]; 0, [w]] m."""
    W, V = spatial.skew(v[3:]), spatial.skew(v[:3])
    return ca.vertcat(ca.horzcat(W, V), ca.horzcat(ca.SX(3, 3), W))


def _cross_force_matrix(v):
    """(v x*) = -(v x)^T as a 6 x 6 matrix."""
    return -_cross_motion_matrix(v).T


def _inertia_variation(Y, v, h):
    """B = (v x*) Y - Y (v x) - [h x], the matrix that maps a motion variation to the force
    variation of (Y, v) (Pinocchio's Inertia::variation plus its force-cross term)."""
    B = ca.mtimes(_cross_force_matrix(v), Y) - ca.mtimes(Y, _cross_motion_matrix(v))
    Hl, Ha = spatial.skew(h[:3]), spatial.skew(h[3:])
    Z = ca.SX(3, 3)
    return B - ca.vertcat(ca.horzcat(Z, Hl), ca.horzcat(Hl, Ha))


def _world_inertia(R, p, I6: np.ndarray):
    """oX* I oX^-1 of a body's spatial inertia I6 (about its joint's origin, local frame):
    [[m 1, -m [c]], [m [c], R I_c R^T - m [c][c]]] with c = R c_local + p the centre of
    mass and I_c the rotational inertia about it (cheaper than the generic 6 x 6 product)."""
    m = float(I6[0, 0])
    c_local = np.array([I6[5, 1], I6[3, 2], I6[4, 0]]) / m  # m [c] = I6[3:, :3]
    C = spatial.skew(c_local)
    Ic = ca.DM(I6[3:, 3:]) + m * ca.mtimes(C, C)
    c = ca.mtimes(R, ca.DM(c_local)) + p
    Cw = spatial.skew(c)
    rot = ca.mtimes([R, Ic, R.T]) - m * ca.mtimes(Cw, Cw)
    return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -m * Cw), ca.horzcat(m * Cw, rot))


def rnea_derivatives(dyn: KinematicTree, q, v, a):
    """(ID, dID/dq, dID/dq', M) [N m, N m/rad, N m s/rad, kg m^2] at (q, q', q'') of the arm
    ``dyn`` (arm/dynamics.ArmDynamics or any KinematicTree), without gravity and
    friction (5.1). ``a`` may be any SX expression, e.g. q'' = FD(q, q', tau)."""
    n = dyn.n
    X = dyn.joint_transforms(q)
    parents = dyn.parents
    oR, op = [None] * n, [None] * n
    J, V, A, Y, H, F, B = ([None] * n for _ in range(7))
    dVdq, dAdq, dAdv = [None] * n, [None] * n, [None] * n
    zero6 = ca.SX.zeros(6, 1)
    for i in range(n):  # forward pass, base to tip
        R, p = X[i]
        k = parents[i]
        if k < 0:
            oR[i], op[i] = R, p
        else:
            oR[i], op[i] = ca.mtimes(oR[k], R), op[k] + ca.mtimes(oR[k], p)
        axis = ca.mtimes(oR[i], ca.DM(dyn.axes[i]))
        J[i] = ca.vertcat(ca.cross(op[i], axis), axis)  # oX_i S_i: a revolute joint's twist
        vJ = J[i] * v[i]
        vp, ap = (zero6, zero6) if k < 0 else (V[k], A[k])
        V[i] = vp + vJ
        A[i] = ap + J[i] * a[i] + spatial.motion_cross(V[i], vJ)
        Y[i] = _world_inertia(oR[i], op[i], dyn.inertias[i])
        H[i] = ca.mtimes(Y[i], V[i])
        F[i] = ca.mtimes(Y[i], A[i]) + spatial.force_cross(V[i], H[i])
        dJ = spatial.motion_cross(V[i], J[i])
        dAdq[i] = spatial.motion_cross(ap, J[i])
        dAdv[i] = dJ
        if k < 0:
            dVdq[i] = zero6
        else:
            dVdq[i] = spatial.motion_cross(vp, J[i])
            dAdq[i] = dAdq[i] + spatial.motion_cross(vp, dVdq[i])
            dAdv[i] = dAdv[i] + dVdq[i]
        B[i] = _inertia_variation(Y[i], V[i], H[i])

    subtree = [[i] for i in range(n)]  # i and its descendants (children have higher indices)
    for i in reversed(range(n)):
        if parents[i] >= 0:
            subtree[parents[i]] += subtree[i]
    tau = [None] * n
    M = [[None] * n for _ in range(n)]
    dq = [[ca.SX(0)] * n for _ in range(n)]
    dv = [[ca.SX(0)] * n for _ in range(n)]
    dFda, dFdq, dFdv, dYtJ = [None] * n, [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):  # backward pass, tip to base (Y, B, F: subtree sums)
        Ji = J[i]
        tau[i] = ca.dot(Ji, F[i])
        dFda[i] = ca.mtimes(Y[i], Ji)
        dFdq[i] = ca.mtimes(Y[i], dAdq[i])
        if parents[i] >= 0:
            dFdq[i] = dFdq[i] + ca.mtimes(B[i], dVdq[i])
        dYtJ[i] = ca.mtimes(B[i].T, Ji)
        dFdv[i] = ca.mtimes(B[i], Ji) + ca.mtimes(Y[i], dAdv[i])
        for j in subtree[i]:
            M[i][j] = M[j][i] = ca.dot(Ji, dFda[j])
            if j != i:
                dq[j][i] = ca.dot(dFda[j], dAdq[i]) + ca.dot(dYtJ[j], dVdq[i])
                dv[j][i] = ca.dot(dFda[j], dAdv[i]) + ca.dot(dYtJ[j], Ji)
        for j in subtree[i]:  # the descendants' dF/dq are complete here; i's own is not yet
            dq[i][j] = ca.dot(Ji, dFdq[j])
            dv[i][j] = ca.dot(Ji, dFdv[j])
        dFdq[i] = dFdq[i] + spatial.force_cross(Ji, F[i])  # J_i x* f_i
        k = parents[i]
        if k >= 0:
            Y[k], B[k], F[k] = Y[k] + Y[i], B[k] + B[i], F[k] + F[i]
    return (ca.vertcat(*tau), _matrix(dq), _matrix(dv),
            _matrix([[M[i][j] if M[i][j] is not None else ca.SX(0) for j in range(n)]
                     for i in range(n)]))


def _matrix(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])
