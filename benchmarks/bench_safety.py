"""Safety (Ch. 6): set computation time and the MILP's time per closed-loop step.

Prints, per problem, the median wall time of the exact inevitable set (maximal controlled-
invariant complement) and of the thesis recursion (6.9), then the median and p99 time of one
MILP solve (scipy/HiGHS) per closed-loop step for several horizons, from a fixed start toward a
goal beyond the obstacle (the MPC waits in front of it, so binaries stay active). The robot's
MPC tracks a reference route (``plan.reference``, its time and arrival step are printed too); the
"detour" case needs link 2 to leave its band while link 1 crosses (its relaxed route cuts through
S, so the time-optimal exact route is planned).

    python benchmarks/bench_safety.py [--reps 3] [--steps 100] [--horizons 1 5 10]
                                      [--cases "link 1" "link 2" "4-state robot" ...]
                                      [--route-steps 100]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety import plan
from mpfc_drake.safety.cli import _exact_constraints
from mpfc_drake.safety.config import load_problem
from mpfc_drake.safety.inevitable import exact_inevitable_set, inevitable_set
from mpfc_drake.safety.mpc import CollisionFreeMpc, targets

ROBOT = DIAGRAMS_DIR / "safety" / "example_6_1.yaml"
CASES = {
    "link 1": (1, [0.6, 0.2], [0.86, 0.0]),
    "link 2": (2, [0.55, 0.1], [0.69, 0.0]),
    # 4-state robot: link 1 crosses its band while link 2 waits in front of its own
    "4-state robot": (0, [0.6, 0.1, 0.6, 0.1], [0.8, 0.0, 0.55, 0.0]),
    # link 2 leaves its band, link 1 crosses downward, link 2 returns (a seed-0 campaign start)
    "4-state robot detour": (0, [0.843, 0.06, 0.844, -0.044], [0.568, 0.0, 0.763, 0.0]),
}


def _timed(fn, reps: int):
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--route-steps", type=int, default=100, help="reference length (a run's)")
    ap.add_argument("--horizons", type=int, nargs="+", default=[1, 5, 10])
    ap.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    args = ap.parse_args()
    sets = {}  # the exact set per problem (both robot cases share one)
    for name in args.cases:
        link, x0, goal = CASES[name]
        prob = ex.link_problem(link) if link else load_problem(ROBOT)
        if link not in sets:
            t_exact, exact = _timed(lambda p=prob: exact_inevitable_set(p), args.reps)
            t_thesis, _ = _timed(lambda p=prob: inevitable_set(p), args.reps)
            sets[link] = exact
            print(
                f"{name}: exact set {t_exact:.2f} s ({exact.iterations} iterations, "
                f"{len(exact.safe)} safe pieces), "
                f"thesis (6.9) {t_thesis:.2f} s"
            )
        else:
            print(f"{name}: (same sets)")
        exact = sets[link]
        x0, goal = np.asarray(x0, float), np.asarray(goal, float)
        ref = None
        if plan.needs_reference(prob):
            t_ref, ref = _timed(
                lambda p=prob, a=x0, g=goal: plan.reference(p, a, g, args.route_steps), args.reps
            )
            away = np.max(np.abs(ref - goal), axis=1) > 1e-6
            arrival = int(np.flatnonzero(away).max()) + 1 if away.any() else 0
            print(
                f"  reference route ({args.route_steps} steps): {t_ref:.2f} s, "
                f"at the goal from step {arrival}"
            )
        for hz in args.horizons:
            avoid, keep_in, last_only = _exact_constraints(prob, exact)
            mpc = CollisionFreeMpc(prob, avoid, hz, keep_in=keep_in, keep_in_last_only=last_only)
            x = x0
            times = []
            for k in range(args.steps):
                target = goal if ref is None else targets(ref, goal, k, hz + mpc.tail)
                t0 = time.perf_counter()
                sol = mpc.solve(x, target)
                times.append(time.perf_counter() - t0)
                u = sol[0][0] if sol is not None else np.zeros(prob.B.shape[1])
                x = prob.A @ x + prob.B @ u  # (6.1)
            ms = 1e3 * np.asarray(times)
            print(
                f"  N={hz:2d}: MILP per step median {np.median(ms):.1f} ms, "
                f"p99 {np.percentile(ms, 99):.1f} ms ({args.steps} steps, "
                f"final error {np.max(np.abs(x - goal)):.1e})"
            )


if __name__ == "__main__":
    main()
