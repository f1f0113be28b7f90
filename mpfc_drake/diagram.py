"""The public builders of a scenario's Drake Diagram, for either arm: add_station
(mpfc_drake/station.py), add_controller, add_loggers, make_controller and make_diagram
(mpfc_drake/assembly.py, whose docstring shows how a script composes them)."""

from mpfc_drake.assembly import add_controller, add_loggers, make_controller, make_diagram
from mpfc_drake.station import add_station

__all__ = ["add_controller", "add_loggers", "add_station", "make_controller", "make_diagram"]
