"""Monte Carlo studies of a scenario with Drake's RandomSimulation / MonteCarloSimulation.

    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import MonteCarloSimulation

    study = RandomScenario(load_planar_scenario("circle_force_random"))
    results = MonteCarloSimulation(make_simulator=study,
                                   output=study.output("mean_force_last_second_N"),
                                   final_time=study.final_time, num_samples=8,
                                   generator=RandomGenerator(study.scenario.random_seed))

``RandomScenario(generator)`` gives one sample's Simulator. When the station draws every
randomized key in the context (the joint offset in its plant, and the keys of
systems/scenario_draws.py: the wall's stiffness and offset, the sensor's noise), one
diagram, built by its arm's stack (mpfc_drake.stack) at the first sample,
serves every sample: Drake's ``SetRandomContext`` draws them. Otherwise (a key the
controller depends on, such as the admittance's) each sample's diagram is built from the
scenario with those keys drawn by mpfc_drake.randomization.realize, and SetRandomContext
draws the rest. Each result's ``generator_snapshot`` reproduces its sample with
``RandomSimulation``.
"""

from __future__ import annotations

from collections.abc import Callable

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import MonteCarloSimulation, Simulator
from pydrake.systems.framework import Context, System

from mpfc_drake.config.distributions import JOINT_OFFSET_KEY
from mpfc_drake.randomization import realize
from mpfc_drake.stack import stack_of


class RandomScenario:
    """``make_simulator`` of Drake's RandomSimulation / MonteCarloSimulation for a scenario
    (planar or seven-joint), with ``output(metric)`` and ``log`` reading a finished sample.

    ``final_time`` [s]: the scenario's duration plus one period (the log's last row's
    sampled values, as mpfc_drake.simulate runs it)."""

    def __init__(self, scenario):
        self.scenario = scenario
        period = scenario.controller.period
        self.steps = int(round(scenario.duration_s / period))
        self.final_time = (self.steps + 1) * period
        self._last: tuple[System, object, object] | None = None  # (diagram, parts, sample)
        self._shared = None  # the parts of the one diagram every sample uses, if it serves
        self._shared_checked = False
        #: Diagrams built so far (one when the context draws every key).
        self.builds = 0

    def _build(self, scenario):
        self.builds += 1
        return stack_of(scenario).build(scenario)

    def _one_diagram(self):
        """The parts of the scenario's own diagram if its contexts draw every randomized key
        (the station's plant and ScenarioDraws), else None."""
        if not self._shared_checked:
            self._shared_checked = True
            scenario = self.scenario
            if getattr(scenario.admittance, "kind", None) != "adaptive":  # its estimate lives
                parts = self._build(scenario)  # in the Python block: one run a diagram
                draws = parts.station.scenario_draws
                drawn = {JOINT_OFFSET_KEY, *(draws.keys if draws is not None else ())}
                if set(scenario.randomization) <= drawn:
                    self._shared = parts
        return self._shared

    def __call__(self, generator: RandomGenerator) -> Simulator:
        """A sample's Simulator: on the one diagram whose contexts draw every key, or on a
        diagram built for a scenario drawn from ``generator`` (module docstring)."""
        from mpfc_drake.runner import make_simulator

        parts = self._one_diagram()
        if parts is not None:
            self._last = (parts.diagram, parts, None)
            return make_simulator(parts.diagram, self.scenario, initialize=False)
        sample = realize(self.scenario, generator)
        parts = self._build(sample)
        self._last = (parts.diagram, parts, sample)
        return make_simulator(parts.diagram, sample, initialize=False)

    def _parts(self, system: System, context: Context | None = None):
        if self._last is None or self._last[0] is not system:
            raise ValueError("RandomScenario: the system is not the last sample it built")
        parts, sample = self._last[1], self._last[2]
        if sample is None:  # the one diagram: the keys drawn in this context
            if context is None:
                raise ValueError("RandomScenario: the sample's context is needed (its keys "
                                 "are drawn in it)")
            sample = drawn_scenario(self.scenario, parts.station, context)
        return parts, sample

    def sample_scenario(self, system: System, context: Context | None = None):
        """The drawn scenario (its randomized keys realized) of the sample ``system``; on the
        one diagram, of its ``context``."""
        return self._parts(system, context)[1]

    def log(self, system: System, context: Context) -> dict:
        """The finished sample's log (mpfc_drake.log's fields, either arm)."""
        parts, sample = self._parts(system, context)
        return stack_of(sample).collect_log(parts, context)

    def summary(self, system: System, context: Context) -> dict:
        """The finished sample's metrics (summary.json's dict)."""
        parts, sample = self._parts(system, context)
        stack = stack_of(sample)
        return stack.summarize(stack.collect_log(parts, context), sample, parts)

    def output(self, metric: str | Callable[[dict], float]) -> Callable[[System, Context],
                                                                         float]:
        """RandomSimulation's ``output``: a summary key (``mean_force_last_second_N``, ...)
        or a function of the log."""
        def read(system: System, context: Context) -> float:
            if callable(metric):
                return float(metric(self.log(system, context)))
            return float(self.summary(system, context)[metric])
        return read


