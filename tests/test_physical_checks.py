"""Checks that refuse physically meaningless runs instead of reporting numbers for them."""

from __future__ import annotations

import pytest

import pmc


@pytest.mark.parametrize("rate", [2.0, 1e-9, 60.0])
def test_sample_rate_below_a_few_periods_per_cycle_is_an_error(robot, rate):
    """At 4 Hz, 2 Hz or 1e-9 Hz control (0 or a fraction of a period per cycle) a run would
    track nothing and report 0.0000 mm of error, so it is refused; 60 Hz gives 15 periods per
    cycle, still below 20."""
    with pytest.raises(pmc.InvalidSettingError, match="controller.sample_rate .*fewer than 20 control periods"):
        robot.simulate(pmc.adept_cycle(4.0, samples=101), controller="lqr", sample_rate=rate, cycles=1)


def test_sample_rate_below_the_controller_bandwidth_is_an_error(robot):
    """A PID of 30 Hz bandwidth (poles at 2 pi 30 rad/s) sampled at 50 Hz on a slow cycle."""
    with pytest.raises(pmc.InvalidSettingError, match="twice the frequency of the fastest closed-loop pole"):
        robot.simulate(pmc.adept_cycle(0.1, samples=101), controller="pid", sample_rate=50.0, cycles=1)


def test_recorded_periods_are_bounded(robot):
    with pytest.raises(pmc.InvalidSettingError, match="may be recorded"):
        robot.simulate(pmc.adept_cycle(1.0, samples=101), cycles=1000, sample_rate=10_000.0)


def test_condition_number_bound():
    """The Adept cycle reaches a condition number of 142: within the default bound (1e4), not
    within a bound of 100, and the error names the sample and the key to raise."""
    base = {"trajectory": {"kind": "adept", "frequency": 1.0, "samples": 201}, "output": {"trace": False}}
    pmc.run(pmc.Scenario.from_dict(base))
    tight = {**base, "dynamics": {"max_condition": 100.0, "frequency_limit": False}}
    with pytest.raises(pmc.SingularPoseError, match=r"condition number 1\.\d+e2 at sample \d+ .*dynamics.max_condition"):
        pmc.run(pmc.Scenario.from_dict(tight))
    with pytest.raises(pmc.InvalidSettingError, match="max_condition"):
        pmc.run(pmc.Scenario.from_dict({**base, "dynamics": {"max_condition": 0.5}}))


def test_python_applies_the_pipelines_condition_bound(robot):
    """Robot.schedule and Robot.simulate check the cycle as pmc.run does (one library
    function): the same error, word for word, for the same bound; the default bound (1e4) passes
    the Adept cycle (142)."""
    cycle = pmc.adept_cycle(1.0, samples=201)
    scenario = {
        "trajectory": {"kind": "adept", "frequency": 1.0, "samples": 201},
        "dynamics": {"max_condition": 100.0, "frequency_limit": False},
        "output": {"trace": False},
    }
    with pytest.raises(pmc.SingularPoseError) as from_run:
        pmc.run(pmc.Scenario.from_dict(scenario))
    with pytest.raises(pmc.SingularPoseError) as from_schedule:
        robot.schedule(cycle, method="none", max_condition=100.0)
    with pytest.raises(pmc.SingularPoseError) as from_simulate:
        robot.simulate(cycle, cycles=1, record=False, max_condition=100.0)
    assert str(from_schedule.value) == str(from_run.value)
    assert str(from_simulate.value) == str(from_run.value)
    robot.schedule(cycle, method="none")
    robot.simulate(cycle, cycles=1, record=False)
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(pmc.InvalidSettingError, match="max_condition"):
            robot.schedule(cycle, method="none", max_condition=bad)
        with pytest.raises(pmc.InvalidSettingError, match="max_condition"):
            robot.simulate(cycle, cycles=1, max_condition=bad)
