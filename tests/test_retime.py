"""``pmc.retime`` on any robot, checked from outside pmc:

- on a UR5 (example-robot-data's URDF, Pinocchio's ``rnea``): the optimal bound is certified by
  toppra (its minimum time with the torque limits scaled by the bound is the duration), and
  every limit holds on a dense time grid of the motion, evaluated with ``rnea`` directly;
- on a two-joint arm whose dynamics this file writes in numpy, the figures pmc reports equal the
  test's own, computed on the motion ``Retiming.sample`` returns, and that motion is its own
  derivative;
- a callable that raises, returns the wrong shape or NaN, and infeasible limits, get ``pmc``
  errors naming the sample or grid point; batched calls and a, b, c given agree with per-sample
  calls; Ctrl-C stops a long call.
"""

from __future__ import annotations

import importlib.metadata
import inspect
import logging
import os
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import toppra
import toppra.algorithm
import toppra.constraint

import pmc

G = 9.81
LATENCY = 2.0  # s, as tests/test_interrupt.py


# --- the UR5 -------------------------------------------------------------------------------------


def ur5_urdf() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        if str(f).endswith("robots/ur_description/urdf/ur5_robot.urdf"):
            return Path(dist.locate_file(f))
    raise FileNotFoundError("ur5_robot.urdf")


@pytest.fixture(scope="module")
def ur5():
    model = pin.buildModelFromUrdf(str(ur5_urdf()))
    return model, model.createData()


def pick_and_place(samples: int = 801):
    pick = np.array([-0.8, -1.3, 1.9, -2.17, -1.57, 0.0])
    lift = np.array([0.0, -1.75, 1.45, -1.27, -1.57, 0.8])
    place = np.array([0.8, -1.3, 1.9, -2.17, -1.57, 1.6])
    s = np.linspace(0.0, 1.0, samples)
    ctrl = 2.0 * lift - 0.5 * (pick + place)
    w = s[:, None]
    return s, (1 - w) ** 2 * pick + 2 * w * (1 - w) * ctrl + w**2 * place


def toppra_min_time(model, data, s, q, tau_limit, vel_limit, acc_limit, grid) -> float:
    logging.getLogger("toppra").setLevel(logging.ERROR)
    cons = [
        toppra.constraint.JointTorqueConstraint(
            lambda q_, v, a: pin.rnea(model, data, q_, v, a),
            np.column_stack([-tau_limit, tau_limit]),
            np.zeros(model.nv),
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
        ),
        toppra.constraint.JointVelocityConstraint(np.column_stack([-vel_limit, vel_limit])),
        toppra.constraint.JointAccelerationConstraint(
            np.column_stack([-acc_limit, acc_limit]),
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
        ),
    ]
    path = toppra.SplineInterpolator(s, q)
    traj = toppra.algorithm.TOPPRA(cons, path, gridpoints=grid, solver_wrapper="seidel").compute_trajectory(0, 0)
    return float(traj.duration)


DURATION = 1.0
ACC = 20.0  # rad/s^2: binds on two joints


@pytest.fixture(scope="module")
def ur5_optimal(ur5):
    model, data = ur5
    s, q = pick_and_place()
    r = pmc.retime(
        s,
        q,
        DURATION,
        lambda q_, v, a: pin.rnea(model, data, q_, v, a),
        torque_limit=model.effortLimit,
        velocity_limit=model.velocityLimit,
        acceleration_limit=ACC,
        method="optimal",
    )
    return s, q, r


def test_optimal_bound_is_certified_by_toppra(ur5, ur5_optimal):
    model, data = ur5
    s, q, r = ur5_optimal
    assert r.method == "optimal" and 0.1 < r.bound < 1.0
    # toppra's minimum time with every torque limit scaled by pmc's bound, the same speed and
    # acceleration limits, is the duration.
    grid = np.linspace(0.0, 1.0, 1001)
    tau = r.bound * np.asarray(model.effortLimit)
    acc = np.full(6, ACC)
    t = toppra_min_time(model, data, s, q, tau, np.asarray(model.velocityLimit), acc, grid)
    assert t == pytest.approx(DURATION, rel=1e-2)
    # Any lower bound: toppra needs longer.
    assert toppra_min_time(model, data, s, q, 0.97 * tau, np.asarray(model.velocityLimit), acc, grid) > DURATION * 1.001
    # The acceleration limit binds.
    assert abs(r.margins["acceleration"]).min() < 1e-2


