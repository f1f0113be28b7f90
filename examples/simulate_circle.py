"""Simulate a scenario (default: the impedance baseline on the thesis's circle), save the run
and plot it like the thesis's Fig. 5.2 / 5.4.

    python examples/simulate_circle.py --duration 1.0 --out /tmp/plots_demo
"""

import argparse
import json

from mpfc_drake.config import load_scenario
from mpfc_drake.plots import plot_run
from mpfc_drake.simulate import save_result, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="impedance_circle",
                        help="a scenario name (diagrams/NAME.yaml) or a .yaml path")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time [s] (default: the scenario's)")
    parser.add_argument("--out", default="out/simulate_circle", help="output folder")
    args = parser.parse_args()
    if args.duration is not None and args.duration <= 0:
        parser.error(f"--duration: must be > 0, got {args.duration}")

    scenario = load_scenario(args.scenario)
    if args.duration is not None:
        scenario.simulation.duration = args.duration
    result = simulate(scenario)
    out = save_result(result, scenario, args.out)
    figures = plot_run(result.log, scenario, result.parts.direction, out)
    print(json.dumps(result.summary, indent=2))
    print(f"wrote {out}: log.npz, summary.json, scenario.yaml, "
          + ", ".join(p.name for p in figures))


if __name__ == "__main__":
    main()
