"""The force direction of a seven-joint scenario: d(theta) = -a(theta), the tool pressing
into the surface.

``admittance.direction`` names an axis a of the path's frame (lwr7/paths.py: normal,
tangential or binormal); on the ball (the latitude circle's normal) and on the table (the
line's binormal) that axis is the surface's outward normal. The tool presses along -a, so
the force it exerts along d, f = d^T f_e (4.23), is positive when it presses, as the
admittance's F_d, and the updated path p~ = p + d gamma (4.39) lies gamma deep in the surface.
"""

from __future__ import annotations

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config.lwr7 import Lwr7Scenario
from mpfc_drake.lwr7.paths import Path3D


def force_direction(scenario: Lwr7Scenario, path: Path3D) -> ForceDirection:
    """The scenario's d(theta): admittance.direction's axis turned into the surface
    (ForceDirection's sign -1), or the path's normal without an admittance (then it only
    names the frame; gamma stays 0)."""
    if scenario.admittance.kind == "none":
        return ForceDirection(path, "normal")
    return ForceDirection(path, scenario.admittance.direction, sign=-1.0)
