//! Closed-loop simulation: the full 11-body plant of `pmc-dyn` integrated by its RK4, a digital
//! controller (LQR with the minimum-order observer, or the joint PID) sampled at `f_s` with a
//! zero-order hold on the torque, encoder angles as the only measurement.
//!
//! Per control period `h = 1/f_s`, at `t_k = k h`:
//! 1. measure the motor angles (optionally quantised to the encoder's counts per turn);
//! 2. take the reference at `t_k` (quintic Hermite interpolation of the Cartesian reference,
//!    inverse kinematics, and the inverse dynamics for the feed-forward `tau_d`). It does not
//!    depend on the plant, so when a cycle holds a whole number of control periods it is
//!    evaluated for one cycle before the run, in parallel, and reused every cycle (an
//!    unreachable reference fails before the run starts); otherwise it is evaluated as the run
//!    reaches each instant;
//! 3. LQR: `sigma_p = J_p psi_m`, `sigma_v` from the observer, `tau = K (sigma_d - sigma) + tau_d`
//!    (eq. 17); the observer runs on the error model of eq. (13) (`e = sigma - sigma_d`, input
//!    `v = tau - tau_d`), which the feed-forward makes accurate, rather than on the drive model
//!    alone, whose mismatch with the coupled robot would bias the speed estimate; PID: `tau = PID(psi_ref - psi_m, psi_d_ref - psi_d_m) (+ tau_d)` with the speed
//!    from the encoder's backward difference, as a servo drive measures it;
//! 4. saturate at the motors' peak torque (unless `saturate = false`); hold over `[t_k, t_k + h]`;
//! 5. integrate the plant by `substeps` RK4 steps; the first stage reuses the configuration
//!    (forward kinematics) that also gives the gripper's tracking error.
//!
//! The limits are checked on what the controller commands and applies at its rate: the commanded
//! torque (before saturation) against the peak torque and the plant's speed against the maximum
//! speed at every control instant of the run, the RMS of the applied torque over the last cycle
//! against the rated torque ([`SimulationSummary::violations`]).
//!
//! A run whose motor-angle error exceeds `max_tracking_error`, that leaves the workspace, or
//! produces a non-finite value stops with [`DynError::Diverged`] (time and state), wrapped in
//! [`SimError::Dynamics`].

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use pmc_dyn::simulate::{split, state, State};
use pmc_dyn::{rk4_step, rk4_step_from, sort_violations, DynError, Dynamics, Limit, Violation};
use pmc_kin::{Hint, Joints, KinError, Motion, PmcParams, Pose};

use crate::drive::{DriveModels, DriveOptions};
use crate::error::CtrlError;
use crate::lqr::{LqrController, LqrWeights};
use crate::observer::{ObserverConfig, RobotObserver};
use crate::pid::{JointPid, PidConfig};

/// A simulation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    /// The reference is not reachable.
    #[error("reference at t = {t:.6} s: {source}")]
    Reference {
        /// Time (s).
        t: f64,
        /// The kinematic error.
        #[source]
        source: KinError,
    },
    /// Controller design failed.
    #[error(transparent)]
    Control(#[from] CtrlError),
    /// Dynamics failed, or the run diverged ([`DynError::Diverged`]: time and state).
    #[error(transparent)]
    Dynamics(#[from] DynError),
    /// A setting is invalid.
    #[error("simulation: {key} = {value} {reason}")]
    Invalid {
        /// Which setting.
        key: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
}

/// Which controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Independent joint PID (the paper's baseline).
    Pid,
    /// LQR on normalised C-drive states with the minimum-order observer (the paper's).
    Lqr,
    /// No feedback: the inverse-dynamics feed-forward alone (open loop; for verifying the plant).
    FeedForward,
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pid" => Ok(ControllerKind::Pid),
            "lqr" => Ok(ControllerKind::Lqr),
            "feedforward" => Ok(ControllerKind::FeedForward),
            _ => Err(format!(
                "unknown controller `{s}` (expected pid, lqr or feedforward)"
            )),
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ControllerKind::Pid => "pid",
            ControllerKind::Lqr => "lqr",
            ControllerKind::FeedForward => "feedforward",
        })
    }
}

