//! The scenario file: which robot, which trajectory, where the outputs go.
//!
//! ```toml
//! [robot]                   # optional; without `file` the built-in default robot
//! file = "../robots/pmc.toml"
//!
//! [trajectory]
//! kind = "adept"            # the Adept test cycle ...
//! frequency = 1.0           # cycles per second (Hz), 0.001 to 1000 (pmc_kin::adept::FREQUENCY_RANGE)
//! samples = 1001            # optional, default 1001, from t = 0 to t = 1/frequency inclusive
//! [trajectory.adept]        # optional overrides of pmc_kin::AdeptCycle (all but frequency)
//! width = 0.25
//!
//! # ... or a CSV file of poses:  kind = "csv" and  path = "poses.csv"
//!
//! [dynamics]                # optional, defaults shown
//! coulomb = false           # Coulomb friction at the motors (robot's motor.coulomb_friction)
//! coulomb_smoothing = 0.05  # speed (rad/s) over which Coulomb friction is smoothed (tanh)
//! external_wrench = { force = [0.0, 0.0, -10.0], moment = [0.0, 0.0, 0.0] }  # optional (N, N m)
//! frequency_limit = true    # Adept only: search the frequencies where motors run out
//! f_max = 20.0              # upper end of that search (Hz), 0.001 to 1000
//!
//! [schedule]                # optional: velocity scheduling at fixed cycle time
//! method = "auto"           # none, table1, auto, optimized, optimal (pmc_ctrl::schedule)
//! max_frequency = true      # Adept only: highest frequency before/after (slow for optimized)
//! # ... and any key of pmc_ctrl::schedule::ScheduleSettings (periodic, signal, auto_gain, ...)
//!
//! [controller]              # optional: simulate the closed loop (pmc_ctrl::sim::ControllerSettings)
//! kind = "lqr"              # lqr or pid
//! sample_rate = 10000.0     # Hz
//!
//! [simulation]              # optional (pmc_ctrl::sim::SimulationSettings)
//! cycles = 3
//!
//! [sweep]                   # optional, Adept only: controllers x frequencies
//! frequencies = "1:4:0.25"  # or [1.0, 2.0] or { start = 1.0, stop = 4.0, step = 0.25 }
//! schedule = "auto"         # the "+ VS" method of the paper's four configurations
//!
//! [output]                  # optional
//! dir = "out"               # default "out", relative to the current directory
//! mcap = "trace.mcap"       # default "trace.mcap", a file name inside dir
//! trace = true              # write the MCAP trace (default true; pmc run --trace FILE, --no-trace)
//! summary_json = "summary.json"   # optional, a file name inside dir
//! trajectory_csv = "trajectory.csv"  # optional: the (scheduled) Cartesian trajectory as CSV
//! rate = 200.0              # default: at most 200 messages per second of trace time per channel
//!                           # (/tf, /sim/tf: at most foxglove::FRAME_RATE, 200; /scene: 50)
//! full_rate = false         # true: every sample (and every control period, every frame) instead
//! decimate = 10             # optional: every 10th control period in the /sim channels
//! sweep_json = "sweep.json" # default; written when [sweep] is present
//! sweep_csv = "sweep.csv"   # optional: the sweep as CSV, one row per point
//! strict = false            # exit non-zero (after writing the outputs) if a motor exceeds a limit
//! ```
//!
//! With `[schedule]`, every downstream output (motor trajectory, torques, simulation) is for the
//! *scheduled* trajectory; the unscheduled one is kept for the comparison (summary `schedule`,
//! MCAP `/reference/pose_original`). With `[controller]`, the closed loop is simulated on that
//! reference. `[simulation]` without `[controller]` or `[sweep]` is an error (it would do nothing).
//!
//! Input paths (`robot.file`, `trajectory.path`) are relative to the scenario file's directory;
//! [`Scenario::from_file`] resolves them, so a loaded [`Scenario`] holds paths usable from the
//! current directory. The output directory `output.dir` is relative to the current directory
//! (like `pmc run --out`), so `pmc run examples/cycle.toml` writes `out/cycle.mcap` (the example
//! names its trace `cycle.mcap`).
//! Unknown keys are errors. Every error names the file and the key (and the line for TOML errors).

use std::path::{Path, PathBuf};

use pmc_ctrl::schedule::{Method, ScheduleSettings, Signal};
use pmc_ctrl::sim::{
    check_run_size_recording_every, control_periods, ControllerSettings, SimulationSettings,
    SweepConfig, SweepSettings,
};
use pmc_dyn::{DynOptions, Wrench};
use pmc_kin::error::short;
use pmc_kin::{AdeptCycle, TrajectoryError};
use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// Default number of samples of a generated trajectory.
pub const DEFAULT_SAMPLES: usize = 1001;

/// Default bound on the Jacobian's condition number along a trajectory (`dynamics.max_condition`):
/// about 70 times the Adept cycle's worst on the default robot (142), far from the singularities
/// where torques and speeds blow up (-).
pub const DEFAULT_MAX_CONDITION: f64 = 1e4;

/// Default upper end (Hz) of the frequency-limit and max-frequency searches (`dynamics.f_max`).
pub const DEFAULT_F_MAX: f64 = 20.0;

/// A complete description of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The robot (`[robot]`).
    #[serde(default)]
    pub robot: RobotSpec,
    /// The reference trajectory (`[trajectory]`).
    pub trajectory: TrajectorySpec,
    /// The dynamic model and the motor checks (`[dynamics]`).
    #[serde(default)]
    pub dynamics: DynamicsSpec,
    /// Velocity scheduling of the trajectory (`[schedule]`; `None`: the trajectory as given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ScheduleSpec>,
    /// The controller of a closed-loop simulation (`[controller]`; `None`: no simulation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerSettings>,
    /// Settings of the closed-loop simulation and of the sweep (`[simulation]`; `None`: defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation: Option<SimulationSettings>,
    /// A sweep of controllers over cycle frequencies (`[sweep]`, Adept only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepSpec>,
    /// Where the outputs go (`[output]`).
    #[serde(default)]
    pub output: OutputSpec,
    /// A design study over this scenario (`[study]`, run by `pmc study`; [`crate::study`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<crate::study::StudySpec>,
}

/// `[robot]`: the robot parameters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot parameter TOML file (see `robots/pmc.toml`); `None` for `PmcParams::default()`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

/// `[trajectory]`: the reference trajectory, chosen by `kind`. In the file it is one flat table
/// (`TrajectoryTable`) so that every TOML error keeps its line; the conversion checks that
/// each kind has its keys and no others.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TrajectoryTable", into = "TrajectoryTable")]
pub enum TrajectorySpec {
    /// `kind = "adept"`: the Adept test cycle, sampled uniformly.
    Adept(AdeptSpec),
    /// `kind = "csv"`: poses read from a CSV file (`pmc_kin::trajectory` documents the format).
    Csv(CsvSpec),
}

