"""The simulation floor (issue 14): the station alone, driven by a controller that returns zeros.

    python benchmarks/bench_simulation_floor.py --duration 1 --repeats 3

Whatever a controller does, a closed loop cannot run faster than this. Per scenario it prints
the median over ``--repeats`` runs of the wall time per controller period, the integrator
steps and derivative evaluations per period, and the environment's contact evaluations per
period (each one a nearest-point search (2.28) in Python). The same zero controller is
wired in with add_controller(controller=...), as a script's own block would be.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_loggers
from mpfc_drake.simulate import diagram_parts, make_simulator
from mpfc_drake.station import add_station


class ZeroTorque(LeafSystem):
    """u = 0 [N m]: the FRI alone holds the arm against gravity."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("u", 2, lambda context, out: out.SetFromVector(np.zeros(2)))


def floor(name: str, duration_s: float) -> dict:
    scenario = load_scenario(name)
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    controller = add_controller(builder, scenario, station, controller=ZeroTorque())
    add_loggers(builder, station, controller)
    parts = diagram_parts(builder.Build())
    simulator = make_simulator(parts, scenario)
    env = station.environment
    calls = 0
    evaluate = env.evaluate

    def counted(*args):
        nonlocal calls
        calls += 1
        return evaluate(*args)

    env.evaluate = counted
    start = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - start
    periods = duration_s / scenario.controller.period
    integrator = simulator.get_integrator()
    return {"us_per_period": wall / periods * 1e6, "real_time_factor": duration_s / wall,
            "steps": integrator.get_num_steps_taken() / periods,
            "derivatives": integrator.get_num_derivative_evaluations() / periods,
            "contact_evaluations": calls / periods}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="*", default=["circle_pf", "circle_force"])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"simulation floor, zero controller, {args.duration:.1f} s simulated, median of "
          f"{args.repeats} (interleaved)")
    runs: dict[str, list[dict]] = {n: [] for n in args.scenarios}
    for _ in range(args.repeats):
        for name in args.scenarios:  # interleaved: the machine's load hits both alike
            runs[name].append(floor(name, args.duration))
    print(f"{'scenario':16s} {'us/period':>10s} {'x real time':>11s} {'steps':>6s} "
          f"{'derivs':>7s} {'contact evals':>13s}  (per period)")
    for name, rs in runs.items():
        med = {k: float(np.median([r[k] for r in rs])) for k in rs[0]}
        print(f"{name:16s} {med['us_per_period']:10.0f} {med['real_time_factor']:11.2f} "
              f"{med['steps']:6.1f} {med['derivatives']:7.1f} {med['contact_evaluations']:13.1f}")


if __name__ == "__main__":
    main()
