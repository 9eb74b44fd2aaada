//! Velocity scheduling at fixed cycle time: keep the path and the cycle time, move time along the
//! path so that the motors' torque peaks drop (`docs/theory.md`, *Time scaling* and *Re-timing as
//! a path-parameter problem*).
//!
//! The pure time scaling (`C_t`, the new clock, the chain-rule retiming) is kinematics and lives
//! in [`pmc_kin::timescale`]; this module adds what needs the dynamics: finding the critical
//! points, tuning and optimising the Gaussian regions, and the optimal re-timing that bounds them
//! all. Four methods:
//! - [`Method::Table1`]: the paper's Table 1 (`t_i/T`, `A_i`, `B_i/T`);
//! - [`Method::Auto`]: regions from the critical points, no hand tuning (rule in [`auto_regions`]);
//! - [`Method::Optimized`]: the regions' `(t_i, A_i, B_i)` optimised by Nelder-Mead (argmin) to
//!   minimise the largest peak-torque ratio `max_m max_t |tau_m| / tau_peak`, from `auto`
//!   ([`optimized`]);
//! - [`Method::Optimal`]: the lowest peak-torque ratio over all monotone re-parameterisations of
//!   the path with the same cycle time ([`optimal`]).

pub mod optimal;
pub mod optimized;
pub mod peaks;
pub mod retiming;
pub mod smooth;

use serde::{Deserialize, Serialize};

use pmc_dyn::{
    highest_frequency, DynError, Dynamics, FrequencyLimit, Limit, MotorCheck, SearchStart,
};
use pmc_kin::motion::{resample, resample_with_clock};
use pmc_kin::timescale::{self, table1_regions, GaussianRegion, ScalingError, TimeScaling};
use pmc_kin::{
    AdeptCycle, CartesianTrajectory, JointTrajectory, Joints, Motion, Motor, TrajectoryError,
};

use peaks::{find_peaks, time_at, width_at, Peak};
pub use retiming::{Retiming, ScheduledMotion, SplineClock};

use crate::path::PathError;

/// A scheduling computation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ScheduleError {
    /// The scaling function is invalid.
    #[error(transparent)]
    Scaling(#[from] ScalingError),
    /// The `table1` override's rows `[t_i/T, A_i, B_i/T]` give an invalid scaling function.
    #[error("schedule.table1: {0}")]
    Table1(ScalingError),
    /// The dynamics failed (an unreachable pose, ...).
    #[error(transparent)]
    Dynamics(#[from] DynError),
    /// The trajectory is malformed.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A setting is invalid.
    #[error("schedule: {key} = {} {reason}", pmc_kin::error::short(*value))]
    Invalid {
        /// Which setting.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// The path-dynamics core failed: infeasible limits (where), a solver (which, status), bad
    /// path data (which sample).
    #[error("schedule: {0}")]
    Path(PathError),
    /// The optimiser failed.
    #[error("schedule: optimiser failed: {0}")]
    Optimiser(String),
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("schedule: interrupted")]
    Interrupted,
    /// A setting that the chosen method does not use ([`ScheduleSettings::check_used`]).
    #[error("schedule: {key} = {value} is a setting of {used_by}, not of method {method}: leave it out, or choose {used_by}")]
    Unused {
        /// The key (`smooth.torque_rate_limit`).
        key: &'static str,
        /// Its value as written.
        value: String,
        /// The method chosen.
        method: Method,
        /// The method(s) that use it (`method smooth`).
        used_by: &'static str,
    },
    /// A bound derived from a default that cannot be met or used (a zero torque-rate bound on a
    /// path at rest); the message says what it was derived from and what to set instead.
    #[error("schedule: {0}")]
    Derived(String),
    /// Bounds that no re-timing within the cycle time can keep, in the user's terms.
    #[error("schedule: infeasible: {0}")]
    Infeasible(String),
}

impl From<PathError> for ScheduleError {
    fn from(e: PathError) -> Self {
        match e {
            PathError::Interrupted => ScheduleError::Interrupted,
            e => ScheduleError::Path(e),
        }
    }
}

/// `Err(Interrupted)` once a stop has been asked for ([`pmc_kin::interrupt::request`]): polled
/// by every long loop of the scheduler.
pub(crate) fn check_interrupt() -> Result<(), ScheduleError> {
    if pmc_kin::interrupt::requested() {
        Err(ScheduleError::Interrupted)
    } else {
        Ok(())
    }
}

/// Which scheduling method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// No scheduling (the trajectory as given).
    None,
    /// The paper's Table 1.
    Table1,
    /// From the critical points.
    Auto,
    /// Gaussian regions optimised from `auto`.
    Optimized,
    /// The optimal re-timing.
    Optimal,
    /// The smooth re-timing: the lowest peak torque over smooth re-timings (a B-spline of
    /// `s_dot^2`), optionally within a torque-rate or jerk bound ([`smooth`]).
    Smooth,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Method::None),
            "table1" => Ok(Method::Table1),
            "auto" => Ok(Method::Auto),
            "optimized" => Ok(Method::Optimized),
            "optimal" => Ok(Method::Optimal),
            "smooth" => Ok(Method::Smooth),
            _ => Err(format!(
                "unknown schedule method `{s}` (expected none, table1, auto, optimized, optimal or smooth)"
            )),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            Method::None => "none",
            Method::Table1 => "table1",
            Method::Auto => "auto",
            Method::Optimized => "optimized",
            Method::Optimal => "optimal",
            Method::Smooth => "smooth",
        };
        f.write_str(s)
    }
}

/// The curve whose peaks are the critical points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Signal {
    /// Motor torque magnitude `|tau_m|`.
    Torque,
    /// Motor acceleration magnitude `|psi_dd_m|` (the paper's choice).
    Acceleration,
}

/// Default prominence floor of a critical point, as a fraction of the peak-to-peak range of its
/// motor's curve ([`critical_points`]).
pub const DEFAULT_MIN_PROMINENCE: f64 = 0.01;

/// Largest `auto_gain`: `A_i = auto_gain (sqrt(peak/RMS) - 1)`; the default is 1.5.
pub const MAX_AUTO_GAIN: f64 = 100.0;

/// Largest `auto_width`: `B_i = auto_width w_i` with the peak's width `w_i` at most the cycle
/// time, so that `B_i` stays within [`timescale::MAX_WIDTH_CYCLES`] cycle times.
pub const MAX_AUTO_WIDTH: f64 = timescale::MAX_WIDTH_CYCLES;

/// Largest `max_iterations` of the Nelder-Mead optimisation (the default is 400).
pub const MAX_OPTIMIZER_ITERATIONS: u64 = 1_000_000;

/// The scaling function of a `table1` override: rows `[t_i/T, A_i, B_i/T]` at cycle time
/// `period` (s); an invalid row is a [`ScheduleError::Table1`].
fn table1_scaling(
    rows: &[[f64; 3]],
    period: f64,
    periodic: bool,
) -> Result<TimeScaling, ScheduleError> {
    let regions = rows
        .iter()
        .map(|r| GaussianRegion {
            t_i: r[0] * period,
            a_i: r[1],
            b_i: r[2] * period,
        })
        .collect();
    TimeScaling::new(period, regions, periodic).map_err(ScheduleError::Table1)
}

/// Default rate (Hz) of the as-run evaluation: the closed-loop simulator's default controller
/// rate.
pub const DEFAULT_SAMPLE_RATE: f64 = 10_000.0;

