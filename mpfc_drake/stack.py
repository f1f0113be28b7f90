"""One interface to the run of a scenario of either arm: build, simulate, log, metrics, figures.

Every caller that runs a scenario it has loaded (the CLI's simulate and diagram, report,
mpfc_drake.testing, monte-carlo) asks :func:`stack_of` for the scenario's :class:`DiagramStack`
(by ``scenario.arm``: planar or lwr7) and goes through its methods, so that no caller
branches on the arm.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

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


class DiagramStack:
    """The run every arm shares: the station of the scenario's arm, its controller block and
    the loggers (mpfc_drake.assembly, mpfc_drake.station), Drake's Simulator
    (mpfc_drake.runner), and the log, summary, figures and signals (mpfc_drake.log,
    metrics, plots), measured on the run's task (:meth:`measured_task`: a planar task's
    ForceDirection, a 3-D task)."""

    arm: str

    def task_measure(self, task):
        """What mpfc_drake.metrics measures a run of ``task`` on."""
        raise NotImplementedError

    def measured_task(self, scenario, parts=None):
        """What mpfc_drake.metrics measures a run on (the run's task, else the scenario's)."""
        from mpfc_drake.task import scenario_task

        return self.task_measure(scenario_task(scenario) if parts is None else parts.task)

    def build(self, scenario, meshcat=None):
        from mpfc_drake.assembly import make_diagram

        return make_diagram(scenario, meshcat=meshcat)

    def parts_of(self, diagram):
        from mpfc_drake.runner import diagram_parts

        return diagram_parts(diagram)

    def simulate(self, scenario, parts=None, progress: bool = False,
                 duration: float | None = None, meshcat=None):
        from mpfc_drake.runner import run_built

        parts = self.build(scenario, meshcat) if parts is None else parts
        return run_built(scenario, parts, self.collect_log,
                         lambda log: self.summarize(log, scenario, parts), duration, progress)

    def collect_log(self, parts, context) -> dict[str, np.ndarray]:
        from mpfc_drake.log import collect_log

        return collect_log(parts, context)

    def summarize(self, log: dict, scenario, parts) -> dict:
        from mpfc_drake.metrics import summarize

        return summarize(log, scenario, self.measured_task(scenario, parts),
                         type(parts.controller).__name__)

    def summarize_task(self, log: dict, scenario, task, controller: str = "") -> dict:
        """metrics.summarize of a run of ``task`` (the scenario's task.Task or Lwr7Task)
        outside a diagram (the LCM loop's), ``controller`` the block's name."""
        from mpfc_drake.metrics import summarize

        return summarize(log, scenario, self.task_measure(task), controller)

    def write_figures(self, log: dict, scenario, folder: Path, parts=None) -> list[Path]:
        """plots.plot_run's figures."""
        from mpfc_drake.plots import plot_run

        return plot_run(log, scenario, self.measured_task(scenario, parts), folder)

    def signals(self, log: dict, scenario, parts) -> RunSignals:
        """metrics.run_signals: the force along the pressing direction, the path error and
        the worst joint's ratios to its bounds."""
        from mpfc_drake.metrics import run_signals

        return RunSignals(*run_signals(log, scenario, self.measured_task(scenario, parts)))


class PlanarStack(DiagramStack):
    """The planar configuration of the arm (joints 2 and 4)."""

    arm = "planar"

    def task_measure(self, task):
        """The force direction d(theta) of the task (4.23)."""
        return task.direction


class Lwr7Stack(DiagramStack):
    """The seven joints of the arm."""

    arm = "lwr7"

    def task_measure(self, task):
        """The 3-D task itself (mpfc_drake.task)."""
        return task


#: arm -> its stack (the scenario's ``arm``: a name of config.schema.ARM_JOINTS).
STACKS: dict[str, DiagramStack] = {s.arm: s for s in (PlanarStack(), Lwr7Stack())}


def stack_of(scenario) -> DiagramStack:
    """The stack that runs ``scenario`` (by its arm)."""
    return STACKS[scenario.arm]
