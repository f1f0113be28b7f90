"""The controller against a robot over LCM: the scenario's NMPC block (the same class and
settings as the in-process run, any solver) in a diagram of LCM systems, paced by the
robot's clock.

    IIWA_STATUS -> LcmSubscriberSystem -> IiwaStatusReceiver -> (q, v_est), u_applied -> S
    FORCE_TORQUE -> LcmSubscriberSystem -> ForceTorqueDecoder -> measured_force      |
                      TransportDelayPredictor (x^_{k+1}) <---------------------------+
                                    v
    IIWA_COMMAND <- LcmPublisherSystem <- IiwaCommandSender (torque only) <- S^T u <- NMPC

S picks the arm's joints among the LWR's seven (messages.py); the predictor
(delay_compensation.py) gives the NMPC the state one period ahead, when u_k will act. The
loop waits in DrakeLcm.HandleSubscriptions; on each new status (its ``utime`` t_k, the
robot's clock) it sets the diagram's time to t_k, lets the subscribers take the newest
messages (their forced updates), runs the NMPC's periodic discrete update for that sample
(the very update the Simulator runs in-process) and publishes u_k (the publisher's forced
publish), echoing t_k. Statuses that arrive while it computes are skipped but the newest
(counted).

After the publish it runs RTI's preparation of the next sample (NmpcController.
defer_preparation: the same numbers, off the status-to-command path).

Per cycle it logs the latency from the status's arrival to the command's publish, the
update's compute time, the preparation after it and a deadline miss when the latency
exceeds one period. It stops
at the end of ``duration_s`` of the robot's clock, on SIGINT / SIGTERM, or when no status
has arrived for ``status_timeout_s`` (saying so).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, IiwaStatusReceiver
from pydrake.systems.framework import Diagram, DiagramBuilder, TriggerType
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import MatrixGain, Multiplexer

from mpfc_drake.config import ConfigError
from mpfc_drake.deploy.arm import LWR_JOINTS, DeployArm, deploy_arm
from mpfc_drake.deploy.delay_compensation import add_delay_compensation
from mpfc_drake.deploy.hardware_sim import StopFlag, check_lcm
from mpfc_drake.deploy.messages import (
    COMMAND_CHANNEL,
    FORCE_CHANNEL,
    STATUS_CHANNEL,
    US_PER_S,
    ForceSampleSerializer,
    ForceTorqueDecoder,
    selection,
)
from mpfc_drake.deploy.realtime import (
    CycleProbe,
    CycleRows,
    RealtimeSettings,
    handle_until,
    realtime_loop,
)
from mpfc_drake.systems.controller_base import DIAGNOSTIC_FIELDS, DIAGNOSTICS, REFERENCE

#: Stop when no status has arrived for this long, once the robot has spoken [s].
DEFAULT_STATUS_TIMEOUT_S = 1.0
#: How long to wait for the robot's first status [s].
DEFAULT_START_TIMEOUT_S = 120.0
#: With --duration, a status stream that ends at most this many periods early has lost its
#: last statuses in transit (UDP); more is a robot that stopped.
LOST_TAIL_PERIODS = 10
#: HandleSubscriptions' wait [ms]: the loop's reaction time to a stop request.
WAIT_MS = 20
#: A cycle's phases [s] in the log: the status's receipt (in its LCM handler) to the loop
#: taking it, the subscribers' forced updates (the newest messages into the diagram), the
#: delay predictor's x^_{k+1}, and the command's encoding and publish; ``compute`` is the
#: NMPC update between the predictor and the publish.
CYCLE_PHASES = ("phase_receive", "phase_messages", "phase_predict", "phase_publish")


@dataclass
class LcmControlResult:
    """The controller's log (one row a cycle), its summary and the diagram."""

    log: dict[str, np.ndarray]
    summary: dict
    diagram: Diagram = field(repr=False)


