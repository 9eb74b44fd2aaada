//! `pmc`: the command line of the Peppermill Carrier tools. A thin shell over the library:
//! `pmc run` reads scenario files and the shortcuts (`cycle`, `torques`, `schedule`, `simulate`,
//! `sweep`) build a [`Scenario`] from their flags, and all run the one pipeline
//! ([`pmc_cli::run_with_progress`]) and print the one [`pmc_cli::Summary`]; `pmc check` loads
//! scenarios without running them ([`pmc_cli::check`]); `pmc completions` prints a shell
//! completion script. See `pmc --help`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, CommandFactory, Parser, Subcommand};
use clap_complete::Shell;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pmc_cli::live::LiveSettings;
use pmc_cli::pipeline::{compare_schedules, run_with_progress, Progress, ALL_METHODS};
use pmc_cli::scenario::{
    parse_frequencies, CsvSpec, Frequencies, OutputSpec, ScheduleSpec, SweepSpec, TrajectorySpec,
    DEFAULT_SAMPLES,
};
use pmc_cli::{CliError, Scenario};
use pmc_ctrl::schedule::smooth::Objective;
use pmc_ctrl::schedule::Method;
use pmc_ctrl::sim::{ControllerKind, ControllerSettings, SimulationSettings};

#[derive(Parser)]
#[command(
    name = "pmc",
    version,
    about = "Plan and check trajectories of the Peppermill Carrier (PMC) robot",
    after_help = "Outputs: `pmc run` writes what each scenario's [output] asks for (into output.dir, \
                  or --out DIR). The shortcuts (cycle, torques, schedule, simulate, sweep) write \
                  nothing unless asked: --out DIR writes their files into DIR, --trace FILE the \
                  MCAP trace to FILE. --json prints the summary as one JSON object per line."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run scenario files, in order: robot, trajectory, schedule, controller, sweep, outputs (MCAP
    /// trace, summary). Every scenario is tried; the exit is non-zero if any failed.
    Run {
        /// Scenario TOML files (see examples/cycle.toml, schedule.toml, simulate.toml).
        #[arg(required = true, value_name = "SCENARIO")]
        scenarios: Vec<PathBuf>,
        #[command(flatten)]
        output: RunOutputArgs,
    },
    /// Check scenario files without running them: parse, validate, load the robot and trajectory
    /// files, and check that the robot reaches every sample. One line per file; the exit is
    /// non-zero if any fails.
    Check {
        /// Scenario TOML files.
        #[arg(required = true, value_name = "SCENARIO")]
        scenarios: Vec<PathBuf>,
        /// Print one JSON object per file on one line (`file`, `ok`, `robot`, `trajectory`,
        /// `error`) instead of the text.
        #[arg(long)]
        json: bool,
    },
    /// Run the Adept test cycle at a frequency (a scenario built from the flags).
    Cycle {
        #[command(flatten)]
        cycle: CycleArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Motor torques of the Adept test cycle at a frequency, and the frequencies at which the
    /// motors run out of peak torque and of speed (the same run as `cycle`, torque-focused output).
    Torques {
        #[command(flatten)]
        cycle: CycleArgs,
        /// Include Coulomb friction at the motors (the robot's motor.coulomb_friction).
        #[arg(long)]
        coulomb: bool,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Velocity scheduling at fixed cycle time: the Adept cycle (or a CSV trajectory) before and
    /// after, and the highest frequency each allows. --out DIR writes DIR/trajectory.csv (the
    /// retimed trajectory) and DIR/summary.json.
    Schedule(ScheduleArgs),
    /// Closed-loop simulation of the Adept cycle (optionally scheduled) under the LQR or the PID.
    Simulate(SimulateArgs),
    /// Max torque and tracking error of the paper's four configurations (PID, PID + VS, LQR,
    /// LQR + VS) over a range of cycle frequencies, in parallel. --out DIR writes DIR/sweep.json,
    /// DIR/sweep.csv and DIR/summary.json.
    Sweep(SweepArgs),
    /// A design study: the scenario's [study] section run point by point (in parallel), one
    /// row per point in a table (default OUT/STEM.parquet), each point committed to a store as it
    /// finishes (default OUT/STEM.store) so that a rerun skips it and a stopped run resumes.
    Study(StudyArgs),
    /// Print a shell completion script for pmc to stdout, e.g. `pmc completions bash >
    /// ~/.local/share/bash-completion/completions/pmc`.
    Completions {
        /// The shell.
        shell: Shell,
    },
}

#[derive(Args)]
struct CycleArgs {
    /// Cycle frequency (Hz, cycles per second).
    #[arg(long, allow_negative_numbers = true)]
    frequency: f64,
    /// Robot parameter TOML file (default: the built-in robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of samples over one cycle, both ends included.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
}

impl CycleArgs {
    fn scenario(self) -> Scenario {
        let mut s = Scenario::adept_cycle(self.frequency, self.samples);
        s.robot.file = self.robot;
        s
    }
}

/// The output flags of `pmc run`.
#[derive(Args)]
struct RunOutputArgs {
    /// Output directory, relative to the current directory (overrides every scenario's
    /// output.dir; created if missing).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write the MCAP trace to FILE (relative to the current directory), whatever the
    /// scenario's output.trace and output.mcap say. One scenario only.
    #[arg(long, value_name = "FILE", conflicts_with = "no_trace")]
    trace: Option<PathBuf>,
    /// Write no MCAP trace, whatever the scenario's output.trace says.
    #[arg(long)]
    no_trace: bool,
    /// Print each scenario's summary as one JSON object on one line (JSON Lines, in the order
    /// given; `null` for a scenario that failed before its summary) instead of a table.
    #[arg(long)]
    json: bool,
    /// Exit with code 3, after writing the outputs, if any motor exceeds its peak torque,
    /// maximum speed or rated RMS torque (in the torque check or the closed-loop run), or a rate
    /// bound of the schedule is not met as run (a failure exits 1). The scenario key is
    /// output.strict.
    #[arg(long)]
    strict: bool,
}

/// The output flags of the shortcuts: nothing is written unless asked.
#[derive(Args)]
struct OutputArgs {
    /// Write the command's files into DIR (relative to the current directory, created if
    /// missing): summary.json (the --json object) and those its description names. Without
    /// --out nothing is written but the --trace file.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Also write the MCAP trace to FILE (relative to the current directory).
    #[arg(long, value_name = "FILE", conflicts_with = "no_trace")]
    trace: Option<PathBuf>,
    /// Write no MCAP trace (the default; accepted for symmetry with `pmc run --no-trace`).
    #[arg(long)]
    no_trace: bool,
    /// Print the summary as one JSON object on one line instead of a table (the object
    /// `pmc run --json` prints).
    #[arg(long)]
    json: bool,
    /// Exit with code 3, after writing the outputs, if any motor exceeds its peak torque,
    /// maximum speed or rated RMS torque, or a rate bound of the schedule is not met as run.
    #[arg(long)]
    strict: bool,
}

impl OutputArgs {
    /// The `[output]` of a shortcut's scenario: the trace if `--trace`, and with `--out` the
    /// summary and the files `extra` adds.
    fn spec(&self, extra: impl FnOnce(&mut OutputSpec)) -> OutputSpec {
        let mut o = OutputSpec {
            trace: self.trace.is_some(),
            trace_path: self.trace.clone(),
            sweep_json: None,
            strict: self.strict,
            ..OutputSpec::default()
        };
        if let Some(dir) = &self.out {
            o.dir = dir.clone();
            o.summary_json = Some(SUMMARY_JSON.into());
            extra(&mut o);
        }
        o
    }
}

/// File name of the summary that a shortcut's `--out DIR` writes.
const SUMMARY_JSON: &str = "summary.json";

#[derive(Args)]
struct ScheduleArgs {
    /// Adept cycle frequency (Hz); not needed with --trajectory.
    #[arg(
        long,
        allow_negative_numbers = true,
        required_unless_present = "trajectory",
        conflicts_with = "trajectory"
    )]
    frequency: Option<f64>,
    /// Scheduling method: none, table1, auto, optimized (Nelder-Mead; slow), optimal (the bound)
    /// or smooth (the deployable optimum).
    #[arg(long, default_value = "auto", conflicts_with = "all")]
    method: Method,
    /// Compare table1, auto, optimized, optimal and smooth on the same trajectory (one table;
    /// --json prints the comparison object, --out DIR writes it to DIR/comparison.json), each
    /// with its max-frequency search.
    #[arg(long, conflicts_with_all = ["trace", "strict"])]
    all: bool,
    /// smooth: bound on every motor's torque rate (N m/s), as run.
    #[arg(long, conflicts_with = "jerk_limit", allow_negative_numbers = true)]
    torque_rate_limit: Option<f64>,
    /// smooth: bound on every motor's jerk (rad/s^3), as run.
    #[arg(long, allow_negative_numbers = true)]
    jerk_limit: Option<f64>,
    /// smooth: what it minimises, peak_torque (the default) or rms_torque (the lowest RMS torque
    /// against the rated torque, every motor within its peak torque: continuous duty).
    #[arg(long)]
    objective: Option<Objective>,
    /// A CSV trajectory (t,x,y,z,phi or with derivatives, t from 0) instead of the Adept cycle.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Robot parameter TOML file (default: the built-in robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of samples over one Adept cycle, both ends included.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// Skip the max-frequency search (Adept cycle only; it takes a few trials of the method per
    /// limit).
    #[arg(long)]
    no_max_frequency: bool,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct SimulateArgs {
    /// Adept cycle frequency (Hz).
    #[arg(long, allow_negative_numbers = true)]
    frequency: f64,
    /// Controller: lqr (normalised-variable LQR with observer) or pid.
    #[arg(long, default_value = "lqr")]
    controller: ControllerKind,
    /// Re-time the reference first (at the same cycle time): none, table1, auto, optimized,
    /// optimal or smooth (the same methods as `pmc schedule --method`).
    #[arg(long, alias = "schedule")]
    method: Option<Method>,
    /// Cycles to simulate (the figures are of the last).
    #[arg(long)]
    cycles: Option<usize>,
    /// Controller sample rate (Hz; default 10000).
    #[arg(long, allow_negative_numbers = true)]
    sample_rate: Option<f64>,
    /// Leave out the inverse-dynamics feed-forward (default: on for lqr, eq. 17; off for pid).
    #[arg(long, conflicts_with = "feed_forward")]
    no_feed_forward: bool,
    /// Add the inverse-dynamics feed-forward (default: on for lqr, off for pid).
    #[arg(long)]
    feed_forward: bool,
    /// Let the plant take any torque the controller commands (default: clipped at the motors'
    /// peak torque, as a servo drive does).
    #[arg(long)]
    no_saturate: bool,
    /// Robot parameter TOML file (default: the built-in robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of samples of the reference cycle, both ends included.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// After the run, serve it live over Foxglove's WebSocket protocol on 127.0.0.1 (in
    /// Foxglove: Open connection, Foxglove WebSocket, ws://127.0.0.1:PORT): the trace's messages
    /// at real time x --speed, replayed again and again until Ctrl-C (--live-once: once).
    /// Clients may connect and leave at any time.
    #[arg(long)]
    live: bool,
    /// Port of the live view (0: any free port; the address is printed on stderr).
    #[arg(long, default_value_t = pmc_cli::live::DEFAULT_PORT, requires = "live")]
    port: u16,
    /// Speed factor of the live view: trace time over wall time (0.1: ten times slower).
    #[arg(
        long,
        default_value_t = 1.0,
        requires = "live",
        allow_negative_numbers = true
    )]
    speed: f64,
    /// Longest wait for a first client of the live view (s); none by then: stop. Default:
    /// without limit, or 10 s with --live-once. Later clients may come at any time.
    #[arg(long, requires = "live", allow_negative_numbers = true)]
    live_wait: Option<f64>,
    /// Replay the live view once and stop (early if every client has left), instead of
    /// replaying until Ctrl-C.
    #[arg(long, requires = "live")]
    live_once: bool,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct SweepArgs {
    /// Frequencies (Hz): start:stop:step (inclusive, e.g. 1:4:0.25) or a list 1,2,3.
    #[arg(long, value_parser = frequencies_arg)]
    frequencies: Frequencies,
    /// Re-timing method of the "+ VS" configurations (as `pmc schedule --method`).
    #[arg(long, alias = "schedule", default_value = "auto")]
    method: Method,
    /// Cycles per run (the figures are of the last; default 3).
    #[arg(long)]
    cycles: Option<usize>,
    /// Controller sample rate of every configuration (Hz; default 10000).
    #[arg(long, allow_negative_numbers = true)]
    sample_rate: Option<f64>,
    /// Let the plant take any torque the controllers command (default: clipped at the motors'
    /// peak torque; runs that then fall behind are reported as failed).
    #[arg(long)]
    no_saturate: bool,
    /// Robot parameter TOML file (default: the built-in robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of samples of each reference cycle, both ends included.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Args)]
struct StudyArgs {
    /// The scenario TOML file with a [study] section (see examples/study.toml).
    scenario: PathBuf,
    /// Directory of the default table and store (default: the scenario's output.dir).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// The table to write: Parquet if FILE ends in .parquet, else CSV (default
    /// OUT/STEM.parquet).
    #[arg(long, value_name = "FILE")]
    table: Option<PathBuf>,
    /// The store directory (default OUT/STEM.store).
    #[arg(long, value_name = "DIR", conflicts_with = "no_store")]
    store: Option<PathBuf>,
    /// Keep nothing between runs (every point is computed).
    #[arg(long)]
    no_store: bool,
    /// Worker threads (default: one per core).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Rows of the best points to print (by the highest frequency, unscheduled or scheduled).
    #[arg(long, default_value_t = 5)]
    best: usize,
}

/// `pmc study`: run the points not in the store, write the table, print the best points.
fn study(a: StudyArgs) -> Result<(), CliError> {
    let file = a.scenario.display().to_string();
    let s = Scenario::from_file(&a.scenario)?;
    let study = pmc_cli::study::Study::new(&s, &file)?;
    let stem = a
        .scenario
        .file_stem()
        .map_or("study".into(), |n| n.to_string_lossy().into_owned());
    let dir = a.out.unwrap_or_else(|| s.output.dir.clone());
    let table_path = a
        .table
        .unwrap_or_else(|| dir.join(format!("{stem}.parquet")));
    let options = pmc_cli::study::RunOptions {
        threads: a.threads.unwrap_or(0),
        store: (!a.no_store).then(|| a.store.unwrap_or_else(|| dir.join(format!("{stem}.store")))),
    };
    if let Some(parent) = table_path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| CliError::io(parent, e))?;
    }
    let started = Instant::now();
    let ran = match pmc_cli::study::run(&study, &options, &Bar::new()) {
        Err(CliError::Interrupted) => {
            if let Some(store) = &options.store {
                let kept = std::fs::read_dir(store.join("points")).map_or(0, |d| {
                    d.flatten()
                        .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
                        .count()
                });
                eprintln!(
                    "study: {kept} points are in {} (of {} in the study); run it again to resume",
                    store.display(),
                    study.points.len()
                );
            }
            return Err(CliError::Interrupted);
        }
        other => other?,
    };
    let table = pmc_cli::study::table::Table::new(&study, &ran.records);
    table.write(&table_path)?;
    print(&pmc_cli::study::summary_text(
        &study,
        &ran,
        a.best,
        &table_path,
        started.elapsed().as_secs_f64(),
    ))
}

