//! Property tests of the public math entry points of `pmc-ctrl` (no panic reachable from
//! input): `schedule` with random settings of every method on a short cycle, the
//! normalisation of eq. (6-9), the matrix exponential and the CARE / LQR solver, on arbitrary
//! finite and non-finite values. Each must return `Ok` with finite values or a typed error, and
//! never panic.
//!
//! Cases: 10,000 for the normalisation, `expm` and `care`; `schedule` runs the whole scheduler
//! (inverse kinematics and dynamics along the cycle twice, the method's optimisation) and gets
//! 10,000 cases of the cheap methods (`none`, `table1`, `auto`), 2,000 of `smooth` (a conic
//! program each), 1,000 of `optimal` and 300 of `optimized` (Nelder-Mead, up to 15
//! iterations): fewer cases where each costs more, so that every method gets a similar share of
//! the file's time. `PMC_PROPTEST_TRACE=1` prints every schedule's outcome (to see what the
//! cases reach).

use std::sync::OnceLock;

use faer::Mat;
use proptest::prelude::*;
use proptest::test_runner::Config;

use pmc_ctrl::linalg::expm;
use pmc_ctrl::riccati::care;
use pmc_ctrl::schedule::smooth::SmoothSettings;
use pmc_ctrl::schedule::{schedule, Evaluated, Method, Schedule, ScheduleSettings, Signal};
use pmc_ctrl::Normalisation;
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, CartesianTrajectory, PmcParams};

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

fn wild() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        4 => any::<f64>(),
        2 => prop::sample::select(vec![
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            5e-324,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ]),
        4 => -1e3f64..1e3,
    ]
}

/// In a sensible range most of the time, wild sometimes.
fn mostly(range: std::ops::Range<f64>) -> impl Strategy<Value = f64> + Clone {
    prop_oneof![6 => range, 1 => wild()]
}

/// Wild rarely: for widths, where a tiny value is valid but costs the positivity check of the
/// time scaling 2e6 grid points (0.2 s).
fn rarely(range: std::ops::Range<f64>) -> impl Strategy<Value = f64> + Clone {
    prop_oneof![40 => range, 1 => wild()]
}

