"""Reproduce thesis Example 6.1 (Figs. 6.4-6.6), the exact set vs (6.9), and the MPC demo (6.1.2.1).

    python examples/safety_example_6_1.py [--out diagrams/safety]

Prints the numbers (iterations, areas, MPC outcomes) and writes PNG figures to --out.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mpfc_drake.safety import example_6_1 as ex  # noqa: E402
from mpfc_drake.safety import polytopes as pt  # noqa: E402
from mpfc_drake.safety.cli import atomic_write  # noqa: E402
from mpfc_drake.safety.inevitable import exact_inevitable_set, inevitable_set  # noqa: E402
from mpfc_drake.safety.mpc import CollisionFreeMpc, simulate  # noqa: E402
from mpfc_drake.safety.plotting import comparison_png, figure_png, plot_hull  # noqa: E402

X0, GOAL, HORIZON, STEPS = [0.6, 0.2], [0.86, 0.0], 3, 60  # a goal beyond link 1's band


def fig_unreachable(out: Path) -> None:
    """Fig. 6.4: obstacle (gray) and unreachable set (dashed) in the (p_h, p_v) plane."""
    s = pt.polygon(ex.joint_space_extended_obstacle())[:, ::-1]  # q = (x1, x3) -> (p_h, p_v)
    o = pt.polygon(ex.OBSTACLE)
    fig, ax = plt.subplots(figsize=(5, 4.5))
    ax.fill(*np.vstack([s, s[:1]]).T, fill=False, ls="--", color="k", label="unreachable set S")
    ax.fill(*o.T, color="0.6", label="obstacle O")
    ax.plot([0.0, 0.72], [0.72, 0.72], lw=3, color="tab:orange", label="link 2 (x1 = 0.72)")
    ax.set(xlim=(0.0, 1.05), ylim=(0.45, 1.05), xlabel="p_h [m]", ylabel="p_v [m]")
    ax.legend(fontsize=8)
    _save(fig, out / "fig_6_4_unreachable.png")


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--out", default=str(Path(__file__).resolve().parents[1] / "diagrams/safety")
    )
    out = Path(parser.parse_args().out)
    fig_unreachable(out)

    results = {}
    for link in (1, 2):
        for v_max in (0.2, 0.4):
            prob = ex.link_problem(link, v_max)
            res = inevitable_set(prob)
            results[link, v_max] = (prob, res)
            print(
                f"link {link}, |v| <= {v_max} m/s: k = {res.iterations} ({res.stop_reason}), "
                f"hull area = {pt.volume(res.hull):.5f} m^2/s"
            )
    full = inevitable_set(ex.full_problem())
    print(
        f"4-D: k = {full.iterations} ({full.stop_reason}), hull volume = {pt.volume(full.hull):.3e}"
    )

    prob, res = results[1, 0.2]
    atomic_write(
        out / "fig_6_5_recursion_link1.png",
        figure_png([("Fig. 6.5: link 1, recursion", prob, res, "recursion")]),
    )
    atomic_write(
        out / "fig_6_6_velocity_bounds.png",
        figure_png(
            [
                (f"({tag}) |x2| <= {v} m/s", *results[1, v], "hull")
                for tag, v in (("a", 0.2), ("b", 0.4))
            ]
        ),
    )

    for link in (1, 2):  # where the exact set and recursion (6.9) differ
        lp = results[link, 0.2][0]
        atomic_write(
            out / f"fig_exact_vs_thesis_link{link}.png",
            comparison_png(lp, exact_inevitable_set(lp), results[link, 0.2][1]),
        )

    exact = exact_inevitable_set(prob)
    cases = {
        "obstacle only": ([prob.obstacle], None, "k"),
        "thesis sets (6.9)": ([prob.obstacle, *res.sets], None, "tab:blue"),
        "exact safe set": ([], exact.safe, "tab:green"),
    }
    fig, ax = plt.subplots(figsize=(6, 4.5))
    plot_hull(ax, prob, res)
    for label, (avoid, keep_in, color) in cases.items():
        run = simulate(CollisionFreeMpc(prob, avoid, HORIZON, keep_in=keep_in), X0, GOAL, STEPS)
        print(
            f"MPC N={HORIZON} {label}: feasible {int(run.feasible.sum())}/{STEPS}, "
            f"samples in the closed obstacle {run.collisions(prob.obstacle)}, "
            f"final x = {np.round(run.x[-1], 4).tolist()}"
        )
        ax.plot(
            run.x[:, 0], run.x[:, 1], ".-", color=color, ms=3, label=f"MPC N={HORIZON}, {label}"
        )
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(f"Link 1: closed loop from x0 = {tuple(X0)}, goal {tuple(GOAL)}")
    _save(fig, out / "mpc_demo_link1.png")


if __name__ == "__main__":
    main()
