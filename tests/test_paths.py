"""Paths (5.5): derivatives, Frenet frame (4.5, 4.6, 4.21), nearest point (2.28), updated
path (4.39), and the refusal of self-intersecting or unreachable paths."""

import math

import numpy as np
import pytest
from _paths import frame_derivative

from mpfc_drake.config import ConfigError, PathConfig, load_scenario
from mpfc_drake.diagram import make_diagram
from mpfc_drake.paths import Circle, Line, Sine, Spline, make_path

SPLINE_POINTS = [[0.40, 0.40], [0.45, 0.45], [0.43, 0.52], [0.50, 0.58], [0.55, 0.50]]

PATHS = {
    "circle": Circle([0.4, 0.55], 0.1),
    "sine": Sine([0.45, 0.4], [0.45, 0.55], 0.01),
    "line": Line([0.5, 0.35], [0.45, 0.55]),
    "spline": Spline(SPLINE_POINTS),
}
# Interior parameters, away from the spline's knots (its second derivative is only C0 there).
THETAS = np.array([-5.9, -4.4, -3.3, -2.2, -0.7])


@pytest.fixture(params=sorted(PATHS))
def path(request):
    return PATHS[request.param]


def test_derivatives_match_central_differences(path):
    h = 1e-5
    for th in THETAS:
        fd1 = (path.position(th + h) - path.position(th - h)) / (2 * h)
        fd2 = (path.first(th + h) - path.first(th - h)) / (2 * h)
        assert np.allclose(path.first(th), fd1, atol=1e-8)
        assert np.allclose(path.second(th), fd2, atol=1e-7)


def test_vectorized_matches_scalar(path):
    for f in (path.position, path.first, path.second, path.tangent, path.normal):
        assert np.allclose(f(THETAS), np.array([f(th) for th in THETAS]))


def test_frenet_frame(path):
    t, n, b = path.tangent(THETAS), path.normal(THETAS), path.binormal(THETAS)
    assert np.allclose(np.linalg.norm(t, axis=1), 1.0)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.allclose(np.sum(t * n, axis=1), 0.0)
    # (4.6): n = R(+90 deg) t = (-t2, t1).
    assert np.allclose(n, np.stack([-t[:, 1], t[:, 0]], axis=1))
    # (4.21): b = t x n = (0, 0, 1), out of the path plane.
    assert np.allclose(b, np.tile([0.0, 0.0, 1.0], (len(THETAS), 1)))
    assert np.allclose(path.binormal(-1.0), [0.0, 0.0, 1.0])
    # Tangent along p', and the frame's derivatives by central differences.
    d1 = path.first(THETAS)
    assert np.allclose(t * np.linalg.norm(d1, axis=1, keepdims=True), d1)
    h = 1e-6
    fd_n = (path.normal(THETAS + h) - path.normal(THETAS - h)) / (2 * h)
    assert np.allclose(path.normal_derivative(THETAS), fd_n, atol=1e-6)


def test_frenet_in_one_pass_equals_the_separate_terms(path):
    th = np.linspace(path.theta_min, path.theta_max, 7)
    p, dp, n, dn = path.frenet(th)
    for a, b in ((p, path.position(th)), (dp, path.first(th)), (n, path.normal(th)),
                 (dn, path.normal_derivative(th))):
        assert np.allclose(a, b, rtol=0, atol=1e-15)


@pytest.mark.parametrize("gamma", [-0.01, 0.004, 0.02])
def test_nearest_recovers_theta_along_the_normal(path, gamma):
    for th in THETAS:
        y = path.position(th) + gamma * path.normal(th)
        assert path.nearest(y) == pytest.approx(th, abs=1e-7)


def test_offset_is_p_plus_n_gamma(path):
    gamma = np.linspace(-0.02, 0.02, len(THETAS))
    expected = path.position(THETAS) + path.normal(THETAS) * gamma[:, None]
    assert np.allclose(path.offset(THETAS, gamma), expected)
    assert np.allclose(path.offset(-1.0, 0.01), path.position(-1.0) + 0.01 * path.normal(-1.0))


