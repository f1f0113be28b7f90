"""Collision-free big-M MPC (6.15): obstacle only vs. obstacle + inevitable-set hull."""

import numpy as np
import pytest

from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety.inevitable import inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, big_m_rows, simulate

X0, GOAL, WEIGHTS, HORIZON, STEPS = [0.55, 0.2], [0.69, 0.0], [1.0, 0.01], 12, 45


@pytest.fixture(scope="module")
def link1():
    prob = ex.link_problem(1, 0.2)
    return prob, inevitable_set(prob).hull


def test_big_m_is_tight_and_valid(link1):
    prob, _ = link1
    g_mat, g, big_m = big_m_rows(prob.obstacle, prob.x_lower, prob.x_upper, eps=0.0)
    corners = np.array([[a, b] for a in (0.5, 1.0) for b in (-0.2, 0.2)])
    # relaxed rows hold on all of X and are active at some corner of X
    slack = g + big_m - corners @ g_mat.T
    assert np.all(slack >= -1e-12) and np.allclose(slack.min(axis=0), 0.0)


def test_short_horizon_obstacle_only_fails(link1):
    # braking from 0.2 m/s at 4 * 0.0031 m/s per step needs 17 steps > horizon 12
    prob, _ = link1
    run = simulate(CollisionFreeMpc(prob, [prob.obstacle], HORIZON, WEIGHTS), X0, GOAL, STEPS)
    # measured: the MILP becomes infeasible (step 8) and the fallback ends inside the obstacle
    assert not run.feasible.all() and run.collided(prob.obstacle)


def test_short_horizon_with_inevitable_set_is_safe(link1):
    prob, hull = link1
    run = simulate(CollisionFreeMpc(prob, [prob.obstacle, hull], HORIZON, WEIGHTS), X0, GOAL, STEPS)
    assert run.feasible.all() and not run.collided(prob.obstacle)
    assert np.all(run.x[:, 0] < 0.70)  # never even touches the obstacle
    assert abs(run.x[-1, 1]) < 1e-6 and run.x[-1, 0] > 0.68  # comes to rest in front of it
    assert run.x.shape == (STEPS + 1, 2) and run.u.shape == (STEPS, 1)
    assert np.all(np.abs(run.u) <= 4.0 + 1e-9)
