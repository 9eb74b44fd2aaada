//! Design studies: one scenario run over many points of its inputs (robot parameters, motor,
//! cycle frequency, schedule method, controller), one row of metrics per point.
//!
//! A [`Study`] is the scenario's `[study]` section checked against its robot and motor
//! catalogue, with its points drawn ([`spec`]). Each point is a pure function of values:
//! [`Study::evaluate`] builds the point's scenario and robot and runs the pipeline's
//! [`crate::pipeline::compute_for_robot`] on them, keeping only the metrics ([`metrics`]); a
//! failed point records its error. [`run`] evaluates points in parallel on a rayon pool of the
//! caller's size, commits each to the [`store`] as it finishes (skipping those already there), and
//! returns the records in point order, from which [`table`] builds the table.
//!
//! Every point's scenario is the Adept cycle of the scenario file at the point's frequency,
//! scheduled (the file's `[schedule]`, or the default `auto`, at the point's method) with its
//! highest-frequency searches, and simulated when the point has a controller.

pub mod catalogue;
pub mod metrics;
pub mod spec;
pub mod store;
pub mod table;

use std::path::{Path, PathBuf};

use pmc_ctrl::schedule::Method;
use pmc_ctrl::sim::{ControllerKind, ControllerSettings};
use pmc_kin::PmcParams;
use rayon::prelude::*;

use crate::error::CliError;
use crate::pipeline::{self, NoProgress, Progress};
use crate::scenario::{Scenario, TrajectorySpec};
pub use catalogue::{read_catalogue, Catalogue, CatalogueMotor};
pub use metrics::{Metrics, Record, Status};
pub use spec::{Levels, PlacementMode, Sampling, StudySpec, Value, MAX_STUDY_POINTS};
pub use store::Store;

/// What a parameter of a study sets.
#[derive(Clone, Debug, PartialEq)]
pub enum Axis {
    /// `trajectory.frequency` (Hz).
    Frequency,
    /// The schedule's method.
    Method,
    /// The controller (`none`: no closed-loop simulation).
    Controller,
    /// A motor of the catalogue at all four drives.
    Motor,
    /// A number of the robot, by its key path (`["limb", "1", "arm", "mass"]`).
    Robot(Vec<String>),
}

/// One varied input: its key in `[study.parameters]`, what it sets and its levels.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// The key as written.
    pub key: String,
    /// What it sets.
    pub axis: Axis,
    /// Its levels.
    pub levels: Levels,
}

/// One point: a value per parameter, in the order of [`Study::parameters`].
pub type Point = Vec<Value>;

/// A checked study: the base scenario and robot, the parameters and the points.
#[derive(Clone, Debug)]
pub struct Study {
    /// The scenario every point starts from (its `study` removed, no outputs).
    pub base: Scenario,
    /// The scenario's robot.
    pub robot: PmcParams,
    /// The motor catalogue (empty without `study.motors`).
    pub catalogue: Catalogue,
    /// The varied inputs, in key order.
    pub parameters: Vec<Parameter>,
    /// The points, in order.
    pub points: Vec<Point>,
    /// Where each point's cycle is placed.
    pub placement: PlacementMode,
}

