//! Every figure of a schedule is a figure of the motion as run: the peak torque that
//! `schedule` reports equals the peak of the closed-loop simulator's feed-forward torque when the
//! scheduled trajectory is run at 20 kHz (twice the evaluation rate, so half the control
//! instants fall between the schedule's samples), for every method at 1, 2, 3 and 4 Hz; the
//! optimal's within 0.5 % of its grid bound; `smooth` without a torque-rate bound within 1.5 %
//! of the bound on a 4,001-sample grid at 1 and 3 Hz (and what the default rate bound costs).

use std::sync::OnceLock;

use pmc_ctrl::schedule::optimal::{optimal_retiming, REFINE_TOLERANCE};
use pmc_ctrl::schedule::{schedule, Method, RateBound, Schedule, ScheduleSettings};
use pmc_ctrl::sim::{simulate, ControllerKind, ControllerSettings, SimulationSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

fn params() -> &'static (PmcParams, Dynamics) {
    static P: OnceLock<(PmcParams, Dynamics)> = OnceLock::new();
    P.get_or_init(|| {
        let p = PmcParams::default();
        let d = Dynamics::new(&p);
        (p, d)
    })
}

const METHODS: [Method; 6] = [
    Method::None,
    Method::Table1,
    Method::Auto,
    Method::Optimized,
    Method::Optimal,
    Method::Smooth,
];

fn scheduled(f: f64, method: Method) -> Schedule {
    let (p, d) = params();
    let traj = AdeptCycle::at_frequency(f).sample(1001).unwrap();
    let settings = ScheduleSettings {
        method,
        max_iterations: 150,
        ..ScheduleSettings::default()
    };
    schedule(d, &p.motor, &traj, &settings).unwrap()
}

/// Peak `|tau_ff|` over one cycle of the feed-forward-only simulation at `rate` Hz.
fn simulated_peak(s: &Schedule, rate: f64) -> f64 {
    let (p, d) = params();
    let controller = ControllerSettings {
        kind: ControllerKind::FeedForward,
        sample_rate: rate,
        ..ControllerSettings::default()
    };
    let sim = SimulationSettings {
        cycles: 1,
        saturate: false,
        ..SimulationSettings::default()
    };
    let run = simulate(p, d, &s.motion(), &controller, &sim).unwrap();
    run.history
        .tau_ff
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.amax()))
}

#[test]
fn reported_peak_torque_is_the_peak_the_simulator_commands() {
    let (p, _) = params();
    for f in [1.0, 2.0, 3.0, 4.0] {
        for method in METHODS {
            let s = scheduled(f, method);
            assert!(s.after.cartesian.t()[1] <= 1.0 / 10_000.0);
            let reported = s.after.effort.peak_torque_ratio * p.motor.peak_torque;
            let sim = simulated_peak(&s, 20_000.0);
            eprintln!(
                "{f} Hz {method}: reported {reported:.4} N m, simulated at 20 kHz {sim:.4} N m \
                 ({:+.3} %), cut as run {:.1} %{}",
                100.0 * (sim / reported - 1.0),
                100.0 * s.peak_torque_reduction().unwrap(),
                s.optimal_bound.map_or(String::new(), |b| format!(
                    ", grid bound {:.4} N m",
                    b * p.motor.peak_torque
                ))
            );
            assert!(
                (sim / reported - 1.0).abs() < 0.01,
                "{f} Hz {method}: reported {reported} vs simulated {sim}"
            );
            // The optimal's own motion, as run, is within 0.5 % of its grid bound.
            if let Some(b) = s.optimal_bound {
                let bound = b * p.motor.peak_torque;
                assert!(
                    sim <= bound * 1.005,
                    "{f} Hz optimal: simulated {sim} over its bound {bound}"
                );
            }
        }
    }
}

