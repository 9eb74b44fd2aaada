"""Hardening, second round (issue 24): every value from outside is validated where it enters.

- every result class refuses tampered and truncated states, wrong types, missing and unknown
  keys with a ``pmc`` error naming the field, never a panic;
- the Python settings path, fuzzed with random keys and values of random types, gives only a
  ``pmc`` error or a result;
- outputs never destroy data: an output over an input or another output (through ``..``,
  symlinks, relative against absolute), a device node, a FIFO or a directory is refused;
- Ctrl-C stops ``smooth`` and a large ``write_mcap`` (latency printed, not asserted), and a
  ``write_mcap`` either leaves no file or completes and returns normally.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import stat
import time
from pathlib import Path

import numpy as np
import pytest

import pmc


def _is_panic(e: BaseException) -> bool:
    return type(e).__name__ == "PanicException"


@pytest.fixture(scope="module")
def cycle():
    return pmc.adept_cycle(3.0, samples=201)


@pytest.fixture(scope="module")
def schedule(robot, cycle):
    return robot.schedule(cycle, method="auto", sample_rate=2000.0)


@pytest.fixture(scope="module")
def smooth_schedule(robot, cycle):
    return robot.schedule(cycle, method="smooth", knots=16, sample_rate=2000.0)


@pytest.fixture(scope="module")
def simulation(robot, cycle):
    return robot.simulate(cycle, cycles=1, sample_rate=2000.0)


@pytest.fixture(scope="module")
def report():
    scenario = pmc.Scenario.from_dict(
        {
            "trajectory": {"kind": "adept", "frequency": 2.0, "samples": 201},
            "schedule": {"method": "auto", "sample_rate": 2000.0, "max_frequency": False},
            "dynamics": {"frequency_limit": False},
            "controller": {"kind": "pid", "sample_rate": 2000.0},
            "simulation": {"cycles": 1},
        }
    )
    return pmc.run(scenario)


# ---------------------------------------------------------------- pickled states (Rust classes)


def _state(obj) -> tuple:
    ctor, (state,) = obj.__reduce__()
    return ctor, json.loads(state)


def _tamper(data: dict, path: list, value) -> dict:
    """A deep copy of `data` with the entry at `path` set to `value` (or removed if `value` is
    `_DROP`, or the list there shortened if `_SHORTEN`)."""
    data = json.loads(json.dumps(data))
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DROP:
        del node[path[-1]]
    elif value is _SHORTEN:
        node[path[-1]] = node[path[-1]][:-1]
    else:
        node[path[-1]] = value
    return data


_DROP, _SHORTEN = object(), object()

# (fixture, path in the state, tampered value, words the message must contain)
_TAMPERED = [
    ("schedule", ["c_t"], _SHORTEN, "c_t"),
    ("schedule", ["t_original"], _SHORTEN, "t_original"),
    ("schedule", ["after", "torque"], _SHORTEN, "after.torque"),
    ("schedule", ["before", "effort", "peak_torque"], [1.0, 2.0], "before.effort.peak_torque"),
    ("schedule", ["c_t", 0], "fast", "c_t[0]"),
    ("schedule", ["method"], "quick", "method"),
    ("schedule", ["regions"], None, "regions"),
    ("schedule", ["critical_points", 0, "motor"], 9, "critical_points[0].motor"),
    ("schedule", ["path"], _DROP, "path"),
    ("schedule", ["extra"], 1, "extra"),
    ("smooth_schedule", ["retiming", "Spline", "sigma"], _SHORTEN, "retiming.Spline"),
    ("smooth_schedule", ["retiming", "Spline", "spline", "coefficients", 0], -1.0, "coefficients"),
    ("smooth_schedule", ["retiming", "Spline", "period"], 0.0, "period"),
    ("simulation", ["history", "tau"], _SHORTEN, "history.tau"),
    ("simulation", ["history", "t", 0], None, "history.t[0]"),
    ("simulation", ["summary", "sample_rate_hz"], -5.0, "sample_rate_hz"),
    ("simulation", ["summary", "max_torque_nm"], [1.0], "max_torque_nm"),
    ("simulation", ["summary", "cycles"], "one", "cycles"),
    ("report", ["trace", "robot", "geometry", "l"], -0.1, "geometry.l"),
    ("report", ["trace", "condition"], _SHORTEN, "trace.condition"),
    ("report", ["trace", "torques"], _SHORTEN, "trace.torques"),
    ("report", ["trace", "joint", "t"], _SHORTEN, "trace.joint"),
    ("report", ["trace", "stride"], 0, "trace.stride"),
    ("report", ["trace", "schedule", "c_t"], _SHORTEN, "trace.schedule.c_t"),
    ("report", ["trace", "simulation", "history", "psi"], _SHORTEN, "history.psi"),
    ("report", ["trace", "simulation", "stride"], 0, "simulation.stride"),
    ("report", ["scenario", "trajectory", "samples"], 1, "trajectory.samples"),
    ("report", ["summary"], _DROP, "summary"),
]


@pytest.mark.parametrize("which, path, value, words", _TAMPERED, ids=lambda v: str(v)[:30] if isinstance(v, str) else None)
def test_tampered_pickle_state_is_a_pmc_error_naming_the_field(request, which, path, value, words):
    obj = request.getfixturevalue(which)
    ctor, data = _state(obj)
    bad = json.dumps(_tamper(data, path, value))
    try:
        ctor(bad)
    except pmc.PmcError as e:
        assert isinstance(e, pmc.InvalidSettingError), e
        assert words in str(e), str(e)
        assert "bad pickled state" in str(e)
    except BaseException as e:  # a panic or another class is a failure
        pytest.fail(f"{type(e).__name__}: {e}")
    else:
        pytest.fail(f"tampered state {path} = {value!r} accepted")


@pytest.mark.parametrize("which", ["schedule", "smooth_schedule", "simulation", "report"])
def test_truncated_and_wrong_type_states_are_pmc_errors(request, which):
    obj = request.getfixturevalue(which)
    ctor, (state,) = obj.__reduce__()
    # The untampered state loads, and writes the same trace for a report.
    again = ctor(state)
    assert again.__reduce__()[1][0] == state
    for cut in (0, 1, len(state) // 3, len(state) - 1):
        with pytest.raises(pmc.PmcError, match="bad pickled state"):
            ctor(state[:cut])
    for wrong in (None, 5, b"{}", ["x"], "[]", "{}", "null", state + " x"):
        with pytest.raises(pmc.PmcError, match="bad pickled state"):
            ctor(wrong)


def test_a_loaded_report_writes_its_trace(report, tmp_path):
    again = pickle.loads(pickle.dumps(report))
    path = tmp_path / "again.mcap"
    again.write_mcap(path)
    assert path.stat().st_size > 0


# ---------------------------------------------------------------- from_dict (dataclass results)


def _results(robot, cycle, schedule, simulation):
    joint = robot.joint_trajectory(cycle)
    tau = robot.inverse_dynamics(joint.psi[:5], joint.psi_d[:5], joint.psi_dd[:5], parts=True)
    return [
        robot.motor_check(joint),
        robot.frequency_limit(samples=201),
        schedule.effort_after,
        schedule.critical_points[0],
        simulation.summary,
        robot.drive_model(0),
        tau,
    ]


def _leaves(data, path=()):
    """Every (path, value) of nested plain data, lists of dicts included."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(data, (list, tuple)) and data and isinstance(data[0], (dict, list, tuple)):
        for i, v in enumerate(data):
            yield from _leaves(v, (*path, i))
    else:
        yield path, data


