//! The `pmc` binary end to end: `pmc torques` (JSON and table), where `pmc run` writes its
//! outputs, and one-line errors.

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
    Command::new(env!("CARGO_BIN_EXE_pmc")).args(args).current_dir(cwd).output().expect("run pmc")
}

fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "pmc failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn torques_json(cwd: &Path, extra: &[&str]) -> serde_json::Value {
    let args = [&["torques", "--frequency", "3", "--samples", "401", "--out", "o", "--json"], extra].concat();
    serde_json::from_str(&stdout(&pmc(cwd, &args))).unwrap()
}

#[test]
fn torques_json_has_per_motor_arrays_and_the_frequency_limit() {
    let dir = test_dir("torques_json");
    let json = torques_json(&dir, &[]);
    let d = &json["dynamics"];
    assert_eq!(d["motors"], serde_json::json!(["psi_1L", "psi_1R", "psi_2L", "psi_2R"]));
    for key in ["peak_torque_nm", "peak_torque_t_s", "rms_torque_nm", "peak_torque_ratio", "rms_torque_ratio", "peak_speed_rad_s", "speed_ratio"] {
        let a = d[key].as_array().unwrap_or_else(|| panic!("dynamics.{key} is not an array: {d}"));
        assert!(a.len() == 4 && a.iter().all(|v| v.as_f64().is_some_and(f64::is_finite)), "dynamics.{key} = {a:?}");
    }
    assert!(d["peak_torque_nm"].as_array().unwrap().iter().all(|v| v.as_f64().unwrap() > 0.0));
    assert_eq!(d["options"]["coulomb"], false);
    let l = &d["frequency_limit"];
    let (ft, fs) = (l["peak_torque_hz"].as_f64().unwrap(), l["speed_hz"].as_f64().unwrap());
    assert!(ft > 3.0 && ft < 20.0 && fs > 3.0 && fs < 20.0, "{l}");
    assert_eq!(l["f_max_hz"], 20.0);
    assert!(d["motors"].as_array().unwrap().contains(&l["first_motor"]), "{l}");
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
    let text = stdout(&pmc(&dir, &["torques", "--frequency", "2", "--samples", "201"]));
    for needle in ["peak torque", "of rated", "psi_2R", "hardest     motor ", "motors run out of peak torque at ", "speed limit at ", "wrote       out/trace.mcap"] {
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
    std::fs::write(dir.join("robot.toml"), pmc_kin::PmcParams::default().to_toml_string()).unwrap();
    let text = "[robot]\nfile = \"../robot.toml\"\n[trajectory]\nkind = \"adept\"\nfrequency = 1\nsamples = 51\n\
                [dynamics]\nfrequency_limit = false\n[output]\ndir = \"results\"\n";
    std::fs::write(scenarios.join("s.toml"), text).unwrap();
    let out = stdout(&pmc(&dir, &["run", "scenarios/s.toml"]));
    assert!(out.contains("results/trace.mcap") && !out.contains("\nfrequency "), "{out}");
    assert!(dir.join("results/trace.mcap").is_file());
    assert!(!scenarios.join("results").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_are_one_line() {
    let dir = test_dir("errors");
    std::fs::write(dir.join("bad.toml"), "[trajectory]\nkind = \"adept\"\nfrequency = 1\n[dynamics]\nf_maks = 5\n").unwrap();
    for (args, needle) in [
        (&["run", "bad.toml"][..], "bad.toml: line 5 (f_maks = 5): unknown field `f_maks`"),
        (&["torques", "--frequency", "-1"][..], "pmc torques: trajectory.frequency = -1"),
    ] {
        let o = pmc(&dir, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle) && err.trim().lines().count() == 1 && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!dir.join("out").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
