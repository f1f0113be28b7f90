"""Where each quantity sits in the OCP's vectors, for n joints and an m-dimensional tool point.

State x = (q (n), q' (n), theta, theta' [, gamma, gamma']) (4.40a), input
w = (u (n), v) (2.15), parameters p = (tau_ext (n), f, gamma_d [, delta_0]) (ocp/model.py).
Every index of the OCP and of the NMPC block is derived here from n, so that the planar
LWR IV (n = m = 2, the thesis) and the seven-joint arm (n = 7, m = 3) share one code path.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OcpLayout:
    """Index constants of x, w and p for ``n`` joints, an ``m``-dimensional tool point, with
    or without the admittance's virtual state, and ``n_param`` parameters."""

    n: int
    m: int
    admittance: bool
    n_param: int

    @staticmethod
    def make(n: int, m: int, admittance: bool, depth: bool = False) -> OcpLayout:
        """The layout; ``depth``: p carries delta_0 (predictive impedance (3.31))."""
        return OcpLayout(n, m, admittance, n + 2 + int(depth))

    # -- x -------------------------------------------------------------------------------
    @property
    def q(self) -> slice:
        """Joint positions q [rad]."""
        return slice(0, self.n)

    @property
    def v(self) -> slice:
        """Joint velocities q' [rad/s]."""
        return slice(self.n, 2 * self.n)

    @property
    def arm(self) -> slice:
        """(q, q'): the arm's state, the estimated_state port's layout."""
        return slice(0, 2 * self.n)

    @property
    def theta(self) -> int:
        """The path parameter theta (2.15)."""
        return 2 * self.n

    @property
    def theta_dot(self) -> int:
        return 2 * self.n + 1

    @property
    def gamma(self) -> int:
        """The admittance offset gamma [m] (4.38)."""
        return 2 * self.n + 2

    @property
    def gamma_dot(self) -> int:
        return 2 * self.n + 3

    @property
    def virtual(self) -> slice:
        """(theta, theta' [, gamma, gamma']): the controller's virtual states."""
        return slice(2 * self.n, self.nx)

    @property
    def n_virtual(self) -> int:
        return 4 if self.admittance else 2

    @property
    def nx(self) -> int:
        return 2 * self.n + self.n_virtual

    @property
    def n_timing(self) -> int:
        """Length of x_r = (q, q', theta, theta'), the part integrated by RK4."""
        return 2 * self.n + 2

    # -- w -------------------------------------------------------------------------------
    @property
    def u(self) -> slice:
        """The commanded joint torque u [N m] (5.2a)."""
        return slice(0, self.n)

    @property
    def timing_input(self) -> int:
        """v = theta'' (2.15)."""
        return self.n

    @property
    def nu(self) -> int:
        return self.n + 1

    # -- p -------------------------------------------------------------------------------
    @property
    def tau(self) -> slice:
        """tau_ext = J(q_0)^T f_tool [N m] (5.2a)."""
        return slice(0, self.n)

    @property
    def force(self) -> int:
        """f, the exerted force along d [N] (4.23)."""
        return self.n

    @property
    def gamma_reference(self) -> int:
        """gamma_d [m] (4.30)."""
        return self.n + 1

    @property
    def depth(self) -> int:
        """delta_0, the measured depth along d [m] (predictive impedance (3.31) only)."""
        return self.n + 2
