"""Pure-function tests of mpfc_drake.admittance (Sec. 4.2.1, Table 5.2, Table C.2)."""

import dataclasses
import math

import numpy as np
import pytest
from _formulas import nominal_steady_force

from mpfc_drake.admittance import (
    Admittance,
    ForceDirection,
    damping_from_ratio,
    make_admittance,
)
from mpfc_drake.config import load_scenario
from mpfc_drake.paths import Circle, Sine


def test_damping_rule_table_c2():
    # 2 zeta = 6.5: b = 6.5 sqrt(k m)
    assert damping_from_ratio(3.25, 5e3, 1.0) == pytest.approx(6.5 * math.sqrt(5e3))
    assert damping_from_ratio(3.25, 1e4, 2.0) == pytest.approx(6.5 * math.sqrt(2e4))
    assert damping_from_ratio(1.0, 100.0, 1.0) == pytest.approx(20.0)  # critical damping


def test_nominal_steady_force_formula():
    # exact when the assumed stiffness is the true one, for any k_d
    for k_d in (0.0, 300.0, 5000.0):
        assert nominal_steady_force(10.0, 2e3, 2e3, k_d) == pytest.approx(10.0)
    # k^ overestimates k_e: short of F_d; underestimates: beyond it
    assert nominal_steady_force(10.0, 1e3, 2e3, 300.0) < 10.0
    assert nominal_steady_force(10.0, 2e3, 1e3, 300.0) > 10.0
    # (4.29) by hand: k_d (g - F/k^) = F - k_e g  =>  f = k_e g
    F, ke, kh, kd = 2.0, 2500.0, 1000.0, 5000.0
    g = (F + kd * F / kh) / (kd + ke)
    assert nominal_steady_force(F, ke, kh, kd) == pytest.approx(ke * g)


def test_acceleration_and_partials_vs_finite_differences():
    a = Admittance("nominal", 1.3, 440.0, 300.0, 10.0, 10.0 / 2e3)
    x = np.array([0.003, -0.02, 7.5])  # gamma, gamma', f
    assert a.acceleration(*x) == pytest.approx(
        (10.0 - 7.5 - 440.0 * -0.02 - 300.0 * (0.003 - 0.005)) / 1.3)
    eps = 1e-6
    for i, partial in enumerate(a.partials):
        dx = np.zeros(3)
        dx[i] = eps
        fd = (a.acceleration(*(x + dx)) - a.acceleration(*(x - dx))) / (2 * eps)
        assert fd == pytest.approx(partial, rel=1e-7)


def test_make_admittance_kinds():
    s = load_scenario("noise_nominal")
    a = make_admittance(s)
    assert a.kind == "nominal"
    assert (a.mass_kg, a.damping_N_s_per_m, a.stiffness_N_per_m) == (1.0, 440.0, 300.0)
    assert a.gamma_reference_m == pytest.approx(10.0 / 2000.0)  # F_d / k^ (4.30)
    s = load_scenario("circle_force")
    z = make_admittance(s)
    assert z.kind == "zero_stiffness"
    assert z.stiffness_N_per_m == 0.0 and z.gamma_reference_m == 0.0  # (4.37)
    assert z.damping_N_s_per_m == pytest.approx(6.5 * math.sqrt(5e3 * 1.0))  # damping rule
    # the rule uses the assumed stiffness when given
    z = make_admittance(load_scenario("circle_force", ["admittance.assumed_stiffness=1e3"]))
    assert z.damping_N_s_per_m == pytest.approx(6.5 * math.sqrt(1e3))
    assert make_admittance(load_scenario("circle_pf")) is None


