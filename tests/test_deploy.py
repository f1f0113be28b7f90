"""The two-process LCM loop (mpfc_drake/deploy): messages, faults, brake, watchdog, and the
loop on loopback against the in-process run with one period of transport delay."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from _lcm import needs_multicast
from drake import lcmt_iiwa_command, lcmt_iiwa_status

from mpfc_drake.braking import BRAKE_RATE, brake_torque
from mpfc_drake.cli import main
from mpfc_drake.config import ConfigError, load_any_scenario
from mpfc_drake.deploy.agreement import simulate_with_transport_delay
from mpfc_drake.deploy.arm import deploy_arm
from mpfc_drake.deploy.loop import loopback_url, run_loop
from mpfc_drake.deploy.messages import (
    COMMAND_CHANNEL,
    STATUS_CHANNEL,
    decode_command,
    encode_force,
    encode_status,
    force_selection,
    selection,
)
from mpfc_drake.deploy.transport import FaultyLink, TransportFaults


@pytest.fixture(scope="module")
def planar():
    return deploy_arm(load_any_scenario("circle_force", []))


@pytest.fixture(scope="module")
def lwr7():
    return deploy_arm(load_any_scenario("lwr7_table_binormal", []))


def test_status_maps_the_planar_pair_to_joints_2_and_4(planar):
    q, v = np.array([0.3, -1.2]), np.array([0.1, 0.2])
    msg = lcmt_iiwa_status.decode(encode_status(planar, 0.003, q, v, np.ones(2), 2 * np.ones(2),
                                                3 * np.ones(2)).encode())
    assert msg.utime == 3000 and msg.num_joints == 7
    assert list(msg.joint_position_measured) == [0.0, 0.3, 0.0, -1.2, 0.0, 0.0, 0.0]
    assert list(msg.joint_velocity_estimated) == [0.0, 0.1, 0.0, 0.2, 0.0, 0.0, 0.0]
    assert msg.joint_torque_external[3] == 3.0
    # the path plane's (y1, y2) are the base's (x, z)
    f = encode_force(planar, 0.003, [4.0, -5.0])
    assert (f.fx, f.fy, f.fz) == (4.0, 0.0, -5.0)
    assert np.array_equal(force_selection(planar) @ [f.fx, f.fy, f.fz], [4.0, -5.0])


def test_command_round_trip_and_refusal(lwr7):
    u = np.arange(7.0)
    cmd = lcmt_iiwa_command()
    cmd.num_joints, cmd.num_torques, cmd.joint_torque = 0, 7, (selection(lwr7).T @ u).tolist()
    assert np.array_equal(decode_command(lwr7, lcmt_iiwa_command.decode(cmd.encode())), u)
    cmd.joint_torque[2] = float("nan")
    assert decode_command(lwr7, cmd) is None  # refused, as the FRI refuses it
    cmd.num_torques, cmd.joint_torque = 0, []
    assert decode_command(lwr7, cmd) is None


@pytest.mark.parametrize("arm_name", ["planar", "lwr7"])
def test_brake_only_slows_and_keeps_the_torque_bound(arm_name, request):
    """The brake-and-hold: within the torque bounds, the arm's acceleration under it by
    (5.1) with the contact (the guard's ABA) is -s r q' / delta on every joint, a share of
    each q' taken off, whatever the contact and the coupling; on the surface at rest it
    holds the arm at rest over the period, where the damping brake alone lets the contact
    push it."""
    arm = request.getfixturevalue(arm_name)
    guard = arm.guard
    rng = np.random.default_rng(1)
    braking = 0
    for q, v in _sampled_states(arm, rng, 30):
        u, scale = guard.brake(0.0, q, v)
        assert np.array_equal(u, arm.brake_torque(q, v))
        assert np.all(np.abs(u) <= arm.u_bound * (1 + 1e-12)) and 0.0 <= scale <= 1.0
        if scale > 0.0:  # (0: a contact deeper than the torques can hold)
            braking += 1
            slowing = -scale * BRAKE_RATE * v / arm.period
            np.testing.assert_allclose(guard.acceleration(0.0, q, v, u), slowing, rtol=1e-8,
                                       atol=1e-8 * np.max(np.abs(slowing)))
    assert braking >= 20
    rest = np.zeros(arm.n)
    q = next(q for q, _ in _sampled_states(arm, rng, 100)  # pressed into the surface
             if np.any(guard.contact_force(0.0, q, rest))
             and guard.brake(0.0, q, rest)[1] > 0.0)
    damping = brake_torque(arm.robot.mass_matrix(q), rest, arm.period, arm.u_bound)
    pushed = np.max(np.abs(guard.predict(0.0, q, rest, damping)) / arm.v_bound)
    held = np.max(np.abs(guard.predict(0.0, q, rest, arm.brake_torque(q, rest)))
                  / arm.v_bound)
    assert held < 1e-9 < pushed


def _sampled_states(arm, rng, count):
    """(q, q') within a few mm of the arm's start on the surface, q' up to 0.9 of its bound;
    for the seven-joint arm half of them with the wrist folded (q_6 in [-1.5, -1.3] rad,
    off the surface), where the URDF's link-5 and link-7 primitives overlap."""
    for i in range(count):
        q = arm.q0 + 0.005 * rng.standard_normal(arm.n)
        if arm.n == 7 and i % 2:
            q[5] = rng.uniform(-1.5, -1.3)
        yield q, 0.9 * arm.v_bound * rng.uniform(-1, 1, arm.n)


def _station_step(arm, q, v, u):
    """q' one period on from (q, q') under u held, by the station's own simulation."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    simulator = Simulator(arm.station)
    ApplySimulatorConfig(arm.scenario.simulation.simulator_config(), simulator)
    context = simulator.get_mutable_context()
    plant = arm.station.GetSubsystemByName("plant")
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositionsAndVelocities(plant_context, np.concatenate([q, v]))
    arm.station.GetInputPort("u").FixValue(context, u)
    simulator.AdvanceTo(arm.period)
    return plant.GetVelocities(plant_context)


@pytest.mark.parametrize("arm_name", ["planar", "lwr7"])
def test_velocity_guard_keeps_the_bound_and_passes_safe_commands(arm_name, request):
    """Against the guard's own prediction: a limited command lies between the brake and the
    command, keeps every target, and a larger alpha would not."""
    arm = request.getfixturevalue(arm_name)
    guard = arm.guard
    rng = np.random.default_rng(2)
    limited = 0
    for q, v in _sampled_states(arm, rng, 40):
        u = arm.u_bound * rng.uniform(-1, 1, arm.n)
        applied, was_limited = arm.velocity_limited(q, v, u)
        assert np.all(np.abs(guard.predict(0.0, q, v, applied)) <= guard.target * (1 + 1e-9))
        if was_limited:
            limited += 1  # between the brake and the command
            brake = arm.brake_torque(q, v)
            alpha = (applied - brake) @ (u - brake) / ((u - brake) @ (u - brake))
            assert 0.0 <= alpha < 1.0
            assert np.allclose(applied, brake + alpha * (u - brake))
        else:
            assert np.array_equal(applied, u)
    assert limited > 0
    small = 1e-3 * arm.u_bound
    assert not arm.velocity_limited(arm.q0, np.zeros(arm.n), small)[1]


@pytest.mark.parametrize("arm_name", ["planar", "lwr7"])
def test_velocity_guard_prepared_ahead_gives_the_same_torque(arm_name, request):
    """The guard's command-free part computed ahead (the station does it while it waits for
    the command) changes no number, whether the command is limited or not, and is not used
    at another state."""
    arm = request.getfixturevalue(arm_name)
    guard = arm.guard
    rng = np.random.default_rng(4)
    limited = 0
    for k, (q, v) in enumerate(_sampled_states(arm, rng, 40)):
        u = arm.u_bound * rng.uniform(-1, 1, arm.n)
        guard._prepared = None
        alone = guard.limited(0.003 * k, q, v, u)
        guard.prepare(0.003 * k, q, v)
        ahead = guard.limited(0.003 * k, q, v, u)
        assert np.array_equal(alone[0], ahead[0]) and alone[1] == ahead[1]
        limited += alone[1]
        other = guard.limited(0.003 * k, q, -v, u)  # another state: prepared for none
        guard._prepared = None
        assert np.array_equal(other[0], guard.limited(0.003 * k, q, -v, u)[0])
    assert limited > 0


@pytest.mark.parametrize("arm_name", ["planar", "lwr7"])
def test_velocity_guard_keeps_the_bound_of_the_station_itself(arm_name, request):
    """The guarded torque held one period on the station's own simulation (contact law,
    velocity terms, self-contacts if any) keeps |q'_i| <= v_bound_i, and the guard's
    prediction is within its margin of it; with the wrist folded the plant has no
    self-contact (a torque on joint 6 that no model of the arm knows)."""
    from pydrake.multibody.tree import BodyIndex

    from mpfc_drake.deploy.velocity_guard import GUARD_MARGIN

    arm = request.getfixturevalue(arm_name)
    rng = np.random.default_rng(3)
    plant = arm.station.GetSubsystemByName("plant")
    context = arm.station.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    arm_instance = plant.get_body(BodyIndex(1)).model_instance()  # the arm's links
    for q, v in _sampled_states(arm, rng, 16):
        plant.SetPositionsAndVelocities(plant_context, np.concatenate([q, v]))
        contact = plant.get_generalized_contact_forces_output_port(arm_instance)
        assert np.all(contact.Eval(plant_context) == 0.0)
        u = arm.u_bound * rng.uniform(-1, 1, arm.n)
        applied, _ = arm.velocity_limited(q, v, u)
        v_next = _station_step(arm, q, v, applied)
        assert np.all(np.abs(v_next) <= arm.v_bound)
        error = np.abs(arm.guard.predict(0.0, q, v, applied) - v_next) / arm.v_bound
        assert np.all(error <= GUARD_MARGIN)


@pytest.mark.parametrize("name, j", [("circle_pf", 1), ("lwr7_table_binormal", 5)])
def test_velocity_guard_stops_short_of_the_position_bound(name, j, lwr7):
    """A joint driven at its bound's torque towards its position bound (off any surface),
    from 15 mrad inside it at half its speed bound, guarded every period on the station's
    own simulation: it stops within q_bound; without the guard it passes it. j: the planar
    joint 4, the seven-joint wrist's joint 6."""
    arm = lwr7 if name == "lwr7_table_binormal" else deploy_arm(load_any_scenario(name, []))
    for guarded in (True, False):
        q, v = arm.q0.copy(), np.zeros(arm.n)
        q[j], v[j] = arm.q_bound[j] - 0.015, 0.5 * arm.v_bound[j]
        u = np.zeros(arm.n)
        u[j] = arm.u_bound[j]
        peak = q[j]
        for _ in range(40):
            applied = arm.velocity_limited(q, v, u)[0] if guarded else u
            q_next = q + arm.period * v  # the station's step gives q' only: q by its mean
            v_next = _station_step(arm, q, v, applied)
            q, v = q_next + 0.5 * arm.period * (v_next - v), v_next
            peak = max(peak, q[j])
        if guarded:
            assert peak <= arm.q_bound[j], (peak, arm.q_bound[j])
        else:
            assert peak > arm.q_bound[j]


