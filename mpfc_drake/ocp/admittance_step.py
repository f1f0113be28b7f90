"""The one discrete admittance step: (4.38) over one period, exactly, with anti-windup.

Used by the OCP's model (the virtual state (gamma, gamma') of (4.40a), (4.41d)) and by the
feedback-linearization baseline (its desired admittance (4.19)): one discretization of
m gamma'' + b gamma' + k_d (gamma - gamma_d) = F_d - f with f held over the period.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from mpfc_drake.admittance import Admittance


class AdmittanceStep:
    """(gamma, gamma')_{k+1} = Ad (gamma, gamma')_k + bd a, a = (F_d - f + k_d gamma_d) / m,
    the exact zero-order-hold solution of (4.38) over ``period_s`` (no RK4 stability limit:
    b/m reaches 4.6e3 1/s in the stiffness sweep); gamma kept in ``gamma_bounds`` [m] (4.41f)."""

    def __init__(self, admittance: Admittance, period_s: float,
                 gamma_bounds: tuple[float, float]):
        self.admittance = admittance
        self.gamma_bounds = (float(gamma_bounds[0]), float(gamma_bounds[1]))
        d_g, d_gd, d_f = admittance.partials
        M = np.zeros((3, 3))
        M[0, 1] = 1.0
        M[1, 0], M[1, 1], M[1, 2] = d_g, d_gd, 1.0
        E = expm(M * period_s)
        #: d next / d (gamma, gamma') while not saturated.
        self.Ad = E[:2, :2]
        self.bd = E[:2, 2]
        #: d next / d f and d next / d gamma_d while not saturated.
        self.d_force = self.bd * d_f
        self.d_reference = self.bd * (admittance.stiffness_N_per_m / admittance.mass_kg)

    def input(self, f_exerted_N: float, gamma_reference_m: float) -> float:
        """a = (F_d - f + k_d gamma_d) / m [m/s^2] (4.26) / (4.37), held over the period."""
        a = self.admittance
        return (a.desired_force_N - f_exerted_N
                + a.stiffness_N_per_m * gamma_reference_m) / a.mass_kg

    def __call__(self, g: np.ndarray, f_exerted_N: float, gamma_reference_m: float):
        """One period from (gamma, gamma') for one node (2,) or many (K, 2); a step that would
        leave the bounds of gamma ends on the bound at rest (gamma' = 0), and its derivatives
        are zero there. Returns (next, saturated)."""
        nxt = g @ self.Ad.T + self.bd * self.input(f_exerted_N, gamma_reference_m)
        lo, hi = self.gamma_bounds
        saturated = (nxt[..., 0] < lo) | (nxt[..., 0] > hi)
        if np.any(saturated):
            nxt[..., 0] = np.clip(nxt[..., 0], lo, hi)
            nxt[..., 1] = np.where(saturated, 0.0, nxt[..., 1])
        return nxt, saturated
