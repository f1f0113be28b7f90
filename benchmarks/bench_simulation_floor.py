"""The simulation floor: the station alone, driven by a controller that returns zeros.

    python benchmarks/bench_simulation_floor.py --duration 1 --repeats 3
    python benchmarks/bench_simulation_floor.py --base /tmp/base_floor   # against another tree
    python benchmarks/bench_simulation_floor.py --accuracy --scenarios circle_force \
        --variant simulation.integrator=runge_kutta5 --variant simulation.max_step=0.003
    python benchmarks/bench_simulation_floor.py --breakdown --repeats 5   # where it goes
    python benchmarks/bench_simulation_floor.py --callbacks   # the Python a period calls
    python benchmarks/bench_simulation_floor.py --stage-floor --repeats 9   # its floor
    python benchmarks/bench_simulation_floor.py --closed-loop --set controller.solver=rti \
        --duration 10 --base /tmp/base_floor   # the closed loops' overhead around the update

Whatever a controller does, a closed loop cannot run faster than this. Per scenario it prints
the median over ``--repeats`` runs of the wall time per controller period (and the process's
CPU time, less inflated by a shared machine's load, its median and its minimum: the run
that the other jobs slowed least), the real-time
factor, the integrator steps and derivative evaluations per period, and the environment's
contact evaluations per period (the Python force law, the one block evaluated at every
integrator stage). The same zero controller is wired in with add_controller(controller=...),
as a script's own block would be; its u is constant, so Drake computes it once. The signals
are logged as the CLI logs them (make_diagram's add_loggers).

``--base DIR`` runs each measurement in one of two resident processes, alternately the one
with DIR (another tree of the project, e.g. ``git -C /work/main archive HEAD | tar -x -C
DIR``) and the one with this tree on PYTHONPATH (after a discarded warm-up run), and prints
both, their ratio, and max |dq| between the two trees' joint angles
over the run: with the zero controller, and with a probe that presses the tool into the
surface with 10 N while a 2 N tangential force at 2 Hz slides it along (the same contact
physics, not only the same rest; its runs are interleaved and repeated alike). At rest the
zero controller's state repeats from stage to stage, which the force law's memo serves:
the probe is the moving arm's cost. ``--accuracy`` instead runs each scenario's own closed loop
(e.g. rti) with its integrator and with the variant against a far tighter integration.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem

from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_loggers
from mpfc_drake.runner import diagram_parts, make_simulator
from mpfc_drake.station import add_station

#: The probe's push into the surface and its tangential force amplitude [N], frequency [Hz].
PROBE_NORMAL_N, PROBE_TANGENTIAL_N, PROBE_FREQUENCY_HZ = 10.0, 2.0, 2.0


class ZeroTorque(LeafSystem):
    """u = 0 [N m] (n,): the FRI alone holds the arm against gravity. u depends on nothing."""

    def __init__(self, n: int = 2):
        super().__init__()
        self.DeclareVectorOutputPort("u", n, lambda context, out: out.SetFromVector(np.zeros(n)),
                                     prerequisites_of_calc={self.nothing_ticket()})


class ProbeTorque(LeafSystem):
    """u_k = J(q0)^T (side F_n n + F_t sin(2 pi f t_k) t) [N m], latched every period: the
    tool pressed into the planar arm's wall at the start's normal n and slid along its
    tangent t."""

    def __init__(self, station, period_sec: float):
        super().__init__()
        task, theta0 = station.task, station.theta0
        J = task.robot.tool_jacobian(station.q0)
        side = station.scenario.environment.side
        self._push = J.T @ (side * PROBE_NORMAL_N * task.path.normal(theta0))
        self._slide = J.T @ (PROBE_TANGENTIAL_N * task.path.tangent(theta0))
        u = self.DeclareDiscreteState(2)  # u_k [N m]
        self.DeclarePeriodicDiscreteUpdateEvent(period_sec, 0.0, self._update)
        self.DeclareStateOutputPort("u", u)

    def _update(self, context: Context, xd) -> None:
        s = np.sin(2 * np.pi * PROBE_FREQUENCY_HZ * context.get_time())
        xd.get_mutable_vector().SetFromVector(self._push + s * self._slide)


#: The CLI's logging (make_diagram): one sink for all signals where the tree has it.
_CLI_LOGGING = ({"one_sink": True} if "one_sink" in inspect.signature(add_loggers).parameters
                else {})


def _count_calls(obj, name: str) -> list[int]:
    """Wrap obj.name to count its calls; returns the one-element counter."""
    calls = [0]
    method = getattr(obj, name)

    def counted(*args):
        calls[0] += 1
        return method(*args)

    setattr(obj, name, counted)
    return calls


def _probed(name: str) -> bool:
    """True for a planar arm's scenario with a wall: the probe's. Under a constant push the
    seven-joint arm's null space drifts (nothing holds its posture): no contact to measure."""
    scenario = load_scenario(name)
    return scenario.environment.kind != "none" and scenario.arm == "planar"


