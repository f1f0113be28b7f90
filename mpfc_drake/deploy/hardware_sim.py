"""The simulated station in a process of its own, speaking LCM as the robot does through
drake-iiwa-driver and the KUKA FRI (thesis Sec. 5.2, Fig. 5.14; after Drake's
examples/hardware_sim).

Each period k (t_k = k delta, from the integer k), paced at wall clock (target real-time
rate 1):

1. the Simulator advances the station to t_k with the torque of [t_{k-1}, t_k) held, and
   its samplers (velocity estimator, force sensor) latch their samples of t_k;
2. the station waits, handling arriving commands, until one period after it sent the
   status of t_{k-1} (the FRI's cycle: the command is due within it); as soon as the
   command that answers the status of t_{k-1} is usable, the station chooses its torque
   (the velocity guard below) and encodes the status of t_k, so that at the due time only
   the publish is left;
3. that command is applied on [t_k, t_{k+1}), the station adding g(q) (5.1), as the FRI
   does (a command answering status k cannot act before t_{k+1}: one period of transport);
4. the force sample and the status of t_k are published (messages.py).

A period without its command brakes: a command is *missing* at period k when none
answering status k-1 has arrived by then, and the station then applies the brake-and-hold
torque (DeployArm.brake_torque: the torque under which every joint loses a share of its q'
in the period against the arm's dynamics and the contact, g(q) added) for that period,
never an older command (a torque held one period too long on the light wrist joints adds
q' of the order of their bound); a command that arrives after its period is *late* and
discarded. The status reports the torque applied (joint_torque_commanded), so the
controller's delay compensation knows it. The watchdog: once no fresh command has arrived
for ``watchdog_s``, the station says so on stderr and counts an engagement (it keeps
braking); a fresh command lifts it. Before the first command the station holds the same
way at rest (the FRI's monitor mode) and its clock waits: it publishes the status of t_0
until a controller answers (``start_timeout_s``).

The velocity guard (the robot controller's joint-speed monitoring): a fresh command whose
one-period prediction (an RK4 step of (5.1) with the velocity terms and the station's
contact law, deploy/velocity_guard.py) takes some |q'_i| beyond its target, just inside its
bound, is pulled towards the brake just enough to keep every target
(DeployArm.velocity_limited; counted, ``velocity_guard_periods``). The station's plant has
no contacts among its own links (lwr7.robot.exclude_self_collisions).

When the station itself overruns a period (a loaded machine), its clock slips: the next
status goes out a period after this one, not sooner (counted, ``station_overruns``), so
the controller always has its whole period; ``real_time_rate`` says how far it slipped.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from mpfc_drake.config import ConfigError
from mpfc_drake.deploy.arm import DeployArm, deploy_arm
from mpfc_drake.deploy.messages import (
    COMMAND_CHANNEL,
    FORCE_CHANNEL,
    STATUS_CHANNEL,
    US_PER_S,
    decode_command,
    encode_force,
    encode_status,
)
from mpfc_drake.deploy.realtime import (
    CycleProbe,
    CycleRows,
    RealtimeSettings,
    realtime_loop,
)
from mpfc_drake.deploy.transport import FaultyLink, TransportFaults
from mpfc_drake.interrupts import install_handlers, restore_handlers

#: The default watchdog time [s]: 20 ms without a fresh command brakes the arm.
DEFAULT_WATCHDOG_S = 0.02
#: The station's polling step in the last 1.5 ms before a status goes out [s].
POLL_S = 2e-4
#: How long the station waits for a controller's first command [s] (a first run compiles
#: the seven-joint controller's model: about 30 s).
DEFAULT_START_TIMEOUT_S = 120.0


@dataclass
class HardwareSimResult:
    """The station's log (one row a period, t_k = k delta) and its summary."""

    log: dict[str, np.ndarray]
    summary: dict
    arm: DeployArm = field(repr=False)


class StopFlag:
    """Set by SIGINT / SIGTERM while active (in the main thread): the loop ends at the
    period's end, its log kept."""

    def __init__(self):
        self.event = threading.Event()
        self._previous: dict = {}

    def __enter__(self):
        self._previous = install_handlers((signal.SIGINT, signal.SIGTERM), self._handler)
        return self

    def _handler(self, signum, frame) -> None:
        self.event.set()

    def __exit__(self, *exc):
        restore_handlers(self._previous)
        return False


