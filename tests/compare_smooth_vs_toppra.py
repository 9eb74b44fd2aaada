"""Comparison (a script, not a test): the peak torque of ``smooth`` as run, against the bound and
against the best that toppra reaches at the same cycle time.

    python tests/compare_smooth_vs_toppra.py [--frequency 1 3] [--rate 20000] [--grid 4001]

Every figure is the peak ``max |tau_m| / tau_peak`` over the four motors of a motion as the
controller meets it: the motion evaluated exactly at ``--rate`` Hz (``Schedule.resample``, or
toppra's own trajectory object at those instants) and its torques by the robot's inverse
dynamics at every such instant (``Robot.inverse_dynamics``). Per frequency of the Adept cycle:

- the bound ``lambda*``: ``optimal``'s bound (the lowest peak-torque ratio of any re-timing at
  the cycle time ``T``) on the path sampled at 1,001 ... ``--grid`` ... 8,001 points, to show how
  it converges (first order, from above), and its limit by Richardson extrapolation from the two
  finest; the one at ``--grid`` points is the reference;
- ``smooth`` as the user calls it, ``robot.schedule(cycle, method="smooth")`` on the default
  1,001-sample cycle: with its default settings (a torque-rate bound at
  ``relative_torque_rate_limit`` times the unscheduled peak torque rate) and with no torque-rate
  bound (``relative_torque_rate_limit=None``);
- ``optimal``'s own motion on the same 1,001-sample cycle, against its own bound;
- toppra 0.6's best: the torque limit bisected until toppra's minimum time equals ``T``
  (``JointTorqueConstraint`` with the robot's inverse dynamics, seidel solver, the path a cubic
  spline through ``--grid`` samples and the same grid), the result realised by
  ``toppra.parametrizer.ParametrizeConstAccel`` (and, for comparison, by toppra's default
  ``ParametrizeSpline``).

The robot is made frictionless (``viscous_damping = 0``) for all of them: toppra's torque
constraint is ``a(s) s_ddot + b(s) s_dot^2 + c(s)``, which a torque linear in ``s_dot`` (viscous
damping) does not fit. ``--robot default`` measures pmc's figures on the default robot
(viscous damping) instead, without toppra.
"""

from __future__ import annotations

import argparse
import logging
import math
import shlex
import sys
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
import toppra.parametrizer

import pmc

from bench_optimal_vs_toppra import UNIT, frictionless

BOUND_GRIDS = (1001, 2001, 4001, 8001)


def peak_ratio(robot: pmc.Robot, psi, psi_d, psi_dd) -> float:
    """Largest ``|tau_m| / tau_peak`` over the samples and motors, by the robot's inverse dynamics."""
    tau = robot.inverse_dynamics(psi, psi_d, psi_dd)
    return float(np.abs(tau).max() / robot.motor_peak_torque)


def as_run(robot: pmc.Robot, schedule: pmc.Schedule, rate: float) -> float:
    """A schedule's peak-torque ratio as run: its motion exact at ``rate`` Hz, inverse dynamics at
    every sample."""
    joint = robot.joint_trajectory(schedule.resample(rate))
    return peak_ratio(robot, joint.psi, joint.psi_d, joint.psi_dd)


def instants(duration: float, rate: float) -> np.ndarray:
    """``ceil(duration rate) + 1`` uniform instants over ``[0, duration]``, both ends included."""
    return np.linspace(0.0, duration, math.ceil(duration * rate) + 1)


def toppra_solve(robot: pmc.Robot, path, grid: np.ndarray, limit: float):
    """toppra's minimum-time parametrization within ``|tau| <= limit`` (N m): the algorithm
    object after ``compute_parameterization(0, 0)``, or None if toppra finds none."""

    def inv_dyn(q, qd, qdd):
        return robot.inverse_dynamics(q, qd, qdd) / UNIT

    tau_lim = np.tile([-1.0, 1.0], (4, 1)) * (limit / UNIT)
    pc = toppra.constraint.JointTorqueConstraint(
        inv_dyn, tau_lim, np.zeros(4), discretization_scheme=toppra.constraint.DiscretizationType.Interpolation
    )
    algo = toppra.algorithm.TOPPRA(
        [pc], path, gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel"
    )
    algo.compute_parameterization(0, 0)
    if algo.problem_data.return_code != toppra.algorithm.ParameterizationReturnCode.Ok:
        return None
    return algo


