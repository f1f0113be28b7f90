"""The stiffness-schedule study of the adaptive admittance: force regulation and stiffness
estimate around each step of environment.stiffness_schedule, for several admittance kinds.

Per segment [t_i, t_{i+1}) of the schedule (the last one ends with the run):
- hold: the largest |f - F_d| / F_d over the half second before the segment's end;
- overshoot: the largest (f - F_d) / F_d after t_i, in the direction of the step's error;
- settling: the time after t_i from which |f - F_d| stays within 2 % of F_d (None: never);
- estimate: |k^_e - k_e| / k_e at t_i + 0.3 s (adaptive only),
with f the force the tool exerts along d (4.23) in the simulated contact (not the noisy
measurement).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from mpfc_drake.config import Scenario, check_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.simulate import simulate
from mpfc_drake.systems.environment import ContactLaw

HOLD_WINDOW_S = 0.5
SETTLING_BAND = 0.02
ESTIMATE_DELAY_S = 0.3


def segment_metrics(log: dict, scenario: Scenario, direction) -> list[dict]:
    """The metrics above for every segment of the scenario's stiffness schedule."""
    env = scenario.environment
    sched = env.stiffness_schedule or [[0.0, env.stiffness]]
    t = log["t"]
    f = exerted_force(log, direction)
    fd = scenario.admittance.desired_force
    law = ContactLaw(env)
    t_end = float(t[-1]) + scenario.controller.period
    rows = []
    for i, (t0, k) in enumerate(sched):
        t1 = sched[i + 1][0] if i + 1 < len(sched) else t_end
        seg = (t >= t0) & (t < t1)
        hold = (t >= t1 - HOLD_WINDOW_S) & (t < t1)
        rel = (f - fd) / fd
        out_of_band = np.flatnonzero(seg & (np.abs(rel) > SETTLING_BAND))
        settled = out_of_band.size == 0 or out_of_band[-1] < np.flatnonzero(seg)[-1]
        row = {
            "t_start_s": float(t0), "stiffness_N_per_m": float(k),
            "hold_mean_N": float(np.mean(f[hold])),
            "hold_max_rel_error": float(np.max(np.abs(rel[hold]))),
            "overshoot_rel": float(np.max(np.abs(rel[seg]))),
            "settling_s": (float(t[out_of_band[-1] + 1] - t0) if out_of_band.size else 0.0)
            if settled else None,
        }
        if "k_hat" in log:
            j = int(np.searchsorted(t, t0 + ESTIMATE_DELAY_S))
            if j < len(t):
                k_true = law.base_stiffness(float(t[j]))
                row["k_hat_at_0.3s_N_per_m"] = float(log["k_hat"][j])
                row["estimate_rel_error_at_0.3s"] = float(abs(log["k_hat"][j] - k_true) / k_true)
        rows.append(row)
    return rows


def run_kinds(scenario: Scenario, kinds=("adaptive", "nominal", "zero_stiffness"),
              duration: float | None = None) -> dict[str, list[dict]]:
    """Simulate the scenario with each admittance kind (the rest unchanged)."""
    out = {}
    for kind in kinds:
        s = copy.deepcopy(scenario)
        s.admittance.kind = kind
        if kind == "zero_stiffness":
            s.admittance.stiffness = 0.0
        check_scenario(s)
        result = simulate(s, duration)
        out[kind] = segment_metrics(result.log, s, result.parts.direction)
    return out


def format_table(results: dict[str, list[dict]]) -> str:
    """One line per (kind, segment)."""
    def pct(x):
        return "   -  " if x is None or (isinstance(x, float) and math.isnan(x)) \
            else f"{100 * x:6.1f}"

    lines = ["kind            t0[s]  k_e[N/m]  hold f[N]  hold err[%]  peak err[%]  "
             "settle[s]  k^ err@0.3s[%]"]
    for kind, rows in results.items():
        for r in rows:
            settle = "never" if r["settling_s"] is None else f"{r['settling_s']:.3f}"
            lines.append(f"{kind:15s} {r['t_start_s']:5.1f} {r['stiffness_N_per_m']:9.0f} "
                         f"{r['hold_mean_N']:10.3f} {pct(r['hold_max_rel_error']):>12s} "
                         f"{pct(r['overshoot_rel']):>12s} {settle:>10s} "
                         f"{pct(r.get('estimate_rel_error_at_0.3s')):>15s}")
    return "\n".join(lines)
