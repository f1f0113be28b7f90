"""The real-time iteration solves the same OCP: its closed loop meets Table 5.1 within 2x."""

import numpy as np
import pytest
from _oracle import pinocchio_discrete, pinocchio_state_residual

from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.model import P_FORCE, P_TAU
from mpfc_drake.ocp.solution import QP_PATHS
from mpfc_drake.simulate import simulate
from mpfc_drake.solvers.nlp import NlpSolver, reference_solver
from mpfc_drake.solvers.rti import DAQP_MAX_HORIZON, RtiSolver

TABLE_5_1 = {"circle_pf": 3.444e-6, "sine_pf": 1.284e-6}


@pytest.mark.parametrize("name", ["circle_pf", "sine_pf"])
def test_rti_path_error_within_twice_table_5_1(name):
    scenario = load_scenario(name, ["controller.solver=rti"])
    s = simulate(scenario, duration=0.6).summary
    assert s["mean_path_error_after_0.1s_m"] <= 2 * TABLE_5_1[name]
    assert s["solver_failures"] == 0
    assert s["theta_end"] > s["theta_start"]
    assert s["max_abs_u_over_bound"] <= 1 + 1e-9


def test_rti_converges_to_the_snopt_optimum_on_one_instance():
    """Iterated to convergence from the same cold start, RTI's Gauss-Newton steps reach the
    optimum a tightly converged SNOPT finds for the same OCP object."""
    scenario = load_scenario("circle_force", ["controller.solver=rti"])
    from mpfc_drake.diagram import make_diagram

    parts = make_diagram(scenario)
    ocp = parts.controller.ocp
    x0 = np.concatenate([parts.q0, [0.0, 0.0], [parts.theta0, 0.0, 0.0, 0.0]])
    p = ocp.parameters(x0[:2], x0[4], np.array([0.0, 0.0]))
    W = np.zeros((ocp.N, ocp.nu))
    X = ocp.rollout(x0, W, p)
    rti = RtiSolver(ocp).solve(x0, p, X, W, cold=True)
    reference = reference_solver(ocp)
    snopt = reference.solve(x0, p, X, W, cold=True)
    assert rti.ok and snopt.ok
    c_rti = ocp.cost(ocp.rollout(x0, rti.W, p), rti.W, p)
    c_snopt = ocp.cost(ocp.rollout(x0, snopt.W, p), snopt.W, p)
    assert c_rti <= c_snopt * (1 + 1e-6)
    assert np.max(np.abs(rti.W[0, :2] - snopt.W[0, :2])) < 1e-3


# -- the compiled horizon model and the KKT-certified QP -----------------------------------

def _ocp(name, overrides=()):
    from mpfc_drake.diagram import make_diagram

    scenario = load_scenario(name, ["controller.solver=rti", *overrides])
    parts = make_diagram(scenario)
    parts.scenario = scenario
    return parts, parts.controller.ocp


@pytest.mark.parametrize("name", ["circle_pf", "circle_force"])
def test_compiled_linearization_equals_pinocchio_discrete(name):
    """ocp.linearize (closed form, CasADi derivatives, compiled) is the oracle's RK4 on
    Pinocchio's ABA and its analytical derivatives, and the residuals with Pinocchio's
    kinematics, to rounding; so is the one-interval step."""
    _, ocp = _ocp(name, ["robot.friction_viscous=[0.4,0.2]", "robot.friction_coulomb=[0.3,0.1]"])
    rng = np.random.default_rng(3)
    X = np.zeros((ocp.N + 1, ocp.nx))
    X[:, :4] = rng.uniform(-1.0, 1.0, (ocp.N + 1, 4)) * [1.5, 1.5, 0.4, 0.4]
    X[:, 4] = rng.uniform(-6.0, 0.0, ocp.N + 1)
    X[:, 5] = rng.uniform(0.0, 0.4, ocp.N + 1)
    if ocp.nx == 8:
        X[:, 6:] = rng.uniform(-1e-3, 1e-3, (ocp.N + 1, 2))
    W = rng.uniform(-2.0, 2.0, (ocp.N, ocp.nu))
    p = ocp.parameters(X[0, :2], X[0, 4], np.zeros(2))
    p[P_TAU], p[P_FORCE] = [0.3, -0.2], 4.0
    Xn, A, B, r, Jr = ocp.linearize(X, W, p)
    for k in range(ocp.N):
        x1, Ak, Bk = pinocchio_discrete(ocp, X[k], W[k], p, jacobians=True)
        assert np.allclose(Xn[k], x1, rtol=0, atol=1e-13)
        assert np.allclose(A[k], Ak, rtol=0, atol=1e-12)
        assert np.allclose(B[k], Bk, rtol=0, atol=1e-12)
        rk, Jk = pinocchio_state_residual(ocp, X[k + 1], p)
        assert np.allclose(r[k], rk, rtol=1e-12, atol=1e-9)
        assert np.allclose(Jr[k], Jk, rtol=1e-12, atol=1e-9)
        assert np.allclose(ocp.step(X[k], W[k], p), x1, rtol=0, atol=1e-13)
        x1c, Akc, Bkc = ocp.model.discrete_jacobians(X[k], W[k], p)
        assert np.allclose(x1c, x1, rtol=0, atol=1e-13)
        assert np.allclose(Akc, Ak, rtol=0, atol=1e-12)
        assert np.allclose(Bkc, Bk, rtol=0, atol=1e-12)