def _set(data, path, value):
    data = json.loads(json.dumps(data))
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return data


def _name(path) -> str:
    """The field as messages write it: `ratings.peak_torque`, `violations[0].motor`."""
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) else f".{k}"
    return out


@pytest.mark.parametrize("index", range(7))
def test_from_dict_and_setstate_refuse_bad_fields_naming_them(robot, cycle, schedule, simulation, index):
    result = _results(robot, cycle, schedule, simulation)[index]
    cls = type(result)
    data = result.to_dict()
    assert cls.from_dict(data) == result
    assert cls.from_dict(json.loads(json.dumps(data))) == result
    checked = 0
    for path, value in _leaves(data):
        wrongs = ["x", {"a": 1}, True] if not isinstance(value, (str, bool)) else [3.5, None, [1]]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            wrongs += [float("nan"), float("inf")]
        if isinstance(value, list):
            wrongs += [value[:-1] if value else [1.0], "abc"]
        for wrong in wrongs:
            bad = _set(data, path, wrong)
            for how in ("from_dict", "setstate"):
                try:
                    if how == "from_dict":
                        cls.from_dict(bad)
                    else:
                        obj = object.__new__(cls)
                        obj.__setstate__(bad)
                except pmc.PmcError as e:
                    field = _name(path)
                    assert field.lstrip(".") in str(e) or field.split("[")[0].lstrip(".") in str(e), (field, str(e))
                    checked += 1
                except BaseException as e:
                    pytest.fail(f"{cls.__name__} {_name(path)} = {wrong!r} ({how}): {type(e).__name__}: {e}")
                else:
                    # Accepted: only where the value is a valid one for the field (a None
                    # for an optional field, a string for a string).
                    assert wrong is None or isinstance(value, str), (cls.__name__, _name(path), wrong, how)
    assert checked > 0
    # Missing and unknown keys, and not a dict at all.
    first = next(iter(data))
    for bad in ({k: v for k, v in data.items() if k != first}, {**data, "unknown_key": 1}, [1, 2], "text", None):
        with pytest.raises(pmc.PmcError) as info:
            cls.from_dict(bad)
        if isinstance(bad, dict):
            assert first in str(info.value) or "unknown_key" in str(info.value)