def drawn_scenario(scenario, station, context: Context):
    """A copy of ``scenario`` with the keys its ``station``'s ScenarioDraws drew in
    ``context`` (the root context) set, and its randomization left with the joint offset."""
    import copy

    from mpfc_drake.config.distributions import lookup_key

    out = copy.deepcopy(scenario)
    draws = station.scenario_draws
    if draws is not None:
        values = draws.GetOutputPort("values").Eval(draws.GetMyContextFromRoot(context))
        for key, value in zip(draws.keys, values.tolist(), strict=True):
            obj, name, _ = lookup_key(out, key)
            setattr(obj, name, int(value) if key == "force_sensor.seed" else float(value))
    out.randomization = {k: v for k, v in scenario.randomization.items()
                         if k == JOINT_OFFSET_KEY}
    return out


def monte_carlo(scenario, metric: str | Callable[[dict], float], num_samples: int,
                generator: RandomGenerator | None = None):
    """MonteCarloSimulation of ``scenario`` with ``metric`` (RandomScenario.output) as the
    output; ``generator`` default: RandomGenerator(scenario.random_seed). Returns Drake's
    RandomSimulationResult list (``generator_snapshot`` and ``output`` of each sample)."""
    study = RandomScenario(scenario)
    generator = RandomGenerator(scenario.random_seed) if generator is None else generator
    return MonteCarloSimulation(make_simulator=study, output=study.output(metric),
                                final_time=study.final_time, num_samples=num_samples,
                                generator=generator)


def campaign_scenario(run, duration_s: float):
    """circle_force with one ``mpfc-drake campaign`` run's draws (mpfc_drake.campaign.
    CampaignRun) as Deterministic randomization: its MonteCarloSimulation sample is the
    campaign's row (the campaign draws its runs' values with its own generator)."""
    from pydrake.common.schema import Deterministic, UniformDiscrete

    from mpfc_drake.config import load_planar_scenario

    overrides = [o for o in run.overrides(duration_s) if not o.startswith(
        ("environment.stiffness", "force_sensor.", "admittance."))]
    scenario = load_planar_scenario("circle_force", overrides)
    scenario.randomization = {
        "environment.stiffness": Deterministic(run.stiffness_N_per_m),
        "force_sensor.delay_steps": UniformDiscrete([float(run.delay_steps)]),
        "force_sensor.noise_std": Deterministic(run.noise_std_N),
        "force_sensor.seed": UniformDiscrete([float(run.index)]),
        "admittance.desired_force": Deterministic(run.desired_force_N),
        "admittance.mass": Deterministic(run.admittance_mass_kg)}
    return scenario


#: The metrics ``mpfc-drake monte-carlo`` prints a sample (summary keys), by arm.
PLANAR_COLUMNS = ("status", "mean_force_last_second_N", "max_path_error_after_0.1s_m")
LWR7_COLUMNS = ("status", "mean_force_error_last_second_percent",
                "max_path_error_after_0.2s_m")
