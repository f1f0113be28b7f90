"""The task in Meshcat: path, updated path, environment, contact force and the NMPC's plan.

Drake's MeshcatVisualizer draws the arm (under ``/drake``); :class:`TaskScene` draws what
the controller does, under ``/mpfc``:

- ``/mpfc/path``: the path p(theta) as a blue tube (static).
- ``/mpfc/environment``: the surface the tool presses on, a slab of material on the side
  ``side * n`` beyond the surface p + side n o(theta) (the hole's wall for the circle, the
  ball's surface with its lobes, the wall) (static; absent for ``environment.kind: none``).
- ``/mpfc/updated_path``: the path shifted by the admittance, p~(theta, gamma) (4.39), for
  the current gamma (pieces of the path, each translated by gamma d(theta) of its middle),
  and under ``/mpfc/updated_path/reference`` the current reference point p~(theta_k, gamma_k)
  (animated).
- ``/mpfc/force``: an arrow of the measured contact force on the tool (the force sensor's
  output, the log's ``f_measured``), starting at the tool, ``force_scale_m_per_N`` long per
  newton (animated).
- ``/mpfc/prediction``: the tool positions h(q_j) of the NMPC's predicted trajectory (its
  ``predicted_trajectory`` port), one sphere per node (animated; NMPC controllers only).

Every transform is sent with ``time_in_recording``, so a Meshcat recording
(``MeshcatVisualizer.StartRecording``) replays the scene in ``StaticHtml()``; while a
browser is connected the same calls update the browser as the simulation runs.

Path-plane coordinates map to the world as (y1, y2) -> origin + (y1, 0, y2): the origin
on joint 2's axis, y1 along the base's x axis, y2 along its z axis (robot.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, LeafSystem

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.robot import RobotModel

PATH_RGBA = Rgba(0.05, 0.35, 0.95, 1.0)  # blue, as in path.png
UPDATED_RGBA = Rgba(0.05, 0.05, 0.05, 1.0)  # black, the dashed line of Fig. 5.4a
ENVIRONMENT_RGBA = Rgba(0.55, 0.45, 0.35, 0.45)  # translucent material
FORCE_RGBA = Rgba(0.9, 0.1, 0.1, 1.0)  # red
PREDICTION_RGBA = Rgba(0.1, 0.75, 0.2, 1.0)  # green
PREFIX = "/mpfc"
ARM_OPACITY = 0.55  # the arm drawn translucent (diagram.py): it lies in the path's plane


def plane_to_world(robot: RobotModel, y: np.ndarray) -> np.ndarray:
    """Path-plane points (K, 2) [m] -> world points (K, 3) [m] (see the module docstring)."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    out = np.tile(robot.origin, (len(y), 1))
    out[:, 0] += y[:, 0]
    out[:, 2] += y[:, 1]
    return out


def tube_mesh(points: np.ndarray, radius: float, sides: int = 8):
    """A tube of ``radius`` [m] around a polyline in the world's x-z plane (K, 3): vertices
    (3, K sides) and triangles (3, 2 (K-1) sides) for Meshcat.SetTriangleMesh."""
    P = np.asarray(points, dtype=float)
    T = np.gradient(P, axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1, keepdims=True), 1e-12)
    B = np.tile([0.0, 1.0, 0.0], (len(P), 1))  # the plane's normal (world y)
    N = np.cross(B, T)
    a = 2 * np.pi * np.arange(sides) / sides
    V = (P[:, None, :] + radius * (np.cos(a)[None, :, None] * N[:, None, :]
                                   + np.sin(a)[None, :, None] * B[:, None, :]))
    idx = np.arange(len(P) * sides).reshape(len(P), sides)
    nxt = np.roll(idx, -1, axis=1)
    f1 = np.stack([idx[:-1], idx[1:], nxt[1:]], axis=-1).reshape(-1, 3)
    f2 = np.stack([idx[:-1], nxt[1:], nxt[:-1]], axis=-1).reshape(-1, 3)
    return V.reshape(-1, 3).T.copy(), np.vstack([f1, f2]).T.astype(np.int32).copy()


