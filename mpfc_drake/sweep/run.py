"""Running a sweep: one executor path on Dask, each run isolated in a child process.

The driver submits one Dask task per run, to a LocalCluster started here (threads in this
process: they only supervise) or to a running cluster (``scheduler=ADDRESS``). Each task
starts the run's process (a process of its own: a native crash or a hang fails only its
row), hands it ``run_one``'s arguments as JSON on stdin and reads back the row it prints.
On the local cluster the process is forked from the sweep's fork server (``forkserver``:
the simulation's modules imported once, not once a run); on a --scheduler's workers, or
without the server, it is ``python -m mpfc_drake.sweep --worker``, a fresh interpreter.
A task stops its run's process (SIGTERM to its process group, SIGKILL after KILL_GRACE_S)
when the run exceeds ``run_timeout`` or when the driver sets the sweep's stop Event
(SIGINT / SIGTERM of the driver); a process whose parent dies exits by itself.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path as FsPath
from typing import Any

from mpfc_drake.config import ConfigError, load_scenario, set_duration
from mpfc_drake.sweep.forkserver import (
    PARENT_ENV,
    ForkServer,
    ForkServerError,
    kill_group,
    worker_env,
)
from mpfc_drake.sweep.plan import RunSpec

log = logging.getLogger(__name__)

CONNECT_TIMEOUT = "10s"  # to a --scheduler
KILL_GRACE_S = 2.0
"""Seconds a run's process gets between SIGTERM and SIGKILL when its task stops it."""
POLL_S = 0.2
"""How often a task looks at the sweep's stop Event and the run's timeout [s]: it waits this
long on its run's process (whose exit it sees at once), then asks the scheduler about the
Event (one request per task and period, so a large cluster's scheduler stays idle)."""
STOP_WAIT_S = KILL_GRACE_S + 3.0
"""How long the driver waits for the tasks to stop their processes after a stop [s]."""
ROW_MARK = "MPFC_SWEEP_ROW "
"""Prefix of the line on which a worker process prints its row (JSON)."""
WORKER_COMMAND: tuple[str, ...] | None = None
"""The run's process; None: ``python -m mpfc_drake.sweep --worker`` with the interpreter of
the Dask worker. It reads run_one's arguments (a JSON list) on stdin and prints its row.
A command given here is always started as such (no fork server)."""
WORKER_SCRIPT: str | None = None
"""A Python file the run's process runs instead of the worker (stand-ins in the tests):
forked from the fork server, or ``python WORKER_SCRIPT`` without it."""
FORK_SERVER = True
"""Fork the runs' processes from a preloaded fork server on the local cluster (False:
a fresh interpreter a run, as on a --scheduler's workers)."""


# ----------------------------------------------------------------------------- in the child


def run_one(scenario: str, overrides: list[str], duration: float | None, run_dir: str,
            run_id: str = "", grid_values: dict | None = None) -> dict:
    """Load, simulate and save one run; return its row (never raises for a failed run).

    Plain data in and out: it is what the worker process runs.
    """
    row: dict[str, Any] = {"run_id": run_id, **(grid_values or {})}
    try:
        from mpfc_drake.runner import save_result
        from mpfc_drake.simulate import simulate

        s = load_scenario(scenario, overrides)
        row["seed"] = int(s.force_sensor.seed)
        set_duration(s, duration)
        result = simulate(s, duration=duration)
        save_result(result, s, run_dir, overwrite=True)
        summary = dict(result.summary)
        summary["run_status"] = summary.pop("status", "ok")  # ok | degraded (the NMPC's)
        row.update(summary)
        row.update(status="ok", error="")
    except Exception as e:  # noqa: BLE001 - every failure becomes an error row
        row.update(status="error", error=error_text(e))
    return row


def error_text(e: BaseException) -> str:
    msg = " ".join(str(e).split())
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def _exit_when_orphaned(parent: int) -> None:
    """Exit the worker process once its parent (the Dask task's process) is gone."""
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(143)


def worker_main(parent: int | None = None) -> int:
    """``python -m mpfc_drake.sweep --worker``: run_one on the JSON argument list read from
    stdin; print the row on one ROW_MARK line. Exits by itself once its parent (``parent``,
    by default PARENT_ENV's pid) is gone."""
    if parent is None:
        parent = int(os.environ.get(PARENT_ENV) or os.getppid())  # gone already: exit at once
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()
    args = json.loads(sys.stdin.read())
    row = run_one(*args)
    sys.stdout.write(ROW_MARK + json.dumps(row) + "\n")
    sys.stdout.flush()
    return 0


# ----------------------------------------------------------------------------- in the task