fn frequencies_arg(s: &str) -> Result<Frequencies, String> {
    parse_frequencies(s).map(Frequencies)
}

/// Progress on stderr: a bar, drawn only when stderr is a terminal (and only between `start` and
/// `finish`); elsewhere (a log, CI) a line every [`LOG_EVERY`] and one when a step that took over
/// a second ends.
struct Bar {
    bar: ProgressBar,
    terminal: bool,
    /// The step's label, its start and the last line's time (non-terminal only).
    log: std::sync::Mutex<Option<(String, Instant, Instant)>>,
}

/// Longest silence of the non-terminal progress lines.
const LOG_EVERY: Duration = Duration::from_secs(5);

impl Bar {
    fn new() -> Self {
        Bar {
            bar: ProgressBar::hidden(),
            terminal: std::io::stderr().is_terminal(),
            log: std::sync::Mutex::new(None),
        }
    }

    /// The non-terminal line of the step, if it is due (`end`: the step ended; a line if it
    /// took over a second).
    fn log_line(&self, end: bool) {
        if self.terminal {
            return;
        }
        let Ok(mut log) = self.log.lock() else { return };
        let now = Instant::now();
        if let Some((label, start, last)) = log.as_mut() {
            let elapsed = now.duration_since(*start).as_secs_f64();
            let count = match self.bar.length() {
                Some(n) => format!(" {}/{n}", self.bar.position()),
                None => String::new(),
            };
            if end && elapsed > 1.0 {
                eprintln!("{label}:{count} done in {elapsed:.1} s");
            } else if !end && now.duration_since(*last) >= LOG_EVERY {
                eprintln!("{label}:{count} ({elapsed:.0} s)");
                *last = now;
            }
        }
        if end {
            *log = None;
        }
    }
}

