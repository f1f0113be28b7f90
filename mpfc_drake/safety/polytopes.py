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


def is_empty(p: HPolyhedron) -> bool:
    """True iff ``p`` has no point (LP)."""
    return p.IsEmpty()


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
