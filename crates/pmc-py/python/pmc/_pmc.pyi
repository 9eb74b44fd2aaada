"""Type stubs of the compiled core ``pmc._pmc`` (SI units, angles in radians)."""

import os
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str
#: Default torque-rate bound of ``smooth``: this multiple of the unscheduled cycle's peak torque
#: rate (the ``relative_torque_rate_limit`` setting of ``Robot.schedule``).
DEFAULT_RELATIVE_TORQUE_RATE: float
TABLE1: list[tuple[float, float, float]]
PAPER_ACCELERATION_CUT: float
PAPER_TORQUE_CUT: float

_F64 = NDArray[np.float64]
_C128 = NDArray[np.complex128]
_Region = tuple[float, float, float]
_Method = Literal["none", "table1", "auto", "optimized", "optimal", "smooth"]
_Path = str | os.PathLike[str]

class Robot:
    """A Peppermill Carrier: parameters and exact kinematics (eq. 3 of the paper)."""

    def __init__(self) -> None:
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
    def joint_trajectory(self, trajectory: CartesianTrajectory) -> JointTrajectory:
        """The motor-space trajectory of a Cartesian trajectory."""
    # Dynamics (pmc-dyn).
    def inverse_dynamics(
        self, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike, parts: bool = False, coulomb: bool = False
    ) -> _F64 | dict[str, _F64]:
        """Motor torques (N m), (4,) or (N, 4); with ``parts=True`` a dict ``total, inertial,
        velocity_product, gravity, friction, external``."""
    def mass_matrix(self, psi: ArrayLike) -> _F64:
        """Mass matrix (kg m^2), (4, 4) or (N, 4, 4), symmetric positive definite."""
    def forward_dynamics(self, psi: ArrayLike, psi_d: ArrayLike, tau: ArrayLike, coulomb: bool = False) -> _F64:
        """Motor accelerations (rad/s^2), (4,) or (N, 4), under torques ``tau`` (N m)."""
    def motor_check(
        self, joint_trajectory: JointTrajectory, torque: ArrayLike | None = None, coulomb: bool = False
    ) -> dict[str, Any]:
        """Peak/RMS torque and peak speed against the motor data: ``peak_torque``,
        ``peak_torque_time``, ``rms_torque``, ``peak_speed``, ``ratios`` (dict), ``hardest_motor``,
        ``within_limits``, ``limits_ok``, ``violations`` (list of dicts: ``limit, motor, t, value,
        rating, ratio``)."""
    def frequency_limit(self, samples: int = 1001, f_max: float = 20.0, coulomb: bool = False) -> dict[str, Any]:
        """Adept-cycle frequencies (Hz) at which the motors run out, per limit:
        ``peak_torque_frequency``, ``speed_frequency``, ``rms_torque_frequency`` (thermal: RMS over
        rated torque); ``frequency`` (the lowest), ``binding`` (``"peak_torque" | "speed" |
        "rms_torque"`` or None), ``binding_motor``, ``first_motor`` (peak torque)."""
    # Velocity scheduling (pmc-ctrl::schedule).
    def schedule(self, cycle: CartesianTrajectory, method: _Method = "auto", coulomb: bool = False, **settings: Any) -> Schedule:
        """Velocity scheduling at fixed cycle time; ``settings``: fields of ``ScheduleSettings``."""
    def max_frequency(
        self,
        method: _Method = "none",
        samples: int = 1001,
        f_max: float = 20.0,
        tol: float = 0.01,
        coulomb: bool = False,
        **settings: Any,
    ) -> float | None:
        """Highest Adept-cycle frequency (Hz) within peak torque and speed, scheduled by ``method``."""
    def smooth_problem(
        self,
        cycle: CartesianTrajectory,
        knots: int = 200,
        collocation: int = 2,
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
    def drive_model(self, drive: int, limb_inertia_at: ArrayLike | None = None) -> dict[str, _F64]:
        """C-drive model (eq. 10) of drive 0 or 1: ``M``, ``D``, ``M_own``, ``M_limb``, each (2, 2)."""
    def state_space(self, frequency: float, limb_inertia_at: ArrayLike | None = None) -> tuple[_F64, _F64]:
        """``(A (8, 8), B (8, 4))`` of both drives in paper order, eq. (12b)."""
    def drive_state_space(
        self, drive: int, frequency: float, limb_inertia_at: ArrayLike | None = None
    ) -> tuple[_F64, _F64]:
        """``(A (4, 4), B (4, 2))`` of one drive, eq. (12b)/(19)."""
    def simulate(
        self,
        reference: CartesianTrajectory,
        controller: Literal["lqr", "pid", "feedforward"] = "lqr",
        feed_forward: bool | None = None,
        sample_rate: float = 10000.0,
        cycles: int = 3,
        substeps: int = 1,
        saturate: bool = True,
        encoder_counts: int | None = None,
        record: bool = True,
        coulomb: bool = False,
    ) -> SimulationResult:
        """Closed-loop simulation of the full plant under a digital controller."""
    def sweep(
        self,
        frequencies: ArrayLike,
        schedule: _Method = "auto",
        samples: int = 1001,
        cycles: int = 3,
        sample_rate: float = 10000.0,
        coulomb: bool = False,
        saturate: bool = True,
    ) -> list[dict[str, Any]]:
        """PID, PID + VS, LQR, LQR + VS at every frequency: ``frequency, config, summary, error``."""

class CartesianTrajectory:
    """Sample times (s) with poses, pose rates and pose accelerations (N, 4)."""

    def __init__(
        self,
        t: ArrayLike,
        x: ArrayLike,
        xd: ArrayLike | None = None,
        xdd: ArrayLike | None = None,
    ) -> None:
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

class JointTrajectory:
    """Sample times (s) with motor angles, speeds and accelerations (N, 4)."""

    def __init__(self, t: ArrayLike, psi: ArrayLike, psi_d: ArrayLike, psi_dd: ArrayLike) -> None:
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

def adept_cycle(frequency: float, samples: int = 1001, time_law: Literal["quintic", "septic"] = "quintic") -> CartesianTrajectory:
    """The Adept test cycle at ``frequency`` (Hz), sampled from t = 0 to T = 1/f inclusive."""

class TimeScaling:
    """The normalised time-step scaling function ``C_t`` of eq. (1-2) over one cycle."""

    def __init__(self, period: float, regions: ArrayLike, periodic: bool = True) -> None:
        """``regions``: ``(t_i, A_i, B_i)`` (s, -, s)."""
    def c_t(self, t: ArrayLike) -> float | _F64:
        """``C_t`` at ``t`` (s), shaped like ``t``."""
    def c_t_dot(self, t: ArrayLike) -> float | _F64:
        """``dC_t/dt`` (1/s), shaped like ``t``."""
    def new_time(self, t: ArrayLike) -> float | _F64:
        """New clock ``t'(t)`` (s), shaped like ``t``."""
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
    t: ArrayLike, curves: ArrayLike, fraction: float = 0.8, min_prominence: float = 0.01
) -> list[dict[str, Any]]:
    """Critical points of per-motor curves (4, N): ``t, motor, height, rms, prominence, span``;
    peaks of prominence below ``min_prominence`` times their curve's range are left out."""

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
    def effort_before(self) -> dict[str, Any]:
        """``peak_torque, rms_torque, peak_acceleration, rms_acceleration, peak_speed,
        peak_jerk, peak_torque_rate`` (4,), ``peak_torque_ratio, speed_ratio``."""
    @property
    def effort_after(self) -> dict[str, Any]: ...
    @property
    def cycle_time(self) -> float: ...
    @property
    def scheduled_cycle_time(self) -> float: ...
    @property
    def peak_torque_reduction(self) -> float: ...
    @property
    def peak_acceleration_reduction(self) -> float: ...
    @property
    def optimal_bound(self) -> float | None:
        """``lambda*`` (fraction of the motor peak torque) for ``optimal``."""
    @property
    def critical_points(self) -> list[dict[str, Any]]: ...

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
    def summary(self) -> dict[str, Any]:
        """Summary of the last cycle (see the docstring of the compiled class), with ``limits_ok``
        and ``violations`` (list of dicts: ``limit, motor, t, value, rating, ratio``)."""
    def __len__(self) -> int: ...

