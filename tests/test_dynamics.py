"""Dynamics through the Python bindings: inverse and forward dynamics, the mass matrix, the motor
checks and the frequency limit.

The physics checks are independent of pmc's formulation (they only use what any correct model
satisfies, ``docs/theory.md``, *Dynamics*), computed here in numpy:

- power balance: without gravity and damping the work of the motor torques,
  ``W(t) = int_0^t tau . psi_d``, equals the change of the kinetic energy
  ``1/2 psi_d' I(psi) psi_d`` at every instant, and is zero over a closed cycle;
- gravity is conservative: its torques do no net work over a closed cycle;
- with damping, the net work over a closed cycle equals the energy dissipated, ``int c |psi_d|^2``;
- without gravity and friction, running the same path k times faster scales the torques by k^2.
"""

from __future__ import annotations


import numpy as np
import pytest

import pmc

MOTORS = ("psi_1L", "psi_1R", "psi_2L", "psi_2R")


@pytest.fixture(scope="module")
def ideal(robot, robot_with) -> pmc.Robot:
    """The default robot without gravity or damping (a conservative, force-free system)."""
    return robot_with(robot, gravity=[0.0, 0.0, 0.0], viscous_damping=0.0)


def trapezoid_cumulative(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])


# --------------------------------------------------------------------------- shapes and errors


def test_shapes(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(2.0, samples=101))
    tau = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd)
    assert tau.shape == (101, 4) and tau.dtype == np.float64
    one = robot.inverse_dynamics(j.psi[7], j.psi_d[7], j.psi_dd[7])
    assert one.shape == (4,)
    np.testing.assert_array_equal(one, tau[7])
    # Lists are accepted as well as arrays.
    np.testing.assert_array_equal(robot.inverse_dynamics(list(j.psi[7]), list(j.psi_d[7]), list(j.psi_dd[7])), one)
    assert robot.mass_matrix(j.psi).shape == (101, 4, 4)
    assert robot.mass_matrix(j.psi[0]).shape == (4, 4)
    assert robot.forward_dynamics(j.psi, j.psi_d, tau).shape == (101, 4)
    assert robot.forward_dynamics(j.psi[0], j.psi_d[0], tau[0]).shape == (4,)


def test_parts_add_up(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(2.0, samples=201))
    parts = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd, parts=True, coulomb=True)
    assert isinstance(parts, pmc.TorqueParts)
    assert parts.keys() == ["total", "inertial", "velocity_product", "gravity", "friction", "external"]
    for k in parts.keys():
        assert getattr(parts, k).shape == (201, 4)
    s = parts.inertial + parts.velocity_product + parts.gravity + parts.friction + parts.external
    np.testing.assert_allclose(s, parts.total, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(parts.external, 0.0)
    # The inertial part is I psi_dd with the mass matrix.
    m = robot.mass_matrix(j.psi)
    np.testing.assert_allclose(parts["inertial"], np.einsum("nij,nj->ni", m, j.psi_dd), rtol=1e-12, atol=1e-15)
    # The friction part: viscous c psi_d plus smoothed Coulomb tau_c tanh(psi_d / 0.05).
    params = __import__("tomllib").loads(robot.to_toml_str())["motor"]
    expected = params["viscous_damping"] * j.psi_d + params["coulomb_friction"] * np.tanh(j.psi_d / 0.05)
    np.testing.assert_allclose(parts["friction"], expected, rtol=1e-12, atol=1e-15)
    # Without Coulomb friction (the default) only the viscous part remains.
    visc = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd, parts=True)["friction"]
    np.testing.assert_allclose(visc, params["viscous_damping"] * j.psi_d, rtol=1e-12)