def test_every_limit_holds_as_run_with_rnea(ur5, ur5_optimal):
    model, data = ur5
    _, q0, r = ur5_optimal
    t, q, qd, qdd = r.sample(5000.0)
    assert t[0] == 0.0 and t[-1] == DURATION and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(q[0], q0[0], atol=1e-12)
    np.testing.assert_allclose(q[-1], q0[-1], atol=1e-12)
    tau = np.array([pin.rnea(model, data, *row) for row in zip(q, qd, qdd)])
    ratio = np.abs(tau) / np.asarray(model.effortLimit)
    # The bound as run, to the core's tolerance between grid points (2e-3), and the limits: the
    # core holds the speed and acceleration at its grid points and checks only the torque
    # between them, where they are over by at most 1e-3 and 1 % (1.7e-5 and 3e-6 measured at 801
    # samples, 2.6e-4 and 5e-5 at 201).
    assert ratio.max() <= r.bound * (1 + 3e-3)
    assert ratio.max() >= r.bound * (1 - 1e-2)
    assert np.all(np.abs(qd) <= np.asarray(model.velocityLimit) * (1 + 1e-3))
    assert np.all(np.abs(qdd) <= ACC * (1 + 1e-2))
    # Rest to rest.
    assert np.abs(qd[[0, -1]]).max() < 1e-9
    # pmc's own figures are these, on its 1 kHz grid.
    np.testing.assert_allclose(r.peak_ratio, ratio.max(), rtol=2e-3)
    np.testing.assert_allclose(r.peak_speed, np.abs(qd).max(axis=0), rtol=2e-3, atol=1e-9)


def toppra_sd(model, data, s, q, tau_limit, vel_limit, duration, grid):
    logging.getLogger("toppra").setLevel(logging.ERROR)
    cons = [
        toppra.constraint.JointTorqueConstraint(
            lambda q_, v, a: pin.rnea(model, data, q_, v, a),
            np.column_stack([-tau_limit, tau_limit]),
            np.zeros(model.nv),
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
        ),
        toppra.constraint.JointVelocityConstraint(np.column_stack([-vel_limit, vel_limit])),
    ]
    algo = toppra.algorithm.TOPPRAsd(cons, toppra.SplineInterpolator(s, q), gridpoints=grid, solver_wrapper="seidel")
    algo.set_desired_duration(duration)
    return algo.compute_trajectory(0, 0)


def peak_ratio_with_rnea(model, data, q, qd, qdd) -> float:
    tau = np.array([pin.rnea(model, data, *row) for row in zip(q, qd, qdd)])
    return float((np.abs(tau) / np.asarray(model.effortLimit)).max())


def test_smooth_peak_as_run_is_at_or_below_toppra_sd(ur5, ur5_optimal):
    model, data = ur5
    s, q, best = ur5_optimal
    limits = dict(torque_limit=model.effortLimit, velocity_limit=model.velocityLimit)
    sm = pmc.retime(s, q, DURATION, lambda q_, v, a: pin.rnea(model, data, q_, v, a), method="smooth", **limits)
    assert sm.method == "smooth"
    t, qs, qd, qdd = sm.sample(2000.0)
    peak = peak_ratio_with_rnea(model, data, qs, qd, qdd)
    traj = toppra_sd(model, data, s, q, np.asarray(model.effortLimit), np.asarray(model.velocityLimit), DURATION, s)
    assert traj.duration == pytest.approx(DURATION, rel=1e-3)
    ts = np.linspace(0.0, traj.duration, 2001)
    peak_toppra = peak_ratio_with_rnea(model, data, traj(ts), traj(ts, 1), traj(ts, 2))
    assert peak <= peak_toppra
    # Its bound is optimal's (without the acceleration limit), and it is not below it by more
    # than optimal's grid error (first order in the spacing: 0.11 % at 801 samples).
    opt = pmc.retime(s, q, DURATION, lambda q_, v, a: pin.rnea(model, data, q_, v, a), method="optimal", **limits)
    assert sm.bound == opt.bound
    assert peak >= opt.bound * (1 - 2e-3)
    np.testing.assert_allclose(sm.peak_ratio, peak, rtol=2e-3)
    assert np.abs(qd).max(axis=0).max() <= 3.2 * (1 + 1e-2)
    np.testing.assert_allclose(qs[-1], q[-1], atol=1e-9)


