//! Design studies (`pmc study`, `pmc_cli::study`): bad specs are named, a failed point records
//! its error while the others complete, a point's metrics are those of the single run
//! (`pmc schedule --json`, `pmc simulate --json`) on the same design, a rerun skips every point
//! and gives the same table, and a run killed midway (SIGKILL) resumes to the table of an
//! uninterrupted run.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use pmc_cli::study::{Status, Study};
use pmc_cli::Scenario;

fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmc-study-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

/// A study scenario: the Adept cycle at 3 Hz, scheduled by `auto`, with `study` appended; the
/// catalogue is the shipped one.
fn scenario(study: &str) -> Result<Scenario, String> {
    let text = format!(
        "[trajectory]\nkind = \"adept\"\nfrequency = 3.0\n[schedule]\nmethod = \"auto\"\n[study]\nmotors = \"catalogue/motors.toml\"\n{study}"
    );
    let s = Scenario::from_toml_str(&text, "s.toml", &examples()).map_err(|e| e.to_string())?;
    Study::new(&s, "s.toml").map_err(|e| e.to_string())?;
    Ok(s)
}

fn err(study: &str) -> String {
    scenario(study).unwrap_err()
}

#[test]
fn bad_study_specs_are_named() {
    let e = err("[study.parameters]\n\"geometry.gear_raito\" = [10, 20]\n");
    assert!(
        e.contains(
            "study.parameters.\"geometry.gear_raito\": unknown key `gear_raito` in `geometry`"
        ) && e.contains("gear_ratio"),
        "{e}"
    );
    let e = err("[study.parameters]\n\"limb.arm.mas\" = [1]\n");
    assert!(e.contains("unknown key `mas` in `limb.arm`"), "{e}");
    let e = err("[study.parameters]\n\"limb.3.arm.mass\" = [1]\n");
    assert!(e.contains("`limb` has 2 entries, `3` is not 1 to 2"), "{e}");
    let e = err("[study.parameters]\n\"geometry\" = [1]\n");
    assert!(e.contains("not a number of the robot"), "{e}");
    let e = err("[study.parameters]\n\"payload.mass\" = { min = 0.5, max = 0.1, count = 3 }\n");
    assert!(
        e.contains("\"payload.mass\": an empty range, max = 0.1 < min = 0.5"),
        "{e}"
    );
    let e = err("[study.parameters]\n\"payload.mass\" = []\n");
    assert!(e.contains("\"payload.mass\": an empty list"), "{e}");
    let e = err("[study.parameters]\nmotor = [\"400W\", \"5kW\"]\n");
    assert!(
        e.contains("motor `5kW` is not in the catalogue")
            && e.contains("its motors: 1kW, 200W, 400W, 750W"),
        "{e}"
    );
    let e = err("[study.parameters]\nmethod = [\"fastest\"]\n");
    assert!(e.contains("method `fastest`: not a schedule method"), "{e}");
    let e = err("[study.parameters]\nfrequency = [3, 2000]\n");
    assert!(e.contains("\"frequency\": frequency 2000"), "{e}");
    let e =
        err("sampling = \"latin\"\n[study.parameters]\n\"payload.mass\" = { min = 0, max = 1 }\n");
    assert!(e.contains("study.samples: missing"), "{e}");
    let e = err("sampling = \"halton\"\n[study.parameters]\n");
    assert!(e.contains("line 8") && e.contains("halton"), "{e}");
    let e = err("sampling = \"sobol\"\nsamples = 70000\n[study.parameters]\n\"payload.mass\" = { min = 0, max = 1 }\n");
    assert!(e.contains("sobol draws at most 65536 points"), "{e}");
    let e = err("[study.parameters]\n");
    assert!(e.contains("study.parameters: empty"), "{e}");
    let e = err("[study.parameters]\n\"payload.mass\" = { min = 0, max = 1, count = 1e9 }\n");
    assert!(e.contains("count"), "{e}");
}

