"""`smooth` against an independent formulation of the same convex program with cvxpy.

``Robot.smooth_problem`` hands over the program's data (the path coefficients at the collocation
points, interpolated as the solver does) and the Rust solution. Here the same finite program is
written from the module documentation of ``pmc_ctrl::schedule::smooth`` with other tools:

- ``beta(s) = (ds/dsigma)^2`` is a periodic uniform cubic B-spline, its basis built by
  ``scipy.interpolate.BSpline`` (knots ``(i - 3)/K``, the last three coefficients wrapped onto the
  first three), not by pmc's own basis formulas;
- ``u = beta'/2``; torque rows ``|a u + b beta + c| <= lambda tau_peak`` at every collocation
  point ``s_j = j/M`` (``M = K * collocation``, both ends) and motor;
- the cycle time by the periodic trapezoid rule, ``sum_j w_j beta_j^(-1/2) <= 1`` with cvxpy's
  ``power(., -1/2)`` atom (pmc writes it with two rotated cones per point);
- ``c_i >= min_beta``; optionally the speed rows ``max_m qp_m^2 beta_j <= omega_max^2``;
- minimise ``lambda``.

The robot is frictionless (``viscous_damping = 0``, Coulomb off) and there is no rate bound, so
pmc's iterations (friction and rate linearisation) do not change the program, and ``refine=False``
keeps pmc's rows to the collocation points: both sides solve one and the same finite program.
"""

from __future__ import annotations

import re

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import quad
from scipy.interpolate import BSpline

import pmc


def frictionless() -> pmc.Robot:
    """The default robot with its viscous damping set to zero (Coulomb friction is off anyway)."""
    text = re.sub(r"(?m)^viscous_damping = .*$", "viscous_damping = 0.0", pmc.Robot().to_toml_str(), count=1)
    return pmc.Robot.from_toml_str(text)


def periodic_basis(knots: int, s: np.ndarray, nu: int = 0) -> sp.csr_matrix:
    """Values (``nu = 0``) or ``nu``-th derivatives in ``s`` of the ``knots`` periodic uniform cubic
    B-spline basis functions at ``s`` in [0, 1]: shape (len(s), knots), sparse."""
    t = np.arange(-3, knots + 4) / knots  # knots + 7 knots, knots + 3 functions on [0, 1]
    spline = BSpline(t, np.eye(knots + 3), 3, extrapolate=False)
    if nu:
        spline = spline.derivative(nu)
    full = spline(np.clip(s, 0.0, 1.0))
    full[np.abs(full) < 1e-14 * np.abs(full).max()] = 0.0
    # Periodic: functions knots, knots + 1, knots + 2 are functions 0, 1, 2 one period on.
    folded = full[:, :knots].copy()
    folded[:, :3] += full[:, knots:]
    return sp.csr_matrix(folded)


def cvxpy_program(problem: dict, collocation: int):
    """The program of ``problem`` (a ``Robot.smooth_problem`` dict) in cvxpy: ``(cp.Problem, c,
    lam, B0, weights)``."""
    k = problem["knots"]
    col = problem["collocation"]
    s = np.asarray(col["s"])
    m = k * collocation
    assert len(s) == m + 1
    assert np.allclose(s, np.arange(m + 1) / m, rtol=0, atol=1e-15)
    b0 = periodic_basis(k, s)
    b1 = periodic_basis(k, s, 1)
    a, b, g = (np.asarray(col[x]) for x in ("a", "b", "c"))
    peak = problem["tau_peak"]
    # Torque of every motor at every point: (4 (M + 1), K) @ c + const, motor-major.
    torque = sp.vstack([sp.diags(0.5 * a[:, i]) @ b1 + sp.diags(b[:, i]) @ b0 for i in range(4)]).tocsr()
    const = g.T.ravel()
    weights = np.full(m + 1, 1.0 / m)
    weights[[0, -1]] *= 0.5

    c = cp.Variable(k)
    lam = cp.Variable()
    beta = b0 @ c
    cons = [
        cp.abs(torque @ c + const) <= lam * peak,
        weights @ cp.power(beta, -0.5) <= 1.0,
        c >= problem["min_beta"],
    ]
    if problem["speed_limit"]:
        q2 = (np.asarray(col["qp"]) ** 2).max(axis=1)
        rows = q2 > 0
        cons.append(sp.diags(q2[rows] / problem["max_speed"] ** 2) @ b0[rows] @ c <= 1.0)
    return cp.Problem(cp.Minimize(lam), cons), c, lam, b0, weights


