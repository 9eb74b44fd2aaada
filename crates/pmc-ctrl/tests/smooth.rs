//! Integration tests of the smooth re-timing (`pmc_ctrl::schedule::smooth`) on the default
//! robot's Adept cycle at 1 Hz (1001 samples):
//! - the cycle time of every solution is 1 (normalised) to 1e-9;
//! - the reported bound is the dense-grid bound, and an independent check on a path sampled
//!   ten times finer (so that the path coefficients are hardly interpolated) agrees with it;
//! - with no rate bound, the bound falls towards the `optimal` method's as the knots increase,
//!   and lies well below the unscheduled cycle's;
//! - with a torque-rate bound R the dense-grid torque rate is within 1 % of R, and the bound
//!   rises as R falls; a jerk bound likewise;
//! - the solution is well behaved at the rest points (s = 0 and 0.5);
//! - bad settings and paths give named errors, an infeasible rate bound an error;
//! - with `rms_torque_limit` at 3 Hz (where the smooth schedule without it runs over the rated
//!   torque) the RMS torque as run and in the feed-forward simulation is within 1 % of rated,
//!   and the peak no lower than without the limit; a rated torque far below gravity's torque
//!   is an infeasibility error naming the RMS limit.

use std::sync::OnceLock;

use pmc_ctrl::path::PathError;
use pmc_ctrl::schedule::smooth::{
    check_dense, smooth_retiming, PathCoefficients, PeriodicBSpline, SmoothSettings, SmoothSolution,
};
use pmc_ctrl::schedule::{evaluate, schedule, Evaluated, Method, ScheduleError, ScheduleSettings};
use pmc_ctrl::sim::{simulate, ControllerKind, ControllerSettings, SimulationSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, Motor, PmcParams};

struct Setup {
    dynamics: Dynamics,
    motor: Motor,
    before: Evaluated,
    path: PathCoefficients,
}

fn path_of(dynamics: &Dynamics, motor: &Motor, samples: usize) -> (Evaluated, PathCoefficients) {
    let traj = AdeptCycle::at_frequency(1.0)
        .sample(samples)
        .expect("Adept cycle");
    let before = evaluate(dynamics, motor, traj).expect("evaluate");
    let path = PathCoefficients::from_evaluated(dynamics, &before).expect("path");
    (before, path)
}

fn setup() -> &'static Setup {
    static S: OnceLock<Setup> = OnceLock::new();
    S.get_or_init(|| {
        let p = PmcParams::default();
        let dynamics = Dynamics::new(&p);
        let motor = p.motor.clone();
        let (before, path) = path_of(&dynamics, &motor, 1001);
        Setup {
            dynamics,
            motor,
            before,
            path,
        }
    })
}

fn solve(settings: &SmoothSettings) -> SmoothSolution {
    let s = setup();
    smooth_retiming(&s.path, &s.motor, settings).expect("smooth re-timing")
}

fn with_knots(knots: usize) -> SmoothSettings {
    SmoothSettings {
        knots,
        ..SmoothSettings::default()
    }
}

fn assert_solution(r: &SmoothSolution, settings: &SmoothSettings) {
    let s = setup();
    assert!(
        (r.cycle_time - 1.0).abs() <= 1e-9,
        "cycle time {}",
        r.cycle_time
    );
    assert!(
        (r.spline.cycle_time() - 1.0).abs() <= 1e-9,
        "spline cycle time {}",
        r.spline.cycle_time()
    );
    let intervals = settings.knots * settings.collocation * settings.dense_factor;
    let check = check_dense(&s.path, &s.motor, &r.spline, intervals).expect("check");
    assert_eq!(check.bound, r.bound);
    assert!(r.bound.is_finite() && r.grid_bound.is_finite());
    // The dense bound is at least the program's, and within the refinement tolerance of it.
    assert!(
        r.bound >= r.grid_bound * (1.0 - 1e-6),
        "{} {}",
        r.bound,
        r.grid_bound
    );
    assert!(
        r.bound <= r.grid_bound * 1.002,
        "{} {}",
        r.bound,
        r.grid_bound
    );
    assert!(check.beta_range[0] >= settings.min_beta);
    if settings.speed_limit {
        assert!(check.speed_ratio <= 1.0 + 1e-3);
    }
}

