//! The key figures of a run, as JSON (`serde`) or as a small aligned table ([`std::fmt::Display`]).
//! Each section is a struct of its own and one block of the table; the motor checks (torques)
//! are [`DynamicsSummary`], also printed on their own by `pmc torques` ([`Summary::torques_text`]).
//! The optional sections: [`ScheduleSummary`] (`[schedule]`, `pmc schedule`),
//! [`SimulationReport`] (`[controller]`, `pmc simulate`), [`SweepSummary`] (`[sweep]`,
//! `pmc sweep`); [`ScheduleComparison`] is `pmc schedule --all`.

use std::f64::consts::PI;
use std::fmt::{self, Write as _};
use std::path::PathBuf;

use pmc_ctrl::schedule::smooth::Objective;
use pmc_ctrl::schedule::{Method, RateBoundCheck, Schedule, ScheduleSettings, Signal};
use pmc_ctrl::sim::{
    ControllerKind, ControllerSettings, SimulationSettings, SimulationSummary, SweepConfig,
    SweepPoint,
};
use pmc_dyn::lowest_search_frequency;
use pmc_dyn::{DynOptions, FrequencyLimit, Limit, MotorCheck, Violation};
use pmc_kin::timescale::GaussianRegion;
use pmc_kin::{JointTrajectory, Joints, PmcParams};
use serde::{Deserialize, Serialize};

use crate::pipeline::Trace;
use crate::MOTORS;

/// `psi_2L` -> `2L`.
fn motor_id(name: &str) -> &str {
    name.strip_prefix("psi_").unwrap_or(name)
}

/// rad/s to revolutions per minute.
const RPM_PER_RAD_S: f64 = 60.0 / (2.0 * PI);

/// Everything `pmc` reports about a run: the one object that every command's `--json` prints
/// (`pmc run`, `cycle`, `torques`, `schedule`, `simulate`, `sweep`; only `pmc schedule --all`
/// prints its own [`ScheduleComparison`]), that `summary.json` holds and that `pmc.run` returns
/// as `Report.summary`. Sections a run does not have (`schedule`, `simulation`, `sweep`) are
/// left out.
///
/// Units: every key with a physical unit ends in it (`_s`, `_hz`, `_nm`, `_nm_s`, `_rad_s`,
/// `_rad_s2`, `_rad_s3`, `_rpm`, `_mm`, `_deg`, `_rad`, `_m_s`, `_per_s`). Keys without a unit
/// suffix are names, counts, flags or dimensionless: ratios, reductions and fractions as
/// fractions (0.3 = 30 %), condition numbers, `C_t`. Four exceptions name their unit elsewhere:
/// a violation's `value` and `rating` are in the unit of its `limit` (N m for `peak_torque` and
/// `rms_torque`, rad/s for `speed`); a critical point's `height` and `rms` in the unit of the
/// schedule's `signal`; the schedule's `regions` keep the paper's symbols (`t_i`, `b_i` in s,
/// `a_i` dimensionless); and the settings echoed from the scenario (`dynamics.options`,
/// `sweep.config_settings`) keep the scenario's key names, with the units documented there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// pmc version (the workspace version, [`crate::VERSION`]).
    pub version: String,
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
    /// Velocity scheduling, before against after (`[schedule]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ScheduleSummary>,
    /// The closed-loop simulation (`[controller]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulation: Option<SimulationReport>,
    /// The sweep (`[sweep]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepSummary>,
    /// Files written by the run.
    pub outputs: Vec<PathBuf>,
    /// No motor over any limit, in the torque check (`dynamics`) nor in the closed-loop run
    /// (`simulation`), and every rate bound of the schedule met (`schedule.rate_bounds`); each
    /// section lists its own `violations`. A sweep's points report theirs but do not count here
    /// (a sweep is meant to go past the limits). What `--strict` fails on.
    pub limits_ok: bool,
}

/// The reference trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySummary {
    /// Where it comes from, e.g. `Adept cycle at 1 Hz` or `CSV poses.csv`.
    pub source: String,
    /// Duration from the first to the last sample (s).
    pub cycle_time_s: f64,
    /// Number of samples.
    pub samples: usize,
}

/// Reachability of all samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reachability {
    /// True if every sample is reachable and not singular.
    pub all_reachable: bool,
    /// Number of samples that are not.
    pub unreachable_samples: usize,
    /// The first failure, naming its sample and time.
    pub first_error: Option<String>,
}

/// Peaks of one motor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotorSummary {
    /// Motor name, `psi_1L` .. `psi_2R`.
    pub name: String,
    /// Largest |speed| (rad/s).
    pub peak_speed_rad_s: f64,
    /// Largest |speed| (rpm).
    pub peak_speed_rpm: f64,
    /// Largest |acceleration| (rad/s^2).
    pub peak_acceleration_rad_s2: f64,
}

/// The four motors against their speed limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// Largest condition number (-).
    pub worst: f64,
    /// When it occurs (s).
    pub t_s: f64,
}

/// The motor checks: torques (from the inverse dynamics) and speeds against the motor ratings.
/// Every array has one entry per motor, in the order of `motors`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DynamicsSummary {
    /// Options of the dynamic model (Coulomb friction, external wrench).
    pub options: DynOptions,
    /// Motor names, `psi_1L` .. `psi_2R`: the order of the arrays.
    pub motors: [String; 4],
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
    pub hardest_motor: String,
    /// When the hardest motor reaches its peak torque (s).
    pub hardest_motor_t_s: f64,
    /// True if every motor stays within its peak torque, rated RMS torque and maximum speed:
    /// `violations` is empty.
    pub limits_ok: bool,
    /// Every motor over a limit, worst first: `limit` (`peak_torque`, `speed`, `rms_torque`),
    /// `motor` (0-3: 1L, 1R, 2L, 2R), `t_s` (s, of the largest excess; for the RMS torque, of the
    /// motor's largest |tau|), `value` and `rating` (N m, or rad/s for `speed`), `ratio` (-).
    pub violations: Vec<Violation>,
    /// The Adept-cycle frequencies at which the motors run out (`None` for a CSV trajectory or
    /// with `dynamics.frequency_limit = false`).
    pub frequency_limit: Option<FrequencyLimitSummary>,
}

/// The cycle frequencies at which the motors run out, per limit, found up to `f_max_hz` from the
/// cycle's own frequency ([`pmc_dyn::search`]); `None` where even the lowest frequency searched
/// ([`lowest_search_frequency`]) is over the limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrequencyLimitSummary {
    /// Highest frequency within every limit (Hz): the lowest of the three below.
    pub highest_hz: Option<f64>,
    /// The limit that sets `highest_hz` (`None` if no limit is reached up to `f_max_hz`).
    pub binding: Option<Limit>,
    /// The motor that first exceeds the binding limit.
    pub binding_motor: Option<String>,
    /// Highest frequency with every motor within its peak torque (Hz); `f_max_hz` if never
    /// reached.
    pub peak_torque_hz: Option<f64>,
    /// Highest frequency with every motor within its maximum speed (Hz); `f_max_hz` if never
    /// reached.
    pub speed_hz: Option<f64>,
    /// Highest frequency with every motor's RMS torque over the cycle (run back to back) within
    /// its rated torque, the thermal limit (Hz); `f_max_hz` if never reached.
    pub rms_torque_hz: Option<f64>,
    /// The motor that exceeds its peak torque first (`None` if the limit is not in the range).
    pub first_motor: Option<String>,
    /// Upper end of the search (Hz).
    pub f_max_hz: f64,
}

