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


def _refuse(where: str, message: str) -> Exception:
    """The error of a malformed result: ``pmc.InvalidSettingError`` naming the field."""
    from ._pmc import InvalidSettingError

    return InvalidSettingError(f"{where}: {message}")


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# Per-motor lists have one entry per motor; a motor is named as in every output.
_MOTORS = 4
_MOTOR_FIELDS = {"motor", "hardest_motor", "binding_motor", "first_motor"}
_MOTOR_NAMES = ("psi_1L", "psi_1R", "psi_2L", "psi_2R")


def _number(where: str, value: Any, integer: bool) -> Any:
    """A finite float, or an int (bools refused), numpy scalars and 0-d arrays accepted."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, np.generic) and not isinstance(value, (np.bool_, np.str_, np.bytes_)):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if integer else "a number"
        return _fail(where, f"= {_shown(value)}: expected {kind}, got {type(value).__name__}")
    if integer:
        if isinstance(value, float):
            if not value.is_integer():
                return _fail(where, f"= {_shown(value)}: expected an integer")
            value = int(value)
        return value
    value = float(value)
    if not np.isfinite(value):
        return _fail(where, f"= {value}: must be finite")
    return value


def _fail(where: str, message: str) -> Any:
    """Raise ``pmc.InvalidSettingError`` "``where`` = value: reason" (or "``where``: reason")."""
    from ._pmc import InvalidSettingError

    raise InvalidSettingError(where + (" " if message.startswith("=") else "") + message)


def _check(where: str, kind: Any, value: Any) -> Any:
    """``value`` checked against a field's annotation (``float``, ``int | None``,
    ``list[float]``, ``tuple[float, float]``, ``list[list[float]]``, ``str``, ``bool``, a
    result class or a one-element list of one), converted to plain data; else the error names
    ``where``."""
    if isinstance(kind, list):
        if not isinstance(value, (list, tuple)):
            return _fail(where, f"= {_shown(value)}: expected a list, got {type(value).__name__}")
        return [_check(f"{where}[{i}]", kind[0], v) for i, v in enumerate(value)]
    if isinstance(kind, type) and issubclass(kind, Result):
        if isinstance(value, kind):
            return value
        if not isinstance(value, dict):
            return _fail(where, f"= {_shown(value)}: expected a {kind.__name__} or its dict, got {type(value).__name__}")
        return kind._from_dict_at(where, value)
    kind = str(kind).replace(" ", "")
    if kind.endswith("|None"):
        return None if value is None else _check(where, kind[: -len("|None")], value)
    if value is None:
        return _fail(where, f"= None: expected {kind}")
    if kind == "float":
        return _number(where, value, integer=False)
    if kind == "int":
        v = _number(where, value, integer=True)
        if v < 0:
            return _fail(where, f"= {v}: must be >= 0")
        return v
    if kind == "bool":
        if isinstance(value, np.bool_):
            value = bool(value)
        if not isinstance(value, bool):
            return _fail(where, f"= {_shown(value)}: expected a bool, got {type(value).__name__}")
        return value
    if kind == "str":
        if not isinstance(value, str):
            return _fail(where, f"= {_shown(value)}: expected a string, got {type(value).__name__}")
        if where.rsplit(".", 1)[-1] in _MOTOR_FIELDS and value not in _MOTOR_NAMES:
            return _fail(where, f"= {_shown(value)}: a motor is one of {', '.join(_MOTOR_NAMES)}")
        return value
    if kind in ("list[float]", "tuple[float,float]", "list[list[float]]"):
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            return _fail(where, f"= {_shown(value)}: expected a list, got {type(value).__name__}")
        if kind == "list[list[float]]":
            return [list(_check(f"{where}[{i}]", "tuple[float,float]", v)) for i, v in enumerate(value)]
        n = 2 if kind.startswith("tuple") else _MOTORS
        if len(value) != n:
            what = "a pair" if n == 2 else "one per motor (1L, 1R, 2L, 2R)"
            return _fail(where, f": {len(value)} entries, expected {n} ({what})")
        items = [_number(f"{where}[{i}]", v, integer=False) for i, v in enumerate(value)]
        return tuple(items) if n == 2 and kind.startswith("tuple") else items
    raise TypeError(f"pmc.results: no check for the annotation {kind!r} of {where}")  # a defect


@dataclass(frozen=True)
class Result:
    """Base of the result types: ``to_dict``, ``from_dict`` and read-only mapping access."""

    #: Fields holding a nested result (``name: type``) or a list of them (``name: [type]``).
    _nested: ClassVar[dict[str, Any]] = {}
    #: Fields whose string is one of a few values.
    _choices: ClassVar[dict[str, tuple[str | None, ...]]] = {}

    @classmethod
    def from_dict(cls: type[_R], data: dict[str, Any]) -> _R:
        """The result from its plain-data form (as ``to_dict`` gives it, or the CLI's JSON).

        Every field is checked: its type (numpy scalars count as numbers), finiteness, the
        length of per-motor lists, motor indices, nested results.

        Raises
        ------
        InvalidSettingError
            A key missing or unknown, or a value of the wrong type, length or range (the
            message names the field, e.g. ``MotorCheck.ratings.peak_torque``).
        """
        return cls._from_dict_at(cls.__name__, data)

    @classmethod
    def _from_dict_at(cls: type[_R], where: str, data: Any) -> _R:
        return cls(**cls._checked(where, data))

    @classmethod
    def _checked(cls, where: str, data: Any) -> dict[str, Any]:
        """The fields of ``data`` checked (see :meth:`from_dict`); ``where`` names it."""
        if not isinstance(data, dict):
            raise _refuse(where, f"expected a dict of the fields, got {type(data).__name__}")
        fields = dataclasses.fields(cls)
        names = {f.name for f in fields}
        keys = set(data.keys())
        missing = sorted(names - keys)
        unknown = sorted(str(k) for k in keys - names)
        if missing or unknown:
            at = f"{where}.from_dict" if where == cls.__name__ else where
            raise _refuse(at, f"missing keys {missing}, unknown keys {unknown}")
        values: dict[str, Any] = {}
        for f in fields:
            kind = cls._nested.get(f.name, f.type)
            optional = str(f.type).replace(" ", "").endswith("|None")
            v = None if optional and data[f.name] is None else _check(f"{where}.{f.name}", kind, data[f.name])
            choices = cls._choices.get(f.name)
            if choices is not None and v not in choices:
                raise _refuse(f"{where}.{f.name}", f"= {_shown(v)}: expected one of {[c for c in choices if c is not None]}")
            values[f.name] = v
        return values

    def __setstate__(self, state: Any) -> None:
        """Unpickling: the state checked as :meth:`from_dict` checks a dict."""
        for name, value in type(self)._checked(f"{type(self).__name__} (pickled state)", state).items():
            object.__setattr__(self, name, value)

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

    _choices: ClassVar[dict[str, tuple[str | None, ...]]] = {"limit": ("peak_torque", "speed", "rms_torque")}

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
    None if it is exceeded even at the lowest frequency searched, ``f_max / 1024`` (at least
    0.001 Hz).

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

    _choices: ClassVar[dict[str, tuple[str | None, ...]]] = {"binding": ("peak_torque", "speed", "rms_torque", None)}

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
    tolerance : float
        The relative tolerance within which the bound counts as met (-).
    met : bool
        ``ratio <= 1 + tolerance``; False where the re-timing could not keep the bound
        (e.g. on a coarse path).
    """

    _choices: ClassVar[dict[str, tuple[str | None, ...]]] = {"bound": ("torque_rate", "jerk")}

    bound: str
    limit: float
    as_run: float
    ratio: float
    tolerance: float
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
    _choices: ClassVar[dict[str, tuple[str | None, ...]]] = {"controller": ("lqr", "pid", "feedforward")}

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

    #: The shape of every array: fixed (``(2, 2)``), or ``None`` for ``(4,)`` or ``(N, 4)``, the
    #: same for all fields.
    _shape: ClassVar[tuple[int, ...] | None] = None

    @classmethod
    def from_dict(cls: type[_R], data: dict[str, Any]) -> _R:
        """From ``to_dict``'s nested lists (or arrays), each checked: a real number array of
        the class's shape, every value finite.

        Raises
        ------
        InvalidSettingError
            A key missing or unknown, or an array of the wrong type, shape or with a NaN (the
            message names the field).
        """
        return cls(**cls._checked(cls.__name__, data))

    @classmethod
    def _checked(cls, where: str, data: Any) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise _refuse(where, f"expected a dict of the arrays, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        missing = sorted(set(names) - data.keys())
        unknown = sorted(str(k) for k in data.keys() - set(names))
        if missing or unknown:
            at = f"{where}.from_dict" if where == cls.__name__ else where
            raise _refuse(at, f"missing keys {missing}, unknown keys {unknown}")
        values: dict[str, Any] = {}
        shape = cls._shape
        for name in names:
            v = data[name]
            at = f"{where}.{name}"
            try:
                a = np.asarray(v)
            except Exception as e:  # ragged lists and the like
                raise _refuse(at, f"not an array ({e})") from None
            if a.dtype.kind not in "fiu":
                raise _refuse(at, f"expected real numbers, got dtype {a.dtype} ({_shown(v)})")
            a = a.astype(np.float64)
            if shape is None:
                if not (a.ndim in (1, 2) and a.shape[-1] == _MOTORS):
                    raise _refuse(at, f"expected shape (4,) or (N, 4), got {a.shape}")
                if values and a.shape != next(iter(values.values())).shape:
                    raise _refuse(at, f"shape {a.shape} differs from {names[0]}'s {next(iter(values.values())).shape}")
            elif a.shape != shape:
                raise _refuse(at, f"expected shape {shape}, got {a.shape}")
            if not np.isfinite(a).all():
                raise _refuse(at, "must be finite (has NaN or infinity)")
            values[name] = a
        return values


@dataclass(frozen=True, eq=False)
class DriveModel(_ArrayResult):
    """The C-drive model of eq. (10) (``Robot.drive_model``): ``M`` (2, 2) the drive's mass
    matrix (kg m^2) with ``M = M_own + M_limb`` (its own parts and the limb's reflected inertia),
    ``D`` (2, 2) its viscous damping (N m s/rad)."""

    _shape: ClassVar[tuple[int, ...] | None] = (2, 2)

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
