//! Golden files of the schedules: every method's re-timing (its parameters, profile or spline
//! coefficients, in full), its effort as run, its bound and rate checks, and the highest
//! frequencies that the searches find, on the default robot's Adept cycle at the frequencies of
//! the example scenarios. A change of the scheduler's internals that is meant to keep its results
//! (a move onto another module, a faster solver) is held to them at 1e-9 relative; a change meant
//! to change them writes the files again, with
//! `PMC_BLESS=1 cargo test --release -p pmc-ctrl --test golden`, and says so in its commit.

use std::path::PathBuf;

use pmc_ctrl::schedule::{frequency_limits, max_frequency, schedule, Method, ScheduleSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};
use serde_json::{json, Value};

/// Relative tolerance of every number (absolute below 1e-12 in magnitude).
const TOLERANCE: f64 = 1e-9;

fn robot() -> (Dynamics, pmc_kin::Motor) {
    let p = PmcParams::default();
    (Dynamics::new(&p), p.motor.clone())
}

fn settings(method: Method, torque_rate_limit: Option<f64>) -> ScheduleSettings {
    let mut s = ScheduleSettings {
        method,
        ..ScheduleSettings::default()
    };
    s.smooth.torque_rate_limit = torque_rate_limit;
    s
}

/// One schedule, as its golden record.
fn record(frequency: f64, method: Method, torque_rate_limit: Option<f64>) -> Value {
    let (dynamics, motor) = robot();
    let traj = AdeptCycle::at_frequency(frequency)
        .sample(1001)
        .expect("the Adept cycle");
    let s = schedule(
        &dynamics,
        &motor,
        &traj,
        &settings(method, torque_rate_limit),
    )
    .expect("a schedule");
    json!({
        "retiming": s.retiming,
        "regions": s.regions,
        "effort_after": s.after.effort,
        "optimal_bound": s.optimal_bound,
        "rate_bounds": s.rate_bounds,
        "scheduled_cycle_time": s.scheduled_cycle_time(),
    })
}

/// The highest frequencies within each limit, scheduled by `method`.
fn limits(method: Method) -> Value {
    let (dynamics, motor) = robot();
    let template = AdeptCycle::at_frequency(1.0);
    let l = frequency_limits(
        &dynamics,
        &motor,
        &template,
        201,
        &settings(method, None),
        20.0,
        0.01,
    )
    .expect("the limits");
    serde_json::to_value(l).expect("serialisable")
}

fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.json"))
}

/// Every difference beyond the tolerance, as `path: expected vs got`.
fn differences(path: &str, want: &Value, got: &Value, out: &mut Vec<String>) {
    match (want, got) {
        (Value::Number(w), Value::Number(g)) => {
            let (w, g) = (
                w.as_f64().unwrap_or(f64::NAN),
                g.as_f64().unwrap_or(f64::NAN),
            );
            let scale = w.abs().max(g.abs());
            if !((w - g).abs() <= TOLERANCE * scale || scale < 1e-12) {
                out.push(format!("{path}: {w:e} vs {g:e}"));
            }
        }
        (Value::Array(w), Value::Array(g)) if w.len() == g.len() => {
            for (i, (w, g)) in w.iter().zip(g).enumerate() {
                differences(&format!("{path}[{i}]"), w, g, out);
            }
        }
        (Value::Object(w), Value::Object(g)) if w.len() == g.len() => {
            for (k, wv) in w {
                match g.get(k) {
                    Some(gv) => differences(&format!("{path}.{k}"), wv, gv, out),
                    None => out.push(format!("{path}.{k}: missing")),
                }
            }
        }
        _ if want == got => {}
        _ => out.push(format!("{path}: {want} vs {got}")),
    }
}

fn check(name: &str, got: Value) {
    let path = golden_path(name);
    if std::env::var_os("PMC_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().expect("a folder")).expect("the folder");
        let text = serde_json::to_string_pretty(&got).expect("serialisable");
        std::fs::write(&path, text + "\n").expect("the golden file written");
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (write it with PMC_BLESS=1)", path.display()));
    let want: Value = serde_json::from_str(&text).expect("the golden file parses");
    let mut out = Vec::new();
    differences(name, &want, &got, &mut out);
    assert!(
        out.is_empty(),
        "{} differences from {}, the first:\n{}",
        out.len(),
        path.display(),
        out[..out.len().min(20)].join("\n")
    );
}

#[test]
fn auto_at_1_hz() {
    check("auto_1hz", record(1.0, Method::Auto, None));
}

#[test]
fn optimized_at_1_hz() {
    check("optimized_1hz", record(1.0, Method::Optimized, None));
}

#[test]
fn optimal_at_1_and_3_hz() {
    check("optimal_1hz", record(1.0, Method::Optimal, None));
    check("optimal_3hz", record(3.0, Method::Optimal, None));
}

#[test]
fn smooth_at_the_example_frequencies() {
    // examples/cycle.toml (4 Hz) and examples/simulate.toml (2.5 Hz) run `smooth` with the
    // default settings; at 1 Hz also with a torque-rate bound.
    check("smooth_4hz", record(4.0, Method::Smooth, None));
    check("smooth_2.5hz", record(2.5, Method::Smooth, None));
    check("smooth_1hz_rate", record(1.0, Method::Smooth, Some(20.0)));
}

#[test]
fn frequency_limits_of_none_auto_and_smooth() {
    check("limits_none", limits(Method::None));
    check("limits_auto", limits(Method::Auto));
    check("limits_smooth", limits(Method::Smooth));
    check("limits_optimal", limits(Method::Optimal));
}

#[test]
fn max_frequency_of_smooth() {
    let (dynamics, motor) = robot();
    let f = max_frequency(
        &dynamics,
        &motor,
        &AdeptCycle::at_frequency(1.0),
        201,
        &settings(Method::Smooth, None),
        20.0,
        0.01,
    )
    .expect("the search");
    check("max_frequency_smooth", json!({ "max_frequency": f }));
}
