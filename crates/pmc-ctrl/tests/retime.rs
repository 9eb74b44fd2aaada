//! The entry point `pmc_ctrl::path::retime` on one rigid inertia `J` moved a distance `D` rest to
//! rest in `T`, where the answers are known in closed form:
//! - the original timing (the quintic law) peaks at `q_ddot = 10 D / (sqrt(3) T^2)`, torque
//!   `J` times that, speed `15 D / (8 T)`;
//! - the lowest peak is the bang-bang `4 J D / T^2` (a fraction `4 J D / (T^2 tau_max)` of the
//!   limit);
//! - the three forms of the dynamics (per point, batched, coefficients) give the same bound;
//! - the lowest RMS torque (the RMS objective, the peak limit not binding) is the cubic's
//!   `2 sqrt(3) J D / T^2` (the minimum of `int qddot^2 dt` rest to rest: `qddot` linear in `t`);
//! - `at(t)` is the derivative of itself (finite differences), and the errors name the sample.

use pmc_ctrl::path::smooth::Objective;
use pmc_ctrl::path::{
    retime, BatchDynamics, Dynamics, Friction, Limits, Method, PathError, Request, RobotDynamics,
};

const J: f64 = 0.2;
const D: f64 = 1.5;
const T: f64 = 0.8;
const TAU: f64 = 10.0;

mod common;
use common::Inertia;

/// The inertia `J`, per point (`RobotDynamics`, from `common`) and batched (below).
const INERTIA: Inertia = Inertia(J);

impl BatchDynamics for Inertia {
    fn dof(&self) -> usize {
        1
    }
    fn inverse_dynamics_batch(
        &self,
        _rows: usize,
        _q: &[f64],
        _qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), (Option<usize>, String)> {
        for (t, a) in tau.iter_mut().zip(qdd) {
            *t = self.0 * a;
        }
        Ok(())
    }
}

/// A straight line in `q` from 0 to `D`, 401 samples.
fn samples() -> (Vec<f64>, Vec<f64>) {
    let s: Vec<f64> = (0..401).map(|k| k as f64 / 400.0).collect();
    let q = s.iter().map(|x| D * x).collect();
    (s, q)
}

fn request<'a>(s: &'a [f64], q: &'a [f64], method: Method) -> Request<'a> {
    Request {
        s,
        q,
        dof: 1,
        duration: T,
        periodic: false,
        limits: Limits::uniform(1, TAU, None),
        torque_rate: None,
        rms_torque: None,
        objective: Objective::PeakTorque,
        friction: Friction::none(),
        method,
        check_rate: 20_000.0,
    }
}

#[test]
fn the_original_timing_is_the_quintic_law() {
    let (s, q) = samples();
    let r = retime(&request(&s, &q, Method::None), Dynamics::Robot(&INERTIA)).unwrap();
    let acc = 10.0 * D / (3f64.sqrt() * T * T);
    assert!(
        (r.as_run.peak_acceleration[0] / acc - 1.0).abs() < 1e-5,
        "{:?}",
        r.as_run
    );
    assert!((r.as_run.peak_torque[0] / (J * acc) - 1.0).abs() < 1e-5);
    assert!((r.as_run.peak_speed[0] / (15.0 * D / (8.0 * T)) - 1.0).abs() < 1e-6);
    assert!((r.margins.torque[0] - (1.0 - J * acc / TAU)).abs() < 1e-5);
    assert!(r.bound.is_none());
}