/// Controller settings (the scenario's `[controller]` section).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// Which controller.
    pub kind: ControllerKind,
    /// Controller (and observer) sample rate `f_s` (Hz).
    pub sample_rate: f64,
    /// Add the inverse-dynamics feed-forward `tau_d`. `None`: on for the LQR (eq. 17), off for
    /// the PID (a standard decentralised servo loop, the paper's baseline).
    pub feed_forward: Option<bool>,
    /// Design the drive models with the limb's inertia reflected at the reference's start pose
    /// (otherwise only the drives' own bodies).
    pub limb_inertia: bool,
    /// LQR weights (normalised units).
    pub lqr: LqrWeights,
    /// Observer design (`sample_rate` is overridden by the controller's).
    pub observer: ObserverConfig,
    /// PID design (`sample_rate` and `feed_forward` are overridden by the controller's).
    pub pid: PidConfig,
}

impl ControllerSettings {
    /// Whether the feed-forward is applied (see [`ControllerSettings::feed_forward`]).
    pub fn uses_feed_forward(&self) -> bool {
        match self.kind {
            ControllerKind::FeedForward => true,
            ControllerKind::Lqr => self.feed_forward.unwrap_or(true),
            ControllerKind::Pid => self.feed_forward.unwrap_or(false),
        }
    }

    /// Checks the settings that do not depend on the robot (the sample rate, the LQR weights),
    /// naming the first invalid one by its key in the scenario's `[controller]` table. The one
    /// place these rules live: [`simulate`] calls it, the scenario adds its key path.
    pub fn validate(&self) -> Result<(), SimError> {
        let fs = self.sample_rate;
        if !(fs.is_finite() && fs > 0.0) {
            return Err(SimError::Invalid {
                key: "controller.sample_rate",
                value: fs,
                reason: "must be positive and finite (Hz)",
            });
        }
        self.lqr.validate()?;
        Ok(())
    }
}

impl Default for ControllerSettings {
    fn default() -> Self {
        ControllerSettings {
            kind: ControllerKind::Lqr,
            sample_rate: 10_000.0,
            feed_forward: None,
            limb_inertia: true,
            lqr: LqrWeights::default(),
            observer: ObserverConfig::default(),
            pid: PidConfig::default(),
        }
    }
}

/// Simulation settings (the scenario's `[simulation]` section).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSettings {
    /// Number of cycles of the (periodic) reference to run; the last one is the steady state.
    pub cycles: usize,
    /// RK4 steps per control period.
    pub substeps: usize,
    /// Encoder resolution (counts per motor turn); `None` for ideal angles.
    pub encoder_counts: Option<u32>,
    /// Saturate the applied torque at the motors' peak torque (default true, as a servo drive
    /// does; false lets the plant take any torque the controller commands).
    pub saturate: bool,
    /// Initial motor-angle error (rad), added to the reference's start.
    pub initial_error: [f64; 4],
    /// Motor-angle error (rad) beyond which the run is declared diverged.
    pub max_tracking_error: f64,
    /// Evaluate the feed-forward at every RK4 stage instead of holding it (for verifying the
    /// plant against the reference; a real controller holds it).
    pub continuous_feed_forward: bool,
    /// Keep the time histories (false for sweeps: only the summary).
    pub record: bool,
}

impl SimulationSettings {
    /// Checks every setting, naming the first invalid one by its key in the scenario's
    /// `[simulation]` table. The one place these rules live: [`simulate`] calls it, the scenario
    /// adds its key path.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key, value, reason| Err(SimError::Invalid { key, value, reason });
        if self.cycles == 0 {
            return bad("simulation.cycles", 0.0, "must be at least 1");
        }
        if self.substeps == 0 {
            return bad("simulation.substeps", 0.0, "must be at least 1");
        }
        if self.encoder_counts == Some(0) {
            return bad("simulation.encoder_counts", 0.0, "must be at least 1");
        }
        if !(self.max_tracking_error.is_finite() && self.max_tracking_error > 0.0) {
            return bad(
                "simulation.max_tracking_error",
                self.max_tracking_error,
                "must be positive and finite (rad)",
            );
        }
        if let Some(&e) = self.initial_error.iter().find(|e| !e.is_finite()) {
            return bad("simulation.initial_error", e, "must be finite (rad)");
        }
        Ok(())
    }
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            cycles: 3,
            substeps: 1,
            encoder_counts: None,
            saturate: true,
            initial_error: [0.0; 4],
            max_tracking_error: 0.5,
            continuous_feed_forward: false,
            record: true,
        }
    }
}

