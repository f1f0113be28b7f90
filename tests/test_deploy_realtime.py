"""The loops' real-time setup (mpfc_drake/deploy/realtime.py): the CPU option, the
preallocated cycle log, the per-cycle probe, and a two-process loop with every option on."""

from __future__ import annotations

import gc
import mmap
import os

import numpy as np
import pytest
from _lcm import needs_multicast

from mpfc_drake.cli import main
from mpfc_drake.config import ConfigError
from mpfc_drake.deploy.control import CYCLE_PHASES, RECEIPT_SLACK_S, _arrival
from mpfc_drake.deploy.loop import loopback_url, run_loop
from mpfc_drake.deploy.realtime import CycleProbe, CycleRows, parse_cpu


def test_cpu_option():
    allowed = sorted(os.sched_getaffinity(0))
    assert parse_cpu("any", 0, 20) is None
    assert parse_cpu("auto", 0, 0) is None  # without SCHED_FIFO: not pinned
    assert parse_cpu("auto", None, 20) is None  # a role left to the scheduler
    assert parse_cpu("auto", allowed[0], 20) == allowed[0]
    assert parse_cpu("auto", 10_000, 20) == allowed[-1]  # no such CPU: the last one
    assert parse_cpu(str(allowed[-1]), 0, 0) == allowed[-1]
    for bad in ("10000", "two", "-1"):
        with pytest.raises(ConfigError, match="--cpu: must be any, auto or one of the CPUs"):
            parse_cpu(bad, 0, 0)


def test_cli_refuses_a_cpu_it_cannot_run_on(capsys):
    assert main(["control", "circle_force", "--lcm", "--cpu", "10000"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --cpu: must be any, auto or one of the CPUs")


def test_cycle_rows_grow_and_keep_every_row():
    rows = CycleRows({"t": 0, "q": 2}, capacity=3)
    for k in range(7):  # past the capacity: doubled twice
        rows.add(t=0.1 * k, q=np.array([k, -k]))
    out = rows.arrays()
    assert out["t"].shape == (7,) and out["q"].shape == (7, 2)
    np.testing.assert_allclose(out["t"], 0.1 * np.arange(7))
    np.testing.assert_array_equal(out["q"][:, 1], -np.arange(7))
    empty = CycleRows({"t": 0, "q": 2}, capacity=5).arrays()
    assert empty["t"].shape == (0,) and empty["q"].shape == (0, 2)


def test_cycle_probe_sees_page_faults_and_the_collector():
    with CycleProbe() as probe:
        probe.start()
        quiet = probe.stop()
        probe.start()
        block = mmap.mmap(-1, 256 * mmap.PAGESIZE)  # a fresh mapping, touched page by page
        for page in range(256):
            block[page * mmap.PAGESIZE] = 1
        block.close()
        gc.collect()
        busy = probe.stop()
    assert busy["minor_faults"] >= 200 and busy["gc_s"] > 0.0
    assert quiet["gc_s"] == 0.0 and quiet["major_faults"] == 0
    assert busy["cpu"] in os.sched_getaffinity(0)
    assert 0.0 <= quiet["cpu_s"] < busy["cpu_s"]  # the thread's CPU time in the cycle


def test_status_arrival_counts_the_wait_behind_a_busy_cycle():
    """A status is taken as arrived at its receipt, unless it was due while the loop was
    still busy and was taken as soon as the loop waited again: then at its due time."""
    due, idle_from = 10.0, 10.002  # due 2 ms before the loop went back to waiting
    assert _arrival(idle_from + 1e-5, due, idle_from) == due  # waited in the socket
    late = idle_from + 2 * RECEIPT_SLACK_S  # came after the loop was waiting again
    assert _arrival(late, due, idle_from) == late
    assert _arrival(9.9995, due, 9.999) == 9.9995  # the loop idle before it was due


@needs_multicast
def test_loop_with_every_realtime_option(tmp_path):
    """Pinned, memory locked where permitted, no collector in the loop, spinning waits: the
    loop runs, says how it ran, and logs every cycle's phases, the NMPC's update the longest
    of the computing ones."""
    cpus = sorted(os.sched_getaffinity(0))
    options = ["--no-gc-in-loop", "--wait", "spin"]
    if os.geteuid() == 0:
        options.append("--lock-memory")
    run = run_loop("circle_force", 0.3, tmp_path, loopback_url(),
                   station_args=options + ["--cpu", str(cpus[-1])],
                   control_args=options + ["--cpu", str(cpus[0])], timeout_s=120)
    assert run.station_rc == 0, run.station_stderr
    assert run.control_rc == 0, run.control_stderr
    realtime, station = run.control["realtime"], run.station["realtime"]
    assert realtime["cpu"] == cpus[0] and station["cpu"] == cpus[-1]
    for name, value in (("wait", "spin"), ("gc_in_loop", False),
                        ("lock_memory", os.geteuid() == 0)):
        assert realtime[name] == value and station[name] == value
    log = run.control_log
    assert set(np.unique(log["cpu"])) == {cpus[0]} and np.all(log["gc_s"] == 0.0)
    assert set(np.unique(run.station_log["cpu"])) == {cpus[-1]}
    phases = np.stack([log[name] for name in (*CYCLE_PHASES, "compute")])
    assert phases.shape == (len(CYCLE_PHASES) + 1, len(log["t"]))
    assert np.all(np.isfinite(phases)) and np.all(phases >= 0.0)
    # the NMPC's update (its feedback in the cycle, RTI's preparation after the command)
    # outweighs every phase before it at the median; the publish's time is the kernel's
    nmpc = np.median(log["compute"] + log["phase_prepare"])
    before = CYCLE_PHASES[:CYCLE_PHASES.index("phase_predict") + 1]
    assert all(nmpc > np.median(log[name]) for name in before)
    assert run.control["preparation_after_command"] is True  # RTI's preparation after u_k
    assert run.control["cycles"] == len(log["t"]) > 50
    assert run.station["send_late_median_s"] is not None
    assert run.station["max_abs_v_over_bound"] <= 1.0