/// Settings of the scheduler.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduleSettings {
    /// The method.
    pub method: Method,
    /// Wrap the Gaussians around the cycle (periodic `C_t`); `false` is eq. (1) literally.
    pub periodic: bool,
    /// Curve for the critical points (`auto`, and the start of `optimized`).
    pub signal: Signal,
    /// `auto`: `A_i = auto_gain (sqrt(peak/RMS) - 1)`.
    pub auto_gain: f64,
    /// `auto`: `B_i = auto_width` times the peak's width at the RMS level.
    pub auto_width: f64,
    /// `auto`: a peak is critical if it reaches this fraction of the curve's highest peak (over
    /// all motors) and stands above the motor's RMS.
    pub critical_fraction: f64,
    /// `auto`: a peak counts only if its prominence is at least this fraction of the
    /// peak-to-peak range of its motor's curve (`P_k >= min_prominence (max y_m - min y_m)`,
    /// see [`critical_points`]): lower peaks are noise, whatever the sampling density.
    pub min_prominence: f64,
    /// `optimized`: maximum Nelder-Mead iterations.
    pub max_iterations: u64,
    /// `optimal`: bisection iterations on the torque bound.
    pub bisection_iterations: u32,
    /// `optimal`: no part of the path runs more than this many times faster than its original
    /// timing (`C_t >= 1 / max_speedup`). At a rest point of the path (the pick and place poses
    /// of a cycle) the torque does not depend on the path speed, and without a cap the optimum
    /// passes it ever faster as the grid is refined.
    pub max_speedup: f64,
    /// `table1` override: `(t_i/T, A_i, B_i/T)` triples (default: the paper's Table 1).
    pub table1: Option<Vec<[f64; 3]>>,
    /// `smooth`: the B-spline, its collocation and the rate bounds.
    pub smooth: smooth::SmoothSettings,
    /// Rate (Hz) at which the scheduled motion is evaluated and returned: uniform in the new
    /// clock, the controller's rate. Every figure of a schedule is measured on this grid.
    pub sample_rate: f64,
}

impl Default for ScheduleSettings {
    fn default() -> Self {
        ScheduleSettings {
            method: Method::Auto,
            periodic: true,
            signal: Signal::Torque,
            auto_gain: 1.5,
            auto_width: 1.5,
            critical_fraction: 0.8,
            min_prominence: DEFAULT_MIN_PROMINENCE,
            max_iterations: 400,
            bisection_iterations: 40,
            max_speedup: 10.0,
            table1: None,
            smooth: smooth::SmoothSettings::default(),
            sample_rate: DEFAULT_SAMPLE_RATE,
        }
    }
}

/// Which methods use which setting (beyond `method` and `sample_rate`, which all use): the
/// table of [`ScheduleSettings::check_used`] and [`ScheduleSettings::for_method`].
fn used_by(key: &str) -> (&'static [Method], &'static str) {
    use Method::*;
    match key {
        "periodic" => (
            &[Table1, Auto, Optimized],
            "methods table1, auto and optimized",
        ),
        "signal" | "auto_gain" | "auto_width" | "critical_fraction" | "min_prominence" => {
            (&[Auto, Optimized], "methods auto and optimized")
        }
        "max_iterations" => (&[Optimized], "method optimized"),
        "bisection_iterations" | "max_speedup" => (&[Optimal], "method optimal"),
        "table1" => (&[Table1], "method table1"),
        "smooth" => (&[Smooth], "method smooth"),
        _ => (
            &[None, Table1, Auto, Optimized, Optimal, Smooth],
            "every method",
        ),
    }
}

impl ScheduleSettings {
    /// The settings that differ from their defaults, each `(key, value as written)`; the keys of
    /// `smooth` one by one (`smooth.torque_rate_limit`).
    fn changed(&self) -> Vec<(&'static str, String)> {
        let d = ScheduleSettings::default();
        let mut out: Vec<(&'static str, String)> = Vec::new();
        macro_rules! cmp {
            ($($f:ident),*) => {$(
                if self.$f != d.$f {
                    out.push((stringify!($f), format!("{:?}", self.$f)));
                }
            )*};
        }
        cmp!(
            periodic,
            signal,
            auto_gain,
            auto_width,
            critical_fraction,
            min_prominence,
            max_iterations,
            bisection_iterations,
            max_speedup,
            table1
        );
        let (s, ds) = (&self.smooth, &d.smooth);
        macro_rules! cmp_smooth {
            ($($f:ident),*) => {$(
                if s.$f != ds.$f {
                    out.push((concat!("smooth.", stringify!($f)), format!("{:?}", s.$f)));
                }
            )*};
        }
        cmp_smooth!(
            objective,
            knots,
            collocation,
            torque_rate_limit,
            relative_torque_rate_limit,
            jerk_limit,
            speed_limit,
            rms_torque_limit,
            max_iterations,
            min_beta,
            rate_tolerance,
            dense_factor,
            warm_start,
            refine
        );
        out
    }

    /// The one check that every setting given is one the chosen method uses: a setting left at
    /// its default passes whatever the method, one set otherwise (e.g.
    /// `smooth.torque_rate_limit` with method `auto`) is an [`ScheduleError::Unused`] error
    /// naming the method that would use it. Called where a user's settings enter (the
    /// scenario's schedule stage, the Python settings), not by [`schedule`] itself, which the
    /// comparisons, sweeps and max-frequency searches call with a method of their own.
    pub fn check_used(&self) -> Result<(), ScheduleError> {
        for (key, value) in self.changed() {
            let top = key.split('.').next().unwrap_or(key);
            let (methods, names) = used_by(top);
            if !methods.contains(&self.method) {
                let value = value
                    .strip_prefix("Some(")
                    .and_then(|v| v.strip_suffix(')'))
                    .map_or(value.clone(), str::to_string);
                return Err(ScheduleError::Unused {
                    key,
                    value: value.to_lowercase(),
                    method: self.method,
                    used_by: names,
                });
            }
        }
        Ok(())
    }

    /// These settings with `method`, every setting that `method` does not use back at its
    /// default (for a comparison of methods on one set of settings, `pmc schedule --all`).
    pub fn for_method(&self, method: Method) -> ScheduleSettings {
        let d = ScheduleSettings::default();
        let mut out = ScheduleSettings {
            method,
            ..self.clone()
        };
        macro_rules! reset_unused {
            ($($f:ident),*) => {$(
                if !used_by(stringify!($f)).0.contains(&method) {
                    out.$f = d.$f.clone();
                }
            )*};
        }
        reset_unused!(
            periodic,
            signal,
            auto_gain,
            auto_width,
            critical_fraction,
            min_prominence,
            max_iterations,
            bisection_iterations,
            max_speedup,
            table1,
            smooth
        );
        out
    }

    /// Checks every setting (the smooth re-timing's too), naming the first invalid one: the
    /// one place these rules live ([`schedule`] calls it; the scenario adds the key path).
    pub fn validate(&self) -> Result<(), ScheduleError> {
        self.smooth.validate()?;
        first_invalid(&self.rule_checks())?;
        // The `table1` rows, by the one validator of every source of regions
        // (`TimeScaling::new`, which names the region at fault), at T = 1: the rows are in
        // units of the cycle time, and the checks scale with it.
        if let Some(rows) = &self.table1 {
            table1_scaling(rows, 1.0, self.periodic)?;
        }
        first_invalid(&self.search_checks())
    }

    /// The `auto` rule's gain and width, and the optimiser's iterations: `(key, value, valid,
    /// reason)`.
    fn rule_checks(&self) -> [Check; 3] {
        let s = self;
        [
            (
                "auto_gain",
                s.auto_gain,
                s.auto_gain >= 0.0 && s.auto_gain <= MAX_AUTO_GAIN,
                "must be non-negative and at most 100 (A_i = auto_gain (sqrt(peak/RMS) - 1))",
            ),
            (
                "auto_width",
                s.auto_width,
                s.auto_width > 0.0 && s.auto_width <= MAX_AUTO_WIDTH,
                "must be positive and at most 10 (B_i = auto_width times the peak's width, at most 10 cycle times)",
            ),
            (
                "max_iterations",
                s.max_iterations as f64,
                s.max_iterations <= MAX_OPTIMIZER_ITERATIONS,
                "must be at most 1e6",
            ),
        ]
    }

    /// The critical points' thresholds, the sample rate and the frequency searches' bounds:
    /// `(key, value, valid, reason)`.
    fn search_checks(&self) -> [Check; 5] {
        let s = self;
        [
            (
                "critical_fraction",
                s.critical_fraction,
                s.critical_fraction >= 0.0 && s.critical_fraction <= 1.0,
                "must be in [0, 1]",
            ),
            (
                "min_prominence",
                s.min_prominence,
                s.min_prominence >= 0.0 && s.min_prominence <= 1.0,
                "must be in [0, 1]",
            ),
            (
                "sample_rate",
                s.sample_rate,
                s.sample_rate.is_finite() && s.sample_rate > 0.0,
                "must be positive and finite (Hz)",
            ),
            (
                "max_speedup",
                s.max_speedup,
                s.max_speedup.is_finite() && s.max_speedup > 1.0,
                "must be finite and above 1",
            ),
            (
                "bisection_iterations",
                s.bisection_iterations as f64,
                s.bisection_iterations != 0 && s.bisection_iterations <= 200,
                "must be in 1..=200",
            ),
        ]
    }
}

/// One setting's check: its key, its value, whether it is valid, and why not.
type Check = (&'static str, f64, bool, &'static str);

/// The first failed check of `checks`, in order, as [`ScheduleError::Invalid`].
fn first_invalid(checks: &[Check]) -> Result<(), ScheduleError> {
    match checks.iter().find(|c| !c.2) {
        Some(&(key, value, _, reason)) => Err(ScheduleError::Invalid { key, value, reason }),
        None => Ok(()),
    }
}

/// Effort of a trajectory: per motor (1L, 1R, 2L, 2R).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    /// Peak `|tau|` (N m).
    pub peak_torque: [f64; 4],
    /// RMS torque (N m).
    pub rms_torque: [f64; 4],
    /// Peak `|psi_dd|` (rad/s^2).
    pub peak_acceleration: [f64; 4],
    /// RMS acceleration (rad/s^2).
    pub rms_acceleration: [f64; 4],
    /// Peak `|psi_d|` (rad/s).
    pub peak_speed: [f64; 4],
    /// Peak motor jerk `|d psi_dd / dt|` (rad/s^3), as the drive sees it: the change of the
    /// commanded acceleration over one sample period of the trajectory.
    pub peak_jerk: [f64; 4],
    /// Peak torque rate `|d tau / dt|` (N m/s), the change of the torque over one sample period.
    pub peak_torque_rate: [f64; 4],
    /// Largest peak torque over the motors' peak rating (-).
    pub peak_torque_ratio: f64,
    /// Largest peak speed over the motors' maximum speed (-).
    pub speed_ratio: f64,
}

