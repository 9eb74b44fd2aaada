//! Sweeps: every [`SweepConfig`] (a controller, with or without velocity scheduling) at every
//! frequency of the Adept cycle, one [`SweepPoint`] per run ([`sweep`]).

use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{Motion, PmcParams};

use super::{simulate, ControllerKind, ControllerSettings, SimulationSettings, SimulationSummary};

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
