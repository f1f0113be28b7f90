"""Build the Drake Diagram of a scenario of either arm: the thesis's block diagram, every
arrow a named port.

    controller --u--> [station: plant (+ FRI g(q)) -> environment -> force_sensor, estimator]
        ^                                               estimated_state | measured_force
        +-------------------------------------------------------------+

Scripts compose it the Drake way, in their own builder::

    builder = DiagramBuilder()
    station = add_station(builder, scenario)          # mpfc_drake/station.py
    controller = add_controller(builder, scenario, station)
    loggers = add_loggers(builder, station, controller)
    diagram = builder.Build()                          # Simulator(diagram) starts at q0, theta0

and :func:`make_diagram` is just that (plus Meshcat when asked). The arm's own parts are
the station's (robot.Arm), the controller block's (:func:`scenario_controller`) and the
task's Meshcat scene (:func:`add_scene`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem, System
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink

from mpfc_drake.admittance import Admittance, make_admittance
from mpfc_drake.config import Scenario
from mpfc_drake.feasibility import (
    CONTACT_MODE_NYQUIST_RATIO,
    SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
    SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO,
    check_delayed_contact,
    check_friction_step,
    check_start_contact,
    force_feasibility,
)
from mpfc_drake.metrics import force_is_asked
from mpfc_drake.robot import PLANAR_ARM
from mpfc_drake.station import Station, add_station
from mpfc_drake.systems.controller_base import ControllerBase
from mpfc_drake.systems.impedance import ImpedanceController
from mpfc_drake.task import Lwr7Task, Task

if TYPE_CHECKING:
    from mpfc_drake.ocp.problem import OcpSettings

#: Logged signals: name -> (block, output port); block "station" is the station's exported
#: port. Users' scripts read these names.
LOGGED = {
    "state": ("station", "state"),
    "x_est": ("station", "estimated_state"),
    "u": ("controller", "u"),
    "reference": ("controller", "reference"),
    "diagnostics": ("controller", "diagnostics"),
    "y": ("station", "tool_position"),
    "f_contact": ("station", "contact_force"),
    "f_measured": ("station", "measured_force"),
}
#: Logged only when the block exists (admittance.kind adaptive).
LOGGED_OPTIONAL = {
    "k_hat": ("stiffness_estimator", "stiffness"),
    "s_hat": ("stiffness_estimator", "surface_position"),
}


@dataclass
class DiagramParts:
    """Handles into a built diagram of either arm: its station, controller and loggers, and
    the station's ``task`` (task.Task or task.Lwr7Task), ``plant``, ``robot`` (the
    task's Pinocchio model), ``path``, ``direction`` (the planar task's d(theta), (4.23)),
    start ``q0`` [rad] / ``theta0`` and ``meshcat_visualizer`` (None without Meshcat)."""

    diagram: Diagram
    station: Station
    controller: System
    loggers: dict[str, VectorLogSink | LoggedSignal]

    task = property(lambda self: self.station.task)
    plant = property(lambda self: self.station.plant)
    robot = property(lambda self: self.station.task.robot)
    path = property(lambda self: self.station.task.path)
    direction = property(lambda self: self.station.task.direction)
    q0 = property(lambda self: self.station.q0)
    theta0 = property(lambda self: self.station.theta0)
    meshcat_visualizer = property(lambda self: self.station.meshcat_visualizer)


def make_controller(scenario: Scenario, task: Task | Lwr7Task,
                    initial_theta: float = 0.0, admittance: Admittance | None = None, q0=None,
                    settings: OcpSettings | None = None) -> ControllerBase:
    """The controller block the scenario (either arm) names; all share ControllerBase's
    ports.

    ``initial_theta`` is the timing law's start theta0 (the default context's);
    ``admittance`` replaces the scenario's admittance law (NMPC and feedback linearization);
    ``q0`` [rad]: the start at rest, at which an NMPC block solves its first OCP now
    (NmpcController.warm_start), so the first sample starts warm; ``settings``: the NMPC's
    OCP settings (OcpSettings.from_scenario), if the caller has them.
    """
    c = scenario.controller
    robot_ctrl, direction, path = task.robot_model, task.direction, task.path
    friction = task.model_friction
    if c.kind == "impedance":
        force = scenario.admittance.desired_force if scenario.environment.kind != "none" else 0.0
        return ImpedanceController(
            robot_ctrl, direction, force, c.period, c.u_bound, c.impedance_stiffness,
            c.impedance_damping_ratio, c.impedance_mass, c.impedance_force_gain, c.path_speed,
            path.theta_max, friction, initial_theta)
    if c.kind == "feedback_linearization":
        from mpfc_drake.systems.feedback_linearization import FeedbackLinearizationController

        if admittance is None and scenario.environment.kind != "none":
            admittance = make_admittance(scenario)
        return FeedbackLinearizationController(
            robot_ctrl, direction, admittance, c.period, c.u_bound, c.impedance_stiffness,
            c.impedance_damping_ratio, c.impedance_mass, c.path_speed, path.theta_max,
            scenario.admittance.gamma_bounds, friction, initial_theta)
    if c.kind == "predictive_impedance":
        from mpfc_drake.systems.predictive_impedance import make_predictive_impedance

        block = make_predictive_impedance(scenario, task, initial_theta)
    else:
        from mpfc_drake.ocp.problem import PathFollowingOcp
        from mpfc_drake.systems.nmpc import NmpcController
        from mpfc_drake.systems.nmpc_settings import nmpc_settings

        if scenario.admittance.kind == "adaptive":
            from mpfc_drake.systems.adaptive_nmpc import (
                AdaptiveNmpcController as NmpcController,
            )
        ocp = PathFollowingOcp.from_scenario(scenario, friction, task, admittance, settings)
        block = NmpcController(ocp, nmpc_settings(scenario, initial_theta))
    if q0 is not None:
        block.warm_start(q0)
    return block


#: The delayed contact's limits of each arm (check_delayed_contact's nyquist_ratio and
#: undelayed_ratio): the planar defaults; the seven-joint arm's light wrist.
CONTACT_MODE_RATIOS = {
    "planar": (CONTACT_MODE_NYQUIST_RATIO, None),
    "lwr7": (SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
             SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO)}


def scenario_controller(scenario, station: Station, admittance: Admittance | None = None
                        ) -> System:
    """The scenario's controller block for ``station`` (either arm; ``admittance``: another
    law), after the checks that refuse or warn before anything is compiled: the model's
    friction step, the start's contact, the force the torque bounds can deliver (the planar
    path's inverse kinematics) and the delayed contact's stability."""
    task, c = station.task, scenario.controller
    check_friction_step(task.robot_model, station.q0, task.model_friction,
                        c.period / c.integrator_substeps)
    settings = None
    if c.kind == "nmpc":
        from mpfc_drake.ocp.problem import OcpSettings

        settings = OcpSettings.from_scenario(scenario, task)
    if station.arm is PLANAR_ARM:  # before the run: can the torque bounds press F_d?
        force_feasibility(scenario, task.robot_model, task.path, task.direction)
    u_bound = c.u_bound if settings is None else settings.u_bound
    check_start_contact(station.environment, station.q0, u_bound)
    if force_is_asked(scenario):
        check_delayed_contact(scenario.environment, scenario.force_sensor.delay_steps,
                              c.period, task.robot_model, station.q0,
                              task.direction(station.theta0), scenario.admittance.desired_force,
                              *CONTACT_MODE_RATIOS[scenario.arm])
    return make_controller(scenario, task, station.theta0, admittance, station.q0, settings)


def add_controller(builder: DiagramBuilder, scenario, station: Station,
                   controller: System | None = None, admittance: Admittance | None = None,
                   name: str = "controller") -> System:
    """Add the controller to ``builder`` (named ``controller``) and wire it to ``station``
    (either arm): its ``estimated_state`` and ``measured_force`` inputs (those it has) from
    the station's ports, its ``u`` output to the station's ``u``. ``controller``: a
    script's own System (with those ports) instead of the scenario's block
    (:func:`scenario_controller`); ``admittance``: the scenario's block with another
    admittance law; ``name``: another name than ``controller`` for a second arm.
    admittance.kind adaptive adds the stiffness estimator (named ``stiffness_estimator``)
    that feeds the controller's estimate ports. Bad input raises ConfigError here, before
    the block's model is compiled."""
    if controller is not None and admittance is not None:
        raise ValueError("add_controller: give a controller or an admittance, not both")
    built = controller is None and admittance is None
    if controller is None:
        controller = scenario_controller(scenario, station, admittance)
    controller.set_name(name)
    builder.AddSystem(controller)
    connect_controller(builder, station, controller)
    if built:  # the scenario's block: the assumed stiffness drawn in the context, if it is
        from mpfc_drake.systems.scenario_draws import follow_drawn_stiffness

        follow_drawn_stiffness(controller, scenario, station.scenario_draws, lambda port:
                               builder.Connect(station.GetOutputPort("scenario_draws"), port))
    if scenario.admittance.kind == "adaptive" and isinstance(controller, LeafSystem):
        add_stiffness_estimator(builder, scenario, station, controller)
    return controller