class PmcError(ValueError): ...
class UnreachablePoseError(PmcError): ...
class SingularPoseError(PmcError): ...
class InvalidSettingError(PmcError): ...
class SimulationDivergedError(PmcError): ...
class TrajectoryDataError(PmcError): ...
class InfeasibleScheduleError(PmcError): ...
class LimitsExceededError(PmcError): ...
class FileAccessError(PmcError): ...

class Scenario:
    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Scenario: ...
    @classmethod
    def from_toml_str(cls, text: str, base_dir: str | os.PathLike[str] | None = None) -> Scenario: ...
    @classmethod
    def from_dict(cls, data: dict[str, Any], base_dir: str | os.PathLike[str] | None = None) -> Scenario: ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def __eq__(self, other: object) -> bool: ...

class Report:
    @property
    def summary(self) -> dict[str, Any]: ...
    def summary_json(self) -> str: ...
    @property
    def text(self) -> str: ...
    @property
    def scenario(self) -> Scenario: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def trajectory(self) -> CartesianTrajectory: ...
    @property
    def joint_trajectory(self) -> JointTrajectory: ...
    @property
    def schedule(self) -> Schedule | None: ...
    def write_mcap(self, path: str | os.PathLike[str]) -> None: ...
    def write_outputs(self) -> list[str]: ...

def run(scenario: Scenario) -> Report: ...
