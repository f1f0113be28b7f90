"""The public builders of a scenario's Drake Diagram, for either arm.

    controller --u--> [station: plant (+ FRI g(q)) -> environment -> force_sensor, estimator]
        ^                                               estimated_state | measured_force
        +-------------------------------------------------------------+

Scripts compose it the Drake way, in their own builder::

    builder = DiagramBuilder()
    station = add_station(builder, scenario)   # the Station of the scenario's arm
    controller = add_controller(builder, scenario, station)
    loggers = add_loggers(builder, station, controller)
    diagram = builder.Build()                   # Simulator(diagram) starts at q0, theta0

The station is mpfc_drake/station.py's, the controller, the wiring and the loggers
mpfc_drake/assembly.py's; :func:`make_diagram` is the CLI's whole diagram.
"""

from mpfc_drake.assembly import (
    LOGGED,
    LOGGED_OPTIONAL,
    DiagramParts,
    LoggedSignal,
    SignalLog,
    add_controller,
    add_loggers,
    add_scene,
    add_stiffness_estimator,
    connect_controller,
    logged_signals,
    make_controller,
    make_diagram,
    scenario_controller,
)
from mpfc_drake.station import (  # re-exported: older import paths
    Station,
    add_station,
    check_workspace,
    initial_configuration,
)

__all__ = [
    "LOGGED", "LOGGED_OPTIONAL", "DiagramParts", "LoggedSignal", "SignalLog", "Station",
    "add_controller", "add_loggers", "add_scene", "add_station", "add_stiffness_estimator",
    "check_workspace", "connect_controller", "initial_configuration", "logged_signals",
    "make_controller", "make_diagram", "scenario_controller",
]