def connect_controller(builder: DiagramBuilder, station: System, controller: System) -> None:
    """Wire a controller to either arm's station: its ``state`` (a script's feedthrough
    controller), ``estimated_state`` and ``measured_force`` inputs (those it has) from the
    station's ports of the same name, its ``u`` output to the station's ``u``."""
    for port in ("state", "estimated_state", "measured_force"):
        if controller.HasInputPort(port):
            builder.Connect(station.GetOutputPort(port), controller.GetInputPort(port))
    builder.Connect(controller.GetOutputPort("u"), station.GetInputPort("u"))


class SignalLog:
    """One signal's rows of a shared VectorLog: sample_times(), data() and num_samples(), as
    VectorLogSink.FindLog's log gives them for a logger of its own."""

    def __init__(self, log, rows: slice):
        self._log, self._rows = log, rows

    def sample_times(self) -> np.ndarray:
        return self._log.sample_times()

    def num_samples(self) -> int:
        return self._log.num_samples()

    def data(self) -> np.ndarray:
        return self._log.data()[self._rows]


class LoggedSignal:
    """A logged signal in the one VectorLogSink of ``add_loggers(..., one_sink=True)``:
    ``FindLog(context)`` gives its rows (a SignalLog), ``sink`` the shared VectorLogSink."""

    def __init__(self, sink: VectorLogSink, name: str, start: int, size: int):
        self.sink, self.name, self._rows = sink, name, slice(start, start + size)

    def FindLog(self, context) -> SignalLog:  # noqa: N802 (VectorLogSink's name)
        return SignalLog(self.sink.FindLog(context), self._rows)


