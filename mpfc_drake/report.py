"""One self-contained HTML page of a run folder (``mpfc-drake report RUN_DIR``).

The page holds the summary table (summary.json), every figure of the folder embedded as a
data URI (the figures of ``simulate --plot``; drawn from log.npz if the folder has none), the
resolved scenario (scenario.yaml) and a link to the Meshcat recording (meshcat.html) when
there is one. Nothing else is needed to read it.
"""

from __future__ import annotations

import base64
import html
import json
import os
import tempfile
from pathlib import Path as FsPath

from mpfc_drake.config import ConfigError
from mpfc_drake.out_dir import write_atomically

#: What each figure of plot_run shows, and the thesis figures it stands for.
CAPTIONS = {
    "path.png": "Cartesian path: path, updated path, tool, arm, environment surface "
                "(Figs. 5.2a, 5.3a, 5.4a, 5.5a; 5.18, 5.19, 5.23 left)",
    "force.png": "Force: measured (left) and applied (right) (Figs. 5.4b, 5.5b, 5.11, 5.12; "
                 "5.18, 5.19, 5.23 right)",
    "stiffness.png": "Environment stiffness k_e(t) beside the contact force (Fig. 5.9)",
    "torques.png": "Joint torques u with their bounds (Figs. 5.2c-d, 5.4c-d; 5.21 right)",
    "timing_law.png": "Timing law: theta, theta' and the applied input v (Figs. 5.2e-f, "
                      "5.4i-k; 5.20, 5.21 left)",
    "joints.png": "Joint positions and velocities, true and estimated (Figs. 5.2g-j, "
                  "5.4e-h; 5.22)",
    "computation_time.png": "Computation time per step against the period (Figs. 5.2b, 5.4l)",
    "path_error.png": "Path-following error |y - p~(theta, gamma)| (Table 5.1)",
}
REQUIRED = ("summary.json", "scenario.yaml", "log.npz")


_LOG_ERRORS = (KeyError, IndexError, ValueError, TypeError)
"""What drawing a log of missing fields or wrong shapes raises."""


def _what(e: BaseException) -> str:
    if isinstance(e, KeyError):
        return f"it has no field {e.args[0]!r}" if e.args else "a field is missing"
    text = " ".join(str(e).split())[:200]
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _read_text(path: FsPath) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read it ({e.strerror})") from None


def _mapping(path: FsPath, data, what: str) -> dict:
    """``data``, read from ``path``, if it is a mapping; else ConfigError: it must be ``what``."""
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be {what}, got a {type(data).__name__}")
    return data


def _read_summary(path: FsPath) -> dict:
    """summary.json's object; ConfigError naming the file if it is not one."""
    try:
        summary = json.loads(_read_text(path))
    except json.JSONDecodeError as e:
        raise ConfigError(f"{path}: not valid JSON ({e.msg}, line {e.lineno})") from None
    return _mapping(path, summary, "a JSON object of metrics")


def _read_scenario(path: FsPath) -> dict:
    """scenario.yaml's mapping; ConfigError naming the file if it is not one."""
    from mpfc_drake.config import load_yaml

    try:
        data = load_yaml(_read_text(path), str(path))
    except ConfigError as e:
        raise ConfigError(str(e)) from None
    return _mapping(path, data, "a mapping of scenario keys")


