"""The NMPC block's own work per sample, for this tree and (interleaved) a base tree.

    python benchmarks/bench_block_overhead.py                          # this tree only
    python benchmarks/bench_block_overhead.py --base /tmp/base_block --repeats 5
    python benchmarks/bench_block_overhead.py --base /tmp/base_block --pieces

Each run is a subprocess with PYTHONPATH set to its tree (the trees alternate run by run, so
that a shared machine's load falls on both) and numpy's BLAS on one thread. A run is
``mpfc-drake simulate`` of one scenario (``--duration`` s) with three timers put on the classes
before the diagram is built: NmpcController.compute, the solver's solve and shift, and
ControllerBase._update (the periodic event around compute: the port evaluations, the state's
reads and writes). Per sample: the block's own work = compute - (solve + shift) (the
``solve_time`` log field is compute's wall time), and the update's overhead = _update -
compute. Printed per scenario and tree: the medians over the closed loop (the first, cold
update excluded) in us, each the median over the repeats, the ratio this / base of the
medians measured in the same run, and the load average before and after.

``--pieces``: the block's per-sample pieces alone, hot (timeit's best of 5, in us, the best
of the repeats, the trees alternating), on the built diagram of each tree at a sample of its
path: tool_terms (h, J, d), the depth (4.39),
the parameters, the sensor test, the contact anti-windup's record, and the delay
compensation's forward simulation (force_delay, 5 samples).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: label -> (scenario, overrides): every path of the block.
SCENARIOS = {
    "circle_force": ("circle_force", []),
    "circle_pf": ("circle_pf", ["controller.solver=rti"]),
    "fd_shift": ("force_delay", ["controller.delay_compensation=true",
                                 "controller.delay_compensation_method=force_shift"]),
    "fd_forward": ("force_delay", ["controller.delay_compensation=true",
                                   "controller.delay_compensation_method=forward_simulation"]),
    "adaptive": ("adaptive_stiffness_steps", []),
    "lwr7_table": ("lwr7_table_binormal", []),
}
FIELDS = ("compute", "solver", "block", "update_overhead")


def worker(scenario: str, duration: float, overrides: list[str]) -> dict:
    """One closed loop with the timers; per-sample figures in microseconds."""
    from mpfc_drake import cli
    from mpfc_drake.solvers.rti import RtiSolver
    from mpfc_drake.systems.controller_base import ControllerBase
    from mpfc_drake.systems.nmpc import NmpcController

    compute_s, solver_s, update_s = [], [], []
    inside = [0.0]  # the solver's time inside the current compute

    def timed(cls, name, sink=None):
        f = getattr(cls, name)

        def g(*args, **kwargs):
            if sink is compute_s:
                inside[0] = 0.0
            start = time.perf_counter()
            out = f(*args, **kwargs)
            elapsed = time.perf_counter() - start
            if sink is None:
                inside[0] += elapsed
            else:
                sink.append(elapsed)
                if sink is compute_s:
                    solver_s.append(inside[0])
            return out

        setattr(cls, name, g)

    timed(NmpcController, "compute", compute_s)
    timed(RtiSolver, "solve")
    timed(RtiSolver, "shift")
    timed(ControllerBase, "_update", update_s)
    with tempfile.TemporaryDirectory() as out:
        sets = [a for o in overrides for a in ("--set", o)]
        with open(os.devnull, "w") as null:
            stdout, sys.stdout = sys.stdout, null
            try:
                rc = cli.main(["simulate", scenario, "--duration", str(duration), *sets,
                               "--out", out, "--overwrite"])
            finally:
                sys.stdout = stdout
        if rc != 0:
            raise RuntimeError(f"{scenario}: simulate exited {rc}")
    c, s, u = (np.array(v[1:]) * 1e6 for v in (compute_s, solver_s, update_s))
    return {"compute": float(np.median(c)), "solver": float(np.median(s)),
            "block": float(np.median(c - s)), "update_overhead": float(np.median(u - c)),
            "samples": len(c)}


#: scenario, overrides of the --pieces timings
PIECES = {"circle_force": ("circle_force", []), "lwr7_table": ("lwr7_table_binormal", []),
          "fd_forward": SCENARIOS["fd_forward"]}


def pieces(scenario: str, overrides: list[str]) -> dict:
    """The block's per-sample pieces, hot, in us (the calls both trees have)."""
    import timeit

    from mpfc_drake.config import load_scenario
    from mpfc_drake.diagram import make_diagram

    block = make_diagram(load_scenario(scenario, overrides)).controller
    ocp, L = block.ocp, block.layout
    theta = 0.5 * (ocp.path.theta_min + ocp.path.theta_max)
    q = np.random.default_rng(0).uniform(-0.5, 0.5, L.n).tolist()
    f = [1.0, -2.0, 3.0][:L.m]
    tool = ocp.tool_terms(q, theta, True)
    extra = np.zeros(block._packed.size)
    record = extra[block._sensor].tolist()
    p = ocp.parameter_list(theta, f, None, tool)
    x0 = q + q + [theta, 0.1, 0.0, 0.0][:L.n_virtual]
    calls = {"tool_terms": lambda: ocp.tool_terms(q, theta, True),
             "depth": lambda: ocp.depth(tool[0], tool[2], theta),
             "parameter_list": lambda: ocp.parameter_list(theta, f, None, tool),
             "sensor test": lambda: block._plausible_force(0.1, f, tool[1], q + q, record)}
    if block._anti_windup is not None:
        contact = extra[block._parts[4]].tolist()
        calls["anti-windup"] = lambda: block._contact_anti_windup(contact, list(x0), list(p),
                                                                  tool[0], tool[2])
    if block._delay:
        Y = np.full((block._delay, block._row), 0.1)
        f_arr, y, d = np.array(f), np.array(tool[0]), np.array(tool[2])
        p_arr = np.zeros(ocp.n_param)
        calls["delay compensation"] = lambda: block._compensate(f_arr, y, Y, theta, x0, p_arr, d)
    return {k: min(timeit.repeat(c, number=5000, repeat=5)) / 5000 * 1e6
            for k, c in calls.items()}


