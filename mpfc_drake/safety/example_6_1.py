"""Thesis Example 6.1: the 2-DOF Cartesian robot (6.13) of Fig. 6.2 and its extended obstacle.

The thesis gives the dynamics and bounds but not the obstacle of Fig. 6.4. We choose the
rectangle ``0.70 <= p_h <= 0.80``, ``0.70 <= p_v <= 0.74`` [m] in the workspace ``[0.5, 1]^2``
(link 1 = vertical column at ``p_h = 0``): with a height of 4 cm the recursion for link 1 takes
8 steps, as in Fig. 6.5. Sampling time 0.05 s; positions in m, velocities in m/s.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety.inevitable import LinearSafetyProblem
from mpfc_drake.safety.unreachable import (
    cartesian_robot_links,
    embed_in_state_space,
    extended_obstacle,
)

DT = 0.05  # s
A = np.array([[1, DT, 0, 0], [0, 1, 0, 0], [0, 0, 1, DT], [0, 0, 0, 1]], float)  # (6.13)
B = np.array([[0, 0], [0.0031, 0], [0, 0], [0, 0.0016]])  # (6.13)
POSITION_BOUNDS = (0.5, 1.0)  # m, (x1, x3)
U_MAX = 4.0
#: Obstacle O (6.2) in Cartesian coordinates (p_h, p_v) [m].
OBSTACLE = pt.box([0.70, 0.70], [0.80, 0.74])
#: Joint-space workspace Q over q = (x1, x3) = (height of link 2, end-effector p_h) [m].
WORKSPACE = pt.box([POSITION_BOUNDS[0]] * 2, [POSITION_BOUNDS[1]] * 2)
LINKS = cartesian_robot_links(column_x=0.0, base_y=0.0)


def joint_space_extended_obstacle() -> HPolyhedron:
    """``S`` (6.5) over ``q = (x1, x3)`` from the LP feasibility problem (6.6)."""
    return extended_obstacle(OBSTACLE, WORKSPACE, LINKS)


def full_problem(v_max: float = 0.2) -> LinearSafetyProblem:
    """4-D problem with ``|x2|, |x4| <= v_max`` [m/s] and the extended obstacle in state space."""
    lo = np.array([POSITION_BOUNDS[0], -v_max] * 2)
    hi = np.array([POSITION_BOUNDS[1], v_max] * 2)
    s_state = embed_in_state_space(joint_space_extended_obstacle(), [0, 2], pt.box(lo, hi))
    return LinearSafetyProblem(A, B, lo, hi, np.full(2, -U_MAX), np.full(2, U_MAX), s_state)


def link_problem(link: int, v_max: float = 0.2) -> LinearSafetyProblem:
    """Decoupled problem of link 1 (states x1, x2) or link 2 (states x3, x4)."""
    full = full_problem(v_max)
    idx = [0, 1] if link == 1 else [2, 3]
    verts = pt.vertices(full.obstacle)[:, idx]  # S is a box here, so its projection is exact
    return LinearSafetyProblem(
        A[np.ix_(idx, idx)],
        B[idx, link - 1 : link],
        full.x_lower[idx],
        full.x_upper[idx],
        full.u_lower[:1],
        full.u_upper[:1],
        pt.box(verts.min(axis=0), verts.max(axis=0)),
    )
