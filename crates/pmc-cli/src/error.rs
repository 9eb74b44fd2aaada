//! The one error type of `pmc-cli`. Every message is a single line that names what went wrong
//! and where (file, key, sample).

use std::path::PathBuf;

use pmc_ctrl::path::PathError;
use pmc_ctrl::schedule::ScheduleError;
use pmc_ctrl::sim::{SimError, SweepError};
use pmc_ctrl::CtrlError;
use pmc_dyn::DynError;
use pmc_kin::timescale::ScalingError;
use pmc_kin::{KinError, ParamError, TrajectoryError};
use thiserror::Error;

/// Anything that can make a `pmc` run fail.
#[derive(Debug, Error)]
pub enum CliError {
    /// The scenario does not parse or a value in it is wrong; `origin` is the scenario file (or
    /// `pmc cycle` for a scenario built from flags), `message` names the key.
    #[error("{origin}: {message}")]
    Scenario {
        /// Where the scenario came from.
        origin: String,
        /// What is wrong, naming the key.
        message: String,
    },
    /// The robot parameters could not be read or are invalid (the message names file and key).
    #[error(transparent)]
    Robot(#[from] ParamError),
    /// The trajectory could not be read or built (the message names file, line or sample).
    #[error(transparent)]
    Trajectory(Box<TrajectoryError>),
    /// The dynamics failed (the message names the sample).
    #[error("dynamics: {0}")]
    Dynamics(Box<DynError>),
    /// Some samples of the trajectory are out of reach of the robot (or singular).
    #[error(
        "trajectory is not reachable: {unreachable} of {samples} samples fail; first: {first}"
    )]
    Unreachable {
        /// Number of samples.
        samples: usize,
        /// Number of unreachable samples.
        unreachable: usize,
        /// The first failure, with its sample index and time.
        first: String,
    },
    /// The trajectory comes too near a singularity: a condition number above
    /// `dynamics.max_condition`, or a sign change of `det(d Psi / d x)` between two samples.
    #[error("trajectory is too near a singularity: {0}")]
    IllConditioned(String),
    /// Scheduling failed (the message names the setting or the sample).
    #[error("{}", prefixed("schedule", .0.to_string()))]
    Schedule(Box<ScheduleError>),
    /// The closed-loop simulation failed: diverged (time and state), an unreachable reference,
    /// a controller that cannot be designed, an invalid setting.
    #[error("{}", sim_message(.0))]
    Simulation(Box<SimError>),
    /// The settings of a sweep are invalid (nothing was run; a failing run is reported in its
    /// point instead).
    #[error(transparent)]
    Sweep(Box<SweepError>),
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// Operating-system error.
        source: std::io::Error,
    },
    /// Serialising to TOML failed (e.g. a path that is not UTF-8).
    #[error("TOML: {0}")]
    Toml(#[from] toml::ser::Error),
    /// Serialising to JSON failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A time cannot be an MCAP log time (negative or not finite).
    #[error("MCAP: time t = {0} s cannot be a log time (must be finite and >= 0)")]
    Time(f64),
    /// Writing the MCAP trace failed.
    #[error("MCAP: {0}")]
    Mcap(Box<mcap::McapError>),
    /// The live view's server failed (`what`: binding the port, accepting, the handshake).
    #[error("live view: {what}: {source}")]
    Live {
        /// What it was doing, e.g. `binding 127.0.0.1:8765`.
        what: String,
        /// Operating-system or WebSocket error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Stopped by Ctrl-C or SIGTERM ([`crate::interrupt`]); nothing was written.
    #[error("interrupted: nothing written")]
    Interrupted,
    /// `--strict` (or `output.strict`) and some motor exceeds a limit; the outputs are written.
    #[error("limits exceeded (strict): {worst}{}", if *.more > 0 { format!(" (and {} more)", .more) } else { String::new() })]
    LimitsExceeded {
        /// The first violation, with the section it is from.
        worst: String,
        /// How many more there are.
        more: usize,
    },
}

// Boxed: the scheduler's and the simulator's errors carry states and samples, and would make
// every `Result<_, CliError>` large.
impl From<ScheduleError> for CliError {
    fn from(e: ScheduleError) -> Self {
        CliError::Schedule(Box::new(e))
    }
}

impl From<SweepError> for CliError {
    fn from(e: SweepError) -> Self {
        CliError::Sweep(Box::new(e))
    }
}

impl From<TrajectoryError> for CliError {
    fn from(e: TrajectoryError) -> Self {
        CliError::Trajectory(Box::new(e))
    }
}

impl From<DynError> for CliError {
    fn from(e: DynError) -> Self {
        CliError::Dynamics(Box::new(e))
    }
}

impl From<mcap::McapError> for CliError {
    fn from(e: mcap::McapError) -> Self {
        CliError::Mcap(Box::new(e))
    }
}

impl From<SimError> for CliError {
    fn from(e: SimError) -> Self {
        CliError::Simulation(Box::new(e))
    }
}

impl CliError {
    /// A scenario error from its origin and message.
    pub fn scenario(origin: impl Into<String>, message: impl Into<String>) -> Self {
        CliError::Scenario {
            origin: origin.into(),
            message: message.into(),
        }
    }

    /// An IO error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CliError::Io {
            path: path.into(),
            source,
        }
    }
}

