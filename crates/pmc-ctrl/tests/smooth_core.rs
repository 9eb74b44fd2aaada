//! `smooth` on the path-dynamics core (`pmc_ctrl::path::smooth`) for robots other than the PMC:
//! - every constraint kind (peak torque, speed, torque rate, jerk, RMS torque) solved by the
//!   interior point and by clarabel through the `ConvexSolver` trait on the same program (one
//!   solve, no refinement): the same objective and the same solution;
//! - a solver that fails is replaced by clarabel (the result is clarabel's alone), and an
//!   infeasible program is certified by clarabel as a typed `Infeasible` error;
//! - the two-link arm of `tests/path.rs` on a path at rest at both ends (a joint path composed
//!   with a quintic time law), per-joint torque limits: its motion evaluated by the test's own
//!   dynamics on a dense time grid keeps the reported peak (to 1e-3, the interpolation of the
//!   path's coefficients between its 201 samples) and the duration (to 1e-9);
//! - a 7-joint synthetic `PathProblem` with per-joint torque, speed and torque-rate limits
//!   solves, each joint within its limits on the dense check.

mod common;

use common::TwoLink;
use pmc_ctrl::path::smooth::{
    all, check_dense, smooth, smooth_with, Objective, Smooth, SmoothLimits, SmoothOptions,
};
use pmc_ctrl::path::solver::clarabel::Clarabel;
use pmc_ctrl::path::solver::ipm::Ipm;
use pmc_ctrl::path::solver::{ConvexSolver, Fallback, Program, Solution, SolverError};
use pmc_ctrl::path::{
    Fields, Friction, JointPath, Limits, PathError, PathProblem, PathSource, RobotPath,
};

const ARM: TwoLink = TwoLink {
    m: [1.5, 0.8],
    l: [0.5, 0.4],
};

/// Duration of the arm's move (s).
const T: f64 = 0.8;

/// Viscous damping of the arm's joints (N m s/rad).
const DAMPING: f64 = 0.05;

/// The quintic time law `p(s) = 10 s^3 - 15 s^4 + 6 s^5` and its two derivatives: at rest
/// (`p' = p'' = 0`) at both ends.
fn quintic(s: f64) -> (f64, f64, f64) {
    let (s2, s3) = (s * s, s * s * s);
    (
        10.0 * s3 - 15.0 * s2 * s2 + 6.0 * s3 * s2,
        30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2,
        60.0 * s - 180.0 * s2 + 120.0 * s3,
    )
}

/// The arm's joint path: a straight line in joint space from `Q0` to `Q1` along the quintic.
const Q0: [f64; 2] = [-0.4, 0.9];
const Q1: [f64; 2] = [1.1, -0.3];

fn arm_q(s: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let (p, p1, p2) = quintic(s);
    let d = [Q1[0] - Q0[0], Q1[1] - Q0[1]];
    (
        [Q0[0] + d[0] * p, Q0[1] + d[1] * p],
        [d[0] * p1, d[1] * p1],
        [d[0] * p2, d[1] * p2],
    )
}

/// The arm's path dynamics on 201 uniform samples (the joint path a not-a-knot spline through
/// them), sampled into a `PathProblem`.
fn arm_problem() -> PathProblem {
    let n = 201;
    let s: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let q: Vec<f64> = s.iter().flat_map(|&x| arm_q(x).0).collect();
    let path = JointPath::new(s, 2, q, false).expect("the joint path");
    let friction = Friction::uniform(2, DAMPING, 0.0, 0.0);
    let source = RobotPath::new(&path, &ARM, T, friction).expect("the source");
    PathProblem::sample(&source).expect("the problem")
}

/// Per-joint peak torques (N m): the second joint's far lower.
const PEAK: [f64; 2] = [30.0, 6.0];

fn arm_limits() -> SmoothLimits {
    SmoothLimits {
        joints: Limits {
            torque: PEAK.to_vec(),
            speed: None,
            acceleration: None,
        },
        ..SmoothLimits::default()
    }
}

