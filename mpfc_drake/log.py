"""A run's log, either arm: the records of add_loggers' VectorLogSinks as one dict (log.npz).

One row k a controller period, t_k = k * period, k = 0..K-1 (K: the loggers' samples less
one), SI units, the robot's frame; n the arm's joints, m the task's dimension (2: a curve in
the arm's plane, the path-plane coordinates (y1, y2); 3: a task in space, the base frame):

- at t_k (physical): ``t`` (K,) [s], ``q`` (K, n) [rad], ``v`` (K, n) [rad/s], the tool
  position ``y`` (K, m) [m] and the environment's force on the tool ``f_contact`` (K, m) [N];
- as latched at t_k by the sampled blocks (a logger publishes at t_k before the updates at
  t_k, so that value is in its row k + 1): the velocity estimate ``v_est`` (K, n) [rad/s],
  the force sensor's ``f_measured`` (K, m) [N]; a sampled controller's (one with
  ``diagnostics``: ControllerBase) ``u`` (K, n) [N m], ``theta``, ``theta_dot``, ``gamma``
  [m], ``gamma_dot`` [m/s] (its ``reference``) and the diagnostics fields
  (controller_base.DIAGNOSTIC_FIELDS); a script's feedthrough controller's ``u`` at t_k;
  NaN columns for the ports a script's controller lacks;
- with the stiffness estimator (admittance.kind adaptive): ``k_hat`` [N/m], ``s_hat`` [m].
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mpfc_drake.systems.controller_base import DIAGNOSTIC_FIELDS, DIAGNOSTICS, REFERENCE


def collect_log(parts, context) -> dict[str, np.ndarray]:
    """The log of a built diagram of either arm (``parts``: its ``loggers`` and
    ``controller``) from the loggers' records in the root ``context``."""
    return read_loggers(parts.loggers, context, parts.controller.HasOutputPort("diagnostics"))


def read_loggers(loggers: dict, root_context, sampled_controller: bool = True
                 ) -> dict[str, np.ndarray]:
    """The log of the module docstring from add_loggers' ``loggers`` (a station alone: its
    fields only); ``sampled_controller`` False: the controller's signals at t_k."""
    data = {name: logger.FindLog(root_context) for name, logger in loggers.items()}
    # An interrupted run: every logger has published the same samples; be safe anyway.
    K = max(0, min(d.num_samples() for d in data.values()) - 1)
    at_tk = {name: d.data()[:, :K].T for name, d in data.items()}
    latched = {name: d.data()[:, 1:K + 1].T for name, d in data.items()}
    n = at_tk["state"].shape[1] // 2
    controller = at_tk if not sampled_controller else latched
    if "u" in data:  # a script's own controller may lack reference / diagnostics
        for name, width in (("reference", len(REFERENCE)), ("diagnostics", len(DIAGNOSTICS))):
            controller.setdefault(name, np.full((K, width), np.nan))
    log = {name: latched[name][:, 0] for name in ("k_hat", "s_hat") if name in data}
    log |= {"t": data["state"].sample_times()[:K].copy(), "q": at_tk["state"][:, :n],
            "v": at_tk["state"][:, n:]}
    if "x_est" in data:
        log["v_est"] = latched["x_est"][:, n:]
    if "u" in data:
        log["u"] = controller["u"]
    log |= {"y": at_tk["y"]}
    if "reference" in controller:
        log |= {name: controller["reference"][:, i] for i, name in enumerate(REFERENCE)}
    log["f_contact"] = at_tk["f_contact"]
    if "f_measured" in data:
        log["f_measured"] = latched["f_measured"]
    if "diagnostics" in controller:
        diag = controller["diagnostics"]
        log |= {field: diag[:, DIAGNOSTICS.index(column)]
                for column, field in DIAGNOSTIC_FIELDS.items()}
    return log


def write_log(log: dict[str, np.ndarray], path: Path) -> Path:
    """log.npz at ``path``, written to a temporary file and renamed (never half-written)."""
    path = Path(path)
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    with open(part, "wb") as f:
        np.savez(f, **log)
    os.replace(part, path)
    return path
