"""plots.py writes valid PNGs from a synthetic log (no simulation)."""

import math

import numpy as np
import pytest

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import load_scenario
from mpfc_drake.paths import make_path
from mpfc_drake.plots import plot_force_comparison, plot_run

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
K = 50


def synthetic_log(scenario, direction, force=10.0, seed=0) -> dict[str, np.ndarray]:
    """Every key of collect_log with its shape: the tool on the path, pressing ``force``."""
    rng = np.random.default_rng(seed)
    period = scenario.controller.period
    t = period * np.arange(K)
    theta = -2 * math.pi + 0.2 * t
    gamma = 1e-3 * (1 - np.exp(-t / 0.05))
    y = direction.updated_path(theta, gamma) + 1e-5 * rng.standard_normal((K, 2))
    f_contact = -force * direction(theta)  # force on the tool: minus the exerted one
    return {
        "t": t,
        "q": 0.5 * np.column_stack([np.sin(t), np.cos(t)]),
        "v": 0.1 * np.column_stack([np.cos(t), -np.sin(t)]),
        "v_est": 0.1 * np.column_stack([np.cos(t), -np.sin(t)]) + 1e-3,
        "u": np.column_stack([np.linspace(-5, 5, K), np.linspace(2, -2, K)]),
        "y": y,
        "theta": theta,
        "theta_dot": np.full(K, 0.2),
        "gamma": gamma,
        "gamma_dot": np.gradient(gamma, t),
        "f_contact": f_contact,
        "f_measured": f_contact + 0.1 * rng.standard_normal((K, 2)),
        "solve_time": 1e-4 * (1 + rng.random(K)),
        "solver_ok": np.ones(K),
        "cost": np.ones(K),
        "iterations": np.ones(K),
        "fallback_count": np.zeros(K),
        "saturated_count": np.zeros(K),
    }


@pytest.fixture(scope="module")
def setup():
    s = load_scenario("impedance_circle")
    direction = ForceDirection(make_path(s.path), s.admittance.direction, s.admittance.axis)
    return s, direction


def _assert_png(path):
    assert path.exists(), path
    data = path.read_bytes()
    assert len(data) > 1000, path
    assert data[:8] == PNG_MAGIC, path


def test_plot_run_writes_every_figure(setup, tmp_path):
    s, direction = setup
    paths = plot_run(synthetic_log(s, direction), s, direction, tmp_path / "figs")
    names = {p.name for p in paths}
    assert names == {"path.png", "force.png", "torques.png", "timing_law.png", "joints.png",
                     "computation_time.png", "path_error.png"}
    for p in paths:
        _assert_png(p)


def test_plot_run_without_environment_skips_force(setup, tmp_path):
    s, direction = setup
    s = load_scenario("impedance_circle", ["environment.kind=none"])
    paths = plot_run(synthetic_log(s, direction), s, direction, tmp_path)
    assert "force.png" not in {p.name for p in paths}


def test_plot_force_comparison(setup, tmp_path):
    s, direction = setup
    runs = [(f"k_e = {k:g} N/m", synthetic_log(s, direction, force=f, seed=i))
            for i, (k, f) in enumerate([(5e3, 9.0), (1e4, 10.0), (5e4, 11.0)])]
    out = plot_force_comparison(runs, direction, 10.0, tmp_path / "sweep" / "force.png")
    _assert_png(out)
    by_label = {label: direction for label, _ in runs}
    _assert_png(plot_force_comparison(runs, by_label, None, tmp_path / "f2.png"))
