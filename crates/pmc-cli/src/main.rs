//! `pmc`: the command line of the Peppermill Carrier tools. A thin shell over
//! [`pmc_cli::run`]: every subcommand builds a [`Scenario`] and runs the one pipeline; see
//! `pmc --help`.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pmc_cli::pipeline::{compare_schedules, run_with_progress, Progress, ALL_METHODS};
use pmc_cli::scenario::{
    parse_frequencies, CsvSpec, Frequencies, ScheduleSpec, SweepSpec, TrajectorySpec,
    DEFAULT_SAMPLES,
};
use pmc_cli::{CliError, Scenario};
use pmc_ctrl::schedule::Method;
use pmc_ctrl::sim::{ControllerKind, ControllerSettings, SimulationSettings};

#[derive(Parser)]
#[command(
    name = "pmc",
    version,
    about = "Plan and check trajectories of the Peppermill Carrier (PMC) robot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario file: robot, trajectory, schedule, controller, sweep, outputs (MCAP trace,
    /// summary).
    Run {
        /// The scenario TOML file (see examples/cycle.toml, schedule.toml, simulate.toml).
        scenario: PathBuf,
        #[command(flatten)]
        output: OutputArgs,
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
    /// after, and the highest frequency each allows. Writes only what is asked (--out, --trace).
    Schedule(ScheduleArgs),
    /// Closed-loop simulation of the Adept cycle (optionally scheduled) under the LQR or the PID.
    Simulate(SimulateArgs),
    /// Max torque and tracking error of the paper's four configurations (PID, PID + VS, LQR,
    /// LQR + VS) over a range of cycle frequencies, in parallel.
    Sweep(SweepArgs),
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

#[derive(Args)]
struct OutputArgs {
    /// Output directory, relative to the current directory (overrides the scenario's
    /// output.dir; default "out").
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Exit non-zero, after writing the outputs, if any motor exceeds its peak torque, maximum
    /// speed or rated RMS torque (in the torque check and the closed-loop run; for `simulate`,
    /// the closed-loop run). The scenario key is output.strict.
    #[arg(long)]
    strict: bool,
}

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
    /// writes nothing). With the max-frequency search this takes minutes (optimized, smooth).
    #[arg(long)]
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
    /// Write the retimed Cartesian trajectory to this CSV file (positions and derivatives).
    #[arg(long, conflicts_with = "all")]
    out: Option<PathBuf>,
    /// Also write the MCAP trace (trace.mcap) into this directory.
    #[arg(long, conflicts_with = "all")]
    trace: Option<PathBuf>,
    /// Skip the max-frequency search (Adept cycle only; with optimized it takes about a minute).
    #[arg(long)]
    no_max_frequency: bool,
    /// Print the result as one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SimulateArgs {
    /// Adept cycle frequency (Hz).
    #[arg(long, allow_negative_numbers = true)]
    frequency: f64,
    /// Controller: lqr (normalised-variable LQR with observer) or pid.
    #[arg(long, default_value = "lqr")]
    controller: ControllerKind,
    /// Schedule the reference first: none, table1, auto, optimized or optimal.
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
    /// Output directory for sweep.json and sweep.csv (default: sweep.json only, into "out").
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the sweep as one JSON object on stdout instead of tables.
    #[arg(long)]
    json: bool,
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
    match execute(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let message = e.to_string();
            let one_line: Vec<&str> = message
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            eprintln!("error: {}", one_line.join(" "));
            ExitCode::from(1)
        }
    }
}

/// How to print the result.
#[derive(Clone, Copy)]
enum Print {
    Full,
    Torques,
    Simulate,
    Sweep,
}

