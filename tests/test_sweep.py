"""``mpfc-drake sweep`` and ``run_sweep``: grids, the Dask executor (a local cluster or a
--scheduler), error rows and bad input."""

import csv
import json

import numpy as np
import pytest

from mpfc_drake.cli import main
from mpfc_drake.config import ConfigError, load_scenario
from mpfc_drake.sweep import Results, parse_grid, plan_runs, run_one, run_sweep

SCENARIO = "impedance_circle"
STIFFNESS_GRID = ["--grid", "environment.stiffness=[4000, 6000]"]


def read_rows(out):
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def sweep(out, *extra):
    return main(["sweep", SCENARIO, "--duration", "0.1", "--out", str(out), *extra])


def check_two_stiffness_rows(out):
    columns, rows = read_rows(out)
    assert columns[:5] == ["run_id", "environment.stiffness", "seed", "status", "error"]
    assert "mean_force_last_quarter_N" in columns
    assert [r["environment.stiffness"] for r in rows] == ["4000", "6000"]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    forces = [float(r["mean_force_last_quarter_N"]) for r in rows]
    assert forces[0] != forces[1]
    for r in rows:
        assert (out / "runs" / r["run_id"] / "log.npz").is_file()
        summary = json.loads((out / "runs" / r["run_id"] / "summary.json").read_text())
        assert summary["mean_force_last_quarter_N"] == pytest.approx(
            float(r["mean_force_last_quarter_N"]))
    assert (out / "summary.png").stat().st_size > 0


def test_processes(tmp_path):
    assert sweep(tmp_path, *STIFFNESS_GRID, "--workers", "2") == 0
    check_two_stiffness_rows(tmp_path)


def test_dask_local_cluster_started_by_the_command(tmp_path):
    assert sweep(tmp_path, *STIFFNESS_GRID, "--executor", "dask", "--workers", "2") == 0
    check_two_stiffness_rows(tmp_path)


def test_dask_given_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        code = sweep(tmp_path, *STIFFNESS_GRID, "--executor", "dask",
                     "--scheduler", cluster.scheduler_address)
    assert code == 0
    check_two_stiffness_rows(tmp_path)


def test_failing_run_is_an_error_row_and_the_sweep_goes_on(tmp_path, capsys):
    # path.radius 0.5 passes the config check but leaves the arm's reach: make_diagram
    # raises in the worker.
    assert sweep(tmp_path, "--grid", "path.radius=[0.1, 0.5]", "--workers", "2") == 1
    _, rows = read_rows(tmp_path)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert rows[1]["error"].startswith("ConfigError: path:")
    assert "reach" in rows[1]["error"]
    assert rows[1]["mean_force_last_quarter_N"] == ""
    assert rows[0]["mean_force_last_quarter_N"] != ""
    assert not (tmp_path / "runs" / rows[1]["run_id"]).exists()
    assert "1 failed" in capsys.readouterr().err


def test_seeds_and_cross_product_plan():
    grids = [parse_grid("environment.stiffness=[4000, 6000]"),
             parse_grid("controller.path_speed=[0.1, 0.2, 0.3]")]
    runs, first = plan_runs(SCENARIO, grids, ["force_sensor.noise_std=0.1"], seeds=2)
    assert len(runs) == 2 * 3 * 2
    assert [r.seed for r in runs[:4]] == [0, 1, 0, 1]
    assert runs[0].grid_values == {"environment.stiffness": 4000, "controller.path_speed": 0.1}
    assert runs[-1].run_id == "run011"
    assert first.force_sensor.noise_std == 0.1


def test_run_one_in_process_records_an_error(tmp_path):
    row = run_one(SCENARIO, ["path.radius=0.5"], 0.1, str(tmp_path / "r"), "r0", {"k": 1})
    assert row["status"] == "error" and row["run_id"] == "r0" and row["k"] == 1
    assert row["error"].startswith("ConfigError:")