#[test]
fn optimal_reaches_bang_bang_in_every_form_of_the_dynamics() {
    let (s, q) = samples();
    let bang = 4.0 * J * D / (T * T * TAU);
    let req = request(&s, &q, Method::Optimal);
    let robot = retime(&req, Dynamics::Robot(&INERTIA)).unwrap();
    let batch = retime(&req, Dynamics::Batch(&INERTIA)).unwrap();
    // TOPP-RA's coefficients of a straight line in p: a_p = J D, b_p = 0, c = 0.
    let (a, zero) = (vec![J * D; s.len()], vec![0.0; s.len()]);
    let coeff = retime(
        &req,
        Dynamics::Coefficients {
            a: &a,
            b: &zero,
            c: &zero,
        },
    )
    .unwrap();
    for r in [&robot, &batch, &coeff] {
        let bound = r.bound.unwrap();
        // The core's grid is first order: +0.7 % at 401 points, halving with the spacing.
        assert!((bound / bang - 1.0).abs() < 1e-2, "bound {bound} vs {bang}");
        // As run, within the grid's tolerance of the bound, and the duration kept.
        assert!(
            (r.peak_ratio() / bound - 1.0).abs() < 1e-2,
            "{} vs {bound}",
            r.peak_ratio()
        );
        let (mut x, mut v, mut a) = ([0.0], [0.0], [0.0]);
        r.at(T, &mut x, &mut v, &mut a);
        assert!((x[0] - D).abs() < 1e-9 && v[0].abs() < 1e-6);
    }
    assert!((batch.bound.unwrap() / robot.bound.unwrap() - 1.0).abs() < 1e-6);
    assert!((coeff.bound.unwrap() / robot.bound.unwrap() - 1.0).abs() < 1e-6);
}

#[test]
fn the_planned_motion_is_its_own_derivative() {
    let (s, q) = samples();
    let r = retime(&request(&s, &q, Method::Optimal), Dynamics::Robot(&INERTIA)).unwrap();
    let h = 1e-6;
    for i in 1..40 {
        let t = T * i as f64 / 40.0 + 1e-4;
        let at = |t: f64| {
            let (mut x, mut v, mut a) = ([0.0], [0.0], [0.0]);
            r.at(t, &mut x, &mut v, &mut a);
            (x[0], v[0], a[0])
        };
        let (_, v, _) = at(t);
        let fd = (at(t + h).0 - at(t - h).0) / (2.0 * h);
        assert!(
            (v - fd).abs() < 1e-5 * (1.0 + v.abs()),
            "t = {t}: {v} vs {fd}"
        );
    }
    let sampled = r.sample(100.0).unwrap();
    assert_eq!(sampled.t.len(), 81);
    assert_eq!(*sampled.t.last().unwrap(), T);
}

