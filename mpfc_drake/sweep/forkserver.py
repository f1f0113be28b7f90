"""A preloaded fork server for a sweep's run processes on the local cluster.

A fresh interpreter per run spends ~1.2 s of CPU before its first simulated step (Python,
pydrake, pinocchio, scipy, casadi and the controller's modules imported, their lazy imports
on the first diagram). The fork server (``python -m mpfc_drake.sweep --forkserver``,
one per sweep, started by the driver) imports them once, builds one diagram of the sweep's
first scenario to warm the lazy imports, and then forks each run's process from itself.
Each run is still a process of its own (its own process group, by setsid: a crash, a hang
or a stop fails only its row), with its stdin, stdout and stderr on files the supervising
task gives.

Protocol, one JSON object a line: the driver writes {"id", "stdin", "stdout", "stderr",
"script"} (paths; "script" None: the worker ``serve`` is given, ``run.worker_main``, else a
Python file run as the run's program); the server answers {"ready"} once preloaded, {"id",
"pid"} once forked and {"id", "status"} (the wait status) once the process has exited. At
{"exit"} (the driver is done) or at the end of input (the driver died; a process the
driver forked may hold its end of the pipe open, hence the message) the server kills every
process it forked and exits; a forked process whose server is gone exits by itself
(``run.worker_main``).
"""

from __future__ import annotations

import gc
import itertools
import json
import os
import select
import signal
import subprocess
import sys
import threading
import traceback
from collections.abc import Callable
from pathlib import Path as FsPath


class ForkServerError(RuntimeError):
    """The fork server is not running (it failed to start or exited)."""


# ----------------------------------------------------------------------------- the server


def preload(scenario: str | None, overrides: list[str]) -> None:
    """Import the simulation's modules and build one diagram of ``scenario`` (its lazy
    imports). Failures are left to the runs, which report them as their error rows."""
    try:
        from mpfc_drake.assembly import make_diagram
        from mpfc_drake.config import load_scenario

        if scenario is not None:
            make_diagram(load_scenario(scenario, overrides))
    except Exception:  # noqa: BLE001, S110 - the run that needs it raises it again, in its row
        pass


def _child(request: dict, server_pid: int, private: tuple[int, ...],
           worker: Callable[[int], int]) -> None:
    """In the forked process: its own process group (setsid), the request's files as fds 0-2, then
    the run (``worker(server_pid)`` or the request's script); never returns."""
    code = 1
    try:
        os.setsid()
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        for fd in private:
            os.close(fd)
        for fd, key, flags in ((0, "stdin", os.O_RDONLY), (1, "stdout", os.O_WRONLY),
                               (2, "stderr", os.O_WRONLY)):
            f = os.open(request[key], flags)
            os.dup2(f, fd)
            os.close(f)
        if request.get("script"):
            import runpy

            sys.argv = [request["script"]]
            runpy.run_path(request["script"], run_name="__main__")
            code = 0
        else:
            code = worker(server_pid)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:  # noqa: BLE001 - reported on the run's stderr, exit 1
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001, S110 - exiting anyway
                pass
        os._exit(code)


def _sender(fd: int):
    def send(message: dict) -> None:
        data = (json.dumps(message) + "\n").encode()
        while data:
            data = data[os.write(fd, data):]
    return send


def serve(argv: list[str], worker: Callable[[int], int]) -> int:
    """``python -m mpfc_drake.sweep --forkserver [SCENARIO OVERRIDES_JSON]``: preload, then
    fork a run's process per request line on stdin until end of input; a forked process
    runs ``worker(parent_pid)`` (``run.worker_main``) unless the request names a script."""
    messages = os.dup(1)  # the replies; anything else printed goes to stderr
    os.dup2(2, 1)
    send = _sender(messages)
    preload(argv[0] if argv else None, json.loads(argv[1]) if len(argv) > 1 else [])
    # The preloaded objects out of the collector's reach: a forked run's collections do
    # not walk them (nor write to their pages, which copy-on-write would copy), and this
    # server's exit does not either (0.4 s with pydrake, casadi and scipy loaded).
    gc.freeze()
    sys.stdout.flush()
    sys.stderr.flush()
    server_pid = os.getpid()
    wake_r, wake_w = os.pipe()
    for fd in (wake_r, wake_w):
        os.set_blocking(fd, False)
    signal.signal(signal.SIGCHLD, lambda signum, frame: None)  # wakes select below
    signal.set_wakeup_fd(wake_w)
    send({"ready": True})
    children: dict[int, int] = {}
    pending = b""
    done = False
    while not done:
        while children:  # reap: report each exit
            pid, status = os.waitpid(-1, os.WNOHANG)
            if pid == 0:
                break
            send({"id": children.pop(pid), "status": status})
        ready, _, _ = select.select([0, wake_r], [], [])
        if wake_r in ready:
            try:
                while os.read(wake_r, 512):
                    pass
            except BlockingIOError:
                pass
        if 0 not in ready:
            continue
        data = os.read(0, 65536)
        if not data:
            break
        pending += data
        while b"\n" in pending:
            line, pending = pending.split(b"\n", 1)
            request = json.loads(line)
            if request.get("exit"):
                done = True
                break
            pid = os.fork()
            if pid == 0:
                _child(request, server_pid, (wake_r, wake_w, messages), worker)
            children[pid] = request["id"]
            send({"id": request["id"], "pid": pid})
    for pid in children:  # the driver is gone or done: so are the runs it started
        kill_group(pid, signal.SIGKILL)
    return 0