/// `kind = "adept"`.
#[derive(Clone, Debug, PartialEq)]
pub struct AdeptSpec {
    /// Cycle frequency (Hz); the cycle time is `1/frequency` (s).
    pub frequency: f64,
    /// Number of samples from `t = 0` to `t = 1/frequency` inclusive (at least 2).
    pub samples: usize,
    /// The cycle's shape (`[trajectory.adept]`, defaults for keys left out); its `frequency` is
    /// not used (and not allowed in the file): [`AdeptSpec::frequency`] rules.
    pub adept: AdeptCycle,
}

/// `kind = "csv"`.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvSpec {
    /// The CSV file of poses (`t,x,y,z,phi` or with derivatives), time in s from `t >= 0`.
    pub path: PathBuf,
}

/// The `kind` of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Kind {
    Adept,
    Csv,
}

/// `[trajectory]` as written in the file: the keys of every kind.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryTable {
    kind: Kind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frequency: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    samples: Option<usize>,
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "adept_without_frequency"
    )]
    adept: Option<AdeptCycle>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    path: Option<PathBuf>,
}

impl TryFrom<TrajectoryTable> for TrajectorySpec {
    type Error = String;
    fn try_from(t: TrajectoryTable) -> Result<Self, String> {
        let (name, allowed) = match t.kind {
            Kind::Adept => ("adept", ["frequency", "samples", "adept"].as_slice()),
            Kind::Csv => ("csv", ["path"].as_slice()),
        };
        let given = [
            ("frequency", t.frequency.is_some()),
            ("samples", t.samples.is_some()),
            ("adept", t.adept.is_some()),
            ("path", t.path.is_some()),
        ];
        if let Some((key, _)) = given
            .iter()
            .find(|(key, set)| *set && !allowed.contains(key))
        {
            return Err(format!(
                "trajectory.{key}: not a key of kind = \"{name}\" (its keys: {})",
                allowed.join(", ")
            ));
        }
        let missing =
            |key: &str| format!("trajectory.{key}: missing, required by kind = \"{name}\"");
        Ok(match t.kind {
            Kind::Adept => TrajectorySpec::Adept(AdeptSpec {
                frequency: t.frequency.ok_or_else(|| missing("frequency"))?,
                samples: t.samples.unwrap_or(DEFAULT_SAMPLES),
                adept: t.adept.unwrap_or_default(),
            }),
            Kind::Csv => TrajectorySpec::Csv(CsvSpec {
                path: t.path.ok_or_else(|| missing("path"))?,
            }),
        })
    }
}

impl From<TrajectorySpec> for TrajectoryTable {
    fn from(spec: TrajectorySpec) -> Self {
        let table = TrajectoryTable {
            kind: Kind::Adept,
            frequency: None,
            samples: None,
            adept: None,
            path: None,
        };
        match spec {
            TrajectorySpec::Adept(a) => TrajectoryTable {
                frequency: Some(a.frequency),
                samples: Some(a.samples),
                adept: Some(a.adept),
                ..table
            },
            TrajectorySpec::Csv(c) => TrajectoryTable {
                kind: Kind::Csv,
                path: Some(c.path),
                ..table
            },
        }
    }
}

/// `[trajectory.adept]` is written without its unused `frequency`.
fn adept_without_frequency<S: serde::Serializer>(
    c: &Option<AdeptCycle>,
    s: S,
) -> Result<S::Ok, S::Error> {
    let mut value = toml::Value::try_from(c).map_err(serde::ser::Error::custom)?;
    if let Some(t) = value.as_table_mut() {
        t.remove("frequency");
    }
    value.serialize(s)
}

/// `[dynamics]`: options of the dynamic model (mapped onto [`DynOptions`]) and of the
/// frequency-limit search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsSpec {
    /// Include Coulomb friction (`motor.coulomb_friction`, N m) at each motor.
    pub coulomb: bool,
    /// Speed (rad/s, > 0) over which Coulomb friction is smoothed: `tau_c tanh(psi_d / speed)`.
    pub coulomb_smoothing: f64,
    /// Constant external wrench on the gripper, at the payload's centre of mass (world frame):
    /// `force` (N) and `moment` (N m), both required.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub external_wrench: Option<Wrench>,
    /// For an Adept trajectory, search the cycle frequencies at which the first motor exceeds
    /// its peak torque and its maximum speed, each trial cycle sampled at
    /// [`crate::pipeline::FREQUENCY_SEARCH_SAMPLES`] points (ignored for CSV trajectories).
    pub frequency_limit: bool,
    /// Upper end of that search (Hz, > 0).
    pub f_max: f64,
    /// Largest 2-norm condition number of the Jacobian `d Psi / d x` (-) a trajectory may reach;
    /// above it (or across a singularity between samples, where `det` changes sign) the run
    /// stops with an error. The Adept cycle on the default robot reaches 142.
    pub max_condition: f64,
}

impl Default for DynamicsSpec {
    fn default() -> Self {
        let o = DynOptions::default();
        DynamicsSpec {
            coulomb: o.coulomb,
            coulomb_smoothing: o.coulomb_smoothing,
            external_wrench: o.external_wrench,
            frequency_limit: true,
            f_max: DEFAULT_F_MAX,
            max_condition: DEFAULT_MAX_CONDITION,
        }
    }
}

impl DynamicsSpec {
    /// The model options.
    pub fn options(&self) -> DynOptions {
        DynOptions {
            coulomb: self.coulomb,
            coulomb_smoothing: self.coulomb_smoothing,
            external_wrench: self.external_wrench,
        }
    }
}

/// `[schedule]`: the scheduler's settings ([`ScheduleSettings`], method included) and whether to
/// search the highest Adept frequency before and after scheduling.
///
/// In the file it is one flat table (`ScheduleTable`, the keys of [`ScheduleSettings`] plus
/// `max_frequency`), deserialised directly so that every TOML error keeps its line and key (serde's
/// `flatten` would lose both). The conversions destructure [`ScheduleSettings`] exhaustively, so a
/// new setting in `pmc-ctrl` fails to compile here until it is mirrored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "ScheduleTable", into = "ScheduleTable")]
pub struct ScheduleSpec {
    /// The method and its settings.
    pub settings: ScheduleSettings,
    /// For an Adept trajectory, search the highest cycle frequency at which every motor stays
    /// within its peak torque and maximum speed, unscheduled and scheduled
    /// ([`pmc_ctrl::schedule::max_frequency`], to [`crate::pipeline::MAX_FREQUENCY_TOL`] Hz,
    /// each trial cycle sampled at [`crate::pipeline::FREQUENCY_SEARCH_SAMPLES`] points, up to
    /// `dynamics.f_max`). Default true; each search starts at the cycle's own frequency and
    /// takes a few trials of the method per limit ([`pmc_dyn::search`]).
    pub max_frequency: bool,
}

impl Default for ScheduleSpec {
    fn default() -> Self {
        ScheduleSpec {
            settings: ScheduleSettings::default(),
            max_frequency: true,
        }
    }
}

impl ScheduleSpec {
    /// The default settings with `method`.
    pub fn with_method(method: Method) -> Self {
        ScheduleSpec {
            settings: ScheduleSettings {
                method,
                ..ScheduleSettings::default()
            },
            max_frequency: true,
        }
    }
}