def test_virtual_machine_fallback_gives_the_compiled_numbers():
    from mpfc_drake.ocp.arm_model import PlanarArmModel
    from mpfc_drake.ocp.codegen import _compiler
    from mpfc_drake.ocp.horizon import HorizonKernel

    if _compiler() is None:
        pytest.skip("no C compiler on this machine")
    _, ocp = _ocp("circle_pf")
    arm = PlanarArmModel(ocp.robot)
    compiled = HorizonKernel(arm, ocp.N, ocp.s.period_s)
    vm = HorizonKernel(arm, ocp.N, ocp.s.period_s, compile=False)
    assert compiled.compiled and not vm.compiled
    rng = np.random.default_rng(1)
    args = (rng.normal(size=(ocp.N, 6)), rng.normal(size=(ocp.N, 3)),
            np.array([0.1, 0.2, 3.0, 1e-3]), rng.normal(size=(ocp.N, 2)))
    for a, b in zip(compiled.linearize(*args), vm.linearize(*args), strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-14)


def test_a_non_planar_two_link_model_is_refused():
    from mpfc_drake.ocp.arm_model import PlanarArmModel

    _, ocp = _ocp("circle_pf")
    robot = ocp.robot
    robot.model.gravity.linear = np.array([0.0, 0.0, -9.81])  # g(q) breaks the closed form
    robot.data = robot.model.createData()
    with pytest.raises(ValueError, match="two-link structure"):
        PlanarArmModel(robot)


@pytest.mark.parametrize(("name", "duration"),
                         [("circle_pf", 1.0), ("circle_force", 0.5), ("circle_force_tight", 0.5)])
def test_rti_qp_is_the_kkt_optimum_and_no_worse_than_the_library_qp(name, duration):
    """Each sample's QP (recorded from a closed loop, tests/_instances.py), as RTI solved it
    (DAQP hot-started), passes the KKT test with DAQP's multipliers: primal feasible,
    multipliers of the right sign and complementary, H dW + b + C^T lam = 0; and its
    objective is no worse than Clarabel's on the same QP (Clarabel stops at its tolerance),
    also with active bounds (theta' = 0.4 at 0.9 s on circle_pf, u at its bound)."""
    from _instances import rti_qp_instances

    parts, _ = _ocp(name)
    rti = parts.controller.solver
    instances = rti_qp_instances(parts, duration)
    n = rti.n
    active = 0
    for H, b, G, lo, hi, dw, lam in instances:
        if lam is None:  # the library solver's sample: nothing of DAQP's to check
            continue
        C = np.vstack([np.eye(n), G])
        Cdw = C @ dw
        assert np.max(lo - Cdw) <= 1e-9 and np.max(Cdw - hi) <= 1e-9
        gap = np.where(lam > 0, hi - Cdw, np.where(lam < 0, Cdw - lo, 0.0))
        assert np.max(np.abs(gap)) <= 1e-9  # complementarity
        scale = np.max(np.abs(H)) * max(1.0, np.max(np.abs(dw))) + np.max(np.abs(b))
        assert np.max(np.abs(H @ dw + b + C.T @ lam)) <= 1e-9 * scale  # stationarity
        inf = np.abs(lo) >= 1e30
        ref, _ = rti.qp_library.solve(H, b, G, np.where(inf, -np.inf, lo)[n:],
                                      np.where(np.abs(hi) >= 1e30, np.inf, hi)[n:],
                                      lo[:n], hi[:n])

        def f(d, H=H, b=b):
            return 0.5 * d @ H @ d + b @ d

        assert f(dw) - f(ref) <= 1e-8 * abs(f(ref)) + 1e-15
        active = max(active, int(np.count_nonzero(lam)))
    assert active > 0
    assert rti.stats["warm_active_set"] > 0


