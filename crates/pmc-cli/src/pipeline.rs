//! The one entry point: [`run`] takes a [`Scenario`] to a [`Report`]: load the robot, build the
//! Cartesian trajectory, check that every sample is reachable, schedule it (`[schedule]`), map the
//! (scheduled) trajectory to the motors, compute the motor torques at every sample, search the
//! frequency limits (Adept cycle), simulate the closed loop (`[controller]`), run the sweep
//! (`[sweep]`), summarise and write the outputs. Everything is computed before the first file is
//! written, and each file is written whole or not at all, so a failing run leaves no partial
//! output. [`compare_schedules`] (`pmc schedule --all`) shares the loading and scheduling stages.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use pmc_ctrl::schedule::{self, frequency_limits, Method, Schedule, ScheduleSettings};
use pmc_ctrl::sim::{
    control_periods, simulate_recording_every, sweep, ControllerKind, SimulationHistory,
};
use pmc_dyn::{adept_frequency_limit, torque_trajectory, DynOptions, Dynamics, TorqueBreakdown};
use pmc_kin::{AdeptCycle, CartesianTrajectory, JointTrajectory, Kinematics, PmcParams};
use rayon::prelude::*;

use crate::channels::{channels, rate_stride, sim_stride};
use crate::conditioning::{condition_numbers, scan, Scan};
use crate::error::CliError;
use crate::mcap_out;
use crate::scenario::{Scenario, ScheduleSpec, TrajectorySpec, DEFAULT_SAMPLES};
use crate::summary::{
    FrequencyLimitSummary, MaxFrequency, Reachability, ScheduleComparison, ScheduleSummary,
    SimulationReport, Summary, SweepSummary, TrajectorySummary,
};

/// Everything a run computed, sample by sample (the trajectory arrays have one entry per sample).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trace {
    /// The robot.
    pub robot: PmcParams,
    /// Reference poses with their first two derivatives (SI units); the scheduled trajectory
    /// if the scenario has `[schedule]`.
    pub cartesian: CartesianTrajectory,
    /// Motor angles, speeds, accelerations (rad, rad/s, rad/s^2) along `cartesian`.
    pub joint: JointTrajectory,
    /// 2-norm condition number of the Jacobian `dPsi/dx` (-) at each sample of `cartesian`.
    pub condition: Vec<f64>,
    /// Options of the dynamic model the torques were computed with.
    pub dyn_options: DynOptions,
    /// Motor torques by origin (N m), from the inverse dynamics along `cartesian`.
    pub torques: Vec<TorqueBreakdown>,
    /// The schedule (`before`: the trajectory as given, `after` = `cartesian`), if any.
    pub schedule: Option<Schedule>,
    /// The closed-loop simulation, if any.
    pub simulation: Option<SimulationTrace>,
    /// Stride of the trace's channels along `cartesian` (`/reference/*`, `/motors/*`,
    /// `/schedule/*`, `/kinematics/*` and the 3D channels): every `stride`-th sample, from
    /// `[output] rate` ([`rate_stride`]; 1 with `full_rate`).
    pub stride: usize,
}

/// Time histories of the closed-loop simulation, as the trace writes them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimulationTrace {
    /// The controller.
    pub controller: ControllerKind,
    /// Its sample rate (Hz): control period `k` is at `k / sample_rate`.
    pub sample_rate: f64,
    /// The histories at control periods `0, stride, 2 stride, ..` (entry `i` is period
    /// `i * stride`): the samples of the `/sim/*` channels. Empty with
    /// `simulation.record = false`.
    pub history: SimulationHistory,
    /// Stride of the `/sim/*` channels: every `stride`-th control period is written.
    pub stride: usize,
    /// Control periods of the run (0 with `simulation.record = false`).
    pub periods: usize,
}

impl SimulationTrace {
    /// The last control instant of the run (s), if recorded.
    pub fn t_end(&self) -> Option<f64> {
        (self.periods > 0 && !self.history.t.is_empty())
            .then(|| (self.periods - 1) as f64 * (1.0 / self.sample_rate))
    }

    /// [`crate::channels::rate_stride`] over every control instant of the run (recorded or
    /// not), at most `rate` per second.
    pub fn rate_stride(&self, rate: f64) -> usize {
        match (self.history.t.first(), self.t_end()) {
            (Some(&first), Some(last)) => {
                crate::channels::rate_stride_span(self.periods, first, last, Some(rate))
            }
            _ => 1,
        }
    }
}

/// Samples per trial cycle of the frequency-limit searches. Fixed, so that the limit depends on
/// the robot, the cycle's shape and the model options only, not on `trajectory.samples`; 1001
/// samples give the same limits as 100,001 to the search's 1e-3 Hz, at a fraction of the cost.
pub const FREQUENCY_SEARCH_SAMPLES: usize = DEFAULT_SAMPLES;

/// Tolerance (Hz) of the scheduled max-frequency search ([`pmc_ctrl::schedule::max_frequency`]).
pub const MAX_FREQUENCY_TOL: f64 = 0.01;

/// The result of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// The scenario that was run.
    pub scenario: Scenario,
    /// Key figures (its `outputs` lists the files written).
    pub summary: Summary,
    /// The computed samples.
    pub trace: Trace,
}

/// Progress of the long steps (the sweep, the max-frequency searches), e.g. for a progress bar.
/// Every method has an empty default; `tick` may be called from several threads at once.
pub trait Progress: Sync {
    /// A long step starts: what it is, and how many ticks will follow (`None`: unknown).
    fn start(&self, _label: &str, _total: Option<u64>) {}
    /// One part of the step is done.
    fn tick(&self) {}
    /// The step is done.
    fn finish(&self) {}
}

/// No progress reporting.
pub struct NoProgress;
impl Progress for NoProgress {}

/// Run a scenario: compute, summarise, write the outputs (see [`run_with_progress`]).
pub fn run(scenario: &Scenario) -> Result<Report, CliError> {
    run_with_progress(scenario, &NoProgress)
}

/// `Err(Interrupted)` once a stop has been asked for (Ctrl-C): checked between the stages.
fn interrupted() -> Result<(), CliError> {
    if pmc_kin::interrupt::requested() {
        Err(CliError::Interrupted)
    } else {
        Ok(())
    }
}

/// The robot, model and trajectory of a scenario, checked reachable.
struct Loaded {
    robot: PmcParams,
    dynamics: Dynamics,
    kin: Kinematics,
    cartesian: CartesianTrajectory,
    source: String,
    condition: Vec<f64>,
    reachability: Reachability,
}

fn load(scenario: &Scenario) -> Result<Loaded, CliError> {
    scenario.validate("scenario")?;
    load_with(scenario, load_robot(scenario)?)
}

/// The scenario's robot: `robot.file`, or the built-in default robot.
pub fn load_robot(scenario: &Scenario) -> Result<PmcParams, CliError> {
    Ok(match &scenario.robot.file {
        Some(path) => PmcParams::from_toml_file(path)?,
        None => PmcParams::default(),
    })
}