impl FrequencyLimitSummary {
    /// From the search's result and its upper end `f_max` (Hz).
    pub fn new(limit: &FrequencyLimit, f_max: f64) -> Self {
        let name = |m: Option<usize>| m.and_then(|m| MOTORS.get(m).map(|s| s.to_string()));
        FrequencyLimitSummary {
            highest_hz: limit.frequency(),
            binding: limit.binding,
            binding_motor: name(limit.binding_motor),
            peak_torque_hz: limit.peak_torque_frequency,
            speed_hz: limit.speed_frequency,
            rms_torque_hz: limit.rms_torque_frequency,
            first_motor: name(limit.first_motor),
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
            motors: MOTORS.map(String::from),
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
            hardest_motor: MOTORS[c.hardest_motor].to_string(),
            hardest_motor_t_s: c.peak_torque_time[c.hardest_motor],
            limits_ok: c.limits_ok,
            violations: c.violations(),
            frequency_limit,
        }
    }
}

impl Summary {
    /// The summary of a computed trace; `source` describes the trajectory, `frequency_limit` is
    /// the result of the frequency search if it ran. `outputs` is empty.
    pub fn new(
        source: String,
        robot: &PmcParams,
        trace: &Trace,
        reachability: Reachability,
        frequency_limit: Option<FrequencyLimitSummary>,
    ) -> Self {
        let joint = &trace.joint;
        let speed = JointTrajectory::peak(joint.psi_d());
        let accel = JointTrajectory::peak(joint.psi_dd());
        let peaks = (0..4)
            .map(|i| MotorSummary {
                name: MOTORS[i].to_string(),
                peak_speed_rad_s: speed[i],
                peak_speed_rpm: speed[i] * RPM_PER_RAD_S,
                peak_acceleration_rad_s2: accel[i],
            })
            .collect();
        let max_speed = robot.motor.max_speed;
        let dynamics = DynamicsSummary::new(trace, frequency_limit);
        let (worst_k, worst) = trace.condition.iter().copied().enumerate().fold(
            (0, f64::NEG_INFINITY),
            |m, (k, c)| if c > m.1 { (k, c) } else { m },
        );
        Summary {
            version: crate::VERSION.into(),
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
            condition: ConditionSummary {
                worst,
                t_s: trace.cartesian.t()[worst_k],
            },
            limits_ok: dynamics.limits_ok,
            dynamics,
            schedule: None,
            simulation: None,
            sweep: None,
            outputs: Vec::new(),
        }
    }

    /// Every violation that the summary counts (`limits_ok`), with the section it is from
    /// (`torque check` or `simulation`), worst first within each.
    pub fn violations(&self) -> Vec<(&'static str, Violation)> {
        let checks = self
            .dynamics
            .violations
            .iter()
            .map(|v| ("torque check", *v));
        let sim = self
            .simulation
            .iter()
            .flat_map(|s| s.summary.violations.iter().map(|v| ("simulation", *v)));
        checks.chain(sim).collect()
    }

    /// The schedule's rate bounds (`smooth`'s torque rate or jerk) not kept as run, each as
    /// `smooth: torque rate 1084.5 N m/s as run, 4653.2 % of its bound 23.3 N m/s: NOT MET
    /// (tolerance 1 %)`; what `--strict` fails on besides the motors' limits.
    pub fn unmet_rate_bounds(&self) -> Vec<String> {
        self.schedule
            .iter()
            .flat_map(|s| {
                s.rate_bounds
                    .iter()
                    .filter(|b| !b.met)
                    .map(move |b| format!("{}: {b}", s.method))
            })
            .collect()
    }

    /// Set `limits_ok` from the sections present (after adding `schedule` and `simulation`):
    /// no motor over a limit and every rate bound of the schedule met, the rule `--strict`
    /// applies.
    pub fn update_limits(&mut self) {
        self.limits_ok = self.violations().is_empty() && self.unmet_rate_bounds().is_empty();
    }

    /// The summary as one JSON object (pretty-printed, no trailing newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    /// The summary as one JSON object on one line (no trailing newline): what `--json` prints,
    /// one line per run.
    pub fn to_json_line(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }
}

impl Summary {
    /// What `pmc torques` prints: the trajectory, the torque table and the frequency limit.
    pub fn torques_text(&self) -> String {
        let mut text = String::new();
        // Writing into a String cannot fail.
        let _ = self
            .write_header(&mut text)
            .and_then(|()| write!(text, "\n{}", self.dynamics))
            .and_then(|()| self.write_outputs(&mut text));
        text
    }

    fn write_header(&self, f: &mut dyn fmt::Write) -> fmt::Result {
        let tr = &self.trajectory;
        let re = &self.reachability;
        writeln!(f, "{:<12}{}", "robot", self.robot)?;
        writeln!(
            f,
            "{:<12}{}, {} samples, cycle time {:.4} s",
            "trajectory", tr.source, tr.samples, tr.cycle_time_s
        )?;
        match &re.first_error {
            None => writeln!(f, "{:<12}yes, all {} samples", "reachable", tr.samples),
            Some(e) => writeln!(
                f,
                "{:<12}no, {} of {} samples; first: {e}",
                "reachable", re.unreachable_samples, tr.samples
            ),
        }
    }

    fn write_outputs(&self, f: &mut dyn fmt::Write) -> fmt::Result {
        if !self.outputs.is_empty() {
            writeln!(f)?;
            for (i, o) in self.outputs.iter().enumerate() {
                writeln!(
                    f,
                    "{:<12}{}",
                    if i == 0 { "wrote" } else { "" },
                    o.display()
                )?;
            }
        }
        Ok(())
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.motors;
        self.write_header(f)?;
        writeln!(
            f,
            "{:<12}worst {:.3} at t = {:.4} s",
            "condition", self.condition.worst, self.condition.t_s
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "{:<8}{:>14}{:>14}{:>16}",
            "motor", "peak speed", "peak speed", "peak accel"
        )?;
        writeln!(
            f,
            "{:<8}{:>14}{:>14}{:>16}",
            "", "(rad/s)", "(rpm)", "(rad/s^2)"
        )?;
        for p in &m.peaks {
            writeln!(
                f,
                "{:<8}{:>14.2}{:>14.1}{:>16.1}",
                p.name, p.peak_speed_rad_s, p.peak_speed_rpm, p.peak_acceleration_rad_s2
            )?;
        }
        writeln!(
            f,
            "{:<12}{:.1} rad/s ({:.0} rpm); highest peak is {:.1} % of it: {}",
            "max speed",
            m.max_speed_rad_s,
            m.max_speed_rpm,
            100.0 * m.speed_ratio,
            if m.speed_within_limit {
                "ok"
            } else {
                "EXCEEDED"
            }
        )?;
        write!(f, "\n{}", self.dynamics)?;
        self.write_sections(f)?;
        if self.sweep.is_none() {
            write!(f, "\n{}", crate::verdict::in_short(self))?;
        }
        self.write_outputs(f)?;
        let next = crate::verdict::next_steps(self);
        if !next.is_empty() {
            write!(f, "\n{next}")?;
        }
        Ok(())
    }
}

