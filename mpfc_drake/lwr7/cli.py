"""``mpfc-drake simulate`` of a seven-joint scenario (``arm: lwr7``): its run and its figures;
mpfc_drake.cli writes them, with the Meshcat recording, whole into ``--out``."""

from __future__ import annotations

from pathlib import Path

from mpfc_drake.config.lwr7 import Lwr7Scenario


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


def run_lwr7(scenario: Lwr7Scenario, meshcat=None, progress: bool = False):
    """The seven-joint part of ``mpfc-drake simulate`` (mpfc_drake.cli): the run and its
    figures' writer (write_figures). Bad input raises ConfigError before the run.
    ``progress``: a progress bar on stderr."""
    from mpfc_drake.lwr7.simulate import build_lwr7_diagram, simulate_lwr7

    parts = build_lwr7_diagram(scenario, meshcat=meshcat)
    result = simulate_lwr7(scenario, parts, progress=progress)
    return result, lambda folder: write_figures(result.log, scenario, parts.task, folder)
