//! Sweeps: every [`SweepConfig`] (a controller, with or without velocity scheduling) at every
//! frequency of the Adept cycle ([`SweepSettings`]), one [`SweepPoint`] per run ([`sweep`]).

use serde::{Deserialize, Serialize};

use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, Motion, PmcParams, TrajectoryError};

use super::{
    check_run_size, simulate, ControllerKind, ControllerSettings, SimError, SimulationSettings,
    SimulationSummary,
};
use crate::schedule::{schedule, Method, ScheduleError, ScheduleSettings};

/// One configuration of a sweep: a controller, with or without velocity scheduling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Display name, e.g. "LQR + VS".
    pub name: String,
    /// Controller settings.
    pub controller: ControllerSettings,
    /// Scheduling method applied to the reference first (`none` for the plain cycle).
    pub schedule: Method,
}

impl SweepConfig {
    /// The paper's four configurations (Fig. 8): PID (no feed-forward, as a standard servo loop),
    /// PID + VS, LQR (eq. 17, with feed-forward), LQR + VS; VS by `method`.
    pub fn paper(method: Method) -> Vec<SweepConfig> {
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
        use Method::None as Plain;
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
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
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

/// What a sweep runs: every configuration at every frequency of the Adept cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSettings {
    /// The Adept cycle whose frequency `f` the sweep sets (the rest of its geometry and time law
    /// is kept).
    pub template: AdeptCycle,
    /// Samples per cycle of the Cartesian reference (at least 2).
    pub samples: usize,
    /// Cycle frequencies `f` (Hz).
    pub frequencies: Vec<f64>,
    /// The configurations run at every frequency.
    pub configs: Vec<SweepConfig>,
    /// Settings of the velocity scheduling of the configurations that schedule (their
    /// `schedule` sets the method).
    pub schedule: ScheduleSettings,
    /// Settings of every run (`record` is overridden: a sweep keeps only the summaries).
    pub simulation: SimulationSettings,
}

/// What is wrong with a sweep's list of frequencies (Hz), if anything: empty, longer than
/// [`MAX_SWEEP_FREQUENCIES`], or a frequency out of [`pmc_kin::adept::FREQUENCY_RANGE`]. The one
/// rule for the list, wherever it is given (scenario, CLI, Python); [`SweepSettings::validate`]
/// applies it.
pub fn frequencies_problem(frequencies: &[f64]) -> Option<String> {
    if frequencies.is_empty() {
        return Some("no frequencies (give at least one)".into());
    }
    if frequencies.len() > MAX_SWEEP_FREQUENCIES {
        return Some(format!(
            "{} frequencies, more than {MAX_SWEEP_FREQUENCIES}",
            frequencies.len()
        ));
    }
    frequencies.iter().find_map(|&f| {
        pmc_kin::adept::frequency_out_of_range(f)
            .map(|reason| format!("frequency {}: {reason}", pmc_kin::error::short(f)))
    })
}

impl SweepSettings {
    /// Checks every setting: the Adept cycle at each frequency, the number of samples, the
    /// schedule settings, the simulation settings and each configuration's controller settings,
    /// by the `validate` of each type (the one place their rules live); [`sweep`] calls it.
    pub fn validate(&self) -> Result<(), SweepError> {
        if let Some(problem) = frequencies_problem(&self.frequencies) {
            return Err(SweepError::Frequencies(problem));
        }
        for &frequency in &self.frequencies {
            self.cycle(frequency)
                .validate()
                .map_err(|source| SweepError::Cycle { frequency, source })?;
        }
        if self.samples < 2 {
            return Err(SweepError::Samples(self.samples));
        }
        self.schedule.validate()?;
        self.simulation.validate()?;
        // The longest cycle, at the lowest frequency, is the largest run (a sweep records none).
        let lowest = self
            .frequencies
            .iter()
            .fold(f64::INFINITY, |m, &f| m.min(f));
        let simulation = SimulationSettings {
            record: false,
            ..self.simulation.clone()
        };
        for (index, c) in self.configs.iter().enumerate() {
            c.controller
                .validate()
                .and_then(|()| check_run_size(&c.controller, &simulation, 1.0 / lowest))
                .map_err(|source| SweepError::Config {
                    index,
                    name: c.name.clone(),
                    source: Box::new(source),
                })?;
        }
        Ok(())
    }

