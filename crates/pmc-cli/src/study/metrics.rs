//! The metrics of a study point, read off the run's [`Summary`] (the same figures `pmc schedule`
//! and `pmc simulate` print), and the record a point leaves in the store.
//!
//! Units: torques in N m, speeds in rad/s, frequencies in Hz, tracking errors in mm; the
//! condition number of the Jacobian `dPsi/dx` is dimensionless. Per-motor figures are in the
//! order of [`crate::MOTOR_IDS`] (1L, 1R, 2L, 2R).

use serde::{Deserialize, Serialize};

use crate::summary::{FrequencyLimitSummary, Summary};

/// The figures of one point.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// With `placement = "auto"`: the centre `[x, y, z]` the cycle was placed at (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_m: Option<[f64; 3]>,
    /// Every sample of the cycle is reachable (an unreachable point fails instead, with the
    /// sample in its error).
    pub reachable: bool,
    /// Largest condition number of the Jacobian along the cycle as run (-).
    pub worst_condition: f64,
    /// Peak `|tau|` per motor along the cycle as run (scheduled), N m.
    pub peak_torque_nm: [f64; 4],
    /// RMS torque per motor over the cycle as run, N m.
    pub rms_torque_nm: [f64; 4],
    /// Peak `|psi_dot|` per motor along the cycle as run, rad/s.
    pub peak_speed_rad_s: [f64; 4],
    /// Every motor within its peak torque, speed and rated RMS torque (and in the closed loop).
    pub limits_ok: bool,
    /// Highest frequency within every limit, unscheduled (Hz; `None`: not even the lowest tried).
    pub max_frequency_unscheduled_hz: Option<f64>,
    /// The same, scheduled by the point's method.
    pub max_frequency_scheduled_hz: Option<f64>,
    /// Highest frequency per limit, unscheduled: peak torque, speed, RMS torque (Hz).
    pub limit_unscheduled_hz: [Option<f64>; 3],
    /// Highest frequency per limit, scheduled (Hz).
    pub limit_scheduled_hz: [Option<f64>; 3],
    /// The limit reached first above the unscheduled highest frequency.
    pub limited_by_unscheduled: Option<String>,
    /// The limit reached first above the scheduled highest frequency.
    pub limited_by_scheduled: Option<String>,
    /// Closed loop: largest position tracking error (mm).
    pub tracking_error_max_mm: Option<f64>,
    /// Closed loop: RMS position tracking error (mm).
    pub tracking_error_rms_mm: Option<f64>,
    /// Closed loop: largest torque applied by any motor (N m).
    pub max_applied_torque_nm: Option<f64>,
}

fn per_limit(f: &Option<FrequencyLimitSummary>) -> [Option<f64>; 3] {
    f.as_ref().map_or([None; 3], |f| {
        [f.peak_torque_hz, f.speed_hz, f.rms_torque_hz]
    })
}

impl Metrics {
    /// The metrics of a run's summary; it must have been scheduled with the max-frequency
    /// searches (as every study point is).
    pub fn from_summary(s: &Summary) -> Result<Metrics, String> {
        let schedule = s
            .schedule
            .as_ref()
            .filter(|s| s.max_frequency_searched)
            .ok_or("the run has no max-frequency search")?;
        let sim = s.simulation.as_ref().map(|r| &r.summary);
        Ok(Metrics {
            placement_m: None,
            reachable: s.reachability.all_reachable,
            worst_condition: s.condition.worst,
            peak_torque_nm: s.dynamics.peak_torque_nm,
            rms_torque_nm: s.dynamics.rms_torque_nm,
            peak_speed_rad_s: s.dynamics.peak_speed_rad_s,
            limits_ok: s.limits_ok,
            max_frequency_unscheduled_hz: schedule.max_frequency_before_hz,
            max_frequency_scheduled_hz: schedule.max_frequency_after_hz,
            limit_unscheduled_hz: per_limit(&schedule.max_frequency_per_limit_before),
            limit_scheduled_hz: per_limit(&schedule.max_frequency_per_limit_after),
            limited_by_unscheduled: schedule.max_frequency_limited_by_before.clone(),
            limited_by_scheduled: schedule.max_frequency_limited_by_after.clone(),
            tracking_error_max_mm: sim.map(|m| m.tracking_error.position_max_mm),
            tracking_error_rms_mm: sim.map(|m| m.tracking_error.position_rms_mm),
            max_applied_torque_nm: sim.map(|m| m.max_torque.iter().fold(0.0, |a, &b| b.max(a))),
        })
    }
}

/// Whether a point completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Its metrics are there.
    Ok,
    /// It stopped with an error (unreachable design, diverged loop, invalid robot...).
    Failed,
}

/// What a finished point leaves in the store: its key, inputs and outcome, the pmc version and
/// the hash of its robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The store key ([`crate::study::store::point_key`]).
    pub key: String,
    /// The inputs, by parameter key, in the study's order.
    pub inputs: Vec<(String, super::Value)>,
    /// Completed or failed.
    pub status: Status,
    /// The error of a failed point, on one line.
    pub error: Option<String>,
    /// The figures of a completed point.
    pub metrics: Option<Metrics>,
    /// pmc's version.
    pub version: String,
    /// Hash of the point's robot parameters ([`crate::study::store::robot_hash`]).
    pub robot_hash: String,
}

impl Record {
    /// The record of a point's outcome.
    pub fn new(
        key: String,
        inputs: Vec<(String, super::Value)>,
        robot_hash: String,
        outcome: Result<Metrics, String>,
    ) -> Record {
        let (status, error, metrics) = match outcome {
            Ok(m) => (Status::Ok, None, Some(m)),
            Err(e) => (Status::Failed, Some(e), None),
        };
        Record {
            key,
            inputs,
            status,
            error,
            metrics,
            version: crate::VERSION.to_string(),
            robot_hash,
        }
    }
}