/// `message`, prefixed by `prefix: ` unless it already starts with the prefix.
fn prefixed(prefix: &str, message: String) -> String {
    if message.starts_with(prefix) {
        message
    } else {
        format!("{prefix}: {message}")
    }
}

fn sim_message(e: &SimError) -> String {
    match e {
        SimError::Control(c) => format!("controller design: {c}"),
        other => prefixed("simulation", other.to_string()),
    }
}

/// What kind of failure an error is, for callers that branch on it (the Python bindings map each
/// kind to one exception class, `pmc.PmcError`'s subclasses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// A pose (or a trajectory sample) out of the robot's reach, or a limb that cannot be
    /// assembled at the given motor angles.
    UnreachablePose,
    /// A pose at (or too near) a singularity.
    SingularPose,
    /// A setting, argument or robot parameter is invalid (also a malformed scenario).
    InvalidSetting,
    /// A closed-loop simulation diverged (left the workspace, non-finite state, tracking error
    /// beyond its bound).
    Diverged,
    /// A trajectory (file or arrays) is malformed: unreadable CSV, too short, non-monotonic time,
    /// non-finite values.
    BadTrajectory,
    /// No schedule meets the cycle time and the bounds, or the optimiser failed.
    InfeasibleSchedule,
    /// `--strict` and a limit is exceeded.
    LimitsExceeded,
    /// A file could not be read or written, or an output could not be encoded.
    Io,
    /// Stopped by an interrupt (Ctrl-C, SIGTERM): nothing was written.
    Interrupted,
}

/// Errors that know their [`ErrorKind`]. Implemented here, once, for every error type of the
/// workspace.
pub trait Classify {
    /// The kind of failure.
    fn kind(&self) -> ErrorKind;
}

impl Classify for KinError {
    fn kind(&self) -> ErrorKind {
        match self {
            KinError::Unreachable { .. } | KinError::NotAssemblable { .. } => {
                ErrorKind::UnreachablePose
            }
            KinError::Singular { .. } => ErrorKind::SingularPose,
            KinError::NonFinite { .. } | KinError::Overflow { .. } => ErrorKind::InvalidSetting,
        }
    }
}

impl Classify for ParamError {
    fn kind(&self) -> ErrorKind {
        match self {
            ParamError::Io { .. } => ErrorKind::Io,
            ParamError::Toml(_) | ParamError::Invalid { .. } => ErrorKind::InvalidSetting,
        }
    }
}