def test_numpy_numbers_are_numbers_in_from_dict(robot):
    limit = robot.frequency_limit(samples=201)
    data = limit.to_dict()
    data = {k: (np.float64(v) if isinstance(v, float) else np.int64(v) if isinstance(v, int) and not isinstance(v, bool) else v) for k, v in data.items()}
    assert pmc.FrequencyLimit.from_dict(data) == limit


# ---------------------------------------------------------------- settings: names and numpy


def test_settings_errors_name_the_key_and_the_value(robot, cycle):
    with pytest.raises(pmc.InvalidSettingError, match=r"smooth\.knots.*\"x\""):
        robot.schedule(cycle, method="smooth", knots="x")
    with pytest.raises(pmc.InvalidSettingError, match=r"knots = nan: must be finite"):
        robot.schedule(cycle, method="smooth", knots=float("nan"))
    with pytest.raises(pmc.InvalidSettingError, match=r"trajectory\.frequency"):
        pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": "fast"}})
    with pytest.raises(pmc.InvalidSettingError, match=r"trajectory\.frequency = nan"):
        pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": float("nan")}})
    with pytest.raises(pmc.InvalidSettingError, match=r"schedule\.smooth\.knots"):
        pmc.Scenario.from_dict({"trajectory": {"kind": "adept"}, "schedule": {"method": "smooth", "smooth": {"knots": [1]}}})
    with pytest.raises(pmc.InvalidSettingError, match=r"kp"):
        robot.simulate(cycle, controller="pid", kp=object())


def test_numpy_scalars_and_0d_arrays_are_numbers(robot, cycle):
    s = pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": np.float32(2.0), "samples": np.int64(201)}})
    assert s == pmc.Scenario.from_dict({"trajectory": {"kind": "adept", "frequency": 2.0, "samples": 201}})
    a = robot.schedule(cycle, method="smooth", knots=np.int64(16), min_beta=np.array(1e-4), sample_rate=2000.0)
    b = robot.schedule(cycle, method="smooth", knots=16, min_beta=1e-4, sample_rate=2000.0)
    assert np.array_equal(a.c_t, b.c_t)


def test_a_setting_the_method_does_not_use_is_an_error(robot, cycle):
    with pytest.raises(pmc.InvalidSettingError, match=r"smooth\.torque_rate_limit = 20.*method smooth.*not of method auto"):
        robot.schedule(cycle, method="auto", torque_rate_limit=20.0)
    with pytest.raises(pmc.InvalidSettingError, match=r"max_speedup.*method optimal"):
        robot.schedule(cycle, method="smooth", max_speedup=4.0)
    # Defaults do not trip it, whatever the method.
    robot.schedule(cycle, method="auto", knots=200, max_speedup=10.0, sample_rate=2000.0)


def test_derived_and_absurd_rate_bounds_are_explained(robot):
    still = pmc.adept_cycle(1.0, samples=2)
    with pytest.raises(pmc.InvalidSettingError, match=r"derives to 0.*relative_torque_rate_limit.*torque_rate_limit"):
        robot.schedule(still, method="smooth", knots=16)
    cycle = pmc.adept_cycle(1.0, samples=201)
    for bound in (1e-300, 5e-324):
        with pytest.raises(pmc.InfeasibleScheduleError, match=r"torque_rate_limit = .*no re-timing") as info:
            robot.schedule(cycle, method="smooth", knots=16, torque_rate_limit=bound)
        assert "status" not in str(info.value)


