//! The two solvers of `smooth` on the PMC's program, in the same run: the default robot's 1 Hz
//! Adept cycle (1,001 samples), the default settings (200 B-spline coefficients, the speed
//! limit, no rate bound) and 1,000 coefficients with a 20 N m/s torque-rate bound, each solved
//! through the `ConvexSolver` trait by the banded interior point ([`Ipm`]) and by clarabel's
//! conic form ([`Clarabel`]) alone. Prints per solver the wall time per call (median of
//! `PMC_SMOOTH_RUNS` calls, default 3), the bound reached, and clarabel's time over the interior
//! point's.
//!
//! `cargo run --release -p pmc-ctrl --example smooth_solvers`

use std::time::Instant;

use pmc_ctrl::path::smooth::smooth_with;
use pmc_ctrl::path::solver::clarabel::Clarabel;
use pmc_ctrl::path::solver::ipm::Ipm;
use pmc_ctrl::path::solver::ConvexSolver;
use pmc_ctrl::schedule::smooth::SmoothSettings;

mod common;
use common::{median, pmc_1hz, runs};

fn main() {
    let runs = runs(3);
    let (p, _, path) = pmc_1hz();
    let motor = p.motor.clone();
    let problem = path.problem().expect("the path problem");
    for (name, knots, rate) in [
        ("default (200 knots)", 200, None),
        ("1000 knots, 20 N m/s", 1000, Some(20.0)),
    ] {
        let settings = SmoothSettings {
            knots,
            torque_rate_limit: rate,
            ..SmoothSettings::default()
        };
        let (limits, options) = (settings.limits(&motor), settings.options());
        let time = |solver: &mut dyn Fn() -> Box<dyn ConvexSolver>| {
            let mut wall = Vec::new();
            let mut bound = 0.0;
            for _ in 0..runs {
                let mut s = solver();
                let t0 = Instant::now();
                let r = smooth_with(&problem, &limits, &options, s.as_mut()).expect("smooth");
                wall.push(t0.elapsed().as_secs_f64());
                bound = r.bound;
            }
            (median(wall), bound)
        };
        let (t_ipm, b_ipm) = time(&mut || Box::new(Ipm));
        let (t_cla, b_cla) = time(&mut || Box::new(Clarabel::default()));
        println!(
            "{name}: ipm {:.1} ms (bound {b_ipm:.6}), clarabel {:.1} ms (bound {b_cla:.6}); \
             clarabel / ipm = {:.1} (median of {runs})",
            t_ipm * 1e3,
            t_cla * 1e3,
            t_cla / t_ipm
        );
    }
}
