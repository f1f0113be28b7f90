"""The names of a run's figures (file names without .png), without importing matplotlib:
a program can share a run's figures out among processes before any of them draws."""

from __future__ import annotations

from mpfc_drake.config import Scenario

RUN_FIGURES = ("path", "force", "stiffness", "torques", "timing_law", "joints",
               "computation_time", "path_error")
"""Every figure ``plots.plot_run`` draws of a planar task, in its order."""
SPACE_FIGURES = ("lwr7", "lwr7_criteria")
"""The figures ``plots.plot_run`` draws of a task in space (the seven-joint scenarios')."""


def run_figure_names(scenario: Scenario) -> list[str]:
    """The figures ``plots.plot_run`` draws for ``scenario``: force.png only with an
    environment, stiffness.png only with a time-varying stiffness; SPACE_FIGURES for a task
    in space."""
    if scenario.arm == "lwr7":  # the seven-joint scenarios' tasks are 3-D
        return list(SPACE_FIGURES)
    env = scenario.environment
    return [name for name in RUN_FIGURES
            if (name != "force" or env.kind != "none")
            and (name != "stiffness" or (env.kind != "none" and env.stiffness_amplitude > 0.0))]