/// `[schedule]` as written in the file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ScheduleTable {
    method: Method,
    periodic: bool,
    signal: Signal,
    auto_gain: f64,
    auto_width: f64,
    critical_fraction: f64,
    min_prominence: f64,
    max_iterations: u64,
    bisection_iterations: u32,
    max_speedup: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    table1: Option<Vec<[f64; 3]>>,
    sample_rate: f64,
    smooth: pmc_ctrl::schedule::smooth::SmoothSettings,
    max_frequency: bool,
}

impl Default for ScheduleTable {
    fn default() -> Self {
        ScheduleSpec::default().into()
    }
}

impl From<ScheduleSpec> for ScheduleTable {
    fn from(spec: ScheduleSpec) -> Self {
        let ScheduleSettings {
            method,
            periodic,
            signal,
            auto_gain,
            auto_width,
            critical_fraction,
            min_prominence,
            max_iterations,
            bisection_iterations,
            max_speedup,
            table1,
            sample_rate,
            smooth,
        } = spec.settings;
        ScheduleTable {
            method,
            periodic,
            signal,
            auto_gain,
            auto_width,
            critical_fraction,
            min_prominence,
            max_iterations,
            bisection_iterations,
            max_speedup,
            table1,
            sample_rate,
            smooth,
            max_frequency: spec.max_frequency,
        }
    }
}

impl From<ScheduleTable> for ScheduleSpec {
    fn from(t: ScheduleTable) -> Self {
        let ScheduleTable {
            method,
            periodic,
            signal,
            auto_gain,
            auto_width,
            critical_fraction,
            min_prominence,
            max_iterations,
            bisection_iterations,
            max_speedup,
            table1,
            sample_rate,
            smooth,
            max_frequency,
        } = t;
        ScheduleSpec {
            settings: ScheduleSettings {
                method,
                periodic,
                signal,
                auto_gain,
                auto_width,
                critical_fraction,
                min_prominence,
                max_iterations,
                bisection_iterations,
                max_speedup,
                table1,
                sample_rate,
                smooth,
            },
            max_frequency,
        }
    }
}

/// `[sweep]`: every configuration at every frequency of the Adept cycle
/// ([`pmc_ctrl::sim::sweep`], in parallel). The reference of each run is the scenario's cycle
/// shape (`[trajectory.adept]`, `trajectory.samples`) at the point's frequency; the `+ VS`
/// configurations schedule it with the `[schedule]` section's settings (defaults if absent) and
/// their own method; every run uses the `[simulation]` settings (without histories).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Cycle frequencies (Hz): a list, `"start:stop:step"` or `{ start, stop, step }` (inclusive).
    pub frequencies: Frequencies,
    /// The scheduling method of the `+ VS` configurations of [`SweepConfig::paper`] (default
    /// `auto`; ignored when `configs` is given).
    #[serde(default = "default_sweep_method")]
    pub schedule: Method,
    /// The configurations (`[[sweep.configs]]` with `name`, `controller`, `schedule`); default the
    /// paper's four: PID, PID + VS, LQR, LQR + VS.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub configs: Option<Vec<SweepConfig>>,
}

fn default_sweep_method() -> Method {
    Method::Auto
}

impl SweepSpec {
    /// The configurations to run.
    pub fn configs(&self) -> Vec<SweepConfig> {
        self.configs
            .clone()
            .unwrap_or_else(|| SweepConfig::paper(self.schedule))
    }
}

/// Most samples of the trajectory of a run (`trajectory.samples`, the rows of a CSV, the
/// schedule's `sample_rate` times the cycle time). A run keeps about 1 kB a sample with its MCAP
/// trace (`docs/measurements.md`), so the limit keeps a run to a few GB of memory; the ten times
/// larger trajectory limit of `pmc-kin` ([`pmc_kin::trajectory::MAX_SAMPLES`]) would not.
pub const MAX_RUN_SAMPLES: usize = 2_000_000;

/// Checks a run's number of trajectory samples against [`MAX_RUN_SAMPLES`]; `key` names what
/// asks for them.
pub fn check_run_samples(key: &str, samples: f64) -> Result<(), String> {
    if samples.is_nan() || samples > MAX_RUN_SAMPLES as f64 {
        return Err(format!(
            "{key} = {samples}: a run takes at most {MAX_RUN_SAMPLES} trajectory samples (about 2.5 kB of memory each, with the MCAP trace)"
        ));
    }
    Ok(())
}

/// Checks every setting of a controller, the observer's and the PID's too (whichever the kind
/// uses: a scenario's values must all be valid), through [`ControllerSettings::validate`].
pub fn validate_controller(c: &ControllerSettings) -> Result<(), String> {
    c.validate().map_err(|e| e.to_string())
}

pub use pmc_ctrl::sim::MAX_SWEEP_FREQUENCIES;

/// Cycle frequencies of a sweep (Hz), written in the file as a list of numbers, a
/// `"start:stop:step"` string or a `{ start, stop, step }` table (both ends included).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Frequencies(pub Vec<f64>);

