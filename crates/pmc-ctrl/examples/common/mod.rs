//! What the speed examples share: the runs asked for, the median, the calling thread's CPU
//! time, and the PMC's Adept cycle as path coefficients.

#![allow(dead_code)]

use pmc_ctrl::schedule::evaluate;
use pmc_ctrl::schedule::smooth::PathCoefficients;
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

/// `PMC_SMOOTH_RUNS` (at least 1), else `default`.
pub fn runs(default: usize) -> usize {
    std::env::var("PMC_SMOOTH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
        .max(1)
}

/// The median of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU time of this thread (s), if the kernel reports it.
pub fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// The default robot, its dynamics, and the path coefficients of its Adept cycle at 1 Hz on
/// 1,001 samples.
pub fn pmc_1hz() -> (PmcParams, Dynamics, PathCoefficients) {
    pmc_at(1.0)
}

/// [`pmc_1hz`] at `frequency` (Hz).
pub fn pmc_at(frequency: f64) -> (PmcParams, Dynamics, PathCoefficients) {
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let traj = AdeptCycle::at_frequency(frequency)
        .sample(1001)
        .expect("Adept cycle");
    let before = evaluate(&dynamics, &p.motor, traj).expect("evaluate");
    let path = PathCoefficients::from_evaluated(&dynamics, &before).expect("path");
    (p, dynamics, path)
}
