"""Hostile inputs: what could panic (``PanicException``, which ``except Exception`` does not
catch) or abort the interpreter on an allocation of gigabytes raises a ``pmc.PmcError``
subclass whose message names the argument or key.

Every case runs in the test process itself: an abort would take the test run down with it.
"""

from __future__ import annotations

import numpy as np
import pytest

import pmc


def raises(cls, *needles):
    """``pytest.raises(cls)``, then each needle must be in the message."""

    class Check:
        def __enter__(self):
            self.ctx = pytest.raises(cls)
            self.info = self.ctx.__enter__()
            return self.info

        def __exit__(self, *exc):
            out = self.ctx.__exit__(*exc)
            message = str(self.info.value)
            for n in needles:
                assert n in message, f"{n!r} not in {message!r}"
            assert isinstance(self.info.value, pmc.PmcError)
            return out

    return Check()


@pytest.fixture(scope="module")
def cycle():
    return pmc.adept_cycle(1.0, samples=101)


# --- Would-be panics: extreme time-scaling regions, the normalisation, huge samples ---------


@pytest.mark.parametrize("periodic", [True, False])
def test_extreme_regions_are_refused_by_name(periodic):
    with raises(pmc.InvalidSettingError, "A = ", "1e6"):
        pmc.TimeScaling(1.0, [(0.5, 1e300, 0.1)], periodic=periodic)
    with raises(pmc.InvalidSettingError, "B = ", "cycle times"):
        pmc.TimeScaling(1.0, [(0.5, 0.5, 1e300)], periodic=periodic)
    with raises(pmc.InvalidSettingError, "regions"):
        pmc.TimeScaling(1.0, [(0.5, 0.1, 0.1)] * 101, periodic=periodic)


def test_a_vanishing_region_is_refused_by_name(cycle):
    """A region narrower than 1e-9 cycle times, whose rates A/B and A/B^2 would overflow, is
    refused by name; the narrowest allowed retimes with finite rates."""
    for width in (1e-200, 5e-324):
        with raises(pmc.InvalidSettingError, "at least 1e-9"):
            pmc.TimeScaling(1.0, [(0.5, 0.5, width)])
    out = pmc.TimeScaling(1.0, [(0.5, 0.5, 1e-9)]).retime(cycle)
    assert np.all(np.isfinite(out.xdd))


@pytest.mark.parametrize(
    "settings, needle",
    [
        ({"table1": [[0.5, 1e300, 0.1]]}, "table1"),
        ({"table1": [[0.5, 0.5, -0.1]]}, "table1"),
        ({"table1": [[1.5, 0.5, 0.1]]}, "table1"),
        ({"table1": [[0.5, 0.5, 1e-200]]}, "table1"),
    ],
)
def test_table1_overrides(robot, cycle, settings, needle):
    if needle is None:
        s = robot.schedule(cycle, method="table1", sample_rate=500.0, **settings)
        assert np.all(np.isfinite(s.torque_after))
        return
    with raises(pmc.InvalidSettingError, needle):
        robot.schedule(cycle, method="table1", sample_rate=500.0, **settings)


@pytest.mark.parametrize("key, value", [("auto_width", 1e300), ("auto_width", 0.0), ("auto_gain", 1e300), ("max_iterations", 10**12)])
def test_auto_rule_out_of_range(robot, cycle, key, value):
    with raises(pmc.InvalidSettingError, key):
        robot.schedule(cycle, method="auto", **{key: value})


def test_tiny_auto_width_does_not_panic(robot, cycle):
    try:
        s = robot.schedule(cycle, method="auto", auto_width=1e-200, sample_rate=500.0)
    except pmc.PmcError:
        return
    assert np.all(np.isfinite(s.torque_after))


@pytest.mark.parametrize("p, f, key", [(1e-200, 1e-200, "p * f"), (1e-300, 1.0, "p * f"), (1e200, 1e200, "p * f")])
def test_normalisation_out_of_floating_point_range(p, f, key):
    with raises(pmc.InvalidSettingError, key, "floating-point range"):
        pmc.j_p(p, f)


def test_j_v_out_of_range():
    with raises(pmc.InvalidSettingError, "p", "floating-point range"):
        pmc.j_v(1e-300)


