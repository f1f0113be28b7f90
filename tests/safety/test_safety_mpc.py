"""Collision-free big-M MPC (6.15): obstacle only, thesis sets (6.9), exact safe set."""

import numpy as np
import pytest

from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety.inevitable import exact_inevitable_set, inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, MpcResult, big_m_rows, simulate

# the case: from (0.6 m, 0.2 m/s) toward a goal beyond the band x1 in [0.70, 0.74]
X0, FAR_GOAL, STEPS = [0.6, 0.2], [0.86, 0.0], 40


@pytest.fixture(scope="module")
def link1():
    prob = ex.link_problem(1, 0.2)
    return prob, exact_inevitable_set(prob), inevitable_set(prob)


def test_big_m_is_tight_and_valid(link1):
    prob, _, _ = link1
    g_mat, g, big_m = big_m_rows(prob.obstacle, prob.x_lower, prob.x_upper, eps=0.0)
    corners = np.array([[a, b] for a in (0.5, 1.0) for b in (-0.2, 0.2)])
    # relaxed rows hold on all of X and are active at some corner of X
    slack = g + big_m - corners @ g_mat.T
    assert np.all(slack >= -1e-12) and np.allclose(slack.min(axis=0), 0.0)


def test_collision_check_counts_faces():
    prob = ex.link_problem(1, 0.2)
    on_face = MpcResult(x=np.array([[0.70, 0.2], [0.69, 0.0]]), u=np.zeros((1, 1)), feasible=[1])
    assert on_face.collisions(prob.obstacle) == 1
    beyond = MpcResult(x=np.array([[1.0 + 1e-6, 0.0]]), u=np.zeros((0, 1)), feasible=[])
    assert beyond.outside(prob.x_lower, prob.x_upper) == 1


@pytest.mark.parametrize("which", ["obstacle", "thesis"])
def test_obstacle_only_and_thesis_union_collide(link1, which):
    prob, _, thesis = link1
    avoid = [prob.obstacle] + (thesis.sets if which == "thesis" else [])
    run = simulate(CollisionFreeMpc(prob, avoid, 3), X0, FAR_GOAL, STEPS)
    # measured: the MILP turns infeasible near the band and the fallback enters the obstacle
    assert not run.feasible.all() and run.collisions(prob.obstacle) > 0


@pytest.mark.parametrize("horizon", [1, 10])
def test_exact_safe_set_keeps_every_step_feasible_and_off_the_closed_obstacle(link1, horizon):
    prob, exact, _ = link1
    mpc = CollisionFreeMpc(prob, [], horizon, keep_in=exact.safe)
    run = simulate(mpc, X0, FAR_GOAL, STEPS)
    assert run.feasible.all() and run.collisions(prob.obstacle) == 0
    assert run.outside(prob.x_lower, prob.x_upper) == 0
    assert np.all(run.x[:, 0] < 0.70) and run.x[-1, 0] > 0.69  # waits in front of the band
    assert np.all(np.abs(run.u) <= 4.0 + 1e-9)


def test_default_weights_reach_a_goal_outside_the_set(link1):
    prob, exact, _ = link1
    for x0, goal in (([0.55, 0.0], [0.68, 0.0]), ([0.95, -0.1], [0.80, 0.0])):
        assert exact.is_safe(goal)
        run = simulate(CollisionFreeMpc(prob, [], 3, keep_in=exact.safe), x0, goal, 80)
        assert run.feasible.all() and np.max(np.abs(run.x[-1] - goal)) < 1e-3


# link 2 (gain 0.0016): cases the 50-step tail used to miss at short horizons (campaign seed 0)
LINK2_CASES = (([0.633, 0.016], [0.52, 0.0]), ([0.596, -0.153], [0.609, 0.0]))


def test_link2_reaches_its_goal_with_horizon_one(link_sets):
    prob, exact, _ = link_sets[2]
    x0, goal = LINK2_CASES[0]
    run = simulate(CollisionFreeMpc(prob, [], 1, keep_in=exact.safe), x0, goal, 100)
    assert run.feasible.all() and np.max(np.abs(run.x[-1] - goal)) < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("horizon", range(1, 11))
def test_goals_outside_the_set_are_reached_at_every_horizon(link_sets, horizon):
    cases = {1: (([0.55, 0.0], [0.68, 0.0]), ([0.95, -0.1], [0.80, 0.0])), 2: LINK2_CASES}
    for link, pairs in cases.items():
        prob, exact, _ = link_sets[link]
        mpc = CollisionFreeMpc(prob, [], horizon, keep_in=exact.safe)
        for x0, goal in pairs:
            assert exact.is_safe(goal)
            run = simulate(mpc, x0, goal, 100)
            assert run.feasible.all() and np.max(np.abs(run.x[-1] - goal)) < 1e-3
