"""Planning and tracking trajectories on the Peppermill Carrier (PMC).

The PMC is a two-limb parallel Schönflies-motion robot: the gripper translates in x, y, z and
turns about the vertical by phi. This package binds the Rust crates of the ``pmc`` project.

SI units throughout, angles in radians:

- pose ``x = [x_c, y_c, z_c, phi]`` (m, m, m, rad);
- motor angles ``psi = [psi_1L, psi_1R, psi_2L, psi_2R]`` (rad).

Contents
--------
Robot
    Robot parameters (TOML) and exact kinematics.
CartesianTrajectory
    Sample times with poses, pose rates and accelerations; CSV input and output.
JointTrajectory
    Sample times with motor angles, speeds and accelerations.
adept_cycle
    The Adept pick-and-place test cycle at a given frequency.
TimeScaling, table1_regions, TABLE1
    The time-step scaling function of eq. (1-2) and the paper's Table 1.
PAPER_TORQUE_CUT, PAPER_ACCELERATION_CUT
    The cuts the paper reports with Table 1 at 1 Hz (on its own robot's parameters).
find_peaks, peak_width_at, critical_points
    Peaks of sampled curves (scipy semantics) and the critical points of the motor curves.
Schedule
    The result of ``Robot.schedule``: velocity scheduling at fixed cycle time.
retime, Retiming
    Any robot's joint path re-timed at a fixed duration (lowest peak torque, or the original
    timing), from its inverse dynamics (a Python callable, e.g. Pinocchio's ``rnea``), with its
    bound and its figures as run.
FRAME_NAMES, FRAME_PARENTS
    The body frames of ``Robot.body_frames`` and the trace's ``/tf``, with their parents.
DEFAULT_RELATIVE_TORQUE_RATE
    The default torque-rate bound of the ``smooth`` schedule, relative to the unscheduled cycle's.
care, lqr, j_p, j_v
    The Riccati solver, the LQR (python-control's convention) and the normalisation of eq. (7-8).
SimulationResult
    The result of ``Robot.simulate``: closed-loop time histories and their summary.
Scenario, run, Report
    A ``pmc run`` scenario (TOML or dict), the same pipeline as the command line, its report
    (``Report.summary`` is the object ``pmc run --json`` prints; ``Report.write_mcap``).
study, StudyPlan, StudyStore
    Design studies (``pmc study``): the table as a pandas DataFrame, run here or on a Dask
    cluster, resumable through a store.

``Robot`` also carries the dynamics (``inverse_dynamics``, ``mass_matrix``, ``forward_dynamics``,
``motor_check``, ``frequency_limit``), the scheduling (``schedule``, ``max_frequency``) and the
control (``drive_model``, ``state_space``, ``drive_state_space``, ``simulate``, ``sweep``).

Errors
------
Every error pmc raises is a ``PmcError``, a subclass of ``ValueError`` (so ``except ValueError``
still catches it), carrying the Rust core's message. The subclass names the failure:
``UnreachablePoseError``, ``SingularPoseError``, ``InvalidSettingError`` (a setting, argument,
parameter or scenario), ``SimulationDivergedError``, ``TrajectoryDataError`` (a malformed
trajectory file or array), ``InfeasibleScheduleError``, ``LimitsExceededError``,
``FileAccessError`` and ``InternalError`` (a defect of pmc, e.g. a Rust panic caught at the
binding boundary: please report it).
"""

from . import _guard, _pmc

# Before anything is taken from the extension: a Rust panic raises pmc.InternalError.
_guard.guard(_pmc)

from ._pmc import DEFAULT_RELATIVE_TORQUE_RATE, CartesianTrajectory, JointTrajectory, Robot, __version__, adept_cycle
from ._pmc import Schedule, TimeScaling, critical_points, find_peaks, peak_width_at, table1_regions
from ._pmc import SimulationResult, care, j_p, j_v, lqr
from ._pmc import Retiming, retime
from ._pmc import FRAME_NAMES, FRAME_PARENTS, PAPER_ACCELERATION_CUT, PAPER_TORQUE_CUT, TABLE1, Report, Scenario, run
from ._pmc import StudyPlan, StudyStore
from ._study import study
from .results import (
    CriticalPoint,
    DriveModel,
    Effort,
    FrequencyLimit,
    MotorCheck,
    MotorRatings,
    RateBound,
    Result,
    SimulationSummary,
    SweepPoint,
    TorqueParts,
    TrackingError,
    Violation,
)
from ._pmc import (
    FileAccessError,
    InfeasibleScheduleError,
    InternalError,
    InvalidSettingError,
    LimitsExceededError,
    PmcError,
    SimulationDivergedError,
    SingularPoseError,
    TrajectoryDataError,
    UnreachablePoseError,
)

__all__ = [
    "DEFAULT_RELATIVE_TORQUE_RATE",
    "FRAME_NAMES",
    "FRAME_PARENTS",
    "PAPER_ACCELERATION_CUT",
    "PAPER_TORQUE_CUT",
    "TABLE1",
    "CartesianTrajectory",
    "FileAccessError",
    "InfeasibleScheduleError",
    "InternalError",
    "InvalidSettingError",
    "LimitsExceededError",
    "PmcError",
    "Report",
    "Scenario",
    "SimulationDivergedError",
    "SingularPoseError",
    "TrajectoryDataError",
    "UnreachablePoseError",
    "run",
    "study",
    "StudyPlan",
    "StudyStore",
    "JointTrajectory",
    "Robot",
    "Schedule",
    "SimulationResult",
    "TimeScaling",
    "__version__",
    "adept_cycle",
    "care",
    "critical_points",
    "find_peaks",
    "j_p",
    "j_v",
    "lqr",
    "peak_width_at",
    "retime",
    "Retiming",
    "table1_regions",
    # Result types (pmc.results).
    "CriticalPoint",
    "DriveModel",
    "Effort",
    "FrequencyLimit",
    "MotorCheck",
    "MotorRatings",
    "RateBound",
    "Result",
    "SimulationSummary",
    "SweepPoint",
    "TorqueParts",
    "TrackingError",
    "Violation",
]
