//! The key figures of a run, as JSON (`serde`) or as a small aligned table ([`std::fmt::Display`]).
//! Each section is a struct of its own and one block of the table; the motor checks (torques)
//! are [`DynamicsSummary`], also printed on their own by `pmc torques` ([`Summary::torques_text`]).

use std::f64::consts::PI;
use std::fmt::{self, Write as _};
use std::path::PathBuf;

use pmc_dyn::torques::FrequencyLimit;
use pmc_dyn::{DynOptions, MotorCheck};
use pmc_kin::{JointTrajectory, Joints, PmcParams};
use serde::Serialize;

use crate::pipeline::Trace;
use crate::MOTORS;

/// `psi_2L` -> `2L`.
fn motor_id(name: &str) -> &str {
    name.strip_prefix("psi_").unwrap_or(name)
}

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
    /// Motor torques against the motor ratings, and the frequency limit.
    pub dynamics: DynamicsSummary,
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

/// The motor checks: torques (from the inverse dynamics) and speeds against the motor ratings.
/// Every array has one entry per motor, in the order of `motors`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DynamicsSummary {
    /// Options of the dynamic model (Coulomb friction, external wrench).
    pub options: DynOptions,
    /// Motor names, `psi_1L` .. `psi_2R`: the order of the arrays.
    pub motors: [&'static str; 4],
    /// Peak |tau| (N m).
    pub peak_torque_nm: [f64; 4],
    /// Time of the peak |tau| (s).
    pub peak_torque_t_s: [f64; 4],
    /// RMS torque over the trajectory (N m, time-weighted).
    pub rms_torque_nm: [f64; 4],
    /// Peak |tau| over the motor's peak torque (-).
    pub peak_torque_ratio: [f64; 4],
    /// RMS torque over the motor's rated (continuous) torque (-).
    pub rms_torque_ratio: [f64; 4],
    /// Peak |speed| (rad/s).
    pub peak_speed_rad_s: [f64; 4],
    /// Peak |speed| over the motor's maximum speed (-).
    pub speed_ratio: [f64; 4],
    /// Motor peak (instantaneous) torque (N m).
    pub motor_peak_torque_nm: f64,
    /// Motor rated (continuous) torque (N m).
    pub motor_rated_torque_nm: f64,
    /// Motor maximum speed (rad/s).
    pub motor_max_speed_rad_s: f64,
    /// The motor working hardest: the highest peak-torque ratio.
    pub hardest_motor: &'static str,
    /// When the hardest motor reaches its peak torque (s).
    pub hardest_motor_t_s: f64,
    /// True if every motor stays within its peak torque, rated RMS torque and maximum speed.
    pub within_limits: bool,
    /// The Adept-cycle frequencies at which the motors run out (`None` for a CSV trajectory or
    /// with `dynamics.frequency_limit = false`).
    pub frequency_limit: Option<FrequencyLimitSummary>,
}

/// The cycle frequencies at which the motors run out, found by scanning up to `f_max_hz` and
/// bisecting to 1e-3 Hz; `None` where even `f_max_hz / 1024` is over the limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrequencyLimitSummary {
    /// Highest frequency with every motor within its peak torque (Hz); `f_max_hz` if never
    /// reached.
    pub peak_torque_hz: Option<f64>,
    /// Highest frequency with every motor within its maximum speed (Hz); `f_max_hz` if never
    /// reached.
    pub speed_hz: Option<f64>,
    /// The motor that exceeds its peak torque first (`None` if the limit is not in the range).
    pub first_motor: Option<&'static str>,
    /// Upper end of the search (Hz).
    pub f_max_hz: f64,
}

impl FrequencyLimitSummary {
    /// From the search's result and its upper end `f_max` (Hz).
    pub fn new(limit: &FrequencyLimit, f_max: f64) -> Self {
        FrequencyLimitSummary {
            peak_torque_hz: limit.peak_torque_frequency,
            speed_hz: limit.speed_frequency,
            first_motor: limit.first_motor.and_then(|m| MOTORS.get(m).copied()),
            f_max_hz: f_max,
        }
    }
}

impl DynamicsSummary {
    /// The motor checks of a computed trace.
    pub fn new(trace: &Trace, frequency_limit: Option<FrequencyLimitSummary>) -> Self {
        let motor = &trace.robot.motor;
        let joint = &trace.joint;
        let tau: Vec<Joints> = trace.torques.iter().map(|b| b.total).collect();
        let c = MotorCheck::new(motor, joint.t(), joint.psi_d(), &tau);
        DynamicsSummary {
            options: trace.dyn_options,
            motors: MOTORS,
            peak_torque_nm: c.peak_torque,
            peak_torque_t_s: c.peak_torque_time,
            rms_torque_nm: c.rms_torque,
            peak_torque_ratio: c.peak_torque_ratio,
            rms_torque_ratio: c.rms_torque_ratio,
            peak_speed_rad_s: c.peak_speed,
            speed_ratio: c.speed_ratio,
            motor_peak_torque_nm: motor.peak_torque,
            motor_rated_torque_nm: motor.rated_torque,
            motor_max_speed_rad_s: motor.max_speed,
            hardest_motor: MOTORS[c.hardest_motor],
            hardest_motor_t_s: c.peak_torque_time[c.hardest_motor],
            within_limits: c.within_limits,
            frequency_limit,
        }
    }
}

impl Summary {
    /// The summary of a computed trace; `source` describes the trajectory, `frequency_limit` is
    /// the result of the frequency search if it ran. `outputs` is empty.
    pub fn new(source: String, robot: &PmcParams, trace: &Trace, reachability: Reachability, frequency_limit: Option<FrequencyLimitSummary>) -> Self {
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
            dynamics: DynamicsSummary::new(trace, frequency_limit),
            outputs: Vec::new(),
        }
    }

    /// The summary as one JSON object (pretty-printed, no trailing newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