def slab_mesh(inner: np.ndarray, outer: np.ndarray, half_width: float):
    """A closed slab between two polylines of the x-z plane (K, 3 each), extruded by
    +-half_width [m] along world y: vertices (3, 4K), triangles (3, 8 (K-1))."""
    K = len(inner)
    dy = np.array([0.0, half_width, 0.0])
    rings = [inner - dy, outer - dy, outer + dy, inner + dy]  # a quad section per sample
    V = np.stack(rings, axis=1)  # (K, 4, 3)
    idx = np.arange(4 * K).reshape(K, 4)
    faces = []
    for c in range(4):
        d = (c + 1) % 4
        faces.append(np.stack([idx[:-1, c], idx[1:, c], idx[1:, d]], axis=-1))
        faces.append(np.stack([idx[:-1, c], idx[1:, d], idx[:-1, d]], axis=-1))
    return V.reshape(-1, 3).T.copy(), np.vstack(faces).T.astype(np.int32).copy()


def _prism(radius: float, z0: float, z1: float, r1: float | None = None, sides: int = 12):
    """A prism (or cone, r1 = 0) along z from z0 to z1, closed at both ends."""
    r1 = radius if r1 is None else r1
    a = 2 * np.pi * np.arange(sides) / sides
    bottom = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(sides, z0)])
    top = np.column_stack([r1 * np.cos(a), r1 * np.sin(a), np.full(sides, z1)])
    V = np.vstack([bottom, top, [[0, 0, z0], [0, 0, z1]]])
    i = np.arange(sides)
    j = (i + 1) % sides
    faces = np.vstack([np.column_stack([i, j, sides + j]),
                       np.column_stack([i, sides + j, sides + i]),
                       np.column_stack([np.full(sides, 2 * sides), j, i]),
                       np.column_stack([np.full(sides, 2 * sides + 1), sides + i, sides + j])])
    return V.T.copy(), faces.T.astype(np.int32).copy()


def _rotation_z_to(direction: np.ndarray) -> RotationMatrix:
    """A rotation taking +z to the unit ``direction`` (3,)."""
    d = direction / np.linalg.norm(direction)
    return RotationMatrix.MakeFromOneVector(d, 2)


