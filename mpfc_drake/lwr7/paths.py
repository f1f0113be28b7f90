"""The seven-joint scenarios' tasks: their paths and surfaces (base frame, metres).

The 3-D path family itself (Path3D, Helix, LatitudeCircle, TableLine) and the surfaces
(Ball, Table) are mpfc_drake.paths's, re-exported here.
"""

from __future__ import annotations

import math

from mpfc_drake.paths import (  # noqa: F401  (the 3-D family's names, also importable here)
    AXES,
    Ball,
    Helix,
    LatitudeCircle,
    Path3D,
    Table,
    TableLine,
)


# -- the three seven-joint scenarios' tasks (base frame, metres) ------------------------------
def task_helix() -> Helix:
    """lwr7_helix: p = (0.5 + 0.1 cos theta, 0.1 sin theta, 0.5 + 0.1 theta / (2 pi)),
    theta in [-2 pi, 0]."""
    return Helix(center=(0.5, 0.0, 0.5), radius=0.1, rise=0.1)


def task_ball() -> Ball:
    """lwr7_sphere_force's ball: radius 0.12 m centred at (0.55, 0, 0.30)."""
    return Ball(center=(0.55, 0.0, 0.30), radius=0.12)


def task_ball_circle() -> LatitudeCircle:
    """lwr7_sphere_force: the circle of latitude 60 deg from the ball's top."""
    return LatitudeCircle(task_ball(), math.radians(60.0))


def task_table() -> Table:
    """lwr7_table_binormal's table: the plane z = 0.25 m, normal +z."""
    return Table(point=(0.0, 0.0, 0.25))


def task_table_line() -> TableLine:
    """lwr7_table_binormal: (0.45, -0.15, 0.25) -> (0.45, 0.15, 0.25); the force along the
    binormal = the table normal."""
    return TableLine(task_table(), (0.45, -0.15, 0.25), (0.45, 0.15, 0.25))