def test_faults_checked_and_bursts_lose_both_ways():
    with pytest.raises(ConfigError, match="--drop-rate"):
        TransportFaults(drop_rate=1.5)
    with pytest.raises(ConfigError, match="--latency-ms"):
        TransportFaults(latency_s=-0.001)
    link = FaultyLink(TransportFaults(burst_rate=1.0, burst_length=3))
    link.next_period()
    assert not link.status_passes() and link.command_delay_s() is None
    clean = FaultyLink(TransportFaults(latency_s=0.002, jitter_s=0.001))
    delays = [clean.command_delay_s() for _ in range(200)]
    assert 0.002 <= min(delays) and max(delays) <= 0.003 and clean.status_passes()


def test_cli_refuses_bad_input_before_work(capsys):
    assert main(["hardware-sim", "circle_force", "--drop-rate", "2"]) == 2
    assert "error: --drop-rate: must be within [0, 1]" in capsys.readouterr().err
    assert main(["control", "circle_force"]) == 2
    assert "error: control: needs --lcm" in capsys.readouterr().err
    assert main(["control", "circle_force", "--lcm", "--lcm-url", "tcp://x"]) == 2
    assert "error: --lcm-url: must be an LCM URL" in capsys.readouterr().err


def _same_loop_until_first_miss(arm, run) -> int:
    """Check that, up to the first period without its command (or whose command was
    computed from a stale force sample), the two-process loop is the in-process loop with
    one period of delay (the same discrete-time system); return the periods compared."""
    st, ct = run.station_log, run.control_log
    fresh = (st["fresh"] > 0.5) & (st["velocity_guard"] < 0.5)  # applied as commanded
    assert st["fresh"][1] > 0.5, "the first command must be the handshake's"
    first_miss = int(np.argmin(fresh[1:])) + 1 if not fresh[1:].all() else len(fresh)
    stale = np.flatnonzero(ct["force_stale"] > 0.5)  # the force message came late or not
    if len(stale):  # its command acts from the next period
        first_miss = min(first_miss, int(round(ct["t"][stale[0]] / arm.period)) + 1)
    ref = simulate_with_transport_delay(arm.scenario, first_miss * arm.period + arm.period)
    k = min(first_miss, len(ref.station["t"]))
    assert np.max(np.abs(st["q"][:k] - ref.station["q"][:k])) < 1e-9
    assert np.max(np.abs(st["f_contact"][:k] - ref.station["f_contact"][:k])) < 1e-6
    # the station applied exactly the controller's u of the period before (one period of
    # transport), for every period that had its command
    rows = np.flatnonzero(fresh)
    assert len(rows)
    k_ct = {int(round(t / arm.period)): i for i, t in enumerate(ct["t"])}
    for r in rows:
        assert np.array_equal(st["u"][r], ct["u"][k_ct[r - 1]])
    return k


