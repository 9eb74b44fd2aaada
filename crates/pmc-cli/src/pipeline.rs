//! The one entry point: [`run`] takes a [`Scenario`] to a [`Report`]: load the robot, build the
//! Cartesian trajectory, check that every sample is reachable, map it to the motors, compute the
//! motor torques at every sample (and, for the Adept cycle, the frequency limit), summarise and
//! write the outputs. Everything is computed before the first file is written, and each file is
//! written whole or not at all, so a failing run leaves no partial output.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pmc_dyn::{adept_frequency_limit, torque_trajectory, DynOptions, Dynamics, TorqueBreakdown};
use pmc_kin::{CartesianTrajectory, JointTrajectory, Kinematics, PmcParams, TrajectoryError};

use crate::channels::channels;
use crate::error::CliError;
use crate::mcap_out;
use crate::scenario::{Scenario, TrajectorySpec, DEFAULT_SAMPLES};
use crate::summary::{FrequencyLimitSummary, Reachability, Summary};

/// Everything a run computed, sample by sample (all arrays have one entry per sample).
#[derive(Clone, Debug, PartialEq)]
pub struct Trace {
    /// The robot.
    pub robot: PmcParams,
    /// Reference poses with their first two derivatives (SI units).
    pub cartesian: CartesianTrajectory,
    /// Motor angles, speeds, accelerations (rad, rad/s, rad/s^2).
    pub joint: JointTrajectory,
    /// 2-norm condition number of the Jacobian `dPsi/dx` (-).
    pub condition: Vec<f64>,
    /// Options of the dynamic model the torques were computed with.
    pub dyn_options: DynOptions,
    /// Motor torques by origin (N m), from the inverse dynamics.
    pub torques: Vec<TorqueBreakdown>,
}

/// Samples per trial cycle of the frequency-limit search. Fixed, so that the limit depends on the
/// robot, the cycle's shape and the model options only, not on `trajectory.samples`; 1001 samples
/// give the same limits as 100,001 to the search's 1e-3 Hz, at a fraction of the cost.
pub const FREQUENCY_SEARCH_SAMPLES: usize = DEFAULT_SAMPLES;

/// The result of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Key figures (its `outputs` lists the files written).
    pub summary: Summary,
    /// The computed samples.
    pub trace: Trace,
}

/// Run a scenario: compute, summarise, write the MCAP trace (and the JSON summary if asked).
///
/// Fails with [`CliError::Unreachable`] (writing nothing) if any sample is out of reach or
/// singular.
pub fn run(scenario: &Scenario) -> Result<Report, CliError> {
    scenario.validate("scenario")?;
    let robot = match &scenario.robot.file {
        Some(path) => PmcParams::from_toml_file(path)?,
        None => PmcParams::default(),
    };
    let kin = Kinematics::new(&robot);
    let (cartesian, source) = match &scenario.trajectory {
        TrajectorySpec::Adept(a) => (a.cycle().sample(a.samples)?, format!("Adept cycle at {} Hz", a.frequency)),
        TrajectorySpec::Csv(c) => {
            let traj = CartesianTrajectory::from_csv_file(&c.path)?;
            if traj.t()[0] < 0.0 {
                let message = format!("time starts at t = {} s, must be >= 0", traj.t()[0]);
                return Err(CliError::scenario(c.path.display().to_string(), message));
            }
            (traj, format!("CSV {}", c.path.display()))
        }
    };
    let (condition, reachability) = condition_numbers(&cartesian, &kin);
    if let Some(first) = &reachability.first_error {
        return Err(CliError::Unreachable {
            samples: cartesian.len(),
            unreachable: reachability.unreachable_samples,
            first: first.clone(),
        });
    }
    let joint = cartesian.to_joint(&kin)?;
    let dyn_spec = &scenario.dynamics;
    let dynamics = Dynamics::with_options(&robot, dyn_spec.options());
    let torques = torque_trajectory(&dynamics, &joint)?;
    let frequency_limit = match &scenario.trajectory {
        TrajectorySpec::Adept(a) if dyn_spec.frequency_limit => {
            let limit = adept_frequency_limit(&dynamics, &robot.motor, &a.adept, FREQUENCY_SEARCH_SAMPLES, dyn_spec.f_max)?;
            Some(FrequencyLimitSummary::new(&limit, dyn_spec.f_max))
        }
        _ => None,
    };
    let trace = Trace { robot, cartesian, joint, condition, dyn_options: dynamics.options, torques };
    let mut summary = Summary::new(source, &trace.robot, &trace, reachability, frequency_limit);

    let out = &scenario.output;
    let mcap_path = out.mcap_path();
    summary.outputs.push(mcap_path.clone());
    summary.outputs.extend(out.summary_path());
    let metadata = BTreeMap::from([
        ("scenario".to_string(), scenario.to_toml_string()?),
        ("robot".to_string(), trace.robot.to_toml_string()),
        ("version".to_string(), crate::VERSION.to_string()),
    ]);
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![(mcap_path, mcap_out::to_bytes(&channels(&trace), &[("pmc".into(), metadata)])?)];
    if let Some(path) = out.summary_path() {
        files.push((path, (summary.to_json()? + "\n").into_bytes()));
    }
    std::fs::create_dir_all(&out.dir).map_err(|e| CliError::io(&out.dir, e))?;
    for (path, bytes) in &files {
        pmc_kin::io::write_atomic(path, bytes).map_err(|e| CliError::io(path, e))?;
    }
    Ok(Report { summary, trace })
}

