"""What a newcomer meets first. A schedule runs as planned at any rate: ``robot.simulate`` takes
the ``Schedule`` itself and evaluates its exact clock at the controller's own instants, so the
torque a user simulates is the torque the schedule reported; a sampled trajectory asked to run
faster than its samples says how it is read between them. A missing file is one exception class
everywhere."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import pmc


def _peak_ratio(torques_nm, robot: pmc.Robot) -> float:
    return max(torques_nm) / robot.motor_peak_torque


@pytest.mark.parametrize("rate", [10_000.0, 20_000.0, 7_000.0])
def test_a_schedule_simulated_at_any_rate_gives_the_reported_peak(robot, rate):
    """The optimal re-timing at 3 Hz, simulated open loop (feed-forward only, saturated at the
    peak torque as by default; the schedule stays below it) at rates of its own and others: the
    applied torque is its inverse dynamics at the controller's instants, so its peak equals the
    schedule's reported peak (evaluated at 10 kHz) to the difference the sampling instants make
    (0.5 %), not the several percent that reading the sampled trajectory between samples
    loses."""
    s = robot.schedule(pmc.adept_cycle(3.0, samples=1001), method="optimal")
    reported = s.effort_after.peak_torque_ratio
    assert reported < 1.0
    run = robot.simulate(s, controller="feedforward", sample_rate=rate, cycles=1)
    simulated = _peak_ratio(run.summary.max_torque_nm, robot)
    print(f"optimal at 3 Hz, {rate:.0f} Hz: reported {reported:.5f}, simulated {simulated:.5f}")
    assert simulated == pytest.approx(reported, rel=5e-3)


def test_the_sampled_trajectory_run_faster_than_its_samples_warns(robot):
    s = robot.schedule(pmc.adept_cycle(3.0, samples=1001), method="smooth")
    with pytest.warns(UserWarning, match="quintic Hermite interpolant"):
        robot.simulate(s.trajectory, controller="lqr", sample_rate=20_000.0, cycles=1)
    # At its own rate there is nothing to say.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot.simulate(s.trajectory, controller="lqr", sample_rate=10_000.0, cycles=1)


def test_a_schedule_and_its_trajectory_agree_at_its_own_rate(robot):
    """At the rate it was sampled at, the trajectory and the schedule are the same reference."""
    s = robot.schedule(pmc.adept_cycle(2.0, samples=1001), method="smooth")
    a = robot.simulate(s, controller="lqr", cycles=2).summary
    b = robot.simulate(s.trajectory, controller="lqr", cycles=2).summary
    np.testing.assert_allclose(a.max_torque_nm, b.max_torque_nm, rtol=1e-6)


def test_simulate_rejects_what_is_not_a_reference(robot):
    with pytest.raises(ValueError, match="expected a Schedule or a CartesianTrajectory"):
        robot.simulate([1.0, 2.0])


@pytest.mark.parametrize(
    "read",
    [pmc.Robot.from_toml, pmc.CartesianTrajectory.from_csv, pmc.Scenario.from_toml],
    ids=["Robot.from_toml", "CartesianTrajectory.from_csv", "Scenario.from_toml"],
)
def test_a_missing_file_is_the_same_error_everywhere(tmp_path, read):
    missing = tmp_path / "no_such_file"
    with pytest.raises(pmc.FileAccessError, match="no_such_file"):
        read(missing)


def _public_callables():
    """Every public function of ``pmc`` and every public method of its classes."""
    import inspect

    for name in pmc.__all__:
        obj = getattr(pmc, name)
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and callable(member):
                    yield f"{name}.{attr}", getattr(obj, attr)
        elif callable(obj):
            yield name, obj


def test_help_shows_real_defaults():
    """``help()`` and ``inspect.signature`` give the defaults themselves, never ``...``."""
    import inspect

    seen = 0
    for name, f in _public_callables():
        try:
            sig = inspect.signature(f)
        except (TypeError, ValueError):
            continue
        seen += 1
        for p in sig.parameters.values():
            assert p.default is not Ellipsis, f"{name}({p.name}=...)"
    assert seen > 20, seen
    # And they are the defaults the functions use.
    samples = inspect.signature(pmc.adept_cycle).parameters["samples"].default
    assert len(pmc.adept_cycle(1.0).t) == samples == 1001
    sig = inspect.signature(pmc.Robot.schedule)
    assert sig.parameters["max_condition"].default == 1e4
