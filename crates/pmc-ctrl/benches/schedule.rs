//! Benchmarks of velocity scheduling on the default robot's 1 Hz Adept cycle:
//! - `auto` on a 2,000-sample cycle: evaluation of the original trajectory, critical points,
//!   regions, retiming and evaluation of the result (the whole `schedule` call);
//! - `optimal` on a 1,000-point grid (1,000-sample cycle): the whole `schedule` call, and the
//!   optimal re-timing alone (`optimal::optimal_retiming`, 3 friction passes x 40 bisection
//!   steps of TOPP-RA's two passes) on a pre-evaluated trajectory.
//!
//! - `optimized` on 1,001 and 16,001 samples (the whole `schedule` call);
//! - `smooth` alone, and the as-run evaluation of a 1 s cycle at 10 kHz.
//!
//! `cargo bench -p pmc-ctrl --bench schedule` (about a minute). Targets: auto < 5 ms,
//! optimal < 100 ms, as-run evaluation < 5 ms. Before criterion's statistics, one timed call of each is printed.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use pmc_ctrl::schedule::{evaluate, optimal::optimal_retiming, schedule, Method, ScheduleSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, CartesianTrajectory, Motor, PmcParams};

fn setup(samples: usize) -> (Dynamics, Motor, CartesianTrajectory) {
    let p = PmcParams::default();
    let traj = AdeptCycle::at_frequency(1.0)
        .sample(samples)
        .expect("Adept cycle");
    (Dynamics::new(&p), p.motor.clone(), traj)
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

fn bench_schedule(c: &mut Criterion) {
    let mut g = c.benchmark_group("schedule");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500));

    let (dynamics, motor, traj) = setup(2000);
    let auto = ScheduleSettings {
        method: Method::Auto,
        ..ScheduleSettings::default()
    };
    let s = once("auto, 2000 samples", || {
        schedule(&dynamics, &motor, &traj, &auto).expect("auto")
    });
    eprintln!(
        "  auto: {} regions, peak torque ratio {:.4} -> {:.4}",
        s.regions.len(),
        s.before.effort.peak_torque_ratio,
        s.after.effort.peak_torque_ratio
    );
    g.bench_function("auto_2000_samples", |b| {
        b.iter(|| schedule(black_box(&dynamics), &motor, black_box(&traj), &auto).expect("auto"))
    });

    let (dynamics, motor, traj) = setup(1000);
    let optimal = ScheduleSettings {
        method: Method::Optimal,
        ..ScheduleSettings::default()
    };
    let s = once("optimal, 1000 samples", || {
        schedule(&dynamics, &motor, &traj, &optimal).expect("optimal")
    });
    eprintln!(
        "  optimal: bound {:.4} (none {:.4})",
        s.optimal_bound.unwrap_or(f64::NAN),
        s.before.effort.peak_torque_ratio
    );
    g.sampling_mode(SamplingMode::Flat);
    g.bench_function("optimal_1000_samples", |b| {
        b.iter(|| {
            schedule(black_box(&dynamics), &motor, black_box(&traj), &optimal).expect("optimal")
        })
    });
    let (iterations, speedup) = (optimal.bisection_iterations, optimal.max_speedup);
    once("optimal_retiming alone, 1000 points", || {
        optimal_retiming(&dynamics, &motor, &traj, iterations, speedup).expect("optimal")
    });
    g.bench_function("optimal_retiming_1000_points", |b| {
        b.iter(|| {
            optimal_retiming(
                black_box(&dynamics),
                &motor,
                black_box(&traj),
                iterations,
                speedup,
            )
            .expect("optimal")
        })
    });
    g.finish();
}

