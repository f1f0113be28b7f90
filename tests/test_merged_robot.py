"""The planar arm with its welded links merged (mpfc_drake.merged_robot) against the URDF's."""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.robot import TOOL_FRAME, add_robot


def _plants(tool_length: float = 0.06):
    """(plant, scene_graph) of the URDF's arm, then of the merged one."""
    plants = []
    for merge in (False, True):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        add_robot(plant, tool_length, collision=False, merge_welded=merge)
        plant.Finalize()
        plants.append((plant, scene_graph))
    return plants


def _visuals_in_world(plant, scene_graph, q) -> dict[str, np.ndarray]:
    """Each visual geometry's name -> its pose in the world (4x4) at q."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    inspector = scene_graph.model_inspector()
    poses = {}
    for b in plant.GetBodyIndices(plant.world_body().model_instance()) + plant.GetBodyIndices(
            plant.GetModelInstanceByName("lwr4_planar")):
        body = plant.get_body(b)
        for g in plant.GetVisualGeometriesForBody(body):
            X = body.body_frame().CalcPoseInWorld(context) @ inspector.GetPoseInFrame(g)
            poses[inspector.GetName(g).split("::")[-1]] = X.GetAsMatrix4()
    return poses


def test_merged_robot_has_the_urdf_dynamics_and_frames():
    (urdf, _), (merged, _) = _plants()
    assert (urdf.num_bodies(), merged.num_bodies()) == (10, 3)  # world + one body a joint
    assert [urdf.get_joint_actuator(i).name() for i in urdf.GetJointActuatorIndices()] == \
        [merged.get_joint_actuator(i).name() for i in merged.GetJointActuatorIndices()]
    cu, cm = urdf.CreateDefaultContext(), merged.CreateDefaultContext()
    links = [urdf.get_body(b).name() for b in urdf.GetBodyIndices(urdf.GetModelInstanceByName(
        "lwr4_planar"))] + [TOOL_FRAME]
    rng = np.random.default_rng(0)
    for _ in range(10):
        x, u = rng.uniform(-2.0, 2.0, 4), rng.uniform(-5.0, 5.0, 2)
        for plant, context in ((urdf, cu), (merged, cm)):
            plant.SetPositionsAndVelocities(context, x)
            plant.get_actuation_input_port().FixValue(context, u)
        np.testing.assert_allclose(merged.CalcMassMatrix(cm), urdf.CalcMassMatrix(cu),
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(merged.CalcBiasTerm(cm), urdf.CalcBiasTerm(cu), atol=1e-12)
        np.testing.assert_allclose(merged.CalcGravityGeneralizedForces(cm),
                                   urdf.CalcGravityGeneralizedForces(cu), atol=1e-11)
        np.testing.assert_allclose(merged.EvalTimeDerivatives(cm).CopyToVector(),
                                   urdf.EvalTimeDerivatives(cu).CopyToVector(),
                                   rtol=1e-11, atol=1e-11)
        for name in links:  # every link is a frame of its name, at the URDF link's pose
            X_u = urdf.GetFrameByName(name).CalcPoseInWorld(cu).GetAsMatrix4()
            X_m = merged.GetFrameByName(name).CalcPoseInWorld(cm).GetAsMatrix4()
            np.testing.assert_allclose(X_m, X_u, atol=1e-14)


def test_merged_robot_keeps_the_visual_geometry_and_limits():
    (urdf, urdf_scene), (merged, merged_scene) = _plants()
    q = np.array([0.7, -1.1])
    visuals = [_visuals_in_world(p, s, q) for p, s in ((urdf, urdf_scene),
                                                       (merged, merged_scene))]
    assert sorted(visuals[1]) == sorted(visuals[0]) and len(visuals[0]) == 9
    for name, X in visuals[0].items():  # the same shapes where the URDF's arm draws them
        np.testing.assert_allclose(visuals[1][name], X, atol=1e-14)
    assert merged.num_collision_geometries() == 0
    def joint(j):
        return [j.position_lower_limits(), j.position_upper_limits(), j.velocity_lower_limits(),
                j.velocity_upper_limits(), j.acceleration_lower_limits(),
                j.acceleration_upper_limits(), j.default_damping(), j.default_positions()]

    def actuator(a):
        return [a.name(), a.joint().name(), a.effort_limit(), a.default_rotor_inertia(),
                a.default_gear_ratio()]

    for name in ("lwr_joint_2", "lwr_joint_4"):
        for a, b in zip(joint(urdf.GetJointByName(name)), joint(merged.GetJointByName(name)),
                        strict=True):
            np.testing.assert_array_equal(b, a)
    assert [actuator(urdf.get_joint_actuator(i)) for i in urdf.GetJointActuatorIndices()] == \
        [actuator(merged.get_joint_actuator(i)) for i in merged.GetJointActuatorIndices()]


def test_merge_welded_refuses_collision_geometry():
    with pytest.raises(ValueError, match="merge_welded needs collision=False"):
        add_robot(MultibodyPlant(0.0), collision=True, merge_welded=True)
