"""The seven-joint station: ports, the FRI holding the arm, the spring law along the normal of
the table and of the ball."""

import numpy as np
import pytest
from _paths import task_ball, task_ball_circle
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from mpfc_drake.config import ConfigError, EnvironmentConfig
from mpfc_drake.lwr7.paths import task_table
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.station import Lwr7Station


def _run(station, u_system, duration):
    builder = DiagramBuilder()
    builder.AddSystem(station)
    builder.AddSystem(u_system)
    if u_system.num_input_ports():
        builder.Connect(station.GetOutputPort("state"), u_system.get_input_port(0))
    builder.Connect(u_system.get_output_port(0), station.GetInputPort("u"))
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    context = station.GetMyContextFromRoot(simulator.get_context())
    return {name: station.GetOutputPort(name).Eval(context).copy()
            for name in ("state", "tool_position", "contact_force")}


class _Press(LeafSystem):
    """u = -J(q)^T F_d N(y) - D q': push the tool with F_d [N] against the surface normal at
    the tool point, with a joint damping D = 20 1/s * diag M(q0) (a test stand-in for the
    NMPC; a push of fixed direction would slide off the frictionless ball: that equilibrium
    is unstable)."""

    def __init__(self, robot: Lwr7Model, force_N: float, geometry, q0: np.ndarray):
        super().__init__()
        self._robot, self._force, self._geometry = robot, force_N, geometry
        self._damping = 20.0 * np.diag(robot.mass_matrix(q0))
        self.DeclareVectorInputPort("state", 14)
        self.DeclareVectorOutputPort("u", 7, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self.get_input_port(0).Eval(context)
        push = -self._force * self._geometry.outward_normal(self._robot.tool_position(x[:7]))
        output.SetFromVector(self._robot.tool_jacobian(x[:7]).T @ push - self._damping * x[7:])


def test_ports_and_no_direct_feedthrough():
    station = Lwr7Station()
    assert station.GetInputPort("u").size() == 7
    sizes = {name: station.GetOutputPort(name).size()
             for name in ("state", "tool_position", "contact_force")}
    assert sizes == {"state": 14, "tool_position": 3, "contact_force": 3}
    assert not station.HasDirectFeedthrough(0, station.GetOutputPort("state").get_index())


def test_zero_torque_holds_the_arm_with_gravity_compensation():
    station = Lwr7Station()
    out = _run(station, ConstantVectorSource(np.zeros(7)), 0.5)
    assert np.max(np.abs(out["state"][:7] - POSTURE_RAD)) < 1e-9
    assert np.max(np.abs(out["state"][7:])) < 1e-9
    np.testing.assert_allclose(out["tool_position"], station.robot.tool_position(POSTURE_RAD),
                               atol=1e-9)
    # the same run with the FRI's g(q0) cancelled: the arm falls (the hold is not trivial)
    g0 = station.robot.gravity(POSTURE_RAD)
    falling = _run(Lwr7Station(), ConstantVectorSource(-g0), 0.5)
    assert np.max(np.abs(falling["state"][:7] - POSTURE_RAD)) > 0.05


@pytest.mark.parametrize("surface", ["table", "ball"])
def test_pressing_gives_the_spring_law_force_along_the_normal(surface):
    robot = Lwr7Model()
    k, force = 5000.0, 10.0 if surface == "table" else 5.0
    env = EnvironmentConfig(kind="spring", stiffness=k, damping=200.0)
    if surface == "table":
        geometry = task_table()
        start = np.array([0.45, 0.0, 0.25])
    else:
        geometry = task_ball()
        start = task_ball_circle().position(-1.0)
    q0 = robot.inverse_kinematics(start, POSTURE_RAD)
    station = Lwr7Station(geometry, env, q0=q0)
    out = _run(station, _Press(robot, force, geometry, q0), 0.6)
    f, y = out["contact_force"], out["tool_position"]
    delta = geometry.penetration(y)
    assert abs(np.linalg.norm(f) - force) < 1e-3 * force  # statics: J^T f = -u
    assert abs(f @ geometry.outward_normal(y) - k * delta) < 1e-3 * force  # (3.9) at rest
    cos = f @ geometry.outward_normal(y) / np.linalg.norm(f)
    assert np.degrees(np.arccos(min(cos, 1.0))) < 1e-6  # along the normal, no friction


def test_bad_start_and_law_are_refused():
    with pytest.raises(ConfigError, match="q0: must lie inside the joint limits"):
        Lwr7Station(q0=np.full(7, 2.5))
    with pytest.raises(ConfigError, match="environment.kind: must be one of"):
        Lwr7Station(task_table(), EnvironmentConfig(kind="drake_point"))


def test_the_seven_joint_arm_has_the_planar_arms_joint_friction():
    """robot.friction_* on the seven joints: the station applies -tau_F(q') (5.1) to every
    joint, and the controller's model assumes model_friction_scale times it."""
    from mpfc_drake.config import load_scenario
    from mpfc_drake.ocp.problem import PathFollowingOcp
    from mpfc_drake.station import Station

    b, c = [0.5, 0.4, 0.3, 0.2, 0.1, 0.1, 0.1], [0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.1]
    s = load_scenario("lwr7_helix", [f"robot.friction_viscous={b}",
                                     f"robot.friction_coulomb={c}",
                                     "robot.model_friction_scale=0.5"])
    station = Station(s)
    friction = station.GetSubsystemByName("joint_friction")
    context = station.CreateDefaultContext()
    v = np.linspace(-0.3, 0.3, 7)
    plant = station.GetSubsystemByName("plant")
    plant.SetVelocities(plant.GetMyMutableContextFromRoot(context), v)
    tau = friction.get_output_port().Eval(friction.GetMyContextFromRoot(context))
    smooth = s.robot.friction_smoothing_velocity
    np.testing.assert_allclose(tau, -(np.array(b) * v + np.array(c) * np.tanh(v / smooth)),
                               rtol=1e-14)
    model = PathFollowingOcp.from_scenario(s, task=station.task).model.friction
    np.testing.assert_allclose(model.viscous, 0.5 * np.array(b), rtol=1e-15)
    np.testing.assert_allclose(model.coulomb, 0.5 * np.array(c), rtol=1e-15)
    assert Station(load_scenario("lwr7_helix")).HasSubsystemNamed("joint_friction") is False


def test_friction_the_model_step_cannot_integrate_is_refused_before_the_build():
    """0.1 N m s/rad on the wrist (M_77 about 7e-5 kg m^2): 1.4e3 1/s, beyond RK4's 2.785 /
    3 ms; more controller.integrator_substeps take it."""
    from mpfc_drake.config import ConfigError, load_scenario
    from mpfc_drake.diagram import make_diagram

    stiff = ["robot.friction_viscous=[0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.1]"]
    with pytest.raises(ConfigError, match=r"robot\.friction_viscous: the controller model's "
                       r"friction damps the arm at 1431 1/s"):
        make_diagram(load_scenario("lwr7_table_binormal", stiff))
    from mpfc_drake.feasibility import check_friction_step
    from mpfc_drake.station import Station

    station = Station(load_scenario("lwr7_table_binormal", stiff))
    check_friction_step(station.task.robot_model, station.q0, station.task.model_friction,
                        0.003 / 2)


@pytest.mark.slow
def test_a_seven_joint_run_with_joint_friction_follows_and_presses():
    """lwr7_table_binormal with viscous and Coulomb friction on every joint the model's step
    takes, modelled exactly: the path within 1e-6 m, no fallback, status ok."""
    from mpfc_drake.config import load_scenario
    from mpfc_drake.stack import stack_of

    s = load_scenario("lwr7_table_binormal", [
        "robot.friction_viscous=[0.5, 0.5, 0.3, 0.3, 0.02, 0.01, 0.001]",
        "robot.friction_coulomb=[0.2, 0.2, 0.1, 0.1, 0, 0, 0]",
        "robot.friction_smoothing_velocity=0.1", "simulation.duration=1.0"])
    summary = stack_of(s).simulate(s).summary
    assert summary["fallbacks"] == 0 and summary["status"] == "ok"
    assert summary["mean_path_error_after_0.2s_m"] < 1e-6