@needs_multicast
def test_two_process_loop_planar(planar, tmp_path):
    run = run_loop("circle_force", 0.6, tmp_path, loopback_url(), timeout_s=120)
    assert run.station_rc == 0, run.station_stderr
    assert run.control_rc == 0, run.control_stderr
    st, ct = run.station, run.control
    assert st["periods"] == 200 and st["commands_received"] > 0
    assert ct["cycles"] > 0 and ct["status"] != "failed"
    for key in ("cycles", "deadline_misses", "latency_median_s", "latency_p99_s",
                "latency_max_s", "mean_path_error_after_0.1s_m", "lost_status"):
        assert ct[key] is not None
    assert st["max_abs_v_over_bound"] <= 1.0 and st["max_abs_u_over_bound"] <= 1.0
    _same_loop_until_first_miss(planar, run)


@needs_multicast
def test_two_process_loop_seven_joints(lwr7, tmp_path):
    run = run_loop("lwr7_table_binormal", 0.15, tmp_path, loopback_url(), timeout_s=120)
    assert run.station_rc == 0, run.station_stderr
    assert run.control_rc == 0, run.control_stderr
    assert run.station["arm_joints"] == [1, 2, 3, 4, 5, 6, 7]
    assert run.station_log["q"].shape == (50, 7)
    _same_loop_until_first_miss(lwr7, run)


