"""Linearization of the station: refused where Drake would abort, the continuous view
linearized at a point of the path and checked against a simulation of the station."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from scipy.linalg import expm

from mpfc_drake.assembly import make_diagram
from mpfc_drake.config import load_any_scenario, load_scenario
from mpfc_drake.linearization import (
    LinearizationError,
    contact_operating_point,
    first_order_taylor_approximation,
    linearize,
)
from mpfc_drake.station import Station


@pytest.fixture(scope="module")
def station():
    return Station(load_scenario("circle_force"))


def test_what_drake_would_abort_on_is_refused_first(station):
    ctx = station.CreateDefaultContext()
    station.GetInputPort("u").FixValue(ctx, [0.0, 0.0])
    with pytest.raises(LinearizationError, match="discrete state groups .* beside 4 "
                                                 "continuous states"):
        first_order_taylor_approximation(station, ctx)
    with pytest.raises(LinearizationError, match=r"station.continuous_view\(q\)"):
        linearize(station, ctx)
    env = station.environment
    env_ctx = env.CreateDefaultContext()
    env.GetInputPort("state").FixValue(env_ctx, np.zeros(4))
    with pytest.raises(LinearizationError, match="no AutoDiffXd form"):
        linearize(env, env_ctx)


def test_contact_view_is_an_equilibrium_and_predicts_the_station(station):
    q0 = contact_operating_point(station, station.theta0 + 1.0, 10.0)
    view = station.continuous_view(q0)
    # the spring's 10 N along the normal: |J^-T tau0| = 10 N
    jac = station.task.robot.tool_jacobian(q0)
    assert np.linalg.norm(np.linalg.solve(jac.T, view.contact_force0)) == pytest.approx(
        10.0, rel=1e-6)
    lin = linearize(view, view.context_at(), equilibrium_check_tolerance=1e-6)
    A, B = lin.A(), lin.B()
    M = station.task.robot.mass_matrix(q0)
    np.testing.assert_allclose(B[2:], np.linalg.inv(M), rtol=1e-6)
    assert np.all(np.abs(np.linalg.eigvals(A).real) < 1e-9)  # undamped spring, no friction

    # the station itself, from x0 + dx with u held: the linear model's prediction
    dx = np.array([2e-6, -1e-6, 0.0, 0.0])
    ctx = station.CreateDefaultContext()
    station.GetInputPort("u").FixValue(ctx, -view.contact_force0)
    plant_ctx = station.plant.GetMyMutableContextFromRoot(ctx)
    station.plant.SetPositionsAndVelocities(plant_ctx, view.x0 + dx)
    sim = Simulator(station, ctx)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    t = 0.02
    sim.AdvanceTo(t)
    x = station.plant.GetPositionsAndVelocities(plant_ctx) - view.x0
    predicted = expm(A * t) @ dx
    assert np.linalg.norm(x[:2] - dx[:2]) > 0.1 * np.linalg.norm(dx)  # the spring moved it
    assert np.linalg.norm(x - predicted) < 1e-3 * np.linalg.norm(predicted)


def test_seven_joint_view_free_space():
    scenario = load_any_scenario("lwr7_helix")
    parts = make_diagram(scenario)
    station = parts.station
    view = station.continuous_view(station.q0)
    lin = linearize(view, view.context_at(np.zeros(7)), equilibrium_check_tolerance=1e-9)
    plant = station.plant
    pctx = plant.CreateDefaultContext()
    plant.SetPositions(pctx, station.q0)
    np.testing.assert_allclose(lin.B()[7:], np.linalg.inv(plant.CalcMassMatrix(pctx)),
                               rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(lin.A()[7:, :7], 0.0, atol=1e-9)  # gravity compensated
