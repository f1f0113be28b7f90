"""Wall time of the stiffness sweep example against a base tree's.

    git archive BASE | tar -x -C /tmp/base_sweep      # BASE: the revision to compare with
    python benchmarks/bench_stiffness_sweep.py --base /tmp/base_sweep --repeats 3
    python benchmarks/bench_stiffness_sweep.py --base /tmp/base_sweep --figures

Runs ``examples/stiffness_sweep.py --out DIR`` of this tree and of ``--base`` (another tree
of the project), each in a fresh process with its own tree on PYTHONPATH, alternately,
``--repeats`` times each, and prints every run's wall time and CPU time (user + system of
the process and all its children: the driver, the fork server, every run), the medians,
their ratio and the load average before and after. Then it compares the two trees' last
outputs: the same results.csv columns and rows, steady_forces.json entries, run folders,
log arrays and figures (pixel sizes), and the largest differences of the joint angles, the
contact force and the metrics (timing columns left out): the trees' controllers and
stations may differ by rounding.

``--figures`` instead times the figures alone, from the sweep output of this tree, in fresh
processes alternately: ``plot_run`` of the 5e5 N/m run (the figures of ``mpfc-drake
simulate --plot``), ``plot_run_grid`` and ``plot_force_comparison``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TIMING_COLUMNS = {"solve_time_median_s", "solve_time_p99_s", "solve_time_max_s",
                  "wall_time_s", "real_time_factor"}

FIGURES = r'''
import json, sys, time
from pathlib import Path
import numpy as np
t0 = time.perf_counter()
from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import load_scenario
from mpfc_drake.paths import make_path
from mpfc_drake.plots import plot_force_comparison, plot_run, plot_run_grid
src, dst = Path(sys.argv[1]), Path(sys.argv[2])
runs = json.loads((src / "sweep.json").read_text())["runs"]
logs = []
for r in runs:
    with np.load(src / "runs" / r["run_id"] / "log.npz") as d:
        logs.append((r["run_id"], {k: d[k] for k in d.files}))
s = load_scenario("circle_force", runs[-1]["overrides"])
direction = ForceDirection(make_path(s.path), s.admittance.direction, s.admittance.axis)
times = {"import": time.perf_counter() - t0}
for name, call in (
        ("plot_run", lambda: plot_run(logs[-1][1], s, direction, dst / "k")),
        ("plot_run_grid", lambda: plot_run_grid(logs, direction, 10.0, dst / "sweep.png")),
        ("plot_force_comparison",
         lambda: plot_force_comparison(logs, direction, 10.0, dst / "force_comparison.png"))):
    t, c = time.perf_counter(), time.process_time()
    call()
    times[name] = time.perf_counter() - t
    times[name + "_cpu"] = time.process_time() - c
print("TIMES " + json.dumps(times))
'''


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(cmd: list[str], tree: Path) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall and CPU time [s] (user + system, the process and its waited-for descendants)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc


def rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]  # the IHDR chunk: width, height (big-endian)
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def compare(base: Path, this: Path) -> tuple[list[str], dict[str, float]]:
    """Two outputs of the example: the structural differences (columns, rows, run folders,
    arrays, figures and their pixel sizes) and the largest numerical ones of the logs and
    metrics (timing figures left out)."""
    problems, largest = [], {"q [rad]": 0.0, "f_contact [N]": 0.0, "metrics (relative)": 0.0}
    largest_metric = ["none"]
    ra, rb = rows(base), rows(this)
    if [list(r) for r in ra] != [list(r) for r in rb]:
        problems.append("results.csv: different columns or rows")
    for a, b in zip(ra, rb, strict=False):
        for k in a:
            if k in TIMING_COLUMNS or a[k] == b.get(k):
                continue
            try:
                x, y = float(a[k]), float(b[k])
            except (TypeError, ValueError):
                problems.append(f"results.csv {a['run_id']} {k}: {a[k]!r} against {b.get(k)!r}")
                continue
            rel = abs(x - y) / max(abs(x), abs(y), 1e-12)
            if rel > largest["metrics (relative)"]:
                largest["metrics (relative)"] = rel
                largest_metric[0] = f"{k}: {x:.10g} against {y:.10g}"
    forces_a = json.loads((base / "steady_forces.json").read_text())
    forces_b = json.loads((this / "steady_forces.json").read_text())
    if [sorted(f) for f in forces_a] != [sorted(f) for f in forces_b]:
        problems.append("steady_forces.json: different entries")
    runs_a = sorted(p.name for p in (base / "runs").iterdir())
    runs_b = sorted(p.name for p in (this / "runs").iterdir())
    if runs_a != runs_b:
        problems.append(f"run folders {runs_a} against {runs_b}")
    for run in runs_a:
        files_a = sorted(p.name for p in (base / "runs" / run).iterdir())
        files_b = sorted(p.name for p in (this / "runs" / run).iterdir())
        if files_a != files_b:
            problems.append(f"runs/{run}: {files_a} against {files_b}")
            continue
        with np.load(base / "runs" / run / "log.npz") as la, \
                np.load(this / "runs" / run / "log.npz") as lb:
            if sorted(la.files) != sorted(lb.files) or any(
                    la[k].shape != lb[k].shape for k in la.files):
                problems.append(f"runs/{run}/log.npz: different arrays")
                continue
            for key, name in (("q", "q [rad]"), ("f_contact", "f_contact [N]")):
                largest[name] = max(largest[name], float(np.max(np.abs(la[key] - lb[key]))))
    figures_a = sorted(p.relative_to(base) for p in base.rglob("*.png"))
    figures_b = sorted(p.relative_to(this) for p in this.rglob("*.png"))
    if figures_a != figures_b:
        problems.append(f"figures {figures_a} against {figures_b}")
    for f in figures_a:
        if (this / f).exists() and png_size(base / f) != png_size(this / f):
            problems.append(f"{f}: {png_size(base / f)} against {png_size(this / f)} pixels")
    return problems, largest, largest_metric[0]


def bench_example(args, trees: dict[str, Path], work: Path) -> None:
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    print(load())
    for i in range(args.repeats):
        for name, tree in trees.items():
            out = work / name
            cmd = [sys.executable, str(tree / "examples" / "stiffness_sweep.py"), "--out",
                   str(out), *args.example_args]
            wall, cpu, _ = timed(cmd, tree)
            times[name].append((wall, cpu))
            print(f"repeat {i}: {name:>5s} wall {wall:6.2f} s  CPU {cpu:6.2f} s  ({load()})",
                  flush=True)
    med = {name: np.median(np.array(t), axis=0) for name, t in times.items()}
    print(f"\nmedian of {args.repeats}:")
    for name in trees:
        wall, cpu = med[name]
        print(f"  {name:>5s} ({trees[name]}): wall {wall:6.2f} s  CPU {cpu:6.2f} s")
    if "base" in med:
        ratio = med["base"] / med["this"]
        print(f"  base / this: wall {ratio[0]:.2f}x  CPU {ratio[1]:.2f}x")
        problems, largest, metric = compare(work / "base", work / "this")
        print("outputs (last repeat): " + ("the same columns, rows, run folders, arrays and "
                                           "figure sizes" if not problems else "differ:\n  "
                                           + "\n  ".join(problems)))
        print("  largest differences, this against base: "
              + ", ".join(f"{k} {v:.2g}" for k, v in largest.items()) + f" ({metric})")
    print(load())


def bench_figures(args, trees: dict[str, Path], work: Path) -> None:
    src = work / "this"
    if not (src / "sweep.json").exists():
        timed([sys.executable, str(ROOT / "examples" / "stiffness_sweep.py"), "--out",
               str(src)], ROOT)
    results: dict[str, list[dict]] = {name: [] for name in trees}
    print(load())
    for _ in range(args.repeats):
        for name, tree in trees.items():
            _, _, proc = timed([sys.executable, "-c", FIGURES, str(src),
                                str(work / f"figures_{name}")], tree)
            line = [ln for ln in proc.stdout.splitlines() if ln.startswith("TIMES ")][-1]
            results[name].append(json.loads(line[6:]))
    keys = list(results["this"][0])
    print(f"median of {args.repeats} [s]: " + "  ".join(f"{k}" for k in keys))
    med = {name: {k: float(np.median([r[k] for r in rs])) for k in keys}
           for name, rs in results.items()}
    for name in trees:
        print(f"  {name:>5s}: " + "  ".join(f"{med[name][k]:.3f}" for k in keys))
    if "base" in med:
        print("  base / this: " + "  ".join(
            f"{med['base'][k] / med['this'][k]:.2f}x" for k in keys if med["this"][k] > 0))
    print(load())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, help="another tree of the project to compare")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--work", type=Path, default=Path("/tmp/bench_stiffness_sweep"),
                        help="the outputs' folder")
    parser.add_argument("--figures", action="store_true",
                        help="time the figures alone (from this tree's sweep output)")
    parser.add_argument("example_args", nargs="*",
                        help="after --: more arguments of the example")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats: must be >= 1, got {args.repeats}")
    if args.base is not None and not (args.base / "examples" / "stiffness_sweep.py").is_file():
        parser.error(f"--base {args.base}: not a tree of the project "
                     "(no examples/stiffness_sweep.py)")
    trees = {"this": ROOT} if args.base is None else {"base": args.base.resolve(), "this": ROOT}
    args.work.mkdir(parents=True, exist_ok=True)
    (bench_figures if args.figures else bench_example)(args, trees, args.work)


if __name__ == "__main__":
    main()