#[test]
fn no_rate_bound_approaches_optimal() {
    let s = setup();
    let optimal = schedule(
        &s.dynamics,
        &s.motor,
        &s.before.cartesian,
        &ScheduleSettings {
            method: Method::Optimal,
            ..ScheduleSettings::default()
        },
    )
    .expect("optimal")
    .optimal_bound
    .expect("optimal bound");
    let none = s.before.effort.peak_torque_ratio;
    let mut bounds = Vec::new();
    for knots in [100, 200, 400] {
        let settings = with_knots(knots);
        let r = solve(&settings);
        assert!(r.converged);
        assert_solution(&r, &settings);
        eprintln!(
            "knots {knots}: bound {:.5} (grid {:.5}), {} solves, optimal {optimal:.5}, none {none:.5}",
            r.bound, r.grid_bound, r.iterations
        );
        bounds.push(r.bound);
    }
    // Falls with the knots, towards the optimal re-timing's bound (the test prints each bound
    // with the optimal and the unscheduled ones, `--nocapture`). The smooth
    // bound may fall below `optimal`'s: that one is exact for piecewise-constant path
    // accelerations on its grid, not a lower bound over all smooth re-timings.
    assert!(bounds[1] <= bounds[0] * (1.0 + 1e-4) && bounds[2] <= bounds[1] * (1.0 + 1e-4));
    assert!(
        (bounds[2] / optimal - 1.0).abs() < 0.01,
        "{bounds:?} vs {optimal}"
    );
    assert!(bounds[2] < 0.6 * none);
}

#[test]
fn finer_path_agrees() {
    // Check the 1001-sample solution on a path sampled 10 times finer: the coefficients there
    // are (nearly) exact, not interpolated.
    let s = setup();
    let settings = SmoothSettings::default();
    let r = solve(&settings);
    let (_, fine) = path_of(&s.dynamics, &s.motor, 10_001);
    let check = check_dense(&fine, &s.motor, &r.spline, 100_000).expect("check");
    eprintln!(
        "bound {:.6}, on the 10x finer path {:.6}",
        r.bound, check.bound
    );
    assert!((check.bound / r.bound - 1.0).abs() < 2e-3);
}

#[test]
fn torque_rate_bound_holds() {
    let mut last = 0.0;
    for rate in [100.0, 50.0, 20.0] {
        let settings = SmoothSettings {
            torque_rate_limit: Some(rate),
            ..SmoothSettings::default()
        };
        let r = solve(&settings);
        assert_solution(&r, &settings);
        eprintln!(
            "R {rate}: bound {:.5}, dense rate {:.3} N m/s, {} solves, converged {}",
            r.bound, r.check.torque_rate, r.iterations, r.converged
        );
        assert!(r.converged);
        assert!(
            r.check.torque_rate <= rate * 1.01,
            "{}",
            r.check.torque_rate
        );
        assert!(r.bound >= last * (1.0 - 1e-4));
        last = r.bound;
    }
}

#[test]
fn jerk_bound_holds() {
    let settings = SmoothSettings {
        jerk_limit: Some(2.0e5),
        ..SmoothSettings::default()
    };
    let r = solve(&settings);
    assert_solution(&r, &settings);
    eprintln!(
        "J 2e5: bound {:.5}, dense jerk {:.4e} rad/s^3, {} solves",
        r.bound, r.check.jerk, r.iterations
    );
    assert!(r.converged);
    assert!(r.check.jerk <= 2.0e5 * 1.01);
}

#[test]
fn rest_points_are_well_behaved() {
    let r = solve(&SmoothSettings {
        torque_rate_limit: Some(50.0),
        ..SmoothSettings::default()
    });
    for s0 in [0.0, 0.5, 1.0] {
        let (b, d1, d2) = r.spline.eval(s0);
        assert!(b.is_finite() && d1.is_finite() && d2.is_finite());
        assert!(b > 0.1 && b < 100.0, "beta({s0}) = {b}");
    }
    // Periodic: the same at 0 and 1.
    assert_eq!(r.spline.eval(0.0), r.spline.eval(1.0));
}

