"""Benchmark (a script, not a test): pmc's optimal re-timing against what a Python user would
write with toppra.

    python tests/bench_optimal_vs_toppra.py [--samples 1000] [--frequency 1.0]

Both find the lowest peak torque ``lambda* tau_peak`` with which the Adept cycle's path can be
run in its cycle time ``T``:

- pmc: ``robot.schedule(cycle, method="optimal")`` (TOPP-RA's two passes in Rust on the
  trajectory's samples, bisection on the bound inside);
- toppra: bisection on the torque limit, each step a toppra minimum-time call
  (``JointTorqueConstraint`` with the robot's inverse dynamics, seidel solver, the same grid),
  until toppra's minimum time equals ``T`` to ``--rtol`` (default 1e-6; pmc's own bisection stops
  at 1e-10 of the bound, so the default still asks less of toppra than pmc delivers).

The robot is made frictionless (``viscous_damping = 0``): toppra's torque constraint is
``a(s) s_ddot + b(s) s_dot^2 + c(s)``, which a torque linear in ``s_dot`` (viscous damping) does
not fit. toppra's seidel solver uses absolute thresholds (1e-10), so torques are handed to it in
units of 1e-4 N m (otherwise it reports the PMC's path uncontrollable at its rest points).
"""

from __future__ import annotations

import argparse
import logging
import re
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

import pmc

UNIT = 1e-4  # N m: torques as toppra sees them


def frictionless() -> pmc.Robot:
    text = re.sub(r"(?m)^viscous_damping = .*$", "viscous_damping = 0.0", pmc.Robot().to_toml_str(), count=1)
    return pmc.Robot.from_toml_str(text)


def toppra_min_time(robot: pmc.Robot, path, grid: np.ndarray, limit: float) -> float:
    """toppra's minimum time (s, ``s`` in [0, 1] scaled to seconds by the path) within ``|tau| <= limit``."""

    def inv_dyn(q, qd, qdd):
        return robot.inverse_dynamics(q, qd, qdd) / UNIT

    tau_lim = np.tile([-1.0, 1.0], (4, 1)) * (limit / UNIT)
    pc = toppra.constraint.JointTorqueConstraint(
        inv_dyn, tau_lim, np.zeros(4), discretization_scheme=toppra.constraint.DiscretizationType.Interpolation
    )
    traj = toppra.algorithm.TOPPRA([pc], path, gridpoints=grid, solver_wrapper="seidel").compute_trajectory(0, 0)
    return np.inf if traj is None else traj.duration


def toppra_bisection(robot: pmc.Robot, joint: pmc.JointTrajectory, period: float, rtol: float = 1e-6):
    """The torque limit at which toppra's minimum time is ``period`` to ``rtol``: (limit, calls)."""
    grid = joint.t / period
    path = toppra.SplineInterpolator(grid, joint.psi)
    tau = robot.inverse_dynamics(joint.psi, joint.psi_d, joint.psi_dd)
    hi = np.abs(tau).max()  # the original timing runs in T with its own peak torque
    lo = 0.0
    calls = 0
    while True:
        mid = 0.5 * (lo + hi)
        duration = toppra_min_time(robot, path, grid, mid)
        calls += 1
        if abs(duration / period - 1.0) <= rtol:
            return mid, calls, duration
        if duration > period:
            lo = mid
        else:
            hi = mid
        if calls > 60:
            raise RuntimeError("toppra bisection did not converge")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--frequency", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rtol", type=float, default=1e-6, help="toppra bisection: relative tolerance on the minimum time")
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)

    robot = frictionless()
    cycle = pmc.adept_cycle(args.frequency, samples=args.samples)
    period = cycle.duration
    joint = robot.joint_trajectory(cycle)

    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        s = robot.schedule(cycle, method="optimal")
        times.append(time.perf_counter() - start)
    t_pmc = min(times)
    bound_pmc = s.optimal_bound * robot.motor_peak_torque

    start = time.perf_counter()
    bound_toppra, calls, duration = toppra_bisection(robot, joint, period, args.rtol)
    t_toppra = time.perf_counter() - start

    print(f"Adept cycle at {args.frequency} Hz (T = {period} s), {args.samples}-point path, frictionless robot")
    print(f"pmc    robot.schedule(method='optimal'): {t_pmc * 1e3:9.1f} ms (best of {args.repeat}), "
          f"bound {bound_pmc:.6f} N m (lambda* = {s.optimal_bound:.6f})")
    print(f"toppra bisection to rtol {args.rtol:g} ({calls} min-time calls):  {t_toppra * 1e3:9.1f} ms, "
          f"bound {bound_toppra:.6f} N m (min time {duration:.6f} s)")
    print(f"ratio toppra / pmc time: {t_toppra / t_pmc:.1f}x; bounds differ by {100 * (bound_toppra / bound_pmc - 1):+.3f} %")


if __name__ == "__main__":
    main()