def _floor_simulator(name: str, probe: bool, overrides: list[str] | None):
    """(scenario, station, parts, simulator) of ``name``'s floor: the station with the zero
    controller (or the probe) and the CLI's loggers."""
    scenario = load_scenario(name, overrides or [])
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    controller = (ProbeTorque(station, scenario.controller.period) if probe
                  else ZeroTorque(station.GetInputPort("u").size()))
    controller = add_controller(builder, scenario, station, controller=controller)
    add_loggers(builder, station, controller, **_CLI_LOGGING)
    parts = diagram_parts(builder.Build())
    return scenario, station, parts, make_simulator(parts, scenario)


def callbacks(name: str, duration_s: float, probe: bool, rows: int = 12) -> None:
    """Print the Python that a floor run of ``duration_s`` [s] calls (cProfile: the
    blocks' callbacks and the calls they make), per controller period: calls and own time
    [us] (inflated by the profiler, alike for all), busiest first, and the integrator's
    derivative evaluations a period."""
    import cProfile
    import pstats

    _floor_simulator(name, probe, None)[3].AdvanceTo(0.1)  # warm-up: imports, first calls
    scenario, _, _, simulator = _floor_simulator(name, probe, None)
    profile = cProfile.Profile()
    profile.runcall(simulator.AdvanceTo, duration_s)
    periods = duration_s / scenario.controller.period
    stats = sorted(((own, calls, f"{Path(file).name}:{line} {fn}")
                    for (file, line, fn), (_, calls, own, _, _) in
                    pstats.Stats(profile).stats.items()  # type: ignore[attr-defined]
                    if "AdvanceTo" not in fn), reverse=True)
    integrator = simulator.get_integrator()
    print(f"{name}{' (probe)' if probe else ''}: {duration_s:g} s, "
          f"{integrator.get_num_derivative_evaluations() / periods:.2f} derivative "
          f"evaluations a period; calls and own time [us] a period (profiled)")
    for own, calls, label in stats[:rows]:
        print(f"  {calls / periods:7.2f} {own / periods * 1e6:8.2f}  {label}")


def floor(name: str, duration_s: float, probe: bool = False,
          overrides: list[str] | None = None) -> dict:
    """One run of ``name``'s station (with ``overrides``, KEY=VALUE) for ``duration_s`` [s]:
    timings and counts per period, and the logged joint angles q [rad] (one row a period)."""
    scenario, station, parts, simulator = _floor_simulator(name, probe, overrides)
    period = scenario.controller.period
    env = station.environment
    # The force law's evaluations: its own counter, or the calls of an older tree's evaluate.
    calls = None if hasattr(env, "num_contact_evaluations") else _count_calls(env, "evaluate")
    start, cpu = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(duration_s)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    periods = duration_s / period
    integrator = simulator.get_integrator()
    nq = station.plant.num_positions()
    q = parts.loggers["state"].FindLog(simulator.get_context()).data()[:nq].T
    return {"us_per_period": wall / periods * 1e6, "cpu_us_per_period": cpu / periods * 1e6,
            "real_time_factor": duration_s / wall,
            "steps": integrator.get_num_steps_taken() / periods,
            "derivatives": integrator.get_num_derivative_evaluations() / periods,
            "contact_evaluations": (env.num_contact_evaluations if calls is None
                                    else calls[0]) / periods, "q": q.tolist()}


def _cpu_per_period(diagram, scenario, duration_s: float) -> float:
    """CPU time [us] a controller period of AdvanceTo(duration_s) on ``diagram``."""
    simulator = make_simulator(diagram, scenario)
    cpu = time.process_time()
    simulator.AdvanceTo(duration_s)
    return (time.process_time() - cpu) / (duration_s / scenario.controller.period) * 1e6