impl Progress for Bar {
    fn start(&self, label: &str, total: Option<u64>) {
        let bar = &self.bar;
        bar.set_draw_target(ProgressDrawTarget::hidden());
        let style = match total {
            Some(_) => {
                ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed}, ETA {eta})")
                    .map(|s| s.progress_chars("=> "))
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
            }
            None => ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        };
        bar.set_style(style);
        match total {
            Some(n) => bar.set_length(n),
            None => bar.unset_length(),
        }
        bar.set_message(label.to_string());
        bar.reset();
        if let Ok(mut log) = self.log.lock() {
            let now = Instant::now();
            *log = Some((label.to_string(), now, now));
        }
        if self.terminal {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            if total.is_none() {
                bar.enable_steady_tick(Duration::from_millis(100));
            }
        }
    }
    fn tick(&self) {
        self.bar.inc(1);
        self.log_line(false);
    }
    fn finish(&self) {
        self.log_line(true);
        self.bar.disable_steady_tick();
        self.bar.finish_and_clear();
        self.bar.set_draw_target(ProgressDrawTarget::hidden());
    }
}

fn main() -> ExitCode {
    // clap prints usage errors itself and exits with code 2.
    let command = Cli::parse().command;
    // Ctrl-C and SIGTERM stop the computation (within milliseconds) and leave no file behind.
    let _interrupt = pmc_cli::interrupt::InterruptGuard::install();
    let code = match command {
        Command::Run { scenarios, output } => run(&scenarios, &output),
        Command::Check { scenarios, json } => check(&scenarios, json),
        Command::Completions { shell } => {
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "pmc", &mut script);
            report(print(&String::from_utf8_lossy(&script)))
        }
        Command::Study(a) => report(study(a)),
        shortcut => report(execute(shortcut)),
    };
    if pmc_kin::interrupt::requested() {
        // The shell's convention for a run ended by SIGINT.
        ExitCode::from(130)
    } else {
        code
    }
}

