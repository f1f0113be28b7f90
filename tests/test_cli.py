"""The command line: simulate writes its outputs, including a Meshcat recording; --help
lists every command."""

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from mpfc_drake.cli import build_parser, main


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


def test_help_lists_every_command_on_one_line_each():
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    commands = list(sub.choices)
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, COLUMNS="80", PYTHONPATH=str(root))
    text = subprocess.run([sys.executable, "-m", "mpfc_drake.cli", "--help"], env=env,
                          capture_output=True, text=True, check=True).stdout
    lines = text.splitlines()
    listed = [m.group(1) for line in lines if (m := re.match(r"^    ([\w-]+) +\S", line))]
    assert listed == commands and "compare" in listed
    for name in commands:  # its help on its own line, not wrapped onto the next
        i = next(i for i, line in enumerate(lines) if re.match(rf"^    {name} +\S", line))
        assert not re.match(r"^ {20,}\S", lines[i + 1]), lines[i:i + 2]
    assert ", ".join(commands) in " ".join(text.split())  # the description names them all
