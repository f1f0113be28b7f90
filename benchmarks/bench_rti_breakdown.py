"""Where an RTI update's time goes, for this tree and (interleaved) a base tree.

    python benchmarks/bench_rti_breakdown.py                       # this tree only
    python benchmarks/bench_rti_breakdown.py --base /tmp/base_rti  # and a base, interleaved

Each run is a subprocess with PYTHONPATH set to its tree, the trees alternating run by run
(a shared machine's load falls on both); ``--repeats R`` runs each job R times a tree and
prints the medians of the runs' figures. Per scenario it prints medians over the closed
loop (the first, cold update excluded): the update (the NMPC block's compute, the
``solve_time`` log field) and its p99, the update's CPU time (the thread's: on a loaded
machine the wall time includes the time other jobs held the core), the feedback phase
(measurement to u), the
preparation (linearization, condensing, the QP's factorization; with the shift on the
compiled route, solvers/preparation.py), the QP alone, the block's own work (update minus the
solver's solve), the real-time factor (start-up excluded) and
the simulation floor (benchmarks/bench_simulation_floor.py: the station with u = 0, us a
period, median of FLOOR_REPEATS runs of FLOOR_S s), in wall and in CPU time (the process's
own, which a shared machine's load inflates far less);
then circle_pf (or each of --horizon-scenarios) over --horizon-duration s at horizon_steps
10 / 20 / 40 / 80 (the worker lifts the config's MAX_HORIZON_STEPS, for a base tree that
refuses 80). A ``lwr7_*`` scenario runs the seven-joint diagram (assembly.make_diagram); its
floor is not measured (0) and its metrics are its path errors after 0.2 s and its mean
normal force over the last second:

    python benchmarks/bench_rti_breakdown.py --base DIR --duration 3 --horizons \
        --scenarios circle_pf lwr7_helix lwr7_sphere_force lwr7_table_binormal

``--set KEY=VALUE`` (repeatable) applies to every run, e.g. the 1 kHz loop with the thesis's
30 ms horizon: ``--set controller.period=0.001 --set controller.horizon_steps=30``. After each
run its worker times the preparation's parts alone (PARTS: the horizon's model with its
Jacobians, the condensing, DAQP's factorization; warm caches, so their sum is below the
loop's preparation column).

The QP column is DAQP's (up to 20 intervals) or the Riccati active set's (beyond); where
the feedback phase is one C call (RtiSolver.fused) it is DAQP's update and solve timed in C
(a cold retry is one more sample).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

FIELDS = ("update", "p99", "update_cpu", "feedback", "preparation", "qp", "block", "rtf",
          "floor", "floor_cpu")
#: The preparation's parts, each timed alone after the loop (PART_REPEATS calls at the last
#: prepared plan, warm caches, median): the horizon's model with its Jacobians (the kernel's
#: Python call), the condensing (C) and DAQP's factorization of H and G (its update).
PARTS = ("model", "condense", "factor")
PART_REPEATS = 300
FLOOR_S, FLOOR_REPEATS = 1.0, 3  # the floor: simulated time [s] a run, runs (median)
#: The closed loop's figures compared between the trees (besides max |dq|).
METRICS = ("mean_path_error_after_0.1s_m", "max_path_error_after_0.1s_m",
           "mean_force_last_second_N")
METRICS_LWR7 = ("mean_path_error_after_0.2s_m", "max_path_error_after_0.2s_m",
                "mean_normal_force_last_second_N")
THREADS = ""  # --blas-threads: numpy's BLAS threads in the workers ("" = as inherited)


def _build(scenario: str, overrides: list[str]):
    """(parts, run(duration) -> (log, summary)) of a planar or a seven-joint scenario."""
    if scenario.startswith("lwr7_"):
        from mpfc_drake.config import load_any_scenario
        from mpfc_drake.stack import stack_of  # the one path of either arm, in both trees

        sc = load_any_scenario(scenario, ["controller.solver=rti", *overrides])
        stack = stack_of(sc)
        parts = stack.build(sc)

        def run(duration):
            result = stack.simulate(sc, parts, duration=duration)
            return result.log, result.summary

        return parts, run
    import mpfc_drake.config.checks as checks
    from mpfc_drake.config import load_scenario
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.simulate import simulate

    checks.MAX_HORIZON_STEPS = max(checks.MAX_HORIZON_STEPS, 100)
    sc = load_scenario(scenario, ["controller.solver=rti", *overrides])
    parts = make_diagram(sc)

    def run(duration):
        result = simulate(sc, duration=duration, parts=parts)
        return result.log, result.summary

    return parts, run


def worker(scenario: str, duration: float, overrides: list[str]) -> dict:
    """One closed loop with the solver instrumented; medians in microseconds."""
    import time

    parts, run_loop = _build(scenario, overrides)
    rti = parts.controller.solver
    block, cpu_s = parts.controller, []
    compute = block.compute

    def cpu_timed_compute(*args):  # the update's CPU time: preemption by other jobs excluded
        start = time.thread_time()
        out = compute(*args)
        cpu_s.append(time.thread_time() - start)
        return out

    block.compute = cpu_timed_compute
    solve_s, prep_s, qp_s = [], [], []
    solve, solve_qp = rti.solve, rti._solve_qp

    def timed_solve(*args, **kwargs):
        start = time.perf_counter()
        out = solve(*args, **kwargs)
        solve_s.append(time.perf_counter() - start)
        prep_s.append(rti.last_preparation_s)
        return out

    def timed_qp(*args):
        start = time.perf_counter()
        out = solve_qp(*args)
        qp_s.append(time.perf_counter() - start)
        return out

    rti.solve, rti._solve_qp = timed_solve, timed_qp
    fused = getattr(rti, "fused", False)  # the feedback phase in one C call: its own QP timer
    if fused:
        feedback_solve = rti.condenser.feedback_solve

        def timed_fused(*args):
            out = feedback_solve(*args)
            qp_s.append(rti.condenser.last_qp_s)
            return out

        rti.condenser.feedback_solve = timed_fused
    riccati = getattr(rti, "riccati", None)  # the long horizons' QP (solvers/riccati.py)
    if getattr(rti, "sparse", False) and riccati is not None:
        # the active-set passes: on the QP written into the solver's buffers, or (a tree
        # without them) on the arrays passed
        name = "solve_inputs" if hasattr(riccati, "solve_inputs") else "solve"
        solve_riccati = getattr(riccati, name)

        def timed_riccati(*args):
            start = time.perf_counter()
            out = solve_riccati(*args)
            qp_s.append(time.perf_counter() - start)
            return out

        setattr(riccati, name, timed_riccati)
    log, summary = run_loop(duration)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_simulation_floor import floor  # this tree's benchmark on the tree's package

    floors = ([] if scenario.startswith("lwr7_") else  # (the planar station's floor only)
              [floor(scenario, FLOOR_S, overrides=overrides) for _ in range(FLOOR_REPEATS)])
    parts_us = _preparation_parts(rti)
    upd = log["solve_time"][1:] * 1e6
    n = len(upd)
    us = 1e6
    metrics = METRICS_LWR7 if scenario.startswith("lwr7_") else METRICS
    return {"update": float(np.median(upd)), "p99": float(np.percentile(upd, 99)),
            "update_cpu": float(np.median(cpu_s[1:]) * us),
            "feedback": float(np.median(log["feedback_time"][1:]) * us),
            "preparation": float(np.median(prep_s[1:]) * us),
            "qp": float(np.median(qp_s[-n:]) * us),
            "block": float(np.median(upd - np.array(solve_s[1:]) * us)),
            "rtf": float(summary["real_time_factor"]), "updates": n,
            "floor": float(np.median([f["us_per_period"] for f in floors])) if floors else 0.0,
            "floor_cpu": (float(np.median([f["cpu_us_per_period"] for f in floors]))
                          if floors else 0.0),
            "failures": int(summary["solver_failures"]), "q": log["q"].tolist(),
            **parts_us,
            "metrics": {k: summary[k] for k in metrics}}


def _median_us(call, repeats: int = PART_REPEATS) -> float:
    import time

    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e6)


def _preparation_parts(rti) -> dict[str, float]:
    """PARTS [us] of the solver's last preparation (0 where the route has no such part: the
    Riccati path condenses and factorizes nothing before the feedback). Run after the loop:
    DAQP's workspace is updated again on the same H and G, the solver is not used after."""
    prep = getattr(rti, "_prep", None)
    out = dict.fromkeys(PARTS, 0.0)
    if prep is None:
        return out
    ocp = rti.ocp
    X, W, p = (np.array(prep[k], dtype=float) for k in ("X", "W", "p"))
    Qn = np.ascontiguousarray(X[1:, :ocp.layout.n])
    out["model"] = _median_us(lambda: ocp.model.kernel.linearize(X[:-1], W, p, Qn))
    cond = rti.condenser
    if getattr(rti, "sparse", False) or not getattr(cond, "compiled", False):
        return out
    f, args = cond._condense
    out["condense"] = _median_us(lambda: f(*args))
    work = rti.qp.c_workspace
    if work is not None and hasattr(work, "update_factorization"):  # as the preparation
        out["factor"] = _median_us(work.update_factorization)
    elif work is not None:  # a tree before it: DAQP's own update
        from mpfc_drake.solvers.daqp_c import UPDATE_M, UPDATE_RINV

        update = work._lib.daqp_update_ldp
        out["factor"] = _median_us(lambda: update(UPDATE_RINV | UPDATE_M, *work._args_update))
    return out


