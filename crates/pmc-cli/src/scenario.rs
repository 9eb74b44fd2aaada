//! The scenario file: which robot, which trajectory, where the outputs go.
//!
//! ```toml
//! [robot]                   # optional; without `file` the built-in default robot
//! file = "../robots/pmc.toml"
//!
//! [trajectory]
//! kind = "adept"            # the Adept test cycle ...
//! frequency = 1.0           # cycles per second (Hz)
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
//! f_max = 20.0              # upper end of that search (Hz)
//!
//! [output]                  # optional
//! dir = "out"               # default "out", relative to the current directory
//! mcap = "trace.mcap"       # default "trace.mcap", a file name inside dir
//! summary_json = "summary.json"   # optional, a file name inside dir
//! ```
//!
//! Input paths (`robot.file`, `trajectory.path`) are relative to the scenario file's directory;
//! [`Scenario::from_file`] resolves them, so a loaded [`Scenario`] holds paths usable from the
//! current directory. The output directory `output.dir` is relative to the current directory
//! (like `pmc run --out`), so `pmc run examples/cycle.toml` writes `out/trace.mcap`.
//! Unknown keys are errors. Every error names the file and the key (and the line for TOML errors).

use std::path::{Path, PathBuf};

use pmc_dyn::{DynOptions, Wrench};
use pmc_kin::{AdeptCycle, TrajectoryError};
use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// Default number of samples of a generated trajectory.
pub const DEFAULT_SAMPLES: usize = 1001;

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
    /// Where the outputs go (`[output]`).
    #[serde(default)]
    pub output: OutputSpec,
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
    #[serde(default, skip_serializing_if = "Option::is_none", serialize_with = "adept_without_frequency")]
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
        if let Some((key, _)) = given.iter().find(|(key, set)| *set && !allowed.contains(key)) {
            return Err(format!("trajectory.{key}: not a key of kind = \"{name}\" (its keys: {})", allowed.join(", ")));
        }
        let missing = |key: &str| format!("trajectory.{key}: missing, required by kind = \"{name}\"");
        Ok(match t.kind {
            Kind::Adept => TrajectorySpec::Adept(AdeptSpec {
                frequency: t.frequency.ok_or_else(|| missing("frequency"))?,
                samples: t.samples.unwrap_or(DEFAULT_SAMPLES),
                adept: t.adept.unwrap_or_default(),
            }),
            Kind::Csv => TrajectorySpec::Csv(CsvSpec { path: t.path.ok_or_else(|| missing("path"))? }),
        })
    }
}

impl From<TrajectorySpec> for TrajectoryTable {
    fn from(spec: TrajectorySpec) -> Self {
        let table = TrajectoryTable { kind: Kind::Adept, frequency: None, samples: None, adept: None, path: None };
        match spec {
            TrajectorySpec::Adept(a) => TrajectoryTable {
                frequency: Some(a.frequency),
                samples: Some(a.samples),
                adept: Some(a.adept),
                ..table
            },
            TrajectorySpec::Csv(c) => TrajectoryTable { kind: Kind::Csv, path: Some(c.path), ..table },
        }
    }
}

/// `[trajectory.adept]` is written without its unused `frequency`.
fn adept_without_frequency<S: serde::Serializer>(c: &Option<AdeptCycle>, s: S) -> Result<S::Ok, S::Error> {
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
}

impl Default for DynamicsSpec {
    fn default() -> Self {
        let o = DynOptions::default();
        DynamicsSpec { coulomb: o.coulomb, coulomb_smoothing: o.coulomb_smoothing, external_wrench: o.external_wrench, frequency_limit: true, f_max: 20.0 }
    }
}

impl DynamicsSpec {
    /// The model options.
    pub fn options(&self) -> DynOptions {
        DynOptions { coulomb: self.coulomb, coulomb_smoothing: self.coulomb_smoothing, external_wrench: self.external_wrench }
    }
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
    /// File name of the JSON summary inside `dir`, if wanted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub summary_json: Option<String>,
}

fn default_dir() -> PathBuf {
    PathBuf::from("out")
}
fn default_mcap() -> String {
    "trace.mcap".into()
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { dir: default_dir(), mcap: default_mcap(), summary_json: None }
    }
}

impl AdeptSpec {
    /// The cycle to sample: the overrides at [`AdeptSpec::frequency`].
    pub fn cycle(&self) -> AdeptCycle {
        AdeptCycle { frequency: self.frequency, ..self.adept.clone() }
    }
}

