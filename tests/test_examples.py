"""examples/stiffness_sweep.py end to end on short runs: its outputs (results.csv in run
order though the stiffest wall runs first, steady_forces.json, the run folders, Fig. 5.6 /
5.7's PNGs)."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_stiffness_sweep_example_writes_every_output(tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "stiffness_sweep.py"),
                           "--duration", "0.1", "--out", str(out)],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["run_id"] for r in rows] == [f"run{i:03d}" for i in range(5)]
    assert [float(r["environment.stiffness"]) for r in rows] == [5e3, 1e4, 5e4, 1e5, 5e5]
    assert {r["status"] for r in rows} == {"ok"}
    forces = json.loads((out / "steady_forces.json").read_text())
    assert [f["k_env"] for f in forces] == [5e3, 1e4, 5e4, 1e5, 5e5]
    for r in rows:
        assert {p.name for p in (out / "runs" / r["run_id"]).iterdir()} == {
            "log.npz", "summary.json", "scenario.yaml"}
    figures = {str(p.relative_to(out)) for p in out.rglob("*.png")}
    assert figures == {"sweep.png", "force_comparison.png"} | {
        f"k_5e+05/{name}.png" for name in ("path", "force", "torques", "timing_law", "joints",
                                           "computation_time", "path_error")}
    for name in figures:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in proc.stdout and "5e+05" in proc.stdout
