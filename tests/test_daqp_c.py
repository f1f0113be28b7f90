"""DAQP's C API through ctypes (solvers/daqp_c.py) against daqp's own Python wrapper."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

from mpfc_drake.solvers import daqp_c

pytestmark = pytest.mark.skipif(not daqp_c.available(),
                                reason=f"daqp {daqp_c.DAQP_VERSION} with its C symbols")


def _qp(rng, n, m_state):
    L = rng.normal(size=(n, n))
    H = L @ L.T + n * np.eye(n)
    A = rng.normal(size=(m_state, n))
    lo = np.concatenate([np.full(n, -0.3), rng.uniform(-1.0, -0.1, m_state)])
    hi = np.concatenate([np.full(n, 0.3), rng.uniform(0.1, 1.0, m_state)])
    return H, 10.0 * rng.normal(size=n), A, lo, hi


def test_the_c_workspace_gives_the_wrappers_iterates():
    """The same sequence of setups, updates and warm-started solves in both: the same
    exit flags, iteration counts, primal solutions and multipliers, with active bounds."""
    rng = np.random.default_rng(3)
    n, m_state = 8, 12
    m = n + m_state
    cw = daqp_c.CWorkspace(n, m, 1e-9)
    model = daqp.Model()
    active = 0
    sense = np.zeros(m, dtype=np.intc)
    for k in range(6):
        H, f, A, lo, hi = _qp(rng, n, m_state)
        if k == 0:
            model.setup(H, np.zeros(n), A, np.ones(m), -np.ones(m), sense)
            model.settings = {"primal_tol": 1e-9}
        else:
            model.update(H=H, A=A)
        cw.set_matrices(H, A)
        for _ in range(2):  # cold, then from the last active set
            model.update(f=f, bupper=hi, blower=lo, sense=sense)
            x, _, flag, info = model.solve()
            got_flag, got_iterations = cw.solve(f, lo, hi, sense)
            assert (got_flag, got_iterations) == (flag, info["iterations"])
            assert flag == 1
            np.testing.assert_allclose(cw.x, x, rtol=0, atol=1e-12)
            np.testing.assert_allclose(cw.lam, info["lam"], rtol=0, atol=1e-12)
            active += int(np.count_nonzero(info["lam"]))
            sense = np.where(info["lam"] > 0, 1, np.where(info["lam"] < 0, 3, 0)).astype(np.intc)
            f = f + 0.1 * rng.normal(size=n)
    assert active > 0  # bounds were active: the warm starts mattered


def test_an_infeasible_qp_is_reported_not_solved():
    cw = daqp_c.CWorkspace(2, 3, 1e-9)
    cw.set_matrices(np.eye(2), np.array([[1.0, 1.0]]))
    lo, hi = np.array([-1.0, -1.0, 3.0]), np.array([1.0, 1.0, 4.0])  # x1 + x2 >= 3, |x| <= 1
    flag, _ = cw.solve(np.zeros(2), lo, hi, np.zeros(3, dtype=np.intc))
    assert flag < 0
