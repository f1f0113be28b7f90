"""The NMPC block from its OCP and its own settings (systems/nmpc_settings.py), read by one
function from a scenario of either arm; assembly.py's ``make_controller`` builds both
arms' blocks that way."""

import pytest

from mpfc_drake.admittance import contact_torque_filter_gain
from mpfc_drake.assembly import make_controller
from mpfc_drake.config import load_any_scenario, load_scenario
from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp
from mpfc_drake.systems.nmpc import NmpcController
from mpfc_drake.systems.nmpc_settings import NmpcSettings, nmpc_settings
from mpfc_drake.task import make_lwr7_task as make_task
from mpfc_drake.task import make_task as make_planar_task

DELAYED = ("force_sensor.delay_steps=4", "controller.delay_compensation=true",
           "controller.delay_compensation_method=forward_simulation",
           "controller.contact_torque_lowpass=0.75", "velocity_estimator.enabled=true",
           "controller.velocity_lag_compensation=true")


@pytest.mark.parametrize("name", ["force_delay", "lwr7_table_binormal"])
def test_the_settings_are_the_scenarios_keys_in_either_schema(name):
    s = load_any_scenario(name, list(DELAYED))
    c = s.controller
    got = nmpc_settings(s, initial_theta=-1.5)
    assert got == NmpcSettings(
        solver=c.solver, max_iterations=c.max_iterations,
        qp_solver=c.qp_solver, delay_steps=4,
        delay_compensation=True, delay_method="forward_simulation",
        assumed_stiffness=s.assumed_stiffness,
        contact_torque_gain=contact_torque_filter_gain(4, c.period, 0.75),
        velocity_lag_compensation=True, initial_theta=-1.5)
    assert 0.0 < got.contact_torque_gain < 1.0  # a delay: the low-pass is on
    off = nmpc_settings(load_any_scenario(name, [*DELAYED, "velocity_estimator.enabled=false"]))
    assert not off.velocity_lag_compensation  # only with the difference-quotient estimator
    assert off.initial_theta == 0.0


def test_the_planar_block_is_built_from_its_ocp_and_settings():
    s = load_scenario("force_delay", ["controller.solver=rti",
                                      "controller.delay_compensation=true"])
    a = make_controller(s, make_planar_task(s), initial_theta=0.25)  # the diagram's factory
    b = NmpcController(PathFollowingOcp.from_scenario(s), nmpc_settings(s, 0.25))
    assert a.ocp.s == b.ocp.s and a.solver_name == b.solver_name == "rti"
    for attr in ("_delay", "_delay_method", "_tau_gain", "_lag_compensation", "_k_hat"):
        assert getattr(a, attr) == getattr(b, attr), attr
    assert a._delay == s.force_sensor.delay_steps > 0
    ref_a = a.CreateDefaultContext().get_discrete_state(a._ref).get_value()
    ref_b = b.CreateDefaultContext().get_discrete_state(b._ref).get_value()
    assert ref_a[0] == ref_b[0] == 0.25 and (ref_a == ref_b).all()  # theta_0
    default = NmpcController(b.ocp)  # NmpcSettings' defaults
    assert default.solver_name == "snopt" and default._delay == 0 and default._tau_gain == 1.0


def test_the_seven_joint_ocp_settings_come_from_the_shared_sections():
    s = load_any_scenario("lwr7_table_binormal")
    task = make_task(s)
    settings = OcpSettings.from_scenario(s, task)
    c, limits = s.controller, task.robot.limits
    assert settings.theta_bounds == s.path.parameter_range() == (s.path.theta_min,
                                                                 s.path.theta_max)
    assert settings.theta_final == s.path.theta_max
    assert settings.period_s == c.period and settings.horizon_steps == c.horizon_steps
    assert settings.weights_w == tuple(c.weights_w) and settings.weights_r == tuple(c.weights_r)
    assert settings.gamma_bounds == tuple(s.admittance.gamma_bounds)
    assert settings.q_bound == tuple(c.limit_fraction * limits.upper_rad)
    assert all(0.0 < u <= c.limit_fraction * e  # g(q) along the path taken off
               for u, e in zip(settings.u_bound, limits.effort_N_m, strict=True))
    assert settings.posture == tuple(task.posture) and len(settings.posture) == 7
    assert PathFollowingOcp.from_scenario(s, task=task).s == settings


def test_one_controller_section_for_both_arms():
    """One controller section with each arm's defaults (ARM_DEFAULTS): the keys both arms
    read reach the seven-joint OCP and block as they reach the planar."""
    from mpfc_drake.config.schema import ControllerConfig

    assert type(load_any_scenario("lwr7_helix").controller) is ControllerConfig
    shared = ("controller.integrator_substeps=2", "controller.input_cost_reference=zero",
              "controller.theta_final=-0.5", "controller.qp_solver=osqp")
    s = load_any_scenario("lwr7_helix", list(shared))
    settings = OcpSettings.from_scenario(s, make_task(s))
    assert (settings.substeps, settings.input_reference, settings.theta_final) == (
        2, "zero", -0.5)
    assert nmpc_settings(s).qp_solver == "osqp"
    planar = load_scenario("circle_pf", list(shared))
    assert OcpSettings.from_scenario(planar).substeps == 2
    default = OcpSettings.from_scenario(load_any_scenario("lwr7_helix"), make_task(s))
    assert (default.substeps, default.input_reference, default.theta_final) == (
        1, "held_force", 0.0)
