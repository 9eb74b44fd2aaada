"""An animation of the robot running a cycle, drawn from its parameters (GIF or MP4, matplotlib).

Usage::

    python -m pmc.animate --out cycle.gif [--frequency F] [--method METHOD] [--robot FILE]

or, from Python, :func:`animate`. The robot is drawn as in the MCAP trace's 3D scene: the four
screws on their drive axes, coloured by their motor's torque against its peak rating (green to
red, magenta above the peak), the arms and forearms as links, the peppermill's rod with its two
collars, the gripper and the path. Every frame is one sample of the trajectory (the nearest to
the frame's instant), drawn at the pose and torque computed there: nothing is interpolated. Needs
matplotlib (and ffmpeg on ``PATH`` for MP4).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

import pmc

#: Drawing sizes the robot's parameters do not give (m): how far each screw reaches beyond its
#: nut's travel, and the peppermill rod's length.
SCREW_MARGIN = 0.05
ROD_LENGTH = 0.30
#: Column of a screw frame's rotation that is its drive axis (drive 1 turns about x, drive 2 about
#: y: ``pmc_dyn::bodies::limb_axes``).
_SCREW_AXIS_COLUMN = {"screw_1L": 0, "screw_1R": 0, "screw_2L": 1, "screw_2R": 1}
_MOTORS = ["1L", "1R", "2L", "2R"]


def _invalid(message):
    return pmc.InvalidSettingError(message)


def frame_samples(t, frames_per_cycle, cycles=1):
    """Indices of the samples nearest to ``frames_per_cycle`` evenly spaced instants per cycle."""
    t = np.asarray(t, dtype=float)
    period = t[-1] - t[0]
    instants = t[0] + period * np.arange(frames_per_cycle) / frames_per_cycle
    idx = np.clip(np.searchsorted(t, instants), 0, len(t) - 1)
    left = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[left] - instants) <= np.abs(t[idx] - instants), left, idx)
    return np.tile(idx, cycles)


_INDEX = {name: k for k, name in enumerate(pmc.FRAME_NAMES)}


def screw_spans(frames):
    """Extent of each screw along its drive axis, from its frame's origin (m): its nut's travel
    over ``frames`` (N, 15, 4, 4), plus :data:`SCREW_MARGIN` either side."""
    spans = {}
    for name, column in _SCREW_AXIS_COLUMN.items():
        screw = frames[:, _INDEX[name]]
        nut = frames[:, _INDEX[f"nut_{name[6]}"], :3, 3]
        along = np.einsum("nk,nk->n", nut - screw[:, :3, 3], screw[:, :3, column])
        spans[name] = (float(along.min()) - SCREW_MARGIN, float(along.max()) + SCREW_MARGIN)
    return spans


def skeleton(robot, frames, spans):
    """Line segments of the robot at the body frames ``frames`` (15, 4, 4) of one pose
    (:meth:`pmc.Robot.body_frames`), the screws over ``spans`` (:func:`screw_spans`):
    ``{name: (2, 3) array}`` (m)."""
    index = _INDEX

    def origin(name):
        return frames[index[name]][:3, 3]

    def axis(name, column):
        return frames[index[name]][:3, column]

    out = {}
    for name, column in _SCREW_AXIS_COLUMN.items():
        c, e = origin(name), axis(name, column)
        lo, hi = spans[name]
        out[name] = np.array([c + lo * e, c + hi * e])
    for i in (1, 2):
        # Links lie along their frame's second axis, from the proximal joint.
        for link, length in (("arm", robot.r), ("forearm", robot.l)):
            c = origin(f"{link}_{i}")
            out[f"{link}_{i}"] = np.array([c, c + length * axis(f"{link}_{i}", 1)])
    c = origin("peppermill")
    out["rod"] = np.array([c - 0.5 * ROD_LENGTH * axis("peppermill", 2), c + 0.5 * ROD_LENGTH * axis("peppermill", 2)])
    return out


def torque_colors(ratio):
    """RGB colours of torque ratios ``|tau| / tau_peak``: green (0) to red (1), magenta above."""
    ratio = np.asarray(ratio, dtype=float)
    r = np.clip(ratio, 0.0, 1.0)
    rgb = np.stack([r, 1.0 - r, np.zeros_like(r)], axis=-1)
    rgb[ratio > 1.0] = (1.0, 0.0, 1.0)
    return rgb


def animate(
    robot,
    trajectory,
    path,
    *,
    frames_per_cycle=60,
    fps=30,
    cycles=1,
    title=None,
    dpi=90,
):
    """Write an animation of ``robot`` running ``trajectory`` to ``path`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    robot : pmc.Robot
    trajectory : pmc.CartesianTrajectory or pmc.Schedule
        One cycle; a schedule is drawn as run (its trajectory, uniform in its new clock).
    path : str or os.PathLike
        Output file; written whole or not at all (through a temporary file).
    frames_per_cycle : int
        Frames per cycle (each the nearest sample of the trajectory).
    fps : float
        Frames per second of the animation (so it plays at ``frames_per_cycle / fps`` seconds per
        cycle; the caption gives the robot's time).
    cycles : int
        Cycles drawn.
    title : str, optional
        Caption above the robot (default: the cycle and its peak torque).
    dpi : int
        Resolution.

    Returns
    -------
    dict
        ``path``, ``frames``, ``peak_torque_ratio`` (per motor, at the drawn samples and over the
        whole trajectory).

    Raises
    ------
    pmc.InvalidSettingError
        A non-positive frame count, rate or number of cycles, or an unknown file type.
    pmc.PmcError
        Poses the robot cannot reach (from the kinematics).
    """
    if isinstance(trajectory, pmc.Schedule):
        trajectory = trajectory.trajectory
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in (".gif", ".mp4"):
        raise _invalid(f"path = {path!r}: the animation is written as .gif or .mp4")
    for key, value in (("frames_per_cycle", frames_per_cycle), ("cycles", cycles)):
        if not (isinstance(value, (int, np.integer)) and 1 <= value <= 10_000):
            raise _invalid(f"{key} = {value!r}: must be an integer in [1, 10000]")
    if not (np.isfinite(fps) and 0 < fps <= 1000):
        raise _invalid(f"fps = {fps!r}: must be in (0, 1000]")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import animation
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise SystemExit("pmc.animate needs matplotlib: pip install matplotlib") from e

    joint = robot.joint_trajectory(trajectory)
    tau = robot.inverse_dynamics(joint.psi, joint.psi_d, joint.psi_dd)
    ratio = np.abs(tau) / robot.motor_peak_torque
    idx = frame_samples(trajectory.t, frames_per_cycle, cycles)
    x = trajectory.x
    every = robot.body_frames(x)
    spans = screw_spans(every)
    sticks = [skeleton(robot, f, spans) for f in every[idx]]

    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    points = np.concatenate([np.concatenate(list(s.values())) for s in sticks] + [x[:, :3]])
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.55 * float(np.max(hi - lo))
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half), zlim=(centre[2] - half, centre[2] + half))
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.plot(x[:, 0], x[:, 1], x[:, 2], color="0.6", lw=0.8, label="path")
    styles = {"arm": ("tab:blue", 4), "forearm": ("tab:orange", 3), "rod": ("0.3", 5)}
    lines = {}
    for name in sticks[0]:
        kind = name.split("_")[0]
        color, width = styles.get(kind, ("g", 6))
        (lines[name],) = ax.plot([], [], [], color=color, lw=width, solid_capstyle="round")
    (gripper,) = ax.plot([], [], [], "s", color="tab:green", ms=7)
    peak = float(ratio.max())
    ax.set_title(title or f"{len(trajectory)} samples, cycle time {trajectory.duration:.3g} s; peak torque {100 * peak:.1f} % of motor peak", fontsize=9)
    caption = fig.text(0.02, 0.02, "", fontsize=8, family="monospace")

    def draw(k):
        s = sticks[k]
        for name, seg in s.items():
            lines[name].set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
            if name in _SCREW_AXIS_COLUMN:
                lines[name].set_color(torque_colors(ratio[idx[k], _MOTORS.index(name[6:])]))
        p = x[idx[k]]
        gripper.set_data_3d([p[0]], [p[1]], [p[2]])
        caption.set_text(
            f"t = {trajectory.t[idx[k]]:.4f} s   |tau|/tau_peak: "
            + " ".join(f"{m} {ratio[idx[k], j]:.2f}" for j, m in enumerate(_MOTORS))
        )
        return [*lines.values(), gripper, caption]

    anim = animation.FuncAnimation(fig, draw, frames=len(idx), blit=False)
    writer = animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    tmp = f"{path}.tmp{suffix}"
    try:
        anim.save(tmp, writer=writer, dpi=dpi)
        os.replace(tmp, path)
    except FileNotFoundError as e:
        raise pmc.FileAccessError(f"{path}: {e} (MP4 needs ffmpeg on PATH; .gif does not)") from e
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
    return {
        "path": path,
        "frames": len(idx),
        "peak_torque_ratio_drawn": ratio[idx].max(axis=0).tolist(),
        "peak_torque_ratio": ratio.max(axis=0).tolist(),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m pmc.animate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output file, .gif or .mp4")
    ap.add_argument("--frequency", type=float, default=1.0, help="Adept cycle frequency (Hz)")
    ap.add_argument(
        "--method", "--schedule", dest="method", default="none",
        help="re-timing method, as pmc schedule --method (none, auto, smooth, ...)",
    )
    ap.add_argument("--robot", help="robot parameter TOML (default: the built-in robot)")
    ap.add_argument("--frames", type=int, default=60, help="frames per cycle")
    ap.add_argument("--fps", type=float, default=30.0, help="frames per second of the animation")
    args = ap.parse_args(argv)
    try:
        robot = pmc.Robot.from_toml(args.robot) if args.robot else pmc.Robot()
        cycle = pmc.adept_cycle(args.frequency)
        motion = cycle if args.method == "none" else robot.schedule(cycle, method=args.method)
        result = animate(
            robot,
            motion,
            args.out,
            frames_per_cycle=args.frames,
            fps=args.fps,
            title=f"Adept cycle at {args.frequency:g} Hz, schedule {args.method}",
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {result['path']}: {result['frames']} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