/// A trajectory with its motor-space motion, torques and effort.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    /// The Cartesian trajectory.
    pub cartesian: CartesianTrajectory,
    /// The motor trajectory.
    pub joint: JointTrajectory,
    /// Motor torques per sample (N m).
    pub torque: Vec<Joints>,
    /// The effort.
    pub effort: Effort,
}

/// Samples per parallel task of [`evaluate`]: a fixed size, so that the work split does not
/// depend on the number of threads.
const EVALUATE_CHUNK: usize = 1024;

/// Inverse kinematics and dynamics along a trajectory, and its effort against the motors.
pub fn evaluate(
    dynamics: &Dynamics,
    motor: &Motor,
    cartesian: CartesianTrajectory,
) -> Result<Evaluated, ScheduleError> {
    let (psi, psi_d, psi_dd, torque) = motor_motion(dynamics, &cartesian)?;
    let joint = JointTrajectory::new(cartesian.t().to_vec(), psi, psi_d, psi_dd)?;
    let effort = effort(motor, &joint, &torque);
    Ok(Evaluated {
        cartesian,
        joint,
        torque,
        effort,
    })
}

/// The motor motion `(psi, psi_d, psi_dd)` and torques per sample of a trajectory.
type MotorMotion = (Vec<Joints>, Vec<Joints>, Vec<Joints>, Vec<Joints>);

/// The motor positions, speeds, accelerations and torques at every sample of `cartesian`: one
/// inverse-kinematics pass gives both the motor motion and the configuration for the inverse
/// dynamics (no forward kinematics needed). Samples are independent: chunks of
/// [`EVALUATE_CHUNK`] samples in parallel (rayon), the same result whatever the thread count;
/// the error is the first failing sample's, as a sequential pass would report it.
fn motor_motion(
    dynamics: &Dynamics,
    cartesian: &CartesianTrajectory,
) -> Result<MotorMotion, ScheduleError> {
    use rayon::prelude::*;
    let kin = &dynamics.bodies.kin;
    let n = cartesian.len();
    let zero = Joints::zeros();
    let (mut psi, mut psi_d, mut psi_dd, mut torque) =
        (vec![zero; n], vec![zero; n], vec![zero; n], vec![zero; n]);
    let sample = |k: usize| -> Result<[Joints; 4], ScheduleError> {
        let (x, xd, xdd) = (&cartesian.x()[k], &cartesian.xd()[k], &cartesian.xdd()[k]);
        let cfg = kin
            .configuration(x)
            .map_err(|source| TrajectoryError::Kinematics {
                index: k,
                t: cartesian.t()[k],
                source,
            })?;
        let js = kin.joint_state_at(&cfg, xd, xdd);
        let tb = dynamics.inverse_dynamics_at(&cfg, &js.psi_d, &js.psi_dd);
        pmc_dyn::model::check_result("motor torques", Some(k), &tb)?;
        Ok([js.psi, js.psi_d, js.psi_dd, tb.total])
    };
    let chunks: Vec<Result<(), ScheduleError>> = psi
        .par_chunks_mut(EVALUATE_CHUNK)
        .zip(psi_d.par_chunks_mut(EVALUATE_CHUNK))
        .zip(psi_dd.par_chunks_mut(EVALUATE_CHUNK))
        .zip(torque.par_chunks_mut(EVALUATE_CHUNK))
        .enumerate()
        .map(|(c, (((q, qd), qdd), tau))| {
            for i in 0..q.len() {
                [q[i], qd[i], qdd[i], tau[i]] = sample(c * EVALUATE_CHUNK + i)?;
            }
            Ok(())
        })
        .collect();
    chunks.into_iter().collect::<Result<(), _>>()?;
    Ok((psi, psi_d, psi_dd, torque))
}

/// The effort of a motor motion with its torques, against the motors' ratings.
fn effort(motor: &Motor, joint: &JointTrajectory, torque: &[Joints]) -> Effort {
    let check = MotorCheck::new(motor, joint.t(), joint.psi_d(), torque);
    Effort {
        peak_torque: check.peak_torque,
        rms_torque: check.rms_torque,
        peak_acceleration: JointTrajectory::peak(joint.psi_dd()).into(),
        rms_acceleration: pmc_dyn::torques::rms(joint.t(), joint.psi_dd()).into(),
        peak_speed: check.peak_speed,
        peak_jerk: peak_rate(joint.t(), joint.psi_dd()),
        peak_torque_rate: peak_rate(joint.t(), torque),
        peak_torque_ratio: check
            .peak_torque_ratio
            .iter()
            .fold(0.0_f64, |m, &v| m.max(v)),
        speed_ratio: check.speed_ratio.iter().fold(0.0_f64, |m, &v| m.max(v)),
    }
}