def test_optimal_is_below_the_quintic_and_toppra_sd(ur5, ur5_optimal):
    model, data = ur5
    s, q, r = ur5_optimal
    f = lambda q_, v, a: pin.rnea(model, data, q_, v, a)  # noqa: E731
    none = pmc.retime(s, q, DURATION, f, method="none", torque_limit=model.effortLimit)
    assert none.bound is None and none.distance_from_bound is None
    assert r.peak_ratio < none.peak_ratio
    assert r.distance_from_bound == pytest.approx(r.peak_ratio / r.bound - 1)


# --- a two-joint arm written here -----------------------------------------------------------------

M1, M2, L1, L2 = 2.0, 1.3, 0.5, 0.4


def arm_torque(q, qd, qdd):
    """Point masses at the link ends, angles from the horizontal, vertical plane: (..., 2)."""
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    m11 = (M1 + M2) * L1**2 + M2 * L2**2 + 2 * M2 * L1 * L2 * c2
    m12 = M2 * L2**2 + M2 * L1 * L2 * c2
    m22 = M2 * L2**2
    h = M2 * L1 * L2 * s2
    cor = np.stack([-h * (2 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2), h * qd[..., 0] ** 2], axis=-1)
    c12 = np.cos(q[..., 0] + q[..., 1])
    g = np.stack([(M1 + M2) * G * L1 * np.cos(q[..., 0]) + M2 * G * L2 * c12, M2 * G * L2 * c12], axis=-1)
    acc = np.stack([m11 * qdd[..., 0] + m12 * qdd[..., 1], m12 * qdd[..., 0] + m22 * qdd[..., 1]], axis=-1)
    return acc + cor + g


def arm_path(samples: int = 121):
    s = np.linspace(0.0, 1.0, samples)
    q = np.column_stack([-0.4 + 1.6 * s - 0.3 * np.sin(np.pi * s), 0.9 - 1.4 * s + 0.5 * s**2])
    return s, q


ARM_LIMITS = dict(
    torque_limit=[40.0, 12.0],
    velocity_limit=[8.0, 8.0],
    acceleration_limit=[60.0, 80.0],
    torque_rate_limit=[2000.0, 800.0],
    viscous_friction=[0.1, 0.05],
    coulomb_friction=[0.3, 0.2],
)


def dwell_path(samples: int = 121):
    """A pick with a dwell: the arm moves, stays (q constant over the middle fifth of the
    samples) and moves on, turning sharply into and out of the dwell."""
    s = np.linspace(0.0, 1.0, samples)
    u = np.where(s < 0.4, s / 0.8, np.where(s > 0.6, (s - 0.2) / 0.8, 0.5))
    return s, np.column_stack([-0.4 + 1.6 * u, 0.9 - 1.4 * u])


def test_smooth_holds_as_run_through_a_dwell():
    # The sharp turns into and out of the dwell lie between the points of the quintic law's
    # uniform grid, where path dynamics sampled there alone would not see them (the motion
    # would run at many times the torque limit). On the knot grid smooth's figures are what
    # runs (the test's own measurement at 20 kHz), within a few percent of the bound.
    s, q = dwell_path()
    limit = np.array([40.0, 12.0])
    r = pmc.retime(s, q, 1.0, arm_torque, torque_limit=limit)
    t, qs, qd, qdd = r.sample(20_000.0)
    peak = (np.abs(arm_torque(qs, qd, qdd)) / limit).max()
    none = pmc.retime(s, q, 1.0, arm_torque, torque_limit=limit, method="none")
    assert none.peak_ratio > 30.0
    assert peak == pytest.approx(r.peak_ratio, rel=1e-3)
    assert r.bound <= peak <= 1.06 * r.bound, (peak, r.bound)
    assert peak < 1.0


