"""Scenario keys drawn in the context: Drake's RandomSource blocks, seeded by SetRandomContext.

A station whose scenario randomizes some of the keys its blocks read at run time
(environment.stiffness, environment.surface_offset, force_sensor.noise_std, force_sensor.seed,
admittance.assumed_stiffness) holds one :class:`ScenarioDraws`
fed by two RandomSource blocks (uniform on [0, 1) and standard normal, one entry a key,
sampled once a run: their sampling interval is HOLD_S). ``SetRandomContext`` (Drake's
RandomSimulation / MonteCarloSimulation) gives the sources new seeds, so one built diagram
draws a new sample in every context, reproducibly from the generator. The ``values`` output
realizes each key's schema distribution from its entries:

* ``!Uniform {min, max}``: min + (max - min) u;
* ``!Gaussian {mean, stddev}``: mean + stddev z;
* ``!UniformDiscrete {values}``: values[floor(u K)];
* ``!Deterministic {value}`` or a number: the value.

``force_sensor.seed`` is always one of the keys: without a distribution of its own each
context draws its noise seed as floor(u 2^31). In the default context (the sources' default
seeds) every key has its scenario value, so the default context stays the nominal run.
The blocks that use the values (the contact laws' stiffness and surface offset, the force
sensor's noise) read them through their ``drawn`` input port (``declare_drawn_input``); the
station exports them as ``scenario_draws``, from which the NMPC block takes its assumed
stiffness (admittance.assumed_stiffness, or the wall's when the scenario does not give one:
NmpcController.follow_drawn).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.common.schema import Deterministic, Gaussian, Uniform, UniformDiscrete
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    DiscreteValues,
    EventStatus,
    LeafSystem,
)
from pydrake.systems.primitives import RandomSource

from mpfc_drake.config.distributions import lookup_key

#: The key the NMPC block's assumed stiffness k^_e follows (NmpcController.follow_drawn).
ASSUMED_KEY = "admittance.assumed_stiffness"
SEED_KEY = "force_sensor.seed"
#: The sources' sampling interval [s]: one draw for any run.
HOLD_S = 1e9
#: A Gaussian's draws are kept within this many standard deviations of its mean (beyond it:
#: a probability below 1e-20), so that every draw can be checked before the run.
GAUSSIAN_TRUNCATION = 10.0
_SEEDS = 2 ** 31


def context_realizable(dist: Any) -> bool:
    """Whether ScenarioDraws realizes ``dist`` (a scalar schema distribution or a number)."""
    return isinstance(dist, int | float | Uniform | Gaussian | UniformDiscrete | Deterministic)


class ScenarioDraws(LeafSystem):
    """The drawn values of ``keys`` (sorted scenario keys) from the uniform and normal
    entries of two RandomSource blocks (module docstring).

    .. pydrake_system::

        name: ScenarioDraws
        input_ports:
        - uniform
        - gaussian
        output_ports:
        - values

    values (len(keys)): each key's value in its unit (environment.stiffness [N/m],
    environment.surface_offset [m], force_sensor.noise_std [N], force_sensor.seed,
    admittance.assumed_stiffness [N/m]), latched
    from the sources' entries when the simulation is initialized (an initialization event:
    after SetRandomContext, before the sources resample at t = 0); the scenario's values
    where the entries are the sources' default draws, and before any initialization."""

    def __init__(self, scenario: Any, keys: tuple[str, ...], default_uniform: np.ndarray,
                 default_gaussian: np.ndarray):
        super().__init__()
        self.keys = tuple(keys)
        k = len(self.keys)
        self._dists = [scenario.randomization.get(key) for key in self.keys]
        # the scenario's values (the assumed stiffness: the wall's unless it gives one)
        self._nominal = [float(scenario.assumed_stiffness if key == ASSUMED_KEY
                               else getattr(*lookup_key(scenario, key)[:2]))
                         for key in self.keys]
        self._default = (np.asarray(default_uniform, dtype=float).copy(),
                         np.asarray(default_gaussian, dtype=float).copy())
        self._u = self.DeclareVectorInputPort("uniform", k)
        self._z = self.DeclareVectorInputPort("gaussian", k)
        # The values latched when the simulation is initialized (the sources resample at
        # t = 0): constant over the run, the scenario's in a context never initialized.
        self._values = self.DeclareDiscreteState(np.array(self._nominal))
        self.DeclareInitializationDiscreteUpdateEvent(self._latch)
        self.DeclareStateOutputPort("values", self._values)

    def index(self, key: str) -> int:
        return self.keys.index(key)

    def realize(self, u: np.ndarray, z: np.ndarray) -> list[float]:
        """The keys' values from the uniform entries ``u`` and the normal ones ``z``."""
        if np.array_equal(u, self._default[0]) and np.array_equal(z, self._default[1]):
            return list(self._nominal)  # the default context: the scenario itself
        out = []
        for key, dist, ui, zi, nominal in zip(self.keys, self._dists, u.tolist(), z.tolist(),
                                              self._nominal, strict=True):
            if dist is None:  # only the sensor's seed is drawn without a distribution
                out.append(float(math.floor(ui * _SEEDS)) if key == SEED_KEY else nominal)
            elif isinstance(dist, int | float):
                out.append(float(dist))
            elif isinstance(dist, Deterministic):
                out.append(float(dist.value))
            elif isinstance(dist, Uniform):
                out.append(dist.min + (dist.max - dist.min) * ui)
            elif isinstance(dist, Gaussian):
                zi = min(max(zi, -GAUSSIAN_TRUNCATION), GAUSSIAN_TRUNCATION)
                out.append(dist.mean + dist.stddev * zi)
            else:  # UniformDiscrete
                values = list(dist.values)
                out.append(float(values[min(int(ui * len(values)), len(values) - 1)]))
        return out

    def _latch(self, context: Context, discrete: DiscreteValues) -> EventStatus:
        discrete.set_value(self._values,
                           self.realize(self._u.Eval(context), self._z.Eval(context)))
        return EventStatus.Succeeded()