/// The path's torque coefficients at one configuration, shared by `optimal` and `smooth`: along
/// any re-timing with `beta = s_dot^2` and `u = s_ddot` in normalised time (cycle = 1), from the
/// original motor speed `qp` (rad/s) and acceleration `qpp` (rad/s^2) over a cycle of `period`
/// seconds, `tau = a u + b beta + c` with `a = I qp / T`, `b = I qpp + C(q, qp) qp` and `c` the
/// gravity and external-wrench torque (N m; friction apart).
pub(crate) fn torque_coefficients(
    dynamics: &Dynamics,
    cfg: &pmc_kin::Configuration,
    qp: &Joints,
    qpp: &Joints,
    period: f64,
) -> (Joints, Joints, Joints) {
    let tb = dynamics.inverse_dynamics_at(cfg, qp, qpp);
    (
        dynamics.mass_matrix_at(cfg) * qp / period,
        tb.inertial + tb.velocity_product,
        tb.gravity + tb.external,
    )
}

/// Largest `|y_{k+1} - y_k| / (t_{k+1} - t_k)` per motor.
fn peak_rate(t: &[f64], y: &[Joints]) -> [f64; 4] {
    let mut peak = Joints::zeros();
    for k in 1..t.len() {
        let r = (y[k] - y[k - 1]).abs() / (t[k] - t[k - 1]);
        peak = peak.sup(&r);
    }
    peak.into()
}

/// A critical point: a peak of one motor's curve, standing above that curve's RMS.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticalPoint {
    /// Time of the peak (s).
    pub t: f64,
    /// Motor (0-3); after merging, the one with the highest peak.
    pub motor: usize,
    /// Peak value (N m or rad/s^2).
    pub height: f64,
    /// The motor curve's RMS (same unit).
    pub rms: f64,
    /// Prominence (same unit).
    pub prominence: f64,
    /// Where the peak crosses the RMS level, left and right (s).
    pub span: [f64; 2],
}

/// The critical points of per-motor curves `curves[m][k]` at times `t`: peaks (scipy
/// `find_peaks` semantics) that are prominent, higher than the motor's RMS and at least
/// `fraction` of the highest prominent peak over all motors; widths at the RMS level (scipy
/// `peak_widths` semantics, bounded by the peak's bases). Peaks of different motors that
/// coincide (centres closer than half the smaller span) are merged into the highest.
///
/// Prominent: with `y_m` motor `m`'s curve and `P_k` the prominence of its peak `k` (its height
/// above the higher of the lowest points between it and the nearest higher samples either
/// side), `P_k >= min_prominence (max y_m - min y_m)`. The floor is relative to the curve's own
/// range, so it depends neither on the units nor on the sampling: a finer sampling of the same
/// motion finds the same peaks. Rounding does not: a positions-only CSV, differentiated through
/// the spline, has a local maximum of the torques every few samples where they are nearly flat
/// once the sampling is fine, each a "peak" of scipy's `find_peaks` with a prominence of the
/// noise's size, and each narrow enough to make a region with a steep `C_t`. With the default
/// 1 %, on the Adept cycle at 1 Hz the floor is 3e-3 N m, the spline's noise at 100,001 samples
/// 2e-6 N m, and the floor changes nothing at 1001 samples (`tests/schedule.rs`). A real peak
/// with noise on it keeps its prominence (that of its highest sample); `min_prominence = 0`
/// keeps every peak.
pub fn critical_points(
    t: &[f64],
    curves: &[Vec<f64>; 4],
    fraction: f64,
    min_prominence: f64,
) -> Vec<CriticalPoint> {
    let peaks = prominent_peaks(curves, min_prominence);
    let mut all = candidates(t, curves, &peaks, fraction);
    all.sort_by(|a, b| a.t.total_cmp(&b.t));
    merge_coincident(all)
}

/// Each curve's peaks whose prominence is at least `min_prominence` of the curve's range.
fn prominent_peaks(curves: &[Vec<f64>; 4], min_prominence: f64) -> Vec<Vec<Peak>> {
    curves
        .iter()
        .map(|c| {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            let floor = min_prominence * (hi - lo);
            let mut p = find_peaks(c);
            p.retain(|p| p.prominence >= floor);
            p
        })
        .collect()
}

/// The critical points of every motor, motor by motor: its `peaks` above its curve's RMS and
/// at least `fraction` of the highest over all motors, with their spans at the RMS level.
fn candidates(
    t: &[f64],
    curves: &[Vec<f64>; 4],
    peaks: &[Vec<Peak>],
    fraction: f64,
) -> Vec<CriticalPoint> {
    let mut all = Vec::new();
    let top = peaks.iter().flatten().fold(0.0_f64, |m, p| m.max(p.height));
    for (motor, (x, peaks)) in curves.iter().zip(peaks).enumerate() {
        let xs: Vec<Joints> = x.iter().map(|&v| Joints::new(v, 0.0, 0.0, 0.0)).collect();
        let rms = pmc_dyn::torques::rms(t, &xs)[0];
        for &p in peaks {
            if p.height <= rms || p.height < fraction * top {
                continue;
            }
            let (l, r) = width_at(x, &p, rms);
            all.push(CriticalPoint {
                t: t[p.index],
                motor,
                height: p.height,
                rms,
                prominence: p.prominence,
                span: [time_at(t, l), time_at(t, r)],
            });
        }
    }
    all
}

/// Critical points sorted by time, those that coincide with the previous one (centres closer
/// than half the smaller span) merged into it: the union of the spans, the point of the higher
/// peak-to-RMS ratio.
fn merge_coincident(all: Vec<CriticalPoint>) -> Vec<CriticalPoint> {
    let mut merged: Vec<CriticalPoint> = Vec::new();
    for c in all {
        if let Some(last) = merged.last_mut() {
            let half = 0.5 * (c.span[1] - c.span[0]).min(last.span[1] - last.span[0]);
            if (c.t - last.t).abs() < half {
                let span = [last.span[0].min(c.span[0]), last.span[1].max(c.span[1])];
                if c.height / c.rms > last.height / last.rms {
                    *last = c;
                }
                last.span = span;
                continue;
            }
        }
        merged.push(c);
    }
    merged
}

/// The `auto` rule: one region per critical point, centred on it, with
/// `A_i = gain (sqrt(peak/RMS) - 1)` (slowing by `1 + A` cuts an inertial peak by about
/// `(1 + A)^2`, which brings it to the RMS level for gain 1, before the normalisation of eq. 2
/// speeds the rest up) and `B_i = width_factor w_i`, `w_i` the peak's width at the RMS level
/// (the paper's "width of the peak evaluated at the RMS value").
///
/// The defaults (`gain` 1.5, `width_factor` 1.5, critical points within 80 % of the highest peak)
/// were chosen on the default robot's Adept cycle at 1 Hz by a coarse scan
/// (gain 0.5-2.5, width 0.5-2.5, fraction 0.5/0.8); narrower regions (`width_factor` <= 1) make
/// the peaks worse: the steep flanks of `C_t` add `-x_dot C_t_dot / C_t^3` to the accelerations.
pub fn auto_regions(points: &[CriticalPoint], gain: f64, width_factor: f64) -> Vec<GaussianRegion> {
    points
        .iter()
        .map(|c| GaussianRegion {
            t_i: c.t,
            a_i: gain * ((c.height / c.rms).sqrt() - 1.0),
            b_i: width_factor * (c.span[1] - c.span[0]),
        })
        .collect()
}

