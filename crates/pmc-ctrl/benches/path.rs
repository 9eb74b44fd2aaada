//! Benchmarks of the path-dynamics core on a robot that is not the PMC: a planar serial chain of
//! seven links (point masses at the link ends, gravity in the plane), its inverse dynamics
//! written here (`O(n^2)` sums over the chain), on a rest-to-rest joint path of 1,001 samples:
//! - `optimal` with the dynamics evaluated by the core (three calls per path point, at the
//!   grid, midpoints and checkpoints);
//! - `optimal` on the same path's coefficients precomputed at the samples (`PathProblem`,
//!   interpolated between them);
//! - `smooth` on those coefficients, 1,000 B-spline coefficients (the path rests at both ends).
//!
//! `cargo bench -p pmc-ctrl --bench path`. Targets: `optimal` under 20 ms, `smooth` under 100 ms. Before criterion's
//! statistics, one timed call of each is printed with its bound.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use pmc_ctrl::path::smooth::{smooth, SmoothLimits, SmoothOptions};
use pmc_ctrl::path::{
    optimal, Friction, JointPath, Limits, OptimalSettings, PathProblem, RobotDynamics, RobotPath,
};

const G: f64 = 9.81;
const LINKS: usize = 7;

/// A planar chain: joint `i` turns link `i` relative to link `i - 1`, the link's mass at its end.
struct Chain {
    length: [f64; LINKS],
    mass: [f64; LINKS],
}

impl RobotDynamics for Chain {
    fn dof(&self) -> usize {
        LINKS
    }

    /// `tau_k = sum_{i >= k} (p_i - p_{k-1}) x m_i (a_i + g)`: each joint carries every mass
    /// beyond it.
    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        let (mut th, mut w, mut al) = (0.0, 0.0, 0.0);
        let mut p = [[0.0; 2]; LINKS + 1];
        let mut a = [[0.0; 2]; LINKS + 1];
        for i in 0..LINKS {
            th += q[i];
            w += qd[i];
            al += qdd[i];
            let (s, c) = th.sin_cos();
            let l = self.length[i];
            p[i + 1] = [p[i][0] + l * c, p[i][1] + l * s];
            a[i + 1] = [
                a[i][0] + l * (-al * s - w * w * c),
                a[i][1] + l * (al * c - w * w * s),
            ];
        }
        for k in 0..LINKS {
            let mut t = 0.0;
            for i in k..LINKS {
                let r = [p[i + 1][0] - p[k][0], p[i + 1][1] - p[k][1]];
                let f = [self.mass[i] * a[i + 1][0], self.mass[i] * (a[i + 1][1] + G)];
                t += r[0] * f[1] - r[1] * f[0];
            }
            tau[k] = t;
        }
        Ok(())
    }
}

fn setup() -> (Chain, JointPath) {
    let chain = Chain {
        length: [0.4, 0.35, 0.3, 0.25, 0.2, 0.15, 0.1],
        mass: [4.0, 3.5, 3.0, 2.0, 1.5, 1.0, 0.8],
    };
    let n = 1001;
    let s: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    // From a folded pose to a stretched one through a lifted middle; rest at both ends.
    let q = s
        .iter()
        .flat_map(|&x| {
            let p = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
            (0..LINKS).map(move |m| {
                let m = m as f64;
                -0.6 + 0.2 * m + (1.2 - 0.1 * m) * p + 0.3 * (std::f64::consts::PI * p).sin()
            })
        })
        .collect();
    (chain, JointPath::new(s, LINKS, q, false).expect("the path"))
}

fn once<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let out = f();
    eprintln!(
        "{what}: one call {:.3} ms",
        start.elapsed().as_secs_f64() * 1e3
    );
    out
}

fn bench_path(c: &mut Criterion) {
    let (chain, path) = setup();
    let duration = 1.2;
    let friction = Friction::uniform(LINKS, 0.1, 0.0, 0.0);
    let source = RobotPath::new(&path, &chain, duration, friction).expect("the source");
    let problem = PathProblem::sample(&source).expect("the problem");
    let limits = Limits {
        torque: vec![200.0, 150.0, 100.0, 60.0, 35.0, 15.0, 5.0],
        speed: Some(vec![4.0; LINKS]),
        acceleration: None,
    };
    let settings = OptimalSettings::default();
    let mut g = c.benchmark_group("path");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    let r = once("optimal, 7-link chain, dynamics in the loop", || {
        optimal(&source, &limits, &settings).expect("optimal")
    });
    eprintln!("  bound {:.4}, {} refinements", r.bound, r.refinements);
    g.bench_function("optimal_7_joints_dynamics", |b| {
        b.iter(|| optimal(black_box(&source), &limits, &settings).expect("optimal"))
    });
    let r = once("optimal, 7-link chain, coefficients given", || {
        optimal(&problem, &limits, &settings).expect("optimal")
    });
    eprintln!("  bound {:.4}, {} refinements", r.bound, r.refinements);
    g.bench_function("optimal_7_joints_coefficients", |b| {
        b.iter(|| optimal(black_box(&problem), &limits, &settings).expect("optimal"))
    });
    let options = SmoothOptions {
        knots: 1000,
        ..SmoothOptions::default()
    };
    let bounds = SmoothLimits {
        joints: limits.clone(),
        ..SmoothLimits::default()
    };
    let r = once("smooth, 7-link chain, 1,000 knots", || {
        smooth(&problem, &bounds, &options).expect("smooth")
    });
    eprintln!(
        "  bound {:.4} (the last program's lambda {:.4}), {} solves, {} interior-point iterations",
        r.bound, r.grid_bound, r.iterations, r.solver_iterations
    );
    g.bench_function("smooth_7_joints_1000_knots", |b| {
        b.iter(|| smooth(black_box(&problem), &bounds, &options).expect("smooth"))
    });
    g.finish();
}

criterion_group!(benches, bench_path);
criterion_main!(benches);
