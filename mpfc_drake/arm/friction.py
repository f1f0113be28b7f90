"""The joint friction tau_F(q') of the arm model (5.1): viscous plus Coulomb, the Coulomb
part smoothed by tanh so that the model stays differentiable at rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class JointFriction:
    """Viscous plus Coulomb joint friction tau_F(v) of (5.1), Coulomb smoothed by tanh."""

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing_velocity: float = 0.01

    def torque(self, v: np.ndarray) -> np.ndarray:
        """tau_F(v) [N m] (opposes motion when subtracted)."""
        return self.viscous * v + self.coulomb * np.tanh(v / self.smoothing_velocity)

    def derivative(self, v: np.ndarray) -> np.ndarray:
        """d tau_F / d v, a diagonal (returned as its vector)."""
        s = self.smoothing_velocity
        return self.viscous + self.coulomb / s / np.cosh(v / s) ** 2

    def scaled(self, factor: float) -> JointFriction:
        return JointFriction(self.viscous * factor, self.coulomb * factor,
                             self.smoothing_velocity)

    @property
    def is_zero(self) -> bool:
        return not (np.any(self.viscous) or np.any(self.coulomb))
