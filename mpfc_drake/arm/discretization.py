"""One shooting interval of the arm, x = (q, q'), u = tau: RK4 over (5.2a) with its
sensitivities dx_next/dx, dx_next/du propagated stage by stage, and the tool point y = h(q)
(5.2b) at its end, as one CasADi function (ocp/horizon.py maps and compiles it)."""

from __future__ import annotations

import casadi as ca

from mpfc_drake.arm.dynamics import ArmDynamics


def rk4_interval(dynamics: ArmDynamics, period_s: float, substeps: int = 1,
                 method: str = "analytic") -> ca.Function:
    """One shooting interval of the arm: x = (q, q') (2n), u = tau (n) ->
    (x_next, dx_next/dx, dx_next/du, y(q_next), dy/dq(q_next)), RK4 with ``substeps`` steps
    of period_s / substeps [s] (the integrator of ocp/horizon.py).

    The sensitivities are propagated stage by stage (dk_i/dx = f_x(x_i) dx_i/dx) through
    calls of one SX function (ArmDynamics.acceleration_derivatives): the same numbers as
    differentiating the whole inlined RK4 expression (to rounding), with fewer operations and
    a C file that compiles in seconds (the inlined expression took 8 minutes, 0.95 ms a call).
    """
    n = dynamics.n
    qs, vs, us = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("u", n)
    xs = ca.vertcat(qs, vs)
    f = ca.Function(f"arm{n}_acc", [xs, us],
                    list(dynamics.acceleration_derivatives(qs, vs, us, method)))
    ys = dynamics.tool_position(qs)
    out = ca.Function(f"arm{n}_output", [qs], [ys, ca.jacobian(ys, qs)])

    x, u = ca.MX.sym("x", 2 * n), ca.MX.sym("u", n)
    eye = ca.MX.eye(2 * n)
    h = period_s / substeps
    xn, A, B = x, eye, ca.MX(2 * n, n)
    for _ in range(substeps):
        ks, kxs, kus = [], [], []
        for c in (0.0, 0.5, 0.5, 1.0):  # the RK4 stages: x_i = x + c h k_{i-1}
            xi = xn if not ks else xn + c * h * ks[-1]
            xi_x = A if not ks else A + c * h * kxs[-1]
            xi_u = B if not ks else B + c * h * kus[-1]
            a, a_x, a_u = f(xi, u)
            ks.append(ca.vertcat(xi[n:], a))  # (q', q'') (5.2a)
            kxs.append(ca.vertcat(xi_x[n:, :], ca.mtimes(a_x, xi_x)))
            kus.append(ca.vertcat(xi_u[n:, :], ca.mtimes(a_x, xi_u) + a_u))
        xn = xn + h / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        A = A + h / 6.0 * (kxs[0] + 2 * kxs[1] + 2 * kxs[2] + kxs[3])
        B = B + h / 6.0 * (kus[0] + 2 * kus[1] + 2 * kus[2] + kus[3])
    y, J = out(xn[:n])
    return ca.Function(f"arm{n}_rk4_interval", [x, u],
                       [ca.densify(o) for o in (xn, A, B, y, J)])
