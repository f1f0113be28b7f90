"""The seven-joint QP paths when commands act late, in one process: the LCM loop's failure mode.

Over LCM the command answering the status of t_k acts from t_{k+1}; when the controller misses
its deadline the station holds the previous command one more period. In process the first is
mpfc_drake.deploy.agreement's loop (one period of transport delay, the predictor in front of
the NMPC); here every ``--every``-th command is also replaced by the one before it (a missed
deadline), and each solver route runs the same loop:

    python benchmarks/bench_late_commands.py --scenario lwr7_table_binormal --duration 1 \
        --every 0 3 10

Per route (``condensed``: the solver the scenario builds, DAQP on the condensed QP;
``riccati``: the same block with its solver on the Riccati path, ``RtiSolver(ocp,
sparse=True)``, the active set with its bounded fallback) and ``--every`` it prints how the
samples were solved
(solver.stats: warm_active_set, library = the fallback) and the update's thread CPU time
(p10 / median / p90 us, all samples and the fallback's alone; thread time because a shared
machine's preemption inflates the wall time).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import mpfc_drake.solvers.rti as rti
from mpfc_drake.config import load_any_scenario
from mpfc_drake.deploy.agreement import simulate_with_transport_delay
from mpfc_drake.deploy.arm import deploy_arm


def run(scenario: str, duration: float, every: int, route: str) -> dict:
    """One delayed loop; every ``every``-th command held one more period (0: none)."""
    sc = load_any_scenario(scenario, ["controller.solver=rti"])
    arm = deploy_arm(sc)
    blocks, cpu_s, paths = [], [], []
    make = arm.make_controller

    def make_controller():
        block = make()
        if route == "riccati":  # the same block, its solver on the Riccati path
            block.solver = rti.RtiSolver(block.solver.ocp, sparse=True)
        compute, held = block.compute, {"u": None, "k": 0}

        def late_compute(*args):
            start = time.thread_time()
            out = compute(*args)
            cpu_s.append(time.thread_time() - start)
            paths.append(block.solver.last_qp_path)
            held["k"] += 1
            u = out[0]
            if every and held["k"] % every == 0 and held["u"] is not None:
                out = (held["u"].copy(), *out[1:])  # the command of the period before
            held["u"] = u
            return out

        block.compute = late_compute
        blocks.append(block)
        return block

    simulate_with_transport_delay(sc, duration, dataclasses.replace(
        arm, make_controller=make_controller))
    cpu = np.array(cpu_s[1:]) * 1e6  # the first, cold sample excluded
    fallback = cpu[np.array(paths[1:]) == 2]
    return {"stats": dict(blocks[0].solver.stats), "cpu": cpu, "fallback": fallback}


def _pct(v: np.ndarray) -> str:
    return "/".join(f"{x:.0f}" for x in np.percentile(v, [10, 50, 90])) if v.size else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="lwr7_table_binormal")
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--every", type=int, nargs="*", default=[0, 3, 10])
    ap.add_argument("--routes", nargs="*", default=["condensed", "riccati"],
                    choices=["condensed", "riccati"])
    args = ap.parse_args()
    print(f"{'route':10s} {'every':>5s} {'warm':>5s} {'fallback':>8s} {'failed':>6s}  "
          f"{'update CPU p10/50/90 [us]':>26s}  {'fallback samples':>18s}")
    for every in args.every:
        for route in args.routes:
            r = run(args.scenario, args.duration, every, route)
            s = r["stats"]
            print(f"{route:10s} {every:5d} {s['warm_active_set'] + s['unconstrained']:5d} "
                  f"{s['library']:8d} {s['failed']:6d}  {_pct(r['cpu']):>26s}  "
                  f"{_pct(r['fallback']):>18s}", flush=True)


if __name__ == "__main__":
    main()
