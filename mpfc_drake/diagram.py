"""The public builders of a scenario's Drake Diagram, for either arm.

    controller --u--> [station: plant (+ FRI g(q)) -> environment -> force_sensor, estimator]
        ^                                               estimated_state | measured_force
        +-------------------------------------------------------------+

Scripts compose it the Drake way, in their own builder::

    builder = DiagramBuilder()
    station = add_station(builder, scenario)   # the planar Station or the Lwr7Station
    controller = add_controller(builder, scenario, station)
    loggers = add_loggers(builder, station, controller)
    diagram = builder.Build()                   # Simulator(diagram) starts at q0, theta0

``add_station`` and ``add_controller`` pick the scenario's arm (mpfc_drake.stack); the
planar blocks and the wiring of both arms are mpfc_drake/assembly.py's, the seven-joint
ones mpfc_drake/lwr7/simulate.py's. :func:`make_diagram` is the planar CLI's whole diagram.
"""

from mpfc_drake.assembly import (
    LOGGED,
    LOGGED_OPTIONAL,
    DiagramParts,
    LoggedSignal,
    SignalLog,
    add_loggers,
    add_planar_controller,
    add_stiffness_estimator,
    add_task_scene,
    connect_controller,
    logged_signals,
    make_controller,
    make_diagram,
)
from mpfc_drake.stack import add_controller, add_station
from mpfc_drake.station import (  # re-exported: older import paths
    Station,
    check_workspace,
    initial_configuration,
)

__all__ = [
    "LOGGED", "LOGGED_OPTIONAL", "DiagramParts", "LoggedSignal", "SignalLog", "Station",
    "add_controller", "add_loggers", "add_planar_controller", "add_station",
    "add_stiffness_estimator", "add_task_scene", "check_workspace", "connect_controller",
    "initial_configuration", "logged_signals", "make_controller", "make_diagram",
]
