"""Run a scenario of either arm: build its diagram, simulate with Drake's Simulator, return
the log and the summary (the run itself, the simulator and the writing of a run's folder:
mpfc_drake/runner.py)."""

from __future__ import annotations

from pydrake.systems.framework import Diagram

from mpfc_drake.config import Scenario
from mpfc_drake.runner import SimulationResult, named_parts, save_result
from mpfc_drake.stack import stack_of

__all__ = ["SimulationResult", "save_result", "simulate"]


def simulate(scenario: Scenario | Diagram, duration: float | None = None,
             progress: bool = False, meshcat=None, parts=None) -> SimulationResult:
    """Simulate for ``duration`` seconds (default: the scenario's duration_s, the whole path
    unless simulation.duration is set) either a scenario of either arm (its diagram is built
    here, with ``meshcat``) or a diagram a script built with add_station / add_controller /
    add_loggers (its station holds the scenario). The scenario's arm picks the run
    (mpfc_drake.stack)."""
    if isinstance(scenario, Diagram):
        if meshcat is not None:
            raise ValueError("simulate(diagram): add Meshcat to the station (add_station)")
        diagram, scenario = scenario, named_parts(scenario)[0].scenario
        parts = stack_of(scenario).parts_of(diagram)
    return stack_of(scenario).simulate(scenario, parts, progress, duration, meshcat)