impl<'de> Deserialize<'de> for Frequencies {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Frequencies;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of frequencies, \"start:stop:step\" or { start, stop, step }")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Frequencies, E> {
                parse_frequencies(v).map(Frequencies).map_err(E::custom)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Frequencies, A::Error> {
                let mut v = Vec::new();
                while let Some(f) = seq.next_element::<f64>()? {
                    v.push(f);
                }
                Ok(Frequencies(v))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Frequencies, A::Error> {
                use serde::de::Error;
                const KEYS: &[&str] = &["start", "stop", "step"];
                let mut values = [None; 3];
                while let Some(key) = map.next_key::<String>()? {
                    let i = KEYS
                        .iter()
                        .position(|k| *k == key)
                        .ok_or_else(|| A::Error::unknown_field(&key, KEYS))?;
                    values[i] = Some(map.next_value::<f64>()?);
                }
                let get = |i: usize| values[i].ok_or_else(|| A::Error::missing_field(KEYS[i]));
                frequency_range(get(0)?, get(1)?, get(2)?)
                    .map(Frequencies)
                    .map_err(A::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// Parse a frequency specification: `start:stop:step` (inclusive, e.g. `1:4:0.25` gives 13
/// frequencies) or a comma-separated list (`1,2.5,4`). The error says what is wrong.
pub fn parse_frequencies(spec: &str) -> Result<Vec<f64>, String> {
    let number = |s: &str, what: &str| -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("{what} `{}` is not a number", s.trim()))
    };
    let spec = spec.trim();
    if spec.is_empty() {
        return Err(
            "empty frequency specification (expected start:stop:step or a list a,b,c)".into(),
        );
    }
    if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [start, stop, step] = parts[..] else {
            return Err(format!(
                "`{spec}`: expected start:stop:step (3 numbers), found {} parts",
                parts.len()
            ));
        };
        frequency_range(
            number(start, "start")?,
            number(stop, "stop")?,
            number(step, "step")?,
        )
    } else {
        let v = spec
            .split(',')
            .map(|s| number(s, "frequency"))
            .collect::<Result<Vec<f64>, String>>()?;
        check_frequencies(&v)?;
        Ok(v)
    }
}

/// `start, start + step, ..., stop` (stop included when it is on the grid, to 1e-9 steps).
pub fn frequency_range(start: f64, stop: f64, step: f64) -> Result<Vec<f64>, String> {
    if !(start.is_finite() && start > 0.0) {
        return Err(format!("start = {start}: must be positive and finite (Hz)"));
    }
    if !(stop.is_finite() && stop >= start) {
        return Err(format!(
            "stop = {stop}: must be finite and at least start = {start}"
        ));
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(format!("step = {step}: must be positive and finite"));
    }
    let n = ((stop - start) / step + 1e-9).floor() + 1.0;
    if n > MAX_SWEEP_FREQUENCIES as f64 {
        return Err(format!(
            "{start}:{stop}:{step} gives {n} frequencies, more than {MAX_SWEEP_FREQUENCIES}"
        ));
    }
    // Each point from the start (no accumulated error), rounded to 1e-12 Hz so that 1:4:0.1 gives 1.3, not 1.3000000000000003.
    Ok((0..n as usize)
        .map(|i| ((start + i as f64 * step) * 1e12).round() / 1e12)
        .collect())
}

fn check_frequencies(v: &[f64]) -> Result<(), String> {
    pmc_ctrl::sim::frequencies_problem(v).map_or(Ok(()), Err)
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output directory, created if missing; relative to the current directory (not to the
    /// scenario file).
    #[serde(default = "default_dir")]
    pub dir: PathBuf,
    /// File name of the MCAP trace inside `dir`.
    #[serde(default = "default_mcap")]
    pub mcap: String,
    /// Write the MCAP trace (default true).
    #[serde(default = "yes")]
    pub trace: bool,
    /// Where the trace goes instead of `dir/mcap`, relative to the current directory: set by
    /// `pmc --trace FILE`, not a scenario key (a scenario names its trace with `mcap`).
    #[serde(skip)]
    pub trace_path: Option<PathBuf>,
    /// File name of the JSON summary inside `dir`, if wanted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub summary_json: Option<String>,
    /// File name inside `dir` for the (scheduled, if any) Cartesian trajectory as CSV
    /// (`CartesianTrajectory::write_csv`: positions and both derivatives), if wanted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory_csv: Option<String>,
    /// Stride of the `/sim/*` channels: one message every `decimate` control periods (>= 1).
    /// Default: from `rate` (and at most [`crate::channels::MAX_SIM_MESSAGES`] per channel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decimate: Option<usize>,
    /// Most messages per second of trace time on each channel (Hz, > 0; default
    /// [`crate::channels::DEFAULT_TRACE_RATE`]): a channel sampled faster is written every
    /// `stride`-th sample, the smallest stride within the rate
    /// ([`crate::channels::rate_stride`]).
    #[serde(default = "default_rate")]
    pub rate: f64,
    /// Write every sample of every channel (the reference at each of its samples, `/sim/*` at
    /// every control period or every `decimate`-th, `/tf` and `/sim/tf` with them), whatever
    /// `rate` says.
    #[serde(default)]
    pub full_rate: bool,
    /// File name of the sweep's JSON inside `dir` (written when `[sweep]` is present; default
    /// `sweep.json`; `None`, which only `pmc sweep` without `--out` sets, writes none).
    #[serde(
        default = "default_sweep_json",
        skip_serializing_if = "Option::is_none"
    )]
    pub sweep_json: Option<String>,
    /// File name inside `dir` for the sweep as CSV (one row per point), if wanted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_csv: Option<String>,
    /// Fail the run (non-zero exit, after writing the outputs) if any motor exceeds its peak
    /// torque, maximum speed or rated RMS torque in the torque check or the closed-loop run
    /// (`pmc --strict` does the same).
    #[serde(default)]
    pub strict: bool,
    /// Compression of the trace's chunks: `"zstd"` (default), `"lz4"` or `"none"`.
    #[serde(default)]
    pub compression: crate::mcap_out::Compression,
}

fn yes() -> bool {
    true
}
fn default_rate() -> f64 {
    crate::channels::DEFAULT_TRACE_RATE
}
fn default_sweep_json() -> Option<String> {
    Some("sweep.json".into())
}

fn default_dir() -> PathBuf {
    PathBuf::from("out")
}
fn default_mcap() -> String {
    "trace.mcap".into()
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            dir: default_dir(),
            mcap: default_mcap(),
            trace: true,
            trace_path: None,
            summary_json: None,
            trajectory_csv: None,
            decimate: None,
            rate: default_rate(),
            full_rate: false,
            sweep_json: default_sweep_json(),
            sweep_csv: None,
            strict: false,
            compression: crate::mcap_out::Compression::Zstd,
        }
    }
}

impl AdeptSpec {
    /// The cycle to sample: the overrides at [`AdeptSpec::frequency`].
    pub fn cycle(&self) -> AdeptCycle {
        AdeptCycle {
            frequency: self.frequency,
            ..self.adept.clone()
        }
    }
}

impl OutputSpec {
    /// Path of the MCAP trace: `trace_path` if set, else `mcap` inside `dir`.
    pub fn mcap_path(&self) -> PathBuf {
        self.trace_path
            .clone()
            .unwrap_or_else(|| self.dir.join(&self.mcap))
    }
    /// Path of the sweep's JSON, if wanted.
    pub fn sweep_json_path(&self) -> Option<PathBuf> {
        self.sweep_json.as_ref().map(|n| self.dir.join(n))
    }
    /// Path of the sweep's CSV, if wanted.
    pub fn sweep_csv_path(&self) -> Option<PathBuf> {
        self.sweep_csv.as_ref().map(|n| self.dir.join(n))
    }
    /// Path of the JSON summary, if wanted.
    pub fn summary_path(&self) -> Option<PathBuf> {
        self.summary_json.as_ref().map(|n| self.dir.join(n))
    }
    /// Path of the trajectory CSV, if wanted.
    pub fn trajectory_csv_path(&self) -> Option<PathBuf> {
        self.trajectory_csv.as_ref().map(|n| self.dir.join(n))
    }
    /// The trace's rate limit (messages per second of trace time per channel): `rate`, or none
    /// with `full_rate`.
    pub fn trace_rate(&self) -> Option<f64> {
        (!self.full_rate).then_some(self.rate)
    }
}

impl Scenario {
    /// What `[sweep]` runs, as the core's settings: every configuration at every frequency of
    /// the scenario's Adept cycle, with its samples, schedule and simulation settings. `None`
    /// without `[sweep]` or for a CSV trajectory (a sweep needs the Adept cycle). The pipeline
    /// runs it and [`Scenario::validate`] checks it, by [`SweepSettings::validate`].
    pub fn sweep_settings(&self) -> Option<SweepSettings> {
        let (Some(spec), TrajectorySpec::Adept(a)) = (&self.sweep, &self.trajectory) else {
            return None;
        };
        Some(SweepSettings {
            template: a.cycle(),
            samples: a.samples,
            frequencies: spec.frequencies.0.clone(),
            configs: spec.configs(),
            schedule: self
                .schedule
                .as_ref()
                .map(|s| s.settings.clone())
                .unwrap_or_default(),
            simulation: self.simulation.clone().unwrap_or_default(),
        })
    }

