//! The path-dynamics core (`pmc_ctrl::path`) on robots the test writes itself:
//! - the joint path's cubic splines: not-a-knot reproduces a cubic exactly, periodic converges
//!   at fourth order on a cycle;
//! - the three-call split of a two-joint arm's inverse dynamics equals `a = M qp / T`,
//!   `b = M qpp + C qp`, `c = g` from the test's own mass matrix, Coriolis terms and gravity;
//! - `optimal` on a single inertia moved rest to rest reaches the bang-bang bound `4 J D / T^2`;
//!   on the two-joint arm, its motion evaluated by the test's own dynamics on a dense time grid
//!   keeps the reported bound and the duration, and no joint is over its speed or acceleration
//!   limit;
//! - `minimum_time` (TOPP-RA's question) on the inertia is the bang-bang `2 sqrt(J D / tau)`,
//!   and on the arm at `lambda*` times the torque limits it is the duration: pmc certifies its
//!   own bound;
//! - infeasible limits, a dynamics that fails and one that returns NaN get typed errors naming
//!   the grid point or sample.

use pmc_ctrl::path::{
    minimum_time, optimal, Friction, JointPath, Limits, OptimalSettings, PathError, PathSource,
    RobotDynamics, RobotPath,
};

mod common;
use common::{Inertia, TwoLink};

/// A cubic in `s` per joint (the not-a-knot spline through its samples is itself): `q(s)`,
/// `q'(s)`, `q''(s)`.
fn arm_path(s: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let c = [[0.3, 1.2, 0.4, -0.5], [-0.8, 0.9, -0.6, 0.3]];
    let f = |c: &[f64; 4]| {
        (
            c[0] + c[1] * s + c[2] * s * s + c[3] * s * s * s,
            c[1] + 2.0 * c[2] * s + 3.0 * c[3] * s * s,
            2.0 * c[2] + 6.0 * c[3] * s,
        )
    };
    let (a, b) = (f(&c[0]), f(&c[1]));
    ([a.0, b.0], [a.1, b.1], [a.2, b.2])
}

/// `n` samples of `s` in `[0, 1]`, uneven (denser at the ends).
fn grid(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let x = k as f64 / (n - 1) as f64;
            0.5 - 0.5 * (std::f64::consts::PI * x).cos() * 0.9 + (x - 0.5) * 0.1
        })
        .map(|x: f64| x.clamp(0.0, 1.0))
        .collect::<Vec<_>>()
        .into_iter()
        .enumerate()
        .map(|(k, x)| {
            if k == 0 {
                0.0
            } else if k == n - 1 {
                1.0
            } else {
                x
            }
        })
        .collect()
}

fn arm_joint_path(n: usize) -> JointPath {
    let s = grid(n);
    let q = s.iter().flat_map(|&x| arm_path(x).0).collect();
    JointPath::new(s, 2, q, false).expect("the path")
}

#[test]
fn not_a_knot_spline_reproduces_a_cubic() {
    let path = arm_joint_path(15);
    let (mut q, mut q1, mut q2) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for i in 0..=200 {
        let s = i as f64 / 200.0;
        path.eval(s, &mut q, &mut q1, &mut q2);
        let (wq, w1, w2) = arm_path(s);
        for m in 0..2 {
            assert!((q[m] - wq[m]).abs() < 1e-12, "q at {s}");
            assert!(
                (q1[m] - w1[m]).abs() < 1e-10,
                "q' at {s}: {} vs {}",
                q1[m],
                w1[m]
            );
            assert!(
                (q2[m] - w2[m]).abs() < 1e-8,
                "q'' at {s}: {} vs {}",
                q2[m],
                w2[m]
            );
        }
    }
}