impl Study {
    /// Check the scenario's `[study]` against its robot and catalogue and draw the points; every
    /// error names the key (an unknown robot key path, an empty range, a motor missing from the
    /// catalogue). `origin` names the scenario.
    pub fn new(scenario: &Scenario, origin: &str) -> Result<Study, CliError> {
        let bad = |m: String| CliError::scenario(origin, m);
        let spec = scenario
            .study
            .clone()
            .ok_or_else(|| bad("no [study] section".into()))?;
        if !matches!(scenario.trajectory, TrajectorySpec::Adept(_)) {
            return Err(bad("study: needs trajectory kind = \"adept\"".into()));
        }
        let grid = spec.sampling == Sampling::Grid;
        match (grid, spec.samples) {
            (true, Some(_)) => return Err(bad(
                "study.samples: a grid takes every combination; samples is for random, latin and sobol"
                    .into(),
            )),
            (false, None) => {
                return Err(bad(
                    "study.samples: missing (random, latin and sobol draw that many points)".into(),
                ))
            }
            (false, Some(0)) => return Err(bad("study.samples = 0: must be at least 1".into())),
            _ => {}
        }
        if spec.parameters.is_empty() {
            return Err(bad(
                "study.parameters: empty (name at least one input to vary)".into(),
            ));
        }
        let mut base = scenario.clone();
        base.study = None;
        base.sweep = None;
        base.output.trace = false;
        let robot = pipeline::load_robot(&base)?;
        let catalogue = match &spec.motors {
            Some(path) => read_catalogue(path)?,
            None => Catalogue::new(),
        };
        let robot_table = toml::Value::try_from(&robot)?;
        let mut parameters = Vec::new();
        for (key, value) in &spec.parameters {
            let levels = Levels::parse(key, value, grid).map_err(bad)?;
            let axis = axis_of(key, &robot_table).map_err(bad)?;
            check_levels(key, &axis, &levels, &catalogue, spec.motors.as_deref()).map_err(bad)?;
            parameters.push(Parameter {
                key: key.clone(),
                axis,
                levels,
            });
        }
        let points = draw(&spec, &parameters).map_err(bad)?;
        let study = Study {
            base,
            robot,
            catalogue,
            parameters,
            points,
            placement: spec.placement,
        };
        // Every method and controller of the study builds a valid scenario.
        for point in study.distinct_settings() {
            let (s, _) = study.scenario_of(&point).map_err(|e| bad(e.to_string()))?;
            s.validate(origin)?;
            if let Some(spec) = &s.schedule {
                spec.settings.check_used().map_err(|e| bad(e.to_string()))?;
            }
        }
        Ok(study)
    }

    /// The first point with each method and controller of the study (the inputs that decide
    /// which settings a scenario uses).
    fn distinct_settings(&self) -> Vec<Point> {
        let mut seen: Vec<(Option<Value>, Option<Value>)> = Vec::new();
        let mut out = Vec::new();
        let pick = |p: &Point, axis: Axis| {
            self.parameters
                .iter()
                .position(|q| q.axis == axis)
                .map(|i| p[i].clone())
        };
        for p in &self.points {
            let id = (pick(p, Axis::Method), pick(p, Axis::Controller));
            if !seen.contains(&id) {
                seen.push(id);
                out.push(p.clone());
            }
        }
        out
    }

    /// The scenario and robot of a point.
    pub fn scenario_of(&self, point: &Point) -> Result<(Scenario, PmcParams), CliError> {
        let mut s = self.base.clone();
        let mut schedule = s.schedule.take().unwrap_or_default();
        schedule.max_frequency = true;
        let mut robot = toml::Value::try_from(&self.robot)?;
        for (p, value) in self.parameters.iter().zip(point) {
            match (&p.axis, value) {
                (Axis::Frequency, Value::Number(f)) => {
                    if let TrajectorySpec::Adept(a) = &mut s.trajectory {
                        a.frequency = *f;
                    }
                }
                (Axis::Method, Value::Name(m)) => schedule.settings.method = method(m)?,
                (Axis::Controller, Value::Name(c)) => s.controller = controller(c, &self.base)?,
                (Axis::Motor, Value::Name(m)) => {
                    let motor = self.catalogue.get(m).ok_or_else(|| {
                        CliError::scenario("study", format!("motor `{m}` is not in the catalogue"))
                    })?;
                    robot["motor"] = toml::Value::try_from(motor.fitted(&self.robot.motor))?;
                }
                (Axis::Robot(path), Value::Number(x)) => set_path(&mut robot, path, *x),
                (_, v) => {
                    let m = format!(
                        "study.parameters.\"{}\": {v:?} is not one of its levels",
                        p.key
                    );
                    return Err(CliError::scenario("study", m));
                }
            }
        }
        s.schedule = Some(schedule);
        let robot: PmcParams = robot
            .try_into()
            .map_err(|e: toml::de::Error| CliError::scenario("study", e.to_string()))?;
        Ok((s, robot))
    }

