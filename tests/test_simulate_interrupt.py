"""simulate()'s SIGINT handling (its monitor in the run loop): the first SIGINT ends the run at
the end of the current integrator step and keeps the log; without one the run is whole. The
command's: SIGTERM and SIGHUP like SIGINT (exit 143, 129), a signal during the final write
deferred until the run is whole, an ignored signal left ignored."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _signals import default_sigint, needs_sigint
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


# ----------------------------------------------------------------------------- the command

ROOT = Path(__file__).resolve().parents[1]


def _skip_if_ignored(signum):
    if signal.getsignal(signum) is signal.SIG_IGN:
        pytest.skip(f"the test runner ignores {signal.Signals(signum).name} (its children "
                    "inherit that, and an ignored signal stays ignored)")


def _signal_a_run(tmp_path, scenario: str, signum) -> tuple[int, str, str, Path]:
    """``mpfc-drake simulate SCENARIO`` of 60 s in a child (SIGINT at its default, as a
    terminal starts it), ``signum`` sent once its progress bar shows: (exit code, stdout,
    stderr, --out)."""
    if signum != signal.SIGINT:
        _skip_if_ignored(signum)
    out = tmp_path / "run"
    err = tmp_path / "stderr.txt"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with open(err, "w") as ferr:
        proc = subprocess.Popen([sys.executable, "-m", "mpfc_drake.cli", "simulate", scenario,
                                 "--duration", "60", "--progress", "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=ferr, env=env, cwd=tmp_path,
                                preexec_fn=default_sigint)
        try:
            deadline = time.monotonic() + 300
            while "step" not in err.read_text() and time.monotonic() < deadline:
                time.sleep(0.2)  # the progress bar: the simulation has started
            time.sleep(0.5)
            proc.send_signal(signum)
            stdout, _ = proc.communicate(timeout=120)
        finally:
            proc.kill()
    return proc.returncode, stdout.decode(), err.read_text(), out


def _check_saved_so_far(code, stdout, err, out, signum):
    assert code == 128 + signum, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and json.loads(stdout)["interrupted"] is True
    log = np.load(out / "log.npz")
    assert 0 < summary["steps"] == len(log["t"]) and log["t"][-1] < 60
    assert f" s ({signal.Signals(signum).name}): wrote the log so far to" in err
    assert "interrupted at t = " in err
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".")) == []


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_sigint_sigterm_and_sighup_save_the_log_so_far(tmp_path, signum):
    _check_saved_so_far(*_signal_a_run(tmp_path, "impedance_circle", signum), signum)


@pytest.mark.slow
def test_sigterm_saves_a_seven_joint_run_so_far(tmp_path):
    _check_saved_so_far(*_signal_a_run(tmp_path, "lwr7_table_binormal", signal.SIGTERM),
                        signal.SIGTERM)


def test_a_signal_while_the_finished_run_is_written_waits_until_it_is_whole(
        tmp_path, capsys, monkeypatch):
    _skip_if_ignored(signal.SIGINT)
    import mpfc_drake.runner as sim
    from mpfc_drake.cli import main

    real = sim.dump_scenario

    def interrupted_dump(scenario):  # Ctrl-C amid save_result, after log.npz
        os.kill(os.getpid(), signal.SIGINT)
        return real(scenario)

    monkeypatch.setattr(sim, "dump_scenario", interrupted_dump)
    out = tmp_path / "run"
    assert main(["simulate", "impedance_wall", "--duration", "0.03", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert f"interrupted (SIGINT) while writing the finished run: wrote the whole run to {out}" \
        in err
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "scenario.yaml", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is False and summary["steps"] == 11  # t_0 .. t_10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_an_ignored_signal_stays_ignored_the_others_are_caught_and_restored():
    from mpfc_drake.interrupts import RUN_SIGNALS, InterruptSignals

    before = {s: signal.getsignal(s) for s in RUN_SIGNALS}
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with InterruptSignals(RUN_SIGNALS) as signals:
            assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
            for s in (signal.SIGINT, signal.SIGTERM):
                if before[s] is not signal.SIG_IGN:
                    assert signal.getsignal(s) == signals._handler
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        for s in (signal.SIGINT, signal.SIGTERM):
            assert signal.getsignal(s) is before[s]
    finally:
        signal.signal(signal.SIGHUP, before[signal.SIGHUP])
