//! Benchmarks of the closed-loop simulator on the default robot:
//! - one Adept cycle at 4 Hz, full 11-body plant, RK4, controller at 10 kHz (LQR with observer,
//!   and PID), against the plant alone integrated over the same 2,500 RK4 steps in the same run
//!   (the ratio is the cost of the reference evaluation, inverse-dynamics feed-forward and
//!   controller on top of the plant);
//! - the whole Fig. 8 sweep (4 configurations x 13 frequencies, 3 cycles each), timed once.
//!
//! `cargo bench -p pmc-ctrl --bench sim`. Targets: one cycle < 10 ms; the sweep < 5 s on two
//! cores.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use pmc_ctrl::schedule::{Method, ScheduleSettings};
use pmc_ctrl::sim::{
    simulate, sweep, ControllerKind, ControllerSettings, SimulationSettings, SweepConfig,
    SweepSettings,
};
use pmc_dyn::simulate::state;
use pmc_dyn::{rk4_step, Dynamics};
use pmc_kin::{AdeptCycle, Joints, PmcParams};

fn bench_sim(c: &mut Criterion) {
    let params = PmcParams::default();
    let dynamics = Dynamics::new(&params);
    let traj = AdeptCycle::at_frequency(4.0).sample(1001).expect("cycle");
    let settings = SimulationSettings {
        cycles: 1,
        record: false,
        ..Default::default()
    };
    let mut g = c.benchmark_group("closed_loop_4hz_10khz");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));

    // Reference: the plant alone over the same 2,500 RK4 steps.
    let psi0 = dynamics
        .bodies
        .kin
        .inverse(&AdeptCycle::at_frequency(4.0).pick())
        .expect("pick");
    let x0 = state(&psi0, &Joints::zeros());
    let tau = dynamics
        .inverse_dynamics(&psi0, &Joints::zeros(), &Joints::zeros())
        .expect("static")
        .total;
    let plant = || {
        let mut x = x0;
        let mut f = |_t: f64, s: &pmc_dyn::State| dynamics.state_derivative(s, &tau);
        for k in 0..2500 {
            x = rk4_step(&mut f, k as f64 * 1e-4, &x, 1e-4).expect("plant");
        }
        x
    };
    let t0 = Instant::now();
    let reps = 20;
    for _ in 0..reps {
        black_box(plant());
    }
    let plant_ms = t0.elapsed().as_secs_f64() * 1e3 / reps as f64;
    g.bench_function("plant_only_2500_rk4_steps", |b| b.iter(plant));
    for kind in [ControllerKind::Lqr, ControllerKind::Pid] {
        let ctrl = ControllerSettings {
            kind,
            ..Default::default()
        };
        let t0 = Instant::now();
        for _ in 0..reps {
            black_box(simulate(&params, &dynamics, &traj, &ctrl, &settings).expect("simulate"));
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / reps as f64;
        eprintln!("{kind}: one 4 Hz cycle at 10 kHz: {ms:.2} ms (target 10 ms: {:.2}x of it); plant alone {plant_ms:.2} ms, ratio {:.2}", ms / 10.0, ms / plant_ms);
        g.bench_function(format!("{kind}_one_cycle"), |b| {
            b.iter(|| {
                simulate(&params, &dynamics, black_box(&traj), &ctrl, &settings).expect("simulate")
            })
        });
    }
    g.finish();

    let freqs: Vec<f64> = (0..13).map(|k| 1.0 + 0.25 * k as f64).collect();
    let t0 = Instant::now();
    let settings = SweepSettings {
        template: AdeptCycle::default(),
        samples: 1001,
        frequencies: freqs,
        configs: SweepConfig::paper(Method::Auto),
        schedule: ScheduleSettings::default(),
        simulation: SimulationSettings::default(),
    };
    let points = sweep(&params, &dynamics, &settings, &|| {}).expect("valid sweep settings");
    let s = t0.elapsed().as_secs_f64();
    let failed = points.iter().filter(|p| p.summary.is_none()).count();
    eprintln!("Fig. 8 sweep: {} runs (4 configurations x 13 frequencies x 3 cycles) in {s:.2} s on {} threads (target 5 s: {:.2}x of it), {failed} failed", points.len(), rayon::current_num_threads(), s / 5.0);
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