def test_end_points():
    sine, line = PATHS["sine"], PATHS["line"]
    # The sine's reading (SPEC section 3): it runs from y0 at theta_min to yf at theta_max.
    assert np.allclose(sine.position(-2 * math.pi), [0.45, 0.4])
    assert np.allclose(sine.position(0.0), [0.45, 0.55])
    # Its y2 grows linearly from y02 to yf2, and y1 oscillates by the amplitude about y01.
    th = np.linspace(-2 * math.pi, 0.0, 101)
    p = sine.position(th)
    assert np.allclose(p[:, 1], 0.4 + 0.15 * (th + 2 * math.pi) / (2 * math.pi))
    assert np.allclose(p[:, 0], 0.45 + 0.01 * np.sin(th))
    assert np.allclose(line.position(-2 * math.pi), line.start)
    assert np.allclose(line.position(0.0), line.end)
    spline = PATHS["spline"]
    assert np.allclose(spline.position(-2 * math.pi), SPLINE_POINTS[0])
    assert np.allclose(spline.position(0.0), SPLINE_POINTS[-1])
    circle = PATHS["circle"]
    assert np.allclose(circle.position(-2 * math.pi), circle.position(0.0))
    assert np.allclose(circle.position(0.0), [0.4, 0.65])


def test_circle_normal_points_outward():
    c = PATHS["circle"]
    # (5.5b) runs clockwise as theta grows, so n = R(+90 deg) t is the outward radial.
    radial = (c.position(THETAS) - c.center) / c.radius
    assert np.allclose(c.normal(THETAS), radial)


def test_self_intersecting_spline_is_refused():
    s = np.linspace(0.3, 0.3 + 1.1 * 2 * math.pi, 14)  # passes (0.45, 0.5) twice
    figure_eight = np.stack([0.45 + 0.08 * np.sin(s), 0.5 + 0.05 * np.sin(2 * s)], axis=1)
    with pytest.raises(ConfigError, match="^path: the path intersects itself"):
        make_path(PathConfig(kind="spline", points=figure_eight.tolist()))
    make_path(PathConfig(kind="spline", points=SPLINE_POINTS))  # a simple one is accepted


def test_circle_longer_than_a_turn_is_refused():
    with pytest.raises(ConfigError, match="path.theta_max"):
        make_path(PathConfig(kind="circle", theta_min=-7.0, theta_max=0.0))


@pytest.mark.parametrize("override", ["path.center=[0.8, 0.6]", "path.center=[0.05, 0.05]"])
def test_unreachable_path_is_refused_naming_path(override):
    scenario = load_scenario("impedance_circle", [override])
    with pytest.raises(ConfigError, match=r"^path: point .* (reach|elbow)"):
        make_diagram(scenario)



@pytest.mark.parametrize("scalar", [True, False])
def test_circle_closed_forms_equal_the_general_formulas(scalar):
    """Circle's closed forms (t = (cos, -sin), n = (sin, cos), dn = t) against PlanarPath's
    general Frenet formulas (p' / |p'|, R(pi/2) t, (4.5, 4.6)), and p, p', p'' against
    (5.5b) in numpy, at random parameters of random circles, scalar and vectorized."""
    from mpfc_drake.paths import PlanarPath as Path

    rng = np.random.default_rng(7)
    for _ in range(20):
        circle = Circle(rng.uniform(-1, 1, 2), rng.uniform(0.01, 2.0))
        tol = 4e-16 * (1.0 + circle.radius + np.abs(circle.center).max())
        thetas = rng.uniform(-7, 1, 12)
        for th in (list(thetas) if scalar else [thetas]):
            s, c = np.sin(th), np.cos(th)
            r, (c1, c2) = circle.radius, circle.center
            defining = {"position": np.stack([c1 + r * s, c2 + r * c], -1),
                        "first": np.stack([r * c, -r * s], -1),
                        "second": np.stack([-r * s, -r * c], -1)}
            for name, expected in defining.items():
                got = getattr(circle, name)(th)
                assert got.shape == expected.shape
                np.testing.assert_allclose(got, expected, rtol=0, atol=tol)
            for name in ("tangent", "normal", "tangent_derivative", "normal_derivative"):
                got, general = getattr(circle, name)(th), getattr(Path, name)(circle, th)
                assert np.shape(got) == np.shape(general)
                np.testing.assert_allclose(got, general, rtol=0, atol=tol)
            for got, general in zip(circle.frenet(th), Path.frenet(circle, th), strict=True):
                np.testing.assert_allclose(got, general, rtol=0, atol=tol)


