"""Draw docs/figures/story.png: the README's picture.

The Adept cycle at 4 Hz on the default robot, each motor's torque against its peak torque,
unscheduled and re-timed by `smooth` at the same cycle time.

    python docs/figures/story.py [--frequency 4] [--out docs/figures/story.png]

Needs the pmc package and matplotlib (pip install './crates/pmc-py[paper]').
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import pmc  # noqa: E402

MOTORS = ["1L", "1R", "2L", "2R"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frequency", type=float, default=4.0)
    parser.add_argument("--out", default="docs/figures/story.png")
    args = parser.parse_args()

    robot = pmc.Robot()
    cycle = pmc.adept_cycle(args.frequency, samples=1001)
    s = robot.schedule(cycle, method="smooth")
    peak = robot.motor_peak_torque
    t_ms = s.t_after * 1e3

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9), sharey=True, constrained_layout=True)
    for ax, torque, title in (
        (axes[0], s.torque_before, f"as planned, {args.frequency:g} Hz"),
        (axes[1], s.torque_after, f"re-timed by smooth, same {1e3 / args.frequency:g} ms cycle"),
    ):
        for m, name in enumerate(MOTORS):
            ax.plot(t_ms, torque[:, m], lw=1.2, label=f"motor {name}")
        for sign in (1, -1):
            ax.axhline(sign * peak, color="k", ls="--", lw=1)
        worst = np.abs(torque).max()
        ax.set_title(f"{title}: peak {worst:.2f} N m", fontsize=10)
        ax.set_xlabel("time (ms)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("motor torque (N m)")
    axes[0].text(t_ms[-1], peak, f"peak torque {peak:g} N m ", ha="right", va="bottom", fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
