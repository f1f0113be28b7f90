"""The seven-joint LWR IV station on the table task under a joint-space PD.

The arm starts at rest with the tool on the table at the start of lwr7_table_binormal's
line, (0.45, -0.15, 0.25) m; the PD holds the joint position q_d = IK(start - depth m), the
inverse kinematics of a point ``--depth`` below the table (0: the start itself), so the
tool presses into the compliant table (Kelvin-Voigt spring, 5000 N/m). Simulated with
Drake's Simulator, logged by VectorLogSinks into log.npz (t, q, v, y, f_contact) and
plotted (lwr7.png); ``--meshcat`` also writes a Meshcat recording (meshcat.html).

    python examples/lwr7_station.py --duration 1.0 --out out/lwr7_station
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from mpfc_drake.assembly import add_loggers
from mpfc_drake.config import EnvironmentConfig
from mpfc_drake.log import read_loggers, write_log
from mpfc_drake.lwr7.joint_pd import JointPd
from mpfc_drake.lwr7.paths import task_table, task_table_line
from mpfc_drake.lwr7.robot import POSTURE_RAD, Lwr7Model
from mpfc_drake.lwr7.station import Lwr7Station
from mpfc_drake.metrics import force_angle_to_normal_deg
from mpfc_drake.plots.run import plot_lwr7_run

LOG_PERIOD_S = 0.003  # the controller period of Table C.2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time [s]")
    parser.add_argument("--depth", type=float, default=0.005,
                        help="the PD's set-point below the table [m] (>= 0)")
    parser.add_argument("--frequency", type=float, default=5.0,
                        help="the PD's natural frequency [Hz] (> 0)")
    parser.add_argument("--damping-ratio", type=float, default=1.0, help="(> 0)")
    parser.add_argument("--meshcat", action="store_true", help="also write meshcat.html")
    parser.add_argument("--out", default="out/lwr7_station", help="output folder")
    args = parser.parse_args()
    for key, value, ok in (("--duration", args.duration, args.duration > 0),
                           ("--depth", args.depth, args.depth >= 0),
                           ("--frequency", args.frequency, args.frequency > 0),
                           ("--damping-ratio", args.damping_ratio, args.damping_ratio > 0)):
        if not ok:
            parser.error(f"{key}: out of range, got {value}")

    robot = Lwr7Model()
    table, line = task_table(), task_table_line()
    start = line.position(line.theta_min)
    q0 = robot.inverse_kinematics(start, POSTURE_RAD)
    q_d = robot.inverse_kinematics(start - args.depth * table.outward_normal(), q0)

    meshcat = None
    if args.meshcat:
        from pydrake.geometry import Meshcat
        meshcat = Meshcat()
    builder = DiagramBuilder()
    station = builder.AddSystem(Lwr7Station(
        table, EnvironmentConfig(kind="spring", stiffness=5e3, damping=50.0), q0=q0,
        meshcat=meshcat))
    pd = builder.AddNamedSystem("joint_pd", JointPd(robot, q_d, args.frequency,
                                                    args.damping_ratio))
    builder.Connect(station.GetOutputPort("state"), pd.GetInputPort("state"))
    builder.Connect(pd.GetOutputPort("u"), station.GetInputPort("u"))
    loggers = add_loggers(builder, station, None, period_s=LOG_PERIOD_S)  # the station's
    if meshcat is not None:
        from mpfc_drake.lwr7.meshcat_scene import add_lwr7_scene
        add_lwr7_scene(builder, station, meshcat, line, table)
        station.meshcat_visualizer.StartRecording()
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(args.duration)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = read_loggers(loggers, simulator.get_context())
    write_log(log, out / "log.npz")
    plot_lwr7_run(log, line, table, out / "lwr7.png",
                  title=f"Lwr7Station, table, joint PD {args.depth * 1e3:g} mm below the start")
    files = ["log.npz", "lwr7.png"]
    if meshcat is not None:
        station.meshcat_visualizer.StopRecording()
        station.meshcat_visualizer.PublishRecording()
        (out / "meshcat.html").write_text(meshcat.StaticHtml())
        files.append("meshcat.html")

    last = log["t"] >= log["t"][-1] - 0.5  # the last half second
    f, y = log["f_contact"], log["y"]
    angle = force_angle_to_normal_deg(y, f, table)
    margin = robot.limits.position_margin(log["q"])
    summary = {
        "samples": int(len(log["t"])),
        "final_tool_position_m": np.round(y[-1], 6).tolist(),
        "final_penetration_m": table.penetration(y[-1]),
        "force_last_0.5s_mean_N": float(np.mean(np.linalg.norm(f[last], axis=1))),
        "force_last_0.5s_std_N": float(np.std(np.linalg.norm(f[last], axis=1))),
        "force_angle_to_normal_max_deg": float(np.nanmax(angle)) if np.any(
            np.isfinite(angle)) else None,
        "min_joint_position_margin_rad": float(margin.min()),
        "max_joint_speed_over_limit": float(np.max(np.abs(log["v"])
                                                   / robot.limits.velocity_rad_per_s)),
    }
    print(json.dumps(summary, indent=2))
    print(f"wrote {out}: " + ", ".join(files))


if __name__ == "__main__":
    main()
