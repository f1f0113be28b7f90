"""Extended obstacle of the Cartesian robot (Problems 6.1/6.3, LP feasibility (6.6))."""

from pathlib import Path

import numpy as np
from pydrake.geometry.optimization import HPolyhedron
from pydrake.solvers import MathematicalProgram, Solve

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.safety import example_6_1 as ex
from mpfc_drake.safety import polytopes as pt
from mpfc_drake.safety.config import load_problem
from mpfc_drake.safety.unreachable import (
    PrismaticLink,
    extended_obstacle,
    link_collision_set,
)

YAML_DIR = Path(DIAGRAMS_DIR) / "safety"


def test_rectangle_obstacle_gives_shadow_band():
    # link 2 spans p_h in [0, x3] at height x1: it meets [0.7,0.8]x[0.7,0.74] iff
    # x1 in [0.70, 0.74] and x3 >= 0.70 -> S = [0.70, 0.74] x [0.70, 1.0] (workspace bound).
    s = ex.joint_space_extended_obstacle()
    v = pt.vertices(s)
    assert np.allclose(v.min(axis=0), [0.70, 0.70]) and np.allclose(v.max(axis=0), [0.74, 1.0])
    assert np.isclose(pt.volume(s), 0.04 * 0.30)
    assert link_collision_set(ex.LINKS[0], ex.OBSTACLE, ex.WORKSPACE) is None  # column is clear


def _collides(q: np.ndarray, links: list[PrismaticLink], obstacle: HPolyhedron) -> bool:
    """Point test of (6.6): does some link at joint positions ``q`` meet the obstacle? (LP)"""
    q = np.asarray(q, float)
    for link in links:
        prog = MathematicalProgram()
        s = prog.NewContinuousVariables(1, "s")[0]
        prog.AddBoundingBoxConstraint(0.0, float(link.g @ q + link.g0), s)
        point = link.E @ q + link.e
        h_mat = obstacle.A()
        prog.AddLinearConstraint(
            (h_mat @ link.d)[:, None],
            np.full(h_mat.shape[0], -np.inf),
            obstacle.b() - h_mat @ point,
            [s],
        )
        if Solve(prog).is_success():
            return True
    return False


def test_projection_matches_pointwise_lp_on_triangle():
    # triangle with vertices (0.6, 0.6), (0.9, 0.6), (0.6, 0.9) in (p_h, p_v)
    tri = HPolyhedron(np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]]), np.array([-0.6, -0.6, 1.5]))
    s = extended_obstacle(tri, ex.WORKSPACE, ex.LINKS)
    rng = np.random.default_rng(1)
    hits = 0
    for q in rng.uniform(0.5, 1.0, size=(300, 2)):
        in_s = s.PointInSet(q, 1e-9)
        assert in_s == _collides(q, ex.LINKS, tri)
        hits += in_s
    assert 30 < hits < 270


def test_shipped_yaml_obstacles_match_computed_extended_obstacle():
    full = ex.full_problem(0.2)
    cases = [
        ("example_6_1.yaml", full),
        ("example_6_1_link1.yaml", ex.link_problem(1)),
        ("example_6_1_link2.yaml", ex.link_problem(2)),
    ]
    for name, want in cases:
        got = load_problem(YAML_DIR / name)
        assert np.allclose(got.A, want.A) and np.allclose(got.B, want.B)
        assert np.allclose(got.x_lower, want.x_lower) and np.allclose(got.u_upper, want.u_upper)
        assert pt.contains(got.obstacle, want.obstacle) and pt.contains(want.obstacle, got.obstacle)
