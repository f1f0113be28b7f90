"""4-state robot of Example 6.1: safe set of two decoupled links with a product obstacle.

Oracle: the campaign's ``rest_plan``, a long-horizon MILP over the 4-D system (no set algebra):
a state is truly safe iff some input sequence keeps it in X and off the closed obstacle and ends
at rest. It is independent of the pre-set recursion and of the product construction.
"""

import numpy as np
import pytest

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.safety import product
from mpfc_drake.safety.campaign import rest_plan
from mpfc_drake.safety.config import load_problem
from mpfc_drake.safety.inevitable import exact_inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, simulate

ROBOT = DIAGRAMS_DIR / "safety" / "example_6_1.yaml"


def test_split_finds_the_two_links_and_their_bands():
    prob = load_problem(ROBOT)
    sp = product.split(prob)
    assert [s.tolist() for s in sp.states] == [[0, 1], [2, 3]]
    assert [u.tolist() for u in sp.inputs] == [[0], [1]]
    link1, link2 = product.subproblem(prob, sp, 0), product.subproblem(prob, sp, 1)
    assert link1.obstacle.PointInSet([0.72, 0.2]) and not link1.obstacle.PointInSet([0.69, 0.0])
    assert link2.obstacle.PointInSet([0.95, -0.2]) and not link2.obstacle.PointInSet([0.69, 0.0])
    both = product.embed(link1.obstacle, link2.obstacle, sp)
    assert both.PointInSet([0.72, 0.1, 0.8, -0.1]) and not both.PointInSet([0.72, 0.1, 0.6, 0.0])


def test_coupled_dynamics_are_not_split():
    prob = load_problem(ROBOT)
    coupled = prob.__class__(
        prob.A + 0.01 * np.eye(4, k=2),
        *[getattr(prob, k) for k in ("B", "x_lower", "x_upper")],
        prob.u_lower,
        prob.u_upper,
        prob.obstacle,
    )
    assert product.split(coupled) is None


@pytest.fixture(scope="module")
def robot():
    prob = load_problem(ROBOT)
    return prob, exact_inevitable_set(prob)


def _samples(prob, count, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        x = rng.uniform(prob.x_lower, prob.x_upper)
        if not prob.obstacle.PointInSet(x, 1e-9):
            out.append(x)
    return np.array(out)


@pytest.mark.slow
def test_every_sampled_state_called_safe_has_a_safe_plan_and_few_are_missed(robot):
    prob, exact = robot
    assert exact.stop_reason == "product"
    states = _samples(prob, 150)
    called = np.array([exact.is_safe(x) for x in states])
    truly = np.array([rest_plan(prob, x, steps=90) for x in states])
    assert not np.any(called & ~truly)  # no state called safe lacks a safe plan
    assert np.sum(truly & ~called) <= 0.05 * np.sum(truly)
    assert 0.2 < truly.mean() < 0.95


@pytest.mark.slow
def test_mpc_in_the_product_set_is_feasible_safe_and_reaches_the_goal(robot):
    prob, exact = robot
    x0 = np.array([0.6, 0.1, 0.6, 0.1])  # link 1 below its band, link 2 in front of its band
    goal = np.array([0.8, 0.0, 0.55, 0.0])  # link 1 above the band: it must pass while 2 waits
    assert exact.is_safe(x0) and exact.is_safe(goal)
    for horizon in range(1, 11):
        mpc = CollisionFreeMpc(
            prob, [prob.obstacle], horizon, keep_in=exact.safe, keep_in_last_only=True
        )
        run = simulate(mpc, x0, goal, 100)
        assert run.feasible.all() and run.collisions(prob.obstacle) == 0
        assert run.outside(prob.x_lower, prob.x_upper) == 0
        assert np.max(np.abs(run.x[-1] - goal)) < 1e-3


@pytest.mark.slow
def test_cli_writes_the_product_set_as_safe_sets(tmp_path):
    import argparse
    import json

    from mpfc_drake.safety.cli import add_safety_parser

    parser = argparse.ArgumentParser(prog="mpfc-drake")
    add_safety_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["safety", "inevitable", str(ROBOT), "--out", str(tmp_path)])
    assert args.func(args) == 0
    doc = json.loads((tmp_path / "inevitable.json").read_text())
    assert doc["stop_reason"] == "product" and doc["sets"] is None
    safe = [(np.asarray(s["A"]), np.asarray(s["b"])) for s in doc["safe_sets"]]
    assert all(a.shape[1] == 4 for a, _ in safe)

    def in_c(x):
        return any(np.all(a @ x <= b + 1e-9) for a, b in safe)

    # link 1 inside its band is safe while link 2 can keep out of its own, not when 2 cannot
    assert in_c([0.72, 0.0, 0.6, 0.0]) and not in_c([0.72, 0.0, 0.69, 0.2])
