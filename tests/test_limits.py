"""Motor limits from Python: a simulation saturates at the motors' peak torque by default,
``run.summary`` reports ``limits_ok`` and ``violations`` (checked here against the histories), the
motor check lists its violations, and the frequency limit is found per limit with the binding one.
"""

import numpy as np
import pytest

import pmc

KEYS = {"limit", "motor", "t_s", "value", "rating", "ratio"}
MOTORS = ("psi_1L", "psi_1R", "psi_2L", "psi_2R")


def find(violations, limit, motor):
    """The violations of ``limit`` by ``motor`` (its index, 0-3: violations name it)."""
    return [v for v in violations if v["limit"] == limit and v["motor"] == MOTORS[motor]]


def check_against_history(robot, run):
    """Every violation in the summary is the one computed here from the histories, and no other."""
    s = run.summary
    t = run.t
    last = t >= t[-1] - s["cycle_time_s"] + 0.5 / s["sample_rate_hz"]
    rms = np.sqrt(np.mean(run.tau[last] ** 2, axis=0))
    checks = {
        "peak_torque": (np.abs(run.tau_commanded), robot.motor_peak_torque, None),
        "speed": (np.abs(run.psi_d), robot.motor_max_speed, None),
        "rms_torque": (np.abs(run.tau), robot.motor_rated_torque, rms),
    }
    count = 0
    for limit, (values, rating, value_override) in checks.items():
        for m in range(4):
            if value_override is None:
                k = int(np.argmax(values[:, m]))
                value, when = values[k, m], t[k]
            else:
                k = int(np.argmax(np.where(last, values[:, m], -1.0)))
                value, when = value_override[m], t[k]
            found = find(s["violations"], limit, m)
            if value > rating:
                assert len(found) == 1, (limit, m, s["violations"])
                v = found[0]
                assert set(v) == KEYS
                assert v["value"] == pytest.approx(value, rel=1e-9)
                assert v["rating"] == rating and v["t_s"] == pytest.approx(when, abs=1e-12)
                assert v["ratio"] == pytest.approx(value / rating, rel=1e-12)
                count += 1
            else:
                assert not found, (limit, m, value, rating)
    assert len(s["violations"]) == count
    assert s["limits_ok"] == (count == 0)
    ratios = [v["ratio"] for v in s["violations"]]
    assert ratios == sorted(ratios, reverse=True)


def test_default_simulation_never_applies_more_than_peak_torque(robot):
    # 3.6 Hz: over the motors' peak torque (3.53 Hz), still trackable when clipped.
    run = robot.simulate(pmc.adept_cycle(3.6), controller="lqr", cycles=2)
    assert run.summary["saturate"] is True
    assert np.abs(run.tau).max() <= robot.motor_peak_torque
    assert np.abs(run.tau_commanded).max() > robot.motor_peak_torque
    assert run.summary["limits_ok"] is False
    check_against_history(robot, run)
    # The worst peak-torque excess is on the motor with the largest commanded torque.
    worst = int(np.argmax(np.abs(run.tau_commanded).max(axis=0)))
    assert find(run.summary["violations"], "peak_torque", worst)


def test_unclipped_run_reports_what_it_applies(robot):
    run = robot.simulate(pmc.adept_cycle(4.0), controller="lqr", cycles=1, saturate=False)
    np.testing.assert_array_equal(run.tau, run.tau_commanded)
    assert run.summary["saturate"] is False
    check_against_history(robot, run)
    assert find(run.summary["violations"], "peak_torque", 2)


def test_run_within_limits(robot):
    run = robot.simulate(pmc.adept_cycle(1.0), controller="lqr", cycles=1)
    assert run.summary["limits_ok"] is True and run.summary["violations"] == []
    np.testing.assert_array_equal(run.tau, run.tau_commanded)


def test_motor_check_lists_violations(robot):
    j = robot.joint_trajectory(pmc.adept_cycle(3.0))
    check = robot.motor_check(j)
    assert check["limits_ok"] is False
    over = sorted(MOTORS.index(v["motor"]) for v in check["violations"])
    assert {v["limit"] for v in check["violations"]} == {"rms_torque"}
    assert over == [m for m in range(4) if check["rms_torque_ratio"][m] > 1.0]
    assert robot.motor_check(robot.joint_trajectory(pmc.adept_cycle(1.0)))["violations"] == []


def test_frequency_limit_per_limit(robot):
    limit = robot.frequency_limit()
    per = {k: limit[f"{k}_frequency"] for k in ("peak_torque", "speed", "rms_torque")}
    binding = min(per, key=per.get)
    assert limit["binding"] == binding
    assert limit["frequency"] == per[binding]
    # Measured on the default robot: the thermal limit binds, at 2.78 Hz (motor 2L).
    assert binding == "rms_torque" and limit["binding_motor"] == "psi_2L"
    assert per["rms_torque"] == pytest.approx(2.783, abs=0.01)

    def rms_ratio(f):
        j = robot.joint_trajectory(pmc.adept_cycle(f, samples=1001))
        return max(robot.motor_check(j)["rms_torque_ratio"])

    f = per["rms_torque"]
    assert rms_ratio(f) <= 1.0 < rms_ratio(f + 2e-3)
    low = robot.frequency_limit(f_max=1.0)
    assert low["binding"] is None and low["frequency"] == 1.0
