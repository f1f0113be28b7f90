"""Small polytope toolkit on Drake's ``HPolyhedron`` / ``VPolytope`` (thesis Ch. 6).

Everything here is exact polyhedral algebra: Pontryagin difference (6.12), preimage under a
linear map (6.11), intersection, emptiness / containment (LPs inside Drake) and convex hull
(Qhull inside Drake). Units are those of the state the sets live in.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.geometry.optimization import HPolyhedron, VPolytope

#: Numerical tolerance for containment / redundancy tests.
TOL = 1e-9


def box(lower: Sequence[float], upper: Sequence[float]) -> HPolyhedron:
    """Axis-aligned box ``lower <= x <= upper``."""
    return HPolyhedron.MakeBox(np.asarray(lower, float), np.asarray(upper, float))


def reduce(p: HPolyhedron) -> HPolyhedron:
    """Drop redundant rows (keeps empty sets as they are)."""
    return p if p.IsEmpty() else p.ReduceInequalities(tol=TOL)


def intersection(p: HPolyhedron, q: HPolyhedron) -> HPolyhedron:
    """``p ∩ q`` with redundant rows removed."""
    return reduce(p.Intersection(q))


def preimage(p: HPolyhedron, a: np.ndarray) -> HPolyhedron:
    """``{x : a x ∈ p}`` for ``p = {y : H y <= h}``, i.e. ``{x : H a x <= h}`` (rows normalised)."""
    h_mat, h = p.A() @ np.asarray(a, float), p.b()
    scale = np.linalg.norm(h_mat, axis=1)
    keep = scale > 1e-12
    if np.any(~keep & (h < -TOL)):  # a row 0 x <= h < 0: the preimage is empty
        return HPolyhedron(
            np.vstack([np.eye(h_mat.shape[1])[:1], -np.eye(h_mat.shape[1])[:1]]),
            np.array([-1.0, -1.0]),
        )
    # normalised rows: Drake's 1-D vertex enumeration assumes unit-norm rows
    return HPolyhedron(h_mat[keep] / scale[keep, None], h[keep] / scale[keep])


def support(q: VPolytope | HPolyhedron, directions: np.ndarray) -> np.ndarray:
    """Support function ``max_{v ∈ q} d^T v`` for each row ``d`` of ``directions``."""
    if isinstance(q, HPolyhedron):
        q = VPolytope(q)
    return np.max(np.asarray(directions, float) @ q.vertices(), axis=1)


def pontryagin_difference(p: HPolyhedron, q: VPolytope | HPolyhedron) -> HPolyhedron:
    """``p ~ q = {x : x + w ∈ p ∀ w ∈ q}`` for bounded ``q``.  # (6.12)

    For ``p = {H x <= h}`` the result is ``{H x <= h_i - max_{w ∈ q} H_i w}``; the maximum is
    attained at a vertex of ``q``, so a ``VPolytope`` (e.g. ``B U`` as the image of the input box's
    vertices, possibly lower-dimensional) is handled exactly without an LP.
    """
    return HPolyhedron(p.A(), p.b() - support(q, p.A()))  # (6.12)


def linear_image_of_box(b: np.ndarray, lower: Sequence[float], upper: Sequence[float]) -> VPolytope:
    """``B U`` for the box ``U = [lower, upper]`` as a ``VPolytope`` (images of the box corners)."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array(np.meshgrid(*np.stack([lo, hi], axis=1), indexing="ij")).reshape(lo.size, -1)
    return VPolytope(np.asarray(b, float) @ corners)


def contains(outer: HPolyhedron, inner: HPolyhedron) -> bool:
    """True iff ``inner ⊆ outer`` (empty ``inner`` is contained in everything)."""
    return inner.IsEmpty() or inner.ContainedIn(outer, tol=1e-7)


def vertices(p: HPolyhedron) -> np.ndarray:
    """Vertices of a bounded, non-empty ``p`` as an ``(n_vertices, n)`` array."""
    return VPolytope(p).vertices().T