/// [`load`] with the robot given (validated here) instead of read from `robot.file`.
fn load_with(scenario: &Scenario, robot: PmcParams) -> Result<Loaded, CliError> {
    robot.validate()?;
    let kin = Kinematics::new(&robot);
    let (cartesian, source) = match &scenario.trajectory {
        TrajectorySpec::Adept(a) => (
            a.cycle().sample(a.samples)?,
            format!("Adept cycle at {} Hz", a.frequency),
        ),
        TrajectorySpec::Csv(c) => {
            let traj = CartesianTrajectory::from_csv_file(&c.path)?;
            if traj.t()[0] < 0.0 {
                let message = format!("time starts at t = {} s, must be >= 0", traj.t()[0]);
                return Err(CliError::scenario(c.path.display().to_string(), message));
            }
            crate::scenario::check_run_samples("rows", traj.len() as f64)
                .map_err(|e| CliError::scenario(c.path.display().to_string(), e))?;
            (traj, format!("CSV {}", c.path.display()))
        }
    };
    let Scan {
        condition,
        reachability,
    } = scan(&cartesian, &kin, scenario.dynamics.max_condition)?;
    let dynamics = Dynamics::with_options(&robot, scenario.dynamics.options());
    Ok(Loaded {
        robot,
        dynamics,
        kin,
        cartesian,
        source,
        condition,
        reachability,
    })
}

/// What [`check`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// Robot name (`name` of the robot parameters).
    pub robot: String,
    /// The trajectory, every sample of which the robot reaches.
    pub trajectory: TrajectorySummary,
}

/// Check a scenario without running it (`pmc check`): validate it, load the robot and the
/// trajectory (files too), and check that the robot reaches every sample, not singular. Cheap: no
/// dynamics, schedule, simulation or sweep, nothing written.
pub fn check(scenario: &Scenario) -> Result<Checked, CliError> {
    let loaded = load(scenario)?;
    Ok(Checked {
        robot: loaded.robot.name,
        trajectory: TrajectorySummary {
            source: loaded.source,
            cycle_time_s: loaded.cartesian.duration(),
            samples: loaded.cartesian.len(),
        },
    })
}

/// The Adept cycle's shape, if the trajectory is one.
fn adept_template(scenario: &Scenario) -> Option<AdeptCycle> {
    match &scenario.trajectory {
        TrajectorySpec::Adept(a) => Some(a.cycle()),
        TrajectorySpec::Csv(_) => None,
    }
}

/// The highest Adept frequency within peak torque and speed under `settings`, and which limit
/// is hit just above it.
fn max_frequency_of(
    dynamics: &Dynamics,
    robot: &PmcParams,
    template: &AdeptCycle,
    settings: &ScheduleSettings,
    f_max: f64,
) -> Result<MaxFrequency, CliError> {
    let per_limit = frequency_limits(
        dynamics,
        &robot.motor,
        template,
        FREQUENCY_SEARCH_SAMPLES,
        settings,
        f_max,
        MAX_FREQUENCY_TOL,
    )?;
    let hz = per_limit.frequency();
    let limited_by = per_limit.binding.map(|l| l.name().to_string());
    Ok(MaxFrequency {
        hz,
        limited_by,
        per_limit,
    })
}

/// The lowest peak-torque ratio of any re-timing of the loaded trajectory at its cycle time: the
/// optimal re-timing's bound ([`pmc_ctrl::schedule::optimal`]), with the scenario's settings.
fn optimal_bound(loaded: &Loaded, settings: &ScheduleSettings) -> Result<f64, CliError> {
    let result = schedule::optimal::optimal_retiming(
        &loaded.dynamics,
        &loaded.robot.motor,
        &loaded.cartesian,
        settings.bisection_iterations,
        settings.max_speedup,
    )?;
    Ok(result.bound)
}

/// Schedule the loaded trajectory and, for an Adept cycle with `max_frequency`, search the
/// highest frequency unscheduled and scheduled (the two searches in parallel). With `bound`,
/// the optimal bound at the cycle time too, so that the summary says how far the schedule is
/// from it (`optimal` has its own).
fn schedule_stage(
    scenario: &Scenario,
    loaded: &Loaded,
    spec: &ScheduleSpec,
    progress: &dyn Progress,
    bound: bool,
) -> Result<(Schedule, ScheduleSummary), CliError> {
    // A setting the method does not use is an error (the library's one check).
    spec.settings.check_used()?;
    // The scheduled trajectory is the run's: sampled at the schedule's rate over the cycle.
    let steps = (loaded.cartesian.duration() * spec.settings.sample_rate).ceil() + 1.0;
    crate::scenario::check_run_samples(
        &format!(
            "schedule.sample_rate = {} Hz over {} s: samples",
            spec.settings.sample_rate,
            loaded.cartesian.duration()
        ),
        steps,
    )
    .map_err(|e| CliError::scenario("scenario", e))?;
    // The schedule, the bound and the two searches are independent: they run in parallel.
    let plan = || {
        schedule::schedule(
            &loaded.dynamics,
            &loaded.robot.motor,
            &loaded.cartesian,
            &spec.settings,
        )
        .map_err(CliError::from)
    };
    let bound_of = || match spec.settings.method {
        Method::Optimal => Ok(None),
        _ if bound => optimal_bound(loaded, &spec.settings).map(Some),
        _ => Ok(None),
    };
    let searches = || -> Result<(Option<MaxFrequency>, Option<MaxFrequency>), CliError> {
        let Some(template) = adept_template(scenario).filter(|_| spec.max_frequency) else {
            return Ok((None, None));
        };
        let f_max = scenario.dynamics.f_max;
        let plain = ScheduleSettings {
            method: Method::None,
            ..spec.settings.clone()
        };
        progress.start(
            &format!(
                "max frequency, {} and {}",
                Method::None,
                spec.settings.method
            ),
            None,
        );
        let (b, a) = rayon::join(
            || max_frequency_of(&loaded.dynamics, &loaded.robot, &template, &plain, f_max),
            || {
                max_frequency_of(
                    &loaded.dynamics,
                    &loaded.robot,
                    &template,
                    &spec.settings,
                    f_max,
                )
            },
        );
        progress.finish();
        Ok((Some(b?), Some(a?)))
    };
    let (s, (found, bound)) = rayon::join(plan, || rayon::join(searches, bound_of));
    let (s, (before, after), bound) = (s?, found?, bound?);
    let frequency = adept_template(scenario).map(|a| a.frequency);
    let summary = ScheduleSummary::new(
        &s,
        &spec.settings,
        frequency,
        &loaded.robot,
        bound,
        (before, after),
        scenario.dynamics.f_max,
    );
    Ok((s, summary))
}

/// Run a scenario: compute it ([`compute`]), then write the MCAP trace and the files asked for
/// in `[output]` ([`write_outputs`]); `progress` hears of the long steps.
///
/// Fails with [`CliError::Unreachable`] (writing nothing) if any sample is out of reach or
/// singular, and with [`CliError::Simulation`] (writing nothing) if the closed loop diverges.
pub fn run_with_progress(scenario: &Scenario, progress: &dyn Progress) -> Result<Report, CliError> {
    let mut report = compute(scenario, progress)?;
    write_outputs(&mut report)?;
    Ok(report)
}

