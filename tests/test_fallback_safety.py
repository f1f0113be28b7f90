"""The NMPC's fallback can only slow the arm, a sensor's spike is told from a real force by
the arm's motion, and a run's status says whether it did what was asked (both arms)."""

import numpy as np
import pytest

from mpfc_drake.braking import brake_torque
from mpfc_drake.config import ConfigError, load_any_scenario, load_scenario
from mpfc_drake.metrics import exerted_force, run_status
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.nmpc import HOLD_FADE_VELOCITY_FRACTION, braking_torque

V_BOUND = np.array([0.5, 0.5])
U_BOUND = np.array([10.0, 6.0])
PERIOD_S = 0.003
M = np.array([[0.04, 0.01], [0.01, 0.02]])  # a mass matrix [kg m^2]


def test_braking_holds_the_contact_the_surface_balances():
    """In contact (the measured force's torque balances the hold) the arm keeps pressing."""
    held = np.array([-4.0, 3.0])  # J^T f: u's hold part is [4, -3]
    at_rest = braking_torque(np.zeros(2), held, held, M, PERIOD_S, V_BOUND, U_BOUND)
    assert at_rest == pytest.approx([4.0, -3.0])
    moving = np.array([0.1, -0.1])
    u = braking_torque(moving, held, held, M, PERIOD_S, V_BOUND, U_BOUND)
    assert u == pytest.approx(np.clip(brake_torque(M, moving, PERIOD_S, U_BOUND) - held,
                                      -U_BOUND, U_BOUND))


def test_braking_without_the_surface_drives_no_joint_past_the_fade_speed():
    """The surface gone (no measured force): the hold is cut so that no joint it speeds up
    passes HOLD_FADE_VELOCITY_FRACTION of its bound one period on."""
    held = np.array([-4.0, 3.0])
    for v in (np.zeros(2), np.array([0.2, -0.2]), np.array([-0.2, 0.2])):
        u = braking_torque(v, held, np.zeros(2), M, PERIOD_S, V_BOUND, U_BOUND)
        v_next = v + np.linalg.solve(M, u) * PERIOD_S
        assert np.all(np.abs(v_next) <= np.maximum(HOLD_FADE_VELOCITY_FRACTION * V_BOUND,
                                                   np.abs(v)) + 1e-12)


def test_braking_holds_no_more_than_the_torque_bounds_whatever_the_force():
    held = np.array([-1e4, 2e3])  # a 1000 N spike's contact torque
    u = braking_torque(np.zeros(2), held, held, M, PERIOD_S, V_BOUND, U_BOUND)
    assert np.max(np.abs(u) / U_BOUND) == pytest.approx(1.0)
    assert u / np.linalg.norm(u) == pytest.approx(-held / np.linalg.norm(held))  # its direction


def test_the_sampled_brake_slows_a_light_joint_without_reversing_it():
    """A damping -D q' (D = u_bound / (2 v_bound)) held over 3 ms on the seven-joint wrist
    (M_77 = 7e-5 kg m^2) reverses and grows q' by D delta / M = 1e3 times a period; the
    sampled brake takes half of it off."""
    m, v, bound = np.array([[7e-5]]), np.array([1.0]), np.array([38.0])
    u = brake_torque(m, v, PERIOD_S, bound)
    v_next = v + u / m[0, 0] * PERIOD_S
    assert v_next == pytest.approx(0.5 * v)
    damping = -bound / (2 * 3.2) * v
    assert abs(v + damping / m[0, 0] * PERIOD_S) > 100 * abs(v)  # what a damping did


def _spike_run(name: str, value, extra=()):
    scenario = load_any_scenario(name, [
        "simulation.duration=2.4", *extra,
        f"faults=[{{kind: force_spike, start: 1.0, duration: 0.25, value: {list(value)}}}]"])
    return scenario, simulate(scenario)