fn execute(command: Command) -> Result<(), CliError> {
    let (mut scenario, out, json, origin, style) = match command {
        Command::Run { scenario, output } => {
            let origin = scenario.display().to_string();
            let mut s = Scenario::from_file(&scenario)?;
            s.output.strict |= output.strict;
            (s, output.out, output.json, origin, Print::Full)
        }
        Command::Cycle { cycle, output } => {
            let mut s = cycle.scenario();
            s.output.strict = output.strict;
            (
                s,
                output.out,
                output.json,
                "pmc cycle".to_string(),
                Print::Full,
            )
        }
        Command::Torques {
            cycle,
            coulomb,
            output,
        } => {
            let mut s = cycle.scenario();
            s.dynamics.coulomb = coulomb;
            s.output.strict = output.strict;
            (
                s,
                output.out,
                output.json,
                "pmc torques".to_string(),
                Print::Torques,
            )
        }
        Command::Schedule(a) => return schedule(a),
        Command::Simulate(a) => {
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
            s.output.strict = a.output.strict;
            (
                s,
                a.output.out,
                a.output.json,
                "pmc simulate".to_string(),
                Print::Simulate,
            )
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
            s.output.trace = false;
            if a.out.is_some() {
                s.output.sweep_csv = Some("sweep.csv".into());
            }
            (s, a.out, a.json, "pmc sweep".to_string(), Print::Sweep)
        }
    };
    if let Some(dir) = out {
        scenario.output.dir = dir;
    }
    scenario.validate(&origin)?;
    let report = run_with_progress(&scenario, &Bar::new())?;
    let s = &report.summary;
    let text = match (json, style) {
        (true, Print::Simulate) => {
            s.simulation
                .as_ref()
                .map(|r| r.to_json())
                .transpose()?
                .unwrap_or_default()
                + "\n"
        }
        (true, Print::Sweep) => {
            s.sweep
                .as_ref()
                .map(|r| r.to_json())
                .transpose()?
                .unwrap_or_default()
                + "\n"
        }
        (true, _) => s.to_json()? + "\n",
        (false, Print::Full) => s.to_string(),
        (false, Print::Torques) => s.torques_text(),
        (false, Print::Simulate) => s.simulate_text(),
        (false, Print::Sweep) => s.sweep_text(),
    };
    print(&text);
    if scenario.output.strict {
        // `pmc simulate` is about the closed-loop run; everything else counts every section.
        let violations: Vec<(&str, pmc_dyn::Violation)> = match style {
            Print::Simulate => s
                .violations()
                .into_iter()
                .filter(|(section, _)| *section == "simulation")
                .collect(),
            _ => s.violations(),
        };
        if let Some((section, worst)) = violations.first() {
            return Err(CliError::LimitsExceeded {
                worst: format!("{worst} ({section})"),
                more: violations.len() - 1,
            });
        }
    }
    Ok(())
}

/// `pmc schedule`.
fn schedule(a: ScheduleArgs) -> Result<(), CliError> {
    let origin = "pmc schedule";
    // clap guarantees exactly one of --frequency and --trajectory.
    let mut s = Scenario::adept_cycle(a.frequency.unwrap_or(1.0), a.samples);
    if let Some(path) = a.trajectory {
        s.trajectory = TrajectorySpec::Csv(CsvSpec { path });
    }
    s.robot.file = a.robot;
    s.dynamics.frequency_limit = false;
    let mut spec = ScheduleSpec {
        max_frequency: !a.no_max_frequency,
        ..ScheduleSpec::with_method(a.method)
    };
    spec.settings.smooth.torque_rate_limit = a.torque_rate_limit;
    spec.settings.smooth.jerk_limit = a.jerk_limit;
    s.schedule = Some(spec);
    s.output.trace = a.trace.is_some();
    if let Some(dir) = a.trace {
        s.output.dir = dir;
    }
    s.validate(origin)?;
    if a.all {
        let comparison = compare_schedules(&s, &ALL_METHODS, &Bar::new())?;
        print(&if a.json {
            comparison.to_json()? + "\n"
        } else {
            comparison.to_string()
        });
        return Ok(());
    }
    let mut report = run_with_progress(&s, &Bar::new())?;
    if let Some(path) = a.out {
        report.trace.cartesian.write_csv(&path)?;
        report.summary.outputs.push(path);
    }
    let summary = &report.summary;
    let text = match (&summary.schedule, a.json) {
        (Some(sch), true) => serde_json::to_string_pretty(sch)? + "\n",
        _ => summary.schedule_text(),
    };
    print(&text);
    Ok(())
}

/// Print to stdout; a closed stdout (e.g. `| head`) is not an error of the run.
fn print(text: &str) {
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}
