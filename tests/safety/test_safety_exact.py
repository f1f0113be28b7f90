"""Exact inevitable set against an independent braking oracle on a grid (both links of Ex. 6.1).

Oracle: for a double integrator with a box input, a state is safe iff full braking (the
largest admissible deceleration until rest, then u = 0) keeps every sample in X and off the
closed obstacle: braking minimises the distance travelled in the direction of motion and never
reverses, and a state at rest outside the obstacle stays there. The oracle uses neither the
pre-set recursion nor the polytope code.
"""

import numpy as np
import pytest

from mpfc_drake.safety import polytopes as pt


def braking_safe(prob, x, max_steps: int = 400) -> bool:
    """Full braking of link (x1, x2) from ``x`` stays in X and off the closed obstacle."""
    lo, hi = prob.x_lower, prob.x_upper
    h, g = prob.obstacle.A(), prob.obstacle.b()
    x = np.asarray(x, float)
    gain = prob.B[1, 0]
    for _ in range(max_steps):
        if np.any(x < lo - 1e-12) or np.any(x > hi + 1e-12) or np.all(h @ x <= g + 1e-12):
            return False
        if x[1] == 0.0:
            return True
        u = np.clip(-x[1] / gain, prob.u_lower[0], prob.u_upper[0])  # brake, exactly to rest
        x = prob.A @ x + prob.B[:, 0] * u  # (6.1)
    raise AssertionError("braking did not stop")


def _grid(prob, n=41):
    g1 = np.linspace(prob.x_lower[0], prob.x_upper[0], n)
    g2 = np.linspace(prob.x_lower[1], prob.x_upper[1], n)
    return np.array([[a, b] for a in g1 for b in g2])


@pytest.mark.parametrize("link", [1, 2])
def test_every_state_called_safe_brakes_safely_and_few_safe_states_are_missed(link_sets, link):
    prob, exact, _ = link_sets[link]
    assert exact.stop_reason == "invariant"
    grid = _grid(prob)
    called_safe = np.array([exact.is_safe(x) for x in grid])
    truly_safe = np.array([braking_safe(prob, x) for x in grid])
    assert not np.any(called_safe & ~truly_safe)  # no unsafe state is called safe
    missed = np.sum(truly_safe & ~called_safe) / np.sum(truly_safe)
    assert missed <= 0.05
    assert 0.2 < truly_safe.mean() < 0.95  # both kinds of states on the grid


@pytest.mark.parametrize("link", [1, 2])
def test_sets_and_safe_pieces_partition_x(link_sets, link):
    prob, exact, _ = link_sets[link]
    area = sum(pt.volume(p) for p in exact.safe) + sum(pt.volume(p) for p in exact.sets)
    assert np.isclose(area, pt.volume(prob.state_set), rtol=1e-6)
    assert len(exact.safe) == (2 if link == 1 else 1)  # link 2's band reaches the bound 1.0


def test_thesis_recursion_misses_inevitable_states(link_sets):
    prob, exact, thesis = link_sets[1]
    grid = _grid(prob)
    doomed = [x for x in grid if not braking_safe(prob, x) and not prob.obstacle.PointInSet(x)]
    reported = [thesis.contains(x) for x in doomed]
    assert np.mean(reported) < 0.5  # (6.9) calls most doomed states safe (measured in docs)
    assert all(exact.contains(x) for x in doomed)
    assert not thesis.contains([0.69, 0.2]) and exact.contains([0.69, 0.2])
