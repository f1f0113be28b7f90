"""``--only`` of both campaigns (mpfc_drake.campaign.parse_run_indexes): K,K and K K alike."""

import pytest

from mpfc_drake.campaign import parse_run_indexes
from mpfc_drake.config import ConfigError


@pytest.mark.parametrize("values", [["112,149"], ["112", "149"], ["149,112", "112"],
                                    ["112, 149"]])
def test_both_forms_give_the_same_runs(values):
    assert parse_run_indexes(values, 200) == [112, 149]


@pytest.mark.parametrize("values", [["200"], ["-1"], ["a,b"], [""], [","], ["1.5"]])
def test_anything_else_is_refused_naming_the_option(values):
    with pytest.raises(ConfigError, match=r"^--only: must be run indexes .* in \[0, 199\]"):
        parse_run_indexes(values, 200)


def test_not_given_is_none():
    assert parse_run_indexes(None, 200) is None


@pytest.mark.parametrize("argv", [["--only", "112,149"], ["--only", "112", "149"]])
def test_robot_campaign_takes_both_forms(monkeypatch, tmp_path, argv):
    import mpfc_drake.campaign as campaign
    from mpfc_drake.cli import main

    seen = []
    monkeypatch.setattr(campaign, "run_campaign",
                        lambda runs, out, seed, duration, workers, only: seen.append(only) or [])
    assert main(["campaign", "--runs", "200", *argv, "--out", str(tmp_path / "c")]) == 0
    assert seen == [[112, 149]]
