//! What `smooth` is asked: its objective ([`Objective`]), the joints' limits
//! ([`SmoothLimits`], SI units, per joint) and the discretisation and stopping rules
//! ([`SmoothOptions`]), each checked once here.

use crate::path::limits::per_joint;
use crate::path::{Limits, PathError};

/// What `smooth` minimises (`"peak_torque"` or `"rms_torque"` in a scenario).
#[derive(Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The peak-torque ratio `lambda = max_m max_s |tau_m| / tau_peak,m` (-): the lowest torque
    /// peaks at the duration.
    #[default]
    PeakTorque,
    /// The RMS-torque ratio `max_m tau_rms,m / tau_rated,m` (-), the ratings `tau_rated,m` given as
    /// [`SmoothLimits::rms_torque`], with every joint within its peak torque
    /// (`|tau_m| <= tau_peak,m`): the thermal, continuous-duty objective. At most 1 means the
    /// motion can run back to back within the motors' ratings.
    RmsTorque,
}

impl Objective {
    /// Its name in a scenario (`peak_torque`, `rms_torque`).
    pub fn name(self) -> &'static str {
        match self {
            Objective::PeakTorque => "peak_torque",
            Objective::RmsTorque => "rms_torque",
        }
    }
}

/// The name, as a scenario writes it (what error messages quote).
impl std::fmt::Debug for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Display for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "peak_torque" => Ok(Objective::PeakTorque),
            "rms_torque" => Ok(Objective::RmsTorque),
            _ => Err(format!(
                "unknown objective `{s}` (expected peak_torque or rms_torque)"
            )),
        }
    }
}

/// The objective and limits of a smooth re-timing, per joint `m`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct SmoothLimits {
    /// What is minimised.
    pub objective: Objective,
    /// Peak torque `tau_peak,m` (N m): with [`Objective::PeakTorque`] the program minimises
    /// `lambda` with `|tau_m| <= lambda tau_peak,m`, with [`Objective::RmsTorque`] it keeps
    /// `|tau_m| <= tau_peak,m`; speed `qdot_max,m` (rad/s) and acceleration `qddot_max,m`
    /// (rad/s^2), if bounded.
    pub joints: Limits,
    /// Torque rate `|d tau_m / dt| <= R_m` (N m/s), if bounded.
    pub torque_rate: Option<Vec<f64>>,
    /// Jerk `|d qddot_m / dt| <= J_m` (rad/s^3), if bounded.
    pub jerk: Option<Vec<f64>>,
    /// RMS torque over the cycle `<= tau_rms,m` (N m), if bounded; with
    /// [`Objective::RmsTorque`] the ratings the RMS torque is measured against (required).
    pub rms_torque: Option<Vec<f64>>,
}

/// The same value at each of `dof` joints (a helper for one bound on all).
pub fn all(dof: usize, value: f64) -> Vec<f64> {
    vec![value; dof]
}

impl SmoothLimits {
    /// Check them against `dof` joints: one positive finite value per joint each.
    pub fn validate(&self, dof: usize) -> Result<(), PathError> {
        self.joints.validate(dof)?;
        per_joint("torque_rate_limit", self.torque_rate.as_deref(), dof)?;
        per_joint("jerk_limit", self.jerk.as_deref(), dof)?;
        per_joint("rms_torque_limit", self.rms_torque.as_deref(), dof)?;
        if self.objective == Objective::RmsTorque && self.rms_torque.is_none() {
            return Err(PathError::Invalid {
                key: "rms_torque_limit (length)".into(),
                value: 0.0,
                reason: "must give the joints' rated torques with the RMS-torque objective",
            });
        }
        Ok(())
    }
}

/// A per-joint bound as one scale and the joints' weights: `limit_m = scale weight_m`, the
/// scale the largest limit. The iterations rescale the scale alone (every joint's bound by the
/// same factor), and a dense figure is read as `max_m value_m / weight_m` against it.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Scaled {
    pub(super) limit: f64,
    pub(super) weight: Vec<f64>,
}

