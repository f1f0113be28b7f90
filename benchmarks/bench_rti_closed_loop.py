"""Closed-loop timing of the real-time iteration, and its agreement with SNOPT.

    python benchmarks/bench_rti_closed_loop.py --duration 10      # circle_pf, rti
    python benchmarks/bench_rti_closed_loop.py --compare 0.3      # rti vs snopt trajectories

The comparison runs SNOPT as configured (the lifted transcription, optimality tolerance
1e-7) and, on the plain transcription, at the optimality tolerances --snopt-tolerances: the
closed loops approach each other as SNOPT converges further.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.solvers import SnoptSolver

from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import make_diagram
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenario", default="circle_pf")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--compare", type=float, default=0.0,
                    help="also run SNOPT for this many seconds and compare trajectories")
    ap.add_argument("--snopt-tolerances", type=float, nargs="*", default=[1e-5, 1e-6, 1e-7],
                    help="optimality tolerances of the plain-transcription SNOPT runs")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, ["controller.solver=rti", *args.set])
    run = simulate(scenario, duration=args.duration)
    log, s = run.log, run.summary
    upd = log["solve_time"][1:] * 1e3  # the first update is the cold start
    fb = log["feedback_time"][1:] * 1e3
    print(f"{args.scenario} rti, {args.duration:.1f} s simulated, {len(upd)} updates")
    print(f"  update (feedback + preparation)  median {np.median(upd):.3f} ms  "
          f"p99 {np.percentile(upd, 99):.3f} ms  max {np.max(upd):.3f} ms")
    print(f"  feedback phase only              median {np.median(fb):.3f} ms  "
          f"p99 {np.percentile(fb, 99):.3f} ms")
    print(f"  wall {s['wall_time_s']:.2f} s for {args.duration:.1f} s simulated "
          f"(real-time factor {s['real_time_factor']:.2f}, start-up excluded)")
    stats = getattr(run.parts.controller.solver, "stats", None)
    if stats:
        print("  QP solved by: " + ", ".join(f"{k} {v}" for k, v in stats.items()))
    print(f"  mean path error after 0.1 s {s['mean_path_error_after_0.1s_m']:.3e} m, "
          f"failures {s['solver_failures']}")
    if args.compare > 0:
        a = simulate(load_scenario(args.scenario, ["controller.solver=rti", *args.set]),
                     duration=args.compare).log
        for tol in [None, *args.snopt_tolerances]:
            scenario = load_scenario(args.scenario, ["controller.solver=snopt", *args.set])
            parts = make_diagram(scenario)
            if tol is not None:
                nlp = NlpSolver(parts.controller.ocp, "snopt",
                                scenario.controller.max_iterations, lifted=False)
                for opts in (nlp.options, nlp.cold_options):
                    opts.SetOption(SnoptSolver.id(), "Major optimality tolerance", tol)
                parts.controller.solver = nlp
            run_b = simulate(scenario, duration=args.compare, parts=parts)
            b = run_b.log
            dq = np.max(np.abs(a["q"] - b["q"]))
            dv = np.max(np.abs(a["v"] - b["v"]))
            dth = np.max(np.abs(a["theta"] - b["theta"]))
            dy = np.max(np.linalg.norm(a["y"] - b["y"], axis=1))
            label = "as configured" if tol is None else f"plain, optimality tol {tol:.0e}"
            print(f"rti vs snopt ({label}, failures "
                  f"{run_b.summary['solver_failures']}) over {args.compare} s: max |dq| "
                  f"{dq:.3e} rad, |dv| {dv:.3e} rad/s, |dtheta| {dth:.3e}, |dy| {dy:.3e} m")

if __name__ == "__main__":
    main()
