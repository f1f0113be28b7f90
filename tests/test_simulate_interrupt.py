"""simulate()'s SIGINT handling (issue 14 moved its monitor): the first SIGINT ends the run at
the end of the current integrator step and keeps the log; without one the run is whole."""

import os
import signal

import numpy as np
from _signals import needs_sigint
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem

from mpfc_drake.config import load_scenario
from mpfc_drake.diagram import add_controller, add_loggers
from mpfc_drake.simulate import simulate
from mpfc_drake.station import add_station


class _InterruptingZeroTorque(LeafSystem):
    """u = 0 [N m]; sends SIGINT to this process at its first sample at or after ``at_s``."""

    def __init__(self, period_s: float, at_s: float | None):
        super().__init__()
        self.DeclareVectorOutputPort("u", 2, lambda context, out: out.SetFromVector(np.zeros(2)),
                                     prerequisites_of_calc={self.nothing_ticket()})
        self._at = at_s
        self.sent_at = None
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._maybe_interrupt)

    def _maybe_interrupt(self, context):
        if self._at is not None and self.sent_at is None and context.get_time() >= self._at:
            self.sent_at = context.get_time()
            os.kill(os.getpid(), signal.SIGINT)
        return EventStatus.DidNothing()


def _run(at_s):
    scenario = load_scenario("circle_pf")
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    controller = _InterruptingZeroTorque(scenario.controller.period, at_s)
    add_controller(builder, scenario, station, controller=controller)
    add_loggers(builder, station, controller)
    diagram = builder.Build()
    return simulate(diagram, duration=0.3), controller, scenario.controller.period


@needs_sigint
def test_first_sigint_ends_the_run_at_the_next_step_and_keeps_the_log():
    result, controller, period = _run(0.07)
    assert result.summary["interrupted"] is True
    t_end = result.log["t"][-1]
    # The signal arrives at t_k = 0.072 s, amid a chunk of AdvanceTo (they end at 0.03,
    # 0.06, 0.09 s): the run ends within that step, not at the chunk's end.
    assert controller.sent_at is not None and abs(controller.sent_at - 0.07) < period
    assert controller.sent_at - period <= t_end <= controller.sent_at + period
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_uninterrupted_run_is_whole():
    result, controller, _ = _run(None)
    assert result.summary["interrupted"] is False and controller.sent_at is None
    assert len(result.log["t"]) == 101  # rows t_0 .. t_100 = 0.3 s
