"""Type stubs of the compiled core ``pmc._pmc`` (SI units, angles in radians).

Checked against the compiled module by ``python -m mypy.stubtest pmc`` (``.ci/run``). Every
class is ``@final``: pyo3 classes cannot be subclassed. Constructors are ``__new__``, as pyo3
defines them; classes without one (``Schedule``, ``SimulationResult``, ``Report``) are made by
``Robot`` and ``run`` only.
"""

import os
from pathlib import Path
from collections.abc import Callable
from typing import Any, ClassVar, Final, Literal, final, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .results import (
    CriticalPoint,
    DriveModel,
    Effort,
    FrequencyLimit,
    MotorCheck,
    RateBound,
    SimulationSummary,
    SweepPoint,
    TorqueParts,
)

__all__ = [
    "__version__",
    "PmcError",
    "UnreachablePoseError",
    "SingularPoseError",
    "InvalidSettingError",
    "SimulationDivergedError",
    "TrajectoryDataError",
    "InfeasibleScheduleError",
    "LimitsExceededError",
    "FileAccessError",
    "InternalError",
    "_internal_error_from_panic",
    "DEFAULT_RELATIVE_TORQUE_RATE",
    "TABLE1",
    "PAPER_ACCELERATION_CUT",
    "PAPER_TORQUE_CUT",
    "FRAME_NAMES",
    "FRAME_PARENTS",
    "Robot",
    "Scenario",
    "Report",
    "run",
    "StudyPlan",
    "StudyStore",
    "CartesianTrajectory",
    "JointTrajectory",
    "adept_cycle",
    "TimeScaling",
    "Schedule",
    "table1_regions",
    "find_peaks",
    "peak_width_at",
    "critical_points",
    "Retiming",
    "retime",
    "SimulationResult",
    "care",
    "lqr",
    "j_p",
    "j_v",
]

__version__: Final[str]
#: Default torque-rate bound of ``smooth``: this multiple of the unscheduled cycle's peak torque
#: rate (the ``relative_torque_rate_limit`` setting of ``Robot.schedule``).
DEFAULT_RELATIVE_TORQUE_RATE: Final[float]
TABLE1: Final[list[tuple[float, float, float]]]
PAPER_ACCELERATION_CUT: Final[float]
PAPER_TORQUE_CUT: Final[float]
#: The body frames of ``Robot.body_frames`` and of the trace's ``/tf`` channel, and each one's
#: parent (``world`` is the root).
FRAME_NAMES: Final[list[str]]
FRAME_PARENTS: Final[list[str]]

_F64 = NDArray[np.float64]
_C128 = NDArray[np.complex128]
_Region = tuple[float, float, float]
_Method = Literal["none", "table1", "auto", "optimized", "optimal", "smooth"]
_Path = str | os.PathLike[str]

