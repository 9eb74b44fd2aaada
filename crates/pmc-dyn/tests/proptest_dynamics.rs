//! Property tests of the public entry points of `pmc-dyn` ("no panic reachable from
//! input"): inverse dynamics (single point and along a trajectory), forward dynamics and the
//! mass matrix, on arbitrary finite and non-finite motor angles, speeds, accelerations and
//! torques. Each must return `Ok` with finite values or a typed error, and never panic.
//!
//! 10,000 cases per property; about 3 s together in release mode on 2 cores.

use proptest::prelude::*;
use proptest::test_runner::Config;

use pmc_dyn::{torque_trajectory, DynOptions, Dynamics, TorqueBreakdown, Wrench};
use pmc_kin::{JointTrajectory, Joints, Kinematics, PmcParams, Pose};

fn config() -> Config {
    Config {
        cases: 10_000,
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
            1e150,
            -1e150,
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

fn joints(s: impl Strategy<Value = f64> + Clone) -> impl Strategy<Value = Joints> {
    (s.clone(), s.clone(), s.clone(), s).prop_map(|(a, b, c, d)| Joints::new(a, b, c, d))
}

/// Motor angles of a pose near the middle of the workspace (reachable), or wild ones.
fn psi() -> impl Strategy<Value = Joints> {
    let kin = Kinematics::new(&PmcParams::default());
    prop_oneof![
        3 => (0.15f64..0.45, 0.15f64..0.45, -0.55f64..-0.3, -3.0f64..3.0).prop_map(move |(x, y, z, p)| {
            kin.inverse(&Pose::new(x, y, z, p)).unwrap_or_else(|_| Joints::zeros())
        }),
        1 => joints(wild()),
    ]
}

fn model(coulomb: bool, wrench: Option<[f64; 6]>) -> Dynamics {
    Dynamics::with_options(
        &PmcParams::default(),
        DynOptions {
            coulomb,
            coulomb_smoothing: 0.05,
            external_wrench: wrench.map(|w| Wrench {
                force: [w[0], w[1], w[2]],
                moment: [w[3], w[4], w[5]],
            }),
        },
    )
}

fn finite(tb: &TorqueBreakdown) -> bool {
    [
        tb.inertial,
        tb.velocity_product,
        tb.gravity,
        tb.friction,
        tb.external,
        tb.total,
    ]
    .iter()
    .all(|v| v.iter().all(|x| x.is_finite()))
}

fn wrench() -> impl Strategy<Value = Option<[f64; 6]>> {
    prop_oneof![
        3 => Just(None),
        1 => prop::array::uniform6(-100.0f64..100.0).prop_map(Some),
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn inverse_dynamics(
        psi in psi(),
        psi_d in joints(wild()),
        psi_dd in joints(wild()),
        coulomb in any::<bool>(),
        w in wrench(),
    ) {
        let d = model(coulomb, w);
        if let Ok(tb) = d.inverse_dynamics(&psi, &psi_d, &psi_dd) {
            prop_assert!(finite(&tb), "{tb:?}");
        }
        if let Ok(m) = d.mass_matrix(&psi) {
            prop_assert!(m.iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn forward_dynamics(
        psi in psi(),
        psi_d in joints(wild()),
        tau in joints(wild()),
        coulomb in any::<bool>(),
        w in wrench(),
    ) {
        let d = model(coulomb, w);
        if let Ok(a) = d.forward_dynamics(&psi, &psi_d, &tau) {
            prop_assert!(a.iter().all(|x| x.is_finite()), "{a:?}");
        }
    }

    #[test]
    fn torque_trajectory_of_wild_rates(
        psi in psi(),
        rates in prop::collection::vec((joints(wild()), joints(wild())), 2..5),
    ) {
        let d = model(false, None);
        let n = rates.len();
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let traj = JointTrajectory::new(
            t,
            vec![psi; n],
            rates.iter().map(|r| r.0).collect(),
            rates.iter().map(|r| r.1).collect(),
        );
        if let Ok(traj) = traj {
            if let Ok(tau) = torque_trajectory(&d, &traj) {
                prop_assert!(tau.iter().all(finite));
            }
        }
    }
}