def kill_group(pid: int, sig: int) -> None:
    """``sig`` to the process group led by ``pid``, or to ``pid`` alone if it has
    not made its own group yet."""
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


# ----------------------------------------------------------------------------- the driver

READY_TIMEOUT_S = 120.0
"""How long a task waits for the server's preload before it starts its run's process the
ordinary way (a fresh interpreter) [s]."""
FORK_TIMEOUT_S = 10.0
"""How long a task waits for the server to fork its process once ready [s]."""


class ForkedProcess:
    """A run's process forked by the server; the part of ``subprocess.Popen`` the sweep's
    task uses (``pid``, ``returncode``, ``poll``, ``wait``)."""

    def __init__(self, request_id: int):
        self.request_id = request_id
        self.pid: int | None = None
        self.returncode: int | None = None
        self.lost = False
        """The server exited before this process's exit was reported."""
        self.abandoned = False
        """Its task gave up waiting for the fork: killed as soon as it is forked."""
        self._forked = threading.Event()
        self._done = threading.Event()

    def _exited(self, status: int) -> None:
        self.returncode = os.waitstatus_to_exitcode(status)
        self._done.set()

    def _lose(self) -> None:
        self.lost = True
        self.returncode = -signal.SIGKILL
        self._forked.set()
        self._done.set()

    def poll(self) -> int | None:
        return self.returncode if self._done.is_set() else None

    def wait(self, timeout: float | None = None) -> int:
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired("forked run", timeout)
        return self.returncode


PARENT_ENV = "MPFC_SWEEP_PARENT"
"""The environment variable with the pid of the process that started the worker."""


def worker_env() -> dict[str, str]:
    """The environment of a worker: this process's, with this package first on the path (the
    worker runs the same code as the task, whatever is installed) and PARENT_ENV this pid."""
    import mpfc_drake

    env = os.environ.copy()
    env[PARENT_ENV] = str(os.getpid())
    root = str(FsPath(mpfc_drake.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def start(scenario: str, overrides: list[str]) -> ForkServer:
    """A sweep's fork server, started now and warmed with ``scenario`` (a name or a .yaml
    path) and ``overrides``: a script starts it before its own imports (this module imports
    neither pydrake nor Dask) and gives it to ``run_sweep(fork_server=...)``, which uses it on
    the local cluster (or closes it with a --scheduler) and closes it at the end."""
    return ForkServer(worker_env(), (scenario, list(overrides)))


class ForkServer:
    """The driver's handle on one fork server process: ``start`` a run's process, ``close``.
    Thread-safe (the sweep's tasks are threads). ``warm``: the (scenario, overrides) whose
    diagram the server builds once while preloading."""

    def __init__(self, env: dict[str, str], warm: tuple[str, list[str]] | None = None):
        args = [] if warm is None else [warm[0], json.dumps(warm[1])]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mpfc_drake.sweep", "--forkserver", *args],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            env=env, start_new_session=True)
        self._lock = threading.Lock()
        self._ids = itertools.count()
        self._live: dict[int, ForkedProcess] = {}
        self._ready = threading.Event()
        """Set when the server has preloaded, or has exited."""
        self._reader = threading.Thread(target=self._read, daemon=True,
                                        name="mpfc-sweep-forkserver")
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            message = json.loads(line)
            if "ready" in message:
                self._ready.set()
                continue
            with self._lock:
                child = self._live.get(message["id"])
                if child is None:
                    continue
                if "pid" in message:
                    child.pid = message["pid"]
                    if child.abandoned:
                        kill_group(child.pid, signal.SIGKILL)
                    child._forked.set()
                    continue
                del self._live[message["id"]]
            child._exited(message["status"])
        with self._lock:  # the server exited
            lost, self._live = list(self._live.values()), {}
        for child in lost:
            child._lose()
        self._ready.set()

    def alive(self) -> bool:
        return self.proc.poll() is None and self._reader.is_alive()

    def start(self, stdin: str | os.PathLike, stdout: str | os.PathLike,
              stderr: str | os.PathLike, script: str | None = None) -> ForkedProcess:
        """Fork a run's process with these files as its fds 0, 1 and 2; ``script``: a Python
        file to run instead of the sweep's worker. ForkServerError if the server is gone or
        does not answer in time."""
        if not self._ready.wait(READY_TIMEOUT_S) or not self.alive():
            raise ForkServerError("the sweep's fork server is not running")
        with self._lock:
            child = ForkedProcess(next(self._ids))
            self._live[child.request_id] = child
            request = {"id": child.request_id, "stdin": str(FsPath(stdin)),
                       "stdout": str(FsPath(stdout)), "stderr": str(FsPath(stderr)),
                       "script": script}
            try:
                self.proc.stdin.write((json.dumps(request) + "\n").encode())
                self.proc.stdin.flush()
            except (OSError, ValueError):
                self._live.pop(child.request_id, None)
                raise ForkServerError("the sweep's fork server is not running") from None
        if not child._forked.wait(FORK_TIMEOUT_S) or child.lost:
            with self._lock:
                child.abandoned = True
                if child.pid is not None:
                    kill_group(child.pid, signal.SIGKILL)
            raise ForkServerError("the sweep's fork server did not start the run")
        return child

    def close(self, timeout: float = 5.0) -> None:
        """Tell the server to exit and end its input (it kills any process it forked that
        still runs), then wait for it to exit."""
        try:
            with self._lock:
                try:
                    self.proc.stdin.write(b'{"exit": true}\n')
                    self.proc.stdin.flush()
                finally:
                    self.proc.stdin.close()
        except (OSError, ValueError):  # gone already, or closed
            pass
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=timeout)
