"""The ``mpfc-drake`` command line: simulate, list, diagram, sweep, identify, safety."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path as FsPath

from mpfc_drake.config import ConfigError, load_scenario, scenario_names


def _cmd_list(args) -> int:
    import yaml

    from mpfc_drake.config import resolve_scenario_path

    for name in scenario_names():
        data = yaml.safe_load(resolve_scenario_path(name).read_text()) or {}
        print(f"{name:28s} {data.get('description', '')}")
    return 0


def _cmd_simulate(args) -> int:
    scenario = load_scenario(args.scenario, args.set or [])
    if args.duration is not None:
        if args.duration <= 0:
            raise ConfigError(f"--duration: must be > 0, got {args.duration}")
        scenario.simulation.duration = args.duration
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.simulate import save_result, simulate

    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    parts = make_diagram(scenario, meshcat=meshcat)  # bad input stops here, before any output
    result = simulate(scenario, progress=sys.stderr.isatty() or args.progress, meshcat=meshcat,
                      parts=parts)
    extra = {}
    if meshcat is not None:
        extra["meshcat.html"] = meshcat.StaticHtml().encode()
    out = save_result(result, scenario, args.out, extra)
    if args.plot:
        from mpfc_drake.plots import plot_run

        plot_run(result.log, scenario, result.parts.direction, out)
    print(json.dumps(result.summary, indent=2))
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _cmd_diagram(args) -> int:
    scenario = load_scenario(args.scenario, args.set or [])
    from mpfc_drake.diagram import make_diagram

    parts = make_diagram(scenario)
    dot = parts.diagram.GetGraphvizString(max_depth=1)
    out = FsPath(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".dot":
        out.write_text(dot)
    else:
        import pydot

        (graph,) = pydot.graph_from_dot_data(dot)
        fmt = out.suffix.lstrip(".") or "png"
        try:
            data = graph.create(format=fmt)
        except FileNotFoundError:
            raise ConfigError("--out: rendering needs Graphviz's `dot` (apt-get install "
                              "graphviz); or give a .dot file name") from None
        out.write_bytes(data)
    print(f"wrote {out}", file=sys.stderr)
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
                   help="save a Meshcat recording as DIR/meshcat.html")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("list", help="list the scenarios in diagrams/")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("diagram", help="render a scenario's Drake diagram with Graphviz")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--out", required=True, help="FILE.png / .svg / .pdf / .dot")
    p.set_defaults(func=_cmd_diagram)

    try:
        from mpfc_drake.sweep import add_sweep_parser

        add_sweep_parser(sub)
    except ImportError:
        pass
    from mpfc_drake.identify import add_identify_parser

    add_identify_parser(sub)
    try:
        from mpfc_drake.safety.cli import add_safety_parser

        add_safety_parser(sub)
    except ImportError:
        pass
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
