"""The force loop's delay (mpfc_drake.admittance): the zero-stiffness admittance's
delay-aware damping and the held contact torque's low-pass, and the delayed stiff-wall runs
they were made for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpfc_drake.admittance import (
    contact_loop_phase_margin,
    contact_torque_filter_gain,
    damping_from_ratio,
    delay_aware_damping,
    loop_delay_s,
    make_admittance,
)
from mpfc_drake.campaign import RECOVERY_S, draw_runs, moving_mean, recovery_time
from mpfc_drake.config import load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate

# Campaign run 112's wall and admittance: 1.84e5 N/m, m = 1 kg, 10 samples of delay at 3 ms.
K_E, MASS, TAU = 1.84e5, 1.0, loop_delay_s(10, 0.003)


def _delayed_loop_peak(b: float, k: float = K_E, m: float = MASS, tau: float = TAU,
                       duration_s: float = 1.5, h: float = 2e-5) -> tuple[float, float]:
    """m e'' + b e' + k e(t - tau) = F_d (the delayed (4.35), F_d = 1 N), from rest,
    semi-implicit Euler: the largest |k e - F_d| [N] over the first and the last 0.3 s."""
    lag = int(round(tau / h))
    n = int(round(duration_s / h))
    e = np.zeros(n + 1)
    v = 0.0
    for i in range(n):
        v += h * (1.0 - b * v - k * e[max(i - lag, 0)]) / m
        e[i + 1] = e[i] + h * v
    err = np.abs(k * e - 1.0)
    w = int(round(0.3 / h))
    return float(err[w:2 * w].max()), float(err[-w:].max())


def test_the_damping_rule_has_no_margin_left_on_run_112s_delayed_stiff_wall():
    b_rule = damping_from_ratio(3.25, K_E, MASS)  # Table 5.2: 6.5 sqrt(k_e m)
    assert contact_loop_phase_margin(b_rule, K_E, MASS, TAU) < 0.0
    early, late = _delayed_loop_peak(b_rule)
    assert late > early  # the delayed loop's oscillation grows


@pytest.mark.parametrize("k, m, d", [(K_E, 1.0, 10), (8.5e5, 1.0, 5), (3e4, 2.0, 3)])
def test_delay_aware_damping_has_the_margin_asked_for(k, m, d):
    tau = loop_delay_s(d, 0.003)
    for margin_deg in (0.0, 45.0, 60.0):
        b = delay_aware_damping(k, m, tau, math.radians(margin_deg))
        assert math.degrees(contact_loop_phase_margin(b, k, m, tau)) == pytest.approx(
            margin_deg, abs=1e-6)
        assert contact_loop_phase_margin(1.2 * b, k, m, tau) > math.radians(margin_deg)


def test_the_margins_crossover_is_the_delayed_loops_stability_limit():
    """The zero-margin damping, checked on the delayed ODE itself (not the formula): 5 %
    more and the loop settles, 5 % less and it oscillates ever more."""
    b0 = delay_aware_damping(K_E, MASS, TAU, 0.0)
    early, late = _delayed_loop_peak(1.05 * b0, duration_s=3.0)
    assert late < early
    early, late = _delayed_loop_peak(0.95 * b0, duration_s=3.0)
    assert late > early
    b45 = delay_aware_damping(K_E, MASS, TAU, math.radians(45.0))
    assert _delayed_loop_peak(b45)[1] < 1e-3  # 45 deg: settled to 0.1 % of F_d in 1.2 s


def test_make_admittance_keeps_the_rule_unless_the_delay_needs_more():
    rule = 6.5 * math.sqrt(5e3)
    assert make_admittance(load_scenario("circle_force")).damping_N_s_per_m == rule
    assert make_admittance(load_scenario("force_delay")).damping_N_s_per_m == (
        6.5 * math.sqrt(1500.0))  # Fig. 5.10's 5 delays on 1.5e3 N/m: the rule has margin
    run = ["environment.stiffness=1.84e5", "force_sensor.delay_steps=10"]
    b = make_admittance(load_scenario("circle_force", run)).damping_N_s_per_m
    assert b == pytest.approx(delay_aware_damping(1.84e5, 1.0, TAU, math.radians(45.0)))
    assert b > 2.5 * damping_from_ratio(3.25, 1.84e5, 1.0)
    off = load_scenario("circle_force", [*run, "admittance.delay_phase_margin=null"])
    assert make_admittance(off).damping_N_s_per_m == damping_from_ratio(3.25, 1.84e5, 1.0)
    given = load_scenario("circle_force", [*run, "admittance.damping=1000"])
    assert make_admittance(given).damping_N_s_per_m == 1000.0  # a given damping is kept


def test_contact_torque_filter_time_constant():
    assert contact_torque_filter_gain(0, 0.003, 2.0) == 1.0  # no delay: no filter
    assert contact_torque_filter_gain(5, 0.003, 0.0) == 1.0  # switched off
    a = contact_torque_filter_gain(5, 0.003, 2.0)  # T_f = 2 * 5 * 3 ms = 30 ms
    x, n = 0.0, 10  # 10 periods = 30 ms: a step reaches 1 - 1/e
    for _ in range(n):
        x += a * (1.0 - x)
    assert x == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)


def test_a_delayed_force_no_longer_bounces_the_arm_on_a_stiff_wall():
    """Campaign run 149's wall, noise-free: 8.5e5 N/m, 5 samples of delay, F_d = 8.6 N. With
    the held contact torque as measured (contact_torque_lowpass 0) the tool bounces off the
    wall, 0 N in up to 76 % of the samples of each 0.1 s until 1.8 s (measured, whatever the
    damping); low-passed over half the delay (the default) it is in contact at every sample
    from 0.3 s."""
    base = ["environment.stiffness=8.5e5", "force_sensor.delay_steps=5",
            "admittance.desired_force=8.6", "simulation.duration=1.0"]
    for lowpass, bounces in ((None, False), (0.0, True)):
        scenario = load_scenario("circle_force", base if lowpass is None else [
            *base, f"controller.contact_torque_lowpass={lowpass}"])
        result = simulate(scenario)
        t = result.log["t"]
        f = exerted_force(result.log, result.parts.direction)
        off = float(np.mean(f[t >= 0.3] <= 0.0))
        assert (off > 0.1) if bounces else (off == 0.0), (lowpass, off)


#: Three draws of the earlier planar campaign (`--runs 200 --seed 0 --duration 3`, stiffness
#: 1e3..1e6 N/m, the planar arm only) the force loop's delay handling was tuned on.
_BASE = ["admittance.mass=1.0", "simulation.duration=3.0"]
FORCE_LOOP_RUNS = {
    112: ["environment.stiffness=184227.44103291308", "force_sensor.delay_steps=10",
          "force_sensor.noise_std=1.4174045228647676", "force_sensor.seed=112",
          "admittance.desired_force=5.171792766671796", *_BASE],
    149: ["environment.stiffness=848662.6813457481", "force_sensor.delay_steps=5",
          "force_sensor.noise_std=0.1670748419792636", "force_sensor.seed=149",
          "admittance.desired_force=8.579823942390767", *_BASE,
          "faults=[{kind: sensor_dropout, start: 0.9194029090009793, "
          "duration: 0.22915123017886907}]"],
    94: ["environment.stiffness=338099.20048058877", "force_sensor.delay_steps=10",
         "force_sensor.noise_std=0.16264738261391387", "force_sensor.seed=94",
         "admittance.desired_force=10.752282537019719", *_BASE,
         "faults=[{kind: force_spike, start: 0.9712098076175807, "
         "duration: 0.11546600396348432}]"],
}


@pytest.mark.slow
@pytest.mark.parametrize("index", sorted(FORCE_LOOP_RUNS))
def test_delayed_stiff_wall_runs_hold_the_force(index):
    """112 (1.84e5 N/m, 10 samples of delay, 1.42 N of noise, F_d = 5.17 N, no fault) was
    6.4 % low over the last second, bouncing; 149 (sensor dropout at 8.5e5 N/m, 5 samples of
    delay) 1.71 s to F_d. Measured with the delay-aware damping and the contact-torque
    low-pass: 112 4.4 % (no sample at 0 N; the rest is the sensor noise's own mean over that
    second), 149 back within 5 % of F_d 0.04 s after the dropout; 94 (a 20 N spike on
    3.4e5 N/m, 10 samples), which the low-pass slows: 0.43 s at its default (0.58 s at twice
    the delay)."""
    scenario = load_scenario("circle_force", FORCE_LOOP_RUNS[index])
    result = simulate(scenario)
    log, c = result.log, scenario.controller
    t, fd = log["t"], scenario.admittance.desired_force
    force = exerted_force(log, result.parts.direction)
    assert abs(np.mean(force[t >= t[-1] - 1.0]) - fd) <= 0.05 * fd
    for key, bound in (("q", c.q_bound), ("v", c.v_bound), ("u", c.u_bound)):
        assert np.max(np.abs(log[key]) / np.asarray(bound)) <= 1.05, key
    if scenario.faults:
        end = max(f.start + f.duration for f in scenario.faults)
        mean = moving_mean(force, c.period)
        assert recovery_time(t, mean, fd, 0.05 * fd, end) <= RECOVERY_S


@pytest.mark.parametrize("only", ["200", "-1", "a,b", ""])
def test_campaign_only_refuses_runs_it_did_not_draw(tmp_path, capsys, only):
    from mpfc_drake.cli import main

    assert main(["campaign", "--runs", "200", "--only", only, "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --only: must be run indexes"), err
    assert not (tmp_path / "c").exists()


def test_campaign_only_runs_the_runs_asked_for(monkeypatch, tmp_path):
    """--only K runs run K of the --runs drawn, with that campaign's draw (not a new one)."""
    import mpfc_drake.campaign as campaign

    seen = []
    monkeypatch.setattr(campaign, "ProcessPoolExecutor", _InlineExecutor)
    monkeypatch.setattr(campaign, "evaluate_run", lambda run, d: seen.append(run) or _ROW)
    rows = campaign.run_campaign(200, tmp_path, only=[149, 112, 149])
    assert [r.index for r in seen] == [112, 149]
    assert seen == [draw_runs(200, 0, 3.0)[k] for k in (112, 149)]
    assert sorted(r["index"] for r in rows) == [112, 149]  # in the order they finish
    assert len((tmp_path / "campaign.csv").read_text().splitlines()) == 3


_ROW = {"crashed": False, "refused": False, "q_over_bound": 0.1, "v_over_bound": 0.1,
        "u_over_bound": 0.1, "tau_over_bound": None, "force_last_second_N": 1.0,
        "force_error_pct": 0.0, "status": "degraded", "reasons": "a reason", "fallbacks": 0,
        "sensor_faults": 0, "recovery_s": None}


class _InlineExecutor:
    """ProcessPoolExecutor's interface, running each call at submit (no processes)."""

    def __init__(self, max_workers=None):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        from concurrent.futures import Future

        fut = Future()
        fut.set_result(fn(*args))
        return fut
