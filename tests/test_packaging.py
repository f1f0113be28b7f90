"""A non-editable install works from any directory: models and scenarios ship as package data.

Installs a copy of the source tree (``pip install --no-deps``: its build requirements come
from PyPI, as any ``pip install``'s) into a plain new venv, as the quick start's user would,
that sees the running environment's dependencies (drake, numpy, ...) through a ``.pth`` of
its site-packages folders: whether the tests run in a venv of their own (the quick start)
or in a system Python. Without PyPI (offline) the test is skipped and says so. Then runs
the CLI from an empty folder elsewhere.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mpfc_drake import REPO_ROOT

#: pip's words when it cannot reach an index.
OFFLINE = ("NewConnectionError", "Failed to establish a new connection",
           "Temporary failure in name resolution", "Network is unreachable",
           "No matching distribution found for setuptools")
IGNORE = shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__", "out", "_data",
                                ".pytest_cache", ".ruff_cache", "*.npz")


def runner_site_dirs() -> list[str]:
    """The folders the running interpreter imports its dependencies from: its sys.path's
    site-packages and the folders their .pth files add (a venv's own, not its base
    interpreter's as ``--system-site-packages`` would give), without any folder holding an
    mpfc_drake (an editable install, a checkout on PYTHONPATH)."""
    dirs = [os.path.realpath(p) for p in sys.path if p and Path(p).is_dir()]
    return list(dict.fromkeys(
        d for d in dirs if ("site-packages" in d or "dist-packages" in d)
        and not (Path(d) / "mpfc_drake").exists()))


def test_non_editable_install_runs_a_packaged_scenario(tmp_path: Path):
    # the venv alone decides what is imported: no PYTHONPATH of the runner's (a checkout)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    src = tmp_path / "src"
    shutil.copytree(REPO_ROOT, src, ignore=IGNORE)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; "
                              "print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True,
                             env=env).stdout.strip()
    (Path(purelib) / "_test_runner_env.pth").write_text("\n".join(runner_site_dirs()) + "\n")
    probe = subprocess.run([str(py), "-c", "import pydrake"], capture_output=True, text=True,
                           env=env)
    assert probe.returncode == 0, probe.stderr  # the runner's own drake, lent to the venv
    install = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(src)],
                             capture_output=True, text=True, env=env)
    if install.returncode and any(s in install.stderr for s in OFFLINE):
        pytest.skip("pip cannot reach PyPI for the build requirements (setuptools, wheel): "
                    "offline")
    assert install.returncode == 0, install.stderr[-2000:]
    shutil.rmtree(src)  # nothing may read the source tree any more
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    where = subprocess.run([str(py), "-c", "import mpfc_drake as m; print(m.__file__); "
                            "print(m.MODELS_DIR); print(m.DIAGRAMS_DIR)"],
                           cwd=cwd, check=True, capture_output=True, text=True,
                           env=env).stdout.split()
    site = str(venv)
    assert all(w.startswith(site) for w in where), where
    run = subprocess.run([str(venv / "bin" / "mpfc-drake"), "simulate", "circle_pf",
                          "--duration", "0.03", "--out", "run"], cwd=cwd,
                         capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads((cwd / "run" / "summary.json").read_text())
    assert summary["scenario"] == "circle_pf"
    listed = subprocess.run([str(venv / "bin" / "mpfc-drake"), "list"], cwd=cwd,
                            capture_output=True, text=True, env=env)
    assert "circle_force" in listed.stdout, listed.stdout + listed.stderr