@pytest.mark.parametrize("method", ["optimal", "none"])
def test_reported_figures_are_the_tests_own(method):
    s, q = arm_path()
    duration = 0.7
    r = pmc.retime(s, q, duration, arm_torque, method=method, check_rate=2000.0, **ARM_LIMITS)
    t, qs, qd, qdd = r.sample(2000.0)
    assert len(t) == r.check_points
    tau = arm_torque(qs, qd, qdd)
    tau += np.array([0.1, 0.05]) * qd + np.array([0.3, 0.2]) * np.tanh(qd / 0.05)
    peak = np.abs(tau).max(axis=0)
    np.testing.assert_allclose(r.peak_torque, peak, rtol=1e-9)
    np.testing.assert_allclose(r.torque_ratio, peak / [40.0, 12.0], rtol=1e-9)
    np.testing.assert_allclose(r.rms_torque, np.sqrt(np.trapezoid(tau**2, t, axis=0) / duration), rtol=1e-9)
    np.testing.assert_allclose(r.peak_speed, np.abs(qd).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(r.peak_acceleration, np.abs(qdd).max(axis=0), rtol=1e-12)
    rate = (np.abs(np.diff(tau, axis=0)) / np.diff(t)[:, None]).max(axis=0)
    np.testing.assert_allclose(r.peak_torque_rate, rate, rtol=1e-9)
    np.testing.assert_allclose(r.margins["torque"], 1 - peak / [40.0, 12.0], rtol=1e-9)
    np.testing.assert_allclose(r.margins["velocity"], 1 - r.peak_speed / 8.0, rtol=1e-12)
    np.testing.assert_allclose(r.margins["torque_rate"], 1 - rate / [2000.0, 800.0], rtol=1e-9)
    # The motion is its own derivative (exact evaluation, not interpolated samples): central
    # differences of q and qd at times between the knots.
    tm = np.linspace(0.013, duration - 0.013, 37)
    h = 1e-6
    q0, v0, a0 = r.at(tm)
    qp, vp, _ = r.at(tm + h)
    qm, vm, _ = r.at(tm - h)
    np.testing.assert_allclose(v0, (qp - qm) / (2 * h), atol=1e-5)
    np.testing.assert_allclose(a0, (vp - vm) / (2 * h), atol=5e-3 * np.abs(a0).max())
    # One time gives (n,) arrays, the path's ends at 0 and the duration.
    q_end, v_end, _ = r.at(duration)
    assert q_end.shape == (2,)
    np.testing.assert_allclose(q_end, q[-1], atol=1e-12)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-9)
    if method == "optimal":
        assert r.peak_ratio <= r.bound * (1 + 3e-3)


def test_vectorized_and_coefficients_agree_with_per_sample():
    s, q = arm_path()
    limits = dict(torque_limit=[40.0, 12.0], velocity_limit=8.0, method="optimal")
    per = pmc.retime(s, q, 0.7, arm_torque, **limits)
    batched = []

    def batch(q_, v, a):
        assert q_.ndim == 2 and q_.shape[1] == 2
        batched.append(q_.shape[0])
        return arm_torque(q_, v, a)

    vec = pmc.retime(s, q, 0.7, batch, vectorized=True, **limits)
    # Three calls for the coefficients (on a grid 4x finer than the samples), one as run.
    assert batched[:3] == [4 * (len(s) - 1) + 1] * 3 and len(batched) == 4
    assert vec.bound == pytest.approx(per.bound, rel=1e-4)
    np.testing.assert_allclose(vec.peak_torque, per.peak_torque, rtol=1e-3)
    # TOPP-RA's coefficients in s, from the test's own spline derivatives (scipy's not-a-knot
    # cubic spline: pmc's), at the samples.
    from scipy.interpolate import CubicSpline

    sp = CubicSpline(s, q)
    qs, qss = sp(s, 1), sp(s, 2)
    c = arm_torque(q, 0 * q, 0 * q)
    a = arm_torque(q, 0 * q, qs) - c
    b = arm_torque(q, qs, qss) - c
    coef = pmc.retime(s, q, 0.7, a=a, b=b, c=c, **limits)
    assert coef.bound == pytest.approx(per.bound, rel=2e-3)


def test_the_default_method_is_smooth_with_optimals_bound():
    s, q = arm_path()
    limits = dict(torque_limit=[40.0, 12.0], velocity_limit=8.0)
    default = pmc.retime(s, q, 0.7, arm_torque, **limits)
    # The signature shows the default the call takes.
    assert inspect.signature(pmc.retime).parameters["method"].default == default.method == "smooth"
    opt = pmc.retime(s, q, 0.7, arm_torque, method="optimal", **limits)
    assert default.bound is not None and default.bound == opt.bound


