"""A non-editable install works from any directory: models and scenarios ship as package data.

Builds the wheel from a copy of the source tree (``pip install --no-deps .`` into a venv that
sees this environment's dependencies), then runs the CLI from an empty folder elsewhere.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from mpfc_drake import REPO_ROOT

IGNORE = shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__", "out", "_data",
                                ".pytest_cache", ".ruff_cache", "*.npz")


def test_non_editable_install_runs_a_packaged_scenario(tmp_path: Path):
    src = tmp_path / "src"
    shutil.copytree(REPO_ROOT, src, ignore=IGNORE)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)],
                   check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(src)], check=True)
    shutil.rmtree(src)  # nothing may read the source tree any more
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    where = subprocess.run([str(py), "-c", "import mpfc_drake as m; print(m.__file__); "
                            "print(m.MODELS_DIR); print(m.DIAGRAMS_DIR)"],
                           cwd=cwd, check=True, capture_output=True, text=True).stdout.split()
    site = str(venv)
    assert all(w.startswith(site) for w in where), where
    run = subprocess.run([str(venv / "bin" / "mpfc-drake"), "simulate", "circle_pf",
                          "--duration", "0.03", "--out", "run"], cwd=cwd,
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads((cwd / "run" / "summary.json").read_text())
    assert summary["scenario"] == "circle_pf"
    listed = subprocess.run([str(venv / "bin" / "mpfc-drake"), "list"], cwd=cwd,
                            capture_output=True, text=True)
    assert "circle_force" in listed.stdout, listed.stdout + listed.stderr
