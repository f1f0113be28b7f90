"""The OCP's constraints besides the dynamics: boxes on the states at the nodes 1..N and on
the inputs at the nodes 0..N-1 (4.41f, 4.41g); x_0 = the measured state (4.41b-d) is set per
solve by the solvers. The virtual states' viability (at the path end, after a fallback) is
PathFollowingOcp.viable_virtual_state (ocp/problem.py)."""

from __future__ import annotations

import numpy as np

#: The plan keeps |q'| this fraction inside v_bound at the nodes 1..N: its prediction (the
#: model's step, the measured force held over the horizon, Remark 5.1) and the plant's
#: integration differ slightly, and the run is judged against v_bound itself. A noisy force
#: sensor adds its own share (OcpSettings.velocity_backoff, mpfc_drake.sensor_noise).
VELOCITY_BOUND_BACKOFF = 0.01


class OcpConstraints:
    """x_lower <= x_k <= x_upper (k = 1..N), w_lower <= w_k <= w_upper (k = 0..N-1), one bound
    a joint (tuples of length n); units of x: rad, rad/s, -, 1/s [, m, m/s], of w: N m,
    1/s^2."""

    def __init__(self, settings, with_admittance: bool, n: int):
        s = settings
        inf = np.inf
        q_b, v_b, u_b = (np.asarray(b, dtype=float) for b in (s.q_bound, s.v_bound,
                                                               s.u_bound))
        for key, b in (("q_bound", q_b), ("v_bound", v_b), ("u_bound", u_b)):
            if b.shape != (n,):
                raise ValueError(f"{key}: needs {n} bounds (one a joint), got {b.tolist()}")
        virtual_lo = [s.theta_bounds[0], s.theta_dot_bounds[0]]
        virtual_hi = [s.theta_bounds[1], s.theta_dot_bounds[1]]
        if with_admittance:
            # gamma's bounds (4.41f) are kept by the admittance step's anti-windup
            # (ocp/admittance_step.py): gamma does not depend on w, so as QP rows they could
            # only make the QP infeasible (a soft wall or lost contact drove every
            # QP after the first failure infeasible).
            virtual_lo += [-inf, -inf]
            virtual_hi += [inf, inf]
        backoff = (np.asarray(s.velocity_backoff, dtype=float) if s.velocity_backoff
                   else VELOCITY_BOUND_BACKOFF)  # a noisy force sensor's (sensor_noise.py)
        v_plan = (1.0 - backoff) * v_b
        self.x_lower = np.concatenate([-q_b, -v_plan, virtual_lo])
        self.x_upper = np.concatenate([q_b, v_plan, virtual_hi])
        self.w_lower = np.concatenate([-u_b, [s.theta_ddot_bounds[0]]])
        self.w_upper = np.concatenate([u_b, [s.theta_ddot_bounds[1]]])
        self.gamma_bounds = tuple(s.gamma_bounds)
    def clip_input(self, w: np.ndarray) -> np.ndarray:
        return np.clip(w, self.w_lower, self.w_upper)

    def feasible(self, X: np.ndarray, W: np.ndarray, tol: float) -> bool:
        """The boxes (4.41f, g) hold at a plan within ``tol``."""
        in_x = np.all(X[1:] >= self.x_lower - tol) and np.all(X[1:] <= self.x_upper + tol)
        in_w = np.all(W >= self.w_lower - tol) and np.all(W <= self.w_upper + tol)
        return bool(in_x) and bool(in_w)
