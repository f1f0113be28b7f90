"""``mpfc-drake hardware-sim`` and ``mpfc-drake control --lcm``: the station and the
controller in two processes over LCM (docs/deployment.md)."""

from __future__ import annotations

import argparse
import sys
from types import SimpleNamespace

from mpfc_drake.config import ConfigError, load_any_scenario, set_duration
from mpfc_drake.deploy.realtime import RealtimeSettings, parse_cpu, setup_realtime

#: Exit codes: 0 ok or degraded (a warning says why), 1 failed, 130 interrupted.
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


def _finish(summary: dict, scenario, out, overwrite: bool, log: dict) -> int:
    from mpfc_drake.runner import dumps_summary, save_result

    if out is not None:
        save_result(SimpleNamespace(log=log, summary=summary), scenario, out,
                    overwrite=overwrite)
        print(f"wrote {out}", file=sys.stderr)
    print(dumps_summary(summary))
    status = summary["status"]
    if status == "interrupted":
        return EXIT_INTERRUPTED
    if status.startswith("failed"):
        print(f"error: {status}", file=sys.stderr)
        return EXIT_FAILED
    if status != "ok":
        print(f"warning: {status}", file=sys.stderr)
    return 0


def _load(args) -> tuple[object, RealtimeSettings]:
    """The scenario and the process's real-time settings (applied to it now)."""
    from mpfc_drake.runner import check_out_dir

    scenario = load_any_scenario(args.scenario, args.set or [])
    set_duration(scenario, args.duration)
    if args.out is not None:
        check_out_dir(args.out, args.overwrite)  # before any work
    settings = realtime_settings(args)
    setup_realtime(settings)
    return scenario, settings


def realtime_settings(args) -> RealtimeSettings:
    """The process's real-time settings from its options (``--cpu auto``: the sub-command's
    ``auto_cpu``)."""
    return RealtimeSettings(args.rt_priority,
                            parse_cpu(args.cpu, args.auto_cpu, args.rt_priority),
                            args.lock_memory, args.gc_in_loop, args.wait == "spin")


def _cmd_hardware_sim(args) -> int:
    from mpfc_drake.deploy.arm import deploy_arm
    from mpfc_drake.deploy.hardware_sim import run_hardware_sim
    from mpfc_drake.deploy.transport import TransportFaults

    faults = TransportFaults(args.drop_rate, args.latency_ms * 1e-3, args.jitter_ms * 1e-3,
                             args.burst_rate, args.burst_length, args.fault_seed)
    if args.start_timeout <= 0.0:
        raise ConfigError(f"--start-timeout: must be > 0 s, got {args.start_timeout}")
    scenario, settings = _load(args)
    arm = deploy_arm(scenario)
    result = run_hardware_sim(scenario, None, args.lcm_url, faults, args.watchdog_ms * 1e-3,
                              args.start_timeout, arm=arm, realtime=settings)
    return _finish(result.summary, arm.scenario, args.out, args.overwrite, result.log)


def _cmd_control(args) -> int:
    from mpfc_drake.deploy.control import run_lcm_control

    if not args.lcm:
        raise ConfigError("control: needs --lcm (the in-process run is `mpfc-drake "
                          "simulate`)")
    scenario, settings = _load(args)
    result = run_lcm_control(scenario, args.duration, args.lcm_url, args.status_timeout,
                             args.start_timeout, compensate=not args.no_delay_compensation,
                             realtime=settings,
                             prepare_after_command=not args.prepare_in_cycle)
    return _finish(result.summary, scenario, args.out, args.overwrite, result.log)