/// Result of scheduling a trajectory. `before` and `after` are both evaluated as run: uniform in
/// time at `settings.sample_rate` (the controller's rate), the motion exact at every sample (no
/// interpolation of the scheduler's own samples), and at the same instants, so that they compare
/// sample by sample in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// The method used.
    pub method: Method,
    /// The trajectory that was scheduled (its path and original timing).
    pub path: CartesianTrajectory,
    /// The re-timing, exact in continuous time.
    pub retiming: Retiming,
    /// The Gaussian regions (empty for `none` and `optimal`).
    pub regions: Vec<GaussianRegion>,
    /// The critical points found on the original trajectory.
    pub critical_points: Vec<CriticalPoint>,
    /// Original time `tau` (s) of every sample of `after`.
    pub t_original: Vec<f64>,
    /// `C_t = dt/dtau` (-) at every sample of `after`: above 1 where the motion is slowed.
    pub c_t: Vec<f64>,
    /// The original trajectory, as run (uniform at the sample rate).
    pub before: Evaluated,
    /// The retimed trajectory, as run (uniform at the sample rate).
    pub after: Evaluated,
    /// For `optimal`: the optimal torque bound on its grid, as a fraction of the motors' peak
    /// torque (a grid figure: `after.effort.peak_torque_ratio` is what the motors see).
    pub optimal_bound: Option<f64>,
    /// For `smooth`: each rate bound (torque rate, jerk) against the motion's rate as run
    /// (`met` is false where the re-timing could not keep it, e.g. on a coarse path); empty
    /// for the other methods and without a bound.
    pub rate_bounds: Vec<RateBoundCheck>,
}

/// The rate that `smooth` bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateBound {
    /// The motors' torque rate `|d tau_m / dt|` (N m/s).
    TorqueRate,
    /// The motors' jerk `|d Psi_ddot_m / dt|` (rad/s^3).
    Jerk,
}

impl RateBound {
    /// Its name in messages: `torque rate` or `jerk`.
    pub fn name(self) -> &'static str {
        match self {
            RateBound::TorqueRate => "torque rate",
            RateBound::Jerk => "jerk",
        }
    }

    /// Unit of the limit and the value: `N m/s` or `rad/s^3`.
    pub fn unit(self) -> &'static str {
        match self {
            RateBound::TorqueRate => "N m/s",
            RateBound::Jerk => "rad/s^3",
        }
    }
}

/// A rate bound of `smooth` against the scheduled motion's peak rate as run (worst motor, per
/// sample period at the sample rate).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RateBoundCheck {
    /// The rate bounded.
    pub bound: RateBound,
    /// The bound (N m/s or rad/s^3): the one set, or the default relative one in N m/s.
    pub limit: f64,
    /// The peak rate as run (N m/s or rad/s^3).
    pub as_run: f64,
    /// `as_run / limit` (-).
    pub ratio: f64,
    /// The relative tolerance within which the bound counts as met: the smooth settings'
    /// `rate_tolerance` (-).
    pub tolerance: f64,
    /// `ratio <= 1 + tolerance`: the one rule for "met", in the JSON, the text and `--strict`.
    pub met: bool,
}

impl RateBoundCheck {
    /// The check of `as_run` against `limit` within `tolerance` (relative).
    pub fn new(bound: RateBound, limit: f64, as_run: f64, tolerance: f64) -> Self {
        let ratio = as_run / limit;
        RateBoundCheck {
            bound,
            limit,
            as_run,
            ratio,
            tolerance,
            met: ratio <= 1.0 + tolerance,
        }
    }
}

impl std::fmt::Display for RateBoundCheck {
    /// E.g. `torque rate 1299.8 N m/s as run, 100.3 % of its bound 1295.4 N m/s: met (within
    /// 1 %)` or `... 4653.2 % of its bound 23.3 N m/s: NOT MET (tolerance 1 %)`; a jerk in
    /// `{:.3e}`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = self.bound.unit();
        let value = |v: f64| match self.bound {
            RateBound::TorqueRate => format!("{v:.1}"),
            RateBound::Jerk => format!("{v:.3e}"),
        };
        let tolerance = 100.0 * self.tolerance;
        write!(
            f,
            "{} {} {unit} as run, {:.1} % of its bound {} {unit}: {}",
            self.bound.name(),
            value(self.as_run),
            100.0 * self.ratio,
            value(self.limit),
            if self.met {
                format!("met (within {tolerance} %)")
            } else {
                format!("NOT MET (tolerance {tolerance} %)")
            }
        )
    }
}

impl Schedule {
    /// The scheduled motion in continuous time: what a controller at any rate should sample.
    pub fn motion(&self) -> ScheduledMotion<'_> {
        ScheduledMotion {
            path: &self.path,
            retiming: &self.retiming,
        }
    }
    /// The cycle time before (s).
    pub fn cycle_time(&self) -> f64 {
        self.before.cartesian.duration()
    }
    /// The cycle time after (s).
    pub fn scheduled_cycle_time(&self) -> f64 {
        self.after.cartesian.duration()
    }
    /// Relative cut of the worst motor's peak torque, `1 - max_m after / max_m before` (-);
    /// `None` for a motionless cycle ([`relative_cut`]).
    pub fn peak_torque_reduction(&self) -> Option<f64> {
        relative_cut(
            &self.before.effort.peak_torque,
            &self.after.effort.peak_torque,
        )
    }
    /// Relative cut of the worst motor's peak acceleration (-); `None` for a motionless
    /// cycle.
    pub fn peak_acceleration_reduction(&self) -> Option<f64> {
        relative_cut(
            &self.before.effort.peak_acceleration,
            &self.after.effort.peak_acceleration,
        )
    }
}

/// The relative cut `1 - max_m after / max_m before` of the worst motor's peak (-): `None`
/// when the peak before is zero (a motionless cycle's accelerations: zero over zero, nothing
/// to cut), never NaN. The one definition the schedule, the summary and Python use.
pub fn relative_cut(before: &[f64; 4], after: &[f64; 4]) -> Option<f64> {
    let (b, a) = (max4(before), max4(after));
    (b > 0.0).then(|| 1.0 - a / b)
}

/// Why a relative cut ([`relative_cut`]) is `None`: the reason field that goes with it in the
/// summary's JSON and in Python, so that a missing cut says what it means.
pub const NOTHING_TO_CUT: &str =
    "nothing to cut: the worst motor's peak before is zero (the motion does not move it)";

/// The reason a cut is `None` ([`NOTHING_TO_CUT`]), or `None` where there is a cut.
pub fn cut_note(before: &[f64; 4], after: &[f64; 4]) -> Option<&'static str> {
    relative_cut(before, after)
        .is_none()
        .then_some(NOTHING_TO_CUT)
}

fn max4(v: &[f64; 4]) -> f64 {
    v.iter().fold(0.0_f64, |m, &x| m.max(x))
}

fn curves(ev: &Evaluated, signal: Signal) -> [Vec<f64>; 4] {
    let src: &[Joints] = match signal {
        Signal::Torque => &ev.torque,
        Signal::Acceleration => ev.joint.psi_dd(),
    };
    std::array::from_fn(|m| src.iter().map(|v| v[m].abs()).collect())
}

/// A motion evaluated as run: sampled uniformly at `rate` Hz (exact at every sample), then
/// inverse kinematics and dynamics at every sample.
pub fn evaluate_as_run(
    dynamics: &Dynamics,
    motor: &Motor,
    motion: &dyn Motion,
    rate: f64,
) -> Result<Evaluated, ScheduleError> {
    evaluate(dynamics, motor, resample(motion, rate)?)
}

