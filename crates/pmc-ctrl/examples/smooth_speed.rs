//! Speed of `smooth` on the default robot's 1 Hz Adept cycle (1,001 samples), 1,000 B-spline
//! coefficients, without and with a 20 N m/s torque-rate bound: per setting the wall and
//! thread-CPU time per call (median of `PMC_SMOOTH_RUNS` calls, default 5; the CPU time comes
//! from `/proc/thread-self/schedstat` and is what a shared machine's load does not inflate),
//! solves, interior-point iterations and the bound reached. `PMC_SMOOTH_ONLY=none` (or `rate`)
//! runs one setting only (for an instruction count of one call under callgrind).
//!
//! `cargo run --release -p pmc-ctrl --example smooth_speed`

use std::time::Instant;

use pmc_ctrl::schedule::smooth::{smooth_retiming, SmoothSettings};

mod common;
use common::{median, pmc_1hz, runs, thread_cpu};

fn main() {
    let runs = runs(5);
    let (p, _, path) = pmc_1hz();
    let motor = p.motor.clone();
    let only = std::env::var("PMC_SMOOTH_ONLY").ok();
    let settings = [
        ("none", "no rate bound", None),
        ("rate", "rate 20 N m/s", Some(20.0)),
    ];
    for (key, name, rate) in settings {
        if only.as_deref().is_some_and(|o| o != key) {
            continue;
        }
        let settings = SmoothSettings {
            knots: 1000,
            torque_rate_limit: rate,
            ..SmoothSettings::default()
        };
        let (mut wall, mut cpu) = (Vec::new(), Vec::new());
        let mut last = None;
        for _ in 0..runs {
            let (w0, c0) = (Instant::now(), thread_cpu());
            let r = smooth_retiming(&path, &motor, &settings).expect("smooth");
            wall.push(w0.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (c0, thread_cpu()) {
                cpu.push(b - a);
            }
            last = Some(r);
        }
        let r = last.expect("runs >= 1");
        println!(
            "{name}: wall {:.1} ms, cpu {} ms (median of {runs}); bound {:.6} (grid {:.6}), \
             cycle time {:.3e} off, {} solves, {} interior-point iterations, rate {:.3} N m/s, \
             converged {}",
            median(wall) * 1e3,
            if cpu.is_empty() {
                "n/a".to_string()
            } else {
                format!("{:.1}", median(cpu) * 1e3)
            },
            r.bound,
            r.grid_bound,
            (r.cycle_time - 1.0).abs(),
            r.iterations,
            r.solver_iterations,
            r.check.torque_rate,
            r.converged
        );
    }
}
