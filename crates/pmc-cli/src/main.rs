//! `pmc`: the command line of the Peppermill Carrier tools. A thin shell over the library:
//! `pmc run` reads scenario files and the shortcuts (`cycle`, `torques`, `schedule`, `simulate`,
//! `sweep`) build a [`Scenario`] from their flags, and all run the one pipeline
//! ([`pmc_cli::run_with_progress`]) and print the one [`pmc_cli::Summary`]; `pmc check` loads
//! scenarios without running them ([`pmc_cli::check`]); `pmc completions` prints a shell
//! completion script. See `pmc --help`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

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
    /// Exit non-zero, after writing the outputs, if any motor exceeds its peak torque, maximum
    /// speed or rated RMS torque (in the torque check and the closed-loop run). The scenario
    /// key is output.strict.
    #[arg(long)]
    strict: bool,
}

/// The output flags of the shortcuts: nothing is written unless asked.
#[derive(Args)]
struct OutputArgs {
    /// Write the command's files into DIR (relative to the current directory, created if
    /// missing): summary.json (the --json object); schedule adds trajectory.csv, sweep adds
    /// sweep.json and sweep.csv. Without --out nothing is written but the --trace file.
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
    /// Exit non-zero, after writing the outputs, if any motor exceeds its peak torque, maximum
    /// speed or rated RMS torque (for `simulate`: in the closed-loop run).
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
    /// --json prints the comparison object, --out DIR writes it to DIR/comparison.json). With
    /// the max-frequency search this takes minutes (optimized, smooth).
    #[arg(long, conflicts_with_all = ["trace", "strict"])]
    all: bool,
    /// smooth: bound on every motor's torque rate (N m/s), as run.
    #[arg(long, conflicts_with = "jerk_limit")]
    torque_rate_limit: Option<f64>,
    /// smooth: bound on every motor's jerk (rad/s^3), as run.
    #[arg(long)]
    jerk_limit: Option<f64>,
    /// A CSV trajectory (t,x,y,z,phi or with derivatives, t from 0) instead of the Adept cycle.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Robot parameter TOML file (default: the built-in robot).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Number of samples over one Adept cycle, both ends included.
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// Skip the max-frequency search (Adept cycle only; with optimized it takes about a minute).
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
    /// Schedule the reference first: none, table1, auto, optimized, optimal or smooth.
    #[arg(long)]
    schedule: Option<Method>,
    /// Cycles to simulate (the figures are of the last).
    #[arg(long)]
    cycles: Option<usize>,
    /// Controller sample rate (Hz; default 10000).
    #[arg(long)]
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
    #[arg(long, default_value_t = 1.0, requires = "live")]
    speed: f64,
    /// Longest wait for a first client of the live view (s); none by then: stop. Default:
    /// without limit, or 10 s with --live-once. Later clients may come at any time.
    #[arg(long, requires = "live")]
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
    /// Scheduling method of the "+ VS" configurations.
    #[arg(long, default_value = "auto")]
    schedule: Method,
    /// Cycles per run (the figures are of the last; default 3).
    #[arg(long)]
    cycles: Option<usize>,
    /// Controller sample rate of every configuration (Hz; default 10000).
    #[arg(long)]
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

fn frequencies_arg(s: &str) -> Result<Frequencies, String> {
    parse_frequencies(s).map(Frequencies)
}

/// A progress bar on stderr, drawn only when stderr is a terminal (and only between `start` and
/// `finish`).
struct Bar {
    bar: ProgressBar,
    terminal: bool,
}

impl Bar {
    fn new() -> Self {
        Bar {
            bar: ProgressBar::hidden(),
            terminal: std::io::stderr().is_terminal(),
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
        if self.terminal {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            if total.is_none() {
                bar.enable_steady_tick(Duration::from_millis(100));
            }
        }
    }
    fn tick(&self) {
        self.bar.inc(1);
    }
    fn finish(&self) {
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
        Command::Check { scenarios } => check(&scenarios),
        Command::Completions { shell } => {
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "pmc", &mut script);
            print(&String::from_utf8_lossy(&script));
            ExitCode::SUCCESS
        }
        shortcut => match execute(shortcut) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {}", one_line(&e.to_string()));
                ExitCode::from(1)
            }
        },
    };
    if pmc_kin::interrupt::requested() {
        // The shell's convention for a run ended by SIGINT.
        ExitCode::from(130)
    } else {
        code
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
        Cli::command()
            .error(
                clap::error::ErrorKind::ArgumentConflict,
                "--trace FILE takes one scenario (the traces of several would overwrite each \
                 other); name each scenario's trace with its output.mcap instead",
            )
            .exit();
    }
    let mut failed = 0;
    for (i, path) in paths.iter().enumerate() {
        if pmc_kin::interrupt::requested() {
            break;
        }
        let file = path.display().to_string();
        if !output.json && paths.len() > 1 {
            print(&format!(
                "{}{:<12}{file}\n",
                if i > 0 { "\n" } else { "" },
                "scenario"
            ));
        }
        let mut printed = false;
        if let Err(e) = run_one(path, &file, output, &mut printed) {
            if output.json && !printed {
                print("null\n");
            }
            eprintln!("error: {}", file_error(&file, &e));
            failed += 1;
        }
    }
    if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// One scenario of `pmc run`; `printed` tells whether its summary was printed.