@final
class Robot:
    """A Peppermill Carrier: parameters and exact kinematics (eq. 3 of the paper)."""

    def __new__(cls) -> Robot:
        """The default robot (``robots/pmc.toml``)."""
    @staticmethod
    def from_toml(path: _Path) -> Robot:
        """Read a robot from a TOML file; ``ValueError`` names the key and value on error."""
    @staticmethod
    def from_toml_str(text: str) -> Robot:
        """Read a robot from TOML text."""
    def to_toml(self, path: _Path) -> None:
        """Write the parameters to a TOML file, atomically."""
    def to_toml_str(self) -> str:
        """The parameters as TOML text (lossless)."""
    @property
    def name(self) -> str:
        """Free-form name of the robot."""
    @property
    def r(self) -> float:
        """Arm length ``r`` (m)."""
    @property
    def l(self) -> float:
        """Forearm length ``l`` (m)."""
    @property
    def p(self) -> float:
        """C-drive screw lead ``p`` (m/rev)."""
    @property
    def q(self) -> float:
        """Peppermill screw lead ``q`` (m/rev)."""
    @property
    def gear_ratio(self) -> float:
        """Gear reduction ``G`` from the nuts to the arm (-)."""
    @property
    def motor_peak_torque(self) -> float:
        """Peak motor torque (N m)."""
    @property
    def motor_rated_torque(self) -> float:
        """Rated (continuous) motor torque (N m)."""
    @property
    def motor_max_speed(self) -> float:
        """Maximum motor speed (rad/s)."""
    def inverse_kinematics(self, x: ArrayLike) -> _F64:
        """Motor angles (rad), shape (4,) or (N, 4), at poses ``x`` of shape (4,) or (N, 4)."""
    def forward_kinematics(self, psi: ArrayLike) -> _F64:
        """Poses (m, rad), shape (4,) or (N, 4), with motor angles ``psi`` of shape (4,) or (N, 4)."""
    def jacobian(self, x: ArrayLike) -> _F64:
        """``J = d psi / d x``, shape (4, 4) or (N, 4, 4), at poses of shape (4,) or (N, 4)."""
    def condition_number(self, x: ArrayLike) -> float | _F64:
        """2-norm condition number of ``J``: a float for one pose, shape (N,) for a batch."""
    def body_frames(self, x: ArrayLike) -> _F64:
        """World transforms of the body frames (``FRAME_NAMES``), (15, 4, 4) or (N, 15, 4, 4), at poses (4,) or (N, 4)."""
    def joint_trajectory(self, trajectory: CartesianTrajectory) -> JointTrajectory:
        """The motor-space trajectory of a Cartesian trajectory."""
    # Dynamics (pmc-dyn).
    @overload
    def inverse_dynamics(
        self, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike, parts: Literal[False] = False, coulomb: bool = False
    ) -> _F64:
        """Motor torques (N m), (4,) or (N, 4); with ``parts=True`` a ``TorqueParts`` (``total,
        inertial, velocity_product, gravity, friction, external``)."""
    @overload
    def inverse_dynamics(
        self, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike, parts: Literal[True], coulomb: bool = False
    ) -> TorqueParts: ...
    @overload
    def inverse_dynamics(
        self, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike, parts: bool, coulomb: bool = False
    ) -> _F64 | TorqueParts: ...
    def mass_matrix(self, psi: ArrayLike) -> _F64:
        """Mass matrix (kg m^2), (4, 4) or (N, 4, 4), symmetric positive definite."""
    def forward_dynamics(self, psi: ArrayLike, psi_d: ArrayLike, tau: ArrayLike, coulomb: bool = False) -> _F64:
        """Motor accelerations (rad/s^2), (4,) or (N, 4), under torques ``tau`` (N m)."""
    def motor_check(
        self, joint_trajectory: JointTrajectory, torque: ArrayLike | None = None, coulomb: bool = False
    ) -> MotorCheck:
        """Peak/RMS torque and peak speed against the motor data, with the library's serde keys:
        ``peak_torque``, ``peak_torque_time``, ``rms_torque``, ``peak_speed``, ``peak_speed_time``,
        ``peak_torque_ratio``, ``rms_torque_ratio``, ``speed_ratio`` (lists of 4),
        ``hardest_motor`` (``"psi_1L"`` .. ``"psi_2R"``), ``limits_ok``, ``ratings`` (dict), ``violations``
        (list of dicts: ``limit, motor, t_s, value, rating, ratio``)."""
    def frequency_limit(self, samples: int = ..., f_max: float = ..., coulomb: bool = False) -> FrequencyLimit:
        """Adept-cycle frequencies (Hz) at which the motors run out, per limit:
        ``peak_torque_frequency``, ``speed_frequency``, ``rms_torque_frequency`` (thermal: RMS over
        rated torque); ``frequency`` (the lowest), ``binding`` (``"peak_torque" | "speed" |
        "rms_torque"`` or None), ``binding_motor``, ``first_motor`` (peak torque)."""
    # Velocity scheduling (pmc-ctrl::schedule).
    def schedule(
        self,
        cycle: CartesianTrajectory,
        method: _Method = "auto",
        coulomb: bool = False,
        max_condition: float = ...,
        **settings: Any,
    ) -> Schedule:
        """Velocity scheduling at fixed cycle time; ``cycle`` a cycle if it closes (last
        sample's pose, rate and acceleration its first's), else at rest at both ends (one that
        moves at an end and does not close is an ``InvalidSettingError``); ``settings``: the
        keys of a scenario's ``[schedule]`` table (``smooth``'s flat or as a dict), with their
        defaults and checks; an unknown key or an invalid value is an ``InvalidSettingError``."""
    def max_frequency(
        self,
        method: _Method = "none",
        samples: int = ...,
        f_max: float = ...,
        tol: float = ...,
        coulomb: bool = False,
        **settings: Any,
    ) -> float | None:
        """Highest Adept-cycle frequency (Hz) within peak torque and speed, scheduled by ``method``."""
    def frequency_limits(
        self,
        method: _Method = "none",
        samples: int = ...,
        f_max: float = ...,
        tol: float = ...,
        coulomb: bool = False,
        **settings: Any,
    ) -> FrequencyLimit:
        """Highest Adept-cycle frequency per limit (peak torque, speed, rated RMS torque), scheduled by ``method``."""
    def smooth_problem(
        self,
        cycle: CartesianTrajectory,
        knots: int = ...,
        collocation: int = ...,
        speed_limit: bool = False,
        refine: bool = False,
        min_beta: float = 1e-4,
        warm_start: bool = True,
        coulomb: bool = False,
    ) -> dict[str, Any]:
        """The ``smooth`` re-timing's convex program and its Rust solution, for an independent
        check: ``path`` and ``collocation`` (dicts of ``s``, ``a``, ``b``, ``c``, ``qp``, ``qpp``
        at the samples and at the collocation points), ``period``, ``tau_peak``, ``max_speed``,
        ``damping``, ``coulomb``, ``knots``, ``min_beta``, ``speed_limit``; ``coefficients`` (K,)
        scaled to cycle time 1, ``grid_bound`` (the program's lambda), ``bound`` (dense),
        ``cycle_time``, ``iterations``, ``solver_iterations``, ``converged``, ``peak_torque``,
        ``speed_ratio``, ``seconds`` (the Rust solve alone)."""
    # Control (pmc-ctrl).
    def drive_model(self, drive: int, limb_inertia_at: ArrayLike | None = None) -> DriveModel:
        """C-drive model (eq. 10) of drive 0 or 1: ``M``, ``D``, ``M_own``, ``M_limb``, each (2, 2)."""
    def state_space(self, frequency: float, limb_inertia_at: ArrayLike | None = None) -> tuple[_F64, _F64]:
        """``(A (8, 8), B (8, 4))`` of both drives in paper order, eq. (12b)."""
    def drive_state_space(
        self, drive: int, frequency: float, limb_inertia_at: ArrayLike | None = None
    ) -> tuple[_F64, _F64]:
        """``(A (4, 4), B (4, 2))`` of one drive, eq. (12b)/(19)."""
    def simulate(
        self,
        reference: Schedule | CartesianTrajectory,
        controller: Literal["lqr", "pid", "feedforward"] = "lqr",
        coulomb: bool = False,
        max_condition: float = ...,
        **settings: Any,
    ) -> SimulationResult:
        """Closed-loop simulation of the full plant under a digital controller; ``settings``: the
        keys of a scenario's ``[controller]`` table (``sample_rate``, ``feed_forward``,
        ``limb_inertia``, ``lqr``, ``observer``, ``pid``) and ``[simulation]`` table (``cycles``,
        ``substeps``, ``saturate``, ``encoder_counts``, ``initial_error``,
        ``max_tracking_error``, ``record``, ``continuous_feed_forward``), with their defaults and
        checks; an unknown key or an invalid value is an ``InvalidSettingError``."""
    def sweep(
        self,
        frequencies: ArrayLike,
        schedule: _Method = "auto",
        samples: int = ...,
        cycles: int = ...,
        sample_rate: float = ...,
        coulomb: bool = False,
        saturate: bool = True,
    ) -> list[SweepPoint]:
        """PID, PID + VS, LQR, LQR + VS at every frequency: ``frequency_hz, config, summary, error``."""