    /// The scenario with its cycle placed for `robot` (`placement = "auto"`), and the centre
    /// chosen; the scenario as it is otherwise. A design no placement fits fails here.
    pub fn placed(
        &self,
        mut s: Scenario,
        robot: &PmcParams,
    ) -> Result<(Scenario, Option<[f64; 3]>), CliError> {
        let TrajectorySpec::Adept(a) = &mut s.trajectory else {
            return Ok((s, None));
        };
        if self.placement == PlacementMode::Scenario {
            return Ok((s, None));
        }
        robot.validate()?;
        let kin = pmc_kin::Kinematics::new(robot);
        let bound = s.dynamics.max_condition;
        let p = pmc_kin::place_cycle(&kin, &a.cycle(), a.samples, bound)
            .map_err(|e| CliError::scenario("placement", e.to_string()))?;
        a.adept = a.adept.centred_at(p.centre);
        Ok((s, Some(p.centre)))
    }

    /// Evaluate one point: its metrics, or the error that stopped it (a failed point).
    /// `Err` only for an interruption (Ctrl-C), which is no result of the point.
    pub fn evaluate(&self, point: &Point) -> Result<Result<Metrics, String>, CliError> {
        let report = self.scenario_of(point).and_then(|(s, robot)| {
            let (s, centre) = self.placed(s, &robot)?;
            pipeline::compute_for_robot(&s, robot, &NoProgress).map(|r| (r, centre))
        });
        match report {
            Ok((r, centre)) => Ok(Metrics::from_summary(&r.summary)
                .map(|m| Metrics {
                    placement_m: centre,
                    ..m
                })
                .map_err(|e| e.to_string())),
            Err(CliError::Interrupted) => Err(CliError::Interrupted),
            Err(e) => Ok(Err(e.to_string().replace('\n', " "))),
        }
    }

    /// The stored record of a point (its key, inputs and outcome).
    pub fn record(&self, index: usize, outcome: Result<Metrics, String>) -> Record {
        let point = &self.points[index];
        let robot_hash = self
            .scenario_of(point)
            .map(|(_, r)| store::robot_hash(&r))
            .unwrap_or_default();
        Record::new(self.key(index), self.inputs(point), robot_hash, outcome)
    }

    /// The inputs of a point by parameter key.
    pub fn inputs(&self, point: &Point) -> Vec<(String, Value)> {
        self.parameters
            .iter()
            .map(|p| p.key.clone())
            .zip(point.iter().cloned())
            .collect()
    }

    /// The store key of point `index`: a hash of the point's scenario and robot (canonical
    /// TOML) and the pmc version ([`store::point_key`]), and of `placement = "auto"` where the
    /// cycle is placed (the placement is a function of these).
    pub fn key(&self, index: usize) -> String {
        match self.scenario_of(&self.points[index]) {
            Ok((s, robot)) if self.placement == PlacementMode::Auto => store::hash_hex(&format!(
                "{}\nplacement = auto",
                store::point_key(&s, &robot)
            )),
            Ok((s, robot)) => store::point_key(&s, &robot),
            // A point whose scenario cannot be built is keyed by its inputs.
            Err(_) => store::hash_hex(&format!(
                "{:?}{:?}",
                self.base,
                self.inputs(&self.points[index])
            )),
        }
    }
}

