"""The delayed force loop as a sampled Drake diagram, and its stability margin from Drake's
Linearize: the check of the continuous ``delay_phase_margin`` rule (mpfc_drake.admittance).

The loop of the zero-stiffness admittance (4.35, 4.37) on a spring wall f = k_e e (4.27),
sampled at the controller period delta, the tool following the admittance's offset e:

    F_d -(+)-> admittance m e'' + b e' = F_d - f_meas, held over a period (ZOH) --e-->
         ^ -                                                                        |
         +-- f_meas_k = f_{k-d} <-- delay d samples (the sensor) <-- k_e e ---------+

The sensor's sample at t_k reaches the controller at t_k (an unrestricted update before
its discrete update), d samples late; the controller holds the admittance's force input
over [t_k, t_k+1) (its RK4 prediction of the linear admittance: a zero-order hold).
:func:`open_loop` is that loop cut at the force, :func:`closed_loop` the loop itself, each a
Diagram of Drake's discrete blocks (LinearSystem, Gain, Adder) of one period,
so Drake's Linearize takes them (one discrete state group: the delay line lives in the
admittance's LinearSystem, since Drake's Linearize takes no more): the closed loop's
spectral radius says whether it is stable, the open loop's frequency response on the unit
circle gives the phase margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    FirstOrderTaylorApproximation,
    Gain,
    Linearize,
    LinearSystem,
)
from scipy.linalg import expm

from mpfc_drake.admittance import (
    contact_loop_phase_margin,
    damping_from_ratio,
    delay_aware_damping,
    loop_delay_s,
)
from mpfc_drake.linearization import check_linearizable

#: Frequencies of the open loop's response searched for the crossover (log-spaced up to
#: Nyquist, pi / delta).
FREQUENCY_SAMPLES = 8000


def admittance_zoh(mass_kg: float, damping_N_s_per_m: float, period_s: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d): the admittance m e'' + b e' = u (4.35) on (e, e') [m, m/s] with u [N]
    held over each period (ZOH)."""
    m, b = mass_kg, damping_N_s_per_m
    aug = np.zeros((3, 3))
    aug[:2, :2] = [[0.0, 1.0], [0.0, -b / m]]  # (4.35)
    aug[1, 2] = 1.0 / m
    phi = expm(aug * period_s)  # [[A_d, B_d], [0, 1]]
    return phi[:2, :2], phi[:2, 2:]


def sensed_admittance(stiffness_N_per_m: float, mass_kg: float, damping_N_s_per_m: float,
                      delay_steps: int, period_s: float) -> LinearSystem:
    """The admittance (ZOH), the wall f = k_e e (4.27) and the sensor's delay line as one
    discrete LinearSystem (Drake's Linearize takes one discrete state group): state (e, e',
    f_{k-1}, ..., f_{k-d}), input u [N], output f_meas_k = f_{k-d} [N]."""
    d, k = int(delay_steps), stiffness_N_per_m
    ad, bd = admittance_zoh(mass_kg, damping_N_s_per_m, period_s)
    n = 2 + d
    a, b, c = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    a[:2, :2], b[:2] = ad, bd
    if d:
        a[2, 0] = k  # the sample taken at t_k: k_e e_k (4.27)
        for i in range(3, n):
            a[i, i - 1] = 1.0  # one period older
        c[0, n - 1] = 1.0
    else:
        c[0, 0] = k
    return LinearSystem(a, b, c, np.zeros((1, 1)), period_s)


def open_loop(stiffness_N_per_m: float, mass_kg: float, damping_N_s_per_m: float,
              delay_steps: int, period_s: float) -> Diagram:
    """The loop cut at the admittance's force input: input ``u`` [N], output ``f_meas``."""
    builder = DiagramBuilder()
    loop = builder.AddNamedSystem("sensed_admittance", sensed_admittance(
        stiffness_N_per_m, mass_kg, damping_N_s_per_m, delay_steps, period_s))
    builder.ExportInput(loop.get_input_port(), "u")
    builder.ExportOutput(loop.get_output_port(), "f_meas")
    return builder.Build()


def closed_loop(stiffness_N_per_m: float, mass_kg: float, damping_N_s_per_m: float,
                delay_steps: int, period_s: float, desired_force_N: float = 10.0) -> Diagram:
    """The loop closed: u = F_d - f_meas (4.37); output ``f_meas`` [N]."""
    builder = DiagramBuilder()
    loop = builder.AddNamedSystem("sensed_admittance", sensed_admittance(
        stiffness_N_per_m, mass_kg, damping_N_s_per_m, delay_steps, period_s))
    neg = builder.AddNamedSystem("minus", Gain(-1.0, 1))
    builder.Connect(loop.get_output_port(), neg.get_input_port())
    fd = builder.AddNamedSystem("desired_force", ConstantVectorSource([desired_force_N]))
    err = builder.AddNamedSystem("force_error", Adder(2, 1))  # F_d - f_meas
    builder.Connect(fd.get_output_port(), err.get_input_port(0))
    builder.Connect(neg.get_output_port(), err.get_input_port(1))
    builder.Connect(err.get_output_port(), loop.get_input_port())
    builder.ExportOutput(loop.get_output_port(), "f_meas")
    return builder.Build()


