"""``mpfc-drake sweep`` executor (Dask; each run isolated in its own process), --run-timeout, rows
appended as runs finish, SIGINT / SIGTERM stopping every worker, --out checks.

The workers here are stand-ins (a small script that reads the same JSON arguments, run as
mpfc_drake.sweep.run.WORKER_COMMAND, a fresh interpreter, or as WORKER_SCRIPT, forked by the
sweep's fork server) that finish at once, abort (a native crash) or hang ignoring SIGTERM,
chosen by environment.stiffness: the executor, not the simulation, is under test (the real
worker is exercised by tests/test_sweep.py and the orphan test below).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from _signals import default_sigint

from mpfc_drake import sweep
from mpfc_drake.cli import main

ROOT = Path(__file__).resolve().parents[1]
FAKE_WORKER = textwrap.dedent('''
    import json, os, signal, sys, time
    args = json.loads(sys.stdin.read())
    k = [float(o.split("=", 1)[1]) for o in args[1] if o.startswith("environment.stiffness=")][0]
    pids = os.environ.get("MPFC_TEST_PIDS")
    if pids:
        open(os.path.join(pids, str(os.getpid())), "w").close()
    if k == 6000:
        os.abort()  # a native crash
    if k >= 7000:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # hangs, deaf to SIGTERM
        time.sleep(600)
    with open(f"/proc/{os.getppid()}/cmdline", "rb") as f:  # forked by the fork server?
        forked = b"--forkserver" in f.read()
    row = {"run_id": args[4], "status": "ok", "error": "", "mean_force_last_quarter_N": k / 1e3,
           "forked": forked}
    print("MPFC_SWEEP_ROW " + json.dumps(row), flush=True)
''')


@pytest.fixture(params=["exec", "fork"])
def fake_worker(tmp_path, monkeypatch, request):
    """The stand-in worker, started afresh (WORKER_COMMAND) or forked (WORKER_SCRIPT)."""
    script = tmp_path / "fake_worker.py"
    script.write_text(FAKE_WORKER)
    if request.param == "exec":
        monkeypatch.setattr(sweep.run, "WORKER_COMMAND", (sys.executable, str(script)))
    else:
        monkeypatch.setattr(sweep.run, "WORKER_SCRIPT", str(script))
    return request.param


def rows(out: Path) -> list[dict]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("executor", [[], ["--executor", "dask"]])
def test_a_crash_and_a_hang_fail_only_their_rows(tmp_path, fake_worker, capsys, executor):
    out = tmp_path / "out"
    start = time.monotonic()
    rc = main(["sweep", "impedance_circle", "--grid", "environment.stiffness=[4000, 6000, 7000]",
               "--workers", "3", "--run-timeout", "1", "--out", str(out), *executor])
    elapsed = time.monotonic() - start
    assert rc == 1
    r = rows(out)
    assert [x["status"] for x in r] == ["ok", "error", "error"]
    assert r[0]["mean_force_last_quarter_N"] == "4.0"
    assert r[0]["forked"] == str(fake_worker == "fork")
    assert "crashed (SIGABRT)" in r[1]["error"]
    assert r[2]["error"] == "TimeoutError: stopped after --run-timeout 1 s"
    assert elapsed < 1 + sweep.KILL_GRACE_S + 20  # the hang is stopped, not waited for
    assert "2 failed" in capsys.readouterr().err


def test_rows_are_appended_as_runs_finish(tmp_path, monkeypatch):
    results = sweep.Results(tmp_path, [], ["k"])
    run = sweep.RunSpec(0, "run0", {"k": 1}, 0, [])
    results.add(run, {"status": "ok", "error": "", "steps": 3})
    with open(tmp_path / "results.csv", newline="") as f:  # on disk before the next run
        (row,) = list(csv.DictReader(f))
    assert row["run_id"] == "run0" and row["steps"] == "3"
    results.add(sweep.RunSpec(1, "run1", {"k": 2}, 0, []), {"status": "error", "error": "x"})
    assert len(rows(tmp_path)) == 2


DRIVER = textwrap.dedent('''
    import sys
    import mpfc_drake.sweep.run as executor
    if sys.argv[3] == "exec":
        executor.WORKER_COMMAND = (sys.executable, sys.argv[1])
    else:
        executor.WORKER_SCRIPT = sys.argv[1]
    from mpfc_drake.cli import main
    sys.exit(main(["sweep", "impedance_circle", "--workers", "4", "--out", sys.argv[2],
                   "--grid", "environment.stiffness=[4000, 4100, 7000, 7100, 7200]"]))
''')


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("launch", ["exec", "fork"])
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_every_worker_and_keeps_the_finished_rows(tmp_path, sig, code, launch):
    script = tmp_path / "fake_worker.py"
    script.write_text(FAKE_WORKER)
    pids = tmp_path / "pids"
    pids.mkdir()
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPFC_TEST_PIDS=str(pids))
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(script), str(out), launch],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # two rows done, two workers hanging
            done = (out / "results.csv").exists() and len(rows(out)) >= 2
            if done and len(list(pids.iterdir())) >= 4:
                break
            time.sleep(0.1)
        workers = [int(p.name) for p in pids.iterdir()]
        assert any(_alive(p) for p in workers)
        proc.send_signal(sig)
        start = time.monotonic()
        _, err = proc.communicate(timeout=60)
        stop_s = time.monotonic() - start
    finally:
        proc.kill()
        survivors = [p for p in (int(x.name) for x in pids.iterdir()) if _alive(p)]
        for pid in survivors:  # the workers the driver failed to stop: none left behind
            os.kill(pid, signal.SIGKILL)
    assert proc.returncode == code, err.decode()[-2000:]
    assert stop_s < sweep.KILL_GRACE_S + 5
    assert not survivors
    r = rows(out)
    assert [x["status"] for x in r] == ["ok", "ok"]
    assert f"interrupted ({signal.Signals(sig).name})" in err.decode()
    assert json.loads((out / "sweep.json").read_text())["runs"][0]["run_id"] == "run000"


def test_out_a_file_or_non_empty_refused_at_once(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep")
    grid = ["--grid", "environment.stiffness=[4000]"]
    assert main(["sweep", "impedance_circle", *grid, "--out", str(f)]) == 2
    assert "must be a folder" in capsys.readouterr().err
    out = tmp_path / "out"
    (out / "runs" / "run999").mkdir(parents=True)
    assert main(["sweep", "impedance_circle", *grid, "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "runs" / "run999").is_dir()


def test_overwrite_leaves_no_stale_run_folders(tmp_path, fake_worker):
    out = tmp_path / "out"
    (out / "runs" / "run999").mkdir(parents=True)
    (out / "results.csv").write_text("stale\n")
    (out / "sweep.json").write_text("{}\n")
    assert main(["sweep", "impedance_circle", "--grid", "environment.stiffness=[4000]",
                 "--out", str(out), "--overwrite"]) == 0
    assert not (out / "runs" / "run999").exists()
    assert [x["run_id"] for x in rows(out)] == ["run000"]


@pytest.mark.parametrize("extra, needle", [
    (["--run-timeout", "0"], "--run-timeout: must be a number of seconds > 0"),
    (["--run-timeout", "nan"], "--run-timeout: must be a number of seconds > 0"),
    (["--duration", "inf"], "--duration: must be > 0"),
])
def test_bad_sweep_options(tmp_path, capsys, extra, needle):
    out = tmp_path / "out"
    assert main(["sweep", "impedance_circle", "--grid", "environment.stiffness=[4000]",
                 "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()


ORPHAN_DRIVER = textwrap.dedent('''
    import sys
    import mpfc_drake.sweep.run as executor
    executor.FORK_SERVER = sys.argv[2] == "fork"
    from mpfc_drake.cli import main
    sys.exit(main(["sweep", "impedance_circle", "--duration", "60", "--out", sys.argv[1],
                   "--grid", "environment.stiffness=[4000]"]))
''')


def _parents() -> dict[int, int]:
    """pid -> parent pid of every process."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        found[int(stat.parent.name)] = int(fields[1])
    return found