def stop_process(proc) -> None:
    """SIGTERM the process's group, SIGKILL it after KILL_GRACE_S (a subprocess.Popen or a
    forkserver.ForkedProcess)."""
    for sig, wait in ((signal.SIGTERM, KILL_GRACE_S), (signal.SIGKILL, None)):
        if proc.poll() is None:
            kill_group(proc.pid, sig)
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _tail(f, n: int = 300) -> str:
    f.seek(0)
    lines = [ln for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
    return " ".join(lines[-1].split())[:n] if lines else ""


def worker_row(returncode: int, out_f, err_f) -> dict:
    """The row a finished worker printed, or an error row saying how it died."""
    out_f.seek(0)
    for line in reversed(out_f.read().decode(errors="replace").splitlines()):
        if line.startswith(ROW_MARK):
            return json.loads(line[len(ROW_MARK):])
    if returncode < 0:
        try:
            how = f"crashed ({signal.Signals(-returncode).name})"
        except ValueError:
            how = f"crashed (signal {-returncode})"
    else:
        how = f"exited with code {returncode}"
    tail = _tail(err_f)
    return {"status": "error", "error": f"WorkerError: the run's process {how}"
            + (f": {tail}" if tail else "")}


STOPPED_ROW = {"status": "error", "error": "Interrupted: the sweep was stopped"}


_SERVERS: dict[str, ForkServer] = {}
"""The fork servers of the sweeps running in this process, by key (a task on another
process's worker finds none and starts a fresh interpreter)."""
_fallback_warned = False


def start_process(files: dict[str, FsPath], command: tuple[str, ...] | None,
                  script: str | None, server: str | None):
    """The run's process with ``files``' stdin, stdout and stderr: forked by the fork server
    ``server`` if it runs in this process (and no ``command`` is given), else started."""
    global _fallback_warned
    forkserver = _SERVERS.get(server) if server is not None and command is None else None
    if forkserver is not None:
        try:
            return forkserver.start(files["stdin"], files["stdout"], files["stderr"], script)
        except ForkServerError as e:
            if not _fallback_warned:
                log.warning("%s: starting each run's process afresh", e)
                _fallback_warned = True
    if command is None:
        command = (sys.executable, script) if script else (
            sys.executable, "-m", "mpfc_drake.sweep", "--worker")
    with (open(files["stdin"], "rb") as stdin, open(files["stdout"], "wb") as stdout,
          open(files["stderr"], "wb") as stderr):
        return subprocess.Popen(list(command), stdin=stdin, stdout=stdout, stderr=stderr,
                                env=worker_env(), start_new_session=True)


def _exited(proc, timeout: float) -> bool:
    """Whether the run's process has exited, waiting up to ``timeout`` [s] for it."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return False
    return True


def run_isolated(args: list, command: tuple[str, ...] | None, run_timeout: float | None,
                 stop_event: str, server: str | None = None,
                 script: str | None = None) -> dict:
    """The Dask task of one run: ``args`` (run_one's) in a process of its own (see
    start_process); its row, or an error row if it crashed, exceeded ``run_timeout`` [s] or
    the sweep was stopped (the Dask Event named ``stop_event`` set)."""
    from distributed import Event

    stop = Event(stop_event)
    if stop.is_set():
        return dict(STOPPED_ROW)
    with tempfile.TemporaryDirectory(prefix="mpfc-sweep-run-") as tmp:
        files = {name: FsPath(tmp) / name for name in ("stdin", "stdout", "stderr")}
        files["stdin"].write_text(json.dumps(list(args)))
        files["stdout"].touch()
        files["stderr"].touch()
        proc = start_process(files, command, script, server)
        try:
            started = time.monotonic()
            while not _exited(proc, POLL_S):  # the exit seen at once, not at the next poll
                if run_timeout is not None and time.monotonic() - started > run_timeout:
                    stop_process(proc)
                    return {"status": "error",
                            "error": f"TimeoutError: stopped after --run-timeout {run_timeout:g} s"}
                if stop.is_set():
                    stop_process(proc)
                    return dict(STOPPED_ROW)
            if getattr(proc, "lost", False):
                return {"status": "error", "error": "WorkerError: the sweep's fork server "
                        "exited before the run's process"}
            with open(files["stdout"], "rb") as out_f, open(files["stderr"], "rb") as err_f:
                return worker_row(proc.returncode, out_f, err_f)
        finally:
            if proc.poll() is None:
                stop_process(proc)


def start_fork_server(warm: tuple[str, list[str]] | None = None,
                      started: ForkServer | None = None) -> str | None:
    """Start a fork server for the local cluster's tasks, or use ``started`` (one started
    earlier, see forkserver.start); None where there is none (no os.fork, FORK_SERVER off
    or a WORKER_COMMAND: then ``started`` is closed); ``warm``: see ForkServer."""
    if not FORK_SERVER or WORKER_COMMAND is not None or not hasattr(os, "fork"):
        if started is not None:
            started.close()
        return None
    key = uuid.uuid4().hex
    _SERVERS[key] = started if started is not None else ForkServer(worker_env(), warm)
    return key


def stop_fork_server(key: str | None) -> None:
    server = _SERVERS.pop(key, None) if key is not None else None
    if server is not None:
        server.close()


# ----------------------------------------------------------------------------- the driver


def _identity(address: str, timeout_s: float) -> Any:
    """The reply of the server at ``address`` to Dask's ``identity`` request (a Dask
    scheduler answers {"type": "Scheduler", ...}), within ``timeout_s`` [s] in all."""
    from distributed.comm import connect as dask_connect

    async def ask():
        comm = await dask_connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    reply: list = []

    def run() -> None:  # a thread of its own: the caller may be inside an event loop
        try:
            reply.append(asyncio.run(asyncio.wait_for(ask(), timeout_s)))
        except BaseException as e:  # noqa: BLE001 - handed to the caller
            reply.append(e)

    thread = threading.Thread(target=run, name="mpfc-scheduler-check", daemon=True)
    thread.start()
    thread.join(timeout_s + 5.0)
    if not reply:
        raise TimeoutError
    if isinstance(reply[0], BaseException):
        raise reply[0]
    return reply[0]


def check_scheduler(address: str) -> None:
    """Refuse (ConfigError, one line) an address at which no Dask scheduler answers within
    CONNECT_TIMEOUT: nothing listening, a service that is not Dask (its bytes read as a
    Dask message can ask for exabytes), a scheduler that does not reply."""
    from dask.utils import parse_timedelta
    from distributed.comm import parse_address, parse_host_port

    timeout_s = float(parse_timedelta(CONNECT_TIMEOUT))
    key = f"--scheduler {address}"
    try:
        scheme, location = parse_address(address)
    except ValueError as e:
        raise ConfigError(f"{key}: must be an address like tcp://HOST:8786 "
                          f"({error_text(e)})") from None
    if scheme in ("tcp", "tls"):  # nothing listening: say so at once (Dask retries)
        try:
            host, port = parse_host_port(location)
            socket.create_connection((host, port), timeout=timeout_s).close()
        except (OSError, ValueError) as e:
            raise ConfigError(f"{key}: cannot connect ({error_text(e)})") from None
    try:
        reply = _identity(address, timeout_s)
    except TimeoutError:
        raise ConfigError(f"{key}: cannot connect (no Dask scheduler answered within "
                          f"{timeout_s:g} s)") from None
    except Exception as e:  # noqa: BLE001 - MemoryError, ValueError, OSError, msgpack's ...
        raise ConfigError(f"{key}: cannot connect (not a Dask scheduler: "
                          f"{error_text(e)[:200]})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        what = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise ConfigError(f"{key}: cannot connect (not a Dask scheduler: it answered as "
                          f"{what!r})")


def connect(workers: int, n_runs: int, scheduler: str | None = None):
    """A Dask client and the LocalCluster it owns (None with ``scheduler``), before any
    output. The local cluster is one worker of ``min(workers, n_runs)`` threads in this
    process: each thread supervises one run's process."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("sweep: needs dask.distributed (pip install 'dask[distributed]')") \
            from None
    if scheduler is not None:
        check_scheduler(scheduler)
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect "
                              f"({error_text(e)})") from None
    cluster = LocalCluster(n_workers=1, processes=False, threads_per_worker=min(workers, n_runs),
                           dashboard_address=None)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def close(client, cluster) -> None:
    try:
        client.close()
    finally:
        if cluster is not None:
            cluster.close()


