"""Run a seven-joint scenario: the station, the controller, the loggers, the run.

    controller --u--> Lwr7Station (FRI + plant + SurfaceContact + force_sensor + estimator)
        ^                                                                                 |
        +------------------------ estimated_state, measured_force ------------------------+

The diagram is the station (lwr7/station.py) and the scenario's controller block wired to its
ports by name (diagram.connect_controller: ``estimated_state``, ``measured_force`` and a
script's ``state`` <- the station's ports of the same name, ``u`` -> its u), plus the planar
diagram's loggers (diagram.add_loggers: one VectorLogSink of every signal, every controller
period) and, with Meshcat, the arm (MeshcatVisualizer) and the task's scene
(systems/meshcat_scene.py). The start is the default context: the arm at rest at the task's q0
(lwr7/task.py).

The log (log.npz) is either arm's (mpfc_drake/log.py): q, v, v_est, u (T, 7), y,
f_contact, f_measured (T, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.systems.framework import Diagram, DiagramBuilder, System

from mpfc_drake.admittance import Admittance
from mpfc_drake.assembly import LoggedSignal, add_loggers, connect_controller
from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.feasibility import (
    SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
    SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO,
    check_delayed_contact,
    check_start_contact,
)
from mpfc_drake.log import collect_log
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.lwr7.task import Lwr7Task, make_task
from mpfc_drake.metrics import force_is_asked, summarize
from mpfc_drake.randomization import JOINT_OFFSET_KEY
from mpfc_drake.runner import SimulationResult, named_parts, run_built

#: A seven-joint run's result: the planar one's fields (its ``parts``: Lwr7Parts).
Lwr7Result = SimulationResult


@dataclass
class Lwr7Parts:
    """Handles into a built seven-joint diagram."""

    diagram: Diagram
    station: Lwr7Station
    controller: System
    task: Lwr7Task
    loggers: dict[str, LoggedSignal]
    """diagram.add_loggers' signals of the station and the controller."""

    @property
    def meshcat_visualizer(self):
        """The station's MeshcatVisualizer of the arm (None without Meshcat)."""
        return self.station.meshcat_visualizer


def add_lwr7_station(builder: DiagramBuilder, scenario: Lwr7Scenario, meshcat=None,
                     name: str = "station", task: Lwr7Task | None = None) -> Lwr7Station:
    """Add the scenario's :class:`Lwr7Station` to ``builder`` (named ``name``) and return it,
    with the handles the builders and simulate read: ``scenario``, ``task`` (default: the
    scenario's, lwr7/task.py) and ``theta0``."""
    task = make_task(scenario) if task is None else task
    station = builder.AddNamedSystem(name, Lwr7Station(
        task.surface, scenario.environment, q0=task.q0, tool_length=scenario.robot.tool_length,
        plant_config=scenario.simulation.plant, meshcat=meshcat,
        period_s=scenario.controller.period, force_sensor=scenario.force_sensor,
        velocity_estimator=scenario.velocity_estimator, faults=scenario.faults,
        initial_q_offset=scenario.randomization.get(JOINT_OFFSET_KEY), scenario=scenario))
    station.scenario, station.task, station.theta0 = scenario, task, task.theta0
    return station


def add_lwr7_controller(builder: DiagramBuilder, scenario: Lwr7Scenario,
                        station: Lwr7Station, controller: System | None = None,
                        admittance: Admittance | None = None, name: str = "controller"
                        ) -> System:
    """Add the controller to ``builder`` (named ``name``) and wire it to ``station``
    (diagram.connect_controller). ``controller``: a script's own System instead of the
    scenario's NMPC block; ``admittance``: that block with another admittance law. Bad input
    raises ConfigError here, before the block's model is compiled."""
    if controller is not None and admittance is not None:
        raise ValueError("add_controller: give a controller or an admittance, not both")
    built = controller is None
    if controller is None:
        from mpfc_drake.lwr7.controller import make_lwr7_nmpc, ocp_settings
        from mpfc_drake.lwr7.direction import force_direction

        task = station.task
        check_start_contact(station.environment, task.q0, ocp_settings(scenario, task).u_bound)
        if task.surface is not None and force_is_asked(scenario):
            check_delayed_contact(scenario.environment, scenario.force_sensor.delay_steps,
                                  scenario.controller.period, task.robot, task.q0,
                                  force_direction(scenario, task.path)(task.theta0),
                                  scenario.admittance.desired_force,
                                  SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
                                  SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO)
        controller = make_lwr7_nmpc(scenario, task, admittance)  # controller.kind nmpc
        controller.solver_failure_windows = scenario.fault_windows("solver_failure")
    controller.set_name(name)
    builder.AddSystem(controller)
    connect_controller(builder, station, controller)
    if built:  # the scenario's block: the assumed stiffness drawn in the context, if it is
        from mpfc_drake.systems.scenario_draws import follow_drawn_stiffness

        follow_drawn_stiffness(controller, scenario, station.scenario_draws, lambda port:
                               builder.Connect(station.GetOutputPort("scenario_draws"), port))
    return controller


def build_lwr7_diagram(scenario: Lwr7Scenario, controller: System | None = None,
                       meshcat=None, task: Lwr7Task | None = None) -> Lwr7Parts:
    """The station, ``controller`` (default: the scenario's block) and the loggers, built;
    with ``meshcat``, the arm and the task's scene too. Bad input raises ConfigError here,
    before anything runs."""
    builder = DiagramBuilder()
    station = add_lwr7_station(builder, scenario, meshcat, task=task)
    task = station.task
    controller = add_lwr7_controller(builder, scenario, station, controller)
    period = scenario.controller.period
    loggers = add_loggers(builder, station, controller, one_sink=True, period_s=period)
    if meshcat is not None:
        from mpfc_drake.lwr7.meshcat_scene import add_lwr7_scene

        add_lwr7_scene(builder, station, meshcat, task.path, task.surface,
                       publish_period_sec=max(1, round(1 / 30 / period)) * period)
    diagram = builder.Build()
    diagram.set_name(f"mpfc_drake:{scenario.name}")
    return Lwr7Parts(diagram, station, controller, task, loggers)


def lwr7_parts(diagram: Diagram) -> Lwr7Parts:
    """The handles of a diagram a script built with add_station / add_controller /
    add_loggers (simulate.named_parts: the systems named station, controller, log_*)."""
    station, controller, loggers = named_parts(diagram)
    return Lwr7Parts(diagram, station, controller, station.task, loggers)


def simulate_lwr7(scenario: Lwr7Scenario, parts: Lwr7Parts | None = None,
                  duration: float | None = None, progress: bool = False,
                  meshcat=None) -> Lwr7Result:
    """Run ``duration`` [s] (default scenario.duration_s) of the built ``parts`` (default:
    the scenario's diagram) and return the log and its metrics. The first SIGINT (or signal
    of the command's InterruptSignals) stops the run at a step and keeps the log so far
    (summary ``interrupted``). ``progress``: a progress bar on stderr; ``meshcat``: the
    diagram built here with the arm and the task's scene in it."""
    parts = build_lwr7_diagram(scenario, meshcat=meshcat) if parts is None else parts
    return run_built(scenario, parts, collect_log, lambda log: summarize(
        log, scenario, parts.task, type(parts.controller).__name__), duration, progress)
