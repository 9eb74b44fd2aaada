//! The settings of a run: [`ControllerKind`], [`ControllerSettings`] (the scenario's
//! `[controller]` section) and [`SimulationSettings`] (its `[simulation]` section), each with
//! the `validate` that [`simulate`](super::simulate) calls.

use serde::{Deserialize, Serialize};

use super::SimError;
use crate::error::CtrlError;
use crate::lqr::LqrWeights;
use crate::observer::ObserverConfig;
use crate::pid::PidConfig;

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

    /// Checks the settings that do not depend on the robot (the sample rate, the LQR weights,
    /// the observer's and the PID's settings whichever the kind uses, and given observer poles
    /// against the sample rate), naming the first invalid one by its key in the scenario's
    /// `[controller]` table (`controller.observer.poles[0]`). The one place these rules live:
    /// [`simulate`](super::simulate) calls it, the scenario adds its key path.
    pub fn validate(&self) -> Result<(), SimError> {
        let fs = self.sample_rate;
        if !(fs.is_finite() && fs > 0.0) {
            return Err(SimError::Invalid {
                key: "controller.sample_rate",
                value: fs,
                reason: "must be positive and finite (Hz)",
            });
        }
        let in_table = |e: CtrlError| match e {
            CtrlError::Invalid { key, value, reason } => CtrlError::Invalid {
                key: format!("controller.{key}"),
                value,
                reason,
            },
            other => other,
        };
        self.lqr.validate().map_err(in_table)?;
        self.observer.validate().map_err(in_table)?;
        // The observer runs at the controller's rate (its own `sample_rate` is overridden).
        self.observer.check_poles_at(fs).map_err(in_table)?;
        self.pid.validate().map_err(in_table)?;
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
    /// `[simulation]` table. The one place these rules live: [`simulate`](super::simulate) calls
    /// it, the scenario adds its key path.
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
        // A start beyond the divergence threshold would be declared diverged at t = 0.
        if let Some(&e) = self
            .initial_error
            .iter()
            .find(|e| e.abs() >= self.max_tracking_error)
        {
            return bad(
                "simulation.initial_error",
                e,
                "must be smaller in magnitude than simulation.max_tracking_error (rad): the run \
                 would start diverged",
            );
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
