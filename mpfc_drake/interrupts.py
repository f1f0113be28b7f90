"""Signals that end a run early without losing it.

While a simulation runs, the first signal ends it at the end of the current integrator step
and the log so far is kept; while its output is written, signals wait until it is whole.
``simulate()`` alone catches SIGINT; ``mpfc-drake simulate`` also SIGTERM and SIGHUP
(RUN_SIGNALS). A signal that is ignored when the handlers would be installed (nohup, a
background job) stays ignored, and handlers are installed only in the main thread.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import ClassVar

RUN_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals ``mpfc-drake simulate`` turns into an interrupted run (exit 128 + N)."""


def exit_code(signum: int) -> int:
    """The shell's exit code of a process ended by ``signum`` (128 + N: 130, 143, 129)."""
    return 128 + int(signum)


def install_handlers(signals: Iterable[int], handler) -> dict:
    """``handler`` for each of ``signals`` that is not ignored (an ignored one stays so), in
    the main thread only; returns the handlers it replaced (for restore_handlers)."""
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for s in signals:
            if signal.getsignal(s) is not signal.SIG_IGN:
                previous[s] = signal.signal(s, handler)
    return previous


def restore_handlers(previous: dict) -> None:
    """Put back the handlers install_handlers replaced."""
    for s, handler in previous.items():
        signal.signal(s, handler)


class Interrupted(KeyboardInterrupt):
    """A signal that ends the command now (before a run starts, or a second one during it),
    raised like KeyboardInterrupt; ``signum``: the signal."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signal.Signals(signum)


class InterruptSignals:
    """While active: ``signals`` caught in the main thread (those not ignored), the first
    one's number kept (``signum``). What a signal does depends on the phase: by default it
    raises Interrupted (nothing to keep yet); inside ``stopping(on_first)`` the first calls
    ``on_first`` (end the run at the next step) and a second raises; when deferred
    each is only recorded (the output is being written). ``defer_after_run``: once a
    ``stopping`` phase ends, signals are deferred until this instance exits (the run's log
    is collected and written: a command that saves its run)."""

    _active: ClassVar[list[InterruptSignals]] = []

    def __init__(self, signals: Iterable[int] = (signal.SIGINT,), defer_after_run: bool = False):
        self.signals = tuple(signal.Signals(s) for s in signals)
        self.defer_after_run = defer_after_run
        self.signum: signal.Signals | None = None
        self._previous: dict[signal.Signals, object] = {}
        self._mode = "raise"
        self._on_first: Callable[[], None] | None = None
        self._stops = 0

    @classmethod
    def active(cls) -> InterruptSignals | None:
        """The innermost active instance (None: none)."""
        return cls._active[-1] if cls._active else None

    def is_set(self) -> bool:
        """Whether a signal arrived inside ``stopping`` (the run was asked to end)."""
        return self._stops > 0

    def _handler(self, signum, frame) -> None:
        first = self.signum is None
        if first:
            self.signum = signal.Signals(signum)
        if self._mode == "deferred":
            return
        if self._mode == "stopping" and self._stops == 0:
            self._stops += 1
            if self._on_first is not None:
                self._on_first()
            return
        raise Interrupted(signum)

    @contextmanager
    def stopping(self, on_first: Callable[[], None] | None = None) -> Iterator[InterruptSignals]:
        """The run phase: the first signal calls ``on_first`` and sets ``is_set()``."""
        mode, self._mode, self._on_first = self._mode, "stopping", on_first
        try:
            yield self
        finally:
            self._mode = "deferred" if self.defer_after_run else mode
            self._on_first = None

    def __enter__(self) -> InterruptSignals:
        self._previous = install_handlers(self.signals, self._handler)
        InterruptSignals._active.append(self)
        return self

    def __exit__(self, *exc) -> bool:
        InterruptSignals._active.remove(self)
        restore_handlers(self._previous)
        self._previous = {}
        return False


@contextmanager
def signals_blocked(signals: Iterable[int] = RUN_SIGNALS) -> Iterator[None]:
    """Hold ``signals`` at the OS level for a few system calls that must not be cut apart
    (two renames); they are delivered after the block. In the main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, set(signals))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
