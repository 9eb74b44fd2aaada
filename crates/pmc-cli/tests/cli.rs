//! The `pmc` binary end to end: `pmc torques` (JSON and table), `pmc schedule` (JSON, CSV in and
//! out), `pmc simulate`, `pmc sweep`, where `pmc run` writes its outputs, and one-line errors; the
//! output flags of every command (`--out DIR`, `--trace FILE`, `--no-trace`, `--json`), `pmc run`
//! with several scenarios, `pmc check` and `pmc completions`. Every run is short: few samples,
//! 1 cycle, 2 kHz.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmc-cli-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every file under `dir`, relative to it with `/` separators, sorted.
fn files_under(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(base, &path, out);
            } else {
                let rel = path.strip_prefix(base).unwrap();
                let parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push(parts.join("/"));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

fn pmc(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run pmc")
}

fn stdout(o: &Output) -> String {
    assert!(
        o.status.success(),
        "pmc failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn torques_json(cwd: &Path, extra: &[&str]) -> serde_json::Value {
    let args = [
        &[
            "torques",
            "--frequency",
            "3",
            "--samples",
            "401",
            "--out",
            "o",
            "--json",
        ],
        extra,
    ]
    .concat();
    serde_json::from_str(&stdout(&pmc(cwd, &args))).unwrap()
}

#[test]
fn torques_json_has_per_motor_arrays_and_the_frequency_limit() {
    let dir = test_dir("torques_json");
    let json = torques_json(&dir, &[]);
    let d = &json["dynamics"];
    assert_eq!(
        d["motors"],
        serde_json::json!(["psi_1L", "psi_1R", "psi_2L", "psi_2R"])
    );
    for key in [
        "peak_torque_nm",
        "peak_torque_t_s",
        "rms_torque_nm",
        "peak_torque_ratio",
        "rms_torque_ratio",
        "peak_speed_rad_s",
        "speed_ratio",
    ] {
        let a = d[key]
            .as_array()
            .unwrap_or_else(|| panic!("dynamics.{key} is not an array: {d}"));
        assert!(
            a.len() == 4 && a.iter().all(|v| v.as_f64().is_some_and(f64::is_finite)),
            "dynamics.{key} = {a:?}"
        );
    }
    assert!(d["peak_torque_nm"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v.as_f64().unwrap() > 0.0));
    assert_eq!(d["options"]["coulomb"], false);
    let l = &d["frequency_limit"];
    let (ft, fs) = (
        l["peak_torque_hz"].as_f64().unwrap(),
        l["speed_hz"].as_f64().unwrap(),
    );
    assert!(ft > 3.0 && ft < 20.0 && fs > 3.0 && fs < 20.0, "{l}");
    assert_eq!(l["f_max_hz"], 20.0);
    assert!(
        d["motors"].as_array().unwrap().contains(&l["first_motor"]),
        "{l}"
    );
    // --out DIR: the summary (the same object) and no trace.
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/summary.json")).unwrap())
            .unwrap();
    assert_eq!(saved["dynamics"], json["dynamics"]);
    assert_eq!(files_under(&dir), ["o/summary.json"]);

    // Coulomb friction only adds torque against the motion: the RMS torque grows.
    let with = torques_json(&dir, &["--coulomb"]);
    assert_eq!(with["dynamics"]["options"]["coulomb"], true);
    let rms = |j: &serde_json::Value, i: usize| j["dynamics"]["rms_torque_nm"][i].as_f64().unwrap();
    assert!((0..4).all(|i| rms(&with, i) > rms(&json, i)));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn torques_table_shows_torques_and_frequency_limit() {
    let dir = test_dir("torques_table");
    let text = stdout(&pmc(
        &dir,
        &["torques", "--frequency", "2", "--samples", "201"],
    ));
    for needle in [
        "peak torque",
        "of rated",
        "psi_2R",
        "hardest     motor ",
        "limits      all motors within limits",
        "frequency   within every limit up to 2.783 Hz: RMS torque binds (motor 2L first)",
        "peak torque 3.533 Hz (motor 2L first); speed 4.276 Hz; RMS torque 2.783 Hz",
    ] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
    assert!(
        !text.contains("peak accel") && !text.contains("wrote"),
        "{text}"
    );
    // Nothing written unless asked.
    assert!(files_under(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_writes_relative_to_the_current_directory() {
    let dir = test_dir("run_cwd");
    let scenarios = dir.join("scenarios");
    std::fs::create_dir_all(&scenarios).unwrap();
    std::fs::write(
        dir.join("robot.toml"),
        pmc_kin::PmcParams::default().to_toml_string(),
    )
    .unwrap();
    let text = "[robot]\nfile = \"../robot.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 51\n\
                [dynamics]\nfrequency_limit = false\n[output]\ndir = \"results\"\n";
    std::fs::write(scenarios.join("s.toml"), text).unwrap();
    let out = stdout(&pmc(&dir, &["run", "scenarios/s.toml"]));
    assert!(
        out.contains("results/trace.mcap") && !out.contains("\nfrequency "),
        "{out}"
    );
    assert!(dir.join("results/trace.mcap").is_file());
    assert!(!scenarios.join("results").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_are_one_line() {
    let dir = test_dir("errors");
    std::fs::write(
        dir.join("bad.toml"),
        "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[dynamics]\nf_maks = 5\n",
    )
    .unwrap();
    for (args, needle) in [
        (
            &["run", "bad.toml"][..],
            "bad.toml: line 5 (f_maks = 5): unknown field `f_maks`",
        ),
        (
            &["torques", "--frequency", "-1"][..],
            "pmc torques: trajectory.frequency = -1",
        ),
    ] {
        let o = pmc(&dir, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(needle) && err.trim().lines().count() == 1 && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    assert!(!dir.join("out").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_str(&stdout(o))
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&o.stdout)))
}

fn four_numbers(v: &serde_json::Value, key: &str) -> Vec<f64> {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} is not an array: {v}"));
    let a: Vec<f64> = a
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("{key}: {x} is not a number"))
        })
        .collect();
    assert!(
        a.len() == 4 && a.iter().all(|x| x.is_finite()),
        "{key} = {a:?}"
    );
    a
}

#[test]
fn schedule_json_has_the_comparison() {
    let dir = test_dir("schedule_json");
    let top = json(&pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "1",
            "--method",
            "auto",
            "--samples",
            "201",
            "--json",
        ],
    ));
    // The summary of every command, with the schedule as its section.
    assert!(
        top["version"].is_string() && top["limits_ok"].is_boolean(),
        "{top}"
    );
    let j = &top["schedule"];
    let (t0, t1) = (
        j["cycle_time_s"].as_f64().unwrap(),
        j["scheduled_cycle_time_s"].as_f64().unwrap(),
    );
    assert!(
        (t0 - 1.0).abs() < 1e-12 && (t0 - t1).abs() < 1e-12,
        "{t0} vs {t1}"
    );
    let (before, after) = (
        four_numbers(j, "peak_torque_before_nm"),
        four_numbers(j, "peak_torque_after_nm"),
    );
    // The summary's torque check is of the scheduled trajectory (equal to rounding).
    let checked = four_numbers(&top["dynamics"], "peak_torque_nm");
    assert!(
        (0..4).all(|m| (checked[m] - after[m]).abs() <= 1e-12 * after[m]),
        "{checked:?} vs {after:?}"
    );
    let max = |v: &[f64]| v.iter().fold(0.0_f64, |m, &x| m.max(x));
    let cut = j["peak_torque_reduction"].as_f64().unwrap();
    assert!(
        (cut - (1.0 - max(&after) / max(&before))).abs() < 1e-12 && cut > 0.05,
        "{cut}"
    );
    assert!(j["peak_acceleration_reduction"].as_f64().unwrap() > 0.0);
    let regions = j["regions"].as_array().unwrap();
    assert!(!regions.is_empty());
    for r in regions {
        assert_eq!(
            r.as_object().unwrap().keys().collect::<Vec<_>>(),
            ["a_i", "b_i", "t_i"],
            "{r}"
        );
    }
    let (fb, fa) = (
        j["max_frequency_before_hz"].as_f64().unwrap(),
        j["max_frequency_after_hz"].as_f64().unwrap(),
    );
    assert!(fb > 1.0 && fa > 1.0 && fa < 20.0, "{fb} {fa}");
    // Per limit: `auto` raises the peak-torque limit; the thermal one binds before and after.
    let peak = |k: &str| j[k]["peak_torque_hz"].as_f64().unwrap();
    assert!(
        peak("max_frequency_per_limit_after") > peak("max_frequency_per_limit_before"),
        "{j}"
    );
    assert_eq!(j["max_frequency_per_limit_before"]["binding"], "rms_torque");
    assert_eq!(j["max_frequency_per_limit_after"]["highest_hz"], fa);
    assert_eq!(j["max_frequency_limited_by_before"], "RMS torque");
    assert_eq!(j["max_frequency_limited_by_after"], "RMS torque");
    assert_eq!(j["method"], "auto");
    // The bound of any re-timing at this cycle time, and how far auto is from it.
    let (bound, of) = (
        j["optimal_grid_bound"].as_f64().unwrap(),
        j["of_bound"].as_f64().unwrap(),
    );
    assert!(bound > 0.0 && bound < j["peak_torque_ratio_after"].as_f64().unwrap());
    assert!((of - j["peak_torque_ratio_after"].as_f64().unwrap() / bound).abs() < 1e-12);
    // Nothing written unless asked.
    assert!(files_under(&dir).is_empty());

    let top = json(&pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "1",
            "--method",
            "optimal",
            "--samples",
            "201",
            "--json",
            "--no-max-frequency",
        ],
    ));
    let j = &top["schedule"];
    let bound = j["optimal_grid_bound"].as_f64().unwrap();
    let ratio = j["peak_torque_ratio_after"].as_f64().unwrap();
    assert!(
        (ratio / bound - 1.0).abs() < 0.02 && j["regions"].as_array().unwrap().is_empty(),
        "{ratio} vs {bound}"
    );
    assert_eq!(j["max_frequency_after_hz"], serde_json::Value::Null);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn schedule_csv_round_trip() {
    let dir = test_dir("schedule_csv");
    // An Adept cycle as positions only.
    let traj = pmc_kin::AdeptCycle::at_frequency(2.0).sample(101).unwrap();
    let mut text = String::from("t,x,y,z,phi\n");
    for (t, x) in traj.t().iter().zip(traj.x()) {
        text.push_str(&format!(
            "{t:e},{:e},{:e},{:e},{:e}\n",
            x[0], x[1], x[2], x[3]
        ));
    }
    std::fs::write(dir.join("adept.csv"), text).unwrap();
    let o = pmc(
        &dir,
        &[
            "schedule",
            "--trajectory",
            "adept.csv",
            "--method",
            "table1",
            "--out",
            "o",
            "--json",
        ],
    );
    let top = json(&o);
    let j = &top["schedule"];
    assert_eq!(j["frequency_hz"], serde_json::Value::Null);
    assert_eq!(j["max_frequency_before_hz"], serde_json::Value::Null);
    assert_eq!(j["max_frequency_after_hz"], serde_json::Value::Null);
    assert_eq!(j["regions"].as_array().unwrap().len(), 4);
    assert!((j["cycle_time_s"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    // --out DIR: the retimed trajectory and the summary, no trace.
    assert_eq!(
        top["outputs"],
        serde_json::json!(["o/trajectory.csv", "o/summary.json"])
    );
    assert_eq!(
        files_under(&dir),
        ["adept.csv", "o/summary.json", "o/trajectory.csv"]
    );
    let back = pmc_kin::CartesianTrajectory::from_csv_file(dir.join("o/trajectory.csv")).unwrap();
    let input = pmc_kin::CartesianTrajectory::from_csv_file(dir.join("adept.csv")).unwrap();
    // The motion as run: uniform at 10 kHz over the same cycle time, from and back to the same
    // pose.
    assert_eq!(back.len(), 5001);
    assert_eq!((back.t()[0], back.duration()), (0.0, input.duration()));
    assert!(back
        .t()
        .windows(2)
        .all(|w| (w[1] - w[0] - 1e-4).abs() < 1e-12));
    assert!((back.x()[0] - input.x()[0]).amax() < 1e-12);
    assert!((back.x()[5000] - input.x()[100]).amax() < 1e-12);
    // The table names the written file.
    let text = stdout(&pmc(
        &dir,
        &[
            "schedule",
            "--trajectory",
            "adept.csv",
            "--method",
            "auto",
            "--out",
            "o2",
        ],
    ));
    assert!(
        text.contains("schedule    method auto")
            && text.contains("wrote       o2/trajectory.csv\n            o2/summary.json")
            && !text.contains("max freq"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn simulate_json_has_torques_and_tracking() {
    let dir = test_dir("simulate_json");
    let args = [
        "simulate",
        "--frequency",
        "1",
        "--controller",
        "lqr",
        "--cycles",
        "1",
        "--sample-rate",
        "2000",
        "--samples",
        "201",
        "--json",
        "--out",
        "o",
    ];
    let top = json(&pmc(&dir, &args));
    let j = &top["simulation"];
    let tau = four_numbers(j, "max_torque_nm");
    assert!(tau.iter().all(|&t| t > 0.0 && t < 1.0), "{tau:?}");
    let e = &j["tracking_error"];
    for key in [
        "position_max_mm",
        "position_rms_mm",
        "orientation_max_deg",
        "orientation_rms_deg",
    ] {
        let v = e[key]
            .as_f64()
            .unwrap_or_else(|| panic!("tracking_error.{key}: {e}"));
        assert!((0.0..1.0).contains(&v), "{key} = {v}");
    }
    assert_eq!(
        (
            j["controller"].as_str(),
            j["cycles"].as_u64(),
            j["sample_rate_hz"].as_f64()
        ),
        (Some("lqr"), Some(1), Some(2000.0))
    );
    assert_eq!(j["feed_forward"], true);
    assert!(
        j["closed_loop_poles_per_s"].as_array().unwrap().len() > 4,
        "{j}"
    );
    assert!(j["observer_error_max_m_s"].as_f64().unwrap() >= 0.0);
    assert_eq!(files_under(&dir), ["o/summary.json"]);

    let args = [
        "simulate",
        "--frequency",
        "1",
        "--controller",
        "pid",
        "--method",
        "table1",
        "--no-feed-forward",
        "--cycles",
        "1",
        "--sample-rate",
        "2000",
        "--samples",
        "201",
    ];
    let text = stdout(&pmc(&dir, &args));
    for needle in [
        "simulation  PID without feed-forward at 2000 Hz",
        "reference scheduled (table1)",
        "schedule    table1: peak torque cut",
        "tracking    position max",
    ] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
    assert_eq!(files_under(&dir), ["o/summary.json"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sweep_writes_its_files() {
    let dir = test_dir("sweep");
    let args = [
        "sweep",
        "--frequencies",
        "1:2:1",
        "--method",
        "table1",
        "--cycles",
        "1",
        "--sample-rate",
        "2000",
        "--samples",
        "201",
        "--json",
        "--out",
        "o",
    ];
    let top = json(&pmc(&dir, &args));
    let j = &top["sweep"];
    assert_eq!(j["frequencies_hz"], serde_json::json!([1.0, 2.0]));
    let points = j["points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    assert!(points.iter().all(|p| p["error"].is_null()
        && p["frequency_hz"].is_number()
        && p["summary"]["max_torque_nm"].as_array().unwrap().len() == 4));
    assert_eq!(points[1]["config"], "PID + VS");
    let csv = std::fs::read_to_string(dir.join("o/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/sweep.json")).unwrap()).unwrap();
    assert_eq!(saved["points"], j["points"]);
    assert_eq!(
        files_under(&dir),
        ["o/summary.json", "o/sweep.csv", "o/sweep.json"]
    );
    let _ = std::fs::remove_dir_all(dir.join("o"));

    // Without --out: the table and no file; no progress bar when stderr is not a terminal.
    let o = pmc(
        &dir,
        &[
            "sweep",
            "--frequencies",
            "1",
            "--cycles",
            "1",
            "--sample-rate",
            "2000",
            "--samples",
            "201",
        ],
    );
    let text = stdout(&o);
    assert!(
        text.contains("max torque, worst motor (N m)") && !text.contains("wrote"),
        "{text}"
    );
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(files_under(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_are_named() {
    let dir = test_dir("bad_flags");
    for (args, needle) in [
        (&["sweep", "--frequencies", "1:4"][..], "start:stop:step"),
        (&["sweep", "--frequencies", "1:4:0"][..], "step = 0"),
        (&["sweep", "--frequencies", "4:1:1"][..], "stop = 1"),
        (
            &["schedule", "--frequency", "1", "--method", "fast"][..],
            "unknown schedule method `fast`",
        ),
        (&["schedule", "--method", "auto"][..], "--frequency"),
        (
            &["simulate", "--frequency", "1", "--controller", "mpc"][..],
            "unknown controller `mpc`",
        ),
    ] {
        let o = pmc(&dir, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_sections_and_diverging_runs_fail_in_one_line() {
    let dir = test_dir("bad_sections");
    let head = "[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 101\n[dynamics]\nfrequency_limit = false\n";
    let cases = [
        ("schedule_key.toml", format!("{head}[schedule]\nmethod = \"auto\"\ngain = 2\n"), "schedule_key.toml: line 9 (gain = 2): unknown field `gain`"),
        ("method.toml", format!("{head}[schedule]\nmethod = \"best\"\n"), "method.toml: line 8 (method = \"best\")"),
        ("controller.toml", format!("{head}[controller]\nkind = \"lqr\"\nsample_hz = 2000\n"), "line 9 (sample_hz = 2000): unknown field `sample_hz`"),
        ("sim_alone.toml", format!("{head}[simulation]\ncycles = 1\n"), "sim_alone.toml: simulation: the [simulation] section needs a [controller]"),
        ("sweep.toml", format!("{head}[sweep]\nfrequencies = \"1:4:-1\"\n"), "sweep.toml: line 8 (frequencies = \"1:4:-1\"): step = -1"),
        (
            "diverge.toml",
            format!("{head}[controller]\nsample_rate = 2000\n[simulation]\ncycles = 1\nmax_tracking_error = 1e-9\n"),
            "error: diverge.toml: simulation diverged at t = ",
        ),
    ];
    for (name, text, needle) in &cases {
        std::fs::write(dir.join(name), text).unwrap();
        let o = pmc(&dir, &["run", name]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(needle) && err.trim().lines().count() == 1 && !err.contains("panicked"),
            "{name}: {err}"
        );
    }
    let o = pmc(&dir, &["run", "diverge.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("simulation diverged at t = ")
            && err.contains("'s angle error ")
            && err.len() < 300,
        "{err}"
    );
    assert!(!dir.join("out").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pmc` with `--strict`: the exit status and the stderr line.
fn strict(cwd: &Path, args: &[&str]) -> (bool, String, String) {
    let o = pmc(cwd, &[args, &["--strict"]].concat());
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn strict_fails_on_a_run_over_the_limits_and_passes_within() {
    let dir = test_dir("strict");
    // The torque check at 3 Hz: within peak torque and speed, 2L (and 1L, 1R) over the rated
    // RMS torque.
    let (ok, out, err) = strict(
        &dir,
        &["torques", "--frequency", "3", "--out", "o3", "--json"],
    );
    assert!(!ok, "{err}");
    assert!(
        err.starts_with("error: limits exceeded (strict): 2L RMS torque ")
            && err.contains("(torque check)"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    // The outputs are written before the failure.
    assert!(dir.join("o3/summary.json").is_file());
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["limits_ok"], false);
    assert_eq!(j["dynamics"]["limits_ok"], false);
    let v = j["dynamics"]["violations"].as_array().unwrap();
    assert_eq!(v.len(), 3, "{v:?}");
    assert!(v.iter().all(|x| x["limit"] == "rms_torque"), "{v:?}");
    assert_eq!(v[0]["motor"], "psi_2L");
    assert!(v[0]["ratio"].as_f64().unwrap() > 1.0);
    assert_eq!(j["dynamics"]["frequency_limit"]["binding"], "rms_torque");
    assert_eq!(j["dynamics"]["frequency_limit"]["binding_motor"], "psi_2L");
    // The same check in text, and without --strict the exit is 0.
    let text = stdout(&pmc(&dir, &["torques", "--frequency", "3", "--out", "o3"]));
    assert!(
        text.contains("limits      LIMITS EXCEEDED: 2L RMS torque 1.476 N m > 1.270 N m (116 %)"),
        "{text}"
    );

    // The closed loop at 4 Hz, scheduled, unclipped: commanded over peak torque, over speed and
    // over rated RMS torque.
    let sim = [
        "simulate",
        "--frequency",
        "4",
        "--controller",
        "lqr",
        "--method",
        "auto",
        "--no-saturate",
        "--cycles",
        "1",
        "--out",
        "o4",
    ];
    let (ok, out, err) = strict(&dir, &[&sim[..], &["--json"]].concat());
    assert!(
        !ok && err.starts_with("error: limits exceeded (strict): "),
        "{err}"
    );
    assert!(
        err.contains("(simulation)") && err.contains("more)"),
        "{err}"
    );
    let top: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(top["limits_ok"], false);
    let j = &top["simulation"];
    assert_eq!(
        (&j["saturate"], &j["limits_ok"]),
        (&serde_json::json!(false), &serde_json::json!(false))
    );
    let v = j["violations"].as_array().unwrap();
    let has =
        |limit: &str, motor: &str| v.iter().any(|x| x["limit"] == limit && x["motor"] == motor);
    assert!(
        has("peak_torque", "psi_2L") && has("speed", "psi_2L") && has("rms_torque", "psi_2L"),
        "{v:?}"
    );
    // The worst violation is named first, with its motor and limit.
    let first = &v[0];
    let name = first["motor"].as_str().unwrap().trim_start_matches("psi_");
    let limit = match first["limit"].as_str().unwrap() {
        "peak_torque" => "peak torque",
        "speed" => "speed",
        _ => "RMS torque",
    };
    assert!(
        err.contains(&format!("strict): {name} {limit} ")),
        "{err} vs {first}"
    );
    let text = stdout(&pmc(&dir, &sim));
    assert!(text.contains("limits      LIMITS EXCEEDED: "), "{text}");
    assert!(text.contains("torque NOT clipped"), "{text}");
    assert!(text.contains("also 2L peak torque "), "{text}");

    // At 1 Hz everything is within limits: --strict passes.
    let (ok, out, err) = strict(
        &dir,
        &[
            "simulate",
            "--frequency",
            "1",
            "--controller",
            "lqr",
            "--method",
            "auto",
            "--cycles",
            "1",
            "--out",
            "o1",
        ],
    );
    assert!(ok, "{err}");
    assert!(
        out.contains("limits      all motors within limits") && out.contains("torque clipped"),
        "{out}"
    );
    let (ok, _, err) = strict(&dir, &["torques", "--frequency", "1", "--out", "o1"]);
    assert!(ok, "{err}");

    // `smooth` on a coarse path (51 samples at 1 Hz) cannot keep its torque-rate bound as run:
    // every motor within its limits, but --strict fails on the bound, naming it; 1001 samples
    // keep it and pass.
    let smooth = |samples: &str| {
        strict(
            &dir,
            &[
                "schedule",
                "--frequency",
                "1",
                "--method",
                "smooth",
                "--samples",
                samples,
                "--no-max-frequency",
                "--json",
            ],
        )
    };
    let (ok, out, err) = smooth("51");
    assert!(!ok, "{out}");
    assert!(
        err.starts_with("error: limits exceeded (strict): smooth: torque rate ")
            && err.contains("of its bound")
            && err.contains("NOT MET")
            && err.ends_with("(schedule)\n"),
        "{err}"
    );
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["schedule"]["rate_bounds"][0]["met"], false);
    let (ok, _, err) = smooth("1001");
    assert!(ok, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn strict_is_a_scenario_key() {
    let dir = test_dir("strict_key");
    let scenario = dir.join("s.toml");
    let body = "[trajectory]\nkind = \"adept\"\nfrequency = 3\nsamples = 201\n[dynamics]\nfrequency_limit = false\n[output]\ndir = \"o\"\nstrict = true\n";
    std::fs::write(&scenario, body).unwrap();
    let o = pmc(&dir, &["run", "s.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("limits exceeded (strict): 2L RMS torque"),
        "{err}"
    );
    assert!(dir.join("o/trace.mcap").is_file());
    std::fs::write(&scenario, body.replace("frequency = 3", "frequency = 1")).unwrap();
    assert!(pmc(&dir, &["run", "s.toml"]).status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A quick scenario: the Adept cycle at 1 Hz, 51 samples, no frequency search; `output` is the
/// body of its `[output]` table.
fn small_scenario(output: &str) -> String {
    format!(
        "[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 51\n[dynamics]\nfrequency_limit = false\n[output]\n{output}"
    )
}

/// The shortcuts, each quick (few samples, 1 cycle at 2 kHz), with the files `--out DIR` writes.
const SHORTCUTS: [(&[&str], &[&str]); 5] = [
    (
        &["cycle", "--frequency", "1", "--samples", "51"],
        &["summary.json"],
    ),
    (
        &["torques", "--frequency", "1", "--samples", "51"],
        &["summary.json"],
    ),
    (
        &[
            "schedule",
            "--frequency",
            "1",
            "--samples",
            "51",
            "--method",
            "table1",
            "--no-max-frequency",
        ],
        &["summary.json", "trajectory.csv"],
    ),
    (
        &[
            "simulate",
            "--frequency",
            "1",
            "--samples",
            "101",
            "--cycles",
            "1",
            "--sample-rate",
            "2000",
        ],
        &["summary.json"],
    ),
    (
        &[
            "sweep",
            "--frequencies",
            "1",
            "--samples",
            "101",
            "--cycles",
            "1",
            "--sample-rate",
            "2000",
        ],
        &["summary.json", "sweep.csv", "sweep.json"],
    ),
];

fn is_mcap(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.len() > 16 && b.starts_with(b"\x89MCAP0\r\n"))
}

#[test]
fn out_is_a_directory_for_every_command() {
    let dir = test_dir("out_dir");
    std::fs::write(
        dir.join("s.toml"),
        small_scenario("mcap = \"s.mcap\"\nsummary_json = \"summary.json\"\n"),
    )
    .unwrap();
    let mut commands: Vec<(Vec<&str>, &[&str])> = SHORTCUTS
        .iter()
        .map(|(args, files)| (args.to_vec(), *files))
        .collect();
    commands.push((vec!["run", "s.toml"], &["s.mcap", "summary.json"]));
    commands.push((
        vec![
            "schedule",
            "--frequency",
            "1",
            "--samples",
            "51",
            "--no-max-frequency",
            "--all",
        ],
        &["comparison.json"],
    ));
    for (i, (args, files)) in commands.iter().enumerate() {
        let out = format!("d{i}/sub");
        let o = pmc(&dir, &[&args[..], &["--out", &out]].concat());
        let text = stdout(&o);
        let mut want: Vec<String> = files.iter().map(|f| format!("{out}/{f}")).collect();
        want.sort();
        let got: Vec<String> = files_under(&dir)
            .into_iter()
            .filter(|f| f.starts_with(&format!("d{i}/")))
            .collect();
        assert_eq!(got, want, "{args:?}");
        // The table names what was written.
        let first = format!(
            "{out}/{}",
            if args[0] == "run" { "s.mcap" } else { files[0] }
        );
        assert!(text.contains(&first), "{args:?}: no {first} in\n{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_json_is_the_summary_with_version_and_limits_ok() {
    let dir = test_dir("json_schema");
    std::fs::write(dir.join("s.toml"), small_scenario("trace = false\n")).unwrap();
    let mut commands: Vec<Vec<&str>> = SHORTCUTS.iter().map(|(a, _)| a.to_vec()).collect();
    commands.push(vec!["run", "s.toml"]);
    let mut keys = Vec::new();
    for args in &commands {
        let j = json(&pmc(&dir, &[&args[..], &["--json"]].concat()));
        assert_eq!(j["version"], env!("CARGO_PKG_VERSION"), "{args:?}");
        assert_eq!(j["robot"], "PMC default (pmc assumptions)", "{args:?}");
        assert!(j["limits_ok"].is_boolean(), "{args:?}: {j}");
        assert!(j["outputs"].as_array().unwrap().is_empty(), "{args:?}");
        let section = match args[0] {
            "schedule" => Some("schedule"),
            "simulate" => Some("simulation"),
            "sweep" => Some("sweep"),
            _ => None,
        };
        if let Some(section) = section {
            assert!(j[section].is_object(), "{args:?}: no {section}");
        }
        let mut k: Vec<String> = j.as_object().unwrap().keys().cloned().collect();
        k.retain(|k| !["schedule", "simulation", "sweep"].contains(&k.as_str()));
        keys.push(k);
    }
    // One schema: the same top-level keys (but for the optional sections) everywhere.
    assert!(keys.windows(2).all(|w| w[0] == w[1]), "{keys:?}");
    // `schedule --all` prints its own object, with the version and the robot too.
    let j = json(&pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "1",
            "--samples",
            "51",
            "--no-max-frequency",
            "--all",
            "--json",
        ],
    ));
    assert_eq!(j["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(j["robot"], "PMC default (pmc assumptions)");
    assert_eq!(j["methods"].as_array().unwrap().len(), 6);
    // No shortcut writes a trace (or anything else) without --trace / --out.
    assert_eq!(files_under(&dir), ["s.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trace_file_is_written_exactly_there() {
    let dir = test_dir("trace_file");
    for (i, (args, _)) in SHORTCUTS.iter().enumerate() {
        let trace = format!("t{i}/deeper/{}.mcap", args[0]);
        let j = json(&pmc(
            &dir,
            &[args, &["--trace", &trace, "--json"][..]].concat(),
        ));
        assert_eq!(j["outputs"], serde_json::json!([trace]), "{args:?}");
        assert!(is_mcap(&dir.join(&trace)), "{args:?}");
    }
    let mut want: Vec<String> = SHORTCUTS
        .iter()
        .enumerate()
        .map(|(i, (args, _))| format!("t{i}/deeper/{}.mcap", args[0]))
        .collect();
    want.sort();
    assert_eq!(files_under(&dir), want);

    // `pmc run --trace FILE`: there instead of the scenario's output.dir/output.mcap (or even
    // with output.trace = false); the other outputs stay in output.dir.
    for (name, output) in [
        (
            "a.toml",
            "dir = \"o\"\nmcap = \"a.mcap\"\nsummary_json = \"a.json\"\n",
        ),
        (
            "b.toml",
            "dir = \"o\"\ntrace = false\nsummary_json = \"b.json\"\n",
        ),
    ] {
        std::fs::write(dir.join(name), small_scenario(output)).unwrap();
        let trace = format!("elsewhere/{name}.mcap");
        stdout(&pmc(&dir, &["run", name, "--trace", &trace]));
        assert!(is_mcap(&dir.join(&trace)), "{name}");
    }
    assert!(!dir.join("o/a.mcap").exists());
    assert!(dir.join("o/a.json").is_file() && dir.join("o/b.json").is_file());
    // --trace names one file: with several scenarios it is a usage error.
    let o = pmc(&dir, &["run", "a.toml", "b.toml", "--trace", "x.mcap"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--trace FILE takes one scenario"));
    assert!(!dir.join("x.mcap").exists());
    // --trace and --no-trace contradict each other.
    let o = pmc(
        &dir,
        &[
            "torques",
            "--frequency",
            "1",
            "--trace",
            "x.mcap",
            "--no-trace",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn no_trace_overrides_the_scenario() {
    let dir = test_dir("no_trace");
    std::fs::write(
        dir.join("s.toml"),
        small_scenario("dir = \"o\"\nmcap = \"s.mcap\"\nsummary_json = \"s.json\"\n"),
    )
    .unwrap();
    // The scenario asks for the trace; --no-trace leaves it out, and only it.
    let j = json(&pmc(&dir, &["run", "s.toml", "--no-trace", "--json"]));
    assert_eq!(j["outputs"], serde_json::json!(["o/s.json"]));
    assert_eq!(files_under(&dir), ["o/s.json", "s.toml"]);
    // Without it, the scenario's trace is written, named by output.mcap.
    stdout(&pmc(&dir, &["run", "s.toml"]));
    assert!(is_mcap(&dir.join("o/s.mcap")));
    // A shortcut takes --no-trace too (its default).
    stdout(&pmc(
        &dir,
        &["cycle", "--frequency", "1", "--samples", "51", "--no-trace"],
    ));
    assert_eq!(files_under(&dir), ["o/s.json", "o/s.mcap", "s.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_validates_without_running() {
    let dir = test_dir("check");
    std::fs::write(dir.join("good.toml"), small_scenario("dir = \"o\"\n")).unwrap();
    std::fs::write(
        dir.join("typo.toml"),
        "[trajectory]\nkind = \"adept\"\nfrequncy = 1\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("far.toml"),
        "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[trajectory.adept]\nwidth = 5.0\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("robot.toml"),
        "[robot]\nfile = \"no/such/robot.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 1\n",
    )
    .unwrap();
    let o = pmc(&dir, &["check", "good.toml"]);
    let text = stdout(&o);
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(
        text.starts_with(
            "good.toml: ok (robot PMC default (pmc assumptions); Adept cycle at 1 Hz, 51 samples"
        ) && text.contains("all reachable"),
        "{text}"
    );
    let files = [
        "good.toml",
        "typo.toml",
        "far.toml",
        "robot.toml",
        "missing.toml",
    ];
    let o = pmc(&dir, &[&["check"][..], &files].concat());
    assert_eq!(o.status.code(), Some(1));
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(out.lines().collect::<Vec<_>>().len(), 1, "{out}");
    assert!(out.starts_with("good.toml: ok"), "{out}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 4, "{err}");
    for (line, (file, needle)) in lines.iter().zip([
        ("typo.toml", "unknown field `frequncy`"),
        ("far.toml", "not reachable"),
        ("robot.toml", "no/such/robot.toml"),
        ("missing.toml", "missing.toml"),
    ]) {
        assert!(
            line.starts_with(&format!("error: {file}: ")) && line.contains(needle),
            "{line}"
        );
    }
    // Nothing is run, nothing written.
    assert_eq!(
        files_under(&dir),
        ["far.toml", "good.toml", "robot.toml", "typo.toml"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_takes_several_scenarios() {
    let dir = test_dir("run_several");
    std::fs::write(dir.join("a.toml"), small_scenario("mcap = \"a.mcap\"\n")).unwrap();
    std::fs::write(
        dir.join("b.toml"),
        small_scenario("mcap = \"b.mcap\"\n").replace("frequency = 1", "frequency = 2"),
    )
    .unwrap();
    std::fs::write(dir.join("bad.toml"), "[trajectory]\nkind = \"adept\"\n").unwrap();
    // Both run, in order: one JSON object per line.
    let o = pmc(&dir, &["run", "a.toml", "b.toml", "--json", "--out", "o"]);
    let text = stdout(&o);
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert_eq!(lines[0]["trajectory"]["source"], "Adept cycle at 1 Hz");
    assert_eq!(lines[1]["trajectory"]["source"], "Adept cycle at 2 Hz");
    assert_eq!(files_under(&dir.join("o")), ["a.mcap", "b.mcap"]);
    // A failing scenario in the middle: the others still run, its line is null, its error names
    // it, and the exit is 1.
    let o = pmc(&dir, &["run", "a.toml", "bad.toml", "b.toml", "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert_eq!(lines[1], "null");
    assert!(
        lines[0].starts_with('{') && lines[2].starts_with('{'),
        "{text}"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: bad.toml: "), "{err}");
    assert!(dir.join("out/a.mcap").is_file() && dir.join("out/b.mcap").is_file());
    // As tables: each under a line naming its scenario.
    let text = stdout(&pmc(&dir, &["run", "a.toml", "b.toml", "--no-trace"]));
    assert!(
        text.starts_with("scenario    a.toml\nrobot ")
            && text.contains("\n\nscenario    b.toml\nrobot "),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn completions_for_bash() {
    let dir = test_dir("completions");
    let text = stdout(&pmc(&dir, &["completions", "bash"]));
    assert!(
        text.len() > 1000 && text.contains("_pmc()") && text.contains("--no-trace"),
        "{}",
        &text[..text.len().min(500)]
    );
    for shell in ["zsh", "fish"] {
        assert!(!stdout(&pmc(&dir, &["completions", shell])).is_empty());
    }
    assert_eq!(pmc(&dir, &["completions", "tcsh"]).status.code(), Some(2));
    assert!(files_under(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A physical path through a parallel singularity, sampled so that no sample is on it: limb 1's
/// forearm swings through horizontal and back (the elbow fixed in its plane at 0.5 rad, the
/// forearm's angle `eps(t) = 0.01 + 0.1 sin(2 pi t)` rad, which is zero between samples). With
/// the condition bound raised far above every sample's condition number, only the sign change of
/// `det(d Psi / d x)` between two samples shows the crossing: the run is refused with a one-line
/// error naming the samples. Off the singularity (`eps(t) = 0.06 + 0.03 sin(2 pi t)`) the same
/// scenario runs.
#[test]
fn a_path_across_a_parallel_singularity_is_refused() {
    let dir = test_dir("singularity_crossing");
    let kin = pmc_kin::Kinematics::new(&pmc_kin::PmcParams::default());
    let samples = 41;
    let path = |offset: f64, swing: f64| {
        let mut text = String::from("t,x,y,z,phi\n");
        let mut worst = 0.0_f64;
        let mut sign_changes = 0;
        let mut last_det = None;
        for k in 0..samples {
            let t = k as f64 / (samples - 1) as f64;
            let eps = offset + swing * (2.0 * std::f64::consts::PI * t).sin();
            let (vt, other_a) = (0.5_f64, 0.35);
            let y = kin.r * vt.cos() + kin.l * eps.cos();
            let z = kin.r * vt.sin() + kin.l * eps.sin();
            let cfg = kin
                .configuration(&pmc_kin::Pose::new(other_a, y, z, 0.0))
                .expect("every sample reachable");
            worst = worst.max(kin.condition_number(&cfg));
            let det = kin.jacobian(&cfg).determinant();
            if last_det.is_some_and(|d: f64| d * det < 0.0) {
                sign_changes += 1;
            }
            last_det = Some(det);
            text.push_str(&format!("{t:e},{other_a:e},{y:e},{z:e},0\n"));
        }
        (text, worst, sign_changes)
    };
    let scenario = "[trajectory]\nkind = \"csv\"\npath = \"path.csv\"\n\
                    [dynamics]\nmax_condition = 1e7\nfrequency_limit = false\n\
                    [output]\ntrace = false\n";
    std::fs::write(dir.join("run.toml"), scenario).unwrap();
    let (crossing, worst, changes) = path(0.01, 0.1);
    assert!(worst < 1e6 && changes == 2, "{worst:e} {changes}");
    std::fs::write(dir.join("path.csv"), crossing).unwrap();
    let o = pmc(&dir, &["run", "run.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        err.contains("det(dPsi/dx) changes sign between samples")
            && err.contains("crosses a singularity")
            && err.lines().count() == 1,
        "{err}"
    );
    let (clear, worst, changes) = path(0.06, 0.03);
    assert!(worst < 1e6 && changes == 0, "{worst:e} {changes}");
    std::fs::write(dir.join("path.csv"), clear).unwrap();
    stdout(&pmc(&dir, &["run", "run.toml"]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The repository's `examples/NAME`.
fn example(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name)
        .display()
        .to_string()
}

#[test]
fn the_main_job_tells_the_story_and_strict_exits_3() {
    let dir = test_dir("story");
    let cycle = example("cycle.toml");
    let o = pmc(&dir, &["run", &cycle, "--no-trace"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let text = stdout(&o);
    let block = &text[text.find("in short").expect("an in-short block")..];
    for needle in [
        "Adept cycle at 4 Hz, cycle time 0.2500 s",
        "  as given  peak torque 128.5 % of the motors' 3.82 N m: over (within it up to 3.5",
        "  smooth    same cycle time: peak torque 75.0 % (cut 41.7 %); no re-timing goes below ",
        "  LQR       tracks it at 10000 Hz, torque clipped at the peak",
        "EXCEEDED: RMS torque",
        "  duty      over the rated RMS torque",
        "pmc schedule --frequency 4 --all",
    ] {
        assert!(block.contains(needle), "{needle}\n{block}");
    }
    // Peak torque and speed hold, as the JSON says.
    assert!(
        block.contains("held: peak torque") && block.contains("speed"),
        "{block}"
    );
    let j: serde_json::Value = serde_json::from_str(&stdout(&pmc(
        &dir,
        &["run", &cycle, "--no-trace", "--json"],
    )))
    .unwrap();
    assert_eq!(j["limits_ok"], false);
    assert!(j["simulation"]["violations"]
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v["limit"] == "rms_torque"));
    // Under --strict a completed run over a limit exits 3, not 1.
    let o = pmc(&dir, &["run", &cycle, "--no-trace", "--strict"]);
    assert_eq!(o.status.code(), Some(3), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("limits exceeded (strict)"));
    // simulate.toml runs within every limit, and says so.
    let o = pmc(
        &dir,
        &["run", &example("simulate.toml"), "--no-trace", "--strict"],
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let text = stdout(&o);
    assert!(
        !text.contains("EXCEEDED") && text.contains("  limits    held: peak torque"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_json_stdout_errors_and_negative_values() {
    let dir = test_dir("check_json");
    let o = pmc(
        &dir,
        &["check", "--json", &example("cycle.toml"), "missing.toml"],
    );
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["ok"], true);
    assert_eq!(lines[0]["trajectory"]["cycle_time_s"], 0.25);
    assert_eq!(lines[1]["ok"], false);
    assert!(lines[1]["error"].as_str().unwrap().contains("missing.toml"));
    // A negative value after a flag is a value, refused by the range check, not a flag.
    let o = pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "1",
            "--method",
            "smooth",
            "--no-max-frequency",
            "--torque-rate-limit",
            "-5",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("torque_rate_limit = -5 must be positive"),
        "{err}"
    );
    // A full disk on stdout is an error, not a silent success.
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_pmc"))
            .args(["cycle", "--frequency", "1", "--json"])
            .current_dir(&dir)
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("stdout") && err.contains("No space left"),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn schedule_all_refuses_a_comparison_json_that_is_not_a_file() {
    // `--all`'s comparison.json is under the rule of every output: a directory in its place is
    // refused before anything is computed, and nothing is written.
    let dir = test_dir("all_outpath");
    std::fs::create_dir_all(dir.join("o/comparison.json")).unwrap();
    let o = pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "1",
            "--samples",
            "51",
            "--no-max-frequency",
            "--all",
            "--out",
            "o",
        ],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("comparison.json") && err.contains("not a regular file"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(dir.join("o/comparison.json").is_dir());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pmc schedule --method smooth --objective rms_torque`: the lowest RMS torque at the cycle time,
/// every motor within its peak torque; the summary names the objective, the motors run within
/// their rating at 3 Hz (over it unscheduled), and the scheduled search's RMS-torque frequency
/// is at least 3.1 Hz against 2.78 Hz unscheduled. `--objective` with another method is refused.
#[test]
fn schedule_with_the_rms_objective() {
    let dir = test_dir("rms_objective");
    let o = pmc(
        &dir,
        &[
            "schedule",
            "--frequency",
            "3",
            "--samples",
            "401",
            "--method",
            "smooth",
            "--objective",
            "rms_torque",
            "--json",
        ],
    );
    let j = json(&o)["schedule"].clone();
    assert_eq!(j["objective"], "rms_torque");
    let (before, after) = (
        j["rms_torque_ratio_before"].as_f64().unwrap(),
        j["rms_torque_ratio_after"].as_f64().unwrap(),
    );
    assert!(before > 1.0 && after < 1.0, "{before} -> {after}");
    assert!(j["peak_torque_ratio_after"].as_f64().unwrap() <= 1.0);
    let rms_hz = |k: &str| j[k]["rms_torque_hz"].as_f64().unwrap();
    let (plain, scheduled) = (
        rms_hz("max_frequency_per_limit_before"),
        rms_hz("max_frequency_per_limit_after"),
    );
    assert!(scheduled >= 3.1 && plain < 2.8, "{plain} -> {scheduled}");
    let o = pmc(
        &dir,
        &["schedule", "--frequency", "3", "--objective", "rms_torque"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("smooth.objective = rms_torque"), "{err}");
}
