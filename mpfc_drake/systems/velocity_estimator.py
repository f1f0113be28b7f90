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
    """

    def __init__(self, period_sec: float, cutoff_hz: float = 100.0, enabled: bool = True):
        super().__init__()
        self._period = period_sec
        self._a = math.exp(-2.0 * math.pi * cutoff_hz * period_sec)
        self._enabled = enabled
        self._state_port = self.DeclareVectorInputPort("state", 4)
        # State: q_k (2), v_est_k (2), initialized flag (1).
        self._x = self.DeclareDiscreteState(5)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec, 0.0, self._sample)
        self.DeclareVectorOutputPort("estimated_state", 4, self._calc_output,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _sample(self, context: Context, state: State) -> None:
        meas = self._state_port.Eval(context)
        new = np.append(meas, 1.0)  # (q_k, v_k, initialized); v_k the true one if disabled
        if self._enabled:
            x = context.get_discrete_state(self._x).get_value()
            if x[4] == 0.0:
                new[2:4] = 0.0  # first sample: no difference quotient yet; the arm is at rest
            else:
                raw = (meas[:2] - x[:2]) / self._period
                new[2:4] = self._a * x[2:4] + (1.0 - self._a) * raw
        state.get_mutable_discrete_state(self._x).set_value(new)

    def _calc_output(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._x).get_value()[:4])