def toppra_best(robot: pmc.Robot, frequency: float, grid_points: int, rtol: float):
    """Bisection on toppra's torque limit until its minimum time (``ParametrizeConstAccel``'s
    duration) equals the cycle time to ``rtol``: ``(limit, calls, path, grid, sd)``."""
    cycle = pmc.adept_cycle(frequency, samples=grid_points)
    period = cycle.duration
    joint = robot.joint_trajectory(cycle)
    grid = joint.t / period
    grid[-1] = 1.0
    path = toppra.SplineInterpolator(grid, joint.psi)
    lo, hi = 0.0, float(np.abs(robot.inverse_dynamics(joint.psi, joint.psi_d, joint.psi_dd)).max())
    for calls in range(1, 80):
        mid = 0.5 * (lo + hi)
        algo = toppra_solve(robot, path, grid, mid)
        duration = math.inf
        if algo is not None:
            sd = algo.problem_data.sd_vec
            duration = toppra.parametrizer.ParametrizeConstAccel(path, grid, sd).duration
        if abs(duration / period - 1.0) <= rtol:
            return mid, calls, path, grid, sd
        if duration > period:
            lo = mid
        else:
            hi = mid
    raise RuntimeError(f"toppra bisection did not converge at {frequency} Hz")


def toppra_as_run(robot: pmc.Robot, trajectory, rate: float) -> tuple[float, float]:
    """A toppra trajectory evaluated at ``rate`` Hz: ``(peak ratio, duration in s)``. toppra's
    time is in seconds: its torque constraint sees the path's derivatives times ``s_dot`` (1/s),
    the speeds and accelerations the robot's inverse dynamics takes."""
    duration = trajectory.duration
    t = instants(duration, rate)
    t[-1] = duration
    return peak_ratio(robot, trajectory(t), trajectory(t, 1), trajectory(t, 2)), duration


def bounds(robot: pmc.Robot, frequency: float, grid_points: int) -> dict[int, float]:
    """``optimal``'s bound at each path sampling of ``BOUND_GRIDS`` (and ``grid_points``)."""
    grids = sorted(set(BOUND_GRIDS) | {grid_points})
    return {n: robot.schedule(pmc.adept_cycle(frequency, samples=n), method="optimal").optimal_bound for n in grids}


def pct(x: float, ref: float) -> str:
    return f"{100.0 * (x / ref - 1.0):+.2f} %"