def build_lcm_controller(arm: DeployArm, lcm, compensate: bool = True
                         ) -> tuple[Diagram, object]:
    """The diagram of the module docstring and its NMPC block; ``compensate``: the
    transport delay's predictor (delay_compensation.py) between S and the NMPC."""
    builder = DiagramBuilder()
    s = selection(arm)
    status_sub = builder.AddNamedSystem("status_subscriber", LcmSubscriberSystem.Make(
        STATUS_CHANNEL, lcmt_iiwa_status, lcm, use_cpp_serializer=True))
    receiver = builder.AddNamedSystem("status_receiver", IiwaStatusReceiver(LWR_JOINTS))
    builder.Connect(status_sub.get_output_port(), receiver.get_input_port())
    mux = builder.AddNamedSystem("measured_state", Multiplexer([LWR_JOINTS, LWR_JOINTS]))
    builder.Connect(receiver.get_position_measured_output_port(), mux.get_input_port(0))
    builder.Connect(receiver.get_velocity_estimated_output_port(), mux.get_input_port(1))
    pick = builder.AddNamedSystem("arm_joints", MatrixGain(np.kron(np.eye(2), s)))
    builder.Connect(mux.get_output_port(), pick.get_input_port())
    controller = arm.make_controller()
    controller.set_name("controller")
    builder.AddSystem(controller)
    force_sub = builder.AddNamedSystem("force_subscriber", LcmSubscriberSystem(
        FORCE_CHANNEL, ForceSampleSerializer(), lcm))
    decoder = builder.AddNamedSystem("force_decoder", ForceTorqueDecoder(arm))
    builder.Connect(force_sub.get_output_port(), decoder.get_input_port(0))
    builder.Connect(decoder.GetOutputPort("measured_force"),
                    controller.GetInputPort("measured_force"))
    if compensate:  # the torque of [t_k, t_{k+1}) as the status reports it
        applied = builder.AddNamedSystem("applied_torque", MatrixGain(s))
        builder.Connect(receiver.get_torque_commanded_output_port(),
                        applied.get_input_port())
        add_delay_compensation(builder, controller, pick.get_output_port(),
                               decoder.GetOutputPort("measured_force"),
                               applied.get_output_port())
    else:
        builder.Connect(pick.get_output_port(), controller.GetInputPort("estimated_state"))
    spread = builder.AddNamedSystem("lwr_joints", MatrixGain(s.T))
    builder.Connect(controller.GetOutputPort("u"), spread.get_input_port())
    sender = builder.AddNamedSystem("command_sender", IiwaCommandSender(
        LWR_JOINTS, IiwaControlMode.kTorqueOnly))
    builder.Connect(spread.get_output_port(), sender.get_torque_input_port())
    builder.Connect(receiver.get_time_measured_output_port(), sender.get_time_input_port())
    publisher = builder.AddNamedSystem("command_publisher", LcmPublisherSystem.Make(
        COMMAND_CHANNEL, lcmt_iiwa_command, lcm, publish_period=0.0, use_cpp_serializer=True,
        publish_triggers={TriggerType.kForced}))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    diagram = builder.Build()
    diagram.set_name(f"mpfc_drake_lcm:{arm.scenario.name}")
    return diagram, controller


class _StatusClock:
    """Receipt times of the statuses (perf_counter [s]) and their utime [us], read from the
    encoded message itself (after LCM's 8-byte fingerprint, the big-endian int64 utime that
    lcmt_iiwa_status begins with): no decoding before the command is out."""

    def __init__(self):
        self.arrivals: list[tuple[float, int]] = []

    def __call__(self, data: bytes) -> None:
        self.arrivals.append((time.perf_counter(),
                              int.from_bytes(data[8:16], "big", signed=True)))