impl Summary {
    fn write_sections(&self, f: &mut dyn fmt::Write) -> fmt::Result {
        if let Some(s) = &self.schedule {
            write!(f, "\n{s}")?;
        }
        if let Some(s) = &self.simulation {
            write!(f, "\n{s}")?;
        }
        if let Some(s) = &self.sweep {
            write!(f, "\n{s}")?;
        }
        Ok(())
    }

    /// What `pmc schedule` prints: the trajectory, the schedule (before against after), the
    /// scheduled motion's limits and the `in short` block.
    pub fn schedule_text(&self) -> String {
        let mut text = String::new();
        let _ = self.write_header(&mut text);
        if let Some(s) = &self.schedule {
            let _ = write!(text, "\n{s}");
        }
        let _ = write_violations(&mut text, &self.dynamics.violations);
        let _ = write!(text, "\n{}", crate::verdict::in_short(self));
        let _ = self.write_outputs(&mut text);
        text
    }

    /// What `pmc simulate` prints: the trajectory, the schedule's key figures and the simulation.
    pub fn simulate_text(&self) -> String {
        let mut text = String::new();
        let _ = self.write_header(&mut text);
        if let Some(s) = &self.schedule {
            let _ = writeln!(
                text,
                "{:<12}{}: peak torque cut {}, peak acceleration cut {} (worst motor)",
                "schedule",
                s.method,
                cut_text(s.peak_torque_reduction),
                cut_text(s.peak_acceleration_reduction)
            );
        }
        if let Some(s) = &self.simulation {
            let _ = write!(text, "\n{s}");
        }
        let _ = write!(text, "\n{}", crate::verdict::in_short(self));
        let _ = self.write_outputs(&mut text);
        text
    }

    /// What `pmc sweep` prints: the sweep's tables.
    pub fn sweep_text(&self) -> String {
        let mut text = String::new();
        let _ = writeln!(text, "{:<12}{}", "robot", self.robot);
        if let Some(s) = &self.sweep {
            let _ = write!(text, "{s}");
        }
        let _ = self.write_outputs(&mut text);
        text
    }
}

/// The `limits` lines of a text summary: `all motors within limits`, or `LIMITS EXCEEDED:` and
/// the worst violation, then one line per further violation.
fn write_violations(f: &mut dyn fmt::Write, violations: &[Violation]) -> fmt::Result {
    match violations.split_first() {
        None => writeln!(f, "{:<12}all motors within limits", "limits"),
        Some((worst, rest)) => {
            writeln!(f, "{:<12}LIMITS EXCEEDED: {worst}", "limits")?;
            for v in rest {
                writeln!(f, "{:<12}also {v}", "")?;
            }
            Ok(())
        }
    }
}

impl fmt::Display for DynamicsSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        let coulomb = if o.coulomb {
            format!("on (smoothed over {} rad/s)", o.coulomb_smoothing)
        } else {
            "off".into()
        };
        let wrench = match &o.external_wrench {
            Some(w) => format!("force {:?} N, moment {:?} N m", w.force, w.moment),
            None => "none".into(),
        };
        writeln!(
            f,
            "{:<12}Coulomb friction {coulomb}; external wrench {wrench}",
            "dynamics"
        )?;
        writeln!(f)?;
        let head = [
            "peak torque",
            "at t",
            "RMS torque",
            "of peak",
            "of rated",
            "peak speed",
            "of max",
        ];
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
            "motor data",
            self.motor_peak_torque_nm,
            self.motor_rated_torque_nm,
            self.motor_max_speed_rad_s
        )?;
        let k = self
            .motors
            .iter()
            .position(|m| *m == self.hardest_motor)
            .unwrap_or(0);
        writeln!(
            f,
            "{:<12}motor {}, {:.1} % of its peak torque at t = {:.4} s",
            "hardest",
            motor_id(&self.hardest_motor),
            100.0 * self.peak_torque_ratio[k],
            self.hardest_motor_t_s,
        )?;
        write_violations(f, &self.violations)?;
        if let Some(l) = &self.frequency_limit {
            write!(f, "{l}")?;
        }
        Ok(())
    }
}

impl FrequencyLimitSummary {
    /// `3.533 Hz (motor 2L first)`, `not reached up to 20 Hz` or `exceeded even at 0.0195 Hz`.
    fn limit_text(&self, hz: Option<f64>, motor: Option<&str>) -> String {
        match (hz, motor) {
            (Some(hz), _) if hz >= self.f_max_hz => format!("not reached up to {hz} Hz"),
            (Some(hz), Some(m)) => format!("{hz:.3} Hz (motor {} first)", motor_id(m)),
            (Some(hz), None) => format!("{hz:.3} Hz"),
            (None, _) => format!(
                "exceeded even at {:.4} Hz",
                lowest_search_frequency(self.f_max_hz)
            ),
        }
    }
}

impl fmt::Display for FrequencyLimitSummary {
    /// Two lines: the highest frequency within every limit and the limit that binds, then the
    /// frequency of each limit.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.binding, self.highest_hz) {
            (Some(limit), Some(hz)) => writeln!(
                f,
                "{:<12}within every limit up to {hz:.3} Hz: {limit} binds{}",
                "frequency",
                self.binding_motor
                    .as_deref()
                    .map(|m| format!(" (motor {} first)", motor_id(m)))
                    .unwrap_or_default()
            )?,
            (Some(limit), None) => writeln!(
                f,
                "{:<12}{limit} exceeded even at {:.4} Hz",
                "frequency",
                lowest_search_frequency(self.f_max_hz)
            )?,
            (None, _) => writeln!(
                f,
                "{:<12}within every limit up to {} Hz (the search's f_max)",
                "frequency", self.f_max_hz
            )?,
        }
        let rms_motor = (self.binding == Some(Limit::RmsTorque))
            .then_some(self.binding_motor.as_deref())
            .flatten();
        let speed_motor = (self.binding == Some(Limit::Speed))
            .then_some(self.binding_motor.as_deref())
            .flatten();
        writeln!(
            f,
            "{:<12}peak torque {}; speed {}; RMS torque {} (to 1e-3 Hz)",
            "",
            self.limit_text(self.peak_torque_hz, self.first_motor.as_deref()),
            self.limit_text(self.speed_hz, speed_motor),
            self.limit_text(self.rms_torque_hz, rms_motor),
        )
    }
}

