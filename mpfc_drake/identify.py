"""Offline identification of the environment stiffness, as in Sec. 5.2.2 (Figs. 5.15-5.17).

The thesis pressed the ball at depths of 2, 4, 6, 8, 10 and 15 mm, measured the force with
the force/torque sensor and estimated the stiffness by linear regression of force against
depth. Here the simulated arm (Drake's MultibodyPlant, the FRI's gravity compensation, the
scenario's environment and force sensor) does the same quasi-statically at the middle of the
path, with a Cartesian PID on the tool position along the press direction e = side n(theta)
(into the material):

1. touch: a slow approach from outside; the surface position is the zero-force intercept of
   the line fitted to the first contact samples (the sensor's delay compensated);
2. presses: for each depth, ramp to surface + depth, hold, retract; over the second half of
   the hold, the force is regressed on the depth through the origin, f = k delta, which is
   the stiffness in the sense of environment.stiffness_table (f = k(delta) delta, (3.9)).

A line f = k delta + c through all presses is reported as the average stiffness (Fig. 5.17).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import (
    BasicVector,
    Context,
    ContinuousState,
    DiagramBuilder,
    LeafSystem,
)
from pydrake.systems.primitives import LogVectorOutput

from mpfc_drake.config import ConfigError, Scenario
from mpfc_drake.paths import make_path
from mpfc_drake.robot import RobotModel, add_robot
from mpfc_drake.systems.environment import ContactLaw, PathSurfaceEnvironment
from mpfc_drake.systems.force_sensor import ForceSensor
from mpfc_drake.systems.fri import FriGravityCompensation
from mpfc_drake.task import make_task

#: Sec. 5.2.2: the thesis's depths [m].
THESIS_DEPTHS_M = (0.002, 0.004, 0.006, 0.008, 0.010, 0.015)
TOUCH_FORCE_N = 1.0  # contact samples up to this force fit the surface position
RETRACT_M = 0.001  # between presses the tool waits this far outside the surface [m]


@dataclass(frozen=True)
class PressTiming:
    """The approach (touch) from touch_start_m to touch_end_m [m] along e from the path at
    touch_speed [m/s], then the durations [s] of each press: ramp in, hold (its second half
    is averaged), ramp out, pause. The default approach starts 6 mm outside the path
    (ball_zero_force's surface lies up to 3 mm outside)."""

    touch_start_m: float = -0.006
    touch_end_m: float = 0.004
    touch_speed_m_per_s: float = 0.003

    ramp_s: float = 0.6
    hold_s: float = 0.8
    retract_s: float = 0.4
    pause_s: float = 0.2

    @property
    def total_s(self) -> float:
        return self.ramp_s + self.hold_s + self.retract_s + self.pause_s


class PressController(LeafSystem):
    """Cartesian PID on the tool position: u = J^T (Kp e + Ki int e - Kd y'), e = y_ref - y.

    .. pydrake_system::

        name: PressController
        input_ports:
        - state
        output_ports:
        - u

    The reference y_ref(t) = p(theta) + e_press x_ref(t), x_ref piecewise linear through the
    knots (t_i, x_i). The integral makes the quasi-static tool position exact.
    """

    def __init__(self, robot: RobotModel, origin: np.ndarray, press_dir: np.ndarray,
                 knots: np.ndarray, kp: float = 3e4, ki: float = 1.5e5, kd: float = 600.0):
        super().__init__()
        self._robot, self._origin, self._e = robot, origin, press_dir
        self._knots = np.asarray(knots, dtype=float)
        self._gains = (kp, ki, kd)
        self.DeclareVectorInputPort("state", 4)
        self.DeclareContinuousState(2)
        self.DeclareVectorOutputPort("u", 2, self._calc_u)

    def reference(self, t: float) -> np.ndarray:
        x = np.interp(t, self._knots[:, 0], self._knots[:, 1])
        return self._origin + self._e * x

    def _error(self, context: Context):
        s = self.get_input_port(0).Eval(context)
        q, v = s[:2], s[2:]
        J = self._robot.tool_jacobian(q)
        return self.reference(context.get_time()) - self._robot.tool_position(q), J, J @ v

    def DoCalcTimeDerivatives(self, context: Context, derivatives: ContinuousState) -> None:
        derivatives.get_mutable_vector().SetFromVector(self._error(context)[0])

    def _calc_u(self, context: Context, output: BasicVector) -> None:
        e, J, ydot = self._error(context)
        kp, ki, kd = self._gains
        integral = context.get_continuous_state_vector().CopyToVector()
        output.SetFromVector(J.T @ (kp * e + ki * integral - kd * ydot))


def _simulate_press(scenario: Scenario, theta: float, knots: np.ndarray):
    """Run the arm against the environment along the offsets ``knots`` [(t, x)]; returns
    the sample times, the tool's offsets x along e, the measured force along e."""
    env_cfg = scenario.environment
    task = make_task(scenario)
    path, robot = task.path, task.robot
    origin = path.position(theta)
    e = env_cfg.side * path.normal(theta)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    add_robot(plant, scenario.robot.tool_length)
    plant.Finalize()
    fs, period = scenario.force_sensor, scenario.controller.period
    env = builder.AddSystem(PathSurfaceEnvironment(robot, path, env_cfg))
    fri = builder.AddSystem(FriGravityCompensation(robot))
    sensor = builder.AddSystem(ForceSensor(period, fs.delay_steps, fs.noise_std, fs.seed))
    ctrl = builder.AddSystem(PressController(robot, origin, e, knots))
    state = plant.get_state_output_port()
    builder.Connect(state, env.GetInputPort("state"))
    builder.Connect(state, fri.GetInputPort("state"))
    builder.Connect(state, ctrl.GetInputPort("state"))
    builder.Connect(ctrl.GetOutputPort("u"), fri.GetInputPort("u"))
    builder.Connect(fri.GetOutputPort("tau"), plant.get_actuation_input_port())
    builder.Connect(env.GetOutputPort("generalized_force"),
                    plant.get_applied_generalized_force_input_port())
    builder.Connect(env.GetOutputPort("contact_force"), sensor.GetInputPort("force"))
    log_y = LogVectorOutput(env.GetOutputPort("tool_position"), builder, period)
    log_f = LogVectorOutput(sensor.GetOutputPort("measured_force"), builder, period)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    q0 = robot.inverse_kinematics(origin + e * knots[0, 1], scenario.robot.elbow)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q0)
    ApplySimulatorConfig(scenario.simulation.simulator_config(), sim)
    sim.Initialize()
    steps = int(math.ceil(knots[-1, 0] / period))
    sim.AdvanceTo((steps + 1) * period)
    ly, lf = log_y.FindLog(sim.get_context()), log_f.FindLog(sim.get_context())
    # The sensor latches at t_k after the logger publishes: its sample k is in row k + 1.
    t = ly.sample_times()[:steps]
    x = (ly.data()[:, :steps].T - origin) @ e
    f = -(lf.data()[:, 1:steps + 1].T @ e)  # force the tool exerts along e (4.23)
    d = fs.delay_steps  # pair each force sample with the offset at its instant
    x_at_f = np.concatenate([np.full(d, np.nan), x[:len(x) - d]]) if d else x
    return t, x_at_f, f