def run_lcm_control(scenario, duration_s: float | None = None, lcm_url: str | None = None,
                    status_timeout_s: float = DEFAULT_STATUS_TIMEOUT_S,
                    start_timeout_s: float = DEFAULT_START_TIMEOUT_S,
                    say: Callable[[str], None] | None = None,
                    arm: DeployArm | None = None, compensate: bool = True,
                    realtime: RealtimeSettings | None = None,
                    prepare_after_command: bool = True) -> LcmControlResult:
    """Control the robot (or hardware-sim) on ``lcm_url`` for ``duration_s`` [s] of its
    clock (None: until its status stops), module docstring; ``compensate``: the transport
    delay's predictor (delay_compensation.py); ``realtime``: the loop's memory lock and
    garbage collector (its CPU and priority are the caller's, setup_realtime);
    ``prepare_after_command``: RTI's preparation of the next sample runs after u_k is
    published (NmpcController.defer_preparation), not inside the cycle."""
    realtime = RealtimeSettings() if realtime is None else realtime
    say = say or (lambda text: print(text, file=sys.stderr, flush=True))
    for key, value in (("--status-timeout", status_timeout_s),
                       ("--start-timeout", start_timeout_s)):
        if not (np.isfinite(value) and value > 0.0):
            raise ConfigError(f"{key}: must be > 0 s, got {value}")
    if duration_s is not None and not (np.isfinite(duration_s) and duration_s > 0.0):
        raise ConfigError(f"--duration: must be > 0 s, got {duration_s}")
    arm = deploy_arm(scenario) if arm is None else arm
    lcm = check_lcm(lcm_url)
    diagram, controller = build_lcm_controller(arm, lcm, compensate)
    deferred = prepare_after_command and controller.defer_preparation()
    clock = _StatusClock()
    lcm.Subscribe(STATUS_CHANNEL, clock)
    context = diagram.CreateDefaultContext()
    cctx = controller.GetMyMutableContextFromRoot(context)
    decoder = diagram.GetSubsystemByName("force_decoder")
    dctx = decoder.GetMyContextFromRoot(context)
    pick = diagram.GetSubsystemByName("arm_joints")
    pctx = pick.GetMyContextFromRoot(context)
    period, n = arm.period, arm.n
    last_k = None if duration_s is None else int(round(duration_s / period)) - 1
    widths = {"q": n, "v_est": n, "f_measured": arm.m, "u": n, "reference": len(REFERENCE),
              "diagnostics": len(DIAGNOSTICS)}
    rows = CycleRows({k: widths.get(k, 0) for k in (
        "t", "receipt", "latency", "wait", "compute", "phase_prepare", "busy", "deadline_miss",
        "force_stale", *widths,
        *CYCLE_PHASES, *CycleProbe.FIELDS)},
        (last_k + 2) if last_k is not None else int(round(10.0 / period)))
    skipped = 0
    last_utime = None
    last_receipt = None  # the last status's receipt, perf_counter [s]
    idle_from = 0.0  # when the loop last went back to waiting, perf_counter [s]
    end = None
    x_input = controller.GetInputPort("estimated_state")
    publisher = diagram.GetSubsystemByName("command_publisher")
    pub_ctx = publisher.GetMyContextFromRoot(context)
    probe = CycleProbe()
    with StopFlag() as flag, probe, realtime_loop(realtime):
        say(f"control {arm.scenario.name}: waiting for {STATUS_CHANNEL} on "
            f"{lcm.get_lcm_url()}")
        wait_from = time.perf_counter()
        while end is None:
            if flag.event.is_set():
                end = "interrupted"
                break
            handle_until(lcm, time.perf_counter() + WAIT_MS / 1e3, realtime.spin_wait,
                         WAIT_MS)
            arrivals = clock.arrivals
            newest = max(arrivals, key=lambda a: a[1]) if arrivals else None
            if newest is None or (last_utime is not None and newest[1] <= last_utime):
                arrivals.clear()  # nothing, or an old status again
                now = time.perf_counter()
                limit = start_timeout_s if last_utime is None else status_timeout_s
                if now - wait_from > limit:
                    end = "status_timeout"
                    say(f"control: no status for {now - wait_from:.2f} s "
                        f"(--{'start' if last_utime is None else 'status'}-timeout "
                        f"{limit:g} s): stopping")
                continue
            # The cycle, from the status's receipt to the command's publish: nothing but
            # what u_k needs.
            probe.start()
            receipt, stamp = newest
            handled = time.perf_counter()
            arrival = receipt if last_receipt is None else _arrival(
                receipt, last_receipt + (stamp - last_utime) / US_PER_S, idle_from)
            context.SetTime(stamp / US_PER_S)
            diagram.ExecuteForcedEvents(context, publish=False)  # the newest messages
            start = time.perf_counter()
            x_input.Eval(cctx)  # the predictor's x^_{k+1} (cached for the update)
            predicted = time.perf_counter()
            cctx.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(cctx))
            computed = time.perf_counter()
            publisher.ForcedPublish(pub_ctx)  # u_k on IIWA_COMMAND, utime t_k
            sent = time.perf_counter()
            causes = probe.stop()
            if deferred:
                controller.prepare_next()  # RTI's preparation of u_{k+1}, u_k out
            prepared = time.perf_counter()
            # Bookkeeping, with the command out.
            skipped += sum(1 for a in arrivals
                           if last_utime is None or a[1] > last_utime) - 1
            arrivals.clear()
            last_utime, last_receipt, wait_from = stamp, receipt, prepared
            t = stamp / US_PER_S
            x = pick.get_output_port().Eval(pctx)  # the status's (q, v_est), not predicted
            f_time = decoder.GetOutputPort("timestamp").Eval(dctx)[0]
            busy = prepared - receipt
            rows.add(t=t, receipt=receipt, latency=sent - arrival, compute=computed - predicted,
                     wait=receipt - arrival,
                     phase_receive=handled - receipt, phase_messages=start - handled,
                     phase_predict=predicted - start, phase_publish=sent - computed,
                     phase_prepare=prepared - sent, busy=busy,
                     # the first answers the monitor-mode status: the robot's clock
                     # starts with it, no deadline (its latency: first_cycle_latency_s)
                     deadline_miss=float(rows.count > 0 and sent - arrival > period),
                     force_stale=float(round(f_time * US_PER_S) != stamp),
                     q=x[:n], v_est=x[n:],
                     f_measured=controller.GetInputPort("measured_force").Eval(cctx),
                     u=controller.GetOutputPort("u").Eval(cctx),
                     reference=controller.GetOutputPort("reference").Eval(cctx),
                     diagnostics=controller.GetOutputPort("diagnostics").Eval(cctx),
                     **causes)
            idle_from = time.perf_counter()
            if rows.count == 1:
                say("control: first status, commanding torques")
            if last_k is not None and stamp >= round(last_k * period * US_PER_S):
                end = "duration"
    log = _control_log(arm, rows.arrays())
    summary = _summary(arm, log, skipped, end, duration_s, lcm.get_lcm_url(), compensate,
                       realtime, deferred)
    return LcmControlResult(log, summary, diagram)


