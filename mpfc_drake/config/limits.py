"""ConfigError and the limits of the scenario schema: their one source.

Generous but finite bounds that keep a run's cost (wall time, memory) finite. Each is far
beyond the thesis's values (SPEC: delta 3..10 ms, N = 10, durations of a few seconds).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A scenario key has a value that is not allowed (one line: key and what is allowed)."""


# ----------------------------------------------------------------------------- limits
# Generous but finite bounds that keep a run's cost (wall time, memory) finite. Each is far
# beyond the thesis's values (SPEC: delta 3..10 ms, N = 10, durations of a few seconds).

MAX_DURATION_S = 3600.0
"""Longest simulated time [s] (simulation.duration, --duration)."""
MIN_NOISE_LIMIT_N = 2.0
"""With an admittance the force noise std may reach max(F_d, this) [N]: 100 % noise at 2 N
(the campaign's corner) holds the bounds; 100 N at 10 N drove |v| to 4.8 times its bound."""
MIN_VELOCITY_CUTOFF_HZ = 50.0
"""Lowest cut-off of the velocity estimator's low-pass [Hz]: at 20 Hz circle_force's |v|
reached 1.4 times its bound and the force oscillated (2.9 N std); 1 Hz, 7 times."""
MAX_SAMPLES = 1_000_000
"""Most controller periods in a run (duration / period): the log holds one row each."""
MIN_PERIOD_S = 1e-4
"""Shortest controller period [s]."""
MAX_PERIOD_S = 0.1
"""Longest controller period [s]."""
MAX_HORIZON_STEPS = 100
"""Most shooting intervals N (the solve cost grows with N; N = 333 took 9.6 s a step; the
RTI's Riccati path is linear in N: 1 ms a step at N = 80, benchmarks/bench_rti_breakdown.py)."""
MAX_INTEGRATOR_SUBSTEPS = 20
"""Most RK4 steps per shooting interval in the OCP's prediction."""
MAX_SOLVER_ITERATIONS = 1000
"""Largest controller.max_iterations (a cold start gets 10x)."""
MIN_INTEGRATOR_STEP_S = 1e-5
"""Smallest simulation.simulator.max_step_size and non-zero simulation.plant.time_step [s]."""
MIN_ACCURACY = 1e-9
"""Tightest integrator target accuracy (simulation.simulator.accuracy); the loosest is 0.1."""
MAX_DELAY_STEPS = 1000
"""Longest force-sensor delay [controller periods]; it must also be shorter than the run."""
MAX_STIFFNESS_N_PER_M = 1e8
"""Stiffest environment (stiffness, stiffness_table, assumed stiffness) [N/m]."""
MAX_SURFACE_OFFSET_M = 0.1
"""Largest |environment.surface_offset| and environment.radius_variation [m]: the surface
within 0.1 m of the path (farther, the tool starts deep in the material, or the surface is
out of the admittance's reach; a start 1e9 m deep made the integrator crawl)."""
MAX_DAMPING = 1e4
"""Largest environment damping [N s/m] (spring) or Hunt-Crossley alpha2 [s/m]."""
MIN_SMOOTHING_VELOCITY = 1e-5
"""Smallest tanh smoothing velocity of friction [m/s or rad/s] (smaller: a stiff ODE)."""
MAX_ABS_VALUE = 1e12
"""Largest magnitude of any number in a scenario (the largest shipped weight is 5e10)."""
MAX_LIST_LENGTH = 10_000
"""Most entries of any list (spline points, depth / stiffness tables) or mapping, the keys
the loader ignores (``_`` keys, YAML templates) included."""
MAX_SCENARIO_BYTES = 1_048_576
"""Largest scenario file and ``--set`` / ``--grid`` value [bytes] (1 MiB; the shipped files
have under 3 kB, a spline of MAX_LIST_LENGTH points about 250 kB), checked before parsing."""
MAX_SCENARIO_ENTRIES = 200_000
"""Most values (numbers, strings, lists, mappings) in a parsed scenario, YAML aliases
counted at each use and ignored keys included (a spline of MAX_LIST_LENGTH points has
30 000)."""
MAX_NOISE_STD_N = 1e3
"""Largest force-sensor noise standard deviation [N] (the thesis's: 2 N, Fig. 5.12)."""
DISCRETE_CONTACT_MASS_KG = 1.0
"""Smallest effective tool mass [kg] of the stability rule of a discrete plant against a
compliant environment (its force is applied explicitly once per plant step):
plant_time_step * sqrt(k_max / m) <= 1, a margin of 2 on the explicit limit."""
MAX_SEED = 2**32 - 1
"""Largest force_sensor.seed (seeds are 0 .. 2**32 - 1)."""