fn finite4(v: &[f64; 4]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn check_evaluated(e: &Evaluated) -> Result<(), TestCaseError> {
    let c = &e.cartesian;
    prop_assert!(c.t().windows(2).all(|w| w[1] > w[0]));
    for v in [c.x(), c.xd(), c.xdd()] {
        prop_assert!(v.iter().all(|p| p.iter().all(|x| x.is_finite())));
    }
    prop_assert!(e.torque.iter().all(|p| p.iter().all(|x| x.is_finite())));
    let f = &e.effort;
    for v in [
        &f.peak_torque,
        &f.rms_torque,
        &f.peak_acceleration,
        &f.rms_acceleration,
        &f.peak_speed,
        &f.peak_jerk,
        &f.peak_torque_rate,
    ] {
        prop_assert!(finite4(v), "{f:?}");
    }
    prop_assert!(f.peak_torque_ratio.is_finite() && f.speed_ratio.is_finite());
    Ok(())
}

fn check_schedule(s: &Schedule) -> Result<(), TestCaseError> {
    check_evaluated(&s.before)?;
    check_evaluated(&s.after)?;
    prop_assert!(s.t_original.iter().all(|v| v.is_finite()));
    prop_assert!(s.c_t.iter().all(|v| v.is_finite() && *v > 0.0));
    prop_assert!(s.optimal_bound.is_none_or(f64::is_finite));
    for c in &s.critical_points {
        prop_assert!(c.t.is_finite() && c.height.is_finite() && c.rms.is_finite());
    }
    Ok(())
}

/// The default cycle at 1 Hz, 21 samples: short, so that every case is cheap.
fn cycle() -> CartesianTrajectory {
    AdeptCycle::default().sample(21).unwrap()
}

fn run(settings: &ScheduleSettings) -> Result<(), TestCaseError> {
    static MODEL: OnceLock<(PmcParams, Dynamics, CartesianTrajectory)> = OnceLock::new();
    let (params, dynamics, cycle) = MODEL.get_or_init(|| {
        let params = PmcParams::default();
        let dynamics = Dynamics::new(&params);
        (params, dynamics, cycle())
    });
    let r = schedule(dynamics, &params.motor, cycle, settings);
    if std::env::var_os("PMC_PROPTEST_TRACE").is_some() {
        eprintln!(
            "{} {:?}",
            settings.method,
            r.as_ref().map(|_| ()).map_err(|e| e.to_string())
        );
    }
    if let Ok(s) = r {
        check_schedule(&s)?;
    }
    Ok(())
}

/// Settings common to every method: the sample rate of the as-run evaluation (low, for speed)
/// and the `auto` rule, which `optimized` starts from.
fn base() -> impl Strategy<Value = ScheduleSettings> {
    // Sample rates in range, or refused: a valid rate of 1e4 to 1e7 Hz is slow (1e7 samples),
    // not wrong.
    let rate = prop_oneof![
        8 => 10.0f64..100.0,
        1 => prop::sample::select(vec![
            0.0, -1.0, 5e-324, 1e-300, 1e9, 1e300, f64::NAN, f64::INFINITY, f64::NEG_INFINITY,
        ]),
    ];
    (
        rate,
        any::<bool>(),
        any::<bool>(),
        mostly(0.0..3.0),
        rarely(0.05..3.0),
        mostly(0.0..1.0),
    )
        .prop_map(
            |(rate, periodic, accel, gain, width, fraction)| ScheduleSettings {
                sample_rate: rate,
                periodic,
                signal: if accel {
                    Signal::Acceleration
                } else {
                    Signal::Torque
                },
                auto_gain: gain,
                auto_width: width,
                critical_fraction: fraction,
                ..ScheduleSettings::default()
            },
        )
}

fn table1() -> impl Strategy<Value = Option<Vec<[f64; 3]>>> {
    let row =
        (mostly(0.0..1.0), mostly(-0.5..2.0), rarely(0.01..0.5)).prop_map(|(t, a, b)| [t, a, b]);
    prop_oneof![
        1 => Just(None),
        3 => prop::collection::vec(row, 0..6).prop_map(Some),
    ]
}

proptest! {
    #![proptest_config(config(10_000))]

    #[test]
    fn schedule_cheap_methods(
        settings in base(),
        method in prop::sample::select(vec![Method::None, Method::Table1, Method::Auto]),
        rows in table1(),
    ) {
        run(&ScheduleSettings { method, table1: rows, ..settings })?;
    }

    #[test]
    fn normalisation(p in wild(), f in wild()) {
        if let Ok(n) = Normalisation::new(p, f) {
            for m in [n.j_p(), n.j_v()] {
                prop_assert!(m.iter().all(|v| v.is_finite()));
            }
            // The inverses exist in floating point: a unit sigma maps back to finite angles.
            let unit = nalgebra::Vector4::repeat(1.0);
            prop_assert!(n.psi_from_sigma_p(&unit).iter().all(|v| v.is_finite()));
            prop_assert!(n.psi_d_from_sigma_v(&unit).iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn matrix_exponential(n in 1usize..5, entries in prop::collection::vec(wild(), 16)) {
        let a = Mat::from_fn(n, n, |i, j| entries[i * 4 + j] * 1e-3);
        let e = expm(a.as_ref());
        prop_assert_eq!((e.nrows(), e.ncols()), (n, n));
    }

    #[test]
    fn care_and_lqr(
        n in 1usize..5,
        m in 1usize..3,
        a in prop::collection::vec(mostly(-5.0..5.0), 16),
        b in prop::collection::vec(mostly(-5.0..5.0), 8),
        q in prop::collection::vec(mostly(0.0..5.0), 4),
        r in prop::collection::vec(mostly(0.1..5.0), 2),
        cross in any::<bool>(),
    ) {
        let am = Mat::from_fn(n, n, |i, j| a[i * 4 + j]);
        let bm = Mat::from_fn(n, m, |i, j| b[i * 2 + j]);
        let qm = Mat::from_fn(n, n, |i, j| if i == j { q[i] } else { 0.0 });
        let rm = Mat::from_fn(m, m, |i, j| if i == j { r[i] } else { 0.0 });
        let nm = Mat::from_fn(n, m, |i, j| 0.01 * b[i * 2 + j]);
        let sol = care(am.as_ref(), bm.as_ref(), qm.as_ref(), rm.as_ref(), cross.then_some(nm.as_ref()));
        if let Ok(s) = sol {
            for x in [&s.p, &s.k] {
                for j in 0..x.ncols() {
                    for i in 0..x.nrows() {
                        prop_assert!(x[(i, j)].is_finite());
                    }
                }
            }
            prop_assert!(s.closed_loop_poles.iter().all(|z| z.re.is_finite() && z.im.is_finite()));
        }
    }
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn schedule_optimized(settings in base(), iterations in 0u64..15) {
        run(&ScheduleSettings { method: Method::Optimized, max_iterations: iterations, ..settings })?;
    }

}

proptest! {
    #![proptest_config(config(1_000))]

    #[test]
    fn schedule_optimal(
        settings in base(),
        bisection in prop_oneof![4 => 1u32..30, 1 => any::<u32>()],
        speedup in mostly(1.0..20.0),
    ) {
        run(&ScheduleSettings {
            method: Method::Optimal,
            bisection_iterations: bisection,
            max_speedup: speedup,
            ..settings
        })?;
    }
}

proptest! {
    #![proptest_config(config(2_000))]

    #[test]
    fn schedule_smooth(
        settings in base(),
        knots in prop_oneof![4 => 8usize..24, 1 => any::<usize>()],
        collocation in prop_oneof![4 => 1usize..3, 1 => any::<usize>()],
        rate in prop_oneof![2 => Just(None), 1 => mostly(0.5..4.0).prop_map(Some)],
        jerk in prop_oneof![3 => Just(None), 1 => wild().prop_map(Some)],
        min_beta in mostly(1e-4..0.5),
        iterations in 1usize..4,
        speed_limit in any::<bool>(),
    ) {
        let smooth = SmoothSettings {
            knots,
            collocation,
            relative_torque_rate_limit: rate,
            jerk_limit: jerk,
            min_beta,
            max_iterations: iterations,
            speed_limit,
            ..SmoothSettings::default()
        };
        run(&ScheduleSettings { method: Method::Smooth, smooth, ..settings })?;
    }
}

/// Issue 11: `pmc.j_p(1e-200, 1e-200)` panicked on `try_inverse().unwrap()`.
#[test]
fn normalisation_out_of_range_is_an_error() {
    for (p, f) in [
        (1e-200, 1e-200),
        (1e-300, 1.0),
        (1e200, 1e200),
        (5e-324, 1.0),
    ] {
        let e = Normalisation::new(p, f).unwrap_err();
        assert!(e.to_string().contains("floating-point range"), "{e}");
    }
    assert!(Normalisation::new(0.01, 1.0).is_ok());
}

/// An infinite entry must not make `expm` square `i32::MAX` times (a hang): NaN comes back.
#[test]
fn expm_of_a_non_finite_matrix_returns_at_once() {
    let a = Mat::from_fn(2, 2, |i, j| if i == j { f64::INFINITY } else { 0.0 });
    let e = expm(a.as_ref());
    assert!(e[(0, 0)].is_nan());
}
