//! Speed of `smooth` on the default robot's 1 Hz Adept cycle (1,001 samples), 1,000 B-spline
//! coefficients, without and with a 20 N m/s torque-rate bound: per setting the wall and
//! thread-CPU time per call (median of `PMC_SMOOTH_RUNS` calls, default 5; the CPU time comes
//! from `/proc/thread-self/schedstat` and is what a shared machine's load does not inflate),
//! solves, interior-point iterations and the bound reached.
//!
//! `cargo run --release -p pmc-ctrl --example smooth_speed`

use std::time::Instant;

use pmc_ctrl::schedule::evaluate;
use pmc_ctrl::schedule::smooth::{smooth_retiming, PathCoefficients, SmoothSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

/// CPU time of this thread (s), if the kernel reports it.
fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::var("PMC_SMOOTH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let motor = p.motor.clone();
    let traj = AdeptCycle::at_frequency(1.0)
        .sample(1001)
        .expect("Adept cycle");
    let before = evaluate(&dynamics, &motor, traj).expect("evaluate");
    let path = PathCoefficients::from_evaluated(&dynamics, &before).expect("path");
    for (name, rate) in [("no rate bound", None), ("rate 20 N m/s", Some(20.0))] {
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