def solve_cvxpy(problem: dict, collocation: int):
    """Solve with Clarabel through cvxpy (its default tolerances, 1e-8 as pmc's; tighter ones end
    "optimal_inaccurate" on some of these programs): ``(lambda, coefficients, B0, w)``."""
    prob, c, lam, b0, weights = cvxpy_program(problem, collocation)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL, prob.status
    return float(lam.value), np.asarray(c.value), b0, weights


def exact_cycle_time(coefficients: np.ndarray) -> float:
    """``int_0^1 beta^(-1/2) ds`` of the periodic spline, by adaptive quadrature per knot span."""
    k = len(coefficients)
    t = np.arange(-3, k + 4) / k
    spline = BSpline(t, np.concatenate([coefficients, coefficients[:3]]), 3, extrapolate=False)
    return sum(
        quad(lambda x: spline(x) ** -0.5, i / k, (i + 1) / k, epsabs=1e-15, epsrel=1e-13)[0] for i in range(k)
    )


@pytest.fixture(scope="module")
def robot() -> pmc.Robot:
    return frictionless()


@pytest.fixture(scope="module")
def cycle() -> pmc.CartesianTrajectory:
    return pmc.adept_cycle(1.0)


CASES = [(200, 2, False), (200, 2, True), (100, 3, False)]


@pytest.fixture(scope="module", params=CASES, ids=[f"K{k}-col{c}-speed{int(v)}" for k, c, v in CASES])
def solved(request, robot, cycle):
    knots, collocation, speed = request.param
    problem = robot.smooth_problem(cycle, knots=knots, collocation=collocation, speed_limit=speed)
    lam, c, b0, weights = solve_cvxpy(problem, collocation)
    return problem, lam, c, b0, weights


def test_problem_is_one_fixed_program(solved):
    problem, *_ = solved
    assert problem["damping"] == 0.0 and problem["coulomb"] == 0.0
    assert problem["converged"]
    # One solve on the full knots after the coarse warm start's single solve: nothing relinearised.
    assert problem["iterations"] == 2


def test_lambda_matches_cvxpy(solved):
    problem, lam, *_ = solved
    rust = problem["grid_bound"]
    assert rust == pytest.approx(lam, rel=1e-6), f"Rust {rust!r} vs cvxpy {lam!r}: {rust / lam - 1:+.2e}"


def test_cycle_time_exact(solved):
    problem, *_ = solved
    # The returned spline is scaled to cycle time 1; checked here by independent quadrature.
    assert exact_cycle_time(np.asarray(problem["coefficients"])) == pytest.approx(1.0, abs=1e-9)


def test_coefficients_match_cvxpy(solved):
    """Compare the splines with both normalised to trapezoidal cycle time 1 (the program's own
    constraint; pmc returns its spline scaled to the exact cycle time instead). The optimum is
    unique in practice: the coefficients agree to about 1e-7 (200 knots) and 5e-6 (100 knots, 3
    collocation points per span) of the largest, so 1e-4 leaves a margin for solver tolerance."""
    problem, lam, c_cvx, b0, weights = solved
    c_rust = np.asarray(problem["coefficients"])

    def trapezoid(c):
        return float(weights @ (b0 @ c) ** -0.5)

    # The cycle-time constraint is active at cvxpy's optimum.
    assert trapezoid(c_cvx) == pytest.approx(1.0, abs=1e-7)
    c_rust = c_rust * trapezoid(c_rust) ** 2
    c_cvx = c_cvx * trapezoid(c_cvx) ** 2
    diff = np.abs(c_rust - c_cvx).max() / np.abs(c_cvx).max()
    assert diff <= 1e-4, f"largest coefficient difference {diff:.2e} of the largest coefficient"
    # And the Rust spline is optimal in the cvxpy program: its peak ratio at the collocation
    # points is cvxpy's lambda.
    col = problem["collocation"]
    b1 = periodic_basis(problem["knots"], np.asarray(col["s"]), 1)
    beta, u = b0 @ c_rust, 0.5 * (b1 @ c_rust)
    tau = np.asarray(col["a"]) * u[:, None] + np.asarray(col["b"]) * beta[:, None] + np.asarray(col["c"])
    assert np.abs(tau).max() / problem["tau_peak"] == pytest.approx(lam, rel=1e-6)