def check_lcm(lcm_url: str | None, key: str = "--lcm-url") -> DrakeLcm:
    """A DrakeLcm on ``lcm_url`` (Drake's default when None), or ConfigError."""
    if lcm_url is not None and not lcm_url.startswith(("udpm://", "memq://")):
        raise ConfigError(f"{key}: must be an LCM URL udpm://GROUP:PORT?ttl=0 (or memq://), "
                          f"got {lcm_url!r}")
    try:
        return DrakeLcm(lcm_url) if lcm_url is not None else DrakeLcm()
    except RuntimeError as e:
        raise ConfigError(f"{key}: cannot open {lcm_url!r} ({e})") from None


class _CommandInbox:
    """The commands that arrived, each usable after its transport delay (FaultyLink)."""

    def __init__(self, arm: DeployArm, link: FaultyLink):
        self.arm, self.link = arm, link
        # (usable wall time [s], the period k of the status answered, u)
        self.pending: list[tuple[float, int, np.ndarray]] = []
        self.received = 0
        self.refused = 0
        # filled by the station: status k's send time (perf_counter [s], NaN: not sent)
        self.sent_at = np.zeros(0)
        self._round_trips = np.zeros(0)  # status sent -> its command arrived [s]
        self._trips = 0

    def expect(self, periods: int) -> None:
        """Make room, before the loop, for ``periods`` periods' send times and round
        trips."""
        self.sent_at = np.full(periods, np.nan)
        self._round_trips = np.full(periods, np.nan)

    @property
    def round_trips(self) -> list[float]:
        return self._round_trips[:self._trips].tolist()

    def __call__(self, data: bytes) -> None:
        from drake import lcmt_iiwa_command

        now = time.perf_counter()
        u = decode_command(self.arm, lcmt_iiwa_command.decode(data))
        if u is None:
            self.refused += 1
            return
        delay = self.link.command_delay_s()
        if delay is None:
            return
        self.received += 1
        # the status's period from its echoed utime (rounded: a driver may truncate t*1e6)
        k = int(round(lcmt_iiwa_command.decode(data).utime / (self.arm.period * US_PER_S)))
        if (0 <= k < len(self.sent_at) and self._trips < len(self._round_trips)
                and self.sent_at[k] == self.sent_at[k]):  # sent: the round trip as the
            self._round_trips[self._trips] = now + delay - self.sent_at[k]  # robot sees it
            self._trips += 1
        self.pending.append((now + delay, k, u))

    def fresh(self, now: float, k: int) -> tuple[float, int, np.ndarray] | None:
        """A usable command answering the status of period ``k``, left in place, or None."""
        for c in self.pending:
            if c[1] == k and c[0] <= now:
                return c
        return None

    def newest(self, now: float, latest: int) -> tuple[int, np.ndarray] | None:
        """The newest usable command answering the status of a period at or before
        ``latest`` (removed with the older ones), or None."""
        usable = [c for c in self.pending if c[0] <= now and c[1] <= latest]
        if not usable:
            return None
        best = max(usable, key=lambda c: c[1])
        self.pending = [c for c in self.pending if c not in usable]
        return best[1], best[2]


def wait_until(lcm: DrakeLcm, deadline: float, spin: bool = False,
               on_messages: Callable[[], None] | None = None) -> bool:
    """Handle arriving messages until the wall time ``deadline`` (perf_counter [s]),
    calling ``on_messages`` after each batch; True if it had already passed (the station
    overran its period). ``spin``: poll with sched_yield in between instead of blocking."""

    def handle(timeout_ms: int) -> None:
        if lcm.HandleSubscriptions(timeout_ms) and on_messages is not None:
            on_messages()

    if time.perf_counter() > deadline + 1e-4:
        handle(0)
        return True
    while (remaining := deadline - time.perf_counter()) > 0.0:
        if spin:
            handle(0)
            os.sched_yield()
        elif remaining > 1.5e-3:  # wakes at a message: its arrival time is when it came
            handle(int(remaining * 1e3) - 1)
        else:  # the last stretch in short sleeps, polling (a 1 ms wait could overshoot)
            handle(0)  # (on_messages may take a while: the sleep is what is left after it)
            if (left := deadline - time.perf_counter()) > 0.0:
                time.sleep(min(left, POLL_S))
    handle(0)
    return False