impl Summary {
    /// What `pmc torques` prints: the trajectory, the torque table and the frequency limit.
    pub fn torques_text(&self) -> String {
        let mut text = String::new();
        // Writing into a String cannot fail.
        let _ = self.write_header(&mut text).and_then(|()| write!(text, "\n{}", self.dynamics)).and_then(|()| self.write_outputs(&mut text));
        text
    }

    fn write_header(&self, f: &mut dyn fmt::Write) -> fmt::Result {
        let tr = &self.trajectory;
        let re = &self.reachability;
        writeln!(f, "{:<12}{}", "robot", self.robot)?;
        writeln!(f, "{:<12}{}, {} samples, cycle time {:.4} s", "trajectory", tr.source, tr.samples, tr.cycle_time_s)?;
        match &re.first_error {
            None => writeln!(f, "{:<12}yes, all {} samples", "reachable", tr.samples),
            Some(e) => writeln!(f, "{:<12}no, {} of {} samples; first: {e}", "reachable", re.unreachable_samples, tr.samples),
        }
    }

    fn write_outputs(&self, f: &mut dyn fmt::Write) -> fmt::Result {
        if !self.outputs.is_empty() {
            writeln!(f)?;
            for (i, o) in self.outputs.iter().enumerate() {
                writeln!(f, "{:<12}{}", if i == 0 { "wrote" } else { "" }, o.display())?;
            }
        }
        Ok(())
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.motors;
        self.write_header(f)?;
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
        write!(f, "\n{}", self.dynamics)?;
        self.write_outputs(f)
    }
}

impl DynamicsSummary {
    /// `all motors within limits`, or which motors exceed which limit.
    fn limits_text(&self) -> String {
        let mut over = Vec::new();
        for (limit, ratio) in [("peak torque", &self.peak_torque_ratio), ("rated RMS torque", &self.rms_torque_ratio), ("max speed", &self.speed_ratio)] {
            let motors: Vec<&str> = (0..4).filter(|&i| ratio[i] > 1.0).map(|i| motor_id(self.motors[i])).collect();
            if !motors.is_empty() {
                over.push(format!("{} over {limit}", motors.join(", ")));
            }
        }
        if over.is_empty() {
            "all motors within limits".into()
        } else {
            format!("EXCEEDED: {}", over.join("; "))
        }
    }
}

impl fmt::Display for DynamicsSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        let coulomb = if o.coulomb { format!("on (smoothed over {} rad/s)", o.coulomb_smoothing) } else { "off".into() };
        let wrench = match &o.external_wrench {
            Some(w) => format!("force {:?} N, moment {:?} N m", w.force, w.moment),
            None => "none".into(),
        };
        writeln!(f, "{:<12}Coulomb friction {coulomb}; external wrench {wrench}", "dynamics")?;
        writeln!(f)?;
        let head = ["peak torque", "at t", "RMS torque", "of peak", "of rated", "peak speed", "of max"];
        let units = ["(N m)", "(s)", "(N m)", "(%)", "(%)", "(rad/s)", "(%)"];
        for row in [head, units] {
            write!(f, "{:<8}", if row == head { "motor" } else { "" })?;
            for h in row {
                write!(f, "{h:>12}")?;
            }
            writeln!(f)?;
        }
        for (i, name) in self.motors.iter().enumerate() {
            writeln!(
                f,
                "{name:<8}{:>12.3}{:>12.4}{:>12.3}{:>12.1}{:>12.1}{:>12.2}{:>12.1}",
                self.peak_torque_nm[i],
                self.peak_torque_t_s[i],
                self.rms_torque_nm[i],
                100.0 * self.peak_torque_ratio[i],
                100.0 * self.rms_torque_ratio[i],
                self.peak_speed_rad_s[i],
                100.0 * self.speed_ratio[i],
            )?;
        }
        writeln!(
            f,
            "{:<12}peak torque {} N m, rated torque {} N m, max speed {:.1} rad/s",
            "motor data", self.motor_peak_torque_nm, self.motor_rated_torque_nm, self.motor_max_speed_rad_s
        )?;
        let k = self.motors.iter().position(|m| *m == self.hardest_motor).unwrap_or(0);
        writeln!(
            f,
            "{:<12}motor {}, {:.1} % of its peak torque at t = {:.4} s",
            "hardest",
            motor_id(self.hardest_motor),
            100.0 * self.peak_torque_ratio[k],
            self.hardest_motor_t_s,
        )?;
        writeln!(f, "{:<12}{}", "limits", self.limits_text())?;
        if let Some(l) = &self.frequency_limit {
            writeln!(f, "{:<12}{}", "frequency", l)?;
        }
        Ok(())
    }
}

impl fmt::Display for FrequencyLimitSummary {
    /// E.g. `motors run out of peak torque at 3.412 Hz (motor 2L first); speed limit at 4.301 Hz`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let lowest = self.f_max_hz / 1024.0;
        match (self.peak_torque_hz, self.first_motor) {
            (Some(hz), Some(m)) => write!(f, "motors run out of peak torque at {hz:.3} Hz (motor {} first)", motor_id(m))?,
            (Some(hz), None) => write!(f, "motors stay within peak torque up to {hz:.3} Hz (the search's f_max)")?,
            (None, _) => write!(f, "motors exceed peak torque even at {lowest:.4} Hz")?,
        }
        match self.speed_hz {
            Some(hz) if hz < self.f_max_hz => write!(f, "; speed limit at {hz:.3} Hz"),
            Some(hz) => write!(f, "; no speed limit up to {hz:.3} Hz"),
            None => write!(f, "; speed limit exceeded even at {lowest:.4} Hz"),
        }
    }
}