def support(dist: Any) -> tuple[float, float]:
    """The smallest and largest value ScenarioDraws draws from ``dist`` (a Gaussian is
    truncated at GAUSSIAN_TRUNCATION standard deviations)."""
    if isinstance(dist, int | float):
        return float(dist), float(dist)
    if isinstance(dist, Deterministic):
        return float(dist.value), float(dist.value)
    if isinstance(dist, Uniform):
        return float(dist.min), float(dist.max)
    if isinstance(dist, Gaussian):
        half = GAUSSIAN_TRUNCATION * dist.stddev
        return dist.mean - half, dist.mean + half
    return float(min(dist.values)), float(max(dist.values))


def context_keys(scenario: Any, available: tuple[str, ...], check) -> tuple[str, ...]:
    """The keys of ``scenario.randomization`` a station draws in its context: those of
    ``available`` whose distribution ScenarioDraws realizes and whose every draw the
    scenario's ``check`` (check_scenario) accepts (tried at both ends
    of its support), plus the sensor's seed when any is; () when none is. The other keys
    are drawn when a sample's diagram is built (mpfc_drake.randomization.realize)."""
    import copy

    from mpfc_drake.config.limits import ConfigError

    keys = set()
    for key, dist in scenario.randomization.items():
        if key not in available or not context_realizable(dist):
            continue
        try:
            for value in support(dist):
                trial = copy.deepcopy(scenario)
                trial.randomization = {}
                obj, name, _ = lookup_key(trial, key)
                setattr(obj, name, int(value) if key == SEED_KEY else value)
                check(trial)
        except ConfigError:
            continue
        keys.add(key)
    return tuple(sorted(keys | {SEED_KEY})) if keys else ()


def add_scenario_draws(builder: DiagramBuilder, scenario: Any,
                       keys: tuple[str, ...]) -> ScenarioDraws:
    """ScenarioDraws of ``keys`` and its two RandomSource blocks, added to ``builder``."""
    k = len(keys)
    sources = []
    for name, kind in (("draws_uniform", RandomDistribution.kUniform),
                       ("draws_gaussian", RandomDistribution.kGaussian)):
        source = builder.AddNamedSystem(name, RandomSource(kind, k, HOLD_S))
        sources.append(source)
    defaults = [s.get_output_port(0).Eval(s.CreateDefaultContext()) for s in sources]
    draws = builder.AddNamedSystem("scenario_draws", ScenarioDraws(scenario, keys, *defaults))
    builder.Connect(sources[0].get_output_port(0), draws.GetInputPort("uniform"))
    builder.Connect(sources[1].get_output_port(0), draws.GetInputPort("gaussian"))
    return draws


def connect_drawn(builder: DiagramBuilder, draws: ScenarioDraws, block: LeafSystem,
                  keys: tuple[str, ...]) -> None:
    """Give ``block`` a ``drawn`` input (block.declare_drawn_input) of the ``keys`` it uses
    and wire it to the ``draws`` of those keys (a selection matrix: Drake's MatrixGain)."""
    from pydrake.systems.primitives import MatrixGain

    used = tuple(k for k in keys if k in draws.keys)
    if not used:
        return
    block.declare_drawn_input(used)
    select = np.zeros((len(used), len(draws.keys)))
    for i, key in enumerate(used):
        select[i, draws.index(key)] = 1.0
    gain = builder.AddNamedSystem(f"drawn_{block.get_name()}", MatrixGain(select))
    builder.Connect(draws.GetOutputPort("values"), gain.get_input_port())
    builder.Connect(gain.get_output_port(), block.GetInputPort("drawn"))


def controller_follows(scenario: Any) -> bool:
    """Whether the scenario's controller block takes a drawn assumed stiffness
    (NmpcController.follow_drawn): the NMPC with a nominal or zero-stiffness admittance."""
    return (getattr(scenario.controller, "kind", "nmpc") == "nmpc"
            and scenario.admittance.kind in ("nominal", "zero_stiffness"))


def follow_drawn_stiffness(controller, scenario: Any, draws: ScenarioDraws | None,
                           connect) -> None:
    """Give the scenario's NMPC ``controller`` the drawn assumed stiffness of the station's
    ``draws`` when one is drawn (admittance.assumed_stiffness, else environment.stiffness
    when the scenario assumes the wall's); ``connect(port)`` wires the station's
    ``scenario_draws`` output to the controller's input ``port``."""
    if draws is None or not controller_follows(scenario) or not hasattr(controller,
                                                                       "follow_drawn"):
        return
    key = (ASSUMED_KEY if ASSUMED_KEY in draws.keys else "environment.stiffness"
           if scenario.admittance.assumed_stiffness is None else None)
    if key not in draws.keys:
        return
    import copy

    from mpfc_drake.admittance import make_admittance

    def admittance_of(k_hat: float):
        s = copy.deepcopy(scenario)
        s.admittance.assumed_stiffness = k_hat
        return make_admittance(s)

    controller.follow_drawn(draws.keys, key, admittance_of)
    connect(controller.GetInputPort("scenario_draws"))