impl Scaled {
    pub(super) fn new(v: &[f64]) -> Self {
        let limit = v.iter().fold(0.0_f64, |a, &b| a.max(b));
        Scaled {
            limit,
            weight: v.iter().map(|&x| x / limit).collect(),
        }
    }

    /// `max_m value_m / weight_m`: the figure to hold against the scale.
    pub(super) fn of(&self, value: &[f64]) -> f64 {
        value
            .iter()
            .zip(&self.weight)
            .fold(0.0_f64, |a, (&v, &w)| a.max(v / w))
    }
}

/// Discretisation and stopping rules of the smooth re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothOptions {
    /// Number of B-spline coefficients `K` (at least 8).
    pub knots: usize,
    /// Collocation points per knot span (at least 1).
    pub collocation: usize,
    /// Maximum number of convex solves (at least 1).
    pub max_iterations: usize,
    /// Lower bound on the B-spline coefficients, hence on `beta` everywhere (-), in (0, 1).
    pub min_beta: f64,
    /// Relative tolerance on the rate bounds as checked on the dense grid (-), in [0, 1).
    pub rate_tolerance: f64,
    /// Dense check: intervals per collocation interval (1 to 1000).
    pub dense_factor: usize,
    /// Solve on a quarter of the knots first and start from that solution (`knots >= 64`).
    pub warm_start: bool,
    /// Add rows at dense points where the bounds are exceeded between collocation points.
    pub refine: bool,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        SmoothOptions {
            knots: 200,
            collocation: 2,
            max_iterations: 20,
            min_beta: 1e-4,
            rate_tolerance: 0.01,
            dense_factor: 10,
            warm_start: true,
            refine: true,
        }
    }
}

/// A setting out of its range: its key, value and what is wrong.
pub type Bad = (&'static str, f64, &'static str);

impl SmoothOptions {
    /// The program's `M + 1` collocation points `s_j = j / M`, `M = knots * collocation` (both
    /// ends included; the last is exactly 1), before any refinement point.
    pub fn collocation_points(&self) -> Vec<f64> {
        let m = self.knots * self.collocation;
        (0..=m)
            .map(|j| if j == m { 1.0 } else { j as f64 / m as f64 })
            .collect()
    }

    /// The first setting out of its range (keys `smooth.knots`, ...), if any: the one
    /// validator of these settings, whoever reports the error.
    pub fn check(&self) -> Result<(), Bad> {
        let (k, c) = (self.knots, self.collocation);
        if k < 8 {
            return Err(("smooth.knots", k as f64, "must be at least 8"));
        }
        if c < 1 {
            return Err(("smooth.collocation", c as f64, "must be at least 1"));
        }
        if k.saturating_mul(c) > 1_000_000 {
            let v = k as f64 * c as f64;
            return Err((
                "smooth.knots * smooth.collocation",
                v,
                "must be at most 1e6",
            ));
        }
        if self.max_iterations < 1 {
            let v = self.max_iterations as f64;
            return Err(("smooth.max_iterations", v, "must be at least 1"));
        }
        if !(self.min_beta > 0.0) || !(self.min_beta < 1.0) {
            return Err(("smooth.min_beta", self.min_beta, "must be in (0, 1)"));
        }
        let tol = self.rate_tolerance;
        if !(tol >= 0.0) || !(tol < 1.0) {
            return Err(("smooth.rate_tolerance", tol, "must be in [0, 1)"));
        }
        if self.dense_factor < 1 || self.dense_factor > 1000 {
            let v = self.dense_factor as f64;
            return Err(("smooth.dense_factor", v, "must be in 1..=1000"));
        }
        Ok(())
    }

    /// [`Self::check`] as a [`PathError`].
    pub fn validate(&self) -> Result<(), PathError> {
        self.check()
            .map_err(|(key, value, reason)| PathError::Invalid {
                key: key.into(),
                value,
                reason,
            })
    }
}
