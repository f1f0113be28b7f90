"""Fig. 5.10 and delay compensation (Sec. 2.3.2): force with a delayed sensor, with and
without compensation; prints the steady mean and the chattering (std). Figures:
OUT/delay_panels.png (Fig. 5.10: one row per run, measured | applied force) and
OUT/delay_compensation.png (all applied forces overlaid).

    python examples/delay_compensation.py --delays 5 10 --duration 4 --out out/delay
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.plots import plot_force_comparison, plot_run_grid
from mpfc_drake.simulate import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, nargs="+", default=[5, 10])
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default="out/delay_compensation")
    args = ap.parse_args()
    runs, direction, desired = [], None, None
    print(f"{'delay':>5s} {'compensated':>11s} {'mean last 1 s [N]':>18s} "
          f"{'std last 1 s [N]':>17s}")
    for delay in args.delays:
        for comp in (False, True):
            scenario = load_scenario("force_delay", [f"force_sensor.delay_steps={delay}",
                                                     f"controller.delay_compensation={comp}",
                                                     *args.set])
            result = simulate(scenario, duration=args.duration)
            direction, desired = result.parts.direction, scenario.admittance.desired_force
            f = exerted_force(result.log, direction)
            last = result.log["t"] >= result.log["t"][-1] - 1.0
            print(f"{delay:5d} {str(comp):>11s} {np.mean(f[last]):18.5f} {np.std(f[last]):17.3e}")
            runs.append((f"delay {delay}{' + compensation' if comp else ''}", result.log))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_force_comparison(runs, direction, desired, out / "delay_compensation.png")
    plot_run_grid(runs, direction, desired, out / "delay_panels.png", ("measured", "force"),
                  title="force_delay: measured and applied force (Fig. 5.10)")
    print(f"wrote {out / 'delay_panels.png'} and {out / 'delay_compensation.png'}")


if __name__ == "__main__":
    main()