#: A status taken within this long [s] of the loop's return to waiting was already there.
RECEIPT_SLACK_S = 50e-6


def _arrival(receipt: float, due: float, idle_from: float) -> float:
    """When a status arrived [s, perf_counter]: its receipt, unless it was due (the last
    status's receipt plus the robot's clock between them: the station sends on its period)
    while the loop was still busy with the cycle before and was taken as soon as the loop
    waited again. Then it sat unseen in the socket, and its arrival is taken as its due
    time (at most its receipt)."""
    if due < idle_from and receipt - idle_from < RECEIPT_SLACK_S:
        return min(receipt, due)
    return receipt


#: The controller's own fields of the cycle log.
CONTROLLER_FIELDS = ("u", *REFERENCE, *DIAGNOSTIC_FIELDS.values())


def _control_log(arm: DeployArm, rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The cycle log with the in-process log's field names (controller's view: ``v`` is
    the reported v_est, ``f_contact`` the measured force, ``y`` = h(q))."""
    m = arm.m
    arr = dict(rows)
    ref, diag = arr.pop("reference"), arr.pop("diagnostics")
    receipt = arr.pop("receipt")
    log = arr | {
        "receipt_s": receipt - receipt[0] if len(receipt) else receipt,
        "v": arr["v_est"],
        "y": np.array([arm.robot.tool_position(q) for q in arr["q"]]).reshape(-1, m),
        "f_contact": arr["f_measured"],
    }
    for i, name in enumerate(REFERENCE):
        log[name] = ref[:, i]
    for column, name in DIAGNOSTIC_FIELDS.items():
        log[name] = diag[:, DIAGNOSTICS.index(column)]
    return log


def latency_stats(latency: np.ndarray) -> dict:
    """Median, 99th percentile and largest status-to-command latency [s]."""
    if not len(latency):
        return {"latency_median_s": None, "latency_p99_s": None, "latency_max_s": None}
    return {"latency_median_s": float(np.median(latency)),
            "latency_p99_s": float(np.percentile(latency, 99)),
            "latency_max_s": float(np.max(latency))}


def metrics_log(arm: DeployArm, log: dict, compensate: bool) -> dict:
    """The cycle log as the in-process log pairs it: with the delay compensation the plan
    made at t_{k-1} starts at t_k, so row t_k takes the measurement of t_k and the
    controller's fields (u, theta, ..., diagnostics) of t_{k-1} (rows without their
    predecessor dropped)."""
    if not compensate or len(log["t"]) < 2:
        return log
    k = np.round(log["t"] / arm.period).astype(int)
    rows = np.flatnonzero(np.isin(k - 1, k))
    prev = np.searchsorted(k, k[rows] - 1)
    measured = ("t", "q", "v", "v_est", "y", "f_contact", "f_measured")
    return {name: (v[rows] if name in measured else v[prev]) for name, v in log.items()
            if name in measured or name in CONTROLLER_FIELDS}


def cycle_causes(log: dict) -> dict:
    """How many cycles of a loop's log had page faults, were preempted or collected garbage
    (realtime.CycleProbe)."""
    return {"cycles_with_page_faults": int(np.sum(log["minor_faults"] + log["major_faults"]
                                                  > 0)),
            "cycles_with_major_faults": int(np.sum(log["major_faults"] > 0)),
            "cycles_preempted": int(np.sum(log["preemptions"] > 0)),
            "cycles_with_gc": int(np.sum(log["gc_s"] > 0))}


def _summary(arm: DeployArm, log: dict, skipped: int, end: str, duration_s, url,
             compensate: bool, realtime: RealtimeSettings, deferred: bool) -> dict:
    cycles = len(log["t"])
    aligned = metrics_log(arm, log, compensate)
    metrics = (arm.summarize(aligned) if len(aligned["t"]) >= 2
               else {"scenario": arm.scenario.name})
    misses = int(np.sum(log["deadline_miss"]))
    k = np.round(log["t"] / arm.period).astype(int)
    lost = int(k[-1] - k[0] + 1 - cycles - skipped) if cycles else 0
    fallbacks = metrics.get("fallbacks") or 0
    if end == "interrupted":
        status = "interrupted"
    elif cycles == 0:
        status = "failed: no status arrived"
    elif (end == "status_timeout" and duration_s is not None
          and log["t"][-1] < duration_s - (LOST_TAIL_PERIODS + 1) * arm.period - 1e-9):
        status = (f"failed: the status stopped at t = {log['t'][-1]:.3f} s, before "
                  f"--duration {duration_s:g} s")
    elif misses or fallbacks:
        status = f"degraded: {misses} deadline misses, {fallbacks} NMPC fallbacks"
    else:
        status = "ok"
    return metrics | {
        "role": "control",
        "status": status,
        "end": end,
        "lcm_url": url,
        "cycles": cycles,
        "deadline_misses": misses,
        **latency_stats(log["latency"][1:]),
        "first_cycle_latency_s": float(log["latency"][0]) if cycles else None,
        "compute_median_s": float(np.median(log["compute"])) if cycles else None,
        "compute_max_s": float(np.max(log["compute"])) if cycles else None,
        "preparation_after_command": deferred,
        "preparation_median_s": float(np.median(log["phase_prepare"])) if cycles else None,
        "busy_p99_s": float(np.percentile(log["busy"][1:], 99)) if cycles > 1 else None,
        # cycles whose work (command and preparation) took over a period from the status,
        # and statuses that waited for the cycle before theirs to end
        "overruns": int(np.sum(log["busy"][1:] > arm.period)),
        "statuses_waited": int(np.sum(log["wait"] > 0.0)),
        "skipped_status": skipped,
        # statuses of periods between the first and the last that never arrived (UDP:
        # lost in transit, or discarded by LCM's subscription queue while this process
        # was starved of CPU)
        "lost_status": lost,
        "stale_force_samples": int(np.sum(log["force_stale"])),
        "delay_compensation": compensate,
        "realtime": realtime.as_dict(),
        **cycle_causes(log),
        "metrics_view": "the controller's: v = reported v_est, f_contact = measured force",
    }