/// The exit of a shortcut: 0, or its error on one line of stderr and [`exit_code`].
fn report(result: Result<(), CliError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e.to_string()));
            ExitCode::from(exit_code(&e))
        }
    }
}

/// A message on one line: its lines trimmed and joined by spaces.
fn one_line(message: &str) -> String {
    let lines: Vec<&str> = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines.join(" ")
}

/// The one-line error of a scenario file: the message, prefixed by the file unless it already
/// starts with it.
fn file_error(file: &str, e: &CliError) -> String {
    let message = one_line(&e.to_string());
    if message.starts_with(file) {
        message
    } else {
        format!("{file}: {message}")
    }
}

/// `pmc run`: each scenario in order; every failure is one line on stderr naming the file, and
/// the exit is 1 if any failed (after trying all).
fn run(paths: &[PathBuf], output: &RunOutputArgs) -> ExitCode {
    if output.trace.is_some() && paths.len() > 1 {
        let mut cli = Cli::command();
        cli.build();
        cli.find_subcommand_mut("run")
            .expect("the run subcommand")
            .error(
                clap::error::ErrorKind::ArgumentConflict,
                "--trace FILE takes one scenario (the traces of several would overwrite each \
                 other); name each scenario's trace with its output.mcap instead",
            )
            .exit();
    }
    // The exit: 1 if a scenario failed, else 3 if one exceeded a limit under --strict.
    let mut code = 0;
    for (i, path) in paths.iter().enumerate() {
        if pmc_kin::interrupt::requested() {
            break;
        }
        let file = path.display().to_string();
        let mut printed = false;
        let result = (|| {
            if !output.json && paths.len() > 1 {
                let gap = if i > 0 { "\n" } else { "" };
                print(&format!("{gap}{:<12}{file}\n", "scenario"))?;
            }
            run_one(path, &file, output, &mut printed)
        })();
        if let Err(e) = result {
            if output.json && !printed {
                let _ = print("null\n");
            }
            eprintln!("error: {}", file_error(&file, &e));
            code = match (code, exit_code(&e)) {
                (1, _) | (_, 1) => 1,
                (_, c) => c,
            };
        }
    }
    ExitCode::from(code)
}