@pytest.mark.parametrize(
    "args, message",
    [
        (([0.0, 0.0, 0.0], [0.0] * 4, [0.0] * 4), r"psi: expected shape \(N, 4\) or \(4,\), got \(3,\)"),
        ((np.zeros((5, 3)), np.zeros((5, 4)), np.zeros((5, 4))), r"psi: expected shape .* got \(5, 3\)"),
        ((np.zeros((5, 4)), np.zeros((4, 4)), np.zeros((5, 4))), r"psi_d: expected shape \(5, 4\) like psi, got \(4, 4\)"),
        ((np.zeros((5, 4)), np.zeros((5, 4)), np.zeros(4)), r"psi_dd: expected shape \(5, 4\) like psi, got \(4,\)"),
        ((np.zeros((2, 2, 4)), np.zeros(4), np.zeros(4)), r"psi: expected shape .* got \(2, 2, 4\)"),
        ((["a", "b", "c", "d"], [0.0] * 4, [0.0] * 4), r"psi: expected a float array"),
    ],
)
def test_wrong_shapes_are_value_errors(robot, args, message):
    with pytest.raises(ValueError, match=message):
        robot.inverse_dynamics(*args)
    with pytest.raises(ValueError, match=message.replace("psi_dd", "tau")):
        robot.forward_dynamics(*args)


def test_non_finite_and_unreachable_are_value_errors(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(1.0, samples=11))
    psi, psi_d, psi_dd = (np.array(a) for a in (j.psi, j.psi_d, j.psi_dd))
    bad = psi_d.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"sample 3: psi_d is not finite"):
        robot.inverse_dynamics(psi, bad, psi_dd)
    with pytest.raises(ValueError, match=r"sample 3: psi_d is not finite"):
        robot.forward_dynamics(psi, bad, psi_dd)
    bad = psi_dd.copy()
    bad[2, 0] = np.inf
    with pytest.raises(ValueError, match=r"sample 2: psi_dd is not finite"):
        robot.inverse_dynamics(psi, psi_d, bad)
    with pytest.raises(ValueError, match=r"sample 2: tau is not finite"):
        robot.forward_dynamics(psi, psi_d, bad)
    bad = psi.copy()
    bad[4, 2] = np.nan
    with pytest.raises(ValueError, match=r"sample 4: .*not finite"):
        robot.inverse_dynamics(bad, psi_d, psi_dd)
    with pytest.raises(ValueError, match=r"not finite"):
        robot.mass_matrix(bad[4])
    far = [1000.0, -1000.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="cannot be assembled"):
        robot.inverse_dynamics(far, [0.0] * 4, [0.0] * 4)
    with pytest.raises(ValueError, match="cannot be assembled"):
        robot.forward_dynamics(far, [0.0] * 4, [0.0] * 4)
    with pytest.raises(ValueError, match=r"psi\[1\]: .*cannot be assembled"):
        robot.mass_matrix([psi[0], far])


# --------------------------------------------------------------------------- physics


def test_forward_dynamics_inverts_inverse_dynamics(robot, rng):
    j = robot.joint_trajectory(pmc.adept_cycle(3.0, samples=501))
    # Along the cycle, and with random speeds and accelerations at its configurations.
    cases = [(j.psi, j.psi_d, j.psi_dd)]
    cases.append((j.psi, rng.normal(0, 300, (501, 4)), rng.normal(0, 2e4, (501, 4))))
    for psi, psi_d, psi_dd in cases:
        for coulomb in (False, True):
            tau = robot.inverse_dynamics(psi, psi_d, psi_dd, coulomb=coulomb)
            back = robot.forward_dynamics(psi, psi_d, tau, coulomb=coulomb)
            err = np.abs(back - psi_dd).max() / np.abs(psi_dd).max()
            assert err < 1e-9, err
            again = robot.inverse_dynamics(psi, psi_d, back, coulomb=coulomb)
            assert np.abs(again - tau).max() / np.abs(tau).max() < 1e-9


