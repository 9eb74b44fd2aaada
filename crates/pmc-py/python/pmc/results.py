"""Result types of ``pmc``'s Python API: frozen dataclasses with attributes named as the CLI's
JSON keys (units in the names where they have one: ``max_torque_nm``, ``t_s``), each with
``to_dict()`` (plain data, equal to the CLI's JSON object) and ``from_dict()``.

The compiled extension builds every one of them from the Rust result's serde serialisation, so
the fields and their numbers are those of the library, to the last bit. They pickle and
deep-copy as any dataclass does (``multiprocessing``, joblib and Dask can ship them), and compare
by value. ``result["key"]`` still works, as an alias of ``result.key``, for code written against
the dicts these types replace.

Units: SI and radians; torques in N m, speeds in rad/s, accelerations in rad/s^2, times in s.
Per-motor lists are in the order ``1L, 1R, 2L, 2R`` (motor indices 0-3).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from collections.abc import Iterator
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Result",
    "Violation",
    "MotorRatings",
    "MotorCheck",
    "FrequencyLimit",
    "Effort",
    "CriticalPoint",
    "RateBound",
    "TrackingError",
    "SimulationSummary",
    "SweepPoint",
    "DriveModel",
    "TorqueParts",
]

_R = TypeVar("_R", bound="Result")


def _plain(value: Any) -> Any:
    """A field's value as plain data: nested results as dicts, arrays as nested lists."""
    if isinstance(value, Result):
        return value.to_dict()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    return value


