"""Inevitable collision set (thesis Definition 6.1, recursion (6.8)-(6.11), algorithm box).

For ``x(k+1) = A x(k) + B u(k)`` (6.1) with state set ``X``, input box ``U`` and extended obstacle
``S``::

    X^0     = S
    X^{k+1} = {x ∈ X : A x + B u ∈ X^k  ∀ u ∈ U} = X ∩ {x : A x ∈ X^k ~ B U}   (6.8)-(6.11)

until ``X^{k+1} ⊆ X^k`` (6.10) or ``X^{k+1} = ∅``. ``X^k`` holds the states that are in ``S``
after exactly ``k`` steps whatever inputs from ``U`` are applied; the inevitable set is
``∪_{k>=1} X^k`` and the MPC of Sec. 6.1.2.1 uses its convex hull.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety import polytopes as pt


@dataclass(frozen=True)
class LinearSafetyProblem:
    """System (6.1) with box state/input sets and a polytopic (extended) obstacle ``S``."""

    A: np.ndarray
    B: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    obstacle: HPolyhedron

    @property
    def state_set(self) -> HPolyhedron:
        """``X`` as a box."""
        return pt.box(self.x_lower, self.x_upper)

    @property
    def input_image(self):
        """``B U`` as a ``VPolytope``."""
        return pt.linear_image_of_box(self.B, self.u_lower, self.u_upper)


@dataclass
class InevitableResult:
    """Sets ``X^1 .. X^k``, the intermediate ``X^{k-1} ~ BU`` and ``conv(∪ X^k)``."""

    sets: list[HPolyhedron]
    differences: list[HPolyhedron] = field(default_factory=list)
    hull: HPolyhedron | None = None
    stop_reason: str = ""

    @property
    def iterations(self) -> int:
        """Number ``k`` of non-empty, non-redundant sets."""
        return len(self.sets)

    def contains(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        """True iff ``x`` lies in the union ``∪ X^k``."""
        return any(p.PointInSet(np.asarray(x, float), tol) for p in self.sets)


def one_step_inevitable(
    problem: LinearSafetyProblem, target: HPolyhedron
) -> tuple[HPolyhedron, HPolyhedron]:
    """``(X ∩ {x : A x ∈ target ~ BU}, target ~ BU)``."""
    diff = pt.pontryagin_difference(target, problem.input_image)  # (6.12)
    return pt.intersection(pt.preimage(diff, problem.A), problem.state_set), diff  # (6.11)


def inevitable_set(problem: LinearSafetyProblem, max_iter: int = 200) -> InevitableResult:
    """Run the algorithm box of Sec. 6.1.2 and return ``X^1..X^k`` and their convex hull."""
    result = InevitableResult(sets=[])
    target = problem.obstacle  # X^0 = S
    for _ in range(max_iter):
        nxt, diff = one_step_inevitable(problem, target)  # (6.8) / (6.9)
        if nxt.IsEmpty():
            result.stop_reason = "empty"
            break
        if result.sets and pt.contains(target, nxt):  # (6.10)
            result.stop_reason = "subset"
            break
        result.sets.append(nxt)
        result.differences.append(diff)
        target = nxt
    else:
        result.stop_reason = "max_iter"
    if result.sets:
        result.hull = pt.convex_hull(result.sets)
    return result
