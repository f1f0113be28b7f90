"""The NMPC block's per-sample shortcuts against the plain computations they
replace: the closed-form tool kinematics against Pinocchio, the parameters p, the virtual
states' projection, the finiteness test, the contact record and the update's diagnostics."""

from __future__ import annotations

import numpy as np
import pytest

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.problem import PathFollowingOcp
from mpfc_drake.systems.nmpc import all_finite


@pytest.fixture(scope="module")
def force_ocp():
    return PathFollowingOcp.from_scenario(load_scenario("circle_force"))


def test_ocp_tool_kinematics_is_pinocchio(force_ocp):
    """The OCP's h(q), J(q) (robot.py's PlanarToolKinematics) are Pinocchio's to 1e-13; a
    non-finite q gives Pinocchio's NaN (the block's measurement check then falls back)."""
    ocp, robot = force_ocp, force_ocp.robot
    assert ocp._planar is not None
    for q in np.random.default_rng(1).uniform(-2.5, 2.5, (50, 2)):
        y, J = ocp.tool_kinematics(q)
        np.testing.assert_allclose(y, robot.tool_position(q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(J, robot.tool_jacobian(q), rtol=0, atol=1e-13)
    for bad in ([np.inf, 0.3], [np.nan, 0.3]):
        y, J = ocp.tool_kinematics(np.array(bad))
        assert np.isnan(y).all() and np.isnan(J).all()


@pytest.mark.parametrize("name, overrides", [
    ("circle_force", []), ("sine_force", []),
    ("circle_force", ["controller.kind=predictive_impedance", "controller.force_weight=2000"])])
def test_parameters_are_the_pinocchio_formulas(name, overrides):
    """p = (J(q_0)^T f_tool, -d^T f_tool, gamma_d [, d^T (h(q_0) - p(theta_0))]) (5.2a,
    4.23, 4.30, 3.31) with Pinocchio's h and J, whether the block passes (y, J, d) or not."""
    from mpfc_drake.diagram import make_diagram

    ocp = make_diagram(load_scenario(name, overrides)).controller.ocp
    assert ocp.cost.force_residual == bool(overrides)  # (3.31) with its depth parameter
    robot, L = ocp.robot, ocp.layout
    rng = np.random.default_rng(2)
    for _ in range(20):
        theta = float(rng.uniform(-6.0, -0.5))
        q = robot.inverse_kinematics(ocp.path.position(theta)) + rng.normal(0.0, 0.02, 2)
        f = rng.normal(0.0, 5.0, 2)
        d = ocp.direction(theta)
        y, J = robot.tool_position(q), robot.tool_jacobian(q)
        expected = [*(J.T @ f), -float(d @ f), ocp.nominal_gamma_reference]
        if ocp.cost.force_residual:
            expected.append(float(d @ (y - ocp.path.position(theta))))
        assert len(expected) == ocp.n_param
        tool = ocp.tool_terms(q.tolist(), theta)
        np.testing.assert_allclose(tool[0], y, rtol=0, atol=1e-13)
        np.testing.assert_allclose(tool[1], J, rtol=0, atol=1e-13)
        for p in (ocp.parameters(q, theta, f),
                  ocp.parameter_list(theta, f.tolist(), None, tool)):
            np.testing.assert_allclose(p, expected, rtol=0, atol=1e-12)
        assert ocp.parameters(q, theta, f, 0.003)[L.gamma_reference] == 0.003


def _clip_reference(ocp, z):
    """viable_virtual_state as np.clip in turn: the state bounds, gamma's, the braking."""
    z = np.clip(z, ocp.x_lower[ocp.layout.virtual], ocp.x_upper[ocp.layout.virtual])
    if ocp.admittance is not None:
        z[2] = np.clip(z[2], *ocp.s.gamma_bounds)
    room = 2.0 * (ocp.s.theta_bounds[1] - z[0]) / ocp.s.period_s
    z[1] = min(z[1], max(room, 0.0))
    return z


def test_viable_virtual_state_is_the_clips(force_ocp):
    ocp = force_ocp
    rng = np.random.default_rng(3)
    cases = [rng.uniform([-7, -0.2, -0.05, -1], [0.2, 0.6, 0.05, 1]) for _ in range(200)]
    cases += [np.array([-1e-9, 0.3, 0.0, 0.0]), np.array([np.nan, 0.1, np.nan, 0.0]),
              np.array([-3.0, np.nan, 0.01, np.inf]), np.array([-0.0, -0.0, -0.0, 0.0])]
    for z in cases:
        np.testing.assert_array_equal(ocp.viable_virtual_state(z), _clip_reference(ocp, z))


def test_all_finite_is_isfinite_all():
    rng = np.random.default_rng(4)
    arrays = [rng.normal(size=(11, 8)), rng.normal(size=8), np.zeros(0),
              np.array([1e308, 1e308]),  # finite entries whose sum overflows
              np.array([np.inf, -np.inf]), np.array([1.0, np.nan]),
              np.array([[0.0, np.inf]]), np.array([-1e308, -1e308, 1.0]),
              np.full((3, 2), 1e200), np.array([[1.0, np.nan], [0.0, 2.0]])]
    for a in arrays:
        for b in arrays:
            assert all_finite(a, b) == bool(np.isfinite(a).all() and np.isfinite(b).all())


def test_contact_record_shifts_the_depths():
    """The record (f_lp, seen, depth_contact, force_contact, depths newest first): the depth
    of now enters, the oldest leaves, and ContactAntiWindup.update sees the oldest kept
    (the depth when the delayed force was sensed); the limit holds x0's gamma and p's f."""
    from mpfc_drake.diagram import make_diagram

    block = make_diagram(load_scenario("force_delay")).controller
    ocp, L, windup = block.ocp, block.layout, block._anti_windup
    assert windup is not None and block._n_contact == 4 + 5 + 1
    theta = -2.0
    q = ocp.robot.inverse_kinematics(ocp.path.position(theta))
    y, d = ocp.robot.tool_position(q), ocp.direction(theta)
    depth_now = float(d @ (y - ocp.path.position(theta)))
    p = ocp.parameters(q, theta, np.array([3.0, -4.0])).tolist()
    held = 0
    for gamma, seen in ((0.001, 1.0), (0.05, 1.0), (0.05, 0.0)):
        x0 = [*q, 0.0, 0.0, theta, 0.1, gamma, 0.2]
        rec = [0.5, seen, 0.0012, 9.8, *np.linspace(1e-3, 2e-3, 6)]
        *expected, limit = windup.update(0.5, seen > 0.5, 0.0012, 9.8, p[L.force], rec[-2])
        x, pp = list(x0), list(p)
        out = block._contact_anti_windup(rec, x, pp, y.tolist(), d.tolist())
        np.testing.assert_allclose(out[:4], [expected[0], float(expected[1]), *expected[2:]])
        np.testing.assert_allclose(out[4], depth_now, atol=1e-15)
        assert out[5:] == rec[4:-1]
        if limit is not None and gamma >= limit:  # held at the limit, at rest, f at (4.38)
            held += 1
            assert x[L.gamma] == limit and x[L.gamma_dot] == 0.0
            a = ocp.admittance
            assert pp[L.force] == a.desired_force_N - a.stiffness_N_per_m * (
                limit - p[L.gamma_reference])
        else:
            assert x == x0 and pp == p
    assert held == 1  # (0.05, seen): the contact lost, gamma beyond the limit


def test_update_counts_fallbacks_in_place():
    """ControllerBase._update reads the discrete state Drake copied into its output and
    adds to the diagnostics' counters there: two injected failures count two fallbacks."""
    from pydrake.systems.analysis import Simulator

    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.systems.controller_base import DIAGNOSTICS

    parts = make_diagram(load_scenario("circle_force", [  # the samples at 6 and 9 ms fail
        "simulation.duration=0.03",
        "faults=[{kind: solver_failure, start: 0.0055, duration: 0.006}]"]))
    block = parts.controller
    sim = Simulator(parts.diagram)
    sim.Initialize()
    sim.AdvanceTo(0.0205)
    ctx = block.GetMyContextFromRoot(sim.get_context())
    diag = block.GetOutputPort("diagnostics").Eval(ctx)
    assert diag[DIAGNOSTICS.index("fallbacks")] == 2.0
    assert diag[DIAGNOSTICS.index("solver_ok")] == 1.0
    assert diag[DIAGNOSTICS.index("solve_time")] > 0.0


@pytest.fixture(scope="module")
def table_ocp():
    return PathFollowingOcp.from_scenario(load_scenario("lwr7_table_binormal"))


def test_seven_joint_kinematics_in_one_pass(table_ocp):
    """(h(q), J(q)) of one kinematics pass (tool_position_jacobian) are tool_position's and
    tool_jacobian's to the bit, and tool_terms gives them as lists (y) and the array (J)."""
    ocp, robot = table_ocp, table_ocp.robot
    assert ocp._planar is None and ocp._position_jacobian is not None
    for q in np.random.default_rng(5).uniform(-2.9, 2.9, (200, 7)):
        y, J = robot.tool_position_jacobian(q)
        np.testing.assert_array_equal(y, robot.tool_position(q))
        np.testing.assert_array_equal(J, robot.tool_jacobian(q))
        ty, tJ, td = ocp.tool_terms(q.tolist(), -1.0)
        assert ty == y.tolist() and td == ocp.direction(-1.0).tolist()
        np.testing.assert_array_equal(tJ, J)


def test_path_and_direction_lists_are_the_arrays(force_ocp, table_ocp):
    """position_list and ForceDirection.at are position(theta).tolist() and
    d(theta).tolist() to the bit: the table's line (its constant binormal, turned into the
    table), a planar circle's normal, a line in the plane and a fixed axis."""
    from mpfc_drake.admittance import ForceDirection
    from mpfc_drake.paths import Line

    line = Line([0.1, -0.3], [0.45, 0.2], -3.0, 0.5)
    directions = [table_ocp.direction, force_ocp.direction,
                  ForceDirection(line, "axis", (0.3, -0.4), -1.0),
                  ForceDirection(line, "tangential")]
    assert table_ocp.direction._constant is not None  # the table's binormal, held
    thetas = [*np.random.default_rng(6).uniform(-7.0, 1.0, 100).tolist(), -0.0, np.nan]
    for d in directions:
        for theta in thetas:
            assert d.path.position_list(theta) == d.path.position(theta).tolist() or (
                np.isnan(theta))
            np.testing.assert_array_equal(d.at(theta), d(theta))
    first = table_ocp.direction.at(-1.0)
    first[0] = 5.0  # a copy: the held direction is not changed through it
    assert table_ocp.direction.at(-1.0) == table_ocp.direction(-1.0).tolist()


def test_parameters_from_the_sensor_tests_torque(table_ocp, force_ocp):
    """parameter_list with the caller's J^T f (the sensor test's) is parameter_list without
    it to the bit; torque_ratio's planar products are its entry-wise sums'."""
    from mpfc_drake.feasibility import torque_ratio

    rng = np.random.default_rng(7)
    for ocp in (table_ocp, force_ocp):
        u_bound = list(ocp.s.u_bound)
        for _ in range(50):
            q = rng.uniform(-2.0, 2.0, ocp.layout.n).tolist()
            theta = float(rng.uniform(-5.0, -0.5))
            f = rng.normal(0.0, 5.0, ocp.layout.m).tolist()
            tool = ocp.tool_terms(q, theta)
            J = np.asarray(tool[1], dtype=float)
            tau = (J.T @ np.array(f)).tolist()
            if not isinstance(tool[1], list):
                assert (ocp.parameter_list(theta, f, None, tool, tau)
                        == ocp.parameter_list(theta, f, None, tool))
            if isinstance(tool[1], list):  # the entry-wise sums of the lists
                tau = [sum(a * b for a, b in zip(c, f, strict=True))
                       for c in zip(*tool[1], strict=True)]
            ratio = max(abs(t) / b for t, b in zip(tau, u_bound, strict=True))
            assert torque_ratio(tool[1], f, u_bound) == ratio
            assert torque_ratio(tool[1], f, u_bound, tau) == ratio


def test_arm_steps_are_the_steps_one_call_each(force_ocp):
    """HorizonKernel.arm_steps (the delay compensation's forward simulation, on the compiled
    step's own buffers) is step called once an interval, w = (u, 0), to the bit; so is its
    CasADi-VM route; and a step after it is not changed by what it left in the buffers."""
    from mpfc_drake.ocp.horizon import HorizonKernel

    model, L = force_ocp.model, force_ocp.layout
    compiled = model.kernel
    vm = HorizonKernel(model.arm, 2, model.period_s, model.substeps, compile=False,
                       admittance_step=model.admittance_step, layout=L)
    assert compiled.compiled and not vm.compiled
    rng = np.random.default_rng(8)
    for kernel in (compiled, vm):
        for _ in range(20):
            x = np.zeros(L.n_timing)
            x[L.arm] = rng.normal(0.0, 1.0, 2 * L.n)
            U, tau = rng.normal(0.0, 20.0, (4, L.n)), rng.normal(0.0, 2.0, L.n)
            expected, w = x, np.zeros(force_ocp.nu)
            for u in U:
                w[:L.n] = u
                expected = kernel.step(expected, w, tau)
            np.testing.assert_array_equal(kernel.arm_steps(x, U[::-1][::-1], tau), expected)
        w = rng.normal(0.0, 1.0, force_ocp.nu)
        first = kernel.step(x, w, tau)
        kernel.arm_steps(x, U, -tau)
        np.testing.assert_array_equal(kernel.step(x, w, tau), first)


def test_planar_tool_position_is_the_kinematics(force_ocp):
    """tool_position's closed form alone is tool_kinematics' y to the bit (NaN as NaN)."""
    rng = np.random.default_rng(9)
    for q in [*rng.uniform(-3.0, 3.0, (200, 2)), np.array([np.inf, 0.2]),
              np.array([np.nan, 0.1])]:
        np.testing.assert_array_equal(force_ocp.tool_position(q),
                                      force_ocp.tool_kinematics(q)[0])
