"""Figures drawn in processes of their own, beside a program's other work (a sweep's runs).

matplotlib holds the GIL while it lays out and renders, so figures drawn in threads take
turns; here each is drawn in one of ``processes`` worker processes forked from the caller
when the pool starts (call it while the caller has no other thread: a fork copies one
thread). Each worker imports matplotlib and the figures' modules once, at start (and
draws a first, small figure, for what matplotlib loads on first use); runs at
a lower priority (``nice``), so that simulations running beside it keep their cores and
the figures fill the cores they leave idle; and leaves SIGINT to the caller, which waits
for the figures being drawn.

Jobs wait in the caller, highest ``priority`` first, and go to a worker only once it is
free: a figure asked for late (the sweep's last) starts before the earlier ones queued.
"""

from __future__ import annotations

import heapq
import itertools
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Future, wait
from typing import Any

NICE = 19
"""How much lower the workers' scheduling priority is than the caller's (os.nice)."""


def _start_worker(nice: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(nice)
    import io

    import mpfc_drake.plots.sweep  # noqa: F401 - and plots.run: matplotlib, once
    from mpfc_drake.plots.run import _figure

    # What every first figure pays once (the fonts, the mathtext parser, Agg's PNG
    # writer), paid here, before a figure is asked for.
    fig, (ax,) = _figure(1)
    ax.plot([0.0, 1.0], [0.0, 1.0], label=r"$\theta$")
    ax.set_ylabel(r"$\dot q_2$ [rad/s]")
    ax.legend(loc="best", fontsize="small")
    fig.savefig(io.BytesIO(), format="png")


class FigureProcesses:
    """``submit(priority, fn, *args)`` -> a Future of ``fn(*args)`` run in a worker process
    (``fn`` a module-level function, it and its arguments picklable). A context manager:
    leaving it waits for the jobs started (a figure is never cut short) after cancelling,
    on an exception, those not started yet, then ends the workers."""

    def __init__(self, processes: int = 2, nice: int = NICE):
        self.slots = processes
        self._pool = multiprocessing.get_context("fork").Pool(
            processes, initializer=_start_worker, initargs=(nice,))
        self._lock = threading.Lock()
        self._waiting: list[tuple[float, int, Callable, tuple, Future]] = []
        self._order = itertools.count()
        self._started: list[Future] = []

    def submit(self, priority: float, fn: Callable[..., Any], *args: Any) -> Future:
        future: Future = Future()
        with self._lock:
            heapq.heappush(self._waiting, (-priority, next(self._order), fn, args, future))
        self._feed()
        return future

    def _feed(self) -> None:
        """Hand the highest-priority waiting jobs to the free workers."""
        while True:
            with self._lock:
                busy = sum(not f.done() for f in self._started)
                if busy >= self.slots or not self._waiting:
                    return
                _, _, fn, args, future = heapq.heappop(self._waiting)
                if not future.set_running_or_notify_cancel():
                    continue
                self._started.append(future)
            self._pool.apply_async(fn, args, callback=self._finisher(future, False),
                                   error_callback=self._finisher(future, True))

    def _finisher(self, future: Future, failed: bool) -> Callable[[Any], None]:
        def finish(value: Any) -> None:  # in the pool's result thread
            if failed:
                future.set_exception(value)
            else:
                future.set_result(value)
            self._feed()
        return finish

    def close(self, cancel: bool = False) -> None:
        """Wait for every job submitted (``cancel``: for those started only), then end the
        workers."""
        while True:
            with self._lock:
                if cancel:
                    for job in self._waiting:
                        job[-1].cancel()
                    self._waiting.clear()
                futures = [job[-1] for job in self._waiting] + list(self._started)
            wait(futures)
            with self._lock:
                if not self._waiting:
                    break
        self._pool.close()
        self._pool.join()

    def __enter__(self) -> FigureProcesses:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)