class TaskScene(LeafSystem):
    """Publishes the task's scene to Meshcat every ``publish_period_sec``.

    .. pydrake_system::

        name: TaskScene
        input_ports:
        - state
        - reference
        - measured_force
        - predicted_trajectory (optional)

    state: the plant's (q, v); reference: the controller's (theta, theta', gamma, gamma');
    measured_force: the force sensor's output [N] (force on the tool, path plane);
    predicted_trajectory: the NMPC's plan, (N+1) nx flattened, q in its first 2 columns.
    No outputs, no state: a publish-only system (like MeshcatVisualizer).
    """

    def __init__(self, meshcat: Meshcat, robot: RobotModel, direction: ForceDirection,
                 publish_period_sec: float,
                 surface: tuple[float, Callable[[float], float]] | None = None,
                 prediction_shape: tuple[int, int] | None = None,
                 force_scale_m_per_N: float = 0.005, pieces: int = 48):
        super().__init__()
        self._meshcat = meshcat
        self._robot = robot
        self._direction = direction
        self._force_scale = force_scale_m_per_N
        self._prediction_shape = prediction_shape
        self.DeclareVectorInputPort("state", 4)
        self.DeclareVectorInputPort("reference", 4)
        self.DeclareVectorInputPort("measured_force", 2)
        if prediction_shape is not None:
            self.DeclareVectorInputPort("predicted_trajectory",
                                        prediction_shape[0] * prediction_shape[1])
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        self.DeclarePeriodicPublishEvent(publish_period_sec, 0.0, self._publish)
        path = direction.path
        theta = np.linspace(path.theta_min, path.theta_max, 4 * pieces + 1)
        self._piece_theta = theta[2:-1:4]  # the middle of each piece
        self._draw_static(theta, pieces, surface)

    # -- the static part: drawn once, when the system is built -----------------------------
    def _draw_static(self, theta: np.ndarray, pieces: int, surface) -> None:
        mc, robot, path = self._meshcat, self._robot, self._direction.path
        mc.Delete(PREFIX)
        p = plane_to_world(robot, path.position(theta))
        mc.SetTriangleMesh(f"{PREFIX}/path", *tube_mesh(p, 0.002), PATH_RGBA)
        for i in range(pieces):  # the updated path: pieces of the path, moved by gamma d
            piece = p[4 * i:4 * i + 5]
            mc.SetTriangleMesh(f"{PREFIX}/updated_path/piece_{i:03d}",
                               *tube_mesh(piece, 0.0012, sides=6), UPDATED_RGBA)
        mc.SetObject(f"{PREFIX}/updated_path/reference", Sphere(0.0015), UPDATED_RGBA)
        if surface is not None:
            side, offset = surface
            n = side * path.normal(theta)
            o = np.array([offset(float(th)) for th in theta])[:, None]
            face = path.position(theta) + n * o
            back = face + n * 0.03  # 3 cm of material beyond the surface
            mc.SetTriangleMesh(f"{PREFIX}/environment", *slab_mesh(
                plane_to_world(robot, face), plane_to_world(robot, back), 0.04),
                ENVIRONMENT_RGBA)
        mc.SetTriangleMesh(f"{PREFIX}/force/shaft", *_prism(0.003, 0.0, 1.0), FORCE_RGBA)
        mc.SetTriangleMesh(f"{PREFIX}/force/head", *_prism(0.008, 0.0, 0.02, r1=0.0),
                           FORCE_RGBA)
        if self._prediction_shape is not None:
            for j in range(self._prediction_shape[0]):
                mc.SetObject(f"{PREFIX}/prediction/node_{j:03d}", Sphere(0.0025),
                             PREDICTION_RGBA)
        self._frame_camera(p)

    def _frame_camera(self, path_world: np.ndarray) -> None:
        """Look along +y (y1 to the right, y2 up, as in the figures) at the path's centre,
        from far enough to see the path with the forearm around it (at least 0.8 m)."""
        lo, hi = path_world.min(axis=0), path_world.max(axis=0)
        target = 0.5 * (lo + hi)
        extent = max(3.0 * float(max(hi[0] - lo[0], hi[2] - lo[2])), 0.8)
        distance = 0.5 * extent / np.tan(np.radians(75.0 / 2))  # Meshcat's 75 deg fov
        self._meshcat.SetCameraPose(target - np.array([0.0, distance, 0.0]), target)

    # -- the animated part ------------------------------------------------------------------
    def _publish(self, context: Context) -> None:
        mc, robot, t = self._meshcat, self._robot, context.get_time()
        x = self.get_input_port(0).Eval(context)
        theta, _, gamma, _ = self.get_input_port(1).Eval(context)
        f = self.get_input_port(2).Eval(context)
        # updated path p~(theta, gamma) = p + d gamma (4.39), piece by piece
        shift = self._direction(self._piece_theta) * gamma
        for i, s in enumerate(shift):
            mc.SetTransform(f"{PREFIX}/updated_path/piece_{i:03d}",
                            RigidTransform([s[0], 0.0, s[1]]), t)
        ref = plane_to_world(robot, self._direction.updated_path(theta, gamma))[0]
        mc.SetTransform(f"{PREFIX}/updated_path/reference",
                        RigidTransform(ref), t)
        tool = plane_to_world(robot, robot.tool_position(x[:2]))[0]
        length = self._force_scale * float(np.linalg.norm(f))
        f_world = np.array([f[0], 0.0, f[1]])
        R = _rotation_z_to(f_world) if length > 1e-9 else RotationMatrix()
        mc.SetTransform(f"{PREFIX}/force", RigidTransform(R, tool), t)
        mc.SetProperty(f"{PREFIX}/force", "visible", length > 1e-4, t)
        mc.SetProperty(f"{PREFIX}/force/shaft", "scale", [1.0, 1.0, max(length, 1e-6)], t)
        mc.SetTransform(f"{PREFIX}/force/head", RigidTransform([0.0, 0.0, length]), t)
        if self._prediction_shape is not None:
            N1, nx = self._prediction_shape
            X = self.get_input_port(3).Eval(context).reshape(N1, nx)
            planned = bool(np.any(X))  # all zeros before the first solve
            mc.SetProperty(f"{PREFIX}/prediction", "visible", planned, t)
            if not planned:
                return
            for j in range(N1):
                y = plane_to_world(robot, robot.tool_position(X[j, :2]))[0]
                mc.SetTransform(f"{PREFIX}/prediction/node_{j:03d}", RigidTransform(y), t)
