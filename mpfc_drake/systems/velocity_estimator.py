"""Joint-velocity estimator: difference quotient of sampled positions + low-pass (Sec. 5.2.1)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State


class VelocityEstimator(LeafSystem):
    """Estimated state (q_k, v_est_k) from the sampled joint positions.

    .. pydrake_system::

        name: VelocityEstimator
        input_ports:
        - state
        output_ports:
        - estimated_state

    At t_k (periodic unrestricted update, before a controller's discrete update at t_k):
    raw_k = (q_k - q_{k-1}) / delta; v_k = a v_{k-1} + (1 - a) raw_k with
    a = exp(-2 pi f_c delta), a first-order low-pass of cut-off f_c. Output (q_k, v_k).
    With ``enabled=False`` it passes the true (q, v) sampled at t_k: full-state measurement.
    ``n_joints`` n: the state (q, v) has 2n entries (2: the planar arm, 7: the seven-joint).
    """

    def __init__(self, period_sec: float, cutoff_hz: float = 100.0, enabled: bool = True,
                 n_joints: int = 2):
        super().__init__()
        self._period = period_sec
        self._a = math.exp(-2.0 * math.pi * cutoff_hz * period_sec)
        self._enabled = enabled
        self._n = n = int(n_joints)
        self._state_port = self.DeclareVectorInputPort("state", 2 * n)
        # State: q_k (n), v_est_k (n), initialized flag (1).
        self._x = self.DeclareDiscreteState(2 * n + 1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec, 0.0, self._sample)
        self.DeclareVectorOutputPort("estimated_state", 2 * n, self._calc_output,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _sample(self, context: Context, state: State) -> None:
        meas = self._state_port.Eval(context)
        new = np.append(meas, 1.0)  # (q_k, v_k, initialized); v_k the true one if disabled
        if self._enabled:
            n = self._n
            x = context.get_discrete_state(self._x).get_value()
            if x[2 * n] == 0.0:
                new[n:2 * n] = 0.0  # first sample: no difference quotient yet; at rest
            else:
                raw = (meas[:n] - x[:n]) / self._period  # Sec. 5.2.1
                new[n:2 * n] = self._a * x[n:2 * n] + (1.0 - self._a) * raw
        state.get_mutable_discrete_state(self._x).set_value(new)

    def _calc_output(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value()[:2 * self._n])
