"""Transport faults between the station and the controller, applied at the station's side.

Per period k the station draws, from its own seeded generator:
- a burst: with probability ``burst_rate`` a burst of ``burst_length`` periods starts, in
  which every message both ways is lost (a cable pulled, a switch rebooting);
- drops: outside a burst, each status (with its force sample) and each arriving command is
  lost with probability ``drop_rate``;
- delay: each arriving command becomes usable ``latency_s`` plus a uniform draw in
  [0, ``jitter_s``] after its arrival (the round trip's delay, put on the uplink).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpfc_drake.config import ConfigError


@dataclass(frozen=True)
class TransportFaults:
    """The faults of the module docstring; all zero: a clean link."""

    drop_rate: float = 0.0  # [-] per message
    latency_s: float = 0.0  # [s]
    jitter_s: float = 0.0  # [s], uniform on [0, jitter_s]
    burst_rate: float = 0.0  # [-] per period
    burst_length: int = 0  # [periods]
    seed: int = 0

    def __post_init__(self) -> None:
        for key, value, hi in (("--drop-rate", self.drop_rate, 1.0),
                               ("--burst-rate", self.burst_rate, 1.0)):
            if not 0.0 <= value <= hi:
                raise ConfigError(f"{key}: must be within [0, {hi:g}], got {value}")
        for key, value in (("--latency-ms", self.latency_s), ("--jitter-ms", self.jitter_s)):
            if not (np.isfinite(value) and 0.0 <= value <= 1.0):
                raise ConfigError(f"{key}: must be within [0, 1000] ms, got {value * 1e3:g}")
        if self.burst_length < 0:
            raise ConfigError(f"--burst-length: must be >= 0 periods, got {self.burst_length}")

    @property
    def clean(self) -> bool:
        return (self.drop_rate == 0.0 and self.latency_s == 0.0 and self.jitter_s == 0.0
                and (self.burst_rate == 0.0 or self.burst_length == 0))

    def as_dict(self) -> dict:
        return {"drop_rate": self.drop_rate, "latency_s": self.latency_s,
                "jitter_s": self.jitter_s, "burst_rate": self.burst_rate,
                "burst_length": self.burst_length, "seed": self.seed}


class FaultyLink:
    """The station's end of the link: decides, period by period, what gets through."""

    def __init__(self, faults: TransportFaults):
        self.faults = faults
        self._rng = np.random.default_rng(faults.seed)
        self._burst_left = 0
        self.dropped_status = 0
        self.dropped_commands = 0
        self.burst_periods = 0

    def next_period(self) -> None:
        """Advance the burst process by one period."""
        f = self.faults
        if self._burst_left > 0:
            self._burst_left -= 1
        elif f.burst_length > 0 and f.burst_rate > 0.0 and self._rng.random() < f.burst_rate:
            self._burst_left = f.burst_length
        if self._burst_left > 0:
            self.burst_periods += 1

    def _lost(self) -> bool:
        return self._burst_left > 0 or (self.faults.drop_rate > 0.0
                                        and self._rng.random() < self.faults.drop_rate)

    def status_passes(self) -> bool:
        """Whether this period's status (and force sample) is sent."""
        lost = self._lost()
        self.dropped_status += lost
        return not lost

    def command_delay_s(self) -> float | None:
        """The delay [s] before an arriving command becomes usable, or None if it is lost."""
        if self._lost():
            self.dropped_commands += 1
            return None
        f = self.faults
        return f.latency_s + (f.jitter_s * self._rng.random() if f.jitter_s > 0 else 0.0)