def iter_rows(jobs: list[tuple[RunSpec, list]], client, run_timeout: float | None = None,
              server: str | None = None, priorities: Sequence[float] | None = None
              ) -> Iterator[tuple[RunSpec, dict]]:
    """Submit every job (run, run_one's args) and yield (run, row) as each finishes
    (``server``: the fork server's key, see start_fork_server; ``priorities``: one a job,
    higher first, Dask's task priority). Closing the generator (or an exception in it, e.g.
    KeyboardInterrupt) sets the stop Event, waits up to STOP_WAIT_S for the running tasks to
    stop their processes and cancels the rest."""
    from distributed import Event, as_completed, wait

    tag = uuid.uuid4().hex[:8]
    stop = Event(f"mpfc-sweep-stop-{tag}", client=client)
    futures = {}
    priorities = list(priorities) if priorities is not None else [0.0] * len(jobs)
    # Submitted in priority order too: a free thread takes the first task submitted at once.
    order = sorted(range(len(jobs)), key=lambda i: -priorities[i])
    for (run, args), priority in ((jobs[i], priorities[i]) for i in order):
        fut = client.submit(run_isolated, list(args), WORKER_COMMAND, run_timeout, stop.name,
                            server, WORKER_SCRIPT, key=f"mpfc-sweep-{run.run_id}-{tag}",
                            pure=False, priority=priority)
        futures[fut] = run
    try:
        for fut in as_completed(list(futures)):
            run = futures[fut]
            try:
                row = fut.result()
            except Exception as e:  # noqa: BLE001 - e.g. KilledWorker
                row = {"status": "error", "error": error_text(e)}
            yield run, row
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            try:
                stop.set()
                wait(pending, timeout=STOP_WAIT_S)
            except Exception:  # noqa: BLE001 - a task deaf to the Event: cancel it anyway
                pass
            client.cancel(pending)
