//! Property tests of the parsers of `pmc-kin` ("no panic reachable from input"): the
//! robot TOML (`PmcParams::from_toml_str`) and the trajectory CSV
//! (`CartesianTrajectory::from_csv_str`), on arbitrary text and on valid files with random
//! values put in random places. Each must return `Ok` with finite values or a typed error, and
//! never panic.
//!
//! 10,000 cases per property; the four take about 4 s together in release mode on 2 cores.

use proptest::prelude::*;
use proptest::test_runner::Config;

use pmc_kin::params::DEFAULT_ROBOT_TOML;
use pmc_kin::{CartesianTrajectory, PmcParams};

const CASES: u32 = 10_000;

fn config() -> Config {
    Config {
        cases: CASES,
        // Failures are reported, not stored: a failure found here is fixed and gets a test.
        failure_persistence: None,
        ..Config::default()
    }
}

/// Every float of a parsed robot (walked through its TOML serialisation, which lists them all).
fn floats_of(v: &toml::Value, out: &mut Vec<f64>) {
    match v {
        toml::Value::Float(f) => out.push(*f),
        toml::Value::Integer(i) => out.push(*i as f64),
        toml::Value::Array(a) => a.iter().for_each(|x| floats_of(x, out)),
        toml::Value::Table(t) => t.values().for_each(|x| floats_of(x, out)),
        _ => {}
    }
}

fn check_params(text: &str) -> Result<(), TestCaseError> {
    if let Ok(p) = PmcParams::from_toml_str(text) {
        let v: toml::Value = toml::from_str(&p.to_toml_string()).expect("its own TOML parses");
        let mut all = Vec::new();
        floats_of(&v, &mut all);
        prop_assert!(all.iter().all(|f| f.is_finite()), "non-finite value in Ok");
    }
    Ok(())
}

/// A hostile value for a TOML leaf: finite, huge, tiny, negative, non-finite, of another type.
fn hostile_value() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        any::<f64>().prop_map(toml::Value::Float),
        prop::sample::select(vec![
            0.0,
            -0.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            1e-300,
            5e-324,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ])
        .prop_map(toml::Value::Float),
        any::<i64>().prop_map(toml::Value::Integer),
        any::<bool>().prop_map(toml::Value::Boolean),
        "[a-z]{0,8}".prop_map(toml::Value::String),
        Just(toml::Value::Array(vec![])),
    ]
}

/// Paths to every leaf of a TOML value (indices into tables and arrays).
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

/// Replace `picks` leaves (by index modulo the leaf count) with the values given.
fn mutate(text: &str, picks: &[(usize, toml::Value)]) -> String {
    let mut v: toml::Value = toml::from_str(text).expect("a valid file");
    let mut all = Vec::new();
    leaves(&v, &mut Vec::new(), &mut all);
    for (i, value) in picks {
        if let Some(leaf) = leaf_mut(&mut v, &all[i % all.len()]) {
            *leaf = value.clone();
        }
    }
    toml::to_string(&v).expect("a TOML value serialises")
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn robot_toml_arbitrary_text(text in "\\PC{0,200}") {
        check_params(&text)?;
    }

    #[test]
    fn robot_toml_mutated(picks in prop::collection::vec((any::<usize>(), hostile_value()), 1..4)) {
        check_params(&mutate(DEFAULT_ROBOT_TOML, &picks))?;
    }
}

fn check_csv(text: &str) -> Result<(), TestCaseError> {
    if let Ok(t) = CartesianTrajectory::from_csv_str(text, "p.csv") {
        prop_assert!(t.len() >= 2);
        prop_assert!(t.t().windows(2).all(|w| w[1] > w[0]));
        for v in [t.x(), t.xd(), t.xdd()] {
            prop_assert!(v.iter().all(|p| p.iter().all(|c| c.is_finite())));
        }
    }
    Ok(())
}

/// A token for a CSV field: a number of any size, a non-number, nothing.
fn csv_token() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (-1.0f64..1.0).prop_map(|v| v.to_string()),
        2 => any::<f64>().prop_map(|v| format!("{v:e}")),
        1 => prop::sample::select(vec![
            "nan", "NaN", "inf", "-inf", "1e309", "-1e309", "1e308", "5e-324", "0", "-0", "", " ",
            "abc", "1,2", "0x10", "1e", "--1", "+1", "\u{feff}1", "#", "1#2",
        ])
        .prop_map(str::to_string),
    ]
}

/// A valid positions-only or full CSV of `rows` rows, then `edits` fields replaced by tokens and
/// `drops` rows removed.
fn mutated_csv() -> impl Strategy<Value = String> {
    (
        any::<bool>(),
        2usize..8,
        prop::collection::vec((any::<usize>(), csv_token()), 0..4),
        prop::collection::vec(any::<usize>(), 0..2),
        any::<bool>(),
    )
        .prop_map(|(full, rows, edits, drops, closed)| {
            let cols = if full { 13 } else { 5 };
            let mut table: Vec<Vec<String>> = (0..rows)
                .map(|k| {
                    let s = k as f64 / (rows - 1) as f64;
                    let last = closed && k == rows - 1;
                    (0..cols)
                        .map(|c| match c {
                            0 => (0.1 * k as f64).to_string(),
                            _ if last => (0.3 + 0.01 * c as f64).to_string(),
                            _ => (0.3 + 0.01 * c as f64 + 0.05 * s).to_string(),
                        })
                        .collect()
                })
                .collect();
            for (i, tok) in edits {
                let (r, c) = ((i / cols) % rows, i % cols);
                table[r][c] = tok;
            }
            for d in drops {
                if !table.is_empty() {
                    let r = d % table.len();
                    table.remove(r);
                }
            }
            let header = if full {
                pmc_kin::trajectory::CARTESIAN_CSV_HEADER
            } else {
                pmc_kin::trajectory::POSITION_CSV_HEADER
            };
            let mut text = format!("{header}\n");
            for row in table {
                text.push_str(&row.join(","));
                text.push('\n');
            }
            text
        })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn csv_arbitrary_text(text in "(t,x,y,z,phi\n)?[-0-9.e,#\n a-z]{0,200}") {
        check_csv(&text)?;
    }

    #[test]
    fn csv_mutated(text in mutated_csv()) {
        check_csv(&text)?;
    }
}