/// Largest entry.
fn max4(v: &[f64; 4]) -> f64 {
    v.iter().fold(0.0_f64, |m, &x| m.max(x))
}

/// Result of a max-frequency search, measured on the motion as run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaxFrequency {
    /// Highest Adept frequency with every motor within peak torque, maximum speed and rated RMS
    /// torque (Hz); `f_max` if never exceeded, `None` if exceeded even at [`lowest_search_frequency`].
    pub hz: Option<f64>,
    /// Which limit binds: `peak torque`, `speed` or `RMS torque` (`None` if not in range).
    pub limited_by: Option<String>,
    /// The highest frequency per limit (Hz).
    pub per_limit: pmc_dyn::FrequencyLimit,
}

/// A critical point of the unscheduled trajectory (a peak of one motor's curve above its RMS).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticalPointSummary {
    /// Time of the peak (s).
    pub t_s: f64,
    /// The motor with the highest peak there.
    pub motor: String,
    /// Peak value, in the unit of `signal`: N m for `torque`, rad/s^2 for `acceleration`.
    pub height: f64,
    /// RMS of that motor's curve (the unit of `height`).
    pub rms: f64,
    /// Where the peak crosses the RMS level, left and right (s).
    pub span_s: [f64; 2],
}

/// Velocity scheduling: the trajectory before and after, per motor (order of `motors`), every
/// figure measured on the motion as run (uniform at `sample_rate_hz`, the motion exact at every
/// sample) unless its name says `grid`. Every key with a physical unit names it (`_s`, `_hz`,
/// `_nm`, `_nm_s`, `_rad_s`, `_rad_s2`, `_rad_s3`); keys without one are counts, names or
/// dimensionless: reductions, ratios and `C_t` as fractions (0.3 = 30 %), `regions` in the
/// paper's symbols (`t_i`, `b_i` in s, `a_i` dimensionless).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduleSummary {
    /// The method.
    pub method: Method,
    /// What `smooth` minimised (`peak_torque` or `rms_torque`); `None` for the other methods.
    pub objective: Option<Objective>,
    /// Adept cycle frequency (Hz), `None` for a CSV trajectory.
    pub frequency_hz: Option<f64>,
    /// The curve whose peaks are the critical points.
    pub signal: Signal,
    /// Whether `C_t` wraps around the cycle.
    pub periodic: bool,
    /// The Gaussian regions of `C_t` (`t_i`, `B_i` in s; empty for `none` and `optimal`).
    pub regions: Vec<GaussianRegion>,
    /// The critical points of the unscheduled trajectory.
    pub critical_points: Vec<CriticalPointSummary>,
    /// Cycle time before (s).
    pub cycle_time_s: f64,
    /// Cycle time after (s): equal to `cycle_time_s` by construction.
    pub scheduled_cycle_time_s: f64,
    /// Smallest and largest `C_t` over the samples (-).
    pub c_t_range: [f64; 2],
    /// Rate at which the motion is evaluated (Hz): the controller's.
    pub sample_rate_hz: f64,
    /// Motor names: the order of the per-motor arrays.
    pub motors: [String; 4],
    /// Peak |tau| per motor before (N m).
    pub peak_torque_before_nm: [f64; 4],
    /// Peak |tau| per motor after (N m).
    pub peak_torque_after_nm: [f64; 4],
    /// RMS torque per motor before (N m).
    pub rms_torque_before_nm: [f64; 4],
    /// RMS torque per motor after (N m).
    pub rms_torque_after_nm: [f64; 4],
    /// Peak |psi_dd| per motor before (rad/s^2).
    pub peak_acceleration_before_rad_s2: [f64; 4],
    /// Peak |psi_dd| per motor after (rad/s^2).
    pub peak_acceleration_after_rad_s2: [f64; 4],
    /// Peak |psi_d| per motor before (rad/s).
    pub peak_speed_before_rad_s: [f64; 4],
    /// Peak |psi_d| per motor after (rad/s).
    pub peak_speed_after_rad_s: [f64; 4],
    /// Peak motor jerk per motor before (rad/s^3): change of the acceleration per sample period.
    pub peak_jerk_before_rad_s3: [f64; 4],
    /// The same after (rad/s^3).
    pub peak_jerk_after_rad_s3: [f64; 4],
    /// Peak torque rate per motor before (N m/s): change of the torque per sample period.
    pub peak_torque_rate_before_nm_s: [f64; 4],
    /// The same after (N m/s).
    pub peak_torque_rate_after_nm_s: [f64; 4],
    /// Highest peak torque over the motors' peak torque, before (-).
    pub peak_torque_ratio_before: f64,
    /// The same after (-).
    pub peak_torque_ratio_after: f64,
    /// Highest RMS torque over the motors' rated (continuous) torque, before (-): above 1 the
    /// motors overheat if the cycle runs back to back.
    pub rms_torque_ratio_before: f64,
    /// The same after (-).
    pub rms_torque_ratio_after: f64,
    /// The motors' rated (continuous) torque (N m).
    pub motor_rated_torque_nm: f64,
    /// `1 - max_m after / max_m before` of the peak torques: the worst motor's cut (-); `None`
    /// (JSON null with `peak_torque_reduction_note`, text "nothing to cut") when there is nothing to cut (a zero peak before: [`pmc_ctrl::schedule::relative_cut`]).
    pub peak_torque_reduction: Option<f64>,
    /// The same for the peak accelerations (-); `None` for a motionless cycle.
    pub peak_acceleration_reduction: Option<f64>,
    /// Why `peak_torque_reduction` is null ([`pmc_ctrl::schedule::NOTHING_TO_CUT`]); absent
    /// when there is a cut.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_torque_reduction_note: Option<String>,
    /// Why `peak_acceleration_reduction` is null (a motionless cycle: nothing to cut); absent
    /// when there is a cut.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_acceleration_reduction_note: Option<String>,
    /// The lowest peak torque of any re-timing with this cycle time, on the optimal's grid
    /// (the trajectory's samples, refined), as a fraction of the motors' peak torque (-): the
    /// bound no method goes below; a grid figure. `None` only where it was not computed
    /// (`pmc schedule --all` reports it once, as `optimal_bound`).
    pub optimal_grid_bound: Option<f64>,
    /// `peak_torque_ratio_after / optimal_grid_bound`: how far the schedule, as run, is from
    /// the bound (1 = on it) (-).
    pub of_bound: Option<f64>,
    /// For `smooth`: each rate bound against the motion's peak rate as run, `bound`
    /// (`torque_rate` in N m/s or `jerk` in rad/s^3), `limit`, `as_run`, `ratio` (-) and `met`
    /// (false where the re-timing could not keep it, e.g. on a coarse path); empty otherwise.
    pub rate_bounds: Vec<RateBoundCheck>,
    /// Highest Adept frequency within peak torque and speed, unscheduled (Hz); `None` for a CSV
    /// trajectory, with `max_frequency = false`, or if exceeded even at [`lowest_search_frequency`].
    pub max_frequency_before_hz: Option<f64>,
    /// The same, scheduled by `method` at every trial frequency (Hz).
    pub max_frequency_after_hz: Option<f64>,
    /// The highest frequency per limit and the binding limit and motor, unscheduled (the same
    /// object as `dynamics.frequency_limit`).
    pub max_frequency_per_limit_before: Option<FrequencyLimitSummary>,
    /// The same, scheduled.
    pub max_frequency_per_limit_after: Option<FrequencyLimitSummary>,
    /// Limit hit just above `max_frequency_before_hz`: `peak torque`, `speed` or `RMS torque`.
    pub max_frequency_limited_by_before: Option<String>,
    /// Limit hit just above `max_frequency_after_hz`.
    pub max_frequency_limited_by_after: Option<String>,
    /// Whether the max-frequency searches ran.
    pub max_frequency_searched: bool,
    /// Tolerance of the searches (Hz).
    pub max_frequency_tol_hz: f64,
    /// Upper end of the searches (Hz).
    pub max_frequency_f_max_hz: f64,
}