def test_force_direction_kinds_and_exerted_force_sign():
    circle = Circle([0.4, 0.55], 0.1)
    for theta in (-2 * np.pi, -4.0, -1.0, 0.0):
        n = ForceDirection(circle, "normal")(theta)
        radial = circle.position(theta) - circle.center
        assert np.allclose(n, radial / 0.1)  # the circle's normal points outward
        t = ForceDirection(circle, "tangential")(theta)
        assert np.allclose(t, circle.first(theta) / 0.1)
        assert abs(n @ t) < 1e-12
    axis = ForceDirection(circle, "axis", (2.0, 0.0))
    assert np.allclose(axis(-1.0), [1.0, 0.0])
    assert np.allclose(axis(np.array([-1.0, -2.0])), [[1.0, 0.0], [1.0, 0.0]])
    assert np.allclose(axis.derivative(-1.0), 0.0)
    # pressing along d: the environment pushes the tool along -d, the exerted force is positive
    d = ForceDirection(circle, "normal")
    theta = -2.0
    assert d.exerted_force(theta, -5.0 * d(theta)) == pytest.approx(5.0)
    assert d.exerted_force(theta, 5.0 * d(theta)) == pytest.approx(-5.0)
    # the updated path moves along d
    assert np.allclose(d.updated_path(theta, 0.01), circle.position(theta) + 0.01 * d(theta))
    # normal derivative vs finite differences, on the sine
    sine = Sine([0.45, 0.4], [0.45, 0.55], 0.01)
    dn = ForceDirection(sine, "normal")
    eps = 1e-6
    fd = (dn(-1.0 + eps) - dn(-1.0 - eps)) / (2 * eps)
    assert np.allclose(dn.derivative(-1.0), fd, atol=1e-7)


def test_swapping_admittance_kind_changes_only_the_admittance():
    base = load_scenario("circle_force")
    swapped = load_scenario("circle_force", ["admittance.kind=nominal"])
    for f in dataclasses.fields(base):
        if f.name == "admittance":
            continue
        assert getattr(base, f.name) == getattr(swapped, f.name), f.name
    assert base.admittance.kind == "zero_stiffness" and swapped.admittance.kind == "nominal"
    diff = {f.name for f in dataclasses.fields(base.admittance)
            if getattr(base.admittance, f.name) != getattr(swapped.admittance, f.name)}
    assert diff == {"kind"}
    assert make_admittance(swapped).gamma_reference_m == pytest.approx(10.0 / 5e3)


def _integrate_against_spring(adm: Admittance, k_env: float, duration: float, h: float = 1e-4):
    """RK4 of m g'' + b g' + k_d (g - g_d) = F_d - f with the spring f = k_e max(g, 0)."""
    def rhs(x):
        f = k_env * max(x[0], 0.0)
        return np.array([x[1], adm.acceleration(x[0], x[1], f)])

    x = np.zeros(2)
    for _ in range(int(round(duration / h))):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * h * k1)
        k3 = rhs(x + 0.5 * h * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return k_env * max(x[0], 0.0)


@pytest.mark.parametrize("kind, k_env, k_hat, k_d", [
    ("zero_stiffness", 5e3, 5e3, 0.0),
    ("zero_stiffness", 2e3, 1e3, 0.0),  # zero-stiffness: exact whatever k^
    ("nominal", 2e3, 2e3, 300.0),
    ("nominal", 2e3, 3e3, 300.0),  # k^ overestimates k_e: short of F_d as (4.29) says
])
def test_admittance_ode_reaches_its_steady_force(kind, k_env, k_hat, k_d):
    F_d, m = 10.0, 1.0
    b = damping_from_ratio(3.25, k_hat, m)
    if kind == "nominal":
        adm = Admittance(kind, m, b, k_d, F_d, F_d / k_hat)
        expected = nominal_steady_force(F_d, k_env, k_hat, k_d)
    else:
        adm = Admittance(kind, m, b, 0.0, F_d, 0.0)
        expected = F_d
    f = _integrate_against_spring(adm, k_env, duration=3.0)
    assert f == pytest.approx(expected, rel=1e-3)
    if kind == "nominal" and k_hat > k_env:
        assert f < F_d * 0.99