/// `smooth` as the controller runs it (the feed-forward simulator at 20 kHz) against the bound
/// (`optimal` on the path at 4,001 samples; its own grid error, the change from 2,001 samples, is
/// printed: the bound converges from above at first order): without a torque-rate bound within
/// 1.5 % of it at 1 and 3 Hz, and not below it by more than its grid error. With the default
/// bound (`DEFAULT_RELATIVE_TORQUE_RATE` times the unscheduled peak torque rate) the figure is
/// printed: the price of the smoother torque.
#[test]
fn smooth_as_run_is_within_one_and_a_half_percent_of_the_bound() {
    let (p, d) = params();
    for f in [1.0, 3.0] {
        let cycle = AdeptCycle::at_frequency(f);
        let bound = |n: usize| {
            optimal_retiming(d, &p.motor, &cycle.sample(n).unwrap(), 40, 10.0)
                .unwrap()
                .bound
                * p.motor.peak_torque
        };
        let (coarse, bound) = (bound(2001), bound(4001));
        let traj = cycle.sample(1001).unwrap();
        let mut settings = ScheduleSettings {
            method: Method::Smooth,
            ..ScheduleSettings::default()
        };
        let rated = simulated_peak(&schedule(d, &p.motor, &traj, &settings).unwrap(), 20_000.0);
        settings.smooth.relative_torque_rate_limit = None;
        let free = schedule(d, &p.motor, &traj, &settings).unwrap();
        assert!(free.rate_bounds.is_empty());
        let sim = simulated_peak(&free, 20_000.0);
        eprintln!(
            "{f} Hz: bound {bound:.5} N m at 4001 samples ({:+.3} % from 2001); smooth as run at \
             20 kHz {sim:.5} N m ({:+.3} %) without a rate bound, {rated:.5} N m ({:+.3} %) with \
             the default one",
            100.0 * (bound / coarse - 1.0),
            100.0 * (sim / bound - 1.0),
            100.0 * (rated / bound - 1.0)
        );
        assert!(
            sim <= 1.015 * bound,
            "{f} Hz: smooth {sim} vs the bound {bound}"
        );
        assert!(
            sim >= bound * (1.0 - 5e-3),
            "{f} Hz: smooth {sim} below the bound {bound}"
        );
    }
}

/// The optimal's realising motion keeps its bound between its grid points (checkpoints inside
/// every step, after refinement), and the bound converges as the grid is refined: N, 2N and 4N
/// samples of the same path.
#[test]
fn optimal_holds_its_bound_between_grid_points() {
    let (p, d) = params();
    for f in [1.0, 3.0] {
        let cycle = AdeptCycle::at_frequency(f);
        let mut bounds = Vec::new();
        for n in [501, 1001, 2001] {
            let traj = cycle.sample(n).unwrap();
            let t0 = std::time::Instant::now();
            let r = optimal_retiming(d, &p.motor, &traj, 40, 10.0).unwrap();
            eprintln!(
                "{f} Hz, {n} samples: bound {:.6}, between/bound {:.5}, refinements {}, knots {}, {:?}",
                r.bound,
                r.between_ratio,
                r.refinements,
                r.profile.knots().len(),
                t0.elapsed()
            );
            assert!(
                r.between_ratio <= 1.0 + 2.0 * REFINE_TOLERANCE,
                "{}",
                r.between_ratio
            );
            bounds.push(r.bound);
        }
        // Converging: each refinement of the grid moves the bound less than the last did, and
        // by less than 1 %.
        let (d1, d2) = ((bounds[1] - bounds[0]).abs(), (bounds[2] - bounds[1]).abs());
        eprintln!("{f} Hz: bound changes {d1:.2e} (N -> 2N), {d2:.2e} (2N -> 4N)");
        assert!(
            d2 <= d1 + 1e-6 * bounds[2] && d2 < 1e-2 * bounds[2],
            "{bounds:?}"
        );
    }
}