def run_tree(tree: Path, scenario: str, duration: float, overrides: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    if THREADS:
        env.update(OPENBLAS_NUM_THREADS=THREADS, OMP_NUM_THREADS=THREADS)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", scenario,
           "--duration", str(duration), *[a for o in overrides for a in ("--set", o)]]
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _median_run(runs: list[dict]) -> dict:
    """The first run, its FIELDS and PARTS replaced by their medians over ``runs``."""
    return runs[0] | {f: float(np.median([r.get(f, 0.0) for r in runs]))
                      for f in FIELDS + PARTS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", type=Path, help="a base tree to measure interleaved")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--horizon-duration", type=float, default=2.0)
    ap.add_argument("--horizons", type=int, nargs="*", default=[10, 20, 40, 80])
    ap.add_argument("--scenarios", nargs="*", default=["circle_pf", "circle_force"])
    ap.add_argument("--horizon-scenarios", nargs="*", default=["circle_pf"],
                    help="the scenarios run at each of --horizons (planar or lwr7_*)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs per tree and job, alternating; the figures are their medians")
    ap.add_argument("--blas-threads", default="",
                    help="OPENBLAS_NUM_THREADS / OMP_NUM_THREADS of the runs (numpy's BLAS "
                         "threads wait on a loaded 2-core machine)")
    args = ap.parse_args()
    global THREADS
    THREADS = args.blas_threads
    if args.worker:
        print(json.dumps(worker(args.worker, args.duration, args.set)))
        return
    trees = {"this": Path(__file__).resolve().parents[1]}
    if args.base:
        trees["base"] = args.base.resolve()
    jobs = [(s, args.duration, list(args.set)) for s in args.scenarios]
    jobs += [(s, args.horizon_duration, [*args.set, f"controller.horizon_steps={n}"])
             for s in args.horizon_scenarios for n in args.horizons]
    print(f"{'run':34s} {'tree':5s} " + " ".join(f"{f:>11s}" for f in FIELDS + PARTS))
    for scenario, duration, overrides in jobs:
        label = f"{scenario} {duration:g} s " + " ".join(o.split(".")[-1] for o in overrides)
        runs = {name: [] for name in trees}
        for _ in range(args.repeats):  # alternating: a shared machine's load falls on both
            for name, tree in trees.items():
                runs[name].append(run_tree(tree, scenario, duration, overrides))
        got = {name: _median_run(rs) for name, rs in runs.items()}
        for name, r in got.items():
            print(f"{label:34s} {name:5s} " + " ".join(
                f"{r[f]:11.2f}" if f == "rtf" else f"{r[f]:9.0f}us" for f in FIELDS + PARTS)
                + f"  ({r['updates']} updates, {r['failures']} failures)")
        if "base" in got:
            a, b = got["this"], got["base"]
            print(f"{'':34s} {'x':5s} " + " ".join(
                f"{(a[f] / b[f] if f == 'rtf' else b[f] / a[f]):11.2f}" if a[f] > 0 else " " * 11
                for f in FIELDS + PARTS) + "  (speed-up: base / this; rtf this / base)")
            dq = float(np.abs(np.array(a["q"]) - np.array(b["q"])).max())
            print(f"{'':34s} max |dq| this vs base {dq:.1e} rad; " + ", ".join(
                f"{k} {a['metrics'][k]:.6g} / {b['metrics'][k]:.6g}" for k in a["metrics"]))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