# --- Would-be aborts: samples, sample rates, simulation sizes ------------------------------


@pytest.mark.parametrize("samples", [100_000_000, 10**12, 2**62])
def test_adept_cycle_samples_beyond_the_limit(samples):
    with raises(pmc.InvalidSettingError, f"samples = {samples}"):
        pmc.adept_cycle(1.0, samples=samples)


@pytest.mark.parametrize("call", ["frequency_limit", "max_frequency"])
def test_search_samples_beyond_the_limit(robot, call):
    with raises(pmc.InvalidSettingError, "samples = 1000000000"):
        getattr(robot, call)(samples=1_000_000_000)


@pytest.mark.parametrize("rate", [1e9, 1e300])
def test_schedule_sample_rate_beyond_the_limit(robot, cycle, rate):
    with raises(pmc.InvalidSettingError, "sample rate", "10000000"):
        robot.schedule(cycle, method="none", sample_rate=rate)


def test_resample_beyond_the_limit(robot, cycle):
    s = robot.schedule(cycle, method="none", sample_rate=200.0)
    with raises(pmc.InvalidSettingError, "sample rate"):
        s.resample(1e9)


@pytest.mark.parametrize(
    "settings, needles",
    [
        ({"sample_rate": 1e9, "record": False}, ("controller.sample_rate", "control periods")),
        ({"cycles": 10**9, "record": False}, ("simulation.cycles", "control periods")),
        ({"sample_rate": 1e9}, ("control periods", "record=False")),
    ],
)
def test_simulation_size_beyond_the_limit(robot, cycle, settings, needles):
    with raises(pmc.InvalidSettingError, *needles):
        robot.simulate(cycle, controller="lqr", **settings)


def test_controller_settings_unused_by_the_kind_are_checked(robot, cycle):
    """With given poles, the observer's max_fraction was unused and not checked; the PID's
    settings were not checked for an LQR run (both now are, as in a scenario)."""
    with raises(pmc.InvalidSettingError, "observer.max_fraction"):
        robot.simulate(cycle, controller="lqr", observer={"poles": [-100.0, -120.0], "max_fraction": 0.9})
    with raises(pmc.InvalidSettingError, "pid.output_limit"):
        robot.simulate(cycle, controller="lqr", pid={"output_limit": -1.0})


def test_sweep_size_and_empty(robot):
    with raises(pmc.InvalidSettingError, "controller.sample_rate"):
        robot.sweep([1.0], sample_rate=1e9)
    with raises(pmc.InvalidSettingError, "frequency 1e-6: must be in [0.001, 1000] Hz"):
        robot.sweep([1e-6])
    with raises(pmc.InvalidSettingError, "simulation.cycles"):
        robot.sweep([0.001], cycles=10**6)
    with raises(pmc.InvalidSettingError, "frequencies"):
        robot.sweep([])


# --- Scenarios ------------------------------------------------------------------------------

ADEPT = '[trajectory]\nkind = "adept"\nfrequency = 1.0\n'