@pytest.mark.parametrize("extra, needle", [
    (["--grid", "environment.stiffness"], "--grid environment.stiffness: expected"),
    (["--grid", "environment.stiffness=4000"], "non-empty YAML list"),
    (["--grid", "environment.stiffness=[4000, "], "not a valid YAML list"),
    (["--grid", "environment.stiffness=[]"], "non-empty YAML list"),
    (["--grid", "environment.stifness=[1, 2]"], "environment.stifness: unknown key"),
    (["--grid", "environment.stiffness=[4000, -1]"], "environment.stiffness: must be > 0"),
    (["--grid", "a.b=[1]", "--grid", "a.b=[2]"], "given more than once"),
    (STIFFNESS_GRID + ["--set", "controller.kind=pid"], "controller.kind: must be one of"),
    (STIFFNESS_GRID + ["--workers", "0"], "--workers: must be >= 1"),
    (STIFFNESS_GRID + ["--executor", "threads"], "--executor: must be one of processes | dask"),
    (STIFFNESS_GRID + ["--executor", "processes", "--scheduler", "tcp://127.0.0.1:1"],
     "--scheduler: a running Dask cluster; not with --executor processes"),
    (STIFFNESS_GRID + ["--seeds", "0"], "--seeds: must be >= 1"),
    (STIFFNESS_GRID + ["--duration", "-1"], "--duration: must be > 0"),
    ([], "--grid: give at least one"),
    (STIFFNESS_GRID + ["--metric", "mean_force"], "--metric mean_force: not a summary metric"),
])
def test_bad_input_exits_2_with_one_line_before_anything_runs(tmp_path, capsys, extra, needle):
    out = tmp_path / "out"
    assert main(["sweep", SCENARIO, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0], err
    assert not out.exists()


def test_parse_grid_values_are_yaml():
    assert parse_grid("path.center=[[0.4, 0.5], [0.4, 0.6]]") == (
        "path.center", [[0.4, 0.5], [0.4, 0.6]])
    with pytest.raises(ConfigError, match="path.kind"):
        parse_grid("path.kind=circle")


def test_unreachable_scheduler_exits_2_before_any_output(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("mpfc_drake.sweep.run.CONNECT_TIMEOUT", "1s")
    out = tmp_path / "out"
    code = main(["sweep", SCENARIO, *STIFFNESS_GRID, "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --scheduler tcp://127.0.0.1:9: cannot")
    assert not out.exists()


class _NotDask:
    """A TCP service on loopback that is not Dask: silent (waits for a request, like an HTTP
    server) or sending random bytes."""

    def __init__(self, noisy: bool):
        import os
        import socket
        import threading

        self.sock = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.clients = []

        def serve():
            while True:
                try:
                    conn, _ = self.sock.accept()
                except OSError:
                    return
                self.clients.append(conn)
                if noisy:
                    try:
                        conn.sendall(os.urandom(4096))
                    except OSError:
                        pass

        threading.Thread(target=serve, daemon=True).start()

    def close(self):
        self.sock.close()
        for c in self.clients:
            c.close()


@pytest.mark.parametrize("noisy, needle", [(False, "no Dask scheduler answered within 1 s"),
                                           (True, "not a Dask scheduler")])
def test_a_service_that_is_not_dask_exits_2_with_one_line(tmp_path, capsys, monkeypatch,
                                                          noisy, needle):
    monkeypatch.setattr("mpfc_drake.sweep.run.CONNECT_TIMEOUT", "1s")
    server = _NotDask(noisy)
    out = tmp_path / "out"
    try:
        code = main(["sweep", SCENARIO, *STIFFNESS_GRID, "--scheduler", server.address,
                     "--out", str(out)])
    finally:
        server.close()
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"error: --scheduler {server.address}: cannot connect (")
    assert needle in err[0]
    assert not out.exists()


def test_numeric_metrics_are_the_numeric_keys_of_a_summary():
    from mpfc_drake.metrics import NUMERIC_METRICS
    from mpfc_drake.simulate import simulate

    summary = simulate(load_scenario("impedance_wall"), duration=0.15).summary
    # Numbers (not the interrupted flag), or None where a run is too short for a window.
    numeric = {k for k, v in summary.items()
               if (isinstance(v, (int, float)) and not isinstance(v, bool)) or v is None}
    assert numeric == set(NUMERIC_METRICS)


def test_run_sweep_library_function_on_coupled_points(tmp_path):
    # Two points whose values are coupled (not a cross product), as examples/stiffness_sweep.py
    # couples the admittance mass to k_e.
    points = [{"environment.stiffness": 4000, "controller.path_speed": 0.1},
              {"environment.stiffness": 6000, "controller.path_speed": 0.2}]
    out = tmp_path / "out"
    results = run_sweep(SCENARIO, points=points, duration=0.1, workers=2, out=out,
                        progress=False)
    assert isinstance(results, Results)
    assert [r.grid_values for r in results.runs] == points
    assert results.n_errors() == 0 and len(results.ok_rows()) == 2
    assert results.metric == "mean_force_last_quarter_N"
    assert results.figure == out.resolve() / "summary.png" and results.figure.stat().st_size > 0
    columns, csv_rows = read_rows(out)
    assert columns[:6] == ["run_id", "environment.stiffness", "controller.path_speed", "seed",
                           "status", "error"]
    for run, csv_row in zip(results.runs, csv_rows, strict=True):
        row = results.rows[run.index]
        saved = load_scenario(str(results.run_dir(run) / "scenario.yaml"))
        assert saved.environment.stiffness == run.grid_values["environment.stiffness"]
        assert saved.controller.path_speed == run.grid_values["controller.path_speed"]
        summary = json.loads((results.run_dir(run) / "summary.json").read_text())
        assert row["mean_force_last_quarter_N"] == summary["mean_force_last_quarter_N"]
        assert float(csv_row["mean_force_last_quarter_N"]) == pytest.approx(
            summary["mean_force_last_quarter_N"])
        log = results.load_log(run)
        assert len(log["t"]) == summary["steps"]
        assert log["t"][-1] == pytest.approx(0.1, abs=saved.controller.period)
    forces = [r["mean_force_last_quarter_N"] for r in results.ok_rows()]
    assert forces[0] != forces[1]


@pytest.mark.parametrize("kwargs, needle", [
    ({"grids": [("environment.stiffness", [4000])],
      "points": [{"environment.stiffness": 4000}]}, "either grids"),
    ({"points": [{"environment.stiffness": 4000}, {"controller.path_speed": 0.1}]},
     "every point sets the same keys"),
    ({"points": []}, "give at least one"),
    ({"grids": [("environment.stiffness", [])]}, "non-empty list"),
    ({"grids": [("environment.stiffness", [4000])], "workers": 0}, "--workers: must be >= 1"),
    ({"grids": [("environment.stiffness", [4000])], "run_timeout": -1}, "--run-timeout"),
])
def test_run_sweep_refuses_bad_input_before_any_output(tmp_path, kwargs, needle):
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match=needle):
        run_sweep(SCENARIO, out=out, progress=False, **kwargs)
    assert not out.exists()


def test_forked_runs_equal_fresh_interpreters(tmp_path, monkeypatch):
    # The fork server (the local cluster's default) and a fresh interpreter a run give the
    # same runs: every logged array but the timings, bit for bit (rti, with contact).
    from mpfc_drake.sweep import run as executor

    logs = {}
    for forked in (True, False):
        monkeypatch.setattr(executor, "FORK_SERVER", forked)
        results = run_sweep("circle_force", [("environment.stiffness", [5e3, 5e5])],
                            ["controller.solver=rti"], duration=0.15, workers=2,
                            out=tmp_path / str(forked), figure=False, progress=False)
        assert results.n_errors() == 0
        logs[forked] = [results.load_log(r) for r in results.runs]
    for a, b in zip(logs[True], logs[False], strict=True):
        assert sorted(a) == sorted(b)
        for key in a:
            if key not in ("solve_time", "feedback_time"):
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.array_equal(logs[True][0]["f_contact"], logs[True][1]["f_contact"])


def test_priority_orders_the_runs_and_on_row_sees_each_as_it_finishes(tmp_path):
    # One worker: the runs finish in priority order (the highest first, ties in run order);
    # on_row sees each row once it is in results.csv; folders and the final csv keep run order.
    seen = []

    def on_row(results, run):
        _, csv_rows = read_rows(tmp_path)
        seen.append((run.run_id, results.rows[run.index]["status"],
                     [r["run_id"] for r in csv_rows]))

    results = run_sweep(SCENARIO, [("environment.stiffness", [4000, 5000, 6000])],
                        duration=0.05, workers=1, out=tmp_path, figure=False, progress=False,
                        priority=lambda run: run.grid_values["environment.stiffness"] == 6000,
                        on_row=on_row)
    assert [s[0] for s in seen] == ["run002", "run000", "run001"]
    assert [s[1] for s in seen] == ["ok", "ok", "ok"]
    assert [s[2] for s in seen] == [["run002"], ["run002", "run000"],
                                    ["run002", "run000", "run001"]]
    assert [r["run_id"] for r in read_rows(tmp_path)[1]] == ["run000", "run001", "run002"]
    assert [r.run_id for r in results.runs] == ["run000", "run001", "run002"]


def test_numeric_metrics_of_the_seven_joint_arm_are_its_summarys():
    """METRICS_BY_ARM's seven-joint list is the numeric keys of a seven-joint summary."""
    from mpfc_drake.metrics import METRICS_BY_ARM
    from mpfc_drake.simulate import simulate

    summary = simulate(load_scenario("lwr7_helix"), duration=0.05).summary
    numeric = {k for k, v in summary.items()
               if (isinstance(v, (int, float)) and not isinstance(v, bool)) or v is None}
    assert numeric == set(METRICS_BY_ARM["lwr7"])


def test_a_seven_joint_sweep_runs_and_plots_its_own_metric(tmp_path, capsys):
    """The sweep takes a seven-joint scenario: its runs' rows hold the seven-joint summary,
    summary.png plots its normal force; a planar-only metric is refused with one line."""
    from mpfc_drake.metrics import METRICS_BY_ARM

    out = tmp_path / "sweep"
    assert main(["sweep", "lwr7_table_binormal", "--grid", "environment.stiffness=[4000, 6000]",
                 "--duration", "0.3", "--workers", "2", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(float(r["mean_path_error_after_0.2s_m"]) < 1e-6 for r in rows)
    assert {r["environment.stiffness"] for r in rows} == {"4000", "6000"}
    assert json.loads((out / "sweep.json").read_text())["metric"] == \
        "mean_normal_force_last_second_N"
    assert (out / "summary.png").is_file()
    capsys.readouterr()
    assert main(["sweep", "lwr7_helix", "--grid", "environment.stiffness=[4000]",
                 "--metric", "mean_force_last_quarter_N", "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --metric mean_force_last_quarter_N: not a summary metric of the "
                   "lwr7 arm; allowed: " + ", ".join(METRICS_BY_ARM["lwr7"])]
    assert not (tmp_path / "no").exists()
