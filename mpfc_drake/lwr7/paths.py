"""The seven-joint scenarios' paths and surfaces (base frame, metres), as their diagrams/
files give them.

The 3-D path family itself (Path3D, Helix, LatitudeCircle, TableLine) and the surfaces
(Ball, Table) are mpfc_drake.paths's, re-exported here.
"""

from __future__ import annotations

from mpfc_drake.config import load_scenario
from mpfc_drake.paths import (  # noqa: F401  (the 3-D family's names, also importable here)
    AXES,
    Ball,
    Helix,
    LatitudeCircle,
    Path3D,
    Table,
    TableLine,
    make_path,
    make_surface,
)


# -- lwr7_table_binormal's table and line, read from their diagrams/ files
def _section(name: str, section: str):
    return getattr(load_scenario(name), section)


def task_table() -> Table:
    """lwr7_table_binormal's table."""
    return make_surface(_section("lwr7_table_binormal", "surface"))


def task_table_line() -> TableLine:
    """lwr7_table_binormal's path: a line on its table (the binormal is the table normal)."""
    return make_path(_section("lwr7_table_binormal", "path"), task_table())
