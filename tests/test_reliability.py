"""Inputs and outputs: bad input refused before any work (one line, exit 2), outputs
checked before the run and written whole, SIGINT keeping the log, strict JSON, the compiled
model cache, torque saturations for every controller."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpfc_drake.admittance import ContactAntiWindup
from mpfc_drake.campaign import (
    FORCE_TOL,
    MIN_DURATION_S,
    RECOVERY_S,
    draw_runs,
    moving_mean,
    recovery_time,
)
from mpfc_drake.cli import main
from mpfc_drake.config import FAULT_KINDS, ConfigError, limits, load_scenario
from mpfc_drake.metrics import exerted_force
from mpfc_drake.runner import dumps_summary
from mpfc_drake.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


# ----------------------------------------------------------------------------- refusals

REFUSED = [
    # NaN or inf anywhere
    ("robot.initial_q=[.nan, 0.5]", "robot.initial_q[0]"),
    ("admittance.axis=[.inf, 0]", "admittance.axis[0]"),
    ("controller.theta_final=.nan", "controller.theta_final"),
    ("environment.radius_variation_lobes=-.inf", "environment.radius_variation_lobes"),
    ("path.points=[[0.4, .nan], [0.45, 0.5], [0.5, 0.55]]", "path.points[0][1]"),
    ("controller.weights_w=[1e300, 1, 1]", "controller.weights_w[0]"),
    # bounds that keep the run's cost finite
    ("controller.horizon_steps=333", "controller.horizon_steps"),
    ("environment.stiffness_frequency=1e6", "environment.stiffness_frequency"),
    ("simulation.max_step=1e-9", "simulation.simulator.max_step_size"),  # a former key
    ("simulation.plant.time_step=1e-9", "simulation.plant.time_step"),
    ("controller.integrator_substeps=1e5", "controller.integrator_substeps"),
    ("controller.max_iterations=1e7", "controller.max_iterations"),
    ("controller.period=1e-7", "controller.period"),
    ("simulation.simulator.accuracy=1e-15", "simulation.simulator.accuracy"),
    ("environment.stiffness=1e12", "environment.stiffness"),
    ("environment.friction_smoothing_velocity=1e-12", "environment.friction_smoothing_velocity"),
    ("force_sensor.delay_steps=1e9", "force_sensor.delay_steps"),
    ("force_sensor.delay_steps=1001", "force_sensor.delay_steps"),  # beyond MAX_DELAY_STEPS
    ("simulation.duration=1e5", "simulation.duration"),
    ("force_sensor.seed=-1", "force_sensor.seed"),
    ("force_sensor.noise_std=1e9", "force_sensor.noise_std"),
    ("controller.theta_dot_bounds=[0.1, 0.4]", "controller.theta_dot_bounds"),
    ("controller.q_bound=[0.005, 2.0]", "controller.q_bound"),  # q0 from the IK beyond it
    # the start inside the bounds, a pressing force
    ("robot.initial_q=[3.0, 0.5]", "robot.initial_q"),
    ("admittance.desired_force=-10", "admittance.desired_force"),
    # types: a string is never read as a list of its characters
    ("controller.u_bound='99'", "controller.u_bound"),
    ("controller.u_bound=99", "controller.u_bound"),
    ("controller.period=[0.003]", "controller.period"),
    ("controller.kind=3", "controller.kind"),
    ("robot.elbow=true", "robot.elbow"),
    ("velocity_estimator.enabled=1", "velocity_estimator.enabled"),
    ("path=3", "path"),
    ("controller.weights_w={a: 1, a: 2}", "a: duplicate key"),
]


@pytest.mark.parametrize("override, key", REFUSED)
def test_refused_before_any_work_with_one_line(tmp_path, capsys, override, key):
    out = tmp_path / "run"
    rc = main(["simulate", "circle_force", "--set", override, "--out", str(out)])
    assert rc == 2
    assert one_error_line(capsys).startswith(f"error: {key}")
    assert list(tmp_path.iterdir()) == []


def test_an_unstable_discrete_contact_is_refused(tmp_path, capsys):
    rc = main(["simulate", "circle_force", "--set", "environment.stiffness=1e8", "--set",
               "simulation.plant_time_step=0.003", "--out", str(tmp_path / "r")])
    assert rc == 2
    assert one_error_line(capsys).startswith("error: simulation.plant.time_step: must be <= 0.0001")


def test_one_e_nine_is_a_number_and_valid_values_still_load():
    s = load_scenario("circle_force", ["environment.stiffness=1e4", "controller.u_bound=[9, 5]",
                                       "force_sensor.delay_steps=10.0"])
    assert s.environment.stiffness == 1e4 and s.controller.u_bound == [9.0, 5.0]
    assert s.force_sensor.delay_steps == 10 and isinstance(s.force_sensor.delay_steps, int)
    assert load_scenario("ball_zero_force").admittance.desired_force == 0.0  # Fig. 5.18


@pytest.mark.parametrize("duration", ["nan", "inf", "-1", "0", "1e9"])
def test_bad_duration(tmp_path, capsys, duration):
    assert main(["simulate", "impedance_circle", "--duration", duration,
                 "--out", str(tmp_path / "r")]) == 2
    assert one_error_line(capsys).startswith("error: --duration")


def test_duration_shorter_than_the_delay(tmp_path, capsys):
    assert main(["simulate", "force_delay", "--duration", "0.01",
                 "--out", str(tmp_path / "r")]) == 2
    assert one_error_line(capsys).startswith("error: force_sensor.delay_steps")


def _write(path: Path, content) -> Path:
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


@pytest.mark.parametrize("name, content, needle", [
    ("empty.yaml", "", "empty"),
    ("comments.yaml", "# nothing\n", "empty"),
    ("dup.yaml", "path:\n  kind: circle\npath:\n  radius: 0.1\n", "path: duplicate key"),
    ("dupinner.yaml", "path:\n  radius: 0.1\n  radius: 0.2\n", "radius: duplicate key"),
    ("binary.yaml", b"\x7fELF\x00\x01\x02", "binary"),
    ("latin1.yaml", b"description: \xff\xfe\n", "UTF-8"),
    ("list.yaml", "- 1\n- 2\n", "must be a mapping"),
    ("scalar.yaml", "42\n", "must be a mapping"),
    ("bad.yaml", "path: [\n", "not valid YAML"),
])
def test_bad_scenario_files(tmp_path, capsys, name, content, needle):
    f = _write(tmp_path / name, content)
    assert main(["simulate", str(f), "--out", str(tmp_path / "r")]) == 2
    line = one_error_line(capsys)
    assert needle in line, line
    assert not (tmp_path / "r").exists()


def test_a_directory_named_yaml(tmp_path, capsys):
    (tmp_path / "x.yaml").mkdir()
    assert main(["simulate", str(tmp_path / "x.yaml"), "--out", str(tmp_path / "r")]) == 2
    assert "is not a file" in one_error_line(capsys)


@pytest.mark.parametrize("name", ["d.xyz", "d", "d.yaml"])
def test_diagram_out_suffix(tmp_path, capsys, name):
    assert main(["diagram", "impedance_circle", "--out", str(tmp_path / name)]) == 2
    assert one_error_line(capsys).startswith("error: --out: must end in .dot | .png")
    assert list(tmp_path.iterdir()) == []


def test_spline_points_checked_before_drake():
    from mpfc_drake.paths import Spline

    with pytest.raises(ConfigError, match="path.points"):
        Spline([[0.4, math.nan], [0.45, 0.5], [0.5, 0.55]])
    with pytest.raises(ConfigError, match="path.points"):
        Spline([[0.4, 0.5], [0.45, 0.5]])


def test_campaign_duration_refused_below_what_the_fault_draw_needs(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "--runs", "5", "--duration", "2.5", "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.startswith(f"error: --duration: must be in [{MIN_DURATION_S:g}, 60] s")
    assert not out.exists()
    # the validator's minimum is the draw's: it fits there, not a hair below
    for run in draw_runs(50, 0, MIN_DURATION_S):
        for fault in run.faults:
            assert fault.end_s + RECOVERY_S + 1.0 <= MIN_DURATION_S + 1e-12
    with pytest.raises(ValueError):
        draw_runs(5, 0, MIN_DURATION_S - 1e-9)


def test_a_scenario_file_over_the_size_limit_is_refused_unread(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:  # sparse: 8 GiB that a read would have to allocate
        f.write(b"path:\n  kind: circle\n")
        f.truncate(8 << 30)
    assert main(["simulate", str(big), "--out", str(tmp_path / "run")]) == 2
    assert one_error_line(capsys) == (f"error: big.yaml: must have at most "
                                      f"{limits.MAX_SCENARIO_BYTES} bytes of YAML "
                                      f"(MAX_SCENARIO_BYTES), got {8 << 30} bytes")
    assert not (tmp_path / "run").exists()


def test_a_set_value_over_the_size_limit_is_refused_unparsed():
    text = "path.points=[" + "0," * (limits.MAX_SCENARIO_BYTES // 2) + "0]"
    with pytest.raises(ConfigError, match=r"^path.points: must have at most \d+ bytes of YAML"):
        load_scenario("circle_force", [text])


@pytest.mark.parametrize("content, needle", [
    # a key the loader drops still counts against MAX_LIST_LENGTH
    ("_pad: [" + "0, " * limits.MAX_LIST_LENGTH + "0]\n", "_pad: must have at most"),
    ("_pad: {" + ", ".join(f"k{i}: 0" for i in range(limits.MAX_LIST_LENGTH + 1)) + "}\n",
     "_pad: must have at most"),
    ("path: {kind: circle, _pad: [" + "0, " * limits.MAX_LIST_LENGTH + "0]}\n",
     "path._pad: must have at most"),
    # aliases count at each use: 10**6 values in a few hundred bytes
    ("_a0: &a0 [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n" + "".join(
        f"_a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 6)),
     f"scenario: more than {limits.MAX_SCENARIO_ENTRIES} values"),
])
def test_ignored_keys_and_aliases_count_against_the_size_limits(tmp_path, capsys, content,
                                                                 needle):
    f = _write(tmp_path / "pad.yaml", "path: {kind: circle}\n" * ("path:" not in content)
               + content)
    assert main(["simulate", str(f), "--out", str(tmp_path / "run")]) == 2
    assert needle in one_error_line(capsys)
    assert not (tmp_path / "run").exists()


def test_limits_are_documented_constants():
    for name in ("MAX_HORIZON_STEPS", "MAX_INTEGRATOR_SUBSTEPS", "MIN_INTEGRATOR_STEP_S",
                 "MAX_DELAY_STEPS", "MAX_DURATION_S", "MAX_SAMPLES", "MAX_SCENARIO_BYTES",
                 "MAX_SCENARIO_ENTRIES"):
        assert getattr(limits, name) > 0
        assert f"\n{name} = " in Path(limits.__file__).read_text()


# ----------------------------------------------------------------------------- outputs

def simulate_cli(out: Path, *extra: str) -> int:
    return main(["simulate", "impedance_wall", "--duration", "0.03", "--out", str(out), *extra])


def test_out_an_existing_file(tmp_path, capsys):
    f = _write(tmp_path / "afile", "keep")
    assert simulate_cli(f) == 2
    assert "must be a folder" in one_error_line(capsys)
    assert f.read_text() == "keep"


def test_out_unwritable(capsys):
    assert simulate_cli(Path("/proc/mpfc-no-such/run")) == 2
    assert "cannot write" in one_error_line(capsys)


def test_out_read_only_folder(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert simulate_cli(ro / "run") == 2
        assert "cannot write" in one_error_line(capsys)
    finally:
        ro.chmod(0o755)


def test_non_empty_out_refused_then_replaced_whole_with_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    _write(out / "force.png", "stale figure of an earlier run")
    assert simulate_cli(out) == 2
    assert "--overwrite" in one_error_line(capsys)
    assert simulate_cli(out, "--overwrite") == 2  # not an earlier run: kept
    assert "has none" in one_error_line(capsys)
    _write(out / "summary.json", "{}")
    assert (out / "force.png").exists()
    assert simulate_cli(out, "--overwrite") == 0
    assert sorted(p.name for p in out.iterdir()) == ["log.npz", "scenario.yaml", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary folder left


def test_overwrite_never_replaces_the_working_folder(tmp_path, capsys, monkeypatch):
    _write(tmp_path / "summary.json", "{}")
    monkeypatch.chdir(tmp_path)
    assert simulate_cli(Path("."), "--overwrite") == 2
    assert "working folder" in one_error_line(capsys)
    assert (tmp_path / "summary.json").exists()


def test_a_failure_while_saving_leaves_the_old_run(tmp_path):
    from mpfc_drake.runner import save_result
    from mpfc_drake.simulate import simulate

    s = load_scenario("impedance_wall")
    result = simulate(s, duration=0.03)
    out = save_result(result, s, tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def failing_writer(folder):
        (folder / "half.png").write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        save_result(result, s, out, writers=[failing_writer], overwrite=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_save_result_replaces_an_earlier_run_by_default_nothing_else(tmp_path):
    from mpfc_drake.runner import save_result
    from mpfc_drake.simulate import simulate

    s = load_scenario("impedance_wall")
    result = simulate(s, duration=0.03)
    out = save_result(result, s, tmp_path / "run")
    _write(out / "stale.png", "old")
    save_result(result, s, out)  # an earlier run (summary.json): replaced whole
    assert not (out / "stale.png").exists()
    other = tmp_path / "notes"
    other.mkdir()
    _write(other / "mine.txt", "keep")
    with pytest.raises(ConfigError, match="not an earlier run"):
        save_result(result, s, other)
    with pytest.raises(ConfigError, match="give --overwrite"):
        save_result(result, s, out, overwrite=False)
    assert (other / "mine.txt").read_text() == "keep" and (out / "summary.json").exists()


def _neighbours(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _no_work(monkeypatch) -> None:
    """Make building a diagram fail the test: what is refused must stop before any work."""
    def make_diagram(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr("mpfc_drake.assembly.make_diagram", make_diagram)


@pytest.mark.parametrize("target, overwrite, needle", [
    ("empty", False, "is a symbolic link (to {t}); give the folder itself"),
    ("nowhere", False, "is a symbolic link (to {t}, which does not exist)"),
    ("earlier", True, "is a symbolic link (to {t}); give the folder itself"),
])
def test_a_symbolic_link_out_is_refused_before_work(tmp_path, capsys, monkeypatch, target,
                                                     overwrite, needle):
    _no_work(monkeypatch)
    (tmp_path / "empty").mkdir()
    (tmp_path / "earlier").mkdir()
    _write(tmp_path / "earlier" / "summary.json", "{}")
    link = tmp_path / "link"
    link.symlink_to(tmp_path / target)
    before = _neighbours(tmp_path)
    assert simulate_cli(link, *(["--overwrite"] if overwrite else [])) == 2
    line = one_error_line(capsys)
    assert line == f"error: --out: {link} " + needle.format(t=tmp_path / target) + (
        "; give the folder itself" if target == "nowhere" else "")
    assert _neighbours(tmp_path) == before  # no .link.old-* / .tmp-* / .lock left
    assert _neighbours(tmp_path / "earlier") == ["summary.json"]
    assert link.is_symlink()


def test_save_result_refuses_a_symbolic_link_before_writing(tmp_path):
    from mpfc_drake.runner import save_result
    from mpfc_drake.simulate import simulate

    s = load_scenario("impedance_wall")
    result = simulate(s, duration=0.03)
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="is a symbolic link"):
        save_result(result, s, link)
    assert _neighbours(tmp_path) == ["link"]


def test_a_second_run_to_a_locked_out_fails_fast_naming_the_holder(tmp_path, capsys,
                                                                   monkeypatch):
    from mpfc_drake.out_dir import lock_out_dir

    out = tmp_path / "run"
    with lock_out_dir(out), monkeypatch.context() as m:
        _no_work(m)
        assert simulate_cli(out) == 2
        assert one_error_line(capsys) == (f"error: --out: {out} is being written by another "
                                          f"run (pid {os.getpid()})")
        assert not out.exists()
    assert _neighbours(tmp_path) == []  # the lock file goes with its holder
    assert simulate_cli(out) == 0


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporary_folders_of_dead_runs_are_cleaned_live_ones_kept(tmp_path):
    dead, live = _dead_pid(), os.getppid()
    out = tmp_path / "run"
    assert simulate_cli(out) == 0
    for name in (f".run.tmp-{dead}-a1", f".run.old-{dead}-b2", f".run.tmp-{live}-c3",
                 f".other.tmp-{dead}-d4"):
        (tmp_path / name).mkdir()
        _write(tmp_path / name / "log.npz", "partial")
    assert simulate_cli(out, "--overwrite") == 0
    assert _neighbours(tmp_path) == [f".other.tmp-{dead}-d4", f".run.tmp-{live}-c3", "run"]


def test_a_run_killed_between_its_renames_is_put_back(tmp_path):
    from mpfc_drake.out_dir import lock_out_dir

    old = tmp_path / f".run.old-{_dead_pid()}-x"
    old.mkdir()
    _write(old / "summary.json", "{}")
    with lock_out_dir(tmp_path / "run") as out:
        assert (out / "summary.json").read_text() == "{}"
    assert _neighbours(tmp_path) == ["run"]


def test_the_lock_removes_the_folders_it_created_when_nothing_was_written(tmp_path):
    from mpfc_drake.out_dir import lock_out_dir

    with lock_out_dir(tmp_path / "a" / "b" / "run"):
        assert (tmp_path / "a" / "b" / ".run.lock").is_file()
    assert _neighbours(tmp_path) == []


def test_summary_is_strict_json():
    text = dumps_summary({"a": math.nan, "b": [math.inf, 1.0], "c": np.float64(-np.inf),
                          "d": np.int64(3), "e": "ok"})
    assert json.loads(text) == {"a": None, "b": [None, 1.0], "c": None, "d": 3, "e": "ok"}


# ----------------------------------------------------------------------------- saturation

def test_saturated_samples_one_definition():
    from mpfc_drake.metrics import saturated_samples

    u = np.array([[6.0, 0.0], [-5.999, 1.0], [3.0, -3.0], [5.9, 2.9]])
    assert saturated_samples(u, [6.0, 3.0]).tolist() == [True, True, True, False]


@pytest.mark.parametrize("name", ["circle_force_tight", "impedance_circle"])
def test_torque_saturations_counted_for_every_controller(name):
    from mpfc_drake.metrics import saturated_samples
    from mpfc_drake.simulate import simulate

    s = load_scenario(name, ["controller.u_bound=[1.0, 0.5]"])  # tight: saturates at once
    result = simulate(s, duration=0.1)
    n = result.summary["torque_saturations"]
    assert n == int(np.sum(saturated_samples(result.log["u"], s.controller.u_bound)))
    assert n > 0


# ----------------------------------------------------------------------------- cache

@pytest.fixture
def tiny_function():
    ca = pytest.importorskip("casadi")
    from mpfc_drake.ocp.codegen import _compiler

    if _compiler() is None:
        pytest.skip("no C compiler")
    x = ca.SX.sym("x", 2)
    return ca.Function(f"mpfc_cache_test_{os.getpid()}", [x], [ca.densify(x * x)])


_TINY = """
import casadi as ca, numpy as np
from mpfc_drake.ocp.codegen import CompiledFunction
x = ca.SX.sym("x", 2)
f = CompiledFunction(ca.Function("mpfc_cache_test", [x], [ca.densify(x * x)]))
assert f.compiled
print(f(np.array([2.0, 3.0]))[0].ravel().tolist())
"""


def _tiny_process(cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPFC_DRAKE_CACHE=str(cache))
    return subprocess.run([sys.executable, "-c", _TINY], capture_output=True, text=True,
                          env=env, timeout=300)


def test_a_corrupted_cached_library_is_detected_and_rebuilt(tmp_path, tiny_function):
    """A process that loads a truncated library dies of a bus error: the next process must
    detect it by its sha256 and rebuild it instead."""
    from mpfc_drake.ocp import codegen

    first = _tiny_process(tmp_path)
    assert first.returncode == 0 and first.stdout.strip() == "[4.0, 9.0]", first.stderr
    (so,) = tmp_path.glob("*.so")
    stamp = so.with_name(so.name + ".sha256")
    good = so.read_bytes()
    assert stamp.read_text().strip() == codegen._file_sha256(so)
    so.write_bytes(good[: len(good) // 3])
    second = _tiny_process(tmp_path)
    assert second.returncode == 0 and second.stdout.strip() == "[4.0, 9.0]", second.stderr
    assert "fails its sha256 check" in second.stderr
    assert codegen._file_sha256(so) == stamp.read_text().strip()


def test_an_unwritable_cache_falls_back_to_a_temporary_one(monkeypatch, caplog, tiny_function):
    from mpfc_drake.ocp import codegen

    monkeypatch.setenv("MPFC_DRAKE_CACHE", "/proc/mpfc-no-such-cache")
    monkeypatch.setattr(codegen, "_cache_warned", False)
    f = codegen.CompiledFunction(tiny_function)
    assert f.compiled
    codegen.CompiledFunction(tiny_function)
    warnings = [r for r in caplog.records if "is not writable" in r.getMessage()]
    assert len(warnings) == 1


# ------------------------------------------------------------- fault recovery

# A soft wall and the heavier admittance mass: the slowest retract of the campaign's draws,
# b / k_e = 6.5 sqrt(m / k_e) = 0.21 s, where a wound-up gamma takes longest to come back.
FAULT_RUN = ["environment.stiffness=2000.0", "admittance.mass=2.0",
             "admittance.desired_force=8.0", "simulation.duration=2.2"]
FAULT_START_S = 1.2
FAULT_DURATION_S = 0.25


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_force_back_within_5_percent_half_a_second_after_each_fault(kind):
    """After each fault kind ends, the 0.25 s moving mean of the force is within 5 % of F_d
    no later than 0.5 s on (and stays), with q, v, u inside 1.05 times their bounds. Measured:
    contact_loss 0.20 s (without the anti-windup, ContactAntiWindup, not back within 5 % by
    the run's end, > 0.62 s), sensor_dropout 0.00 s, force_spike 0.48 s (the admittance
    retracts from the 20 N it is told of, and comes back with b / k_e: near the limit),
    solver_failure 0.11 s (the arm brakes for the whole failure; with gamma re-initialized
    from the tool's depth alone, not the recorded contact's equilibrium, 0.50 s)."""
    duration = FAULT_DURATION_S
    scenario = load_scenario("circle_force", [*FAULT_RUN, (
        f"faults=[{{kind: {kind}, start: {FAULT_START_S}, duration: {duration}}}]")])
    result = simulate(scenario)
    log, c = result.log, scenario.controller
    t, fd = log["t"], scenario.admittance.desired_force
    mean = moving_mean(exerted_force(log, result.parts.direction), c.period)
    end = FAULT_START_S + duration
    assert t[-1] - RECOVERY_S / 4 > end + RECOVERY_S  # full windows after the deadline
    assert recovery_time(t, mean, fd, FORCE_TOL * fd, end) <= RECOVERY_S
    for key, bound in (("q", c.q_bound), ("v", c.v_bound), ("u", c.u_bound)):
        assert np.max(np.abs(log[key]) / np.asarray(bound)) <= 1.0, key
    if kind == "solver_failure":
        assert result.summary["fallbacks"] > 0


def test_solver_failure_on_a_stiff_wall_returns_to_the_surface():
    """Campaign run 119's draw, noise-free and earlier: a 0.23 s solver failure on a
    6.5e5 N/m wall. Braking leaves the tool 1.7 mm off the surface; gamma re-initialized from
    the tool's depth alone came back at F_d / b = 0.84 mm/s (0 N to the end, measured); from
    the recorded contact's equilibrium (ContactAntiWindup.reinitialized_gamma) the force is
    back within 5 % after 0.22 s (measured), with the bounds held."""
    start, duration, fd = 0.5, 0.23, 4.4
    scenario = load_scenario("circle_force", [
        "environment.stiffness=6.5e5", "force_sensor.delay_steps=2",
        f"admittance.desired_force={fd}", "admittance.mass=1.0", "simulation.duration=1.5",
        f"faults=[{{kind: solver_failure, start: {start}, duration: {duration}}}]"])
    result = simulate(scenario)
    log, c = result.log, scenario.controller
    mean = moving_mean(exerted_force(log, result.parts.direction), c.period)
    assert result.summary["fallbacks"] > 0
    assert recovery_time(log["t"], mean, fd, FORCE_TOL * fd, start + duration) <= RECOVERY_S
    for key, bound in (("q", c.q_bound), ("v", c.v_bound), ("u", c.u_bound)):
        assert np.max(np.abs(log[key]) / np.asarray(bound)) <= 1.0, key


def test_anti_windup_holds_gamma_at_the_last_contact_only_after_a_contact():
    aw = ContactAntiWindup(desired_force_N=10.0, assumed_stiffness_N_per_m=1e4, margin_m=1e-4,
                           filter_gain=1.0)
    # no contact yet (the approach): no limit
    assert aw.update(0.0, False, 0.0, 0.0, 0.0, 0.002)[4] is None
    # in contact: the record follows gamma, with the force sensed there
    f_lp, seen, g_c, f_c, limit = aw.update(0.0, False, 0.0, 0.0, 10.0, 0.005)
    assert (seen, g_c, f_c, limit) == (True, 0.005, 10.0, None)
    # the force gone: gamma limited to the last contact plus the margin
    assert aw.update(f_lp, seen, g_c, f_c, 0.0, 0.007)[4] == pytest.approx(0.0051)
    # a non-finite measurement changes nothing
    assert aw.update(f_lp, seen, g_c, f_c, float("nan"), 0.007) == (f_lp, seen, g_c, f_c, None)
    # low-passed: one noisy sample above 0.9 F_d is no contact
    slow = ContactAntiWindup(10.0, 1e4, 1e-4, 0.1)
    f_lp, seen, g_c, f_c, limit = slow.update(0.0, True, 0.005, 10.0, 12.0, 0.006)
    assert (g_c, f_c, limit) == (0.005, 10.0, pytest.approx(0.0051))
    # a contact below 0.9 F_d keeps the record, and while the low-pass is above F_d / 2, no limit
    assert slow.update(9.0, True, 0.005, 10.0, 8.0, 0.006) == (
        pytest.approx(8.9), True, 0.005, 10.0, None)


def test_fallback_gamma_reinitialized_at_the_recorded_contacts_equilibrium():
    """After a failed solve gamma is the tool's depth, raised to the recorded contact's
    equilibrium of (4.38), s + F_d / k^_e with s = depth - f / k^_e, once a contact is known."""
    aw = ContactAntiWindup(10.0, 1e4, 1e-4, 1.0)
    assert aw.reinitialized_gamma(-0.002, False, 0.0, 0.0) == -0.002  # no contact yet
    # 12 N sensed 1.2 mm deep: the surface at 0, F_d = 10 N at 1 mm
    assert aw.reinitialized_gamma(-0.002, True, 0.0012, 12.0) == pytest.approx(0.001)
    assert aw.reinitialized_gamma(0.003, True, 0.0012, 12.0) == 0.003  # deeper: the tool's


def test_recovery_time_is_when_the_moving_mean_stays_within_the_tolerance():
    t = np.linspace(0.0, 2.0, 201)
    mean = np.where(t < 1.3, 5.0, 10.0)
    assert recovery_time(t, mean, 10.0, 0.5, 1.0) == pytest.approx(0.29, abs=0.011)
    assert recovery_time(t, np.full_like(t, 10.0), 10.0, 0.5, 1.0) == 0.0
