"""Figures drawn in processes of their own, beside a program's other work (a sweep's runs).

matplotlib holds the GIL while it lays out and renders, so figures drawn in threads take
turns; here each is drawn in one of ``processes`` worker processes forked from the caller
when the pool starts. A fork copies only the calling thread: start the pool before the
caller's other threads, or while they hold no lock the workers need (the example's one
other thread then, the fork server's reply reader, waits in a read on its own pipe).
Each worker imports matplotlib and the figures' modules once, at start (and draws a first,
small figure, for what matplotlib loads on first use); runs at a lower priority (``nice``),
so that simulations running beside it keep their cores and the figures fill the cores they
leave idle; and leaves SIGINT to the caller, which waits for the figures being drawn.

Jobs wait in the caller, highest ``priority`` first, and go to a worker only once it is
free: a figure asked for late (the sweep's last) starts before the earlier ones queued.
"""

from __future__ import annotations

import heapq
import itertools
import os
import signal
import threading
import traceback
from collections.abc import Callable
from concurrent.futures import Future, wait
from multiprocessing.connection import Connection, Pipe
from multiprocessing.connection import wait as wait_readable
from typing import Any

NICE = 10
"""How much lower the workers' scheduling priority is than the caller's (os.nice)."""


class FigureWorkerError(RuntimeError):
    """A figure worker process exited while it drew a job's figure."""


def _warm(nice: int) -> None:
    """The first worker's start: SIGINT left to the caller, the lower priority, matplotlib
    and the figures' modules imported and a first small figure drawn (the fonts, the
    mathtext parser, Agg's PNG writer: what every first figure pays once)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(nice)
    import io

    import mpfc_drake.plots.sweep  # noqa: F401 - and plots.run: matplotlib, once
    from mpfc_drake.plots.run import _figure

    fig, (ax,) = _figure(1)
    ax.plot([0.0, 1.0], [0.0, 1.0], label=r"$\theta$")
    ax.set_ylabel(r"$\dot q_2$ [rad/s]")
    ax.legend(loc="best", fontsize="small")
    fig.savefig(io.BytesIO(), format="png")


def _serve(conn: Connection) -> None:
    """A worker's loop: (job id, fn, args) in, (job id, ok, result or error) out, until
    None or the end of its pipe."""
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        job_id, fn, args = job
        try:
            reply = (job_id, True, fn(*args))
        except BaseException as e:  # noqa: BLE001 - the caller's to raise
            reply = (job_id, False, e)
        try:
            conn.send(reply)
        except Exception:  # noqa: BLE001 - an unpicklable result or error: its text
            conn.send((job_id, False, RuntimeError(traceback.format_exc(limit=3))))


def _start_workers(n: int, nice: int) -> tuple[int, list[Connection]]:
    """Fork the first worker, which warms up and then forks the others from itself (they
    start warm); returns its pid and the caller's ends of the n pipes."""
    pipes = [Pipe() for _ in range(n)]
    pid = os.fork()
    if pid == 0:  # the first worker
        code = 0
        try:
            for ours, _ in pipes:
                ours.close()
            _warm(nice)
            others = []
            for i in range(1, n):
                child = os.fork()
                if child == 0:
                    for j, (_, theirs) in enumerate(pipes):
                        if j != i:
                            theirs.close()
                    _serve(pipes[i][1])
                    os._exit(0)
                others.append(child)
            for _, theirs in pipes[1:]:
                theirs.close()
            _serve(pipes[0][1])
            for child in others:
                os.waitpid(child, 0)
        except BaseException:  # noqa: BLE001 - its jobs fail in the caller (FigureWorkerError)
            traceback.print_exc()
            code = 1
        finally:
            os._exit(code)
    for _, theirs in pipes:
        theirs.close()
    return pid, [ours for ours, _ in pipes]