@pytest.mark.parametrize("name", ["circle_pf", "circle_force"])
def test_compiled_condensing_equals_the_numpy_condensing(name):
    """The C condensing, feedback and finish (solvers/condensing.py) give the numpy formulas'
    numbers to rounding, at a prepared plan of a short closed loop."""
    from mpfc_drake.solvers.condensing import NumpyCondenser

    parts, ocp = _ocp(name)
    rti = parts.controller.solver
    if not rti.condenser.compiled:
        pytest.skip("no C compiler on this machine")
    simulate(parts.scenario, duration=0.2, parts=parts)
    prep = rti._prep
    X, W, p = prep["X"], prep["W"], prep["p"]
    ref = NumpyCondenser(ocp.N, ocp.nx, ocp.nu, ocp.n_param, ocp.cost.n_res_state, rti._R,
                         rti._Wref_p, ocp.cost.residual_parameter_jacobian, ocp.s.period_s)
    Xn, A, B, r, Jr = ocp.linearize(X, W, p)
    args = (A, B, Xn - X[1:], Jr, r, W.ravel() - rti._Wref_p @ p)
    a, b = rti.condenser.prepare(*args), ref.prepare(*args)
    for key in ("M", "JM", "H", "b0", "bE", "bP", "r0", "coupled"):
        scale = max(1.0, float(np.max(np.abs(b[key]))))
        assert np.allclose(a[key], b[key], rtol=0, atol=1e-12 * scale), key
    rng = np.random.default_rng(0)
    x0 = X[0] + 1e-4 * rng.normal(size=ocp.nx)
    dp = 1e-2 * rng.normal(size=ocp.n_param)
    fb = (x0 - X[0], dp, X[1:].ravel(), W.ravel(), rti._x_lo, rti._x_hi, rti._w_lo, rti._w_hi)
    out_a = [v.copy() for v in rti.condenser.feedback(a, *fb)]
    out_b = ref.feedback(b, *fb)
    for va, vb in zip(out_a, out_b, strict=True):
        assert np.allclose(va, vb, rtol=1e-12, atol=1e-12)
    dw = 1e-3 * rng.normal(size=rti.n)
    fin = (dw, x0 - X[0], dp, p + dp, out_a[1], x0, X[1:].ravel(), W.ravel())
    Xa, Wa, ca = rti.condenser.finish(a, *fin)
    Xb, Wb, cb = ref.finish(b, *fin)
    assert np.allclose(Xa, Xb, rtol=0, atol=1e-13) and np.allclose(Wa, Wb, rtol=0, atol=1e-13)
    assert abs(ca - cb) <= 1e-12 * abs(cb)


@pytest.mark.parametrize("name", ["lwr7_helix", "lwr7_table_binormal"])
def test_seven_joint_backward_condensing_equals_the_numpy_condensing(name):
    """The seven-joint states (16, 18 entries) sum H and b by the backward recursion
    (mpfc_condense_backward): the numpy formulas' numbers to rounding, at the prepared plan
    of a short closed loop, with the row-by-row sums' M, JM and r0."""
    from mpfc_drake.assembly import make_diagram as make_any_diagram
    from mpfc_drake.config import load_any_scenario
    from mpfc_drake.solvers.condensing import NumpyCondenser

    scenario = load_any_scenario(name, [])
    parts = make_any_diagram(scenario)
    rti = parts.controller.solver
    ocp = rti.ocp
    if not rti.condenser.compiled:
        pytest.skip("no C compiler on this machine")
    assert rti.condenser.backward and ocp.nx >= 16
    simulate(scenario, parts=parts, duration=0.05)
    prep = rti._prep
    X, W, p = prep["X"].copy(), prep["W"].copy(), prep["p"].copy()
    ref = NumpyCondenser(ocp.N, ocp.nx, ocp.nu, ocp.n_param, ocp.cost.n_res_state, rti._R,
                         rti._Wref_p, ocp.cost.residual_parameter_jacobian, ocp.s.period_s)
    Xn, A, B, r, Jr = ocp.linearize(X, W, p)
    args = (A, B, Xn - X[1:], Jr, r, W.ravel() - rti._Wref_p @ p)
    b = ref.prepare(*args)
    a = rti.condenser.prepare(*args)
    for key in ("M", "JM", "H", "b0", "bE", "bP", "r0", "coupled"):
        scale = max(1.0, float(np.max(np.abs(b[key]))))
        assert np.allclose(a[key], b[key], rtol=0, atol=1e-12 * scale), key