impl ScheduleSummary {
    /// From a schedule, the optimal bound at its cycle time (`bound`, if computed; the
    /// schedule's own for `optimal`) and the max-frequency searches unscheduled and scheduled
    /// (if they ran), up to `f_max` (Hz).
    pub fn new(
        s: &Schedule,
        settings: &ScheduleSettings,
        frequency: Option<f64>,
        robot: &PmcParams,
        bound: Option<f64>,
        (before, after): (Option<MaxFrequency>, Option<MaxFrequency>),
        f_max: f64,
    ) -> Self {
        let (b, a) = (&s.before.effort, &s.after.effort);
        let bound = s.optimal_bound.or(bound);
        let c_min = s.c_t.iter().copied().fold(f64::INFINITY, f64::min);
        let c_max = s.c_t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let peak = robot.motor.peak_torque;
        ScheduleSummary {
            method: s.method,
            objective: (s.method == Method::Smooth).then_some(settings.smooth.objective),
            frequency_hz: frequency,
            signal: settings.signal,
            periodic: settings.periodic,
            regions: s.regions.clone(),
            critical_points: s
                .critical_points
                .iter()
                .map(|c| CriticalPointSummary {
                    t_s: c.t,
                    motor: MOTORS[c.motor.min(3)].to_string(),
                    height: c.height,
                    rms: c.rms,
                    span_s: c.span,
                })
                .collect(),
            cycle_time_s: s.cycle_time(),
            scheduled_cycle_time_s: s.scheduled_cycle_time(),
            c_t_range: [c_min, c_max],
            sample_rate_hz: settings.sample_rate,
            motors: MOTORS.map(String::from),
            peak_torque_before_nm: b.peak_torque,
            peak_torque_after_nm: a.peak_torque,
            rms_torque_before_nm: b.rms_torque,
            rms_torque_after_nm: a.rms_torque,
            peak_acceleration_before_rad_s2: b.peak_acceleration,
            peak_acceleration_after_rad_s2: a.peak_acceleration,
            peak_speed_before_rad_s: b.peak_speed,
            peak_speed_after_rad_s: a.peak_speed,
            peak_jerk_before_rad_s3: b.peak_jerk,
            peak_jerk_after_rad_s3: a.peak_jerk,
            peak_torque_rate_before_nm_s: b.peak_torque_rate,
            peak_torque_rate_after_nm_s: a.peak_torque_rate,
            peak_torque_ratio_before: max4(&b.peak_torque) / peak,
            peak_torque_ratio_after: max4(&a.peak_torque) / peak,
            rms_torque_ratio_before: max4(&b.rms_torque) / robot.motor.rated_torque,
            rms_torque_ratio_after: max4(&a.rms_torque) / robot.motor.rated_torque,
            motor_rated_torque_nm: robot.motor.rated_torque,
            peak_torque_reduction: s.peak_torque_reduction(),
            peak_acceleration_reduction: s.peak_acceleration_reduction(),
            peak_torque_reduction_note: pmc_ctrl::schedule::cut_note(
                &b.peak_torque,
                &a.peak_torque,
            )
            .map(String::from),
            peak_acceleration_reduction_note: pmc_ctrl::schedule::cut_note(
                &b.peak_acceleration,
                &a.peak_acceleration,
            )
            .map(String::from),
            optimal_grid_bound: bound,
            of_bound: bound.map(|g| max4(&a.peak_torque) / peak / g),
            rate_bounds: s.rate_bounds.clone(),
            max_frequency_searched: before.is_some(),
            max_frequency_per_limit_before: before
                .as_ref()
                .map(|m| FrequencyLimitSummary::new(&m.per_limit, f_max)),
            max_frequency_per_limit_after: after
                .as_ref()
                .map(|m| FrequencyLimitSummary::new(&m.per_limit, f_max)),
            max_frequency_before_hz: before.as_ref().and_then(|m| m.hz),
            max_frequency_after_hz: after.as_ref().and_then(|m| m.hz),
            max_frequency_limited_by_before: before.and_then(|m| m.limited_by),
            max_frequency_limited_by_after: after.and_then(|m| m.limited_by),
            max_frequency_tol_hz: crate::pipeline::MAX_FREQUENCY_TOL,
            max_frequency_f_max_hz: f_max,
        }
    }

    /// `3.52 Hz (peak torque)` for the search before (`false`) or after (`true`).
    fn max_frequency_text(&self, after: bool) -> String {
        let (v, by) = if after {
            (
                self.max_frequency_after_hz,
                self.max_frequency_limited_by_after.as_deref(),
            )
        } else {
            (
                self.max_frequency_before_hz,
                self.max_frequency_limited_by_before.as_deref(),
            )
        };
        match (v, by) {
            (Some(v), Some(by)) => format!("{v:.2} Hz ({by})"),
            (Some(v), None) => format!(">= {v:.2} Hz (f_max)"),
            (None, _) if self.max_frequency_searched => {
                format!(
                    "< {:.3} Hz",
                    lowest_search_frequency(self.max_frequency_f_max_hz)
                )
            }
            (None, _) => "-".into(),
        }
    }
}

