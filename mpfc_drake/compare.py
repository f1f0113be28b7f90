"""The thesis's controllers side by side on the same tasks: ``mpfc-drake compare``.

Tasks (each a shipped scenario, with its force, wall and bounds):

- ``circle_10N``: circle_force, 10 N normal on the thesis circle, 5e3 N/m, Table C.4 bounds;
- ``sine_5N``: sine_force, 5 N along y1 on the thesis sine, Table C.2 bounds;
- ``stiffness_step``: circle_force whose wall steps from 5e3 to 1.5e4 N/m at half the run
  (the controllers keep assuming 5e3 N/m);
- ``circle_tight``: circle_force_tight, Table C.2's +-6 / +-3 N m, where 10 N is infeasible.

Controllers: ``nmpc`` (the scenario's RTI NMPC, problem 4.41), ``impedance`` (the baseline with
its integral force term, impedance_force_gain 0.002 m/(N s)), ``impedance_3.16`` (exactly
(3.16), gain 0), ``feedback_linearization`` (Sec. 4.1), ``predictive_impedance`` ((3.31),
the force error in the NMPC's cost, w_f = 1e4 and 1e5). The reference-based controllers run at
theta' = the NMPC's theta' bound. Per run: the mean path error after 0.1 s against the
controller's own reference point p~(theta, gamma), the force error over the last quarter, the
overshoot above F_d, the 5 % settling time of the force (from the start, or from the step),
the largest |u| / u_bound, the median update time. DIR/compare.csv, DIR/compare_force.png,
DIR/compare_path_error.png, DIR/impedance_tradeoff.png (Fig. 3.4 and the measured (3.27)).
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mpfc_drake.config import ConfigError, Scenario, load_planar_scenario

SETTLING_TOL = 0.05  # the force settles once it stays within 5 % of F_d
STEP_STIFFNESS_N_PER_M = 1.5e4  # the stiffness_step task's wall after the step

#: task -> (scenario, stiffness step?)
TASKS = {
    "circle_10N": ("circle_force", False),
    "sine_5N": ("sine_force", False),
    "stiffness_step": ("circle_force", True),
    "circle_tight": ("circle_force_tight", False),
}

#: controller -> overrides on top of the task's scenario ({speed}: the NMPC's theta' bound)
CONTROLLERS = {
    "nmpc": [],
    "impedance": ["controller.kind=impedance", "controller.impedance_force_gain=0.002",
                  "controller.path_speed={speed}"],
    "impedance_3.16": ["controller.kind=impedance", "controller.impedance_force_gain=0.0",
                       "controller.path_speed={speed}"],
    "feedback_linearization": ["controller.kind=feedback_linearization",
                               "controller.path_speed={speed}"],
    "predictive_impedance": ["controller.kind=predictive_impedance",
                             "controller.force_weight=1e4"],
    "predictive_impedance_1e5": ["controller.kind=predictive_impedance",
                                 "controller.force_weight=1e5"],
}

COLUMNS = ("controller", "task", "path_error_m", "force_error_pct", "overshoot_pct",
           "settling_s", "max_u_over_bound", "max_q_over_bound", "max_v_over_bound",
           "torque_saturations", "fallbacks", "update_median_s", "duration_s")


@dataclass
class CompareRun:
    controller: str
    task: str
    scenario: Scenario
    step_time_s: float | None


def task_scenario(controller: str, task: str, duration_s: float) -> CompareRun:
    """The scenario of one (controller, task) cell."""
    name, step = TASKS[task]
    base = load_planar_scenario(name)
    speed = base.controller.theta_dot_bounds[1]
    overrides = [o.format(speed=speed) for o in CONTROLLERS[controller]]
    scenario = load_planar_scenario(name, [*overrides, f"simulation.duration={duration_s!r}"])
    return CompareRun(controller, task, scenario, duration_s / 2 if step else None)


def run_one(run: CompareRun) -> tuple[dict, dict]:
    """Simulate one cell: (its compare.csv row, the log's t / force / path error)."""
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.metrics import exerted_force, path_error, summarize
    from mpfc_drake.runner import collect_log, make_simulator

    scenario = run.scenario
    c = scenario.controller
    parts = make_diagram(scenario)
    simulator = make_simulator(parts, scenario)
    steps = int(round(scenario.duration_s / c.period))
    if run.step_time_s is not None:
        simulator.AdvanceTo(int(round(run.step_time_s / c.period)) * c.period)
        # The wall's stiffness steps (the controller keeps its own copy of the settings).
        parts.station.environment.set_stiffness(STEP_STIFFNESS_N_PER_M)
    simulator.AdvanceTo((steps + 1) * c.period)
    log = collect_log(parts, simulator.get_context())
    summary = summarize(log, scenario, parts.direction)
    t = log["t"]
    force = exerted_force(log, parts.direction)
    F_d = scenario.admittance.desired_force
    t0 = run.step_time_s or 0.0
    outside = (t >= t0) & (np.abs(force - F_d) > SETTLING_TOL * F_d)
    settling = float(t[outside][-1] - t0 + c.period) if outside.any() else 0.0
    if outside.any() and t[outside][-1] >= t[-1] - 0.1:
        settling = math.nan  # still outside the band at the end: not settled
    row = {
        "controller": run.controller, "task": run.task,
        "path_error_m": summary["mean_path_error_after_0.1s_m"],
        "force_error_pct": 100.0 * abs(summary["mean_force_last_quarter_N"] - F_d) / F_d,
        "overshoot_pct": 100.0 * max(0.0, float(np.max(force[t >= t0])) - F_d) / F_d,
        "settling_s": settling,
        "max_u_over_bound": summary["max_abs_u_over_bound"],
        "max_q_over_bound": summary["max_abs_q_over_bound"],
        "max_v_over_bound": summary["max_abs_v_over_bound"],
        "torque_saturations": summary["torque_saturations"],
        "fallbacks": summary["fallbacks"],
        "update_median_s": summary["solve_time_median_s"],
        "duration_s": summary["duration_s"],
    }
    return row, {"t": t, "force": force, "path_error": path_error(log, parts.direction),
                 "F_d": F_d}


def plot_compare(traces: dict, out: Path) -> list[Path]:
    """Force and path error over time, one panel a task, one line a controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    tasks = list(dict.fromkeys(task for _, task in traces))
    for key, ylabel, name in (("force", "force along d [N]", "compare_force.png"),
                              ("path_error", "path error [m]", "compare_path_error.png")):
        fig, axes = plt.subplots(len(tasks), 1, figsize=(7.0, 2.2 * len(tasks)), squeeze=False,
                                 sharex=True)
        for ax, task in zip(axes[:, 0], tasks, strict=True):
            for (controller, tk), tr in traces.items():
                if tk == task:
                    ax.plot(tr["t"], tr[key], lw=0.9, label=controller)
            if key == "force":
                F_d = next(tr["F_d"] for (_, tk), tr in traces.items() if tk == task)
                ax.axhline(F_d, color="k", ls=":", lw=0.8)
            else:
                ax.set_yscale("log")
            ax.set_title(task, fontsize=9)
            ax.set_ylabel(ylabel, fontsize=8)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        written.append(out / name)
    return written


def plot_impedance_tradeoff(out: Path, measured: list[tuple[float, float, float]] = (),
                            k_env_N_per_m: float = 5e3, desired_force_N: float = 10.0) -> Path:
    """Fig. 3.4 (f_d = 60 kN, y_d = 2 m as in the thesis; k_mod 1e4 / 3e4 / 1e5 N/m, which the
    thesis does not give): the loci of the optimal (y, f_e) over k_e in (0, inf) with
    k_d = k_mod^2 / k_e (3.29), each on its ellipse (3.30), and the lines f_e = k_e y for
    k_e = 8e3, 8e4 N/m. Right: the measured steady (depth, force) of impedance_tradeoff per K_d
    (``measured``: (K_d, depth, force)) on the (3.27) curve over K_d in [0, inf)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mpfc_drake.systems.impedance import optimal_locus, static_impedance

    f_d, y_d = 60000.0, 2.0
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.0, 4.0))
    k_env = np.logspace(-2, 10, 800)
    phi = np.linspace(0.0, 2 * np.pi, 400)
    for k_mod in (1e4, 3e4, 1e5):
        y, f = optimal_locus(f_d, y_d, k_mod, k_env)
        line, = ax.plot(y, f, lw=1.6, label=f"optimal locus, k_mod = {k_mod:g} N/m")
        a = math.sqrt(f_d**2 + k_mod**2 * y_d**2) / 2  # (3.30): semi-axes a (f_e), a / k_mod (y)
        ax.plot(y_d / 2 + a / k_mod * np.cos(phi), f_d / 2 + a * np.sin(phi), ls="--", lw=0.7,
                color=line.get_color())
    for k in (8e3, 8e4):
        yy = np.linspace(0, y_d * 1.2, 2)
        ax.plot(yy, k * yy, "k-.", lw=0.8)
        ax.annotate(f"k_e = {k:g} N/m", (f_d / k * 1.05, f_d * 1.05), fontsize=7)
    ax.plot([0, y_d, y_d], [f_d, 0, f_d], "ko", ms=4)
    ax.set_xlim(-0.5, 3.5)
    ax.set_ylim(-1e4, 9e4)
    ax.set_xlabel("y [m]")
    ax.set_ylabel("f_e [N]")
    ax.set_title("Fig. 3.4: optimal static impedance (3.29) on the ellipses (3.30)", fontsize=9)
    ax.legend(fontsize=6, loc="upper right")
    k_d = np.logspace(0, 6, 300)
    depth, force = static_impedance(desired_force_N, k_env_N_per_m, k_d)
    bx.plot(depth * 1e3, force, "k-", lw=1.0, label="(3.27), K_d from 1 to 1e6 N/m")
    for kd, dm, fm in measured:
        bx.plot(dm * 1e3, fm, "o", ms=6, label=f"measured, K_d = {kd:g} N/m")
    bx.axhline(desired_force_N, color="k", ls=":", lw=0.8)
    bx.set_xlabel("depth y [mm]")
    bx.set_ylabel("steady force f_e [N]")
    bx.set_title(f"impedance_tradeoff: (3.16) on a {k_env_N_per_m:g} N/m wall", fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    path = out / "impedance_tradeoff.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def measure_tradeoff(k_d_values=(500.0, 2000.0, 8000.0), duration_s: float = 0.8):
    """Steady (K_d, depth [m], force [N]) of impedance_tradeoff, over its last 0.3 s."""
    from mpfc_drake.metrics import exerted_force
    from mpfc_drake.simulate import simulate

    points = []
    for k_d in k_d_values:
        s = load_planar_scenario("impedance_tradeoff", [f"controller.impedance_stiffness={k_d!r}",
                                                 f"simulation.duration={duration_s!r}"])
        result = simulate(s)
        log, d = result.log, result.parts.direction
        last = log["t"] >= log["t"][-1] - 0.3
        depth = np.sum(d(log["theta"]) * (log["y"] - d.path.position(log["theta"])), axis=1)
        points.append((k_d, float(np.mean(depth[last])),
                       float(np.mean(exerted_force(log, d)[last]))))
    return points


def run_compare(out: Path, duration_s: float = 3.0, controllers=None, tasks=None,
                tradeoff: bool = True, file=None) -> list[dict]:
    """Every controller on every task; DIR/compare.csv gains a row as each run finishes;
    with ``tradeoff`` also DIR/impedance_tradeoff.png (three more short runs)."""
    file = sys.stderr if file is None else file  # the stream at call time (pytest swaps it)
    controllers = list(controllers or CONTROLLERS)
    tasks = list(tasks or TASKS)
    out.mkdir(parents=True, exist_ok=True)
    rows, traces = [], {}
    with (out / "compare.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, COLUMNS)
        writer.writeheader()
        for task in tasks:
            for controller in controllers:
                print(f"compare: {controller} on {task} ...", file=file)
                row, trace = run_one(task_scenario(controller, task, duration_s))
                writer.writerow(row)
                fh.flush()
                rows.append(row)
                traces[(controller, task)] = trace
    plot_compare(traces, out)
    if tradeoff:
        plot_impedance_tradeoff(out, measure_tradeoff())
    return rows


def format_table(rows: list[dict]) -> str:
    """compare.csv as a Markdown table (as in benchmarks/RESULTS.md)."""
    head = ("controller", "task", "path err [m]", "F err [%]", "overshoot [%]", "settling [s]",
            "max u/u_b", "saturated", "update [s]")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["controller"], r["task"], f"{r['path_error_m']:.2e}",
                 f"{r['force_error_pct']:.2f}", f"{r['overshoot_pct']:.1f}",
                 "not settled" if math.isnan(r["settling_s"]) else f"{r['settling_s']:.3f}",
                 f"{r['max_u_over_bound']:.2f}", str(r["torque_saturations"]),
                 f"{r['update_median_s']:.1e}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _cmd_compare(args) -> int:
    if not (math.isfinite(args.duration) and 1.0 <= args.duration <= 60.0):
        raise ConfigError(f"--duration: must be in [1, 60] s, got {args.duration}")
    for key, chosen, allowed in (("--controllers", args.controllers, CONTROLLERS),
                                 ("--tasks", args.tasks, TASKS)):
        bad = [x for x in chosen or [] if x not in allowed]
        if bad:
            raise ConfigError(f"{key}: {bad[0]!r} is not one of {', '.join(allowed)}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} exists and is not a folder")
    rows = run_compare(out, args.duration, args.controllers, args.tasks)
    print(format_table(rows))
    print(f"wrote {out / 'compare.csv'} and its figures", file=sys.stderr)
    return 0


def add_compare_parser(sub) -> None:
    p = sub.add_parser("compare", help="every controller on the same tasks (compare.csv)")
    p.add_argument("--duration", type=float, default=3.0, help="simulated time per run [s]")
    p.add_argument("--controllers", nargs="+", help=f"subset of {', '.join(CONTROLLERS)}")
    p.add_argument("--tasks", nargs="+", help=f"subset of {', '.join(TASKS)}")
    p.add_argument("--out", required=True, help="output folder (compare.csv, figures)")
    p.set_defaults(func=_cmd_compare)
