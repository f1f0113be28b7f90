"""Unreachable set / extended obstacle of a Cartesian robot (thesis Problems 6.1, 6.3, (6.6)).

A link ``i`` of a Cartesian robot (Fig. 6.2) is the segment between joints ``j_i(q)`` and
``j_{i+1}(q)`` (6.3), both affine in the joint positions ``q``, with one joint sliding along the
link's axis. Its points are therefore ``l = E q + e + s d`` with ``0 <= s <= g^T q + g0``, which
is *linear* in ``(q, s)``. The set of joint positions for which link ``i`` meets the obstacle
``O = {p : H p <= h}`` (6.2), (6.4) is the solution set of the LP feasibility problem (6.6),

    find q, s  s.t.  q ∈ Q (workspace),  0 <= s <= g^T q + g0,  H (E q + e + s d) <= h,

projected onto ``q``. For the Cartesian robot this projection is a polytope; we compute it
exactly from the vertices of the lifted polytope. ``S`` (6.5) is the union over the links
together with ``O`` itself (the end effector is the tip of the last link).

Coordinates (Example 6.1): ``q = (q1, q2)`` = (height of link 2, horizontal position of the end
effector) in metres; Cartesian points are ``p = (horizontal, vertical)`` in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry.optimization import HPolyhedron, VPolytope

from mpfc_drake.safety import polytopes as pt


@dataclass(frozen=True)
class PrismaticLink:
    """Link points ``E q + e + s d`` for ``0 <= s <= g^T q + g0`` (6.3), all in metres."""

    E: np.ndarray
    e: np.ndarray
    d: np.ndarray
    g: np.ndarray
    g0: float


def cartesian_robot_links(column_x: float = 0.0, base_y: float = 0.0) -> list[PrismaticLink]:
    """Links of the 2-DOF Cartesian robot of Fig. 6.2.

    Link 1 is the vertical column at ``p_x = column_x`` from ``base_y`` up to the height ``q1``;
    link 2 is horizontal at height ``q1`` from the column to the end effector at ``p_x = q2``.
    """
    link1 = PrismaticLink(
        E=np.array([[0.0, 0.0], [0.0, 0.0]]),
        e=np.array([column_x, base_y]),
        d=np.array([0.0, 1.0]),
        g=np.array([1.0, 0.0]),
        g0=-base_y,
    )
    link2 = PrismaticLink(
        E=np.array([[0.0, 0.0], [1.0, 0.0]]),
        e=np.array([column_x, 0.0]),
        d=np.array([1.0, 0.0]),
        g=np.array([0.0, 1.0]),
        g0=-column_x,
    )
    return [link1, link2]


def _lifted(link: PrismaticLink, obstacle: HPolyhedron, workspace: HPolyhedron) -> HPolyhedron:
    """Polytope of ``(q, s)`` solving (6.6) for one link."""
    n = workspace.ambient_dimension()
    h_mat, h = obstacle.A(), obstacle.b()
    rows = [
        np.hstack([workspace.A(), np.zeros((workspace.A().shape[0], 1))]),  # q ∈ Q
        np.hstack([np.zeros((1, n)), -np.ones((1, 1))]),  # s >= 0
        np.hstack([-link.g[None, :], np.ones((1, 1))]),  # s <= g^T q + g0
        np.hstack([h_mat @ link.E, (h_mat @ link.d)[:, None]]),  # l ∈ O  (6.6)
    ]
    rhs = [workspace.b(), [0.0], [link.g0], h - h_mat @ link.e]
    return HPolyhedron(np.vstack(rows), np.concatenate(rhs))


def link_collision_set(
    link: PrismaticLink, obstacle: HPolyhedron, workspace: HPolyhedron
) -> HPolyhedron | None:
    """Joint positions ``q ∈ Q`` for which the link meets the obstacle; ``None`` if none."""
    lifted = _lifted(link, obstacle, workspace)
    if lifted.IsEmpty():
        return None
    n = workspace.ambient_dimension()
    q_vertices = VPolytope(lifted).vertices()[:n, :]  # projection of the solution set of (6.6)
    return pt.reduce(HPolyhedron(VPolytope(q_vertices)))


def extended_obstacle(
    obstacle: HPolyhedron, workspace: HPolyhedron, links: list[PrismaticLink]
) -> HPolyhedron:
    """``S`` (6.5) in joint space: hull of the links' collision sets (exact if ≤ 1 link hits).

    The union over links may be non-convex; its convex hull is a conservative (larger) obstacle.
    """
    parts = [
        p for p in (link_collision_set(k, obstacle, workspace) for k in links) if p is not None
    ]
    if not parts:
        raise ValueError("no link can reach the obstacle inside the workspace")
    return parts[0] if len(parts) == 1 else pt.convex_hull(parts)


def embed_in_state_space(
    s_joint: HPolyhedron, position_index: list[int], state_set: HPolyhedron
) -> HPolyhedron:
    """``{x ∈ X : x[position_index] ∈ S}``: the extended obstacle as a set of states."""
    n = state_set.ambient_dimension()
    select = np.zeros((len(position_index), n))
    select[np.arange(len(position_index)), position_index] = 1.0
    return pt.intersection(pt.preimage(s_joint, select), state_set)