impl fmt::Display for ScheduleSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<12}method {}{}, cycle time {:.4} s before, {:.4} s after; C_t from {:.3} to {:.3}; as run at {} Hz",
            "schedule",
            self.method,
            match self.objective {
                Some(Objective::RmsTorque) => " (lowest RMS torque, within the peak torque)",
                _ => "",
            },
            self.cycle_time_s,
            self.scheduled_cycle_time_s,
            self.c_t_range[0],
            self.c_t_range[1],
            self.sample_rate_hz
        )?;
        if !self.regions.is_empty() {
            writeln!(
                f,
                "{:<12}{:>10}{:>10}{:>10}{:>10}",
                "regions", "t_i (s)", "t_i/T", "A_i", "B_i (s)"
            )?;
            for r in &self.regions {
                writeln!(
                    f,
                    "{:<12}{:>10.4}{:>10.3}{:>10.3}{:>10.4}",
                    "",
                    r.t_i,
                    r.t_i / self.cycle_time_s,
                    r.a_i,
                    r.b_i
                )?;
            }
        }
        writeln!(f)?;
        let head = [
            "peak torque",
            "after",
            "change",
            "peak accel",
            "after",
            "change",
        ];
        let units = ["(N m)", "(N m)", "(%)", "(rad/s^2)", "(rad/s^2)", "(%)"];
        for row in [head, units] {
            write!(f, "{:<8}", if row == head { "motor" } else { "" })?;
            for h in row {
                write!(f, "{h:>12}")?;
            }
            writeln!(f)?;
        }
        // A change from zero (a motionless cycle's accelerations) is not applicable.
        let change = |a: f64, b: f64| {
            if b > 0.0 {
                format!("{:+.1}", 100.0 * (a / b - 1.0))
            } else {
                "n/a".to_string()
            }
        };
        for (i, name) in self.motors.iter().enumerate() {
            let (tb, ta) = (self.peak_torque_before_nm[i], self.peak_torque_after_nm[i]);
            let (ab, aa) = (
                self.peak_acceleration_before_rad_s2[i],
                self.peak_acceleration_after_rad_s2[i],
            );
            writeln!(
                f,
                "{name:<8}{tb:>12.3}{ta:>12.3}{:>12}{ab:>12.1}{aa:>12.1}{:>12}",
                change(ta, tb),
                change(aa, ab)
            )?;
        }
        writeln!(
            f,
            "{:<12}peak torque {} (worst motor: {:.2} % -> {:.2} % of the motors' peak torque); peak acceleration {}",
            "cut",
            cut_text(self.peak_torque_reduction),
            100.0 * self.peak_torque_ratio_before,
            100.0 * self.peak_torque_ratio_after,
            cut_text(self.peak_acceleration_reduction)
        )?;
        writeln!(
            f,
            "{:<12}peak jerk {:.3e} -> {:.3e} rad/s^3, peak torque rate {:.1} -> {:.1} N m/s (worst motor, per sample period)",
            "rates",
            max4(&self.peak_jerk_before_rad_s3),
            max4(&self.peak_jerk_after_rad_s3),
            max4(&self.peak_torque_rate_before_nm_s),
            max4(&self.peak_torque_rate_after_nm_s)
        )?;
        for b in &self.rate_bounds {
            let label = if b.met { "rate bound" } else { "WARNING" };
            writeln!(f, "{label:<12}{b}")?;
        }
        writeln!(
            f,
            "{:<12}worst motor {:.3} -> {:.3} N m, {:.1} % -> {:.1} % of the rated {:.2} N m",
            "RMS torque",
            max4(&self.rms_torque_before_nm),
            max4(&self.rms_torque_after_nm),
            100.0 * self.rms_torque_ratio_before,
            100.0 * self.rms_torque_ratio_after,
            self.motor_rated_torque_nm
        )?;
        if let (Some(b), Some(of)) = (self.optimal_grid_bound, self.of_bound) {
            writeln!(
                f,
                "{:<12}lowest peak torque of any re-timing at this cycle time: {:.2} % of the motors' peak torque (on its grid); this schedule, as run, is {}",
                "bound",
                100.0 * b,
                if of - 1.0 < 5e-4 {
                    "on it".to_string()
                } else {
                    format!("{:.1} % above it", 100.0 * (of - 1.0))
                }
            )?;
        }
        if self.max_frequency_searched {
            writeln!(
                f,
                "{:<12}{} unscheduled, {} scheduled (within peak torque, speed and rated RMS torque, as run, to {} Hz)",
                "max freq",
                self.max_frequency_text(false),
                self.max_frequency_text(true),
                self.max_frequency_tol_hz
            )?;
            let hz = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2} Hz"));
            for (name, l) in [
                ("unscheduled", &self.max_frequency_per_limit_before),
                ("scheduled", &self.max_frequency_per_limit_after),
            ] {
                if let Some(l) = l {
                    writeln!(
                        f,
                        "{:<12}{name}: peak torque {}, speed {}, RMS torque {}",
                        "per limit",
                        hz(l.peak_torque_hz),
                        hz(l.speed_hz),
                        hz(l.rms_torque_hz)
                    )?;
                }
            }
        }
        Ok(())
    }
}

/// A fraction as a percentage with `decimals`, or "n/a" when not applicable.
/// A cut as `41.6 %`, or `none (nothing to cut)` where there was nothing to cut (the JSON's
/// `null` with its `*_note`).
fn cut_text(fraction: Option<f64>) -> String {
    match fraction {
        Some(v) => format!("{:.1} %", 100.0 * v),
        None => "none (nothing to cut: no motion before)".to_string(),
    }
}

fn percent(fraction: Option<f64>, decimals: usize) -> String {
    match fraction {
        Some(v) => format!("{:.*}", decimals, 100.0 * v),
        None => "n/a".to_string(),
    }
}

/// The paper's reported cuts (its Table 1 at 1 Hz, on its own, unpublished robot parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperCuts {
    /// Cut of the joint-acceleration peaks (-).
    pub peak_acceleration_reduction: f64,
    /// Cut of the torque peaks (-).
    pub peak_torque_reduction: f64,
}

/// One method of a comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodComparison {
    /// Peak-torque ratio after (as run) over the optimal's (as run): 1 is optimal (-).
    pub of_optimal: f64,
    /// The schedule's figures.
    #[serde(flatten)]
    pub schedule: ScheduleSummary,
}

/// `pmc schedule --all`: the methods side by side on one trajectory. Its own object, not a
/// [`Summary`] (it has no single trajectory as run, hence no `limits_ok`), but with the same
/// `version` and `robot`; each of `methods` is a [`ScheduleSummary`] with `of_optimal`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduleComparison {
    /// pmc version (as in [`Summary::version`]).
    pub version: String,
    /// Robot name (`name` of the robot parameters).
    pub robot: String,
    /// The trajectory (the object of [`Summary::trajectory`]).
    pub trajectory: TrajectorySummary,
    /// Adept cycle frequency (Hz), `None` for a CSV trajectory.
    pub frequency_hz: Option<f64>,
    /// Lowest peak torque of any re-timing at this cycle time, over the motors' peak torque,
    /// measured on the optimal's motion as run (-).
    pub optimal_bound: f64,
    /// What the paper reports for its Table 1.
    pub paper: PaperCuts,
    /// `none` (the baseline) first, then each method.
    pub methods: Vec<MethodComparison>,
}

