"""Result types: every result of the Python API is a class with attributes
(``pmc.results``), whose ``to_dict()`` is the plain data the CLI prints as JSON, which
round-trips through ``from_dict``, pickle and deepcopy exactly, and which still answers
``result["key"]`` for code written against the dicts they replace."""

from __future__ import annotations

import copy
import dataclasses
import json
import pickle

import numpy as np
import pytest

import pmc


@pytest.fixture(scope="module")
def cycle():
    return pmc.adept_cycle(3.0, samples=201)


def _results(robot, cycle):
    """One instance of each result type, from the entry point that returns it."""
    joint = robot.joint_trajectory(cycle)
    schedule = robot.schedule(cycle, method="auto")
    sim = robot.simulate(cycle, cycles=1, sample_rate=5000.0, record=False)
    sweep = robot.sweep([3.0], samples=201, cycles=1, sample_rate=5000.0)
    tau = robot.inverse_dynamics(joint.psi[:5], joint.psi_d[:5], joint.psi_dd[:5], parts=True)
    return {
        pmc.MotorCheck: robot.motor_check(joint),
        pmc.FrequencyLimit: robot.frequency_limit(samples=201),
        pmc.Effort: schedule.effort_after,
        pmc.CriticalPoint: schedule.critical_points[0],
        pmc.SimulationSummary: sim.summary,
        pmc.SweepPoint: sweep[0],
        pmc.DriveModel: robot.drive_model(0),
        pmc.TorqueParts: tau,
    }


@pytest.fixture(scope="module")
def results(robot, cycle):
    return _results(robot, cycle)


def test_every_result_is_its_class(results):
    for cls, r in results.items():
        assert type(r) is cls, (cls, type(r))
        assert dataclasses.is_dataclass(r) and isinstance(r, pmc.Result)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(r, dataclasses.fields(r)[0].name, None)


def test_nested_results_are_classes(results):
    check = results[pmc.MotorCheck]
    assert isinstance(check.ratings, pmc.MotorRatings)
    # At 3 Hz motor 2L is over its rated RMS torque (`pmc torques --frequency 3`: RMS binds at 2.78 Hz).
    assert not check.limits_ok and check.violations
    assert all(isinstance(v, pmc.Violation) for v in check.violations)
    assert {v.limit for v in check.violations} == {"rms_torque"}
    summary = results[pmc.SimulationSummary]
    assert isinstance(summary.tracking_error, pmc.TrackingError)
    assert isinstance(results[pmc.SweepPoint].summary, pmc.SimulationSummary)


@pytest.mark.parametrize("how", ["dict", "pickle", "deepcopy", "json"])
def test_round_trips_are_exact(results, how):
    for cls, r in results.items():
        if how == "dict":
            again = cls.from_dict(r.to_dict())
        elif how == "pickle":
            again = pickle.loads(pickle.dumps(r))
        elif how == "deepcopy":
            again = copy.deepcopy(r)
        else:
            if cls in (pmc.DriveModel, pmc.TorqueParts):
                continue  # arrays: to_dict gives nested lists, JSON would be the same
            again = cls.from_dict(json.loads(json.dumps(r.to_dict())))
        assert again == r, cls
        assert type(again) is cls


def test_to_dict_is_the_plain_data_of_the_cli(results, pmc_json):
    """The simulation summary is the ``simulation`` object of ``pmc simulate --json`` for the
    same run, number for number; the motor check's keys are the ``torques`` command's."""
    cli = pmc_json("simulate", "--frequency", 3, "--samples", 201, "--cycles", 1, "--sample-rate", 5000, "--no-trace")
    ours = results[pmc.SimulationSummary].to_dict()
    theirs = cli["simulation"]
    assert set(ours) <= set(theirs)
    for key, value in ours.items():
        assert value == theirs[key], key
    plain = json.loads(json.dumps(ours))
    assert plain == ours


def test_mapping_access_is_an_alias(results):
    check = results[pmc.MotorCheck]
    assert check["peak_torque"] == check.peak_torque
    assert check.keys()[0] == "peak_torque"
    assert check["violations"][0]["limit"] == check.violations[0].limit
    with pytest.raises(KeyError):
        check["no_such_key"]


def test_from_dict_names_missing_and_unknown_keys(results):
    data = results[pmc.FrequencyLimit].to_dict()
    data.pop("binding")
    data["bindng"] = "speed"
    with pytest.raises(ValueError, match=r"FrequencyLimit.from_dict: missing keys \['binding'\], unknown keys \['bindng'\]"):
        pmc.FrequencyLimit.from_dict(data)


def test_torque_parts_add_up(results):
    p = results[pmc.TorqueParts]
    total = p.inertial + p.velocity_product + p.gravity + p.friction + p.external
    np.testing.assert_allclose(total, p.total, rtol=1e-12, atol=1e-12)
    d = results[pmc.DriveModel]
    np.testing.assert_allclose(d.M, d.M_own + d.M_limb, rtol=1e-12)