@dataclass
class LoopMargin:
    """The sampled loop's stability figures."""

    spectral_radius: float
    """Largest |eigenvalue| of the closed loop's linearization [1]: < 1 stable."""
    phase_margin_deg: float
    """180 deg + the open loop's phase at its crossover |L| = 1 (the smallest over the
    crossovers; 180 without one) [deg]."""
    crossover_rad_per_s: float
    """The crossover frequency of that margin [rad/s] (nan without one)."""


def loop_margin(stiffness_N_per_m: float, mass_kg: float, damping_N_s_per_m: float,
                delay_steps: int, period_s: float) -> LoopMargin:
    """Linearize the closed and the open loop (Drake's Linearize on the discrete diagrams)
    and read the spectral radius and the phase margin."""
    args = (stiffness_N_per_m, mass_kg, damping_N_s_per_m, delay_steps, period_s)
    cl = closed_loop(*args)
    ctx_cl = cl.CreateDefaultContext()
    check_linearizable(cl, ctx_cl)
    # affine: its A is the same at every state (the equilibrium e = F_d / k_e included)
    lin_cl = FirstOrderTaylorApproximation(cl, ctx_cl)
    rho = float(np.max(np.abs(np.linalg.eigvals(lin_cl.A()))))
    ol = open_loop(*args)
    ctx = ol.CreateDefaultContext()
    ol.get_input_port().FixValue(ctx, [0.0])
    check_linearizable(ol, ctx)
    lin = Linearize(ol, ctx)
    a, b, c, d = lin.A(), lin.B(), lin.C(), lin.D()
    w = np.geomspace(1e-3, math.pi / period_s * (1 - 1e-9), FREQUENCY_SAMPLES)
    z = np.exp(1j * w * period_s)
    eye = np.eye(a.shape[0])
    resp = (c @ np.linalg.solve(z[:, None, None] * eye - a, b))[:, 0, 0] + d[0, 0]
    mag = np.abs(resp)
    phase = np.unwrap(np.angle(resp))
    cross = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0) | (mag[:-1] < 1.0)
                           & (mag[1:] >= 1.0))
    if not cross.size:
        return LoopMargin(rho, 180.0, math.nan)
    margins = []
    for i in cross:  # interpolate in log |L|
        s = math.log(mag[i]) / (math.log(mag[i]) - math.log(mag[i + 1]))
        ph = phase[i] + s * (phase[i + 1] - phase[i])
        wc = w[i] * (w[i + 1] / w[i]) ** s
        margins.append((180.0 + math.degrees(ph), wc))  # the phase unwrapped from -90 deg
    pm, wc = min(margins)
    return LoopMargin(rho, pm, wc)


def rule_damping(stiffness_N_per_m: float, mass_kg: float, delay_steps: int,
                 period_s: float, phase_margin_deg: float = 45.0,
                 damping_ratio: float = 3.25) -> float:
    """b [N s/m] of make_admittance's rule: the damping ratio's b = 2 zeta sqrt(k m) or the
    continuous delay_aware_damping's, whichever is larger."""
    b = damping_from_ratio(damping_ratio, stiffness_N_per_m, mass_kg)
    tau = loop_delay_s(delay_steps, period_s)
    return max(b, delay_aware_damping(stiffness_N_per_m, mass_kg, tau,
                                      math.radians(phase_margin_deg)))


def sampled_delay_aware_damping(stiffness_N_per_m: float, mass_kg: float, delay_steps: int,
                                period_s: float, phase_margin_deg: float = 45.0) -> float:
    """The smallest b [N s/m] whose sampled loop (loop_margin) keeps ``phase_margin_deg``:
    bisection on log b (the margin grows with b: a lower crossover)."""
    def ok(b: float) -> bool:
        m = loop_margin(stiffness_N_per_m, mass_kg, b, delay_steps, period_s)
        return m.spectral_radius < 1.0 and m.phase_margin_deg >= phase_margin_deg
    lo, hi = 1e-3, 1e9
    if not ok(hi):
        return math.inf
    for _ in range(30):  # b to 1e-6 relative
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def rule_table(delays=range(11), stiffnesses=(1e3, 1e4, 1e5, 1e6, 1e7), mass_kg: float = 1.0,
               period_s: float = 0.003, phase_margin_deg: float = 45.0) -> list[dict]:
    """For each (delay_steps, k_e): the rule's b, the rule's continuous phase margin, the
    sampled loop's phase margin and spectral radius with that b, the b the sampled loop
    needs for the same margin, and the sampled margin of the rule with the delay
    (d + 1/2) periods (``half_period_margin_deg``)."""
    rows = []
    for d in delays:
        for k in stiffnesses:
            b = rule_damping(k, mass_kg, d, period_s, phase_margin_deg)
            cont = math.degrees(contact_loop_phase_margin(b, k, mass_kg,
                                                          loop_delay_s(d, period_s)))
            m = loop_margin(k, mass_kg, b, d, period_s)
            rows.append({"delay_steps": d, "stiffness_N_per_m": k, "rule_damping": b,
                         "rule_margin_deg": cont, "sampled_margin_deg": m.phase_margin_deg,
                         "spectral_radius": m.spectral_radius,
                         "sampled_damping": sampled_delay_aware_damping(
                             k, mass_kg, d, period_s, phase_margin_deg),
                         "half_period_margin_deg": loop_margin(k, mass_kg, max(
                             damping_from_ratio(3.25, k, mass_kg), delay_aware_damping(
                                 k, mass_kg, (d + 0.5) * period_s,
                                 math.radians(phase_margin_deg))),
                             d, period_s).phase_margin_deg})
    return rows