/// One scenario of `pmc run`; `printed` tells whether its summary was printed.
fn run_one(
    path: &Path,
    file: &str,
    output: &RunOutputArgs,
    printed: &mut bool,
) -> Result<(), CliError> {
    let mut s = Scenario::from_file(path)?;
    if s.study.take().is_some() {
        eprintln!("note: {file}: its [study] is run by `pmc study`; `pmc run` runs the scenario without it");
    }
    if let Some(dir) = &output.out {
        s.output.dir = dir.clone();
    }
    if let Some(trace) = &output.trace {
        s.output.trace = true;
        s.output.trace_path = Some(trace.clone());
    }
    if output.no_trace {
        s.output.trace = false;
    }
    s.output.strict |= output.strict;
    s.validate(file)?;
    pmc_cli::outpath::check_run(&s, path)?;
    let report = run_with_progress(&s, &Bar::new())?;
    let summary = &report.summary;
    print(&if output.json {
        summary.to_json_line()? + "\n"
    } else {
        summary.to_string()
    })?;
    *printed = true;
    if s.output.strict {
        strict_check(summary.violations(), summary.unmet_rate_bounds())?;
    }
    Ok(())
}

/// `pmc check --json`: one line per file.
#[derive(serde::Serialize)]
struct CheckLine<'a> {
    /// The scenario file.
    file: &'a str,
    /// Whether it passed.
    ok: bool,
    /// The robot's name (if it passed).
    robot: Option<&'a str>,
    /// The trajectory (if it passed).
    trajectory: Option<&'a pmc_cli::summary::TrajectorySummary>,
    /// Why not (if it failed), the line stderr has.
    error: Option<String>,
}

