"""A loop process set up as a robot's control loop is, and the per-cycle account of where
a cycle's time went.

:func:`setup_realtime` puts the process on one CPU of its own (affinity) and under
SCHED_FIFO at a priority; :func:`lock_memory`, just before the loop, mlockall(MCL_CURRENT |
MCL_FUTURE) with a prefaulted heap, so that no page of the loop is paged out, or faulted in
more than once, while it runs; :class:`LoopGc` keeps Python's garbage collector out of the loop;
:func:`realtime_loop` is the three together (with :func:`freeze_heap`) around a loop.

:class:`CycleProbe` reads, per cycle, the thread's page faults and context switches
(getrusage(RUSAGE_THREAD)), the CPU it ran on and the time spent in Python's garbage
collector: the causes of a long cycle that its phase times alone do not show.
"""

from __future__ import annotations

import ctypes
import gc
import os
import resource
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from mpfc_drake.config import ConfigError

#: mlockall's flags (sys/mman.h).
MCL_CURRENT, MCL_FUTURE = 1, 2
#: The heap grown under the lock (populated at once), and kept by malloc afterwards [bytes].
PREFAULT_HEAP_BYTES = 64 << 20
#: mallopt's parameters (malloc.h): never give heap back to the system, never mmap a block.
M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4

_libc = ctypes.CDLL(None, use_errno=True)


@dataclass(frozen=True)
class RealtimeSettings:
    """How a loop process runs: ``priority`` SCHED_FIFO 1-99 (0: the normal scheduler),
    ``cpu`` the one CPU it may run on (None: any), ``lock_memory`` mlockall with a
    prefaulted heap (lock_memory), ``gc_in_loop`` whether Python's garbage collector may
    run inside the loop (False: disabled for the loop, collected after it), ``spin_wait``
    whether the loop waits for its next message or period polling (yielding to its own
    priority) instead of blocking in the kernel."""

    priority: int = 0
    cpu: int | None = None
    lock_memory: bool = False
    gc_in_loop: bool = True
    spin_wait: bool = False

    def as_dict(self) -> dict:
        return {"rt_priority": self.priority, "cpu": self.cpu,
                "lock_memory": self.lock_memory, "gc_in_loop": self.gc_in_loop,
                "wait": "spin" if self.spin_wait else "block"}


def parse_cpu(text: str, role_default: int | None, priority: int,
              key: str = "--cpu") -> int | None:
    """``--cpu``'s value: ``any`` (None), ``auto`` (under SCHED_FIFO, ``priority`` > 0:
    ``role_default``, the last CPU when it does not exist; else, or for a None
    ``role_default``, any) or a CPU number this process may run on; ConfigError otherwise."""
    allowed = sorted(os.sched_getaffinity(0))
    if text == "any" or (text == "auto" and (priority == 0 or role_default is None)):
        return None
    if text == "auto":
        return role_default if role_default in allowed else allowed[-1]
    try:
        cpu = int(text)
    except ValueError:
        cpu = None
    if cpu not in allowed:
        raise ConfigError(f"{key}: must be any, auto or one of the CPUs {allowed}, got {text!r}")
    return cpu