def logged_signals(sink: VectorLogSink) -> dict[str, LoggedSignal]:
    """The signals of a shared sink made by add_loggers(..., one_sink=True), by name."""
    return {name: LoggedSignal(sink, name, start, size)
            for name, (start, size) in sink.logged_signals.items()}


def add_loggers(builder: DiagramBuilder, station: System, controller: System | None,
                prefix: str = "log_", one_sink: bool = False, period_s: float | None = None
                ) -> dict[str, VectorLogSink | LoggedSignal]:
    """One VectorLogSink a logged signal (LOGGED), named ``<prefix><name>``, publishing every
    ``period_s`` [s] (default: the station's scenario's controller period); a signal whose
    block or port is absent (a script's own controller without ``reference``; no
    ``controller``: the station's signals only) is not logged. Either arm's station serves
    (its ports have the same names). simulate(diagram) reads the ``log_`` ones.

    ``one_sink``: instead, the signals stacked by a Multiplexer (``<prefix>multiplexer``) into
    one VectorLogSink (``<prefix>signals``), the same values at the same times; each returned
    LoggedSignal reads its rows. make_diagram (the CLI's diagram) logs so: one publish event a
    period instead of one a signal (~40 us a period less)."""
    period = station.scenario.controller.period if period_s is None else period_s
    blocks = {"station": station, "controller": controller}
    estimator = [s for s in builder.GetSystems() if s.get_name() == "stiffness_estimator"]
    logged = dict(LOGGED)
    if estimator:
        blocks["stiffness_estimator"] = estimator[0]
        logged.update(LOGGED_OPTIONAL)
    ports = {name: blocks[block].GetOutputPort(port) for name, (block, port) in logged.items()
             if blocks[block] is not None and blocks[block].HasOutputPort(port)}
    if one_sink:
        mux = builder.AddNamedSystem(f"{prefix}multiplexer",
                                     Multiplexer([p.size() for p in ports.values()]))
        for i, port in enumerate(ports.values()):
            builder.Connect(port, mux.get_input_port(i))
        sink = builder.AddNamedSystem(f"{prefix}signals",
                                      VectorLogSink(mux.get_output_port().size(), period))
        builder.Connect(mux.get_output_port(), sink.get_input_port())
        starts = np.cumsum([0] + [p.size() for p in ports.values()])[:-1]
        # The rows of each signal in the sink's log (read by simulate.diagram_parts).
        sink.logged_signals = {name: (int(start), port.size())
                               for (name, port), start in zip(ports.items(), starts,
                                                                  strict=True)}
        return logged_signals(sink)
    loggers = {}
    for name, port in ports.items():
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"{prefix}{name}")
        loggers[name] = logger
    return loggers


