"""``safety campaign``: random truly safe starts, goals outside the set, horizons 1..10."""

import csv

import numpy as np
import pytest

from mpfc_drake import DIAGRAMS_DIR
from mpfc_drake.cli import main
from mpfc_drake.safety.campaign import rest_plan

YAML = DIAGRAMS_DIR / "safety"


def test_rest_plan_oracle_agrees_with_braking(link_sets):
    prob = link_sets[1][0]
    # (0.6, 0.2) brakes to rest at ~0.685 m; (0.69, 0.2) cannot stop before 0.70 m
    assert rest_plan(prob, np.array([0.6, 0.2])) and not rest_plan(prob, np.array([0.69, 0.2]))
    # (0.52, -0.2) cannot stop before the bound 0.5 m (leaving X is a failure too)
    assert not rest_plan(prob, np.array([0.52, -0.2]))


def test_campaign_writes_one_row_per_run_and_a_summary(tmp_path, capsys):
    argv = ["safety", "campaign", str(YAML / "example_6_1_link1.yaml"), "--runs", "2"]
    assert main(argv + ["--steps", "20", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "campaign.csv").open()))
    assert len(rows) == 2 and all(1 <= int(r["horizon"]) <= 10 for r in rows)
    assert all(r["infeasible_steps"] == r["obstacle_samples"] == "0" for r in rows)
    assert "2 runs: 0 infeasible steps" in capsys.readouterr().out
    assert all(r["reachable"] in ("0", "1") for r in rows)
    assert not (tmp_path / "campaign.partial.csv").exists()  # the progress file is gone


def test_campaign_only_runs_the_named_runs_with_the_campaigns_draws(tmp_path, capsys):
    base = ["safety", "campaign", str(YAML / "example_6_1_link1.yaml"), "--runs", "3"]
    base += ["--steps", "5", "--out"]
    assert main(base + [str(tmp_path / "skip"), "--skip", "2"]) == 0
    assert main(base + [str(tmp_path / "only"), "--only", "2"]) == 0
    skip, only = ((tmp_path / d / "campaign.csv").read_text() for d in ("skip", "only"))
    assert only == skip and [r["run"] for r in csv.DictReader(only.splitlines())] == ["2"]
    assert main(base + [str(tmp_path / "comma"), "--only", "0,2"]) == 0
    assert main(base + [str(tmp_path / "spaces"), "--only", "0", "2"]) == 0
    comma, spaces = ((tmp_path / d / "campaign.csv").read_text() for d in ("comma", "spaces"))
    assert comma == spaces and [r["run"] for r in csv.DictReader(comma.splitlines())] == [
        "0", "2"]
    capsys.readouterr()
    assert main(base + [str(tmp_path / "bad"), "--only", "3"]) == 2
    assert "--only: must be run indexes K[,K...] or K [K ...] in [0, 2]" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_campaign_refuses_skip_with_only(tmp_path, capsys):
    """--skip and --only together: one line, exit 2, nothing written (they used to intersect
    silently)."""
    argv = ["safety", "campaign", str(YAML / "example_6_1_link1.yaml"), "--runs", "3",
            "--skip", "1", "--only", "2", "--out", str(tmp_path / "c")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: --skip: cannot be combined with --only (--only names the runs to "
                   "run; --skip K is --only K..N-1)"]
    assert not (tmp_path / "c").exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "runs"),
    [("example_6_1_link1.yaml", 200), ("example_6_1_link2.yaml", 200), ("example_6_1.yaml", 20)],
)
def test_campaign_never_infeasible_collides_or_leaves_x(tmp_path, name, runs):
    # the 4-state robot's MILP takes ~0.2-0.5 s per step: 20 runs (~25 min here), not 200
    argv = ["safety", "campaign", str(YAML / name), "--runs", str(runs), "--out", str(tmp_path)]
    assert main(argv) == 0
    rows = list(csv.DictReader((tmp_path / "campaign.csv").open()))
    assert len(rows) == runs
    for key in ("infeasible_steps", "obstacle_samples", "outside_samples"):
        assert sum(int(r[key]) for r in rows) == 0
    # every goal the oracle can reach within the run's 100 steps is reached (< 1e-3)
    assert all(r["reached"] == "1" for r in rows if r["reachable"] == "1")


@pytest.mark.slow
def test_campaign_without_inevitable_set_reports_failures(tmp_path, capsys):
    argv = ["safety", "campaign", str(YAML / "example_6_1_link1.yaml"), "--runs", "200"]
    assert main(argv + ["--no-inevitable", "--out", str(tmp_path)]) == 1
    assert "error: unsafe campaign" in capsys.readouterr().err