@pytest.mark.parametrize("name", ["circle_pf", "circle_force"])
def test_feedback_in_one_c_call_is_the_step_by_step_feedback(name, monkeypatch):
    """The fused feedback phase (Condenser.feedback_solve: the gradient and bounds, DAQP's
    update and solve, the new plan in one C call) and the preparation in two C calls
    (solvers/preparation.py: the shift, linearization, residuals, condensing and DAQP's
    factorization) give the closed loop of the same steps called one by one from Python,
    and of daqp's Python wrapper (what runs for another daqp release, solvers/daqp_c.py), to the
    last bit."""
    from mpfc_drake.solvers import daqp_c

    runs = []
    for variant in ("fused", "prepared step by step", "step by step", "wrapper"):
        if variant == "wrapper":
            monkeypatch.setattr(daqp_c, "_LIB", None)  # as if daqp were another release
        parts, _ = _ocp(name)
        rti = parts.controller.solver
        if variant == "fused" and not rti.fused:
            pytest.skip("no C compiler or no daqp C API here: nothing is fused")
        if variant == "prepared step by step":
            rti._fast = False  # the fused feedback, the preparation's steps from Python
        elif variant != "fused":
            rti.fused = False
        assert (rti.qp.c_workspace is None) == (variant == "wrapper")
        runs.append(simulate(parts.scenario, duration=0.3, parts=parts))
        if variant == "fused":
            assert rti._fast, "the preparation was not fused"
    for run in runs[1:]:
        for key in ("q", "u", "theta"):
            np.testing.assert_array_equal(run.log[key], runs[0].log[key])
    assert np.max(np.abs(runs[0].log["u"])) > 0.1  # [N m]: the controller did act


@pytest.mark.slow
def test_rti_and_converged_snopt_closed_loops_agree():
    """The RTI closed loop is the converged NMPC's: against SNOPT at optimality tolerance
    1e-7 (plain transcription) the joint trajectories differ by less than 1e-6 rad over
    0.15 s."""
    from pydrake.solvers import SnoptSolver

    from mpfc_drake.diagram import make_diagram

    a = simulate(load_scenario("circle_pf", ["controller.solver=rti"]), duration=0.15).log
    scenario = load_scenario("circle_pf", ["controller.solver=snopt"])
    parts = make_diagram(scenario)
    nlp = NlpSolver(parts.controller.ocp, "snopt", 300, lifted=False)
    for opts in (nlp.options, nlp.cold_options):
        opts.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-7)
    parts.controller.solver = nlp
    run = simulate(scenario, duration=0.15, parts=parts)
    assert run.summary["solver_failures"] == 0
    assert np.max(np.abs(a["q"] - run.log["q"])) < 1e-6
    assert np.max(np.abs(a["theta"] - run.log["theta"])) < 1e-5


def test_qp_path_diagnostic_counts_what_the_solver_did():
    from mpfc_drake.ocp.solution import QP_PATHS

    run = simulate(load_scenario("circle_force", ["controller.solver=rti"]), duration=0.2)
    stats, path = run.parts.controller.solver.stats, run.log["qp_path"]
    # Row 0 is the cold start (its last QP is logged); each later row is one QP.
    assert sum(stats.values()) == run.log["iterations"][0] + len(path) - 1
    for i, name in enumerate(QP_PATHS):
        assert np.sum(path[1:] == i) <= stats[name]
    assert np.all(np.isin(path, range(len(QP_PATHS))))
    assert run.summary["qp_library_solves"] == int(np.sum(path == QP_PATHS.index("library")))
    snopt = simulate(load_scenario("circle_pf", ["controller.solver=snopt"]), duration=0.01)
    assert np.all(snopt.log["qp_path"] == -1)


def test_rti_feedback_is_exact_for_a_new_force_and_depth_in_predictive_impedance():
    """(3.31): the force row is linear in the measured f and depth delta_0 (their columns of
    dr/dp): prepared with p_a and fed back with p_b, the RTI gives the plan of a preparation
    with p_b."""
    from mpfc_drake.ocp.model import P_DEPTH
    from mpfc_drake.ocp.problem import PathFollowingOcp

    s = load_scenario("circle_force", ["controller.kind=predictive_impedance",
                                       "controller.force_weight=2000"])
    s.admittance.kind = "none"  # as make_predictive_impedance builds it
    ocp = PathFollowingOcp.from_scenario(s)
    assert ocp.cost.force_residual and ocp.n_param == 5
    theta0 = s.path.theta_min + 0.2
    q0 = ocp.robot.inverse_kinematics(ocp.path.position(theta0))
    x0 = np.concatenate([q0, [0.0, 0.0, theta0, 0.1]])
    pa = ocp.parameters(q0, theta0, -4.0 * ocp.direction(theta0))
    pb = pa.copy()
    pb[P_FORCE] += 0.5
    pb[P_DEPTH] += 2e-4
    W = np.tile([0.2, -0.1, 0.1], (ocp.N, 1))
    X = ocp.rollout(x0, W, pa)
    rti = RtiSolver(ocp)
    rti.prepare(X, W, pa)
    X1, W1, ok1, _ = rti.feedback(x0, pb)
    rti.prepare(X, W, pb)
    X2, W2, ok2, _ = rti.feedback(x0, pb)
    assert ok1 and ok2
    assert np.allclose(W1, W2, rtol=0, atol=1e-7)
    assert np.allclose(X1, X2, rtol=0, atol=1e-9)