def add_stiffness_estimator(builder: DiagramBuilder, scenario: Scenario, station: Station,
                            controller: System):
    """The online stiffness estimator of admittance.kind adaptive, fed by the tool position
    and the measured force, feeding the controller's stiffness / surface estimate ports."""
    from mpfc_drake.systems.stiffness_estimator import StiffnessEstimator

    a, fs = scenario.admittance, scenario.force_sensor
    force_std = a.estimator.force_std
    if force_std is None:
        force_std = max(fs.noise_std, 0.05)
    est = builder.AddNamedSystem("stiffness_estimator", StiffnessEstimator(
        station.task.direction, scenario.controller.period, scenario.assumed_stiffness,
        a.estimator, force_std, fs.delay_steps, 1.0 if a.desired_force >= 0 else -1.0))
    builder.Connect(station.GetOutputPort("tool_position"), est.GetInputPort("tool_position"))
    builder.Connect(station.GetOutputPort("measured_force"),
                    est.GetInputPort("measured_force"))
    if controller.HasInputPort("stiffness_estimate"):
        builder.Connect(est.GetOutputPort("stiffness"),
                        controller.GetInputPort("stiffness_estimate"))
        builder.Connect(est.GetOutputPort("surface_position"),
                        controller.GetInputPort("surface_estimate"))
    return est


def add_scene(builder: DiagramBuilder, meshcat, station: Station, controller: System):
    """The task's Meshcat scene of the station's arm (systems/meshcat_scene.py's TaskScene of
    the planar arm, lwr7/meshcat_scene.py's of the seven joints), published every ~1/30 s
    of simulated time (a whole number of controller periods)."""
    scenario = station.scenario
    period = scenario.controller.period
    publish_period = max(1, round(1 / 30 / period)) * period
    if station.arm is not PLANAR_ARM:
        from mpfc_drake.lwr7.meshcat_scene import add_lwr7_scene

        return add_lwr7_scene(builder, station, meshcat, station.task.path,
                              station.task.surface, publish_period_sec=publish_period)
    from mpfc_drake.systems.meshcat_scene import TaskScene

    has_plan = controller.HasOutputPort("predicted_trajectory")
    shape = (controller.ocp.N + 1, controller.ocp.nx) if has_plan else None
    kind = scenario.environment.kind
    surface = None if kind == "none" else (scenario.environment.side,
                                           station.environment.surface_offset)
    scene = builder.AddNamedSystem("task_scene", TaskScene(
        meshcat, station.task.robot, station.task.path, publish_period, surface,
        station.task.direction, shape))
    builder.Connect(station.GetOutputPort("tool_position"), scene.GetInputPort("tool_position"))
    builder.Connect(station.GetOutputPort("measured_force"), scene.GetInputPort("force"))
    builder.Connect(controller.GetOutputPort("reference"), scene.GetInputPort("reference"))
    if has_plan:
        builder.Connect(controller.GetOutputPort("predicted_trajectory"),
                        scene.GetInputPort("predicted_trajectory"))
    return scene


def make_diagram(scenario, meshcat=None, controller: System | None = None,
                 task=None) -> DiagramParts:
    """MakeDiagram(scenario) -> the station, the scenario's controller (or ``controller``)
    and the loggers, built, for either arm; with ``meshcat``, the arm and the task's scene
    too. ``task``: another task of the scenario's arm than its own. Bad input raises
    ConfigError here, before anything runs.

    The scenario is not modified (the station keeps a deep copy).
    """
    builder = DiagramBuilder()
    station = add_station(builder, scenario, meshcat, task=task)
    controller = add_controller(builder, station.scenario, station, controller)
    loggers = add_loggers(builder, station, controller, one_sink=True)
    if meshcat is not None:
        add_scene(builder, meshcat, station, controller)
    diagram = builder.Build()
    diagram.set_name(f"mpfc_drake:{scenario.name}")
    return DiagramParts(diagram, station, controller, loggers)