/// The [`Axis`] of a key: a study input by name, or a robot key path (checked against the
/// robot, naming the first unknown segment and the keys it could be).
fn axis_of(key: &str, robot: &toml::Value) -> Result<Axis, String> {
    match key {
        "frequency" => return Ok(Axis::Frequency),
        "method" => return Ok(Axis::Method),
        "controller" => return Ok(Axis::Controller),
        "motor" => return Ok(Axis::Motor),
        _ => {}
    }
    let path: Vec<String> = key.split('.').map(String::from).collect();
    let at = format!("study.parameters.\"{key}\"");
    let mut nodes = vec![robot];
    let mut walked = String::new();
    for (i, seg) in path.iter().enumerate() {
        let mut next = Vec::new();
        for node in &nodes {
            match node {
                toml::Value::Table(t) => match t.get(seg) {
                    Some(v) => next.push(v),
                    None => {
                        let keys: Vec<&str> = t.keys().map(String::as_str).collect();
                        let within = if walked.is_empty() {
                            "the robot".into()
                        } else {
                            format!("`{walked}`")
                        };
                        return Err(format!(
                            "{at}: unknown key `{seg}` in {within} (its keys: {}; or frequency, method, controller, motor)",
                            keys.join(", ")
                        ));
                    }
                },
                toml::Value::Array(items) => match seg.parse::<usize>() {
                    Ok(n) if (1..=items.len()).contains(&n) => next.push(&items[n - 1]),
                    Err(_) if i > 0 && items.iter().all(|v| v.is_table()) => {
                        // `limb.arm.mass`: the same key in every element.
                        for item in items {
                            if let Some(v) = item.get(seg) {
                                next.push(v);
                            } else {
                                return Err(format!("{at}: unknown key `{seg}` in `{walked}`"));
                            }
                        }
                    }
                    _ => {
                        return Err(format!(
                            "{at}: `{walked}` has {} entries, `{seg}` is not 1 to {}",
                            items.len(),
                            items.len()
                        ))
                    }
                },
                _ => {
                    return Err(format!(
                        "{at}: `{walked}` is a number, it has no key `{seg}`"
                    ))
                }
            }
        }
        walked = path[..=i].join(".");
        nodes = next;
    }
    if nodes.iter().all(|v| v.is_float() || v.is_integer()) {
        Ok(Axis::Robot(path))
    } else {
        Err(format!(
            "{at}: not a number of the robot (a table, list or name)"
        ))
    }
}

/// Set the number at `path` (see [`axis_of`]), in every element of an array passed by key.
fn set_path(node: &mut toml::Value, path: &[String], x: f64) {
    let Some((seg, rest)) = path.split_first() else {
        *node = toml::Value::Float(x);
        return;
    };
    match node {
        toml::Value::Table(t) => {
            if let Some(v) = t.get_mut(seg) {
                set_path(v, rest, x);
            }
        }
        toml::Value::Array(items) => match seg.parse::<usize>() {
            Ok(n) if (1..=items.len()).contains(&n) => set_path(&mut items[n - 1], rest, x),
            _ => items.iter_mut().for_each(|item| set_path(item, path, x)),
        },
        _ => {}
    }
}

fn method(name: &str) -> Result<Method, CliError> {
    toml::Value::String(name.into())
        .try_into()
        .map_err(|_| CliError::scenario("study", format!("method `{name}`: not a schedule method (none, table1, auto, optimized, optimal, smooth)")))
}

/// The controller of a point: `none`, or the kind with the base scenario's settings.
fn controller(name: &str, base: &Scenario) -> Result<Option<ControllerSettings>, CliError> {
    if name == "none" {
        return Ok(None);
    }
    let kind: ControllerKind = toml::Value::String(name.into()).try_into().map_err(|_| {
        CliError::scenario(
            "study",
            format!("controller `{name}`: not one of none, lqr, pid, feedforward"),
        )
    })?;
    let settings = base.controller.clone().unwrap_or_default();
    Ok(Some(ControllerSettings { kind, ..settings }))
}

/// Check the levels of a study input: names where names belong, frequencies in range, motors in
/// the catalogue.
fn check_levels(
    key: &str,
    axis: &Axis,
    levels: &Levels,
    catalogue: &Catalogue,
    catalogue_path: Option<&Path>,
) -> Result<(), String> {
    let at = format!("study.parameters.\"{key}\"");
    let named = matches!(axis, Axis::Method | Axis::Controller | Axis::Motor);
    match (named, levels) {
        (true, Levels::Names(names)) => {
            for n in names {
                match axis {
                    Axis::Method => method(n).map(drop).map_err(|e| format!("{at}: {e}"))?,
                    Axis::Controller => controller(n, &Scenario::adept_cycle(1.0, 2))
                        .map(drop)
                        .map_err(|e| format!("{at}: {e}"))?,
                    _ => {
                        let Some(path) = catalogue_path else {
                            return Err(format!("{at}: a motor needs the catalogue, study.motors"));
                        };
                        if !catalogue.contains_key(n) {
                            let names: Vec<&str> = catalogue.keys().map(String::as_str).collect();
                            return Err(format!(
                                "{at}: motor `{n}` is not in the catalogue {} (its motors: {})",
                                path.display(),
                                names.join(", ")
                            ));
                        }
                    }
                }
            }
            Ok(())
        }
        (true, _) => Err(format!("{at}: a list of names")),
        (false, Levels::Names(_)) => Err(format!("{at}: a list of numbers or a range")),
        (false, _) if *axis == Axis::Frequency => {
            let ends: Vec<f64> = match levels {
                Levels::Numbers(v) => v.clone(),
                Levels::Range { min, max, .. } => vec![*min, *max],
                Levels::Names(_) => vec![],
            };
            match ends
                .iter()
                .find_map(|&f| pmc_kin::adept::frequency_out_of_range(f).map(|r| (f, r)))
            {
                Some((f, reason)) => Err(format!("{at}: frequency {f}: {reason}")),
                None => Ok(()),
            }
        }
        _ => Ok(()),
    }
}

