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
from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, vstack

from mpfc_drake.safety.inevitable import LinearSafetyProblem
from mpfc_drake.safety.mpc import CollisionFreeMpc, big_m_rows, simulate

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
)


def rest_plan(problem: LinearSafetyProblem, x0: np.ndarray, steps: int = 60) -> bool:
    """True iff some ``u(0..steps-1) ∈ U`` keeps ``x(1..steps)`` in ``X`` and off the closed
    obstacle (margin ``EPS``) and ends at an equilibrium ``x = A x`` (then ``u = 0`` holds it)."""
    a, b = problem.A, problem.B
    n, m = b.shape
    nu, nx = steps * m, steps * n
    g_mat, g, big_m = big_m_rows(problem.obstacle, problem.x_lower, problem.x_upper)
    r = g.size
    nb = steps * r
    nvar = nu + nx + nb
    dyn = np.zeros((nx, nvar))
    dyn[:, :nu] = np.kron(np.eye(steps), -b)
    dyn[:, nu : nu + nx] = np.eye(nx) - np.kron(np.eye(steps, k=-1), a)
    dyn_rhs = np.zeros(nx)
    dyn_rhs[:n] = a @ np.asarray(x0, float)  # (6.1)
    rest = np.zeros((n, nvar))
    rest[:, nu + nx - n : nu + nx] = a - np.eye(n)
    rows, lo, hi = (
        [coo_matrix(dyn), coo_matrix(rest)],
        [dyn_rhs, np.zeros(n)],
        [dyn_rhs, np.zeros(n)],
    )
    for k in range(steps):
        blk = np.zeros((r + 1, nvar))
        blk[:r, nu + k * n : nu + (k + 1) * n] = g_mat
        blk[np.arange(r), nu + nx + k * r + np.arange(r)] = -big_m  # (B.2)
        blk[r, nu + nx + k * r : nu + nx + (k + 1) * r] = 1.0
        rows.append(coo_matrix(blk))
        lo.append(np.full(r + 1, -np.inf))
        hi.append(np.append(g, r - 1.0))
    bounds = Bounds(
        np.concatenate(
            [np.tile(problem.u_lower, steps), np.tile(problem.x_lower, steps), np.zeros(nb)]
        ),
        np.concatenate(
            [np.tile(problem.u_upper, steps), np.tile(problem.x_upper, steps), np.ones(nb)]
        ),
    )
    res = milp(
        np.zeros(nvar),
        constraints=LinearConstraint(vstack(rows).tocsr(), np.concatenate(lo), np.concatenate(hi)),
        integrality=np.concatenate([np.zeros(nu + nx), np.ones(nb)]),
        bounds=bounds,
        options={"time_limit": 30.0},
    )
    return res.status == 0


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
) -> list[CampaignRow]:
    """Closed loops from random truly safe starts to random goals; horizons drawn uniformly."""
    rng = np.random.default_rng(seed)
    pairs = sample_pairs(problem, is_safe, runs, rng)
    hz = rng.integers(horizons[0], horizons[1] + 1, size=runs)
    avoid = [problem.obstacle] if avoid is None else avoid
    cache: dict[int, CollisionFreeMpc] = {}
    rows = []
    for i, ((x0, goal), n_h) in enumerate(zip(pairs, hz, strict=True)):
        mpc = cache.setdefault(
            int(n_h),
            CollisionFreeMpc(
                problem, avoid, int(n_h), keep_in=keep_in, keep_in_last_only=keep_in_last_only
            ),
        )
        res = simulate(mpc, x0, goal, steps)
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
            )
        )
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
        f"goals reached {sum(r.reached for r in rows)}/{len(rows)}"
    )


def failures(rows: list[CampaignRow]) -> int:
    """Number of runs with an infeasible step, a sample in the obstacle or outside X."""
    return sum(1 for r in rows if r.infeasible_steps or r.obstacle_samples or r.outside_samples)