impl Classify for TrajectoryError {
    fn kind(&self) -> ErrorKind {
        match self {
            TrajectoryError::Kinematics { source, .. } => source.kind(),
            // A file that cannot be read is the same failure everywhere: FileAccessError.
            TrajectoryError::Io { .. } => ErrorKind::Io,
            TrajectoryError::SampleRate { .. }
            | TrajectoryError::Invalid { .. }
            | TrajectoryError::TooManySamples { .. } => ErrorKind::InvalidSetting,
            _ => ErrorKind::BadTrajectory,
        }
    }
}

impl Classify for ScalingError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::InvalidSetting
    }
}

impl Classify for DynError {
    fn kind(&self) -> ErrorKind {
        match self {
            DynError::Kinematics(k) | DynError::AtSample { source: k, .. } => k.kind(),
            DynError::Trajectory(t) => t.kind(),
            DynError::Diverged { .. } => ErrorKind::Diverged,
            _ => ErrorKind::InvalidSetting,
        }
    }
}

impl Classify for CtrlError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::InvalidSetting
    }
}

impl Classify for ScheduleError {
    fn kind(&self) -> ErrorKind {
        match self {
            ScheduleError::Scaling(e) | ScheduleError::Table1(e) => e.kind(),
            ScheduleError::Dynamics(e) => e.kind(),
            ScheduleError::Trajectory(e) => e.kind(),
            ScheduleError::Invalid { .. }
            | ScheduleError::Unused { .. }
            | ScheduleError::Derived(_) => ErrorKind::InvalidSetting,
            ScheduleError::Path(e) => e.kind(),
            ScheduleError::Optimiser(_) | ScheduleError::Infeasible(_) => {
                ErrorKind::InfeasibleSchedule
            }
            ScheduleError::Interrupted => ErrorKind::Interrupted,
        }
    }
}

impl Classify for PathError {
    fn kind(&self) -> ErrorKind {
        match self {
            PathError::Invalid { .. }
            | PathError::NonFinite { .. }
            | PathError::Dynamics { .. } => ErrorKind::InvalidSetting,
            PathError::Infeasible { .. } | PathError::Solver { .. } => {
                ErrorKind::InfeasibleSchedule
            }
            PathError::Interrupted => ErrorKind::Interrupted,
        }
    }
}

impl Classify for SimError {
    fn kind(&self) -> ErrorKind {
        match self {
            SimError::Reference { source, .. } => source.kind(),
            SimError::Control(e) => e.kind(),
            SimError::Dynamics(e) => e.kind(),
            SimError::Invalid { .. } => ErrorKind::InvalidSetting,
            SimError::Interrupted => ErrorKind::Interrupted,
        }
    }
}

impl Classify for SweepError {
    fn kind(&self) -> ErrorKind {
        match self {
            SweepError::Interrupted => ErrorKind::Interrupted,
            SweepError::Schedule(e) => e.kind(),
            SweepError::Simulation(e) => e.kind(),
            SweepError::Cycle { source, .. } => source.kind(),
            _ => ErrorKind::InvalidSetting,
        }
    }
}

impl Classify for CliError {
    fn kind(&self) -> ErrorKind {
        match self {
            CliError::Scenario { .. } => ErrorKind::InvalidSetting,
            CliError::Robot(e) => e.kind(),
            CliError::Trajectory(e) => e.kind(),
            CliError::Dynamics(e) => e.kind(),
            CliError::Unreachable { .. } => ErrorKind::UnreachablePose,
            CliError::IllConditioned(_) => ErrorKind::SingularPose,
            CliError::Schedule(e) => e.kind(),
            CliError::Simulation(e) => e.kind(),
            CliError::Sweep(e) => e.kind(),
            CliError::LimitsExceeded { .. } => ErrorKind::LimitsExceeded,
            CliError::Interrupted => ErrorKind::Interrupted,
            CliError::Io { .. }
            | CliError::Live { .. }
            | CliError::Toml(_)
            | CliError::Json(_)
            | CliError::Time(_)
            | CliError::Mcap(_) => ErrorKind::Io,
        }
    }
}
