"""3-D paths p(theta) in the robot's base frame, each with an orthonormal frame (t, n, b).

The planar thesis frames the admittance along the tangent (4.5), the normal (4.6) or the
binormal (4.21) of the path; its conclusion asks for the same in 3-D. Each path
here says which frame it carries:

* :class:`Helix`: the Frenet frame (t = p'/|p'|, n the principal normal, b = t x n), with
  n' from the Frenet-Serret formulas (curvature and torsion).
* :class:`LatitudeCircle`: a surface (Darboux) frame on a :class:`~.surfaces.Ball`: n the
  ball's outward normal, b = t x n.
* :class:`TableLine`: a segment on a :class:`~.surfaces.Table` with the planar convention of
  (4.6, 4.21): n = m x t (the tangent turned +90 deg about the table normal m), b = m.

Every function of theta takes a scalar or an array (K,) and returns (3,) or (K, 3). The
nearest point (2.28), its forward variant and the sampling are the planar
:class:`mpfc_drake.paths.Path`'s (they do not depend on the dimension); ``frenet`` keeps its
contract (p, p', n, n'), so the admittance direction code can take these paths unchanged.
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np

from mpfc_drake.config import ConfigError
from mpfc_drake.lwr7.surfaces import Ball, Table
from mpfc_drake.paths import Line, Path

AXES = ("tangent", "normal", "binormal")


def _vec(theta, *components):
    """The per-component arrays of theta's shape (or scalars) as one (..., 3) array, written
    in place (no stack of broadcast copies: the paths' functions run at every sample)."""
    th = np.asarray(theta, dtype=float)
    out = np.empty(th.shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = components
    return out


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class Path3D(Path):
    """A smooth path p: [theta_min, theta_max] -> R^3 with an orthonormal frame (t, n, b),
    t x n = b. Subclasses give p, p', p'' and the normal n with its derivative."""

    @abstractmethod
    def normal(self, theta):
        """Unit normal n(theta), orthogonal to the tangent."""

    @abstractmethod
    def normal_derivative(self, theta):
        """dn/dtheta."""

    def binormal(self, theta):
        """b = t x n (4.21)."""
        return np.cross(self.tangent(theta), self.normal(theta))

    def binormal_derivative(self, theta):
        """db/dtheta = t' x n + t x n'."""
        return (np.cross(self.tangent_derivative(theta), self.normal(theta))
                + np.cross(self.tangent(theta), self.normal_derivative(theta)))

    def frame(self, theta):
        """R = [t n b] (..., 3, 3): the frame's axes as columns."""
        return np.stack([self.tangent(theta), self.normal(theta), self.binormal(theta)], axis=-1)

    def frame_derivative(self, theta):
        """dR/dtheta (..., 3, 3)."""
        return np.stack([self.tangent_derivative(theta), self.normal_derivative(theta),
                         self.binormal_derivative(theta)], axis=-1)

    def axis(self, name: str, theta):
        """(d, dd/dtheta) of one frame axis: ``tangent``, ``normal`` or ``binormal``, the
        unit direction of an admittance (4.23)."""
        if name not in AXES:
            raise ConfigError(f"direction: must be one of {', '.join(AXES)}, got {name!r}")
        if name == "tangent":
            return self.tangent(theta), self.tangent_derivative(theta)
        if name == "normal":
            return self.normal(theta), self.normal_derivative(theta)
        return self.binormal(theta), self.binormal_derivative(theta)

    def frenet(self, theta):
        """(p, p', n, n'): the planar Path's contract, in 3-D."""
        return (self.position(theta), self.first(theta), self.normal(theta),
                self.normal_derivative(theta))

    def offset(self, theta, gamma, axis: str = "normal"):
        """p~(theta, gamma) = p(theta) + d(theta) gamma (4.39), d a frame axis."""
        return self.position(theta) + self.axis(axis, theta)[0] * np.asarray(gamma)[..., None]

    def check_simple(self, key: str = "path", samples: int = 400) -> None:
        """Refuse a path that comes back to within 1 mm of itself (sampled), away from its
        neighbouring samples: a self-intersection in 3-D."""
        pts = self.sample(samples)
        step = float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
        gap = max(3, int(math.ceil(2e-3 / max(step, 1e-12))) + 2)
        index = np.arange(samples)
        apart = np.abs(index[:, None] - index[None, :])
        if np.linalg.norm(pts[0] - pts[-1]) < 1e-9:  # a closed path: its ends are neighbours
            apart = np.minimum(apart, samples - 1 - apart)
        far = apart > gap
        if np.any((d < 1e-3) & far):
            i, j = np.argwhere((d < 1e-3) & far)[0]
            raise ConfigError(f"{key}: the path crosses itself near "
                              f"{np.round(pts[i], 4).tolist()} (samples {i} and {j})")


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

    def third(self, theta):
        th = np.asarray(theta, dtype=float)
        r = self.radius
        return _vec(th, r * np.sin(th), -r * np.cos(th), 0.0)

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

    def general_frame(self, theta):
        """(t, n, b, n', b') by the general Frenet-Serret formulas from p', p'', p^(3) (what
        the closed forms above must equal): t = p'/|p'|, n = t'/|t'|, b = t x n,
        n' = |p'| (-kappa t + tau b), b' = -|p'| tau n, kappa = |p' x p''| / |p'|^3,
        tau = (p' x p'') . p^(3) / |p' x p''|^2."""
        d1, d2, d3 = self.first(theta), self.second(theta), self.third(theta)
        speed = np.linalg.norm(d1, axis=-1, keepdims=True)
        t = d1 / speed
        n = _unit((d2 - t * np.sum(t * d2, axis=-1, keepdims=True)) / speed)
        b = np.cross(t, n)
        cross = np.cross(d1, d2)
        c2 = np.sum(cross * cross, axis=-1, keepdims=True)
        kappa = np.sqrt(c2) / speed**3
        torsion = np.sum(cross * d3, axis=-1, keepdims=True) / c2
        return t, n, b, speed * (-kappa * t + torsion * b), -speed * torsion * n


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


class TableLine(Path3D, Line):
    """The segment from ``start`` to ``end`` [m] on a :class:`~.surfaces.Table`, theta mapped
    linearly onto it (p, p', p'' of the planar Line, in space); n = m x t (in the table's
    plane), b = m (the table normal)."""

    def __init__(self, table: Table, start, end, theta_min=-2 * math.pi, theta_max=0.0):
        Line.__init__(self, start, end, theta_min, theta_max)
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

    # -- the frame is constant along a straight line -------------------------------------------
    def _const(self, theta, v: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        out = np.empty(th.shape + (3,))
        out[...] = v
        return out

    def tangent(self, theta):
        return self._const(theta, self._t)

    def tangent_derivative(self, theta):
        return self._const(theta, 0.0)

    def normal(self, theta):
        """n = m x t, in the table's plane."""
        return self._const(theta, self._n)

    def normal_derivative(self, theta):
        return self._const(theta, 0.0)

    def binormal(self, theta):
        """b = t x n = m, the table normal."""
        return self._const(theta, self._b)

    def binormal_derivative(self, theta):
        return self._const(theta, 0.0)


# -- the three seven-joint scenarios' tasks (base frame, metres) ------------------------------
def task_helix() -> Helix:
    """lwr7_helix: p = (0.5 + 0.1 cos theta, 0.1 sin theta, 0.5 + 0.1 theta / (2 pi)),
    theta in [-2 pi, 0]."""
    return Helix(center=(0.5, 0.0, 0.5), radius=0.1, rise=0.1)


def task_ball() -> Ball:
    """lwr7_sphere_force's ball: radius 0.12 m centred at (0.55, 0, 0.30)."""
    return Ball(center=(0.55, 0.0, 0.30), radius=0.12)


def task_ball_circle() -> LatitudeCircle:
    """lwr7_sphere_force: the circle of latitude 60 deg from the ball's top."""
    return LatitudeCircle(task_ball(), math.radians(60.0))


def task_table() -> Table:
    """lwr7_table_binormal's table: the plane z = 0.25 m, normal +z."""
    return Table(point=(0.0, 0.0, 0.25))


def task_table_line() -> TableLine:
    """lwr7_table_binormal: (0.45, -0.15, 0.25) -> (0.45, 0.15, 0.25); the force along the
    binormal = the table normal."""
    return TableLine(task_table(), (0.45, -0.15, 0.25), (0.45, 0.15, 0.25))