/// The trade-off behind the default torque-rate bound of `smooth`: peak torque against the
/// bound, and the closed-loop tracking error (LQR, 10 kHz, saturation on, 3 cycles) against it.
/// A measurement, run on demand: `cargo test --release -p pmc-ctrl --test as_run -- --ignored
/// --nocapture smooth_rate_tradeoff`.
#[test]
#[ignore]
fn smooth_rate_tradeoff() {
    let (p, d) = params();
    for f in [1.0, 4.0] {
        let traj = AdeptCycle::at_frequency(f).sample(1001).unwrap();
        let none = schedule(
            d,
            &p.motor,
            &traj,
            &ScheduleSettings {
                method: Method::None,
                ..ScheduleSettings::default()
            },
        )
        .unwrap();
        eprintln!(
            "{f} Hz unscheduled: peak {:.4}, torque rate {:.1} N m/s",
            none.after.effort.peak_torque_ratio,
            none.after
                .effort
                .peak_torque_rate
                .iter()
                .fold(0.0_f64, |m, &v| m.max(v))
        );
        // `None`: the default bound (twice the unscheduled peak torque rate); `Some(0.0)`: no
        // bound; `Some(r)`: r f^2 N m/s.
        for limit in [
            None,
            Some(0.0),
            Some(400.0),
            Some(100.0),
            Some(50.0),
            Some(20.0),
        ] {
            let mut settings = ScheduleSettings {
                method: Method::Smooth,
                ..ScheduleSettings::default()
            };
            match limit {
                Some(0.0) => settings.smooth.relative_torque_rate_limit = None,
                Some(r) => settings.smooth.torque_rate_limit = Some(r * f * f),
                None => {}
            }
            let limit = limit.map(|r| r * f * f);
            let t0 = std::time::Instant::now();
            let s = match schedule(d, &p.motor, &traj, &settings) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("{f} Hz R {limit:?}: {e}");
                    continue;
                }
            };
            let el = t0.elapsed();
            let run = simulate(
                p,
                d,
                &s.motion(),
                &ControllerSettings::default(),
                &SimulationSettings {
                    record: false,
                    ..SimulationSettings::default()
                },
            );
            let rate = s
                .after
                .effort
                .peak_torque_rate
                .iter()
                .fold(0.0_f64, |m, &v| m.max(v));
            match run {
                Ok(r) => eprintln!(
                    "{f} Hz R {:?} N m/s: peak {:.4} of motor peak, torque rate {rate:.1} N m/s, jerk {:.3e}, LQR max error {:.4} mm rms {:.4} mm, limits_ok {}, {el:?}",
                    limit,
                    s.after.effort.peak_torque_ratio,
                    s.after.effort.peak_jerk.iter().fold(0.0_f64, |m, &v| m.max(v)),
                    r.summary.tracking_error.position_max_mm,
                    r.summary.tracking_error.position_rms_mm,
                    r.summary.limits_ok
                ),
                Err(e) => eprintln!("{f} Hz R {limit:?}: peak {:.4}, rate {rate:.1}: run failed: {e}", s.after.effort.peak_torque_ratio),
            }
        }
    }
}

/// The 4 Hz claim: unscheduled, the default robot needs 4.9 N m at 4 Hz on 3.82 N m motors
/// and cannot follow the cycle with the torque saturated; the `smooth` schedule (default rate
/// bound) runs it in closed loop (LQR, 10 kHz, saturation on, 3 cycles) within peak torque and
/// maximum speed. What remains over its rating is the RMS torque (thermal), which no re-timing at
/// this cycle time removes.
#[test]
fn smooth_runs_the_adept_cycle_at_4_hz_within_peak_torque_and_speed() {
    let (p, d) = params();
    let s = scheduled(4.0, Method::Smooth);
    let run = simulate(
        p,
        d,
        &s.motion(),
        &ControllerSettings::default(),
        &SimulationSettings::default(),
    )
    .unwrap();
    let sum = &run.summary;
    let commanded = run
        .history
        .tau_commanded
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.amax()));
    eprintln!(
        "4 Hz smooth, LQR 10 kHz, saturation on, 3 cycles: planned peak {:.3} N m, commanded peak {commanded:.3} N m \
         (motor peak {}), tracking max {:.4} mm rms {:.4} mm, violations {:?}",
        s.after.effort.peak_torque_ratio * p.motor.peak_torque,
        p.motor.peak_torque,
        sum.tracking_error.position_max_mm,
        sum.tracking_error.position_rms_mm,
        sum.violations.iter().map(|v| v.to_string()).collect::<Vec<_>>()
    );
    assert!(commanded < p.motor.peak_torque, "{commanded}");
    assert!(sum
        .violations
        .iter()
        .all(|v| v.limit == pmc_dyn::Limit::RmsTorque));
    assert!(sum.tracking_error.position_max_mm < 0.1);
}