def test_schedule_at_refuses_non_finite_times(schedule):
    for t in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(pmc.InvalidSettingError, match="must be finite"):
            schedule.at(t)
    x, _, _ = schedule.at(0.1)
    assert np.isfinite(x).all()


def test_frequency_limit_refuses_too_few_samples(robot):
    with pytest.raises(pmc.InvalidSettingError, match="samples = 2"):
        robot.frequency_limit(samples=2)


# ---------------------------------------------------------------- fuzz: the settings path

_KEYS = [
    "knots", "collocation", "torque_rate_limit", "jerk_limit", "relative_torque_rate_limit", "min_beta",
    "sample_rate", "periodic", "signal", "auto_gain", "table1", "smooth", "max_iterations", "kp", "cycles",
    "record", "saturate", "", "nope", "speed_limit", "warm_start",
]


def _random_value(r: random.Random, depth: int = 0):
    kinds = ["int", "float", "nan", "str", "none", "bool", "list", "dict", "np_int", "np_float", "np_0d", "np_arr", "object", "big", "bytes", "complex"]
    k = r.choice(kinds if depth < 2 else kinds[:7])
    return {
        "int": lambda: r.randint(-5, 500),
        "float": lambda: r.choice([0.0, -1.0, 1e-300, 5e-324, 1e300, r.uniform(-10, 1000)]),
        "nan": lambda: r.choice([float("nan"), float("inf")]),
        "str": lambda: r.choice(["", "x", "smooth", "auto", "torque", "1.5"]),
        "none": lambda: None,
        "bool": lambda: r.choice([True, False, np.bool_(True)]),
        "list": lambda: [_random_value(r, depth + 1) for _ in range(r.randint(0, 3))],
        "dict": lambda: {r.choice(_KEYS): _random_value(r, depth + 1) for _ in range(r.randint(0, 2))},
        "np_int": lambda: np.int64(r.randint(-3, 300)),
        "np_float": lambda: np.float32(r.uniform(-1, 100)),
        "np_0d": lambda: np.array(r.uniform(0, 50)),
        "np_arr": lambda: np.zeros((2, r.randint(1, 3))),
        "object": lambda: object(),
        "big": lambda: 2**80,
        "bytes": lambda: b"12",
        "complex": lambda: 1 + 2j,
    }[k]()


def test_fuzzed_settings_give_a_result_or_a_pmc_error(robot):
    """Seeded, bounded: 300 random settings dicts through schedule, simulate and
    Scenario.from_dict; anything but a result or a pmc error (TypeError, a panic, ...) fails."""
    r = random.Random(24)
    cycle = pmc.adept_cycle(1.0, samples=41)
    outcomes = {"ok": 0, "pmc error": 0}
    good = [("knots", 16), ("min_beta", np.float64(1e-3)), ("periodic", False), ("signal", "acceleration"),
            ("auto_gain", np.int64(1)), ("kp", 5.0), ("saturate", np.bool_(False)), ("speed_limit", True)]
    for i in range(300):
        kwargs = {r.choice(_KEYS) or "x": _random_value(r) for _ in range(r.randint(0, 2))}
        # Half the cases are mostly valid, so that the success path is fuzzed too.
        if r.random() < 0.5:
            kwargs = dict(r.sample(good, r.randint(1, 2)))
        target = r.choice(["schedule", "simulate", "scenario"])
        try:
            if target == "schedule":
                # Small and fast: few knots and a coarse as-run grid, whatever else is given.
                kwargs.setdefault("sample_rate", 500.0)
                robot.schedule(cycle, method=r.choice(["none", "auto", "smooth"]), **kwargs)
            elif target == "simulate":
                kwargs.setdefault("cycles", 1)
                kwargs.setdefault("sample_rate", 500.0)
                kwargs.setdefault("record", False)
                robot.simulate(cycle, controller=r.choice(["pid", "lqr"]), **kwargs)
            else:
                pmc.Scenario.from_dict({"trajectory": {"kind": "adept", **kwargs}, "schedule": dict(kwargs)})
            outcomes["ok"] += 1
        except pmc.PmcError:
            outcomes["pmc error"] += 1
        except KeyboardInterrupt:
            raise
        except BaseException as e:
            pytest.fail(f"case {i}: {target}({kwargs!r}) raised {type(e).__name__}: {e}")
    print(f"\nfuzzed settings: {outcomes}")
    assert outcomes["pmc error"] > 0


# ---------------------------------------------------------------- outputs never destroy data