impl ScheduleComparison {
    /// From the per-method summaries and the optimal bound; `robot` is the robot's name.
    pub fn new(
        robot: String,
        trajectory: TrajectorySummary,
        frequency: Option<f64>,
        optimal_bound: f64,
        rows: Vec<ScheduleSummary>,
    ) -> Self {
        let methods = rows
            .into_iter()
            .map(|s| MethodComparison {
                of_optimal: s.peak_torque_ratio_after / optimal_bound,
                schedule: s,
            })
            .collect();
        ScheduleComparison {
            version: crate::VERSION.into(),
            robot,
            trajectory,
            frequency_hz: frequency,
            optimal_bound,
            paper: PaperCuts {
                peak_acceleration_reduction: pmc_kin::timescale::PAPER_ACCELERATION_CUT,
                peak_torque_reduction: pmc_kin::timescale::PAPER_TORQUE_CUT,
            },
            methods,
        }
    }

    /// The comparison as one JSON object (pretty-printed, no trailing newline).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

impl fmt::Display for ScheduleComparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let tr = &self.trajectory;
        writeln!(
            f,
            "{:<12}{}, {} samples, cycle time {:.4} s",
            "trajectory", tr.source, tr.samples, tr.cycle_time_s
        )?;
        writeln!(
            f,
            "{:<12}lowest peak torque of any re-timing at this cycle time: {:.2} % of the motors' peak torque (the optimal's motion as run)",
            "optimal",
            100.0 * self.optimal_bound
        )?;
        let rate = self
            .methods
            .first()
            .map_or(f64::NAN, |m| m.schedule.sample_rate_hz);
        writeln!(
            f,
            "{:<12}every figure measured on the motion as run, uniform at {rate} Hz",
            "as run"
        )?;
        writeln!(f)?;
        let head = [
            "cycle time",
            "peak torque",
            "torque cut",
            "accel cut",
            "torque rate",
            "of optimal",
            "max frequency",
        ];
        let units = [
            "(s)",
            "(% of peak)",
            "(%)",
            "(%)",
            "(N m/s)",
            "(x)",
            "(Hz, limit)",
        ];
        for row in [head, units] {
            write!(f, "{:<11}", if row == head { "method" } else { "" })?;
            for (i, h) in row.iter().enumerate() {
                if i == 6 {
                    write!(f, "   {h}")?;
                } else {
                    write!(f, "{h:>12}")?;
                }
            }
            writeln!(f)?;
        }
        for m in &self.methods {
            let s = &m.schedule;
            writeln!(
                f,
                "{:<11}{:>12.4}{:>12.2}{:>12}{:>12}{:>12.1}{:>12.2}   {}",
                s.method.to_string(),
                s.scheduled_cycle_time_s,
                100.0 * s.peak_torque_ratio_after,
                percent(s.peak_torque_reduction, 1),
                percent(s.peak_acceleration_reduction, 1),
                max4(&s.peak_torque_rate_after_nm_s),
                m.of_optimal,
                s.max_frequency_text(true),
            )?;
        }
        writeln!(
            f,
            "{:<11}{:>12}{:>12}{:>12.1}{:>12.1}{:>12}{:>12}   (Table 1 at 1 Hz, on the paper's own robot)",
            "paper",
            "",
            "",
            100.0 * self.paper.peak_torque_reduction,
            100.0 * self.paper.peak_acceleration_reduction,
            "",
            "",
        )?;
        writeln!(f, "\n{:<12}cuts are of the worst motor's peak; \"of optimal\" = peak torque / the optimal's (1 = optimal); torque rate: worst motor, per sample period", "note")?;
        for m in &self.methods {
            for b in m.schedule.rate_bounds.iter().filter(|b| !b.met) {
                writeln!(f, "{:<12}{}: {b}", "WARNING", m.schedule.method)?;
            }
        }
        Ok(())
    }
}

/// The closed-loop simulation: the library's summary (steady state: the last cycle) and how it
/// was run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationReport {
    /// The reference's scheduling method (`None`: the trajectory as given).
    pub schedule: Option<Method>,
    /// Whether the inverse-dynamics feed-forward was added.
    pub feed_forward: bool,
    /// Stride of the `/sim/*` MCAP channels (control periods per message).
    pub mcap_stride: usize,
    /// The run's figures: `max_torque_nm` (per motor), `tracking_error`, `limits_ok`,
    /// `violations`, `closed_loop_poles_per_s`, ... ([`SimulationSummary`] names the keys).
    #[serde(flatten)]
    pub summary: SimulationSummary,
}

impl SimulationReport {
    /// From the simulation's summary and its settings.
    pub fn new(
        summary: SimulationSummary,
        controller: &ControllerSettings,
        schedule: Option<Method>,
        stride: usize,
    ) -> Self {
        SimulationReport {
            schedule,
            feed_forward: controller.uses_feed_forward(),
            mcap_stride: stride,
            summary,
        }
    }
}

/// Poles as `-12.3 +- 4.5i, -67.8` (conjugates once, duplicates once, slowest first).
fn poles_text(poles: &[[f64; 2]]) -> String {
    let mut p: Vec<[f64; 2]> = poles.iter().filter(|z| z[1] >= 0.0).copied().collect();
    p.sort_by(|a, b| b[0].total_cmp(&a[0]).then(a[1].total_cmp(&b[1])));
    p.dedup_by(|a, b| {
        (a[0] - b[0]).abs() <= 1e-6 * b[0].abs().max(1.0)
            && (a[1] - b[1]).abs() <= 1e-6 * b[1].abs().max(1.0)
    });
    let parts: Vec<String> = p
        .iter()
        .map(|z| {
            if z[1] > 0.0 {
                format!("{:.1} +- {:.1}i", z[0], z[1])
            } else {
                format!("{:.1}", z[0])
            }
        })
        .collect();
    parts.join(", ")
}

pub(crate) fn controller_name(kind: ControllerKind) -> &'static str {
    match kind {
        ControllerKind::Pid => "PID",
        ControllerKind::Lqr => "LQR",
        ControllerKind::FeedForward => "feed-forward only",
    }
}

