//! The key figures of a run, as JSON (`serde`) or as a small aligned table ([`std::fmt::Display`]).
//! Each section is a struct of its own; later sections (torques, motor checks) are added as
//! optional fields and one more block in the table.

use std::f64::consts::PI;
use std::fmt;
use std::path::PathBuf;

use pmc_kin::{JointTrajectory, PmcParams};
use serde::Serialize;

use crate::pipeline::Trace;
use crate::MOTORS;

/// rad/s to revolutions per minute.
const RPM_PER_RAD_S: f64 = 60.0 / (2.0 * PI);

/// Everything `pmc` reports about a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// pmc version.
    pub pmc_version: String,
    /// Robot name (`name` of the robot parameters).
    pub robot: String,
    /// The reference trajectory.
    pub trajectory: TrajectorySummary,
    /// Whether the robot reaches every sample.
    pub reachability: Reachability,
    /// Peak motor speeds and accelerations, and the speed limit.
    pub motors: MotorsSummary,
    /// Worst Jacobian condition number.
    pub condition: ConditionSummary,
    /// Files written by the run.
    pub outputs: Vec<PathBuf>,
}

/// The reference trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajectorySummary {
    /// Where it comes from, e.g. `Adept cycle at 1 Hz` or `CSV poses.csv`.
    pub source: String,
    /// Duration from the first to the last sample (s).
    pub cycle_time_s: f64,
    /// Number of samples.
    pub samples: usize,
}

/// Reachability of all samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reachability {
    /// True if every sample is reachable and not singular.
    pub all_reachable: bool,
    /// Number of samples that are not.
    pub unreachable_samples: usize,
    /// The first failure, naming its sample and time.
    pub first_error: Option<String>,
}

/// Peaks of one motor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotorSummary {
    /// Motor name, `psi_1L` .. `psi_2R`.
    pub name: &'static str,
    /// Largest |speed| (rad/s).
    pub peak_speed_rad_s: f64,
    /// Largest |speed| (rpm).
    pub peak_speed_rpm: f64,
    /// Largest |acceleration| (rad/s^2).
    pub peak_acceleration_rad_s2: f64,
}

/// The four motors against their speed limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotorsSummary {
    /// Per motor, in the order `psi_1L, psi_1R, psi_2L, psi_2R`.
    pub peaks: Vec<MotorSummary>,
    /// Motor maximum speed from the robot parameters (rad/s).
    pub max_speed_rad_s: f64,
    /// The same in rpm.
    pub max_speed_rpm: f64,
    /// Highest peak speed over all motors divided by the maximum speed (-).
    pub speed_ratio: f64,
    /// True if no motor exceeds its maximum speed.
    pub speed_within_limit: bool,
}

/// The worst (largest) 2-norm condition number of the Jacobian over the trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConditionSummary {
    /// Largest condition number (-).
    pub worst: f64,
    /// When it occurs (s).
    pub t_s: f64,
}

impl Summary {
    /// The summary of a computed trace; `source` describes the trajectory. `outputs` is empty.
    pub fn new(source: String, robot: &PmcParams, trace: &Trace, reachability: Reachability) -> Self {
        let joint = &trace.joint;
        let speed = JointTrajectory::peak(joint.psi_d());
        let accel = JointTrajectory::peak(joint.psi_dd());
        let peaks = (0..4)
            .map(|i| MotorSummary {
                name: MOTORS[i],
                peak_speed_rad_s: speed[i],
                peak_speed_rpm: speed[i] * RPM_PER_RAD_S,
                peak_acceleration_rad_s2: accel[i],
            })
            .collect();
        let max_speed = robot.motor.max_speed;
        let (worst_k, worst) =
            trace.condition.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |m, (k, c)| if c > m.1 { (k, c) } else { m });
        Summary {
            pmc_version: crate::VERSION.into(),
            robot: robot.name.clone(),
            trajectory: TrajectorySummary {
                source,
                cycle_time_s: trace.cartesian.duration(),
                samples: trace.cartesian.len(),
            },
            reachability,
            motors: MotorsSummary {
                peaks,
                max_speed_rad_s: max_speed,
                max_speed_rpm: max_speed * RPM_PER_RAD_S,
                speed_ratio: speed.max() / max_speed,
                speed_within_limit: speed.max() <= max_speed,
            },
            condition: ConditionSummary { worst, t_s: trace.cartesian.t()[worst_k] },
            outputs: Vec::new(),
        }
    }

    /// The summary as one JSON object (pretty-printed, no trailing newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let tr = &self.trajectory;
        let re = &self.reachability;
        let m = &self.motors;
        writeln!(f, "{:<12}{}", "robot", self.robot)?;
        writeln!(f, "{:<12}{}, {} samples, cycle time {:.4} s", "trajectory", tr.source, tr.samples, tr.cycle_time_s)?;
        match &re.first_error {
            None => writeln!(f, "{:<12}yes, all {} samples", "reachable", tr.samples)?,
            Some(e) => writeln!(f, "{:<12}no, {} of {} samples; first: {e}", "reachable", re.unreachable_samples, tr.samples)?,
        }
        writeln!(f, "{:<12}worst {:.3} at t = {:.4} s", "condition", self.condition.worst, self.condition.t_s)?;
        writeln!(f)?;
        writeln!(f, "{:<8}{:>14}{:>14}{:>16}", "motor", "peak speed", "peak speed", "peak accel")?;
        writeln!(f, "{:<8}{:>14}{:>14}{:>16}", "", "(rad/s)", "(rpm)", "(rad/s^2)")?;
        for p in &m.peaks {
            writeln!(f, "{:<8}{:>14.2}{:>14.1}{:>16.1}", p.name, p.peak_speed_rad_s, p.peak_speed_rpm, p.peak_acceleration_rad_s2)?;
        }
        writeln!(
            f,
            "{:<12}{:.1} rad/s ({:.0} rpm); highest peak is {:.1} % of it: {}",
            "max speed",
            m.max_speed_rad_s,
            m.max_speed_rpm,
            100.0 * m.speed_ratio,
            if m.speed_within_limit { "ok" } else { "EXCEEDED" }
        )?;
        if !self.outputs.is_empty() {
            writeln!(f)?;
            for (i, o) in self.outputs.iter().enumerate() {
                writeln!(f, "{:<12}{}", if i == 0 { "wrote" } else { "" }, o.display())?;
            }
        }
        Ok(())
    }
}
