"""The two-process loop on one machine: ``hardware-sim`` and ``control --lcm`` started as
processes of their own on a shared LCM URL (for tests, benchmarks and the agreement)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The multicast group of the loops' URLs (ttl 0: this host only).
LCM_GROUP = "239.241.129.92"


def loopback_url(port: int | None = None) -> str:
    """A UDP multicast URL with ttl 0 on ``port`` (default: a random one in 20000-60000, so
    that concurrent loops do not hear each other)."""
    port = random.randint(20000, 60000) if port is None else port
    return f"udpm://{LCM_GROUP}:{port}?ttl=0"


def multicast_works(url: str, timeout_ms: int = 300) -> bool:
    """Whether a message published on ``url`` comes back to this process."""
    from pydrake.lcm import DrakeLcm

    try:
        lcm = DrakeLcm(url)
    except RuntimeError:
        return False
    got = []
    lcm.Subscribe("MPFC_PROBE", got.append)
    lcm.Publish("MPFC_PROBE", b"probe")
    deadline = time.monotonic() + timeout_ms / 1e3
    while not got and time.monotonic() < deadline:
        lcm.HandleSubscriptions(10)
    return bool(got)


@dataclass
class LoopRun:
    """The two processes' exit codes, summaries, logs and stderr."""

    station_rc: int
    control_rc: int
    station: dict
    control: dict
    station_log: dict
    control_log: dict
    station_stderr: str
    control_stderr: str


def _load(folder: Path) -> tuple[dict, dict]:
    if not (folder / "summary.json").is_file():
        return {}, {}
    with np.load(folder / "log.npz") as data:
        log = {k: data[k] for k in data.files}
    return json.loads((folder / "summary.json").read_text()), log


#: The processes' BLAS on one thread each (unless the environment says otherwise): under
#: SCHED_FIFO on two cores, BLAS worker threads spin against the other process (the
#: seven-joint loop at 3 ms: latency median 5.75 ms with them, 1.77 ms without).
SINGLE_THREADED_BLAS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                        "MKL_NUM_THREADS": "1"}


def run_loop(scenario: str, duration_s: float, out_dir: str | os.PathLike,
             url: str | None = None, sets: list[str] = (), station_args: list[str] = (),
             control_args: list[str] = (), kill_controller_after_s: float | None = None,
             timeout_s: float = 600.0) -> LoopRun:
    """Run the station and the controller of ``scenario`` (a name or a file; ``sets``:
    ``--set`` overrides for both) for ``duration_s`` [s] of the station's clock, writing
    ``out_dir``/station and ``out_dir``/control. ``kill_controller_after_s``: SIGKILL the
    controller that long (wall) after the station entered command mode."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    url = loopback_url() if url is None else url
    common = [scenario, "--lcm-url", url, "--duration", repr(float(duration_s)),
              "--overwrite"]
    for s in sets:
        common += ["--set", s]
    cli = [sys.executable, "-m", "mpfc_drake.cli"]
    env = {**SINGLE_THREADED_BLAS, **os.environ}
    st_err, ct_err = out / "station.stderr", out / "control.stderr"
    with open(st_err, "w") as se, open(ct_err, "w") as ce:
        station = subprocess.Popen(cli + ["hardware-sim", *common, "--out",
                                          str(out / "station"), *station_args],
                                   stdout=subprocess.DEVNULL, stderr=se, env=env)
        control = subprocess.Popen(cli + ["control", *common, "--lcm", "--out",
                                          str(out / "control"), *control_args],
                                   stdout=subprocess.DEVNULL, stderr=ce, env=env)
        try:
            if kill_controller_after_s is not None:
                deadline = time.monotonic() + timeout_s
                while "command mode" not in st_err.read_text():
                    if station.poll() is not None or time.monotonic() > deadline:
                        break
                    time.sleep(0.05)
                time.sleep(kill_controller_after_s)
                control.send_signal(signal.SIGKILL)
            station_rc = station.wait(timeout_s)
            control_rc = control.wait(timeout_s)
        finally:
            for p in (station, control):
                if p.poll() is None:
                    p.kill()
                    p.wait()
    st, st_log = _load(out / "station")
    ct, ct_log = _load(out / "control")
    return LoopRun(station_rc, control_rc, st, ct, st_log, ct_log, st_err.read_text(),
                   ct_err.read_text())
