"""The command line: simulate writes its outputs, including a Meshcat recording."""

import json

import numpy as np

from mpfc_drake.cli import main


def test_simulate_with_meshcat_writes_a_recording(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "impedance_wall", "--duration", "0.05", "--meshcat",
                 "--out", str(out)]) == 0
    html = (out / "meshcat.html").read_text()
    assert "<html" in html.lower() and "meshcat" in html.lower()
    assert len(html) > 10_000  # the scene (arm meshes / shapes) and the animation
    summary = json.loads((out / "summary.json").read_text())
    log = np.load(out / "log.npz")
    assert summary["steps"] == len(log["t"]) and abs(log["t"][-1] - 0.05) < 0.003
    assert (out / "scenario.yaml").exists()