def convex_hull(sets: Sequence[HPolyhedron]) -> HPolyhedron:
    """H-representation of ``conv(∪ sets)`` from the vertices of the union (via Qhull)."""
    pts = [vertices(p) for p in sets if not p.IsEmpty()]
    if not pts:
        raise ValueError("convex hull of empty sets")
    return reduce(HPolyhedron(VPolytope(np.vstack(pts).T)))


def volume(p: HPolyhedron) -> float:
    """Lebesgue measure of ``p`` (area in 2-D); 0 for empty or flat sets."""
    if p.IsEmpty():
        return 0.0
    try:
        return float(VPolytope(p).CalcVolume())
    except RuntimeError:  # lower-dimensional: Qhull cannot build a full-dimensional hull
        return 0.0


def polygon(p: HPolyhedron) -> np.ndarray:
    """Counter-clockwise ordered vertices of a bounded 2-D set (for plotting)."""
    v = vertices(p)
    c = v.mean(axis=0)
    return v[np.argsort(np.arctan2(v[:, 1] - c[1], v[:, 0] - c[0]))]


#: Smallest Chebyshev radius [state units] for a piece to count as full-dimensional.
INTERIOR_TOL = 1e-7


def normalized(p: HPolyhedron) -> HPolyhedron:
    """``p`` with unit-norm rows (zero rows with ``b >= 0`` dropped; they are always true)."""
    a, b = p.A(), p.b()
    scale = np.linalg.norm(a, axis=1)
    keep = scale > 1e-12
    if np.any(~keep & (b < -TOL)):
        return empty_set(p.ambient_dimension())
    return HPolyhedron(a[keep] / scale[keep, None], b[keep] / scale[keep])


def empty_set(n: int) -> HPolyhedron:
    """An empty polyhedron of dimension ``n`` (``x_0 <= -1`` and ``-x_0 <= -1``)."""
    e = np.eye(n)[:1]
    return HPolyhedron(np.vstack([e, -e]), np.array([-1.0, -1.0]))


def has_interior(p: HPolyhedron, tol: float = INTERIOR_TOL) -> bool:
    """True iff ``p`` contains a ball of radius ``tol`` (an LP); flat sets give False."""
    q = normalized(p)
    if q.IsEmpty():
        return False
    shrunk = HPolyhedron(q.A(), q.b() - tol)
    return not shrunk.IsEmpty()


def eliminate(p: HPolyhedron, k: int) -> HPolyhedron:
    """Fourier-Motzkin elimination of coordinate ``k``: ``{x_{-k} : ∃ x_k, (x) ∈ p}``."""
    a, b = p.A(), p.b()
    c = a[:, k]
    rest = np.delete(a, k, axis=1)
    zero, pos, neg = np.abs(c) <= 1e-12, c > 1e-12, c < -1e-12
    rows, rhs = [rest[zero]], [b[zero]]
    ip, ineg = np.flatnonzero(pos), np.flatnonzero(neg)
    if ip.size and ineg.size:
        # c_i x_k <= b_i - r_i y (c_i > 0) and c_j x_k <= b_j - r_j y (c_j < 0) combine to
        # (r_i / c_i - r_j / c_j) y <= b_i / c_i - b_j / c_j
        pi, nj = np.repeat(ip, ineg.size), np.tile(ineg, ip.size)
        rows.append(rest[pi] / c[pi, None] - rest[nj] / c[nj, None])
        rhs.append(b[pi] / c[pi] - b[nj] / c[nj])
    a_new, b_new = np.vstack(rows), np.concatenate(rhs)
    if a_new.shape[0] == 0:  # no constraint left: the whole space (kept as a trivial row)
        a_new, b_new = np.zeros((1, rest.shape[1])), np.ones(1)
    out = normalized(HPolyhedron(a_new, b_new))
    return out if out.IsEmpty() else out.ReduceInequalities(tol=TOL)


def project_out_last(p: HPolyhedron, count: int) -> HPolyhedron:
    """Projection of ``p ⊂ R^{n+count}`` onto its first ``n`` coordinates (Fourier-Motzkin)."""
    q = reduce(normalized(p))
    for _ in range(count):
        if q.IsEmpty():
            return empty_set(q.ambient_dimension() - 1)
        q = eliminate(q, q.ambient_dimension() - 1)
    return q


