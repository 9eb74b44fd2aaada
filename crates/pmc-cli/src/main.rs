//! `pmc`: the command line of the Peppermill Carrier tools. A thin shell over
//! [`pmc_cli::run`]; see `pmc --help`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use pmc_cli::scenario::DEFAULT_SAMPLES;
use pmc_cli::{CliError, Scenario};

#[derive(Parser)]
#[command(name = "pmc", version, about = "Plan and check trajectories of the Peppermill Carrier (PMC) robot")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario file: robot, trajectory, outputs (MCAP trace, summary).
    Run {
        /// The scenario TOML file (see examples/cycle.toml).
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
}

fn main() -> ExitCode {
    // clap prints usage errors itself and exits with code 2.
    match execute(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let message = e.to_string();
            let one_line: Vec<&str> = message.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
            eprintln!("error: {}", one_line.join(" "));
            ExitCode::from(1)
        }
    }
}

fn execute(command: Command) -> Result<(), CliError> {
    let mut torques_text = false;
    let (mut scenario, output, origin) = match command {
        Command::Run { scenario, output } => (Scenario::from_file(&scenario)?, output, scenario.display().to_string()),
        Command::Cycle { cycle, output } => (cycle.scenario(), output, "pmc cycle".to_string()),
        Command::Torques { cycle, coulomb, output } => {
            let mut s = cycle.scenario();
            s.dynamics.coulomb = coulomb;
            torques_text = true;
            (s, output, "pmc torques".to_string())
        }
    };
    if let Some(dir) = output.out {
        scenario.output.dir = dir;
    }
    scenario.validate(&origin)?;
    let report = pmc_cli::run(&scenario)?;
    let text = match (output.json, torques_text) {
        (true, _) => report.summary.to_json()? + "\n",
        (false, true) => report.summary.torques_text(),
        (false, false) => report.summary.to_string(),
    };
    // A closed stdout (e.g. `| head`) is not an error of the run.
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
    Ok(())
}
