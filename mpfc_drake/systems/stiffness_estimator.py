"""Online estimate of the environment stiffness and surface position (Sec. 7.1's future work).

The thesis identifies the ball's stiffness offline (Sec. 5.2.2) and names online
identification as future work; [112] of its Sec. 3.4 uses a Kalman filter. Along the force
direction d(theta*) at the tool's nearest path point (2.28), the tool's offset from the path
x = d^T (y - p(theta*)) (the gamma coordinate of (4.39)) and the exerted force
f = -d^T f_tool (4.23) follow the Kelvin-Voigt spring (3.9) without damping,

    f = k_e (x - s)        (x > s),

with the stiffness k_e and the surface position s (the undeformed position, [106]) unknown.
An extended Kalman filter estimates (k_e, s) as random walks; when the moving average of its
normalized innovations leaves its noise band (a change of the environment, e.g. soft to
stiff), the stiffness covariance is reset, so the filter re-learns k_e from the new samples
instead of forgetting the old ones slowly.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import StiffnessEstimatorConfig

#: Layout of the discrete state (after it: the last ``delay_steps`` offsets x, newest first).
STATE = ("k_hat", "s_hat", "P_kk", "P_ks", "P_ss", "innovation_average", "theta", "resets")
MIN_STIFFNESS_FRACTION = 1e-2  # k_hat is kept above this fraction of its initial value


class StiffnessEstimator(LeafSystem):
    """EKF on measured force against the tool's offset along the force direction.

    .. pydrake_system::

        name: StiffnessEstimator
        input_ports:
        - tool_position
        - measured_force
        output_ports:
        - stiffness
        - surface_position
        - resets

    tool_position: y = h(q) [m]; measured_force: the force sensor's force on the tool [N].
    A sample is used when the model predicts contact (k^ (x - s^), signed by
    ``pressing_sign``, the sign of F_d along d, at least config.min_force) or when the
    measured force exceeds both min_force and three noise standard deviations.
    stiffness: k^_e [N/m]; surface_position: s^ [m] along d beyond the path; resets: number of
    detected changes so far. A periodic discrete update at t_k pairs the force sample with
    the offset ``delay_steps`` samples earlier (the sensor's delay); the outputs are state,
    so the controller at t_k uses the estimate from the samples up to t_{k-1}.
    """

    def __init__(self, direction: ForceDirection, period_sec: float, initial_stiffness: float,
                 config: StiffnessEstimatorConfig, force_std_N: float, delay_steps: int = 0,
                 pressing_sign: float = 1.0):
        super().__init__()
        self.direction = direction
        self.path = direction.path
        self.period = period_sec
        self.c = config
        self.k0 = float(initial_stiffness)
        self.R = float(force_std_N) ** 2
        self.delay = int(delay_steps)
        self.sign = 1.0 if pressing_sign >= 0.0 else -1.0
        self.DeclareVectorInputPort("tool_position", 2)
        self.DeclareVectorInputPort("measured_force", 2)
        self._x = self.DeclareDiscreteState(self.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec, 0.0, self._update)
        for name, i in (("stiffness", 0), ("surface_position", 1), ("resets", 7)):
            self.DeclareVectorOutputPort(
                name, 1, lambda ctx, out, i=i: out.SetFromVector(
                    [ctx.get_discrete_state(self._x).get_value()[i]]),
                prerequisites_of_calc={self.xd_ticket()})

    def initial_state(self) -> np.ndarray:
        """k^ = the assumed stiffness, s^ = 0 (the surface on the path), their prior
        covariance, no innovations yet, no nearest point yet (theta NaN)."""
        c = self.c
        x = np.zeros(len(STATE) + self.delay)
        x[0], x[1] = self.k0, 0.0
        x[2], x[4] = (c.initial_stiffness_std * self.k0) ** 2, c.initial_surface_std ** 2
        x[6] = np.nan
        x[len(STATE):] = np.nan  # no offsets yet
        return x

    def offset(self, y: np.ndarray, theta_guess: float) -> tuple[float, float]:
        """(x, theta*): the tool's offset along d from its nearest path point (2.28, 4.39)."""
        guess = None if math.isnan(theta_guess) else theta_guess  # first sample: global search
        theta = self.path.nearest(y, theta_guess=guess)
        return float(self.direction(theta) @ (y - self.path.position(theta))), theta

    def step(self, state: np.ndarray, x_m: float, f_N: float) -> np.ndarray:
        """One filter step with the offset x_m [m] and exerted force f_N [N] (scalar
        arithmetic: it runs every period)."""
        c, dt, R = self.c, self.period, self.R
        out = state.copy()
        k, s, pkk, pks, pss, z = (float(v) for v in state[:6])
        pkk += dt * (c.stiffness_rate * k) ** 2  # random walks of k_e and s
        pss += dt * c.surface_rate ** 2
        predicted = k * (x_m - s)  # (3.9)
        # In contact: by the model (not by the noisy force, whose selection would bias s), or
        # by a force well above the noise when the model thinks the tool is off the surface.
        contact = (self.sign * predicted >= c.min_force
                   or self.sign * f_N >= max(c.min_force, 3.0 * math.sqrt(R)))
        if contact and math.isfinite(x_m):
            hk, hs = x_m - s, -k  # d f / d (k, s) of f = k (x - s)
            innovation = f_N - predicted
            S = hk * hk * pkk + 2.0 * hk * hs * pks + hs * hs * pss + R
            alpha = min(1.0, dt / c.change_window)
            z = (1.0 - alpha) * z + alpha * innovation / math.sqrt(S)
            if abs(z) > c.change_threshold * math.sqrt(alpha / (2.0 - alpha)):
                # A change of the environment: a jump of k_e, i.e. process noise on k_e alone.
                dp = (c.initial_stiffness_std * k) ** 2
                pkk += dp
                S += hk * hk * dp
                z = 0.0
                out[7] += 1
            # Kalman gain and the Joseph-form covariance update, written out for 2 states.
            gk, gs = (pkk * hk + pks * hs) / S, (pks * hk + pss * hs) / S
            k += gk * innovation
            s += gs * innovation
            a11, a12, a21, a22 = 1.0 - gk * hk, -gk * hs, -gs * hk, 1.0 - gs * hs
            m11, m12 = a11 * pkk + a12 * pks, a11 * pks + a12 * pss
            m21, m22 = a21 * pkk + a22 * pks, a21 * pks + a22 * pss
            pkk = m11 * a11 + m12 * a12 + R * gk * gk
            pks = m11 * a21 + m12 * a22 + R * gk * gs
            pss = m21 * a21 + m22 * a22 + R * gs * gs
            k = max(k, MIN_STIFFNESS_FRACTION * self.k0)
        out[:6] = (k, s, pkk, pks, pss, z)
        return out

    def _update(self, context: Context, discrete: DiscreteValues) -> None:
        state = context.get_discrete_state(self._x).get_value()
        y = self.get_input_port(0).Eval(context)
        f_tool = self.get_input_port(1).Eval(context)
        x_now, theta = self.offset(y, state[6])
        f = self.direction.exerted_force(theta, f_tool)  # (4.23)
        n = len(STATE)
        if self.delay:
            history = state[n:]
            x_m = history[-1]  # the offset when the force was sampled
            history = np.concatenate([[x_now], history[:-1]])
        else:
            x_m, history = x_now, state[n:]
        new = self.step(state[:n], x_m, f)
        new[6] = theta
        discrete.set_value(self._x, np.concatenate([new, history]))
