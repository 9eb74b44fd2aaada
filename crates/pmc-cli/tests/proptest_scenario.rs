//! Property tests of the scenario parser `Scenario::from_toml_str` ("no panic
//! reachable from input"), on arbitrary text and on a valid scenario with every section, with
//! random values put in random places: `Ok` with only finite numbers (and a scenario that
//! serialises), or a typed error; never a panic.
//!
//! 10,000 cases each; about 10 s together in release mode on 2 cores.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::Config;

use pmc_cli::Scenario;

fn config() -> Config {
    Config {
        cases: 10_000,
        failure_persistence: None,
        ..Config::default()
    }
}

/// A scenario with every section and most keys (the example's, a sweep, a CSV-free robot).
const FULL: &str = r#"
[trajectory]
kind = "adept"
frequency = 2.0
samples = 101
[trajectory.adept]
width = 0.25
height = 0.02
overlap = 0.4
[dynamics]
coulomb = true
coulomb_smoothing = 0.05
external_wrench = { force = [0.0, 0.0, -10.0], moment = [0.0, 0.0, 0.0] }
frequency_limit = true
f_max = 20.0
[schedule]
method = "table1"
table1 = [[0.15, 0.5, 0.15], [0.85, 0.5, 0.15]]
sample_rate = 1000.0
[schedule.smooth]
knots = 64
torque_rate_limit = 100.0
[controller]
kind = "lqr"
sample_rate = 4000.0
[controller.lqr]
q_p = 10000.0
q_v = 11.0
r = 0.62
[controller.observer]
speed_factor = 5.0
max_fraction = 0.1
poles = [-100.0, -120.0]
[controller.pid]
bandwidth_hz = 30.0
[simulation]
cycles = 2
substeps = 2
encoder_counts = 4096
initial_error = [0.001, 0.0, 0.0, 0.0]
max_tracking_error = 0.5
[sweep]
frequencies = [1.0, 2.0, 3.0]
schedule = "auto"
[output]
dir = "out"
summary_json = "summary.json"
trajectory_csv = "t.csv"
decimate = 10
sweep_csv = "sweep.csv"
"#;

fn parse(text: &str) -> Option<Scenario> {
    Scenario::from_toml_str(text, "s.toml", Path::new("base")).ok()
}

fn floats_of(v: &toml::Value, out: &mut Vec<f64>) {
    match v {
        toml::Value::Float(f) => out.push(*f),
        toml::Value::Array(a) => a.iter().for_each(|x| floats_of(x, out)),
        toml::Value::Table(t) => t.values().for_each(|x| floats_of(x, out)),
        _ => {}
    }
}

fn check(text: &str) -> Result<(), TestCaseError> {
    if let Some(s) = parse(text) {
        let again = s.to_toml_string();
        prop_assert!(again.is_ok(), "{again:?}");
        let v: toml::Value = toml::from_str(&again.unwrap()).expect("its own TOML parses");
        let mut all = Vec::new();
        floats_of(&v, &mut all);
        prop_assert!(
            all.iter().all(|f| f.is_finite()),
            "non-finite value in Ok: {v}"
        );
    }
    Ok(())
}

fn hostile_value() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        any::<f64>().prop_map(toml::Value::Float),
        prop::sample::select(vec![
            0.0,
            -0.0,
            1e9,
            1e300,
            -1e300,
            f64::MAX,
            1e-300,
            5e-324,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ])
        .prop_map(toml::Value::Float),
        any::<i64>().prop_map(toml::Value::Integer),
        prop::sample::select(vec![0i64, 1, -1, 1_000_000_000, i64::MAX, i64::MIN])
            .prop_map(toml::Value::Integer),
        any::<bool>().prop_map(toml::Value::Boolean),
        prop::sample::select(vec![
            "",
            "none",
            "auto",
            "smooth",
            "optimal",
            "pid",
            "csv",
            "1:4:0.25",
            "1:1e9:1e-9",
            "1:2",
            "a/b",
            "..",
        ])
        .prop_map(|s| toml::Value::String(s.into())),
        Just(toml::Value::Array(vec![])),
    ]
}

fn leaves(v: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(k.clone());
                leaves(x, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn leaf_mut<'a>(v: &'a mut toml::Value, path: &[String]) -> Option<&'a mut toml::Value> {
    let mut v = v;
    for k in path {
        v = match v {
            toml::Value::Table(t) => t.get_mut(k)?,
            toml::Value::Array(a) => a.get_mut(k.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

fn mutate(picks: &[(usize, toml::Value)]) -> String {
    let mut v: toml::Value = toml::from_str(FULL).expect("a valid scenario");
    let mut all = Vec::new();
    leaves(&v, &mut Vec::new(), &mut all);
    for (i, value) in picks {
        if let Some(leaf) = leaf_mut(&mut v, &all[i % all.len()]) {
            *leaf = value.clone();
        }
    }
    toml::to_string(&v).expect("a TOML value serialises")
}

#[test]
fn the_full_scenario_is_valid() {
    assert!(parse(FULL).is_some());
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn scenario_arbitrary_text(text in "(\\[trajectory\\]\nkind = \"adept\"\n)?\\PC{0,200}") {
        check(&text)?;
    }

    #[test]
    fn scenario_mutated(picks in prop::collection::vec((any::<usize>(), hostile_value()), 1..4)) {
        check(&mutate(&picks))?;
    }
}