@pytest.fixture()
def csv_scenario(tmp_path):
    csv = tmp_path / "in.csv"
    pmc.adept_cycle(2.0, samples=101).to_csv(csv)
    return csv


def _csv_report(csv: Path):
    return pmc.run(pmc.Scenario.from_dict({"trajectory": {"kind": "csv", "path": str(csv)}, "dynamics": {"frequency_limit": False}}))


def test_write_mcap_refuses_an_input_however_spelled(csv_scenario, tmp_path, monkeypatch):
    report = _csv_report(csv_scenario)
    before = csv_scenario.read_bytes()
    (tmp_path / "D").mkdir()
    os.symlink(csv_scenario, tmp_path / "link.mcap")
    monkeypatch.chdir(tmp_path)
    for spelling in (csv_scenario, tmp_path / "D" / ".." / "in.csv", Path("in.csv"), Path("D/../in.csv"), tmp_path / "link.mcap"):
        with pytest.raises(pmc.FileAccessError, match="refused as an output: is the input file"):
            report.write_mcap(spelling)
    assert csv_scenario.read_bytes() == before
    report.write_mcap(tmp_path / "D" / "ok.mcap")
    assert (tmp_path / "D" / "ok.mcap").stat().st_size > 0


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_write_mcap_refuses_a_fifo_a_device_and_a_directory(report, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for target, what in ((fifo, "FIFO"), (Path("/dev/null"), "device node"), (tmp_path, "directory")):
        if not target.exists():
            continue
        with pytest.raises(pmc.FileAccessError, match=f"refused as an output: is .*{what}"):
            report.write_mcap(target)
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_cli_refuses_outputs_over_inputs_and_each_other(run_pmc, tmp_path):
    scenario = tmp_path / "s.toml"
    text = '[trajectory]\nkind = "adept"\nfrequency = 1.0\nsamples = 101\n[dynamics]\nfrequency_limit = false\n'
    scenario.write_text(text)
    # --trace naming the scenario file, spelled with `..`.
    (tmp_path / "D").mkdir()
    p = run_pmc("run", str(scenario), "--trace", str(tmp_path / "D" / ".." / "s.toml"))
    assert p.returncode != 0 and "input file" in p.stderr, p.stderr
    assert scenario.read_text() == text
    # The trace and the summary JSON at one path, relative against absolute.
    scenario.write_text(text + '[output]\ndir = "out"\nsummary_json = "x.mcap"\n')
    p = run_pmc("run", str(scenario), "--trace", str(tmp_path / "out" / "x.mcap"), cwd=tmp_path)
    assert p.returncode != 0 and "same file as the output" in p.stderr, p.stderr
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "fifo")
        p = run_pmc("run", str(scenario), "--trace", str(tmp_path / "fifo"))
        assert p.returncode != 0 and "FIFO" in p.stderr, p.stderr
        assert stat.S_ISFIFO((tmp_path / "fifo").stat().st_mode)
    if Path("/dev/null").exists():
        p = run_pmc("schedule", "--frequency", "1", "--samples", "101", "--trace", "/dev/null")
        assert p.returncode != 0 and "device node" in p.stderr, p.stderr


def test_cli_schedule_refuses_a_setting_the_method_does_not_use(run_pmc):
    p = run_pmc("schedule", "--frequency", "1", "--method", "auto", "--torque-rate-limit", "20", "--no-trace")
    assert p.returncode != 0
    assert "torque_rate_limit" in p.stderr and "method smooth" in p.stderr, p.stderr


