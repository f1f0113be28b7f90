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
The 5e5 N/m run goes first and its figures are drawn (in two processes of lower priority,
mpfc_drake.plots.processes) while the others run.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
from concurrent.futures import Future
from pathlib import Path
from typing import TYPE_CHECKING

from mpfc_drake.sweep import forkserver  # no pydrake, no Dask: the rest after it started

if TYPE_CHECKING:
    from mpfc_drake.sweep import Results, RunSpec

STIFFNESSES = (5e3, 1e4, 5e4, 1e5, 5e5)  # [N/m] (Fig. 5.6)


def admittance_mass(k_env: float) -> float:
    """Table C.2: m = 2 kg for k_e in [1e3, 1e4], 1 kg for k_e in [5e4, 5e5]."""
    return 2.0 if k_env <= 1e4 else 1.0


def sweep_points() -> list[dict]:
    """One point per wall, its admittance mass coupled to k_e (not a cross product)."""
    return [{"environment.stiffness": k, "admittance.mass": admittance_mass(k)}
            for k in STIFFNESSES]


def point_overrides(point: dict) -> list[str]:
    """A point's overrides for the fork server's warm-up diagram, before anything heavier
    than the fork server is imported (the runs' own: mpfc_drake.sweep.plan.run_overrides)."""
    return [f"{k}={v:g}" for k, v in point.items()]


def direction_of(scenario):
    """The scenario's force direction d(theta) along its path (admittance.py)."""
    from mpfc_drake.admittance import ForceDirection
    from mpfc_drake.paths import make_path

    a = scenario.admittance
    return ForceDirection(make_path(scenario.path), a.direction, a.axis)


def is_stiffest(run: RunSpec) -> bool:
    return run.grid_values["environment.stiffness"] == max(STIFFNESSES)


_loaded: dict[str, tuple] = {}


def stiffest_inputs(results: Results, run: RunSpec, base: str) -> tuple:
    """The stiffest wall's (log, scenario, force direction), loaded once a figure process."""
    from mpfc_drake.config import load_scenario

    if run.run_id not in _loaded:
        scenario = load_scenario(base, run.overrides)
        _loaded[run.run_id] = results.load_log(run), scenario, direction_of(scenario)
    return _loaded[run.run_id]


def plot_stiffest(results: Results, run: RunSpec, base: str, out: Path, name: str) -> Path:
    """One of Fig. 5.7's figures (those of `simulate --plot`) of the stiffest wall's run."""
    from mpfc_drake.plots import plot_run

    k_env = run.grid_values["environment.stiffness"]
    (path,) = plot_run(*stiffest_inputs(results, run, base), out / f"k_{k_env:.0e}", [name])
    return path


def plot_fig_5_6(results: Results, base: str, out: Path, name: str) -> Path:
    """Fig. 5.6 (``name`` sweep: path and force, one row per wall) or the five forces
    overlaid (force_comparison), as OUT/NAME.png."""
    from mpfc_drake.config import load_scenario
    from mpfc_drake.plots import plot_force_comparison, plot_run_grid

    scenario = load_scenario(base, results.runs[-1].overrides)  # the same path and F_d
    direction, desired = direction_of(scenario), scenario.admittance.desired_force
    runs = [(f"k_e = {run.grid_values['environment.stiffness']:.0e} N/m",
             results.load_log(run)) for run in results.runs]
    title = f"{base}: stiffness sweep (Fig. 5.6)"
    if name == "sweep":
        path = plot_run_grid(runs, direction, desired, out / "sweep.png", ("path", "force"),
                            title=title)
    else:
        path = plot_force_comparison(runs, direction, desired, out / "force_comparison.png",
                                     title=title)
    return path


def warn_infeasible(base: str, sets: list[str]) -> None:
    """A warning for each wall whose steady contact the arm cannot hold (feasibility.py)."""
    from mpfc_drake.config import load_scenario
    from mpfc_drake.feasibility import scenario_feasibility
    from mpfc_drake.sweep.plan import run_overrides

    for _, overrides in run_overrides((), sets, None, sweep_points()):  # the runs' own
        scenario = load_scenario(base, overrides)
        report = scenario_feasibility(scenario, warn=False)
        if not report.ok:
            print(f"warning: {report.message}")


def steady_rows(results: Results, base: str) -> tuple[list[tuple], float]:
    """The table's rows (k_e, m, b, steady force, its std and error, solver failures,
    |u|/u_bound, wall time) and F_d [N]."""
    import numpy as np

    from mpfc_drake.config import load_scenario

    rows, desired = [], None
    for run in results.runs:
        row = results.rows[run.index]
        k_env = run.grid_values["environment.stiffness"]
        a = load_scenario(base, run.overrides).admittance
        desired = a.desired_force
        m, b = a.mass, 6.5 * np.sqrt(k_env * a.mass)
        rows.append((k_env, m, b, row["mean_force_last_quarter_N"],
                     row["std_force_last_quarter_N"],
                     row["mean_force_last_quarter_N"] - desired, row["solver_failures"],
                     row["max_abs_u_over_bound"], row["wall_time_s"]))
    return rows, desired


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
    # The sweep's fork server first: it imports the simulation and builds one diagram
    # (~1 s) while this process imports, checks the walls and starts Dask; run_sweep closes
    # it (also on a ConfigError), this block if run_sweep is never reached.
    server = forkserver.start(args.scenario, sets + point_overrides(sweep_points()[0]))
    try:
        from mpfc_drake.config import ConfigError, load_scenario
        from mpfc_drake.plots.names import run_figure_names
        from mpfc_drake.plots.processes import FigureProcesses
        from mpfc_drake.sweep import SweepInterrupted, run_sweep
    except BaseException:  # (ConfigError is not bound before its import succeeded)
        server.close()
        raise
    try:
        warn_infeasible(args.scenario, sets)
    except ConfigError as e:
        server.close()
        parser.exit(2, f"error: {e}\n")
    except BaseException:
        server.close()
        raise
    # The figures are drawn in two processes forked now (before Dask's threads; the fork
    # server's reply reader waits in a read of its own pipe), at a lower priority than the
    # runs, while the runs go on: Fig. 5.7 of the stiffest wall (it runs first) one figure
    # a job, then Fig. 5.6 once every run is in, sweep.png first. The objects so far are
    # frozen first: no process's collector walks them again (nor copies their pages).
    gc.freeze()
    with FigureProcesses(2, reserved=1) as figures:
        drawn: list[Future] = []
        fig_5_6: list[Future] = []  # sweep.png, force_comparison.png

        def on_row(results: Results, run: RunSpec) -> None:
            if is_stiffest(run) and results.rows[run.index]["status"] == "ok":
                scenario = load_scenario(args.scenario, run.overrides)
                drawn.extend(figures.submit(0, plot_stiffest, results, run, args.scenario,
                                            out, name) for name in run_figure_names(scenario))
            if len(results.rows) == len(results.runs) and not results.n_errors():
                # the last row: Fig. 5.6 now, while the sweep closes Dask and its server
                fig_5_6.extend(figures.submit(priority, plot_fig_5_6, results, args.scenario,
                                              out, name)
                               for priority, name in ((2, "sweep"), (1, "force_comparison")))

        try:
            # An earlier output of this script (it holds sweep.json) is replaced whole.
            results = run_sweep(args.scenario, sets=sets, points=sweep_points(), out=out,
                                workers=args.workers, overwrite=True, figure=False,
                                priority=is_stiffest, on_row=on_row, fork_server=server)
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
        rows, desired = steady_rows(results, args.scenario)
        grid, figure = (future.result() for future in fig_5_6)
        for future in drawn:
            future.result()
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
