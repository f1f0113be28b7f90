"""A script's own diagram of the public builders, for the station and builder tests."""

from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.diagram import add_controller, add_loggers, add_station


def build_station_diagram(scenario, **controller_kwargs):
    """(diagram, station, controller): the scenario's station, its controller (the
    keyword arguments: add_controller's controller or admittance) and the loggers."""
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    controller = add_controller(builder, scenario, station, **controller_kwargs)
    add_loggers(builder, station, controller)
    return builder.Build(), station, controller