@needs_multicast
def test_watchdog_brakes_when_commands_stop(planar, tmp_path):
    """A stand-in controller pushes joint 2 with 1.5 N m for 0.15 s, then falls silent: the
    station must engage its watchdog once, say so, and bring the arm to rest."""
    from pydrake.lcm import DrakeLcm

    url = loopback_url()
    out = tmp_path / "station"
    station = subprocess.Popen(
        [sys.executable, "-m", "mpfc_drake.cli", "hardware-sim", "circle_force", "--duration",
         "0.5", "--lcm-url", url, "--out", str(out), "--watchdog-ms", "15"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lcm = DrakeLcm(url)
    statuses = []
    lcm.Subscribe(STATUS_CHANNEL, lambda data: statuses.append(lcmt_iiwa_status.decode(data)))
    answered = set()
    deadline = time.monotonic() + 60
    while station.poll() is None and time.monotonic() < deadline:
        lcm.HandleSubscriptions(5)
        for msg in statuses:
            if msg.utime < 150_000 and msg.utime not in answered:
                answered.add(msg.utime)
                cmd = lcmt_iiwa_command()
                cmd.utime, cmd.num_joints, cmd.num_torques = msg.utime, 0, 7
                cmd.joint_torque = [0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0]
                lcm.Publish(COMMAND_CHANNEL, cmd.encode())
        statuses.clear()
    _, err = station.communicate(timeout=60)
    assert station.returncode == 0, err
    import json

    summary = json.loads((out / "summary.json").read_text())
    log = np.load(out / "log.npz")
    assert summary["watchdog_engagements"] >= 1  # more when the stand-in itself lagged
    assert "watchdog at t = " in err and "braking" in err
    assert summary["braked_at_end"]
    on = log["watchdog"] > 0.5
    engaged = len(on) - int(np.argmin(on[::-1]))  # the last engagement, to the end
    assert log["t"][engaged] >= 0.15
    pushed = np.max(np.abs(log["v"][log["t"] < 0.15]))
    assert pushed > 0.02  # the stand-in moved the arm
    assert summary["final_speed_rad_per_s"] < 1e-3 * pushed
    assert summary["max_abs_v_over_bound"] <= 1.0


@needs_multicast
def test_control_stops_on_sigterm_and_on_silence(tmp_path):
    """No robot: the controller gives up after --start-timeout with a clear message (exit 1),
    and a SIGTERM stops it cleanly with its (empty) log written (exit 130)."""
    import signal

    cli = [sys.executable, "-m", "mpfc_drake.cli", "control", "circle_force", "--lcm",
           "--lcm-url"]
    silent = subprocess.run(cli + [loopback_url(), "--start-timeout", "0.3", "--out",
                                   str(tmp_path / "silent")],
                            capture_output=True, text=True, timeout=120)
    assert silent.returncode == 1
    assert "no status for" in silent.stderr and "--start-timeout 0.3 s" in silent.stderr
    assert "error: failed: no status arrived" in silent.stderr
    proc = subprocess.Popen(cli + [loopback_url(), "--out", str(tmp_path / "term")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    line = ""
    while "waiting for IIWA_STATUS" not in line and time.monotonic() < deadline:
        line = proc.stderr.readline()
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert '"status": "interrupted"' in out
    assert (tmp_path / "term" / "summary.json").is_file()


@pytest.mark.slow
@needs_multicast
@pytest.mark.parametrize("options, counter", [
    (["--drop-rate", "0.05"], "status_dropped"),
    (["--latency-ms", "2"], None),
    (["--jitter-ms", "3"], None),
    (["--burst-rate", "0.01", "--burst-length", "10"], "burst_periods"),
])
@pytest.mark.parametrize("scenario", ["circle_force", "lwr7_table_binormal"])
def test_transport_faults_keep_the_bounds(scenario, options, counter, tmp_path):
    """Each fault alone on either arm's loop (2 s): the station's brake, its velocity guard
    and the NMPC keep |q'| and |u| within their bounds."""
    run = run_loop(scenario, 2.0, tmp_path, loopback_url(), station_args=options,
                   timeout_s=600)
    assert run.station_rc == 0, run.station_stderr
    st = run.station
    if counter is not None:
        assert st[counter] > 0
    assert st["max_abs_v_over_bound"] <= 1.0
    assert st["max_abs_u_over_bound"] <= 1.0 + 1e-9


@pytest.mark.parametrize("arm_name", ["planar", "lwr7"])
def test_velocity_guard_never_takes_the_arm_further_out_than_the_command(arm_name, request,
                                                                         monkeypatch):
    """Where neither the command nor the brake keeps the targets (a brake that the contact
    and the coupling overpower), the guard picks nothing whose prediction is further outside
    them than the command's own: here the command itself."""
    arm = request.getfixturevalue(arm_name)
    guard = arm.guard
    rng = np.random.default_rng(5)
    checked = 0
    for q, v in _sampled_states(arm, rng, 40):
        v = 0.999 * guard.target * np.sign(v)  # at the speed targets
        u = 0.5 * arm.u_bound * np.sign(v)  # speeds the arm up along q'
        bad = arm.u_bound * np.sign(v)  # a "brake" that speeds it up more
        guard._prepared = None
        bounds = guard.targets(q, v, 1.0)
        if guard._keeps(guard.predict(0.0, q, v, u), bounds) \
                or guard._violation(guard.predict(0.0, q, v, bad), bounds) \
                <= guard._violation(guard.predict(0.0, q, v, u), bounds):
            continue
        monkeypatch.setattr(guard, "brake", lambda t, q_, v_, torques=None, b=bad: (b, 1.0))
        applied, _ = guard.limited(0.0, q, v, u)
        monkeypatch.undo()
        assert guard._violation(guard.predict(0.0, q, v, applied), bounds) \
            <= guard._violation(guard.predict(0.0, q, v, u), bounds) + 1e-12
        checked += 1
    assert checked >= 5