#[test]
fn points_are_drawn_as_specified() {
    let s = scenario("[study.parameters]\n\"geometry.gear_ratio\" = { min = 8, max = 40, count = 5 }\nmotor = [\"200W\", \"400W\"]\n").unwrap();
    let study = Study::new(&s, "s").unwrap();
    assert_eq!(study.points.len(), 10);
    // The first key varies slowest.
    let first: Vec<String> = study.points[..3]
        .iter()
        .map(|p| format!("{:?}", p))
        .collect();
    assert!(
        first[0].contains("8.0") && first[0].contains("200W"),
        "{first:?}"
    );
    assert!(
        first[1].contains("8.0") && first[1].contains("400W"),
        "{first:?}"
    );
    assert!(first[2].contains("16.0"), "{first:?}");
    let s = scenario("sampling = \"latin\"\nsamples = 12\nseed = 3\n[study.parameters]\n\"payload.mass\" = { min = 0, max = 0.6 }\n").unwrap();
    let study = Study::new(&s, "s").unwrap();
    let mut strata: Vec<usize> = study
        .points
        .iter()
        .map(|p| match p[0] {
            pmc_cli::study::Value::Number(x) => (x / 0.6 * 12.0) as usize,
            _ => panic!(),
        })
        .collect();
    strata.sort();
    assert_eq!(strata, (0..12).collect::<Vec<_>>());
    // Sobol: 16 points, one in each sixteenth of both ranges; the same seed, the same points.
    let text = "sampling = \"sobol\"\nsamples = 16\nseed = 3\n[study.parameters]\n\"payload.mass\" = { min = 0, max = 0.6 }\n\"geometry.gear_ratio\" = { min = 8, max = 40 }\n";
    let study = Study::new(&scenario(text).unwrap(), "s").unwrap();
    for (d, (lo, hi)) in [(0, (8.0, 40.0)), (1, (0.0, 0.6))] {
        let mut strata: Vec<usize> = study
            .points
            .iter()
            .map(|p| match p[d] {
                pmc_cli::study::Value::Number(x) => ((x - lo) / (hi - lo) * 16.0) as usize,
                _ => panic!(),
            })
            .collect();
        strata.sort();
        assert_eq!(strata, (0..16).collect::<Vec<_>>(), "parameter {d}");
    }
    let again = Study::new(&scenario(text).unwrap(), "s").unwrap();
    assert_eq!(study.points, again.points);
}

/// The point's robot with its parameters set, written as a robot file.
fn write_robot(study: &Study, point: usize, dir: &Path) -> PathBuf {
    let (_, robot) = study.scenario_of(&study.points[point]).unwrap();
    let path = dir.join(format!("robot{point}.toml"));
    std::fs::write(&path, robot.to_toml_string()).unwrap();
    path
}

