"""The task's paths p(theta), each with an orthonormal frame (t, n, b), and the surfaces the
3-D ones lie on: one protocol for the planar arm and the seven-joint arm.

* A :class:`PlanarPath` is a curve in the arm's plane (metres in the path-plane coordinates
  of robot.py): t = p'/|p'| (4.5), n = R(pi/2) t (4.6), b = t x n = e3 out of the plane
  (4.21); where 3-D code needs it, its vectors are embedded as (v1, v2, 0)
  (:meth:`Path.embed`). :class:`Circle` (5.5b), :class:`Sine` (5.5a), :class:`Line`,
  :class:`Spline`.
* A :class:`Path3D` is a curve in the robot's base frame whose subclass gives the normal:
  :class:`Helix` (its Frenet frame), :class:`LatitudeCircle` on a :class:`Ball` (n the
  ball's outward normal), :class:`TableLine` on a :class:`Table` (n = m x t in the table's
  plane, b = m the table normal: the planar convention of (4.6, 4.21)).

Every function of theta accepts a scalar or an array of shape (K,) and returns arrays of
shape (m,) or (K, m), m the path's dimension. The nearest point (2.28), its forward variant
and the updated (offset) path p~(theta, gamma) (4.39) are the same for every path.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mpfc_drake.config import ConfigError

if TYPE_CHECKING:
    from mpfc_drake.config.schema import PathConfig, SurfaceConfig

_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])  # R(pi/2) of (4.6)
#: The axes of a path's frame, the unit directions an admittance may take (4.23).
AXES = ("tangent", "normal", "binormal")


class Path(ABC):
    """A smooth parametrized path p: [theta_min, theta_max] -> R^m with an orthonormal frame
    (t, n, b), t x n = b. Subclasses give p, p', p'' and the normal n with its derivative."""

    #: m: 2 for a curve in the arm's plane, 3 for one in space.
    dimension = 3

    def __init__(self, theta_min: float, theta_max: float):
        self.theta_min = float(theta_min)
        self.theta_max = float(theta_max)

    # -- geometry supplied by each path -------------------------------------------------
    #: Whether the frame (t, n, b) is the same at every theta (a straight line on a plane).
    constant_frame = False

    @abstractmethod
    def position(self, theta): ...

    def position_list(self, theta: float) -> list[float]:
        """p(theta) [m] at one theta as Python floats (a block's per-sample terms)."""
        return self.position(theta).tolist()

    @abstractmethod
    def first(self, theta):
        """dp/dtheta."""

    @abstractmethod
    def second(self, theta):
        """d2p/dtheta2."""

    @abstractmethod
    def normal(self, theta):
        """Unit normal n(theta), orthogonal to the tangent."""

    @abstractmethod
    def normal_derivative(self, theta):
        """dn/dtheta."""

    # -- the frame -------------------------------------------------------------------------
    def tangent(self, theta):
        """Unit tangent (4.5)."""
        d = self.first(theta)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def tangent_derivative(self, theta):
        """d t / d theta = (p'' - t (t . p'')) / |p'|."""
        d1, d2 = self.first(theta), self.second(theta)
        norm = np.linalg.norm(d1, axis=-1, keepdims=True)
        t = d1 / norm
        return (d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / norm

    def binormal(self, theta):
        """b = t x n (4.21)."""
        return np.cross(self.tangent(theta), self.normal(theta))

    def binormal_derivative(self, theta):
        """db/dtheta = t' x n + t x n'."""
        return (np.cross(self.tangent_derivative(theta), self.normal(theta))
                + np.cross(self.tangent(theta), self.normal_derivative(theta)))

    def embed(self, v):
        """A vector of the path's coordinates (..., m) in 3-D (..., 3)."""
        return v

    def frame(self, theta):
        """R = [t n b] (..., 3, 3): the frame's axes as columns, in 3-D."""
        return np.stack([self.embed(self.tangent(theta)), self.embed(self.normal(theta)),
                         self.binormal(theta)], axis=-1)

    def axis(self, name: str, theta):
        """(d, dd/dtheta) of one frame axis: ``tangent``, ``normal`` or ``binormal``, the
        unit direction of an admittance (4.23)."""
        if name not in AXES:
            raise ConfigError(f"direction: must be one of {', '.join(AXES)}, got {name!r}")
        return getattr(self, name)(theta), getattr(self, f"{name}_derivative")(theta)

    def frenet(self, theta):
        """(p, dp/dtheta, n, dn/dtheta): what the cost needs at the horizon's nodes."""
        return (self.position(theta), self.first(theta), self.normal(theta),
                self.normal_derivative(theta))

    # -- updated path ----------------------------------------------------------------------
    def offset(self, theta, gamma, axis: str = "normal"):
        """p~(theta, gamma) = p(theta) + d(theta) gamma (4.39), d a frame axis."""
        if axis not in AXES:
            raise ConfigError(f"direction: must be one of {', '.join(AXES)}, got {axis!r}")
        return self.position(theta) + getattr(self, axis)(theta) * np.asarray(gamma)[..., None]

    # -- nearest point ---------------------------------------------------------------------
    def nearest(self, y, theta_guess: float | None = None, samples: int = 400) -> float:
        """theta* = argmin_{theta in [theta_min, theta_max]} ||y - p(theta)|| (2.28).

        A dense sampling (or the guess) followed by Newton steps on the squared distance.
        """
        y = np.asarray(y, dtype=float)
        if theta_guess is None:
            grid, points = self._nearest_grid(samples)
            theta = float(grid[np.argmin(np.sum((points - y) ** 2, axis=1))])
        else:
            theta = float(np.clip(theta_guess, self.theta_min, self.theta_max))
        return self._refine_nearest(y, theta, self.theta_min, self.theta_max)

    def _nearest_grid(self, samples: int) -> tuple[np.ndarray, np.ndarray]:
        """(theta grid, p(grid)) of nearest's first guess, computed once per ``samples`` and
        parameter range (the environment asks at every integrator stage)."""
        key = (samples, self.theta_min, self.theta_max)
        cache = self.__dict__.setdefault("_nearest_grids", {})
        if key not in cache:
            grid = np.linspace(self.theta_min, self.theta_max, samples)
            cache[key] = (grid, self.position(grid))
        return cache[key]

    def scalar_terms(self, theta: float) -> tuple[float, float, float, float, float, float] | None:
        """(p1, p2, p'1, p'2, p''1, p''2) at one theta as Python floats, for a planar path
        that has them in closed form (the nearest point's Newton steps, which the
        environment runs at every integrator stage, in scalar arithmetic); None: numpy."""
        return None

    def _refine_nearest(self, y: np.ndarray, theta: float, lo: float, hi: float) -> float:
        """Newton steps on the squared distance ||y - p(theta)||^2, kept in [lo, hi]."""
        terms = self.scalar_terms(theta)
        if terms is not None:
            return self._refine_nearest_scalar(float(y[0]), float(y[1]), theta, lo, hi, terms)
        for _ in range(20):
            r = self.position(theta) - y
            d1, d2 = self.first(theta), self.second(theta)
            g = r @ d1
            h = d1 @ d1 + r @ d2
            step = -g / h if h > 1e-12 else -g
            new = float(np.clip(theta + step, lo, hi))
            if abs(new - theta) < 1e-13:
                return new
            theta = new
        return theta

    def _refine_nearest_scalar(self, y1: float, y2: float, theta: float, lo: float,
                               hi: float, terms: tuple[float, ...]) -> float:
        """_refine_nearest's Newton steps in Python floats (``terms``: scalar_terms(theta))."""
        for _ in range(20):
            p1, p2, d1, d2, e1, e2 = terms
            r1, r2 = p1 - y1, p2 - y2
            g = r1 * d1 + r2 * d2
            h = d1 * d1 + d2 * d2 + r1 * e1 + r2 * e2
            new = min(max(theta + (-g / h if h > 1e-12 else -g), lo), hi)
            if abs(new - theta) < 1e-13:
                return new
            theta = new
            terms = self.scalar_terms(theta)
        return theta

    def nearest_ahead(self, y, theta_from: float, samples: int = 400) -> float:
        """(2.28) in the direction of travel: the first local minimum of ||y - p(theta)||
        for theta >= theta_from, reached by walking forward along the path. The start of an
        off-path run (Fig. 5.27): it leaves the path ahead, so a point behind the start of a
        closed path maps to theta_from, never to its far end (where the global nearest point
        of a circle lies when the tool starts just behind theta_min)."""
        y = np.asarray(y, dtype=float)
        grid = np.linspace(theta_from, self.theta_max, samples)
        dist = np.sum((self.position(grid) - y) ** 2, axis=1)
        rising = np.flatnonzero(np.diff(dist) > 0.0)
        i = int(rising[0]) if rising.size else samples - 1
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, samples - 1)]
        return self._refine_nearest(y, float(grid[i]), lo, hi)  # inside the bracket

    def sample(self, count: int = 400) -> np.ndarray:
        return self.position(np.linspace(self.theta_min, self.theta_max, count))