#[test]
fn periodic_spline_converges_at_fourth_order_on_a_cycle() {
    let tau = std::f64::consts::TAU;
    let err = |n: usize| {
        let s: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
        let q: Vec<f64> = s
            .iter()
            .map(|&x| (tau * x).sin() + 0.3 * (2.0 * tau * x).cos())
            .collect();
        let path = JointPath::new(s, 1, q, true).expect("the path");
        let (mut q, mut q1, mut q2) = ([0.0], [0.0], [0.0]);
        let mut e = 0.0_f64;
        for i in 0..=997 {
            let x = i as f64 / 997.0;
            path.eval(x, &mut q, &mut q1, &mut q2);
            e = e.max((q[0] - ((tau * x).sin() + 0.3 * (2.0 * tau * x).cos())).abs());
            let d1 = tau * (tau * x).cos() - 0.6 * tau * (2.0 * tau * x).sin();
            e = e.max((q1[0] - d1).abs() / tau.powi(2) / 10.0);
        }
        e
    };
    let (e1, e2) = (err(32), err(64));
    assert!(e1 < 2e-4, "{e1}");
    let order = (e1 / e2).log2();
    assert!(order > 2.8, "order {order} ({e1:e} -> {e2:e})");
    // A path whose last sample is not its first is not a cycle.
    let e =
        JointPath::new(vec![0.0, 0.3, 0.6, 1.0], 1, vec![0.0, 1.0, 2.0, 0.5], true).unwrap_err();
    assert!(matches!(e, PathError::Invalid { .. }), "{e}");
}

#[test]
fn three_call_split_equals_the_arm_s_mass_matrix_coriolis_and_gravity() {
    let arm = TwoLink {
        m: [2.0, 1.3],
        l: [0.5, 0.4],
    };
    let path = arm_joint_path(41);
    let t = 0.8;
    let source = RobotPath::new(&path, &arm, t, Friction::none()).expect("the source");
    let mut out = vec![0.0; 10];
    for i in 0..=50 {
        let s = i as f64 / 50.0;
        source.point(s, 0, &mut out).expect("a point");
        let (q, q1, q2) = arm_path(s);
        let qp = q1.map(|v| v / t);
        let qpp = q2.map(|v| v / (t * t));
        let m = arm.mass(&q);
        let cq = arm.coriolis(&q, &qp);
        let g = arm.gravity(&q);
        for j in 0..2 {
            let a = (m[j][0] * qp[0] + m[j][1] * qp[1]) / t;
            let b = m[j][0] * qpp[0] + m[j][1] * qpp[1] + cq[j];
            let want = [a, b, g[j], qp[j], qpp[j]];
            for (f, w) in want.iter().enumerate() {
                let got = out[f * 2 + j];
                assert!(
                    (got - w).abs() < 1e-9 * (1.0 + w.abs()),
                    "field {f} joint {j} at {s}: {got} vs {w}"
                );
            }
        }
    }
}

/// The arm's torque at `(q, qd, qdd)`.
type ArmTorque<'a> = dyn Fn(&[f64; 2], &[f64; 2], &[f64; 2]) -> [f64; 2] + 'a;

/// The motion that `optimal`'s profile realises, evaluated by the test's own dynamics at `steps`
/// instants of its duration `t`: the largest torque ratio, speed and acceleration per joint.
fn as_run(
    r: &pmc_ctrl::path::OptimalRetiming,
    t: f64,
    steps: usize,
    torque: &ArmTorque<'_>,
    limit: [f64; 2],
) -> (f64, [f64; 2], [f64; 2]) {
    let mut peak = 0.0_f64;
    let (mut speed, mut accel) = ([0.0_f64; 2], [0.0_f64; 2]);
    for i in 0..=steps {
        let sigma = i as f64 / steps as f64;
        let (s, sd, sdd) = r.profile.path_at(sigma);
        let (_, q1, q2) = arm_path(s);
        let q = arm_path(s).0;
        let qd = [0, 1].map(|m| q1[m] * sd / t);
        let qdd = [0, 1].map(|m| (q2[m] * sd * sd + q1[m] * sdd) / (t * t));
        let tau = torque(&q, &qd, &qdd);
        for m in 0..2 {
            peak = peak.max(tau[m].abs() / limit[m]);
            speed[m] = speed[m].max(qd[m].abs());
            accel[m] = accel[m].max(qdd[m].abs());
        }
    }
    (peak, speed, accel)
}

/// The inertia's path: a straight line of `LINE` (rad), 401 samples, rest to rest.
const LINE: f64 = 1.5;

fn line() -> JointPath {
    let s: Vec<f64> = (0..=400).map(|k| k as f64 / 400.0).collect();
    let q = s.iter().map(|x| LINE * x).collect();
    JointPath::new(s, 1, q, false).expect("the path")
}