/// A torque-rate bound of `smooth` holds as run: on the controller's grid, uniform in time at
/// the evaluation rate, not only on the solver's dense grid (uniform in `s`, whose intervals are
/// long in time next to the rest points). At 1 Hz and 5x the unscheduled peak rate the dense
/// check alone let the rate as run reach 1.044x the bound.
#[test]
fn smooth_torque_rate_bound_holds_as_run() {
    let (p, d) = params();
    let traj = AdeptCycle::at_frequency(1.0).sample(1001).unwrap();
    let none = scheduled(1.0, Method::None);
    let unscheduled = none
        .after
        .effort
        .peak_torque_rate
        .iter()
        .fold(0.0_f64, |m, &v| m.max(v));
    for k in [1.5, 5.0] {
        let mut settings = ScheduleSettings {
            method: Method::Smooth,
            ..ScheduleSettings::default()
        };
        settings.smooth.torque_rate_limit = Some(k * unscheduled);
        let tolerance = settings.smooth.rate_tolerance;
        let s = schedule(d, &p.motor, &traj, &settings).unwrap();
        let as_run = s
            .after
            .effort
            .peak_torque_rate
            .iter()
            .fold(0.0_f64, |m, &v| m.max(v));
        assert!(
            as_run <= (1.0 + tolerance) * k * unscheduled,
            "{k}x: as run {as_run} N m/s against the bound {}",
            k * unscheduled
        );
        assert!((s.scheduled_cycle_time() - 1.0).abs() < 1e-9);
        // And the schedule says so.
        assert_eq!(s.rate_bounds.len(), 1);
        let check = s.rate_bounds[0];
        assert_eq!(check.bound, RateBound::TorqueRate);
        assert_eq!((check.limit, check.as_run), (k * unscheduled, as_run));
        assert!(check.met, "{k}x: {check}");
    }
}

/// A rate bound that `smooth` cannot keep as run is reported, not passed over: on a coarse path
/// (51 samples at 1 Hz) the default bound (2x the unscheduled peak torque rate) is exceeded
/// many times over as run; the schedule's `rate_bounds` names the bound, the rate as run and
/// the ratio, with `met` false. Methods without a rate bound report none.
#[test]
fn smooth_reports_a_rate_bound_unmet_as_run() {
    let (p, d) = params();
    let traj = AdeptCycle::at_frequency(1.0).sample(51).unwrap();
    let settings = ScheduleSettings {
        method: Method::Smooth,
        ..ScheduleSettings::default()
    };
    let s = schedule(d, &p.motor, &traj, &settings).unwrap();
    let max4 = |v: &[f64; 4]| v.iter().fold(0.0_f64, |m, &x| m.max(x));
    let limit = 2.0 * max4(&s.before.effort.peak_torque_rate);
    let as_run = max4(&s.after.effort.peak_torque_rate);
    assert_eq!(s.rate_bounds.len(), 1, "{:?}", s.rate_bounds);
    let check = s.rate_bounds[0];
    assert_eq!(check.bound, RateBound::TorqueRate);
    assert!((check.limit / limit - 1.0).abs() < 1e-12, "{check}");
    assert_eq!(check.as_run, as_run);
    assert_eq!(check.ratio, as_run / check.limit);
    assert!(
        check.ratio > 1.0 + settings.smooth.rate_tolerance,
        "{check}"
    );
    assert!(!check.met, "{check}");
    assert!(check.to_string().contains("NOT MET"), "{check}");
    let auto = ScheduleSettings::default();
    assert!(schedule(d, &p.motor, &traj, &auto)
        .unwrap()
        .rate_bounds
        .is_empty());
}
