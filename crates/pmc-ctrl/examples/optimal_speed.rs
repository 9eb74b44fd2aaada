//! Where the optimal re-timing's time goes, on the default robot's Adept cycle at 1 Hz with
//! 1,001 samples: the whole call, the number of path points evaluated (inverse kinematics and
//! dynamics each) and their share of the time, and the refinements; then the best wall time and
//! the median thread-CPU time of the calls (from `/proc/thread-self/schedstat`, what a shared
//! machine's load does not inflate): the calling thread's, which runs the passes and the
//! search on the bound, while the path points are evaluated on rayon's threads
//! (`RAYON_NUM_THREADS=1`: one of them, so that the wall time is one core's).
//!
//! `RAYON_NUM_THREADS=1 cargo run --release -p pmc-ctrl --example optimal_speed`

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use pmc_ctrl::path::{optimal, Friction, Limits, OptimalSettings, PathError, PathSource};
use pmc_ctrl::schedule::optimal::PmcPath;
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

/// A source that counts and times its evaluations.
struct Counted<'a> {
    inner: PmcPath<'a>,
    calls: AtomicUsize,
    nanos: AtomicUsize,
}

impl PathSource for Counted<'_> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    fn samples(&self) -> &[f64] {
        self.inner.samples()
    }
    fn friction(&self) -> &Friction {
        self.inner.friction()
    }
    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError> {
        let t = Instant::now();
        let r = self.inner.point(s, index, out);
        self.nanos
            .fetch_add(t.elapsed().as_nanos() as usize, Ordering::Relaxed);
        self.calls.fetch_add(1, Ordering::Relaxed);
        r
    }
}

mod common;
use common::thread_cpu;

fn main() {
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let traj = AdeptCycle::at_frequency(1.0)
        .sample(1001)
        .expect("the cycle");
    let limits = Limits::uniform(4, p.motor.peak_torque, Some(p.motor.max_speed));
    let runs = 5;
    let mut best = f64::INFINITY;
    let mut cpu = Vec::new();
    for _ in 0..runs {
        let source = Counted {
            inner: PmcPath::new(&dynamics, &traj),
            calls: AtomicUsize::new(0),
            nanos: AtomicUsize::new(0),
        };
        let (t, c0) = (Instant::now(), thread_cpu());
        let r = optimal(&source, &limits, &OptimalSettings::default()).expect("optimal");
        let whole = t.elapsed().as_secs_f64();
        if let (Some(a), Some(b)) = (c0, thread_cpu()) {
            cpu.push(b - a);
        }
        let points = source.calls.load(Ordering::Relaxed);
        let eval = source.nanos.load(Ordering::Relaxed) as f64 * 1e-9;
        best = best.min(whole);
        println!(
            "optimal: {:.1} ms; {points} path points evaluated, {:.1} ms ({:.0} %); {} refinements, {} knots, bound {:.6}",
            whole * 1e3,
            eval * 1e3,
            100.0 * eval / whole,
            r.refinements,
            r.profile.knots().len(),
            r.bound
        );
    }
    cpu.sort_by(f64::total_cmp);
    let cpu = cpu
        .get(cpu.len() / 2)
        .map_or("n/a".to_string(), |c| format!("{:.1} ms", c * 1e3));
    println!("best of {runs}: {:.1} ms; cpu {cpu} (median)", best * 1e3);
}
