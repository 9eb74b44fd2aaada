"""Velocity scheduling through the Python bindings, cross-checked against established packages:

- the peak finders against ``scipy.signal.find_peaks``, ``peak_prominences`` and ``peak_widths``;
- the time-scaling integrals against ``scipy.integrate.quad``;
- the optimal re-timing's torque bound against ``toppra`` (TOPP-RA, Pham & Pham 2018): at the
  bound pmc reports, toppra's minimum time along the same path equals the cycle time.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

import pmc

MOTORS = ("psi_1L", "psi_1R", "psi_2L", "psi_2R")

METHODS = ["none", "table1", "auto", "optimized", "optimal"]


@pytest.fixture(scope="module")
def cycle() -> pmc.CartesianTrajectory:
    return pmc.adept_cycle(1.0, samples=1001)


@pytest.fixture(scope="module")
def schedules(robot, cycle) -> dict[str, pmc.Schedule]:
    return {m: robot.schedule(cycle, method=m) for m in METHODS}


def torque_curves(robot: pmc.Robot, cycle: pmc.CartesianTrajectory) -> np.ndarray:
    j = robot.joint_trajectory(cycle)
    return robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd)


def smooth_random_curves(rng: np.random.Generator, count: int = 40, n: int = 2001) -> list[np.ndarray]:
    """Sums of random sinusoids, some with flat tops (clipped) and repeated values (rounded)."""
    t = np.linspace(0.0, 1.0, n)
    curves = []
    for k in range(count):
        x = sum(rng.normal() * np.sin(2 * np.pi * (rng.integers(1, 12) * t + rng.uniform())) for _ in range(6))
        if k % 4 == 1:
            x = np.minimum(x, np.quantile(x, 0.9))
        if k % 4 == 2:
            x = np.round(x, 1)
        curves.append(x)
    return curves


# --------------------------------------------------------------------------- peaks vs scipy


def assert_peaks_agree(x: np.ndarray) -> dict:
    ours = pmc.find_peaks(x)
    p, _ = scipy.signal.find_peaks(x)
    prom, lb, rb = scipy.signal.peak_prominences(x, p)
    np.testing.assert_array_equal(ours["peaks"], p)
    np.testing.assert_allclose(ours["prominences"], prom, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(ours["left_bases"], lb)
    np.testing.assert_array_equal(ours["right_bases"], rb)
    return ours


def assert_widths_agree(x: np.ndarray, peaks: dict, rng: np.random.Generator) -> int:
    """Our width at an absolute level vs scipy's ``peak_widths`` at the equivalent ``rel_height``
    (with our prominence data), for levels from the top to below the bases."""
    checked = 0
    rms = np.sqrt(np.mean(x**2))
    for i, (p, prom) in enumerate(zip(peaks["peaks"], peaks["prominences"])):
        if prom <= 0:
            continue
        data = (np.array([prom]), peaks["left_bases"][i : i + 1], peaks["right_bases"][i : i + 1])
        levels = [x[p] - prom * f for f in (0.0, 0.25, 0.5, 1.0, 1.3)] + [x[p] - prom * rng.uniform(0, 1.5)]
        if rms <= x[p]:
            levels.append(rms)
        for level in levels:
            rel = (x[p] - level) / prom
            with warnings.catch_warnings():  # rel_height = 0: "some peaks have a width of 0"
                warnings.filterwarnings("ignore", message="some peaks have a width of 0")
                _, _, left, right = scipy.signal.peak_widths(x, [p], rel_height=rel, prominence_data=data)
            ours = pmc.peak_width_at(x, int(p), float(level))
            np.testing.assert_allclose(ours, (left[0], right[0]), rtol=0, atol=1e-9 * len(x))
            checked += 1
    return checked


def test_peaks_agree_with_scipy_on_the_adept_torques(robot, cycle, rng):
    tau = torque_curves(robot, cycle)
    checked = 0
    for m in range(4):
        for x in (np.abs(tau[:, m]), tau[:, m], -tau[:, m]):
            peaks = assert_peaks_agree(x)
            assert len(peaks["peaks"]) >= 5
            checked += assert_widths_agree(x, peaks, rng)
    assert checked > 100


def test_peaks_agree_with_scipy_on_random_smooth_curves(rng):
    checked = 0
    for x in smooth_random_curves(rng):
        checked += assert_widths_agree(x, assert_peaks_agree(x), rng)
    assert checked > 500


def test_peaks_edge_cases_and_errors():
    for x in ([], [1.0], [1.0, 2.0], [0.0, 1.0, 1.0, 0.0], [3.0, 2.0, 1.0], [0.0, 2.0, 2.0, 2.0, 0.0, 1.0, 0.0]):
        assert_peaks_agree(np.array(x, dtype=float))
    peaks = pmc.find_peaks([0, 1, 0])
    assert peaks["peaks"].dtype == np.int64 and peaks["prominences"].dtype == np.float64
    with pytest.raises(ValueError, match=r"x\[1\] = NaN is not finite"):
        pmc.find_peaks([0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"x: expected shape \(N,\), got \(2, 2\)"):
        pmc.find_peaks(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"peak = 2 is not a peak of x \(find_peaks gives \[1, 3\]\)"):
        pmc.peak_width_at([0, 1, 0, 2, 0], 2, 0.5)
    with pytest.raises(ValueError, match="level = 1.5 must be finite and at most x\\[peak\\] = 1"):
        pmc.peak_width_at([0, 1, 0, 2, 0], 1, 1.5)


def test_critical_points(robot, cycle, schedules):
    tau = torque_curves(robot, cycle)
    points = pmc.critical_points(cycle.t, np.abs(tau).T, fraction=0.8)
    # The scheduler's torques come from the inverse-kinematics configuration, these from the
    # forward-kinematics one: the same to rounding.
    reference = schedules["auto"].critical_points
    assert len(points) == len(reference)
    for a, b in zip(points, reference):
        assert a.keys() == b.keys() and a["motor"] == b["motor"]
        for k in [key for key in a.keys() if key != "motor"]:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-15, err_msg=k)
    assert len(points) >= 2
    top = np.abs(tau).max()
    for c in points:
        x = np.abs(tau[:, MOTORS.index(c["motor"])])
        k = int(np.searchsorted(cycle.t, c["t"]))
        assert cycle.t[k] == c["t"] and x[k] == c["height"]
        rms = np.sqrt(np.trapezoid(x**2, cycle.t) / cycle.duration)
        assert c["rms"] == pytest.approx(rms, rel=1e-12)
        assert c["height"] > c["rms"] and c["height"] >= 0.8 * top - 1e-15
        assert c["span"][0] < c["t"] < c["span"][1]
    # One motor alone (nothing to merge across motors): each span ends where the curve crosses
    # its RMS level or, if it stays above it down to the peak's base, at the base (scipy's rule).
    alone = np.zeros((4, len(cycle.t)))
    alone[2] = np.abs(tau[:, 2])
    single = pmc.critical_points(cycle.t, alone, fraction=0.5)
    assert single and all(c["motor"] == "psi_2L" for c in single)
    peaks = pmc.find_peaks(alone[2])
    bases = cycle.t[np.concatenate([peaks["left_bases"], peaks["right_bases"]])]
    crossings = 0
    for c in single:
        for edge in c["span"]:
            value = np.interp(edge, cycle.t, alone[2])
            if value == pytest.approx(c["rms"], rel=1e-9):
                crossings += 1
            else:
                assert value > c["rms"] and np.isclose(bases, edge, rtol=0, atol=1e-15).any()
    assert crossings >= len(single)
    # Lower fractions find at least as many points; the times are sorted.
    more = pmc.critical_points(cycle.t, np.abs(tau).T, fraction=0.3)
    assert len(more) >= len(points)
    assert [c["t"] for c in more] == sorted(c["t"] for c in more)
    with pytest.raises(ValueError, match=r"curves: expected shape \(4, 1001\)"):
        pmc.critical_points(cycle.t, np.abs(tau))
    with pytest.raises(ValueError, match="fraction = 1.5 must be in"):
        pmc.critical_points(cycle.t, np.abs(tau).T, fraction=1.5)
    with pytest.raises(ValueError, match="strictly increasing"):
        pmc.critical_points(cycle.t[::-1], np.abs(tau).T)
    for bad in (-0.01, 1.5, np.nan):
        with pytest.raises(ValueError, match="min_prominence = .* must be in"):
            pmc.critical_points(cycle.t, np.abs(tau).T, min_prominence=bad)


def test_critical_points_ignore_noise_whatever_the_sampling(robot, cycle):
    """The prominence floor (``min_prominence``, default 1 % of each curve's peak-to-peak range):
    the cycle at 1001 samples and at 100,001 samples with 1e-4 N m added to every other torque
    sample (a local maximum every other sample wherever the torque changes by less per sample;
    the floor is about 3e-3 N m) give the same critical points; without the floor the noise adds
    some (three, on flanks above 80 % of the top). ``find_peaks`` keeps scipy's semantics on the
    noisy curve (every local maximum is a peak)."""
    reference = pmc.critical_points(cycle.t, np.abs(torque_curves(robot, cycle)).T)
    assert len(reference) == 4
    assert pmc.critical_points(cycle.t, np.abs(torque_curves(robot, cycle)).T, min_prominence=0.0) == reference
    fine = pmc.adept_cycle(1.0, samples=100_001)
    noisy = np.abs(torque_curves(robot, fine)).T + 1e-4 * (np.arange(len(fine.t)) % 2)
    assert_peaks_agree(noisy[0])
    assert len(pmc.find_peaks(noisy[0])["peaks"]) > 300
    assert len(pmc.critical_points(fine.t, noisy, min_prominence=0.0)) > len(reference)
    points = pmc.critical_points(fine.t, noisy)
    assert [c["motor"] for c in points] == [c["motor"] for c in reference]
    for a, b in zip(points, reference):
        assert a["t"] == pytest.approx(b["t"], abs=5e-4)
        assert a["height"] == pytest.approx(b["height"], rel=2e-3)
        assert a["span"] == pytest.approx(b["span"], abs=1e-3)
        # Above the floor: 1 % of the curve's range.
        x = noisy[MOTORS.index(a["motor"])]
        assert a["prominence"] >= 0.01 * (x.max() - x.min())


# --------------------------------------------------------------------------- time scaling


@pytest.mark.parametrize("periodic", [True, False])
def test_time_scaling_integrates_to_the_cycle_time(periodic, rng):
    cases = [(1.0, pmc.table1_regions(1.0)), (0.25, pmc.table1_regions(0.25))]
    for _ in range(6):
        period = rng.uniform(0.2, 2.0)
        regions = [(rng.uniform(0, period), rng.uniform(-0.4, 1.5), rng.uniform(0.03, 0.4) * period) for _ in range(3)]
        cases.append((period, regions))
    for period, regions in cases:
        s = pmc.TimeScaling(period, regions, periodic=periodic)
        assert s.period == period and s.periodic == periodic
        assert s.regions == [tuple(map(float, r)) for r in regions]
        points = sorted(r[0] for r in regions)
        total, _ = scipy.integrate.quad(s.c_t, 0.0, period, points=points, epsabs=1e-14, epsrel=1e-13, limit=200)
        assert total == pytest.approx(period, rel=1e-11)
        for t in rng.uniform(0, period, 5):
            part, _ = scipy.integrate.quad(s.c_t, 0.0, t, epsabs=1e-14, epsrel=1e-13, limit=200)
            assert s.new_time(t) == pytest.approx(part, rel=1e-10, abs=1e-13)
        # The normalisation is T over the integral of the raw function c = C_t / normalisation.
        raw, _ = scipy.integrate.quad(lambda t: s.c_t(t) / s.normalisation, 0.0, period, points=points, limit=200)
        assert s.normalisation == pytest.approx(period / raw, rel=1e-10)
        # The derivative against central differences.
        t = rng.uniform(0.05 * period, 0.95 * period, 20)
        h = 1e-6 * period
        np.testing.assert_allclose(s.c_t_dot(t), (s.c_t(t + h) - s.c_t(t - h)) / (2 * h), rtol=1e-6, atol=1e-6 / period)


def test_time_scaling_is_vectorised():
    s = pmc.TimeScaling(1.0, pmc.table1_regions(1.0))
    assert isinstance(s.c_t(0.3), float) and isinstance(s.new_time(1), float)
    t = np.linspace(0, 1, 12).reshape(3, 4)
    for f in (s.c_t, s.c_t_dot, s.new_time):
        out = f(t)
        assert out.shape == (3, 4)
        np.testing.assert_array_equal(out.ravel(), [f(float(v)) for v in t.ravel()])
    assert s.c_t([0.1, 0.2]).shape == (2,)
    assert s.new_time(1.0) == 1.0 and s.new_time(0.0) == 0.0
    # Periodic: C_t wraps.
    assert s.c_t(0.0) == pytest.approx(s.c_t(1.0), rel=1e-14)
    assert "TimeScaling(period=1" in repr(s)


def test_time_scaling_errors():
    with pytest.raises(ValueError, match="cycle time T = -1 s must be positive"):
        pmc.TimeScaling(-1.0, [])
    with pytest.raises(ValueError, match=r"region 1: B = 0 s must be finite, at least 1e-9"):
        pmc.TimeScaling(1.0, [(0.2, 0.5, 0.1), (0.5, 0.5, 0.0)])
    with pytest.raises(ValueError, match=r"region 0: t_i = 1.2 s is outside the cycle"):
        pmc.TimeScaling(1.0, [(1.2, 0.5, 0.1)])
    with pytest.raises(ValueError, match="time would run backwards"):
        pmc.TimeScaling(1.0, [(0.2, 0.5, 0.1), (0.6, -1.5, 0.1)])
    with pytest.raises(ValueError, match=r"regions: expected shape \(K, 3\)"):
        pmc.TimeScaling(1.0, [(0.2, 0.5)])
    s = pmc.TimeScaling(1.0, [])
    assert s.c_t(0.4) == 1.0 and s.normalisation == 1.0
    with pytest.raises(ValueError, match="t = NaN is not finite"):
        s.c_t(float("nan"))
    with pytest.raises(ValueError, match="t is not finite at flat index 1"):
        s.new_time([0.0, np.inf])
    with pytest.raises(ValueError, match="period = 0 must be positive"):
        pmc.table1_regions(0.0)


def test_retime_is_the_chain_rule(cycle):
    s = pmc.TimeScaling(1.0, pmc.table1_regions(1.0))
    new = s.retime(cycle)
    np.testing.assert_allclose(new.t, s.new_time(cycle.t), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(new.x, cycle.x)
    c = s.c_t(cycle.t)[:, None]
    np.testing.assert_allclose(new.xd, cycle.xd / c, rtol=1e-14, atol=1e-16)
    expected = cycle.xdd / c**2 - cycle.xd * s.c_t_dot(cycle.t)[:, None] / c**3
    np.testing.assert_allclose(new.xdd, expected, rtol=1e-13, atol=1e-13)
    assert new.duration == cycle.duration
    # Independent: the retimed rates are the derivatives of the retimed poses (finite differences).
    fine = s.retime(pmc.adept_cycle(1.0, samples=20001))
    fd = np.gradient(fine.x, fine.t, axis=0)
    assert np.abs(fd - fine.xd)[5:-5].max() < 1e-4 * np.abs(fine.xd).max()
    # The discrete variant agrees to discretisation error.
    disc = s.retime_discrete(pmc.adept_cycle(1.0, samples=20001))
    np.testing.assert_allclose(disc.t, fine.t, atol=1e-6)
    with pytest.raises(ValueError, match=r"trajectory spans \[0, 0.5\] s, but the scaling is for \[0, 1\] s"):
        s.retime(pmc.adept_cycle(2.0))


# --------------------------------------------------------------------------- scheduling


def test_every_method_keeps_the_cycle_time(robot, schedules, cycle):
    for m, s in schedules.items():
        assert s.method == m
        assert s.cycle_time == cycle.duration
        assert s.scheduled_cycle_time == pytest.approx(cycle.duration, abs=1e-12)
        assert s.t_after[0] == 0.0 and s.t_after[-1] == pytest.approx(cycle.duration, abs=1e-12)
        # As run: uniform at 10 kHz, before and after at the same instants.
        np.testing.assert_allclose(np.diff(s.t_after), 1e-4, rtol=1e-9)
        np.testing.assert_array_equal(s.t_before, s.t_after)
        assert (s.c_t > 0).all()
        # Poses on the path: the original cycle at each sample's original time.
        original = pmc.adept_cycle(1.0, samples=1001)
        for k in range(0, len(s.t_after), 97):
            x, _, _ = s.at(s.t_after[k])
            np.testing.assert_allclose(x, s.trajectory.x[k], atol=1e-12)
        np.testing.assert_allclose(s.trajectory.x[0], original.x[0], atol=1e-12)
        # C_t = dt/dtau: the original clock advances by the trapezoid of 1/C_t (the optimal's
        # path speed changes tenfold within a few samples after the rest points: looser there).
        dtau = np.diff(s.t_original)
        trapezoid = 0.5 * 1e-4 * (1 / s.c_t[1:] + 1 / s.c_t[:-1])
        tol = 0.5 if m == "optimal" else 1e-3
        np.testing.assert_allclose(dtau, trapezoid, rtol=tol)
        # The reported torques are the inverse dynamics of the retimed motion.
        j = s.joint_trajectory
        np.testing.assert_allclose(s.torque_after, robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd), rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(s.psi_dd_after, j.psi_dd)
        np.testing.assert_allclose(s.effort_after["peak_torque"], np.abs(s.torque_after).max(axis=0), rtol=1e-15)
        np.testing.assert_allclose(s.peak_torque_reduction, 1 - np.abs(s.torque_after).max() / np.abs(s.torque_before).max(), rtol=1e-12)
        assert (s.regions == []) == (m in ("none", "optimal"))
        assert (s.optimal_bound is None) == (m != "optimal")
    np.testing.assert_allclose(schedules["none"].c_t, 1.0)
    np.testing.assert_allclose(schedules["table1"].regions, pmc.table1_regions(1.0), rtol=1e-15)


@pytest.mark.parametrize("frequency", [1.0, 3.0])
def test_optimal_is_never_worse(robot, frequency, schedules):
    if frequency == 1.0:
        runs = schedules
    else:
        cycle = pmc.adept_cycle(frequency, samples=1001)
        runs = {m: robot.schedule(cycle, method=m) for m in METHODS}
    best = np.abs(runs["optimal"].torque_after).max()
    for m, s in runs.items():
        assert best <= np.abs(s.torque_after).max() * (1 + 2e-3), m
    assert runs["optimal"].peak_torque_reduction > 0.3
    # The bound is the optimal peak torque ratio (friction evaluated afterwards: a grid tolerance).
    opt = runs["optimal"]
    assert opt.optimal_bound * robot.motor_peak_torque == pytest.approx(best, rel=2e-3)


def test_schedule_settings(robot, cycle, schedules):
    s = robot.schedule(cycle, method="auto", auto_gain=0.5, auto_width=2.0, signal="acceleration", periodic=False)
    assert s.regions != schedules["auto"].regions
    mine = robot.schedule(cycle, method="table1", table1=[(0.5, 0.2, 0.1)])
    np.testing.assert_allclose(mine.regions, [(0.5, 0.2, 0.1)], rtol=1e-15)
    coarse = robot.schedule(cycle, method="optimal", bisection_iterations=5)
    assert coarse.optimal_bound >= schedules["optimal"].optimal_bound
    with pytest.raises(pmc.InvalidSettingError, match="unknown variant `fast`"):
        robot.schedule(cycle, method="fast")
    with pytest.raises(pmc.InvalidSettingError, match="unknown field `gain`"):
        robot.schedule(cycle, gain=1.0)
    with pytest.raises(pmc.InvalidSettingError, match="invalid type: string \"yes\", expected a boolean"):
        robot.schedule(cycle, periodic="yes")
    with pytest.raises(ValueError, match="auto_gain = -1 must be non-negative"):
        robot.schedule(cycle, auto_gain=-1.0)
    with pytest.raises(ValueError, match="unknown variant `jerk`"):
        robot.schedule(cycle, signal="jerk")
    with pytest.raises(ValueError, match="bisection_iterations = 0 must be in 1..=200"):
        robot.schedule(cycle, method="optimal", bisection_iterations=0)
    with pytest.raises(ValueError, match=r"min_prominence = 2 must be in \[0, 1\]"):
        robot.schedule(cycle, min_prominence=2.0)
    # The floor changes nothing on the cycle at 1001 samples.
    assert robot.schedule(cycle, min_prominence=0.0).regions == schedules["auto"].regions
    with pytest.raises(ValueError, match="unreachable"):
        moved = pmc.CartesianTrajectory(cycle.t, cycle.x + [0.0, 2.0, 0.0, 0.0], cycle.xd, cycle.xdd)
        robot.schedule(moved)
    assert "Schedule(method=optimal" in repr(schedules["optimal"])


def test_max_frequency(robot):
    limit = robot.frequency_limit()
    plain = robot.max_frequency(method="none")
    assert plain == pytest.approx(min(limit["peak_torque_frequency"], limit["speed_frequency"]), abs=0.011)
    assert robot.max_frequency(method="optimal") > plain + 0.1
    assert robot.max_frequency(method="none", f_max=1.0) == 1.0
    with pytest.raises(ValueError, match="tol = 0 must be positive"):
        robot.max_frequency(tol=0.0)


# --------------------------------------------------------------------------- toppra cross-check


def toppra_min_time(robot: pmc.Robot, joint: pmc.JointTrajectory, torque_limit: float, gridpoints: np.ndarray) -> float:
    """toppra's minimum time (s) to run ``joint``'s path, rest to rest, within ``|tau| <= torque_limit``.

    The path is a cubic spline through the motor angles with ``s = t / T``. toppra's seidel
    solver uses absolute thresholds (1e-10) on the constraint coefficients, which the PMC's small
    torques along a unit-length path fall below (it then reports the path uncontrollable at the
    rest points), so torques are passed in units of 1e-4 N m.
    """
    toppra = pytest.importorskip("toppra")
    import toppra.algorithm
    import toppra.constraint

    logging.getLogger("toppra").setLevel(logging.ERROR)
    unit = 1e-4
    period = joint.t[-1]
    path = toppra.SplineInterpolator(joint.t / period, joint.psi)

    def inv_dyn(q, qd, qdd):  # toppra calls it with one (dof,) row at a time
        return robot.inverse_dynamics(q, qd, qdd) / unit

    tau_lim = np.tile([-1.0, 1.0], (4, 1)) * torque_limit / unit
    pc = toppra.constraint.JointTorqueConstraint(
        inv_dyn, tau_lim, np.zeros(4), discretization_scheme=toppra.constraint.DiscretizationType.Interpolation
    )
    algo = toppra.algorithm.TOPPRA([pc], path, gridpoints=gridpoints, solver_wrapper="seidel")
    traj = algo.compute_trajectory(0, 0)
    assert traj is not None, "toppra found no parameterisation"
    return traj.duration


@pytest.mark.parametrize("frequency", [1.0, 3.0])
def test_optimal_bound_agrees_with_toppra(robot, robot_with, frequency):
    frictionless = robot_with(robot, viscous_damping=0.0)
    cycle = pmc.adept_cycle(frequency, samples=1001)
    s = frictionless.schedule(cycle, method="optimal")
    lam = s.optimal_bound
    limit = lam * frictionless.motor_peak_torque
    joint = frictionless.joint_trajectory(cycle)
    period = cycle.duration
    grid = joint.t / period
    duration = toppra_min_time(frictionless, joint, limit, grid)
    assert duration == pytest.approx(period, rel=1e-2)
    # A finer toppra grid agrees too; a 5 % lower bound cannot make the cycle time.
    assert toppra_min_time(frictionless, joint, limit, np.linspace(0, 1, 2001)) == pytest.approx(period, rel=1e-2)
    assert toppra_min_time(frictionless, joint, 0.95 * limit, grid) > 1.01 * period


@pytest.mark.parametrize("frequency", [1.0, 3.0])
def test_smooth_is_at_or_below_toppras_best(robot, robot_with, frequency):
    """`smooth` without a torque-rate bound (toppra's ``ParametrizeConstAccel`` has none either),
    as run at 20 kHz (exact motion, inverse dynamics at every instant), on the frictionless
    robot: at or below the best toppra reaches at the same cycle time (its torque limit bisected
    until its minimum time is the cycle time, 4,001 grid points, realised by
    ``ParametrizeConstAccel``, as run at 20 kHz too), and within 1.5 % of the bound on 4,001
    samples (``tests/compare_smooth_vs_toppra.py`` prints the figures)."""
    import toppra.parametrizer
    from compare_smooth_vs_toppra import as_run, toppra_as_run, toppra_best

    logging.getLogger("toppra").setLevel(logging.ERROR)
    frictionless = robot_with(robot, viscous_damping=0.0)
    cycle = pmc.adept_cycle(frequency, samples=1001)
    free = frictionless.schedule(cycle, method="smooth", relative_torque_rate_limit=None)
    smooth = as_run(frictionless, free, 20_000.0)
    fine = pmc.adept_cycle(frequency, samples=4001)
    bound = frictionless.schedule(fine, method="optimal").optimal_bound
    _, _, path, grid, sd = toppra_best(frictionless, frequency, 4001, 1e-6)
    best, duration = toppra_as_run(frictionless, toppra.parametrizer.ParametrizeConstAccel(path, grid, sd), 20_000.0)
    assert duration == pytest.approx(cycle.duration, rel=1e-6)
    assert smooth <= best, (smooth, best)
    assert bound * (1 - 5e-3) <= smooth <= 1.015 * bound, (smooth, bound)


def test_smooth_holds_as_run_and_its_motion_is_exact(robot):
    """`smooth` from Python: the cut as run, the cycle time, the default torque-rate bound (twice
    the unscheduled peak torque rate) and the motion at any instant."""
    cycle = pmc.adept_cycle(1.0, samples=1001)
    s = robot.schedule(cycle, method="smooth")
    none = robot.schedule(cycle, method="none")
    assert s.method == "smooth" and s.regions == []
    assert s.scheduled_cycle_time == cycle.duration
    assert s.peak_torque_reduction > 0.40
    rate = max(s.effort_after["peak_torque_rate"])
    assert rate <= 2.0 * max(none.effort_after["peak_torque_rate"]) * 1.02
    # The samples are the motion itself.
    for k in (0, 1234, 5000, 9999):
        x, xd, xdd = s.at(s.t_after[k])
        np.testing.assert_allclose(x, s.trajectory.x[k], atol=1e-12)
        np.testing.assert_allclose(xdd, s.trajectory.xdd[k], rtol=1e-9, atol=1e-9)
    fine = s.resample(20_000.0)
    assert len(fine.t) == 20_001 and fine.t[-1] == cycle.duration
    # Feed-forward peak at 20 kHz equals the reported one to 1 %.
    run = robot.simulate(fine, controller="feedforward", cycles=1, sample_rate=20_000.0, saturate=False)
    assert np.abs(run.tau_ff).max() == pytest.approx(max(s.effort_after["peak_torque"]), rel=1e-2)
    with pytest.raises(ValueError, match="torque_rate_limit"):
        robot.schedule(cycle, method="smooth", torque_rate_limit=-1.0)
    # The default bound is the `relative_torque_rate_limit` setting: set explicitly to its
    # default, the same schedule; None, no bound (a far higher torque rate).
    assert pmc.DEFAULT_RELATIVE_TORQUE_RATE == 2.0
    same = robot.schedule(cycle, method="smooth", relative_torque_rate_limit=pmc.DEFAULT_RELATIVE_TORQUE_RATE)
    assert same.effort_after["peak_torque_ratio"] == s.effort_after["peak_torque_ratio"]
    free = robot.schedule(cycle, method="smooth", relative_torque_rate_limit=None)
    assert max(free.effort_after["peak_torque_rate"]) > 5 * rate
    with pytest.raises(ValueError, match="relative_torque_rate_limit"):
        robot.schedule(cycle, method="smooth", relative_torque_rate_limit=0.0)
    with pytest.raises(pmc.InvalidSettingError, match="invalid type: string \"2\", expected f64"):
        robot.schedule(cycle, method="smooth", relative_torque_rate_limit="2")


def test_smooth_reports_its_rate_bound_as_run(robot):
    """`rate_bounds`: the default bound met as run on 1001 samples; on a coarse path (51
    samples) exceeded, and said so (`met` False, the rate as run and the ratio)."""
    fine = robot.schedule(pmc.adept_cycle(1.0, samples=1001), method="smooth")
    (ok,) = fine.rate_bounds
    assert isinstance(ok, pmc.RateBound)
    assert ok.bound == "torque_rate" and ok.met
    assert ok.as_run == max(fine.effort_after.peak_torque_rate)
    coarse = robot.schedule(pmc.adept_cycle(1.0, samples=51), method="smooth")
    (bad,) = coarse.rate_bounds
    assert not bad.met and bad.ratio > 1.01
    assert bad.as_run == max(coarse.effort_after.peak_torque_rate)
    assert bad.ratio == pytest.approx(bad.as_run / bad.limit, rel=1e-15)
    assert robot.schedule(pmc.adept_cycle(1.0, samples=51), method="auto").rate_bounds == []


def test_septic_time_law_has_continuous_jerk():
    q = pmc.adept_cycle(1.0, samples=20001)
    s = pmc.adept_cycle(1.0, samples=20001, time_law="septic")
    np.testing.assert_allclose(s.x[0], q.x[0], atol=1e-15)
    jerk = lambda c: np.diff(c.xdd, axis=0) / np.diff(c.t)[:, None]
    # The quintic's jerk jumps at the segment ends; the septic's changes by little per sample.
    jump = lambda c: np.abs(np.diff(jerk(c), axis=0)).max() / np.abs(jerk(c)).max()
    assert jump(s) < 0.2 * jump(q)
    with pytest.raises(ValueError, match="time_law"):
        pmc.adept_cycle(1.0, time_law="cubic")


def test_every_schedule_key_of_the_scenario_is_a_keyword(robot):
    """Python and the scenario's [schedule] table are one settings type: every TOML key (with
    its default value) is accepted as a keyword, nested [schedule.smooth] as a dict, and the
    default-valued call gives the default schedule."""
    table = pmc.Scenario.from_dict(
        {"trajectory": {"kind": "adept", "frequency": 1.0}, "schedule": {"method": "none"}}
    ).to_dict()["schedule"]
    table.pop("max_frequency")  # the scenario's, not the scheduler's
    assert {"method", "sample_rate", "smooth", "max_speedup", "periodic"} <= set(table)
    cycle = pmc.adept_cycle(1.0, samples=101)
    method = table.pop("method")
    plain = robot.schedule(cycle, method=method)
    for key, value in table.items():
        s = robot.schedule(cycle, method=method, **{key: value})
        np.testing.assert_array_equal(s.torque_after, plain.torque_after, err_msg=key)
    for key, value in table["smooth"].items():
        robot.schedule(cycle, method=method, smooth={key: value})


def test_smooth_rms_torque_limit(robot):
    # At 3 Hz `smooth` runs a motor over its rated (RMS) torque; with `rms_torque_limit` (a key
    # of [schedule.smooth], flat here) the RMS torque as run and in the feed-forward simulation
    # at 20 kHz is within 1 % of rated, and the peak is no lower than without the limit.
    cycle = pmc.adept_cycle(3.0, samples=1001)
    rated = robot.motor_rated_torque
    free = robot.schedule(cycle, method="smooth")
    limited = robot.schedule(cycle, method="smooth", rms_torque_limit=True)
    assert max(free.effort_after["rms_torque"]) > 1.01 * rated
    assert max(limited.effort_after["rms_torque"]) <= 1.01 * rated
    assert limited.effort_after["peak_torque_ratio"] >= free.effort_after["peak_torque_ratio"] * (1 - 1e-3)
    run = robot.simulate(
        limited.resample(20_000.0), controller="feedforward", cycles=1, sample_rate=20_000.0, saturate=False
    )
    assert np.sqrt((run.tau_ff**2).mean(axis=0)).max() <= 1.01 * rated
    with pytest.raises(pmc.InvalidSettingError, match="invalid type"):
        robot.schedule(cycle, method="smooth", rms_torque_limit="yes")


def test_smooth_rms_objective(robot):
    # `objective="rms_torque"`: the lowest RMS torque at the cycle time, every motor within its
    # peak torque. At 3 Hz every other method runs a motor over its rated torque; this one is
    # within it, as run and in the feed-forward simulation at 20 kHz (its own RMS computed here
    # from the simulated torques), and its RMS is the lowest of all the methods.
    cycle = pmc.adept_cycle(3.0, samples=1001)
    rated = robot.motor_rated_torque
    rms = robot.schedule(cycle, method="smooth", objective="rms_torque")
    ours = max(rms.effort_after["rms_torque"])
    assert ours <= rated
    assert rms.effort_after["peak_torque_ratio"] <= 1.0
    for method in ("none", "auto", "optimal", "smooth"):
        other = robot.schedule(cycle, method=method)
        assert ours < max(other.effort_after["rms_torque"]), method
    run = robot.simulate(
        rms.resample(20_000.0), controller="feedforward", cycles=1, sample_rate=20_000.0, saturate=False
    )
    simulated = np.sqrt((run.tau_ff[:-1] ** 2).mean(axis=0)).max()
    assert simulated == pytest.approx(ours, rel=2e-3)
    assert np.abs(run.tau_ff).max() <= robot.motor_peak_torque * (1 + 1e-3)
    with pytest.raises(pmc.InvalidSettingError, match="objective"):
        robot.schedule(cycle, method="smooth", objective="thermal")
    with pytest.raises(ValueError, match="rms_torque_limit"):
        robot.schedule(cycle, method="smooth", objective="rms_torque", rms_torque_limit=True)
    # Beyond the peak torque's reach: infeasible, naming where.
    with pytest.raises(pmc.InfeasibleScheduleError, match="peak torque"):
        robot.schedule(pmc.adept_cycle(6.0, samples=1001), method="smooth", objective="rms_torque")


def test_rms_objective_raises_the_continuous_duty_frequency(robot):
    # The highest frequency per limit, scheduled at every trial: with the RMS objective the
    # motors stay within their rating up to at least 3.1 Hz, against 2.78 Hz unscheduled (which
    # equals the unscheduled search of `frequency_limit`).
    plain = robot.frequency_limits(samples=401)
    rms = robot.frequency_limits(method="smooth", samples=401, objective="rms_torque")
    assert plain.rms_torque_frequency == pytest.approx(robot.frequency_limit(samples=401).rms_torque_frequency, abs=0.011)
    assert plain.binding == rms.binding == "rms_torque"
    assert rms.rms_torque_frequency >= 3.1 > plain.rms_torque_frequency
    assert rms.frequency == rms.rms_torque_frequency
