"""Benchmark (a script, not a test): pmc's `smooth` program against the same program solved
through cvxpy, in one run.

    python tests/bench_smooth_vs_cvxpy.py [--knots 200 1000] [--collocation 2] [--frequency 1.0]

The program is the one of ``tests/test_smooth_cvxpy.py`` (its formulation is imported from
there): a frictionless robot, no rate bound, no speed rows, ``refine=False``, so both sides solve
one fixed convex program (``M + 1 = K * collocation + 1`` torque and cycle-time rows): pmc in its
structured form, cvxpy as a second-order cone program.

- pmc: ``Robot.smooth_problem(..., warm_start=False)``, the time of the Rust solve alone
  (``seconds``: building the program, pmc's structured interior-point solve, the exact cycle-time
  scaling and the dense check; not the path evaluation), best of ``--repeat``;
- cvxpy: the time from the path coefficients at the collocation points to the solution: the
  B-spline basis (scipy), building the cvxpy problem, cvxpy's compilation and Clarabel (a general
  conic solver, through cvxpy), best of ``--repeat``; cvxpy's own solver time is printed beside it.

The lambdas printed side by side are the check that it is the same problem.
"""

from __future__ import annotations

import argparse
import time
import warnings

import cvxpy as cp

import pmc
from test_smooth_cvxpy import cvxpy_program, frictionless


def bench(robot: pmc.Robot, cycle, knots: int, collocation: int, repeat: int) -> None:
    rust = []
    for _ in range(repeat):
        p = robot.smooth_problem(cycle, knots=knots, collocation=collocation, warm_start=False, refine=False)
        rust.append(p["seconds"])
    t_rust = min(rust)

    totals, solver, compile_ = [], [], []
    for _ in range(repeat):
        start = time.perf_counter()
        prob, _c, lam, _b0, _w = cvxpy_program(p, collocation)
        prob.solve(solver=cp.CLARABEL)
        totals.append(time.perf_counter() - start)
        solver.append(prob.solver_stats.solve_time or float("nan"))
        compile_.append(prob.compilation_time or float("nan"))
    t_cvx = min(totals)
    lam_rust, lam_cvx = p["grid_bound"], float(lam.value)
    m = knots * collocation
    print(f"K = {knots} coefficients, {m + 1} collocation points ({prob.status})")
    print(f"  pmc   (Rust, structured IPM)  {t_rust * 1e3:9.1f} ms   lambda {lam_rust:.10f} "
          f"({p['solver_iterations']} IP iterations)")
    print(f"  cvxpy (+ scipy basis, Clarabel) {t_cvx * 1e3:7.1f} ms   lambda {lam_cvx:.10f} "
          f"(compile {min(compile_) * 1e3:.1f} ms, solver {min(solver) * 1e3:.1f} ms, "
          f"{prob.solver_stats.num_iters} IP iterations)")
    print(f"  ratio cvxpy / pmc: {t_cvx / t_rust:.1f}x (cvxpy's solver alone: {min(solver) / t_rust:.1f}x); "
          f"lambdas differ by {lam_rust / lam_cvx - 1:+.2e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--knots", type=int, nargs="+", default=[200, 1000])
    ap.add_argument("--collocation", type=int, default=2)
    ap.add_argument("--frequency", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warnings.simplefilter("ignore", UserWarning)  # cvxpy's "solution may be inaccurate" is in the status line

    robot = frictionless()
    cycle = pmc.adept_cycle(args.frequency)
    print(f"Adept cycle at {args.frequency} Hz (T = {cycle.duration} s), frictionless robot, no rate bound, "
          f"refine off; best of {args.repeat}")
    for k in args.knots:
        bench(robot, cycle, k, args.collocation, args.repeat)


if __name__ == "__main__":
    main()
