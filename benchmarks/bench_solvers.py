"""Compare SNOPT, IPOPT and RTI on identical OCP instances.

The states are taken from a closed-loop RTI run of the scenario; every solver starts from
the same warm start (the shifted plan of that run). Prints median / p99 solve time,
iterations and the distance of each first input from SNOPT's tightly converged optimum.

    python benchmarks/bench_solvers.py --scenario circle_pf --states 30
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mpfc_drake.config import load_scenario
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver, reference_solver
from mpfc_drake.solvers.rti import RtiSolver


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="circle_pf")
    ap.add_argument("--states", type=int, default=30)
    ap.add_argument("--duration", type=float, default=0.5)
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, ["controller.solver=rti", *args.set])
    run = simulate(scenario, duration=args.duration)
    ctrl = run.parts.controller
    ocp = ctrl.ocp
    log = run.log
    picks = np.linspace(5, len(log["t"]) - 2, args.states).astype(int)
    # Reconstruct each instance: x_0 from the log, the warm start = RTI plan shifted.
    instances = []
    for k in picks:
        x_est = np.concatenate([log["q"][k], log["v_est"][k]])
        virtual = np.array([log["theta"][k], log["theta_dot"][k], log["gamma"][k],
                            log["gamma_dot"][k]])[: ocp.nx - 4]
        x0 = ocp.initial_state(x_est, virtual)
        instances.append((x0, ocp.parameters(x0[:2], x0[4], log["f_measured"][k])))

    # The reference: the plain transcription converged tightly, independent of the solvers.
    reference = reference_solver(ocp)

    solvers = {"snopt": NlpSolver(ocp, "snopt", scenario.controller.max_iterations),
               "ipopt": NlpSolver(ocp, "ipopt", scenario.controller.max_iterations),
               "rti": RtiSolver(ocp, scenario.controller.qp_solver)}
    rows = {name: {"t": [], "it": [], "du": [], "dc": [], "ok": 0} for name in solvers}
    for x0, p in instances:
        W0 = np.zeros((ocp.N, ocp.nu))
        X0 = ocp.rollout(x0, W0, p)
        ref = reference.solve(x0, p, X0, W0)
        # A common warm start near the optimum: the reference plan, shifted, re-rolled.
        Xg, Wg = ocp.shift(ref.X, ref.W, p)
        Xg = ocp.rollout(x0, Wg, p)
        for name, solver in solvers.items():
            start = time.perf_counter()
            sol = solver.solve(x0, p, Xg, Wg)
            elapsed = time.perf_counter() - start
            r = rows[name]
            r["t"].append(elapsed)
            r["it"].append(sol.iterations)
            r["ok"] += int(sol.ok)
            r["du"].append(float(np.max(np.abs(sol.W[0, :2] - ref.W[0, :2]))) if sol.ok
                           else np.nan)
            # the reported cost (NLP optimum; RTI: Gauss-Newton model at its new plan)
            r["dc"].append(abs(sol.cost - ref.cost) / abs(ref.cost) if sol.ok else np.nan)
    print(f"{args.scenario}: {len(instances)} identical instances, N={ocp.N}, nx={ocp.nx}")
    print(f"{'solver':8s} {'median ms':>10s} {'p99 ms':>10s} {'iter med':>9s} {'ok':>5s} "
          f"{'max |u0-u0*| N m':>17s} {'max |J-J*|/J*':>14s}")
    for name, r in rows.items():
        t = np.array(r["t"]) * 1e3
        print(f"{name:8s} {np.median(t):10.3f} {np.percentile(t, 99):10.3f} "
              f"{np.median(r['it']):9.0f} {r['ok']:5d} {np.nanmax(r['du']):17.3e} "
              f"{np.nanmax(r['dc']):14.3e}")
    print("rti times include its preparation for the next sample; "
          "iterations: SQP steps (rti), dynamics evaluations per interval (snopt, ipopt)")


if __name__ == "__main__":
    main()