def test_periodic_path_keeps_its_uniform_timing():
    s = np.linspace(0.0, 2.0, 81)  # times (s), normalised by pmc
    q = np.column_stack([0.3 * np.sin(np.pi * s), 0.5 - 0.2 * np.cos(np.pi * s)])
    r = pmc.retime(s, q, 2.0, arm_torque, periodic=True, method="none", torque_limit=[40.0, 12.0])
    q0, v0, _ = r.at(0.0)
    q1, v1, _ = r.at(2.0)
    np.testing.assert_allclose(q0, q1, atol=1e-12)
    np.testing.assert_allclose(v0, v1, atol=1e-9)
    # The uniform timing: the samples' own times.
    np.testing.assert_allclose(r.at(s)[0], q, atol=1e-12)
    np.testing.assert_allclose(v0, [0.3 * np.pi, 0.0], rtol=2e-3, atol=1e-4)


# --- errors ---------------------------------------------------------------------------------------


def test_a_callable_that_raises_is_chained_and_named():
    s, q = arm_path()

    def f(q_, v, a):
        if q_[0] > 0.5:
            raise RuntimeError("model lookup failed")
        return arm_torque(q_, v, a)

    with pytest.raises(pmc.InvalidSettingError, match=r"sample \d+ \(s = 0\.\d+\).*RuntimeError: model lookup failed") as e:
        pmc.retime(s, q, 0.7, f, torque_limit=[40.0, 12.0])
    assert isinstance(e.value.__cause__, RuntimeError)
    # The named sample is where q[0] first passes 0.5.
    k = int(str(e.value).split("sample ")[1].split(" ")[0])
    assert q[k, 0] <= 0.5 < q[k + 1, 0] or q[k, 0] > 0.5 >= q[k - 1, 0] or abs(q[k, 0] - 0.5) < 0.05


@pytest.mark.parametrize(
    "bad, match",
    [
        (lambda q_, v, a: np.zeros(3), r"sample 0 .*returned shape \(3,\), expected \(2,\)"),
        (lambda q_, v, a: np.array([np.nan, 0.0]), r"sample 0 .*tau\[0\] = NaN"),
        (lambda q_, v, a: "x", r"sample 0 .*inverse_dynamics's result"),
    ],
)
def test_a_callable_with_a_bad_result_is_named(bad, match):
    s, q = arm_path()
    with pytest.raises(pmc.InvalidSettingError, match=match):
        pmc.retime(s, q, 0.7, bad, torque_limit=[40.0, 12.0])


def test_a_batched_callable_with_nan_names_the_sample():
    s, q = arm_path()

    def f(q_, v, a):
        tau = arm_torque(q_, v, a)
        tau[37, 1] = np.inf
        return tau

    # Row 37 of the grid 4x finer than the samples: sample 9.
    with pytest.raises(pmc.InvalidSettingError, match=r"sample 9 \(s = 0\.077\d*\).*tau\[1\] = inf"):
        pmc.retime(s, q, 0.7, f, vectorized=True, torque_limit=[40.0, 12.0])


def test_infeasible_limits_name_the_grid_point():
    s, q = arm_path()
    with pytest.raises(pmc.InfeasibleScheduleError, match=r"infeasible at grid point \d+ \(s = "):
        pmc.retime(s, q, 0.7, arm_torque, torque_limit=[40.0, 12.0], velocity_limit=0.5)


def test_bad_arguments():
    s, q = arm_path()
    with pytest.raises(pmc.InvalidSettingError, match=r"method = \"fast\": must be one of \[\"optimal\", \"smooth\", \"none\"\]"):
        pmc.retime(s, q, 0.7, arm_torque, torque_limit=40.0, method="fast")
    with pytest.raises(pmc.InvalidSettingError, match=r"acceleration_limit\[0\]"):
        pmc.retime(s, q, 0.7, arm_torque, torque_limit=40.0, acceleration_limit=[-9.0, 9.0], method="smooth")
    with pytest.raises(pmc.InvalidSettingError, match="either inverse_dynamics"):
        pmc.retime(s, q, 0.7, torque_limit=40.0)
    with pytest.raises(pmc.InvalidSettingError, match=r"torque_limit\[1\]"):
        pmc.retime(s, q, 0.7, arm_torque, torque_limit=[40.0, -1.0])
    with pytest.raises(pmc.InvalidSettingError, match="duration"):
        pmc.retime(s, q, 0.0, arm_torque, torque_limit=40.0)
    with pytest.raises(pmc.InvalidSettingError, match=r"a: expected shape \(121, 2\)"):
        pmc.retime(s, q, 0.7, a=q[:5], b=q, c=q, torque_limit=40.0)


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_ctrl_c_stops_a_long_call(sigint_after):
    # 40001 samples, a Python callable three times per point at every grid point, midpoint and
    # checkpoint: 24 s if not interrupted (measured on 2 cores).
    s = np.linspace(0.0, 1.0, 40001)
    q = np.column_stack([0.2 + 1.1 * s, 0.4 - 0.9 * s**2])
    sent = sigint_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        pmc.retime(s, q, 0.7, arm_torque, torque_limit=[40.0, 12.0], method="optimal")
    latency = time.monotonic() - sent.sent_at
    assert latency < LATENCY, f"stopped {latency:.3f} s after SIGINT"
    # The next call runs normally.
    s, q = arm_path()
    assert pmc.retime(s, q, 0.7, arm_torque, torque_limit=[40.0, 12.0]).bound > 0


