//! The `pmc` binary end to end: `pmc torques` (JSON and table), `pmc schedule` (JSON, CSV in and
//! out), `pmc simulate`, `pmc sweep`, where `pmc run` writes its outputs, and one-line errors.
//! Every run is short: few samples, 1 cycle, 2 kHz.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmc-cli-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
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
    assert!(dir.join("o/trace.mcap").is_file());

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
        "wrote       out/trace.mcap",
    ] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
    assert!(!text.contains("peak accel"), "{text}");
    assert!(dir.join("out/trace.mcap").is_file());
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
    let j = json(&pmc(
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
    let (t0, t1) = (
        j["cycle_time"].as_f64().unwrap(),
        j["scheduled_cycle_time"].as_f64().unwrap(),
    );
    assert!(
        (t0 - 1.0).abs() < 1e-12 && (t0 - t1).abs() < 1e-12,
        "{t0} vs {t1}"
    );
    let (before, after) = (
        four_numbers(&j, "peak_torque_before"),
        four_numbers(&j, "peak_torque_after"),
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
        j["max_frequency_before"].as_f64().unwrap(),
        j["max_frequency_after"].as_f64().unwrap(),
    );
    assert!(fb > 1.0 && fa > 1.0 && fa < 20.0, "{fb} {fa}");
    // Per limit: `auto` raises the peak-torque limit; the thermal one binds before and after.
    let peak = |k: &str| j[k]["peak_torque_frequency"].as_f64().unwrap();
    assert!(
        peak("max_frequency_per_limit_after") > peak("max_frequency_per_limit_before"),
        "{j}"
    );
    assert_eq!(j["max_frequency_limited_by_before"], "RMS torque");
    assert_eq!(j["max_frequency_limited_by_after"], "RMS torque");
    assert_eq!(j["method"], "auto");
    assert_eq!(j["optimal_grid_bound"], serde_json::Value::Null);
    // Nothing written unless asked.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);

    let j = json(&pmc(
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
    let bound = j["optimal_grid_bound"].as_f64().unwrap();
    let ratio = j["peak_torque_ratio_after"].as_f64().unwrap();
    assert!(
        (ratio / bound - 1.0).abs() < 0.02 && j["regions"].as_array().unwrap().is_empty(),
        "{ratio} vs {bound}"
    );
    assert_eq!(j["max_frequency_after"], serde_json::Value::Null);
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
            "scheduled.csv",
            "--json",
        ],
    );
    let j = json(&o);
    assert_eq!(j["frequency"], serde_json::Value::Null);
    assert_eq!(j["max_frequency_before"], serde_json::Value::Null);
    assert_eq!(j["max_frequency_after"], serde_json::Value::Null);
    assert_eq!(j["regions"].as_array().unwrap().len(), 4);
    assert!((j["cycle_time"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    let back = pmc_kin::CartesianTrajectory::from_csv_file(dir.join("scheduled.csv")).unwrap();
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
            "s2.csv",
        ],
    ));
    assert!(
        text.contains("schedule    method auto")
            && text.contains("wrote       s2.csv")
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
    let j = json(&pmc(&dir, &args));
    let tau = four_numbers(&j, "max_torque");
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
            j["sample_rate"].as_f64()
        ),
        (Some("lqr"), Some(1), Some(2000.0))
    );
    assert_eq!(j["feed_forward"], true);
    assert!(dir.join("o/trace.mcap").is_file());

    let args = [
        "simulate",
        "--frequency",
        "1",
        "--controller",
        "pid",
        "--schedule",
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
        "wrote       out/trace.mcap",
    ] {
        assert!(text.contains(needle), "no {needle:?} in\n{text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sweep_writes_its_files() {
    let dir = test_dir("sweep");
    let args = [
        "sweep",
        "--frequencies",
        "1:2:1",
        "--schedule",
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
    let j = json(&pmc(&dir, &args));
    assert_eq!(j["frequencies"], serde_json::json!([1.0, 2.0]));
    let points = j["points"].as_array().unwrap();
    assert_eq!(points.len(), 8);
    assert!(
        points
            .iter()
            .all(|p| p["error"].is_null()
                && p["summary"]["max_torque"].as_array().unwrap().len() == 4)
    );
    assert_eq!(points[1]["config"], "PID + VS");
    let csv = std::fs::read_to_string(dir.join("o/sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/sweep.json")).unwrap()).unwrap();
    assert_eq!(saved["points"], j["points"]);
    assert!(!dir.join("o/trace.mcap").exists());

    // Without --out: the table, sweep.json into out/, no CSV; no progress bar when stderr is not a terminal.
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
        text.contains("max torque, worst motor (N m)")
            && text.contains("wrote       out/sweep.json"),
        "{text}"
    );
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(dir.join("out/sweep.json").is_file() && !dir.join("out/sweep.csv").exists());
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
            "error: simulation diverged at t = ",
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
        err.contains("(psi = [") && err.contains("psi_d = ") && err.contains("motor-angle error"),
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
    assert!(dir.join("o3/trace.mcap").is_file());
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["limits_ok"], false);
    assert_eq!(j["dynamics"]["limits_ok"], false);
    let v = j["dynamics"]["violations"].as_array().unwrap();
    assert_eq!(v.len(), 3, "{v:?}");
    assert!(v.iter().all(|x| x["limit"] == "rms_torque"), "{v:?}");
    assert_eq!(v[0]["motor"], 2);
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
        "--schedule",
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
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (&j["saturate"], &j["limits_ok"]),
        (&serde_json::json!(false), &serde_json::json!(false))
    );
    let v = j["violations"].as_array().unwrap();
    let has =
        |limit: &str, motor: u64| v.iter().any(|x| x["limit"] == limit && x["motor"] == motor);
    assert!(
        has("peak_torque", 2) && has("speed", 2) && has("rms_torque", 2),
        "{v:?}"
    );
    // The worst violation is named first, with its motor and limit.
    let first = &v[0];
    let ids = ["1L", "1R", "2L", "2R"];
    let name = ids[first["motor"].as_u64().unwrap() as usize];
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
            "--schedule",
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