def _press_knots(surface: float, depths, timing: PressTiming) -> np.ndarray:
    out = [(0.0, surface - RETRACT_M)]
    t = timing.pause_s
    out.append((t, surface - RETRACT_M))
    for depth in depths:
        out += [(t + timing.ramp_s, surface + depth),
                (t + timing.ramp_s + timing.hold_s, surface + depth),
                (t + timing.ramp_s + timing.hold_s + timing.retract_s, surface - RETRACT_M),
                (t + timing.total_s, surface - RETRACT_M)]
        t += timing.total_s
    return np.array(out)


def check_identifiable(scenario: Scenario, depths) -> None:
    kind = scenario.environment.kind
    if kind not in ("spring", "hunt_crossley", "ball"):
        raise ConfigError(f"environment.kind: identify needs spring | hunt_crossley | ball, "
                          f"got {kind!r}")
    if (not depths or not all(isinstance(d, int | float) and math.isfinite(d) and 0 < d <= 0.05
                              for d in depths)):
        raise ConfigError(f"--depths: must be a list of depths in m, each in (0, 0.05], "
                          f"got {depths!r}")


def identify(scenario: Scenario, depths=THESIS_DEPTHS_M,
             timing: PressTiming = PressTiming()) -> dict:
    """Touch, press at ``depths`` [m], regress; returns the identify.json content."""
    depths = [float(d) for d in depths]
    check_identifiable(scenario, depths)
    path = make_path(scenario.path)
    theta = 0.5 * (path.theta_min + path.theta_max)
    # 1. touch
    tm = timing
    t_touch = (tm.touch_end_m - tm.touch_start_m) / tm.touch_speed_m_per_s
    t, x, f = _simulate_press(scenario, theta, np.array([[0.0, tm.touch_start_m],
                                                         [0.3, tm.touch_start_m],
                                                         [0.3 + t_touch, tm.touch_end_m]]))
    noise = scenario.force_sensor.noise_std
    above = np.flatnonzero(f > TOUCH_FORCE_N)
    if above.size == 0:
        raise RuntimeError(f"identify: no contact within {tm.touch_end_m * 1e3:.0f} mm of "
                           "the path")
    # The contact samples: the run above the noise that ends at the first sample above
    # TOUCH_FORCE_N (an isolated noise sample in free space must not enter the fit).
    n_end, threshold = above[0], max(3.0 * noise, 1e-3)
    n_start = n_end
    while n_start > 0 and f[n_start - 1] > threshold and np.isfinite(x[n_start - 1]):
        n_start -= 1
    sel = np.arange(n_start, n_end)
    if sel.size < 3:
        raise RuntimeError("identify: too few contact samples to find the surface")
    slope, intercept = np.polyfit(x[sel], f[sel], 1)
    surface = float(-intercept / slope)
    # 2. presses
    knots = _press_knots(surface, depths, timing)
    t, x, f = _simulate_press(scenario, theta, knots)
    law = ContactLaw(scenario.environment)
    rows = []
    for i, target in enumerate(depths):
        t_end = knots[3 + 4 * i, 0]  # the end of the hold
        window = (t >= t_end - 0.5 * timing.hold_s) & (t < t_end) & np.isfinite(x)
        delta, force = x[window] - surface, f[window]
        k = float(force @ delta / (delta @ delta))  # least squares f = k delta
        depth = float(np.mean(delta))
        rows.append({"target": target, "depth": depth, "force": float(np.mean(force)),
                     "stiffness": k,
                     "table": law.stiffness(float(t_end), depth)})
    dd = np.array([r["depth"] for r in rows])
    ff = np.array([r["force"] for r in rows])
    fit = np.polyfit(dd, ff, 1) if len(rows) >= 2 else (ff[0] / dd[0], 0.0)
    return {
        "scenario": scenario.name, "theta": theta, "surface_position": surface,
        "target_depths": depths, "depths": dd.tolist(), "forces": ff.tolist(),
        "stiffness": [r["stiffness"] for r in rows],
        "environment_stiffness": [r["table"] for r in rows],
        "relative_error": [abs(r["stiffness"] - r["table"]) / r["table"] for r in rows],
        "fit": {"stiffness": float(fit[0]), "intercept_N": float(fit[1])},
        "press": {"t": t.tolist(), "depth": (x - surface).tolist(), "force": f.tolist(),
                  "knots": knots.tolist()},
    }


