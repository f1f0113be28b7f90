"""The LCM loop against the in-process run with one period of transport delay.

Over LCM the command answering the status of t_k acts from t_{k+1} (hardware_sim.py): the
in-process equivalent is the same station and NMPC block with a ZeroOrderHold of one period
between the controller's u and the station's u (it samples u_{k-1} at t_k and holds it on
[t_k, t_{k+1})). With a clean link and no missing command both are the same discrete-time
loop; what remains differs by the commands the station did not have in time (it holds the
previous one), the statuses the controller skipped, and float64 round trips (none: LCM
carries doubles, utime integer microseconds of exact periods).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

from mpfc_drake.deploy.arm import DeployArm, deploy_arm
from mpfc_drake.deploy.delay_compensation import add_delay_compensation
from mpfc_drake.runner import advance_periods, make_simulator
from mpfc_drake.systems.controller_base import DIAGNOSTICS, REFERENCE

#: The station's logged ports (physical at t_k, or sampled at t_k).
PHYSICAL = {"state": "state", "y": "tool_position", "f_contact": "contact_force"}
SAMPLED = {"x_est": "estimated_state", "f_measured": "measured_force"}


@dataclass
class DelayedRun:
    """The in-process run's station log (hardware_sim's fields) and controller log
    (control's fields: t, u, theta, gamma, ...)."""

    station: dict[str, np.ndarray]
    controller: dict[str, np.ndarray]


def simulate_with_transport_delay(scenario, duration_s: float, arm: DeployArm | None = None,
                                  compensate: bool = True) -> DelayedRun:
    """Run the station and the NMPC in one process, u delayed by one period (module
    docstring), for ``duration_s`` [s]; ``compensate``: with the predictor of
    delay_compensation.py in front of the NMPC, as ``control --lcm`` runs it."""
    arm = deploy_arm(scenario) if arm is None else arm
    period, n = arm.period, arm.n
    builder = DiagramBuilder()
    station = builder.AddSystem(arm.station)
    controller = builder.AddSystem(arm.make_controller())
    controller.set_name("controller")
    builder.Connect(station.GetOutputPort("measured_force"),
                    controller.GetInputPort("measured_force"))
    hold = builder.AddNamedSystem("transport_delay", ZeroOrderHold(period, n))
    if compensate:  # the torque of [t_k, t_{k+1}), as the status reports it: the one the
        # hold samples at t_k, the controller's u before its update at t_k (u_{k-1})
        add_delay_compensation(builder, controller, station.GetOutputPort("estimated_state"),
                               station.GetOutputPort("measured_force"),
                               controller.GetOutputPort("u"))
    else:
        builder.Connect(station.GetOutputPort("estimated_state"),
                        controller.GetInputPort("estimated_state"))
    builder.Connect(controller.GetOutputPort("u"), hold.get_input_port())
    builder.Connect(hold.get_output_port(), station.GetInputPort("u"))
    loggers = {k: LogVectorOutput(station.GetOutputPort(p), builder, period)
               for k, p in (PHYSICAL | SAMPLED).items()}
    loggers["u_applied"] = LogVectorOutput(hold.get_output_port(), builder, period)
    for port in ("u", "reference", "diagnostics"):
        loggers[port] = LogVectorOutput(controller.GetOutputPort(port), builder, period)
    diagram = builder.Build()
    simulator = make_simulator(diagram, arm.scenario)
    steps = int(round(duration_s / period))
    advance_periods(simulator, diagram, steps, period)
    ctx = simulator.get_context()
    data = {k: lg.FindLog(ctx).data().T for k, lg in loggers.items()}
    K = min(len(v) for v in data.values()) - 1
    phys = {k: v[:K] for k, v in data.items()}
    samp = {k: v[1:K + 1] for k, v in data.items()}  # latched at t_k: the next row
    t = np.arange(K) * period
    station_log = {"t": t, "q": phys["state"][:, :n], "v": phys["state"][:, n:],
                   "v_est": samp["x_est"][:, n:], "y": phys["y"],
                   "f_contact": phys["f_contact"], "f_measured": samp["f_measured"],
                   "u": samp["u_applied"]}
    ref, diag = samp["reference"], samp["diagnostics"]
    control_log = {"t": t, "u": samp["u"]} | {name: ref[:, i] for i, name in
                                              enumerate(REFERENCE)}
    control_log["solver_ok"] = diag[:, DIAGNOSTICS.index("solver_ok")]
    return DelayedRun(station_log, control_log)


def compare(arm: DeployArm, station_log: dict, control_log: dict,
            reference: DelayedRun) -> dict:
    """The LCM loop's station log (hardware_sim) and controller log (control) against the
    delayed in-process run, on their common periods: the largest tool-position and contact
    force differences, and each run's path error and force error over its last half
    (_errors)."""
    period = arm.period
    k_st = np.round(station_log["t"] / period).astype(int)
    k_ct = np.round(control_log["t"] / period).astype(int)
    n_ref = len(reference.station["t"])
    # period k of the controller's plan, k + 1 of the station (the plan's x_0 is t_{k+1})
    common = np.intersect1d(np.intersect1d(k_st, k_ct), np.arange(n_ref - 1))
    common = common[np.isin(common + 1, k_st)]
    if not len(common):
        raise ValueError("agreement: the logs have no period in common")
    st = {k: v[np.searchsorted(k_st, common + 1)] for k, v in station_log.items()}
    ct = {k: v[np.searchsorted(k_ct, common)] for k, v in control_log.items()}
    rs = {k: v[common + 1] for k, v in reference.station.items()}
    rc = {k: v[common] for k, v in reference.controller.items()}
    half = common >= common[-1] // 2
    out = {"periods_compared": int(len(common)),
           "max_tool_position_difference_m": float(np.max(np.linalg.norm(
               st["y"] - rs["y"], axis=1))),
           "max_contact_force_difference_N": float(np.max(np.linalg.norm(
               st["f_contact"] - rs["f_contact"], axis=1)))}
    desired = abs(arm.scenario.admittance.desired_force)
    for name, s, c in (("lcm", st, ct), ("in_process", rs, rc)):
        err, force = _errors(arm, s, c)
        out[f"{name}_mean_path_error_m"] = float(np.mean(err[half]))
        out[f"{name}_mean_force_error_N"] = float(np.mean(np.abs(force[half] - desired)))
    return out


def _errors(arm: DeployArm, station: dict, control: dict) -> tuple[np.ndarray, np.ndarray]:
    """(||y - p~(theta, gamma)|| [m] (4.39), the exerted force along d(theta) (4.23) [N])
    per row, the station's rows one period after the controller's (its plan starts at the
    predicted x_{k+1}, delay_compensation.py)."""
    d = arm.direction
    theta, gamma = control["theta"], control["gamma"]
    err = np.linalg.norm(station["y"] - d.updated_path(theta, gamma), axis=1)
    force = -np.sum(d(theta) * station["f_contact"], axis=1)  # (4.23)
    return err, force