def test_mass_matrix_is_symmetric_positive_definite(robot, rng):
    j = robot.joint_trajectory(pmc.adept_cycle(1.0, samples=401))
    m = robot.mass_matrix(j.psi)
    scale = np.abs(m).max(axis=(1, 2))
    assert (np.abs(m - m.transpose(0, 2, 1)).max(axis=(1, 2)) <= 1e-14 * scale).all()
    eig = np.linalg.eigvalsh(m)
    assert (eig > 0).all() and (eig.min(axis=1) > 1e-3 * eig.max(axis=1)).all()
    # The mass matrix is the Jacobian of the inverse dynamics in psi_dd (columns I e_k).
    k = 123
    base = robot.inverse_dynamics(j.psi[k], j.psi_d[k], np.zeros(4))
    cols = np.column_stack([robot.inverse_dynamics(j.psi[k], j.psi_d[k], e) - base for e in np.eye(4)])
    np.testing.assert_allclose(cols, m[k], rtol=1e-10, atol=1e-12 * scale[k])


def test_power_balance_without_gravity_and_damping(ideal):
    """W(t) = int tau . psi_d = KE(t) - KE(0), at every instant; zero over the closed cycle."""
    for f in (1.0, 3.0):
        j = ideal.joint_trajectory(pmc.adept_cycle(f, samples=20001))
        t, psi_d = j.t, j.psi_d
        tau = ideal.inverse_dynamics(j.psi, psi_d, j.psi_dd)
        power = np.einsum("ni,ni->n", tau, psi_d)
        work = trapezoid_cumulative(t, power)
        m = ideal.mass_matrix(j.psi)
        ke = 0.5 * np.einsum("ni,nij,nj->n", psi_d, m, psi_d)
        scale = np.trapezoid(np.abs(power), t)
        err = np.abs(work - (ke - ke[0])).max() / scale
        assert err < 1e-6, f"f = {f}: power balance off by {err:.2e} of int |P|"
        assert abs(work[-1]) < 1e-6 * scale


def test_gravity_is_conservative_and_damping_dissipates(robot):
    """Over a closed cycle: no net work of gravity; the motors' net work is what the viscous
    damping dissipates, int c |psi_d|^2 dt."""
    c = __import__("tomllib").loads(robot.to_toml_str())["motor"]["viscous_damping"]
    j = robot.joint_trajectory(pmc.adept_cycle(2.0, samples=20001))
    parts = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd, parts=True)
    t = j.t
    p_gravity = np.einsum("ni,ni->n", parts["gravity"], j.psi_d)
    assert abs(np.trapezoid(p_gravity, t)) < 1e-6 * np.trapezoid(np.abs(p_gravity), t)
    p_total = np.einsum("ni,ni->n", parts["total"], j.psi_d)
    dissipated = np.trapezoid(c * np.einsum("ni,ni->n", j.psi_d, j.psi_d), t)
    assert dissipated > 0
    np.testing.assert_allclose(np.trapezoid(p_total, t), dissipated, rtol=1e-5)


@pytest.mark.parametrize("k", [2.0, 3.5])
def test_torques_scale_with_the_square_of_the_speed(ideal, k):
    f = 1.0
    slow = ideal.joint_trajectory(pmc.adept_cycle(f, samples=501))
    fast = ideal.joint_trajectory(pmc.adept_cycle(k * f, samples=501))
    np.testing.assert_allclose(fast.psi, slow.psi, rtol=0, atol=1e-12)
    tau_slow = ideal.inverse_dynamics(slow.psi, slow.psi_d, slow.psi_dd)
    tau_fast = ideal.inverse_dynamics(fast.psi, fast.psi_d, fast.psi_dd)
    err = np.abs(tau_fast - k**2 * tau_slow).max() / np.abs(tau_fast).max()
    assert err < 1e-9, err


def test_gravity_breaks_the_square_law(robot):
    """The scaling test can fail: with gravity, torques do not scale by k^2."""
    slow = robot.joint_trajectory(pmc.adept_cycle(1.0, samples=201))
    fast = robot.joint_trajectory(pmc.adept_cycle(2.0, samples=201))
    tau_slow = robot.inverse_dynamics(slow.psi, slow.psi_d, slow.psi_dd)
    tau_fast = robot.inverse_dynamics(fast.psi, fast.psi_d, fast.psi_dd)
    assert np.abs(tau_fast - 4 * tau_slow).max() / np.abs(tau_fast).max() > 1e-3


