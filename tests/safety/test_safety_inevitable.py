"""Inevitable-set recursion (6.8)-(6.11): hand-derived 1-D sets, sampling checks, Example 6.1."""

import itertools

import numpy as np
import pytest

from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety.inevitable import LinearSafetyProblem, inevitable_set


def _interval(p):
    v = pt.vertices(p)[:, 0]
    return float(v.min()), float(v.max())


def _problem_1d(a: float, lo: float, hi: float, s_lo: float, s_hi: float) -> LinearSafetyProblem:
    return LinearSafetyProblem(
        np.array([[a]]),
        np.array([[1.0]]),
        np.array([lo]),
        np.array([hi]),
        np.array([-1.0]),
        np.array([1.0]),
        pt.box([s_lo], [s_hi]),
    )


def test_1d_shift_recursion_stops_on_subset():
    # x+ = x + u, |u| <= 1, X = [-10, 10], S = [0, 7].
    # X^1 = {x : x + u in [0,7] for all |u|<=1} = [1, 6]; X^2 = {x : x + u in [1,6]} = [2, 5]
    # ⊆ X^1, so (6.10) stops with k = 1 (all later sets are nested in X^1).
    res = inevitable_set(_problem_1d(1.0, -10, 10, 0, 7))
    assert res.iterations == 1 and res.stop_reason == "subset"
    assert np.allclose(_interval(res.sets[0]), (1, 6))


def test_1d_flip_recursion_by_hand_until_empty():
    # x+ = -x + u, |u| <= 1, X = [-10, 10], S = [0, 7].
    # X^1 = {-x in [0+1, 7-1]} = [-6, -1]; X^2 = {-x in [-6+1, -1-1]} = [2, 5] (not ⊆ X^1);
    # X^3 = {-x in [2+1, 5-1]} = [-4, -3] (not ⊆ X^2); X^4 = {-x in [-3, -4]} = empty -> k = 3.
    # Union = [-6,-1] ∪ [2,5] (X^3 ⊆ X^1); convex hull = [-6, 5].
    res = inevitable_set(_problem_1d(-1.0, -10, 10, 0, 7))
    assert res.iterations == 3 and res.stop_reason == "empty"
    for got, want in zip(map(_interval, res.sets), [(-6, -1), (2, 5), (-4, -3)], strict=True):
        assert np.allclose(got, want)
    assert np.allclose(_interval(res.hull), (-6, 5))
    assert res.contains([3.0]) and not res.contains([0.0]) and not res.contains([-0.5])


def test_1d_contraction_recursion_stops_on_subset():
    # x+ = 0.5 x + u, |u| <= 1, X = [-10, 10], S = [-3, 3].
    # X^1 = {0.5 x in [-3+1, 3-1]} = [-4, 4]; X^2 = {0.5 x in [-3, 3]} = [-6, 6];
    # X^3 = {0.5 x in [-5, 5]} ∩ X = [-10, 10]; X^4 = {0.5 x in [-9, 9]} ∩ X = X ⊆ X^3 -> k = 3.
    res = inevitable_set(_problem_1d(0.5, -10, 10, -3, 3))
    assert res.iterations == 3 and res.stop_reason == "subset"
    for got, want in zip(map(_interval, res.sets), [(-4, 4), (-6, 6), (-10, 10)], strict=True):
        assert np.allclose(got, want)


def _sample(p, rng, count):
    """Random convex combinations of the vertices of ``p``, half of them pushed off by noise of
    2 % of the bounding box (so points near the boundary on both sides are tested)."""
    v = pt.vertices(p)
    pts = rng.dirichlet(np.ones(len(v)) * 0.3, size=count) @ v
    pts[count // 2 :] += (
        rng.normal(size=(count - count // 2, v.shape[1])) * 0.02 * np.ptp(v, axis=0)
    )
    return pts


def _inside(poly, pts, tol=1e-9):
    return np.all(pts @ poly.A().T <= poly.b() + tol, axis=-1)


def _always_in_s(problem, x, seqs):
    """All trajectories of x under each input sequence stay in X before step k and end in S."""
    ok = np.ones(len(seqs), bool)
    state = np.repeat(np.asarray(x, float)[None, :], len(seqs), axis=0)
    for j in range(seqs.shape[1]):
        ok &= _inside(problem.state_set, state)
        state = state @ problem.A.T + seqs[:, j, :] @ problem.B.T  # (6.1)
    return ok & _inside(problem.obstacle, state)


@pytest.mark.parametrize("v_max", [0.2, 0.4])
def test_link1_sets_exact_under_extreme_and_random_inputs(v_max):
    """x ∈ X^k  ⇔  every admissible-box input sequence of length k keeps x in X and ends in S.

    The trajectory is affine in the input sequence and X, S are convex, so the 2^k vertex
    sequences decide the 'for all u' exactly; random sequences must agree on points inside.
    """
    prob = ex.link_problem(1, v_max)
    res = inevitable_set(prob)
    rng = np.random.default_rng(0)
    for k in (1, 2, 5, res.iterations):
        xk = res.sets[k - 1]
        extreme = np.array(list(itertools.product([-4.0, 4.0], repeat=k)))[:, :, None]
        rand = rng.uniform(-4, 4, size=(64, k, 1))
        pts = _sample(xk, rng, 300)
        inside = _inside(xk, pts)
        assert 10 < inside.sum() < len(pts) - 10  # both cases are exercised
        for x, x_in in zip(pts, inside, strict=True):
            assert _always_in_s(prob, x, extreme).all() == x_in
            if x_in:
                assert _always_in_s(prob, x, rand).all()


def test_example_6_1_numbers():
    r02 = inevitable_set(ex.link_problem(1, 0.2))
    r04 = inevitable_set(ex.link_problem(1, 0.4))
    assert r02.iterations == 8 and r02.stop_reason == "empty"  # Fig. 6.5: 8 steps
    assert pt.volume(r04.hull) > 2 * pt.volume(r02.hull)  # Fig. 6.6: faster -> larger set
    assert pt.contains(r04.hull, pt.intersection(r02.hull, ex.link_problem(1, 0.2).state_set))
    full = inevitable_set(ex.full_problem(0.2))
    assert full.iterations == min(r02.iterations, inevitable_set(ex.link_problem(2)).iterations)