/// The points of a study: the grid's combinations or `samples` draws.
fn draw(spec: &StudySpec, parameters: &[Parameter]) -> Result<Vec<Point>, String> {
    if spec.sampling != Sampling::Grid {
        let n = spec.samples.unwrap_or(0);
        if n > MAX_STUDY_POINTS {
            return Err(format!(
                "study.samples = {n}: more than {MAX_STUDY_POINTS} points"
            ));
        }
        if let Some(why) = spec::sampling_limit(spec.sampling, n, parameters.len()) {
            return Err(why);
        }
        let units = spec::unit_points(spec.sampling, n, parameters.len(), spec.seed);
        return Ok(units
            .iter()
            .map(|u| {
                parameters
                    .iter()
                    .zip(u)
                    .map(|(p, &u)| p.levels.at(u))
                    .collect()
            })
            .collect());
    }
    let total: f64 = parameters.iter().map(|p| p.levels.len() as f64).product();
    if total > MAX_STUDY_POINTS as f64 {
        return Err(format!(
            "study: the grid has {total} points, more than {MAX_STUDY_POINTS}"
        ));
    }
    let mut points: Vec<Point> = vec![Vec::new()];
    for p in parameters {
        let levels = p.levels.grid();
        points = points
            .into_iter()
            .flat_map(|head| {
                levels.iter().map(move |v| {
                    let mut next = head.clone();
                    next.push(v.clone());
                    next
                })
            })
            .collect();
    }
    Ok(points)
}

/// How a study runs: the rayon threads and where its points are committed.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Worker threads (`0`: one per core).
    pub threads: usize,
    /// The store directory (`None`: nothing persists).
    pub store: Option<PathBuf>,
}

/// The records of a run, in point order, and how many of them it computed (the others came
/// from the store).
#[derive(Clone, Debug, PartialEq)]
pub struct Ran {
    /// One record per point asked for.
    pub records: Vec<Record>,
    /// Points computed by this run.
    pub computed: usize,
}

/// Run a study: every point not yet in the store, in parallel on a pool of `options.threads`,
/// each committed as it finishes; `progress` ticks once a point. The records come back in point
/// order. A stop request (Ctrl-C, or the caller's [`pmc_kin::interrupt::Token`]: the pool's
/// threads carry the calling thread's token) stops the points in flight without recording them
/// and starts no new one; the run then returns [`CliError::Interrupted`] (the finished points
/// stay stored).
pub fn run(study: &Study, options: &RunOptions, progress: &dyn Progress) -> Result<Ran, CliError> {
    run_points(
        study,
        &(0..study.points.len()).collect::<Vec<_>>(),
        options,
        progress,
    )
}