COLUMNS = {"planar": PLANAR_COLUMNS, "lwr7": LWR7_COLUMNS}
MAX_SAMPLES = 10000


def sample_rows(scenario, num_samples: int, seed: int | None = None) -> list[dict]:
    """One row a MonteCarloSimulation sample of ``scenario``: its drawn keys, the start's
    largest joint offset [rad] (with robot.initial_q_offset), and the summary's columns
    (PLANAR_COLUMNS / LWR7_COLUMNS). ``seed`` default: scenario.random_seed."""
    from mpfc_drake.config.distributions import JOINT_OFFSET_KEY, lookup_key

    study = RandomScenario(scenario)
    columns = COLUMNS[scenario.arm]
    rows: list[dict] = []

    def record(system: System, context: Context) -> float:
        parts, drawn = study._parts(system, context)
        log = stack_of(drawn).collect_log(parts, context)
        summary = stack_of(drawn).summarize(log, drawn, parts)
        row = {"sample": len(rows)}
        for key in sorted(scenario.randomization):
            if key == JOINT_OFFSET_KEY:
                q0 = parts.station.q0
                row["initial_q_offset_max_rad"] = float(abs(log["q"][0] - q0).max())
            else:
                obj, name, _ = lookup_key(drawn, key)
                row[key] = getattr(obj, name)
        row.update({c: summary.get(c) for c in columns})
        rows.append(row)
        value = summary.get(columns[1])
        return float("nan") if value is None else float(value)

    generator = RandomGenerator(scenario.random_seed if seed is None else seed)
    MonteCarloSimulation(make_simulator=study, output=record, final_time=study.final_time,
                         num_samples=num_samples, generator=generator)
    return rows


def _cmd_monte_carlo(args) -> int:
    import csv
    import sys
    from pathlib import Path

    from mpfc_drake.config import ConfigError, load_any_scenario, set_duration
    from mpfc_drake.out_dir import write_atomically

    if not 1 <= args.samples <= MAX_SAMPLES:
        raise ConfigError(f"--samples: must be in [1, {MAX_SAMPLES}], got {args.samples}")
    if args.out is not None and Path(args.out).is_dir():
        raise ConfigError(f"--out: {args.out} is a folder; give a .csv file")
    scenario = load_any_scenario(args.scenario, args.set or [])
    if not scenario.randomization:
        raise ConfigError("randomization: the scenario draws nothing (give a randomization "
                          "section, or --set 'randomization.KEY=!Uniform {min: .., max: ..}')")
    set_duration(scenario, args.duration)
    rows = sample_rows(scenario, args.samples, args.seed)
    names = list(rows[0])
    print(",".join(names))
    for row in rows:
        print(",".join("" if row[n] is None else f"{row[n]:.6g}" if isinstance(row[n], float)
                       else str(row[n]) for n in names))
    if args.out is not None:

        def write_rows(f) -> None:
            writer = csv.DictWriter(f, fieldnames=names)
            writer.writeheader()
            writer.writerows(rows)

        write_atomically(args.out, write_rows, "w", newline="")  # whole or not at all
        print(f"wrote {args.out}", file=sys.stderr)
    return 0 if all(r["status"] == "ok" for r in rows) else 1


def add_monte_carlo_parser(sub) -> None:
    p = sub.add_parser("monte-carlo", help="Drake's MonteCarloSimulation of a scenario",
                       description="Drake's MonteCarloSimulation over a scenario's "
                                   "randomization section.")
    p.add_argument("scenario", help="a name from `mpfc-drake list` or a path to a .yaml file")
    p.add_argument("--samples", type=int, default=10, help="number of samples (default 10)")
    p.add_argument("--seed", type=int, default=None,
                   help="the generator's seed (default: the scenario's random_seed)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key, value parsed as YAML (repeatable)")
    p.add_argument("--out", default=None, help="also write the rows to this .csv file")
    p.set_defaults(func=_cmd_monte_carlo)