def set_realtime_priority(priority: int) -> None:
    """Run this process under SCHED_FIFO at ``priority`` (1-99; 0 leaves it as it is), as a
    robot's control loop runs; ConfigError where that is not permitted."""
    if priority == 0:
        return
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise ConfigError(f"--rt-priority: must be 0 (off) or within [{lo}, {hi}], "
                          f"got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise ConfigError("--rt-priority: SCHED_FIFO is not permitted here (needs root or "
                          "CAP_SYS_NICE); give 0") from None


def lock_memory() -> None:
    """mlockall(MCL_CURRENT | MCL_FUTURE), then the heap grown by PREFAULT_HEAP_BYTES (a
    locked mapping is populated when it is made) and malloc told to keep what it has and
    never to mmap a block: the loop's memory stays resident (ConfigError where the lock is
    not permitted). A stack page the loop touches first is faulted in once, then kept."""
    _libc.mallopt(M_TRIM_THRESHOLD, ctypes.c_int(2**31 - 1))
    _libc.mallopt(M_MMAP_MAX, ctypes.c_int(0))
    if _libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        raise ConfigError(f"--lock-memory: mlockall failed ({os.strerror(err)}; needs root "
                          "or CAP_IPC_LOCK and RLIMIT_MEMLOCK); give --no-lock-memory")
    block = ctypes.create_string_buffer(PREFAULT_HEAP_BYTES)  # populated, then kept by malloc
    del block


def check_lock_memory() -> None:
    """ConfigError, before any work, where mlockall of a whole process cannot succeed."""
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if os.geteuid() != 0 and soft != resource.RLIM_INFINITY:
        raise ConfigError("--lock-memory: mlockall needs root, CAP_IPC_LOCK or an unlimited "
                          "RLIMIT_MEMLOCK (ulimit -l unlimited); give --no-lock-memory")


def setup_realtime(settings: RealtimeSettings) -> None:
    """Apply ``settings``' CPU and priority to this process now, before its work (the memory
    lock and the collector are the loop's: :func:`lock_memory`, :class:`LoopGc`)."""
    if settings.lock_memory:
        check_lock_memory()
    if settings.cpu is not None:
        os.sched_setaffinity(0, {settings.cpu})
    set_realtime_priority(settings.priority)


def _sched_getcpu() -> int:
    return _libc.sched_getcpu()


class CycleProbe:
    """Per cycle: the thread's minor and major page faults, voluntary and involuntary
    context switches (preemptions), the CPU it ended on, the time [s] in the garbage
    collector and the thread's CPU time [s], between :meth:`start` and :meth:`stop` (which
    returns them as a dict of FIELDS).

    On a virtual machine whose kernel accounts steal time (``CONFIG_PARAVIRT_TIME_ACCOUNTING``)
    the thread's CPU time leaves out the time the hypervisor took the virtual CPU away: a
    cycle whose wall time is well above ``cpu_s`` with no context switch lost that time to
    the host, not to this process."""

    FIELDS = ("minor_faults", "major_faults", "voluntary_switches", "preemptions", "cpu",
              "gc_s", "cpu_s")

    def __init__(self):
        self._gc_total = 0.0
        self._gc_start = 0.0
        self._start = (0, 0, 0, 0, 0.0)
        self._cpu = 0.0

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._gc_start = time.perf_counter()
        else:
            self._gc_total += time.perf_counter() - self._gc_start

    def __enter__(self):
        gc.callbacks.append(self._on_gc)
        return self

    def __exit__(self, *exc):
        gc.callbacks.remove(self._on_gc)
        return False

    def start(self) -> None:
        r = resource.getrusage(resource.RUSAGE_THREAD)
        self._start = (r.ru_minflt, r.ru_majflt, r.ru_nvcsw, r.ru_nivcsw, self._gc_total)
        self._cpu = time.thread_time()

    def stop(self) -> dict:
        r = resource.getrusage(resource.RUSAGE_THREAD)
        minflt, majflt, nvcsw, nivcsw, gc0 = self._start
        return {"minor_faults": r.ru_minflt - minflt, "major_faults": r.ru_majflt - majflt,
                "voluntary_switches": r.ru_nvcsw - nvcsw, "preemptions": r.ru_nivcsw - nivcsw,
                "cpu": _sched_getcpu(), "gc_s": self._gc_total - gc0,
                "cpu_s": time.thread_time() - self._cpu}


class LoopGc:
    """Python's garbage collector for a loop: left on (``enabled``), or off for the loop's
    duration and one full collection after it."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._was = gc.isenabled()

    def __enter__(self):
        if not self.enabled:
            gc.disable()
        return self

    def __exit__(self, *exc):
        if not self.enabled and self._was:
            gc.enable()
            gc.collect()
        return False


def freeze_heap() -> None:
    """Move every object alive now (the built diagram, the compiled models) out of the
    garbage collector's generations (gc.freeze): a full collection inside the loop then
    walks only what the loop allocated, so it stays short against the period."""
    gc.collect()
    gc.freeze()


@contextmanager
def realtime_loop(settings: RealtimeSettings) -> Iterator[None]:
    """A loop's memory and collector as ``settings`` ask: the heap frozen
    (:func:`freeze_heap`), the memory locked when ``settings.lock_memory``
    (:func:`lock_memory`), then the collector for the loop's duration (:class:`LoopGc`)."""
    freeze_heap()
    if settings.lock_memory:
        lock_memory()
    with LoopGc(settings.gc_in_loop):
        yield


def handle_until(lcm, deadline: float, spin: bool, block_ms: int) -> None:
    """Handle ``lcm``'s arriving messages until a message came or the perf_counter time
    ``deadline`` [s] passed: blocking in the kernel up to ``block_ms`` [ms] at a time, or
    (``spin``) polling with a sched_yield between polls, which keeps the CPU awake and lets
    a process of the same priority on it run."""
    if not spin:
        lcm.HandleSubscriptions(block_ms)
        return
    while not lcm.HandleSubscriptions(0) and time.perf_counter() < deadline:
        os.sched_yield()


class CycleRows:
    """A loop's log in arrays allocated, and touched, before the loop: a cycle writes its
    row in place and allocates nothing that outlives it (a list of per-cycle arrays grows
    the heap, page fault by page fault, inside the loop). ``widths``: a field's columns
    (0: a scalar field); ``capacity``: the rows expected (doubled, off the cycle's critical
    path, if a loop runs longer)."""

    def __init__(self, widths: dict[str, int], capacity: int):
        self.widths = dict(widths)
        self.count = 0
        self._data = {k: self._new(w, max(int(capacity), 1)) for k, w in self.widths.items()}

    @staticmethod
    def _new(width: int, rows: int) -> np.ndarray:
        return np.full((rows, width) if width else rows, np.nan)  # written: faulted in now

    def add(self, **values) -> None:
        """Write one row (every field)."""
        i = self.count
        if i == len(self._data["t"]):
            for k, a in self._data.items():
                grown = self._new(self.widths[k], 2 * len(a))
                grown[:len(a)] = a
                self._data[k] = grown
        for k, v in values.items():
            self._data[k][i] = v
        self.count = i + 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows written, field by field (copies)."""
        return {k: a[:self.count].copy() for k, a in self._data.items()}