@pytest.mark.parametrize(("name", "duration"), [("circle_pf", 1.2), ("circle_force", 0.4)])
def test_riccati_path_equals_the_dense_path(name, duration):
    """At each sample of a closed loop (theta' = 0.4 active from 0.9 s on circle_pf), the
    Riccati active set on the sparse QP (solvers/riccati.py) and DAQP on the condensed one give
    the same step from the same preparation and measurement, to 1e-9."""
    parts, ocp = _ocp(name)
    diffs, active = _riccati_against_dense(
        parts.controller.solver, lambda: simulate(parts.scenario, duration=duration,
                                                  parts=parts))
    assert len(diffs) > 0.9 * duration / ocp.s.period_s
    assert max(diffs) < 1e-9
    if name == "circle_pf":
        assert active >= ocp.N - 1  # theta' <= 0.4 at (nearly) every node


@pytest.mark.parametrize("name", ["lwr7_helix", "lwr7_table_binormal"])
def test_riccati_path_equals_the_dense_path_for_seven_joints(name):
    """The seven-joint state (16 entries, 18 with the admittance's) in the Riccati
    recursion (``sparse=True``; by default only beyond DAQP_MAX_HORIZON): at each sample of
    0.1 s the same step as DAQP on the condensed QP, to 1e-9, the multi-pass solves (a pass resumes
    the backward recursion at the last stage whose active set changed) among them."""
    from mpfc_drake.assembly import make_diagram
    from mpfc_drake.config import load_any_scenario

    scenario = load_any_scenario(name, [])
    parts = make_diagram(scenario)
    ocp = parts.controller.solver.ocp
    assert ocp.nx >= 16 and ocp.N <= DAQP_MAX_HORIZON
    parts.controller.solver = RtiSolver(ocp, sparse=True)  # the Riccati path at N = 10
    passes = []
    diffs, _ = _riccati_against_dense(
        RtiSolver(ocp, sparse=False), lambda: simulate(scenario, parts=parts, duration=0.1),
        closed_loop=parts.controller.solver, passes=passes)
    assert len(diffs) > 0.9 * 0.1 / ocp.s.period_s
    assert max(diffs) < 1e-9
    assert max(passes) >= 2


def test_short_horizons_condensed_and_the_bounded_riccati_path():
    """At N <= DAQP_MAX_HORIZON both arms build the condensed QP; a seven-joint Riccati solver
    asked for (sparse=True) takes at most SHORT_MAX_PASSES passes with the compiled
    condensing as its fallback."""
    from mpfc_drake.assembly import make_diagram as make_any_diagram
    from mpfc_drake.config import load_any_scenario
    from mpfc_drake.solvers.rti import SHORT_MAX_PASSES

    planar, _ = _ocp("circle_pf")
    assert not planar.controller.solver.sparse
    seven = make_any_diagram(load_any_scenario("lwr7_table_binormal", [])).controller.solver
    assert seven.ocp.N <= DAQP_MAX_HORIZON and not seven.sparse
    riccati = RtiSolver(seven.ocp, sparse=True)
    assert riccati.sparse and riccati.riccati.max_passes == SHORT_MAX_PASSES
    assert riccati.condenser.compiled


def test_short_riccati_fallback_is_the_condensed_qp():
    """A seven-joint Riccati solve that gives up (here: no pass allowed) falls back to the
    compiled condensing and DAQP from cold: the closed loop is the condensed solver's, to
    rounding, every sample counted as the fallback (qp_path library)."""
    from mpfc_drake.assembly import make_diagram as make_any_diagram
    from mpfc_drake.config import load_any_scenario

    scenario = load_any_scenario("lwr7_helix", [])
    runs = {}
    for name in ("fallback", "condensed"):
        parts = make_any_diagram(scenario)
        ocp = parts.controller.solver.ocp
        solver = RtiSolver(ocp, sparse=name == "fallback")
        if name == "fallback":
            solver.riccati.max_passes = 0
        parts.controller.solver = solver
        runs[name] = (simulate(scenario, parts=parts, duration=0.05).log["q"], solver.stats)
    (q_f, stats_f), (q_c, stats_c) = runs["fallback"], runs["condensed"]
    assert stats_f["library"] == sum(stats_c.values()) > 10
    assert np.max(np.abs(q_f - q_c)) < 1e-9


