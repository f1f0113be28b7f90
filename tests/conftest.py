"""Suite-wide guard: no process outlives the run.

Every process the run starts inherits ``MPFC_TEST_RUN`` (a fresh token); at the run's end
any process still carrying it (a worker left hanging, orphaned or not) is reported and killed,
and the run fails. (SIGINT helpers for the tests: tests/_signals.py.)
"""

from __future__ import annotations

import os
import secrets
import signal
import time
from pathlib import Path

import pytest

RUN_TOKEN_VAR = "MPFC_TEST_RUN"
#: How long the run's end waits for children that are shutting down [s].
CHILD_GRACE_S = 10.0
#: The interpreter's own helpers of this process (multiprocessing's resource tracker and fork
#: server, started by a ProcessPoolExecutor or Dask in a test): they end with it.
OWN_HELPERS = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")

_TOKEN = f"{RUN_TOKEN_VAR}={secrets.token_hex(8)}".encode()
os.environ[RUN_TOKEN_VAR] = _TOKEN.split(b"=", 1)[1].decode()


def _survivors() -> dict[int, str]:
    """pid -> command line of the processes (not this one) that carry this run's token."""
    found = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if _TOKEN not in (proc / "environ").read_bytes().split(b"\0"):
                continue
            state, ppid = (proc / "stat").read_text().rsplit(")", 1)[1].split()[:2]
            if state == "Z":
                continue  # a zombie: gone, waiting for its parent to reap it
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if int(ppid) == os.getpid() and any(h in cmd for h in OWN_HELPERS):
            continue
        found[int(proc.name)] = cmd.strip()
    return found


def pytest_sessionfinish(session, exitstatus):
    if not Path("/proc/self/environ").exists():
        return
    deadline = time.monotonic() + CHILD_GRACE_S
    left = _survivors()
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = _survivors()
    if not left:
        return
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    lines = [f"{len(left)} process(es) started by the tests outlived the run (killed now):"]
    lines += [f"  pid {pid}: {cmd[:200]}" for pid, cmd in sorted(left.items())]
    if reporter is not None:
        reporter.write_line("\n".join(lines), red=True, bold=True)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
