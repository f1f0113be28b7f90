"""The task in Meshcat, either arm: path, surface, the force on the tool, the updated path
and the NMPC's plan.

Drake's MeshcatVisualizer draws the arm (under ``/drake``); :class:`TaskScene` draws the
task under its ``prefix`` (``/mpfc`` for the planar task, ``/lwr7`` for the seven-joint
arm's), in metres:

- ``path``: the path p(theta), a blue tube (a planar task) or polyline (a 3-D one) (static).
- the surface the tool presses on (static; absent in free space): ``environment``, a slab of
  material on the side ``side * n`` beyond the planar surface p + side n o(theta) (the
  hole's wall for the circle, the ball's surface with its lobes, the wall); or
  ``surface``, the 3-D task's ball (a sphere) or table (a 2 cm slab below its plane, 0.8 m
  square around the path), translucent.
- ``tool``: a small sphere at the tool point y (animated; 3-D tasks).
- ``force``: an arrow of the force on the tool (the port ``force``: the planar scene's
  measured force, the log's ``f_measured``; the 3-D scene's contact force), starting at
  the tool, ``force_scale_m_per_N`` long per newton, hidden below 1e-4 m (animated).
- with a ``direction`` (and the controller's ``reference``): ``updated_path``, the path
  shifted by the admittance, p~(theta, gamma) (4.39), for the current gamma (pieces of the
  path, each translated by gamma d(theta) of its middle), and under
  ``updated_path/reference`` the current reference point p~(theta_k, gamma_k) (animated).
- with a ``prediction_shape``: ``prediction``, the tool positions h(q_j) of the NMPC's
  predicted trajectory (its ``predicted_trajectory`` port), one sphere per node (animated).

Every transform is sent with ``time_in_recording``, so a Meshcat recording
(``MeshcatVisualizer.StartRecording``) replays the scene in ``StaticHtml()``; while a
browser is connected the same calls update the browser as the simulation runs.

A 3-D task's points are in the robot's base frame (= Drake's world frame). Path-plane
coordinates map to the world as (y1, y2) -> origin + (y1, 0, y2): the origin on joint 2's
axis, y1 along the base's x axis, y2 along its z axis (robot.py).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, LeafSystem

from mpfc_drake.admittance import ForceDirection

PATH_RGBA = Rgba(0.05, 0.35, 0.95, 1.0)  # blue, as in path.png
UPDATED_RGBA = Rgba(0.05, 0.05, 0.05, 1.0)  # black, the dashed line of Fig. 5.4a
ENVIRONMENT_RGBA = Rgba(0.55, 0.45, 0.35, 0.45)  # translucent material
FORCE_RGBA = Rgba(0.9, 0.1, 0.1, 1.0)  # red
PREDICTION_RGBA = Rgba(0.1, 0.75, 0.2, 1.0)  # green
TOOL_RGBA = Rgba(0.1, 0.1, 0.1, 1.0)
PREFIX = "/mpfc"
TABLE_HALF_SIZE_M = 0.4  # the drawn table: 0.8 m square
TABLE_THICKNESS_M = 0.02
ARM_OPACITY = 0.55  # the arm drawn translucent (diagram.py): it lies in the path's plane


def plane_to_world(robot, y: np.ndarray) -> np.ndarray:
    """Path-plane points (K, 2) [m] -> world points (K, 3) [m] (see the module docstring);
    3-D points (K, 3) are world points already."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if y.shape[1] == 3:
        return y
    out = np.tile(robot.origin, (len(y), 1))
    out[:, 0] += y[:, 0]
    out[:, 2] += y[:, 1]
    return out