    /// The Adept cycle at `frequency` (Hz) with `samples` samples, the default robot and outputs.
    pub fn adept_cycle(frequency: f64, samples: usize) -> Self {
        Scenario {
            robot: RobotSpec::default(),
            trajectory: TrajectorySpec::Adept(AdeptSpec {
                frequency,
                samples,
                adept: AdeptCycle::default(),
            }),
            dynamics: DynamicsSpec::default(),
            schedule: None,
            controller: None,
            simulation: None,
            sweep: None,
            output: OutputSpec::default(),
            study: None,
        }
    }

    /// Read a scenario file, resolve its relative input paths against its directory (not
    /// `output.dir`, which stays relative to the current directory) and validate it.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, CliError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| CliError::io(path, e))?;
        let base = path.parent().unwrap_or(Path::new(""));
        Self::from_toml_str(&text, &path.display().to_string(), base)
    }

    /// Parse scenario TOML; `origin` names it in errors, relative input paths (`robot.file`,
    /// `trajectory.path`) are resolved against `base_dir`. The result is validated.
    pub fn from_toml_str(text: &str, origin: &str, base_dir: &Path) -> Result<Self, CliError> {
        let error = |e: toml::de::Error| CliError::scenario(origin, toml_message(text, &e));
        // `frequency` belongs to [trajectory]; AdeptCycle would take it silently in [trajectory.adept].
        let raw: toml::Table = toml::from_str(text).map_err(error)?;
        let adept = raw
            .get("trajectory")
            .and_then(|t| t.get("adept"))
            .and_then(|a| a.as_table());
        if adept.is_some_and(|a| a.contains_key("frequency")) {
            return Err(CliError::scenario(
                origin,
                "trajectory.adept.frequency: not allowed, set trajectory.frequency",
            ));
        }
        let mut s: Scenario = toml::from_str(text).map_err(error)?;
        let resolve = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base_dir.join(&*p);
            }
        };
        if let Some(f) = s.robot.file.as_mut() {
            resolve(f);
        }
        if let TrajectorySpec::Csv(c) = &mut s.trajectory {
            resolve(&mut c.path);
        }
        if let Some(f) = s.study.as_mut().and_then(|st| st.motors.as_mut()) {
            resolve(f);
        }
        s.validate(origin)?;
        Ok(s)
    }

    /// The scenario as TOML, with every default filled in (what [`crate::pipeline::run`] ran).
    pub fn to_toml_string(&self) -> Result<String, CliError> {
        Ok(toml::to_string(self)?)
    }

    /// Check the values that the TOML schema cannot; `origin` names the scenario in errors.
    pub fn validate(&self, origin: &str) -> Result<(), CliError> {
        let bad = |message: String| Err(CliError::scenario(origin, message));
        match &self.trajectory {
            TrajectorySpec::Adept(a) => {
                if a.samples < 2 {
                    return bad(format!(
                        "trajectory.samples = {}: must be at least 2",
                        a.samples
                    ));
                }
                check_run_samples("trajectory.samples", a.samples as f64).or_else(bad)?;
                if let Err(TrajectoryError::Invalid { key, value, reason }) = a.cycle().validate() {
                    let key = if key == "frequency" {
                        "trajectory.frequency".into()
                    } else {
                        format!("trajectory.adept.{key}")
                    };
                    return bad(format!("{key} = {}: {reason}", short(value)));
                }
            }
            TrajectorySpec::Csv(c) => {
                if c.path.as_os_str().is_empty() {
                    return bad("trajectory.path: must not be empty".into());
                }
            }
        }
        let d = &self.dynamics;
        crate::conditioning::check_max_condition(d.max_condition).or_else(bad)?;
        if !(d.coulomb_smoothing.is_finite() && d.coulomb_smoothing > 0.0) {
            return bad(format!(
                "dynamics.coulomb_smoothing = {}: must be positive and finite",
                d.coulomb_smoothing
            ));
        }
        if let Some(reason) = pmc_kin::adept::frequency_out_of_range(d.f_max) {
            return bad(format!("dynamics.f_max = {}: {reason}", short(d.f_max)));
        }
        if let Some(w) = &d.external_wrench {
            for (key, v) in [("force", &w.force), ("moment", &w.moment)] {
                if !v.iter().all(|x| x.is_finite()) {
                    return bad(format!(
                        "dynamics.external_wrench.{key} = {v:?}: must be finite"
                    ));
                }
            }
        }
        let adept = matches!(self.trajectory, TrajectorySpec::Adept(_));
        if self.simulation.is_some() && self.controller.is_none() && self.sweep.is_none() {
            return bad("simulation: the [simulation] section needs a [controller] (or [sweep]) section to simulate".into());
        }
        // The settings types check themselves; the scenario names the file.
        if let Some(spec) = &self.schedule {
            spec.settings.validate().or_else(|e| bad(e.to_string()))?;
        }
        if let Some(c) = &self.controller {
            validate_controller(c).or_else(bad)?;
        }
        if let Some(sim) = &self.simulation {
            sim.validate().or_else(|e| bad(e.to_string()))?;
        }
        // Simulation sizes, where the cycle time is known (a CSV's is checked once read).
        let sim = self.simulation.clone().unwrap_or_default();
        if let (Some(c), TrajectorySpec::Adept(a)) = (&self.controller, &self.trajectory) {
            // The run records only the control periods its trace writes (as the pipeline does).
            let period = 1.0 / a.frequency;
            let every = crate::channels::sim_stride(
                control_periods(c, &sim, period),
                c.sample_rate,
                self.output.decimate,
                self.output.trace_rate(),
            );
            check_run_size_recording_every(c, &sim, period, every)
                .or_else(|e| bad(e.to_string()))?;
        }
        if let Some(sw) = &self.sweep {
            if !adept {
                return bad("sweep: needs trajectory kind = \"adept\" (it runs the Adept cycle at each frequency)".into());
            }
            if sw.configs.as_ref().is_some_and(|c| c.is_empty()) {
                return bad("sweep.configs: empty (leave it out for the paper's four)".into());
            }
            // The frequencies, the cycle at each, each configuration's controller and the
            // largest run's size: the core's rules, in one place.
            if let Some(settings) = self.sweep_settings() {
                settings.validate().or_else(|e| bad(e.to_string()))?;
            }
        }
        let o = &self.output;
        if o.decimate == Some(0) {
            return bad("output.decimate = 0: must be at least 1".into());
        }
        if !(o.rate.is_finite() && o.rate > 0.0) {
            return bad(format!(
                "output.rate = {}: must be positive and finite (messages per second)",
                o.rate
            ));
        }
        let names = [
            ("output.mcap", Some(&o.mcap)),
            ("output.summary_json", o.summary_json.as_ref()),
            ("output.trajectory_csv", o.trajectory_csv.as_ref()),
            ("output.sweep_json", o.sweep_json.as_ref()),
            ("output.sweep_csv", o.sweep_csv.as_ref()),
        ];
        for (i, (key, name)) in names.iter().enumerate() {
            let Some(name) = name else { continue };
            if name.is_empty() || Path::new(name).file_name() != Some(name.as_ref()) {
                return bad(format!(
                    "{key} = {name:?}: must be a plain file name (it goes into output.dir)"
                ));
            }
            if let Some((other, _)) = names[..i].iter().find(|(_, n)| *n == Some(*name)) {
                return bad(format!("{key} = {name:?}: same file as {other}"));
            }
        }
        if let Some(trace) = o.trace_path.as_ref().filter(|_| o.trace) {
            let clash = names[1..]
                .iter()
                .find(|(_, n)| n.is_some_and(|n| o.dir.join(n) == *trace));
            if let Some((key, _)) = clash {
                return bad(format!(
                    "trace file {}: the same file as {key}",
                    trace.display()
                ));
            }
        }
        Ok(())
    }
}