def _common(p) -> None:
    p.add_argument("scenario", help="a name from `mpfc-drake list` or a .yaml file")
    p.add_argument("--duration", type=float, default=None,
                   help="the robot's clock time to run [s] (default: the scenario's)")
    p.add_argument("--lcm-url", default=None,
                   help="LCM URL, e.g. udpm://239.241.129.92:20185?ttl=0 (default: Drake's)")
    p.add_argument("--out", default=None, help="write log.npz and summary.json into DIR")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing non-empty --out folder whole")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key, value parsed as YAML (repeatable)")
    p.add_argument("--start-timeout", type=float, default=120.0,
                   help="wait this long for the other side's first message [s] (default 120)")
    p.add_argument("--rt-priority", type=int, default=0,
                   help="run under SCHED_FIFO at this priority, 1-99, as a robot's control "
                        "loop does (needs root or CAP_SYS_NICE; default 0: off)")
    p.add_argument("--cpu", default="auto",
                   help="run on this one CPU only: a number, any, or auto (default: with "
                        "--rt-priority, control on the first CPU, hardware-sim on any; "
                        "without, any)")
    p.add_argument("--lock-memory", action=argparse.BooleanOptionalAction, default=False,
                   help="mlockall the process, its heap prefaulted, before the loop (needs "
                        "root or CAP_IPC_LOCK; default off)")
    p.add_argument("--gc-in-loop", action=argparse.BooleanOptionalAction, default=True,
                   help="let Python's garbage collector run inside the loop (default on; "
                        "off: collected once after it)")
    p.add_argument("--wait", choices=("block", "spin"), default="block",
                   help="wait for the next message or period blocking in the kernel "
                        "(default) or polling with sched_yield (keeps the CPU awake)")


#: hardware-sim's transport faults (deploy/transport.py TransportFaults): option, type, help.
TRANSPORT_FAULT_OPTIONS = (
    ("--drop-rate", float, "share of messages lost each way [0, 1]"),
    ("--latency-ms", float, "added delay of every command [ms]"),
    ("--jitter-ms", float, "added uniform delay in [0, J] of every command [ms]"),
    ("--burst-rate", float, "chance a period starts a burst of losses [0, 1]"),
    ("--burst-length", int, "periods a burst loses every message"),
)


def add_deploy_parsers(sub) -> None:
    """Register ``hardware-sim`` and ``control`` on the CLI's sub-parsers. ``auto_cpu``:
    ``--cpu auto`` under --rt-priority, the controller on the first CPU, the station where
    the scheduler puts it (docs/deployment.md, "Real-time setup": pinning the controller
    removed its deadline misses, pinning the station as well did not help)."""
    p = sub.add_parser("hardware-sim", help="the station as a robot over LCM",
                       description="The simulated station in a process of its own, at wall "
                       "clock, over LCM (lcmt_iiwa_status / lcmt_iiwa_command, "
                       "lcmt_force_torque), with the FRI's watchdog (docs/deployment.md).")
    _common(p)
    p.add_argument("--watchdog-ms", type=float, default=20.0,
                   help="brake and hold when no fresh command for this long [ms] (default 20)")
    for flag, kind, text in TRANSPORT_FAULT_OPTIONS:
        p.add_argument(flag, type=kind, default=kind(0), help="fault: " + text)
    p.add_argument("--fault-seed", type=int, default=0, help="the faults' random seed")
    p.set_defaults(func=_cmd_hardware_sim, auto_cpu=None)

    p = sub.add_parser("control", help="the NMPC against a robot over LCM",
                       description="The scenario's NMPC against a robot (or hardware-sim) "
                       "over LCM, paced by its status (docs/deployment.md).")
    _common(p)
    p.add_argument("--lcm", action="store_true", help="talk to the robot over LCM")
    p.add_argument("--status-timeout", type=float, default=1.0,
                   help="stop when no status has arrived for this long [s] (default 1)")
    p.add_argument("--no-delay-compensation", action="store_true",
                   help="feed the NMPC the raw status, not the state one period ahead "
                        "(docs/deployment.md: unstable on both arms)")
    p.add_argument("--prepare-in-cycle", action="store_true",
                   help="prepare the next sample's QP before sending the command, not "
                        "after it (the same numbers, a longer status-to-command latency)")
    p.set_defaults(func=_cmd_control, auto_cpu=0)