impl fmt::Display for SimulationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.summary;
        let reference = match self.schedule {
            Some(m) => format!("scheduled ({m})"),
            None => "as given".into(),
        };
        let ff = if s.controller == ControllerKind::FeedForward {
            ""
        } else if self.feed_forward {
            " with feed-forward"
        } else {
            " without feed-forward"
        };
        writeln!(
            f,
            "{:<12}{}{ff} at {} Hz; {} cycle(s) of {:.4} s, reference {reference}; figures of the last cycle",
            "simulation",
            controller_name(s.controller),
            s.sample_rate,
            s.cycles,
            s.cycle_time
        )?;
        if !s.closed_loop_poles.is_empty() {
            writeln!(
                f,
                "{:<12}{} (1/s)",
                "poles",
                poles_text(&s.closed_loop_poles)
            )?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "{:<8}{:>12}{:>12}{:>12}{:>12}",
            "motor", "max torque", "RMS torque", "max speed", "max error"
        )?;
        writeln!(
            f,
            "{:<8}{:>12}{:>12}{:>12}{:>12}",
            "", "(N m)", "(N m)", "(rad/s)", "(mrad)"
        )?;
        for (i, name) in MOTORS.iter().enumerate() {
            writeln!(
                f,
                "{name:<8}{:>12.3}{:>12.3}{:>12.2}{:>12.3}",
                s.max_torque[i],
                s.rms_torque[i],
                s.max_speed[i],
                1e3 * s.tracking_error.joint_max_rad[i]
            )?;
        }
        let e = &s.tracking_error;
        writeln!(
            f,
            "{:<12}position max {:.4} mm, RMS {:.4} mm; orientation max {:.4} deg, RMS {:.4} deg",
            "tracking",
            e.position_max_mm,
            e.position_rms_mm,
            e.orientation_max_deg,
            e.orientation_rms_deg
        )?;
        writeln!(
            f,
            "{:<12}torque {} at the motors' peak torque; last cycle: {:.1} % of control periods commanded over peak torque, {:.1} % over max speed",
            "saturation",
            if s.saturate { "clipped" } else { "NOT clipped" },
            100.0 * s.torque_limit_fraction,
            100.0 * s.speed_limit_fraction
        )?;
        write_violations(f, &s.violations)?;
        if s.controller == ControllerKind::Lqr {
            writeln!(
                f,
                "{:<12}max |sigma_v_hat - sigma_v| = {:.3e} m/s",
                "observer", s.observer_error_max
            )?;
        }
        Ok(())
    }
}

/// The sweep: every configuration at every frequency.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Frequencies (Hz).
    pub frequencies_hz: Vec<f64>,
    /// Configuration names, in order.
    pub configs: Vec<String>,
    /// Each configuration's controller and scheduling method.
    pub config_settings: Vec<SweepConfig>,
    /// Cycles per run (the figures are of the last).
    pub cycles: usize,
    /// Wall time of the sweep (s).
    pub wall_time_s: f64,
    /// Number of failed runs (diverged, unreachable, ...).
    pub failed: usize,
    /// One point per frequency and configuration, frequency-major.
    pub points: Vec<SweepPoint>,
}

impl SweepSummary {
    /// From the sweep's points.
    pub fn new(
        frequencies: &[f64],
        configs: &[SweepConfig],
        points: Vec<SweepPoint>,
        settings: &SimulationSettings,
        wall_time_s: f64,
    ) -> Self {
        SweepSummary {
            frequencies_hz: frequencies.to_vec(),
            configs: configs.iter().map(|c| c.name.clone()).collect(),
            config_settings: configs.to_vec(),
            cycles: settings.cycles,
            wall_time_s,
            failed: points.iter().filter(|p| p.summary.is_none()).count(),
            points,
        }
    }

    fn point(&self, f: f64, config: &str) -> Option<&SweepPoint> {
        self.points
            .iter()
            .find(|p| p.frequency == f && p.config == config)
    }

    /// The sweep as CSV, one row per point (frequency-major); failed points have empty figures
    /// and their error.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("frequency_hz,config,ok,max_torque_nm");
        for prefix in ["max_torque", "rms_torque"] {
            for m in crate::MOTOR_IDS {
                let _ = write!(s, ",{prefix}_{m}_nm");
            }
        }
        s.push_str(",position_max_mm,position_rms_mm,orientation_max_deg,orientation_rms_deg,torque_limit_fraction,speed_limit_fraction,observer_error_max,error\n");
        for p in &self.points {
            let _ = write!(s, "{},{},", p.frequency, csv_field(&p.config));
            match &p.summary {
                Some(r) => {
                    let e = &r.tracking_error;
                    let _ = write!(s, "true,{}", max4(&r.max_torque));
                    for v in r.max_torque.iter().chain(&r.rms_torque) {
                        let _ = write!(s, ",{v}");
                    }
                    let _ = write!(
                        s,
                        ",{},{},{},{},{},{},{},",
                        e.position_max_mm,
                        e.position_rms_mm,
                        e.orientation_max_deg,
                        e.orientation_rms_deg,
                        r.torque_limit_fraction,
                        r.speed_limit_fraction,
                        r.observer_error_max
                    );
                }
                None => {
                    s.push_str("false");
                    s.push_str(&",".repeat(16));
                }
            }
            s.push_str(&csv_field(p.error.as_deref().unwrap_or("")));
            s.push('\n');
        }
        s
    }
}

/// A CSV field, quoted if it holds a comma, a quote or a line break.
fn csv_field(v: &str) -> String {
    if v.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

impl fmt::Display for SweepSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.points.len();
        writeln!(
            f,
            "{:<12}{} frequencies x {} configurations = {n} runs of {} cycle(s), {:.1} s wall time{}",
            "sweep",
            self.frequencies_hz.len(),
            self.configs.len(),
            self.cycles,
            self.wall_time_s,
            if self.failed > 0 { format!(", {} FAILED", self.failed) } else { String::new() }
        )?;
        let w = self
            .configs
            .iter()
            .map(|c| c.len())
            .max()
            .unwrap_or(0)
            .max(9)
            + 2;
        for (title, value) in [
            (
                "max torque, worst motor (N m)",
                (|s: &SimulationSummary| max4(&s.max_torque)) as fn(&SimulationSummary) -> f64,
            ),
            (
                "position tracking error, max (mm)",
                |s: &SimulationSummary| s.tracking_error.position_max_mm,
            ),
        ] {
            writeln!(f, "\n{title}")?;
            write!(f, "{:<10}", "f (Hz)")?;
            for c in &self.configs {
                write!(f, "{c:>w$}")?;
            }
            writeln!(f)?;
            for &fr in &self.frequencies_hz {
                write!(f, "{fr:<10.3}")?;
                for c in &self.configs {
                    let cell = match self.point(fr, c).and_then(|p| p.summary.as_ref()) {
                        Some(s) => format!("{:.4}", value(s)),
                        None => "failed".into(),
                    };
                    write!(f, "{cell:>w$}")?;
                }
                writeln!(f)?;
            }
        }
        let failed: Vec<&SweepPoint> = self.points.iter().filter(|p| p.summary.is_none()).collect();
        if !failed.is_empty() {
            writeln!(f)?;
            for p in failed {
                writeln!(
                    f,
                    "{:<12}{} at {} Hz: {}",
                    "failed",
                    p.config,
                    p.frequency,
                    p.error.as_deref().unwrap_or("?")
                )?;
            }
        }
        Ok(())
    }
}