@dataclass(frozen=True)
class Result:
    """Base of the result types: ``to_dict``, ``from_dict`` and read-only mapping access."""

    #: Fields holding a nested result (``name: type``) or a list of them (``name: [type]``).
    _nested: ClassVar[dict[str, Any]] = {}

    @classmethod
    def from_dict(cls: type[_R], data: dict[str, Any]) -> _R:
        """The result from its plain-data form (as ``to_dict`` gives it, or the CLI's JSON).

        Raises
        ------
        ValueError
            A key missing or unknown.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        missing = sorted(names - data.keys())
        unknown = sorted(data.keys() - names)
        if missing or unknown:
            raise ValueError(f"{cls.__name__}.from_dict: missing keys {missing}, unknown keys {unknown}")
        values = dict(data)
        for name, kind in cls._nested.items():
            v = values[name]
            if isinstance(kind, list):
                values[name] = [kind[0].from_dict(x) if isinstance(x, dict) else x for x in v]
            elif isinstance(v, dict):
                values[name] = kind.from_dict(v)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (dicts, lists, floats, ints, strings, booleans, None), with the CLI's
        JSON keys; nested results become dicts."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def __getitem__(self, key: str) -> Any:
        """``result[key]``, an alias of ``result.key`` (for code written against dicts)."""
        if key not in {f.name for f in dataclasses.fields(self)}:
            raise KeyError(key)
        return getattr(self, key)

    def keys(self) -> list[str]:
        """The field names, in order (those of ``to_dict``)."""
        return [f.name for f in dataclasses.fields(self)]

    def __iter__(self) -> Iterator[str]:
        """The field names (so that ``dict(result)`` and ``for key in result`` work as on the
        dicts these types replace)."""
        return iter(self.keys())

    def __contains__(self, key: object) -> bool:
        return key in self.keys()


@dataclass(frozen=True)
class Violation(Result):
    """A motor over one of its limits.

    Attributes
    ----------
    limit : str
        ``"peak_torque"``, ``"speed"`` or ``"rms_torque"`` (rated, thermal).
    motor : str
        The motor, ``"psi_1L"``, ``"psi_1R"``, ``"psi_2L"`` or ``"psi_2R"``.
    t_s : float
        When the limit is worst exceeded (s); for the RMS torque, the motor's largest ``|tau|``
        within the window the RMS is taken over.
    value : float
        The motor's figure (N m or rad/s).
    rating : float
        The limit (N m or rad/s).
    ratio : float
        ``value / rating`` (above 1).
    """

    limit: str
    motor: str
    t_s: float
    value: float
    rating: float
    ratio: float


@dataclass(frozen=True)
class MotorRatings(Result):
    """The motors' data: ``peak_torque`` and ``rated_torque`` (RMS, thermal; N m), ``max_speed``
    (rad/s)."""

    peak_torque: float
    rated_torque: float
    max_speed: float


@dataclass(frozen=True)
class MotorCheck(Result):
    """A motor-space trajectory's torques and speeds against the motors' ratings
    (``Robot.motor_check``).

    Attributes
    ----------
    peak_torque, rms_torque : list of float
        Largest ``|tau|`` and RMS torque per motor (N m).
    peak_torque_time : list of float
        When each motor's peak torque occurs (s).
    peak_speed : list of float
        Largest ``|psi_dot|`` per motor (rad/s).
    peak_speed_time : list of float
        When it occurs (s).
    peak_torque_ratio, rms_torque_ratio, speed_ratio : list of float
        The figures over their ratings (-).
    hardest_motor : str
        The motor with the largest peak-torque ratio (``"psi_1L"`` .. ``"psi_2R"``).
    limits_ok : bool
        No motor over any limit, rated RMS torque included (``violations`` empty).
    ratings : MotorRatings
        The ratings compared with.
    violations : list of Violation
        Every motor over a limit, worst first.
    """

    _nested: ClassVar[dict[str, Any]] = {"ratings": MotorRatings, "violations": [Violation]}

    peak_torque: list[float]
    peak_torque_time: list[float]
    rms_torque: list[float]
    peak_speed: list[float]
    peak_speed_time: list[float]
    peak_torque_ratio: list[float]
    rms_torque_ratio: list[float]
    speed_ratio: list[float]
    hardest_motor: str
    limits_ok: bool
    ratings: MotorRatings
    violations: list[Violation]


@dataclass(frozen=True)
class FrequencyLimit(Result):
    """Adept-cycle frequencies (Hz) at which the motors run out, per limit
    (``Robot.frequency_limit``): each is ``f_max`` if the limit is not reached up to it and
    None if it is exceeded even at ``f_max / 1024`` (at least 0.001 Hz).

    Attributes
    ----------
    peak_torque_frequency, speed_frequency, rms_torque_frequency : float or None
        Highest frequency within peak torque, maximum speed, rated RMS torque (Hz).
    frequency : float or None
        The lowest of the three: within every limit (Hz).
    binding : str or None
        The limit that binds there (``"peak_torque"``, ``"speed"``, ``"rms_torque"``); None if
        none is reached up to ``f_max``.
    binding_motor : str or None
        The motor that reaches it first (``"psi_1L"`` .. ``"psi_2R"``).
    first_motor : str or None
        The motor that reaches its peak torque first.
    """

    peak_torque_frequency: float | None
    speed_frequency: float | None
    rms_torque_frequency: float | None
    frequency: float | None
    binding: str | None
    binding_motor: str | None
    first_motor: str | None


@dataclass(frozen=True)
class Effort(Result):
    """A motion's effort as run (``Schedule.effort_before``, ``Schedule.effort_after``), per motor.

    Attributes
    ----------
    peak_torque, rms_torque : list of float
        N m.
    peak_acceleration, rms_acceleration : list of float
        rad/s^2.
    peak_speed : list of float
        rad/s.
    peak_jerk : list of float
        rad/s^3, per sample period.
    peak_torque_rate : list of float
        N m/s, per sample period.
    peak_torque_ratio : float
        The worst motor's peak torque over its peak rating (-).
    speed_ratio : float
        The worst motor's speed over the maximum speed (-).
    """

    peak_torque: list[float]
    rms_torque: list[float]
    peak_acceleration: list[float]
    rms_acceleration: list[float]
    peak_speed: list[float]
    peak_jerk: list[float]
    peak_torque_rate: list[float]
    peak_torque_ratio: float
    speed_ratio: float


@dataclass(frozen=True)
class CriticalPoint(Result):
    """A peak of a motor's torque curve that ``auto`` scheduling flattens
    (``pmc.critical_points``, ``Schedule.critical_points``).

    Attributes
    ----------
    t : float
        Time of the peak (s).
    motor : str
        The motor, ``"psi_1L"`` .. ``"psi_2R"``.
    height : float
        The curve's value there.
    rms : float
        The curve's RMS.
    prominence : float
        The peak's prominence (as scipy's ``peak_prominences``).
    span : tuple of float
        ``(left, right)`` (s) where the curve crosses ``fraction`` of the peak's height.
    """

    t: float
    motor: str
    height: float
    rms: float
    prominence: float
    span: tuple[float, float]

    def __post_init__(self) -> None:
        # A pair, also when read back from JSON (which has lists only).
        object.__setattr__(self, "span", tuple(self.span))


@dataclass(frozen=True)
class RateBound(Result):
    """A rate bound of ``smooth`` against the scheduled motion's peak rate as run (worst motor,
    per sample period at the sample rate), ``Schedule.rate_bounds``.

    Attributes
    ----------
    bound : str
        ``"torque_rate"`` (N m/s) or ``"jerk"`` (rad/s^3).
    limit : float
        The bound: the one set, or the default relative one in N m/s.
    as_run : float
        The peak rate as run.
    ratio : float
        ``as_run / limit`` (-).
    met : bool
        ``ratio <= 1 + rate_tolerance``; False where the re-timing could not keep the bound
        (e.g. on a coarse path).
    """

    bound: str
    limit: float
    as_run: float
    ratio: float
    met: bool


@dataclass(frozen=True)
class TrackingError(Result):
    """Tracking error at the gripper over the steady-state (last) cycle: ``position_max_mm``,
    ``position_rms_mm`` (mm), ``orientation_max_deg``, ``orientation_rms_deg`` (deg),
    ``joint_max_rad`` (largest motor-angle error per motor, rad)."""

    position_max_mm: float
    position_rms_mm: float
    orientation_max_deg: float
    orientation_rms_deg: float
    joint_max_rad: list[float]


@dataclass(frozen=True)
class SimulationSummary(Result):
    """Summary of a closed-loop run (``SimulationResult.summary``), the ``simulation`` object of
    ``pmc simulate --json``.

    Attributes
    ----------
    controller : str
        ``"lqr"``, ``"pid"`` or ``"feedforward"``.
    sample_rate_hz : float
        The controller's rate (Hz).
    cycle_time_s : float
        The reference's cycle time (s).
    cycles : int
        Cycles run; the figures are of the last.
    max_torque_nm, rms_torque_nm : list of float
        Applied torque per motor (N m).
    max_speed_rad_s : list of float
        Largest ``|psi_dot|`` per motor (rad/s).
    tracking_error : TrackingError
        At the gripper.
    torque_limit_fraction : float
        Fraction of control periods with a motor commanded beyond its peak torque (-).
    speed_limit_fraction : float
        Fraction of control periods with a motor beyond its maximum speed (-).
    saturate : bool
        Whether the applied torque was clipped at the motors' peak torque.
    limits_ok : bool
        No motor over any limit.
    violations : list of Violation
        Every motor over a limit, worst first.
    observer_error_max_m_s : float or None
        Largest observer error ``|sigma_v_hat - sigma_v|`` (m/s; LQR only).
    closed_loop_poles_per_s : list of list of float
        Closed-loop poles ``[re, im]`` (1/s).
    """

    _nested: ClassVar[dict[str, Any]] = {"tracking_error": TrackingError, "violations": [Violation]}

    controller: str
    sample_rate_hz: float
    cycle_time_s: float
    cycles: int
    max_torque_nm: list[float]
    rms_torque_nm: list[float]
    max_speed_rad_s: list[float]
    tracking_error: TrackingError
    torque_limit_fraction: float
    speed_limit_fraction: float
    saturate: bool
    limits_ok: bool
    violations: list[Violation]
    observer_error_max_m_s: float | None
    closed_loop_poles_per_s: list[list[float]]


@dataclass(frozen=True)
class SweepPoint(Result):
    """One run of ``Robot.sweep``: a configuration of Fig. 8/9 at one frequency.

    Attributes
    ----------
    frequency_hz : float
        Cycle frequency (Hz).
    config : str
        ``"PID"``, ``"PID + VS"``, ``"LQR"`` or ``"LQR + VS"``.
    summary : SimulationSummary or None
        The run's summary; None if it failed.
    error : str or None
        Why it failed (for example a diverged simulation); None if it ran.
    """

    _nested: ClassVar[dict[str, Any]] = {"summary": SimulationSummary}

    frequency_hz: float
    config: str
    summary: SimulationSummary | None
    error: str | None


@dataclass(frozen=True, eq=False)
class _ArrayResult(Result):
    """A result of numpy arrays: equal when every array is; ``to_dict`` gives nested lists."""

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self)
        )

    def to_dict(self) -> dict[str, Any]:
        """The arrays as nested lists."""
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls: type[_R], data: dict[str, Any]) -> _R:
        """From ``to_dict``'s nested lists (or arrays)."""
        return cls(**{k: np.asarray(v, dtype=np.float64) for k, v in data.items()})


@dataclass(frozen=True, eq=False)
class DriveModel(_ArrayResult):
    """The C-drive model of eq. (10) (``Robot.drive_model``): ``M`` (2, 2) the drive's mass
    matrix (kg m^2) with ``M = M_own + M_limb`` (its own parts and the limb's reflected inertia),
    ``D`` (2, 2) its viscous damping (N m s/rad)."""

    M: NDArray[np.float64]
    D: NDArray[np.float64]
    M_own: NDArray[np.float64]
    M_limb: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TorqueParts(_ArrayResult):
    """Inverse dynamics split into its terms (``Robot.inverse_dynamics(..., parts=True)``), each
    (4,) or (N, 4) in N m: ``total = inertial + velocity_product + gravity + friction +
    external``."""

    total: NDArray[np.float64]
    inertial: NDArray[np.float64]
    velocity_product: NDArray[np.float64]
    gravity: NDArray[np.float64]
    friction: NDArray[np.float64]
    external: NDArray[np.float64]
