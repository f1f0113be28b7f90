"""Closed-loop safety campaign: random truly safe starts, random goals, horizons 1..10.

A start is *truly safe* when an independent long-horizon MILP (:func:`rest_plan`) finds inputs
that keep the state in ``X``, off the closed obstacle, and end at rest (an equilibrium of (6.1)
with ``u = 0``), which then holds forever. Goals are equilibria outside the inevitable set.
Each run records its infeasible steps, samples in the closed obstacle, samples outside ``X`` and
the final distance to the goal.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space

from mpfc_drake.safety import plan
from mpfc_drake.safety.inevitable import LinearSafetyProblem
from mpfc_drake.safety.mpc import CollisionFreeMpc
from mpfc_drake.safety.plan import safe_plan

#: Distance [state units, max-norm] under which a goal counts as reached.
GOAL_TOL = 1e-3
FIELDS = (
    "run",
    "horizon",
    "x0",
    "goal",
    "infeasible_steps",
    "obstacle_samples",
    "outside_samples",
    "final_error",
    "reached",
    "reachable",
    "replans",
)


def rest_plan(problem: LinearSafetyProblem, x0: np.ndarray, steps: int = 60) -> bool:
    """True iff some ``u(0..steps-1) ∈ U`` keeps ``x(1..steps)`` in ``X`` and off the closed
    obstacle (margin ``EPS``) and ends at an equilibrium ``x = A x`` (then ``u = 0`` holds it)."""
    return safe_plan(problem, x0, steps, "rest").feasible


def reachable(problem: LinearSafetyProblem, x0: np.ndarray, goal: np.ndarray, steps: int) -> bool:
    """The oracle of "reachable": some plan stays in ``X``, off the closed obstacle (margin
    ``EPS``) at every step and is at ``goal`` (an equilibrium: it stays) after ``steps`` steps."""
    return safe_plan(problem, x0, steps, "goal", goal).feasible


def equilibrium_goal(problem: LinearSafetyProblem, point: np.ndarray) -> np.ndarray:
    """Orthogonal projection of ``point`` onto the equilibria ``{x : A x = x}`` (rest states)."""
    basis = null_space(problem.A - np.eye(problem.A.shape[0]))
    if basis.size == 0:
        return np.zeros(problem.A.shape[0])
    return basis @ (basis.T @ np.asarray(point, float))


@dataclass
class CampaignRow:
    """One closed loop of the campaign."""

    run: int
    horizon: int
    x0: np.ndarray
    goal: np.ndarray
    infeasible_steps: int
    obstacle_samples: int
    outside_samples: int
    final_error: float
    reachable: bool = True
    replans: int = 0

    @property
    def reached(self) -> bool:
        """Final state within ``GOAL_TOL`` (max-norm) of the goal."""
        return self.final_error <= GOAL_TOL

    def csv_values(self) -> list:
        """Values in the order of :data:`FIELDS`."""
        vec = lambda v: " ".join(f"{c:.6g}" for c in v)  # noqa: E731
        return [
            self.run,
            self.horizon,
            vec(self.x0),
            vec(self.goal),
            self.infeasible_steps,
            self.obstacle_samples,
            self.outside_samples,
            f"{self.final_error:.3e}",
            int(self.reached),
            int(self.reachable),
            self.replans,
        ]


def sample_pairs(problem, is_safe, runs: int, rng: np.random.Generator, max_tries: int = 200):
    """``runs`` pairs (truly safe start, equilibrium goal with ``is_safe(goal)``)."""
    lo, hi = problem.x_lower, problem.x_upper
    pairs = []
    for _ in range(runs):
        for _ in range(max_tries):
            x0 = rng.uniform(lo, hi)
            if not problem.obstacle.PointInSet(x0, 1e-9) and rest_plan(problem, x0):
                break
        else:
            raise RuntimeError("no truly safe start found")
        for _ in range(max_tries):
            goal = np.clip(equilibrium_goal(problem, rng.uniform(lo, hi)), lo, hi)
            if is_safe(goal):
                break
        else:
            raise RuntimeError("no goal outside the inevitable set found")
        pairs.append((x0, goal))
    return pairs


def run_campaign(
    problem: LinearSafetyProblem,
    keep_in,
    is_safe,
    runs: int,
    steps: int = 100,
    horizons: tuple[int, int] = (1, 10),
    seed: int = 0,
    avoid=None,
    keep_in_last_only: bool = False,
    on_row=None,
    skip: int = 0,
    only: Collection[int] | None = None,
) -> list[CampaignRow]:
    """Closed loops from random truly safe starts to random goals; horizons drawn uniformly.

    Each goal is also judged by the :func:`reachable` oracle within ``steps``; a problem that
    :func:`~.plan.needs_reference` runs the MPC along :func:`~.plan.reference`. ``on_row(rows)``
    is called after every run (progress). ``skip`` leaves out the first runs: the draws are
    those of the whole campaign, so a campaign can be finished, or split, in several processes;
    ``only``: run just these run numbers (same draws). Runs that fell off their route and
    re-planned it count their re-plans in ``replans``.
    """
    rng = np.random.default_rng(seed)
    pairs = sample_pairs(problem, is_safe, runs, rng)
    hz = rng.integers(horizons[0], horizons[1] + 1, size=runs)
    avoid = [problem.obstacle] if avoid is None else avoid
    cache: dict[int, CollisionFreeMpc] = {}
    rows = []
    for i, ((x0, goal), n_h) in enumerate(zip(pairs, hz, strict=True)):
        if i < skip or (only is not None and i not in only):
            continue
        mpc = cache.setdefault(
            int(n_h),
            CollisionFreeMpc(
                problem, avoid, int(n_h), keep_in=keep_in, keep_in_last_only=keep_in_last_only
            ),
        )
        res = plan.guided_simulate(problem, mpc, x0, goal, steps)
        rows.append(
            CampaignRow(
                run=i,
                horizon=int(n_h),
                x0=x0,
                goal=goal,
                infeasible_steps=int((~res.feasible).sum()),
                obstacle_samples=res.collisions(problem.obstacle),
                outside_samples=res.outside(problem.x_lower, problem.x_upper),
                final_error=float(np.max(np.abs(res.x[-1] - goal))),
                reachable=reachable(problem, x0, goal, steps),
                replans=res.replans,
            )
        )
        if on_row is not None:
            on_row(rows)
    return rows


def to_csv(rows: list[CampaignRow]) -> str:
    """CSV text with a header line and one row per run."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(FIELDS)
    for row in rows:
        writer.writerow(row.csv_values())
    return buf.getvalue()


