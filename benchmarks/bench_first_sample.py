"""The first control sample and the per-draw build: what a run pays before its loop is warm.

    python benchmarks/bench_first_sample.py --duration 2
    python benchmarks/bench_first_sample.py --scenarios circle_force --duration 1
    python benchmarks/bench_first_sample.py --draws 2   # the seven-joint build per new draw

Per scenario, on a cold cache (MPFC_DRAKE_CACHE an empty folder: the build compiles) and then
on the warm one, it prints the build time [s], the first sample's update time (solve_time
[ms]), its iterations and its CPU time (thread time, less inflated by a shared machine's
load), and the run's median and largest solve_time [ms] with the sample it occurred at.
The controller solves its start when it is built (NmpcController.warm_start), so the first
sample starts from a converged plan.

``--draws K`` builds lwr7_table_binormal on a cold cache, then K times with a new
environment.stiffness and admittance.mass each, and prints each build's time and the
generated libraries it compiled: the compiled model takes the admittance's numbers as an
input, so a draw compiles nothing once the scenario's own build has filled the cache.
Each scenario runs in a process of its own (the cache's environment variable is read then).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

_RUN = r"""
import json, sys, time
import numpy as np
from mpfc_drake.config import load_any_scenario, set_duration
from mpfc_drake.runner import make_simulator
name, duration = sys.argv[1], float(sys.argv[2])
scenario = load_any_scenario(name, [])
set_duration(scenario, duration)
start = time.perf_counter()
from mpfc_drake.assembly import make_diagram
from mpfc_drake.stack import stack_of
parts = make_diagram(scenario)
collect_log = stack_of(scenario).collect_log
build = time.perf_counter() - start
controller, cpu = parts.controller, []
compute = controller.compute
def timed(*args):
    t = time.thread_time()
    out = compute(*args)
    cpu.append(time.thread_time() - t)
    return out
controller.compute = timed
simulator = make_simulator(parts.diagram, scenario)
period = scenario.controller.period
simulator.AdvanceTo((round(duration / period) + 1) * period)
log = collect_log(parts, simulator.get_context())
st = np.asarray(log["solve_time"]) * 1e3
print(json.dumps({"build_s": build, "k0_ms": float(st[0]), "k0_iterations":
                  int(log["iterations"][0]), "k0_cpu_ms": 1e3 * cpu[0],
                  "median_ms": float(np.median(st)), "max_ms": float(st.max()),
                  "max_at": int(st.argmax())}))
"""

_DRAWS = r"""
import json, sys, time
from mpfc_drake.ocp import codegen
from mpfc_drake.config import load_any_scenario
from mpfc_drake.assembly import make_diagram
compiled = []
real = codegen._compile
codegen._compile = lambda cc, name, *a, **k: compiled.append(name) or real(cc, name, *a, **k)
make_diagram(load_any_scenario("lwr7_table_binormal", []))  # the scenario's own
for i in range(int(sys.argv[1])):
    k, m = 5000.0 + 137.0 * (i + 1), 1.0 + 0.05 * (i + 1)
    scenario = load_any_scenario("lwr7_table_binormal", [f"environment.stiffness={k}",
                                                         f"admittance.mass={m}"])
    before = len(compiled)
    start = time.perf_counter()
    make_diagram(scenario)
    print(json.dumps({"stiffness_N_per_m": k, "mass_kg": m,
                      "build_s": time.perf_counter() - start,
                      "compiled": compiled[before:]}))
"""


def _python(code: str, args: list[str], cache: str) -> list[dict]:
    env = dict(os.environ, MPFC_DRAKE_CACHE=cache)
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, check=True,
                         capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+",
                    default=["circle_pf", "circle_force", "lwr7_table_binormal"])
    ap.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    ap.add_argument("--draws", type=int, default=0,
                    help="seven-joint builds with new draws (0: none)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as cache:
        for name in args.scenarios:
            for kind in ("cold", "warm"):
                if kind == "cold":
                    cache_now = tempfile.mkdtemp(dir=cache)
                r = _python(_RUN, [name, str(args.duration)], cache_now)[0]
                print(f"{name:22s} {kind} cache: build {r['build_s']:6.2f} s, first sample "
                      f"{r['k0_ms']:7.3f} ms ({r['k0_iterations']} it, CPU "
                      f"{r['k0_cpu_ms']:.3f} ms), median {r['median_ms']:.3f} ms, max "
                      f"{r['max_ms']:.3f} ms at k = {r['max_at']}")
        if args.draws:
            start = time.perf_counter()
            rows = _python(_DRAWS, [str(args.draws)], tempfile.mkdtemp(dir=cache))
            for r in rows:
                print(f"lwr7_table_binormal draw k = {r['stiffness_N_per_m']:.1f} N/m, m = "
                      f"{r['mass_kg']:.2f} kg: build {r['build_s']:.2f} s, compiled "
                      f"{r['compiled'] or 'nothing'}")
            print(f"(with the cold cache's first build: {time.perf_counter() - start:.1f} s)")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