def _force_back_within(t, force, desired, after_s):
    """The last time [s] after ``after_s`` the force is more than 5 % off F_d (None: never)."""
    bad = (t > after_s) & (np.abs(force - desired) > 0.05 * desired)
    return float(t[bad][-1]) if bad.any() else None


@pytest.mark.parametrize("value", [[1000.0, 1000.0], [-300.0, 0.0], [0.0, 100.0]])
def test_a_spike_is_a_sensor_fault_the_arm_keeps_its_bounds_and_force(value):
    """Measured on main before the fault handling: [1000, 1000] N drove |q'| to 12.6 times
    its bound with 265 fallbacks and 243 N on the wall."""
    scenario, result = _spike_run("circle_force", value)
    s, log = result.summary, result.log
    assert s["max_abs_v_over_bound"] <= 1.0 and s["max_abs_u_over_bound"] <= 1.0
    force = exerted_force(log, result.parts.direction)
    assert _force_back_within(log["t"], force, 10.0, 0.3) is None  # never left 5 %
    assert s["sensor_faults"] > 0 and s["status"] == "degraded"
    assert any("sensor fault" in r for r in s["reasons"])


def test_a_spike_during_a_solver_failure_brakes_within_the_bounds():
    """The four faults overlapping: a 30 N spike (within the plausible range: not held), a
    solver failure, a dropout and a contact loss."""
    scenario = load_scenario("circle_force", [
        "simulation.duration=2.6",
        "faults=[{kind: force_spike, start: 1.0, duration: 0.25, value: [30.0, 0.0]},"
        " {kind: solver_failure, start: 1.05, duration: 0.2},"
        " {kind: sensor_dropout, start: 1.1, duration: 0.1},"
        " {kind: contact_loss, start: 1.15, duration: 0.1}]"])
    result = simulate(scenario)
    s = result.summary
    assert s["fallbacks"] > 0
    assert s["max_abs_v_over_bound"] <= 1.0 and s["max_abs_u_over_bound"] <= 1.0
    force = exerted_force(result.log, result.parts.direction)
    assert _force_back_within(result.log["t"], force, 10.0, 1.25) <= 1.25 + 1.0


def test_a_real_force_jump_is_confirmed_by_the_motion_within_one_sample():
    """The wall stiffens tenfold at t = 0.6 s: the measured force jumps to about 100 N, beyond
    what the torque bounds hold; the arm is pushed, so the measurement is used again after one
    held sample and no sensor fault is counted."""
    scenario = load_scenario("circle_force", [
        "simulation.duration=0.9", "environment.stiffness=1000.0",
        "environment.stiffness_schedule=[[0.0, 1000.0], [0.6, 10000.0]]"])
    result = simulate(scenario)
    log = result.log
    assert result.summary["sensor_faults"] == 0
    after = np.flatnonzero(log["t"] >= 0.6)[:3]
    jump = np.linalg.norm(log["f_measured"][after], axis=1)
    assert jump.max() > 50.0  # the jump is beyond SENSOR_FAULT_TORQUE_RATIO's range


@pytest.mark.slow
@pytest.mark.parametrize("value", [[1000.0, 0.0, 0.0], [0.0, 0.0, -300.0], [0.0, 100.0, 0.0]])
def test_a_spike_on_the_seven_joint_arm_keeps_its_limits_and_force(value):
    scenario, result = _spike_run("lwr7_table_binormal", value)
    s, log = result.summary, result.log
    assert s["joint_velocity_ratio_max"] <= 1.0 and s["joint_torque_ratio_max"] <= 1.0
    force = np.linalg.norm(log["f_contact"], axis=1)
    assert (_force_back_within(log["t"], force, 10.0, 1.25) or 0.0) <= 1.25 + 1.0


