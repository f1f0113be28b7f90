"""plots.processes: jobs drawn in forked worker processes, highest priority first, their
errors returned to the caller, every started job finished before the pool ends; plot_run's
``names`` (the figures shared out among processes)."""

import os
import time

import pytest

from mpfc_drake.plots.names import RUN_FIGURES, run_figure_names
from mpfc_drake.plots.processes import FigureProcesses, FigureWorkerError


def _pid_and_nice(delay_s: float = 0.0) -> tuple[int, int]:
    time.sleep(delay_s)
    return os.getpid(), os.nice(0)


def _stamp(path: str, delay_s: float) -> float:
    time.sleep(delay_s)
    with open(path, "a") as f:
        f.write(f"{os.path.basename(path)}\n")
    return time.monotonic()


def _fail() -> None:
    raise ValueError("no figure")


def test_jobs_run_in_niced_workers_and_errors_come_back():
    with FigureProcesses(2, nice=3) as figures:
        pid, nice = figures.submit(0, _pid_and_nice).result(timeout=60)
        failed = figures.submit(0, _fail)
        with pytest.raises(ValueError, match="no figure"):
            failed.result(timeout=60)
    assert pid != os.getpid()
    assert nice == os.nice(0) + 3


def test_a_late_high_priority_job_starts_before_those_queued(tmp_path):
    with FigureProcesses(1, nice=0) as figures:
        first = figures.submit(0, _stamp, str(tmp_path / "first"), 0.5)  # occupies the worker
        time.sleep(0.1)
        low = figures.submit(0, _stamp, str(tmp_path / "low"), 0.0)
        high = figures.submit(5, _stamp, str(tmp_path / "high"), 0.0)
    assert first.result() < high.result() < low.result()


def test_leaving_on_an_error_cancels_the_waiting_jobs_and_finishes_the_started(tmp_path):
    with pytest.raises(KeyboardInterrupt), FigureProcesses(1, nice=0) as figures:
        started = figures.submit(0, _stamp, str(tmp_path / "started"), 0.5)
        time.sleep(0.1)
        waiting = figures.submit(0, _stamp, str(tmp_path / "waiting"), 0.0)
        raise KeyboardInterrupt
    assert started.done() and not started.cancelled()
    assert (tmp_path / "started").exists()
    assert waiting.cancelled() and not (tmp_path / "waiting").exists()


def _span(delay_s: float) -> tuple[float, float]:
    start = time.monotonic()
    time.sleep(delay_s)
    return start, time.monotonic()


def test_a_reserved_worker_waits_for_the_first_urgent_job():
    with FigureProcesses(2, nice=0, reserved=1) as figures:
        time.sleep(3.0)  # both workers started (the first imports matplotlib)
        low = [figures.submit(0, _span, 0.4) for _ in range(2)]
        time.sleep(0.2)
        urgent = figures.submit(1, _span, 0.3)
        (a0, a1), (b0, b1) = (f.result(timeout=60) for f in low)
        u0, u1 = urgent.result(timeout=60)
    assert u0 < a1  # the urgent job at once, on the reserved worker
    assert b0 >= a1 - 0.05  # the second low job waited for the one unreserved worker
    assert b0 < u1  # (the first to be free again: the reservation is lifted)
    with pytest.raises(ValueError, match="reserved"):
        FigureProcesses(2, reserved=2)


def _die() -> None:
    os._exit(3)


def test_a_dead_worker_fails_its_job_and_the_other_takes_the_rest():
    with FigureProcesses(2, nice=0) as figures:
        dead = figures.submit(0, _die)
        with pytest.raises(FigureWorkerError):
            dead.result(timeout=60)
        pids = {figures.submit(0, _pid_and_nice, 0.05).result(timeout=60)[0] for _ in range(3)}
    assert len(pids) == 1  # the one worker left


def _pid_and_matplotlib(delay_s: float) -> tuple[int, bool]:
    time.sleep(delay_s)  # long enough that the other job goes to the other worker
    return os.getpid(), _has_matplotlib()


def test_both_workers_serve_warm():
    with FigureProcesses(2, nice=0) as figures:
        jobs = [figures.submit(0, _pid_and_matplotlib, 0.3) for _ in range(2)]  # one each
        (pid_a, warm_a), (pid_b, warm_b) = (job.result(timeout=60) for job in jobs)
    assert pid_a != pid_b and warm_a and warm_b


def test_a_worker_dead_while_free_fails_the_job_handed_to_it_and_not_the_pool():
    """A worker that dies idle: the job handed to it fails (its pipe is broken), the
    reservation is lifted, the other worker takes the rest and the pool closes."""
    with FigureProcesses(2, nice=0, reserved=1) as figures:
        pids = {figures.submit(0, _pid_and_nice, 0.0).result(timeout=60)[0] for _ in range(2)}
        (pid,) = pids  # the unreserved worker, twice
        os.kill(pid, 9)
        time.sleep(0.5)
        results = []
        for _ in range(3):
            try:
                results.append(figures.submit(0, _pid_and_nice, 0.0).result(timeout=60)[0])
            except FigureWorkerError:
                results.append(None)
    assert pid not in results and any(r is not None for r in results)


def _has_matplotlib() -> bool:
    import sys

    return "matplotlib.figure" in sys.modules


def test_run_figure_names_follow_the_environment():
    from mpfc_drake.config import load_scenario

    assert run_figure_names(load_scenario("circle_pf")) == [
        n for n in RUN_FIGURES if n not in ("force", "stiffness")]
    assert "force" in run_figure_names(load_scenario("circle_force"))
    assert "stiffness" in run_figure_names(load_scenario(
        "circle_force", ["environment.stiffness_amplitude=1000"]))
