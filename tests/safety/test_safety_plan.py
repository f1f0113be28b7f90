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


# campaign runs 173 (horizon 1) and 160 (horizon 9) of the robot's 200-run campaign (seed 0),
# to 6 digits: their relaxed routes cut through S between two checkpoints
RUN_173 = (np.array([0.592101, 0.1544, 0.94847, 0.107424]), np.array([0.942966, 0, 0.525895, 0]))
RUN_160 = (np.array([0.651907, 0.165862, 0.59436, 0.157974]), np.array([0.576744, 0, 0.991851, 0]))


def _relaxed(prob, x0, goal):
    every = plan.REFERENCE_EVERY
    return plan.safe_plan(prob, x0, 100, "goal", goal, plan.REFERENCE_TIME_LIMIT_S, every, 1.0)


@pytest.mark.parametrize("run", [RUN_173, RUN_160])
def test_a_relaxed_route_through_s_is_replaced_by_the_time_optimal_exact_route(run):
    prob = load_problem(ROBOT)
    x0, goal = run
    relaxed = _relaxed(prob, x0, goal)
    assert relaxed.feasible and np.any(in_band(relaxed.x))
    assert not plan.exactly_safe(prob, relaxed.x)
    ref = plan.reference(prob, x0, goal, 100)
    assert ref.shape == (101, 4) and plan.exactly_safe(prob, ref) and not np.any(in_band(ref))
    at_goal = np.max(np.abs(ref - goal), axis=1) <= 1e-6
    arrival = int(np.flatnonzero(~at_goal).max()) + 1  # at the goal from here on
    assert at_goal[arrival:].all() and arrival < 100
    assert not reachable(prob, x0, goal, arrival - 1)  # the oracle: no earlier arrival exists


def test_an_exactly_safe_relaxed_route_is_kept():
    prob = load_problem(ROBOT)  # link 1 crosses its band while link 2 waits (the benchmark's)
    x0, goal = np.array([0.6, 0.1, 0.6, 0.1]), np.array([0.8, 0.0, 0.55, 0.0])
    relaxed = _relaxed(prob, x0, goal)
    assert plan.exactly_safe(prob, relaxed.x)
    assert np.array_equal(plan.reference(prob, x0, goal, 100), relaxed.x)


def test_exactly_safe_sees_a_state_on_the_face_and_outside_x():
    prob = ex.link_problem(1)
    assert plan.exactly_safe(prob, np.array([[0.6, 0.0], [0.65, 0.0]]))
    assert not plan.exactly_safe(prob, np.array([[0.6, 0.0], [0.70, 0.0]]))  # on the face
    assert not plan.exactly_safe(prob, np.array([[0.6, 0.0], [0.6, 0.21]]))  # outside X


def test_earliest_arrival_is_the_oracles_fewest_steps():
    prob = ex.link_problem(1)
    x0, goal = np.array([0.55, 0.0]), np.array([0.68, 0.0])
    k_star, route = plan.earliest_arrival(prob, x0, goal, 100)
    assert reachable(prob, x0, goal, k_star) and not reachable(prob, x0, goal, k_star - 1)
    assert np.allclose(route.x[-1], goal) and route.x.shape == (k_star + 1, 2)
    assert plan.earliest_arrival(prob, x0, np.array([0.86, 0.0]), 100) is None  # across the band


def test_simulate_replans_when_the_state_falls_off_its_route_and_only_then():
    prob = ex.link_problem(1)
    x0, goal = np.array([0.55, 0.0]), np.array([0.68, 0.0])
    mpc = CollisionFreeMpc(prob, [prob.obstacle], 2)
    calls = []

    def replan(x):
        calls.append(x.copy())
        return plan.time_optimal_route(prob, x, goal, 60)

    exact = plan.time_optimal_route(prob, x0, goal, 60)  # a route the MPC can follow
    plain = simulate(mpc, x0, goal, 60, reference=exact)
    guarded = simulate(mpc, x0, goal, 60, reference=exact, replan=replan)
    assert not calls and guarded.replans == 0 and np.array_equal(plain.x, guarded.x)
    jump = np.vstack([x0, np.tile(goal, (60, 1))])  # at the goal after one step: cannot follow
    run = simulate(mpc, x0, goal, 60, reference=jump, replan=replan)
    assert run.replans == len(calls) == 1 and np.array_equal(calls[0], run.x[1])
    assert np.max(np.abs(run.x[-1] - goal)) < 1e-9 and run.collisions(prob.obstacle) == 0


@pytest.mark.slow
@pytest.mark.parametrize(("run", "horizon"), [(RUN_173, 1), (RUN_160, 9)])
def test_robot_mpc_reaches_the_goal_of_the_former_misses(robot_safe_set, run, horizon):
    # before: 9.0e-3 m behind the route after 100 steps (run 173), stuck at x1 = 0.7408 (run 160)
    prob, safe = robot_safe_set
    x0, goal = run
    mpc = CollisionFreeMpc(prob, [prob.obstacle], horizon, keep_in=safe, keep_in_last_only=True)
    res = plan.guided_simulate(prob, mpc, x0, goal, 100)
    assert res.feasible.all() and not np.any(in_band(res.x))
    assert res.outside(prob.x_lower, prob.x_upper) == 0
    assert np.max(np.abs(res.x[-1] - goal)) < 1e-3


def test_a_timed_out_relaxed_route_falls_back_to_the_exact_route_not_the_closest(monkeypatch):
    # under load the relaxed plan's 5 s can pass without a plan (campaign run 94 then took the
    # closest route, which does not end at the goal, and missed it by 0.06 m)
    prob = ex.link_problem(1)
    x0, goal = np.array([0.55, 0.0]), np.array([0.68, 0.0])
    real = plan.safe_plan

    def timed_out(problem, x, steps, end="free", g=None, limit=30.0, every=1, weight=None):
        if every == plan.REFERENCE_EVERY:
            return plan.Plan(False)
        return real(problem, x, steps, end, g, limit, every, weight)

    monkeypatch.setattr(plan, "safe_plan", timed_out)
    ref = plan.reference(prob, x0, goal, 100)
    k_star, _ = plan.earliest_arrival(prob, x0, goal, 100)
    assert plan.exactly_safe(prob, ref) and np.allclose(ref[k_star:], goal)
    assert not np.allclose(ref[k_star - 1], goal)
