"""The rigid geometry of the seven-joint environments in the base frame: a ball and a table.

One description serves the paths drawn on them (lwr7/paths.py: the circle of latitude, the
table line and their surface frames) and the compliant contact (lwr7/environment.py: the
penetration depth and the outward normal along which the spring pushes, Ch. 3.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpfc_drake.config import ConfigError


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