def _make_simulator(arm: DeployArm) -> tuple[Simulator, object]:
    station = arm.station
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort("u").FixValue(context, np.zeros(arm.n))
    if arm.scenario.simulation.plant.time_step == 0.0:
        ApplySimulatorConfig(arm.scenario.simulation.simulator_config(), simulator)
    simulator.Initialize()
    return simulator, context


def run_hardware_sim(scenario, duration_s: float | None = None, lcm_url: str | None = None,
                     faults: TransportFaults | None = None,
                     watchdog_s: float = DEFAULT_WATCHDOG_S,
                     start_timeout_s: float = DEFAULT_START_TIMEOUT_S,
                     say: Callable[[str], None] | None = None,
                     arm: DeployArm | None = None,
                     realtime: RealtimeSettings | None = None) -> HardwareSimResult:
    """Run the station of ``scenario`` for ``duration_s`` [s] of its clock (default: the
    scenario's) against whatever controller answers on ``lcm_url`` (module docstring).
    ``say``: where the watchdog's and the start's messages go (default stderr);
    ``realtime``: the loop's memory lock, garbage collector and wait (its CPU and priority
    are the caller's, realtime.setup_realtime)."""
    realtime = RealtimeSettings() if realtime is None else realtime
    say = say or (lambda text: print(text, file=sys.stderr, flush=True))
    if not (np.isfinite(watchdog_s) and watchdog_s > 0.0):
        raise ConfigError(f"--watchdog-ms: must be > 0, got {watchdog_s * 1e3:g}")
    arm = deploy_arm(scenario) if arm is None else arm
    faults = TransportFaults() if faults is None else faults
    period = arm.period
    duration_s = arm.scenario.duration_s if duration_s is None else duration_s
    steps = int(round(duration_s / period))
    if steps < 1:
        raise ConfigError(f"--duration: must be at least one period ({period} s), "
                          f"got {duration_s}")
    lcm = check_lcm(lcm_url)
    link = FaultyLink(faults)
    inbox = _CommandInbox(arm, link)
    lcm.Subscribe(COMMAND_CHANNEL, inbox)
    simulator, context = _make_simulator(arm)
    station = arm.station
    ports = {name: station.GetOutputPort(name) for name in
             ("state", "estimated_state", "measured_force", "contact_force", "tool_position")}
    u_port = station.GetInputPort("u")
    n = arm.n
    m = arm.m
    rows = CycleRows({"t": 0, "q": n, "v": n, "v_est": n, "y": m, "f_contact": m,
                      "f_measured": m, "u": n, "command_age": 0, "watchdog": 0, "fresh": 0,
                      "velocity_guard": 0, "send_late": 0, "wake_late": 0, "advance": 0,
                      "command": 0, "prepared": 0,
                      **dict.fromkeys(CycleProbe.FIELDS, 0)}, steps)
    counts = {"missing": 0, "late": 0, "watchdog_engagements": 0, "watchdog_periods": 0,
              "overruns": 0, "velocity_guard": 0}
    stop, why = False, None
    wall, rate = 0.0, None

    inbox.expect(steps + 2)
    sent_at = inbox.sent_at

    def encode(t: float, u: np.ndarray) -> tuple[bytes, bytes]:
        """The force sample and the status of t_k, the station's state at t_k, u applied."""
        x = ports["state"].Eval(context)
        q = x[:n]
        x_est = ports["estimated_state"].Eval(context)
        f = ports["measured_force"].Eval(context)
        J = arm.robot.tool_jacobian(q)
        tau_ext = J.T @ ports["contact_force"].Eval(context)  # J^T f, the contact's torque
        return (encode_force(arm, t, f).encode(),
                encode_status(arm, t, q, x_est[n:], u, u + arm.robot.gravity(q),  # (5.1)
                              tau_ext).encode())

    def publish(t: float, messages: tuple[bytes, bytes]) -> None:
        lcm.Publish(FORCE_CHANNEL, messages[0])
        sent_at[int(round(t / period))] = time.perf_counter()
        lcm.Publish(STATUS_CHANNEL, messages[1])

    # The fresh command's torque and the status that reports it, prepared as soon as the
    # command is usable within the wait (the status then goes out at its due time, not a
    # guard's computation later): (the command's u, the torque to apply, guarded, messages).
    prepared: list = [None]

    def prepare(t: float, expected: int, q: np.ndarray, v: np.ndarray) -> None:
        if prepared[0] is None and (c := inbox.fresh(time.perf_counter(), expected)):
            u, guarded = arm.velocity_limited(q, v, c[2], t)  # the velocity guard
            prepared[0] = (c[2], u, guarded, encode(t, u))

    x0 = ports["state"].Eval(context)  # the guard built and run once before the loop
    arm.velocity_limited(x0[:n], x0[n:], np.zeros(n), 0.0)  # (built on first use: 3 ms)
    probe = CycleProbe()
    with StopFlag() as flag, probe, realtime_loop(realtime):
        # Monitor mode: the status of t_0 until a controller answers it.
        say(f"hardware-sim {arm.scenario.name}: waiting for a controller on "
            f"{lcm.get_lcm_url()}")
        deadline = time.perf_counter() + start_timeout_s
        zero = np.zeros(n)
        simulator.AdvancePendingEvents()  # the samplers' values of t_0 in the status
        while not inbox.pending and not flag.event.is_set():
            if time.perf_counter() > deadline:
                why = f"no controller answered within {start_timeout_s:g} s"
                break
            publish(0.0, encode(0.0, zero))
            lcm.HandleSubscriptions(int(period * 1e3) or 1)
        if why is None and not flag.event.is_set():
            say("hardware-sim: controller connected, command mode")
            for i, c in enumerate(inbox.pending):  # the first answer: usable from t_1
                inbox.pending[i] = (0.0, c[1], c[2])
            wall0 = time.perf_counter()
            deadline = wall0  # the wall time the status of t_k goes out at
            last_k, last_u, engaged, started = None, None, False, False
            for k in range(steps + 1):
                t = k * period
                began = time.perf_counter()
                if k:
                    simulator.AdvanceTo(t)
                simulator.AdvancePendingEvents()  # the samplers' values of t_k
                advanced = time.perf_counter()
                if flag.event.is_set():
                    stop = True
                    break
                link.next_period()
                expected = k - 1  # the status a command due now answers
                x_now = ports["state"].Eval(context)
                q_now, v = x_now[:n], x_now[n:]
                prepared[0] = None
                arm.guard.prepare(t, q_now, v)  # the guard's command-free part, ahead
                overran = wait_until(lcm, deadline, realtime.spin_wait,
                                     functools.partial(prepare, t, expected, q_now, v))
                probe.start()
                woke = time.perf_counter()
                counts["overruns"] += bool(overran and k)
                newest = inbox.newest(time.perf_counter(), expected)
                fresh = newest is not None and newest[0] == expected
                if newest is not None and not fresh:
                    counts["late"] += 1  # answers an older status: discarded
                if fresh:
                    last_k, last_u = newest
                    started = True
                elif k and started:
                    counts["missing"] += 1
                age = np.inf if last_k is None else (k - 1 - last_k) * period
                ready = prepared[0] if fresh and prepared[0] is not None \
                    and prepared[0][0] is last_u else None
                if fresh:
                    if engaged:
                        say(f"hardware-sim: commands resumed at t = {t:.3f} s")
                    engaged = False
                    if ready is not None:
                        u, guarded = ready[1], ready[2]
                    else:
                        u, guarded = arm.velocity_limited(q_now, v, last_u, t)  # the guard
                    counts["velocity_guard"] += guarded
                else:  # brake and hold with damping: never a stale torque
                    guarded = False
                    u = arm.brake_torque(q_now, v, t)
                    if started and age > watchdog_s - 1e-9:
                        counts["watchdog_periods"] += 1
                        if not engaged:
                            counts["watchdog_engagements"] += 1
                            say(f"hardware-sim: watchdog at t = {t:.3f} s: no fresh command "
                                f"for {age * 1e3:.1f} ms >= {watchdog_s * 1e3:g} ms; "
                                "braking, holding with damping")
                        engaged = True
                u_port.FixValue(context, u)
                if k < steps:
                    commanded = time.perf_counter()
                    if link.status_passes():
                        publish(t, ready[3] if ready is not None else encode(t, u))
                    sent = time.perf_counter()
                    causes = probe.stop()
                    # Bookkeeping, with the status out.
                    x = ports["state"].Eval(context)
                    rows.add(t=t, q=x[:n], v=x[n:],
                             v_est=ports["estimated_state"].Eval(context)[n:],
                             y=ports["tool_position"].Eval(context),
                             f_contact=ports["contact_force"].Eval(context),
                             f_measured=ports["measured_force"].Eval(context), u=u,
                             command_age=age, watchdog=float(engaged), fresh=float(fresh),
                             velocity_guard=float(guarded), send_late=sent - deadline,
                             wake_late=woke - deadline, prepared=float(ready is not None),
                             advance=advanced - began, command=commanded - woke, **causes)
                    # The next status a period after this one; an overrun of the station
                    # itself slips its clock instead of squeezing the next periods.
                    deadline = (time.perf_counter() if overran else deadline) + period
            wall = time.perf_counter() - wall0
            rate = (k * period) / wall if wall > 0 else None
    log = rows.arrays()
    if why is not None:
        status = f"failed: {why}"
    elif stop or flag.event.is_set():
        status = "interrupted"
    elif counts["watchdog_engagements"] or counts["missing"]:
        status = (f"degraded: {counts['missing']} missing commands, "
                  f"{counts['watchdog_engagements']} watchdog engagements")
    else:
        status = "ok"
    summary = _summary(arm, log, counts, inbox, link, faults, watchdog_s, status, wall, rate,
                       lcm.get_lcm_url(), steps) | {"realtime": realtime.as_dict()}
    return HardwareSimResult(log, summary, arm)