def summary(rows: list[CampaignRow]) -> str:
    """One line: failure counts (steps/samples and the runs they occur in), goals reached."""
    inf = sum(r.infeasible_steps for r in rows)
    obs = sum(r.obstacle_samples for r in rows)
    out = sum(r.outside_samples for r in rows)
    n_inf = sum(1 for r in rows if r.infeasible_steps)
    n_obs = sum(1 for r in rows if r.obstacle_samples)
    n_out = sum(1 for r in rows if r.outside_samples)
    return (
        f"{len(rows)} runs: {inf} infeasible steps ({n_inf} runs), "
        f"{obs} samples in the obstacle ({n_obs} runs), "
        f"{out} samples outside X ({n_out} runs), "
        f"goals reached {sum(r.reached for r in rows)}/{len(rows)} "
        f"(reachable {sum(r.reachable for r in rows)}, "
        f"reached of those {sum(r.reached and r.reachable for r in rows)}), "
        f"{sum(r.replans for r in rows)} route re-plans ({sum(1 for r in rows if r.replans)} runs)"
    )


def failures(rows: list[CampaignRow]) -> int:
    """Number of runs with an infeasible step, a sample in the obstacle or outside X."""
    return sum(1 for r in rows if r.infeasible_steps or r.obstacle_samples or r.outside_samples)
