"""benchmarks/bench_acados.py: the OCP it hands to acados is the project's OCP (model, cost,
residual Jacobians equal at random states), and without acados it says so and exits 0."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

from mpfc_drake import REPO_ROOT
from mpfc_drake.config import load_scenario
from mpfc_drake.ocp.problem import PathFollowingOcp

SCRIPT = REPO_ROOT / "benchmarks" / "bench_acados.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_acados", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["circle_pf", "circle_force", "sine_force"])
def test_acados_expressions_are_the_projects_ocp(name: str):
    bench = _bench()
    ocp = PathFollowingOcp.from_scenario(load_scenario(name, ["controller.solver=rti"]))
    worst = bench.expression_check(ocp, samples=10)
    assert set(worst) == {"x_next", "dF/dx", "dF/dw", "r_x", "dr_x/dx", "r_w"}
    assert max(worst.values()) < 1e-12, worst


def test_acados_expressions_see_a_changed_weight():
    """The check compares against the OCP it is given: a residual built from other weights
    differs."""
    bench = _bench()
    scenario = load_scenario("circle_force", ["controller.solver=rti"])
    ocp = PathFollowingOcp.from_scenario(scenario)
    other = PathFollowingOcp.from_scenario(load_scenario(
        "circle_force", ["controller.solver=rti", "controller.weights_w=[1e9, 1e9, 10.0]"]))
    ocp.cost = other.cost  # the reference's weights differ from the expressions'
    assert bench.expression_check(ocp, samples=3)["r_x"] > 1e-6


def test_without_acados_one_line_and_exit_0():
    code = ("import runpy, sys; sys.modules['acados_template'] = None; "
            f"sys.argv = [{str(SCRIPT)!r}]; runpy.run_path({str(SCRIPT)!r}, run_name='__main__')")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=REPO_ROOT)
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("acados not available"), run.stdout


def test_t_renderer_stand_in_renders_a_tera_template(tmp_path):
    pytest.importorskip("pytera")
    script = REPO_ROOT / "benchmarks" / "t_renderer_pytera.py"
    (tmp_path / "templates").mkdir()
    (tmp_path / "templates" / "model.in.h").write_text(
        "#define NX {{ dims.nx }}\n{% for k in names %}{{ k | upper }};{% endfor %}\n")
    (tmp_path / "data.json").write_text('{"dims": {"nx": 8}, "names": ["q", "v"]}')
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "templates" / "**" / "*"),
                          "model.in.h", str(tmp_path / "data.json"), str(tmp_path / "out.h")],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "out.h").read_text() == "#define NX 8\nQ;V;\n"
    version = subprocess.run([sys.executable, str(script), "--version"], capture_output=True,
                             text=True, timeout=60)
    assert version.stdout.strip() == "t_renderer 0.2.1"
    bad = subprocess.run([sys.executable, str(script), "x"], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and bad.stdout.startswith("error: ")


def test_a_scenario_it_cannot_build_stops_with_one_error_line():
    """Checked before any work, acados or not: the seven-joint scenarios are not built here."""
    run = subprocess.run([sys.executable, str(SCRIPT), "--scenarios", "circle_pf",
                          "lwr7_helix"], capture_output=True, text=True, timeout=300,
                         cwd=REPO_ROOT)
    lines = run.stdout.strip().splitlines()
    if lines and lines[0].startswith("acados not available"):
        pytest.skip("acados is not installed: the script stops before the scenarios")
    assert run.returncode == 2, run.stdout + run.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("error: --scenarios lwr7_helix: ")
