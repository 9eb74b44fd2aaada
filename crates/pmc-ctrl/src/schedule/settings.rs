//! The scheduler's settings: one struct for every method, its defaults, and the one validator
//! (which settings each method uses, and each setting's range).

use serde::{Deserialize, Serialize};

use pmc_kin::timescale::{self, GaussianRegion, TimeScaling};

use super::critical::DEFAULT_MIN_PROMINENCE;
use super::{smooth, Method, ScheduleError, Signal};

/// Largest `auto_gain`: `A_i = auto_gain (sqrt(peak/RMS) - 1)`; the default is 1.5.
pub const MAX_AUTO_GAIN: f64 = 100.0;

/// Largest `auto_width`: `B_i = auto_width w_i` with the peak's width `w_i` at most the cycle
/// time, so that `B_i` stays within [`timescale::MAX_WIDTH_CYCLES`] cycle times.
pub const MAX_AUTO_WIDTH: f64 = timescale::MAX_WIDTH_CYCLES;

/// Largest `max_iterations` of the Nelder-Mead optimisation (the default is 400).
pub const MAX_OPTIMIZER_ITERATIONS: u64 = 1_000_000;

/// The scaling function of a `table1` override: rows `[t_i/T, A_i, B_i/T]` at cycle time
/// `period` (s); an invalid row is a [`ScheduleError::Table1`].
pub(super) fn table1_scaling(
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
    /// see [`super::critical_points`]): lower peaks are noise, whatever the sampling density.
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
    /// scenario's schedule stage, the Python settings), not by [`super::schedule`] itself, which the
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
    /// one place these rules live ([`super::schedule`] calls it; the scenario adds the key path).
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
