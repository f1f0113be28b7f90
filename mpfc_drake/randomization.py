"""A scenario's ``randomization:`` section: scenario keys drawn from Drake's schema distributions.

    random_seed: 7
    randomization:
      robot.initial_q_offset: !UniformVector {min: [-0.02, -0.02], max: [0.02, 0.02]}
      environment.stiffness: !Uniform {min: 3000, max: 8000}
      environment.surface_offset: !Gaussian {mean: 0.0, stddev: 0.001}
      force_sensor.noise_std: !Uniform {min: 0.0, max: 0.5}
      admittance.assumed_stiffness: !Uniform {min: 4000, max: 6000}

The values are those of ``pydrake.common.schema`` (``!Uniform {min, max}``, ``!Gaussian
{mean, stddev}``, ``!UniformDiscrete {values}``, ``!Deterministic {value}``, a plain number,
``!UniformVector``, ``!GaussianVector``, ``!DeterministicVector``). Two ways they are
realized from a ``RandomGenerator``:

* ``robot.initial_q_offset`` [rad] (one entry a joint, or a scalar drawn for each joint): the
  station's MultibodyPlant draws it in ``SetRandomState``
  (``joint.set_random_angle_distribution(q0 + offset)``), so ``RandomSimulation`` and
  ``MonteCarloSimulation`` realize it in the context of one built diagram; its default
  context stays at q0.
* environment.stiffness, environment.surface_offset, force_sensor.noise_std,
  force_sensor.seed and admittance.assumed_stiffness: the station's ScenarioDraws block
  (mpfc_drake.systems.scenario_draws) realizes them in the context of one built diagram
  when it can (their conditions are there; the NMPC takes a drawn assumed stiffness when
  the run is initialized); its default context keeps the scenario's values.
* every other key names a numeric scenario key (a number or a list of numbers; whole numbers
  for integer keys): it is drawn by :func:`realize` when a sample's diagram is built
  (``mpfc_drake.monte_carlo.RandomScenario``), since the blocks that use it (the
  controller's admittance) fix it at construction. The controller's compiled model takes
  the admittance's numbers as an input: a new draw compiles nothing.

``random_seed`` (the scenario's root) seeds the generator of ``mpfc-drake``'s own Monte
Carlo runs; a script passes its own ``RandomGenerator``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.schema import Deterministic

from mpfc_drake.config.distributions import (  # noqa: F401  (re-exported)
    JOINT_OFFSET_KEY,
    check_randomization,
    is_vector,
    lookup_key,
    numeric_kind,
)
from mpfc_drake.config.limits import ConfigError
from mpfc_drake.config.loader import check_any_scenario


def sample(dist: Any, generator: RandomGenerator) -> np.ndarray | float:
    """One draw of a schema distribution (a plain number is itself)."""
    if isinstance(dist, int | float):
        return float(dist)
    value = dist.Sample(generator)
    return np.asarray(value, dtype=float) if is_vector(dist) else float(value)


def realize(scenario: Any, generator: RandomGenerator) -> Any:
    """A copy of ``scenario`` with every randomized key but the joint offset drawn from
    ``generator`` (keys in sorted order, so a seed gives the same draws whatever the file's
    order), and its ``randomization`` left with the joint offset only (the station's plant
    draws it in SetRandomState). Without a drawn ``force_sensor.seed`` the sample's noise
    gets its own seed from ``generator``. A draw outside a key's allowed range raises
    ConfigError naming the key."""
    out = copy.deepcopy(scenario)
    for key in sorted(scenario.randomization):
        if key == JOINT_OFFSET_KEY:
            continue
        obj, name, hint = lookup_key(out, key)
        value = sample(scenario.randomization[key], generator)
        kind = numeric_kind(hint)
        setattr(obj, name, [float(v) for v in value] if kind == "list"
                else int(round(value)) if kind == "int" else float(value))
    if "force_sensor.seed" not in scenario.randomization:
        out.force_sensor.seed = int(generator() % 2**31)
    out.randomization = {k: v for k, v in scenario.randomization.items()
                         if k == JOINT_OFFSET_KEY}
    try:
        check_any_scenario(out)
    except ConfigError as e:
        raise ConfigError(f"randomization: a draw is refused: {e}") from None
    return out


def set_joint_offset_distribution(plant, instance, q0: np.ndarray, dist: Any) -> None:
    """Give each revolute joint of ``instance`` the random angle q0_i + offset_i (a vector
    distribution: one entry a joint; a scalar one: drawn for each joint), realized by
    MultibodyPlant::SetRandomState; the default positions stay q0."""
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)
              if plant.get_joint(j).num_positions() == 1]
    if is_vector(dist):
        offsets = list(dist.ToSymbolic())
    else:
        offsets = [(Deterministic(float(dist)) if isinstance(dist, int | float) else dist
                    ).ToSymbolic() for _ in joints]
    for joint, qi, offset in zip(joints, q0, offsets, strict=True):
        joint.set_random_angle_distribution(float(qi) + offset)
