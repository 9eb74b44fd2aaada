//! Property tests of the public math entry points of `pmc-kin` ("no panic reachable
//! from input"): inverse and forward kinematics with the velocity and acceleration maps,
//! `TimeScaling::new` with `retime` and `retime_discrete`, and `AdeptCycle::sample` with random
//! parameters, on arbitrary finite and non-finite values. Each must return `Ok` with finite
//! values or a typed error, and never panic.
//!
//! 10,000 cases per property; about 15 s together in release mode on 2 cores (most of it the
//! time scalings' positivity check on narrow regions).

use proptest::prelude::*;
use proptest::test_runner::Config;

use pmc_kin::timescale::{GaussianRegion, TimeScaling};
use pmc_kin::{AdeptCycle, CartesianTrajectory, Joints, Kinematics, PmcParams, Pose, TimeLaw};

const CASES: u32 = 10_000;

fn config() -> Config {
    Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    }
}

/// Any double, with the special values and extremes over-represented.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => any::<f64>(),
        2 => prop::sample::select(vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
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

/// A pose near the default robot's workspace (most reachable), or a wild one.
fn pose() -> impl Strategy<Value = Pose> {
    prop_oneof![
        3 => (0.1f64..0.5, 0.1f64..0.5, -0.6f64..-0.2, -4.0f64..4.0)
            .prop_map(|(x, y, z, p)| Pose::new(x, y, z, p)),
        1 => (wild(), wild(), wild(), wild()).prop_map(|(x, y, z, p)| Pose::new(x, y, z, p)),
    ]
}

fn rate() -> impl Strategy<Value = Pose> {
    prop_oneof![
        3 => (-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0, -50.0f64..50.0)
            .prop_map(|(x, y, z, p)| Pose::new(x, y, z, p)),
        1 => (wild(), wild(), wild(), wild()).prop_map(|(x, y, z, p)| Pose::new(x, y, z, p)),
    ]
}

fn finite4(v: &nalgebra::Vector4<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn inverse_kinematics_and_rate_maps(x in pose(), xd in rate(), xdd in rate()) {
        let kin = Kinematics::new(&PmcParams::default());
        if let Ok(cfg) = kin.configuration(&x) {
            prop_assert!(finite4(&cfg.psi) && finite4(&cfg.d));
            prop_assert!(kin.condition_number(&cfg).is_finite());
            let j = kin.jacobian(&cfg);
            prop_assert!(j.iter().all(|v| v.is_finite()));
        }
        if let Ok(js) = kin.joint_state(&x, &xd, &xdd) {
            prop_assert!(finite4(&js.psi) && finite4(&js.psi_d) && finite4(&js.psi_dd));
        }
    }

    #[test]
    fn forward_kinematics(psi in (wild(), wild(), wild(), wild()), x in pose()) {
        let kin = Kinematics::new(&PmcParams::default());
        let psi = Joints::new(psi.0, psi.1, psi.2, psi.3);
        // Near the workspace: the motor angles of a reachable pose, perturbed.
        let near = kin.inverse(&x).map(|p| p + psi.map(|v| (v % 1.0) * 1e-2)).unwrap_or(psi);
        for psi in [psi, near] {
            for cfg in [kin.forward(&psi), kin.forward_near(&psi, &x)].into_iter().flatten() {
                prop_assert!(finite4(&cfg.pose) && finite4(&cfg.d));
                prop_assert!(kin.condition_number(&cfg).is_finite());
            }
        }
    }
}

/// A region with any centre, magnitude and width: in range mostly, extreme sometimes.
fn region() -> impl Strategy<Value = GaussianRegion> {
    let t = prop_oneof![4 => 0.0f64..1.0, 1 => wild()];
    let a = prop_oneof![4 => -0.9f64..3.0, 1 => wild()];
    // Narrow regions are few: the positivity check takes 20 grid points per smallest width.
    let b = prop_oneof![40 => 0.02f64..2.0, 1 => wild(), 1 => 1e-4f64..1e-2];
    (t, a, b).prop_map(|(t_i, a_i, b_i)| GaussianRegion { t_i, a_i, b_i })
}

/// A short trajectory over `[0, 1]` s: the default Adept cycle, 21 samples.
fn cycle() -> CartesianTrajectory {
    AdeptCycle::default().sample(21).unwrap()
}

fn check_traj(t: &CartesianTrajectory) -> Result<(), TestCaseError> {
    prop_assert!(t.t().windows(2).all(|w| w[1] > w[0]));
    for v in [t.x(), t.xd(), t.xdd()] {
        prop_assert!(v.iter().all(finite4));
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn time_scaling_and_retime(
        period in prop_oneof![20 => Just(1.0), 1 => wild()],
        regions in prop::collection::vec(region(), 0..4),
        periodic in any::<bool>(),
        probes in prop::collection::vec(wild(), 3),
    ) {
        let Ok(s) = TimeScaling::new(period, regions, periodic) else { return Ok(()) };
        prop_assert!(s.normalisation().is_finite() && s.normalisation() > 0.0);
        for &t in &probes {
            let t = if t.is_finite() { t.rem_euclid(period) } else { t };
            if t.is_finite() {
                prop_assert!(s.c_t(t).is_finite() && s.c_t(t) > 0.0, "C_t({t}) = {}", s.c_t(t));
                prop_assert!(s.c_t_dot(t).is_finite());
                prop_assert!(s.new_time(t).is_finite());
                prop_assert!(s.original_time_from(t, None).is_finite());
            }
        }
        if period == 1.0 {
            let traj = cycle();
            if let Ok(r) = s.retime(&traj) {
                check_traj(&r)?;
                prop_assert!((r.duration() - 1.0).abs() < 1e-9);
            }
            if let Ok(r) = s.retime_discrete(&traj) {
                check_traj(&r)?;
            }
        }
    }

    #[test]
    fn adept_cycle_sample(
        frequency in prop_oneof![4 => 0.1f64..20.0, 1 => wild()],
        start in (wild(), wild(), wild(), wild()),
        shape in (wild(), wild(), wild(), wild()),
        fractions in (prop_oneof![3 => 0.0f64..0.6, 1 => wild()], prop_oneof![3 => 0.0f64..1.0, 1 => wild()]),
        septic in any::<bool>(),
        samples in prop_oneof![4 => 0usize..40, 1 => any::<usize>()],
    ) {
        let c = AdeptCycle {
            frequency,
            start: [start.0, start.1, start.2, start.3],
            direction: shape.0,
            width: shape.1,
            height: shape.2,
            turn: shape.3,
            vertical_fraction: fractions.0,
            overlap: fractions.1,
            time_law: if septic { TimeLaw::Septic } else { TimeLaw::Quintic },
        };
        if let Ok(t) = c.sample(samples) {
            prop_assert_eq!(t.len(), samples);
            check_traj(&t)?;
        }
    }
}
