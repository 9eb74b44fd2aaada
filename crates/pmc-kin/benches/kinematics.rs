//! Throughput of the exact kinematics: inverse kinematics with the velocity and acceleration
//! maps (`Kinematics::joint_state`) per sample, and the whole-trajectory conversion
//! `CartesianTrajectory::to_joint` over a 100,000-sample Adept cycle. Criterion reports the
//! samples per second as `thrpt` (Throughput::Elements). Kept short: 3 s of measurement, 20
//! samples per benchmark.

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use pmc_kin::{AdeptCycle, Kinematics, PmcParams, Pose};
use std::hint::black_box;
use std::time::Duration;

fn joint_state(c: &mut Criterion) {
    let kin = Kinematics::new(&PmcParams::default());
    // 1000 distinct states spread over the 1 Hz cycle, so that the branch pattern of the time
    // law (rest, vertical only, blend, horizontal) is sampled as it occurs.
    let cycle = AdeptCycle::at_frequency(1.0);
    let states: Vec<(Pose, Pose, Pose)> =
        (0..1000).map(|k| cycle.pose(k as f64 / 1000.0)).collect();
    let mut g = c.benchmark_group("joint_state");
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
        .sample_size(20);
    g.throughput(Throughput::Elements(states.len() as u64));
    g.bench_function("adept_1000_samples", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for (x, xd, xdd) in &states {
                let js = kin
                    .joint_state(black_box(x), black_box(xd), black_box(xdd))
                    .unwrap();
                acc += js.psi_dd[0];
            }
            black_box(acc)
        })
    });
    g.finish();
}

fn to_joint(c: &mut Criterion) {
    let kin = Kinematics::new(&PmcParams::default());
    let n = 100_000;
    let traj = AdeptCycle::at_frequency(3.0).sample(n).unwrap();
    let mut g = c.benchmark_group("to_joint");
    // ~20 ms per iteration: flat sampling keeps 20 samples within the 3 s budget.
    g.measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
        .sample_size(20)
        .sampling_mode(SamplingMode::Flat);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("adept_100k_samples", |b| {
        b.iter(|| black_box(traj.to_joint(black_box(&kin)).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, joint_state, to_joint);
criterion_main!(benches);
