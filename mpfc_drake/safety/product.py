"""Exact-by-decomposition safe set of two decoupled subsystems with a product obstacle.

Beyond the thesis: the 4-state robot of Example 6.1 is two double integrators
(block-diagonal ``A``, ``B`` (6.13)), ``X = X_1 × X_2``, ``U = U_1 × U_2`` and an extended obstacle
``S = S_1 × S_2`` (link 1's band × link 2's band). A collision needs *both* subsystems in their
factor at the same step. Running the pre-set recursion on the 4-D union doubles its pieces every
step (which link is clear *when*); here the safe set is built from 2-D sets only.

Per subsystem ``i`` (all by the pre-set recursion of :mod:`~mpfc_drake.safety.inevitable`):
``V_i`` the viability kernel of ``X_i``, ``C_i`` the maximal controlled-invariant subset of
``X_i \\ S_i``, ``F_i = X_i \\ S_i`` (margin included) and

    R_i^0 = C_i,  R_i^{b+1} = X_i ∩ Pre(R_i^b)     (reaches C_i in b steps within X_i)
    O_i^0 = V_i,  O_i^{b+1} = F_i ∩ Pre(O_i^b)     (stays off S_i for b steps, then in X_i)

    D = ∪_b (R_1^b × O_2^b)  ∪  ∪_b (O_1^b × R_2^b).

From ``R_1^b × O_2^b`` subsystem 2 keeps off ``S_2`` while subsystem 1 reaches ``C_1`` (after
which 1 keeps off ``S_1`` for ever and 2 only has to stay in ``X_2``): every piece is safe, and
one step maps ``b`` to ``b - 1`` (``b = 0`` is invariant), so ``D`` is controlled invariant and
``D ⊆ C`` for every truncation of ``b``. The union over ``b`` stops when ``R_i^{b+1} ⊆ R_i^b``
(later pieces are contained, since ``O_i^b`` shrinks). ``D = C`` when a subsystem that leaves its
factor can stay out (true for a double integrator and a band in continuous time); in discrete
time a plan may poke out of ``S_1`` for a few steps while 2 passes through ``S_2``: those states
are in ``C \\ D`` and are measured against an independent oracle in ``tests/safety``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry.optimization import HPolyhedron

from mpfc_drake.safety import polytopes as pt


@dataclass(frozen=True)
class Split:
    """State indices ``states[i]`` and input indices ``inputs[i]`` of subsystems 0 and 1."""

    states: tuple[np.ndarray, np.ndarray]
    inputs: tuple[np.ndarray, np.ndarray]


def _components(adj: np.ndarray) -> list[np.ndarray]:
    """Connected components of an undirected graph given by a boolean adjacency matrix."""
    n, seen, out = adj.shape[0], np.zeros(adj.shape[0], bool), []
    for start in range(n):
        if seen[start]:
            continue
        stack, comp = [start], []
        seen[start] = True
        while stack:
            i = stack.pop()
            comp.append(i)
            for j in np.flatnonzero(adj[i] & ~seen):
                seen[j] = True
                stack.append(j)
        out.append(np.array(sorted(comp)))
    return out


def split(problem, tol: float = 1e-12) -> Split | None:
    """Two decoupled subsystems (``A``, ``B`` block diagonal, ``S`` a product), or ``None``.

    States are coupled by a non-zero ``A_ij``, by a common input column of ``B`` and by a common
    obstacle row; the first connected component is subsystem 0, the rest subsystem 1.
    """
    a, b, s = problem.A, problem.B, pt.normalized(problem.obstacle).A()
    n = a.shape[0]
    adj = (np.abs(a) > tol) | (np.abs(a.T) > tol)
    for coupling in (b.T, s):
        for row in np.abs(coupling) > tol:
            idx = np.flatnonzero(row)
            adj[np.ix_(idx, idx)] = True
    comps = _components(adj)
    if len(comps) < 2:
        return None
    first = comps[0]
    rest = np.setdiff1d(np.arange(n), first)
    in_first = np.array([np.all(np.abs(b[rest, j]) <= tol) for j in range(b.shape[1])])
    return Split(states=(first, rest), inputs=(np.flatnonzero(in_first), np.flatnonzero(~in_first)))


def subproblem(problem, sp: Split, i: int):
    """Subsystem ``i`` with its factor ``S_i`` of the obstacle (``X_i`` if ``S`` ignores it)."""
    xs, us = sp.states[i], sp.inputs[i]
    s = pt.normalized(problem.obstacle)
    rows = np.all(np.abs(s.A()[:, np.setdiff1d(np.arange(problem.A.shape[0]), xs)]) <= 1e-12, 1)
    x_box = pt.box(problem.x_lower[xs], problem.x_upper[xs])
    obstacle = x_box
    if np.any(rows):
        obstacle = pt.reduce(HPolyhedron(s.A()[rows][:, xs], s.b()[rows]).Intersection(x_box))
    return type(problem)(  # a LinearSafetyProblem (inevitable.py imports this module)
        problem.A[np.ix_(xs, xs)],
        problem.B[np.ix_(xs, us)],
        problem.x_lower[xs],
        problem.x_upper[xs],
        problem.u_lower[us],
        problem.u_upper[us],
        obstacle,
    )


def embed(p: HPolyhedron, q: HPolyhedron, sp: Split) -> HPolyhedron:
    """The product ``p × q`` in the full state coordinates."""
    n = sp.states[0].size + sp.states[1].size
    rows_p = np.zeros((p.A().shape[0], n))
    rows_q = np.zeros((q.A().shape[0], n))
    rows_p[:, sp.states[0]] = p.A()
    rows_q[:, sp.states[1]] = q.A()
    return HPolyhedron(np.vstack([rows_p, rows_q]), np.concatenate([p.b(), q.b()]))


def _pre_union(sub, pieces, within):
    """``within ∩ Pre(∪ pieces)`` as pruned pieces (``within`` a list of pieces)."""
    pre = [pt.pre_set(q, sub.A, sub.B, sub.u_lower, sub.u_upper) for q in pieces]
    pre = [q for q in pre if not q.IsEmpty()]
    out = [pt.reduce_bounded(w.Intersection(q)) for w in within for q in pre if w.IntersectsWith(q)]
    return pt.prune(out)


@dataclass
class FactorSets:
    """``V_i``, ``C_i``, ``F_i`` of one subsystem (lists of convex pieces)."""

    viable: list[HPolyhedron]
    safe: list[HPolyhedron]
    free: list[HPolyhedron]


def _inside(pieces, others) -> bool:
    """True iff every piece lies in one of ``others`` (LP containment, tolerance 1e-7)."""
    return all(any(pt.contains(o, q) for o in others) for q in pieces)


def _same(p: list[HPolyhedron], q: list[HPolyhedron]) -> bool:
    """True iff the unions of ``p`` and ``q`` agree piece by piece (mutual containment)."""
    return _inside(p, q) and _inside(q, p)


def product_safe_set(problem, sp: Split, factors: tuple[FactorSets, FactorSets], max_iter: int):
    """Pieces of ``D`` (full coordinates) and the number of ``b`` steps per ordering.

    ``R^b`` grows and ``O^b`` shrinks with ``b``: when ``O^{b+1} = O^b`` the pieces of ``b`` lie in
    those of ``b + 1`` and are dropped; when ``R^{b+1} = R^b`` every later piece lies in ``b``'s.
    """
    pieces: list[HPolyhedron] = []
    steps = []
    for first in (0, 1):
        other = 1 - first
        sub_f, sub_o = subproblem(problem, sp, first), subproblem(problem, sp, other)
        reach, stay = factors[first].safe, factors[other].viable  # R^0 = C, O^0 = V
        b = 0
        while reach and stay:
            nxt_reach = _pre_union(sub_f, reach, [sub_f.state_set]) if b < max_iter else reach
            nxt_stay = _pre_union(sub_o, stay, factors[other].free)
            last = b >= max_iter or _inside(nxt_reach, reach) or not nxt_stay
            if last or not _same(nxt_stay, stay):  # else R^b × O^b ⊆ R^{b+1} × O^{b+1}
                for r in reach:
                    for o in stay:
                        pieces.append(embed(*((r, o) if first == 0 else (o, r)), sp))
            if last:
                break
            reach, stay = nxt_reach, nxt_stay
            b += 1
        steps.append(b)
    return pieces, steps