class FigureProcesses:
    """``submit(priority, fn, *args)`` -> a Future of ``fn(*args)`` run in a worker process
    (``fn`` a module-level function, it and its arguments picklable). A context manager:
    leaving it waits for the jobs started (a figure is never cut short) after cancelling,
    on an exception, those not started yet, then ends the workers. A worker that dies fails
    the job it draws or is handed (FigureWorkerError) and lifts the reservation; the others
    take the rest."""

    def __init__(self, processes: int = 2, nice: int = NICE, reserved: int = 0):
        """``reserved``: workers kept free for the first job of priority > 0 (the figure
        that waits for the last result, e.g. sweep.png) until it is submitted: the other
        jobs do not start on them, so it need not wait for one to finish."""
        if not 0 <= reserved < processes:
            raise ValueError(f"reserved: must be in [0, {processes}), got {reserved}")
        self._reserved = reserved
        self._pid, conns = _start_workers(processes, nice)
        self._lock = threading.Lock()
        self._waiting: list[tuple[float, int, Callable, tuple, Future]] = []
        self._order = itertools.count()
        self._free = list(conns)
        self._running: dict[int, tuple[Connection, Future]] = {}
        self._alive = set(conns)
        self._reader = threading.Thread(target=self._read, daemon=True,
                                        name="figure-processes")
        self._reader.start()

    def submit(self, priority: float, fn: Callable[..., Any], *args: Any) -> Future:
        future: Future = Future()
        with self._lock:
            heapq.heappush(self._waiting, (-priority, next(self._order), fn, args, future))
            if priority > 0:
                self._reserved = 0
        self._feed()
        return future

    def _feed(self) -> None:
        """Hand the highest-priority waiting jobs to the free workers."""
        failed: list[tuple[Future, str]] = []
        with self._lock:
            while self._waiting:
                if not self._alive:  # every worker gone: nothing will run them
                    failed += [(job[-1], "no figure worker left") for job in self._waiting]
                    self._waiting.clear()
                    break
                if len(self._free) <= self._reserved:
                    break
                _, job_id, fn, args, future = heapq.heappop(self._waiting)
                if not future.set_running_or_notify_cancel():
                    continue
                conn = self._free.pop()
                try:
                    conn.send((job_id, fn, args))
                except OSError:  # it died while free: its pipe is broken
                    failed += [(f, "the figure worker exited") for f in self._forget(conn)]
                    failed.append((future, "the figure worker exited before drawing"))
                    continue
                self._running[job_id] = (conn, future)
        for future, why in failed:
            future.set_exception(FigureWorkerError(why))

    def _forget(self, conn: Connection) -> list[Future]:
        """A worker gone (with the lock held): out of the pool, the reservation lifted (the
        workers left take any job), its running jobs returned, to be failed."""
        self._alive.discard(conn)
        if conn in self._free:
            self._free.remove(conn)
        self._reserved = 0
        lost = [i for i, (c, _) in self._running.items() if c is conn]
        return [self._running.pop(i)[1] for i in lost]

    def _read(self) -> None:
        """The replies: each resolves its job's Future and frees its worker."""
        while True:
            with self._lock:
                conns = list(self._alive)
            if not conns:
                break
            for conn in wait_readable(conns):
                try:
                    job_id, ok, value = conn.recv()
                except (EOFError, OSError):  # the worker is gone
                    with self._lock:
                        lost = self._forget(conn)
                    for future in lost:
                        future.set_exception(FigureWorkerError(
                            "the figure worker exited while drawing"))
                    self._feed()
                    continue
                with self._lock:
                    _, future = self._running.pop(job_id)
                    self._free.append(conn)
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)
                self._feed()

    def close(self, cancel: bool = False) -> None:
        """Wait for every job submitted (``cancel``: for those started only), then end the
        workers. The reservation ends here: the jobs queued take every free worker."""
        with self._lock:
            self._reserved = 0
        self._feed()
        while True:
            with self._lock:
                if cancel:
                    for job in self._waiting:
                        job[-1].cancel()
                    self._waiting.clear()
                futures = [job[-1] for job in self._waiting] + [
                    f for _, f in self._running.values()]
            if not futures:
                break
            wait(futures)
        with self._lock:
            conns = list(self._alive)
        for conn in conns:
            try:
                conn.send(None)
            except OSError:
                pass
        self._reader.join()
        os.waitpid(self._pid, 0)

    def __enter__(self) -> FigureProcesses:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)
