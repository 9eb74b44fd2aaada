//! The closing block of a run's text summary, `in short`: the run's story in a few lines, from
//! the [`Summary`] alone (so it says what the JSON says). The cycle as given against the motors'
//! peak torque; the schedule at the same cycle time, its cut and its distance from the bound of
//! any re-timing; the closed-loop tracking; every limit, held or exceeded, the thermal one
//! included, with the highest frequency each allows; and the commands to try next.

use std::fmt::{self, Write as _};

use pmc_ctrl::schedule::smooth::Objective;
use pmc_dyn::Limit;

use crate::summary::{FrequencyLimitSummary, Summary};

/// Label column of the block.
const LABEL: usize = 12;

/// Largest entry of a per-motor array.
fn max4(v: &[f64; 4]) -> f64 {
    v.iter().fold(0.0_f64, |m, &x| m.max(x))
}

/// A fraction as a percentage, one decimal.
fn pct(x: f64) -> String {
    format!("{:.1} %", 100.0 * x)
}

/// The worst ratio of each limit over what the run gives the motors: the planned motion's
/// torque check and, with a controller, the closed-loop run's applied torque and speed (-).
fn worst_ratios(s: &Summary) -> [(Limit, f64); 3] {
    let d = &s.dynamics;
    let mut peak = max4(&d.peak_torque_ratio);
    let mut speed = max4(&d.speed_ratio);
    let mut rms = max4(&d.rms_torque_ratio);
    if let Some(sim) = &s.simulation {
        let m = &sim.summary;
        peak = peak.max(max4(&m.max_torque) / d.motor_peak_torque_nm);
        speed = speed.max(max4(&m.max_speed) / d.motor_max_speed_rad_s);
        rms = rms.max(max4(&m.rms_torque) / d.motor_rated_torque_nm);
    }
    for (_, v) in s.violations() {
        let slot = match v.limit {
            Limit::PeakTorque => &mut peak,
            Limit::Speed => &mut speed,
            Limit::RmsTorque => &mut rms,
        };
        *slot = slot.max(v.ratio);
    }
    [
        (Limit::PeakTorque, peak),
        (Limit::Speed, speed),
        (Limit::RmsTorque, rms),
    ]
}

/// `limits    held: ...; EXCEEDED: ...`: every limit and rate bound, by the rule of
/// `limits_ok` (a limit is exceeded where a section lists a violation of it).
fn write_limits(f: &mut dyn fmt::Write, s: &Summary) -> fmt::Result {
    let violated: Vec<Limit> = s.violations().iter().map(|(_, v)| v.limit).collect();
    let (mut held, mut over) = (Vec::new(), Vec::new());
    for (limit, ratio) in worst_ratios(s) {
        let text = format!("{limit} {} of rating", pct(ratio));
        if violated.contains(&limit) {
            over.push(text);
        } else {
            held.push(text);
        }
    }
    for b in s.schedule.iter().flat_map(|sc| &sc.rate_bounds) {
        let text = format!("{} {} of its bound", b.bound.name(), pct(b.ratio));
        if b.met {
            held.push(text);
        } else {
            over.push(text);
        }
    }
    let mut line = String::new();
    if !held.is_empty() {
        line.push_str(&format!("held: {}", held.join(", ")));
    }
    if !over.is_empty() {
        if !line.is_empty() {
            line.push_str("; ");
        }
        line.push_str(&format!("EXCEEDED: {}", over.join(", ")));
    }
    writeln!(f, "{:<LABEL$}{line}", "  limits")
}

/// The highest frequency per limit, before and after scheduling (the schedule's searches), or
/// of the cycle as given (the torque check's).
fn limits_by_frequency(
    s: &Summary,
) -> (
    Option<&FrequencyLimitSummary>,
    Option<&FrequencyLimitSummary>,
) {
    match &s.schedule {
        Some(sc) => (
            sc.max_frequency_per_limit_before.as_ref(),
            sc.max_frequency_per_limit_after.as_ref(),
        ),
        None => (s.dynamics.frequency_limit.as_ref(), None),
    }
}

/// `3.53 Hz`, or `above 20 Hz` at the search's end, or `below 0.02 Hz` where none was found.
fn hz(v: Option<f64>, l: &FrequencyLimitSummary) -> String {
    match v {
        Some(v) if v >= l.f_max_hz => format!("up to {:.0} Hz and beyond", l.f_max_hz),
        Some(v) => format!("{v:.2} Hz"),
        None => format!(
            "below {:.3} Hz",
            pmc_dyn::lowest_search_frequency(l.f_max_hz)
        ),
    }
}

/// The `in short` block of a run's summary (see the module doc); empty for a sweep.
pub fn in_short(s: &Summary) -> String {
    let mut text = String::new();
    // Writing into a String cannot fail.
    let _ = write_in_short(&mut text, s);
    text
}