def plot_identification(result: dict, out_dir: FsPath) -> list[FsPath]:
    """Fig. 5.16 (force of each press against time) and Fig. 5.17 (stiffness against depth)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    press = result["press"]
    t, force = np.array(press["t"]), np.array(press["force"])
    knots = np.array(press["knots"])
    fig = Figure(figsize=(7.0, 3.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for i, target in enumerate(result["target_depths"]):
        t0, t1 = knots[1 + 4 * i, 0], knots[5 + 4 * i, 0]
        m = (t >= t0) & (t < t1)
        ax.plot(t[m] - t0, force[m], label=f"{target * 1e3:g} mm")
    ax.set_xlabel("time in the press [s]")
    ax.set_ylabel("measured force [N]")
    ax.legend(fontsize=8)
    ax.set_title(f"{result['scenario']}: measured forces at the press depths (cf. Fig. 5.16)")
    paths = [out_dir / "identify_forces.png"]
    fig.savefig(paths[0], dpi=120)
    fig = Figure(figsize=(7.0, 3.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    d = np.array(result["depths"]) * 1e3
    ax.plot(d, result["stiffness"], "o-", label="identified (regression per depth)")
    ax.plot(d, result["environment_stiffness"], "k--", label="environment (stiffness_table)")
    ax.axhline(result["fit"]["stiffness"], color="tab:gray", linewidth=0.8,
               label=f"slope of f = k delta + c through all presses: "
                     f"{result['fit']['stiffness']:.0f} N/m")
    ax.set_xlabel("depth of penetration [mm]")
    ax.set_ylabel("stiffness [N/m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{result['scenario']}: environment stiffness (cf. Fig. 5.17)")
    paths.append(out_dir / "identify_stiffness.png")
    fig.savefig(paths[1], dpi=120)
    return paths


def save_identification(result: dict, out_dir: str | os.PathLike, plots: bool = True) -> FsPath:
    """DIR/identify.json (and the figures), written beside DIR first and moved into place."""
    out = FsPath(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = FsPath(tempfile.mkdtemp(prefix=".tmp-", dir=out.parent))
    try:
        summary = {k: v for k, v in result.items() if k != "press"}
        (tmp / "identify.json").write_text(json.dumps(summary, indent=2) + "\n")
        np.savez(tmp / "press.npz", **{k: np.asarray(v) for k, v in result["press"].items()})
        if plots:
            plot_identification(result, tmp)
        out.mkdir(parents=True, exist_ok=True)
        for f in tmp.iterdir():
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def add_identify_parser(sub) -> None:
    """The ``identify`` subcommand."""
    p = sub.add_parser("identify", help="identify the environment stiffness (Sec. 5.2.2)",
                       description="Identify the environment stiffness by pressing at "
                       "depths (Sec. 5.2.2); write DIR/identify.json and plots.")
    p.add_argument("scenario")
    p.add_argument("--depths", default=None,
                   help="YAML list of depths in m (default the thesis's 2, 4, 6, 8, 10, 15 mm)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=_cmd_identify)


def _cmd_identify(args) -> int:
    import yaml

    from mpfc_drake.config import load_planar_scenario

    scenario = load_planar_scenario(args.scenario, args.set or [])
    depths = THESIS_DEPTHS_M
    if args.depths is not None:
        try:
            depths = yaml.safe_load(args.depths)
        except yaml.YAMLError:
            depths = args.depths
        if not isinstance(depths, list):
            raise ConfigError(f"--depths: must be a YAML list of depths in m, got {depths!r}")
    check_identifiable(scenario, depths)  # before any work
    result = identify(scenario, depths)
    out = save_identification(result, args.out, plots=not args.no_plot)
    print(json.dumps({k: result[k] for k in ("depths", "forces", "stiffness",
                                            "environment_stiffness", "fit")}, indent=2))
    print(f"wrote {out}")
    return 0