def test_rms_objective_has_the_lowest_rms_torque_with_rnea(ur5, ur5_optimal):
    # `objective="rms_torque"`: the lowest RMS torque against the joints' ratings, every joint
    # within its peak torque, measured here with Pinocchio's own rnea on a 2 kHz time grid.
    model, data = ur5
    s, q, _ = ur5_optimal
    rated = np.asarray(model.effortLimit) / 4.0
    limits = dict(torque_limit=model.effortLimit, velocity_limit=model.velocityLimit)
    rnea = lambda q_, v, a: pin.rnea(model, data, q_, v, a)  # noqa: E731

    def as_run(r):
        t, qs, qd, qdd = r.sample(2000.0)
        tau = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(qs, qd, qdd)])
        rms = np.sqrt(np.trapezoid(tau**2, t, axis=0) / DURATION)
        return (rms / rated).max(), (np.abs(tau) / np.asarray(model.effortLimit)).max(), rms

    rms = pmc.retime(
        s, q, DURATION, rnea, method="smooth", objective="rms_torque", rms_torque_limit=rated, check_rate=2000.0, **limits
    )
    ours, peak, per_joint = as_run(rms)
    assert rms.bound is None
    assert peak <= 1.0
    np.testing.assert_allclose(rms.rms_torque, per_joint, rtol=1e-9)
    np.testing.assert_allclose(rms.margins["rms_torque"], 1.0 - rms.rms_torque / rated, rtol=1e-12)
    for method in ("none", "optimal", "smooth"):
        other = pmc.retime(s, q, DURATION, rnea, method=method, **limits)
        assert ours < as_run(other)[0], method
    with pytest.raises(pmc.InvalidSettingError, match="objective"):
        pmc.retime(s, q, DURATION, rnea, method="smooth", objective="thermal", rms_torque_limit=rated, **limits)
    with pytest.raises(pmc.InvalidSettingError, match="rms_torque_limit"):
        pmc.retime(s, q, DURATION, rnea, method="smooth", objective="rms_torque", **limits)


def test_smooth_keeps_the_acceleration_limit_with_rnea(ur5, ur5_optimal):
    # `smooth` with the acceleration limit that binds `optimal` on two joints: every joint within
    # it and within its torque and speed limits as run (Pinocchio's rnea on a 2 kHz time grid),
    # its peak no lower than without the limit.
    model, data = ur5
    s, q, best = ur5_optimal
    rnea = lambda q_, v, a: pin.rnea(model, data, q_, v, a)  # noqa: E731
    limits = dict(torque_limit=model.effortLimit, velocity_limit=model.velocityLimit)
    free = pmc.retime(s, q, DURATION, rnea, method="smooth", **limits)
    assert free.peak_acceleration.max() > ACC
    sm = pmc.retime(s, q, DURATION, rnea, method="smooth", acceleration_limit=ACC, **limits)
    t, qs, qd, qdd = sm.sample(2000.0)
    assert np.abs(qdd).max() <= ACC * (1 + 3e-3)
    assert np.abs(qd).max(axis=0).max() <= np.asarray(model.velocityLimit).min() * (1 + 1e-2) or (
        np.abs(qd) <= np.asarray(model.velocityLimit) * (1 + 1e-2)
    ).all()
    peak = peak_ratio_with_rnea(model, data, qs, qd, qdd)
    assert peak >= free.peak_ratio * (1 - 1e-3)
    assert peak >= best.bound * (1 - 2e-3)
    assert sm.margins["acceleration"].min() >= -3e-3


