"""Force sensor: sample-and-hold at the controller period, whole-sample delay, noise."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, LeafSystem, State


class ForceSensor(LeafSystem):
    """A sampled force sensor (Remark 5.1: the value is delivered each sampling time and held).

    .. pydrake_system::

        name: ForceSensor
        input_ports:
        - force
        output_ports:
        - measured_force

    At t_k = k * period (a periodic *unrestricted* update, so that a controller's discrete
    update at the same t_k already sees it), the buffer shifts and takes f(t_k) + w_k, with
    w_k ~ N(0, noise_std^2 I) seeded with (seed, k). The output holds
    buffer[d] = f(t_{k-d}) + w_{k-d}, latched in its own state group (discrete state 1) and
    read by a state output port, so reading it runs no Python. Before d samples exist, the
    first sample is repeated (a sensor that has just started).
    Faults: in ``dropout_windows`` [(start, end), ...] [s] no sample arrives (the buffer
    holds); in ``spike_windows`` [(start, end, [f1, ..., fm]), ...] the force [N] is added.
    ``size`` m: the force's components (2: the planar arm, 3: the seven-joint arm).
    """

    def __init__(self, period_sec: float, delay_steps: int = 0, noise_std_N: float = 0.0,
                 seed: int = 0, size: int = 2,
                 dropout_windows: list[tuple[float, float]] | None = None,
                 spike_windows: list[tuple[float, float, list[float]]] | None = None):
        super().__init__()
        if delay_steps < 0 or int(delay_steps) != delay_steps:
            raise ValueError(f"force_sensor.delay_steps: must be a whole number >= 0, "
                             f"got {delay_steps}")
        self._d = int(delay_steps)
        self._noise = float(noise_std_N)
        self._seed = int(seed)
        self._m = m = int(size)
        self._force_port = self.DeclareVectorInputPort("force", m)
        # State: buffer of the last d+1 samples, newest first, flattened; plus a sample count.
        self._buffer = self.DeclareDiscreteState(m * (self._d + 1) + 1)
        # State: the held output buffer[d] [N], a copy kept so that the output port is
        # Drake's own (a state output port: no Python runs when it is read).
        self._held = self.DeclareDiscreteState(m)
        self.dropout_windows: list[tuple[float, float]] = list(dropout_windows or [])
        self.spike_windows: list[tuple[float, float, list[float]]] = list(spike_windows or [])
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec, 0.0, self._sample)
        self.DeclareStateOutputPort("measured_force", self._held)
        self._drawn_port = None  # declare_drawn_input

    def declare_drawn_input(self, keys: tuple[str, ...]) -> None:
        """A ``drawn`` input of ``keys`` (force_sensor.noise_std [N], force_sensor.seed)
        drawn in the context (systems/scenario_draws.py), used instead of the constructor's
        values."""
        self._drawn_names = [k.split(".", 1)[1] for k in keys]
        self._drawn_port = self.DeclareVectorInputPort("drawn", len(keys))

    def _noise_and_seed(self, context: Context) -> tuple[float, int]:
        """(noise_std [N], seed) of this context."""
        noise, seed = self._noise, self._seed
        if self._drawn_port is not None:
            for name, value in zip(self._drawn_names, self._drawn_port.Eval(context).tolist(),
                                   strict=True):
                if name == "noise_std":
                    noise = float(value)
                else:
                    seed = int(value)
        return noise, seed

    def _sample(self, context: Context, state: State) -> None:
        # ``state`` holds a copy of the context's on entry: the buffer is shifted in place.
        buffer = state.get_mutable_discrete_state(self._buffer).get_mutable_value()
        count = buffer[-1]
        m, d = self._m, self._d
        if self.dropout_windows or self.spike_windows:
            t = context.get_time()
            if count > 0 and any(a <= t < b for a, b in self.dropout_windows):
                return  # no new sample: the output holds
        f = self._force_port.Eval(context)  # a copy
        for a, b, value in self.spike_windows:
            if a <= t < b:
                f = f + np.asarray(value, dtype=float)
        if self._noise > 0.0 or self._drawn_port is not None:
            noise, seed = self._noise_and_seed(context)
            if noise > 0.0:
                # The k-th sample's noise depends only on (seed, k): runs are reproducible
                # and the generator lives in no Python attribute.
                rng = np.random.default_rng([seed, int(count)])
                f = f + rng.normal(0.0, noise, m)
        if count == 0:
            buffer[:-1] = np.tile(f, d + 1)  # the delay line: the first sample
        elif d:
            buffer[m:-1] = buffer[:-1 - m].copy()  # the oldest out
        if count != 0:
            buffer[:m] = f  # the newest first
        buffer[-1] = count + 1.0
        state.get_mutable_discrete_state(self._held).set_value(buffer[m * d: m * d + m])