/// One solve of one fixed program: no warm start, no refinement, one iteration.
fn one_program() -> SmoothOptions {
    SmoothOptions {
        knots: 40,
        collocation: 2,
        max_iterations: 1,
        warm_start: false,
        refine: false,
        ..SmoothOptions::default()
    }
}

/// The arm's original timing's dense figures (beta = 1).
fn original(problem: &PathProblem) -> pmc_ctrl::path::smooth::DenseCheck {
    let one = pmc_ctrl::path::smooth::PeriodicBSpline::new(vec![1.0; 40]).expect("beta = 1");
    check_dense(problem, &PEAK, None, &one, 4000).expect("the check")
}

/// Limits that make each kind of constraint bind on the arm (from its original timing, and
/// for the speed from the optimum without it).
fn kinds(problem: &PathProblem, free: &Smooth) -> Vec<(&'static str, SmoothLimits)> {
    let o = original(problem);
    let base = arm_limits();
    let scaled = |v: &[f64], f: f64| v.iter().map(|x| x * f).collect::<Vec<_>>();
    let with = |f: &dyn Fn(&mut SmoothLimits)| {
        let mut l = base.clone();
        f(&mut l);
        l
    };
    vec![
        ("torque", base.clone()),
        (
            "speed",
            with(&|l| l.joints.speed = Some(scaled(&free.check.peak_speed, 0.9))),
        ),
        (
            "acceleration",
            with(&|l| {
                l.joints.acceleration = Some(scaled(&free.check.peak_acceleration, 0.9));
            }),
        ),
        (
            "torque rate",
            with(&|l| l.torque_rate = Some(scaled(&o.torque_rate, 1.2))),
        ),
        ("jerk", with(&|l| l.jerk = Some(scaled(&o.jerk, 1.2)))),
        (
            "RMS torque",
            with(&|l| l.rms_torque = Some(scaled(&o.rms_torque, 0.995))),
        ),
        (
            "RMS objective",
            with(&|l| {
                l.objective = Objective::RmsTorque;
                l.rms_torque = Some(o.rms_torque.clone());
            }),
        ),
    ]
}

/// The objective's value: the program's `lambda`, or the dense RMS ratio under the RMS
/// objective.
fn objective_of(s: &Smooth) -> f64 {
    match s.objective {
        Objective::PeakTorque => s.grid_bound,
        Objective::RmsTorque => s.rms_ratio.expect("rated"),
    }
}

fn largest_relative_difference(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs() / scale))
}

#[test]
fn every_constraint_kind_agrees_between_ipm_and_clarabel() {
    let problem = arm_problem();
    let free = smooth_with(&problem, &arm_limits(), &one_program(), &mut Ipm).expect("free");
    for (name, limits) in kinds(&problem, &free) {
        let ipm = smooth_with(&problem, &limits, &one_program(), &mut Ipm).expect(name);
        let cla =
            smooth_with(&problem, &limits, &one_program(), &mut Clarabel::default()).expect(name);
        let (vi, vc) = (objective_of(&ipm), objective_of(&cla));
        let objective = (vi - vc).abs() / vc;
        let solution =
            largest_relative_difference(&cla.spline.coefficients, &ipm.spline.coefficients);
        eprintln!(
            "{name}: objective ipm {vi:.8} clarabel {vc:.8} (lambda free {:.8}), differs by \
             {objective:.1e}, coefficients {solution:.1e}",
            free.grid_bound
        );
        // clarabel's termination tolerances are 1e-8 on its own (scaled) conic form: on the RMS
        // rows its optimum is 1.8e-6 above the interior point's.
        assert!(
            objective <= 1e-5,
            "{name}: objective differs by {objective:e}"
        );
        assert!(solution <= 1e-3, "{name}: solution differs by {solution:e}");
        // The RMS objective: below the RMS of the peak objective's optimum, within the peak.
        if limits.objective == Objective::RmsTorque {
            let rated = original(&problem).rms_torque;
            let free_rms = (0..2).fold(0.0_f64, |a, m| a.max(free.check.rms_torque[m] / rated[m]));
            eprintln!("  RMS ratio {vi:.6} against the peak objective's {free_rms:.6}");
            assert!(vi < free_rms * (1.0 - 1e-3), "{vi} against {free_rms}");
            // One program without refinement: the peak holds at the collocation points.
            assert!(ipm.bound <= 1.0 + 1e-2, "{}", ipm.bound);
            continue;
        }
        // The constraint binds: the optimum is above the one without it.
        if name != "torque" {
            assert!(
                ipm.grid_bound > free.grid_bound * (1.0 + 1e-4),
                "{name} does not bind: {} against {}",
                ipm.grid_bound,
                free.grid_bound
            );
        }
    }
}