def _riccati_against_dense(dense, run, closed_loop=None, passes=None):
    """(the largest differences of W, X and the relative cost of each sample, the largest
    Riccati active set) between a dense and a sparse RtiSolver given the same preparation
    and measurement, over ``run()``: ``closed_loop`` the loop's solver (default ``dense``),
    the other one prepared at its plan each sample; ``passes`` collects the Riccati passes."""
    loop = dense if closed_loop is None else closed_loop
    sparse = RtiSolver(dense.ocp, sparse=True) if loop is dense else loop
    other = sparse if loop is dense else dense
    assert sparse.sparse and not dense.sparse
    diffs, active = [], 0
    original = loop.feedback

    def both(x0, p):
        X, W, ok, cost = original(x0, p)
        if passes is not None:
            passes.append(sparse.riccati.iterations)
        prep = loop._prep
        other.prepare(prep["X"], prep["W"], prep["p"])
        Xo, Wo, oko, costo = other.feedback(x0, p)
        if ok and oko and sparse.last_qp_path != 2:  # 2: the library (inexact) solver
            diffs.append(max(np.max(np.abs(Wo - W)), np.max(np.abs(Xo - X)),
                             abs(costo - cost) / max(abs(cost), 1e-12)))
        nonlocal active
        active = max(active, int(np.count_nonzero(sparse.riccati.act)))
        return X, W, ok, cost

    loop.feedback = both
    run()
    return diffs, active


def test_riccati_resumes_from_the_dense_fallbacks_active_set():
    """At horizon 80 the start at rest (theta on its bound, theta' >= 0) defeats the
    Riccati active set from nothing; the dense fallback's active bounds seed the next
    sample's, so the dense path (about 10 ms a sample there) is taken a few times, not for
    as long as the arm takes to start moving (7 to 80 samples before, with round-off)."""
    scenario = load_scenario("circle_pf", ["controller.solver=rti",
                                           "controller.horizon_steps=80"])
    result = simulate(scenario, duration=0.3)
    path = np.asarray(result.log["qp_path"])
    assert np.all(np.asarray(result.log["solver_ok"]) == 1.0)
    assert np.count_nonzero(path == QP_PATHS.index("library")) <= 3
    assert np.count_nonzero(path == QP_PATHS.index("warm_active_set")) >= 90


def test_horizon_limit_allows_the_long_horizons_the_riccati_path_affords():
    from mpfc_drake.config import ConfigError
    from mpfc_drake.config.limits import MAX_HORIZON_STEPS

    assert MAX_HORIZON_STEPS >= 80
    scenario = load_scenario("circle_pf", ["controller.horizon_steps=80"])
    assert scenario.controller.horizon_steps == 80
    with pytest.raises(ConfigError, match="controller.horizon_steps"):
        load_scenario("circle_pf", [f"controller.horizon_steps={MAX_HORIZON_STEPS + 1}"])


@pytest.mark.parametrize("name, overrides", [
    ("circle_pf", []), ("circle_force", []), ("sine_force", []),
    ("circle_force", ["controller.kind=predictive_impedance", "controller.force_weight=2000"])])
def test_compiled_node_residuals_equal_the_numpy_ones(name, overrides):
    """The cost's node residuals of the horizon in one C call (ocp/cost.py) equal its numpy
    formulas bit for bit at random nodes, outputs and parameters (K = N)."""
    from mpfc_drake.ocp.problem import PathFollowingOcp

    s = load_scenario(name, overrides)
    if overrides:
        s.admittance.kind = "none"  # as make_predictive_impedance builds it
    ocp = PathFollowingOcp.from_scenario(s)
    cost = ocp.cost
    if cost._compiled is None:
        pytest.skip("no C compiler: the numpy residuals only")
    rng = np.random.default_rng(3)
    for _ in range(20):
        Xk = rng.uniform(-1.0, 1.0, (ocp.N, ocp.nx))
        Xk[:, 4] = rng.uniform(-7.0, 1.0, ocp.N)
        y, Jy = rng.uniform(0.2, 0.8, (ocp.N, 2)), rng.uniform(-1.0, 1.0, (ocp.N, 2, 2))
        p = rng.uniform(-5.0, 5.0, ocp.n_param)
        r, Jr = cost.node_residuals(Xk, y, Jy, p)
        r_np, Jr_np = cost._node_residuals_numpy(Xk, y, Jy, p)
        assert r.shape == r_np.shape and Jr.shape == Jr_np.shape
        np.testing.assert_array_equal(r, r_np)
        np.testing.assert_array_equal(Jr, Jr_np)