impl OutputSpec {
    /// Path of the MCAP trace.
    pub fn mcap_path(&self) -> PathBuf {
        self.dir.join(&self.mcap)
    }
    /// Path of the JSON summary, if wanted.
    pub fn summary_path(&self) -> Option<PathBuf> {
        self.summary_json.as_ref().map(|n| self.dir.join(n))
    }
}

impl Scenario {
    /// The Adept cycle at `frequency` (Hz) with `samples` samples, the default robot and outputs.
    pub fn adept_cycle(frequency: f64, samples: usize) -> Self {
        Scenario {
            robot: RobotSpec::default(),
            trajectory: TrajectorySpec::Adept(AdeptSpec { frequency, samples, adept: AdeptCycle::default() }),
            dynamics: DynamicsSpec::default(),
            output: OutputSpec::default(),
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
        let adept = raw.get("trajectory").and_then(|t| t.get("adept")).and_then(|a| a.as_table());
        if adept.is_some_and(|a| a.contains_key("frequency")) {
            return Err(CliError::scenario(origin, "trajectory.adept.frequency: not allowed, set trajectory.frequency"));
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
                    return bad(format!("trajectory.samples = {}: must be at least 2", a.samples));
                }
                if let Err(TrajectoryError::Invalid { key, value, reason }) = a.cycle().validate() {
                    let key = if key == "frequency" { "trajectory.frequency".into() } else { format!("trajectory.adept.{key}") };
                    return bad(format!("{key} = {value}: {reason}"));
                }
            }
            TrajectorySpec::Csv(c) => {
                if c.path.as_os_str().is_empty() {
                    return bad("trajectory.path: must not be empty".into());
                }
            }
        }
        let d = &self.dynamics;
        for (key, value) in [("dynamics.coulomb_smoothing", d.coulomb_smoothing), ("dynamics.f_max", d.f_max)] {
            if !(value.is_finite() && value > 0.0) {
                return bad(format!("{key} = {value}: must be positive and finite"));
            }
        }
        if let Some(w) = &d.external_wrench {
            for (key, v) in [("force", &w.force), ("moment", &w.moment)] {
                if !v.iter().all(|x| x.is_finite()) {
                    return bad(format!("dynamics.external_wrench.{key} = {v:?}: must be finite"));
                }
            }
        }
        let o = &self.output;
        for (key, name) in [("output.mcap", Some(&o.mcap)), ("output.summary_json", o.summary_json.as_ref())] {
            if let Some(name) = name {
                if name.is_empty() || Path::new(name).file_name() != Some(name.as_ref()) {
                    return bad(format!("{key} = {name:?}: must be a plain file name (it goes into output.dir)"));
                }
            }
        }
        if o.summary_json.as_ref() == Some(&o.mcap) {
            return bad(format!("output.summary_json = {:?}: same file as output.mcap", o.mcap));
        }
        Ok(())
    }
}

