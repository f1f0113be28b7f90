"""`mpfc-drake report RUN_DIR`: one self-contained page with the summary, every figure, the
scenario and the link to the recording."""

import base64
import json
import os
import re
from pathlib import Path

import pytest

from mpfc_drake.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "circle"
    assert main(["simulate", "circle_force", "--duration", "0.06", "--out", str(out)]) == 0
    return out


def test_report_embeds_summary_figures_and_scenario(run_dir, tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    for name in ("summary.json", "scenario.yaml", "log.npz"):
        (folder / name).write_bytes((run_dir / name).read_bytes())
    figures = {"force.png": b"\x89PNG force", "path.png": b"\x89PNG path",
               "extra.png": b"\x89PNG extra"}
    for name, data in figures.items():
        (folder / name).write_bytes(data)
    assert main(["report", str(folder)]) == 0
    page = (folder / "report.html").read_text()
    summary = json.loads((folder / "summary.json").read_text())
    for key in ("mean_force_last_quarter_N", "solve_time_median_s", "steps"):
        assert f"<th>{key}</th>" in page
    assert f"<td>{summary['steps']}</td>" in page
    # every PNG of the folder embedded byte for byte, plot_run's order first, no file links
    embedded = [base64.b64decode(e)
                for e in re.findall(r'src="data:image/png;base64,([^"]+)"', page)]
    assert embedded == [figures["path.png"], figures["force.png"], figures["extra.png"]]
    assert not re.search(r'src="(?!data:)', page)
    assert "desired_force: 10.0" in page  # the scenario, as written
    assert "No Meshcat recording" in page


def test_report_links_the_recording_and_draws_missing_figures(run_dir, tmp_path):
    (run_dir / "meshcat.html").write_text("<html></html>")
    out = tmp_path / "pages" / "run.html"
    assert main(["report", str(run_dir), "--out", str(out)]) == 0
    page = out.read_text()
    href = Path(os.path.relpath(run_dir / "meshcat.html", out.parent)).as_posix()
    assert href.startswith("../") and f'<a href="{href}">Meshcat recording</a>' in page
    assert len(re.findall(r"data:image/png;base64,", page)) == 7  # drawn from log.npz
    assert "force.png" in page and "timing_law.png" in page
    assert not list(run_dir.glob("*.png"))  # not written into the run folder


def test_report_refuses_a_folder_without_a_run(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "RUN_DIR" in err and "summary.json" in err
    assert not (tmp_path / "empty" / "report.html").exists()


def _copy_run(run_dir, folder):
    folder.mkdir()
    for name in ("summary.json", "scenario.yaml", "log.npz"):
        (folder / name).write_bytes((run_dir / name).read_bytes())
    return folder


def _log_without_q(path):
    import numpy as np

    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "q"}
    with open(path, "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize("name, damage, needle", [
    ("log.npz", lambda p: p.write_bytes(p.read_bytes()[:3000]), "not a readable log.npz"),
    ("log.npz", lambda p: p.write_bytes(os.urandom(5000)),
     "not a readable log.npz (not a NumPy .npz archive)"),
    ("log.npz", _log_without_q, "cannot draw the figures from it (it has no field 'q')"),
    ("summary.json", lambda p: p.write_text('{"steps": '), "not valid JSON"),
    ("summary.json", lambda p: p.write_text("[1, 2]"), "must be a JSON object"),
    ("summary.json", lambda p: p.write_bytes(b'{"a": "\xff"}'), "not UTF-8 text"),
    ("scenario.yaml", lambda p: p.write_text("path: [\n"), "not valid YAML"),
    ("scenario.yaml", lambda p: p.write_text("path: {kind: bogus}\n"),
     "not a valid scenario (path.kind: must be one of"),
    ("scenario.yaml", lambda p: p.write_text("- 1\n"), "must be a mapping"),
])
def test_report_of_a_broken_file_is_one_line_naming_it(run_dir, tmp_path, capsys, name,
                                                       damage, needle):
    folder = _copy_run(run_dir, tmp_path / "run")
    damage(folder / name)
    assert main(["report", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {folder / name}: "), err
    assert needle in err[0]
    assert not (folder / "report.html").exists()


def test_report_out_an_existing_folder_is_refused(run_dir, tmp_path, capsys):
    page_dir = tmp_path / "pages"
    page_dir.mkdir()
    assert main(["report", str(run_dir), "--out", str(page_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --out: {page_dir} is a folder; give the page's file name (e.g. "
                   f"{page_dir / 'report.html'})"]
    assert list(page_dir.iterdir()) == []