# ---------------------------------------------------------------- Ctrl-C: outcome, latency printed


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_ctrl_c_stops_smooth(robot, sigint_after):
    cycle = pmc.adept_cycle(1.0, samples=1001)
    sent = sigint_after(1.0)
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        # 20,000 knots without the warm-up: about 6 s if not interrupted (the SIGINT comes at 1 s).
        robot.schedule(cycle, method="smooth", knots=20000, warm_start=False)
    latency = time.monotonic() - sent.sent_at
    print(f"\nsmooth: stopped {latency * 1000:.0f} ms after SIGINT ({time.monotonic() - t0:.2f} s in all)")
    # The flag is cleared: the next call runs.
    assert robot.schedule(pmc.adept_cycle(1.0, samples=101), method="none", sample_rate=500.0) is not None


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_ctrl_c_during_write_mcap_leaves_no_file_or_a_whole_one(tmp_path, sigint_after):
    scenario = pmc.Scenario.from_dict(
        {
            "trajectory": {"kind": "adept", "frequency": 0.5, "samples": 2001},
            "dynamics": {"frequency_limit": False},
            "controller": {"kind": "pid", "sample_rate": 10000.0},
            "simulation": {"cycles": 4},
            "output": {"full_rate": True},
        }
    )
    report = pmc.run(scenario)
    path = tmp_path / "big.mcap"
    t0 = time.monotonic()
    report.write_mcap(path)
    whole = time.monotonic() - t0
    size = path.stat().st_size
    path.unlink()
    for delay in (0.05, whole / 2, whole * 0.95):
        sent = sigint_after(delay)
        interrupted, late = False, False
        try:
            try:
                report.write_mcap(path)
            except KeyboardInterrupt:
                interrupted = True
                latency = time.monotonic() - sent.sent_at
        except KeyboardInterrupt:
            # Between the call's return and the assignment: the call had completed.
            late = True
        # One SIGINT per round: once it raised, none is to come; otherwise wait for it here, so
        # that a SIGINT landing after the call returned (the caller's Ctrl-C, not the call's)
        # cannot stop the test session.
        if not (interrupted or late):
            late = sent.absorb()
        if interrupted:
            # No file, or (the SIGINT raised as the call returned) the whole file; never a part.
            if path.exists():
                assert path.stat().st_size == size
                path.unlink()
                outcome = "raised as the call returned; the file is whole"
            else:
                outcome = "no file"
            assert list(tmp_path.iterdir()) == []
            print(f"\nwrite_mcap ({whole:.2f} s, {size / 1e6:.0f} MB): SIGINT at {delay:.2f} s, stopped {latency * 1000:.0f} ms later, {outcome}")
        else:
            # Completed (the SIGINT came after the last check): the file is whole.
            where = "after the call returned" if late else "during the call (dropped: the write was done)"
            print(f"\nwrite_mcap ({whole:.2f} s): SIGINT at {delay:.2f} s came too late, {where}; the file is whole")
            assert path.stat().st_size == size
            path.unlink()


def test_no_panic_exception_reaches_python():
    """The last resort: a panic becomes pmc.InternalError (a PmcError, hence an Exception), by
    the one wrapper around every function and method of the extension."""
    assert issubclass(pmc.InternalError, pmc.PmcError) and issubclass(pmc.InternalError, Exception)
    # Every method of the extension's classes is wrapped (a Python function, not a builtin).
    assert type(pmc.Robot.__dict__["schedule"]).__name__ == "function"
    assert type(pmc.Schedule.__dict__["_from_state"]) is staticmethod
    # A PanicException as pyo3 raises it: a BaseException of module pyo3_runtime.
    PanicException = type("PanicException", (BaseException,), {"__module__": "pyo3_runtime"})

    def panics():
        raise PanicException("index out of bounds: the len is 3 but the index is 7")

    from pmc import _guard

    guarded = _guard._guarded(panics, pmc._pmc._internal_error_from_panic)
    with pytest.raises(pmc.InternalError, match=r"index out of bounds.*report"):
        guarded()
    # Other exceptions pass through unchanged.
    with pytest.raises(KeyboardInterrupt):
        _guard._guarded(lambda: (_ for _ in ()).throw(KeyboardInterrupt()), pmc._pmc._internal_error_from_panic)()


def test_a_motionless_cycle_says_there_is_nothing_to_cut(robot, pmc_json, tmp_path):
    csv = tmp_path / "still.csv"
    csv.write_text("t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,0.3,0.3,-0.42,0\n1,0.3,0.3,-0.42,0\n")
    s = robot.schedule(pmc.CartesianTrajectory.from_csv(csv), method="auto", sample_rate=1000.0)
    assert s.peak_acceleration_reduction is None
    assert s.peak_acceleration_reduction_note.startswith("nothing to cut")
    assert s.peak_torque_reduction is not None and s.peak_torque_reduction_note is None
    summary = pmc_json("schedule", "--trajectory", csv, "--method", "auto")["schedule"]
    assert summary["peak_acceleration_reduction"] is None
    assert summary["peak_acceleration_reduction_note"] == s.peak_acceleration_reduction_note
    assert "peak_torque_reduction_note" not in summary
    # A moving cycle has cuts and no notes.
    moving = robot.schedule(pmc.adept_cycle(1.0, samples=201), method="auto", sample_rate=1000.0)
    assert moving.peak_acceleration_reduction is not None and moving.peak_acceleration_reduction_note is None
