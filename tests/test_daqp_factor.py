"""DAQP's factorization by solvers/daqp_factor.py against DAQP's own update, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from mpfc_drake.ocp.codegen import load_c_library
from mpfc_drake.solvers import daqp_c
from mpfc_drake.solvers.daqp_factor import DAQP_FACTOR_C, Factorizer

pytestmark = pytest.mark.skipif(not daqp_c.available(),
                                reason=f"daqp {daqp_c.DAQP_VERSION} with its C symbols")


def _condensed_like(rng, N, nu, nx):
    """H dense positive definite, A block lower triangular as the condensed G (node k's rows
    zero beyond w_k), one zero row (a state w does not reach)."""
    n = N * nu
    L = rng.normal(size=(n, n))
    H = L @ L.T + 0.1 * np.eye(n)
    A = rng.normal(size=(N * nx, n))
    for k in range(N):
        A[k * nx:(k + 1) * nx, (k + 1) * nu:] = 0.0
    A[3] = 0.0
    return H, A


def _snapshot(cw):
    n, m, w = cw.n, cw.m, cw.work
    return (np.ctypeslib.as_array(w.Rinv, (n * (n + 1) // 2,)).copy(),
            np.ctypeslib.as_array(w.M, ((m - n) * n,)).copy(),
            np.ctypeslib.as_array(w.scaling, (m,)).copy(),
            np.ctypeslib.as_array(w.sense, (m,)).copy(), np.array(w.state))


def _daqp_update(cw):
    cw._lib.daqp_update_ldp(daqp_c.UPDATE_RINV | daqp_c.UPDATE_M, *cw._args_update)


@pytest.mark.parametrize("build", ["vectorized", "default"])
@pytest.mark.parametrize("N, nu, nx", [(10, 8, 18), (10, 3, 8), (5, 7, 9)])
def test_the_factorization_is_daqps_to_the_bit(N, nu, nx, build):
    """The vectorized build (register tiles where the CPU has AVX) and the default -O2 one
    (plain loops): DAQP's Rinv, M, scaling and constraint states, bit for bit."""
    rng = np.random.default_rng(N * nu + nx)
    n, m = N * nu, N * nu + N * nx
    cw = daqp_c.CWorkspace(n, m, 1e-9)
    cw.set_matrices(*_condensed_like(rng, N, nu, nx))
    factorizer = cw.factorizer
    if build == "default":
        lib = load_c_library("mpfc_daqp_factor", DAQP_FACTOR_C)
        if lib is None:
            pytest.skip("no C compiler")
        factorizer = Factorizer(cw.c_handles()[2].value, daqp_c.field_offsets(), cw.H, cw.A,
                                cw.blower, cw.bupper, library=lib)
    for _ in range(3):
        H, A = _condensed_like(rng, N, nu, nx)
        np.copyto(cw.H, H)
        np.copyto(cw.A, A)
        _daqp_update(cw)
        want = _snapshot(cw)
        assert factorizer.factor()
        got = _snapshot(cw)
        for a, b in zip(want, got, strict=True):
            assert np.array_equal(a, b)
        assert cw.work.n_active == 0 and cw.work.n_prox == 0


def test_solves_after_it_are_daqps():
    """The same warm-started solves after either factorization: the same iterates."""
    N, nu, nx = 6, 4, 10
    n, m = N * nu, N * (nu + nx)
    runs = []
    for fast in (False, True):
        draws = np.random.default_rng(11)
        cw = daqp_c.CWorkspace(n, m, 1e-9)
        cw.set_matrices(*_condensed_like(draws, N, nu, nx))
        sense, out = np.zeros(m, dtype=np.intc), []
        for _ in range(4):
            H, A = _condensed_like(draws, N, nu, nx)
            np.copyto(cw.H, H)
            np.copyto(cw.A, A)
            if not (fast and cw.factorizer.factor()):
                _daqp_update(cw)
            f = 5.0 * draws.normal(size=n)
            lo = np.concatenate([np.full(n, -0.2), np.full(m - n, -0.5)])
            flag, iters = cw.solve(f, lo, -lo, sense)
            out.append((flag, iters, cw.x.copy(), cw.lam.copy()))
            sense = np.where(cw.lam > 0, 1, np.where(cw.lam < 0, 3, 0)).astype(np.intc)
        runs.append(out)
    assert any(np.count_nonzero(r[3]) for r in runs[0])  # bounds were active
    for a, b in zip(*runs, strict=True):
        assert a[:2] == b[:2] and a[0] == 1
        assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])


@pytest.mark.parametrize("case", ["diagonal", "singular", "proximal", "zero_row_infeasible"])
def test_special_cases_are_left_to_daqp(case):
    rng = np.random.default_rng(5)
    N, nu, nx = 4, 3, 5
    n, m = N * nu, N * (nu + nx)
    cw = daqp_c.CWorkspace(n, m, 1e-9)
    H, A = _condensed_like(rng, N, nu, nx)
    cw.set_matrices(H, A)
    if case == "diagonal":
        H = np.diag(np.arange(1.0, n + 1))
    elif case == "singular":
        v = rng.normal(size=(n, n - 2))
        H = v @ v.T
    elif case == "proximal":
        cw.work.settings.contents.eps_prox = 1e-6
    else:
        cw.blower[n + 3] = 0.1  # row 3 of A is zero: 0 >= 0.1 cannot hold
    np.copyto(cw.H, H)
    assert not cw.factorizer.factor()