/// Always fails, as a solver that does not converge.
struct Broken;

impl ConvexSolver for Broken {
    fn name(&self) -> &'static str {
        "broken"
    }
    fn solve(&mut self, _: &Program, _: &[f64], _: f64) -> Result<Solution, SolverError> {
        Err(SolverError::Failed {
            solver: "broken",
            status: "made to fail".into(),
        })
    }
}

#[test]
fn a_failing_solver_falls_back_and_infeasibility_is_certified() {
    let problem = arm_problem();
    let (limits, opt) = (arm_limits(), one_program());
    let alone = smooth_with(&problem, &limits, &opt, &mut Clarabel::default()).expect("clarabel");
    let mut chain = Fallback {
        first: Broken,
        second: Clarabel::default(),
    };
    let fallen = smooth_with(&problem, &limits, &opt, &mut chain).expect("the fallback");
    assert_eq!(alone, fallen);
    match smooth_with(&problem, &limits, &opt, &mut Broken) {
        Err(PathError::Solver { solver, status }) => {
            assert_eq!(solver, "broken");
            assert!(status.contains("made to fail"), "{status}");
        }
        other => panic!("expected a solver error, got {other:?}"),
    }
    // No re-timing within the duration keeps the joints at a tenth of their speed.
    let o = original(&problem);
    let mut slow = limits.clone();
    slow.joints.speed = Some(o.peak_speed.iter().map(|w| 0.1 * w).collect());
    match smooth(&problem, &slow, &SmoothOptions::default()) {
        Err(PathError::Infeasible { index, s, reason }) => {
            assert!(reason.contains("joint speeds"), "{reason}");
            assert!(index > 0 && s > 0.0 && s < 1.0, "{index} {s}");
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
}

/// The arm's torque at `s` of the re-timing `beta`, by the test's own dynamics.
fn arm_torque(s: f64, beta: f64, beta1: f64) -> [f64; 2] {
    let (q, q1, q2) = arm_q(s);
    // ds/dt = sqrt(beta) / T, d2s/dt2 = beta' / (2 T^2).
    let (sd, sdd) = (beta.sqrt() / T, beta1 / (2.0 * T * T));
    let qd = [q1[0] * sd, q1[1] * sd];
    let qdd = [0, 1].map(|i| q2[i] * sd * sd + q1[i] * sdd);
    let tau = ARM.torque(&q, &qd, &qdd);
    [0, 1].map(|i| tau[i] + DAMPING * qd[i])
}

/// The motion as run: on a uniform grid of time (20,000 intervals of the duration), `s(t)`
/// from the clock inverted by bisection; the largest `|tau_m| / tau_peak,m` and the duration.
fn as_run(r: &Smooth) -> (f64, f64) {
    let spline = &r.spline;
    let duration = T * spline.cycle_time();
    let n = 20_000;
    let mut peak = 0.0_f64;
    for i in 0..=n {
        let sigma = i as f64 / n as f64 * spline.cycle_time();
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if spline.time(0.0, mid) < sigma {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let s = 0.5 * (lo + hi);
        let (beta, beta1, _) = spline.eval(s);
        let tau = arm_torque(s, beta, beta1);
        peak = peak.max((tau[0] / PEAK[0]).abs().max((tau[1] / PEAK[1]).abs()));
    }
    (peak, duration)
}

#[test]
fn two_link_arm_keeps_its_bound_as_run() {
    let problem = arm_problem();
    let opt = SmoothOptions {
        knots: 100,
        ..SmoothOptions::default()
    };
    let r = smooth(&problem, &arm_limits(), &opt).expect("smooth on the arm");
    let (peak, duration) = as_run(&r);
    let before = original(&problem).bound;
    eprintln!(
        "arm: bound {:.6} (grid {:.6}), as run {peak:.6}, original {before:.6}, duration {duration}",
        r.bound, r.grid_bound
    );
    assert!(r.converged);
    assert!((duration - T).abs() <= 1e-9 * T, "duration {duration}");
    assert!(
        (peak - r.bound).abs() <= 1e-3 * r.bound,
        "as run {peak} against the reported {}",
        r.bound
    );
    assert!(r.bound < 0.9 * before, "{} against {before}", r.bound);
    // The per-joint limits: each joint's dense peak within its own limit times the bound.
    for m in 0..2 {
        assert!(r.check.peak_torque[m] <= r.bound * PEAK[m] * (1.0 + 1e-12));
    }
}

/// A 7-joint synthetic path: joint `m` moves `q_m = A_m sin(2 pi s + phi_m)` (a cycle, marked
/// periodic: it moves through its seam), with inertia `J_m`, gravity-like `G_m cos q_m`, no
/// coupling.
fn seven_joints(n: usize) -> PathProblem {
    let dof = 7;
    let t = 2.0;
    let s: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let mut f: [Vec<f64>; 5] = Default::default();
    let tau = 2.0 * std::f64::consts::PI;
    for &x in &s {
        for m in 0..dof {
            let (amp, phi) = (0.3 + 0.1 * m as f64, 0.7 * m as f64);
            let (j, g) = (0.5 + 0.2 * m as f64, 3.0 - 0.3 * m as f64);
            let q = amp * (tau * x + phi).sin();
            let qp = amp * tau * (tau * x + phi).cos() / t;
            let qpp = -amp * tau * tau * (tau * x + phi).sin() / (t * t);
            let v = [j * qp / t, j * qpp, g * q.cos(), qp, qpp];
            for (fi, vi) in f.iter_mut().zip(v) {
                fi.push(vi);
            }
        }
    }
    let fields = Fields {
        a: &f[0],
        b: &f[1],
        c: &f[2],
        qp: &f[3],
        qpp: &f[4],
    };
    PathProblem::new(s, dof, fields, t, Friction::uniform(dof, 0.02, 0.0, 0.0))
        .expect("7 joints")
        .with_periodic(true)
}

#[test]
fn seven_joints_solve_within_their_limits() {
    let problem = seven_joints(301);
    assert_eq!(problem.dof(), 7);
    let torque: Vec<f64> = (0..7).map(|m| 4.0 - 0.3 * m as f64).collect();
    let limits = SmoothLimits {
        joints: Limits {
            torque: torque.clone(),
            speed: Some(all(7, 4.0)),
            acceleration: None,
        },
        ..SmoothLimits::default()
    };
    // Torque rates at 1.1 of the original timing's (beta = 1), per joint.
    let one = pmc_ctrl::path::smooth::PeriodicBSpline::new(vec![1.0; 64]).expect("beta = 1");
    let o = check_dense(&problem, &torque, None, &one, 4000).expect("the check");
    let limits = SmoothLimits {
        torque_rate: Some(o.torque_rate.iter().map(|r| 1.1 * r).collect()),
        ..limits
    };
    let opt = SmoothOptions {
        knots: 64,
        ..SmoothOptions::default()
    };
    let r = smooth(&problem, &limits, &opt).expect("7 joints");
    eprintln!(
        "7 joints: bound {:.5}, {} solves, converged {}, rates {:?}",
        r.bound, r.iterations, r.converged, r.check.torque_rate
    );
    assert!((r.cycle_time - 1.0).abs() <= 1e-9);
    assert!(r.check.speed_ratio <= 1.0 + 1e-3, "{}", r.check.speed_ratio);
    let rates = limits.torque_rate.as_ref().expect("rates");
    for m in 0..7 {
        assert!(r.check.peak_torque[m] <= r.bound * torque[m] * (1.0 + 1e-12));
        assert!(r.check.torque_rate[m] <= rates[m] * (1.0 + opt.rate_tolerance));
    }
}
