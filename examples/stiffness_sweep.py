"""Stiffness sweep of the thesis's Fig. 5.6: 10 N normal on the circle (circle_force) against
walls of k_e = 5e3, 1e4, 5e4, 1e5, 5e5 N/m with the zero-stiffness admittance, m = 2 kg for
k_e <= 1e4 and 1 kg above (Table C.2), b = 6.5 sqrt(k_e m) (the damping rule, zeta = 3.25).

    python examples/stiffness_sweep.py --solver snopt --duration 3.0 --out out/stiffness_sweep

Figures: OUT/sweep.png (Fig. 5.6: one row per stiffness, the Cartesian path with the updated
path on the left, the applied force on the right), OUT/force_comparison.png (the five forces
overlaid), and OUT/k_5e+05/*.png (Fig. 5.7: states, inputs and parameters of the 5e5 N/m run,
the figures of `simulate --plot`). Prints the steady force (mean over the last quarter of each
run) and its error against F_d.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from mpfc_drake.config import load_scenario
from mpfc_drake.feasibility import scenario_feasibility
from mpfc_drake.plots import plot_force_comparison, plot_run, plot_run_grid
from mpfc_drake.simulate import save_result, simulate

STIFFNESSES = (5e3, 1e4, 5e4, 1e5, 5e5)  # [N/m] (Fig. 5.6)


def admittance_mass(k_env: float) -> float:
    """Table C.2: m = 2 kg for k_e in [1e3, 1e4], 1 kg for k_e in [5e4, 5e5]."""
    return 2.0 if k_env <= 1e4 else 1.0


def overrides_for(k_env: float, solver: str, duration: float) -> list[str]:
    # admittance.damping stays unset: b = 2 zeta sqrt(k m) with k = environment.stiffness.
    return [f"environment.stiffness={k_env:g}", f"admittance.mass={admittance_mass(k_env):g}",
            "admittance.kind=zero_stiffness", f"controller.solver={solver}",
            f"simulation.duration={duration:g}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="rti", choices=("rti", "snopt", "ipopt"),
                        help="NMPC solver (default rti; snopt ~20 ms, ipopt ~0.6 s per 3 ms step)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time [s]")
    parser.add_argument("--scenario", default="circle_force", help="base scenario")
    parser.add_argument("--out", default="out/stiffness_sweep", help="output folder")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="extra override for every run (repeatable)")
    args = parser.parse_args()
    if args.duration <= 0:
        parser.error(f"--duration: must be > 0, got {args.duration}")
    out = Path(args.out)

    runs, rows, direction, desired = [], [], None, None
    for k_env in STIFFNESSES:
        scenario = load_scenario(args.scenario,
                                 overrides_for(k_env, args.solver, args.duration) + args.set)
        report = scenario_feasibility(scenario, warn=False)
        if not report.ok:
            print(f"warning: {report.message}")
        try:
            result = simulate(scenario, progress=True)
        except ModuleNotFoundError as e:
            if args.solver == "rti":
                parser.exit(2, f"error: controller.solver rti is not available ({e}); "
                               "run with --solver snopt\n")
            raise
        label = f"k_e = {k_env:.0e} N/m"
        run_dir = save_result(result, scenario, out / f"k_{k_env:.0e}")
        if k_env == max(STIFFNESSES):  # Fig. 5.7: the states of the stiffest wall
            plot_run(result.log, scenario, result.parts.direction, run_dir)
        runs.append((label, result.log))
        direction, desired = result.parts.direction, scenario.admittance.desired_force
        s = result.summary
        m, b = scenario.admittance.mass, 6.5 * np.sqrt(k_env * scenario.admittance.mass)
        rows.append((k_env, m, b, s["mean_force_last_quarter_N"], s["std_force_last_quarter_N"],
                     s["mean_force_last_quarter_N"] - desired, s["solver_failures"],
                     s["max_abs_u_over_bound"], result.wall_time_s))

    figure = plot_force_comparison(runs, direction, desired, out / "force_comparison.png",
                                   title=f"{args.scenario}: stiffness sweep (Fig. 5.6)")
    grid = plot_run_grid(runs, direction, desired, out / "sweep.png", ("path", "force"),
                         title=f"{args.scenario}: stiffness sweep (Fig. 5.6)")
    print(f"\n{'k_e [N/m]':>10} {'m [kg]':>7} {'b [N s/m]':>10} {'F steady [N]':>13} "
          f"{'std [N]':>8} {'error [N]':>10} {'error [%]':>10} {'fails':>6} {'|u|/ub':>7} "
          f"{'wall [s]':>9}")
    for k_env, m, b, f, sd, err, fails, ub, wall in rows:
        print(f"{k_env:10.0e} {m:7.1f} {b:10.1f} {f:13.4f} {sd:8.4f} {err:10.4f} "
              f"{100 * err / desired:10.3f} {fails:6d} {ub:7.3f} {wall:9.1f}")
    (out / "steady_forces.json").write_text(json.dumps(
        [{"k_env": r[0], "mass": r[1], "damping": r[2], "steady_force_N": r[3],
          "std_N": r[4], "error_N": r[5]} for r in rows], indent=2) + "\n")
    print(f"wrote {grid}, {figure} and {out / f'k_{max(STIFFNESSES):.0e}'}/*.png")


if __name__ == "__main__":
    main()
