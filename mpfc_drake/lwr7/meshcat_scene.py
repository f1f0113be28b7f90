"""The seven-joint task in Meshcat: the 3-D path, the ball or the table, the contact force.

Drake's MeshcatVisualizer draws the arm (under ``/drake``, Lwr7Station's ``meshcat``
argument); :class:`Lwr7Scene` draws the task under ``/lwr7``, in the robot's base frame
(= Drake's world frame, lwr7/robot.py), metres:

- ``/lwr7/path``: the path p(theta) as a blue polyline (static).
- ``/lwr7/surface``: the ball (a sphere) or the table (a 2 cm slab below its plane, 0.8 m
  square around the path), translucent (static; absent in free space).
- ``/lwr7/tool``: a small sphere at the tool point y (animated).
- ``/lwr7/force``: an arrow of the station's ``contact_force`` (the force on the tool),
  starting at the tool, ``force_scale_m_per_N`` long per newton, hidden below 1e-4 m
  (animated).

The style of mpfc_drake/systems/meshcat_scene.py (the planar scene): a publish-only
LeafSystem, every transform sent with ``time_in_recording`` so that a Meshcat recording
replays the scene.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem

from mpfc_drake.lwr7.paths import Path3D
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.systems.meshcat_scene import (
    ENVIRONMENT_RGBA,
    FORCE_RGBA,
    PATH_RGBA,
    _prism,
    _rotation_z_to,
)

PREFIX = "/lwr7"
TOOL_RGBA = Rgba(0.1, 0.1, 0.1, 1.0)
TABLE_HALF_SIZE_M = 0.4  # the drawn table: 0.8 m square
TABLE_THICKNESS_M = 0.02


class Lwr7Scene(LeafSystem):
    """Publishes the path, the surface and the contact force to Meshcat every
    ``publish_period_sec`` [s].

    .. pydrake_system::

        name: Lwr7Scene
        input_ports:
        - tool_position
        - contact_force

    tool_position: y [m] (3,), base frame (Lwr7Station's port of that name).
    contact_force: the environment's force on the tool [N] (3,), base frame. No outputs.
    """

    def __init__(self, meshcat: Meshcat, path: Path3D, surface: Ball | Table | None,
                 publish_period_sec: float, force_scale_m_per_N: float = 0.01,
                 samples: int = 400):
        super().__init__()
        self._meshcat = meshcat
        self._force_scale = float(force_scale_m_per_N)
        self.DeclareVectorInputPort("tool_position", 3)
        self.DeclareVectorInputPort("contact_force", 3)
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        self.DeclarePeriodicPublishEvent(publish_period_sec, 0.0, self._publish)
        self._draw_static(path, surface, samples)

    # -- the static part: drawn once, when the system is built -----------------------------
    def _draw_static(self, path: Path3D, surface: Ball | Table | None, samples: int) -> None:
        mc = self._meshcat
        mc.Delete(PREFIX)
        points = path.sample(samples)  # (K, 3)
        mc.SetLine(f"{PREFIX}/path", points.T.copy(), 3.0, PATH_RGBA)
        if isinstance(surface, Ball):
            mc.SetObject(f"{PREFIX}/surface", Sphere(surface.radius), ENVIRONMENT_RGBA)
            mc.SetTransform(f"{PREFIX}/surface", RigidTransform(np.asarray(surface.center)))
        elif isinstance(surface, Table):
            m = surface.outward_normal()
            mc.SetObject(f"{PREFIX}/surface", Box(2 * TABLE_HALF_SIZE_M, 2 * TABLE_HALF_SIZE_M,
                                                  TABLE_THICKNESS_M), ENVIRONMENT_RGBA)
            # centred under the path's middle, its top face in the table's plane
            middle = points[len(points) // 2]
            on_plane = middle + surface.penetration(middle) * m
            mc.SetTransform(f"{PREFIX}/surface", RigidTransform(
                _rotation_z_to(m), on_plane - 0.5 * TABLE_THICKNESS_M * m))
        mc.SetObject(f"{PREFIX}/tool", Sphere(0.006), TOOL_RGBA)
        mc.SetTriangleMesh(f"{PREFIX}/force/shaft", *_prism(0.003, 0.0, 1.0), FORCE_RGBA)
        mc.SetTriangleMesh(f"{PREFIX}/force/head", *_prism(0.008, 0.0, 0.02, r1=0.0),
                           FORCE_RGBA)
        self._frame_camera(points)

    def _frame_camera(self, points: np.ndarray) -> None:
        """Look at the path's centre from the front-left and above (x towards the viewer)."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        target = 0.5 * (lo + hi)
        distance = max(4.0 * float(np.max(hi - lo)), 1.0)
        view = np.array([1.0, -0.6, 0.6]) / np.linalg.norm([1.0, -0.6, 0.6])
        self._meshcat.SetCameraPose(target + distance * view, target)

    # -- the animated part ------------------------------------------------------------------
    def arrow(self, y: np.ndarray, f: np.ndarray) -> tuple[RigidTransform, float]:
        """The force arrow's pose (its +z along f, at y) and length [m]."""
        length = self._force_scale * float(np.linalg.norm(f))
        R = _rotation_z_to(np.asarray(f, dtype=float)) if length > 1e-9 else RotationMatrix()
        return RigidTransform(R, np.asarray(y, dtype=float)), length

    def _publish(self, context: Context) -> None:
        mc, t = self._meshcat, context.get_time()
        y = self.get_input_port(0).Eval(context)
        f = self.get_input_port(1).Eval(context)
        mc.SetTransform(f"{PREFIX}/tool", RigidTransform(y), t)
        pose, length = self.arrow(y, f)
        mc.SetTransform(f"{PREFIX}/force", pose, t)
        mc.SetProperty(f"{PREFIX}/force", "visible", length > 1e-4, t)
        mc.SetProperty(f"{PREFIX}/force/shaft", "scale", [1.0, 1.0, max(length, 1e-6)], t)
        mc.SetTransform(f"{PREFIX}/force/head", RigidTransform([0.0, 0.0, length]), t)


def add_lwr7_scene(builder: DiagramBuilder, station, meshcat: Meshcat, path: Path3D,
                   surface: Ball | Table | None, publish_period_sec: float = 1 / 30,
                   force_scale_m_per_N: float = 0.01) -> Lwr7Scene:
    """An :class:`Lwr7Scene` in ``builder``, fed by an Lwr7Station's tool_position and
    contact_force ports."""
    scene = builder.AddNamedSystem("lwr7_scene", Lwr7Scene(
        meshcat, path, surface, publish_period_sec, force_scale_m_per_N))
    builder.Connect(station.GetOutputPort("tool_position"), scene.GetInputPort("tool_position"))
    builder.Connect(station.GetOutputPort("contact_force"), scene.GetInputPort("contact_force"))
    return scene