/// Compute a scenario without writing anything: the summary (its `outputs` empty) and the
/// trace. What `pmc.run` in Python returns.
pub fn compute(scenario: &Scenario, progress: &dyn Progress) -> Result<Report, CliError> {
    scenario.validate("scenario")?;
    compute_for_robot(scenario, load_robot(scenario)?, progress)
}

/// [`compute`] on the robot given instead of the scenario's `robot.file` (a design study's
/// point: the scenario's robot with some parameters changed); `robot` is validated first.
pub fn compute_for_robot(
    scenario: &Scenario,
    robot: PmcParams,
    progress: &dyn Progress,
) -> Result<Report, CliError> {
    scenario.validate("scenario")?;
    let loaded = load_with(scenario, robot)?;
    interrupted()?;
    let (schedule, schedule_summary) = match &scenario.schedule {
        Some(spec) => {
            let (s, summary) = schedule_stage(scenario, &loaded, spec, progress, true)?;
            (Some(s), Some(summary))
        }
        None => (None, None),
    };
    let cartesian = schedule
        .as_ref()
        .map_or_else(|| loaded.cartesian.clone(), |s| s.after.cartesian.clone());
    let joint = cartesian.to_joint(&loaded.kin)?;
    let torques = torque_trajectory(&loaded.dynamics, &joint)?;
    let frequency_limit = frequency_limit_stage(scenario, &loaded)?;
    interrupted()?;
    let simulation = match &scenario.controller {
        Some(controller) => {
            let motion = schedule.as_ref().map(|s| s.motion());
            let reference: &dyn pmc_kin::Motion = match &motion {
                Some(m) => m,
                None => &cartesian,
            };
            Some(simulation_stage(scenario, &loaded, controller, reference)?)
        }
        None => None,
    };
    let sweep_summary = sweep_stage(scenario, &loaded, progress)?;
    interrupted()?;
    let condition = if schedule.is_some() {
        condition_numbers(&cartesian, &loaded.kin).0
    } else {
        loaded.condition
    };
    let (sim_trace, sim_report) = simulation.map_or((None, None), |(t, r)| (Some(t), Some(r)));
    let trace = Trace {
        stride: rate_stride(cartesian.t(), scenario.output.trace_rate()),
        robot: loaded.robot,
        cartesian,
        joint,
        condition,
        dyn_options: loaded.dynamics.options,
        torques,
        schedule,
        simulation: sim_trace,
    };
    let mut source = loaded.source;
    if let Some(s) = &schedule_summary {
        source.push_str(&format!(", scheduled ({})", s.method));
    }
    let mut summary = Summary::new(
        source,
        &trace.robot,
        &trace,
        loaded.reachability,
        frequency_limit,
    );
    summary.schedule = schedule_summary;
    summary.simulation = sim_report;
    summary.sweep = sweep_summary;
    summary.update_limits();
    Ok(Report {
        scenario: scenario.clone(),
        summary,
        trace,
    })
}

/// The frequency limit of the Adept cycle as given, if the scenario asks for it (with a
/// schedule, its max-frequency search, before and after, takes its place).
fn frequency_limit_stage(
    scenario: &Scenario,
    loaded: &Loaded,
) -> Result<Option<FrequencyLimitSummary>, CliError> {
    match &scenario.trajectory {
        TrajectorySpec::Adept(a)
            if scenario.dynamics.frequency_limit && scenario.schedule.is_none() =>
        {
            let f_max = scenario.dynamics.f_max;
            let limit = adept_frequency_limit(
                &loaded.dynamics,
                &loaded.robot.motor,
                &a.adept,
                FREQUENCY_SEARCH_SAMPLES,
                f_max,
            )?;
            Ok(Some(FrequencyLimitSummary::new(&limit, f_max)))
        }
        _ => Ok(None),
    }
}

/// The closed loop on `reference` (the scheduled motion, which the controller samples exactly
/// at its own instants, or the trajectory as given): its trace and its report.
fn simulation_stage(
    scenario: &Scenario,
    loaded: &Loaded,
    controller: &pmc_ctrl::sim::ControllerSettings,
    reference: &dyn pmc_kin::Motion,
) -> Result<(SimulationTrace, SimulationReport), CliError> {
    let sim_settings = scenario.simulation.clone().unwrap_or_default();
    // The histories keep only the periods the trace writes (every `stride`-th), so that their
    // memory does not grow with the run's length past the trace's bound.
    let periods = if sim_settings.record {
        control_periods(controller, &sim_settings, reference.duration())
    } else {
        0
    };
    let stride = sim_stride(
        periods,
        controller.sample_rate,
        scenario.output.decimate,
        scenario.output.trace_rate(),
    );
    let result = simulate_recording_every(
        &loaded.robot,
        &loaded.dynamics,
        reference,
        controller,
        &sim_settings,
        stride,
    )?;
    let report = SimulationReport::new(
        result.summary,
        controller,
        scenario.schedule.as_ref().map(|s| s.settings.method),
        stride,
    );
    let trace = SimulationTrace {
        controller: controller.kind,
        sample_rate: controller.sample_rate,
        history: result.history,
        stride,
        periods,
    };
    Ok((trace, report))
}

/// The scenario's sweep, if it has one.
fn sweep_stage(
    scenario: &Scenario,
    loaded: &Loaded,
    progress: &dyn Progress,
) -> Result<Option<SweepSummary>, CliError> {
    let Some(settings) = scenario.sweep_settings() else {
        return Ok(None);
    };
    let sim_settings = scenario.simulation.clone().unwrap_or_default();
    let (configs, frequencies) = (&settings.configs, &settings.frequencies);
    progress.start("sweep", Some((frequencies.len() * configs.len()) as u64));
    let started = Instant::now();
    let tick = || progress.tick();
    let points = sweep(&loaded.robot, &loaded.dynamics, &settings, &tick);
    progress.finish();
    Ok(Some(SweepSummary::new(
        frequencies,
        configs,
        points?,
        &sim_settings,
        started.elapsed().as_secs_f64(),
    )))
}

/// The report's MCAP trace written to `out`: every channel of [`channels`], the Foxglove
/// channels (the reference's generated a cycle at a time), and the scenario (as run, defaults
/// filled in), the robot and the version as metadata; `out` is given back at the end.
fn write_trace<W: std::io::Write + std::io::Seek>(report: &Report, out: W) -> Result<W, CliError> {
    let metadata = BTreeMap::from([
        ("scenario".to_string(), report.scenario.to_toml_string()?),
        ("robot".to_string(), report.trace.robot.to_toml_string()),
        ("version".to_string(), crate::VERSION.to_string()),
    ]);
    let (reference, foxglove) = crate::foxglove::streamed(report)?;
    interrupted()?;
    mcap_out::write_streamed(
        out,
        &channels(&report.trace),
        Some(&reference),
        &foxglove,
        &[("pmc".into(), metadata)],
        report.scenario.output.compression,
    )
}

/// The MCAP trace of a report as bytes (the trace [`write_mcap`] writes, in memory).
pub fn mcap_bytes(report: &Report) -> Result<Vec<u8>, CliError> {
    Ok(write_trace(report, std::io::Cursor::new(Vec::new()))?.into_inner())
}

