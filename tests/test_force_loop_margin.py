"""The sampled force loop's margin from Drake's Linearize, against the continuous rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from mpfc_drake.admittance import contact_loop_phase_margin
from mpfc_drake.force_loop_margin import (
    closed_loop,
    loop_margin,
    rule_damping,
    rule_table,
)

M = 1.0


def test_a_fast_sampler_approaches_the_continuous_loop_with_half_a_period_of_delay():
    """At a period far below the loop's time scale the sampled loop is the continuous one
    with the zero-order hold's delay, half a period, plus the sensor's d periods."""
    k, b, period, d = 1e5, 800.0, 1e-4, 4
    sampled = loop_margin(k, M, b, d, period).phase_margin_deg
    continuous = math.degrees(contact_loop_phase_margin(b, k, M, (d + 0.5) * period))
    assert sampled == pytest.approx(continuous, abs=0.05)
    assert abs(sampled - math.degrees(contact_loop_phase_margin(b, k, M, (d + 1) * period))
               ) > 0.3  # the test tells half a period (0.35 deg here) from a whole one


@pytest.mark.parametrize("damping, stable", [(2200.0, True), (150.0, False)])
def test_the_spectral_radius_says_what_the_simulated_loop_does(damping, stable):
    k, d, period, fd = 1e5, 5, 0.003, 10.0
    margin = loop_margin(k, M, damping, d, period)
    assert (margin.spectral_radius < 1.0) == stable
    assert (margin.phase_margin_deg > 0.0) == stable
    loop = closed_loop(k, M, damping, d, period, fd)
    sim = Simulator(loop)
    sim.AdvanceTo(3.0)
    f = loop.get_output_port().Eval(sim.get_context())[0]
    if stable:
        assert f == pytest.approx(fd, rel=1e-3)
    else:
        assert abs(f - fd) > 10 * fd


def test_the_rule_keeps_its_margin_on_the_sampled_loop():
    """delay_phase_margin's rule (delay (d + 1) periods) on a stiff wall: the sampled loop
    keeps at least the 45 degrees asked, and the rule with (d + 1/2) periods meets them."""
    rows = rule_table(delays=(5,), stiffnesses=(1e5,))
    [row] = rows
    assert row["rule_margin_deg"] == pytest.approx(45.0, abs=1e-3)
    assert row["sampled_margin_deg"] >= 45.0
    assert row["half_period_margin_deg"] == pytest.approx(45.0, abs=0.2)
    assert row["sampled_damping"] < row["rule_damping"]
    m = loop_margin(1e5, M, row["sampled_damping"], 5, 0.003)
    assert m.phase_margin_deg == pytest.approx(45.0, abs=0.05)
    assert rule_damping(1e5, M, 5, 0.003) == row["rule_damping"]
    assert np.isfinite(m.crossover_rad_per_s)
