"""The force loop's delay (Sec. 5.1.3.2, Fig. 5.10): what a delayed force measurement does to
the two loops it closes, and the settings that keep them stable.

1. The admittance loop: the zero-stiffness admittance (4.34) on the environment f = k_e e
   (4.27) with f measured tau late, m e'' + b e' + k_e e(t - tau) = F_d ((4.35) delayed).
   The damping rule b = 6.5 sqrt(k_e m) (Table 5.2) puts its crossover near k_e / b =
   sqrt(k_e / m) / 6.5, which on a stiff wall outruns the delay's phase (66 rad/s against
   33 ms at 1.8e5 N/m: no margin left); delay_aware_damping gives the smallest b with a
   phase margin.
2. The contact-torque feedforward: the OCP's arm model holds the measured force as the
   torque tau_ext = J(q_0)^T f (5.2a, Remark 5.1), so the plan pushes back on the force it
   was told of. A delayed force turns that feedforward into a delayed feedback of the
   wall's force on the arm, which on a stiff wall keeps the tool bouncing off it (8.5e5
   N/m, 5 samples of delay: 0 N in up to three quarters of the samples for 1.8 s
   whatever the admittance's damping, none without the delay); the held torque is
   low-passed over a fraction of the delay (contact_torque_filter_gain,
   controller.contact_torque_lowpass). On stiff delayed walls the bounce is gone from a
   quarter of the delay on, and a spike in the measured force (which the feedforward turns
   into a push of the arm) is followed for longer the longer the filter (the recovery times
   are in benchmarks/RESULTS.md, the reliability campaign).
"""

from __future__ import annotations

import math


def loop_delay_s(delay_steps: int, period_s: float) -> float:
    """The force loop's delay tau [s]: the sensor's delay_steps periods plus one, the sampled
    loop's own (the force sampled and held at t_k (Remark 5.1) moves the arm through u_k
    held over [t_k, t_k+1): half a period each)."""
    return (delay_steps + 1) * period_s


def contact_loop_phase_margin(damping_N_s_per_m: float, stiffness_N_per_m: float,
                              mass_kg: float, delay_s: float) -> float:
    """Phase margin [rad] of the admittance loop m e'' + b e' + k_e e(t - tau) = F_d, open
    loop L(s) = k_e e^{-s tau} / (s (m s + b)): pi/2 - atan(m w_c / b) - w_c tau at the
    crossover w_c sqrt(m^2 w_c^2 + b^2) = k_e."""
    m, b, k = mass_kg, damping_N_s_per_m, stiffness_N_per_m
    w = math.sqrt((math.sqrt(b ** 4 + 4.0 * m * m * k * k) - b * b) / (2.0 * m * m))
    return math.pi / 2.0 - math.atan2(m * w, b) - w * delay_s


def delay_aware_damping(stiffness_N_per_m: float, mass_kg: float, delay_s: float,
                        phase_margin_rad: float) -> float:
    """The smallest damping b [N s/m] whose admittance loop (contact_loop_phase_margin) keeps
    ``phase_margin_rad`` against the delay ``delay_s``. Along the crossover w < sqrt(k_e / m),
    b(w) = sqrt(k_e^2 / w^2 - m^2 w^2) and the margin both fall as w rises: bisection on w."""
    k, m = stiffness_N_per_m, mass_kg
    lo, hi = 0.0, math.sqrt(k / m)
    for _ in range(100):
        w = 0.5 * (lo + hi)
        b = math.sqrt(k * k / (w * w) - m * m * w * w)
        if math.pi / 2.0 - math.atan2(m * w, b) - w * delay_s > phase_margin_rad:
            lo = w
        else:
            hi = w
    return math.sqrt(k * k / (lo * lo) - m * m * lo * lo) if lo > 0.0 else math.inf


def contact_torque_filter_gain(delay_steps: int, period_s: float,
                               delays_per_time_constant: float) -> float:
    """Gain a of the first-order low-pass tau_lp += a (tau_ext - tau_lp), once a period, of
    the held contact torque, whose time constant T_f is ``delays_per_time_constant`` times
    the sensor's delay: the feedforward keeps the slow force it is right about and damps the
    fast part (the tool's own contact mode on a stiff wall) it would feed back late.
    1 (no filter) without a delay."""
    time_constant_s = delays_per_time_constant * delay_steps * period_s
    return 1.0 if time_constant_s <= 0.0 else 1.0 - math.exp(-period_s / time_constant_s)