def _read_log(path: FsPath) -> dict:
    """log.npz's arrays; ConfigError naming the file if it is not a readable NumPy archive
    (truncated, random bytes, pickled objects)."""
    import zipfile
    import zlib

    import numpy as np

    try:
        npz = np.load(path, allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):  # a .npy: one array, not an archive
            raise ConfigError(f"{path}: not a log.npz archive (a single array)")
        with npz:
            return {key: npz[key] for key in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
        if isinstance(e, ConfigError):
            raise
        why = "not a NumPy .npz archive" if "pickle" in str(e) else _what(e)  # random bytes
        raise ConfigError(f"{path}: not a readable log.npz ({why})") from None


def _figures(run_dir: FsPath) -> list[tuple[str, bytes]]:
    """(file name, PNG bytes) of the run's figures, plot_run's order first; drawn into a
    temporary folder (not the run folder) when the folder has none."""
    pngs = sorted(run_dir.glob("*.png"))
    if not pngs:
        from mpfc_drake.config import scenario_from_data
        from mpfc_drake.stack import stack_of

        data = _read_scenario(run_dir / "scenario.yaml")
        log = _read_log(run_dir / "log.npz")
        try:
            scenario = scenario_from_data(data)  # either arm's (its ``arm`` key)
        except ConfigError as e:
            raise ConfigError(f"{run_dir / 'scenario.yaml'}: not a valid scenario ({e})") \
                from None
        try:
            with tempfile.TemporaryDirectory() as tmp:
                return [(p.name, p.read_bytes())
                        for p in stack_of(scenario).write_figures(log, scenario, tmp)]
        except ConfigError:  # the task of the scenario (its start), not the log
            raise
        except _LOG_ERRORS as e:
            raise ConfigError(f"{run_dir / 'log.npz'}: cannot draw the figures from it "
                              f"({_what(e)})") from None
    order = list(CAPTIONS)
    pngs.sort(key=lambda p: (order.index(p.name) if p.name in order else len(order), p.name))
    return [(p.name, p.read_bytes()) for p in pngs]


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return html.escape(json.dumps(value) if isinstance(value, (list, dict)) else str(value))


def render_report(run_dir: str | os.PathLike, page_dir: str | os.PathLike | None = None) -> str:
    """The HTML page of ``run_dir`` (see the module docstring); ``page_dir``: the folder the
    page will be in (default run_dir), for the relative link to the recording."""
    run = FsPath(run_dir)
    if not run.is_dir():
        raise ConfigError(f"RUN_DIR: {run} is not a folder (give a folder written by "
                          "`mpfc-drake simulate --out DIR`)")
    missing = [name for name in REQUIRED if not (run / name).is_file()]
    if missing:
        raise ConfigError(f"RUN_DIR: {run} has no {', '.join(missing)} (a folder written by "
                          "`mpfc-drake simulate --out DIR` has them)")
    summary = _read_summary(run / "summary.json")
    scenario_text = _read_text(run / "scenario.yaml")
    _read_scenario(run / "scenario.yaml")
    title = html.escape(f"mpfc-drake run: {summary.get('scenario', run.name)}")
    rows = "\n".join(f"<tr><th>{html.escape(str(k))}</th><td>{_cell(v)}</td></tr>"
                     for k, v in summary.items())
    figures = []
    for name, data in _figures(run):
        uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
        caption = html.escape(CAPTIONS.get(name, name))
        figures.append(f'<figure id="{html.escape(name)}"><img src="{uri}" alt="{caption}">'
                       f"<figcaption><code>{html.escape(name)}</code>: {caption}"
                       "</figcaption></figure>")
    if (run / "meshcat.html").is_file():
        href = FsPath(os.path.relpath(run / "meshcat.html", page_dir or run)).as_posix()
        meshcat = (f'<p><a href="{html.escape(href)}">Meshcat recording</a> (the arm, the '
                   "path, the updated path, the environment, the contact force and the "
                   "NMPC's prediction, animated).</p>")
    else:
        meshcat = ("<p>No Meshcat recording in this folder (run "
                   "<code>mpfc-drake simulate ... --meshcat --out DIR</code>).</p>")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 2em auto; max-width: 1400px; }}
table {{ border-collapse: collapse; }} th, td {{ border: 1px solid #ccc; padding: 2px 8px; }}
th {{ text-align: left; font-weight: normal; color: #444; }} td {{ font-family: monospace; }}
img {{ max-width: 100%; }} figure {{ margin: 1.5em 0; }}
pre {{ background: #f6f6f6; padding: 1em; overflow-x: auto; }}
</style></head><body>
<h1>{title}</h1>
<p>Run folder: <code>{html.escape(str(run.resolve()))}</code></p>
<h2>Meshcat</h2>
{meshcat}
<h2>Summary</h2>
<table>
{rows}
</table>
<h2>Figures</h2>
{"".join(figures)}
<h2>Scenario</h2>
<pre>{html.escape(scenario_text)}</pre>
</body></html>
"""


def write_report(run_dir: str | os.PathLike, out: str | os.PathLike | None = None) -> FsPath:
    """Write the page to ``out`` (default RUN_DIR/report.html), atomically."""
    target = FsPath(out) if out is not None else FsPath(run_dir) / "report.html"
    key = "--out" if out is not None else "RUN_DIR"
    if target.is_dir():
        raise ConfigError(f"{key}: {target} is a folder; give the page's file name (e.g. "
                          f"{target / 'report.html'})")
    page = render_report(run_dir, target.parent)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return write_atomically(target, lambda f: f.write(page), "w", encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"{key}: cannot write in {target.parent} ({e.strerror})") from None