/// `optimized` (Nelder-Mead over the Gaussian regions from `auto`, default 400 iterations, the
/// result evaluated as run at 10 kHz): the whole `schedule` call on 1,001 and 16,001 samples.
fn bench_optimized(c: &mut Criterion) {
    let mut g = c.benchmark_group("optimized");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .measurement_time(Duration::from_secs(5))
        .warm_up_time(Duration::from_millis(500));
    let settings = ScheduleSettings {
        method: Method::Optimized,
        ..ScheduleSettings::default()
    };
    for samples in [1001, 16001] {
        let (dynamics, motor, traj) = setup(samples);
        let name = format!("optimized_{samples}_samples");
        g.bench_function(&name, |b| {
            b.iter(|| {
                schedule(black_box(&dynamics), &motor, black_box(&traj), &settings)
                    .expect("optimized")
            })
        });
        let s = schedule(&dynamics, &motor, &traj, &settings).expect("optimized");
        eprintln!(
            "  {name}: cut as run {:.2} % (peak torque ratio {:.5} -> {:.5})",
            100.0 * s.peak_torque_reduction().unwrap(),
            s.before.effort.peak_torque_ratio,
            s.after.effort.peak_torque_ratio
        );
    }
    g.finish();
}

/// `smooth`: the smooth re-timing alone (`smooth::smooth_retiming`, 1,000 B-spline
/// coefficients, 2 collocation points per span, warm start on 250) on the path of a
/// pre-evaluated 1,001-sample cycle, without and with a 20 N m/s torque-rate bound.
fn bench_smooth(c: &mut Criterion) {
    use pmc_ctrl::schedule::smooth::{smooth_retiming, PathCoefficients, SmoothSettings};
    let mut g = c.benchmark_group("smooth");
    g.sample_size(10)
        .sampling_mode(SamplingMode::Flat)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_millis(500));
    let (dynamics, motor, traj) = setup(1001);
    let before = evaluate(&dynamics, &motor, traj).expect("evaluate");
    let path = PathCoefficients::from_evaluated(&dynamics, &before).expect("path");
    for (name, rate) in [
        ("smooth_1000_knots", None),
        ("smooth_1000_knots_rate_20", Some(20.0)),
    ] {
        let settings = SmoothSettings {
            knots: 1000,
            torque_rate_limit: rate,
            ..SmoothSettings::default()
        };
        let r = once(name, || {
            smooth_retiming(&path, &motor, &settings).expect("smooth")
        });
        eprintln!(
            "  {name}: bound {:.5} (grid {:.5}), {} solves, {} interior-point iterations, rate {:.2} N m/s",
            r.bound, r.grid_bound, r.iterations, r.solver_iterations, r.check.torque_rate
        );
        g.bench_function(name, |b| {
            b.iter(|| smooth_retiming(black_box(&path), &motor, &settings).expect("smooth"))
        });
    }
    g.finish();
}

/// The as-run evaluation of a 1 s cycle at 10 kHz (`evaluate_as_run`: exact resampling of the
/// motion, inverse kinematics and dynamics at 10,001 samples, the effort), on the `auto`
/// schedule (Gaussian clock), the `optimal` one (piecewise-constant path acceleration) and the
/// default `smooth` one (B-spline clock). Target < 5 ms.
fn bench_as_run(c: &mut Criterion) {
    use pmc_ctrl::schedule::evaluate_as_run;
    let (dynamics, motor, traj) = setup(1001);
    let mut g = c.benchmark_group("as_run");
    g.sample_size(20).measurement_time(Duration::from_secs(2));
    for (name, method) in [
        ("evaluate_1s_at_10kHz", Method::Auto),
        ("evaluate_1s_at_10kHz_optimal", Method::Optimal),
        ("evaluate_1s_at_10kHz_smooth", Method::Smooth),
    ] {
        let s = schedule(
            &dynamics,
            &motor,
            &traj,
            &ScheduleSettings {
                method,
                ..ScheduleSettings::default()
            },
        )
        .expect("schedule");
        once(
            &format!("as-run evaluation, 1 s at 10 kHz, {method}"),
            || evaluate_as_run(&dynamics, &motor, &s.motion(), 10_000.0).expect("as run"),
        );
        g.bench_function(name, |b| {
            b.iter(|| evaluate_as_run(black_box(&dynamics), &motor, &s.motion(), 10_000.0))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_schedule,
    bench_optimized,
    bench_smooth,
    bench_as_run
);
criterion_main!(benches);