def test_sine_scalar_frame_equals_the_general_formulas():
    """Sine's scalar tangent and normal (math) against PlanarPath's numpy formulas (4.5,
    4.6)."""
    from mpfc_drake.paths import PlanarPath as Path

    rng = np.random.default_rng(11)
    for _ in range(20):
        sine = Sine(rng.uniform(0, 1, 2), rng.uniform(0, 1, 2), rng.uniform(-0.1, 0.1))
        for th in rng.uniform(-7, 1, 12):
            for name in ("tangent", "normal"):
                got, general = getattr(sine, name)(th), getattr(Path, name)(sine, th)
                assert got.shape == general.shape == (2,)
                np.testing.assert_allclose(got, general, rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", ["sine", "line"])
def test_scalar_terms_and_nearest_equal_the_numpy_ones(name):
    """A planar sine's and line's scalar_terms (the environment's scalar Newton steps of
    (2.28)) equal position, first and second; the scalar nearest point equals numpy's."""
    path = PATHS[name]
    rng = np.random.default_rng(3)
    for th in rng.uniform(path.theta_min, path.theta_max, 20):
        terms = path.scalar_terms(float(th))
        assert all(isinstance(v, float) for v in terms)
        np.testing.assert_allclose(terms, np.concatenate(
            [path.position(th), path.first(th), path.second(th)]), rtol=0, atol=1e-15)
    for th, gamma in zip(rng.uniform(-6.0, -0.3, 20), rng.uniform(-0.01, 0.01, 20),
                         strict=True):
        y = path.offset(th, gamma)
        got = path.nearest(y, samples=100)
        assert abs(got - th) < 1e-9
        guess = float(np.clip(th + 0.05, path.theta_min, path.theta_max))
        with_numpy = _numpy_refine(path, y, guess)
        assert abs(path._refine_nearest(y, guess, path.theta_min, path.theta_max)
                   - with_numpy) < 1e-12
    assert Line([0, 0, 0], [1, 1, 1]).scalar_terms(-1.0) is None  # in space: numpy


def _numpy_refine(path, y, theta: float) -> float:
    """Path._refine_nearest's numpy Newton steps, whatever scalar_terms offers."""
    for _ in range(20):
        r = path.position(theta) - y
        d1, d2 = path.first(theta), path.second(theta)
        h = d1 @ d1 + r @ d2
        new = float(np.clip(theta + (-(r @ d1) / h), path.theta_min, path.theta_max))
        if abs(new - theta) < 1e-13:
            return new
        theta = new
    return theta


@pytest.mark.parametrize("name", sorted(PATHS))
def test_a_planar_path_embeds_its_frame_in_3d(name):
    """frame() of a planar path is [t n b] with t, n in the plane's first two coordinates and
    b = e3: right-handed and orthonormal; frame_derivative is its central difference."""
    path = PATHS[name]
    R = path.frame(THETAS)
    t, n = path.tangent(THETAS), path.normal(THETAS)
    np.testing.assert_allclose(R[:, :2, 0], t, atol=0)
    np.testing.assert_allclose(R[:, :2, 1], n, atol=0)
    np.testing.assert_array_equal(R[:, 2, :2], 0.0)
    np.testing.assert_array_equal(R[:, :, 2], np.tile([0.0, 0.0, 1.0], (len(THETAS), 1)))
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    h = 1e-6
    fd = (path.frame(THETAS + h) - path.frame(THETAS - h)) / (2 * h)
    np.testing.assert_allclose(frame_derivative(path, THETAS), fd, atol=1e-6)
    d, dd = path.axis("normal", -1.0)
    np.testing.assert_array_equal(d, path.normal(-1.0))
    np.testing.assert_array_equal(dd, path.normal_derivative(-1.0))
