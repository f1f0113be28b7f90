"""One interface to the run of a scenario of either arm: build, simulate, log, metrics, figures.

Every caller that runs a scenario it has loaded (the CLI's simulate and diagram, report,
mpfc_drake.testing, monte-carlo) asks :func:`stack_of` for the scenario's :class:`ArmStack`
(by ``scenario.arm``: planar or lwr7) and goes through its methods, so that no caller
branches on the arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np


@dataclass
class RunSignals:
    """What the assertions on a run read, per log row."""

    force: np.ndarray
    """Force on the tool along the pressing direction [N]."""
    path_error: np.ndarray
    """Distance of the tool from the (admittance-shifted) path [m]."""
    limit_ratio: dict[str, np.ndarray]
    """The worst joint's |value| / bound: position, velocity, torque [1]."""


class ArmStack(Protocol):
    """The run of one arm's scenarios."""

    arm: str

    def build(self, scenario, meshcat=None) -> Any:
        """The station, the controller and the loggers, built (bad input: ConfigError)."""

    def add_station(self, builder, scenario, meshcat=None, name: str = "station") -> Any:
        """The scenario's station, added to ``builder`` (named ``name``)."""

    def add_controller(self, builder, scenario, station, controller=None, admittance=None,
                       name: str = "controller") -> Any:
        """The scenario's controller block (or a script's ``controller``; ``admittance``:
        another law), added to ``builder`` and wired to ``station``."""

    def parts_of(self, diagram) -> Any:
        """The handles of a diagram a script built with add_station / add_controller /
        add_loggers."""

    def simulate(self, scenario, parts=None, progress: bool = False,
                 duration: float | None = None, meshcat=None) -> Any:
        """The run of the built ``parts`` (default: built here, with ``meshcat``) for
        ``duration`` [s] (default: the scenario's): a SimulationResult."""

    def collect_log(self, parts, context) -> dict[str, np.ndarray]:
        """The log of a run a caller advanced itself."""

    def summarize(self, log: dict, scenario, parts) -> dict:
        """summary.json's dict of the log."""

    def write_figures(self, log: dict, scenario, folder: Path, parts=None) -> list[Path]:
        """The run's PNG figures in ``folder``."""

    def signals(self, log: dict, scenario, parts) -> RunSignals:
        """What mpfc_drake.testing's assertions read."""


class DiagramStack:
    """The build and run every arm shares (mpfc_drake.assembly, mpfc_drake.station,
    mpfc_drake.runner): the station of the scenario's arm, its controller block, the
    loggers, Drake's Simulator. An arm's stack adds its log, summary and figures."""

    arm: str

    def build(self, scenario, meshcat=None):
        from mpfc_drake.assembly import make_diagram

        return make_diagram(scenario, meshcat=meshcat)

    def add_station(self, builder, scenario, meshcat=None, name: str = "station"):
        from mpfc_drake.station import add_station

        return add_station(builder, scenario, meshcat, name)

    def add_controller(self, builder, scenario, station, controller=None, admittance=None,
                       name: str = "controller"):
        from mpfc_drake.assembly import add_controller

        return add_controller(builder, scenario, station, controller, admittance, name)

    def parts_of(self, diagram):
        from mpfc_drake.runner import diagram_parts

        return diagram_parts(diagram)

    def simulate(self, scenario, parts=None, progress: bool = False,
                 duration: float | None = None, meshcat=None):
        from mpfc_drake.runner import run_built

        parts = self.build(scenario, meshcat) if parts is None else parts
        return run_built(scenario, parts, self.collect_log,
                         lambda log: self.summarize(log, scenario, parts), duration, progress)