def test_faults_load_on_the_seven_joint_scenarios():
    s = load_any_scenario("lwr7_table_binormal", [
        "faults=[{kind: force_spike, start: 0.5, duration: 0.1, value: [0, 0, 50]},"
        " {kind: contact_loss, start: 1.0, duration: 0.1}]"])
    assert s.fault_windows("contact_loss") == [(1.0, 1.1)]
    assert s.spike_windows() == [(0.5, 0.6, [0.0, 0.0, 50.0])]
    with pytest.raises(ConfigError, match=r"faults\[0\]\.value"):
        load_any_scenario("lwr7_table_binormal", [
            "faults=[{kind: force_spike, start: 0.5, duration: 0.1, value: [0, 50]}]"])


def test_a_contact_loss_on_the_seven_joint_arm_reaches_the_plant():
    scenario = load_any_scenario("lwr7_table_binormal", [
        "simulation.duration=0.6", "faults=[{kind: contact_loss, start: 0.3, duration: 0.1}]"])
    result = simulate(scenario)
    t, f = result.log["t"], np.linalg.norm(result.log["f_contact"], axis=1)
    assert np.all(f[(t >= 0.3) & (t < 0.4)] == 0.0) and f[(t > 0.1) & (t < 0.3)].min() > 5.0


def test_a_start_the_torque_bounds_cannot_hold_is_refused_before_the_run():
    with pytest.raises(ConfigError, match=r"environment\.surface_offset.*150\.0 N"):
        simulate(load_scenario("circle_force", [
            "environment.surface_offset=-0.003", "environment.stiffness=5e4",
            "simulation.duration=0.1"]))


def test_a_wall_too_soft_for_the_gamma_bounds_says_so():
    result = simulate(load_scenario("circle_force", [
        "environment.stiffness=10", "simulation.duration=1.6"]))
    s = result.summary
    assert s["status"] == "degraded"
    assert any("outside 10 +- 0.5 N" in r for r in s["reasons"])
    assert any("gamma at its bound" in r for r in s["reasons"])


@pytest.mark.parametrize("compensation, ok", [(True, True), (False, False)])
def test_the_seven_joint_arm_with_the_velocity_estimator(compensation, ok):
    """The thesis's experimental set-up (Sec. 5.2.1): the difference quotient's half-period
    lag makes the wrist oscillate at the Nyquist frequency unless the model takes it out."""
    result = simulate(load_any_scenario("lwr7_table_binormal", [
        "simulation.duration=1.6", "velocity_estimator.enabled=true",
        f"controller.velocity_lag_compensation={str(compensation).lower()}"]))
    s = result.summary
    assert (s["status"] == "ok") is ok, s["reasons"]
    assert (s["joint_velocity_ratio_max"] <= 1.0) is ok


def test_run_status_names_every_missed_goal():
    common = dict(monitored=True, duration_s=3.0, bound_ratios={"|q'|": 1.02, "|u|": 1.0},
                  desired_force_N=10.0, mean_force_last_second_N=9.0, path_progress=0.01,
                  speed_bound=0.4, path_span=2 * np.pi)
    status, reasons = run_status(fallbacks=3, sensor_faults=0, **common)
    assert status == "degraded" and len(reasons) == 4
    assert "3 samples" in reasons[0] and "|q'| reached 1.020" in reasons[1]
    assert "9 N" in reasons[2] and "path progress 0.010" in reasons[3]
    good = dict(common, bound_ratios={"|q|": 0.5}, mean_force_last_second_N=10.3,
                path_progress=0.2)
    assert run_status(fallbacks=0, sensor_faults=0, **good) == ("ok", [])
    short = dict(good, duration_s=1.0, mean_force_last_second_N=0.0, path_progress=0.0)
    assert run_status(fallbacks=0, sensor_faults=0, **short) == ("ok", [])  # too short to judge
    assert run_status(fallbacks=0, sensor_faults=0, **dict(good, monitored=False)) == (None, [])


