"""Re-plot a saved run folder (DIR/log.npz and DIR/scenario.yaml, as written by
``mpfc-drake simulate`` or examples/simulate_circle.py).

    python examples/plot_run.py out/run            # figures into out/run
    python examples/plot_run.py out/run --out figs # figures elsewhere
"""

import argparse
from pathlib import Path

import numpy as np

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.config import scenario_from_dict
from mpfc_drake.config.loader import load_yaml
from mpfc_drake.paths import make_path
from mpfc_drake.plots import plot_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="folder with log.npz and scenario.yaml")
    parser.add_argument("--out", type=Path, default=None, help="figure folder (default DIR)")
    args = parser.parse_args()

    scenario = scenario_from_dict(load_yaml((args.run_dir / "scenario.yaml").read_text(),
                                            "scenario.yaml"))
    with np.load(args.run_dir / "log.npz") as data:
        log = {key: data[key] for key in data.files}
    a = scenario.admittance
    direction = ForceDirection(make_path(scenario.path), a.direction, a.axis)
    for path in plot_run(log, scenario, direction, args.out or args.run_dir):
        print(path)


if __name__ == "__main__":
    main()
