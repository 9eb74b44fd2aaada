//! Checks of the pickled states of `Schedule`, `SimulationResult` and `Report` (their serde JSON,
//! see [`crate::convert::from_state`]). Serde's types hold the shapes of fixed-size values and
//! the trajectories check themselves; these check what they do not: that the arrays meant to be
//! one per sample are, that every number is finite, that the re-timing's tables are consistent
//! and that the robot is a valid one. Each error names the field by its path in the state, so
//! that a tampered or truncated pickle is refused where it is loaded, not met later as an index
//! out of bounds.

use pmc_cli::pipeline::{Report, SimulationTrace};
use pmc_ctrl::schedule::{CriticalPoint, Evaluated, Schedule};
use pmc_ctrl::sim::{SimulationHistory, SimulationResult, SimulationSummary};

/// Every value finite, else "`what`[i] = v: must be finite".
fn finite<'a>(what: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<(), String> {
    match values.into_iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(format!("{what}[{i}] = {v}: must be finite")),
        None => Ok(()),
    }
}

/// `got == expected`, else "`what`: `got` entries, `expected` expected (`why`)".
fn length(what: &str, got: usize, expected: usize, why: &str) -> Result<(), String> {
    if got == expected {
        Ok(())
    } else {
        Err(format!(
            "{what}: {got} entries, {expected} expected ({why})"
        ))
    }
}

/// Vectors of a fixed size (nalgebra's `Joints`, `Pose`) as one flat stream of numbers.
fn flat<'a, const C: usize>(
    v: &'a [nalgebra::SVector<f64, C>],
) -> impl Iterator<Item = &'a f64> + 'a {
    v.iter().flat_map(|r| r.iter())
}

fn check_evaluated(what: &str, e: &Evaluated) -> Result<(), String> {
    let n = e.cartesian.len();
    length(
        &format!("{what}.joint"),
        e.joint.len(),
        n,
        "one per sample of cartesian",
    )?;
    length(
        &format!("{what}.torque"),
        e.torque.len(),
        n,
        "one per sample of cartesian",
    )?;
    finite(&format!("{what}.torque"), flat(&e.torque))?;
    let ef = &e.effort;
    for (name, v) in [
        ("peak_torque", &ef.peak_torque),
        ("rms_torque", &ef.rms_torque),
        ("peak_acceleration", &ef.peak_acceleration),
        ("rms_acceleration", &ef.rms_acceleration),
        ("peak_speed", &ef.peak_speed),
        ("peak_jerk", &ef.peak_jerk),
        ("peak_torque_rate", &ef.peak_torque_rate),
    ] {
        finite(&format!("{what}.effort.{name}"), v)?;
    }
    finite(
        &format!("{what}.effort.peak_torque_ratio"),
        [&ef.peak_torque_ratio, &ef.speed_ratio],
    )
}

/// A schedule's state: the re-timing's tables, `before` and `after` of one length with one
/// `t_original` and `c_t` per sample, every number finite.
pub fn check_schedule(s: &Schedule) -> Result<(), String> {
    s.retiming.check().map_err(|e| format!("retiming.{e}"))?;
    for (i, r) in s.regions.iter().enumerate() {
        finite(&format!("regions[{i}]"), [&r.t_i, &r.a_i, &r.b_i])?;
    }
    check_critical_points(&s.critical_points)?;
    check_evaluated("before", &s.before)?;
    check_evaluated("after", &s.after)?;
    check_lengths(s)?;
    finite("t_original", &s.t_original)?;
    finite("c_t", &s.c_t)?;
    if let Some(b) = &s.optimal_bound {
        finite("optimal_bound", [b])?;
    }
    for (i, r) in s.rate_bounds.iter().enumerate() {
        finite(
            &format!("rate_bounds[{i}]"),
            [&r.limit, &r.as_run, &r.ratio],
        )?;
    }
    Ok(())
}

/// Critical points: a motor 0-3, every number finite.
fn check_critical_points(points: &[CriticalPoint]) -> Result<(), String> {
    for (i, c) in points.iter().enumerate() {
        if c.motor > 3 {
            return Err(format!(
                "critical_points[{i}].motor = {}: must be 0-3",
                c.motor
            ));
        }
        finite(
            &format!("critical_points[{i}]"),
            [
                &c.t,
                &c.height,
                &c.rms,
                &c.prominence,
                &c.span[0],
                &c.span[1],
            ],
        )?;
    }
    Ok(())
}

/// `before`, `after`, `t_original` and `c_t` of one length.
fn check_lengths(s: &Schedule) -> Result<(), String> {
    let n = s.after.cartesian.len();
    length(
        "before.cartesian",
        s.before.cartesian.len(),
        n,
        "before and after are at the same instants",
    )?;
    length(
        "t_original",
        s.t_original.len(),
        n,
        "one per sample of after",
    )?;
    length("c_t", s.c_t.len(), n, "one per sample of after")?;
    Ok(())
}