#[test]
fn bad_settings_are_errors() {
    let s = setup();
    let bad =
        |settings: SmoothSettings, key: &str| match smooth_retiming(&s.path, &s.motor, &settings) {
            Err(ScheduleError::Invalid { key: k, .. }) => assert_eq!(k, key),
            other => panic!("{key}: expected an invalid setting, got {other:?}"),
        };
    let d = SmoothSettings::default;
    bad(SmoothSettings { knots: 3, ..d() }, "smooth.knots");
    bad(
        SmoothSettings {
            collocation: 0,
            ..d()
        },
        "smooth.collocation",
    );
    for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        bad(
            SmoothSettings {
                torque_rate_limit: Some(r),
                ..d()
            },
            "smooth.torque_rate_limit",
        );
        bad(
            SmoothSettings {
                jerk_limit: Some(r),
                ..d()
            },
            "smooth.jerk_limit",
        );
    }
    bad(
        SmoothSettings {
            min_beta: 0.0,
            ..d()
        },
        "smooth.min_beta",
    );
    bad(
        SmoothSettings {
            max_iterations: 0,
            ..d()
        },
        "smooth.max_iterations",
    );
    let mut path = s.path.clone();
    path.a.pop();
    match smooth_retiming(&path, &s.motor, &d()) {
        Err(ScheduleError::Invalid { key, .. }) => assert_eq!(key, "path a"),
        other => panic!("expected an invalid path, got {other:?}"),
    }
    let mut path = s.path.clone();
    path.b[10][0] = f64::NAN;
    assert!(smooth_retiming(&path, &s.motor, &d()).is_err());
    assert!(PeriodicBSpline::new(vec![1.0, 1.0, 0.0, 1.0]).is_err());
    // A torque-rate bound no re-timing within the cycle time can meet.
    let r = smooth_retiming(
        &s.path,
        &s.motor,
        &SmoothSettings {
            knots: 100,
            torque_rate_limit: Some(0.01),
            ..d()
        },
    );
    match r {
        Err(ScheduleError::Path(PathError::Infeasible { index, s, reason })) => {
            eprintln!("{index} {s} {reason}");
            assert!(reason.contains("torque-rate limit"), "{reason}");
            assert!((0.0..=1.0).contains(&s), "{s}");
        }
        other => panic!("expected an infeasible rate bound, got {other:?}"),
    }
}

/// The RMS-torque limit at 3 Hz, where the smooth schedule without it runs a motor over its
/// rated (continuous) torque: with `rms_torque_limit` the as-run RMS torque (the schedule's
/// evaluation at 10 kHz) is within 1 % of the rated torque or below, the dense check within
/// `RMS_TOLERANCE`, the cycle time exact, and the peak no lower than without the limit (the
/// limit only restricts the program; 1e-3 allowed for the solver's tolerances).
#[test]
fn rms_torque_limit_holds_as_run() {
    use pmc_ctrl::schedule::smooth::RMS_TOLERANCE;
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let motor = p.motor.clone();
    let traj = AdeptCycle::at_frequency(3.0)
        .sample(1001)
        .expect("Adept cycle");
    let free = ScheduleSettings {
        method: Method::Smooth,
        ..ScheduleSettings::default()
    };
    let mut limited = free.clone();
    limited.smooth.rms_torque_limit = true;
    let max4 = |v: &[f64; 4]| v.iter().fold(0.0_f64, |m, &x| m.max(x));
    let a = schedule(&dynamics, &motor, &traj, &free).expect("smooth");
    let b = schedule(&dynamics, &motor, &traj, &limited).expect("smooth, RMS limit");
    let (rms_a, rms_b) = (
        max4(&a.after.effort.rms_torque),
        max4(&b.after.effort.rms_torque),
    );
    let (peak_a, peak_b) = (
        a.after.effort.peak_torque_ratio,
        b.after.effort.peak_torque_ratio,
    );
    eprintln!(
        "3 Hz smooth: RMS {rms_a:.4} -> {rms_b:.4} N m (rated {}), peak ratio {peak_a:.4} -> \
         {peak_b:.4}",
        motor.rated_torque
    );
    assert!(
        rms_a > motor.rated_torque * 1.01,
        "premise: without the limit the RMS torque {rms_a} exceeds the rated {}",
        motor.rated_torque
    );
    assert!(
        rms_b <= motor.rated_torque * 1.01,
        "as run, RMS {rms_b} over rated {}",
        motor.rated_torque
    );
    assert!(peak_b >= peak_a * (1.0 - 1e-3), "{peak_b} < {peak_a}");
    // The simulator's feed-forward torque on the scheduled motion, one cycle at 20 kHz: its
    // RMS (mean square over the uniform samples) agrees.
    let controller = ControllerSettings {
        kind: ControllerKind::FeedForward,
        sample_rate: 20_000.0,
        ..ControllerSettings::default()
    };
    let sim = SimulationSettings {
        cycles: 1,
        saturate: false,
        ..SimulationSettings::default()
    };
    let run = simulate(&p, &dynamics, &b.motion(), &controller, &sim).expect("simulate");
    let n = run.history.tau_ff.len() as f64;
    let ff = (0..4)
        .map(|m| (run.history.tau_ff.iter().map(|t| t[m] * t[m]).sum::<f64>() / n).sqrt())
        .fold(0.0_f64, f64::max);
    eprintln!("  feed-forward at 20 kHz: RMS {ff:.4} N m");
    assert!(ff <= motor.rated_torque * 1.01, "feed-forward RMS {ff}");

    // The smooth re-timing itself: dense RMS within RMS_TOLERANCE, cycle time exact.
    let before = evaluate(&dynamics, &motor, traj).expect("evaluate");
    let path = PathCoefficients::from_evaluated(&dynamics, &before).expect("path");
    let settings = SmoothSettings {
        rms_torque_limit: true,
        ..SmoothSettings::default()
    };
    let r = smooth_retiming(&path, &motor, &settings).expect("smooth, RMS limit");
    let rms = max4(&r.check.rms_torque);
    assert!(
        rms <= motor.rated_torque * (1.0 + RMS_TOLERANCE),
        "dense RMS {rms}"
    );
    assert!(r.converged);
    assert!((r.cycle_time - 1.0).abs() <= 1e-9);
    let free = smooth_retiming(&path, &motor, &SmoothSettings::default()).expect("smooth");
    assert!(max4(&free.check.rms_torque) > motor.rated_torque);
    assert!(r.bound >= free.bound * (1.0 - 1e-3));
}

