"""``safety inevitable`` / ``safety mpc`` handlers and input validation."""

import json

import numpy as np
import pytest
import yaml

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.cli import main
from mpfc_drake.safety.config import SafetyConfigError, problem_from_dict

LINK1 = DIAGRAMS_DIR / "safety" / "example_6_1_link1.yaml"


def _base() -> dict:
    return yaml.safe_load(LINK1.read_text())


def test_inevitable_writes_json_and_png(tmp_path):
    argv = ["safety", "inevitable", str(LINK1), "--method", "thesis", "--out", str(tmp_path)]
    assert main(argv) == 0
    doc = json.loads((tmp_path / "inevitable.json").read_text())
    assert doc["method"] == "thesis"
    assert doc["iterations"] == len(doc["sets"]) == 8
    for s in doc["sets"] + [doc["hull"]]:
        a, b = np.asarray(s["A"]), np.asarray(s["b"])
        assert a.shape == (b.size, 2)
    assert (tmp_path / "inevitable.png").stat().st_size > 1000
    assert not list(tmp_path.glob(".*"))  # no part files left


def test_inevitable_exact_is_default_and_holds_both_unions(tmp_path):
    assert main(["safety", "inevitable", str(LINK1), "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "inevitable.json").read_text())
    assert doc["method"] == "exact" and doc["stop_reason"] == "invariant"
    assert len(doc["sets"]) > 1 and len(doc["safe_sets"]) == 2  # left / right of the band
    # (0.69, 0.2) cannot stop before 0.70 m: inevitable; (0.6, 0.0) at rest in front: safe
    def in_union(key, x):
        return any(np.all(np.asarray(s["A"]) @ x <= np.asarray(s["b"]) + 1e-9) for s in doc[key])

    assert in_union("sets", [0.69, 0.2]) and not in_union("safe_sets", [0.69, 0.2])
    assert in_union("safe_sets", [0.6, 0.0]) and not in_union("sets", [0.6, 0.0])
    assert (tmp_path / "inevitable.png").stat().st_size > 1000


def test_inevitable_4d_writes_json_only(tmp_path):
    path = DIAGRAMS_DIR / "safety" / "example_6_1.yaml"
    argv = ["safety", "inevitable", str(path), "--method", "thesis", "--out", str(tmp_path)]
    assert main(argv) == 0
    doc = json.loads((tmp_path / "inevitable.json").read_text())
    assert doc["iterations"] == 8 and np.asarray(doc["hull"]["A"]).shape[1] == 4
    assert not (tmp_path / "inevitable.png").exists()


@pytest.mark.parametrize(
    ("extra", "rc"), [([], 0), (["--no-inevitable"], 1), (["--method", "thesis"], 1)]
)
def test_mpc_writes_npz_and_flags_unsafe_runs(tmp_path, extra, rc, capsys):
    # the case: x0 = (0.6, 0.2), goal beyond the band, horizon 3
    argv = ["safety", "mpc", str(LINK1), "--x0", "[0.6, 0.2]", "--goal", "[0.86, 0.0]"]
    argv += ["--horizon", "3", "--steps", "30", "--out", str(tmp_path)]
    assert main(argv + extra) == rc  # obstacle only / thesis sets: enters the obstacle, exit 1
    data = np.load(tmp_path / "mpc.npz")
    assert data["x"].shape == (31, 2) and data["u"].shape == (30, 1)
    assert data["feasible"].dtype == bool and data["feasible"].shape == (30,)
    assert data["feasible"].all() == (rc == 0)  # unsafe runs record infeasible steps
    assert ("error: unsafe run" in capsys.readouterr().err) == bool(rc)


def test_mpc_default_weights_reach_goal_and_face_counts(tmp_path, capsys):
    # the former default stalled at 0.686 m for every goal; here the goal at rest is reached
    argv = ["safety", "mpc", str(LINK1), "--x0", "[0.55, 0.0]", "--goal", "[0.695, 0.0]"]
    argv += ["--horizon", "3", "--steps", "60", "--out", str(tmp_path)]
    assert main(argv) == 0
    x = np.load(tmp_path / "mpc.npz")["x"]
    assert np.max(np.abs(x[-1] - [0.695, 0.0])) < 1e-3
    # a goal on the obstacle's face x1 = 0.70 is part of the closed obstacle: never reached
    argv[6] = "[0.70, 0.0]"
    assert main(argv) == 0
    x = np.load(tmp_path / "mpc.npz")["x"]
    assert np.all(x[:, 0] < 0.70) and abs(x[-1, 0] - 0.70) < 1e-3


def _with(**changes) -> dict:
    d = _base()
    for key, value in changes.items():
        if key.startswith("obstacle_"):
            d["obstacle"][key[len("obstacle_") :]] = value
        else:
            d[key] = value
    return d


@pytest.mark.parametrize(
    ("data", "key"),
    [
        (_with(B=[[0.0, 1.0], [0.0031, 0.0]]), "u_lower"),  # m = 2 but 1-D input bounds
        (_with(x_lower=[0.5]), "x_lower"),
        (_with(A=[[1.0, 0.05, 0.0], [0.0, 1.0, 0.0]]), "A"),
        (_with(obstacle_b=[0.70, -0.74, 0.2, 0.2]), "obstacle"),  # empty
        (_with(obstacle_b=[0.3, -0.2, 0.2, 0.2]), "obstacle"),  # outside X
        (_with(A=[[1.0, 1e154], [0.0, 1.0]]), "A"),  # numerically absurd
        (_with(obstacle_A=[[0.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), "obstacle.A"),
        (_with(u_lower=[0.5]), "u_lower"),  # 0 not in U
        (_with(C=[[1.0, 0.0]]), "C"),  # unknown key
        (_with(obstacle_A="not a matrix"), "obstacle.A"),
    ],
)
def test_bad_input_raises_named_error(data, key):
    with pytest.raises(SafetyConfigError) as exc:
        problem_from_dict(data)
    msg = str(exc.value)
    assert msg.startswith(f"{key}") and "\n" not in msg


def test_band_obstacle_is_intersected_with_x():
    band = problem_from_dict(_with(obstacle_A=[[1.0, 0.0], [-1.0, 0.0]], obstacle_b=[0.74, -0.7]))
    box = problem_from_dict(_base())
    assert band.obstacle.ContainedIn(box.obstacle, 1e-9)
    assert box.obstacle.ContainedIn(band.obstacle, 1e-9)


def test_cli_bad_input_returns_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_with(u_upper=[-1.0])))
    out = tmp_path / "out"
    assert main(["safety", "inevitable", str(bad), "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith("error: u_lower/u_upper")
    argv = [
        "safety",
        "mpc",
        str(LINK1),
        "--x0",
        "[0.55]",
        "--goal",
        "[0.69, 0.0]",
        "--horizon",
        "5",
        "--steps",
        "3",
        "--out",
        str(out),
    ]
    assert main(argv) == 2
    assert "error: --x0" in capsys.readouterr().err
    assert not out.exists()
