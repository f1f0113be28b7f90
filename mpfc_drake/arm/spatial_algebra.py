"""Spatial algebra on CasADi symbols (Featherstone, Rigid Body Dynamics Algorithms, 2008,
Ch. 2), in Pinocchio's conventions: spatial vectors are 6-vectors (linear; angular); a
placement (R, p) maps a child frame's coordinates to its parent's, x_parent = R x_child + p.
Shared by arm/dynamics.py (ABA, RNEA) and arm/rnea_derivatives.py.
"""

from __future__ import annotations

from typing import Protocol

import casadi as ca
import numpy as np


class KinematicTree(Protocol):
    """A revolute tree as arm/dynamics.ArmDynamics holds it: ``n`` joints, ``parents``
    (-1: the base), each joint's ``axes`` (3,) in its own frame and body ``inertias``
    (6 x 6 about the joint's origin), and the placements liMi(q) of ``joint_transforms``."""

    n: int
    parents: list[int]
    axes: list[np.ndarray]
    inertias: list[np.ndarray]

    def joint_transforms(self, q) -> list[tuple]: ...


def skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]),
                      ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def axis_rotation(axis: np.ndarray, angle):
    """Rodrigues: R = I + sin(angle) K + (1 - cos(angle)) K^2, K = [axis]x (unit axis)."""
    K = ca.DM(skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * ca.mtimes(K, K)


def motion_cross(v, m):
    """v x m of two spatial motions."""
    return ca.vertcat(ca.cross(v[3:], m[:3]) + ca.cross(v[:3], m[3:]), ca.cross(v[3:], m[3:]))


def force_cross(v, f):
    """v x* f: spatial motion v acting on spatial force f."""
    return ca.vertcat(ca.cross(v[3:], f[:3]), ca.cross(v[3:], f[3:]) + ca.cross(v[:3], f[:3]))


def act_inv_motion(R, p, m):
    """A parent-frame motion in the child frame: (R^T (m_lin - p x m_ang), R^T m_ang)."""
    Rt = R.T
    return ca.vertcat(ca.mtimes(Rt, m[:3] - ca.cross(p, m[3:])), ca.mtimes(Rt, m[3:]))


def act_force(R, p, f):
    """A child-frame force in the parent frame: (R f_lin, p x R f_lin + R f_ang)."""
    fl = ca.mtimes(R, f[:3])
    return ca.vertcat(fl, ca.cross(p, fl) + ca.mtimes(R, f[3:]))


def act_inertia(R, p, I6):
    """A child-frame spatial inertia (6 x 6) in the parent frame: X* I X^-1."""
    P = skew(p)
    Z = ca.SX(3, 3)
    Xf = ca.vertcat(ca.horzcat(R, Z), ca.horzcat(ca.mtimes(P, R), R))
    return ca.mtimes([Xf, I6, Xf.T])  # X^-1 of a motion = (X*)^T
