"""Stiffness sweep of the thesis's Fig. 5.6: 10 N normal on the circle (circle_force) against
walls of k_e = 5e3, 1e4, 5e4, 1e5, 5e5 N/m with the zero-stiffness admittance, m = 2 kg for
k_e <= 1e4 and 1 kg above (Table C.2), b = 6.5 sqrt(k_e m) (the damping rule, zeta = 3.25).

    python examples/stiffness_sweep.py --solver snopt --duration 3.0 --out out/stiffness_sweep

Figures: OUT/sweep.png (Fig. 5.6: one row per stiffness, the Cartesian path with the updated
path on the left, the applied force on the right), OUT/force_comparison.png (the five forces
overlaid), and OUT/k_5e+05/*.png (Fig. 5.7: states, inputs and parameters of the 5e5 N/m run,
the figures of `simulate --plot`). Prints the steady force (mean over the last quarter of each
run) and its error against F_d.

The five runs are one ``run_sweep`` (mpfc_drake.sweep), in parallel (``--workers``): each
run's log.npz, summary.json and scenario.yaml are in OUT/runs/run000 .. run004 (k_e in the
order above), their metrics in OUT/results.csv. An earlier OUT of this script is replaced.
The 5e5 N/m run goes first and its figures are drawn (in a thread) while the others run.
"""

import argparse
import gc
import json
import sys
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.feasibility import scenario_feasibility
from mpfc_drake.paths import make_path
from mpfc_drake.sweep import Results, RunSpec, SweepInterrupted, run_sweep

STIFFNESSES = (5e3, 1e4, 5e4, 1e5, 5e5)  # [N/m] (Fig. 5.6)


def admittance_mass(k_env: float) -> float:
    """Table C.2: m = 2 kg for k_e in [1e3, 1e4], 1 kg for k_e in [5e4, 5e5]."""
    return 2.0 if k_env <= 1e4 else 1.0


def sweep_points() -> list[dict]:
    """One point per wall, its admittance mass coupled to k_e (not a cross product)."""
    return [{"environment.stiffness": k, "admittance.mass": admittance_mass(k)}
            for k in STIFFNESSES]


def direction_of(scenario) -> ForceDirection:
    a = scenario.admittance
    return ForceDirection(make_path(scenario.path), a.direction, a.axis)


def is_stiffest(run: RunSpec) -> bool:
    return run.grid_values["environment.stiffness"] == max(STIFFNESSES)


def plot_stiffest(results: Results, run: RunSpec, base: str, out: Path) -> None:
    """Fig. 5.7: the figures of `simulate --plot` of the stiffest wall's run."""
    from mpfc_drake.plots import plot_run  # matplotlib: not before the runs start

    scenario = load_scenario(base, run.overrides)
    k_env = run.grid_values["environment.stiffness"]
    plot_run(results.load_log(run), scenario, direction_of(scenario), out / f"k_{k_env:.0e}")


def common_overrides(solver: str, duration: float) -> list[str]:
    # admittance.damping stays unset: b = 2 zeta sqrt(k m) with k = environment.stiffness.
    return ["admittance.kind=zero_stiffness", f"controller.solver={solver}",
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
    parser.add_argument("--workers", type=int, default=None,
                        help="parallel runs (default: the number of CPUs)")
    args = parser.parse_args()
    if args.duration <= 0:
        parser.error(f"--duration: must be > 0, got {args.duration}")
    out = Path(args.out)
    sets = common_overrides(args.solver, args.duration) + args.set
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="figures") as drawing:
        # Fig. 5.7 of the stiffest wall, drawn while the other runs go on; leaving this
        # block (done, failed, interrupted) waits for it: a figure is never cut short
        fig_5_7: list[Future] = []

        def on_row(results: Results, run: RunSpec) -> None:
            if is_stiffest(run) and results.rows[run.index]["status"] == "ok":
                fig_5_7.append(drawing.submit(plot_stiffest, results, run, args.scenario, out))

        try:
            for point in sweep_points():
                scenario = load_scenario(args.scenario,
                                         sets + [f"{k}={v:g}" for k, v in point.items()])
                report = scenario_feasibility(scenario, warn=False)
                if not report.ok:
                    print(f"warning: {report.message}")
            # An earlier output of this script (it holds sweep.json) is replaced whole.
            results = run_sweep(args.scenario, sets=sets, points=sweep_points(), out=out,
                                workers=args.workers, overwrite=True, figure=False,
                                priority=is_stiffest, on_row=on_row)
        except ConfigError as e:
            parser.exit(2, f"error: {e}\n")
        except SweepInterrupted as e:
            parser.exit(130, f"interrupted: {out / 'results.csv'} keeps "
                             f"{len(e.results.rows)} finished runs\n")
        failed = [r for r in results.rows.values() if r["status"] != "ok"]
        for row in failed:
            print(f"{row['run_id']}: {row['error']}", file=sys.stderr)
        if (any("ModuleNotFoundError" in r["error"] for r in failed)
                and args.solver == "rti"):
            parser.exit(2, "error: controller.solver rti is not available; run with "
                           "--solver snopt\n")
        if failed:
            parser.exit(1, f"error: {len(failed)} of {len(results.runs)} runs failed\n")
        from mpfc_drake.plots import plot_force_comparison, plot_run_grid

        runs, rows, direction, desired = [], [], None, None
        for run in results.runs:
            row, log = results.rows[run.index], results.load_log(run)
            k_env = run.grid_values["environment.stiffness"]
            scenario = load_scenario(args.scenario, run.overrides)
            a = scenario.admittance
            direction = direction_of(scenario)
            desired = a.desired_force
            runs.append((f"k_e = {k_env:.0e} N/m", log))
            m, b = a.mass, 6.5 * np.sqrt(k_env * a.mass)
            rows.append((k_env, m, b, row["mean_force_last_quarter_N"],
                         row["std_force_last_quarter_N"],
                         row["mean_force_last_quarter_N"] - desired, row["solver_failures"],
                         row["max_abs_u_over_bound"], row["wall_time_s"]))
        for drawn in fig_5_7:  # matplotlib in one thread at a time
            drawn.result()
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
    gc.freeze()  # the interpreter's exit then skips a last walk over every object (0.35 s)


if __name__ == "__main__":
    main()
