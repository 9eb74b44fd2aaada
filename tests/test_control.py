"""Control through the Python bindings: pmc's own Riccati solver against
``scipy.linalg.solve_continuous_are`` and ``control.lqr`` (python-control), the C-drive models and
state spaces against eq. (12b) written in numpy, and the closed-loop simulation.

The simulation's MCAP trace is the command line's job (``tests/test_cli_mcap.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

import pmc

control = pytest.importorskip("control")

#: `LqrWeights::default` of crates/pmc-ctrl/src/lqr.rs (Bryson's rule).
Q_P = 1.0 / 0.01**2
Q_V = 1.0 / 0.3**2
R_W = 1.0 / 1.27**2
Q_DEFAULT = np.diag([Q_P, Q_P, Q_V, Q_V])
R_DEFAULT = R_W * np.eye(2)

RTOL = 1e-9


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def pole_error(z: np.ndarray, ref: np.ndarray) -> float:
    """Largest distance of each pole to its nearest unmatched reference pole, over max |ref|."""
    left = list(np.asarray(ref, dtype=complex))
    worst = 0.0
    for p in np.asarray(z, dtype=complex):
        k = int(np.argmin([abs(p - q) for q in left]))
        worst = max(worst, abs(p - left.pop(k)))
    return worst / float(np.abs(ref).max())


def assert_care_agrees(A, B, Q, R, N=None) -> float:
    """pmc.care and pmc.lqr against scipy and python-control; returns the worst relative error."""
    P, K, poles = pmc.care(A, B, Q, R, N)
    assert P.shape == A.shape and K.shape == (B.shape[1], A.shape[0]) and poles.shape == (A.shape[0],)
    assert poles.dtype == np.complex128
    P_ref = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    K_ref = np.linalg.solve(R, B.T @ P_ref + (0 if N is None else N.T))
    errors = [rel(P, P_ref), rel(K, K_ref)]
    Kc, Sc, Ec = control.lqr(A, B, Q, R) if N is None else control.lqr(A, B, Q, R, N)
    K2, S2, E2 = pmc.lqr(A, B, Q, R, N)
    errors += [rel(K2, Kc), rel(S2, Sc)]
    errors.append(pole_error(E2, Ec))
    errors.append(pole_error(poles, np.linalg.eigvals(A - B @ K_ref)))
    np.testing.assert_array_equal(K, K2)
    np.testing.assert_array_equal(P, S2)
    assert (poles.real < 0).all()
    assert max(errors) < RTOL, errors
    return max(errors)


# --------------------------------------------------------------------------- Riccati


@pytest.mark.parametrize("frequency", [1.0, 4.0])
@pytest.mark.parametrize("drive", [0, 1])
def test_care_on_the_pmc_drives(robot, drive, frequency):
    A, B = robot.drive_state_space(drive, frequency)
    assert A.shape == (4, 4) and B.shape == (4, 2)
    assert_care_agrees(A, B, Q_DEFAULT, R_DEFAULT)
    # With the rest of the robot reflected into the drive, and with a cross weight.
    A, B = robot.drive_state_space(drive, frequency, limb_inertia_at=[0.3, 0.3, -0.42, 0.0])
    N = 0.05 * np.sqrt(Q_P * R_W) * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    assert_care_agrees(A, B, Q_DEFAULT, R_DEFAULT, N)


def test_care_on_the_whole_robot(robot):
    A, B = robot.state_space(4.0)
    Q = np.diag([Q_P] * 4 + [Q_V] * 4)
    assert_care_agrees(A, B, Q, R_W * np.eye(4))


def test_care_on_random_stabilisable_systems():
    rng = np.random.default_rng(7)
    worst = 0.0
    for k in range(30):
        n = int(rng.integers(2, 9))
        m = int(rng.integers(1, n + 1))
        A = rng.normal(size=(n, n))
        B = rng.normal(size=(n, m))
        assert np.linalg.matrix_rank(control.ctrb(A, B)) == n  # controllable, hence stabilisable
        # [[Q, N], [N', R]] positive definite.
        M = rng.normal(size=(n + m, n + m))
        W = M @ M.T + 0.1 * np.eye(n + m)
        Q, N, R = W[:n, :n], W[:n, n:], W[n:, n:]
        worst = max(worst, assert_care_agrees(A, B, Q, R), assert_care_agrees(A, B, Q, R, N))
    assert worst < RTOL


@pytest.mark.parametrize(
    "args, message",
    [
        ((np.eye(3), np.ones((4, 1)), np.eye(3), np.eye(1)), r"B is 4x1, expected 3xm"),
        ((np.eye(3), np.ones((3, 1)), np.eye(2), np.eye(1)), r"Q is 2x2, expected 3x3"),
        ((np.eye(3), np.ones((3, 1)), np.eye(3), np.eye(2)), r"R is 2x2, expected 1x1"),
        ((np.ones((3, 2)), np.ones((3, 1)), np.eye(3), np.eye(1)), r"A is 3x2, expected square"),
        ((np.eye(3), np.ones(3), np.eye(3), np.eye(1)), r"B: expected a 2-D array of shape \(n, m\), got shape \(3,\)"),
        ((np.eye(3), np.ones((3, 1)), np.eye(3), -np.eye(1)), r"R must be symmetric positive definite"),
        ((np.eye(3), np.ones((3, 1)), np.eye(3) + np.triu(np.ones((3, 3)), 1), np.eye(1)), r"Q must be symmetric positive semi-definite"),
        ((np.diag([np.nan, 1.0, 1.0]), np.ones((3, 1)), np.eye(3), np.eye(1)), r"A has a non-finite entry at \(0, 0\)"),
        # An unstable mode the input cannot reach.
        ((np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1)), r"\(A, B\) is not stabilisable: the mode of A at eigenvalue 1.0000e0"),
        # A marginal mode the cost does not see (A = 0, Q = 0).
        ((np.zeros((1, 1)), np.eye(1), np.zeros((1, 1)), np.eye(1)), r"\(Q, A\) is not detectable"),
    ],
)
def test_care_errors(args, message):
    with pytest.raises(ValueError, match=message):
        pmc.care(*args)
    with pytest.raises(ValueError, match=message):
        pmc.lqr(*args)


def test_care_cross_weight_shape():
    with pytest.raises(ValueError, match=r"N is 3x2, expected 3x1"):
        pmc.care(np.eye(3), np.ones((3, 1)), np.eye(3), np.eye(1), np.zeros((3, 2)))


# --------------------------------------------------------------------------- drive models


def test_normalisation_matrices(robot):
    p, f = robot.p, 2.5
    np.testing.assert_allclose(pmc.j_p(p, f), p * f / 2 * np.array([[1, -1], [1, 1]]), rtol=1e-15)
    np.testing.assert_allclose(pmc.j_v(p), p / (4 * math.pi) * np.array([[1, -1], [1, 1]]), rtol=1e-15)
    # sigma_v = sigma_p_dot / (2 pi f).
    np.testing.assert_allclose(pmc.j_v(p), pmc.j_p(p, f) / (2 * math.pi * f), rtol=1e-15)
    with pytest.raises(ValueError, match="must be positive"):
        pmc.j_p(p, 0.0)
    with pytest.raises(ValueError, match="must be positive"):
        pmc.j_v(-1.0)


@pytest.mark.parametrize("limb_inertia_at", [None, [0.3, 0.3, -0.42, 0.5]])
def test_state_space_is_eq_12b(robot, limb_inertia_at):
    """A = T [[0, I], [0, -M^-1 D]] T^-1, B = T [[0], [M^-1]], T = blockdiag(J_p, J_v), in numpy."""
    f = 3.0
    A8, B8 = robot.state_space(f, limb_inertia_at=limb_inertia_at)
    assert A8.shape == (8, 8) and B8.shape == (8, 4)
    T = scipy.linalg.block_diag(pmc.j_p(robot.p, f), pmc.j_v(robot.p))
    for drive in (0, 1):
        model = robot.drive_model(drive, limb_inertia_at=limb_inertia_at)
        M, D = model["M"], model["D"]
        np.testing.assert_allclose(M, model["M_own"] + model["M_limb"], rtol=1e-14)
        assert np.allclose(M, M.T) and (np.linalg.eigvalsh(M) > 0).all()
        Minv = np.linalg.inv(M)
        A0 = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -Minv @ D]])
        B0 = np.vstack([np.zeros((2, 2)), Minv])
        A, B = robot.drive_state_space(drive, f, limb_inertia_at=limb_inertia_at)
        np.testing.assert_allclose(A, T @ A0 @ np.linalg.inv(T), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(B, T @ B0, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(A[:2, 2:], 2 * math.pi * f * np.eye(2), rtol=1e-14, atol=1e-14)
        # Paper order [sigma_p (4); sigma_v (4)]: this drive's rows and columns.
        idx = [2 * drive, 2 * drive + 1, 4 + 2 * drive, 5 + 2 * drive]
        np.testing.assert_array_equal(A8[np.ix_(idx, idx)], A)
        np.testing.assert_array_equal(B8[np.ix_(idx, [2 * drive, 2 * drive + 1])], B)
    if limb_inertia_at is not None:
        # M is the drive's diagonal block of the full mass matrix at that pose.
        full = robot.mass_matrix(robot.inverse_kinematics(limb_inertia_at))
        np.testing.assert_allclose(robot.drive_model(1, limb_inertia_at)["M"], full[2:, 2:], rtol=1e-12)


def test_drive_model_errors(robot):
    with pytest.raises(ValueError, match=r"drive = 2 must be in 0..=1"):
        robot.drive_model(2)
    with pytest.raises(ValueError, match=r"limb_inertia_at: expected shape \(N, 4\) or \(4,\), got \(3,\)"):
        robot.drive_model(0, limb_inertia_at=[0.3, 0.3, -0.4])
    with pytest.raises(ValueError, match="unreachable"):
        robot.drive_model(0, limb_inertia_at=[0.3, 2.0, -0.4, 0.0])
    with pytest.raises(ValueError, match=r"\(cycle frequency, Hz\) must be positive"):
        robot.state_space(0.0)


# --------------------------------------------------------------------------- simulation


@pytest.fixture(scope="module")
def runs_4hz(robot) -> dict[str, pmc.SimulationResult]:
    cycle = pmc.adept_cycle(4.0, samples=1001)
    # The paper's comparison at 4 Hz, beyond the motors' peak torque: unclipped (saturated, the
    # loop falls behind and the run diverges).
    return {
        "lqr": robot.simulate(cycle, controller="lqr", saturate=False),
        "pid": robot.simulate(cycle, controller="pid", saturate=False),
    }


def test_simulation_arrays(robot, runs_4hz):
    for name, run in runs_4hz.items():
        n = len(run)
        assert n == round(3 * 0.25 * 10000.0)
        np.testing.assert_allclose(run.t, np.arange(n) / 10000.0, rtol=0, atol=1e-12)
        for key in ("psi", "psi_d", "psi_ref", "tau", "tau_ff", "tau_fb", "sigma_v", "sigma_v_hat", "pose", "pose_ref"):
            a = getattr(run, key)
            assert a.shape == (n, 4) and np.isfinite(a).all(), (name, key)
            assert not a.flags.writeable
        for key in ("position_error_mm", "orientation_error_deg"):
            a = getattr(run, key)
            assert a.shape == (n,) and np.isfinite(a).all() and (a >= 0).all()
        np.testing.assert_allclose(run.tau, run.tau_ff + run.tau_fb, rtol=0, atol=1e-12)
        # The errors are those of the poses, which are the forward kinematics of the motor angles.
        np.testing.assert_allclose(run.pose, robot.forward_kinematics(run.psi), atol=1e-9)
        np.testing.assert_allclose(run.psi_ref, robot.inverse_kinematics(run.pose_ref), atol=1e-9)
        err = 1e3 * np.linalg.norm(run.pose[:, :3] - run.pose_ref[:, :3], axis=1)
        np.testing.assert_allclose(run.position_error_mm, err, rtol=1e-9, atol=1e-12)
        # The summary is of the last cycle.
        s = run.summary
        last = run.t >= 2 * 0.25 - 1e-9
        np.testing.assert_allclose(s["max_torque_nm"], np.abs(run.tau[last]).max(axis=0), rtol=1e-15)
        np.testing.assert_allclose(s["max_speed_rad_s"], np.abs(run.psi_d[last]).max(axis=0), rtol=1e-15)
        te = s["tracking_error"]
        assert te["position_max_mm"] == pytest.approx(run.position_error_mm[last].max(), rel=1e-15)
        assert te["position_rms_mm"] == pytest.approx(np.sqrt(np.mean(run.position_error_mm[last] ** 2)), rel=1e-12)
        np.testing.assert_allclose(te["joint_max_rad"], np.abs(run.psi_ref[last] - run.psi[last]).max(axis=0), rtol=1e-15)
        over = (np.abs(run.tau[last]) > robot.motor_peak_torque).any(axis=1).mean()
        assert s["torque_limit_fraction"] == pytest.approx(over, abs=1e-12)
        assert s["controller"] == name and s["cycles"] == 3 and s["cycle_time_s"] == 0.25
    # LQR: the observer's estimate, the feed-forward, the closed-loop poles of both drives.
    lqr = runs_4hz["lqr"]
    np.testing.assert_allclose(lqr.sigma_v, (scipy.linalg.block_diag(pmc.j_v(robot.p), pmc.j_v(robot.p)) @ lqr.psi_d.T).T, rtol=1e-12, atol=1e-15)
    assert lqr.summary["observer_error_max_m_s"] == pytest.approx(np.abs(lqr.sigma_v_hat - lqr.sigma_v)[lqr.t >= 0.5 - 1e-9].max(), rel=1e-12)
    assert np.abs(lqr.tau_ff).max() > 0
    poles = np.array(lqr.summary["closed_loop_poles_per_s"])
    assert poles.shape == (8, 2) and (poles[:, 0] < 0).all()
    # The PID of the paper's baseline has no feed-forward by default.
    np.testing.assert_array_equal(runs_4hz["pid"].tau_ff, 0.0)


def test_lqr_tracks_better_than_pid_at_4hz(runs_4hz):
    lqr, pid = (runs_4hz[k].summary["tracking_error"] for k in ("lqr", "pid"))
    assert lqr["position_max_mm"] < 0.2 * pid["position_max_mm"]
    assert lqr["orientation_max_deg"] < 0.2 * pid["orientation_max_deg"]
    assert lqr["position_rms_mm"] < pid["position_rms_mm"]


def test_simulation_options_and_errors(robot):
    cycle = pmc.adept_cycle(2.0, samples=501)
    quiet = robot.simulate(cycle, controller="lqr", cycles=1, record=False)
    assert len(quiet) == 0 and quiet.t.shape == (0,)
    loud = robot.simulate(cycle, controller="lqr", cycles=1)
    assert quiet.summary["max_torque_nm"] == loud.summary["max_torque_nm"]
    # Just above the peak-torque limit (3.53 Hz): saturation (the default) clips, the loop still
    # tracks.
    sat = robot.simulate(pmc.adept_cycle(3.6), controller="lqr", cycles=1)
    assert sat.summary["saturate"]
    assert np.abs(sat.tau).max() <= robot.motor_peak_torque
    assert sat.summary["torque_limit_fraction"] > 0
    enc = robot.simulate(cycle, controller="pid", feed_forward=True, cycles=1, encoder_counts=4096, substeps=2)
    assert np.abs(enc.tau_ff).max() > 0 and np.isfinite(enc.tau).all()
    ff = robot.simulate(cycle, controller="feedforward", cycles=1)
    np.testing.assert_array_equal(ff.tau_fb, 0.0)
    with pytest.raises(pmc.InvalidSettingError, match="unknown variant `mpc`"):
        robot.simulate(cycle, controller="mpc")
    with pytest.raises(pmc.InvalidSettingError, match="unknown simulation setting `cycle`"):
        robot.simulate(cycle, cycle=2)
    # The [controller] and [simulation] tables' keys, nested tables as dicts.
    custom = robot.simulate(
        cycle, cycles=1, record=False, lqr={"q_p": 2.0e4}, observer={"speed_factor": 4.0}, limb_inertia=False
    )
    assert custom.summary["cycles"] == 1
    with pytest.raises(ValueError, match="simulation.cycles = 0 must be at least 1"):
        robot.simulate(cycle, cycles=0)
    with pytest.raises(ValueError, match="sample_rate = -1 must be positive"):
        robot.simulate(cycle, sample_rate=-1.0)
    with pytest.raises(ValueError, match="unreachable"):
        moved = pmc.CartesianTrajectory(cycle.t, cycle.x + [0.0, 2.0, 0.0, 0.0], cycle.xd, cycle.xdd)
        robot.simulate(moved)


def test_sweep_runs_the_same_code_as_simulate(robot):
    # At 4 Hz the cycle is beyond the motors' peak torque: compared unclipped, as in the paper.
    points = robot.sweep([1.0, 4.0], schedule="auto", cycles=1, saturate=False)
    assert [(p["frequency_hz"], p["config"]) for p in points] == [
        (f, c) for f in (1.0, 4.0) for c in ("PID", "PID + VS", "LQR", "LQR + VS")
    ]
    assert all(p["error"] is None and p["summary"] is not None for p in points)
    by = {(p["frequency_hz"], p["config"]): p["summary"] for p in points}
    cycle = pmc.adept_cycle(4.0, samples=1001)
    lqr = robot.simulate(cycle, controller="lqr", cycles=1, record=False, saturate=False).summary
    np.testing.assert_array_equal(by[(4.0, "LQR")]["max_torque_nm"], lqr["max_torque_nm"])
    vs = robot.simulate(
        robot.schedule(cycle, method="auto").trajectory, controller="pid", cycles=1, record=False, saturate=False
    ).summary
    # The sweep runs the scheduled motion itself, `simulate` here its samples at the controller's
    # own instants: the same reference to rounding.
    np.testing.assert_allclose(by[(4.0, "PID + VS")]["max_torque_nm"], vs["max_torque_nm"], rtol=1e-11)
    # The paper's shape (Fig. 8): scheduling lowers the torque at 4 Hz.
    assert max(by[(4.0, "LQR + VS")]["max_torque_nm"]) < max(by[(4.0, "LQR")]["max_torque_nm"])
    with pytest.raises(ValueError, match="unknown schedule method"):
        robot.sweep([1.0], schedule="fast")
    with pytest.raises(ValueError, match=r"frequencies\[1\] = 0 must be positive"):
        robot.sweep([1.0, 0.0])


def test_recording_is_bounded(robot):
    with pytest.raises(pmc.InvalidSettingError, match="exceed the 5e6 that may be recorded .*record = false"):
        robot.simulate(pmc.adept_cycle(1.0), sample_rate=1e7)


def test_control_and_schedule_api_is_documented():
    for name in ("TimeScaling", "Schedule", "SimulationResult"):
        assert len(getattr(pmc, name).__doc__) > 100, name
    for name in ("care", "lqr", "j_p", "j_v", "table1_regions", "find_peaks", "peak_width_at", "critical_points"):
        doc = getattr(pmc, name).__doc__
        assert "Parameters" in doc and "Returns" in doc, name
        assert name in pmc.__all__
    for method in ("schedule", "max_frequency", "drive_model", "state_space", "drive_state_space", "simulate", "sweep"):
        doc = getattr(pmc.Robot, method).__doc__
        assert "Parameters" in doc and "Returns" in doc and "Raises" in doc, method


def test_every_controller_and_simulation_key_of_the_scenario_is_a_keyword(robot):
    """Python and the scenario's [controller] and [simulation] tables are the same settings types:
    every TOML key (at its default value) is accepted by Robot.simulate, and gives the default
    run; a key added to either table is covered here without a change."""
    d = pmc.Scenario.from_dict(
        {"trajectory": {"kind": "adept", "frequency": 2.0}, "controller": {"kind": "lqr"}, "simulation": {}}
    ).to_dict()
    keys = {**d["controller"], **d["simulation"]}
    keys.pop("kind")
    assert {"sample_rate", "lqr", "observer", "pid", "cycles", "saturate", "initial_error"} <= set(keys)
    cycle = pmc.adept_cycle(2.0, samples=101)
    plain = robot.simulate(cycle, controller="lqr", cycles=1, record=False, sample_rate=2000.0).summary
    for key, value in keys.items():
        if key in ("cycles", "record", "sample_rate"):
            continue
        s = robot.simulate(cycle, controller="lqr", cycles=1, record=False, sample_rate=2000.0, **{key: value}).summary
        np.testing.assert_array_equal(s["max_torque_nm"], plain["max_torque_nm"], err_msg=key)