    /// The template at cycle frequency `frequency` (Hz).
    fn cycle(&self, frequency: f64) -> AdeptCycle {
        AdeptCycle {
            frequency,
            ..self.template.clone()
        }
    }
}

/// Most frequencies of one sweep.
pub const MAX_SWEEP_FREQUENCIES: usize = 10_000;

/// The settings of a sweep are invalid ([`SweepSettings::validate`]); nothing was run.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SweepError {
    /// The Adept cycle at one of the frequencies is invalid.
    #[error("sweep: Adept cycle at {frequency} Hz: {source}")]
    Cycle {
        /// The frequency (Hz).
        frequency: f64,
        /// What is wrong with the cycle.
        #[source]
        source: TrajectoryError,
    },
    /// The list of frequencies is empty or too long.
    #[error("sweep.frequencies: {0}")]
    Frequencies(String),
    /// Fewer than 2 samples per cycle.
    #[error("sweep: samples = {0}: the cycle needs at least 2")]
    Samples(usize),
    /// The schedule settings are invalid.
    #[error(transparent)]
    Schedule(Box<ScheduleError>),
    /// The simulation settings are invalid.
    #[error(transparent)]
    Simulation(Box<SimError>),
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("sweep: interrupted")]
    Interrupted,
    /// The controller settings of a configuration are invalid.
    #[error("sweep.configs[{index}] ({name}): {source}")]
    Config {
        /// Index of the configuration in [`SweepSettings::configs`].
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong.
        #[source]
        source: Box<SimError>,
    },
}

impl From<ScheduleError> for SweepError {
    fn from(e: ScheduleError) -> Self {
        SweepError::Schedule(Box::new(e))
    }
}

impl From<SimError> for SweepError {
    fn from(e: SimError) -> Self {
        SweepError::Simulation(Box::new(e))
    }
}

/// Run every configuration at every frequency of the Adept cycle `settings.template` (sampled
/// at `settings.samples` points), in parallel over the cores (rayon). `progress` is called once
/// per finished run (for a progress bar). Invalid settings fail before any run
/// ([`SweepSettings::validate`]); a failing run is reported in its point, not as an error of
/// the sweep.
pub fn sweep(
    params: &PmcParams,
    dynamics: &Dynamics,
    settings: &SweepSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepPoint>, SweepError> {
    use rayon::prelude::*;
    settings.validate()?;
    let jobs: Vec<(f64, &SweepConfig)> = settings
        .frequencies
        .iter()
        .flat_map(|&f| settings.configs.iter().map(move |c| (f, c)))
        .collect();
    let simulation = SimulationSettings {
        record: false,
        ..settings.simulation.clone()
    };
    let points: Vec<SweepPoint> = jobs
        .par_iter()
        .map(|&(f, c)| {
            let result = run(params, dynamics, settings, &simulation, f, c);
            progress();
            SweepPoint {
                frequency: f,
                config: c.name.clone(),
                error: result.as_ref().err().cloned(),
                summary: result.ok(),
            }
        })
        .collect();
    // An interrupted sweep is not a set of failed runs.
    if pmc_kin::interrupt::requested() {
        return Err(SweepError::Interrupted);
    }
    Ok(points)
}

/// One run of a sweep: configuration `c` at cycle frequency `f` (Hz), scheduled first if `c`
/// says so, under `simulation`; the summary, or why it failed.
fn run(
    params: &PmcParams,
    dynamics: &Dynamics,
    settings: &SweepSettings,
    simulation: &SimulationSettings,
    f: f64,
    c: &SweepConfig,
) -> Result<SimulationSummary, String> {
    let traj = settings
        .cycle(f)
        .sample(settings.samples)
        .map_err(|e| e.to_string())?;
    let scheduled = if c.schedule == Method::None {
        None
    } else {
        let s = settings.schedule.for_method(c.schedule);
        Some(schedule(dynamics, &params.motor, &traj, &s).map_err(|e| e.to_string())?)
    };
    let motion = scheduled.as_ref().map(|s| s.motion());
    let reference: &dyn Motion = match &motion {
        Some(m) => m,
        None => &traj,
    };
    simulate(params, dynamics, reference, &c.controller, simulation)
        .map(|r| r.summary)
        .map_err(|e| e.to_string())
}