/// Write the report's MCAP trace to `path`, whole or not at all: streamed to a temporary file
/// beside it (memory bounded by the trace's largest chunk, not its length), renamed when
/// complete, removed on an error or an interrupt.
pub fn write_mcap(report: &Report, path: &Path) -> Result<(), CliError> {
    crate::outpath::check_outputs(&[path], &crate::outpath::inputs_of(&report.scenario))?;
    stage_mcap(report, path)?
        .commit()
        .map_err(|e| CliError::io(path, e))
}

/// The report's MCAP trace streamed to a temporary file for `path`, synced, not yet renamed.
fn stage_mcap(report: &Report, path: &Path) -> Result<pmc_kin::io::Staged, CliError> {
    let io = |e| CliError::io(path, e);
    let (staged, file) = pmc_kin::io::Staged::create(path).map_err(io)?;
    let out = write_trace(report, std::io::BufWriter::new(file))?;
    let file = out.into_inner().map_err(|e| io(e.into_error()))?;
    file.sync_all().map_err(io)?;
    Ok(staged)
}

/// Write the files the scenario's `[output]` asks for (MCAP trace, trajectory CSV, sweep JSON and
/// CSV, summary JSON), each whole or not at all, and list them in `report.summary.outputs`.
pub fn write_outputs(report: &mut Report) -> Result<(), CliError> {
    let out = &report.scenario.output;
    let mcap_path = out.trace.then(|| out.mcap_path());
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    if let Some(path) = out.trajectory_csv_path() {
        files.push((path, report.trace.cartesian.to_csv_string().into_bytes()));
    }
    if let Some(sw) = &report.summary.sweep {
        if let Some(path) = out.sweep_json_path() {
            files.push((
                path,
                (serde_json::to_string_pretty(sw)? + "\n").into_bytes(),
            ));
        }
        if let Some(path) = out.sweep_csv_path() {
            files.push((path, sw.to_csv().into_bytes()));
        }
    }
    let summary_path = out.summary_path();
    // No output over an input, another output, a device node or a FIFO (crate::outpath).
    let outputs: Vec<&Path> = mcap_path
        .iter()
        .chain(files.iter().map(|(p, _)| p))
        .chain(summary_path.iter())
        .map(PathBuf::as_path)
        .collect();
    crate::outpath::check_outputs(&outputs, &crate::outpath::inputs_of(&report.scenario))?;
    // The directories: `dir`, and the trace's own if it goes elsewhere (`--trace FILE`).
    let mut dirs: Vec<PathBuf> = Vec::new();
    let paths = mcap_path
        .iter()
        .chain(files.iter().map(|(p, _)| p))
        .chain(summary_path.iter());
    for path in paths {
        let dir = path.parent().unwrap_or(Path::new(""));
        if !dir.as_os_str().is_empty() && !dirs.iter().any(|d| d == dir) {
            dirs.push(dir.to_path_buf());
        }
    }
    // Directories this run creates are removed again if it fails.
    let mut created: Vec<PathBuf> = Vec::new();
    let result = (|| {
        for dir in &dirs {
            for d in dir.ancestors().collect::<Vec<_>>().into_iter().rev() {
                if !d.as_os_str().is_empty() && !d.exists() {
                    std::fs::create_dir(d).map_err(|e| CliError::io(d, e))?;
                    created.push(d.to_path_buf());
                }
            }
        }
        // The trace streamed to its temporary file first (a directory in its place fails
        // here, before any file is written).
        let mut staged = Vec::new();
        if let Some(path) = &mcap_path {
            if path.is_dir() {
                let e = std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "is a directory, not a file",
                );
                return Err(CliError::io(path, e));
            }
            staged.push(stage_mcap(report, path)?);
        }
        let summary = &mut report.summary;
        summary.outputs = mcap_path
            .iter()
            .chain(files.iter().map(|(p, _)| p))
            .chain(summary_path.iter())
            .cloned()
            .collect();
        if let Some(path) = &summary_path {
            files.push((path.clone(), (summary.to_json()? + "\n").into_bytes()));
        }
        // All or nothing: every file to a temporary first, renamed only when all are written.
        pmc_kin::io::commit_all_or_nothing(
            staged,
            &files,
            |p: &Path, e| CliError::io(p, e),
            || pmc_kin::interrupt::requested().then_some(CliError::Interrupted),
        )
    })();
    if result.is_err() {
        for d in created.iter().rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
    result
}

/// The scheduling methods of `pmc schedule --all`.
pub const ALL_METHODS: [Method; 5] = [
    Method::Table1,
    Method::Auto,
    Method::Optimized,
    Method::Optimal,
    Method::Smooth,
];