/// The reference at one instant.
#[derive(Clone, Copy, Debug)]
struct RefPoint {
    x: Pose,
    psi: Joints,
    psi_d: Joints,
    tau_d: Joints,
}

/// A periodic reference built from one cycle of a Cartesian trajectory.
struct Reference<'a> {
    motion: &'a dyn Motion,
    dynamics: &'a Dynamics,
    period: f64,
}

impl<'a> Reference<'a> {
    /// The reference at time `t` (s): pose, motor angles and speeds by inverse kinematics, and
    /// the inverse-dynamics feed-forward. `hint` is the interpolation interval of the previous
    /// call (sequential access).
    fn at(&self, t: f64, hint: &mut Hint) -> Result<RefPoint, SimError> {
        let local = t - (t / self.period).floor() * self.period;
        let (x, xd, xdd) = self.motion.state_at(local, hint);
        let kin = &self.dynamics.bodies.kin;
        let cfg = kin
            .configuration(&x)
            .map_err(|source| SimError::Reference { t, source })?;
        let js = kin.joint_state_at(&cfg, &xd, &xdd);
        let tau_d = self
            .dynamics
            .inverse_dynamics_at(&cfg, &js.psi_d, &js.psi_dd)
            .total;
        Ok(RefPoint {
            x,
            psi: js.psi,
            psi_d: js.psi_d,
            tau_d,
        })
    }

    /// The reference at the control instants `k h`, `k = 0..n`, evaluated in parallel (rayon;
    /// it does not depend on the plant). An unreachable point gives the error of the earliest.
    fn table(&self, h: f64, n: usize) -> Result<Vec<RefPoint>, SimError> {
        use rayon::prelude::*;
        let points: Vec<Result<RefPoint, SimError>> = (0..n)
            .into_par_iter()
            .with_min_len(256)
            .map_init(Hint::default, |hint, k| self.at(k as f64 * h, hint))
            .collect();
        points.into_iter().collect()
    }
}

/// The reference at the control instants of a run.
enum ReferenceSamples {
    /// One period's worth, evaluated before the run and reused every cycle: the period holds
    /// a whole number of control periods, so every cycle samples the same instants.
    Periodic(Vec<RefPoint>),
    /// Evaluated as the run reaches each instant (the sampling drifts from cycle to cycle).
    OnTheFly { hint: Hint },
}

impl ReferenceSamples {
    fn new(refs: &Reference, h: f64) -> Result<Self, SimError> {
        let per_period = refs.period / h;
        let n = per_period.round();
        if n >= 1.0 && (per_period - n).abs() <= 1e-9 * n {
            Ok(ReferenceSamples::Periodic(refs.table(h, n as usize)?))
        } else {
            Ok(ReferenceSamples::OnTheFly {
                hint: Hint::default(),
            })
        }
    }

    /// The reference at control period `k` (time `k h`).
    fn get(&mut self, refs: &Reference, k: usize, h: f64) -> Result<RefPoint, SimError> {
        match self {
            ReferenceSamples::Periodic(table) => Ok(table[k % table.len()]),
            ReferenceSamples::OnTheFly { hint } => refs.at(k as f64 * h, hint),
        }
    }
}

/// Time histories of a run (one entry per control period).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimulationHistory {
    /// Control instants (s).
    pub t: Vec<f64>,
    /// Motor angles (rad), true.
    pub psi: Vec<Joints>,
    /// Motor speeds (rad/s), true.
    pub psi_d: Vec<Joints>,
    /// Reference motor angles (rad).
    pub psi_ref: Vec<Joints>,
    /// Feed-forward torque (N m).
    pub tau_ff: Vec<Joints>,
    /// Feedback torque, applied minus feed-forward (N m).
    pub tau_fb: Vec<Joints>,
    /// Commanded torque, before saturation (N m).
    pub tau_commanded: Vec<Joints>,
    /// Applied torque after saturation (N m).
    pub tau: Vec<Joints>,
    /// Observer estimate of `sigma_v` (m/s; LQR only, else zeros).
    pub sigma_v_hat: Vec<Vector4<f64>>,
    /// True `sigma_v` (m/s).
    pub sigma_v: Vec<Vector4<f64>>,
    /// Gripper position error (mm) through forward kinematics.
    pub position_error_mm: Vec<f64>,
    /// Gripper orientation error (deg).
    pub orientation_error_deg: Vec<f64>,
    /// Pose of the plant (m, rad).
    pub pose: Vec<Pose>,
    /// Reference pose (m, rad).
    pub pose_ref: Vec<Pose>,
}

