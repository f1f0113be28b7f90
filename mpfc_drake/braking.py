"""The damping brake of every safety behaviour (the NMPC's fallback; the station's
brake-and-hold, deploy/velocity_guard.py, adds the hold of the arm's bias and contact torques
to it): a sampled brake that can only slow the arm.

A damping u = -D q' held over a period delta reverses and grows q' on a joint whose inertia is
below D delta / 2 (the seven-joint arm's wrist, M_77 = 7e-5 kg m^2, at delta = 3 ms). The
brake instead takes a share of the momentum off in one period: u = -s r M(q) q' / delta, so
that M(q) Delta q' ~ u delta removes s r of q' (5.1, g(q) compensated by the FRI): q' never
reverses and the power q'^T u = -s r q'^T M q' / delta is never positive.
"""

from __future__ import annotations

import numpy as np

#: The share r of the joint velocity the brake takes off in one period [-].
BRAKE_RATE = 0.5


def brake_torque(mass_matrix: np.ndarray, v: np.ndarray, period_s: float,
                 u_bound: np.ndarray, rate: float = BRAKE_RATE) -> np.ndarray:
    """u = -s r M(q) q' / delta [N m], s in (0, 1] the largest that keeps |u_i| <= u_bound_i
    (the direction kept: the arm still slows along its whole velocity)."""
    u = -rate * (np.asarray(mass_matrix, dtype=float) @ np.asarray(v, dtype=float)) / period_s
    peak = float(np.max(np.abs(u) / u_bound))
    return u / peak if peak > 1.0 else u