def measure(robot: pmc.Robot, frequency: float, args) -> dict[str, float]:
    """Every figure at one frequency, printed as it is measured."""
    cycle = pmc.adept_cycle(frequency)
    period = cycle.duration
    print(f"\n== Adept cycle at {frequency:g} Hz (T = {period:.6f} s), as run at {args.rate:g} Hz")
    b = bounds(robot, frequency, args.grid)
    for n, v in b.items():
        print(f"  bound lambda* (optimal, {n:5d} samples): {100 * v:.4f} % of motor peak")
    bound = b[args.grid]
    # First order in the grid step (each doubling halves the change): the limit of the grid
    # bounds, by Richardson extrapolation from the two finest.
    n1, n2 = sorted(b)[-2:]
    limit = 2.0 * b[n2] - b[n1]
    print(f"  bound's limit (Richardson, {n1} and {n2} samples): {100 * limit:.4f} %; the bound at {args.grid} "
          f"samples is {pct(bound, limit)} from it")
    out = {"bound": bound, "limit": limit}

    smooth = robot.schedule(cycle, method="smooth")
    free = robot.schedule(cycle, method="smooth", relative_torque_rate_limit=None)
    optimal = robot.schedule(cycle, method="optimal")
    rows = [
        ("smooth", "smooth, default settings (torque-rate bound "
         f"{smooth.rate_bounds[0].limit:.1f} N m/s)" if smooth.rate_bounds else "smooth, default settings", smooth),
        ("smooth_free", "smooth, no torque-rate bound", free),
        ("optimal", f"optimal's own motion (its bound {100 * optimal.optimal_bound:.4f} %)", optimal),
    ]
    for key, label, s in rows:
        out[key] = as_run(robot, s, args.rate)
        print(f"  {label}: {100 * out[key]:.4f} % ({pct(out[key], bound)} vs the bound; "
              f"schedule's own figure at its sample rate {100 * s.effort_after.peak_torque_ratio:.4f} %)")
    out["optimal_own_bound"] = optimal.optimal_bound

    if not args.no_toppra:
        start = time.perf_counter()
        limit, calls, path, grid, sd = toppra_best(robot, frequency, args.grid, args.rtol)
        seconds = time.perf_counter() - start
        best, d_best = toppra_as_run(robot, toppra.parametrizer.ParametrizeConstAccel(path, grid, sd), args.rate)
        spline, d_spline = toppra_as_run(robot, toppra.parametrizer.ParametrizeSpline(path, grid, sd), args.rate)
        out.update(toppra_limit=limit / robot.motor_peak_torque, toppra_best=best, toppra_spline=spline)
        print(f"  toppra: torque limit {100 * out['toppra_limit']:.4f} % of motor peak after {calls} bisection steps "
              f"({seconds:.1f} s), {args.grid} grid points")
        print(f"  toppra best (ParametrizeConstAccel, duration {d_best:.6f} s): {100 * best:.4f} % "
              f"({pct(best, bound)} vs the bound)")
        print(f"  toppra default (ParametrizeSpline, duration {d_spline:.6f} s): {100 * spline:.4f} % "
              f"({pct(spline, bound)} vs the bound)")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frequency", type=float, nargs="+", default=[1.0, 3.0])
    ap.add_argument("--rate", type=float, default=20_000.0, help="as-run evaluation rate (Hz)")
    ap.add_argument("--grid", type=int, default=4001, help="samples of the bound's path and toppra's grid")
    ap.add_argument("--rtol", type=float, default=1e-6, help="toppra bisection: relative tolerance on the minimum time")
    ap.add_argument("--robot", choices=["frictionless", "default"], default="frictionless")
    args = ap.parse_args()
    args.no_toppra = args.robot == "default"
    logging.getLogger("toppra").setLevel(logging.ERROR)
    print("$ python " + " ".join(shlex.quote(a) for a in sys.argv))

    robot = frictionless() if args.robot == "frictionless" else pmc.Robot()
    print(f"robot: {robot.name}, {args.robot} (viscous damping {'0' if args.robot == 'frictionless' else 'as shipped'}), "
          f"motor peak torque {robot.motor_peak_torque} N m")
    results = {f: measure(robot, f, args) for f in args.frequency}

    print(f"\n== Summary: peak torque as run at {args.rate:g} Hz, % of motor peak; bound at {args.grid} samples")
    head = "| | " + " | ".join(f"{f:g} Hz" for f in results) + " |"
    print(head)
    print("|---" * (len(results) + 1) + "|")
    lines = [
        ("bound lambda*", lambda r: f"{100 * r['bound']:.3f}"),
        ("smooth (default settings)", lambda r: f"{100 * r['smooth']:.3f}"),
        ("smooth (no torque-rate bound)", lambda r: f"{100 * r['smooth_free']:.3f}"),
        ("optimal's own motion", lambda r: f"{100 * r['optimal']:.3f}"),
        ("bound's limit (Richardson, the two finest grids)", lambda r: f"{100 * r['limit']:.3f}"),
        ("smooth (default) vs bound", lambda r: pct(r["smooth"], r["bound"])),
        ("smooth (default) vs the bound's limit", lambda r: pct(r["smooth"], r["limit"])),
        ("smooth (no rate bound) vs bound", lambda r: pct(r["smooth_free"], r["bound"])),
        ("optimal vs its own bound", lambda r: pct(r["optimal"], r["optimal_own_bound"])),
    ]
    if not args.no_toppra:
        lines += [
            ("toppra best (ConstAccel)", lambda r: f"{100 * r['toppra_best']:.3f}"),
            ("toppra default (Spline)", lambda r: f"{100 * r['toppra_spline']:.3f}"),
            ("smooth (default) vs toppra best", lambda r: pct(r["smooth"], r["toppra_best"])),
            ("smooth (no rate bound) vs toppra best", lambda r: pct(r["smooth_free"], r["toppra_best"])),
            ("smooth (default) vs toppra spline", lambda r: pct(r["smooth"], r["toppra_spline"])),
        ]
    for label, f in lines:
        print(f"| {label} | " + " | ".join(f(r) for r in results.values()) + " |")


if __name__ == "__main__":
    main()
