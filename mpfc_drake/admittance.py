"""Desired admittance dynamics as the OCP's virtual state (gamma, gamma') (Sec. 4.2.1), and
the force loop's delay (Sec. 5.1.3.2, Fig. 5.10).

The admittance offset gamma shifts the followed path along the force direction d(theta):
p~(theta, gamma) = p(theta) + d(theta) gamma, with d = n for the normal direction (4.39).
f is the force the tool exerts on the environment projected on d (4.23); inside the
horizon it is held at its last measured sample (Remark 5.1).

A delayed force measurement acts on the two loops it closes:

1. The admittance loop: the zero-stiffness admittance (4.34) on the environment f = k_e e
   (4.27) with f measured tau late, m e'' + b e' + k_e e(t - tau) = F_d ((4.35) delayed).
   The damping rule b = 6.5 sqrt(k_e m) (Table 5.2) puts its crossover near k_e / b =
   sqrt(k_e / m) / 6.5, which on a stiff wall outruns the delay's phase (66 rad/s against
   33 ms at 1.8e5 N/m: no margin left); delay_aware_damping gives the smallest b with a
   phase margin (mpfc_drake.force_loop_margin checks it on the sampled loop).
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

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from mpfc_drake.config import AdmittanceConfig, Scenario
from mpfc_drake.paths import Path


def damping_from_ratio(damping_ratio: float, stiffness_N_per_m: float, mass_kg: float) -> float:
    """b = 2 zeta sqrt(k m) [N s/m] (Sec. 5.1.2, Table C.2)."""
    return 2.0 * damping_ratio * math.sqrt(stiffness_N_per_m * mass_kg)


# -- the force loop's delay (the module docstring's 1. and 2.) ---------------------------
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


def nominal_reference(desired_N: float, k_hat_N_per_m: float, surface_m: float = 0.0) -> float:
    """gamma_d = s + F_d / k^_e [m] (4.30): the offset at which a surface at gamma = s with
    stiffness k^_e exerts F_d (s = 0: the surface on the path, as the thesis assumes)."""
    return surface_m + desired_N / k_hat_N_per_m


#: ForceDirection kinds: an axis of the path's frame (4.5, 4.6, 4.21), or a fixed axis.
DIRECTION_KINDS = ("normal", "tangential", "binormal", "axis")


class ForceDirection:
    """The unit direction d(theta) along which force is controlled and the path is shifted.

    One mechanism for the planar paths (paths.py's PlanarPath, m = 2) and the 3-D ones
    (Path3D, m = 3): ``normal`` n(theta) (4.6; on a Path3D its frame's normal, e.g. a
    ball's outward normal), ``tangential`` t(theta) (4.5), ``binormal`` b = t x n (4.21;
    3-D paths only: in the plane b is out of it), or ``axis``, the fixed unit vector
    ``axis`` (m,) (e.g. a table's normal). d and dd/dtheta have the path's dimension m.
    ``sign`` -1 turns the frame axis around: d must point into the material, so that the
    tool pressing exerts f = d^T f_e > 0 (4.23), and a surface frame's normal (a ball's,
    paths.py's LatitudeCircle; a table's, TableLine's binormal) points out of it.
    """

    def __init__(self, path: Path, kind: str = "normal", axis=(1.0, 0.0), sign: float = 1.0):
        if kind not in DIRECTION_KINDS:
            raise ValueError(f"admittance.direction: must be one of "
                             f"{', '.join(DIRECTION_KINDS)}, got {kind!r}")
        if kind == "binormal" and path.dimension < 3:
            raise ValueError("admittance.direction: binormal needs a 3-D path (its binormal "
                             "is out of the plane of a planar one)")
        if sign not in (1.0, -1.0):
            raise ValueError(f"admittance direction sign: must be +1 or -1, got {sign}")
        self.path = path
        self.kind = kind
        self.sign = float(sign)
        a = np.asarray(axis, dtype=float)
        self.axis = a / np.linalg.norm(a)
        if kind == "axis":
            m = len(np.atleast_1d(path.position(path.theta_min)))
            if self.axis.shape != (m,):
                raise ValueError(f"admittance.axis: needs {m} components (the path's "
                                 f"dimension), got {list(axis)}")
        # d as Python floats when it is the same at every theta (a fixed axis, a constant
        # frame's axis): at() hands out copies of it
        self._constant = (self(path.theta_min).tolist()
                          if kind == "axis" or getattr(path, "constant_frame", False) else None)

    def __call__(self, theta):
        d = self._axis(theta)
        return -d if self.sign < 0.0 else d

    def at(self, theta: float) -> list[float]:
        """d(theta) at one theta as Python floats (a block's per-sample terms)."""
        if self._constant is not None:
            return self._constant.copy()
        return self(theta).tolist()

    def _axis(self, theta):
        if self.kind == "normal":
            return self.path.normal(theta)  # (4.6)
        if self.kind == "tangential":
            return self.path.tangent(theta)  # (4.5)
        if self.kind == "binormal":
            return self.path.binormal(theta)  # (4.21)
        return np.broadcast_to(self.axis, np.shape(theta) + self.axis.shape).copy()

    def derivative(self, theta):
        """d d / d theta."""
        dd = self._axis_derivative(theta)
        return -dd if self.sign < 0.0 else dd

    def _axis_derivative(self, theta):
        if self.kind == "normal":
            return self.path.normal_derivative(theta)
        if self.kind == "tangential":
            return self.path.tangent_derivative(theta)
        if self.kind == "binormal":
            return self.path.binormal_derivative(theta)
        return np.zeros(np.shape(theta) + self.axis.shape)

    def path_terms(self, theta):
        """(p, dp/dtheta, d, dd/dtheta) at once, for the cost's residuals and Jacobians."""
        if self.kind == "normal":
            p, dp, d, dd = self.path.frenet(theta)
            return (p, dp, -d, -dd) if self.sign < 0.0 else (p, dp, d, dd)
        return (self.path.position(theta), self.path.first(theta), self(theta),
                self.derivative(theta))

    def updated_path(self, theta, gamma):
        """p~(theta, gamma) = p(theta) + d(theta) gamma (4.39)."""
        return self.path.position(theta) + self(theta) * np.asarray(gamma)[..., None]

    def exerted_force(self, theta, force_on_tool) -> float:
        """f = d(theta)^T f_e, f_e = -force_on_tool the force the tool exerts (4.23)."""
        return -float(self(theta) @ np.asarray(force_on_tool))


@dataclass(frozen=True)
class Admittance:
    """m gamma'' + b gamma' + k_d (gamma - gamma_d) = F_d - f.

    nominal: gamma_d = F_d / k^_e (4.26, 4.30); zero_stiffness: k_d = 0 (4.35, 4.37);
    adaptive: the nominal law whose gamma_d follows the online estimate of k_e and of the
    surface (a per-solve parameter of the OCP; ``gamma_reference_m`` is its initial value).
    """

    kind: str
    mass_kg: float
    damping_N_s_per_m: float
    stiffness_N_per_m: float
    desired_force_N: float
    gamma_reference_m: float

    @classmethod
    def nominal(cls, mass_kg: float, damping_N_s_per_m: float, stiffness_N_per_m: float,
                desired_force_N: float, assumed_stiffness_N_per_m: float) -> Admittance:
        """The nominal admittance (4.26): k_d > 0, gamma_d = F_d / k^_e (4.30)."""
        return cls("nominal", mass_kg, damping_N_s_per_m, stiffness_N_per_m, desired_force_N,
                   nominal_reference(desired_force_N, assumed_stiffness_N_per_m))

    @classmethod
    def zero_stiffness(cls, mass_kg: float, damping_N_s_per_m: float,
                       desired_force_N: float) -> Admittance:
        """The zero-stiffness admittance (4.35, 4.37): k_d = 0, no gamma_d needed."""
        return cls("zero_stiffness", mass_kg, damping_N_s_per_m, 0.0, desired_force_N, 0.0)

    def acceleration(self, gamma, gamma_dot, f):
        """gamma'' [m/s^2] (4.38)."""
        return (self.desired_force_N - f - self.damping_N_s_per_m * gamma_dot
                - self.stiffness_N_per_m * (gamma - self.gamma_reference_m)) / self.mass_kg

    @property
    def partials(self) -> tuple[float, float, float]:
        """(d gamma''/d gamma, d gamma''/d gamma', d gamma''/d f)."""
        m = self.mass_kg
        return -self.stiffness_N_per_m / m, -self.damping_N_s_per_m / m, -1.0 / m


def make_admittance(scenario: Scenario) -> Admittance | None:
    """The admittance a scenario asks for (None for admittance.kind = none)."""
    a: AdmittanceConfig = scenario.admittance
    if a.kind == "none":
        return None
    k_hat = scenario.assumed_stiffness
    b = a.damping if a.damping is not None else damping_from_ratio(a.damping_ratio, k_hat, a.mass)
    if a.kind == "zero_stiffness":
        if a.damping is None and a.delay_phase_margin is not None:
            tau = loop_delay_s(scenario.force_sensor.delay_steps, scenario.controller.period)
            b = max(b, delay_aware_damping(k_hat, a.mass, tau,  # (4.35), delayed
                                           math.radians(a.delay_phase_margin)))
        return Admittance.zero_stiffness(a.mass, b, a.desired_force)  # (4.37)
    nominal = Admittance.nominal(a.mass, b, a.stiffness, a.desired_force, k_hat)  # (4.30)
    return nominal if a.kind == "nominal" else dataclasses.replace(nominal, kind="adaptive")


# -- anti-windup while the contact is lost -------------------------------------
CONTACT_FORCE_FRACTION = 0.5
"""The measured force says "contact" when it is at least this fraction of F_d."""
CONTACT_RECORD_FRACTION = 0.9
"""The depth of a sample is recorded as the last contact when its raw force is at least this
fraction of F_d (near the desired contact: in steady state the force settles just below
F_d, and sensor noise reaches 0.9 F_d far more rarely than F_d / 2 when the contact is lost)."""
CONTACT_FILTER_S = 0.1
"""Time constant [s] of the first-order low-pass through which the contact is judged: longer
than the bounces of a delayed loop on a stiff wall (force 0..12 N at 3e5-8e5 N/m with 7-9
samples of delay, whose mean is F_d: judged at 0.03 s the troughs held the tool off, 15 %
force error), and at 2 N of sensor noise a 3 ms period leaves 0.25 N of noise. The limit
applies from the depth of the last raw contact sample, so the detection's lag adds no
wind-up to a lasting loss."""
CONTACT_RECORD_MEMORY_S = 0.5
"""The record is the deepest recent contact: a deeper record sinks to a shallower contact by
one margin in this time [s]. A force spike on a stiff wall retracts the tool off the surface
while its (spiked) samples still read as contact; the last contact's depth alone would then
hold the tool off the surface for good (measured: 3e5 N/m, 20 N spike, 0 N to the end)."""
CONTACT_MARGIN_FRACTION = 0.1
"""How far beyond the offset of the last contact gamma may go while no contact is measured,
as a fraction of the desired penetration F_d / k^_e (4.30)."""


@dataclass(frozen=True)
class ContactAntiWindup:
    """Anti-windup of the zero-stiffness admittance (4.37, 4.38) while the contact is lost.

    (4.35), the closed loop m e'' + b e' + k_e e = F_d that makes (4.37) converge, holds
    only during the interaction phase (Sec. 4.2.1.1, the two-phase scheme of [67]): with the
    surface gone (f = 0) the admittance integrates F_d at the speed F_d / b up to its bound
    (4.41f), and when the contact returns the excess retracts only with b / k_e (0.2-0.3 s
    on a 1e3 N/m wall). So, once a contact has been measured, while the measured force,
    low-passed over CONTACT_FILTER_S, is below CONTACT_FORCE_FRACTION F_d, gamma is held at
    most ``margin_m`` beyond the depth of the tool along d at the recent contacts
    (the margin lets a receding surface be found again), at rest, with the admittance input
    set to its equilibrium there so that the plan does not wind it either. The record takes
    a sample whose raw force reaches CONTACT_RECORD_FRACTION F_d while the low-passed one is
    above CONTACT_FORCE_FRACTION F_d: the raw force stops the record at the first sample
    without force, the low-pass keeps noise from moving it. The depth
    recorded is the tool's when the force was sensed (``depth`` is the one delay_steps
    samples old): a delayed force with the depth of now would record, in a bounce on a stiff
    wall, a depth off the surface and hold the tool there.
    """

    desired_force_N: float
    assumed_stiffness_N_per_m: float  # k^_e of the environment model f = k^_e (depth - s)
    margin_m: float
    filter_gain: float  # first-order low-pass, f_lp += filter_gain (f - f_lp) each period
    record_sink_m: float = 0.0  # per period, margin_m * period / CONTACT_RECORD_MEMORY_S

    @staticmethod
    def make(admittance: Admittance | None, assumed_stiffness_N_per_m: float | None,
             period_s: float) -> ContactAntiWindup | None:
        """The anti-windup of a zero-stiffness admittance pressing (F_d > 0) against a known
        k^_e, else None (the nominal law (4.33) has its own free-motion rest at
        gamma_d + F_d / k_d)."""
        if (admittance is None or admittance.kind != "zero_stiffness"
                or not assumed_stiffness_N_per_m or admittance.desired_force_N <= 0.0):
            return None
        fd = admittance.desired_force_N
        margin = CONTACT_MARGIN_FRACTION * fd / assumed_stiffness_N_per_m
        return ContactAntiWindup(fd, assumed_stiffness_N_per_m, margin,
                                 period_s / (CONTACT_FILTER_S + period_s),
                                 margin * period_s / CONTACT_RECORD_MEMORY_S)

    def update(self, f_lp: float, seen: bool, depth_contact: float, force_contact: float,
               f: float, depth: float):
        """One sample: (f_lp, seen, depth_contact, force_contact) updated from the exerted
        force f [N] (4.23) and the tool's depth along d when it was sensed [m]
        (force_contact: the force sensed at the recorded depth); the last item is the upper
        limit on gamma [m] while no contact is measured (None: no limit)."""
        if not (math.isfinite(f) and math.isfinite(depth)):  # nothing measured: no change
            return f_lp, seen, depth_contact, force_contact, None
        f_lp += self.filter_gain * (f - f_lp)
        threshold = CONTACT_FORCE_FRACTION * self.desired_force_N
        if f >= CONTACT_RECORD_FRACTION * self.desired_force_N and f_lp >= threshold:
            # the deepest recent contact, sinking (CONTACT_RECORD_MEMORY_S)
            if seen and depth < depth_contact - self.record_sink_m:
                return f_lp, True, depth_contact - self.record_sink_m, force_contact, None
            return f_lp, True, depth, f, None
        if seen and f_lp < threshold:
            return (f_lp, seen, depth_contact, force_contact,
                    depth_contact + self.margin_m)
        return f_lp, seen, depth_contact, force_contact, None

    def contact_equilibrium(self, depth_contact: float, force_contact: float) -> float:
        """The equilibrium of (4.38) at the recorded contact [m]: the environment model
        f = k^_e (depth - s) puts the surface at s = depth_contact - force_contact / k^_e and
        F_d at s + F_d / k^_e (4.30's gamma_d on the measured surface). Only a lower bound
        for gamma (reinitialized_gamma): the one sample's force carries the sensor's noise,
        noise / k^_e (0.9 mm at 1.6 N on 1.8e3 N/m), so as the limit while the contact is
        lost it would hold a noisy soft wall's tool short of the surface; the limit stays at
        the depth (docs/reliability.md)."""
        k_hat = self.assumed_stiffness_N_per_m
        return depth_contact + (self.desired_force_N - force_contact) / k_hat

    def reinitialized_gamma(self, gamma_measured: float, seen: bool, depth_contact: float,
                            force_contact: float) -> float:
        """gamma [m] after a failed solve (the fallback's re-initialization): the tool's
        depth along d, but never short of the recorded contact's equilibrium
        (contact_equilibrium). The fallback's braking can leave the tool off the surface
        (it holds the force measured at each sample, 0 once off); from the tool's depth
        alone the zero-stiffness admittance comes back only at gamma' = F_d / b of (4.38)
        with f = 0 (b = 6.5 sqrt(k^_e m): 0.84 mm/s at 6.5e5 N/m, 1 kg, F_d = 4.4 N, where
        braking had left the tool 2.1 mm off: 2.5 s). From the record the plan returns to
        the surface at once."""
        if not seen:
            return gamma_measured
        return max(gamma_measured, self.contact_equilibrium(depth_contact, force_contact))
