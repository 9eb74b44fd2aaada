"""Any robot: a UR5 pick-and-place path re-timed by pmc at a fixed cycle time, against toppra.

The arm is the UR5 of ``example-robot-data`` (its URDF, from the installed package's share
directory), its inverse dynamics Pinocchio's ``rnea``, its limits the URDF's effort and velocity
limits. The path runs in joint space from a pick pose through a lifted waypoint to a place pose.
At the same duration it is timed four ways:

- ``quintic``: the original timing, a rest-to-rest quintic time law (``pmc.retime(method="none")``);
- ``pmc optimal``: the lowest peak torque within the duration, and its bound ``lambda*``;
- ``pmc smooth``: the lowest peak over smooth re-timings (a C2 path speed, so a continuous
  torque), optionally with a torque-rate limit: ``pmc.retime``'s default method;
- ``toppra sd``: toppra's ``TOPPRAsd`` at the same duration under the full torque limits;
- ``toppra min time at lambda*``: toppra's minimum time with every torque limit scaled by pmc's
  bound, which should equal the duration (the certificate of the bound).

Each motion is measured as run with ``rnea`` on a 1 kHz grid. Prints a table and saves
``docs/figures/any_robot.png``. Run::

    python examples/any_robot.py [--samples 801]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import logging
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint

import pmc

ROOT = Path(__file__).resolve().parent.parent
DURATION = 1.0  # s, the cycle's move
RATE = 1000.0  # Hz, the grid the motions are measured on

# Joint poses (rad): pick, the lifted waypoint between, place.
PICK = np.array([-0.8, -1.3, 1.9, -2.17, -1.57, 0.0])
LIFT = np.array([0.0, -1.75, 1.45, -1.27, -1.57, 0.8])
PLACE = np.array([0.8, -1.3, 1.9, -2.17, -1.57, 1.6])


def ur5_urdf() -> Path:
    """The UR5's URDF in the installed ``example-robot-data`` wheel (v6 ships the URDFs in its
    share directory, without a Python module)."""
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        if str(f).endswith("robots/ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f))
    raise FileNotFoundError("ur5_robot.urdf is not in the installed example-robot-data")


def ur5() -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromUrdf(str(ur5_urdf()))
    return model, model.createData()


def pick_and_place(samples: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """``(s, q)``: the joint path pick -> lifted waypoint -> place, a quadratic Bezier curve in
    joint space through the waypoint at ``s = 0.5``."""
    s = np.linspace(0.0, 1.0, samples)
    ctrl = 2.0 * LIFT - 0.5 * (PICK + PLACE)
    w = s[:, None]
    q = (1 - w) ** 2 * PICK + 2 * w * (1 - w) * ctrl + w**2 * PLACE
    return s, q


def rnea_of(model: pin.Model, data: pin.Data):
    """``f(q, qd, qdd) -> tau`` with Pinocchio's recursive Newton-Euler algorithm."""

    def f(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    return f


def torques(model, data, q, qd, qdd) -> np.ndarray:
    """``rnea`` at every row."""
    return np.array([pin.rnea(model, data, *row) for row in zip(q, qd, qdd)])


def toppra_constraint(model, data, tau_limit):
    f = rnea_of(model, data)
    return toppra.constraint.JointTorqueConstraint(
        f,
        np.column_stack([-tau_limit, tau_limit]),
        np.zeros(model.nv),
        discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
    )


def toppra_velocity(vel_limit):
    return toppra.constraint.JointVelocityConstraint(np.column_stack([-vel_limit, vel_limit]))


def toppra_sd(model, data, s, q, tau_limit, vel_limit, duration, grid=None):
    """toppra's ``TOPPRAsd`` at ``duration``: its trajectory (or None)."""
    path = toppra.SplineInterpolator(s, q)
    grid = s if grid is None else grid
    cons = [toppra_constraint(model, data, tau_limit), toppra_velocity(vel_limit)]
    algo = toppra.algorithm.TOPPRAsd(cons, path, gridpoints=grid, solver_wrapper="seidel")
    algo.set_desired_duration(duration)
    return algo.compute_trajectory(0, 0)


def toppra_min_time(model, data, s, q, tau_limit, vel_limit, grid=None) -> float:
    """toppra's minimum time (s) within the limits."""
    path = toppra.SplineInterpolator(s, q)
    grid = s if grid is None else grid
    cons = [toppra_constraint(model, data, tau_limit), toppra_velocity(vel_limit)]
    traj = toppra.algorithm.TOPPRA(cons, path, gridpoints=grid, solver_wrapper="seidel").compute_trajectory(0, 0)
    return float(traj.duration)


def as_run(model, data, t, q, qd, qdd, tau_limit) -> dict:
    tau = torques(model, data, q, qd, qdd)
    ratio = np.abs(tau) / tau_limit
    rms = np.sqrt(np.trapezoid(tau**2, t, axis=0) / (t[-1] - t[0]))
    rate = float((np.abs(np.diff(tau, axis=0)) / np.diff(t)[:, None]).max())
    return {"t": t, "ratio": ratio, "peak": float(ratio.max()), "rms": rms, "rate": rate}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=801, help="path samples (pmc's and toppra's grid)")
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)
    model, data = ur5()
    tau_limit = np.array(model.effortLimit)
    vel_limit = np.array(model.velocityLimit)
    s, q = pick_and_place(args.samples)
    f = rnea_of(model, data)
    limits = dict(torque_limit=tau_limit, velocity_limit=vel_limit)

    rows = []
    t0 = time.perf_counter()
    none = pmc.retime(s, q, DURATION, f, method="none", **limits)
    rows.append(("quintic (pmc none)", DURATION, none, time.perf_counter() - t0))
    t0 = time.perf_counter()
    opt = pmc.retime(s, q, DURATION, f, method="optimal", **limits)
    rows.append(("pmc optimal", DURATION, opt, time.perf_counter() - t0))
    bound = opt.bound
    t0 = time.perf_counter()
    smooth = pmc.retime(s, q, DURATION, f, method="smooth", **limits)
    rows.append(("pmc smooth", DURATION, smooth, time.perf_counter() - t0))

    runs = {}
    for name, duration, r, _ in rows:
        t, qs, qds, qdds = r.sample(RATE)
        runs[name] = as_run(model, data, t, qs, qds, qdds, tau_limit)

    t0 = time.perf_counter()
    traj = toppra_sd(model, data, s, q, tau_limit, vel_limit, DURATION)
    t_sd = time.perf_counter() - t0
    ts = np.linspace(0.0, traj.duration, int(np.ceil(traj.duration * RATE)) + 1)
    runs["toppra sd"] = as_run(model, data, ts, traj(ts), traj(ts, 1), traj(ts, 2), tau_limit)
    t0 = time.perf_counter()
    t_cert = toppra_min_time(model, data, s, q, bound * tau_limit, vel_limit)
    t_min = time.perf_counter() - t0

    print(f"UR5 (example-robot-data), pick -> lift -> place, {len(s)} samples, duration {DURATION} s")
    print(f"pmc optimal bound lambda* = {bound:.4f} of the URDF effort limits")
    print(f"toppra minimum time at lambda* x limits: {t_cert:.4f} s "
          f"({100 * (t_cert / DURATION - 1):+.2f} % of the duration; {t_min:.2f} s)")
    print()
    print(f"| {'timing':<20} | {'duration (s)':>12} | {'peak |tau|/limit':>16} | {'vs lambda*':>10} | "
          f"{'max RMS (N m)':>13} | {'peak dtau/dt (N m/s)':>20} | {'compute (s)':>11} |")
    print(f"|{'-' * 22}|{'-' * 14}|{'-' * 18}|{'-' * 12}|{'-' * 15}|{'-' * 22}|{'-' * 13}|")
    table = [(n, d, runs[n], c) for n, d, _, c in rows] + [("toppra sd", traj.duration, runs["toppra sd"], t_sd)]
    for name, duration, run, compute in table:
        vs = 100 * (run["peak"] / bound - 1)
        print(f"| {name:<20} | {duration:>12.4f} | {run['peak']:>16.4f} | {vs:>+9.2f}% | "
              f"{run['rms'].max():>13.2f} | {run['rate']:>20.0f} | {compute:>11.2f} |")
    print()
    print(f"pmc optimal as reported by pmc: peak ratio {opt.peak_ratio:.4f}, "
          f"distance from the bound {100 * opt.distance_from_bound:+.2f} %, margins "
          f"torque {np.round(opt.margins['torque'], 3)}, velocity {np.round(opt.margins['velocity'], 3)}")

    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for name, run in runs.items():
        ax[0].plot(run["t"], run["ratio"].max(axis=1), label=name)
    ax[0].axhline(bound, color="k", ls="--", lw=0.8, label=f"bound $\\lambda^*$ = {bound:.3f}")
    ax[0].set_ylabel("max over joints |tau| / limit")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"UR5 pick and place in {DURATION} s (rnea as run at {RATE:.0f} Hz)")
    t, qs, qds, _ = opt.sample(RATE)
    for m in range(qds.shape[1]):
        ax[1].plot(t, qds[:, m], label=model.names[m + 1])
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("pmc optimal: joint speed (rad/s)")
    ax[1].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    out = ROOT / "docs" / "figures" / "any_robot.png"
    fig.savefig(out, dpi=110)
    print(f"saved {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