/// Schedule the scenario's trajectory by the unscheduled baseline (`none`) and each of `methods`
/// (with the scenario's `[schedule]` settings, defaults if absent), in parallel, and compare
/// them with the optimal bound (computed if `optimal` is not among `methods`). Writes nothing.
pub fn compare_schedules(
    scenario: &Scenario,
    methods: &[Method],
    progress: &dyn Progress,
) -> Result<ScheduleComparison, CliError> {
    let loaded = load(scenario)?;
    let base = scenario.schedule.clone().unwrap_or_default();
    let mut all = vec![Method::None];
    all.extend(methods.iter().copied().filter(|m| *m != Method::None));
    if !all.contains(&Method::Optimal) {
        all.push(Method::Optimal);
    }
    progress.start("schedules", Some(all.len() as u64));
    let results: Vec<Result<ScheduleSummary, CliError>> = all
        .par_iter()
        .map(|&method| {
            let spec = ScheduleSpec {
                settings: base.settings.for_method(method),
                ..base.clone()
            };
            let r = schedule_stage(scenario, &loaded, &spec, &NoProgress, false).map(|(_, s)| s);
            progress.tick();
            r
        })
        .collect();
    progress.finish();
    let rows = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let keep = |m: Method| m == Method::None || methods.contains(&m);
    // The optimal's motion as run (between its grid points too) is the reference.
    let bound = rows
        .iter()
        .find(|r| r.method == Method::Optimal)
        .map_or(f64::NAN, |r| r.peak_torque_ratio_after);
    let rows: Vec<ScheduleSummary> = rows.into_iter().filter(|r| keep(r.method)).collect();
    let trajectory = TrajectorySummary {
        source: loaded.source,
        cycle_time_s: loaded.cartesian.duration(),
        samples: loaded.cartesian.len(),
    };
    Ok(ScheduleComparison::new(
        loaded.robot.name.clone(),
        trajectory,
        adept_template(scenario).map(|a| a.frequency),
        bound,
        rows,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{CsvSpec, OutputSpec};
    use pmc_ctrl::sim::ControllerKind;
    use std::path::Path;

    /// A fresh, absent directory for one test.
    fn test_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pmc-cli-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn default_cycle(dir: &Path, samples: usize) -> Scenario {
        let mut s = Scenario::adept_cycle(1.0, samples);
        s.output = OutputSpec {
            dir: dir.to_path_buf(),
            summary_json: Some("summary.json".into()),
            ..OutputSpec::default()
        };
        s
    }

    #[test]
    fn default_cycle_runs_and_summarises() {
        let dir = test_dir("default_cycle");
        let report = run(&default_cycle(&dir, 201)).unwrap();
        let s = &report.summary;
        assert_eq!(s.trajectory.samples, 201);
        assert!((s.trajectory.cycle_time_s - 1.0).abs() < 1e-12);
        assert!(s.reachability.all_reachable && s.reachability.first_error.is_none());
        assert!(s.motors.speed_within_limit);
        assert!(s.condition.worst.is_finite() && s.condition.worst >= 1.0);
        for p in &s.motors.peaks {
            assert!(
                p.peak_speed_rad_s > 0.0 && p.peak_acceleration_rad_s2 > 0.0,
                "{p:?}"
            );
            assert!(
                (p.peak_speed_rpm - p.peak_speed_rad_s * 60.0 / (2.0 * std::f64::consts::PI)).abs()
                    < 1e-9
            );
        }
        assert_eq!(
            s.outputs,
            vec![dir.join("trace.mcap"), dir.join("summary.json")]
        );
        assert!(dir.join("trace.mcap").is_file());
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(json["trajectory"]["samples"], 201);
        assert_eq!(json["motors"]["peaks"].as_array().unwrap().len(), 4);
        // The table names every motor.
        let table = s.to_string();
        assert!(crate::MOTORS.iter().all(|m| table.contains(m)), "{table}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn mcap_reads_back() {
        let dir = test_dir("mcap_reads_back");
        let samples = 101;
        let report = run(&default_cycle(&dir, samples)).unwrap();
        let bytes = std::fs::read(dir.join("trace.mcap")).unwrap();

        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("summary section");
        let topics: Vec<&str> = summary
            .channels
            .values()
            .map(|c| c.topic.as_str())
            .collect();
        let expected = [
            "/reference/pose",
            "/motors/angle",
            "/motors/speed",
            "/motors/acceleration",
            "/motors/torque",
            "/motors/torque_ratio",
            "/kinematics/condition",
        ];
        // The pmc.* channels of numbers, and Foxglove's (crate::foxglove, tested there).
        let is_pmc = |c: &mcap::Channel| {
            c.schema
                .as_ref()
                .is_some_and(|s| s.name.starts_with("pmc."))
        };
        let foxglove = ["/tf", "/scene", "/reference/gripper_pose", "/log"];
        assert_eq!(
            summary.channels.len(),
            expected.len() + foxglove.len(),
            "{topics:?}"
        );
        for c in summary.channels.values() {
            if !is_pmc(c) {
                assert!(foxglove.contains(&c.topic.as_str()), "{}", c.topic);
                assert_eq!(c.message_encoding, "protobuf", "{}", c.topic);
                assert_eq!(c.schema.as_ref().unwrap().encoding, "protobuf");
                continue;
            }
            assert!(expected.contains(&c.topic.as_str()), "{}", c.topic);
            assert_eq!(c.message_encoding, "protobuf");
            let schema = c.schema.as_ref().expect("schema");
            assert_eq!(schema.encoding, "protobuf");
            let flat = crate::protobuf::flat_fields(&schema.data).unwrap();
            assert_eq!(flat[0], (2, "t".to_string()), "{}", c.topic);
            // Every field's meaning and unit in the channel's metadata.
            assert!(c.metadata["field.t"].contains("(s)"));
            for (n, name) in &flat {
                let m = &c.metadata[&format!("field.{name}")];
                assert!(m.starts_with(&format!("{n}: ")) && m.ends_with(')'), "{m}");
            }
            assert!(!c.metadata["description"].is_empty());
        }
        let stats = summary.stats.as_ref().expect("statistics");
        assert_eq!(
            stats.channel_count as usize,
            expected.len() + foxglove.len()
        );

        let mut counts = BTreeMap::new();
        let mut last_time = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            if !is_pmc(&m.channel) {
                continue;
            }
            *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
            let schema = &m.channel.schema.as_ref().unwrap().data;
            let flat = crate::protobuf::flat_fields(schema).unwrap();
            let (v, (sec, nsec)) = crate::protobuf::decode_flat(&flat, &m.data).unwrap();
            let t = v["t"];
            assert_eq!(m.log_time, (t * 1e9).round() as u64);
            assert_eq!(m.log_time, sec * 1_000_000_000 + nsec);
            assert_eq!(m.publish_time, m.log_time);
            assert!(m.log_time >= last_time, "messages out of time order");
            last_time = m.log_time;
            // Nothing the schema does not declare.
            let declared: Vec<u32> = std::iter::once(1).chain(flat.iter().map(|f| f.0)).collect();
            for (n, _) in crate::protobuf::fields(&m.data).unwrap() {
                assert!(declared.contains(&n), "{}: field {n}", m.channel.topic);
            }
            if m.channel.topic == "/motors/speed" && m.sequence == 10 {
                assert_eq!(v["psi_2R"], report.trace.joint.psi_d()[10][3]);
            }
            let k = m.sequence as usize;
            let b = &report.trace.torques[k];
            if m.channel.topic == "/motors/torque" {
                // One flat message: t, 4 totals and 5 parts of 4 motors (and the timestamp), the
                // parts summing to the total.
                assert_eq!(v.len(), 1 + 24, "{v:?}");
                for (i, id) in crate::MOTOR_IDS.iter().enumerate() {
                    assert_eq!(v[&format!("tau_{id}")], b.total[i]);
                    let parts: f64 = [
                        "inertial",
                        "velocity_product",
                        "gravity",
                        "friction",
                        "external",
                    ]
                    .iter()
                    .map(|p| v[&format!("{p}_{id}")])
                    .sum();
                    assert!(
                        (parts - b.total[i]).abs() < 1e-12,
                        "{id} at sample {k}: {parts} vs {}",
                        b.total[i]
                    );
                }
            }
            if m.channel.topic == "/motors/torque_ratio" {
                assert_eq!(
                    v["ratio_2L"],
                    b.total[2].abs() / report.trace.robot.motor.peak_torque
                );
            }
        }
        assert_eq!(counts.len(), expected.len());
        assert!(counts.values().all(|&n| n == samples), "{counts:?}");
        assert_eq!(last_time, 1_000_000_000);

        let index = summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == "pmc")
            .expect("pmc metadata");
        let meta = mcap::read::metadata(&bytes, index).unwrap().metadata;
        assert_eq!(meta["version"], crate::VERSION);
        assert_eq!(
            PmcParams::from_toml_str(&meta["robot"]).unwrap(),
            PmcParams::default()
        );
        let scenario =
            Scenario::from_toml_str(&meta["scenario"], "metadata", Path::new("")).unwrap();
        assert_eq!(scenario, default_cycle(&dir, samples));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn motor_checks_name_the_hardest_motor() {
        let dir = test_dir("motor_checks");
        let mut s = default_cycle(&dir, 501);
        s.trajectory = TrajectorySpec::Adept(crate::scenario::AdeptSpec {
            frequency: 3.0,
            samples: 501,
            adept: Default::default(),
        });
        let d = run(&s).unwrap().summary.dynamics;
        let argmax = (0..4)
            .max_by(|&a, &b| d.peak_torque_ratio[a].total_cmp(&d.peak_torque_ratio[b]))
            .unwrap();
        assert_eq!(d.hardest_motor, crate::MOTORS[argmax]);
        assert_eq!(d.hardest_motor_t_s, d.peak_torque_t_s[argmax]);
        for i in 0..4 {
            assert!(
                (d.peak_torque_ratio[i] - d.peak_torque_nm[i] / d.motor_peak_torque_nm).abs()
                    < 1e-12
            );
            assert!(
                (d.rms_torque_ratio[i] - d.rms_torque_nm[i] / d.motor_rated_torque_nm).abs()
                    < 1e-12
            );
            assert!(d.rms_torque_nm[i] > 0.0 && d.rms_torque_nm[i] <= d.peak_torque_nm[i]);
        }
        // At 3 Hz within peak torque and speed, but over the rated RMS torque; the frequency search
        // brackets 3 Hz and names a motor.
        let over = |r: &[f64; 4]| r.iter().any(|&r| r > 1.0);
        assert!(
            !over(&d.peak_torque_ratio) && !over(&d.speed_ratio) && over(&d.rms_torque_ratio),
            "{d:?}"
        );
        assert!(!d.limits_ok);
        let l = d.frequency_limit.as_ref().expect("frequency limit");
        let (ft, fs) = (l.peak_torque_hz.unwrap(), l.speed_hz.unwrap());
        assert!(ft > 3.0 && ft < l.f_max_hz && fs > 3.0, "{l:?}");
        assert!(crate::MOTORS.contains(&l.first_motor.as_deref().unwrap()));
        // The speed ratio is linear in the frequency: the speed limit is where it reaches 1.
        let speed_ratio = d.speed_ratio.iter().fold(0.0_f64, |m, &r| m.max(r));
        assert!(
            (fs - 3.0 / speed_ratio).abs() < 2e-3,
            "{fs} vs {}",
            3.0 / speed_ratio
        );
        let text = run(&s).unwrap().summary.torques_text();
        assert!(
            text.contains(&format!(
                "motor {} first",
                &l.first_motor.as_deref().unwrap()[4..]
            )),
            "{text}"
        );
        // No search when switched off; a CSV trajectory has none either.
        s.dynamics.frequency_limit = false;
        assert_eq!(run(&s).unwrap().summary.dynamics.frequency_limit, None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unreachable_run_writes_nothing() {
        let dir = test_dir("unreachable");
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("far.csv");
        // The second pose is metres beyond the arm's reach.
        std::fs::write(
            &csv,
            "t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,3.0,3.0,-0.42,0\n1,0.3,0.3,-0.42,0\n",
        )
        .unwrap();
        let out = dir.join("out");
        let s = Scenario {
            trajectory: TrajectorySpec::Csv(CsvSpec { path: csv }),
            output: OutputSpec {
                dir: out.clone(),
                summary_json: Some("summary.json".into()),
                ..OutputSpec::default()
            },
            ..Scenario::adept_cycle(1.0, 2)
        };
        let e = run(&s).unwrap_err();
        assert!(
            matches!(
                e,
                CliError::Unreachable {
                    samples: 3,
                    unreachable: 1,
                    ..
                }
            ),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("sample 1") && msg.contains("unreachable") && !msg.contains('\n'),
            "{msg}"
        );
        assert!(!out.exists(), "a failing run created {}", out.display());

        // An existing trace survives a failing run untouched, and no temporary file is left.
        let good = run(&Scenario {
            output: s.output.clone(),
            ..Scenario::adept_cycle(1.0, 11)
        })
        .unwrap();
        let before = std::fs::read(out.join("trace.mcap")).unwrap();
        assert!(run(&s).is_err());
        assert_eq!(std::fs::read(out.join("trace.mcap")).unwrap(), before);
        let names: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), good.summary.outputs.len(), "{names:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A short scheduled, closed-loop scenario: 1 Hz, 201 samples, 1 cycle at 2 kHz.
    fn scheduled_sim(dir: &Path, kind: ControllerKind) -> Scenario {
        let mut s = default_cycle(dir, 201);
        s.dynamics.frequency_limit = false;
        s.schedule = Some(ScheduleSpec {
            max_frequency: false,
            ..ScheduleSpec::with_method(Method::Auto)
        });
        s.controller = Some(pmc_ctrl::sim::ControllerSettings {
            kind,
            sample_rate: 2000.0,
            ..Default::default()
        });
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            ..Default::default()
        });
        s
    }

    fn topics_and_counts(bytes: &[u8]) -> BTreeMap<String, usize> {
        let summary = mcap::Summary::read(bytes)
            .unwrap()
            .expect("summary section");
        let stats = summary.stats.as_ref().expect("statistics");
        summary
            .channels
            .iter()
            .map(|(id, c)| {
                let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
                (c.topic.clone(), n as usize)
            })
            .collect()
    }

    #[test]
    fn schedule_and_simulation_reach_every_output() {
        let dir = test_dir("schedule_and_sim");
        let report = run(&scheduled_sim(&dir, ControllerKind::Lqr)).unwrap();
        let (trace, summary) = (&report.trace, &report.summary);
        let sch = trace.schedule.as_ref().expect("schedule");
        // Downstream outputs are for the scheduled trajectory.
        assert_eq!(trace.cartesian, sch.after.cartesian);
        // As run: before and after at the same (uniform) instants.
        assert_eq!(trace.cartesian.t(), sch.before.cartesian.t());
        assert_eq!(trace.joint, sch.after.joint);
        for k in [0, 50, 200] {
            assert!((trace.torques[k].total - sch.after.torque[k]).amax() < 1e-12);
        }
        let s = summary.schedule.as_ref().unwrap();
        assert_eq!(s.method, Method::Auto);
        assert!(
            (s.cycle_time_s - s.scheduled_cycle_time_s).abs() < 1e-12
                && (s.cycle_time_s - 1.0).abs() < 1e-12
        );
        // The same torques, from the inverse-kinematics configuration (schedule) and from the
        // forward-kinematics one (dynamics summary): equal to rounding.
        for m in 0..4 {
            assert!(
                (s.peak_torque_after_nm[m] - summary.dynamics.peak_torque_nm[m]).abs()
                    <= 1e-12 * s.peak_torque_after_nm[m]
            );
        }
        assert!(
            s.peak_torque_reduction.is_some_and(|c| c > 0.05) && !s.regions.is_empty(),
            "{s:?}"
        );
        assert!(!s.max_frequency_searched && s.max_frequency_before_hz.is_none());
        assert!(
            summary.trajectory.source.ends_with("scheduled (auto)"),
            "{}",
            summary.trajectory.source
        );
        assert_eq!(summary.dynamics.frequency_limit, None);
        let sim = summary.simulation.as_ref().unwrap();
        assert_eq!(
            (sim.summary.cycles, sim.summary.sample_rate, sim.schedule),
            (1, 2000.0, Some(Method::Auto))
        );
        assert!(
            sim.summary.tracking_error.position_max_mm > 0.0
                && sim.summary.tracking_error.position_max_mm < 1.0,
            "{sim:?}"
        );
        let table = summary.to_string();
        for needle in [
            "schedule    method auto",
            "simulation  LQR with feed-forward at 2000 Hz",
            "tracking    position max",
            "observer",
        ] {
            assert!(table.contains(needle), "no {needle:?} in\n{table}");
        }

        let bytes = std::fs::read(dir.join("trace.mcap")).unwrap();
        let counts = topics_and_counts(&bytes);
        // At the default [output] rate, 200 messages a second: the schedule as run (1 s at its
        // default 10 kHz, 10,001 samples) every 50th sample, the loop (1 cycle of 1 s at 2 kHz)
        // every 10th period.
        let n = 201;
        let periods = 200;
        let expected = [
            ("/reference/pose", n),
            ("/reference/pose_original", n),
            ("/schedule/c_t", n),
            ("/schedule/torque_original", n),
            ("/motors/angle", n),
            ("/motors/torque", n),
            ("/sim/state", periods),
            ("/sim/torque", periods),
            ("/sim/tracking", periods),
            ("/sim/observer", periods),
        ];
        for (topic, count) in expected {
            assert_eq!(counts.get(topic), Some(&count), "{topic}: {counts:?}");
        }
        // 14 pmc.* channels and 7 of Foxglove's (crate::foxglove).
        assert_eq!(counts.len(), 21, "{counts:?}");
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            if !schema.name.starts_with("pmc.") {
                continue; // Foxglove's channels: tested in crate::foxglove.
            }
            let flat = crate::protobuf::flat_fields(&schema.data).unwrap();
            let (v, _) = crate::protobuf::decode_flat(&flat, &m.data).unwrap();
            let k = m.sequence as usize;
            match m.channel.topic.as_str() {
                "/schedule/c_t" => {
                    assert_eq!(v["t_original"], sch.t_original[k]);
                    assert_eq!(v["t_new"], sch.after.cartesian.t()[k]);
                    assert_eq!(v["c_t"], sch.c_t[k]);
                }
                "/reference/pose_original" => {
                    assert_eq!(v["x"], sch.before.cartesian.x()[k][0])
                }
                "/sim/torque" => {
                    let sim = trace.simulation.as_ref().unwrap();
                    // The histories keep the written periods only: period k is entry k / stride.
                    assert!(k.is_multiple_of(sim.stride));
                    let h = &sim.history;
                    for (i, id) in crate::MOTOR_IDS.iter().enumerate() {
                        let at = |p: &str| v[&format!("{p}_{id}")];
                        let (ff, fb, tau) = (at("ff"), at("fb"), at("tau"));
                        let applied = h.tau[k / sim.stride][i];
                        assert!((ff + fb - tau).abs() < 1e-9 && tau == applied, "{v:?}");
                    }
                }
                "/sim/tracking" => {
                    assert!(v["position_error_mm"] >= 0.0 && v.contains_key("joint_error_2R"))
                }
                "/sim/observer" => {
                    assert!(v.contains_key("sigma_v_hat_2th") && v.contains_key("sigma_v_1u"))
                }
                _ => {}
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn sim_channels_are_decimated() {
        // At most 1 kHz and 5000 messages by default, every period at full rate.
        let rate = Some(1000.0);
        assert_eq!(sim_stride(30_000, 10_000.0, None, rate), 10);
        assert_eq!(sim_stride(100_000, 10_000.0, None, rate), 20);
        assert_eq!(sim_stride(5_000, 1000.0, None, rate), 1);
        assert_eq!(sim_stride(5_001, 1000.0, None, rate), 2);
        assert_eq!(sim_stride(0, 1000.0, None, rate), 1);
        assert_eq!(sim_stride(30_000, 10_000.0, None, None), 1);
        assert_eq!(sim_stride(30_000, 10_000.0, Some(3), rate), 3);
        assert_eq!(sim_stride(30_000, 10_000.0, Some(3), None), 3);
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
        assert_eq!(rate_stride(&t, rate), 1);
        assert_eq!(rate_stride(&t, Some(500.0)), 2);
        assert_eq!(rate_stride(&t, None), 1);
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 / 4000.0).collect();
        assert_eq!(rate_stride(&t, rate), 4);
        assert_eq!(rate_stride(&t[..1], rate), 1);
        let dir = test_dir("decimate");
        let mut s = scheduled_sim(&dir, ControllerKind::Pid);
        s.output.decimate = Some(3);
        let report = run(&s).unwrap();
        assert_eq!(report.summary.simulation.as_ref().unwrap().mcap_stride, 3);
        let bytes = std::fs::read(dir.join("trace.mcap")).unwrap();
        let counts = topics_and_counts(&bytes);
        assert_eq!(counts["/sim/state"], 2000_usize.div_ceil(3));
        assert!(
            !counts.contains_key("/sim/observer"),
            "PID has no observer: {counts:?}"
        );
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let state = summary
            .channels
            .values()
            .find(|c| c.topic == "/sim/state")
            .unwrap();
        let description = &state.metadata["description"];
        assert!(
            description.contains("every 3 control period(s) of 2000 Hz"),
            "{description}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn diverging_simulation_fails_and_writes_nothing() {
        let dir = test_dir("diverge");
        // Open loop from an initial error just inside a tight divergence bound: the error
        // grows past it within the cycle.
        let mut s = scheduled_sim(&dir, ControllerKind::FeedForward);
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            initial_error: [0.009, 0.0, 0.0, 0.0],
            max_tracking_error: 0.01,
            ..Default::default()
        });
        let e = run(&s).unwrap_err();
        assert!(matches!(e, CliError::Simulation(_)), "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("simulation diverged at t = ")
                && msg.contains("'s angle error ")
                && msg.len() < 300
                && !msg.contains('\n'),
            "{msg}"
        );
        assert!(!dir.exists());
    }

    #[test]
    fn max_frequency_before_and_after() {
        let dir = test_dir("max_frequency");
        let mut s = default_cycle(&dir, 201);
        s.output.trace = false;
        s.output.summary_json = None;
        s.schedule = Some(ScheduleSpec::with_method(Method::Auto));
        let report = run(&s).unwrap();
        let sch = report.summary.schedule.unwrap();
        let (before, after) = (
            sch.max_frequency_before_hz.unwrap(),
            sch.max_frequency_after_hz.unwrap(),
        );
        // The unscheduled search agrees with the dynamics' own (to 1e-3 Hz) within the tolerance.
        let d = Dynamics::new(&PmcParams::default());
        let limit = adept_frequency_limit(
            &d,
            &PmcParams::default().motor,
            &AdeptCycle::default(),
            FREQUENCY_SEARCH_SAMPLES,
            20.0,
        )
        .unwrap();
        let own = limit.frequency().unwrap();
        assert!(
            (before - own).abs() < 2.0 * MAX_FREQUENCY_TOL,
            "{before} vs {own}"
        );
        // Per limit too; `auto` raises the peak-torque limit, but the thermal one binds.
        let (pb, pa) = (
            sch.max_frequency_per_limit_before.unwrap(),
            sch.max_frequency_per_limit_after.unwrap(),
        );
        let own_peak = limit.peak_torque_frequency.unwrap();
        assert!((pb.peak_torque_hz.unwrap() - own_peak).abs() < 2.0 * MAX_FREQUENCY_TOL);
        assert!(
            (pb.rms_torque_hz.unwrap() - limit.rms_torque_frequency.unwrap()).abs()
                < 2.0 * MAX_FREQUENCY_TOL
        );
        assert!(pa.peak_torque_hz.unwrap() > pb.peak_torque_hz.unwrap());
        assert_eq!(Some(after), pa.highest_hz);
        assert_eq!(pa.f_max_hz, 20.0);
        assert_eq!(
            sch.max_frequency_limited_by_before,
            Some("RMS torque".to_string())
        );
        // The same binding limit and motor as the dynamics' own search, unscheduled.
        assert_eq!(
            (pb.binding, pb.binding_motor),
            (
                limit.binding,
                limit.binding_motor.map(|m| crate::MOTORS[m].to_string())
            )
        );
        assert!(
            report.summary.outputs.is_empty() && !dir.exists(),
            "{:?}",
            report.summary.outputs
        );
    }

    #[test]
    fn compare_schedules_against_the_optimum() {
        let mut s = Scenario::adept_cycle(1.0, 201);
        s.schedule = Some(ScheduleSpec {
            max_frequency: false,
            ..ScheduleSpec::default()
        });
        let c = compare_schedules(
            &s,
            &[Method::Table1, Method::Auto, Method::Optimal],
            &NoProgress,
        )
        .unwrap();
        let methods: Vec<Method> = c.methods.iter().map(|m| m.schedule.method).collect();
        assert_eq!(
            methods,
            [Method::None, Method::Table1, Method::Auto, Method::Optimal]
        );
        assert!(
            c.optimal_bound > 0.0
                && c.optimal_bound < c.methods[0].schedule.peak_torque_ratio_before
        );
        for m in &c.methods {
            // No re-timing beats the optimal bound (to the grid and the friction iteration).
            assert!(
                m.of_optimal > 0.99,
                "{}: {}",
                m.schedule.method,
                m.of_optimal
            );
            assert!((m.schedule.cycle_time_s - m.schedule.scheduled_cycle_time_s).abs() < 1e-12);
        }
        assert!(
            (c.methods[3].of_optimal - 1.0).abs() < 0.02,
            "{}",
            c.methods[3].of_optimal
        );
        assert_eq!(c.methods[0].schedule.peak_torque_reduction, Some(0.0));
        let table = c.to_string();
        assert!(
            table.contains("paper")
                && table.contains("30.0")
                && table.contains("35.0")
                && table.contains("table1"),
            "{table}"
        );
        // Without the optimal method among them, the bound is still computed.
        let c = compare_schedules(&s, &[Method::Auto], &NoProgress).unwrap();
        assert_eq!(c.methods.len(), 2);
        assert!(c.optimal_bound.is_finite());
    }

    #[test]
    fn sweep_writes_json_and_csv() {
        let dir = test_dir("sweep");
        let mut s = default_cycle(&dir, 201);
        s.dynamics.frequency_limit = false;
        s.output.trace = false;
        s.output.sweep_csv = Some("sweep.csv".into());
        let mut configs = pmc_ctrl::sim::SweepConfig::paper(Method::Table1);
        configs
            .iter_mut()
            .for_each(|c| c.controller.sample_rate = 2000.0);
        s.sweep = Some(crate::scenario::SweepSpec {
            frequencies: crate::scenario::Frequencies(vec![1.0, 2.0]),
            schedule: Method::Table1,
            configs: Some(configs),
        });
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            ..Default::default()
        });
        struct Count(
            std::sync::atomic::AtomicU64,
            std::sync::Mutex<Vec<(String, Option<u64>)>>,
        );
        impl Progress for Count {
            fn start(&self, label: &str, total: Option<u64>) {
                self.1.lock().unwrap().push((label.into(), total));
            }
            fn tick(&self) {
                self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        }
        let progress = Count(0.into(), Default::default());
        let report = run_with_progress(&s, &progress).unwrap();
        assert_eq!(progress.0.into_inner(), 8);
        assert_eq!(
            progress.1.into_inner().unwrap(),
            [("sweep".to_string(), Some(8))]
        );
        let sw = report.summary.sweep.as_ref().unwrap();
        assert_eq!((sw.points.len(), sw.failed), (8, 0));
        assert_eq!(
            report.summary.outputs,
            vec![
                dir.join("sweep.json"),
                dir.join("sweep.csv"),
                dir.join("summary.json")
            ]
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap())
                .unwrap();
        assert_eq!(json["points"].as_array().unwrap().len(), 8);
        assert_eq!(
            json["configs"],
            serde_json::json!(["PID", "PID + VS", "LQR", "LQR + VS"])
        );
        let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 9);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(header.len(), 20, "{header:?}");
        assert!(
            lines[1..]
                .iter()
                .all(|l| l.split(',').count() == header.len() && l.contains(",true,")),
            "{csv}"
        );
        assert!(lines[5].starts_with("2,PID,true,"), "{csv}");
        let table = sw.to_string();
        assert!(
            table.contains("max torque, worst motor (N m)")
                && table.contains("LQR + VS")
                && table.contains("position tracking error"),
            "{table}"
        );
        assert!(!dir.join("trace.mcap").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn trajectory_csv_is_the_scheduled_trajectory() {
        let dir = test_dir("trajectory_csv");
        let mut s = default_cycle(&dir, 101);
        s.schedule = Some(ScheduleSpec {
            max_frequency: false,
            ..ScheduleSpec::with_method(Method::Table1)
        });
        s.output.trajectory_csv = Some("scheduled.csv".into());
        let report = run(&s).unwrap();
        let back = CartesianTrajectory::from_csv_file(dir.join("scheduled.csv")).unwrap();
        assert_eq!(back, report.trace.cartesian);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A report is data: serialised (as `pmc.Report` pickles) and read back, it is the same,
    /// value for value, for a run that schedules, simulates and searches the frequency limits.
    #[test]
    fn a_report_round_trips_through_serde() {
        let mut s = Scenario::adept_cycle(2.0, 101);
        s.schedule = Some(ScheduleSpec::with_method(Method::Auto));
        s.controller = Some(pmc_ctrl::sim::ControllerSettings {
            kind: ControllerKind::Lqr,
            sample_rate: 2000.0,
            ..Default::default()
        });
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            ..Default::default()
        });
        let report = compute(&s, &NoProgress).unwrap();
        let text = serde_json::to_string(&report).unwrap();
        let back: Report = serde_json::from_str(&text).unwrap();
        assert_eq!(back, report);
        assert_eq!(
            back.summary.to_json().unwrap(),
            report.summary.to_json().unwrap()
        );
    }

    #[test]
    fn bad_robot_file_is_named() {
        let s = Scenario {
            robot: crate::scenario::RobotSpec {
                file: Some("no/such/robot.toml".into()),
            },
            ..Scenario::adept_cycle(1.0, 11)
        };
        let e = run(&s).unwrap_err().to_string();
        assert!(e.contains("no/such/robot.toml"), "{e}");
    }
}