/// Schedule a trajectory spanning `[0, T]` by `settings.method`.
pub fn schedule(
    dynamics: &Dynamics,
    motor: &Motor,
    traj: &CartesianTrajectory,
    settings: &ScheduleSettings,
) -> Result<Schedule, ScheduleError> {
    settings.validate()?;
    check_interrupt()?;
    if traj.t()[0] != 0.0 {
        return Err(ScalingError::Span {
            start: traj.t()[0],
            end: traj.t()[traj.len() - 1],
            period: traj.duration(),
        }
        .into());
    }
    if let Some((index, speed)) = traj.moving_open_end() {
        return Err(ScheduleError::Invalid {
            key: if index == 0 {
                "the trajectory's largest rate at t = 0 (m/s, rad/s)"
            } else {
                "the trajectory's largest rate at its end (m/s, rad/s)"
            },
            value: speed,
            reason: "is not zero and the trajectory does not close: a schedule re-times a cycle \
                     (the last sample's pose, rate and acceleration those of the first) or a \
                     move at rest at both ends",
        });
    }
    // The algorithms work on the trajectory's own samples; every reported figure is measured
    // on the motion as run.
    let input = evaluate(dynamics, motor, traj.clone())?;
    let points = critical_points(
        traj.t(),
        &curves(&input, settings.signal),
        settings.critical_fraction,
        settings.min_prominence,
    );
    let plan = Plan {
        dynamics,
        motor,
        traj,
        settings,
        input: &input,
        points: &points,
    };
    let before = || evaluate_as_run(dynamics, motor, traj, settings.sample_rate);
    // `smooth` derives its rate bound from the motion as given, as run; the other methods do
    // not need it, and it is evaluated beside their planning.
    let (planned, before) = match settings.method {
        Method::Smooth => {
            let before = before()?;
            (plan.smooth(&before)?, before)
        }
        _ => {
            let (planned, before) = rayon::join(|| plan.retiming(), before);
            (planned?, before?)
        }
    };
    plan.run(planned, before)
}

/// One `schedule` call's data: the trajectory, its evaluation on its own samples and its
/// critical points.
struct Plan<'a> {
    dynamics: &'a Dynamics,
    motor: &'a Motor,
    traj: &'a CartesianTrajectory,
    settings: &'a ScheduleSettings,
    input: &'a Evaluated,
    points: &'a [CriticalPoint],
}

/// What a method planned: the re-timing, `optimal`'s bound and the rate bounds it was given.
struct Planned {
    retiming: Retiming,
    optimal_bound: Option<f64>,
    rate_limits: Vec<(RateBound, f64)>,
}

impl Plan<'_> {
    fn scaling(&self, regions: Vec<GaussianRegion>) -> Result<Retiming, ScheduleError> {
        let (period, periodic) = (self.traj.duration(), self.settings.periodic);
        Ok(Retiming::Gaussian(TimeScaling::new(
            period, regions, periodic,
        )?))
    }

    /// The re-timing of the settings' method. For `smooth` the motion as given is evaluated as
    /// run here, for its rate bound; [`schedule`] calls [`Plan::smooth`] directly with the
    /// evaluation it makes anyway.
    fn retiming(&self) -> Result<Planned, ScheduleError> {
        let (settings, period) = (self.settings, self.traj.duration());
        let auto = || auto_regions(self.points, settings.auto_gain, settings.auto_width);
        let plain = |retiming| Planned {
            retiming,
            optimal_bound: None,
            rate_limits: Vec::new(),
        };
        Ok(match settings.method {
            Method::None => plain(self.scaling(Vec::new())?),
            Method::Table1 => plain(match &settings.table1 {
                Some(rows) => Retiming::Gaussian(table1_scaling(rows, period, settings.periodic)?),
                None => self.scaling(table1_regions(period))?,
            }),
            Method::Auto => plain(self.scaling(auto())?),
            Method::Optimized => plain(self.optimized(auto())?),
            Method::Optimal => {
                let result = optimal::optimal_retiming(
                    self.dynamics,
                    self.motor,
                    self.traj,
                    settings.bisection_iterations,
                    settings.max_speedup,
                )?;
                Planned {
                    retiming: Retiming::Profile(result.profile),
                    optimal_bound: Some(result.bound),
                    rate_limits: Vec::new(),
                }
            }
            Method::Smooth => {
                let rate = settings.sample_rate;
                self.smooth(&evaluate_as_run(
                    self.dynamics,
                    self.motor,
                    self.traj,
                    rate,
                )?)?
            }
        })
    }

    /// `optimized`: the regions optimised from `auto`'s (`start`). The search's cost is the peak
    /// on the trajectory's own samples; the choice between its result and its start is made on
    /// the motion as run, so that `optimized` is never worse than `auto` as the motors see it.
    fn optimized(&self, start: Vec<GaussianRegion>) -> Result<Retiming, ScheduleError> {
        let path = smooth::PathCoefficients::from_evaluated(self.dynamics, self.input)?;
        let found = optimized::optimize_regions(&path, self.motor, &start, self.settings)?;
        check_interrupt()?;
        let (found, start) = (self.scaling(found)?, self.scaling(start)?);
        let peak = |r: &Retiming| -> Result<f64, ScheduleError> {
            let motion = ScheduledMotion {
                path: self.traj,
                retiming: r,
            };
            let rate = self.settings.sample_rate;
            Ok(evaluate_as_run(self.dynamics, self.motor, &motion, rate)?
                .effort
                .peak_torque_ratio)
        };
        Ok(if peak(&found)? <= peak(&start)? {
            found
        } else {
            start
        })
    }

    /// `smooth`, its rate bounds derived from (or checked against) the unscheduled motion's
    /// as run (`before`).
    fn smooth(&self, before: &Evaluated) -> Result<Planned, ScheduleError> {
        let mut smooth = self.settings.smooth.clone();
        let peak_rate = max4(&before.effort.peak_torque_rate);
        if smooth.torque_rate_limit.is_none() && smooth.jerk_limit.is_none() {
            smooth.torque_rate_limit = match smooth.relative_torque_rate_limit {
                Some(k) => Some(derived_torque_rate(k, peak_rate, self.traj.len())?),
                None => None,
            };
        } else {
            check_rate_bounds(&smooth, peak_rate, max4(&before.effort.peak_jerk))?;
        }
        let mut rate_limits = Vec::new();
        rate_limits.extend(smooth.torque_rate_limit.map(|r| (RateBound::TorqueRate, r)));
        rate_limits.extend(smooth.jerk_limit.map(|j| (RateBound::Jerk, j)));
        let path = smooth::PathCoefficients::from_evaluated(self.dynamics, self.input)?;
        let rate = self.settings.sample_rate;
        let retiming = smooth_as_run(self.dynamics, self.motor, self.traj, &path, smooth, rate)?;
        Ok(Planned {
            retiming,
            optimal_bound: None,
            rate_limits,
        })
    }

    /// The schedule: the planned motion resampled at the sample rate, evaluated as run, its
    /// rate bounds checked there.
    fn run(self, planned: Planned, before: Evaluated) -> Result<Schedule, ScheduleError> {
        let (traj, settings) = (self.traj, self.settings);
        // The clock at every sample as the resampling found it (inverted once).
        let motion = ScheduledMotion {
            path: traj,
            retiming: &planned.retiming,
        };
        let (after, clock) = resample_with_clock(&motion, settings.sample_rate)?;
        let after = evaluate(self.dynamics, self.motor, after)?;
        let (t_original, c_t) = clock.iter().map(|c| (c.tau, 1.0 / c.rate)).unzip();
        let rate_bounds = planned
            .rate_limits
            .into_iter()
            .map(|(bound, limit)| {
                let as_run = match bound {
                    RateBound::TorqueRate => max4(&after.effort.peak_torque_rate),
                    RateBound::Jerk => max4(&after.effort.peak_jerk),
                };
                RateBoundCheck::new(bound, limit, as_run, settings.smooth.rate_tolerance)
            })
            .collect();
        Ok(Schedule {
            method: settings.method,
            regions: match &planned.retiming {
                Retiming::Gaussian(sc) => sc.regions().to_vec(),
                Retiming::Profile(_) | Retiming::Spline(_) => Vec::new(),
            },
            path: traj.clone(),
            retiming: planned.retiming,
            critical_points: self.points.to_vec(),
            t_original,
            c_t,
            before,
            after,
            optimal_bound: planned.optimal_bound,
            rate_bounds,
        })
    }
}