def run_tree(tree: Path, label: str, duration: float) -> dict:
    scenario, overrides = SCENARIOS[label]
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", scenario,
           "--duration", str(duration), *[a for o in overrides for a in ("--set", o)]]
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_pieces(tree: Path, label: str) -> dict:
    scenario, overrides = PIECES[label]
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--pieces-worker", scenario,
           *[a for o in overrides for a in ("--set", o)]]
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--base", type=Path, help="a base tree, run interleaved")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--worker", metavar="SCENARIO")
    parser.add_argument("--pieces", action="store_true",
                        help="time the per-sample pieces alone (hot) instead of closed loops")
    parser.add_argument("--pieces-worker", metavar="SCENARIO", help=argparse.SUPPRESS)
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, args.duration, args.set)))
        return 0
    if args.pieces_worker:
        print(json.dumps(pieces(args.pieces_worker, args.set)))
        return 0
    unknown = [s for s in args.scenarios if s not in SCENARIOS]
    if unknown:
        print(f"error: scenarios: unknown {unknown}, allowed: {', '.join(SCENARIOS)}",
              file=sys.stderr)
        return 2
    this = Path(__file__).resolve().parents[1]
    trees = {"this": this} | ({"base": args.base.resolve()} if args.base else {})
    print(f"load average before: {os.getloadavg()}")
    if args.pieces:
        for label in PIECES:
            runs = {t: [] for t in trees}
            for _ in range(args.repeats):  # the trees alternate; the best run of each
                for t, path in trees.items():
                    runs[t].append(run_pieces(path, label))
            times = {t: {k: min(r[k] for r in rs) for k in rs[0]} for t, rs in runs.items()}
            for name in times["this"]:
                row = " ".join(f"{t} {times[t][name]:6.2f}" for t in trees)
                ratio = (f"  ratio {times['this'][name] / times['base'][name]:.2f}"
                         if "base" in times else "")
                print(f"{label:12s} {name:20s} {row}{ratio}  [us]")
        print(f"load average after: {os.getloadavg()}")
        return 0
    print(f"{'scenario':14s} {'tree':5s} " + " ".join(f"{f:>16s}" for f in FIELDS) + "  [us]")
    for label in args.scenarios:
        runs = {t: [] for t in trees}
        for _ in range(args.repeats):
            for t, path in trees.items():
                runs[t].append(run_tree(path, label, args.duration))
        med = {t: {f: float(np.median([r[f] for r in rs])) for f in FIELDS}
               for t, rs in runs.items()}
        for t in trees:
            print(f"{label:14s} {t:5s} " + " ".join(f"{med[t][f]:16.1f}" for f in FIELDS))
        if "base" in med:
            print(f"{label:14s} ratio " + " ".join(
                f"{med['this'][f] / med['base'][f]:16.2f}" for f in FIELDS))
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