@final
class CartesianTrajectory:
    """Sample times (s) with poses, pose rates and pose accelerations (N, 4)."""

    def __new__(
        cls,
        t: ArrayLike,
        x: ArrayLike,
        xd: ArrayLike | None = None,
        xdd: ArrayLike | None = None,
    ) -> CartesianTrajectory:
        """``t`` (N,), ``x`` (N, 4); ``xd``, ``xdd`` (N, 4) both or neither (then a spline)."""
    @staticmethod
    def from_csv(path: _Path) -> CartesianTrajectory:
        """Read a CSV file (``t,x,y,z,phi`` or the full 13-column header)."""
    def to_csv(self, path: _Path) -> None:
        """Write a CSV file with the full header, atomically."""
    @property
    def t(self) -> _F64:
        """Sample times (s), shape (N,)."""
    @property
    def x(self) -> _F64:
        """Poses (m, rad), shape (N, 4)."""
    @property
    def xd(self) -> _F64:
        """Pose rates (m/s, rad/s), shape (N, 4)."""
    @property
    def xdd(self) -> _F64:
        """Pose accelerations (m/s^2, rad/s^2), shape (N, 4)."""
    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` (s)."""
    def __len__(self) -> int: ...

@final
class JointTrajectory:
    """Sample times (s) with motor angles, speeds and accelerations (N, 4)."""

    def __new__(cls, t: ArrayLike, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike) -> JointTrajectory:
        """``t`` (N,); ``psi`` (rad), ``psi_d`` (rad/s), ``psi_dd`` (rad/s^2), each (N, 4)."""
    @property
    def t(self) -> _F64:
        """Sample times (s), shape (N,)."""
    @property
    def psi(self) -> _F64:
        """Motor angles (rad), shape (N, 4)."""
    @property
    def psi_d(self) -> _F64:
        """Motor speeds (rad/s), shape (N, 4)."""
    @property
    def psi_dd(self) -> _F64:
        """Motor accelerations (rad/s^2), shape (N, 4)."""
    def __len__(self) -> int: ...

def adept_cycle(frequency: float, samples: int = ..., time_law: Literal["quintic", "septic"] = "quintic") -> CartesianTrajectory:
    """The Adept test cycle at ``frequency`` (Hz), sampled from t = 0 to T = 1/f inclusive."""

@final
class TimeScaling:
    """The normalised time-step scaling function ``C_t`` of eq. (1-2) over one cycle."""

    def __new__(cls, period: float, regions: ArrayLike, periodic: bool = True) -> TimeScaling:
        """``regions``: ``(t_i, A_i, B_i)`` (s, -, s)."""
    @overload
    def c_t(self, t: float) -> float:
        """``C_t`` at ``t`` (s), shaped like ``t``."""
    @overload
    def c_t(self, t: ArrayLike) -> float | _F64: ...
    @overload
    def c_t_dot(self, t: float) -> float:
        """``dC_t/dt`` (1/s), shaped like ``t``."""
    @overload
    def c_t_dot(self, t: ArrayLike) -> float | _F64: ...
    @overload
    def new_time(self, t: float) -> float:
        """New clock ``t'(t)`` (s), shaped like ``t``."""
    @overload
    def new_time(self, t: ArrayLike) -> float | _F64: ...
    @property
    def normalisation(self) -> float:
        """``T / int_0^T c`` of eq. (2)."""
    @property
    def period(self) -> float:
        """Cycle time ``T`` (s)."""
    @property
    def periodic(self) -> bool:
        """Whether the Gaussians wrap around the cycle."""
    @property
    def regions(self) -> list[_Region]:
        """``(t_i, A_i, B_i)`` (s, -, s)."""
    def retime(self, trajectory: CartesianTrajectory) -> CartesianTrajectory:
        """Same poses at the new times; rates by the exact chain rule."""
    def retime_discrete(self, trajectory: CartesianTrajectory) -> CartesianTrajectory:
        """The paper's discrete variant (finite differences)."""

def table1_regions(period: float) -> list[_Region]:
    """The paper's Table 1 as ``(t_i, A_i, B_i)`` for cycle time ``period`` (s)."""

def find_peaks(x: ArrayLike) -> dict[str, NDArray[Any]]:
    """scipy-compatible peaks of ``x`` (N,): ``peaks, prominences, left_bases, right_bases``."""

def peak_width_at(x: ArrayLike, peak: int, level: float) -> tuple[float, float]:
    """``(left_ip, right_ip)`` where ``x`` crosses ``level`` around ``peak``, within its bases."""

def critical_points(
    t: ArrayLike, curves: ArrayLike, fraction: float = 0.8, min_prominence: float = ...
) -> list[CriticalPoint]:
    """Critical points of per-motor curves (4, N): ``t, motor, height, rms, prominence, span``;
    peaks of prominence below ``min_prominence`` times their curve's range are left out."""

@final
class Schedule:
    """Result of ``Robot.schedule``: the motion before and after, at the same cycle time, as run
    (uniform at the ``sample_rate`` setting, default 10 kHz)."""

    @property
    def method(self) -> str: ...
    @property
    def regions(self) -> list[_Region]:
        """``(t_i, A_i, B_i)`` (s, -, s); empty for ``none`` and ``optimal``."""
    @property
    def c_t(self) -> _F64:
        """``dt/dtau`` at every sample, (N,)."""
    @property
    def t_original(self) -> _F64:
        """Original time ``tau`` of every sample (s), (N,)."""
    def at(self, t: float) -> tuple[_F64, _F64, _F64]:
        """Pose, rate and acceleration of the scheduled motion at ``t`` (s), exact."""
    def resample(self, rate: float) -> CartesianTrajectory:
        """The scheduled motion sampled uniformly at ``rate`` Hz."""
    @property
    def t_before(self) -> _F64:
        """Sample times (s), (N,), uniform."""
    @property
    def t_after(self) -> _F64:
        """Sample times (s), (N,), uniform; equal to ``t_before``."""
    @property
    def torque_before(self) -> _F64:
        """Motor torques (N m), (N, 4)."""
    @property
    def torque_after(self) -> _F64:
        """Motor torques after (N m), (N, 4)."""
    @property
    def psi_dd_before(self) -> _F64:
        """Motor accelerations (rad/s^2), (N, 4)."""
    @property
    def psi_dd_after(self) -> _F64:
        """Motor accelerations after (rad/s^2), (N, 4)."""
    @property
    def trajectory(self) -> CartesianTrajectory:
        """The retimed trajectory."""
    @property
    def joint_trajectory(self) -> JointTrajectory:
        """The retimed motor trajectory."""
    @property
    def effort_before(self) -> Effort:
        """``peak_torque, rms_torque, peak_acceleration, rms_acceleration, peak_speed,
        peak_jerk, peak_torque_rate`` (lists of 4), ``peak_torque_ratio, speed_ratio``."""
    @property
    def effort_after(self) -> Effort: ...
    @property
    def cycle_time(self) -> float: ...
    @property
    def scheduled_cycle_time(self) -> float: ...
    @property
    def peak_torque_reduction(self) -> float | None: ...
    @property
    def peak_acceleration_reduction(self) -> float | None: ...
    @property
    def peak_torque_reduction_note(self) -> str | None:
        """Why ``peak_torque_reduction`` is None ("nothing to cut: ..."); None where there is a cut."""
    @property
    def peak_acceleration_reduction_note(self) -> str | None:
        """Why ``peak_acceleration_reduction`` is None (a motionless cycle: "nothing to cut: ..."); None where there is a cut."""
    @property
    def optimal_bound(self) -> float | None:
        """``lambda*`` (fraction of the motor peak torque) for ``optimal``."""
    @property
    def rate_bounds(self) -> list[RateBound]:
        """``smooth``'s rate bounds against the rates as run (``met`` False if not kept)."""
    @property
    def critical_points(self) -> list[CriticalPoint]: ...

def care(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, N: ArrayLike | None = None
) -> tuple[_F64, _F64, _C128]:
    """``(P, K, poles)`` of the CARE ``A'P + PA - (PB + N) R^-1 (B'P + N') + Q = 0``."""

def lqr(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, N: ArrayLike | None = None
) -> tuple[_F64, _F64, _C128]:
    """``(K, S, E)`` as python-control's ``lqr``."""

def j_p(p: float, f: float) -> _F64:
    """``J_p = (p f / 2) [[1, -1], [1, 1]]`` (2, 2), eq. (7)."""

def j_v(p: float) -> _F64:
    """``J_v = (p / 4 pi) [[1, -1], [1, 1]]`` (2, 2), eq. (8b)."""

@final
class SimulationResult:
    """Result of ``Robot.simulate``: histories (one entry per control period) and summary."""

    @property
    def t(self) -> _F64:
        """Control instants (s), (N,)."""
    @property
    def psi(self) -> _F64:
        """Motor angles (rad), (N, 4)."""
    @property
    def psi_d(self) -> _F64:
        """Motor speeds (rad/s), (N, 4)."""
    @property
    def psi_ref(self) -> _F64:
        """Reference motor angles (rad), (N, 4)."""
    @property
    def tau(self) -> _F64:
        """Applied torque (N m), (N, 4)."""
    @property
    def tau_commanded(self) -> _F64:
        """Commanded torque before saturation (N m), (N, 4)."""
    @property
    def tau_ff(self) -> _F64:
        """Feed-forward torque (N m), (N, 4)."""
    @property
    def tau_fb(self) -> _F64:
        """Feedback torque (N m), (N, 4)."""
    @property
    def sigma_v(self) -> _F64:
        """True ``sigma_v`` (m/s), (N, 4)."""
    @property
    def sigma_v_hat(self) -> _F64:
        """Observer estimate of ``sigma_v`` (m/s), (N, 4)."""
    @property
    def position_error_mm(self) -> _F64:
        """Gripper position error (mm), (N,)."""
    @property
    def orientation_error_deg(self) -> _F64:
        """Gripper orientation error (deg), (N,)."""
    @property
    def pose(self) -> _F64:
        """Plant pose (m, rad), (N, 4)."""
    @property
    def pose_ref(self) -> _F64:
        """Reference pose (m, rad), (N, 4)."""
    @property
    def summary(self) -> SimulationSummary:
        """Summary of the last cycle with the keys of ``pmc simulate --json``'s ``simulation``
        (``max_torque_nm``, ``sample_rate_hz``, ``closed_loop_poles_per_s``, ...; see the
        docstring of the compiled class), with ``limits_ok`` and ``violations`` (list of dicts:
        ``limit, motor, t_s, value, rating, ratio``)."""
    def __len__(self) -> int: ...

class PmcError(ValueError):
    """Base class of every error pmc raises (a ValueError, so ``except ValueError`` still catches it)."""

class UnreachablePoseError(PmcError):
    """A pose or trajectory sample out of the robot's reach, or a limb that cannot be assembled."""

class SingularPoseError(PmcError):
    """A pose at, or too near, a singularity of the robot."""

class InvalidSettingError(PmcError):
    """An invalid setting, argument, robot parameter or scenario (the message names it)."""

class SimulationDivergedError(PmcError):
    """A closed-loop simulation diverged (the message gives the time and the state)."""

class TrajectoryDataError(PmcError):
    """A malformed trajectory file or array: unreadable CSV, too short, time not increasing, NaN."""

class InfeasibleScheduleError(PmcError):
    """No schedule meets the cycle time and the bounds, or the optimiser failed."""

class LimitsExceededError(PmcError):
    """A strict run exceeded a motor limit (peak torque, speed or rated RMS torque)."""

class FileAccessError(PmcError):
    """A file could not be read or written, or an output could not be encoded."""

class InternalError(PmcError):
    """A defect of pmc itself (a Rust panic caught at the binding boundary): please report it, with the message and the call that raised it, at the project's issue tracker."""

def _internal_error_from_panic(panic: BaseException) -> InternalError:
    """A ``pyo3_runtime.PanicException`` as an ``InternalError`` with a bug-report hint (used by ``pmc._guard``)."""

@final
class Scenario:
    """A scenario: robot, trajectory, schedule, controller, simulation, sweep and outputs, as in a
    ``pmc run`` TOML file (same keys, same defaults, same validation; unknown keys are errors).
    Scenarios compare equal when every setting is equal, and pickle."""

    @classmethod
    def from_toml(cls, path: _Path) -> Scenario:
        """Read a scenario TOML file; relative input paths resolve against its directory."""
    @classmethod
    def from_toml_str(cls, text: str, base_dir: _Path | None = None) -> Scenario:
        """Parse scenario TOML text; relative input paths resolve against ``base_dir`` (default:
        the current directory)."""
    @classmethod
    def from_dict(cls, data: dict[str, Any], base_dir: _Path | None = None) -> Scenario:
        """Build a scenario from a dict with the TOML's tables and keys."""
    def to_toml(self) -> str:
        """The scenario as TOML, every default filled in (what ``run`` runs)."""
    def to_dict(self) -> dict[str, Any]:
        """The scenario as a dict of the TOML's tables, every default filled in."""
    def __eq__(self, value: object, /) -> bool: ...
    def __ne__(self, value: object, /) -> bool: ...
    # Equality without a hash (pyo3's `eq`): scenarios are unhashable, like a dict.
    __hash__: ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Scenario: ...
    def __deepcopy__(self, _memo: Any, /) -> Scenario: ...

@final
class Report:
    """The result of ``run``: the summary (the object ``pmc run --json`` prints), the computed
    trajectories, the schedule if any, and writers of the outputs."""

    @property
    def summary(self) -> dict[str, Any]:
        """The run's key figures, the object ``pmc run --json`` prints."""
    def summary_json(self) -> str:
        """The summary as JSON text (what ``pmc run --json`` prints)."""
    @property
    def text(self) -> str:
        """The summary as the table ``pmc run`` prints."""
    @property
    def scenario(self) -> Scenario:
        """The scenario that was run."""
    @property
    def robot(self) -> Robot:
        """The robot of the run."""
    @property
    def trajectory(self) -> CartesianTrajectory:
        """The reference (the scheduled trajectory if the scenario schedules)."""
    @property
    def joint_trajectory(self) -> JointTrajectory:
        """Motor angles, speeds and accelerations along ``trajectory``."""
    @property
    def schedule(self) -> Schedule | None:
        """The schedule, if the scenario has ``[schedule]``."""
    def write_mcap(self, path: _Path) -> None:
        """Write the MCAP trace to ``path``, whole or not at all; refused over an input, a device node, a FIFO or a directory; Ctrl-C leaves no file."""
    def write_outputs(self) -> list[Path]:
        """Write the files the scenario's ``[output]`` asks for, as ``pmc run`` does; their paths."""
    def __deepcopy__(self, _memo: Any, /) -> Report: ...

def run(scenario: Scenario) -> Report:
    """Run a scenario as ``pmc run`` does, without writing anything."""

_PerJoint = float | ArrayLike

@final
class Retiming:
    """Result of ``retime``: the re-timed motion (exact at any time), its bound and its figures
    as run on a uniform time grid at ``check_rate``; per-joint arrays have shape (n,)."""

    @property
    def method(self) -> Literal["optimal", "smooth", "none"]: ...
    @property
    def duration(self) -> float:
        """Duration of the motion (s)."""
    @property
    def dof(self) -> int:
        """Number of joints."""
    @property
    def bound(self) -> float | None:
        """The optimal bound ``lambda*`` (-), for ``optimal`` and ``smooth``; None for ``none``."""
    @property
    def peak_ratio(self) -> float:
        """The largest peak torque over its limit as run (-)."""
    @property
    def distance_from_bound(self) -> float | None:
        """``peak_ratio / bound - 1`` (-); None without a bound."""
    @property
    def check_points(self) -> int:
        """Points of the as-run time grid."""
    @property
    def peak_torque(self) -> _F64:
        """Peak ``|tau|`` as run (N m), friction included."""
    @property
    def torque_ratio(self) -> _F64:
        """Peak ``|tau|`` over the torque limit (-)."""
    @property
    def rms_torque(self) -> _F64:
        """RMS torque as run (N m)."""
    @property
    def peak_speed(self) -> _F64:
        """Peak ``|qd|`` (rad/s)."""
    @property
    def peak_acceleration(self) -> _F64:
        """Peak ``|qdd|`` (rad/s^2)."""
    @property
    def peak_torque_rate(self) -> _F64:
        """Peak ``|d tau/dt|`` between grid points (N m/s)."""
    @property
    def margins(self) -> dict[str, _F64]:
        """``1 - peak / limit`` per joint of each limit given (``torque``, ``velocity``,
        ``acceleration``, ``torque_rate``)."""
    @overload
    def at(self, t: float) -> tuple[_F64, _F64, _F64]: ...
    @overload
    def at(self, t: ArrayLike) -> tuple[_F64, _F64, _F64]: ...
    def sample(self, rate: float) -> tuple[_F64, _F64, _F64, _F64]:
        """``(t, q, qd, qdd)`` uniformly at ``rate`` Hz, both ends included."""

def retime(
    s: ArrayLike,
    q: ArrayLike,
    duration: float,
    inverse_dynamics: Callable[[_F64, _F64, _F64], ArrayLike] | None = None,
    *,
    torque_limit: _PerJoint,
    velocity_limit: _PerJoint | None = None,
    acceleration_limit: _PerJoint | None = None,
    torque_rate_limit: _PerJoint | None = None,
    rms_torque_limit: _PerJoint | None = None,
    objective: Literal["peak_torque", "rms_torque"] = "peak_torque",
    periodic: bool = False,
    method: Literal["optimal", "smooth", "none"] = "smooth",
    vectorized: bool = False,
    a: ArrayLike | None = None,
    b: ArrayLike | None = None,
    c: ArrayLike | None = None,
    viscous_friction: _PerJoint | None = None,
    coulomb_friction: _PerJoint | None = None,
    coulomb_smoothing: float = 0.05,
    check_rate: float = 1000.0,
) -> Retiming:
    """Re-time a robot's joint path at a fixed duration (see ``help(pmc.retime)``)."""

@final
class StudyPlan:
    """A checked design study: the scenario TOML with its ``[study]`` section, its points drawn
    (``pmc study``'s code); pickles as its text, to ship to other processes."""

    def __new__(cls, text: str, base_dir: _Path | None = None) -> StudyPlan: ...
    def __len__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[str, Path]]: ...
    @property
    def parameters(self) -> list[str]:
        """The parameter keys, in column order."""
    def keys(self) -> list[str]:
        """The store key of every point, in point order."""
    def run(
        self, indices: list[int] | None = None, threads: int | None = None, store: _Path | None = None
    ) -> list[str]:
        """Run points (all by default) without the GIL, skipping and committing to ``store``; their records (JSON)."""
    def run_batch(self, indices: list[int], threads: int = 1) -> list[str]:
        """Run a batch of points on ``threads`` threads without the GIL and without a store (one Dask task)."""
    def table(self, records: list[str]) -> dict[str, list[Any]]:
        """The table of every point's record, as a dict of columns."""

@final
class StudyStore:
    """A study's store, open and locked by this process until closed."""

    def __new__(cls, path: _Path) -> StudyStore: ...
    def get(self, key: str) -> str | None:
        """The record under ``key`` (JSON), or ``None``."""
    def put(self, record: str) -> None:
        """Commit a record (JSON), atomically."""
    def close(self) -> None:
        """Release the lock."""