@pytest.mark.parametrize("name", ["circle_force", "lwr7_table_binormal"])
def test_a_delayed_force_on_a_wall_beyond_the_sampling_is_refused(name):
    """1e7 N/m with 10 samples of delay: on main the tool bounced off for good (0 N from 2 s
    to 8 s) and the run said ok."""
    from mpfc_drake.diagram import make_diagram

    scenario = load_any_scenario(name, ["environment.stiffness=1e7",
                                        "force_sensor.delay_steps=10"])
    with pytest.raises(ConfigError, match=r"environment\.stiffness: .*contact mode"):
        make_diagram(scenario)
    if scenario.arm != "lwr7":  # (each seven-joint build compiles its model)
        make_diagram(load_any_scenario(name, ["environment.stiffness=1e7"]))  # no delay: held
        make_diagram(load_any_scenario(name, ["environment.stiffness=2e6",
                                              "force_sensor.delay_steps=10"]))


def test_overlapping_faults_on_the_seven_joint_arm_keep_its_limits():
    """A solver failure with a contact loss and a 300 N spike inside it: the fallback brakes
    the light wrist without the sampled damping's reversal (a damping -D q' drove joint 6 to
    2.2 times its limit) and holds no more than 1.5 F_d."""
    result = simulate(load_any_scenario("lwr7_table_binormal", [
        "simulation.duration=2.4",
        "faults=[{kind: solver_failure, start: 1.0, duration: 0.25},"
        " {kind: contact_loss, start: 1.05, duration: 0.1},"
        " {kind: force_spike, start: 1.0, duration: 0.25, value: [0, 0, 300]}]"]))
    s, log = result.summary, result.log
    assert s["fallbacks"] > 0
    assert s["joint_velocity_ratio_max"] <= 1.0 and s["joint_torque_ratio_max"] <= 1.0
    force = np.linalg.norm(log["f_contact"], axis=1)
    assert (_force_back_within(log["t"], force, 10.0, 1.25) or 0.0) <= 1.25 + 1.0


@pytest.mark.slow
def test_a_solver_failure_amid_a_dropout_and_a_contact_loss_keeps_the_seven_joint_limits():
    """A sensor dropout, a contact loss and a 0.21 s solver failure overlapping on a 32 N/m
    table: a damping u_bound / (2 v_bound) threw the wrist about at its torque bounds (|q|
    514 times its limit, the solver failing to the end); the sampled brake
    (mpfc_drake.braking) keeps the limits, the fallback only for the failure's samples."""
    scenario = load_any_scenario("lwr7_table_binormal", [
        "environment.stiffness=31.922144671697318", "force_sensor.delay_steps=4",
        "force_sensor.noise_std=1.5741966149773667", "force_sensor.seed=5",
        "admittance.desired_force=4.393694429929521", "admittance.mass=2.0",
        "simulation.duration=2.6",
        "faults=[{kind: sensor_dropout, start: 0.5, duration: 0.1344778063767833}, "
        "{kind: contact_loss, start: 0.5526640641264955, duration: 0.2725685880011981}, "
        "{kind: solver_failure, start: 0.5305476548801978, duration: 0.2057967861715106}]"])
    s = simulate(scenario).summary
    assert s["joint_position_ratio_max"] <= 1.0 and s["joint_velocity_ratio_max"] <= 1.0
    assert s["commanded_torque_ratio_max"] <= 1.0 and s["joint_torque_ratio_max"] <= 1.0
    assert s["fallbacks"] <= 70  # the injected window's samples, not a failing solver after
    assert s["status"] == "degraded" and any("fallback" in r for r in s["reasons"])