fn json(out: std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn close(a: f64, b: &serde_json::Value) -> bool {
    let b = b.as_f64().unwrap();
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

#[test]
fn point_metrics_equal_the_single_runs() {
    let dir = test_dir("single");
    let s = scenario(
        "[study.parameters]\n\"geometry.gear_ratio\" = [16]\nmotor = [\"750W\"]\n\"limb.arm.mass\" = [0.6]\ncontroller = [\"none\", \"lqr\"]\nfrequency = [4.0]\n",
    )
    .unwrap();
    let study = Study::new(&s, "s").unwrap();
    let ran =
        pmc_cli::study::run(&study, &Default::default(), &pmc_cli::pipeline::NoProgress).unwrap();
    let robot = write_robot(&study, 0, &dir);
    let pmc = env!("CARGO_BIN_EXE_pmc");
    let schedule = json(
        Command::new(pmc)
            .args([
                "schedule",
                "--frequency",
                "4",
                "--method",
                "auto",
                "--json",
                "--robot",
            ])
            .arg(&robot)
            .output()
            .unwrap(),
    );
    let m = ran.records[0].metrics.as_ref().unwrap();
    let sch = &schedule["schedule"];
    assert!(close(
        m.max_frequency_scheduled_hz.unwrap(),
        &sch["max_frequency_after_hz"]
    ));
    assert!(close(
        m.max_frequency_unscheduled_hz.unwrap(),
        &sch["max_frequency_before_hz"]
    ));
    assert!(close(
        m.limit_scheduled_hz[2].unwrap(),
        &sch["max_frequency_per_limit_after"]["rms_torque_hz"]
    ));
    for i in 0..4 {
        assert!(close(
            m.peak_torque_nm[i],
            &schedule["dynamics"]["peak_torque_nm"][i]
        ));
        assert!(close(
            m.rms_torque_nm[i],
            &schedule["dynamics"]["rms_torque_nm"][i]
        ));
        assert!(close(
            m.peak_speed_rad_s[i],
            &schedule["dynamics"]["peak_speed_rad_s"][i]
        ));
    }
    assert!(close(m.worst_condition, &schedule["condition"]["worst"]));
    assert_eq!(m.tracking_error_max_mm, None);
    let sim = json(
        Command::new(pmc)
            .args([
                "simulate",
                "--frequency",
                "4",
                "--method",
                "auto",
                "--controller",
                "lqr",
                "--json",
                "--robot",
            ])
            .arg(&robot)
            .output()
            .unwrap(),
    );
    let m = ran.records[1].metrics.as_ref().unwrap();
    let summary = &sim["simulation"];
    assert!(close(
        m.tracking_error_max_mm.unwrap(),
        &summary["tracking_error"]["position_max_mm"]
    ));
    assert!(close(
        m.tracking_error_rms_mm.unwrap(),
        &summary["tracking_error"]["position_rms_mm"]
    ));
    let max_torque = summary["max_torque_nm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(m.max_applied_torque_nm, Some(max_torque));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_failed_point_records_its_error_and_the_others_complete() {
    let s = scenario("[study.parameters]\n\"geometry.l\" = [0.45, 0.12, 0.5]\n").unwrap();
    let study = Study::new(&s, "s").unwrap();
    let ran =
        pmc_cli::study::run(&study, &Default::default(), &pmc_cli::pipeline::NoProgress).unwrap();
    let status: Vec<Status> = ran.records.iter().map(|r| r.status).collect();
    assert_eq!(status, [Status::Ok, Status::Failed, Status::Ok]);
    let e = ran.records[1].error.as_deref().unwrap();
    assert!(e.contains("not reachable"), "{e}");
    assert!(ran.records[1].metrics.is_none());
    let table = pmc_cli::study::table::Table::new(&study, &ran.records).to_csv();
    let row = table.lines().nth(2).unwrap();
    assert!(
        row.starts_with("1,0.12,failed,\"trajectory is not reachable"),
        "{row}"
    );
}

#[test]
fn auto_placement_places_each_design_and_names_those_it_cannot() {
    let run = |study: &Study| {
        pmc_cli::study::run(study, &Default::default(), &pmc_cli::pipeline::NoProgress).unwrap()
    };
    // Drive axes raised by 0.35 m: the scenario's cycle is out of reach, a placed one is not.
    let params = "[study.parameters]\n\"limb.axis_height\" = [0.0, 0.35]\n";
    let own = Study::new(&scenario(params).unwrap(), "s").unwrap();
    let auto_text = format!("placement = \"auto\"\n{params}");
    let auto = Study::new(&scenario(&auto_text).unwrap(), "s").unwrap();
    let (own_ran, auto_ran) = (run(&own), run(&auto));
    assert_eq!(own_ran.records[1].status, Status::Failed);
    assert!(auto_ran.records.iter().all(|r| r.status == Status::Ok));
    let m: Vec<_> = auto_ran
        .records
        .iter()
        .map(|r| r.metrics.clone().unwrap())
        .collect();
    let own_m = own_ran.records[0].metrics.as_ref().unwrap();
    assert!(own_m.placement_m.is_none());
    assert!(m[0].worst_condition <= own_m.worst_condition, "{m:?}");
    // The raised robot's placement is the other's, raised by the same 0.35 m.
    let (c0, c1) = (m[0].placement_m.unwrap(), m[1].placement_m.unwrap());
    assert!(
        (c1[0] - c0[0]).abs() < 1e-9 && (c1[1] - c0[1]).abs() < 1e-9,
        "{c0:?} {c1:?}"
    );
    assert!((c1[2] - c0[2] - 0.35).abs() < 1e-9, "{c0:?} {c1:?}");
    assert!((m[1].worst_condition - m[0].worst_condition).abs() < 1e-6 * m[0].worst_condition);
    // Another key than the scenario placement's, and the table has the centre.
    assert_ne!(auto_ran.records[0].key, own_ran.records[0].key);
    let table = pmc_cli::study::table::Table::new(&auto, &auto_ran.records).to_csv();
    let header: Vec<&str> = table.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header[1..7],
        [
            "limb.axis_height",
            "status",
            "error",
            "placement_x_m",
            "placement_y_m",
            "placement_z_m"
        ]
    );
    let row: Vec<&str> = table.lines().nth(2).unwrap().split(',').collect();
    assert_eq!(row[6].parse::<f64>().unwrap(), c1[2]);
    // A cycle 3 m across fits nowhere: each point records why, and the study completes.
    let text = format!(
        "[trajectory]\nkind = \"adept\"\nfrequency = 3.0\n[trajectory.adept]\nwidth = 3.0\n[study]\n{auto_text}"
    );
    let wide = Scenario::from_toml_str(&text, "s.toml", &examples()).unwrap();
    let ran = run(&Study::new(&wide, "s").unwrap());
    for r in &ran.records {
        let e = r.error.as_deref().unwrap_or("");
        assert!(
            r.status == Status::Failed && e.contains("no placement of the cycle within"),
            "{e}"
        );
    }
}

#[test]
fn one_calls_stop_does_not_stop_another() {
    use pmc_kin::interrupt::Token;
    let text = "[study.parameters]\n\"geometry.gear_ratio\" = { min = 8, max = 40, count = 6 }\n";
    let study = Study::new(&scenario(text).unwrap(), "s").unwrap();
    let options = pmc_cli::study::RunOptions {
        threads: 1,
        store: None,
    };
    let run = |token: &Token| {
        token.scope(|| pmc_cli::study::run(&study, &options, &pmc_cli::pipeline::NoProgress))
    };
    let (a, b) = (Token::new(), Token::new());
    let (ra, rb) = std::thread::scope(|scope| {
        let ha = scope.spawn(|| run(&a));
        let hb = scope.spawn(|| run(&b));
        std::thread::sleep(Duration::from_millis(300));
        a.request();
        (ha.join().unwrap(), hb.join().unwrap())
    });
    assert!(matches!(ra, Err(pmc_cli::CliError::Interrupted)), "{ra:?}");
    let rb = rb.unwrap();
    assert_eq!(rb.computed, 6);
    assert!(rb.records.iter().all(|r| r.status == Status::Ok));
    // A stopped token stays stopped: the next call under it stops at once.
    assert!(matches!(run(&a), Err(pmc_cli::CliError::Interrupted)));
}

/// A 24-point study file in `dir` (the shipped catalogue copied beside it).
fn study_file(dir: &Path) -> PathBuf {
    std::fs::copy(
        examples().join("catalogue/motors.toml"),
        dir.join("motors.toml"),
    )
    .unwrap();
    let path = dir.join("small.toml");
    std::fs::write(
        &path,
        "[trajectory]\nkind = \"adept\"\nfrequency = 3.0\n[schedule]\nmethod = \"auto\"\n[study]\nmotors = \"motors.toml\"\n\
         [study.parameters]\n\"geometry.gear_ratio\" = { min = 8, max = 40, count = 8 }\nmotor = [\"200W\", \"400W\", \"750W\"]\n",
    )
    .unwrap();
    path
}

fn pmc_study(file: &Path, store: &Path, table: &Path, threads: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_pmc"));
    c.arg("study")
        .arg(file)
        .arg("--store")
        .arg(store)
        .arg("--table")
        .arg(table)
        .args(["--threads", threads]);
    c
}

fn records(store: &Path) -> usize {
    std::fs::read_dir(store.join("points")).map_or(0, |d| {
        d.flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
            .count()
    })
}

#[test]
fn rerun_skips_every_point_and_a_killed_run_resumes_to_the_same_table() {
    let dir = test_dir("resume");
    let file = study_file(&dir);
    let (store_a, table_a) = (dir.join("a.store"), dir.join("a.csv"));
    let out = pmc_study(&file, &store_a, &table_a, "2").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("24 points (0 failed), 24 computed"), "{text}");
    let first = std::fs::read_to_string(&table_a).unwrap();
    assert_eq!(first.lines().count(), 25);
    // The rerun computes nothing and writes the same table.
    let out = pmc_study(&file, &store_a, &table_a, "2").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("0 computed") && text.contains("24 from the store"),
        "{text}"
    );
    assert_eq!(std::fs::read_to_string(&table_a).unwrap(), first);

    // Killed (SIGKILL) once a few points are in, then resumed.
    let (store_b, table_b) = (dir.join("b.store"), dir.join("b.csv"));
    let mut child = pmc_study(&file, &store_b, &table_b, "1").spawn().unwrap();
    let start = Instant::now();
    while records(&store_b) < 3 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = records(&store_b);
    assert!((3..24).contains(&kept), "{kept} records when killed");
    assert!(!table_b.exists());
    let out = pmc_study(&file, &store_b, &table_b, "2").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("{} computed", 24 - kept)),
        "{kept}: {text}"
    );
    assert_eq!(std::fs::read_to_string(&table_b).unwrap(), first);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_keeps_the_finished_points_and_says_how_to_resume() {
    let dir = test_dir("sigint");
    let file = study_file(&dir);
    let store = dir.join("s.store");
    let child = pmc_study(&file, &store, &dir.join("t.csv"), "1")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while records(&store) < 2 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let e = String::from_utf8_lossy(&out.stderr);
    let kept = records(&store);
    assert!((2..24).contains(&kept), "{kept}");
    assert!(
        e.contains(&format!("study: {kept} points are in")) && e.contains("run it again to resume"),
        "{e}"
    );
    assert!(!dir.join("t.csv").exists());
    let stray = std::fs::read_dir(store.join("points"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .count();
    assert_eq!(stray, 0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_second_run_on_a_locked_store_is_refused() {
    let dir = test_dir("lock");
    let file = study_file(&dir);
    let store = dir.join("s.store");
    let _held = pmc_cli::study::Store::open(&store).unwrap();
    let out = pmc_study(&file, &store, &dir.join("t.csv"), "1")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("in use by another run"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_shipped_study_parses() {
    let s = Scenario::from_file(examples().join("study.toml")).unwrap();
    let study = Study::new(&s, "study.toml").unwrap();
    assert_eq!(study.points.len(), 81);
    let keys: Vec<&str> = study.parameters.iter().map(|p| p.key.as_str()).collect();
    assert_eq!(keys, ["geometry.gear_ratio", "motor", "payload.mass"]);
}

#[test]
fn pmc_run_runs_a_study_scenario_without_its_study() {
    let dir = test_dir("run");
    let out = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(["run", "--no-trace", "--out"])
        .arg(&dir)
        .arg(examples().join("study.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("its [study] is run by `pmc study`"), "{e}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("auto"));
    std::fs::remove_dir_all(&dir).ok();
}
