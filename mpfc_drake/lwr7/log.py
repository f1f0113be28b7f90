"""The seven-joint run's log: Drake VectorLogSinks on Lwr7Station's ports, as one dict.

Fields, all in the robot's base frame, SI units, one row a logged sample:
``t`` (T,) [s], ``q`` (T, n) [rad], ``v`` (T, n) [rad/s], ``y`` the tool position (T, 3)
[m], ``f_contact`` the environment's force on the tool (T, 3) [N]; the sensors' (the planar
log's names): ``v_est`` the velocity estimate (T, n) [rad/s] and ``f_measured`` the force
sensor's held sample (T, 3) [N].
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from mpfc_drake.assembly import add_loggers

#: The fields of the station's sampled blocks (force sensor, velocity estimator): a logger
#: publishes at t_k before the updates at t_k, so the value latched at t_k is in row k + 1.
SAMPLED_FIELDS = ("v_est", "f_measured")


def add_lwr7_loggers(builder: DiagramBuilder, station, period_s: float
                     ) -> dict[str, VectorLogSink]:
    """VectorLogSinks on the station's ports (mpfc_drake.diagram.add_loggers' station
    signals: state, x_est, y, f_contact, f_measured), each sampling every ``period_s`` [s]
    (> 0)."""
    if not period_s > 0.0:
        raise ValueError(f"log period: must be > 0 s, got {period_s}")
    return add_loggers(builder, station, None, period_s=period_s)


def collect_lwr7_log(loggers: dict[str, VectorLogSink], root_context: Context, n: int
                     ) -> dict[str, np.ndarray]:
    """The logged samples as the dict of the module docstring (n: the number of joints)."""
    logs = {k: sink.FindLog(root_context) for k, sink in loggers.items()}
    state = logs["state"].data().T
    log = {"t": logs["state"].sample_times().copy(), "q": state[:, :n].copy(),
           "v": state[:, n:].copy(), "y": logs["y"].data().T.copy(),
           "f_contact": logs["f_contact"].data().T.copy()}
    if "x_est" in logs:
        log["v_est"] = logs["x_est"].data().T[:, n:].copy()
    if "f_measured" in logs:
        log["f_measured"] = logs["f_measured"].data().T.copy()
    return log


def write_log(log: dict[str, np.ndarray], path: Path) -> Path:
    """log.npz at ``path``, written to a temporary file and renamed (never half-written)."""
    path = Path(path)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    with open(part, "wb") as f:
        np.savez(f, **log)
    os.replace(part, path)
    return path
