//! `smooth`'s solves and interior-point iterations on the default robot's Adept cycle (1,001
//! samples) at 1, 2, 3 and 4 Hz, on 200 and 1,000 knots, without and with a torque-rate bound
//! (20 N m/s at 1 Hz, `20 f^3` N m/s at `f` Hz, the unscheduled rate's scaling): per case the
//! dense bound, the program's bound, the solves, the iterations and the wall time of one call;
//! then the totals. The iteration counts are what the solver's and the loop's settings are
//! chosen on (the wall time of single calls only orients).
//!
//! `cargo run --release -p pmc-ctrl --example smooth_sweep`

use std::time::Instant;

use pmc_ctrl::schedule::smooth::{smooth_retiming, SmoothSettings};

mod common;
use common::pmc_at;

fn main() {
    let (mut solves, mut iterations, mut wall) = (0, 0, 0.0);
    for f in [1.0, 2.0, 3.0, 4.0] {
        let (p, _, path) = pmc_at(f);
        for knots in [200, 1000] {
            for rate in [None, Some(20.0 * f64::max(f * f * f, 1.0))] {
                let settings = SmoothSettings {
                    knots,
                    torque_rate_limit: rate,
                    ..SmoothSettings::default()
                };
                let t0 = Instant::now();
                let r = smooth_retiming(&path, &p.motor, &settings);
                let dt = t0.elapsed().as_secs_f64();
                let rate = rate.map_or("none".to_string(), |r| format!("{r} N m/s"));
                match r {
                    Ok(r) => {
                        solves += r.iterations;
                        iterations += r.solver_iterations;
                        wall += dt;
                        println!(
                            "{f} Hz, {knots} knots, rate {rate}: bound {:.7} (grid {:.7}), {} \
                             solves, {} iterations, {:.1} ms, converged {}",
                            r.bound,
                            r.grid_bound,
                            r.iterations,
                            r.solver_iterations,
                            dt * 1e3,
                            r.converged
                        );
                    }
                    Err(e) => println!("{f} Hz, {knots} knots, rate {rate}: {e}"),
                }
            }
        }
    }
    println!(
        "total: {solves} solves, {iterations} interior-point iterations, {:.1} ms",
        wall * 1e3
    );
}