/// `pmc check`: one line per file (stdout if good, stderr if not; with `--json` one JSON object
/// per file on stdout); exit 1 if any fails.
fn check(paths: &[PathBuf], json: bool) -> ExitCode {
    let mut failed = false;
    for path in paths {
        let file = path.display().to_string();
        let checked = Scenario::from_file(path).and_then(|s| pmc_cli::check(&s));
        failed |= checked.is_err();
        let error = checked.as_ref().err().map(|e| file_error(&file, e));
        let line = match (&checked, json) {
            (_, true) => {
                let c = checked.as_ref().ok();
                let line = CheckLine {
                    file: &file,
                    ok: c.is_some(),
                    robot: c.map(|c| c.robot.as_str()),
                    trajectory: c.map(|c| &c.trajectory),
                    error,
                };
                serde_json::to_string(&line)
                    .map(|j| j + "\n")
                    .map_err(CliError::from)
            }
            (Ok(c), false) => Ok(format!(
                "{file}: ok (robot {}; {}, {} samples, cycle time {} s, all reachable)\n",
                c.robot, c.trajectory.source, c.trajectory.samples, c.trajectory.cycle_time_s
            )),
            (Err(_), false) => {
                eprintln!("error: {}", error.unwrap_or_default());
                continue;
            }
        };
        if let Err(e) = line.and_then(|l| print(&l)) {
            eprintln!("error: {}", one_line(&e.to_string()));
            return ExitCode::from(1);
        }
    }
    ExitCode::from(u8::from(failed))
}

/// `--strict`: fail on the first of `violations` (a motor over a limit), else on the first rate
/// bound the schedule did not keep as run, naming how many more there are of both.
fn strict_check(
    violations: Vec<(&str, pmc_dyn::Violation)>,
    unmet_bounds: Vec<String>,
) -> Result<(), CliError> {
    let more = (violations.len() + unmet_bounds.len()).saturating_sub(1);
    match (violations.first(), unmet_bounds.first()) {
        (Some((section, worst)), _) => Err(CliError::LimitsExceeded {
            worst: format!("{worst} ({section})"),
            more,
        }),
        (None, Some(bound)) => Err(CliError::LimitsExceeded {
            worst: format!("{bound} (schedule)"),
            more,
        }),
        (None, None) => Ok(()),
    }
}

/// How a shortcut prints its summary as a table.
#[derive(Clone, Copy, PartialEq)]
enum Print {
    Full,
    Torques,
    Schedule,
    Simulate,
    Sweep,
}

