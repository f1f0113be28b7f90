"""The seven-joint task in Meshcat: either arm's TaskScene (systems/meshcat_scene.py) of the
3-D path, the ball or the table, the tool and the contact force, under ``/lwr7``."""

from __future__ import annotations

from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.systems.meshcat_scene import TaskScene

PREFIX = "/lwr7"


def Lwr7Scene(meshcat: Meshcat, path, surface, publish_period_sec: float,  # noqa: N802
              force_scale_m_per_N: float = 0.01) -> TaskScene:
    """The TaskScene of a 3-D ``path`` and ``surface`` (a Ball, a Table or None), its
    ``force`` arrow ``force_scale_m_per_N`` long per newton, published every
    ``publish_period_sec`` [s]."""
    return TaskScene(meshcat, None, path, publish_period_sec, surface,
                     force_scale_m_per_N=force_scale_m_per_N, prefix=PREFIX)


def add_lwr7_scene(builder: DiagramBuilder, station, meshcat: Meshcat, path, surface,
                   publish_period_sec: float = 1 / 30, force_scale_m_per_N: float = 0.01
                   ) -> TaskScene:
    """:func:`Lwr7Scene` in ``builder`` (named lwr7_scene), fed by an Lwr7Station's
    tool_position and contact_force ports."""
    scene = builder.AddNamedSystem("lwr7_scene", Lwr7Scene(
        meshcat, path, surface, publish_period_sec, force_scale_m_per_N))
    builder.Connect(station.GetOutputPort("tool_position"), scene.GetInputPort("tool_position"))
    builder.Connect(station.GetOutputPort("contact_force"), scene.GetInputPort("force"))
    return scene