def test_the_first_sample_starts_from_the_start_solved_at_build_with_the_same_closed_loop():
    from mpfc_drake.diagram import make_diagram

    scenario = load_scenario("circle_force", ["simulation.duration=0.15"])
    warm = simulate(scenario).log
    parts = make_diagram(scenario)
    assert parts.controller._start_plan is not None  # solved at q0 when built
    parts.controller._start_plan = None  # the first sample from the rollout instead
    cold = simulate(scenario, parts=parts).log
    # the start's plan is the first sample's optimum: one Gauss-Newton step confirms it,
    # where the rollout takes several
    assert warm["iterations"][0] == 1 < cold["iterations"][0]
    assert np.all(warm["solver_ok"] == 1.0)
    assert np.max(np.abs(warm["q"] - cold["q"])) < 1e-10
    assert np.max(np.abs(warm["u"] - cold["u"])) < 1e-6


def test_a_start_off_the_warm_start_still_converges_in_the_first_sample():
    from mpfc_drake.diagram import make_diagram

    scenario = load_scenario("circle_force", ["simulation.duration=0.03"])
    parts = make_diagram(scenario)
    X, W = parts.controller._start_plan
    parts.controller._start_plan = (X, W + 0.05)  # a guess that is not the optimum
    run = simulate(scenario, parts=parts).log
    assert run["iterations"][0] > 1
    reference = simulate(scenario).log
    assert np.max(np.abs(run["u"][0] - reference["u"][0])) < 1e-6