def test_the_noise_backoff_covers_the_noise_one_period_velocity_error():
    """The held torque's low-pass keeps sigma sqrt(a / (2 - a)) of white noise (measured on
    a long draw), and the back-off is 1 % plus NOISE_BACKOFF_SIGMAS of the one-period
    velocity error M^-1 J^T w delta; none without noise."""
    from mpfc_drake.ocp.constraints import VELOCITY_BOUND_BACKOFF
    from mpfc_drake.sensor_noise import NOISE_BACKOFF_SIGMAS, held_noise_std, velocity_backoff

    a, sigma = 0.2, 1.5
    w = np.random.default_rng(0).normal(0.0, sigma, 200_000)
    tau, kept = 0.0, np.empty_like(w)
    for k, wk in enumerate(w):
        tau += a * (wk - tau)
        kept[k] = tau
    assert np.std(kept[1000:]) == pytest.approx(held_noise_std(sigma, a), rel=0.02)

    class Arm:  # a fixed M and J
        def mass_matrix(self, q):
            return M

        def tool_jacobian(self, q):
            return np.array([[0.3, 0.1], [-0.2, 0.4]])

    q, sigma = [np.zeros(2)], 0.1
    assert velocity_backoff(Arm(), q, V_BOUND, PERIOD_S, 0.0, 1.0) == ()
    G = np.linalg.solve(M, Arm().tool_jacobian(None).T) * PERIOD_S
    expected = VELOCITY_BOUND_BACKOFF + NOISE_BACKOFF_SIGMAS * sigma * np.linalg.norm(
        G, axis=1) / V_BOUND
    assert np.all(expected < 0.5)  # below the cap
    assert velocity_backoff(Arm(), q, V_BOUND, PERIOD_S, sigma, 1.0) == pytest.approx(expected)


def test_the_plan_backs_off_the_velocity_bound_by_the_sensor_noise_only():
    from mpfc_drake.ocp.problem import OcpSettings, PathFollowingOcp

    quiet = PathFollowingOcp.from_scenario(load_scenario("circle_force"))
    assert quiet.s.velocity_backoff == ()
    assert quiet.constraints.x_upper[2:4].tolist() == [0.99 * 0.5, 0.99 * 0.5]
    noisy = OcpSettings.from_scenario(load_scenario("circle_force",
                                                    ["force_sensor.noise_std=1.6"]))
    assert len(noisy.velocity_backoff) == 2 and min(noisy.velocity_backoff) > 0.01


def test_a_noisy_soft_wall_approach_keeps_the_velocity_bound():
    """Campaign run 132 (28 N/m, 1.6 N of noise, no delay): the approach at the velocity
    bound reached 1.026 times it at t = 0.066 s with a 1 % back-off, the plant pushed by
    the noise the plan held on the arm."""
    result = simulate(load_scenario("circle_force", [
        "environment.stiffness=27.684431732539913", "force_sensor.noise_std=1.598539912958078",
        "force_sensor.seed=132", "admittance.desired_force=8.417678081403647",
        "admittance.mass=2.0", "simulation.duration=0.3"]))
    assert result.summary["max_abs_v_over_bound"] <= 1.0


def test_the_fallback_brakes_on_a_stale_force_instead_of_replaying_the_plan():
    """Campaign run 130 (4.3e5 N/m, 9 samples of delay): a contact loss inside a sensor
    dropout, then a solver failure. The replayed plan pressed against the force the
    dropout held, drove joint 2 into the missing surface, and the returning wall threw it
    to 3.95 times its bound."""
    scenario = load_scenario("circle_force", [
        "environment.stiffness=427202.37825016986", "force_sensor.delay_steps=9",
        "force_sensor.noise_std=1.4237765950501526", "force_sensor.seed=130",
        "admittance.desired_force=5.422967060014851", "admittance.mass=1.0",
        "simulation.duration=1.0",
        "faults=[{kind: sensor_dropout, start: 0.5, duration: 0.22026540011820384}, "
        "{kind: solver_failure, start: 0.7070073257151359, duration: 0.2072701973853776}, "
        "{kind: contact_loss, start: 0.5495956397527293, duration: 0.18928438645632079}]"])
    result = simulate(scenario)
    s, log = result.summary, result.log
    assert s["fallbacks"] > 0 and s["max_abs_v_over_bound"] <= 1.0
    t = log["t"]
    first = np.flatnonzero(log["solver_ok"] == 0)[0]
    assert t[first] == pytest.approx(0.708)  # the arm at rest: the brake's u is about 0,
    assert np.abs(log["u"][first]).max() < 0.5  # the replay's held 4.1 N m against 6.3 N
    # the tool where the surface was when it returns: 53 N, not 436 N
    assert np.linalg.norm(log["f_contact"][(t > 0.74) & (t < 1.0)], axis=1).max() < 100.0