impl SimulationHistory {
    /// Empty histories with room for `n` control periods.
    fn with_capacity(n: usize) -> Self {
        SimulationHistory {
            t: Vec::with_capacity(n),
            psi: Vec::with_capacity(n),
            psi_d: Vec::with_capacity(n),
            psi_ref: Vec::with_capacity(n),
            tau_ff: Vec::with_capacity(n),
            tau_fb: Vec::with_capacity(n),
            tau_commanded: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            sigma_v_hat: Vec::with_capacity(n),
            sigma_v: Vec::with_capacity(n),
            position_error_mm: Vec::with_capacity(n),
            orientation_error_deg: Vec::with_capacity(n),
            pose: Vec::with_capacity(n),
            pose_ref: Vec::with_capacity(n),
        }
    }
}

/// Tracking error at the gripper over the steady-state cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    /// Largest position error (mm).
    pub position_max_mm: f64,
    /// RMS position error (mm).
    pub position_rms_mm: f64,
    /// Largest orientation error (deg).
    pub orientation_max_deg: f64,
    /// RMS orientation error (deg).
    pub orientation_rms_deg: f64,
    /// Largest motor-angle error per motor (rad).
    pub joint_max_rad: [f64; 4],
}

/// Summary of a run (steady state: the last cycle). Serialised (the `pmc` summary's
/// `simulation`) with the unit in every key that has one: `sample_rate_hz`, `cycle_time_s`,
/// `max_torque_nm`, `rms_torque_nm`, `max_speed_rad_s`, `observer_error_max_m_s`,
/// `closed_loop_poles_per_s`; the fractions (`torque_limit_fraction`, ...) are dimensionless.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationSummary {
    /// Controller used.
    pub controller: ControllerKind,
    /// Sample rate (Hz).
    #[serde(rename = "sample_rate_hz")]
    pub sample_rate: f64,
    /// Cycle time of the reference (s).
    #[serde(rename = "cycle_time_s")]
    pub cycle_time: f64,
    /// Cycles run.
    pub cycles: usize,
    /// Largest applied `|tau|` per motor (N m).
    #[serde(rename = "max_torque_nm")]
    pub max_torque: [f64; 4],
    /// RMS applied torque per motor (N m).
    #[serde(rename = "rms_torque_nm")]
    pub rms_torque: [f64; 4],
    /// Largest `|psi_d|` per motor (rad/s).
    #[serde(rename = "max_speed_rad_s")]
    pub max_speed: [f64; 4],
    /// Tracking error at the gripper.
    pub tracking_error: TrackingError,
    /// Fraction of control periods with some motor commanded beyond its peak torque (before
    /// saturation; last cycle).
    pub torque_limit_fraction: f64,
    /// Fraction of control periods with some motor beyond its maximum speed (last cycle).
    pub speed_limit_fraction: f64,
    /// Whether the applied torque was clipped at the motors' peak torque.
    pub saturate: bool,
    /// No motor over any limit (`violations` is empty).
    pub limits_ok: bool,
    /// Every motor over a limit, worst first: the commanded torque (before saturation) over the
    /// peak torque and the speed over the maximum speed at any control instant of the run; the
    /// RMS of the applied torque over the last cycle over the rated torque.
    pub violations: Vec<Violation>,
    /// Largest observer error `|sigma_v_hat - sigma_v|` (m/s; LQR only).
    #[serde(rename = "observer_error_max_m_s")]
    pub observer_error_max: f64,
    /// Closed-loop poles of the LQR design (1/s, `[re, im]`), or the PID's placed pole.
    #[serde(rename = "closed_loop_poles_per_s")]
    pub closed_loop_poles: Vec<[f64; 2]>,
}

/// Result of a closed-loop run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationResult {
    /// Time histories (empty unless `record`).
    pub history: SimulationHistory,
    /// The summary.
    pub summary: SimulationSummary,
}

enum Controller {
    FeedForward,
    Pid(Box<JointPid>),
    Lqr(Box<(LqrController, RobotObserver)>),
}

