"""The thesis's closed-form steady states and loci that the tests compare the simulated and
optimized runs with (imported by test modules; pytest puts tests/ on sys.path)."""

import numpy as np


def nominal_steady_force(desired_N: float, k_env: float, k_assumed: float, k_d: float) -> float:
    """Steady force of the nominal admittance with the surface at gamma = 0 (4.29):
    f = F_d k_e (k^_e + k_d) / (k^_e (k_d + k_e)); exact when k^_e = k_e."""
    return desired_N * k_env * (k_assumed + k_d) / (k_assumed * (k_d + k_env))


def predictive_impedance_steady_force(desired_N: float, force_weight: float,
                                      path_weight: float, k_env: float,
                                      k_assumed: float) -> float:
    """The static optimum of w_1 delta^2 + w_f (F_d - f^)^2 at rest on the wall [N] (3.25)."""
    c = force_weight * k_assumed * k_env
    return desired_N * c / (path_weight + c)


def ellipse_residual(y, f_e, desired_force_N, y_d_m, k_mod):
    """Left side of (3.30) minus 1: zero on the ellipse through (0, f_d), (y_d, 0), (y_d, f_d)."""
    a2 = (desired_force_N**2 + k_mod**2 * y_d_m**2) / 4.0
    return ((np.asarray(f_e) - desired_force_N / 2) ** 2 / a2
            + (np.asarray(y) - y_d_m / 2) ** 2 / (a2 / k_mod**2) - 1.0)  # (3.30)