/// A TOML error on one line: `line N (text of the line): message`. The message or the quoted
/// line names the key.
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else { return message };
    let start = (0..=span.start.min(text.len())).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_no = text[..start].matches('\n').count() + 1;
    let line: String = text[line_start..].lines().next().unwrap_or("").trim().chars().take(60).collect();
    format!("line {line_no} ({line}): {message}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Scenario, CliError> {
        Scenario::from_toml_str(text, "s.toml", Path::new("base"))
    }

    #[test]
    fn good_adept_scenario_with_defaults_and_overrides() {
        let s = parse("[robot]\nfile = \"r.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 2\n[trajectory.adept]\nwidth = 0.2\n").unwrap();
        assert_eq!(s.robot.file.as_deref(), Some(Path::new("base/r.toml")));
        let TrajectorySpec::Adept(a) = &s.trajectory else { panic!("not adept") };
        assert_eq!((a.frequency, a.samples, a.adept.width), (2.0, DEFAULT_SAMPLES, 0.2));
        assert_eq!(a.cycle().frequency, 2.0);
        assert_eq!(a.cycle().height, AdeptCycle::default().height);
        // Output paths are not resolved against the scenario's directory.
        assert_eq!(s.output.mcap_path(), Path::new("out/trace.mcap"));
        assert_eq!(s.dynamics, DynamicsSpec::default());
        assert_eq!(s.output.summary_path(), None);
        // The resolved text reads back to the same scenario (paths already resolved).
        let again = Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn good_csv_scenario() {
        let s = parse("[trajectory]\nkind = \"csv\"\npath = \"p.csv\"\n[output]\ndir = \"/tmp/o\"\nsummary_json = \"s.json\"\n").unwrap();
        assert_eq!(s.trajectory, TrajectorySpec::Csv(CsvSpec { path: "base/p.csv".into() }));
        assert_eq!(s.robot.file, None);
        assert_eq!(s.output.summary_path().unwrap(), Path::new("/tmp/o/s.json"));
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\nbogus = 3\n");
        assert!(e.starts_with("s.toml: line 4 (bogus = 3): unknown field `bogus`"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\nwidht = 0.2\n");
        assert!(e.contains("s.toml: line 5 (widht = 0.2)") && e.contains("`widht`"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\nfrequency = 2\n");
        assert!(e.contains("trajectory.adept.frequency"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[outptu]\ndir = \"x\"\n");
        assert!(e.contains("line 4") && e.contains("outptu"), "{e}");
        let e = err("[robot]\npath = \"r.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 1\n");
        assert!(e.contains("line 2") && e.contains("`path`"), "{e}");
        // A key of the other kind.
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\npath = \"p.csv\"\n");
        assert!(e.contains("trajectory.path") && e.contains("kind = \"adept\""), "{e}");
        let e = err("[trajectory]\nkind = \"csv\"\npath = \"p.csv\"\nsamples = 3\n");
        assert!(e.contains("trajectory.samples") && e.contains("kind = \"csv\""), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn missing_keys_are_named() {
        let e = err("[trajectory]\nkind = \"csv\"\n");
        assert!(e.starts_with("s.toml: ") && e.contains("trajectory.path: missing"), "{e}");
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
        assert!(e.contains("line 2") && e.contains("spline") && e.contains("`adept`") && e.contains("`csv`"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = -1\n");
        assert!(e.contains("trajectory.frequency = -1"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 1\n");
        assert!(e.contains("trajectory.samples = 1"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\noverlap = 1.5\n");
        assert!(e.contains("trajectory.adept.overlap = 1.5"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = \"fast\"\n");
        assert!(e.contains("s.toml: line 3 (frequency = \"fast\")"), "{e}");
        let e = err("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[output]\nmcap = \"a/b.mcap\"\n");
        assert!(e.contains("output.mcap"), "{e}");
        let e = err("[trajectory\n");
        assert!(e.contains("line 1"), "{e}");
    }

    #[test]
    fn output_dir_stays_relative_to_the_current_directory() {
        let s = parse("[trajectory]\nkind = \"adept\"\nfrequency = 1\n[output]\ndir = \"o/p\"\n").unwrap();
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
        assert_eq!(o.external_wrench, Some(Wrench { force: [0.0, 0.0, -10.0], moment: [0.0, 0.0, 0.5] }));
        assert_eq!((s.dynamics.frequency_limit, s.dynamics.f_max), (false, 8.0));
        let again = Scenario::from_toml_str(&s.to_toml_string().unwrap(), "again", Path::new("")).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn bad_dynamics_keys_and_values_are_named() {
        let head = "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[dynamics]\n";
        let e = err(&format!("{head}coulomb = true\ncolumb_smoothing = 0.1\n"));
        assert!(e.starts_with("s.toml: line 6 (columb_smoothing = 0.1)") && e.contains("unknown field `columb_smoothing`"), "{e}");
        let e = err(&format!("{head}external_wrench = {{ force = [0, 0, 1], torque = [0, 0, 0] }}\n"));
        assert!(e.contains("line 5") && e.contains("`torque`"), "{e}");
        let e = err(&format!("{head}external_wrench = {{ force = [0, 0, 1] }}\n"));
        assert!(e.contains("line 5") && e.contains("`moment`"), "{e}");
        let e = err(&format!("{head}coulomb = \"yes\"\n"));
        assert!(e.contains("line 5 (coulomb = \"yes\")"), "{e}");
        let e = err(&format!("{head}f_max = 0\n"));
        assert!(e.contains("dynamics.f_max = 0: must be positive"), "{e}");
        let e = err(&format!("{head}coulomb_smoothing = -1\n"));
        assert!(e.contains("dynamics.coulomb_smoothing = -1"), "{e}");
        let e = err(&format!("{head}external_wrench = {{ force = [0, 0, nan], moment = [0, 0, 0] }}\n"));
        assert!(e.contains("dynamics.external_wrench.force"), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }

    #[test]
    fn missing_file_is_named() {
        let e = Scenario::from_file("no/such/scenario.toml").unwrap_err().to_string();
        assert!(e.contains("no/such/scenario.toml"), "{e}");
    }
}