#[test]
fn errors_name_the_sample() {
    struct Fails;
    impl RobotDynamics for Fails {
        fn dof(&self) -> usize {
            1
        }
        fn inverse_dynamics(
            &self,
            q: &[f64],
            _qd: &[f64],
            _qdd: &[f64],
            _tau: &mut [f64],
        ) -> Result<(), String> {
            if q[0] > 0.5 * D {
                Err("no".into())
            } else {
                Ok(())
            }
        }
    }
    let (s, q) = samples();
    match retime(&request(&s, &q, Method::Optimal), Dynamics::Robot(&Fails)) {
        Err(PathError::Dynamics {
            index,
            s: p,
            message,
        }) => {
            // The first point past the middle of the line, named by the sample before it.
            assert_eq!(message, "no");
            assert!(p > 0.5 && p < 0.51, "{p}");
            assert!(s[index] <= p && p < s[index + 1], "sample {index} at {p}");
        }
        other => panic!("{other:?}"),
    }
    // A torque limit below what the duration needs: infeasible at a grid point.
    let mut req = request(&s, &q, Method::Optimal);
    req.limits = Limits::uniform(1, TAU, Some(0.5 * D / T));
    match retime(&req, Dynamics::Robot(&INERTIA)) {
        Err(PathError::Infeasible { index, .. }) => assert!(index < s.len()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn smooth_keeps_its_torque_rate_above_the_optimal_bound() {
    let (s, q) = samples();
    let mut req = request(&s, &q, Method::Smooth);
    // The bang-bang's peak torque 4 J D / T^2 = 1.875 N m, reached from rest in 0.1 s at most.
    req.torque_rate = Some(vec![20.0]);
    let r = retime(&req, Dynamics::Robot(&INERTIA)).unwrap();
    let optimal = retime(&request(&s, &q, Method::Optimal), Dynamics::Robot(&INERTIA)).unwrap();
    assert_eq!(r.bound, optimal.bound);
    let bound = r.bound.unwrap();
    eprintln!(
        "smooth: peak {} vs bound {bound}, rate {:?}",
        r.peak_ratio(),
        r.as_run.peak_torque_rate
    );
    assert!(r.peak_ratio() > bound * (1.0 - 1e-3));
    assert!(r.as_run.peak_torque_rate[0] <= 20.0 * 1.02);
    assert!(r.margins.torque_rate.as_ref().unwrap()[0] > -0.02);
    // The duration, rest to rest.
    let (mut x, mut v, mut a) = ([0.0], [0.0], [0.0]);
    r.at(T, &mut x, &mut v, &mut a);
    assert!((x[0] - D).abs() < 1e-9 && v[0].abs() < 1e-9, "{x:?} {v:?}");
    // Acceleration limits: above the bang-bang's 4 D / T^2 the motion keeps them as run,
    // below it no motion within the duration exists.
    let bang = 4.0 * D / (T * T);
    let mut req = request(&s, &q, Method::Smooth);
    req.limits.acceleration = Some(vec![1.2 * bang]);
    let r = retime(&req, Dynamics::Robot(&INERTIA)).unwrap();
    eprintln!(
        "smooth within {:.4} rad/s^2: peak acceleration as run {:.4}",
        1.2 * bang,
        r.as_run.peak_acceleration[0]
    );
    assert!(r.as_run.peak_acceleration[0] <= 1.2 * bang * (1.0 + 3e-3));
    req.limits.acceleration = Some(vec![0.95 * bang]);
    assert!(matches!(
        retime(&req, Dynamics::Robot(&INERTIA)),
        Err(PathError::Infeasible { .. })
    ));
}

#[test]
fn the_rms_objective_reaches_the_cubic() {
    let (s, q) = samples();
    let rms_request = Request {
        rms_torque: Some(vec![1.0]),
        objective: Objective::RmsTorque,
        ..request(&s, &q, Method::Smooth)
    };
    let r = retime(&rms_request, Dynamics::Robot(&INERTIA)).unwrap();
    let cubic = 2.0 * 3f64.sqrt() * J * D / (T * T);
    let rms = r.as_run.rms_torque[0];
    eprintln!(
        "RMS objective: RMS {rms:.5} N m as run, the cubic's {cubic:.5} ({:+.3} %), peak {:.4} N m",
        100.0 * (rms / cubic - 1.0),
        r.as_run.peak_torque[0]
    );
    assert!(
        rms >= cubic * (1.0 - 1e-4) && rms <= cubic * 1.01,
        "{rms} against {cubic}"
    );
    assert!(r.bound.is_none());
    assert!((r.margins.rms_torque.as_ref().unwrap()[0] - (1.0 - rms)).abs() < 1e-12);
    for method in [Method::None, Method::Optimal, Method::Smooth] {
        let other = retime(&request(&s, &q, method), Dynamics::Robot(&INERTIA)).unwrap();
        assert!(rms < other.as_run.rms_torque[0], "{method:?}");
    }
    // Only smooth takes it, and it needs the ratings.
    let wrong = Request {
        method: Method::Optimal,
        ..rms_request.clone()
    };
    assert!(matches!(
        retime(&wrong, Dynamics::Robot(&INERTIA)),
        Err(PathError::Invalid { .. })
    ));
    let unrated = Request {
        rms_torque: None,
        ..rms_request
    };
    let e = retime(&unrated, Dynamics::Robot(&INERTIA)).unwrap_err();
    assert!(e.to_string().contains("rms_torque_limit"), "{e}");
}