def test_one_compiled_model_serves_every_admittance(monkeypatch):
    from mpfc_drake.admittance import Admittance
    from mpfc_drake.ocp import codegen
    from mpfc_drake.ocp.admittance_step import AdmittanceStep
    from mpfc_drake.ocp.arm_model import PlanarArmModel
    from mpfc_drake.ocp.horizon import HorizonKernel

    if codegen._compiler() is None:
        pytest.skip("no C compiler on this machine")
    _, ocp = _ocp("circle_force")
    arm, N, dt = PlanarArmModel(ocp.robot), ocp.N, ocp.s.period_s
    first = HorizonKernel(arm, N, dt, admittance_step=ocp.model.admittance_step,
                          layout=ocp.layout)
    other = AdmittanceStep(Admittance.nominal(2.0, 150.0, 400.0, 5.0, 2e4), dt, (-0.05, 0.05))
    compiled = []
    monkeypatch.setattr(codegen, "_compile", lambda *a, **k: compiled.append(a[1]))
    second = HorizonKernel(arm, N, dt, admittance_step=other, layout=ocp.layout)
    assert compiled == [] and second.compiled  # the same library: no compile
    rng = np.random.default_rng(3)
    X = rng.normal(size=(N, ocp.nx)) * 0.1
    X[:, ocp.layout.gamma] = rng.uniform(-0.01, 0.01, N)
    p = np.zeros(ocp.n_param)
    p[ocp.layout.force], p[ocp.layout.gamma_reference] = 3.0, 2.5e-4
    args = (X, rng.normal(size=(N, ocp.nu)), p, rng.normal(size=(N, 2)))
    Xn = second.linearize(*args)[0].copy()
    # the admittance rows are AdmittanceStep's own numpy step (4.41d) of the other law
    g = ocp.layout.gamma
    expected, _ = other(X[:, g:g + 2], 3.0, 2.5e-4)
    assert np.allclose(Xn[:, g:g + 2], expected, rtol=0, atol=1e-14)
    assert not np.allclose(first.linearize(*args)[0][:, g:g + 2], expected, atol=1e-9)
    first.set_admittance(other)
    for a, b in zip(first.linearize(*args), second.linearize(*args), strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("name", ["lwr7_sphere_force", "circle_pf"])
def test_compiled_sparse_preparation_is_the_step_by_step_one(name):
    """The Riccati path's shift and preparation in two C calls (SparsePreparation) give the
    step-by-step route's closed loop (ocp.shift, ocp.linearize, the stage data) to the bit:
    the seven-joint arm at N = 10 and the planar arm at N = 40."""
    from mpfc_drake.assembly import make_diagram as make_any_diagram
    from mpfc_drake.config import load_any_scenario
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.solvers.preparation import SparsePreparation

    logs = {}
    for route in ("compiled", "step_by_step"):
        if name.startswith("lwr7_"):
            scenario = load_any_scenario(name, [])
            parts = make_any_diagram(scenario)
            solver = RtiSolver(parts.controller.solver.ocp, sparse=True)  # the Riccati path
            parts.controller.solver = solver
            if route == "step_by_step":
                solver._sparse_fast = False
            logs[route] = simulate(scenario, parts=parts, duration=0.05).log
        else:
            scenario = load_scenario(name, ["controller.solver=rti", "controller.horizon_steps=40"])
            parts = make_diagram(scenario)
            solver = parts.controller.solver
            if route == "step_by_step":
                solver._sparse_fast = False
            logs[route] = simulate(scenario, duration=0.05, parts=parts).log
        assert solver.sparse
        assert isinstance(solver._sparse_fast, SparsePreparation) == (route == "compiled")
    for key in ("q", "u"):
        assert np.array_equal(logs["compiled"][key], logs["step_by_step"][key]), key


def _rti_sequence(solver, ocp, x0, p, samples: int, between=None):
    """``samples`` real-time iterations, each from the last plan's x_1 (the model's own
    closed loop) with the force parameter moving; ``between`` runs after each solve (the
    real-time loop's place for the deferred preparation). Returns the plans' inputs."""
    X = ocp.rollout(x0, np.zeros((ocp.N, ocp.nu)), p)
    sol = solver.solve(x0, p, X, np.zeros((ocp.N, ocp.nu)), cold=True)
    X, W = solver.shift(sol.X, sol.W, p)
    plans = []
    for k in range(samples):
        pk = p.copy()
        pk[P_FORCE] = p[P_FORCE] + 0.5 * np.sin(0.3 * k)
        sol = solver.solve(X[0], pk, X, W)
        assert sol.ok
        plans.append(sol.W.copy())
        X, W = solver.shift(sol.X, sol.W, pk)
        if between is not None:
            between()
    return np.array(plans)


@pytest.mark.parametrize("name", ["circle_force", "lwr7_table_binormal"])
def test_deferred_preparation_gives_the_same_plans(name):
    """RTI's preparation left to the caller (NmpcController.defer_preparation, as the LCM
    loop runs it after sending u), run then or by the next solve, gives the very plans of
    the preparation inside the solve, bit for bit, on both arms."""
    from mpfc_drake.diagram import make_diagram

    scenario = load_scenario(name, ["simulation.duration=0.03"])
    plans = []
    for mode in ("in solve", "after", "next solve"):
        parts = make_diagram(scenario)
        controller = parts.controller
        ocp = controller.ocp
        if mode != "in solve":
            assert controller.defer_preparation()
        X0, _ = controller._start_plan
        p = np.zeros(ocp.n_param)
        between = controller.prepare_next if mode == "after" else None
        plans.append(_rti_sequence(controller.solver, ocp, X0[0], p, 30, between))
    assert np.array_equal(plans[0], plans[1])
    assert np.array_equal(plans[0], plans[2])
    assert np.max(np.abs(np.diff(plans[0][:, 0], axis=0))) > 0  # the plans do move


def test_a_failed_deferred_preparation_is_prepared_again_by_the_next_solve(monkeypatch):
    """A deferred preparation that raises leaves no half-written QP behind: the loop's
    prepare_next logs it, and the next solve prepares at its own guess and solves."""
    from mpfc_drake.diagram import make_diagram

    parts = make_diagram(load_scenario("circle_force", ["simulation.duration=0.03"]))
    controller = parts.controller
    ocp, solver = controller.ocp, controller.solver
    assert controller.defer_preparation()
    X0, _ = controller._start_plan
    p = np.zeros(ocp.n_param)
    _rti_sequence(solver, ocp, X0[0], p, 3, controller.prepare_next)
    pending = solver._pending
    assert pending is None
    X = ocp.rollout(X0[0], np.zeros((ocp.N, ocp.nu)), p)
    sol = solver.solve(X0[0], p, X, np.zeros((ocp.N, ocp.nu)))
    X, W = solver.shift(sol.X, sol.W, p)
    pending = solver._pending
    assert pending is not None

    def fail():
        raise RuntimeError("the compiled linearization failed")

    monkeypatch.setattr(pending, "prepare", fail)
    controller.prepare_next()  # logged, not raised
    assert solver._prep is None and solver._pending is None
    sol = solver.solve(X[0], p, X, W)
    assert sol.ok and solver._prep is not None
