"""Parametrized paths p(theta) in the arm's plane, their Frenet frame, the nearest point
(2.28) and the updated (offset) path p~(theta, gamma) (4.39).

Every function of theta accepts a scalar or an array of shape (K,) and returns arrays of
shape (2,) or (K, 2). Coordinates are metres in the path plane (see robot.py).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mpfc_drake.config import ConfigError, PathConfig

_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])  # R(pi/2) of (4.6)


class Path(ABC):
    """A smooth parametrized path p: [theta_min, theta_max] -> R^2."""

    def __init__(self, theta_min: float, theta_max: float):
        self.theta_min = float(theta_min)
        self.theta_max = float(theta_max)

    # -- geometry supplied by each path -------------------------------------------------
    @abstractmethod
    def position(self, theta): ...

    @abstractmethod
    def first(self, theta):
        """dp/dtheta."""

    @abstractmethod
    def second(self, theta):
        """d2p/dtheta2."""

    # -- Frenet frame ----------------------------------------------------------------------
    def tangent(self, theta):
        """Unit tangent (4.5)."""
        d = self.first(theta)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def normal(self, theta):
        """Unit normal: the tangent rotated by +90 degrees (4.6)."""
        return self.tangent(theta) @ _ROT90.T

    def binormal(self, theta):
        """Binormal t x n (4.21), a unit vector out of the path plane (3-D)."""
        t = np.atleast_2d(self.tangent(theta))
        n = t @ _ROT90.T
        z = np.zeros((t.shape[0], 1))
        b = np.cross(np.hstack([t, z]), np.hstack([n, z]))
        return b[0] if np.ndim(theta) == 0 else b

    def tangent_derivative(self, theta):
        """d t / d theta = (p'' - t (t . p'')) / |p'|."""
        d1, d2 = self.first(theta), self.second(theta)
        norm = np.linalg.norm(d1, axis=-1, keepdims=True)
        t = d1 / norm
        return (d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / norm

    def normal_derivative(self, theta):
        """d n / d theta = R(pi/2) d t / d theta."""
        return self.tangent_derivative(theta) @ _ROT90.T

    def frenet(self, theta):
        """(p, dp/dtheta, n, dn/dtheta) in one pass (4.5, 4.6): what the cost needs at the
        horizon's nodes, without evaluating p' three times."""
        d1, d2 = self.first(theta), self.second(theta)
        norm = np.linalg.norm(d1, axis=-1, keepdims=True)
        t = d1 / norm
        dt = (d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / norm
        return self.position(theta), d1, t @ _ROT90.T, dt @ _ROT90.T

    # -- updated path ----------------------------------------------------------------------
    def offset(self, theta, gamma):
        """p~(theta, gamma) = p(theta) + n(theta) gamma (4.39)."""
        return self.position(theta) + self.normal(theta) * np.asarray(gamma)[..., None]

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

    # -- checks ----------------------------------------------------------------------------
    def sample(self, count: int = 400) -> np.ndarray:
        return self.position(np.linspace(self.theta_min, self.theta_max, count))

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


def _sin_cos(theta):
    th = np.asarray(theta, dtype=float)
    return np.sin(th), np.cos(th)


def _pair(x, y) -> np.ndarray:
    """(..., 2) from two arrays of the same shape (the closed forms' array path)."""
    out = np.empty(np.shape(x) + (2,))
    out[..., 0], out[..., 1] = x, y
    return out


class Circle(Path):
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
        return self.center + r * _pair(*_sin_cos(theta))

    def first(self, theta):
        r = self.radius
        if isinstance(theta, float):
            return np.array((r * math.cos(theta), -r * math.sin(theta)))
        s, c = _sin_cos(theta)
        return r * _pair(c, -s)

    def second(self, theta):
        r = self.radius
        if isinstance(theta, float):
            return np.array((-r * math.sin(theta), -r * math.cos(theta)))
        s, c = _sin_cos(theta)
        return -r * _pair(s, c)

    # Closed forms of the Frenet frame: |p'| = r, so t = (cos, -sin) (4.5) and
    # n = R(pi/2) t = (sin, cos) (4.6), dt/dtheta = -n, dn/dtheta = t.
    def tangent(self, theta):
        """Unit tangent (4.5): (cos theta, -sin theta)."""
        if isinstance(theta, float):
            return np.array((math.cos(theta), -math.sin(theta)))
        s, c = _sin_cos(theta)
        return _pair(c, -s)

    def normal(self, theta):
        """Unit normal (4.6): (sin theta, cos theta), outward from the center."""
        if isinstance(theta, float):
            return np.array((math.sin(theta), math.cos(theta)))
        return _pair(*_sin_cos(theta))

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


class Sine(Path):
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


class Line(Path):
    """A straight segment from start to end (in the plane, or in space: the points' size)."""

    def __init__(self, start, end, theta_min=-2 * math.pi, theta_max=0.0):
        super().__init__(theta_min, theta_max)
        self.start = np.asarray(start, dtype=float)
        self.end = np.asarray(end, dtype=float)
        self._slope = (self.end - self.start) / (self.theta_max - self.theta_min)
        # (start, slope) as Python floats for scalar_terms; None for a line in space.
        self._planar = ((*self.start.tolist(), *self._slope.tolist())
                        if self._slope.size == 2 else None)

    def position(self, theta):
        th = np.asarray(theta, dtype=float)
        return self.start + self._slope * (th - self.theta_min)[..., None]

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


class Spline(Path):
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


def make_path(config: PathConfig) -> Path:
    """Build the path a scenario names, and refuse a self-intersecting one."""
    lo, hi = config.parameter_range()
    if config.kind == "circle":
        path: Path = Circle(config.center, config.radius, lo, hi)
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