def breakdown(name: str, duration_s: float, repeats: int) -> None:
    """Print where the floor goes (CPU us a period, median of ``repeats`` interleaved runs in
    this process): the station's plant alone (u = 0 from Drake's ConstantVectorSource), with
    the force sensor and velocity estimator (their Python samples), the whole station, and
    with the CLI's loggers and the zero controller (the floor)."""
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.primitives import ConstantVectorSource

    from mpfc_drake.robot import add_robot
    from mpfc_drake.systems.force_sensor import ForceSensor
    from mpfc_drake.systems.fri import compensate_gravity_exactly
    from mpfc_drake.systems.velocity_estimator import VelocityEstimator

    scenario = load_scenario(name)
    period = scenario.controller.period

    def plant(samplers: bool):
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, scenario.simulation.plant_time_step)
        instance = add_robot(plant, scenario.robot.tool_length, collision=False)
        compensate_gravity_exactly(plant, instance)
        plant.Finalize()
        plant.SetDefaultPositions(instance, add_station(DiagramBuilder(), scenario).q0)
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
        if samplers:
            fs, ve = scenario.force_sensor, scenario.velocity_estimator
            sensor = builder.AddSystem(ForceSensor(period, fs.delay_steps, fs.noise_std,
                                                   fs.seed))
            builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(2)))
                            .get_output_port(), sensor.get_input_port(0))
            estimator = builder.AddSystem(VelocityEstimator(period, ve.cutoff_frequency,
                                                            ve.enabled))
            builder.Connect(plant.get_state_output_port(), estimator.get_input_port(0))
        return builder.Build()

    def station(loggers: bool):
        builder = DiagramBuilder()
        st = add_station(builder, scenario)
        if loggers:
            controller = add_controller(builder, scenario, st, controller=ZeroTorque())
            add_loggers(builder, st, controller, **_CLI_LOGGING)
        else:
            zero = builder.AddSystem(ConstantVectorSource(np.zeros(2)))
            builder.Connect(zero.get_output_port(), st.GetInputPort("u"))
        return builder.Build()

    jobs = {"the plant alone (u = 0)": lambda: plant(False),
            "+ force sensor, velocity estimator": lambda: plant(True),
            "the station (u = 0)": lambda: station(False),
            "+ zero controller, CLI's loggers": lambda: station(True)}
    cpu = {k: [] for k in jobs}
    for _ in range(repeats):
        for label, build in jobs.items():
            cpu[label].append(_cpu_per_period(build(), scenario, duration_s))
    print(f"{name}: where the floor goes, CPU us a period, {duration_s:g} s, median (min) of "
          f"{repeats}")
    for label, values in cpu.items():
        print(f"  {label:36s} {np.median(values):6.0f} ({np.min(values):.0f})")


def _empty_stage_output(env, context: Context, output) -> None:
    """An environment's J^T f that does nothing after its first call (the arm at rest
    keeps the first value): the cost of a Python output at the stages alone."""
    if env.stand_in_unset:  # a class attribute of stage_floor's, then the block's own
        env.stand_in_unset = False
        output.set_value(np.zeros(output.size()))


def _state_read_stage_output(env, context: Context, output) -> None:
    """As _empty_stage_output, and the state read as the force law reads it (its port)."""
    env._state_port.Eval(context).tolist()
    if env.stand_in_unset:
        env.stand_in_unset = False
        output.set_value(np.zeros(output.size()))