def _stats(x) -> dict:
    """median, p99 and max of ``x``, a list or an array (None when empty)."""
    if not len(x):
        return {"median": None, "p99": None, "max": None}
    a = np.asarray(x)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(np.max(a))}


def bounds_ratios(arm: DeployArm, log: dict) -> dict:
    """The largest |q| / q_bound, |q'| / q'_bound, |u| / u_bound over the log (<= 1 keeps
    the bound; None for an empty log)."""
    if not len(log["t"]):
        return {"max_abs_q_over_bound": None, "max_abs_v_over_bound": None,
                "max_abs_u_over_bound": None}
    return {"max_abs_q_over_bound": float(np.max(np.abs(log["q"]) / arm.q_bound)),
            "max_abs_v_over_bound": float(np.max(np.abs(log["v"]) / arm.v_bound)),
            "max_abs_u_over_bound": float(np.max(np.abs(log["u"]) / arm.u_bound))}


def _summary(arm, log, counts, inbox, link, faults, watchdog_s, status, wall, rate, url,
             steps) -> dict:
    periods = len(log["t"])
    return {
        "scenario": arm.scenario.name,
        "role": "hardware-sim",
        "status": status,
        "arm_joints": [j + 1 for j in arm.joints],
        "period_s": arm.period,
        "steps_requested": steps,
        "periods": periods,
        "duration_s": periods * arm.period,
        "lcm_url": url,
        "commands_received": inbox.received,
        "commands_refused": inbox.refused,
        "missing_commands": counts["missing"],
        "late_commands": counts["late"],
        "watchdog_s": watchdog_s,
        "watchdog_engagements": counts["watchdog_engagements"],
        "watchdog_periods": counts["watchdog_periods"],
        "velocity_guard_periods": counts["velocity_guard"],
        "status_dropped": link.dropped_status,
        "commands_dropped": link.dropped_commands,
        "burst_periods": link.burst_periods,
        "faults": faults.as_dict(),
        **bounds_ratios(arm, log),
        "braked_at_end": bool(periods and log["watchdog"][-1] > 0.5),
        "final_speed_rad_per_s": float(np.max(np.abs(log["v"][-1]))) if periods else None,
        "station_overruns": counts["overruns"],
        **{f"round_trip_{name}_s": value for name, value in _stats(inbox.round_trips).items()},
        # how late each status went out after its due time [s]
        **{f"send_late_{name}_s": value
           for name, value in _stats(log["send_late"]).items()},
        "wall_time_s": wall,
        "real_time_rate": rate,
    }