#[test]
fn optimal_on_an_inertia_reaches_the_bang_bang_bound() {
    // Rest to rest over D in T with |J qdd| <= tau: the least peak torque is 4 J D / T^2.
    let (j, d, t, tau) = (0.02, LINE, 0.5, 1.0);
    let path = line();
    let inertia = Inertia(j);
    let source = RobotPath::new(&path, &inertia, t, Friction::none()).expect("the source");
    let r = optimal(
        &source,
        &Limits::uniform(1, tau, None),
        &OptimalSettings::default(),
    )
    .expect("optimal");
    let want = 4.0 * j * d / (t * t) / tau;
    eprintln!(
        "inertia: bound {:.6}, bang-bang {want:.6} ({:+.1e} relative)",
        r.bound,
        r.bound / want - 1.0
    );
    assert!(
        (r.bound / want - 1.0).abs() < 0.01,
        "bound {} vs {want}",
        r.bound
    );
    assert!((r.profile.knot_times().last().copied().unwrap_or(0.0) - 1.0).abs() < 1e-12);
}

/// The two-link arm of the tests below, its duration (s) and its source (viscous friction
/// 0.05 N m s/rad at both joints).
const ARM: TwoLink = TwoLink {
    m: [2.0, 1.3],
    l: [0.5, 0.4],
};
const ARM_DURATION: f64 = 0.6;

fn arm_source(path: &JointPath) -> RobotPath<'_, TwoLink> {
    let friction = Friction::uniform(2, 0.05, 0.0, 0.0);
    RobotPath::new(path, &ARM, ARM_DURATION, friction).expect("the source")
}

#[test]
fn optimal_on_a_two_joint_arm_holds_its_bound_and_limits_as_run() {
    let (arm, t) = (ARM, ARM_DURATION);
    let path = arm_joint_path(301);
    let source = arm_source(&path);
    let limits = Limits {
        torque: vec![30.0, 12.0],
        speed: Some(vec![6.0, 6.0]),
        acceleration: Some(vec![25.0, 60.0]),
    };
    let r = optimal(&source, &limits, &OptimalSettings::default()).expect("optimal");
    let torque = |q: &[f64; 2], qd: &[f64; 2], qdd: &[f64; 2]| {
        let tau = arm.torque(q, qd, qdd);
        [0, 1].map(|m| tau[m] + 0.05 * qd[m])
    };
    let (peak, speed, accel) = as_run(&r, t, 20_000, &torque, [30.0, 12.0]);
    eprintln!(
        "two-link: bound {:.6}, as run at 20,001 instants {peak:.6} ({:+.3} %), speed {speed:.3?}, acceleration {accel:.3?}",
        r.bound,
        (peak / r.bound - 1.0) * 100.0,
    );
    assert!(
        peak <= r.bound * (1.0 + 3e-3),
        "as run {peak} over the bound {}",
        r.bound
    );
    assert!(
        peak >= r.bound * (1.0 - 3e-3),
        "as run {peak} well below the bound {}",
        r.bound
    );
    for m in 0..2 {
        assert!(speed[m] <= 6.0 * (1.0 + 1e-3), "speed {m}: {}", speed[m]);
        assert!(
            accel[m] <= [25.0, 60.0][m] * (1.0 + 3e-3),
            "acceleration {m}: {}",
            accel[m]
        );
    }
    // The same without the acceleration limit can only be lower.
    let free = Limits {
        acceleration: None,
        ..limits
    };
    let r2 = optimal(&source, &free, &OptimalSettings::default()).expect("optimal");
    assert!(
        r2.bound <= r.bound * (1.0 + 1e-6),
        "{} vs {}",
        r2.bound,
        r.bound
    );
}

#[test]
fn infeasible_limits_name_the_grid_point() {
    let s: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
    let q = s.iter().map(|x| x * 1.0).collect();
    let path = JointPath::new(s, 1, q, false).expect("the path");
    let source = RobotPath::new(&path, &INERTIA, 1.0, Friction::none()).expect("the source");
    // Rest to rest over 1 rad in 1 s needs a mean speed of 1 rad/s, and 4 rad/s^2 at least.
    for limits in [
        Limits {
            torque: vec![1.0],
            speed: Some(vec![0.9]),
            acceleration: None,
        },
        Limits {
            torque: vec![1.0],
            speed: None,
            acceleration: Some(vec![3.0]),
        },
    ] {
        match optimal(&source, &limits, &OptimalSettings::default()) {
            Err(PathError::Infeasible { index, s, reason }) => {
                assert!(index <= 100 && (0.0..=1.0).contains(&s), "{index} {s}");
                assert!(reason.contains("limits"), "{reason}");
            }
            other => panic!("expected infeasible, got {other:?}"),
        }
    }
    let ok = Limits {
        torque: vec![1.0],
        speed: None,
        acceleration: Some(vec![5.0]),
    };
    optimal(&source, &ok, &OptimalSettings::default()).expect("4 rad/s^2 are enough");
}

