"""The seven-joint task's Meshcat scene: a short station run publishes the path, the table
or ball and the contact-force arrow, and the arrow follows the station's contact_force."""

import numpy as np
from _meshcat import RecordingMeshcat
from _paths import task_ball, task_ball_circle
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from mpfc_drake.lwr7.meshcat_scene import PREFIX, Lwr7Scene, add_lwr7_scene
from mpfc_drake.lwr7.paths import (
    task_table,
    task_table_line,
)
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.station import Lwr7Station


def _pressed_station(meshcat):
    """The station on the table, the tool 2 mm into it at the line's start, zero torque."""
    robot = Lwr7Model()
    start = task_table_line().position(task_table_line().theta_min)
    q0 = robot.inverse_kinematics(start - np.array([0.0, 0.0, 0.002]), POSTURE_RAD)
    builder = DiagramBuilder()
    station = builder.AddSystem(Lwr7Station(task_table(), q0=q0, meshcat=meshcat))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("u"))
    return builder, station


def test_a_short_run_publishes_path_table_and_force_to_meshcat():
    meshcat = Meshcat()
    builder, station = _pressed_station(meshcat)
    add_lwr7_scene(builder, station, meshcat, task_table_line(), task_table(), 0.01)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.03)
    for name in ("path", "surface", "tool", "force", "force/shaft", "force/head"):
        assert meshcat.HasPath(f"{PREFIX}/{name}"), name
    assert meshcat.HasPath("/drake/visualizer")


def test_the_arrow_is_the_published_contact_force():
    mc = RecordingMeshcat()
    builder, station = _pressed_station(None)
    scene = add_lwr7_scene(builder, station, mc, task_table_line(), task_table(), 0.01,
                           force_scale_m_per_N=0.02)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.02)
    context = station.GetMyContextFromRoot(simulator.get_context())
    scene.ForcedPublish(scene.GetMyContextFromRoot(simulator.get_context()))
    f = station.GetOutputPort("contact_force").Eval(context)
    y = station.GetOutputPort("tool_position").Eval(context)
    assert f[2] > 1.0  # the table pushes the tool up
    X = mc.transforms[f"{PREFIX}/force"]
    np.testing.assert_allclose(X.translation(), y, atol=1e-12)
    np.testing.assert_allclose(X.rotation().matrix()[:, 2], f / np.linalg.norm(f), atol=1e-12)
    length = 0.02 * np.linalg.norm(f)
    assert mc.properties[(f"{PREFIX}/force/shaft", "scale")] == [1.0, 1.0, length]
    assert mc.properties[(f"{PREFIX}/force", "visible")]
    np.testing.assert_allclose(mc.transforms[f"{PREFIX}/tool"].translation(), y, atol=1e-12)


def test_the_ball_is_drawn_at_its_centre_and_free_space_has_no_surface():
    mc = RecordingMeshcat()
    Lwr7Scene(mc, task_ball_circle(), task_ball(), 0.01)
    assert f"{PREFIX}/surface" in mc.objects
    np.testing.assert_allclose(mc.transforms[f"{PREFIX}/surface"].translation(),
                               task_ball().center)
    mc = RecordingMeshcat()
    Lwr7Scene(mc, task_ball_circle(), None, 0.01)
    assert f"{PREFIX}/surface" not in mc.objects and f"{PREFIX}/path" in mc.objects