def test_a_delayed_stiff_table_the_seven_joint_arm_cannot_hold_is_refused():
    """Campaign run 146 (1.66e6 N/m, 4 samples, no fault): the tool left the table for good at
    0.35 s and the wrist chattered at its velocity bound (1.21 times) to the end; its contact
    mode is 0.80 times the Nyquist frequency, within the planar arm's 1.25 (the planar
    build goes ahead), beyond the seven-joint arm's 0.55."""
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.feasibility import SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO

    table = ["environment.stiffness=1661696.8163025388", "force_sensor.delay_steps=4"]
    with pytest.raises(ConfigError, match=rf"contact mode .*beyond "
                                          rf"{SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO} times"):
        make_diagram(load_any_scenario("lwr7_table_binormal", table))
    make_diagram(load_any_scenario("circle_force", table))


@pytest.mark.parametrize("stiffness, delay, refused", [
    (1.09e6, 0, True), (8.66e5, 0, False), (6.4e5, 0, False), (6.4e5, 3, False),
    (7.9e5, 3, True)])
def test_the_seven_joint_contact_mode_limits_with_and_without_a_delay(stiffness, delay,
                                                                      refused):
    """Without a delay, measured on lwr7_table_binormal (F_d = 7 N, 2.6 s): 1.09e6 N/m
    (0.65 x the Nyquist frequency) lost the table (campaign run 296's draw without its
    spike: the wrist at 1.31 times its limit), 8.66e5 (0.58 x) and 6.4e5 (0.50 x) held F_d;
    with a delay the limit is 0.55 x (7.9e5 N/m: 0.56 x)."""
    from mpfc_drake.feasibility import (
        SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
        SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO,
        check_delayed_contact,
    )
    from mpfc_drake.task import force_direction
    from mpfc_drake.task import make_lwr7_task as make_task

    scenario = load_any_scenario("lwr7_table_binormal", [
        f"environment.stiffness={stiffness}", f"force_sensor.delay_steps={delay}"])
    task = make_task(scenario)

    def check():
        check_delayed_contact(scenario.environment, delay, scenario.controller.period,
                              task.robot, task.q0,
                              force_direction(scenario, task.path)(task.theta0),
                              scenario.admittance.desired_force,
                              SEVEN_JOINT_CONTACT_MODE_NYQUIST_RATIO,
                              SEVEN_JOINT_UNDELAYED_CONTACT_MODE_NYQUIST_RATIO)

    if refused:
        with pytest.raises(ConfigError, match=r"environment\.stiffness: .*contact mode"):
            check()
    else:
        check()


@pytest.mark.slow
def test_a_noisy_table_keeps_the_seven_joint_velocity_limit():
    """Campaign run 185 (2.1e5 N/m, 1 sample of delay, 1.85 N of noise, no fault): the wrist
    reached 1.081 times its URDF velocity limit with the 1 % back-off, every solve ok; joint 6
    takes 2 % of its bound a period from 1 N on the tool."""
    s = simulate(load_any_scenario("lwr7_table_binormal", [
        "environment.stiffness=205923.02020409663", "force_sensor.delay_steps=1",
        "force_sensor.noise_std=1.8529878646025704", "force_sensor.seed=185",
        "admittance.desired_force=10.472714475500778", "admittance.mass=1.0",
        "simulation.duration=2.6"])).summary
    assert s["joint_velocity_ratio_max"] <= 1.0 and s["fallbacks"] == 0