def stage_floor(name: str, duration_s: float, repeats: int) -> None:
    """Print the floor at rest (CPU us a period, median (min) of ``repeats`` interleaved
    runs in this process) of circle_pf's kind (no surface: nothing in Python at the stages)
    against ``name`` with the environment's J^T f, with an empty Python output in its place
    and with one that only reads the state: what any force law in Python at every integrator
    stage costs. The two stand-ins are not the physics (the arm must stay at rest)."""
    from mpfc_drake.systems.environment import ToolContact

    law = ToolContact._calc_tau
    jobs = {"no surface (environment.kind none)": (["environment.kind=none"], law),
            "the environment's J^T f": ([], law),
            "  an empty Python output instead": ([], _empty_stage_output),
            "  one that reads the state instead": ([], _state_read_stage_output)}
    cpu = {k: [] for k in jobs}
    ToolContact.stand_in_unset = True
    try:
        for _ in range(repeats):
            for label, (overrides, calc) in jobs.items():
                ToolContact._calc_tau = calc  # bound by the port when the block is built
                cpu[label].append(floor(name, duration_s, overrides=overrides)
                                  ["cpu_us_per_period"])
    finally:
        ToolContact._calc_tau = law
        del ToolContact.stand_in_unset
    base = cpu["no surface (environment.kind none)"]
    print(f"{name} at rest: the stages' Python, CPU us a period, {duration_s:g} s, median "
          f"(min) of {repeats}, and against no surface")
    for label, values in cpu.items():
        print(f"  {label:36s} {np.median(values):6.1f} ({np.min(values):5.1f})  "
              f"{np.median(values) / np.median(base):.2f}x ({np.min(values) / np.min(base):.2f}x)")


#: The reference integration of --accuracy: far tighter than any scenario's.
REFERENCE = ["simulation.integrator=runge_kutta5", "simulation.accuracy=1e-9",
             "simulation.max_step=1e-4"]


def accuracy(name: str, duration_s: float, variant: list[str],
             sets: list[str] | None = None) -> None:
    """Print max |q - q_ref| [rad] of the scenario's own closed loop (its controller, e.g.
    rti; with ``sets`` in every run, e.g. environment.stiffness=5e5) with its integrator and
    with ``variant``, against REFERENCE."""
    from mpfc_drake.simulate import simulate

    def q(overrides):
        return simulate(load_scenario(name, (sets or []) + overrides),
                        duration=duration_s).log["q"]

    ref = q(REFERENCE)
    print(f"{name}{' ' + str(sets) if sets else ''}, its own controller, {duration_s:g} s: "
          f"max |q - q_ref| against {REFERENCE}")
    for label, integration in (("scenario's integrator", []), (f"variant {variant}", variant)):
        if label.startswith("variant") and not variant:
            continue
        print(f"  {label}: {np.abs(q(integration) - ref).max():.1e} rad")


def closed_loop(name: str, duration_s: float, overrides: list[str]) -> dict:
    """One run of ``name``'s own closed loop as the CLI runs it (make_diagram, simulate),
    with ``overrides``: per period [us] its wall and CPU time, the update (the controller's
    compute, the log's solve_time) mean and median, and the overhead: wall per period minus
    the mean update, i.e. what the station, the loggers, Drake's event handling and the
    controller block's own dispatch cost around the solver (start-up excluded)."""
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.simulate import simulate

    scenario = load_scenario(name, overrides)
    parts = make_diagram(scenario)
    cpu = time.process_time()
    run = simulate(scenario, duration=duration_s, parts=parts)
    cpu = time.process_time() - cpu
    periods = len(run.log["t"]) + 1  # simulate ends one period past the last row
    update = run.log["solve_time"][1:] * 1e6  # the first, cold update excluded
    wall = run.wall_time_s / periods * 1e6
    return {"wall": wall, "cpu": cpu / periods * 1e6, "update_mean": float(update.mean()),
            "update_median": float(np.median(update)), "overhead": wall - float(update.mean()),
            "real_time_factor": run.summary["real_time_factor"], "q": run.log["q"].tolist()}