/// Simulate the robot tracking one cycle of `reference` (a Cartesian trajectory over
/// `[0, T]`, repeated `cycles` times) under `controller`.
pub fn simulate(
    params: &PmcParams,
    dynamics: &Dynamics,
    reference: &dyn Motion,
    controller: &ControllerSettings,
    settings: &SimulationSettings,
) -> Result<SimulationResult, SimError> {
    controller.validate()?;
    settings.validate()?;
    let fs = controller.sample_rate;
    let period = reference.duration();
    let f = 1.0 / period;
    let h = 1.0 / fs;
    let refs = Reference {
        motion: reference,
        dynamics,
        period,
    };
    let mut samples = ReferenceSamples::new(&refs, h)?;
    let r0 = samples.get(&refs, 0, h)?;
    let options = if controller.limb_inertia {
        DriveOptions::with_limb_inertia_at(r0.x)
    } else {
        DriveOptions::own_bodies()
    };
    let mut poles = Vec::new();
    let mut ctrl = match controller.kind {
        ControllerKind::FeedForward => Controller::FeedForward,
        ControllerKind::Pid => {
            let config = PidConfig {
                sample_rate: fs,
                feed_forward: controller.uses_feed_forward(),
                ..controller.pid
            };
            poles.push([-config.omega_c(), 0.0]);
            Controller::Pid(Box::new(JointPid::design(params, &options, config)?))
        }
        ControllerKind::Lqr => {
            let models = DriveModels::new(params, &options)?;
            let lqr = LqrController::from_models(&models, f, &controller.lqr)?;
            poles = lqr
                .closed_loop_poles()
                .iter()
                .map(|z| [z.re, z.im])
                .collect();
            let config = ObserverConfig {
                sample_rate: fs,
                ..controller.observer
            };
            let observer =
                RobotObserver::new(&models.state_space(f)?, lqr.fastest_pole(), &config)?;
            Controller::Lqr(Box::new((lqr, observer)))
        }
    };
    let motor = &params.motor;
    let quantum = settings
        .encoder_counts
        .map(|c| 2.0 * std::f64::consts::PI / c.max(1) as f64);
    let measure = |psi: &Joints| match quantum {
        Some(q) => psi.map(|v| (v / q).round() * q),
        None => *psi,
    };
    let psi0 = r0.psi + Joints::from(settings.initial_error);
    let mut x: State = state(&psi0, &r0.psi_d);
    if let Controller::Lqr(b) = &mut ctrl {
        let (lqr, obs) = &mut **b;
        // The observer runs on the error dynamics of eq. (13), e = sigma - sigma_d with input
        // v = tau - tau_d: start from the measured position error and zero speed error.
        obs.reset(
            &(lqr.norm.sigma(&measure(&psi0), &r0.psi_d) - lqr.norm.sigma(&r0.psi, &r0.psi_d)),
        );
    }
    let steps = (settings.cycles as f64 * period * fs).round() as usize;
    let steady_from = ((settings.cycles - 1) as f64 * period * fs).round() as usize;
    let mut hist = if settings.record {
        SimulationHistory::with_capacity(steps)
    } else {
        SimulationHistory::default()
    };
    let mut tau_prev = r0.tau_d;
    let mut tau_d_prev = r0.tau_d;
    let mut psi_m_prev = measure(&psi0);
    let mut stats = Stats::default();
    let mut peaks = RunPeaks::default();
    let mut clipped_periods = 0_usize;
    for k in 0..steps {
        let t = k as f64 * h;
        let (psi, psi_d) = split(&x);
        let r = samples.get(&refs, k, h)?;
        let diverged = |reason: String| {
            SimError::Dynamics(DynError::Diverged {
                t,
                psi: psi.into(),
                psi_d: psi_d.into(),
                reason,
            })
        };
        let err = (r.psi - psi).amax();
        if !(err <= settings.max_tracking_error) {
            let clipped = if clipped_periods > 0 {
                format!(
                    ", with the torque clipped at the motors' {} N m peak torque in {:.1} % of the control periods so far (the motors cannot follow; saturate = false lifts the clip)",
                    motor.peak_torque,
                    100.0 * clipped_periods as f64 / k as f64
                )
            } else {
                String::new()
            };
            return Err(diverged(format!(
                "motor-angle error {err:.4} rad exceeds {} rad{clipped}",
                settings.max_tracking_error
            )));
        }
        let psi_m = measure(&psi);
        let speed_m = if k == 0 {
            r.psi_d
        } else {
            (psi_m - psi_m_prev) * fs
        };
        psi_m_prev = psi_m;
        let ff = if controller.uses_feed_forward() {
            r.tau_d
        } else {
            Joints::zeros()
        };
        let (mut tau, sv_hat) = match &mut ctrl {
            Controller::FeedForward => (r.tau_d, Vector4::zeros()),
            Controller::Pid(pid) => (
                pid.step(&psi_m, &speed_m, &r.psi, &r.psi_d, &r.tau_d),
                Vector4::zeros(),
            ),
            Controller::Lqr(b) => {
                let (lqr, obs) = &mut **b;
                let sp = lqr.norm.sigma_p(&psi_m);
                let sigma_d = lqr.norm.sigma(&r.psi, &r.psi_d);
                let e_p = sp - sigma_d.fixed_rows::<4>(0);
                // Observer of the speed error from the position error and v = tau - tau_d over
                // the last period (the linear model is the error model of eq. 13, which the
                // inverse-dynamics feed-forward makes accurate); sigma_v = sigma_v_d + e_v.
                let e_v = obs.step(&e_p, &(tau_prev - tau_d_prev));
                let sv = sigma_d.fixed_rows::<4>(4) + e_v;
                (lqr.torque_split(&sp, &sv, &sigma_d, &ff), sv)
            }
        };
        let over_torque = tau.iter().any(|v| v.abs() > motor.peak_torque);
        let tau_commanded = tau;
        if settings.saturate && over_torque {
            clipped_periods += 1;
        }
        if settings.saturate {
            tau = tau.map(|v| v.clamp(-motor.peak_torque, motor.peak_torque));
        }
        if !tau.iter().all(|v| v.is_finite()) {
            return Err(diverged(format!(
                "torque {:?} N m is not finite",
                tau.as_slice()
            )));
        }
        // The plant's configuration, as its dynamics sees it (also the first RK4 stage's).
        let cfg = dynamics
            .configuration(&psi)
            .map_err(|e| diverged(e.to_string()))?;
        let dx = cfg.pose - r.x;
        let pos_mm = 1e3 * dx.fixed_rows::<3>(0).norm();
        let ori_deg = dx[3].abs().to_degrees();
        peaks.add(t, &tau_commanded, &psi_d);
        if k >= steady_from {
            stats.add_peak_time(t, &tau);
            stats.add(
                &tau,
                &psi_d,
                &(r.psi - psi),
                pos_mm,
                ori_deg,
                over_torque,
                psi_d.iter().any(|v| v.abs() > motor.max_speed),
            );
        }
        if let Controller::Lqr(b) = &ctrl {
            let sv_true = b.0.norm.sigma_v(&psi_d);
            stats.observer = stats.observer.max((sv_hat - sv_true).amax());
            if settings.record {
                hist.sigma_v.push(sv_true);
            }
        } else if settings.record {
            hist.sigma_v.push(Vector4::zeros());
        }
        if settings.record {
            hist.t.push(t);
            hist.psi.push(psi);
            hist.psi_d.push(psi_d);
            hist.psi_ref.push(r.psi);
            hist.tau_ff.push(ff);
            hist.tau_fb.push(tau - ff);
            hist.tau_commanded.push(tau_commanded);
            hist.tau.push(tau);
            hist.sigma_v_hat.push(sv_hat);
            hist.position_error_mm.push(pos_mm);
            hist.orientation_error_deg.push(ori_deg);
            hist.pose.push(cfg.pose);
            hist.pose_ref.push(r.x);
        }
        // Plant over [t, t + h].
        let dt = h / settings.substeps as f64;
        for j in 0..settings.substeps {
            let ts = t + j as f64 * dt;
            x = if settings.continuous_feed_forward {
                let fb = tau - ff;
                let mut deriv = |tt: f64, s: &State| -> Result<State, SimError> {
                    let tau_t = fb + refs.at(tt, &mut Hint::default())?.tau_d;
                    dynamics.state_derivative(s, &tau_t).map_err(SimError::from)
                };
                rk4_step(&mut deriv, ts, &x, dt)
            } else {
                let mut deriv =
                    |_t: f64, s: &State| dynamics.state_derivative(s, &tau).map_err(SimError::from);
                let k1 = if j == 0 {
                    dynamics
                        .state_derivative_at(&cfg, &x, &tau)
                        .map_err(SimError::from)
                } else {
                    deriv(ts, &x)
                };
                k1.and_then(|k1| rk4_step_from(&mut deriv, ts, &x, &k1, dt))
            }
            .map_err(|e| diverged(e.to_string()))?;
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(diverged("state is not finite".into()));
        }
        tau_prev = tau;
        tau_d_prev = r.tau_d;
    }
    let n = stats.count.max(1) as f64;
    let rms_torque: [f64; 4] = (stats.sq_tau / n).map(f64::sqrt).into();
    let mut violations = Vec::new();
    for m in 0..4 {
        let checks = [
            (
                Limit::PeakTorque,
                peaks.torque_time[m],
                peaks.torque[m],
                motor.peak_torque,
            ),
            (
                Limit::Speed,
                peaks.speed_time[m],
                peaks.speed[m],
                motor.max_speed,
            ),
            (
                Limit::RmsTorque,
                stats.max_tau_time[m],
                rms_torque[m],
                motor.rated_torque,
            ),
        ];
        for (limit, t, value, rating) in checks {
            violations.extend(Violation::check(limit, m, t, value, rating));
        }
    }
    sort_violations(&mut violations);
    let summary = SimulationSummary {
        controller: controller.kind,
        sample_rate: fs,
        cycle_time: period,
        cycles: settings.cycles,
        max_torque: stats.max_tau.into(),
        rms_torque,
        max_speed: stats.max_speed.into(),
        tracking_error: TrackingError {
            position_max_mm: stats.pos_max,
            position_rms_mm: (stats.pos_sq / n).sqrt(),
            orientation_max_deg: stats.ori_max,
            orientation_rms_deg: (stats.ori_sq / n).sqrt(),
            joint_max_rad: stats.joint_max.into(),
        },
        torque_limit_fraction: stats.over_torque as f64 / n,
        speed_limit_fraction: stats.over_speed as f64 / n,
        saturate: settings.saturate,
        limits_ok: violations.is_empty(),
        violations,
        observer_error_max: stats.observer,
        closed_loop_poles: poles,
    };
    Ok(SimulationResult {
        history: hist,
        summary,
    })
}

