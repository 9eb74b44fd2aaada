"""The application layer from Python: ``pmc.Scenario``, ``pmc.run``, ``pmc.Report``, the typed
exceptions and pickling.

``pmc.run`` and ``pmc run`` are two doors onto one library call (``pmc_cli::pipeline``): their
summaries must be the same object, number for number.
"""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

import pmc

EXAMPLES = ["cycle.toml", "schedule.toml", "simulate.toml"]


def _without_run_specifics(summary: dict) -> dict:
    """The summary without what differs by where and when it ran: the files written and the
    sweep's wall time."""
    s = copy.deepcopy(summary)
    s.pop("outputs", None)
    if "sweep" in s:
        s["sweep"].pop("wall_time_s", None)
    return s


@pytest.mark.parametrize("example", EXAMPLES)
def test_run_summary_equals_the_cli_json(pmc_json, repo_root, tmp_path, example):
    path = repo_root / "examples" / example
    from_cli = pmc_json("run", path, "--out", tmp_path)
    report = pmc.run(pmc.Scenario.from_toml(path))
    assert report.summary["outputs"] == []
    assert _without_run_specifics(report.summary) == _without_run_specifics(from_cli)
    assert report.summary == json.loads(report.summary_json())


def test_scenario_from_dict_equals_from_toml(repo_root):
    path = repo_root / "examples" / "schedule.toml"
    from_file = pmc.Scenario.from_toml(path)
    again = pmc.Scenario.from_dict(from_file.to_dict())
    assert again == from_file
    assert pmc.Scenario.from_toml_str(from_file.to_toml()) == from_file


def test_scenario_from_dict_fills_defaults_and_rejects_unknown_keys():
    s = pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": 2.0}})
    d = s.to_dict()
    assert d["trajectory"]["frequency"] == 2.0
    assert d["trajectory"]["samples"] == 1001
    with pytest.raises(pmc.InvalidSettingError, match="frequencyy"):
        pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequencyy": 2.0}})
    with pytest.raises(pmc.InvalidSettingError, match="samples"):
        pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": 2.0, "samples": 1}})


def test_run_agrees_with_the_schedule_binding(robot):
    """The scenario's schedule and ``Robot.schedule`` with the same settings are one call."""
    report = pmc.run(
        pmc.Scenario.from_dict(
            {
                "trajectory": {"kind": "adept", "frequency": 2.0},
                "schedule": {"method": "auto", "max_frequency": False},
                "output": {"trace": False},
            }
        )
    )
    direct = robot.schedule(pmc.adept_cycle(2.0), method="auto")
    s = report.schedule
    assert s is not None
    np.testing.assert_array_equal(s.t_after, direct.t_after)
    np.testing.assert_array_equal(s.torque_after, direct.torque_after)
    assert report.summary["schedule"]["peak_torque_reduction"] == direct.peak_torque_reduction


def test_write_mcap_and_outputs(tmp_path):
    scenario = pmc.Scenario.from_dict(
        {
            "trajectory": {"kind": "adept", "frequency": 1.0, "samples": 201},
            "output": {"dir": str(tmp_path / "out"), "summary_json": "summary.json"},
        }
    )
    report = pmc.run(scenario)
    assert not (tmp_path / "out").exists(), "pmc.run writes nothing"
    report.write_mcap(tmp_path / "trace.mcap")
    data = (tmp_path / "trace.mcap").read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    written = [Path(p) for p in report.write_outputs()]
    assert {p.name for p in written} == {"trace.mcap", "summary.json"}
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert _without_run_specifics(on_disk) == _without_run_specifics(report.summary)
    with pytest.raises(pmc.FileAccessError):
        report.write_mcap(tmp_path / "no" / "such" / "dir" / "trace.mcap")


# Each exception class is raised by the case it names, and every one is a ValueError.
def test_exception_hierarchy():
    for cls in [
        pmc.UnreachablePoseError,
        pmc.SingularPoseError,
        pmc.InvalidSettingError,
        pmc.SimulationDivergedError,
        pmc.TrajectoryDataError,
        pmc.InfeasibleScheduleError,
        pmc.LimitsExceededError,
        pmc.FileAccessError,
    ]:
        assert issubclass(cls, pmc.PmcError)
        assert cls.__module__ == "pmc"
    assert issubclass(pmc.PmcError, ValueError)


def test_unreachable_pose(robot):
    with pytest.raises(pmc.UnreachablePoseError, match="unreachable"):
        robot.inverse_kinematics([0.0, 0.0, -5.0, 0.0])


def test_unreachable_scenario():
    s = pmc.Scenario.from_dict(
        {"trajectory": {"kind": "adept", "frequency": 1.0, "adept": {"width": 5.0}}}
    )
    with pytest.raises(pmc.UnreachablePoseError, match="not reachable"):
        pmc.run(s)


