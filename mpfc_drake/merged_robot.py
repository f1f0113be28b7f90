"""The planar arm's URDF with its welded links merged: one rigid body per joint.

The planar LWR IV has ten bodies (world, links 0-7, the tool) and two revolute joints: the
other joints of the URDF are fixed. Drake's MultibodyPlant runs its articulated-body
recursion over every body, welded or not, so each derivative evaluation of the simulated
arm costs more than that of the same arm as three bodies (benchmarks/RESULTS.md, the
simulation floor). A set of links welded together is one rigid body, so
merging them is no approximation: the merged body's mass, centre of mass and rotational
inertia are the composite ones (Drake's CalcSpatialInertia of the welded links), and the
equations of motion are those of the URDF's plant to round-off (tests/test_merged_robot.py
compares M(q), the bias and gravity terms, qdd and every frame's pose at random states).

Everything else a script looks up by name stays: each URDF link becomes a frame of that
name on its merged body (the merged bodies keep the names of the links next to their
joints, lwr_link_2 and lwr_link_4), the joints and actuators keep their names, order,
limits, damping and rotor inertias, and the links' visual geometry is registered on the
merged bodies at the same poses (Meshcat draws the same arm). Collision geometry is not
merged: the station keeps the URDF's plant when Drake's contact needs it (drake_point).
Written by hand because Drake's own merging of welded links (its SpanningForest's
option) is not exposed in pydrake.
"""

from __future__ import annotations

from pydrake.geometry import GeometryInstance, SceneGraph
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    JointActuatorIndex,
    JointIndex,
    ModelInstanceIndex,
    RevoluteJoint,
    RigidBody,
)


def _welded_groups(urdf: MultibodyPlant) -> dict[int, int]:
    """Body index -> index of its group's root: the body whose inboard joint moves (or the
    world), reached from each body through the fixed joints towards the base."""
    inboard = {}
    for i in range(urdf.num_joints()):
        joint = urdf.get_joint(JointIndex(i))
        inboard[int(joint.child_body().index())] = joint
    root = {}
    for i in range(urdf.num_bodies()):
        b = i
        while b in inboard and inboard[b].type_name() == "weld":
            b = int(inboard[b].parent_body().index())
        root[i] = b
    return root


def add_merged_robot(plant: MultibodyPlant, urdf_text: str, base_link: str) -> ModelInstanceIndex:
    """Add the URDF ``urdf_text`` (base ``base_link`` welded to the world) to ``plant`` with
    its welded links merged into one body per revolute joint; returns the model instance.
    Only revolute joints may move (the planar arm); visual geometry is copied when
    ``plant`` is registered with a SceneGraph, collision geometry never."""
    urdf, scene = MultibodyPlant(0.0), SceneGraph()
    urdf.RegisterAsSourceForSceneGraph(scene)
    (source,) = Parser(urdf).AddModelsFromString(urdf_text, "urdf")
    urdf.WeldFrames(urdf.world_frame(), urdf.GetFrameByName(base_link, source))
    urdf.Finalize()
    context = urdf.CreateDefaultContext()  # q = 0: the poses within a welded group
    instance = plant.AddModelInstance(urdf.GetModelInstanceName(source))
    root = _welded_groups(urdf)
    world = int(urdf.world_body().index())

    def frame_of_root(r: int):
        return urdf.get_body(BodyIndex(r)).body_frame()

    merged: dict[int, RigidBody] = {world: plant.world_body()}
    for r in sorted(set(root.values()) - {world}):
        members = [BodyIndex(b) for b, rb in root.items() if rb == r]
        # The composite spatial inertia of the group about its root's origin, in its frame.
        inertia = urdf.CalcSpatialInertia(context, frame_of_root(r), members)
        merged[r] = plant.AddRigidBody(urdf.get_body(BodyIndex(r)).name(), instance, inertia)
    inspector = scene.model_inspector()
    registered = plant.geometry_source_is_registered()
    for b, r in root.items():
        if b == world:
            continue
        body = urdf.get_body(BodyIndex(b))
        X_RB = urdf.CalcRelativeTransform(context, frame_of_root(r), body.body_frame())
        if b != r:  # the link as a frame of its merged body
            plant.AddFrame(FixedOffsetFrame(body.name(), merged[r].body_frame(), X_RB,
                                            instance))
        if registered:
            for g in urdf.GetVisualGeometriesForBody(body):
                geometry = GeometryInstance(X_RB @ inspector.GetPoseInFrame(g),
                                            inspector.GetShape(g),
                                            inspector.GetName(g).split("::")[-1])
                geometry.set_illustration_properties(inspector.GetIllustrationProperties(g))
                plant.RegisterVisualGeometry(merged[r], geometry)
    for i in range(urdf.num_joints()):
        joint = urdf.get_joint(JointIndex(i))
        if joint.type_name() == "weld":
            continue
        if joint.type_name() != "revolute":
            raise ValueError(f"merged robot: joint {joint.name()} is {joint.type_name()}; "
                             "only revolute and fixed joints are merged")
        frames = []
        for frame, side, label in ((joint.frame_on_parent(), joint.parent_body(), "parent"),
                                   (joint.frame_on_child(), joint.child_body(), "child")):
            r = root[int(side.index())]  # the joint's frame on the merged body
            X_RF = urdf.CalcRelativeTransform(context, frame_of_root(r), frame)
            frames.append(plant.AddFrame(FixedOffsetFrame(
                f"{joint.name()}_{label}", merged[r].body_frame(), X_RF, instance)))
        new = plant.AddJoint(RevoluteJoint(joint.name(), frames[0], frames[1],
                                           joint.revolute_axis(), joint.default_damping()))
        new.set_default_positions(joint.default_positions())
        new.set_position_limits(joint.position_lower_limits(), joint.position_upper_limits())
        new.set_velocity_limits(joint.velocity_lower_limits(), joint.velocity_upper_limits())
        new.set_acceleration_limits(joint.acceleration_lower_limits(),
                                    joint.acceleration_upper_limits())
    for i in range(urdf.num_actuators()):
        actuator = urdf.get_joint_actuator(JointActuatorIndex(i))
        new = plant.AddJointActuator(actuator.name(),
                                     plant.GetJointByName(actuator.joint().name(), instance),
                                     actuator.effort_limit())
        new.set_default_rotor_inertia(actuator.default_rotor_inertia())
        new.set_default_gear_ratio(actuator.default_gear_ratio())
    return instance
