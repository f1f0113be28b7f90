"""Shared OCP instances of the solver tests (imported by test modules; pytest puts tests/ on
sys.path)."""

import numpy as np

from mpfc_drake.solvers.nlp import reference_solver


def second_sample(ocp, x0, p):
    """The reference's cold plan from x0, then its warm solve at the second sample from the
    shifted plan (parameters p at both): (x1, X_guess, W_guess, reference solution at x1)."""
    ref = reference_solver(ocp)
    W0 = np.zeros((ocp.N, ocp.nu))
    first = ref.solve(x0, p, ocp.rollout(x0, W0, p), W0, cold=True)
    assert first.ok, first.status
    x1 = first.X[1]
    Xg, Wg = ocp.shift(first.X, first.W, p)
    best = ref.solve(x1, p, Xg, Wg)  # not .ok: SNOPT may stop just short of 1e-9
    return x1, Xg, Wg, best


def check_solution(ocp, sol, x1, best, rel_cost, p, du0=1e-2):
    """A solve from x1 is feasible (defects, bounds) and at the reference's optimum."""
    assert sol.ok, sol.status
    assert np.allclose(sol.X[0], x1)
    assert abs(sol.cost - best.cost) <= rel_cost * abs(best.cost)
    defects = [np.max(np.abs(ocp.step(sol.X[k], sol.W[k], p) - sol.X[k + 1]))
               for k in range(ocp.N)]
    assert max(defects) < 1e-8
    tol = 1e-9
    assert np.all(sol.X[1:] >= ocp.x_lower - tol) and np.all(sol.X[1:] <= ocp.x_upper + tol)
    assert np.all(sol.W >= ocp.w_lower - tol) and np.all(sol.W <= ocp.w_upper + tol)
    assert np.max(np.abs(sol.W[0, :2] - best.W[0, :2])) < du0  # N m, the applied input


def rti_qp_instances(parts, duration):
    """The condensed QPs of the RTI in a closed loop of ``parts`` (make_diagram) over
    ``duration`` s, each as solved: (H, b, G, lo, hi, dW, DAQP's multipliers or None when
    the library solver solved it); lo, hi bound [I; G] dW (inputs first)."""
    from mpfc_drake.simulate import simulate

    rti = parts.controller.solver
    seen = []
    original = rti._solve_qp

    def recorded(prep, b, lo, hi):
        dw = original(prep, b, lo, hi)
        if dw is not None:
            lam = None if rti.last_qp_path == 2 else rti.qp.lam.copy()  # 2: library
            seen.append((prep["H"].copy(), b.copy(), np.array(prep["G"]), lo.copy(),
                         hi.copy(), dw.copy(), lam))
        return dw

    rti._solve_qp = recorded
    fused = rti.condenser.feedback_solve if rti.fused else None
    if fused is not None:  # the feedback phase in one C call (Condenser.feedback_solve)

        def recorded_fused(x0, p):
            flag = fused(x0, p)
            if flag == 1:
                prep = rti._prep
                b, _, lo, hi, _, _ = rti.condenser.last_feedback()
                c = rti.qp.c_workspace
                seen.append((prep["H"].copy(), b.copy(), np.array(prep["G"]), lo.copy(),
                             hi.copy(), c.x.copy(), c.lam.copy()))
            return flag

        rti.condenser.feedback_solve = recorded_fused
    simulate(parts.scenario, duration=duration, parts=parts)
    rti._solve_qp = original
    if fused is not None:
        del rti.condenser.feedback_solve
    return seen