class _Worker:
    """A resident process of one tree (PYTHONPATH first) that runs floor() or closed_loop()
    on request: the trees' runs alternate run by run while both processes live, so the
    machine's load falls on both alike, and no run pays a process's start-up."""

    def __init__(self, tree: str | None):
        here = Path(__file__).resolve()
        root = tree or str(here.parents[1])
        env = dict(os.environ,
                   PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
        # One BLAS thread: its idle spinning would count as a closed loop's CPU time.
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env.setdefault("OMP_NUM_THREADS", "1")
        self._proc = subprocess.Popen([sys.executable, str(here), "--serve"], env=env,
                                      cwd=root, stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, text=True)

    def run(self, name: str, duration_s: float, probe: bool, overrides: list[str],
            loop: bool = False) -> dict:
        job = {"name": name, "duration": duration_s, "probe": probe,
               "overrides": overrides, "loop": loop}
        self._proc.stdin.write(json.dumps(job) + "\n")
        self._proc.stdin.flush()
        while True:  # the result is the first JSON object line (skip anything printed)
            line = self._proc.stdout.readline()
            if not line:
                raise RuntimeError(f"bench worker died on {job}")
            if line.startswith("{"):
                return json.loads(line)

    def close(self) -> None:
        self._proc.stdin.close()
        self._proc.wait()


def _serve() -> None:
    """--serve: run the jobs read from stdin (one JSON line each), a JSON line back each."""
    for line in sys.stdin:
        job = json.loads(line)
        result = (closed_loop(job["name"], job["duration"], job["overrides"]) if job["loop"]
                  else floor(job["name"], job["duration"], job["probe"], job["overrides"]))
        print(json.dumps(result), flush=True)


def _workers(trees: dict) -> dict[str, _Worker]:
    return {tree: _Worker(root) for tree, (root, _) in trees.items()}


def compare_closed_loops(args, trees: dict) -> None:
    """--closed-loop: each scenario's own closed loop (``--set`` e.g.
    controller.solver=rti), the trees interleaved, medians of ``--repeats``."""
    runs = {(n, t): [] for n in args.scenarios for t in trees}
    workers = _workers(trees)
    for name in args.scenarios:  # warm-up: imports done, compiled code loaded
        for tree, (_, sets) in trees.items():
            workers[tree].run(name, 0.1, False, sets, True)
    for _ in range(args.repeats):
        for name in args.scenarios:
            for tree, (_, sets) in trees.items():
                runs[name, tree].append(workers[tree].run(name, args.duration, False, sets,
                                                          True))
    for worker in workers.values():
        worker.close()
    print(f"closed loops, {args.duration:g} s simulated, {args.set}, median of {args.repeats} "
          f"(interleaved; {', '.join(trees)}); us a period")
    keys = ("wall", "cpu", "update_median", "update_mean", "overhead", "real_time_factor")
    print(f"{'scenario (tree)':26s} " + " ".join(f"{k:>16s}" for k in keys))
    for name in args.scenarios:
        for tree in trees:
            rs = runs[name, tree]
            print(f"{name + ' (' + tree + ')':26s} " + " ".join(
                f"{np.median([r[k] for r in rs]):16.{2 if k == 'real_time_factor' else 0}f}"
                for k in keys))
        if "base" in trees:
            for tree in [t for t in trees if t != "base"]:
                dq = _max_dq(runs[name, "base"][0], runs[name, tree][0])
                print(f"  max |dq| {tree} vs base: {dq:.1e} rad")


def _max_dq(a: dict, b: dict) -> float:
    """max |q_a - q_b| [rad] over two runs' logged joint angles."""
    return float(np.abs(np.array(a["q"]) - np.array(b["q"])).max())


def _excursion(q: list) -> float:
    """max |q(t) - q(0)| [rad] over a run."""
    q = np.array(q)
    return float(np.abs(q - q[0]).max())


BASIC = ("us_per_period", "real_time_factor", "steps", "derivatives", "contact_evaluations")


def _row(label: str, rs: list[dict]) -> str:
    m = {k: float(np.median([r[k] for r in rs])) for k in BASIC}
    cpus = [r.get("cpu_us_per_period", np.nan) for r in rs]
    cpu, cpu_min = float(np.median(cpus)), float(np.min(cpus))
    return (f"{label:26s} {m['us_per_period']:10.0f} {cpu:8.0f} {cpu_min:8.0f} "
            f"{m['real_time_factor']:11.2f} {m['steps']:6.2f} {m['derivatives']:7.2f} "
            f"{m['contact_evaluations']:13.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="*", default=["circle_pf", "circle_force"])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--base", help="another tree of the project to compare with")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every run (repeatable)")
    ap.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE",
                    help="also run this tree with these overrides, e.g. "
                         "simulation.integrator=runge_kutta5 (repeatable)")
    ap.add_argument("--accuracy", action="store_true",
                    help="instead: each scenario's closed loop against a tight integration")
    ap.add_argument("--closed-loop", action="store_true",
                    help="instead: each scenario's own closed loop, wall and CPU time a "
                         "period, the update and the overhead around it (with --set "
                         "controller.solver=rti for the RTI)")
    ap.add_argument("--breakdown", action="store_true",
                    help="instead: where the floor goes (the plant alone, the samplers, the "
                         "station, the loggers), in this process")
    ap.add_argument("--callbacks", action="store_true",
                    help="instead: the Python each period calls (cProfile), at rest and, "
                         "on a surface, with the probe")
    ap.add_argument("--stage-floor", action="store_true",
                    help="instead: the floor at rest without a surface, with the "
                         "environment's J^T f and with stand-ins for it (an empty Python "
                         "output, one that reads the state), in this process")
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        _serve()
        return
    if args.breakdown:
        for name in args.scenarios:
            breakdown(name, args.duration, args.repeats)
        return
    if args.stage_floor:
        for name in args.scenarios:
            if load_scenario(name).environment.kind != "none":
                stage_floor(name, args.duration, args.repeats)
        return
    if args.callbacks:
        for name in args.scenarios:
            for probe in (False, True)[:1 + _probed(name)]:
                callbacks(name, args.duration, probe)
        return
    if args.accuracy:
        for name in args.scenarios:
            accuracy(name, args.duration, args.variant, args.set)
        return
    # label -> (tree root or None for this one, overrides)
    trees = {"this": (None, args.set)}
    if args.base is not None:
        trees = {"base": (args.base, args.set)} | trees
    if args.variant:
        trees["this+variant"] = (None, args.set + args.variant)
    if args.closed_loop:
        compare_closed_loops(args, trees)
        return
    print(f"simulation floor, zero controller, {args.duration:.1f} s simulated, median of "
          f"{args.repeats} (interleaved; {', '.join(trees)}; variant: {args.variant})")
    separate = args.base is not None or bool(args.variant)  # fresh processes, alike
    runs = {(n, t): [] for n in args.scenarios for t in trees}
    # With a base, the probe too (on a surface), as often and interleaved alike.
    probes = {(n, t): [] for n in args.scenarios for t in trees
              if args.base is not None and _probed(n)}
    workers = _workers(trees) if separate else {}
    for name in args.scenarios:  # warm-up, discarded
        for tree, (_, sets) in trees.items():
            if separate:
                workers[tree].run(name, 0.1, (name, tree) in probes, sets)
    for _ in range(args.repeats):
        for name in args.scenarios:  # interleaved: the machine's load hits all alike
            for tree, (_, sets) in trees.items():
                runs[name, tree].append(workers[tree].run(name, args.duration, False, sets)
                                        if separate else floor(name, args.duration,
                                                               overrides=sets))
                if (name, tree) in probes:
                    probes[name, tree].append(workers[tree].run(name, args.duration, True,
                                                                sets))
    for worker in workers.values():
        worker.close()
    print(f"{'scenario (tree)':26s} {'us/period':>10s} {'cpu us':>8s} {'cpu min':>8s} "
          f"{'x real time':>11s} {'steps':>6s} "
          f"{'derivs':>7s} {'contact evals':>13s}  (per period)")
    for name in args.scenarios:
        for tree in trees:
            print(_row(f"{name} ({tree})", runs[name, tree]))
        if args.base is None:
            continue
        surface = _probed(name)
        probe = {t: probes[name, t][0] for t in trees} if surface else {}
        for tree in probe:
            print(_row(f"  probe ({tree})", probes[name, tree]))
        for tree in [t for t in trees if t != "base"]:
            ratio = (np.median([r["us_per_period"] for r in runs[name, "base"]])
                     / np.median([r["us_per_period"] for r in runs[name, tree]]))
            dq = _max_dq(runs[name, "base"][0], runs[name, tree][0])
            line = f"  base / {tree} = {ratio:.1f}x; max |dq| vs base: {dq:.1e} rad (zero u)"
            if surface:
                line += (f", {_max_dq(probe['base'], probe[tree]):.1e} rad (probe: "
                         f"{PROBE_NORMAL_N:g} N push, {PROBE_TANGENTIAL_N:g} N slide at "
                         f"{PROBE_FREQUENCY_HZ:g} Hz; it moves max |q - q0| = "
                         f"{_excursion(probe[tree]['q']):.3f} rad)")
            elif load_scenario(name).arm == "planar":
                line += " (no surface: no probe, its push would only fold the arm)"
            else:
                line += " (the seven-joint arm: no probe, see _probed)"
            print(line)


if __name__ == "__main__":
    main()
