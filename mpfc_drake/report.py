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


def _figures(run_dir: FsPath) -> list[tuple[str, bytes]]:
    """(file name, PNG bytes) of the run's figures, plot_run's order first; drawn into a
    temporary folder (not the run folder) when the folder has none."""
    pngs = sorted(run_dir.glob("*.png"))
    if not pngs:
        import numpy as np

        from mpfc_drake.config import scenario_from_dict
        from mpfc_drake.config.loader import load_yaml
        from mpfc_drake.config.lwr7 import is_lwr7_data
        from mpfc_drake.plots import plot_run
        from mpfc_drake.task import make_task

        data = load_yaml((run_dir / "scenario.yaml").read_text(), "scenario.yaml")
        with np.load(run_dir / "log.npz") as npz:
            log = {key: npz[key] for key in npz.files}
        if is_lwr7_data(data):  # a seven-joint run (issue 17)
            return _lwr7_figures(data, log)
        scenario = scenario_from_dict(data)
        direction = make_task(scenario).direction
        with tempfile.TemporaryDirectory() as tmp:
            return [(p.name, p.read_bytes()) for p in plot_run(log, scenario, direction, tmp)]
    order = list(CAPTIONS)
    pngs.sort(key=lambda p: (order.index(p.name) if p.name in order else len(order), p.name))
    return [(p.name, p.read_bytes()) for p in pngs]


def _lwr7_figures(data: dict, log: dict) -> list[tuple[str, bytes]]:
    """A seven-joint run's figures (lwr7/cli.py write_figures), drawn in a temporary folder."""
    from mpfc_drake.config.loader import lwr7_scenario_from_dict
    from mpfc_drake.lwr7.cli import write_figures
    from mpfc_drake.lwr7.task import make_task

    scenario = lwr7_scenario_from_dict(data)
    with tempfile.TemporaryDirectory() as tmp:
        write_figures(log, scenario, make_task(scenario), FsPath(tmp))
        return [(p.name, p.read_bytes()) for p in sorted(FsPath(tmp).glob("*.png"))]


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
    summary = json.loads((run / "summary.json").read_text())
    scenario_text = (run / "scenario.yaml").read_text()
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
    page = render_report(run_dir, target.parent)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".report-", suffix=".html", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(page)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as open() would create it, not mkstemp's 0600
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target