def test_invalid_setting(robot):
    with pytest.raises(pmc.InvalidSettingError, match="sample_rate"):
        robot.schedule(pmc.adept_cycle(1.0), method="auto", sample_rate=-1.0)


def test_bad_trajectory_file(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,phi\n0,0,0,-0.8,0\n0,0,0,-0.8,0\n")
    with pytest.raises(pmc.TrajectoryDataError):
        pmc.CartesianTrajectory.from_csv(bad)


def test_diverged_simulation():
    """Open loop (feed-forward only) from an initial error just inside a tight divergence
    bound: the error grows past it (at t = 0.41 s). An initial error beyond the bound is a bad
    setting, not a divergence."""
    s = pmc.Scenario.from_dict(
        {
            "trajectory": {"kind": "adept", "frequency": 1.0},
            "controller": {"kind": "feedforward"},
            "simulation": {
                "cycles": 1,
                "initial_error": [0.009, 0.0, 0.0, 0.0],
                "max_tracking_error": 0.01,
            },
            "output": {"trace": False},
        }
    )
    with pytest.raises(pmc.SimulationDivergedError, match="diverged"):
        pmc.run(s)


def test_infeasible_schedule(robot):
    """No smooth re-timing within the cycle time meets a torque-rate bound of 1e-6 N m/s."""
    with pytest.raises(pmc.InfeasibleScheduleError):
        robot.schedule(pmc.adept_cycle(1.0), method="smooth", torque_rate_limit=1e-6, knots=16)


def test_limits_exceeded_is_a_strict_run(run_pmc, tmp_path):
    """The command line's --strict failure is the LimitsExceeded kind; from Python the summary
    says so instead (limits_ok), since pmc.run does not exit."""
    report = pmc.run(
        pmc.Scenario.from_dict(
            {"trajectory": {"kind": "adept", "frequency": 4.0}, "output": {"trace": False}}
        )
    )
    assert report.summary["limits_ok"] is False
    cli = run_pmc("torques", "--frequency", "4", "--strict", "--out", tmp_path, timeout=120)
    assert cli.returncode != 0 and "limits exceeded" in cli.stderr


# Pickle and deep-copy round trips are exact.
def test_pickle_robot_and_trajectories(robot):
    r = pmc.Robot.from_toml_str(robot.to_toml_str())
    again = pickle.loads(pickle.dumps(r))
    assert again.to_toml_str() == r.to_toml_str()
    traj = pmc.adept_cycle(1.3, samples=101)
    t2 = pickle.loads(pickle.dumps(traj))
    for name in ["t", "x", "xd", "xdd"]:
        np.testing.assert_array_equal(getattr(t2, name), getattr(traj, name))
    joint = robot.joint_trajectory(traj)
    j2 = copy.deepcopy(joint)
    for name in ["t", "psi", "psi_d", "psi_dd"]:
        np.testing.assert_array_equal(getattr(j2, name), getattr(joint, name))


def test_pickle_scenario(repo_root):
    s = pmc.Scenario.from_toml(repo_root / "examples" / "simulate.toml")
    assert pickle.loads(pickle.dumps(s)) == s
    assert copy.deepcopy(s) == s


def _assert_same(a, b, where="") -> None:
    """Exact equality of nested dicts, lists and arrays."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple, np.ndarray)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=where)
    else:
        assert a == b, where


@pytest.mark.parametrize("method", ["auto", "optimal", "smooth"])
def test_pickle_schedule_is_exact(robot, method):
    """Each kind of re-timing (Gaussian, speed profile, spline) survives pickling bit for bit,
    arrays and the continuous motion alike."""
    # `knots` for smooth only: a setting the method does not use is an error (issue 24).
    extra = {"knots": 32} if method == "smooth" else {}
    s = robot.schedule(pmc.adept_cycle(1.0, samples=201), method=method, sample_rate=2000.0, **extra)
    again = pickle.loads(pickle.dumps(s))
    for name in ["t_after", "torque_after", "c_t", "t_original", "psi_dd_before"]:
        np.testing.assert_array_equal(getattr(again, name), getattr(s, name), err_msg=name)
    _assert_same(again.effort_after, s.effort_after)
    for t in [0.0, 0.123456, 0.5, 0.999]:
        for a, b in zip(again.at(t), s.at(t)):
            np.testing.assert_array_equal(a, b)
    assert copy.deepcopy(s).peak_torque_reduction == s.peak_torque_reduction


def test_pickle_simulation_result_is_exact(robot):
    r = robot.simulate(pmc.adept_cycle(2.0, samples=201), controller="lqr", cycles=1, sample_rate=2000.0)
    again = pickle.loads(pickle.dumps(r))
    for name in ["t", "psi", "tau", "tau_ff"]:
        np.testing.assert_array_equal(getattr(again, name), getattr(r, name), err_msg=name)
    _assert_same(again.summary, r.summary)


def test_pickled_state_is_validated():
    """A tampered state is refused with a message, not accepted into an invalid trajectory."""
    traj = pmc.adept_cycle(1.0, samples=11)
    s = pmc.Robot().schedule(traj, method="none", sample_rate=100.0)
    ctor, (state,) = s.__reduce__()
    bad = state.replace('"t":[0.0,', '"t":[5.0,', 1)
    assert bad != state
    with pytest.raises(pmc.InvalidSettingError, match="bad pickled state"):
        ctor(bad)


def test_outputs_are_all_or_nothing(tmp_path):
    """When one output cannot be written, none is: the folder is left exactly as it was."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "trace.mcap").write_bytes(b"old trace")
    (out / "summary.json").mkdir()  # the second output cannot be a file
    before = sorted(p.name for p in out.iterdir())
    report = pmc.run(
        pmc.Scenario.from_dict(
            {
                "trajectory": {"kind": "adept", "frequency": 1.0, "samples": 101},
                "output": {"dir": str(out), "summary_json": "summary.json"},
            }
        )
    )
    with pytest.raises(pmc.FileAccessError, match="summary.json"):
        report.write_outputs()
    assert sorted(p.name for p in out.iterdir()) == before
    assert (out / "trace.mcap").read_bytes() == b"old trace"


def test_max_frequency_ends_for_any_tolerance(robot):
    """The bisection's tolerance is floored at the float spacing: tol = 1e-16 returns."""
    f = robot.max_frequency(method="none", samples=101, tol=1e-16)
    assert f is not None and 0.0 < f < 20.0


def test_pickle_report_round_trip(tmp_path, write_scenario):
    """A Report pickles through serde, without running again: the copy's summary is the
    original's to the byte (the sweep's wall time included), its trajectories are the same
    arrays, and it writes the same trace, byte for byte. A CSV scenario's copy still works when
    the file is gone (nothing is read again)."""
    scenario = {
        "trajectory": {"kind": "adept", "frequency": 2.0, "samples": 201},
        "schedule": {"method": "auto"},
        "controller": {"kind": "lqr", "sample_rate": 4000.0},
        "simulation": {"cycles": 1},
        "output": {"trace": False},
    }
    report = pmc.run(pmc.Scenario.from_dict(scenario))
    report.write_mcap(tmp_path / "original.mcap")
    for k, again in enumerate((pickle.loads(pickle.dumps(report)), copy.deepcopy(report))):
        assert isinstance(again, pmc.Report)
        assert again.summary_json() == report.summary_json()
        assert again.scenario == report.scenario
        for name in ("t", "x", "xd", "xdd"):
            np.testing.assert_array_equal(getattr(again.trajectory, name), getattr(report.trajectory, name))
        np.testing.assert_array_equal(again.joint_trajectory.psi, report.joint_trajectory.psi)
        again.write_mcap(tmp_path / f"copy{k}.mcap")
        assert (tmp_path / f"copy{k}.mcap").read_bytes() == (tmp_path / "original.mcap").read_bytes()
    csv = tmp_path / "line.csv"
    csv.write_text("t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,0.32,0.3,-0.42,0\n1,0.3,0.3,-0.42,0\n")
    path = write_scenario(f'[trajectory]\nkind = "csv"\npath = "{csv}"\n[output]\ntrace = false\n')
    r = pmc.run(pmc.Scenario.from_toml(path))
    state = pickle.dumps(r)
    csv.unlink()
    assert pickle.loads(state).summary_json() == r.summary_json()
    with pytest.raises(pmc.PmcError, match="Report: bad pickled state"):
        pmc.Report._from_state("{}")


# Each Python entry point gives the CLI shortcut's numbers for the same settings.
_SIM_ARGS = {"frequency": 2.0, "samples": 201, "cycles": 1, "sample_rate": 4000.0}


@pytest.mark.parametrize("controller", ["lqr", "pid"])
def test_simulate_equals_the_cli_json(robot, pmc_json, controller):
    a = _SIM_ARGS
    cli = pmc_json(
        "simulate", "--frequency", a["frequency"], "--samples", a["samples"], "--cycles", a["cycles"],
        "--sample-rate", a["sample_rate"], "--controller", controller,
    )["simulation"]
    py = robot.simulate(
        pmc.adept_cycle(a["frequency"], samples=a["samples"]), controller=controller,
        cycles=a["cycles"], sample_rate=a["sample_rate"], record=False,
    ).summary.to_dict()
    # The CLI's object adds how the run was made (schedule, feed-forward, trace stride).
    assert {k: cli[k] for k in py} == py
    assert set(cli) - set(py) == {"schedule", "feed_forward", "mcap_stride"}


def test_sweep_equals_the_cli_json(robot, pmc_json):
    cli = pmc_json(
        "sweep", "--frequencies", "1,2", "--samples", 101, "--cycles", 1, "--method", "table1",
        "--sample-rate", 4000,
    )["sweep"]
    py = robot.sweep([1.0, 2.0], schedule="table1", samples=101, cycles=1, sample_rate=4000.0)
    assert len(py) == 8 and [p.to_dict() for p in py] == cli["points"]
    assert all(isinstance(p, pmc.SweepPoint) and isinstance(p.summary, pmc.SimulationSummary) for p in py)


def test_a_motionless_cycle_reports_no_nan(robot, run_pmc, pmc_json, tmp_path):
    """Zero over zero (the acceleration cut of a cycle that does not move) is not applicable:
    None in Python, null in the JSON, n/a in the text, never NaN."""
    csv = tmp_path / "still.csv"
    csv.write_text("t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,0.3,0.3,-0.42,0\n1,0.3,0.3,-0.42,0\n")
    for method in ("none", "auto", "table1"):
        s = robot.schedule(pmc.CartesianTrajectory.from_csv(csv), method=method, sample_rate=1000.0)
        assert s.peak_acceleration_reduction is None
        assert s.peak_torque_reduction == pytest.approx(0.0, abs=1e-12)  # it holds against gravity
        assert "nan" not in repr(s).lower()
        text = run_pmc("schedule", "--trajectory", csv, "--method", method)
        assert text.returncode == 0, text.stderr
        assert "NaN" not in text.stdout and "n/a" in text.stdout
        summary = pmc_json("schedule", "--trajectory", csv, "--method", method)["schedule"]
        assert summary["peak_acceleration_reduction"] is None
        assert summary["peak_torque_reduction"] == s.peak_torque_reduction
    report = pmc.run(pmc.Scenario.from_dict({"trajectory": {"kind": "csv", "path": str(csv)}, "schedule": {"method": "auto"}, "output": {"trace": False}}))
    assert report.summary["schedule"]["peak_acceleration_reduction"] is None
    assert "NaN" not in report.text and "nan" not in report.summary_json().lower()


def _circle_csv(path, turns, derivatives=False):
    """An 80 mm circle at z = -0.5 m, ``turns`` of it in 1 s at constant speed, 201 samples."""
    t = np.linspace(0.0, 1.0, 201)
    w = 2 * np.pi * turns
    x, y = 0.08 * np.cos(w * t), 0.08 * np.sin(w * t)
    cols = [t, x, y, np.full_like(t, -0.5), np.zeros_like(t)]
    header = "t,x,y,z,phi"
    if derivatives:
        zero = np.zeros_like(t)
        cols += [-w * y, w * x, zero, zero, -w * w * x, -w * w * y, zero, zero]
        header += ",xd,yd,zd,phid,xdd,ydd,zdd,phidd"
    rows = "\n".join(",".join(f"{v:.17g}" for v in row) for row in zip(*cols))
    path.write_text(f"{header}\n{rows}\n")
    return path


def test_a_closed_csv_is_a_cycle_and_an_open_moving_one_is_refused(robot, run_pmc, pmc_json, tmp_path):
    """A CSV circle whose last pose is its first moves through its seam: every method re-times
    it as a cycle, so that optimal's bound lies at or below smooth as run (smooth's spline is
    periodic) and below the motion as given, in Python and in the CLI alike. Half a circle with
    its derivatives moves at both ends and does not close: refused with the rate at t = 0."""
    closed = pmc.CartesianTrajectory.from_csv(_circle_csv(tmp_path / "circle.csv", 1.0))
    optimal = robot.schedule(closed, method="optimal", sample_rate=5000.0)
    smooth = robot.schedule(closed, method="smooth", sample_rate=5000.0)
    bound = optimal.optimal_bound
    assert bound <= smooth.effort_after.peak_torque_ratio * (1 + 5e-3)
    assert bound < optimal.effort_before.peak_torque_ratio
    assert optimal.effort_after.peak_torque_ratio == pytest.approx(bound, rel=5e-3)
    cli = pmc_json("schedule", "--trajectory", tmp_path / "circle.csv", "--method", "smooth")["schedule"]
    assert cli["peak_torque_ratio_after"] >= cli["optimal_grid_bound"] * (1 - 5e-3)
    open_csv = _circle_csv(tmp_path / "half.csv", 0.5, derivatives=True)
    with pytest.raises(pmc.InvalidSettingError, match="t = 0.*does not close"):
        robot.schedule(pmc.CartesianTrajectory.from_csv(open_csv), method="auto")
    proc = run_pmc("schedule", "--trajectory", open_csv, "--method", "smooth")
    assert proc.returncode != 0 and "does not close" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