/// [`run`] on the points at `indices` only (a batch of a distributed study), their records in
/// the order given.
pub fn run_points(
    study: &Study,
    indices: &[usize],
    options: &RunOptions,
    progress: &dyn Progress,
) -> Result<Ran, CliError> {
    if let Some(&i) = indices.iter().find(|&&i| i >= study.points.len()) {
        return Err(CliError::scenario(
            "study",
            format!("point {i}: the study has {} points", study.points.len()),
        ));
    }
    let store = options.store.as_deref().map(Store::open).transpose()?;
    let keys: Vec<String> = indices.iter().map(|&i| study.key(i)).collect();
    let mut records: Vec<Option<Record>> = match &store {
        Some(s) => keys.iter().map(|k| s.get(k)).collect(),
        None => vec![None; indices.len()],
    };
    let pending: Vec<usize> = (0..indices.len())
        .filter(|&j| records[j].is_none())
        .collect();
    // The pool's workers run under the caller's stop token, if it has one: nested parallel
    // sections of a point, on any worker, stop with this call and no other.
    let mut builder = rayon::ThreadPoolBuilder::new().num_threads(options.threads);
    if let Some(token) = pmc_kin::interrupt::current() {
        builder = builder.start_handler(move |_| {
            pmc_kin::interrupt::set_current(Some(token.clone()));
        });
    }
    let pool = builder
        .build()
        .map_err(|e| CliError::scenario("study", format!("thread pool: {e}")))?;
    progress.start("study", Some(pending.len() as u64));
    let done: Vec<Result<Option<(usize, Record)>, CliError>> = pool.install(|| {
        pending
            .par_iter()
            .map(|&j| {
                if pmc_kin::interrupt::requested() {
                    return Ok(None);
                }
                let outcome = match study.evaluate(&study.points[indices[j]]) {
                    Ok(o) => o,
                    Err(CliError::Interrupted) => return Ok(None),
                    Err(e) => return Err(e),
                };
                let record = study.record(indices[j], outcome);
                if let Some(s) = &store {
                    s.put(&record)?;
                }
                progress.tick();
                Ok(Some((j, record)))
            })
            .collect()
    });
    progress.finish();
    for d in done {
        if let Some((j, r)) = d? {
            records[j] = Some(r);
        }
    }
    if pmc_kin::interrupt::requested() || records.iter().any(Option::is_none) {
        return Err(CliError::Interrupted);
    }
    Ok(Ran {
        records: records.into_iter().flatten().collect(),
        computed: pending.len(),
    })
}

/// What `pmc study` prints: the count of points (failed, computed, from the store), the `best`
/// points by the highest frequency (unscheduled or scheduled, whichever is higher) with their
/// inputs, the first error of a failed point, and where the table is.
pub fn summary_text(study: &Study, ran: &Ran, best: usize, table: &Path, seconds: f64) -> String {
    let records = &ran.records;
    let failed: Vec<&Record> = records
        .iter()
        .filter(|r| r.status == Status::Failed)
        .collect();
    let mut out = format!(
        "{:<12}{} points ({} failed), {} computed in {seconds:.1} s, {} from the store\n{:<12}{}\n",
        "study",
        records.len(),
        failed.len(),
        ran.computed,
        records.len() - ran.computed,
        "table",
        table.display()
    );
    let mut ranked: Vec<(usize, f64)> = records
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let m = r.metrics.as_ref()?;
            let both = [m.max_frequency_unscheduled_hz, m.max_frequency_scheduled_hz];
            Some((i, both.into_iter().flatten().reduce(f64::max)?))
        })
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    if best > 0 && !ranked.is_empty() {
        let keys: Vec<String> = study
            .parameters
            .iter()
            .map(|p| format!("{:>14}", p.key))
            .collect();
        out.push_str(&format!(
            "\nbest points by the highest frequency, unscheduled or scheduled (Hz):\n{:>7}  {}  {:>11}  {:>9}\n",
            "point",
            keys.join("  "),
            "unscheduled",
            "scheduled"
        ));
        let hz = |f: Option<f64>| f.map_or("-".into(), |f| format!("{f:.3}"));
        for &(i, _) in ranked.iter().take(best) {
            let r = &records[i];
            let inputs: Vec<String> = r
                .inputs
                .iter()
                .map(|(_, v)| match v {
                    Value::Number(x) => format!("{:>14}", format!("{x:.4}")),
                    Value::Name(n) => format!("{n:>14}"),
                })
                .collect();
            let m = r.metrics.as_ref();
            out.push_str(&format!(
                "{i:>7}  {}  {:>11}  {:>9}\n",
                inputs.join("  "),
                hz(m.and_then(|m| m.max_frequency_unscheduled_hz)),
                hz(m.and_then(|m| m.max_frequency_scheduled_hz)),
            ));
        }
    }
    if let Some(r) = failed.first() {
        out.push_str(&format!(
            "\nfirst failed point: {}\n",
            r.error.as_deref().unwrap_or("")
        ));
    }
    out
}
