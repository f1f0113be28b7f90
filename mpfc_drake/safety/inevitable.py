"""Inevitable collision set (thesis Definition 6.1, recursion (6.8)-(6.11), algorithm box).

For ``x(k+1) = A x(k) + B u(k)`` (6.1) with state set ``X``, input box ``U`` and extended obstacle
``S``::

    X^0     = S
    X^{k+1} = {x ∈ X : A x + B u ∈ X^k  ∀ u ∈ U} = X ∩ {x : A x ∈ X^k ~ B U}   (6.8)-(6.11)

until ``X^{k+1} ⊆ X^k`` (6.10) or ``X^{k+1} = ∅``. ``X^k`` holds the states that are in ``S``
after exactly ``k`` steps whatever inputs from ``U`` are applied; the inevitable set is
``∪_{k>=1} X^k`` and the MPC of Sec. 6.1.2.1 uses its convex hull.

That recursion ("some k, all inputs") misses states that cannot avoid S ("all inputs, some k")
and ignores leaving X. :func:`exact_inevitable_set` computes the exact set as ``X`` minus the
maximal controlled-invariant subset of ``X \\ S`` (beyond the thesis).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety import product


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


#: Margin [state units] by which the safe set keeps off the closed obstacle (faces included).
MARGIN = 1e-5
#: Largest number of convex pieces of ``C_k`` before the exact recursion gives up.
MAX_PIECES = 24


class SetTooComplexError(RuntimeError):
    """The union ``C_k`` needs more than ``MAX_PIECES`` convex pieces."""


@dataclass
class ExactInevitableResult:
    """Maximal controlled-invariant subset ``C`` of ``X \\ S`` and its complement in ``X``.

    ``safe`` are closed convex pieces with ``C = ∪ safe``; ``sets`` (computed on first use, by
    polytope differences) are closed convex pieces whose union is the closure of the inevitable
    set ``X \\ C``. ``iterations`` counts the pre-set steps.
    """

    safe: list[HPolyhedron]
    iterations: int
    stop_reason: str
    state_set: HPolyhedron
    _sets: list[HPolyhedron] | None = field(default=None, repr=False)
    _hull: list[HPolyhedron] = field(default_factory=list, repr=False)

    @property
    def sets(self) -> list[HPolyhedron]:
        """Pieces of the closed inevitable set ``X \\ C``."""
        if self._sets is None:
            self._sets = pt.difference(self.state_set, self.safe)
        return self._sets

    @property
    def hull(self) -> HPolyhedron | None:
        """``conv(X \\ C)`` (``None`` if ``C = X``)."""
        if not self._hull and self.sets:
            self._hull.append(pt.convex_hull(self.sets))
        return self._hull[0] if self._hull else None

    def contains(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        """True iff ``x`` is *not* in the safe set ``C`` (collision or leaving X inevitable)."""
        return not self.is_safe(x, tol)

    def is_safe(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        """True iff ``x ∈ C``."""
        return any(p.PointInSet(np.asarray(x, float), tol) for p in self.safe)


def obstacle_complement(problem: LinearSafetyProblem, margin: float = MARGIN) -> list[HPolyhedron]:
    """Closed pieces of ``X`` at distance ``>= margin`` from the obstacle ``S`` (one per face)."""
    s = pt.normalized(problem.obstacle)
    x_set = problem.state_set
    pieces = []
    for row, rhs in zip(s.A(), s.b(), strict=True):
        half = HPolyhedron(-row[None, :], np.array([-rhs - margin]))  # row x >= rhs + margin
        pieces.append(pt.reduce(x_set.Intersection(half)))
    return pt.prune(pieces)


def maximal_invariant(
    problem: LinearSafetyProblem,
    pieces: list[HPolyhedron],
    max_iter: int = 200,
    max_pieces: int = MAX_PIECES,
) -> tuple[list[HPolyhedron], int, str]:
    """Maximal controlled-invariant subset of ``∪ pieces``: ``(pieces, iterations, stop_reason)``.

    ``C_{k+1} = C_k ∩ Pre(C_k)``, ``Pre(∪_l Q_l) = ∪_l {x : ∃ u ∈ U, A x + B u ∈ Q_l}`` (the
    existential pre-set distributes over the union); stops when ``C_k ⊆ Pre(C_k)``.
    """
    a, b, lo, hi = problem.A, problem.B, problem.u_lower, problem.u_upper
    safe = pieces
    stop = "max_iter"
    k = 0
    for k in range(1, max_iter + 1):
        pre = [pt.pre_set(q, a, b, lo, hi) for q in safe]
        pre = [q for q in pre if not q.IsEmpty()]
        if all(pt.covered(q, pre) for q in safe):
            stop = "invariant"
            k -= 1
            break
        pairs = [(c, q) for c in safe for q in pre if c.IntersectsWith(q)]
        nxt = [pt.reduce_bounded(c.Intersection(q)) for c, q in pairs]
        safe = pt.prune(nxt)
        if len(safe) > max_pieces:
            raise SetTooComplexError(
                f"exact inevitable set: more than {max_pieces} convex pieces after {k} "
                "pre-set iterations; use --method thesis or a decoupled (per-link) problem"
            )
        if not safe:
            stop = "empty"
            break
    return safe, k, stop


def exact_inevitable_set(
    problem: LinearSafetyProblem,
    max_iter: int = 200,
    margin: float = MARGIN,
    max_pieces: int = MAX_PIECES,
) -> ExactInevitableResult:
    """Exact inevitable set as the complement of the maximal controlled-invariant set.

    ``C_0 = X \\ S`` (pieces of :func:`obstacle_complement`), then :func:`maximal_invariant`
    (each ``Pre(Q_l)`` by vertex sums or Fourier-Motzkin). The sequence is nested and stops when
    ``C_k`` is controlled invariant, hence equal to the maximal one. A state outside ``C`` reaches
    ``S`` or leaves ``X`` for every input sequence; a state in ``C`` has an input keeping it in
    ``C``. Two decoupled subsystems with a product obstacle (the 4-state robot) are composed from
    their own sets by :mod:`~mpfc_drake.safety.product` (``stop_reason`` "product").
    Raises :class:`SetTooComplexError` when ``C_k`` needs more than ``max_pieces`` pieces.
    """
    sp = product.split(problem)
    if sp is not None:
        return _product_result(problem, sp, max_iter, margin, max_pieces)
    safe, k, stop = maximal_invariant(
        problem, obstacle_complement(problem, margin), max_iter, max_pieces
    )
    return ExactInevitableResult(safe, k, stop, problem.state_set)


def _product_result(problem, sp, max_iter, margin, max_pieces) -> ExactInevitableResult:
    """:func:`exact_inevitable_set` of two decoupled subsystems (see :mod:`.product`)."""
    factors = []
    for i in (0, 1):
        sub = product.subproblem(problem, sp, i)
        viable, _, _ = maximal_invariant(sub, [sub.state_set], max_iter, max_pieces)
        factors.append(
            product.FactorSets(
                viable=viable,
                safe=exact_inevitable_set(sub, max_iter, margin, max_pieces).safe,
                free=obstacle_complement(sub, margin),
            )
        )
    safe, steps = product.product_safe_set(problem, sp, tuple(factors), max_iter)
    return ExactInevitableResult(safe, max(steps), "product", problem.state_set)


METHODS = ("exact", "thesis")


def compute(problem: LinearSafetyProblem, method: str = "exact", max_iter: int = 200):
    """``exact_inevitable_set`` or the thesis recursion ``inevitable_set`` by name."""
    if method == "exact":
        return exact_inevitable_set(problem, max_iter=max_iter)
    if method == "thesis":
        return inevitable_set(problem, max_iter=max_iter)
    raise ValueError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