/// The RMS limit's errors: a motor without a rated torque, and a rated torque that the cycle's
/// gravity torque alone breaks (infeasible).
#[test]
fn rms_torque_limit_errors() {
    let s = setup();
    let settings = SmoothSettings {
        rms_torque_limit: true,
        knots: 64,
        ..SmoothSettings::default()
    };
    let mut motor = s.motor.clone();
    motor.rated_torque = 0.0;
    let e = smooth_retiming(&s.path, &motor, &settings).unwrap_err();
    assert!(e.to_string().contains("motor.rated_torque"), "{e}");
    let gravity = s
        .path
        .c
        .iter()
        .map(|c| c.amax())
        .fold(f64::INFINITY, f64::min);
    motor.rated_torque = 1e-2 * gravity;
    let e = smooth_retiming(&s.path, &motor, &settings).unwrap_err();
    assert!(e.to_string().contains("RMS torque"), "{e}");
}

/// `max_frequency` with `smooth` and a 20 N m/s torque-rate bound: the trial frequencies at
/// which no re-timing within the cycle time meets the bound (a typed `Infeasible`) count as over
/// the limit, and the search returns a frequency at which the schedule exists and keeps the
/// motors within their peak torque and speed.
#[test]
fn max_frequency_counts_an_infeasible_rate_bound_as_over() {
    use pmc_ctrl::schedule::max_frequency;
    let s = setup();
    let mut settings = ScheduleSettings {
        method: Method::Smooth,
        ..ScheduleSettings::default()
    };
    settings.smooth.torque_rate_limit = Some(20.0);
    let template = AdeptCycle::at_frequency(1.0);
    let f = max_frequency(&s.dynamics, &s.motor, &template, 201, &settings, 20.0, 0.01)
        .expect("the search")
        .expect("a frequency within the limits");
    eprintln!("max_frequency(smooth, 20 N m/s) = {f:.3} Hz");
    let traj = AdeptCycle::at_frequency(f).sample(201).expect("the cycle");
    let at = schedule(&s.dynamics, &s.motor, &traj, &settings).expect("the schedule at f");
    assert!(at.after.effort.peak_torque_ratio <= 1.0 + 1e-9);
    // Well above it the bound cannot be met: the trial the search counts as over.
    let traj = AdeptCycle::at_frequency(2.0 * f)
        .sample(201)
        .expect("the cycle");
    match schedule(&s.dynamics, &s.motor, &traj, &settings) {
        Err(ScheduleError::Path(PathError::Infeasible { .. })) => {}
        Ok(r) => assert!(
            r.after
                .effort
                .peak_torque_ratio
                .max(r.after.effort.speed_ratio)
                > 1.0
        ),
        Err(e) => panic!("unexpected error at {} Hz: {e}", 2.0 * f),
    }
}
