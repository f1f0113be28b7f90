"""Drake's own compliant point contact against a flat wall: a cross-check of the environment.

``environment.kind: drake_point`` replaces :class:`~.environment.PathWall`'s force law by
MultibodyPlant's point contact between the tool's collision sphere (``tool_tip_collision``,
radius 5 mm) and a thick box welded to the world whose material lies on the side
``side * n`` of a line path. The two are built to agree:

- Geometry. The environment's depth is that of the tool *point* past the surface,
  delta = side n^T (y - p) - surface_offset. Drake measures the penetration of the sphere's
  surface. The box face is therefore put ``radius + surface_offset`` beyond the path along
  ``side * n``, so that Drake's penetration equals delta exactly.
- Stiffness. Drake combines the point stiffnesses of two geometries in series,
  k = k1 k2 / (k1 + k2) (``GetCombinedPointContactStiffness`` in Drake's
  multibody/plant/contact_properties.cc), and the Hunt-Crossley dissipations by the
  stiffness-weighted mean k2/(k1+k2) d1 + k1/(k1+k2) d2. Wall and tool both get 2 k_e and
  the same dissipation d, so the pair has k_e and d.
- Dissipation. The discrete plant uses the SAP solver (``DiscreteContactApproximation.kSap``),
  whose point contact is linear Kelvin-Voigt with a dissipation time constant tau_d
  (``relaxation_time``; the pair's is the sum of both geometries'): the wall gets
  tau_d = damping / stiffness and the tool 0, so f = k_e delta + damping delta', the
  environment's (3.9). ``hunt_crossley_dissipation`` = damping / stiffness is set too, for
  the approximations that use it (kTamsi, kSimilar, kLagged: f = k delta (1 + d delta')).
- Friction. Both geometries get mu = environment.friction; Drake's combination
  2 mu1 mu2 / (mu1 + mu2) gives mu back. Drake's friction is regularized, not the tanh of
  (3.10), so only the frictionless case is an exact cross-check.

The wall collides with the tool sphere only: collisions between the wall and the arm's other
geometries (the flange cylinder, the wrist sphere) are filtered out, so the contact is the
tool point's, as in the thesis's model.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
    RoleAssign,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    ContactModel,
    ContactResults,
    CoulombFriction,
    DiscreteContactApproximation,
    MultibodyPlant,
)
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    LeafSystem,
    OutputPort,
)

from mpfc_drake.config import EnvironmentConfig
from mpfc_drake.paths import Line, Path
from mpfc_drake.robot import TOOL_FRAME, TOOL_LINK, RobotModel

#: Name of the tool's collision sphere in the URDF.
TOOL_COLLISION = "tool_tip_collision"
#: Wall geometry names (collision, visual).
WALL_NAME = "drake_point_wall"
#: Wall box size: margin beyond the line's ends [m], extent across the plane (world y) [m],
#: thickness along the material side [m].
WALL_MARGIN = 0.1
WALL_WIDTH = 0.2
WALL_THICKNESS = 0.1
#: The tool sphere's radius [m] in the URDF (read from the geometry when available).
TOOL_RADIUS = 0.005


def _plane_to_world(v2: np.ndarray) -> np.ndarray:
    """A path-plane vector (y1, y2) as a world vector (x, 0, z)."""
    return np.array([v2[0], 0.0, v2[1]])


def contact_properties(env_config: EnvironmentConfig, stiffness: float,
                       relaxation_time: float) -> ProximityProperties:
    """Point-contact proximity properties of one geometry of the pair."""
    props = ProximityProperties()
    k = env_config.stiffness
    d = env_config.damping / k if k > 0 else 0.0
    mu = env_config.friction
    AddContactMaterial(dissipation=d, point_stiffness=stiffness,
                       friction=CoulombFriction(mu, mu), properties=props)
    props.AddProperty("material", "relaxation_time", relaxation_time)
    return props


def _tool_collision_geometry(plant: MultibodyPlant, scene_graph: SceneGraph):
    inspector = scene_graph.model_inspector()
    tool = plant.GetBodyByName(TOOL_LINK)
    for gid in plant.GetCollisionGeometriesForBody(tool):
        if inspector.GetName(gid).split("::")[-1] == TOOL_COLLISION:
            return gid
    raise RuntimeError(f"drake_point: the URDF's tool link has no collision geometry "
                       f"named {TOOL_COLLISION!r}")


def wall_pose(path: Line, env_config: EnvironmentConfig, radius: float,
              origin: np.ndarray) -> tuple[RigidTransform, np.ndarray]:
    """(X_WB, size): the wall box's pose in the world and its size (tangent, y, normal).

    The box's x axis is the path's tangent, its z axis the material side ``side * n``; its
    face -z sits ``radius + surface_offset`` beyond the path along the material side.
    """
    t = np.asarray(path.tangent(path.theta_min), dtype=float)
    m = env_config.side * np.asarray(path.normal(path.theta_min), dtype=float)
    length = float(np.linalg.norm(path.end - path.start)) + 2 * WALL_MARGIN
    mid = 0.5 * (path.start + path.end)
    face = mid + m * (radius + env_config.surface_offset)
    center = face + m * (0.5 * WALL_THICKNESS)
    x_axis, z_axis = _plane_to_world(t), _plane_to_world(m)
    y_axis = np.cross(z_axis, x_axis)
    R = RotationMatrix(np.column_stack([x_axis, y_axis, z_axis]))
    X_WB = RigidTransform(R, np.asarray(origin, dtype=float) + _plane_to_world(center))
    return X_WB, np.array([length, WALL_WIDTH, WALL_THICKNESS])


def add_drake_point_contact_wall(plant: MultibodyPlant, scene_graph: SceneGraph, path: Path,
                                 env_config: EnvironmentConfig,
                                 robot: RobotModel | None = None) -> None:
    """Before ``plant.Finalize()``: weld the wall box to the world, give it and the tool
    sphere point-contact properties of combined stiffness ``env_config.stiffness``, and set
    the plant to point contact (discrete plants: the SAP approximation).

    ``robot`` supplies the path plane's origin (joint 2's axis); default a new RobotModel.
    """
    if not isinstance(path, Line):
        raise ValueError("drake_point: needs a line path (a flat wall)")
    if plant.is_finalized():
        raise RuntimeError("add_drake_point_contact_wall must be called before Finalize()")
    origin = (robot or RobotModel()).origin
    k = env_config.stiffness
    tau_d = env_config.damping / k
    tool_gid = _tool_collision_geometry(plant, scene_graph)
    shape = scene_graph.model_inspector().GetShape(tool_gid)
    radius = float(shape.radius()) if hasattr(shape, "radius") else TOOL_RADIUS
    _move_tool_sphere_to_tool_tip(plant, scene_graph, tool_gid)
    # Tool: 2 k, no dissipation time of its own (the pair's tau_d is the sum of both).
    scene_graph.AssignRole(plant.get_source_id(), tool_gid,
                           contact_properties(env_config, 2.0 * k, 0.0), RoleAssign.kReplace)
    X_WB, size = wall_pose(path, env_config, radius, origin)
    box = Box(*size)
    world = plant.world_body()
    wall_gid = plant.RegisterCollisionGeometry(world, X_WB, box, WALL_NAME,
                                               contact_properties(env_config, 2.0 * k, tau_d))
    plant.RegisterVisualGeometry(world, X_WB, box, WALL_NAME + "_visual",
                                 np.array([0.6, 0.6, 0.8, 0.4]))
    # Only the tool point touches the wall.
    others = [g for i in range(plant.num_bodies())
              for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i)))
              if g not in (tool_gid, wall_gid)]
    if others:
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeBetween(GeometrySet(wall_gid),
                                                        GeometrySet(others)))
    plant.set_contact_model(ContactModel.kPoint)
    if plant.time_step() > 0.0:
        plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)


def _move_tool_sphere_to_tool_tip(plant: MultibodyPlant, scene_graph: SceneGraph,
                                  tool_gid) -> None:
    """Center the tool's spheres (collision and visual) on the ``tool_tip`` frame.

    The URDF puts the sphere at the flange; robot.add_robot adds ``tool_tip`` tool_length
    beyond it. With a tool (tool_length > 0) the contact must be at the tip, the point
    y = h(q) the controller and the contact block (ToolContact) use.
    """
    if not plant.HasFrameNamed(TOOL_FRAME):
        return
    X_BT = plant.GetFrameByName(TOOL_FRAME).GetFixedPoseInBodyFrame()
    inspector = scene_graph.model_inspector()
    tool = plant.GetBodyByName(TOOL_LINK)
    for gid in [tool_gid] + list(plant.GetVisualGeometriesForBody(tool)):
        if not np.allclose(inspector.GetPoseInFrame(gid).translation(), X_BT.translation()):
            shape = inspector.GetShape(gid)
            if isinstance(shape, Sphere):
                scene_graph.ChangeShape(plant.get_source_id(), gid, Sphere(shape.radius()), X_BT)


class ToolContactForce(LeafSystem):
    """The contact force of Drake's point contact on the tool, in path-plane coordinates.

    .. pydrake_system::

        name: ToolContactForce
        input_ports:
        - contact_results
        output_ports:
        - contact_force

    contact_force: sum over the point pairs that involve the tool body of the force on the
    tool [N], as (world x, world z) = (y1, y2); the same convention as
    the contact block's (ToolContact's) ``contact_force``.
    """

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        self._tool = plant.GetBodyByName(TOOL_LINK).index()
        self.DeclareAbstractInputPort("contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("contact_force", 2, self._calc)

    def tool_force(self, results: ContactResults) -> np.ndarray:
        """Force on the tool in world coordinates (3-vector) [N]."""
        f = np.zeros(3)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f_B = np.asarray(info.contact_force())  # on body B, world frame
            if info.bodyB_index() == self._tool:
                f += f_B
            if info.bodyA_index() == self._tool:
                f -= f_B
        return f

    def _calc(self, context: Context, output: BasicVector) -> None:
        results = self.get_input_port(0).Eval(context)
        f = self.tool_force(results)
        output.SetFromVector([f[0], f[2]])


def add_tool_contact_force_output(builder: DiagramBuilder, plant: MultibodyPlant,
                                  robot: RobotModel) -> OutputPort:
    """Add a :class:`ToolContactForce` named ``drake_contact_force`` fed by the plant's
    contact results; return its ``contact_force`` port (force on the tool, path plane)."""
    del robot  # the planar convention (world x, z) needs no model
    system = builder.AddNamedSystem("drake_contact_force", ToolContactForce(plant))
    builder.Connect(plant.get_contact_results_output_port(), system.get_input_port(0))
    return system.get_output_port(0)