def world_vector(v: np.ndarray) -> np.ndarray:
    """A path-plane vector (2,) as a world vector (3,) (the plane is world x-z); a 3-D one
    as it is."""
    v = np.asarray(v, dtype=float)
    return v if len(v) == 3 else np.array([v[0], 0.0, v[1]])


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
    """Publishes the task's scene (the module docstring) to Meshcat every
    ``publish_period_sec`` [s].

    .. pydrake_system::

        name: TaskScene
        input_ports:
        - tool_position
        - force
        - reference (with a direction)
        - predicted_trajectory (with a prediction_shape)

    tool_position: y [m] (m,), the path's coordinates (m = 2: the path plane, 3: the base
    frame); force: the force on the tool [N] (m,); reference: the controller's (theta,
    theta', gamma, gamma'); predicted_trajectory: the NMPC's plan, (N+1) nx flattened, q in
    its first columns. No outputs, no state: a publish-only system (like
    MeshcatVisualizer).

    ``robot``: the arm (its ``origin`` maps the path plane to the world; its
    ``tool_position(q)`` draws the plan); ``surface``: the planar task's (side, o(theta)) or
    the 3-D task's Ball or Table (None: free space).
    """

    def __init__(self, meshcat: Meshcat, robot, path, publish_period_sec: float,
                 surface=None, direction: ForceDirection | None = None,
                 prediction_shape: tuple[int, int] | None = None,
                 force_scale_m_per_N: float = 0.005, pieces: int = 48, prefix: str = PREFIX):
        super().__init__()
        self._meshcat, self._robot, self._path = meshcat, robot, path
        self._direction, self._prefix = direction, prefix
        self._force_scale = float(force_scale_m_per_N)
        self._prediction_shape = prediction_shape
        self._m = m = np.size(path.position(path.theta_min))
        self.DeclareVectorInputPort("tool_position", m)
        self.DeclareVectorInputPort("force", m)
        if direction is not None:
            self.DeclareVectorInputPort("reference", 4)
        if prediction_shape is not None:
            self.DeclareVectorInputPort("predicted_trajectory",
                                        prediction_shape[0] * prediction_shape[1])
        self.DeclareInitializationPublishEvent(self._publish)
        self.DeclareForcedPublishEvent(self._publish)
        self.DeclarePeriodicPublishEvent(publish_period_sec, 0.0, self._publish)
        theta = np.linspace(path.theta_min, path.theta_max, 4 * pieces + 1)
        self._piece_theta = theta[2:-1:4]  # the middle of each piece
        self._draw_static(theta, pieces, surface)

    def _world(self, y: np.ndarray) -> np.ndarray:
        return plane_to_world(self._robot, y)

    def _curve(self, name: str, points: np.ndarray, radius: float, rgba: Rgba,
               sides: int = 8) -> None:
        """A world polyline (K, 3): a tube in the arm's plane, a line in space."""
        if self._m == 2:
            self._meshcat.SetTriangleMesh(name, *tube_mesh(points, radius, sides), rgba)
        else:
            self._meshcat.SetLine(name, points.T.copy(), 3.0 if radius > 0.0015 else 1.5, rgba)

    # -- the static part: drawn once, when the system is built -----------------------------
    def _draw_static(self, theta: np.ndarray, pieces: int, surface) -> None:
        mc, path, P = self._meshcat, self._path, self._prefix
        mc.Delete(P)
        p = self._world(path.position(theta) if self._m == 2 else path.sample(400))
        self._curve(f"{P}/path", p, 0.002, PATH_RGBA)
        if self._direction is not None:  # the updated path: pieces of the path, moved by gamma d
            q = self._world(path.position(theta))
            for i in range(pieces):
                self._curve(f"{P}/updated_path/piece_{i:03d}", q[4 * i:4 * i + 5], 0.0012,
                            UPDATED_RGBA, sides=6)
            mc.SetObject(f"{P}/updated_path/reference", Sphere(0.0015), UPDATED_RGBA)
        if surface is not None:
            self._draw_surface(surface, theta, p)
        if self._m == 3:
            mc.SetObject(f"{P}/tool", Sphere(0.006), TOOL_RGBA)
        mc.SetTriangleMesh(f"{P}/force/shaft", *_prism(0.003, 0.0, 1.0), FORCE_RGBA)
        mc.SetTriangleMesh(f"{P}/force/head", *_prism(0.008, 0.0, 0.02, r1=0.0), FORCE_RGBA)
        if self._prediction_shape is not None:
            for j in range(self._prediction_shape[0]):
                mc.SetObject(f"{P}/prediction/node_{j:03d}", Sphere(0.0025), PREDICTION_RGBA)
        self._frame_camera(p)

    def _draw_surface(self, surface, theta: np.ndarray, p: np.ndarray) -> None:
        """The planar (side, o(theta)) slab, the 3-D Ball's sphere or the Table's slab."""
        from mpfc_drake.lwr7.surfaces import Ball, Table

        mc, path, P = self._meshcat, self._path, self._prefix
        if isinstance(surface, Ball):
            mc.SetObject(f"{P}/surface", Sphere(surface.radius), ENVIRONMENT_RGBA)
            mc.SetTransform(f"{P}/surface", RigidTransform(np.asarray(surface.center)))
        elif isinstance(surface, Table):
            m = surface.outward_normal()
            mc.SetObject(f"{P}/surface", Box(2 * TABLE_HALF_SIZE_M, 2 * TABLE_HALF_SIZE_M,
                                             TABLE_THICKNESS_M), ENVIRONMENT_RGBA)
            # centred under the path's middle, its top face in the table's plane
            middle = p[len(p) // 2]
            on_plane = middle + surface.penetration(middle) * m
            mc.SetTransform(f"{P}/surface", RigidTransform(
                _rotation_z_to(m), on_plane - 0.5 * TABLE_THICKNESS_M * m))
        else:
            side, offset = surface
            n = side * path.normal(theta)
            o = np.array([offset(float(th)) for th in theta])[:, None]
            face = path.position(theta) + n * o
            back = face + n * 0.03  # 3 cm of material beyond the surface
            mc.SetTriangleMesh(f"{P}/environment", *slab_mesh(
                self._world(face), self._world(back), 0.04), ENVIRONMENT_RGBA)

    def _frame_camera(self, path_world: np.ndarray) -> None:
        """A planar task: look along +y (y1 to the right, y2 up, as in the figures) at the
        path's centre, from far enough to see the path with the forearm around it (at least
        0.8 m). A 3-D task: look at the path's centre from the front-left and above (x
        towards the viewer)."""
        lo, hi = path_world.min(axis=0), path_world.max(axis=0)
        target = 0.5 * (lo + hi)
        if self._m == 3:
            distance = max(4.0 * float(np.max(hi - lo)), 1.0)
            view = np.array([1.0, -0.6, 0.6]) / np.linalg.norm([1.0, -0.6, 0.6])
            self._meshcat.SetCameraPose(target + distance * view, target)
            return
        extent = max(3.0 * float(max(hi[0] - lo[0], hi[2] - lo[2])), 0.8)
        distance = 0.5 * extent / np.tan(np.radians(75.0 / 2))  # Meshcat's 75 deg fov
        self._meshcat.SetCameraPose(target - np.array([0.0, distance, 0.0]), target)

    # -- the animated part ------------------------------------------------------------------
    def arrow(self, y: np.ndarray, f: np.ndarray) -> tuple[RigidTransform, float]:
        """The force arrow's pose (its +z along f, at the tool y, world) and length [m]."""
        length = self._force_scale * float(np.linalg.norm(f))
        R = _rotation_z_to(world_vector(f)) if length > 1e-9 else RotationMatrix()
        return RigidTransform(R, self._world(y)[0]), length

    def _publish(self, context: Context) -> None:
        mc, robot, t, P = self._meshcat, self._robot, context.get_time(), self._prefix
        y = self.GetInputPort("tool_position").Eval(context)
        f = self.GetInputPort("force").Eval(context)
        if self._direction is not None:
            theta, _, gamma, _ = self.GetInputPort("reference").Eval(context)
            # updated path p~(theta, gamma) = p + d gamma (4.39), piece by piece
            shift = self._direction(self._piece_theta) * gamma
            for i, s in enumerate(shift):
                mc.SetTransform(f"{P}/updated_path/piece_{i:03d}",
                                RigidTransform(world_vector(s)), t)
            ref = self._world(self._direction.updated_path(theta, gamma))[0]
            mc.SetTransform(f"{P}/updated_path/reference", RigidTransform(ref), t)
        if self._m == 3:
            mc.SetTransform(f"{P}/tool", RigidTransform(y), t)
        pose, length = self.arrow(y, f)
        mc.SetTransform(f"{P}/force", pose, t)
        mc.SetProperty(f"{P}/force", "visible", length > 1e-4, t)
        mc.SetProperty(f"{P}/force/shaft", "scale", [1.0, 1.0, max(length, 1e-6)], t)
        mc.SetTransform(f"{P}/force/head", RigidTransform([0.0, 0.0, length]), t)
        if self._prediction_shape is not None:
            N1, nx = self._prediction_shape
            X = self.GetInputPort("predicted_trajectory").Eval(context).reshape(N1, nx)
            planned = bool(np.any(X))  # all zeros before the first solve
            mc.SetProperty(f"{P}/prediction", "visible", planned, t)
            if not planned:
                return
            nq = robot.nq if self._m == 3 else 2
            for j in range(N1):
                node = self._world(robot.tool_position(X[j, :nq]))[0]
                mc.SetTransform(f"{P}/prediction/node_{j:03d}", RigidTransform(node), t)