/// A TOML error on one line: `line N (text of the line): message`. The message or the quoted
/// line names the key.
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else { return message };
    let start = (0..=span.start.min(text.len()))
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_no = text[..start].matches('\n').count() + 1;
    let line: String = text[line_start..]
        .lines()
        .next()
        .unwrap_or("")
        .trim()
        .chars()
        .take(60)
        .collect();
    format!("line {line_no} ({line}): {message}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_ctrl::sim::ControllerKind;

    fn parse(text: &str) -> Result<Scenario, CliError> {
        Scenario::from_toml_str(text, "s.toml", Path::new("base"))
    }

    #[test]
    fn good_adept_scenario_with_defaults_and_overrides() {
        let s = parse("[robot]\nfile = \"r.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 2\n[trajectory.adept]\nwidth = 0.2\n").unwrap();
        assert_eq!(s.robot.file.as_deref(), Some(Path::new("base/r.toml")));
        let TrajectorySpec::Adept(a) = &s.trajectory else {
            panic!("not adept")
        };
        assert_eq!(
            (a.frequency, a.samples, a.adept.width),
            (2.0, DEFAULT_SAMPLES, 0.2)
        );
        assert_eq!(a.cycle().frequency, 2.0);
        assert_eq!(a.cycle().height, AdeptCycle::default().height);
        // Output paths are not resolved against the scenario's directory.
        assert_eq!(s.output.mcap_path(), Path::new("out/trace.mcap"));
        assert_eq!(s.dynamics, DynamicsSpec::default());
        assert_eq!(s.output.summary_path(), None);
        // The resolved text reads back to the same scenario (paths already resolved).
        let again =
            Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn good_csv_scenario() {
        let s = parse("[trajectory]\nkind = \"csv\"\npath = \"p.csv\"\n[output]\ndir = \"/tmp/o\"\nsummary_json = \"s.json\"\n").unwrap();
        assert_eq!(
            s.trajectory,
            TrajectorySpec::Csv(CsvSpec {
                path: "base/p.csv".into()
            })
        );
        assert_eq!(s.robot.file, None);
        assert_eq!(s.output.summary_path().unwrap(), Path::new("/tmp/o/s.json"));
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\nbogus = 3\n");
        assert!(
            e.starts_with("s.toml: line 4 (bogus = 3): unknown field `bogus`"),
            "{e}"
        );
        let e =
            err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\nwidht = 0.2\n");
        assert!(
            e.contains("s.toml: line 5 (widht = 0.2)") && e.contains("`widht`"),
            "{e}"
        );
        let e = err(
            "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\nfrequency = 2\n",
        );
        assert!(e.contains("trajectory.adept.frequency"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[outptu]\ndir = \"x\"\n");
        assert!(e.contains("line 4") && e.contains("outptu"), "{e}");
        let e = err("[robot]\npath = \"r.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 1\n");
        assert!(e.contains("line 2") && e.contains("`path`"), "{e}");
        // A key of the other kind.
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\npath = \"p.csv\"\n");
        assert!(
            e.contains("trajectory.path") && e.contains("kind = \"adept\""),
            "{e}"
        );
        let e = err("[trajectory]\nkind = \"csv\"\npath = \"p.csv\"\nsamples = 3\n");
        assert!(
            e.contains("trajectory.samples") && e.contains("kind = \"csv\""),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn missing_keys_are_named() {
        let e = err("[trajectory]\nkind = \"csv\"\n");
        assert!(
            e.starts_with("s.toml: ") && e.contains("trajectory.path: missing"),
            "{e}"
        );
        let e = err("[trajectory]\nkind = \"adept\"\n");
        assert!(e.contains("trajectory.frequency: missing"), "{e}");
        let e = err("[output]\ndir = \"x\"\n");
        assert!(e.contains("missing field `trajectory`"), "{e}");
        let e = err("[trajectory]\nfrequency = 1\n");
        assert!(e.contains("missing field `kind`"), "{e}");
    }

    #[test]
    fn bad_kind_and_values_are_named() {
        let e = err("[trajectory]\nkind = \"spline\"\n");
        assert!(
            e.contains("line 2")
                && e.contains("spline")
                && e.contains("`adept`")
                && e.contains("`csv`"),
            "{e}"
        );
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = -1\n");
        assert!(e.contains("trajectory.frequency = -1"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 1\n");
        assert!(e.contains("trajectory.samples = 1"), "{e}");
        let e = err(
            "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\noverlap = 1.5\n",
        );
        assert!(e.contains("trajectory.adept.overlap = 1.5"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = \"fast\"\n");
        assert!(e.contains("s.toml: line 3 (frequency = \"fast\")"), "{e}");
        let e =
            err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[output]\nmcap = \"a/b.mcap\"\n");
        assert!(e.contains("output.mcap"), "{e}");
        let e = err("[trajectory\n");
        assert!(e.contains("line 1"), "{e}");
    }

    #[test]
    fn trace_path_replaces_dir_and_mcap() {
        let mut s = Scenario::adept_cycle(1.0, 11);
        s.output.trace_path = Some("elsewhere/t.mcap".into());
        assert_eq!(s.output.mcap_path(), Path::new("elsewhere/t.mcap"));
        s.validate("s").unwrap();
        // Not a scenario key: it does not go into the TOML, nor come from it.
        assert!(!s.to_toml_string().unwrap().contains("elsewhere"));
        let e =
            parse("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[output]\ntrace_path = \"x\"\n")
                .unwrap_err()
                .to_string();
        assert!(e.contains("unknown field `trace_path`"), "{e}");
        // It must not be another output's file.
        s.output.summary_json = Some("s.json".into());
        s.output.trace_path = Some(s.output.dir.join("s.json"));
        let e = s.validate("s").unwrap_err().to_string();
        assert!(
            e.contains("trace file out/s.json: the same file as output.summary_json"),
            "{e}"
        );
        s.output.trace = false;
        s.validate("s").unwrap();
    }

    #[test]
    fn output_dir_stays_relative_to_the_current_directory() {
        let s = parse("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[output]\ndir = \"o/p\"\n")
            .unwrap();
        assert_eq!(s.output.dir, Path::new("o/p"));
    }

    #[test]
    fn dynamics_section_maps_onto_options() {
        let s = parse(
            "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[dynamics]\ncoulomb = true\ncoulomb_smoothing = 0.1\n\
             external_wrench = { force = [0, 0, -10], moment = [0, 0, 0.5] }\nfrequency_limit = false\nf_max = 8\n",
        )
        .unwrap();
        let o = s.dynamics.options();
        assert!(o.coulomb && o.coulomb_smoothing == 0.1);
        assert_eq!(
            o.external_wrench,
            Some(Wrench {
                force: [0.0, 0.0, -10.0],
                moment: [0.0, 0.0, 0.5]
            })
        );
        assert_eq!((s.dynamics.frequency_limit, s.dynamics.f_max), (false, 8.0));
        let again =
            Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn bad_dynamics_keys_and_values_are_named() {
        let head = "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[dynamics]\n";
        let e = err(&format!("{head}coulomb = true\ncolumb_smoothing = 0.1\n"));
        assert!(
            e.starts_with("s.toml: line 6 (columb_smoothing = 0.1)")
                && e.contains("unknown field `columb_smoothing`"),
            "{e}"
        );
        let e = err(&format!(
            "{head}external_wrench = {{ force = [0, 0, 1], torque = [0, 0, 0] }}\n"
        ));
        assert!(e.contains("line 5") && e.contains("`torque`"), "{e}");
        let e = err(&format!(
            "{head}external_wrench = {{ force = [0, 0, 1] }}\n"
        ));
        assert!(e.contains("line 5") && e.contains("`moment`"), "{e}");
        let e = err(&format!("{head}coulomb = \"yes\"\n"));
        assert!(e.contains("line 5 (coulomb = \"yes\")"), "{e}");
        let e = err(&format!("{head}f_max = 0\n"));
        assert!(
            e.contains("dynamics.f_max = 0: must be in [0.001, 1000] Hz"),
            "{e}"
        );
        let e = err(&format!("{head}f_max = 1e300\n"));
        assert!(
            e.contains("dynamics.f_max = 1e300: must be in [0.001, 1000] Hz"),
            "{e}"
        );
        let e = err(&format!("{head}coulomb_smoothing = -1\n"));
        assert!(e.contains("dynamics.coulomb_smoothing = -1"), "{e}");
        let e = err(&format!(
            "{head}external_wrench = {{ force = [0, 0, nan], moment = [0, 0, 0] }}\n"
        ));
        assert!(e.contains("dynamics.external_wrench.force"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    const ADEPT: &str = "[trajectory]\nkind = \"adept\"\nfrequency = 1\n";

    #[test]
    fn schedule_section_maps_onto_settings() {
        let s = parse(&format!("{ADEPT}[schedule]\nmethod = \"optimal\"\nmax_frequency = false\nbisection_iterations = 20\n")).unwrap();
        let spec = s.schedule.as_ref().unwrap();
        assert_eq!(
            spec.settings,
            ScheduleSettings {
                method: Method::Optimal,
                bisection_iterations: 20,
                ..ScheduleSettings::default()
            }
        );
        assert!(!spec.max_frequency);
        // An empty section: the defaults (auto, with the max-frequency search); absent: none.
        let s = parse(&format!("{ADEPT}[schedule]\n")).unwrap();
        assert_eq!(s.schedule, Some(ScheduleSpec::default()));
        assert_eq!(s.schedule.as_ref().unwrap().settings.method, Method::Auto);
        assert!(s.schedule.unwrap().max_frequency);
        assert_eq!(parse(ADEPT).unwrap().schedule, None);
        let s = parse(&format!("{ADEPT}[schedule]\nmethod = \"table1\"\ntable1 = [[0.2, 0.4, 0.1]]\nsignal = \"acceleration\"\n")).unwrap();
        let again =
            Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn schedule_table_mirrors_every_setting() {
        // The conversions destructure ScheduleSettings exhaustively (a new field fails to
        // compile); here: every key the library serialises is a key of [schedule].
        let lib = toml::Value::try_from(ScheduleSettings {
            table1: Some(vec![[0.1, 0.2, 0.3]]),
            ..ScheduleSettings::default()
        })
        .unwrap();
        let ours = toml::Value::try_from(ScheduleTable::from(ScheduleSpec {
            settings: ScheduleSettings {
                table1: Some(vec![[0.1, 0.2, 0.3]]),
                ..ScheduleSettings::default()
            },
            max_frequency: true,
        }))
        .unwrap();
        let mut ours = ours.as_table().unwrap().clone();
        assert_eq!(
            ours.remove("max_frequency"),
            Some(toml::Value::Boolean(true))
        );
        assert_eq!(&ours, lib.as_table().unwrap());
    }

    #[test]
    fn bad_schedule_keys_and_values_are_named() {
        let e = err(&format!(
            "{ADEPT}[schedule]\nmethod = \"auto\"\nauto_gian = 2\n"
        ));
        assert!(
            e.starts_with("s.toml: line 6 (auto_gian = 2): unknown field `auto_gian`"),
            "{e}"
        );
        assert!(
            e.contains("`max_frequency`") && e.contains("`auto_gain`"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[schedule]\nmethod = \"fastest\"\n"));
        assert!(
            e.contains("line 5") && e.contains("fastest") && e.contains("`optimal`"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[schedule]\nmax_frequency = 1\n"));
        assert!(e.contains("line 5 (max_frequency = 1)"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn controller_and_simulation_sections() {
        let s = parse(&format!(
            "{ADEPT}[controller]\nkind = \"pid\"\nsample_rate = 2000\n[controller.pid]\nbandwidth_hz = 20\n\
             derivative = {{ filtered_error = {{ filter_ratio = 10 }} }}\n[simulation]\ncycles = 1\nencoder_counts = 4096\n"
        ))
        .unwrap();
        let c = s.controller.as_ref().unwrap();
        assert_eq!(
            (c.kind, c.sample_rate, c.pid.bandwidth_hz),
            (ControllerKind::Pid, 2000.0, 20.0)
        );
        assert_eq!(c.lqr, ControllerSettings::default().lqr);
        let sim = s.simulation.as_ref().unwrap();
        assert_eq!(
            (sim.cycles, sim.encoder_counts, sim.substeps),
            (1, Some(4096), SimulationSettings::default().substeps)
        );
        let again =
            Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
        // Defaults for an empty [controller]: the LQR.
        let s = parse(&format!("{ADEPT}[controller]\n")).unwrap();
        assert_eq!(s.controller, Some(ControllerSettings::default()));
        assert_eq!(s.simulation, None);
    }

    #[test]
    fn bad_controller_and_simulation_keys_are_named() {
        let e = err(&format!("{ADEPT}[controller]\nkind = \"mpc\"\n"));
        assert!(
            e.contains("line 5 (kind = \"mpc\")") && e.contains("`lqr`"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[controller]\n[controller.lqr]\nq = 1\n"));
        assert!(
            e.contains("line 6 (q = 1)") && e.contains("unknown field `q`"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[controller]\nsample_rate = 0\n"));
        assert!(e.contains("controller.sample_rate = 0"), "{e}");
        let e = err(&format!("{ADEPT}[controller]\n[simulation]\ncycles = 0\n"));
        assert!(e.contains("simulation.cycles = 0"), "{e}");
        let e = err(&format!("{ADEPT}[controller]\n[simulation]\ncylces = 2\n"));
        assert!(
            e.contains("line 6 (cylces = 2)") && e.contains("`cycles`"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[simulation]\ncycles = 2\n"));
        assert!(
            e.contains("simulation: the [simulation] section needs a [controller]"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[output]\ndecimate = 0\n"));
        assert!(e.contains("output.decimate = 0"), "{e}");
        let e = err(&format!(
            "{ADEPT}[output]\ntrajectory_csv = \"trace.mcap\"\n"
        ));
        assert!(
            e.contains("output.trajectory_csv = \"trace.mcap\": same file as output.mcap"),
            "{e}"
        );
        let e = err(&format!("{ADEPT}[output]\nsweep_csv = \"d/s.csv\"\n"));
        assert!(e.contains("output.sweep_csv"), "{e}");
    }

    #[test]
    fn frequency_specs_parse() {
        let f = parse_frequencies("1:4:0.25").unwrap();
        assert_eq!(f.len(), 13);
        assert_eq!((f[0], f[1], f[12]), (1.0, 1.25, 4.0));
        let f = parse_frequencies("1:4:0.1").unwrap();
        assert_eq!((f.len(), f[3], f[30]), (31, 1.3, 4.0));
        assert_eq!(parse_frequencies(" 2 : 3 : 2 ").unwrap(), vec![2.0]);
        assert_eq!(parse_frequencies("1,2.5, 4").unwrap(), vec![1.0, 2.5, 4.0]);
        assert_eq!(parse_frequencies("3").unwrap(), vec![3.0]);
        for (spec, needle) in [
            ("1:4", "expected start:stop:step (3 numbers), found 2 parts"),
            ("1:4:0.5:1", "found 4 parts"),
            ("a:4:1", "start `a` is not a number"),
            ("1:4:x", "step `x` is not a number"),
            ("1:4:0", "step = 0: must be positive"),
            ("1:4:-1", "step = -1"),
            ("4:1:0.5", "stop = 1: must be finite and at least start = 4"),
            ("0:1:0.5", "start = 0: must be positive"),
            ("1:inf:1", "stop = inf"),
            ("1:1000:0.01", "more than 10000"),
            ("", "empty frequency specification"),
            ("1,x", "frequency `x` is not a number"),
            ("1,-2", "frequency -2: must be in [0.001, 1000] Hz"),
        ] {
            let e = parse_frequencies(spec).unwrap_err();
            assert!(e.contains(needle), "{spec:?}: {e}");
        }
    }

    #[test]
    fn sweep_section() {
        for (value, n) in [
            ("\"1:4:0.25\"", 13),
            ("[1, 2.5, 4]", 3),
            ("{ start = 1, stop = 2, step = 0.5 }", 3),
        ] {
            let s = parse(&format!("{ADEPT}[sweep]\nfrequencies = {value}\n")).unwrap();
            let sw = s.sweep.as_ref().unwrap();
            assert_eq!(sw.frequencies.0.len(), n, "{value}");
            assert_eq!(sw.schedule, Method::Auto);
            assert_eq!(
                sw.configs()
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>(),
                ["PID", "PID + VS", "LQR", "LQR + VS"]
            );
            let again =
                Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new(""))
                    .unwrap();
            assert_eq!(again, s);
        }
        let s = parse(&format!(
            "{ADEPT}[sweep]\nfrequencies = [1]\n[[sweep.configs]]\nname = \"slow LQR\"\nschedule = \"none\"\ncontroller = {{ sample_rate = 2000 }}\n"
        ))
        .unwrap();
        let c = s.sweep.unwrap().configs();
        assert_eq!(
            (
                c.len(),
                c[0].name.as_str(),
                c[0].controller.sample_rate,
                c[0].schedule
            ),
            (1, "slow LQR", 2000.0, Method::None)
        );
    }

    #[test]
    fn bad_sweep_sections_are_named() {
        let e = err(&format!("{ADEPT}[sweep]\nfrequencies = \"1:4\"\n"));
        assert!(e.contains("line 5") && e.contains("start:stop:step"), "{e}");
        let e = err(&format!(
            "{ADEPT}[sweep]\nfrequencies = {{ start = 1, stop = 2 }}\n"
        ));
        assert!(
            e.contains("line 5") && e.contains("missing field `step`"),
            "{e}"
        );
        let e = err(&format!(
            "{ADEPT}[sweep]\nfrequencies = {{ start = 1, stop = 2, stpe = 1 }}\n"
        ));
        assert!(e.contains("unknown field `stpe`"), "{e}");
        let e = err(&format!("{ADEPT}[sweep]\nfrequencies = []\n"));
        assert!(e.contains("sweep.frequencies: no frequencies"), "{e}");
        let e = err(&format!("{ADEPT}[sweep]\nfrequencies = [1, -2]\n"));
        assert!(e.contains("sweep.frequencies: frequency -2"), "{e}");
        let e = err(&format!("{ADEPT}[sweep]\nfrequencies = [1]\nconfig = 3\n"));
        assert!(
            e.contains("line 6") && e.contains("unknown field `config`"),
            "{e}"
        );
        let e = err("[trajectory]\nkind = \"csv\"\npath = \"p.csv\"\n[sweep]\nfrequencies = [1]\n");
        assert!(
            e.contains("sweep: needs trajectory kind = \"adept\""),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn shipped_examples_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
        let cycle = Scenario::from_file(dir.join("cycle.toml")).unwrap();
        // The main job: the 4 Hz cycle re-timed by smooth, tracked by the LQR, saturated.
        let spec = cycle.schedule.as_ref().unwrap();
        assert_eq!(spec.settings.method, Method::Smooth);
        assert!(spec.max_frequency);
        assert_eq!(cycle.controller, Some(ControllerSettings::default()));
        assert_eq!(cycle.simulation, Some(SimulationSettings::default()));
        assert!(cycle.simulation.as_ref().unwrap().saturate);
        let s = Scenario::from_file(dir.join("schedule.toml")).unwrap();
        assert_eq!(
            s.schedule.as_ref().unwrap().settings,
            ScheduleSettings::default()
        );
        assert!(s.controller.is_none());
        let s = Scenario::from_file(dir.join("simulate.toml")).unwrap();
        assert_eq!(s.schedule.as_ref().unwrap().settings.method, Method::Smooth);
        // The example documents the defaults it shows.
        assert_eq!(s.controller, Some(ControllerSettings::default()));
        assert_eq!(s.simulation, Some(SimulationSettings::default()));
    }

    #[test]
    fn missing_file_is_named() {
        let e = Scenario::from_file("no/such/scenario.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no/such/scenario.toml"), "{e}");
    }
}