/// The shortcuts: build a scenario from the flags and run it.
fn execute(command: Command) -> Result<(), CliError> {
    let mut live = None;
    let (mut scenario, output, origin, style) = match command {
        Command::Run { .. }
        | Command::Check { .. }
        | Command::Completions { .. }
        | Command::Study(_) => {
            unreachable!("handled in main")
        }
        Command::Cycle { cycle, output } => (cycle.scenario(), output, "pmc cycle", Print::Full),
        Command::Torques {
            cycle,
            coulomb,
            output,
        } => {
            let mut s = cycle.scenario();
            s.dynamics.coulomb = coulomb;
            (s, output, "pmc torques", Print::Torques)
        }
        Command::Schedule(a) => {
            let all = a.all;
            let (s, output) = a.scenario();
            if all {
                return schedule_all(&s, &output);
            }
            (s, output, "pmc schedule", Print::Schedule)
        }
        Command::Simulate(a) => {
            if a.live {
                let settings = LiveSettings {
                    port: a.port,
                    speed: a.speed,
                    wait: a
                        .live_wait
                        .or(a.live_once.then_some(pmc_cli::live::DEFAULT_WAIT)),
                    once: a.live_once,
                };
                settings.validate()?;
                live = Some(settings);
            }
            let mut s = Scenario::adept_cycle(a.frequency, a.samples);
            s.robot.file = a.robot;
            s.dynamics.frequency_limit = false;
            s.schedule = a.method.map(|m| ScheduleSpec {
                max_frequency: false,
                ..ScheduleSpec::with_method(m)
            });
            let mut c = ControllerSettings {
                kind: a.controller,
                feed_forward: if a.no_feed_forward {
                    Some(false)
                } else if a.feed_forward {
                    Some(true)
                } else {
                    None
                },
                ..ControllerSettings::default()
            };
            if let Some(rate) = a.sample_rate {
                c.sample_rate = rate;
            }
            s.controller = Some(c);
            s.simulation = Some(SimulationSettings {
                cycles: a.cycles.unwrap_or(SimulationSettings::default().cycles),
                saturate: !a.no_saturate,
                ..SimulationSettings::default()
            });
            (s, a.output, "pmc simulate", Print::Simulate)
        }
        Command::Sweep(a) => {
            let first = a.frequencies.0.first().copied().unwrap_or(1.0);
            let mut s = Scenario::adept_cycle(first, a.samples);
            s.robot.file = a.robot;
            s.dynamics.frequency_limit = false;
            let mut spec = SweepSpec {
                frequencies: a.frequencies,
                schedule: a.method,
                configs: None,
            };
            if let Some(rate) = a.sample_rate {
                let mut configs = spec.configs();
                configs
                    .iter_mut()
                    .for_each(|c| c.controller.sample_rate = rate);
                spec.configs = Some(configs);
            }
            s.sweep = Some(spec);
            s.simulation = Some(SimulationSettings {
                cycles: a.cycles.unwrap_or(SimulationSettings::default().cycles),
                saturate: !a.no_saturate,
                ..SimulationSettings::default()
            });
            (s, a.output, "pmc sweep", Print::Sweep)
        }
    };
    scenario.output = output.spec(|o| match style {
        Print::Schedule => o.trajectory_csv = Some("trajectory.csv".into()),
        Print::Sweep => {
            o.sweep_json = Some("sweep.json".into());
            o.sweep_csv = Some("sweep.csv".into());
        }
        _ => {}
    });
    scenario.validate(origin)?;
    let report = run_with_progress(&scenario, &Bar::new())?;
    let s = &report.summary;
    print(&if output.json {
        s.to_json_line()? + "\n"
    } else {
        match style {
            Print::Full => s.to_string(),
            Print::Torques => s.torques_text(),
            Print::Schedule => s.schedule_text(),
            Print::Simulate => s.simulate_text(),
            Print::Sweep => s.sweep_text(),
        }
    })?;
    if let Some(settings) = &live {
        serve_live(&report, settings)?;
    }
    if scenario.output.strict {
        // `pmc simulate` is about the closed-loop run; everything else counts every section.
        let violations = s
            .violations()
            .into_iter()
            .filter(|(section, _)| style != Print::Simulate || *section == "simulation")
            .collect();
        let unmet = if style == Print::Simulate {
            Vec::new()
        } else {
            s.unmet_rate_bounds()
        };
        strict_check(violations, unmet)?;
    }
    Ok(())
}