/// Most extra solves of `smooth` that [`smooth_as_run`] spends to meet a rate bound as run.
const AS_RUN_RATE_PASSES: usize = 3;

/// `smooth`, with its rate bounds met as run. The solver checks them on a grid uniform in `s`,
/// whose intervals are long in time where the motion is slow (next to the rest points); on the
/// controller's grid, uniform in time at `rate` Hz, the peak torque rate (or jerk) can exceed
/// that check's. While it exceeds the limit by more than `rate_tolerance`, the bound given to
/// the solver is scaled by `limit / as-run peak` and the program solved again, at most
/// [`AS_RUN_RATE_PASSES`] times. The last solution is kept when the passes run out or a
/// tighter bound cannot be met at this cycle time (the summary reports the rate as run).
fn smooth_as_run(
    dynamics: &Dynamics,
    motor: &Motor,
    traj: &CartesianTrajectory,
    path: &smooth::PathCoefficients,
    mut smooth: smooth::SmoothSettings,
    rate: f64,
) -> Result<Retiming, ScheduleError> {
    let period = traj.duration();
    let solve = |s: &smooth::SmoothSettings| -> Result<Retiming, ScheduleError> {
        let solution = smooth::smooth_retiming(path, motor, s)?;
        Ok(Retiming::Spline(SplineClock::new(solution.spline, period)))
    };
    let (torque_limit, jerk_limit) = (smooth.torque_rate_limit, smooth.jerk_limit);
    let mut retiming = solve(&smooth)?;
    if torque_limit.is_none() && jerk_limit.is_none() {
        return Ok(retiming);
    }
    for _ in 0..AS_RUN_RATE_PASSES {
        let motion = ScheduledMotion {
            path: traj,
            retiming: &retiming,
        };
        let effort = evaluate_as_run(dynamics, motor, &motion, rate)?.effort;
        let excess = |limit: Option<f64>, peak: f64| limit.map_or(1.0, |l| peak / l);
        let torque = excess(torque_limit, max4(&effort.peak_torque_rate));
        let jerk = excess(jerk_limit, max4(&effort.peak_jerk));
        if torque.max(jerk) <= 1.0 + smooth.rate_tolerance {
            break;
        }
        if torque > 1.0 {
            smooth.torque_rate_limit = smooth.torque_rate_limit.map(|b| b / torque);
        }
        if jerk > 1.0 {
            smooth.jerk_limit = smooth.jerk_limit.map(|b| b / jerk);
        }
        // A tighter bound the cycle time cannot meet keeps the last solution.
        match solve(&smooth) {
            Ok(r) => retiming = r,
            Err(_) if pmc_kin::interrupt::requested() => return Err(ScheduleError::Interrupted),
            Err(_) => break,
        }
    }
    Ok(retiming)
}

/// Most samples of the as-run evaluation of one trial cycle in [`max_frequency`].
pub const MAX_FREQUENCY_SAMPLES: f64 = 100_000.0;

/// The effort as run of the cycle of `template` at frequency `f`, sampled at `samples` points and
/// scheduled by `settings`: one trial of a frequency search. Evaluated at the sample rate, but at
/// most [`MAX_FREQUENCY_SAMPLES`] samples over the cycle (a search may go down to
/// [`pmc_dyn::lowest_search_frequency`]: cycles of minutes).
fn trial_effort(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f: f64,
) -> Result<Effort, ScheduleError> {
    let cycle = AdeptCycle {
        frequency: f,
        ..template.clone()
    };
    let traj = cycle.sample(samples)?;
    let settings = ScheduleSettings {
        sample_rate: settings.sample_rate.min(MAX_FREQUENCY_SAMPLES * f),
        ..settings.clone()
    };
    Ok(schedule(dynamics, motor, &traj, &settings)?.after.effort)
}

/// Explicit rate bounds below this fraction of the unscheduled motion's own peak rate are
/// refused as infeasible before any solve: a re-timing within the same cycle time cannot slow
/// the motion's rates by a factor of 1e9 (the solver would otherwise end on a numerical status).
pub const MIN_RELATIVE_RATE_BOUND: f64 = 1e-9;

/// A figure for a message: four significant digits, plain between 1e-3 and 1e6, else in
/// exponent form (`10.18`, `1.018e-8`, `0`).
fn figure(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        x.to_string()
    } else if (1e-3..1e6).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `smooth`'s default torque-rate bound, `k` times the unscheduled peak torque rate `peak`: a
/// zero or subnormal result (a path at rest, 2 samples) is an error saying what it was derived
/// from and what to set instead.
fn derived_torque_rate(k: f64, peak: f64, samples: usize) -> Result<f64, ScheduleError> {
    let r = k * peak;
    if r.is_normal() && r > 0.0 {
        return Ok(r);
    }
    Err(ScheduleError::Derived(format!(
        "smooth: the default torque-rate bound derives to {} N m/s: \
         smooth.relative_torque_rate_limit = {k} times the unscheduled motion's peak torque \
         rate, which is {} N m/s on this trajectory ({samples} samples; a path at rest or \
         of 2 samples has none). Set smooth.torque_rate_limit (N m/s) or smooth.jerk_limit \
         (rad/s^3) explicitly, or smooth.relative_torque_rate_limit to none for no rate bound",
        figure(r),
        figure(peak)
    )))
}

/// Explicit rate bounds against the unscheduled motion's own peak rates: a bound that is
/// subnormal, or below [`MIN_RELATIVE_RATE_BOUND`] of a positive peak rate, is
/// [`ScheduleError::Infeasible`], in the user's terms.
fn check_rate_bounds(
    smooth: &smooth::SmoothSettings,
    peak_rate: f64,
    peak_jerk: f64,
) -> Result<(), ScheduleError> {
    let bounds = [
        (
            "smooth.torque_rate_limit",
            "torque rate",
            "N m/s",
            smooth.torque_rate_limit,
            peak_rate,
        ),
        (
            "smooth.jerk_limit",
            "jerk",
            "rad/s^3",
            smooth.jerk_limit,
            peak_jerk,
        ),
    ];
    for (key, what, unit, bound, peak) in bounds {
        let Some(b) = bound else { continue };
        if !b.is_normal() || (peak > 0.0 && b < MIN_RELATIVE_RATE_BOUND * peak) {
            return Err(ScheduleError::Infeasible(format!(
                "{key} = {b:e} {unit}: no re-timing within the cycle time keeps every motor's \
                 {what} that low (the unscheduled motion's peak is {} {unit}; a bound below {} \
                 {unit} is refused). Raise {key}",
                figure(peak),
                figure(MIN_RELATIVE_RATE_BOUND * peak)
            )));
        }
    }
    Ok(())
}

/// The motor (0-3) furthest over `limit` in an effort (all motors share one rating).
fn worst_motor(e: &Effort, limit: Limit) -> usize {
    let v = match limit {
        Limit::PeakTorque => &e.peak_torque,
        Limit::Speed => &e.peak_speed,
        Limit::RmsTorque => &e.rms_torque,
    };
    (0..4).fold(0, |m, i| if v[i] > v[m] { i } else { m })
}