/// Per motor over the whole run: the largest commanded `|tau|` (N m) and `|psi_d|` (rad/s) and
/// the time of each (s, first occurrence).
#[derive(Default)]
struct RunPeaks {
    torque: [f64; 4],
    torque_time: [f64; 4],
    speed: [f64; 4],
    speed_time: [f64; 4],
}

impl RunPeaks {
    fn add(&mut self, t: f64, tau_commanded: &Joints, psi_d: &Joints) {
        for m in 0..4 {
            if tau_commanded[m].abs() > self.torque[m] {
                self.torque[m] = tau_commanded[m].abs();
                self.torque_time[m] = t;
            }
            if psi_d[m].abs() > self.speed[m] {
                self.speed[m] = psi_d[m].abs();
                self.speed_time[m] = t;
            }
        }
    }
}

#[derive(Default)]
struct Stats {
    count: usize,
    max_tau: Joints,
    /// Time of each motor's largest applied `|tau|` (s).
    max_tau_time: [f64; 4],
    sq_tau: Joints,
    max_speed: Joints,
    joint_max: Joints,
    pos_max: f64,
    pos_sq: f64,
    ori_max: f64,
    ori_sq: f64,
    over_torque: usize,
    over_speed: usize,
    observer: f64,
}

impl Stats {
    /// Note the time of a new largest applied `|tau|` (before [`Stats::add`] takes it in).
    fn add_peak_time(&mut self, t: f64, tau: &Joints) {
        for m in 0..4 {
            if tau[m].abs() > self.max_tau[m] {
                self.max_tau_time[m] = t;
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        tau: &Joints,
        psi_d: &Joints,
        err: &Joints,
        pos: f64,
        ori: f64,
        over_t: bool,
        over_s: bool,
    ) {
        self.count += 1;
        self.max_tau = self.max_tau.zip_map(tau, |a, b| a.max(b.abs()));
        self.sq_tau += tau.component_mul(tau);
        self.max_speed = self.max_speed.zip_map(psi_d, |a, b| a.max(b.abs()));
        self.joint_max = self.joint_max.zip_map(err, |a, b| a.max(b.abs()));
        self.pos_max = self.pos_max.max(pos);
        self.pos_sq += pos * pos;
        self.ori_max = self.ori_max.max(ori);
        self.ori_sq += ori * ori;
        self.over_torque += usize::from(over_t);
        self.over_speed += usize::from(over_s);
    }
}

/// One configuration of a sweep: a controller, with or without velocity scheduling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Display name, e.g. "LQR + VS".
    pub name: String,
    /// Controller settings.
    pub controller: ControllerSettings,
    /// Scheduling method applied to the reference first (`none` for the plain cycle).
    pub schedule: crate::schedule::Method,
}

impl SweepConfig {
    /// The paper's four configurations (Fig. 8): PID (no feed-forward, as a standard servo loop),
    /// PID + VS, LQR (eq. 17, with feed-forward), LQR + VS; VS by `method`.
    pub fn paper(method: crate::schedule::Method) -> Vec<SweepConfig> {
        let pid = ControllerSettings {
            kind: ControllerKind::Pid,
            feed_forward: Some(false),
            ..Default::default()
        };
        let lqr = ControllerSettings {
            kind: ControllerKind::Lqr,
            feed_forward: Some(true),
            ..Default::default()
        };
        use crate::schedule::Method::None as Plain;
        vec![
            SweepConfig {
                name: "PID".into(),
                controller: pid.clone(),
                schedule: Plain,
            },
            SweepConfig {
                name: "PID + VS".into(),
                controller: pid,
                schedule: method,
            },
            SweepConfig {
                name: "LQR".into(),
                controller: lqr.clone(),
                schedule: Plain,
            },
            SweepConfig {
                name: "LQR + VS".into(),
                controller: lqr,
                schedule: method,
            },
        ]
    }
}

/// One point of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Cycle frequency (Hz).
    #[serde(rename = "frequency_hz")]
    pub frequency: f64,
    /// Configuration name.
    pub config: String,
    /// The run's summary, or `None` if it failed.
    pub summary: Option<SimulationSummary>,
    /// Why it failed (divergence, unreachable reference, ...).
    pub error: Option<String>,
}