def pre_set(
    target: HPolyhedron,
    a: np.ndarray,
    b: np.ndarray,
    u_lower: Sequence[float],
    u_upper: Sequence[float],
) -> HPolyhedron:
    """Controllable predecessor ``{x : ∃ u ∈ U, A x + B u ∈ target}`` of a bounded ``target``.

    For invertible ``A`` it is ``A^{-1} (target ⊕ (-B U))``: the Minkowski sum is the hull of the
    sums of vertices (Qhull), exact. Otherwise the lifted ``(x, u)`` polytope is projected onto
    ``x`` by Fourier-Motzkin elimination of ``u``.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if target.IsEmpty():
        return empty_set(a.shape[1])
    if np.linalg.cond(a) < 1e8 and has_interior(target):
        try:
            v = vertices(target)
            bu = linear_image_of_box(b, u_lower, u_upper).vertices().T  # (2^m, n)
            summed = (v[:, None, :] - bu[None, :, :]).reshape(-1, a.shape[0])
            return normalized(preimage(HPolyhedron(VPolytope(summed.T)), a))
        except RuntimeError:  # Qhull failed on a degenerate vertex set: use Fourier-Motzkin
            pass
    h_mat, h = target.A(), target.b()
    m = b.shape[1]
    lifted = HPolyhedron(
        np.vstack(
            [
                np.hstack([h_mat @ a, h_mat @ b]),
                np.hstack([np.zeros((m, a.shape[1])), np.eye(m)]),
                np.hstack([np.zeros((m, a.shape[1])), -np.eye(m)]),
            ]
        ),
        np.concatenate([h, np.asarray(u_upper, float), -np.asarray(u_lower, float)]),
    )
    return project_out_last(lifted, m)


def reduce_bounded(p: HPolyhedron) -> HPolyhedron:
    """Minimal H-representation of a bounded ``p`` via its vertices (Qhull); LPs as fallback."""
    if not has_interior(p):
        return reduce(p)
    try:
        return normalized(HPolyhedron(VPolytope(p)))
    except RuntimeError:
        return reduce(p)


def difference(p: HPolyhedron, qs: Sequence[HPolyhedron]) -> list[HPolyhedron]:
    """Closed full-dimensional pieces whose union is the closure of ``p \\ ∪ qs``.

    ``p \\ q = ∪_r p ∩ {q_r(x) >= 0} ∩ {q_j(x) <= 0, j < r}`` over the rows ``r`` of ``q``
    (pieces with disjoint interiors); pieces without interior are dropped.
    """
    pieces = [p] if has_interior(p) else []
    for q in qs:
        qn = normalized(q)
        nxt = []
        for piece in pieces:
            if not piece.IntersectsWith(qn):
                nxt.append(piece)
                continue
            rest = piece
            for row, rhs in zip(qn.A(), qn.b(), strict=True):
                cut = rest.Intersection(HPolyhedron(-row[None, :], np.array([-rhs])))
                if has_interior(cut):
                    nxt.append(reduce_bounded(cut))
                rest = rest.Intersection(HPolyhedron(row[None, :], np.array([rhs])))
                if not has_interior(rest):
                    break
        pieces = nxt
    return pieces


def covered(p: HPolyhedron, qs: Sequence[HPolyhedron]) -> bool:
    """True iff ``p ⊆ ∪ qs`` up to sets without interior."""
    return not difference(p, qs)


def prune(pieces: Sequence[HPolyhedron]) -> list[HPolyhedron]:
    """Drop pieces without interior and pieces contained in another piece."""
    keep = [q for q in pieces if has_interior(q)]
    out: list[HPolyhedron] = []
    for i, q in enumerate(keep):
        inside_other = any(
            (j < i or not contains(q, r)) and contains(r, q)
            for j, r in enumerate(keep)
            if j != i
        )
        if not inside_other:
            out.append(q)
    return out
