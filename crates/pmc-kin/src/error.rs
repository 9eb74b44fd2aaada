//! Error types of `pmc-kin`: every failure names what went wrong and where.

use thiserror::Error;

/// A robot-parameter file or value is wrong.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParamError {
    /// The TOML does not parse or does not match the schema (unknown key, missing key, wrong type);
    /// the message is the TOML reader's, which names the key and the line.
    #[error("robot parameters: {0}")]
    Toml(String),
    /// A value is out of its admissible range.
    #[error("robot parameters: {key} = {value} {reason}")]
    Invalid {
        /// Dotted key, e.g. `limb[2].arm.mass`.
        key: String,
        /// The offending value as written.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The file could not be read.
    #[error("robot parameters: cannot read {path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// Operating-system message.
        message: String,
    },
}

/// Which kind of singularity a pose is at (or too near to).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Singularity {
    /// Arm and forearm aligned (`beta_i` = 0 or pi): the edge of the limb's workspace, where the
    /// inverse Jacobian loses rank.
    Boundary,
    /// Forearm horizontal in its limb plane: the motors cannot resist a vertical force, the
    /// Jacobian `d Psi / d x` loses rank.
    Parallel,
}

impl std::fmt::Display for Singularity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Singularity::Boundary => write!(f, "arm and forearm aligned, workspace boundary"),
            Singularity::Parallel => write!(f, "forearm horizontal, parallel singularity"),
        }
    }
}

/// Kinematics failed at a pose or at a set of motor angles.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KinError {
    /// The collar of a limb is out of reach: `k_i` outside `(|r - l|, r + l)`.
    #[error("limb {limb}: pose [x, y, z, phi] = {pose:?} is unreachable: k = {k:.6} m is outside ({k_min:.6}, {k_max:.6}) m")]
    Unreachable {
        /// Limb (1 or 2).
        limb: usize,
        /// The pose `[x_c, y_c, z_c, phi]` (m, rad).
        pose: [f64; 4],
        /// Distance from the drive axis to the collar (m).
        k: f64,
        /// `|r - l|` (m).
        k_min: f64,
        /// `r + l` (m).
        k_max: f64,
    },
    /// The pose is at or too near a singularity.
    #[error("limb {limb}: pose [x, y, z, phi] = {pose:?} is singular ({kind})")]
    Singular {
        /// Limb (1 or 2).
        limb: usize,
        /// The pose (m, rad).
        pose: [f64; 4],
        /// Which singularity.
        kind: Singularity,
    },
    /// No pose of the robot's assembly mode has these motor angles.
    #[error("limb {limb}: motor angles {psi:?} rad cannot be assembled in the robot's assembly mode: {reason}")]
    NotAssemblable {
        /// Limb (1 or 2).
        limb: usize,
        /// The motor angles `[psi_1L, psi_1R, psi_2L, psi_2R]` (rad).
        psi: [f64; 4],
        /// Why.
        reason: &'static str,
    },
    /// An input is NaN or infinite.
    #[error("{what} is not finite: {values:?}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Its values.
        values: [f64; 4],
    },
    /// Finite inputs whose result overflows (or loses all precision) in floating point: a pose
    /// or rate too large by orders of magnitude.
    #[error("{what} is not finite (overflow) at {at:?}")]
    Overflow {
        /// Which result.
        what: &'static str,
        /// The input: the pose `[x, y, z, phi]` (m, rad), or the motor angles (rad) for forward
        /// kinematics.
        at: [f64; 4],
    },
}

/// A trajectory (time samples with values) is malformed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TrajectoryError {
    /// Fewer than two samples.
    #[error("trajectory: needs at least 2 samples, got {0}")]
    TooShort(usize),
    /// More samples than [`crate::trajectory::MAX_SAMPLES`]: refused before anything is
    /// allocated.
    #[error("trajectory: {key} = {requested} asks for more than the limit of {max} samples (about 100 bytes each per trajectory, several trajectories per run)")]
    TooManySamples {
        /// The setting or argument that asks for them (e.g. `samples`).
        key: &'static str,
        /// What it asks for.
        requested: usize,
        /// The limit.
        max: usize,
    },
    /// Arrays of different lengths.
    #[error("trajectory: {what} has {got} samples but t has {expected}")]
    LengthMismatch {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length of `t`.
        expected: usize,
    },
    /// Time does not increase strictly.
    #[error(
        "trajectory: time is not strictly increasing at sample {index}: t = {t} s after {t_prev} s"
    )]
    NonMonotonicTime {
        /// Sample index (0-based).
        index: usize,
        /// Previous time (s).
        t_prev: f64,
        /// This time (s).
        t: f64,
    },
    /// A NaN or infinite value.
    #[error("trajectory: {what} at sample {index} is not finite")]
    NonFinite {
        /// Which field.
        what: &'static str,
        /// Sample index (0-based).
        index: usize,
    },
    /// A resampling rate that is not positive and finite, or that would make too many samples.
    #[error("trajectory: sample rate {rate} Hz over {period} s must be positive and give at most {max_samples} samples")]
    SampleRate {
        /// The rate asked for (Hz).
        rate: f64,
        /// The duration to sample (s).
        period: f64,
        /// The largest number of samples allowed.
        max_samples: usize,
    },
    /// A path-speed profile is malformed.
    #[error("speed profile: knot {index}: {reason}")]
    Profile {
        /// Knot index (0-based).
        index: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A CSV line is malformed.
    #[error("{path}: line {line}: {message}")]
    Csv {
        /// File path (or `<string>`).
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// File path.
        path: String,
        /// Operating-system message.
        message: String,
    },
    /// A kinematic failure at a sample.
    #[error("trajectory sample {index} (t = {t} s): {source}")]
    Kinematics {
        /// Sample index.
        index: usize,
        /// Time (s).
        t: f64,
        /// The kinematic error.
        #[source]
        source: KinError,
    },
    /// Parameters of a generated trajectory are invalid.
    #[error("trajectory: {key} = {} {reason}", short(*value))]
    Invalid {
        /// Which parameter.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}

/// A value for a message: as written for moderate magnitudes (`0`, `-0.1`, `2.5`), in
/// exponent form for extreme ones (`1e300`, not 301 digits).
pub fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        x.to_string()
    } else {
        format!("{x:e}")
    }
}
