"""``mpfc-drake simulate`` of a seven-joint scenario (``arm: lwr7``): the run, its figure,
its Meshcat recording, written whole into ``--out`` (mpfc_drake.simulate.save_result)."""

from __future__ import annotations

import sys
from pathlib import Path

from mpfc_drake.config.lwr7 import Lwr7Scenario

#: The exit code of a run stopped by SIGINT (mpfc_drake.cli's).
EXIT_INTERRUPTED = 130


def write_figures(log: dict, scenario: Lwr7Scenario, task, folder: Path) -> None:
    """lwr7.png (the 3-D path views, the force and its angle to the normal) and
    lwr7_criteria.png (path error, normal force against F_d, joint limit ratios)."""
    from mpfc_drake.lwr7.metrics import limit_ratios, normal_force, path_errors
    from mpfc_drake.lwr7.plots import plot_lwr7_criteria, plot_lwr7_run

    plot_lwr7_run(log, task.path, task.surface, folder / "lwr7.png", title=scenario.name)
    a = scenario.admittance
    error, reference = path_errors(log, task, scenario)
    plot_lwr7_criteria(log["t"], error, normal_force(log, task),
                       a.desired_force if a.kind != "none" else 0.0, limit_ratios(log, task),
                       folder / "lwr7_criteria.png",
                       title=f"{scenario.name}: path error against {reference}")


def simulate_lwr7_command(args, scenario: Lwr7Scenario) -> int:
    """Run ``scenario`` with the simulate command's ``args`` (out, overwrite, plot,
    meshcat); print summary.json's text. Bad input raises ConfigError before any output."""
    from mpfc_drake.lwr7.simulate import build_lwr7_diagram, simulate_lwr7
    from mpfc_drake.simulate import check_out_dir, dumps_summary, save_result

    check_out_dir(args.out, args.overwrite)
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    parts = build_lwr7_diagram(scenario, meshcat=meshcat)
    result = simulate_lwr7(scenario, parts)
    extra = {}
    if meshcat is not None:
        extra["meshcat.html"] = meshcat.StaticHtml().encode()
    writers = []
    if args.plot and len(result.log["t"]) >= 2:
        writers.append(lambda d: write_figures(result.log, scenario, parts.task, d))
    out = save_result(result, scenario, args.out, extra, writers, overwrite=args.overwrite)
    print(dumps_summary(result.summary))
    failures = result.summary.get("solver_failures")
    if failures:
        print(f"warning: degraded run: {failures} NMPC solver failures (fallbacks) in "
              f"{result.summary['steps']} samples", file=sys.stderr)
    if result.summary.get("interrupted"):
        t = float(result.log["t"][-1]) if len(result.log["t"]) else 0.0
        print(f"interrupted at t = {t:.3f} s: wrote the log so far to {out}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"wrote {out}", file=sys.stderr)
    return 0
