"""Long-horizon safe plans: the "reachable" oracle and the robot's reference route (plan.py)."""

import numpy as np
import pytest

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety import plan
from mpfc_drake.safety.campaign import reachable
from mpfc_drake.safety.config import load_problem
from mpfc_drake.safety.inevitable import exact_inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, simulate, targets

ROBOT = DIAGRAMS_DIR / "safety" / "example_6_1.yaml"
# link 2 at 0.844 m (in its band) and link 1 above its band, to go below it: link 2 must leave
# its band first, link 1 cross, link 2 return to 0.763 m (run 2 of the 200-run campaign, seed 0)
DETOUR = (np.array([0.843, 0.06, 0.844, -0.044]), np.array([0.568, 0.0, 0.763, 0.0]))


def in_band(x):
    """Samples in the closed extended obstacle of the robot (x1 in [0.70, 0.74], x3 >= 0.70)."""
    return (x[:, 0] >= 0.70 - 1e-9) & (x[:, 0] <= 0.74 + 1e-9) & (x[:, 2] >= 0.70 - 1e-9)


def test_reachable_oracle_on_link1():
    prob = ex.link_problem(1)
    x0 = np.array([0.6, 0.0])
    assert reachable(prob, x0, np.array([0.65, 0.0]), 100)
    assert not reachable(prob, x0, np.array([0.86, 0.0]), 100)  # across the band
    assert not reachable(prob, x0, np.array([0.69, 0.0]), 2)  # too far for 2 steps


def test_only_the_product_obstacle_needs_a_reference():
    assert plan.needs_reference(load_problem(ROBOT))
    assert not plan.needs_reference(ex.link_problem(1))
    assert not plan.needs_reference(ex.link_problem(2))


def test_targets_follow_the_reference_then_the_goal():
    ref = np.arange(10.0)[:, None] * np.ones((1, 2))
    out = targets(ref, np.array([-1.0, -1.0]), t=7, count=4)
    assert out[:, 0].tolist() == [8.0, 9.0, -1.0, -1.0]


def test_robot_reference_detours_around_the_obstacle():
    prob = load_problem(ROBOT)
    x0, goal = DETOUR
    ref = plan.reference(prob, x0, goal, 100)
    assert ref is not None and ref.shape == (101, 4)
    assert np.max(np.abs(ref[-1] - goal)) < 1e-6
    assert np.all((ref >= prob.x_lower - 1e-9) & (ref <= prob.x_upper + 1e-9))
    assert not np.any(in_band(ref[plan.REFERENCE_EVERY :: plan.REFERENCE_EVERY]))
    assert ref[:, 2].min() < 0.70  # link 2 leaves its band


@pytest.fixture(scope="module")
def robot_safe_set():
    prob = load_problem(ROBOT)
    return prob, exact_inevitable_set(prob).safe


@pytest.mark.slow
@pytest.mark.parametrize("guided", [True, False])
def test_robot_mpc_reaches_the_goal_along_the_reference_and_deadlocks_without(
    robot_safe_set, guided
):
    prob, safe = robot_safe_set
    x0, goal = DETOUR
    mpc = CollisionFreeMpc(prob, [prob.obstacle], 6, keep_in=safe, keep_in_last_only=True)
    ref = plan.reference(prob, x0, goal, 100) if guided else None
    run = simulate(mpc, x0, goal, 100, reference=ref)
    assert run.feasible.all() and not np.any(in_band(run.x))
    assert run.outside(prob.x_lower, prob.x_upper) == 0
    error = np.max(np.abs(run.x[-1] - goal))
    assert error < 1e-3 if guided else error > 0.05  # without it: waits in front of the band
