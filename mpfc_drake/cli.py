"""The mpfc-drake command line: simulate, list, diagram, report, sweep, campaign,
monte-carlo, identify, compare, safety, hardware-sim, control (mpfc-drake COMMAND --help
for each)."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path as FsPath

from mpfc_drake.config import (
    ConfigError,
    load_any_scenario,
    scenario_names,
    set_duration,
)

#: File types ``diagram --out`` writes (.dot as text, the others rendered by Graphviz).
DIAGRAM_SUFFIXES = (".dot", ".png", ".svg", ".pdf")
#: Exit code of a run stopped by SIGINT (128 + SIGINT, the shell's convention; SIGTERM 143,
#: SIGHUP 129).
EXIT_INTERRUPTED = 130
#: The sub-commands other modules register, in --help's order: (module, its parser adder,
#: optional: left out when an import it needs is missing).
SUBCOMMAND_PARSERS = (
    ("mpfc_drake.sweep", "add_sweep_parser", True),
    ("mpfc_drake.campaign", "add_campaign_parser", False),
    ("mpfc_drake.monte_carlo", "add_monte_carlo_parser", False),
    ("mpfc_drake.identify", "add_identify_parser", False),
    ("mpfc_drake.compare", "add_compare_parser", False),
    ("mpfc_drake.safety.cli", "add_safety_parser", True),
    ("mpfc_drake.deploy.cli", "add_deploy_parsers", False),
)


def _cmd_list(args) -> int:
    from mpfc_drake.config import resolve_scenario_path
    from mpfc_drake.config.loader import load_yaml  # (Drake's schema tags: randomization)

    for name in scenario_names():
        data = load_yaml(resolve_scenario_path(name).read_text(), name) or {}
        print(f"{name:28s} {data.get('description', '')}")
    return 0


def _say(text: str) -> None:
    """A line on stderr; a terminal gone (SIGHUP) loses the line, not the exit code."""
    try:
        print(text, file=sys.stderr)
    except OSError:
        pass


def _cmd_simulate(args) -> int:
    """One run of either arm (its stack: mpfc_drake.stack), written whole into --out
    (runner.save_result) with its figures. SIGINT, SIGTERM
    and SIGHUP end the run at a step with its log so far written, and wait while the run is
    written (exit 130, 143, 129); --out is locked for the run (out_dir.lock_out_dir)."""
    from mpfc_drake.interrupts import RUN_SIGNALS, InterruptSignals, exit_code
    from mpfc_drake.out_dir import lock_out_dir
    from mpfc_drake.runner import check_out_dir, dumps_summary, save_result
    from mpfc_drake.stack import stack_of

    scenario = load_any_scenario(args.scenario, args.set or [])
    stack = stack_of(scenario)
    set_duration(scenario, args.duration)
    check_out_dir(args.out, args.overwrite)  # before any work: an output error loses nothing
    with InterruptSignals(RUN_SIGNALS, defer_after_run=True) as signals, \
            lock_out_dir(args.out):
        check_out_dir(args.out, args.overwrite)  # again, under the lock
        meshcat = None
        if args.meshcat:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
        progress = sys.stderr.isatty() or args.progress
        parts = stack.build(scenario, meshcat)  # bad input stops here, before any output
        result = stack.simulate(scenario, parts, progress)

        def figures(folder) -> None:
            stack.write_figures(result.log, scenario, folder, result.parts)

        extra = {}
        if meshcat is not None:
            extra["meshcat.html"] = meshcat.StaticHtml().encode()
        writers = [figures] if args.plot and len(result.log["t"]) >= 2 else []
        out = save_result(result, scenario, args.out, extra, writers, overwrite=args.overwrite)
    try:
        print(dumps_summary(result.summary))
    except OSError:
        pass
    if result.summary.get("status") == "degraded":
        _say(f"warning: degraded run: {'; '.join(result.summary.get('reasons', []))}")
    if result.summary.get("interrupted"):
        t = float(result.log["t"][-1]) if len(result.log["t"]) else 0.0
        name = f" ({signals.signum.name})" if signals.signum is not None else ""
        _say(f"interrupted at t = {t:.3f} s{name}: wrote the log so far to {out}")
        return exit_code(signals.signum) if signals.signum is not None else EXIT_INTERRUPTED
    if signals.signum is not None:  # after the run: deferred until it was written
        _say(f"interrupted ({signals.signum.name}) while writing the finished run: wrote the "
             f"whole run to {out}")
        return exit_code(signals.signum)
    _say(f"wrote {out}")
    return 0


def _cmd_diagram(args) -> int:
    out = FsPath(args.out)
    if out.suffix.lower() not in DIAGRAM_SUFFIXES:
        raise ConfigError(f"--out: must end in {' | '.join(DIAGRAM_SUFFIXES)}, got {args.out!r}")
    if out.is_dir():
        raise ConfigError(f"--out: must be a file name, got the folder {args.out}")
    from mpfc_drake.stack import stack_of

    scenario = load_any_scenario(args.scenario, args.set or [])
    parts = stack_of(scenario).build(scenario)
    dot = parts.diagram.GetGraphvizString(max_depth=1)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"--out: cannot create {out.parent} ({e.strerror})") from None
    if out.suffix == ".dot":
        data = dot.encode()
    else:
        import pydot

        (graph,) = pydot.graph_from_dot_data(dot)
        fmt = out.suffix.lstrip(".").lower()
        try:
            data = graph.create(format=fmt)
        except FileNotFoundError:
            raise ConfigError("--out: rendering needs Graphviz's `dot` (apt-get install "
                              "graphviz); or give a .dot file name") from None
    try:
        out.write_bytes(data)
    except OSError as e:
        raise ConfigError(f"--out: cannot write {args.out} ({e.strerror})") from None
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _cmd_report(args) -> int:
    from mpfc_drake.report import write_report

    print(f"wrote {write_report(args.run_dir, args.out)}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mpfc-drake", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("simulate", help="simulate a scenario, write log.npz and summary.json")
    p.add_argument("scenario", help="a name from `mpfc-drake list` or a path to a .yaml file")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key, value parsed as YAML (repeatable)")
    p.add_argument("--out", default="out/run", help="output folder (default out/run)")
    p.add_argument("--plot", action="store_true", help="write PNG figures like the thesis's")
    p.add_argument("--meshcat", action="store_true",
                   help="show the task in Meshcat (live) and save the recording as "
                        "DIR/meshcat.html")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing non-empty --out folder whole")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("list", help="list the scenarios in diagrams/")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("diagram", help="render a scenario's Drake diagram with Graphviz")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--out", required=True, help="FILE.png / .svg / .pdf / .dot")
    p.set_defaults(func=_cmd_diagram)

    p = sub.add_parser("report", help="write one self-contained HTML page of a run folder")
    p.add_argument("run_dir", help="a folder written by `simulate --out DIR`")
    p.add_argument("--out", default=None, help="the page (default RUN_DIR/report.html)")
    p.set_defaults(func=_cmd_report)

    for module, add_parser, optional in SUBCOMMAND_PARSERS:
        try:
            getattr(importlib.import_module(module), add_parser)(sub)
        except ImportError:
            if not optional:
                raise
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # also a signal before a run started (interrupts.Interrupted)
        signum = getattr(e, "signum", None)
        _say("interrupted" + (f" ({signum.name})" if signum is not None else ""))
        return 128 + int(signum) if signum is not None else EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
