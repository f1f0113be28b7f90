"""The log of a seven-joint run (its build and run: mpfc_drake.assembly.make_diagram and
mpfc_drake.simulate.simulate, the planar arm's).

The log (log.npz), one row k a controller period, t_k = k delta: the station's ``t``, ``q``
(T, 7), ``v`` (T, 7), ``y`` (T, 3), ``f_contact`` (T, 3) at t_k (lwr7/log.py); a sampled
controller's (one with ``diagnostics``) ``u`` (T, 7), ``theta``, ``theta_dot``, ``gamma``,
``gamma_dot`` and the diagnostics (controller_base.DIAGNOSTIC_FIELDS) as latched at t_k
(the planar log's rule, mpfc_drake.runner.collect_log); a script's
feedthrough controller's ``u`` at t_k; the sensors' ``v_est`` (T, 7) and ``f_measured``
(T, 3) as latched at t_k (the scenario's force_sensor and velocity_estimator sections; with
their defaults they repeat v and f_contact).
"""

from __future__ import annotations

import numpy as np

from mpfc_drake.assembly import DiagramParts
from mpfc_drake.lwr7.log import SAMPLED_FIELDS, collect_lwr7_log
from mpfc_drake.systems.controller_base import DIAGNOSTIC_FIELDS, DIAGNOSTICS, REFERENCE

#: The controller's logged ports: log field(s) <- port.
CONTROLLER_LOGGED = ("u", "reference", "diagnostics")


def collect_log(parts: DiagramParts, context) -> dict[str, np.ndarray]:
    """The log of the module docstring from the loggers' records."""
    n = parts.task.robot.nq
    log = collect_lwr7_log(parts.loggers, context, n)
    sampled = parts.controller.HasOutputPort("diagnostics")
    records = {k: parts.loggers[k].FindLog(context).data().T for k in CONTROLLER_LOGGED
               if k in parts.loggers}
    # the run ends one period past the last row (runner.run_built): rows 0..K-1
    K = max(0, min([len(log["t"]) - 1] + [len(r) - 1 for r in records.values()]))
    log = {k: (v[1:K + 1] if k in SAMPLED_FIELDS else v[:K]).copy() for k, v in log.items()}
    rows = slice(1, K + 1) if sampled else slice(0, K)
    if "u" in records:
        log["u"] = records["u"][rows].copy()
    if "reference" in records:
        ref = records["reference"][rows]
        for i, name in enumerate(REFERENCE):
            log[name] = ref[:, i].copy()
    if "diagnostics" in records:
        diag = records["diagnostics"][rows]
        for column, field in DIAGNOSTIC_FIELDS.items():
            log[field] = diag[:, DIAGNOSTICS.index(column)].copy()
    return log