fn run_one(
    path: &Path,
    file: &str,
    output: &RunOutputArgs,
    printed: &mut bool,
) -> Result<(), CliError> {
    let mut s = Scenario::from_file(path)?;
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
    let report = run_with_progress(&s, &Bar::new())?;
    let summary = &report.summary;
    print(&if output.json {
        summary.to_json_line()? + "\n"
    } else {
        summary.to_string()
    });
    *printed = true;
    if s.output.strict {
        strict_check(summary.violations(), summary.unmet_rate_bounds())?;
    }
    Ok(())
}

/// `pmc check`: one line per file (stdout if good, stderr if not); exit 1 if any fails.
fn check(paths: &[PathBuf]) -> ExitCode {
    let mut failed = 0;
    for path in paths {
        let file = path.display().to_string();
        match Scenario::from_file(path).and_then(|s| pmc_cli::check(&s)) {
            Ok(c) => print(&format!(
                "{file}: ok (robot {}; {}, {} samples, cycle time {} s, all reachable)\n",
                c.robot, c.trajectory.source, c.trajectory.samples, c.trajectory.cycle_time_s
            )),
            Err(e) => {
                eprintln!("error: {}", file_error(&file, &e));
                failed += 1;
            }
        }
    }
    if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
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
        Command::Run { .. } | Command::Check { .. } | Command::Completions { .. } => {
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
            s.schedule = a.schedule.map(|m| ScheduleSpec {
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
                schedule: a.schedule,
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
    });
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
        s.schedule = Some(spec);
        (s, self.output)
    }
}

/// `pmc schedule --all`: the comparison, printed and (with `--out DIR`) written to
/// DIR/comparison.json.
fn schedule_all(s: &Scenario, output: &OutputArgs) -> Result<(), CliError> {
    s.validate("pmc schedule")?;
    let comparison = compare_schedules(s, &ALL_METHODS, &Bar::new())?;
    let json = serde_json::to_string(&comparison)?;
    let written = match &output.out {
        Some(dir) => {
            let path = dir.join("comparison.json");
            std::fs::create_dir_all(dir).map_err(|e| CliError::io(dir, e))?;
            let pretty = serde_json::to_string_pretty(&comparison)? + "\n";
            pmc_kin::io::write_atomic(&path, pretty.as_bytes())
                .map_err(|e| CliError::io(&path, e))?;
            Some(path)
        }
        None => None,
    };
    print(&if output.json {
        json + "\n"
    } else {
        let mut text = comparison.to_string();
        if let Some(path) = written {
            text.push_str(&format!("\n{:<12}{}\n", "wrote", path.display()));
        }
        text
    });
    Ok(())
}

/// Print to stdout; a closed stdout (e.g. `| head`) is not an error of the run.
fn print(text: &str) {
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}