@pytest.mark.parametrize(
    "extra, needle",
    [
        ("samples = 1000000000\n", "trajectory.samples = 1000000000"),
        ("samples = 18446744073709551615\n", "samples"),
        ('[controller]\nkind = "lqr"\nsample_rate = 1e9\n', "controller.sample_rate"),
        ('[controller]\nkind = "lqr"\n[simulation]\ncycles = 1000000000\n', "simulation.cycles"),
        ('[controller]\nkind = "lqr"\n[controller.observer]\npoles = [-100.0, -120.0]\nmax_fraction = nan\n', "observer.max_fraction"),
        ('[schedule]\nmethod = "table1"\ntable1 = [[nan, 0.5, 0.15]]\n', "table1"),
        ('[schedule]\nauto_width = 1e300\n', "auto_width"),
        ('[schedule]\nsample_rate = 1e9\n', None),
        ('[sweep]\nfrequencies = [1e-6]\n', "frequency 1e-6: must be in [0.001, 1000] Hz"),
        # A frequency or search bound out of physical range is named, not met later as an
        # MCAP log-time overflow or a non-finite acceleration.
        ('[dynamics]\nf_max = 1e300\n', "dynamics.f_max = 1e300: must be in [0.001, 1000] Hz"),
        ('[dynamics]\nf_max = 0.0\n', "dynamics.f_max = 0: must be in"),
        # A start beyond the divergence threshold is named, not reported as diverged at t = 0.
        ('[controller]\nkind = "lqr"\n[simulation]\ninitial_error = [1e300, 0, 0, 0]\n', "simulation.initial_error = 1e300 must be smaller in magnitude"),
        ('[controller]\nkind = "lqr"\n[simulation]\ninitial_error = [0, 0, 0, -0.6]\n', "simulation.initial_error = -0.6 must be smaller in magnitude than simulation.max_tracking_error"),
    ],
)
def test_scenario_sizes_and_values(extra, needle):
    """Each bad size or value is refused when the scenario is read, naming its key."""
    text = ADEPT + extra
    if needle is None:
        # Valid as a setting (a positive rate); refused by the run before it resamples.
        with raises(pmc.InvalidSettingError, "schedule.sample_rate", "at most 2000000"):
            pmc.run(pmc.Scenario.from_toml_str(text))
        return
    with raises(pmc.InvalidSettingError, needle):
        pmc.Scenario.from_toml_str(text)


# --- Dynamics and kinematics whose results overflow -----------------------------------------


def test_dynamics_overflow_is_an_error(robot):
    psi = robot.inverse_kinematics([0.3, 0.3, -0.42, 0.0])
    with raises(pmc.InvalidSettingError, "overflow"):
        robot.inverse_dynamics(psi, [1e200] * 4, [0.0] * 4)
    with raises(pmc.InvalidSettingError, "overflow"):
        robot.forward_dynamics(psi, [0.0] * 4, [1e308, -1e308, 1e308, -1e308])


def test_rates_that_overflow_are_an_error(robot):
    x = np.array([[0.3, 0.3, -0.42, 0.0], [0.31, 0.3, -0.42, 0.0]])
    traj = pmc.CartesianTrajectory([0.0, 1.0], x, np.full((2, 4), 1e300), np.full((2, 4), 1e300))
    with raises(pmc.PmcError, "not finite"):
        robot.joint_trajectory(traj)


# --- Files ----------------------------------------------------------------------------------


def test_oversized_csv_is_refused_before_reading(tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "wb") as f:
        f.truncate((4 << 30) + 1)  # sparse: nothing is written
    with raises(pmc.PmcError, "huge.csv", "more than the limit"):
        pmc.CartesianTrajectory.from_csv(path)


def test_no_panic_exception_escapes(robot, cycle):
    """A sample of the above, each of which must raise a PmcError (an Exception), never a
    PanicException (a BaseException)."""
    calls = [
        lambda: pmc.TimeScaling(1.0, [(0.5, 1e300, 0.1)]),
        lambda: pmc.j_p(1e-200, 1e-200),
        lambda: pmc.adept_cycle(1.0, samples=10**12),
        lambda: robot.schedule(cycle, method="table1", table1=[[0.5, 1e300, 0.1]]),
    ]
    for call in calls:
        try:
            call()
        except Exception as e:  # noqa: BLE001 - the point: it is an Exception
            assert isinstance(e, pmc.PmcError), repr(e)
        else:
            pytest.fail("no error")


# --- Integer arguments out of range ---------------------------------------


@pytest.mark.parametrize("value", [-1, -3, 2**70, -(2**70), 10**50])
@pytest.mark.parametrize(
    "name, call",
    [
        ("samples", lambda r, v: pmc.adept_cycle(1.0, samples=v)),
        ("samples", lambda r, v: r.frequency_limit(samples=v)),
        ("samples", lambda r, v: r.max_frequency(samples=v)),
        ("samples", lambda r, v: r.sweep([1.0], samples=v)),
        ("cycles", lambda r, v: r.sweep([1.0], cycles=v)),
        ("drive", lambda r, v: r.drive_model(v)),
        ("knots", lambda r, v: r.smooth_problem(pmc.adept_cycle(1.0, samples=51), knots=v)),
        ("collocation", lambda r, v: r.smooth_problem(pmc.adept_cycle(1.0, samples=51), collocation=v)),
        ("peak", lambda r, v: pmc.peak_width_at([0.0, 1.0, 0.0], v, 0.5)),
    ],
)
def test_integer_arguments_out_of_range_name_the_argument(robot, name, call, value):
    """Not pyo3's bare OverflowError: an InvalidSettingError (a ValueError) naming the argument
    and the value (a huge one by its digits)."""
    shown = str(value) if len(str(value)) <= 40 else "an integer of"
    with raises(pmc.InvalidSettingError, f"{name} = {shown}"):
        call(robot, value)