fn write_in_short(f: &mut dyn fmt::Write, s: &Summary) -> fmt::Result {
    let d = &s.dynamics;
    let tr = &s.trajectory;
    writeln!(
        f,
        "{:<LABEL$}{}, cycle time {:.4} s, robot {}",
        "in short",
        tr.source.split(", scheduled").next().unwrap_or(&tr.source),
        tr.cycle_time_s,
        s.robot
    )?;
    let (before, after) = limits_by_frequency(s);
    match &s.schedule {
        Some(sc) => {
            let over = sc.peak_torque_ratio_before > 1.0;
            let within = before
                .filter(|_| over)
                .map(|l| format!(" (within it up to {})", hz(l.peak_torque_hz, l)))
                .unwrap_or_default();
            writeln!(
                f,
                "{:<LABEL$}peak torque {} of the motors' {:.2} N m: {}{within}",
                "  as given",
                pct(sc.peak_torque_ratio_before),
                d.motor_peak_torque_nm,
                if over { "over" } else { "within" }
            )?;
            let cut = sc
                .peak_torque_reduction
                .map_or("nothing to cut".to_string(), |c| format!("cut {}", pct(c)));
            let bound = match (sc.optimal_grid_bound, sc.of_bound) {
                (Some(b), Some(of)) => format!(
                    "; no re-timing goes below {} (the optimal bound), {}",
                    pct(b),
                    if of - 1.0 >= 5e-4 {
                        format!("{:.1} % above it", 100.0 * (of - 1.0))
                    } else {
                        "on it".to_string()
                    }
                ),
                _ => String::new(),
            };
            if sc.objective == Some(Objective::RmsTorque) {
                writeln!(
                    f,
                    "{:<LABEL$}same cycle time, lowest RMS torque: {} of the rated {:.2} N m \
                     (as given {}), peak torque {}",
                    format!("  {}", sc.method),
                    pct(sc.rms_torque_ratio_after),
                    sc.motor_rated_torque_nm,
                    pct(sc.rms_torque_ratio_before),
                    pct(sc.peak_torque_ratio_after),
                )?;
            } else {
                writeln!(
                    f,
                    "{:<LABEL$}same cycle time: peak torque {} ({cut}){bound}",
                    format!("  {}", sc.method),
                    pct(sc.peak_torque_ratio_after),
                )?;
            }
        }
        None => writeln!(
            f,
            "{:<LABEL$}peak torque {} of the motors' {:.2} N m",
            "  motion",
            pct(max4(&d.peak_torque_ratio)),
            d.motor_peak_torque_nm
        )?,
    }
    if let Some(sim) = &s.simulation {
        let m = &sim.summary;
        let e = &m.tracking_error;
        writeln!(
            f,
            "{:<LABEL$}tracks it at {} Hz{}: error max {:.4} mm, {:.4} deg; applied torque max {:.3} N m",
            format!("  {}", crate::summary::controller_name(m.controller)),
            m.sample_rate,
            if m.saturate {
                ", torque clipped at the peak"
            } else {
                ", torque NOT clipped (saturate = false)"
            },
            e.position_max_mm,
            e.orientation_max_deg,
            max4(&m.max_torque)
        )?;
    }
    write_limits(f, s)?;
    if let Some(b) = before {
        let rms_over = s
            .violations()
            .iter()
            .any(|(_, v)| v.limit == Limit::RmsTorque);
        let method = s.schedule.as_ref().map(|sc| sc.method);
        let sustained = match (after, method) {
            (Some(a), Some(m)) => format!(
                "{} with {m}, {} as given",
                hz(a.rms_torque_hz, a),
                hz(b.rms_torque_hz, b)
            ),
            _ => hz(b.rms_torque_hz, b),
        };
        writeln!(
            f,
            "{:<LABEL$}{}within the rated RMS torque (continuous duty) up to {sustained}",
            "  duty",
            if rms_over {
                "over the rated RMS torque: the motors overheat if this cycle runs back to back; "
            } else {
                ""
            }
        )?;
    }
    Ok(())
}

/// The `next` lines: the trace to open, and commands to try on this cycle.
pub fn next_steps(s: &Summary) -> String {
    let mut lines = Vec::new();
    if let Some(trace) = s
        .outputs
        .iter()
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
    {
        lines.push(format!(
            "open {} in Foxglove, with the layout foxglove/pmc-layout.json",
            trace.display()
        ));
    }
    if let Some(f) = s.schedule.as_ref().and_then(|sc| sc.frequency_hz) {
        lines.push(format!(
            "pmc schedule --frequency {f} --all   (every method against the bound)"
        ));
        lines.push(format!(
            "pmc simulate --frequency {f} --method smooth --controller pid   (the PID baseline)"
        ));
    }
    let mut text = String::new();
    for (i, l) in lines.iter().enumerate() {
        let _ = writeln!(text, "{:<LABEL$}{l}", if i == 0 { "next" } else { "" });
    }
    text
}