/// A simulation's histories: one entry per control period in every one (or none recorded).
fn check_history(what: &str, h: &SimulationHistory) -> Result<(), String> {
    let n = h.t.len();
    finite(&format!("{what}.t"), &h.t)?;
    let joints = [
        ("psi", &h.psi),
        ("psi_d", &h.psi_d),
        ("psi_ref", &h.psi_ref),
        ("tau_ff", &h.tau_ff),
        ("tau_fb", &h.tau_fb),
        ("tau_commanded", &h.tau_commanded),
        ("tau", &h.tau),
        ("sigma_v_hat", &h.sigma_v_hat),
        ("sigma_v", &h.sigma_v),
    ];
    for (name, v) in joints {
        let w = format!("{what}.{name}");
        length(&w, v.len(), n, "one per entry of t")?;
        finite(&w, flat(v))?;
    }
    for (name, v) in [("pose", &h.pose), ("pose_ref", &h.pose_ref)] {
        let w = format!("{what}.{name}");
        length(&w, v.len(), n, "one per entry of t")?;
        finite(&w, flat(v))?;
    }
    for (name, v) in [
        ("position_error_mm", &h.position_error_mm),
        ("orientation_error_deg", &h.orientation_error_deg),
    ] {
        let w = format!("{what}.{name}");
        length(&w, v.len(), n, "one per entry of t")?;
        finite(&w, v)?;
    }
    Ok(())
}

fn check_summary(what: &str, s: &SimulationSummary) -> Result<(), String> {
    if !(s.sample_rate.is_finite() && s.sample_rate > 0.0) {
        return Err(format!(
            "{what}.sample_rate_hz = {}: must be positive and finite",
            s.sample_rate
        ));
    }
    if !(s.cycle_time.is_finite() && s.cycle_time > 0.0) {
        return Err(format!(
            "{what}.cycle_time_s = {}: must be positive and finite",
            s.cycle_time
        ));
    }
    for (name, v) in [
        ("max_torque_nm", &s.max_torque),
        ("rms_torque_nm", &s.rms_torque),
        ("max_speed_rad_s", &s.max_speed),
        (
            "tracking_error.joint_max_rad",
            &s.tracking_error.joint_max_rad,
        ),
    ] {
        finite(&format!("{what}.{name}"), v)?;
    }
    let te = &s.tracking_error;
    finite(
        &format!("{what}.tracking_error"),
        [
            &te.position_max_mm,
            &te.position_rms_mm,
            &te.orientation_max_deg,
            &te.orientation_rms_deg,
        ],
    )?;
    for (i, v) in s.violations.iter().enumerate() {
        if v.motor > 3 {
            return Err(format!(
                "{what}.violations[{i}].motor = {}: must be 0-3",
                v.motor
            ));
        }
    }
    Ok(())
}

/// A closed-loop result's state.
pub fn check_simulation(r: &SimulationResult) -> Result<(), String> {
    check_history("history", &r.history)?;
    check_summary("summary", &r.summary)
}

fn check_sim_trace(s: &SimulationTrace) -> Result<(), String> {
    if !(s.sample_rate.is_finite() && s.sample_rate > 0.0) {
        return Err(format!(
            "trace.simulation.sample_rate = {}: must be positive and finite",
            s.sample_rate
        ));
    }
    if s.stride == 0 {
        return Err("trace.simulation.stride = 0: must be at least 1".into());
    }
    check_history("trace.simulation.history", &s.history)
}

/// A report's state: the scenario and the robot valid, every per-sample array one per sample of
/// `trace.cartesian`, the schedule's `after` that trajectory's length, every number finite.
pub fn check_report(r: &Report) -> Result<(), String> {
    r.scenario.validate("scenario").map_err(|e| e.to_string())?;
    r.trace
        .robot
        .validate()
        .map_err(|e| format!("trace.robot: {e}"))?;
    let t = &r.trace;
    let n = t.cartesian.len();
    let why = "one per sample of trace.cartesian";
    length("trace.joint", t.joint.len(), n, why)?;
    length("trace.condition", t.condition.len(), n, why)?;
    length("trace.torques", t.torques.len(), n, why)?;
    finite("trace.condition", &t.condition)?;
    for (i, b) in t.torques.iter().enumerate() {
        finite(
            &format!("trace.torques[{i}]"),
            [
                &b.inertial,
                &b.velocity_product,
                &b.gravity,
                &b.friction,
                &b.external,
                &b.total,
            ]
            .into_iter()
            .flat_map(|j| j.iter()),
        )?;
    }
    if t.stride == 0 {
        return Err("trace.stride = 0: must be at least 1".into());
    }
    if let Some(s) = &t.schedule {
        check_schedule(s).map_err(|e| format!("trace.schedule.{e}"))?;
        length(
            "trace.schedule.after.cartesian",
            s.after.cartesian.len(),
            n,
            "the schedule's after is trace.cartesian",
        )?;
    }
    if let Some(s) = &t.simulation {
        check_sim_trace(s)?;
    }
    Ok(())
}