class PlanarPath(Path):
    """A curve p: [theta_min, theta_max] -> R^2 in the arm's plane: n = R(pi/2) t (4.6),
    b = e3 out of the plane (4.21)."""

    dimension = 2

    def normal(self, theta):
        """Unit normal: the tangent rotated by +90 degrees (4.6)."""
        return self.tangent(theta) @ _ROT90.T

    def normal_derivative(self, theta):
        """d n / d theta = R(pi/2) d t / d theta."""
        return self.tangent_derivative(theta) @ _ROT90.T

    def binormal(self, theta):
        """Binormal t x n (4.21): e3, the unit vector out of the path plane (3-D)."""
        return np.broadcast_to((0.0, 0.0, 1.0), np.shape(theta) + (3,)).copy()

    def binormal_derivative(self, theta):
        """db/dtheta = 0: the plane does not turn."""
        return np.zeros(np.shape(theta) + (3,))

    def embed(self, v):
        """(v1, v2) of the path plane as (v1, v2, 0)."""
        v = np.asarray(v, dtype=float)
        return np.concatenate([v, np.zeros(v.shape[:-1] + (1,))], axis=-1)

    def frenet(self, theta):
        """(p, dp/dtheta, n, dn/dtheta) in one pass (4.5, 4.6): what the cost needs at the
        horizon's nodes, without evaluating p' three times."""
        d1, d2 = self.first(theta), self.second(theta)
        norm = np.linalg.norm(d1, axis=-1, keepdims=True)
        t = d1 / norm
        dt = (d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / norm
        return self.position(theta), d1, t @ _ROT90.T, dt @ _ROT90.T

    def check_simple(self, key: str = "path", samples: int = 400) -> None:
        """Refuse a path whose distinct pieces cross (a self-intersection)."""
        pts = self.sample(samples)
        closed = np.linalg.norm(pts[0] - pts[-1]) < 1e-9
        segs = list(zip(pts[:-1], pts[1:], strict=True))
        n = len(segs)
        for i in range(n):
            a, b = segs[i]
            for j in range(i + 2, n):
                if closed and i == 0 and j == n - 1:
                    continue
                c, d = segs[j]
                if _segments_cross(a, b, c, d):
                    raise ConfigError(f"{key}: the path intersects itself near "
                                      f"{np.round(a, 4).tolist()}; a path must be simple")


def _segments_cross(a, b, c, d) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    return o1 * o2 < 0 and o3 * o4 < 0


def _stack(x, y):
    if np.ndim(x) == 0 and np.ndim(y) == 0:
        return np.array([x, y], dtype=float)  # the hot path of the OCP: one node at a time
    x, y = np.broadcast_arrays(x, y) if np.shape(x) != np.shape(y) else (x, y)
    out = np.empty(np.shape(x) + (2,))
    out[..., 0], out[..., 1] = x, y  # faster than np.stack for the horizon's 10 nodes
    return out


def _vec(theta, *components):
    """The per-component arrays of theta's shape (or scalars) as one (..., m) array, written
    in place (no stack of broadcast copies: the paths' functions run at every sample)."""
    out = np.empty(np.shape(theta) + (len(components),))
    for i, component in enumerate(components):
        out[..., i] = component
    return out


def _sin_cos(theta):
    th = np.asarray(theta, dtype=float)
    return np.sin(th), np.cos(th)


class Circle(PlanarPath):
    """y1 = y1c + r sin(theta), y2 = y2c + r cos(theta) (5.5b)."""

    def __init__(self, center, radius: float, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self.center = np.asarray(center, dtype=float)
        self.radius = float(radius)
        self._center = (float(self.center[0]), float(self.center[1]))

    def position(self, theta):
        (c1, c2), r = self._center, self.radius
        if isinstance(theta, float):  # the block's per-sample calls: scalar arithmetic
            return np.array((c1 + r * math.sin(theta), c2 + r * math.cos(theta)))
        return self.center + r * _vec(theta, *_sin_cos(theta))

    def first(self, theta):
        r = self.radius
        if isinstance(theta, float):
            return np.array((r * math.cos(theta), -r * math.sin(theta)))
        s, c = _sin_cos(theta)
        return r * _vec(theta, c, -s)

    def second(self, theta):
        r = self.radius
        if isinstance(theta, float):
            return np.array((-r * math.sin(theta), -r * math.cos(theta)))
        s, c = _sin_cos(theta)
        return -r * _vec(theta, s, c)

    # Closed forms of the Frenet frame: |p'| = r, so t = (cos, -sin) (4.5) and
    # n = R(pi/2) t = (sin, cos) (4.6), dt/dtheta = -n, dn/dtheta = t.
    def tangent(self, theta):
        """Unit tangent (4.5): (cos theta, -sin theta)."""
        if isinstance(theta, float):
            return np.array((math.cos(theta), -math.sin(theta)))
        s, c = _sin_cos(theta)
        return _vec(theta, c, -s)

    def normal(self, theta):
        """Unit normal (4.6): (sin theta, cos theta), outward from the center."""
        if isinstance(theta, float):
            return np.array((math.sin(theta), math.cos(theta)))
        return _vec(theta, *_sin_cos(theta))

    def tangent_derivative(self, theta):
        """d t / d theta = -n."""
        return -self.normal(theta)

    def normal_derivative(self, theta):
        """d n / d theta = t."""
        return self.tangent(theta)

    def frenet(self, theta):
        """(p, dp/dtheta, n, dn/dtheta) = (center + r n, r t, n, t) from one sin and one cos
        of all the horizon's nodes (4.5, 4.6)."""
        s, c = _sin_cos(theta)
        out = np.empty((4,) + s.shape + (2,))  # p, p', n, t in one buffer: fewer numpy calls
        out[2, ..., 0], out[2, ..., 1] = s, c  # n
        out[3, ..., 0] = c
        np.negative(s, out=out[3, ..., 1])  # t
        np.multiply(out[2:4], self.radius, out=out[0:2])  # r n, r t
        out[0] += self.center  # p = center + r n
        return out[0], out[1], out[2], out[3]

    def nearest(self, y, theta_guess=None, samples=400) -> float:
        """Closed form of (2.28): the angle of y about the center, in the parameter range."""
        y1, y2 = float(y[0]), float(y[1])
        (c1, c2), r = self.center, self.radius
        base = math.atan2(y1 - c1, y2 - c2)
        lo, hi = self.theta_min, self.theta_max
        candidates = [min(max(base + 2 * math.pi * k, lo), hi) for k in range(-3, 4)]
        # Scalar arithmetic: called at every integrator stage by the environment.
        dist = [math.hypot(c1 + r * math.sin(c) - y1, c2 + r * math.cos(c) - y2)
                for c in candidates]
        best = min(dist)
        ties = [c for c, d in zip(candidates, dist, strict=True) if d <= best + 1e-12]
        # On a closed circle the ends are the same point: prefer the guess, else the start.
        ref = self.theta_min if theta_guess is None else theta_guess
        return min(ties, key=lambda c: abs(c - ref))

    def check_simple(self, key: str = "path", samples: int = 400) -> None:
        span = self.theta_max - self.theta_min
        laps = round(span / (2 * math.pi))
        if span > 2 * math.pi + 1e-9 and abs(span - 2 * math.pi * laps) > 1e-9:
            raise ConfigError(f"{key}.theta_max: a circle's parameter range must not exceed "
                              f"2 pi (it would overlap itself) unless it is whole laps "
                              f"(path.laps), got {span}")


class Sine(PlanarPath):
    """(5.5a), read so that the path runs from y0 to yf: with s = (theta - theta_min) /
    (theta_max - theta_min), p = y0 (1 - s) + yf s + (a sin(theta), 0)."""

    def __init__(self, start, end, amplitude: float, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self.start = np.asarray(start, dtype=float)
        self.end = np.asarray(end, dtype=float)
        self.amplitude = float(amplitude)
        self._slope = (self.end - self.start) / (self.theta_max - self.theta_min)
        self._slope_1, self._slope_2 = float(self._slope[0]), float(self._slope[1])
        self._start_1, self._start_2 = float(self.start[0]), float(self.start[1])

    def position(self, theta):
        th = np.asarray(theta, dtype=float)
        s = (th - self.theta_min)[..., None]
        return self.start + self._slope * s + _stack(self.amplitude * np.sin(th), 0.0 * th)

    def first(self, theta):
        th = np.asarray(theta, dtype=float)
        return self._slope + _stack(self.amplitude * np.cos(th), 0.0 * th)

    def second(self, theta):
        th = np.asarray(theta, dtype=float)
        return _stack(-self.amplitude * np.sin(th), 0.0 * th)

    def scalar_terms(self, theta: float) -> tuple[float, float, float, float, float, float]:
        a, s = self.amplitude, theta - self.theta_min
        sin, cos = math.sin(theta), math.cos(theta)
        return (self._start_1 + self._slope_1 * s + a * sin,  # (5.5a)
                self._start_2 + self._slope_2 * s,
                self._slope_1 + a * cos, self._slope_2, -a * sin, 0.0)

    def _unit_tangent(self, theta: float) -> tuple[float, float]:
        """t = p' / |p'| (4.5) of one theta in scalar math."""
        d1 = self._slope_1 + self.amplitude * math.cos(theta)
        d2 = self._slope_2
        norm = math.sqrt(d1 * d1 + d2 * d2)
        return d1 / norm, d2 / norm

    def tangent(self, theta):
        """Unit tangent (4.5); one theta (the block's per-sample calls) in scalar math."""
        if not isinstance(theta, float):
            return super().tangent(theta)
        return np.array(self._unit_tangent(theta))

    def normal(self, theta):
        """Unit normal (4.6): R(pi/2) t = (-t2, t1)."""
        if not isinstance(theta, float):
            return super().normal(theta)
        t1, t2 = self._unit_tangent(theta)
        return np.array((-t2, t1))


class Line(PlanarPath):
    """A straight segment from start to end (in the plane, or in space: the points' size)."""

    def __init__(self, start, end, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self.start = np.asarray(start, dtype=float)
        self.end = np.asarray(end, dtype=float)
        self._slope = (self.end - self.start) / (self.theta_max - self.theta_min)
        # (start, slope) as Python floats for scalar_terms; None for a line in space.
        self._planar = ((*self.start.tolist(), *self._slope.tolist())
                        if self._slope.size == 2 else None)
        self._start_slope = tuple(zip(self.start.tolist(), self._slope.tolist(), strict=True))

    def position(self, theta):
        th = np.asarray(theta, dtype=float)
        return self.start + self._slope * (th - self.theta_min)[..., None]

    def position_list(self, theta: float) -> list[float]:
        """position at one theta in Python floats, the same operations in the same order."""
        s = float(theta) - self.theta_min
        return [a + k * s for a, k in self._start_slope]

    def first(self, theta):
        th = np.asarray(theta, dtype=float)
        return np.broadcast_to(self._slope, th.shape + self._slope.shape).copy()

    def scalar_terms(self, theta: float) -> tuple[float, float, float, float, float, float] | None:
        if self._planar is None:
            return None  # a line in space
        x0, z0, s1, s2 = self._planar
        s = theta - self.theta_min
        return x0 + s1 * s, z0 + s2 * s, s1, s2, 0.0, 0.0

    def second(self, theta):
        th = np.asarray(theta, dtype=float)
        return np.zeros(th.shape + self._slope.shape)


class Spline(PlanarPath):
    """A C2 cubic spline through given points (Drake's PiecewisePolynomial), the knots spaced
    by chord length over [theta_min, theta_max]."""

    def __init__(self, points, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        pts = np.asarray(points, dtype=float)
        # Checked here, before Drake's PiecewisePolynomial sees them (a NaN aborts it).
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.all(np.isfinite(pts)):
            raise ConfigError("path.points: must be at least 3 finite [y1, y2] points")
        if not (math.isfinite(theta_min) and math.isfinite(theta_max) and theta_max > theta_min):
            raise ConfigError("path.theta_max: must be finite and exceed path.theta_min")
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if np.any(np.diff(chord) <= 0):
            raise ConfigError("path.points: consecutive points must differ")
        knots = theta_min + (theta_max - theta_min) * chord / chord[-1]
        self._pp = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(knots, pts.T, False)
        self._d1 = self._pp.derivative(1)
        self._d2 = self._pp.derivative(2)

    @staticmethod
    def _eval(pp, theta):
        th = np.asarray(theta, dtype=float)
        if th.ndim == 0:
            return pp.value(float(th)).ravel()
        return np.array([pp.value(float(t)).ravel() for t in th])

    def position(self, theta):
        return self._eval(self._pp, theta)

    def first(self, theta):
        return self._eval(self._d1, theta)

    def second(self, theta):
        return self._eval(self._d2, theta)


class Path3D(Path):
    """A curve p: [theta_min, theta_max] -> R^3 in the robot's base frame; its subclass gives
    the normal (the Frenet frame's, a surface's)."""

    dimension = 3


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# -- the surfaces the 3-D paths lie on (base frame), the environments of lwr7 contact --------
@dataclass(frozen=True)
class Ball:
    """A ball of ``radius`` [m] centred at ``center`` [m] (base frame)."""

    center: tuple[float, float, float]
    radius: float

    def __post_init__(self):
        if not self.radius > 0.0:
            raise ConfigError(f"ball.radius: must be > 0 m, got {self.radius}")

    def outward_normal(self, y: np.ndarray) -> np.ndarray:
        """Unit normal of the surface point nearest to y, pointing out of the ball."""
        d = np.asarray(y, dtype=float) - np.asarray(self.center)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def penetration(self, y: np.ndarray) -> float:
        """delta = radius - |y - center| [m] (> 0: inside the material)."""
        return float(self.radius - np.linalg.norm(np.asarray(y, dtype=float)
                                                  - np.asarray(self.center)))


@dataclass(frozen=True)
class Table:
    """The half-space below the plane through ``point`` [m] with upward unit ``normal``."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self):
        if abs(np.linalg.norm(self.normal) - 1.0) > 1e-12:
            raise ConfigError(f"table.normal: must be a unit vector, got {list(self.normal)}")

    def outward_normal(self, y: np.ndarray | None = None) -> np.ndarray:
        """The table's unit normal, out of the material (the same at every point)."""
        return np.asarray(self.normal, dtype=float)

    def penetration(self, y: np.ndarray) -> float:
        """delta = n^T (point - y) [m] (> 0: below the surface)."""
        return float(self.outward_normal() @ (np.asarray(self.point) - np.asarray(y)))


class Helix(Path3D):
    """p = (c_x + r cos theta, c_y + r sin theta, c_z + rise theta / (2 pi)), Frenet frame.

    center [m]: the axis point at theta = 0; radius r [m]; rise [m] per turn (2 pi of theta).
    """

    def __init__(self, center, radius: float, rise: float, theta_min=-2 * math.pi,
                 theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self.center = np.asarray(center, dtype=float)
        self.radius = float(radius)
        self.rise = float(rise)
        if not self.radius > 0.0:
            raise ConfigError(f"path.radius: must be > 0 m, got {radius}")
        self._rise_rad = self.rise / (2 * math.pi)  # h = dz/dtheta [m]
        self._speed = math.hypot(self.radius, self._rise_rad)  # |p'| [m]

    def position(self, theta):
        th = np.asarray(theta, dtype=float)
        r, c = self.radius, self.center
        return _vec(th, c[0] + r * np.cos(th), c[1] + r * np.sin(th),
                    c[2] + self.rise * th / (2 * math.pi))

    def first(self, theta):
        th = np.asarray(theta, dtype=float)
        r = self.radius
        return _vec(th, -r * np.sin(th), r * np.cos(th), self.rise / (2 * math.pi))

    def second(self, theta):
        th = np.asarray(theta, dtype=float)
        r = self.radius
        return _vec(th, -r * np.cos(th), -r * np.sin(th), 0.0)

    # -- the Frenet frame in closed form (h = rise / (2 pi), |p'| = sqrt(r^2 + h^2)) --------
    def tangent(self, theta):
        """t = p' / |p'| (the speed is constant)."""
        return self.first(theta) / self._speed

    def tangent_derivative(self, theta):
        """t' = p'' / |p'|."""
        return self.second(theta) / self._speed

    def normal(self, theta):
        """The principal normal t'/|t'| = (-cos theta, -sin theta, 0), towards the axis."""
        th = np.asarray(theta, dtype=float)
        return _vec(th, -np.cos(th), -np.sin(th), 0.0)

    def normal_derivative(self, theta):
        """n' = (sin theta, -cos theta, 0) = |p'| (-kappa t + tau b) (Frenet-Serret)."""
        th = np.asarray(theta, dtype=float)
        return _vec(th, np.sin(th), -np.cos(th), 0.0)

    def binormal(self, theta):
        """b = t x n = (h sin theta, -h cos theta, r) / |p'|."""
        th = np.asarray(theta, dtype=float)
        k = self._rise_rad / self._speed
        return _vec(th, k * np.sin(th), -k * np.cos(th), self.radius / self._speed)

    def binormal_derivative(self, theta):
        """b' = (h cos theta, h sin theta, 0) / |p'| = -tau |p'| n."""
        th = np.asarray(theta, dtype=float)
        k = self._rise_rad / self._speed
        return _vec(th, k * np.cos(th), k * np.sin(th), 0.0)

    def frenet(self, theta):
        """(p, p', n, n') from one cosine and sine of theta."""
        th = np.asarray(theta, dtype=float)
        c, sn = np.cos(th), np.sin(th)
        r, o, h = self.radius, self.center, self._rise_rad
        return (_vec(th, o[0] + r * c, o[1] + r * sn, o[2] + h * th),
                _vec(th, -r * sn, r * c, h), _vec(th, -c, -sn, 0.0), _vec(th, sn, -c, 0.0))


class LatitudeCircle(Path3D):
    """The circle on a ball at ``polar_angle_rad`` from its top (the +z pole):
    p = c + R (sin phi cos theta, sin phi sin theta, cos phi), counter-clockwise seen from
    above; surface frame n = (p - c) / R (the ball's outward normal), b = t x n."""

    def __init__(self, ball: Ball, polar_angle_rad: float, theta_min=-2 * math.pi,
                 theta_max=0.0):
        super().__init__(theta_min, theta_max)
        if not 0.0 < polar_angle_rad < math.pi:
            raise ConfigError(f"path.polar_angle: must be in (0, pi) rad, got {polar_angle_rad}")
        self.ball = ball
        self.phi = float(polar_angle_rad)

    def position(self, theta):
        th = np.asarray(theta, dtype=float)
        c, R, s = np.asarray(self.ball.center), self.ball.radius, math.sin(self.phi)
        return _vec(th, c[0] + R * s * np.cos(th), c[1] + R * s * np.sin(th),
                    c[2] + R * math.cos(self.phi))

    def first(self, theta):
        th = np.asarray(theta, dtype=float)
        rs = self.ball.radius * math.sin(self.phi)
        return _vec(th, -rs * np.sin(th), rs * np.cos(th), 0.0)

    def second(self, theta):
        th = np.asarray(theta, dtype=float)
        rs = self.ball.radius * math.sin(self.phi)
        return _vec(th, -rs * np.cos(th), -rs * np.sin(th), 0.0)

    def normal(self, theta):
        """n = (p - c) / R = (sin phi cos theta, sin phi sin theta, cos phi): the ball's
        outward normal."""
        th = np.asarray(theta, dtype=float)
        sp = math.sin(self.phi)
        return _vec(th, sp * np.cos(th), sp * np.sin(th), math.cos(self.phi))

    def normal_derivative(self, theta):
        """n' = p' / R = sin phi (-sin theta, cos theta, 0): on a sphere the normal turns with
        the point."""
        th = np.asarray(theta, dtype=float)
        sp = math.sin(self.phi)
        return _vec(th, -sp * np.sin(th), sp * np.cos(th), 0.0)

    def tangent(self, theta):
        """t = (-sin theta, cos theta, 0)."""
        th = np.asarray(theta, dtype=float)
        return _vec(th, -np.sin(th), np.cos(th), 0.0)

    def tangent_derivative(self, theta):
        """t' = (-cos theta, -sin theta, 0)."""
        th = np.asarray(theta, dtype=float)
        return _vec(th, -np.cos(th), -np.sin(th), 0.0)

    def binormal(self, theta):
        """b = t x n = (cos phi cos theta, cos phi sin theta, -sin phi): along the meridian,
        towards the south pole."""
        th = np.asarray(theta, dtype=float)
        cp = math.cos(self.phi)
        return _vec(th, cp * np.cos(th), cp * np.sin(th), -math.sin(self.phi))

    def binormal_derivative(self, theta):
        """b' = (-cos phi sin theta, cos phi cos theta, 0)."""
        th = np.asarray(theta, dtype=float)
        cp = math.cos(self.phi)
        return _vec(th, -cp * np.sin(th), cp * np.cos(th), 0.0)

    def frenet(self, theta):
        """(p, p', n, n') from one cosine and sine of theta."""
        th = np.asarray(theta, dtype=float)
        c, sn = np.cos(th), np.sin(th)
        o, R = np.asarray(self.ball.center), self.ball.radius
        sp, cp = math.sin(self.phi), math.cos(self.phi)
        rs = R * sp
        return (_vec(th, o[0] + rs * c, o[1] + rs * sn, o[2] + R * cp),
                _vec(th, -rs * sn, rs * c, 0.0), _vec(th, sp * c, sp * sn, cp),
                _vec(th, -sp * sn, sp * c, 0.0))


class TableLine(Path3D):
    """The segment from ``start`` to ``end`` [m] on a :class:`Table`, theta mapped linearly
    onto it (p, p', p'' of a :class:`Line` in space); n = m x t (in the table's plane),
    b = m (the table normal)."""

    def __init__(self, table: Table, start, end, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self._line = Line(start, end, theta_min, theta_max)
        self.start, self.end = self._line.start, self._line.end
        self.table = table
        for name, p in (("start", self.start), ("end", self.end)):
            if abs(table.penetration(p)) > 1e-9:
                raise ConfigError(f"path.{name}: must lie on the table, is "
                                  f"{-table.penetration(p):.4g} m off its surface")
        if np.linalg.norm(self.end - self.start) == 0.0:
            raise ConfigError("path: start and end must differ")
        m = self.table.outward_normal()
        self._t = _unit(self.end - self.start)
        self._n = np.cross(m, self._t)
        self._b = np.cross(self._t, self._n)

    constant_frame = True

    def position(self, theta):
        return self._line.position(theta)

    def position_list(self, theta: float) -> list[float]:
        return self._line.position_list(theta)

    def first(self, theta):
        return self._line.first(theta)

    def second(self, theta):
        return self._line.second(theta)

    # -- the frame is constant along a straight line -------------------------------------------
    def _const(self, theta, v: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        out = np.empty(th.shape + (3,))
        out[...] = v
        return out

    def tangent(self, theta):
        return self._const(theta, self._t)

    def normal(self, theta):
        """n = m x t, in the table's plane."""
        return self._const(theta, self._n)

    def binormal(self, theta):
        """b = t x n = m, the table normal."""
        return self._const(theta, self._b)

    def _zero(self, theta):
        """t' = n' = b' = 0."""
        return self._const(theta, 0.0)

    tangent_derivative = normal_derivative = binormal_derivative = _zero


def make_path(config: PathConfig, surface: Ball | Table | None = None) -> Path:
    """Build the path a scenario's ``path`` section names: a planar one (circle, sine, line,
    spline; refused if it crosses itself), or a 3-D one (helix; a latitude circle on the
    ball, a line on the table ``surface``)."""
    lo, hi = config.parameter_range()
    if config.kind == "helix":
        return Helix(config.center, config.radius, config.rise, lo, hi)
    if config.kind == "latitude_circle":
        return LatitudeCircle(surface, math.radians(config.polar_angle_deg), lo, hi)
    if config.kind == "line" and isinstance(surface, Table):
        return TableLine(surface, config.start, config.end, lo, hi)
    if config.kind == "circle":
        path: PlanarPath = Circle(config.center, config.radius, lo, hi)
    elif config.kind == "sine":
        path = Sine(config.start, config.end, config.amplitude, lo, hi)
    elif config.kind == "line":
        path = Line(config.start, config.end, lo, hi)
    elif config.kind == "spline":
        path = Spline(config.points, lo, hi)
    else:  # validated before
        raise ConfigError(f"path.kind: unknown {config.kind!r}")
    path.check_simple("path")
    return path


def make_surface(config: SurfaceConfig) -> Ball | Table | None:
    """The ball or table a scenario's ``surface`` section names; None: free space."""
    if config.kind == "ball":
        return Ball(center=tuple(config.center), radius=config.radius)
    if config.kind == "table":
        return Table(point=tuple(config.point), normal=tuple(config.normal))
    return None
