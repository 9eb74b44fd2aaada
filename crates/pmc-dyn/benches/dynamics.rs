//! Benchmarks of the dynamic model on the default robot along the 1 Hz Adept cycle:
//! inverse dynamics per sample (from motor angles, forward kinematics included) and over a
//! 100,000-sample cycle, forward dynamics per call, and one RK4 step of the plant.
//! Throughput is in elements (samples, calls, steps), so criterion prints them per second.
//!
//! `cargo bench -p pmc-dyn --bench dynamics` (about 20 s). Targets: inverse dynamics < 1 us per
//! sample, forward dynamics < 2 us per call.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use pmc_dyn::simulate::state;
use pmc_dyn::{rk4_step, torque_trajectory, Dynamics};
use pmc_kin::{AdeptCycle, JointTrajectory, PmcParams};

/// The default robot's model and its joint trajectory of the 1 Hz Adept cycle at `samples` points.
fn setup(samples: usize) -> (Dynamics, JointTrajectory) {
    let dynamics = Dynamics::new(&PmcParams::default());
    let traj = AdeptCycle::at_frequency(1.0)
        .sample(samples)
        .and_then(|c| c.to_joint(&dynamics.bodies.kin))
        .expect("Adept cycle");
    (dynamics, traj)
}

fn inverse_dynamics(c: &mut Criterion) {
    let (dynamics, traj) = setup(1001);
    let n = traj.len();
    let mut g = c.benchmark_group("inverse_dynamics");
    g.throughput(Throughput::Elements(1));
    let mut k = 0;
    g.bench_function("per_sample", |b| {
        b.iter(|| {
            k = (k + 1) % n;
            dynamics.inverse_dynamics(
                black_box(&traj.psi()[k]),
                black_box(&traj.psi_d()[k]),
                black_box(&traj.psi_dd()[k]),
            )
        })
    });
    g.finish();

    let (dynamics, traj) = setup(100_000);
    let mut g = c.benchmark_group("torque_trajectory");
    // ~0.1 s per iteration: flat sampling keeps the run to sample_size iterations.
    g.sampling_mode(SamplingMode::Flat)
        .throughput(Throughput::Elements(traj.len() as u64));
    g.bench_function("adept_100k", |b| {
        b.iter(|| torque_trajectory(&dynamics, black_box(&traj)).expect("torques"))
    });
    g.finish();
}

fn forward_dynamics(c: &mut Criterion) {
    let (dynamics, traj) = setup(1001);
    let n = traj.len();
    let tau: Vec<_> = torque_trajectory(&dynamics, &traj)
        .expect("torques")
        .iter()
        .map(|b| b.total)
        .collect();
    let mut g = c.benchmark_group("forward_dynamics");
    g.throughput(Throughput::Elements(1));
    let mut k = 0;
    g.bench_function("per_call", |b| {
        b.iter(|| {
            k = (k + 1) % n;
            dynamics.forward_dynamics(
                black_box(&traj.psi()[k]),
                black_box(&traj.psi_d()[k]),
                black_box(&tau[k]),
            )
        })
    });
    g.finish();

    // One RK4 step (four state derivatives) of the plant under the torque of its sample.
    let dt = 1e-4;
    let mut g = c.benchmark_group("rk4_step");
    g.throughput(Throughput::Elements(1));
    let mut k = 0;
    g.bench_function("plant", |b| {
        b.iter(|| {
            k = (k + 1) % n;
            let x = state(&traj.psi()[k], &traj.psi_d()[k]);
            let tau = tau[k];
            let mut f = |_t: f64, s: &_| dynamics.state_derivative(s, &tau);
            rk4_step(&mut f, traj.t()[k], black_box(&x), dt)
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = inverse_dynamics, forward_dynamics
}
criterion_main!(benches);