def _descendants(pid: int) -> dict[int, int]:
    """The descendants of ``pid``, each with its depth (1: a child)."""
    parents, depth, frontier = _parents(), {}, {pid: 0}
    while frontier:
        frontier = {p: frontier[pp] + 1 for p, pp in parents.items() if pp in frontier}
        depth.update(frontier)
    return depth


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
@pytest.mark.parametrize("launch", ["exec", "fork"])
def test_a_run_process_exits_when_the_sweep_is_killed(tmp_path, launch):
    # SIGKILL leaves the driver no chance to stop its workers: the real worker process
    # (python -m mpfc_drake.sweep --worker, or forked by the fork server) notices that its
    # parent is gone and exits; the fork server exits at the end of its input.
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", ORPHAN_DRIVER, str(tmp_path / "out"),
                             launch], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=env)
    run_depth = 1 if launch == "exec" else 2  # a child of the fork server
    try:
        deadline, family, runs = time.monotonic() + 60, {}, []
        while time.monotonic() < deadline and not runs:
            family = _descendants(proc.pid)
            runs = [p for p, d in family.items() if d == run_depth
                    and (launch == "fork" or b"--worker" in _cmdline(p))]
            time.sleep(0.2)
        assert runs, "no run process started"
        if launch == "fork":
            assert any(b"--forkserver" in _cmdline(p) for p in family)
        time.sleep(1.0)  # the run under way
        family = _descendants(proc.pid)
        proc.kill()
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(_alive(p) for p in family):
            time.sleep(0.1)
        alive = [p for p in family if _alive(p)]
    finally:
        proc.kill()
    for p in alive:
        os.kill(p, signal.SIGKILL)
    assert not alive