# --- a cycle moving through its seam --------------------------------------------------------------


def test_a_cycle_moving_at_its_seam_is_bounded_at_or_below_smooth():
    """A single inertia ``J`` on ``q = A sin(2 pi t / T)``, run over and over (``periodic=True``):
    ``optimal`` keeps the path speed across the seam, its bound the periodic bang-bang
    ``32 A J / T^2`` (between the turning points, ``2A`` in ``T/2`` each), at or below the peak
    that ``smooth`` (within a torque rate) reaches as run, and ``smooth`` reports the same bound.
    From and to rest (``periodic=False``) the bound is ``(4 + 2 sqrt 2)^2 A J / T^2``."""
    j, amp, duration = 0.02, 0.5, 0.5
    t = np.linspace(0.0, duration, 401)
    q = (amp * np.sin(2 * np.pi * t / duration))[:, None]

    def inertia(q_, qd, qdd):
        return j * np.asarray(qdd)

    common = dict(torque_limit=[1.0], check_rate=20000.0)
    opt = pmc.retime(t, q, duration, inertia, periodic=True, method="optimal", **common)
    smooth = pmc.retime(
        t, q, duration, inertia, periodic=True, method="smooth", torque_rate_limit=[60.0], **common
    )
    rest = pmc.retime(t, q, duration, inertia, periodic=False, method="optimal", **common)
    assert opt.bound == pytest.approx(32 * amp * j / duration**2, rel=1e-2)
    assert rest.bound == pytest.approx((4 + 2 * np.sqrt(2)) ** 2 * amp * j / duration**2, rel=1e-2)
    assert smooth.bound == pytest.approx(opt.bound, rel=1e-12)
    assert opt.bound <= smooth.peak_ratio < rest.bound
    # The motion passes the seam at speed, the same at 0 and at the duration.
    _, v0, _ = opt.at(0.0)
    _, v1, _ = opt.at(duration)
    np.testing.assert_allclose(v0, v1, rtol=1e-6)
    assert abs(v0[0]) > 1.0
    assert opt.peak_ratio <= opt.bound * (1 + 3e-3)


def test_a_dwell_is_path_at_rest_that_retiming_shortens():
    """A move that rests over the middle fifth of its path (q constant there, cosine blends in
    and out): the torque there does not depend on how fast the re-timing crosses it, so both
    methods move time out of the dwell (the time within 0.1 mrad of its pose cut to under a
    third); in its stillest part (within 1e-9 rad) optimal down to its speed cap (a tenth),
    smooth further, ending below optimal's bound (docs/retime.md). Measured on the motion as
    run at 20 kHz by the test's own dynamics."""
    s = np.linspace(0.0, 1.0, 201)
    blend = lambda x: 0.25 * (1 - np.cos(np.pi * x / 0.4))  # noqa: E731
    u = np.where(s < 0.4, blend(s), np.where(s > 0.6, 0.5 + blend(s - 0.6), 0.5))
    q = np.column_stack([-0.4 + 1.6 * u, 0.9 - 1.4 * u])
    limit = np.array([40.0, 12.0])
    figures, within = {}, {}
    for method in ("none", "optimal", "smooth"):
        r = pmc.retime(s, q, 1.0, arm_torque, torque_limit=limit, method=method)
        t, qs, qd, qdd = r.sample(20_000.0)
        near = np.abs(qs - q[100]).max(axis=1)
        dwell = (near < 1e-9).sum() / 20_000.0
        figures[method] = (r, (np.abs(arm_torque(qs, qd, qdd)) / limit).max(), dwell)
        within[method] = (near < 1e-4).sum() / 20_000.0
    (_, _, original), (best, best_run, cut), (smooth, smooth_run, smooth_dwell) = figures.values()
    assert within["optimal"] < within["none"] / 3 and within["smooth"] < within["none"] / 3
    assert 0.06 < original < 0.075
    assert cut == pytest.approx(original / 10, rel=0.05)
    assert smooth_dwell < cut / 10
    assert best.bound <= best_run <= best.bound * 1.005
    assert smooth_run < best.bound and smooth.distance_from_bound < -0.01
