"""Joint-velocity estimator: difference quotient of sampled positions + low-pass (Sec. 5.2.1)."""

from __future__ import annotations

import math

from pydrake.systems.framework import Context, LeafSystem, State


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
    a = exp(-2 pi f_c delta), a first-order low-pass of cut-off f_c. Output (q_k, v_k), the
    discrete state 0 (a state output port: reading it runs no Python).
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
        # State: the output (q_k, v_est_k) [rad, rad/s] (2n), read by a state output port so
        # that reading it runs no Python.
        self._x = self.DeclareDiscreteState(2 * n)
        self._started = self.DeclareDiscreteState(1)  # State: 1 once the first sample is in.
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec, 0.0, self._sample)
        self.DeclareStateOutputPort("estimated_state", self._x)

    def _sample(self, context: Context, state: State) -> None:
        meas = self._state_port.Eval(context)  # a copy: (q_k, v_k), v_k the true one
        if self._enabled:
            n = self._n
            if context.get_discrete_state(self._started).get_value()[0] == 0.0:
                meas[n:] = 0.0  # first sample: no difference quotient yet; at rest
                state.get_mutable_discrete_state(self._started).set_value([1.0])
            else:
                x = context.get_discrete_state(self._x).get_value()
                raw = (meas[:n] - x[:n]) / self._period  # Sec. 5.2.1
                meas[n:] = self._a * x[n:] + (1.0 - self._a) * raw
        state.get_mutable_discrete_state(self._x).set_value(meas)