static INERTIA: Inertia = Inertia(0.01);

struct Broken {
    nan: bool,
}

impl RobotDynamics for Broken {
    fn dof(&self) -> usize {
        1
    }
    fn inverse_dynamics(
        &self,
        q: &[f64],
        _qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        if q[0] > 0.5 {
            if self.nan {
                tau[0] = f64::NAN;
                return Ok(());
            }
            return Err("out of the model's range".into());
        }
        tau[0] = qdd[0];
        Ok(())
    }
}

#[test]
fn failing_dynamics_name_the_sample() {
    let s: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
    let q = s.clone();
    let path = JointPath::new(s, 1, q, false).expect("the path");
    let limits = Limits::uniform(1, 1.0, None);
    let err = |nan: bool| {
        let d = Broken { nan };
        let source = RobotPath::new(&path, &d, 1.0, Friction::none()).expect("the source");
        optimal(&source, &limits, &OptimalSettings::default()).unwrap_err()
    };
    match err(false) {
        PathError::Dynamics { index, s, message } => {
            assert_eq!(index, 6, "{s}");
            assert!(message.contains("range"), "{message}");
        }
        e => panic!("{e:?}"),
    }
    match err(true) {
        PathError::NonFinite { index, what, .. } => {
            assert_eq!(index, 6);
            assert!(what.ends_with("[0]"), "{what}");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn minimum_time_is_bang_bang_and_certifies_the_bound() {
    // The inertia: rest to rest over D within |J qdd| <= tau takes at least 2 sqrt(J D / tau).
    let (j, d, t, tau) = (0.02, LINE, 0.5, 1.0);
    let path = line();
    let inertia = Inertia(j);
    let source = RobotPath::new(&path, &inertia, t, Friction::none()).expect("the source");
    let settings = OptimalSettings::default();
    let fastest = minimum_time(&source, &Limits::uniform(1, tau, None), &settings).expect("time");
    let want = 2.0 * (j * d / tau).sqrt();
    eprintln!(
        "inertia: minimum time {:.6} s, bang-bang {want:.6} s ({:+.2e})",
        fastest.time,
        fastest.time / want - 1.0
    );
    assert!((fastest.time / want - 1.0).abs() < 5e-3, "{}", fastest.time);
    let end = fastest.profile.knot_times().last().copied().unwrap_or(0.0);
    assert!((end - 1.0).abs() < 1e-12, "{end}");
    // The arm: at lambda* times its torque limits the minimum time is the duration.
    let t = ARM_DURATION;
    let path = arm_joint_path(301);
    let source = arm_source(&path);
    let limits = Limits {
        torque: vec![30.0, 12.0],
        speed: Some(vec![6.0, 6.0]),
        acceleration: None,
    };
    let best = optimal(&source, &limits, &settings).expect("optimal");
    let at_bound = Limits {
        torque: limits.torque.iter().map(|l| l * best.bound).collect(),
        ..limits.clone()
    };
    let certificate = minimum_time(&source, &at_bound, &settings).expect("time");
    eprintln!(
        "two-link: lambda* {:.6}, minimum time there {:.6} s against the duration {t} s ({:+.2e})",
        best.bound,
        certificate.time,
        certificate.time / t - 1.0
    );
    assert!((certificate.time / t - 1.0).abs() < 1e-2);
    // Below the bound the duration cannot be kept, above it the path runs faster.
    let scaled = |f: f64| Limits {
        torque: at_bound.torque.iter().map(|l| l * f).collect(),
        ..limits.clone()
    };
    assert!(
        minimum_time(&source, &scaled(0.97), &settings)
            .expect("time")
            .time
            > t
    );
    assert!(
        minimum_time(&source, &scaled(1.03), &settings)
            .expect("time")
            .time
            < t
    );
    // Limits gravity alone exceeds: infeasible, naming the point.
    let weak = Limits::uniform(2, 1e-3, None);
    let e = minimum_time(&source, &weak, &settings).unwrap_err();
    assert!(matches!(e, PathError::Infeasible { .. }), "{e}");
}