def test_integer_arguments_accept_numpy_integers_and_refuse_floats(robot):
    assert len(pmc.adept_cycle(1.0, samples=np.int64(11))) == 11
    with pytest.raises(TypeError, match="samples"):
        pmc.adept_cycle(1.0, samples=11.0)


# --- lqr / care weights, observer poles ---------------------------------


A2 = [[0.0, 1.0], [0.0, 0.0]]
B2 = [[0.0], [1.0]]


@pytest.mark.parametrize("fn", [pmc.lqr, pmc.care])
@pytest.mark.parametrize(
    "Q, R, N, needle",
    [
        ([[1.0, 0.0], [0.0, -1.0]], [[1.0]], None, "Q must be symmetric positive semi-definite"),
        ([[-1.0, 0.0], [0.0, -1.0]], [[1.0]], None, "Q must be symmetric positive semi-definite"),
        ([[1.0, 0.5], [0.0, 1.0]], [[1.0]], None, "Q must be symmetric positive semi-definite"),
        (np.eye(2), [[1.0]], [[2.0], [0.0]], "Q - N R^-1 N' must be symmetric positive semi-definite"),
        (np.eye(2), [[-1.0]], None, "R must be symmetric positive definite"),
        (np.eye(2), [[0.0]], None, "R must be symmetric positive definite"),
    ],
)
def test_lqr_weights_are_checked_before_the_solve(fn, Q, R, N, needle):
    with raises(pmc.InvalidSettingError, needle) as info:
        fn(A2, B2, Q, R, N)
    assert "detectable" not in str(info.value)


def test_observer_poles_beyond_the_sample_rate_are_refused_by_key(robot, cycle):
    with raises(pmc.InvalidSettingError, "controller.observer.poles[0]", "sample rate"):
        robot.simulate(cycle, controller="lqr", cycles=1, observer={"poles": [-1e12, -1e12]})
    with raises(pmc.InvalidSettingError, "observer.poles[1]"):
        robot.simulate(cycle, controller="lqr", cycles=1, sample_rate=1000.0, observer={"poles": [-100.0, -5000.0]})
    with raises(pmc.InvalidSettingError, "simulation.encoder_counts"):
        robot.simulate(cycle, controller="lqr", cycles=1, encoder_counts=0)
    scenario = ADEPT + '[controller]\nkind = "lqr"\n[controller.observer]\npoles = [-1e12, -1e12]\n'
    with raises(pmc.InvalidSettingError, "controller.observer.poles[0]"):
        pmc.Scenario.from_toml_str(scenario)


@pytest.mark.parametrize("frequency", [1e-300, 1e-4, 2e3, 1e300])
def test_cycle_frequency_out_of_range_is_named(robot, frequency):
    """A cycle time beyond 1000 s or below 1 ms is refused by the cycle, the scenario and the
    frequency searches alike (not a cycle time of 1e300 s for 1e-300 Hz, nor a non-finite
    acceleration for f_max = 1e300)."""
    with raises(pmc.InvalidSettingError, "frequency", "must be in [0.001, 1000] Hz"):
        pmc.adept_cycle(frequency, samples=11)
    with raises(pmc.InvalidSettingError, "trajectory.frequency", "must be in [0.001, 1000] Hz"):
        pmc.Scenario.from_toml_str(f'[trajectory]\nkind = "adept"\nfrequency = {frequency!r}\n')
    with raises(pmc.InvalidSettingError, "f_max", "must be in [0.001, 1000] Hz"):
        robot.frequency_limit(samples=101, f_max=frequency)
