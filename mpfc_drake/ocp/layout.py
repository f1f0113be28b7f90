"""Where each quantity sits in the OCP's vectors, for n joints and an m-dimensional tool point.

State x = (q (n), q' (n), theta, theta' [, gamma, gamma']) (4.40a), input
w = (u (n), v) (2.15), parameters p = (tau_ext (n), f, gamma_d [, delta_0]) (ocp/model.py).
Every index of the OCP and of the NMPC block is derived here from n, so that the planar
LWR IV (n = m = 2, the thesis) and the seven-joint arm (n = 7, m = 3) share one code path.
The indices are plain attributes, computed once (the NMPC block reads them every sample).
"""

from __future__ import annotations


class OcpLayout:
    """Index constants of x, w and p for ``n`` joints, an ``m``-dimensional tool point, with
    or without the admittance's virtual state (``admittance``), and ``n_param`` parameters
    (n + 2, or n + 3 with delta_0).

    x: ``q`` [rad], ``v`` = q' [rad/s], ``arm`` = (q, q') (the estimated_state port),
    ``theta``, ``theta_dot`` (2.15), ``gamma`` [m], ``gamma_dot`` [m/s] (4.38),
    ``virtual`` = (theta, theta' [, gamma, gamma']) of length ``n_virtual``, ``n_timing`` =
    len(q, q', theta, theta') (the part RK4 integrates), ``nx``;
    w: ``u`` [N m] (5.2a), ``timing_input`` v = theta'', ``nu``;
    p: ``tau`` = tau_ext [N m] (5.2a), ``force`` f [N] (4.23), ``gamma_reference``
    gamma_d [m] (4.30), ``depth`` delta_0 [m] (predictive impedance (3.31) only).
    """

    def __init__(self, n: int, m: int, admittance: bool, n_param: int):
        self.n, self.m, self.admittance, self.n_param = int(n), int(m), bool(admittance), n_param
        self.q, self.v, self.arm = slice(0, n), slice(n, 2 * n), slice(0, 2 * n)
        self.theta, self.theta_dot = 2 * n, 2 * n + 1
        self.gamma, self.gamma_dot = 2 * n + 2, 2 * n + 3
        self.n_virtual = 4 if admittance else 2
        self.nx = 2 * n + self.n_virtual
        self.virtual = slice(2 * n, self.nx)
        self.n_timing = 2 * n + 2
        self.u, self.timing_input, self.nu = slice(0, n), n, n + 1
        self.tau, self.force, self.gamma_reference, self.depth = slice(0, n), n, n + 1, n + 2

    @staticmethod
    def make(n: int, m: int, admittance: bool, depth: bool = False) -> OcpLayout:
        """The layout; ``depth``: p carries delta_0 (predictive impedance (3.31))."""
        return OcpLayout(n, m, admittance, n + 2 + int(depth))

    def __repr__(self) -> str:
        return (f"OcpLayout(n={self.n}, m={self.m}, admittance={self.admittance}, "
                f"n_param={self.n_param})")