/// Run every configuration at every frequency of the Adept cycle `template` (sampled at
/// `samples` points), in parallel over the cores (rayon). `progress` is called once per finished
/// run (for a progress bar). A failing run is reported in its point, not as an error of the sweep.
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    params: &PmcParams,
    dynamics: &Dynamics,
    template: &pmc_kin::AdeptCycle,
    samples: usize,
    frequencies: &[f64],
    configs: &[SweepConfig],
    schedule_settings: &crate::schedule::ScheduleSettings,
    settings: &SimulationSettings,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepPoint> {
    use rayon::prelude::*;
    let jobs: Vec<(f64, &SweepConfig)> = frequencies
        .iter()
        .flat_map(|&f| configs.iter().map(move |c| (f, c)))
        .collect();
    let settings = SimulationSettings {
        record: false,
        ..settings.clone()
    };
    jobs.par_iter()
        .map(|&(f, c)| {
            let run = || -> Result<SimulationSummary, String> {
                let cycle = pmc_kin::AdeptCycle {
                    frequency: f,
                    ..template.clone()
                };
                let traj = cycle.sample(samples).map_err(|e| e.to_string())?;
                let scheduled = if c.schedule == crate::schedule::Method::None {
                    None
                } else {
                    let s = crate::schedule::ScheduleSettings {
                        method: c.schedule,
                        ..schedule_settings.clone()
                    };
                    Some(
                        crate::schedule::schedule(dynamics, &params.motor, &traj, &s)
                            .map_err(|e| e.to_string())?,
                    )
                };
                let motion = scheduled.as_ref().map(|s| s.motion());
                let reference: &dyn Motion = match &motion {
                    Some(m) => m,
                    None => &traj,
                };
                simulate(params, dynamics, reference, &c.controller, &settings)
                    .map(|r| r.summary)
                    .map_err(|e| e.to_string())
            };
            let result = run();
            progress();
            match result {
                Ok(s) => SweepPoint {
                    frequency: f,
                    config: c.name.clone(),
                    summary: Some(s),
                    error: None,
                },
                Err(e) => SweepPoint {
                    frequency: f,
                    config: c.name.clone(),
                    summary: None,
                    error: Some(e),
                },
            }
        })
        .collect()
}