/// `pmc simulate --live`: serve the run, saying on stderr where and what it did.
fn serve_live(report: &pmc_cli::Report, settings: &LiveSettings) -> Result<(), CliError> {
    let waiting = match settings.wait {
        Some(wait) => format!("waiting up to {wait} s for a client"),
        None => "waiting for a client".to_string(),
    };
    let mut listening = |address: std::net::SocketAddr| {
        eprintln!(
            "live view: listening on ws://{address} (Foxglove: Open connection, Foxglove WebSocket); {waiting}{}",
            if settings.once { "" } else { "; Ctrl-C stops it" }
        );
    };
    // An interrupt ends the view (the outputs are already written); main exits with 130.
    let done = pmc_cli::live::serve(report, settings, &mut listening)?;
    let how = if done.interrupted {
        "interrupted; stopped"
    } else {
        "stopped"
    };
    if done.clients == 0 {
        match settings.wait {
            Some(wait) if !done.interrupted => {
                eprintln!("live view: no client within {wait} s; stopped")
            }
            _ => eprintln!("live view: no client; {how}"),
        }
    } else {
        eprintln!(
            "live view: streamed {} messages ({} frames, {} replay(s)) to {} client(s) in {:.2} s{}; {how}",
            done.messages,
            done.frames,
            done.replays,
            done.clients,
            done.seconds,
            if done.abandoned {
                ", ended early: every client left"
            } else {
                ""
            }
        );
    }
    Ok(())
}

impl ScheduleArgs {
    /// The scenario of `pmc schedule` (outputs not yet set) and the output flags.
    fn scenario(self) -> (Scenario, OutputArgs) {
        // clap guarantees exactly one of --frequency and --trajectory.
        let mut s = Scenario::adept_cycle(self.frequency.unwrap_or(1.0), self.samples);
        if let Some(path) = self.trajectory {
            s.trajectory = TrajectorySpec::Csv(CsvSpec { path });
        }
        s.robot.file = self.robot;
        s.dynamics.frequency_limit = false;
        let mut spec = ScheduleSpec {
            max_frequency: !self.no_max_frequency,
            ..ScheduleSpec::with_method(self.method)
        };
        spec.settings.smooth.torque_rate_limit = self.torque_rate_limit;
        spec.settings.smooth.jerk_limit = self.jerk_limit;
        if let Some(o) = self.objective {
            spec.settings.smooth.objective = o;
        }
        s.schedule = Some(spec);
        (s, self.output)
    }
}

/// `pmc schedule --all`: the comparison, printed and (with `--out DIR`) written to
/// DIR/comparison.json.
fn schedule_all(s: &Scenario, output: &OutputArgs) -> Result<(), CliError> {
    s.validate("pmc schedule")?;
    // The output under the rule of every other output (`outpath`), before computing.
    let target = output.out.as_ref().map(|dir| dir.join("comparison.json"));
    if let Some(path) = &target {
        pmc_cli::outpath::check_outputs(&[path], &pmc_cli::outpath::inputs_of(s))?;
    }
    let comparison = compare_schedules(s, &ALL_METHODS, &Bar::new())?;
    let json = serde_json::to_string(&comparison)?;
    let written = match (&output.out, target) {
        (Some(dir), Some(path)) => {
            std::fs::create_dir_all(dir).map_err(|e| CliError::io(dir, e))?;
            let pretty = serde_json::to_string_pretty(&comparison)? + "\n";
            pmc_kin::io::write_atomic(&path, pretty.as_bytes())
                .map_err(|e| CliError::io(&path, e))?;
            Some(path)
        }
        _ => None,
    };
    print(&if output.json {
        json + "\n"
    } else {
        let mut text = comparison.to_string();
        if let Some(path) = written {
            text.push_str(&format!("\n{:<12}{}\n", "wrote", path.display()));
        }
        text
    })
}

/// Print to stdout. A closed stdout (e.g. `| head`) is not an error of the run; any other write
/// error (a full disk) is.
fn print(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(CliError::io("stdout", e)),
        _ => Ok(()),
    }
}

/// Exit code of a run that completed but exceeded a limit under `--strict` (a failure is 1, a
/// usage error 2, an interrupt 130).
const EXIT_LIMITS_EXCEEDED: u8 = 3;

/// The exit code of a failed command.
fn exit_code(e: &CliError) -> u8 {
    match e {
        CliError::LimitsExceeded { .. } => EXIT_LIMITS_EXCEEDED,
        _ => 1,
    }
}
