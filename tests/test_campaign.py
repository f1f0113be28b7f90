"""The robustness campaign (mpfc_drake/campaign.py): its draw, its judgement of a run
without a margin on the bounds, and a small campaign of both arms (slow)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from mpfc_drake import campaign
from mpfc_drake.campaign import (
    ARM_SCENARIOS,
    BOUND_MARGIN,
    CASES,
    FAULT_START_S,
    MAX_DELAY_STEPS,
    MIN_DURATION_S,
    RECOVERY_S,
    SPIKE_MAGNITUDES_N,
    STIFFNESS_RANGE_N_PER_M,
    draw_runs,
    judge,
)
from mpfc_drake.config import FAULT_KINDS, ConfigError, load_any_scenario

DURATION_S = 3.0


@pytest.fixture(scope="module")
def runs():
    return draw_runs(300, 0, DURATION_S)


def test_draw_is_reproducible_from_the_seed(runs):
    assert draw_runs(300, 0, DURATION_S) == runs
    assert draw_runs(300, 1, DURATION_S) != runs
    # a shorter campaign is the longer one's first runs (--only picks from the same draw)
    assert draw_runs(40, 0, DURATION_S) == runs[:40]


def test_draw_mixes_both_arms_one_in_three_seven_joint(runs):
    arms = [r.arm for r in runs]
    assert arms.count("lwr7") == 100 and arms.count("planar") == 200
    assert {r.scenario for r in runs} == set(ARM_SCENARIOS.values())
    assert all((r.arm == "lwr7") == (r.index % 3 == 2) for r in runs)


def test_draw_ranges(runs):
    k = np.array([r.stiffness_N_per_m for r in runs])
    lo, hi = STIFFNESS_RANGE_N_PER_M
    assert lo == 10.0 and hi == 1e7
    assert np.all((k >= lo) & (k <= hi))
    # log-uniform: each decade of the six holds some runs, the extremes included
    decades = np.floor(np.log10(k)).astype(int)
    assert set(decades) == {1, 2, 3, 4, 5, 6}
    assert k.min() < 30.0 and k.max() > 3e6
    assert {r.delay_steps for r in runs} == set(range(MAX_DELAY_STEPS + 1))
    assert MAX_DELAY_STEPS == 10
    assert all(0.0 <= r.noise_std_N <= 2.0 for r in runs)
    assert all(2.0 <= r.desired_force_N <= 12.0 for r in runs)
    assert {r.admittance_mass_kg for r in runs} == {1.0, 2.0}


def test_draw_covers_every_case_on_both_arms(runs):
    for arm in ARM_SCENARIOS:
        cases = {r.case for r in runs if r.arm == arm}
        assert cases == (set(CASES) if arm == "planar" else set(CASES) - {"wall_start"})
    for r in runs:
        kinds = [f.kind for f in r.faults]
        if r.case in FAULT_KINDS:
            assert kinds == [r.case]
        elif r.case == "overlapping":
            assert 2 <= len(kinds) <= 3 and len(set(kinds)) == len(kinds)
            first = r.faults[0]
            # every later fault starts inside the first one's window: they overlap
            assert all(first.start_s <= f.start_s < first.end_s for f in r.faults[1:])
        else:
            assert kinds == []
        assert (r.surface_offset_m != 0.0) == (r.case == "wall_start")
        assert abs(r.surface_offset_m) <= 1e-3
        for f in r.faults:
            assert f.start_s >= FAULT_START_S
            assert f.end_s + RECOVERY_S + 1.0 <= DURATION_S + 1e-12


def test_draw_spikes_of_each_size_sign_and_axis(runs):
    seen = set()
    for r in runs:
        for f in r.faults:
            if f.kind != "force_spike":
                assert f.value_N == ()
                continue
            assert len(f.value_N) == (3 if r.arm == "lwr7" else 2)
            nonzero = [(i, v) for i, v in enumerate(f.value_N) if v != 0.0]
            assert len(nonzero) == 1
            axis, value = nonzero[0]
            assert abs(value) in SPIKE_MAGNITUDES_N
            seen.add((r.arm, axis, math.copysign(1.0, value), abs(value)))
    assert {(a, s, m) for a, _, s, m in seen} == {
        (a, s, m) for a in ARM_SCENARIOS for s in (-1.0, 1.0) for m in SPIKE_MAGNITUDES_N}
    assert {(a, ax) for a, ax, _, _ in seen} == {
        ("planar", 0), ("planar", 1), ("lwr7", 0), ("lwr7", 1), ("lwr7", 2)}


def test_each_drawn_run_is_a_valid_scenario_of_its_arm(runs):
    """The overrides load (config checks included) on the arm's scenario; a wall_start too
    (whether its start is held is the simulation's check)."""
    for r in runs[:30]:
        s = load_any_scenario(r.scenario, r.overrides(DURATION_S))
        assert s.arm == r.arm
        assert s.environment.stiffness == r.stiffness_N_per_m
        assert s.force_sensor.delay_steps == r.delay_steps
        assert [f.kind for f in s.faults] == [f.kind for f in r.faults]
        assert [list(f.value) for f in s.faults if f.kind == "force_spike"] == [
            list(f.value_N) for f in r.faults if f.kind == "force_spike"]
        assert s.environment.surface_offset == r.surface_offset_m


def test_duration_below_the_draws_needs_is_refused():
    with pytest.raises(ValueError):
        draw_runs(5, 0, MIN_DURATION_S - 1e-9)
    draw_runs(5, 0, MIN_DURATION_S)


_MEASURED = {"crashed": False, "refused": False, "q_over_bound": 0.5, "v_over_bound": 0.5,
             "u_over_bound": 0.5, "tau_over_bound": None, "force_last_second_N": 10.0,
             "desired_force_N": 10.0, "status": "ok", "reasons": ""}


def test_judge_has_no_margin_on_the_bounds():
    assert BOUND_MARGIN == 1.0
    assert judge(_MEASURED) == "goal held"
    assert judge({**_MEASURED, "u_over_bound": 1.0}) == "goal held"  # at the bound holds it
    for key in ("q_over_bound", "v_over_bound", "u_over_bound", "tau_over_bound"):
        # 0.2 % over (the solver-failure fallback's size once allowed by a 5 % margin)
        assert judge({**_MEASURED, key: 1.002}) == "bound violation", key
        bad = {**_MEASURED, key: 1.002, "status": "degraded", "reasons": "|q'| over"}
        assert judge(bad) == "bound violation", key  # saying why does not excuse it


def test_judge_cross_checks_ok_against_the_force_and_says_why_otherwise():
    # ok while the force over the last second is 6 % off F_d: a failure
    assert judge({**_MEASURED, "force_last_second_N": 9.4}) == "ok but missed its goal"
    assert judge({**_MEASURED, "force_last_second_N": 9.6}) == "goal held"  # within 5 %
    # a small F_d: the band is at least 0.2 N (metrics.FORCE_BAND_N)
    assert judge({**_MEASURED, "desired_force_N": 2.0, "force_last_second_N": 2.15}) == \
        "goal held"
    degraded = {**_MEASURED, "status": "degraded", "force_last_second_N": 0.0}
    assert judge({**degraded, "reasons": "mean force ..."}) == "degraded"
    assert judge(degraded) == "no status or reason"
    assert judge({**_MEASURED, "status": None}) == "no status or reason"
    assert judge({"crashed": True}) == "crashed"
    assert judge({"crashed": False, "refused": True}) == "refused"


def test_a_refused_run_is_a_row_that_says_why(monkeypatch):
    def refuse(run, duration_s):
        raise ConfigError("environment.surface_offset: the start at rest is 1 mm inside")

    monkeypatch.setattr(campaign, "_simulate", refuse)
    row = campaign.evaluate_run(draw_runs(1, 0, DURATION_S)[0], DURATION_S)
    assert row["refused"] and "surface_offset" in row["error"]
    assert judge(row) == "refused"


@pytest.mark.slow
def test_small_campaign_of_both_arms(tmp_path, capsys):
    """Six runs of `--runs 300 --duration 2.6` (benchmarks/RESULTS.md), both arms: a
    fault-free one, a wall start, a spike, overlapping groups (run 5 with a solver failure on
    the seven-joint arm) and a contact loss: no crash, no bound violation, each row ok or
    saying why."""
    from mpfc_drake.cli import main

    picks = {0, 2, 3, 4, 5, 7}  # wall_start, lwr7 spike, none, overlapping x2, contact_loss
    code = main(["campaign", "--runs", "300", "--duration", "2.6", "--only",
                 ",".join(map(str, sorted(picks))), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    with (tmp_path / "campaign.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {int(r["index"]) for r in rows} == picks
    assert {r["arm"] for r in rows} == {"planar", "lwr7"}
    for r in rows:
        assert r["outcome"] in ("goal held", "degraded", "refused"), r
        if r["outcome"] == "degraded":
            assert r["reasons"]
        if r["outcome"] == "refused":
            assert r["error"]
        if r["outcome"] != "refused":
            assert float(r["q_over_bound"]) <= 1.0 and float(r["v_over_bound"]) <= 1.0
            assert float(r["u_over_bound"]) <= 1.0
    assert code == 0
    assert "6 runs (4 planar, 2 lwr7): 0 crashed, 0 bound violations" in out
