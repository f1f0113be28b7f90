"""Desired admittance dynamics as the OCP's virtual state (gamma, gamma') (Sec. 4.2.1).

The admittance offset gamma shifts the followed path along the force direction d(theta):
p~(theta, gamma) = p(theta) + d(theta) gamma, with d = n for the normal direction (4.39).
f is the force the tool exerts on the environment projected on d (4.23); inside the
horizon it is held at its last measured sample (Remark 5.1).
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


def duality_stiffness(c: float, environment_stiffness_N_per_m: float) -> float:
    """Duality principle k_d = c / k_e [N/m] (3.29): a stiff environment, a soft admittance."""
    return c / environment_stiffness_N_per_m


def nominal_reference(desired_N: float, k_hat_N_per_m: float, surface_m: float = 0.0) -> float:
    """gamma_d = s + F_d / k^_e [m] (4.30): the offset at which a surface at gamma = s with
    stiffness k^_e exerts F_d (s = 0: the surface on the path, as the thesis assumes)."""
    return surface_m + desired_N / k_hat_N_per_m


def nominal_steady_force(desired_N: float, k_env: float, k_assumed: float, k_d: float) -> float:
    """Steady force of the nominal admittance with the surface at gamma = 0 (4.29):
    f = F_d k_e (k^_e + k_d) / (k^_e (k_d + k_e)); exact when k^_e = k_e."""
    return desired_N * k_env * (k_assumed + k_d) / (k_assumed * (k_d + k_env))


class ForceDirection:
    """The direction d(theta) along which force is controlled and the path is shifted."""

    def __init__(self, path: Path, kind: str = "normal", axis=(1.0, 0.0)):
        self.path = path
        self.kind = kind
        a = np.asarray(axis, dtype=float)
        self.axis = a / np.linalg.norm(a)

    def __call__(self, theta):
        if self.kind == "normal":
            return self.path.normal(theta)  # (4.6)
        if self.kind == "tangential":
            return self.path.tangent(theta)  # (4.5)
        return np.broadcast_to(self.axis, np.shape(theta) + (2,)).copy()

    def derivative(self, theta):
        """d d / d theta."""
        if self.kind == "normal":
            return self.path.normal_derivative(theta)
        if self.kind == "tangential":
            return self.path.tangent_derivative(theta)
        return np.zeros(np.shape(theta) + (2,))

    def path_terms(self, theta):
        """(p, dp/dtheta, d, dd/dtheta) at once, for the cost's residuals and Jacobians."""
        if self.kind == "normal":
            return self.path.frenet(theta)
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
        return Admittance.zero_stiffness(a.mass, b, a.desired_force)  # (4.37)
    nominal = Admittance.nominal(a.mass, b, a.stiffness, a.desired_force, k_hat)  # (4.30)
    return nominal if a.kind == "nominal" else dataclasses.replace(nominal, kind="adaptive")