class PlanarStack(DiagramStack):
    """The planar two-joint arm (diagram.py, simulate.py, metrics.py, plots/)."""

    arm = "planar"

    def collect_log(self, parts, context) -> dict[str, np.ndarray]:
        from mpfc_drake.runner import collect_log

        return collect_log(parts, context)

    def summarize(self, log: dict, scenario, parts) -> dict:
        from mpfc_drake.metrics import summarize

        return summarize(log, scenario, parts.direction)

    def write_figures(self, log: dict, scenario, folder: Path, parts=None) -> list[Path]:
        """plots.plot_run's figures (the force direction: the run's, else the scenario's)."""
        from mpfc_drake.plots import plot_run
        from mpfc_drake.task import make_task

        direction = make_task(scenario).direction if parts is None else parts.direction
        return plot_run(log, scenario, direction, folder)

    def signals(self, log: dict, scenario, parts) -> RunSignals:
        """The exerted force along d(theta) (4.23), the error against p~ (4.41e) and the
        ratios to controller.q_bound, v_bound, u_bound."""
        from mpfc_drake.metrics import exerted_force, path_error

        direction, c = parts.direction, scenario.controller
        ratios = {"position": np.max(np.abs(log["q"]) / np.asarray(c.q_bound), axis=1),
                  "velocity": np.max(np.abs(log["v"]) / np.asarray(c.v_bound), axis=1)}
        if np.all(np.isfinite(log["u"])):
            ratios["torque"] = np.max(np.abs(log["u"]) / np.asarray(c.u_bound), axis=1)
        return RunSignals(exerted_force(log, direction), path_error(log, direction), ratios)


class Lwr7Stack(DiagramStack):
    """The seven-joint LWR IV (lwr7/simulate.py, lwr7/metrics.py, lwr7/plots.py)."""

    arm = "lwr7"

    def collect_log(self, parts, context) -> dict[str, np.ndarray]:
        from mpfc_drake.lwr7.simulate import collect_log

        return collect_log(parts, context)

    def summarize(self, log: dict, scenario, parts) -> dict:
        from mpfc_drake.lwr7.metrics import summarize_lwr7

        return summarize_lwr7(log, scenario, parts.task, type(parts.controller).__name__)

    def write_figures(self, log: dict, scenario, folder: Path, parts=None) -> list[Path]:
        """lwr7.png (the 3-D path views, the force and its angle to the normal) and
        lwr7_criteria.png (path error, normal force against F_d, joint limit ratios)."""
        from mpfc_drake.lwr7.metrics import limit_ratios, normal_force, path_errors
        from mpfc_drake.lwr7.plots import plot_lwr7_criteria, plot_lwr7_run
        from mpfc_drake.lwr7.task import make_task

        task = make_task(scenario) if parts is None else parts.task
        folder = Path(folder)
        out = [folder / "lwr7.png", folder / "lwr7_criteria.png"]
        plot_lwr7_run(log, task.path, task.surface, out[0], title=scenario.name)
        a = scenario.admittance
        error, reference = path_errors(log, task, scenario)
        plot_lwr7_criteria(log["t"], error, normal_force(log, task),
                           a.desired_force if a.kind != "none" else 0.0,
                           limit_ratios(log, task), out[1],
                           title=f"{scenario.name}: path error against {reference}")
        return out

    def signals(self, log: dict, scenario, parts) -> RunSignals:
        """The force along the surface's outward normal, the error against p~ (4.39) and
        the ratios to the URDF's limits."""
        from mpfc_drake.lwr7.metrics import limit_ratios, normal_force, path_errors

        task = parts.task
        return RunSignals(normal_force(log, task), path_errors(log, task, scenario)[0],
                          limit_ratios(log, task))


#: arm -> its stack (the scenario's ``arm``: mpfc_drake.config.loader.SCHEMAS).
STACKS: dict[str, ArmStack] = {s.arm: s for s in (PlanarStack(), Lwr7Stack())}


def stack_of(scenario) -> ArmStack:
    """The stack that runs ``scenario`` (a planar Scenario or an Lwr7Scenario)."""
    return STACKS[scenario.arm]