/// Condition number at each sample (NaN where unreachable) and the reachability of all samples.
fn condition_numbers(cartesian: &CartesianTrajectory, kin: &Kinematics) -> (Vec<f64>, Reachability) {
    let mut condition = Vec::with_capacity(cartesian.len());
    let mut reach = Reachability { all_reachable: true, unreachable_samples: 0, first_error: None };
    for (index, (x, &t)) in cartesian.x().iter().zip(cartesian.t()).enumerate() {
        match kin.configuration(x) {
            Ok(cfg) => condition.push(kin.condition_number(&cfg)),
            Err(source) => {
                condition.push(f64::NAN);
                reach.all_reachable = false;
                reach.unreachable_samples += 1;
                reach.first_error.get_or_insert_with(|| TrajectoryError::Kinematics { index, t, source }.to_string());
            }
        }
    }
    (condition, reach)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{CsvSpec, OutputSpec};
    use std::path::Path;

    /// A fresh, absent directory for one test.
    fn test_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pmc-cli-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn default_cycle(dir: &Path, samples: usize) -> Scenario {
        let mut s = Scenario::adept_cycle(1.0, samples);
        s.output = OutputSpec { dir: dir.to_path_buf(), summary_json: Some("summary.json".into()), ..OutputSpec::default() };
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
            assert!(p.peak_speed_rad_s > 0.0 && p.peak_acceleration_rad_s2 > 0.0, "{p:?}");
            assert!((p.peak_speed_rpm - p.peak_speed_rad_s * 60.0 / (2.0 * std::f64::consts::PI)).abs() < 1e-9);
        }
        assert_eq!(s.outputs, vec![dir.join("trace.mcap"), dir.join("summary.json")]);
        assert!(dir.join("trace.mcap").is_file());
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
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

        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary section");
        let topics: Vec<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
        let expected = [
            "/reference/pose",
            "/motors/angle",
            "/motors/speed",
            "/motors/acceleration",
            "/motors/torque",
            "/motors/torque_ratio",
            "/kinematics/condition",
        ];
        assert_eq!(summary.channels.len(), expected.len(), "{topics:?}");
        for c in summary.channels.values() {
            assert!(expected.contains(&c.topic.as_str()), "{}", c.topic);
            assert_eq!(c.message_encoding, "json");
            let schema = c.schema.as_ref().expect("schema");
            assert_eq!(schema.encoding, "jsonschema");
            let schema: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(schema["type"], "object");
            assert!(schema["properties"]["t"]["description"].as_str().unwrap().contains("(s)"));
        }
        let stats = summary.stats.as_ref().expect("statistics");
        assert_eq!(stats.channel_count as usize, expected.len());
        assert_eq!(stats.message_count as usize, expected.len() * samples);

        let mut counts = BTreeMap::new();
        let mut last_time = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let t = v["t"].as_f64().unwrap();
            assert_eq!(m.log_time, (t * 1e9).round() as u64);
            assert_eq!(m.publish_time, m.log_time);
            assert!(m.log_time >= last_time, "messages out of time order");
            last_time = m.log_time;
            let schema: serde_json::Value = serde_json::from_slice(&m.channel.schema.as_ref().unwrap().data).unwrap();
            for key in schema["required"].as_array().unwrap() {
                assert!(v[key.as_str().unwrap()].is_number(), "{}: {key} missing in {v}", m.channel.topic);
            }
            if m.channel.topic == "/motors/speed" && m.sequence == 10 {
                assert_eq!(v["psi_2R"].as_f64().unwrap(), report.trace.joint.psi_d()[10][3]);
            }
            let k = m.sequence as usize;
            let b = &report.trace.torques[k];
            if m.channel.topic == "/motors/torque" {
                // One flat object: t, 4 totals and 5 parts of 4 motors, the parts summing to the total.
                assert_eq!(v.as_object().unwrap().len(), 1 + 24, "{v}");
                for (i, id) in crate::MOTOR_IDS.iter().enumerate() {
                    // serde_json parses floats to within an ulp.
                    assert!((v[format!("tau_{id}")].as_f64().unwrap() - b.total[i]).abs() < 1e-12);
                    let parts: f64 = ["inertial", "velocity_product", "gravity", "friction", "external"]
                        .iter()
                        .map(|p| v[format!("{p}_{id}")].as_f64().unwrap())
                        .sum();
                    assert!((parts - b.total[i]).abs() < 1e-12, "{id} at sample {k}: {parts} vs {}", b.total[i]);
                }
            }
            if m.channel.topic == "/motors/torque_ratio" {
                assert!((v["ratio_2L"].as_f64().unwrap() - b.total[2].abs() / report.trace.robot.motor.peak_torque).abs() < 1e-12);
            }
        }
        assert_eq!(counts.len(), expected.len());
        assert!(counts.values().all(|&n| n == samples), "{counts:?}");
        assert_eq!(last_time, 1_000_000_000);

        let index = summary.metadata_indexes.iter().find(|i| i.name == "pmc").expect("pmc metadata");
        let meta = mcap::read::metadata(&bytes, index).unwrap().metadata;
        assert_eq!(meta["version"], crate::VERSION);
        assert_eq!(PmcParams::from_toml_str(&meta["robot"]).unwrap(), PmcParams::default());
        let scenario = Scenario::from_toml_str(&meta["scenario"], "metadata", Path::new("")).unwrap();
        assert_eq!(scenario, default_cycle(&dir, samples));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn motor_checks_name_the_hardest_motor() {
        let dir = test_dir("motor_checks");
        let mut s = default_cycle(&dir, 501);
        s.trajectory = TrajectorySpec::Adept(crate::scenario::AdeptSpec { frequency: 3.0, samples: 501, adept: Default::default() });
        let d = run(&s).unwrap().summary.dynamics;
        let argmax = (0..4).max_by(|&a, &b| d.peak_torque_ratio[a].total_cmp(&d.peak_torque_ratio[b])).unwrap();
        assert_eq!(d.hardest_motor, crate::MOTORS[argmax]);
        assert_eq!(d.hardest_motor_t_s, d.peak_torque_t_s[argmax]);
        for i in 0..4 {
            assert!((d.peak_torque_ratio[i] - d.peak_torque_nm[i] / d.motor_peak_torque_nm).abs() < 1e-12);
            assert!((d.rms_torque_ratio[i] - d.rms_torque_nm[i] / d.motor_rated_torque_nm).abs() < 1e-12);
            assert!(d.rms_torque_nm[i] > 0.0 && d.rms_torque_nm[i] <= d.peak_torque_nm[i]);
        }
        // At 3 Hz within peak torque and speed, but over the rated RMS torque; the frequency search
        // brackets 3 Hz and names a motor.
        let over = |r: &[f64; 4]| r.iter().any(|&r| r > 1.0);
        assert!(!over(&d.peak_torque_ratio) && !over(&d.speed_ratio) && over(&d.rms_torque_ratio), "{d:?}");
        assert!(!d.within_limits);
        let l = d.frequency_limit.as_ref().expect("frequency limit");
        let (ft, fs) = (l.peak_torque_hz.unwrap(), l.speed_hz.unwrap());
        assert!(ft > 3.0 && ft < l.f_max_hz && fs > 3.0, "{l:?}");
        assert!(crate::MOTORS.contains(&l.first_motor.unwrap()));
        // The speed ratio is linear in the frequency: the speed limit is where it reaches 1.
        let speed_ratio = d.speed_ratio.iter().fold(0.0_f64, |m, &r| m.max(r));
        assert!((fs - 3.0 / speed_ratio).abs() < 2e-3, "{fs} vs {}", 3.0 / speed_ratio);
        let text = run(&s).unwrap().summary.torques_text();
        assert!(text.contains(&format!("motor {} first", &l.first_motor.unwrap()[4..])), "{text}");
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
        std::fs::write(&csv, "t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,3.0,3.0,-0.42,0\n1,0.3,0.3,-0.42,0\n").unwrap();
        let out = dir.join("out");
        let s = Scenario {
            trajectory: TrajectorySpec::Csv(CsvSpec { path: csv }),
            output: OutputSpec { dir: out.clone(), summary_json: Some("summary.json".into()), ..OutputSpec::default() },
            ..Scenario::adept_cycle(1.0, 2)
        };
        let e = run(&s).unwrap_err();
        assert!(matches!(e, CliError::Unreachable { samples: 3, unreachable: 1, .. }), "{e}");
        let msg = e.to_string();
        assert!(msg.contains("sample 1") && msg.contains("unreachable") && !msg.contains('\n'), "{msg}");
        assert!(!out.exists(), "a failing run created {}", out.display());

        // An existing trace survives a failing run untouched, and no temporary file is left.
        let good = run(&Scenario { output: s.output.clone(), ..Scenario::adept_cycle(1.0, 11) }).unwrap();
        let before = std::fs::read(out.join("trace.mcap")).unwrap();
        assert!(run(&s).is_err());
        assert_eq!(std::fs::read(out.join("trace.mcap")).unwrap(), before);
        let names: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), good.summary.outputs.len(), "{names:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_robot_file_is_named() {
        let s = Scenario { robot: crate::scenario::RobotSpec { file: Some("no/such/robot.toml".into()) }, ..Scenario::adept_cycle(1.0, 11) };
        let e = run(&s).unwrap_err().to_string();
        assert!(e.contains("no/such/robot.toml"), "{e}");
    }
}
