"""mpfc_drake/log.py, the one log layout of both arms: rows at t_k, the sampled blocks' values
from the logger's next row, the joint count from the logged state, the task's dimension from
y, NaN columns for the ports a script's controller lacks."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from mpfc_drake.log import read_loggers, write_log
from mpfc_drake.systems.controller_base import DIAGNOSTIC_FIELDS, DIAGNOSTICS, REFERENCE

PERIOD_S = 0.01


class _Clock(LeafSystem):
    """Every element of its output is the time t [s]."""

    def __init__(self, size: int):
        super().__init__()
        self.DeclareVectorOutputPort("t", size, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(np.full(output.size(), context.get_time()))


def _log(n: int, m: int, controller: tuple[str, ...], sampled: bool) -> dict:
    """The log of loggers on clocks of the station's and ``controller``'s signal sizes, run
    to 0.1 s (11 samples)."""
    sizes = {"state": 2 * n, "x_est": 2 * n, "y": m, "f_contact": m, "f_measured": m,
             "u": n, "reference": len(REFERENCE), "diagnostics": len(DIAGNOSTICS)}
    names = ("state", "x_est", "y", "f_contact", "f_measured", *controller)
    builder = DiagramBuilder()
    loggers = {name: LogVectorOutput(builder.AddSystem(_Clock(sizes[name])).get_output_port(),
                                     builder, PERIOD_S) for name in names}
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.1 + 1e-9)
    return read_loggers(loggers, simulator.get_context(), sampled)


@pytest.mark.parametrize(("n", "m"), [(2, 2), (7, 3)])
def test_rows_and_shapes_of_either_arm(n, m):
    log = _log(n, m, ("u", "reference", "diagnostics"), sampled=True)
    t = log["t"]
    np.testing.assert_allclose(t, PERIOD_S * np.arange(10), atol=1e-12)  # rows 0..K-1, K = 10
    assert log["q"].shape == log["v"].shape == log["v_est"].shape == log["u"].shape == (10, n)
    assert log["y"].shape == log["f_contact"].shape == log["f_measured"].shape == (10, m)
    for key in ("q", "v", "y", "f_contact"):  # physical: at t_k
        np.testing.assert_allclose(log[key], np.broadcast_to(t[:, None], log[key].shape))
    for key in ("v_est", "f_measured", "u", *REFERENCE, *DIAGNOSTIC_FIELDS.values()):
        value = log[key] if log[key].ndim == 2 else log[key][:, None]
        np.testing.assert_allclose(value, np.broadcast_to(t[:, None] + PERIOD_S, value.shape))


def test_a_feedthrough_controller_without_reference_or_diagnostics():
    log = _log(7, 3, ("u",), sampled=False)
    np.testing.assert_allclose(log["u"], np.broadcast_to(log["t"][:, None], (10, 7)))
    for key in (*REFERENCE, *DIAGNOSTIC_FIELDS.values()):
        assert log[key].shape == (10,) and np.isnan(log[key]).all(), key


def test_a_station_alone_has_its_fields_only(tmp_path):
    log = _log(7, 3, (), sampled=True)
    assert set(log) == {"t", "q", "v", "v_est", "y", "f_contact", "f_measured"}
    written = np.load(write_log(log, tmp_path / "log.npz"))
    assert sorted(written.files) == sorted(log)
    np.testing.assert_array_equal(written["f_measured"], log["f_measured"])
    assert [p.name for p in tmp_path.iterdir()] == ["log.npz"]