# --------------------------------------------------------------------------- motor checks


def test_motor_check_against_numpy(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(3.0, samples=1001))
    tau = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd)
    check = robot.motor_check(j, tau)
    np.testing.assert_array_equal(check["peak_torque"], np.abs(tau).max(axis=0))
    np.testing.assert_array_equal(check["peak_torque_time"], j.t[np.abs(tau).argmax(axis=0)])
    rms = np.sqrt(np.trapezoid(tau**2, j.t, axis=0) / (j.t[-1] - j.t[0]))
    np.testing.assert_allclose(check["rms_torque"], rms, rtol=1e-12)
    np.testing.assert_array_equal(check["peak_speed"], np.abs(j.psi_d).max(axis=0))
    r = {k: np.array(check[f"{k}_ratio"]) for k in ("peak_torque", "rms_torque", "speed")}
    np.testing.assert_allclose(r["peak_torque"], np.array(check["peak_torque"]) / robot.motor_peak_torque, rtol=1e-15)
    np.testing.assert_allclose(r["rms_torque"], rms / robot.motor_rated_torque, rtol=1e-12)
    np.testing.assert_allclose(r["speed"], np.array(check["peak_speed"]) / robot.motor_max_speed, rtol=1e-15)
    assert check["hardest_motor"] == MOTORS[int(np.argmax(r["peak_torque"]))]
    within = (r["peak_torque"] <= 1).all() and (r["rms_torque"] <= 1).all() and (r["speed"] <= 1).all()
    assert check["limits_ok"] == within
    # The default torques are the inverse dynamics of the trajectory.
    default = robot.motor_check(j)
    np.testing.assert_array_equal(default["peak_torque"], check["peak_torque"])
    assert not robot.motor_check(j, 10 * tau)["limits_ok"]


def test_motor_check_errors(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(1.0, samples=11))
    with pytest.raises(ValueError, match=r"torque: expected shape \(11, 4\) like the trajectory, got \(10, 4\)"):
        robot.motor_check(j, np.zeros((10, 4)))
    with pytest.raises(ValueError, match=r"torque: expected shape \(N, 4\), got \(11,\)"):
        robot.motor_check(j, np.zeros(11))
    bad = np.zeros((11, 4))
    bad[5, 3] = np.nan
    with pytest.raises(ValueError, match=r"torque\[5\] is not finite"):
        robot.motor_check(j, bad)


def test_frequency_limit_brackets_the_motor_limits(robot):
    limit = robot.frequency_limit()
    f_t, f_s = limit["peak_torque_frequency"], limit["speed_frequency"]
    assert 0 < f_t < 20 and 0 < f_s < 20

    def worst(f):
        j = robot.joint_trajectory(pmc.adept_cycle(f, samples=1001))
        tau = robot.inverse_dynamics(j.psi, j.psi_d, j.psi_dd)
        ratio = np.abs(tau).max(axis=0) / robot.motor_peak_torque
        return ratio, np.abs(j.psi_d).max() / robot.motor_max_speed

    below, above = worst(f_t), worst(f_t + 2e-3)
    assert below[0].max() <= 1.0 < above[0].max()
    assert limit["first_motor"] == MOTORS[int(np.argmax(above[0]))]
    assert worst(f_s)[1] <= 1.0 < worst(f_s + 2e-3)[1]
    # Coulomb friction costs torque, so the limit drops.
    assert robot.frequency_limit(coulomb=True)["peak_torque_frequency"] < f_t
    with pytest.raises(ValueError, match="samples = 1 must be in 2"):
        robot.frequency_limit(samples=1)
    with pytest.raises(ValueError, match=r"f_max = -1 must be in \[0.001, 1000\] Hz"):
        robot.frequency_limit(f_max=-1.0)


def test_dynamics_docstrings():
    for method in ("inverse_dynamics", "mass_matrix", "forward_dynamics", "motor_check", "frequency_limit"):
        doc = getattr(pmc.Robot, method).__doc__
        assert "Parameters" in doc and "Returns" in doc and "Raises" in doc, method