/// The highest Adept-cycle frequency (Hz, to `tol`) per limit (peak torque, speed, rated RMS
/// torque) and the one that binds, as [`pmc_dyn::adept_frequency_limit`] finds them for the
/// cycle as given, here for the cycle of `template` sampled at `samples` points and scheduled by
/// `settings` at every trial frequency, each trial measured as run. Each search starts at the
/// template's own frequency ([`pmc_dyn::search`]); trials are shared between the searches.
/// `optimized`, whose trials each run an optimiser, starts each search where `auto`'s (its
/// starting point, cheap) found that limit, so that its own trials only confirm. A trial
/// frequency at which the method's own bounds cannot hold ([`PathError::Infeasible`]: `smooth`'s
/// rate bounds, or the peak torque under its RMS objective) counts as over every limit.
pub fn frequency_limits(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f_max: f64,
    tol: f64,
) -> Result<FrequencyLimit, ScheduleError> {
    let trials = Trials {
        dynamics,
        motor,
        template,
        samples,
        settings,
        done: std::sync::Mutex::new(Vec::new()),
    };
    let starts = trials.search_starts(f_max, tol)?;
    trials.shared_starts(&starts)?;
    let found = trials.searches(&starts, f_max, tol)?;
    FrequencyLimit::from_searches(found, f_max, |limit, f| {
        trials.motor_over(limit, f, f_max, tol)
    })
}

/// The trials of a frequency search, shared by its three searches (which run in parallel):
/// each trial frequency's effort as run, or `None` where the method's own bounds cannot hold
/// at that frequency (over every limit).
struct Trials<'a> {
    dynamics: &'a Dynamics,
    motor: &'a Motor,
    template: &'a AdeptCycle,
    samples: usize,
    settings: &'a ScheduleSettings,
    done: std::sync::Mutex<Vec<(f64, Option<Effort>)>>,
}

impl Trials<'_> {
    /// Where each search of [`frequency_limits`] starts (peak torque, speed, RMS torque): the
    /// template's frequency, or for `optimized` the limits `auto` finds (the template's
    /// frequency for a limit `auto` does not find).
    fn search_starts(&self, f_max: f64, tol: f64) -> Result<[f64; 3], ScheduleError> {
        let (t, settings) = (self.template, self.settings);
        Ok(match settings.method {
            Method::Optimized => {
                let auto = ScheduleSettings {
                    method: Method::Auto,
                    ..settings.clone()
                };
                let found = frequency_limits(
                    self.dynamics,
                    self.motor,
                    t,
                    self.samples,
                    &auto,
                    f_max,
                    tol,
                )?;
                Limit::ALL.map(|l| found.of(l).unwrap_or(t.frequency))
            }
            _ => [t.frequency; 3],
        })
    }

    /// Tries once, before the searches part, each start that several searches share.
    fn shared_starts(&self, starts: &[f64; 3]) -> Result<(), ScheduleError> {
        for (i, f) in starts.iter().enumerate() {
            let shared = starts.iter().filter(|g| *g == f).count() > 1;
            if shared && !starts[..i].contains(f) {
                self.effort(*f)?;
            }
        }
        Ok(())
    }

    /// The three searches (peak torque, speed, RMS torque) from `starts`, in parallel; the
    /// first error in that order.
    fn searches(
        &self,
        starts: &[f64; 3],
        f_max: f64,
        tol: f64,
    ) -> Result<[Option<f64>; 3], ScheduleError> {
        let search = |limit: Limit, start: f64| {
            let start = SearchStart {
                frequency: start,
                exponent: limit.exponent(),
            };
            let ratio = |f| self.effort(f).map(|e| self.ratio(e.as_ref(), limit));
            highest_frequency(ratio, start, f_max, tol)
        };
        let (ft, (fs, fr)) = rayon::join(
            || search(Limit::PeakTorque, starts[0]),
            || {
                rayon::join(
                    || search(Limit::Speed, starts[1]),
                    || search(Limit::RmsTorque, starts[2]),
                )
            },
        );
        Ok([ft?, fs?, fr?])
    }

    /// The lowest trial frequency that `pick` accepts, and its effort.
    fn cached(&self, pick: &dyn Fn(f64, Option<&Effort>) -> bool) -> Option<(f64, Option<Effort>)> {
        let done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        done.iter()
            .filter(|(g, e)| pick(*g, e.as_ref()))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .cloned()
    }

    /// The effort as run at frequency `f` (tried once).
    fn effort(&self, f: f64) -> Result<Option<Effort>, ScheduleError> {
        if let Some((_, e)) = self.cached(&|g, _| g == f) {
            return Ok(e);
        }
        let (d, m, t, n) = (self.dynamics, self.motor, self.template, self.samples);
        let e = match trial_effort(d, m, t, n, self.settings, f) {
            Ok(e) => Some(e),
            Err(ScheduleError::Path(PathError::Infeasible { .. })) => None,
            Err(e) => return Err(e),
        };
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        done.push((f, e.clone()));
        Ok(e)
    }

    /// The ratio to `limit` of an effort (infinite where the bounds cannot hold).
    fn ratio(&self, e: Option<&Effort>, limit: Limit) -> f64 {
        match (e, limit) {
            (None, _) => f64::INFINITY,
            (Some(e), Limit::PeakTorque) => e.peak_torque_ratio,
            (Some(e), Limit::Speed) => e.speed_ratio,
            (Some(e), Limit::RmsTorque) => max4(&e.rms_torque) / self.motor.rated_torque,
        }
    }

    /// Just above a frequency found (the bracket's upper trial, within `tol` of it; or at the
    /// lowest tried, if even that is over), the motor that is over (none named where the
    /// method's bounds cannot hold there).
    fn motor_over(
        &self,
        limit: Limit,
        f: Option<f64>,
        f_max: f64,
        tol: f64,
    ) -> Result<Option<usize>, ScheduleError> {
        let e = match f {
            Some(f) if f >= f_max => return Ok(None),
            Some(f) => {
                let over = |g: f64, e: Option<&Effort>| {
                    g > f && g <= f + tol && self.ratio(e, limit) > 1.0
                };
                match self.cached(&over) {
                    Some((_, e)) => e,
                    None => self.effort((f + tol).min(f_max))?,
                }
            }
            None => self.effort(pmc_dyn::lowest_search_frequency(f_max))?,
        };
        Ok(e.map(|e| worst_motor(&e, limit)))
    }
}

/// The highest Adept-cycle frequency (Hz, to `tol`) at which the scheduled cycle keeps every
/// motor within its peak torque and maximum speed; `None` if not even
/// [`pmc_dyn::lowest_search_frequency`]. The search starts at the template's frequency. A trial
/// frequency at which the method's own bounds cannot hold (a `smooth` torque-rate bound that no
/// re-timing within that cycle time meets: [`PathError::Infeasible`]) counts as over the limit.
pub fn max_frequency(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f_max: f64,
    tol: f64,
) -> Result<Option<f64>, ScheduleError> {
    let start = SearchStart {
        frequency: template.frequency,
        exponent: Limit::PeakTorque.exponent(),
    };
    highest_frequency(
        |f| match trial_effort(dynamics, motor, template, samples, settings, f) {
            Ok(e) => Ok(e.peak_torque_ratio.max(e.speed_ratio)),
            Err(ScheduleError::Path(PathError::Infeasible { .. })) => Ok(f64::INFINITY),
            Err(e) => Err(e),
        },
        start,
        f_max,
        tol,
    )
}
