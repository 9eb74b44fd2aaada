//! The PMC as one robot of the path-dynamics core:
//! - its closed-form torque coefficients (`schedule::optimal::PmcPath`, through the inverse
//!   kinematics of the Cartesian path: `a = I qp / T`, `b = I qpp + C qp`, `c` gravity) equal the
//!   core's three-call split of its inverse dynamics in motor angles (`PmcDynamics`, through the
//!   forward kinematics) at every sample of the Adept cycle;
//! - `optimal` on the PMC's motor-angle samples through `JointPath` and `PmcDynamics` (a
//!   periodic spline of the motor angles, not the Cartesian interpolant) finds the same bound as
//!   through `PmcPath`, to the difference of the two interpolations;
//! - pmc certifies its own bound on the PMC: the minimum time at `lambda*` times the motors'
//!   peak torque is the cycle time.

use pmc_ctrl::path::RobotDynamics;
use pmc_ctrl::path::{
    minimum_time, optimal, JointPath, Limits, OptimalSettings, PathSource, RobotPath,
};
use pmc_ctrl::schedule::evaluate;
use pmc_ctrl::schedule::optimal::{optimal_retiming, PmcDynamics, PmcPath};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

#[test]
fn closed_form_coefficients_equal_the_three_call_split() {
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let traj = AdeptCycle::at_frequency(2.0)
        .sample(201)
        .expect("the cycle");
    let period = traj.duration();
    let source = PmcPath::new(&dynamics, &traj);
    let before = evaluate(&dynamics, &p.motor, traj.clone()).expect("evaluated");
    let j = &before.joint;
    let id = PmcDynamics(&dynamics);
    let mut out = [0.0; 20];
    let (mut c, mut t1, mut t2) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let mut worst = 0.0_f64;
    for k in 0..j.len() {
        let s = source.samples()[k];
        source.point(s, k, &mut out).expect("a point");
        let (q, qp, qpp) = (j.psi()[k], j.psi_d()[k], j.psi_dd()[k]);
        let z = [0.0; 4];
        id.inverse_dynamics(q.as_slice(), &z, &z, &mut c)
            .expect("ID");
        id.inverse_dynamics(q.as_slice(), &z, qp.as_slice(), &mut t1)
            .expect("ID");
        id.inverse_dynamics(q.as_slice(), qp.as_slice(), qpp.as_slice(), &mut t2)
            .expect("ID");
        for m in 0..4 {
            let split = [(t1[m] - c[m]) / period, t2[m] - c[m], c[m], qp[m], qpp[m]];
            for (f, want) in split.iter().enumerate() {
                let got = out[f * 4 + m];
                let scale = 1.0 + want.abs();
                worst = worst.max((got - want).abs() / scale);
                assert!(
                    (got - want).abs() <= 1e-9 * scale,
                    "sample {k}, field {f}, motor {m}: {got} vs {want}"
                );
            }
        }
    }
    eprintln!("closed form against the three-call split: largest difference {worst:.1e}");
}

#[test]
fn optimal_through_the_motor_angle_spline_finds_the_same_bound() {
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    let traj = AdeptCycle::at_frequency(2.0)
        .sample(401)
        .expect("the cycle");
    let through_ik = optimal_retiming(&dynamics, &p.motor, &traj, 40, 10.0).expect("optimal");
    let before = evaluate(&dynamics, &p.motor, traj.clone()).expect("evaluated");
    let j = &before.joint;
    let s: Vec<f64> = j.t().iter().map(|t| t / traj.duration()).collect();
    let q: Vec<f64> = j
        .psi()
        .iter()
        .flat_map(|v| v.iter().copied().collect::<Vec<_>>())
        .collect();
    let path = JointPath::new(s, 4, q, true).expect("the path");
    let id = PmcDynamics(&dynamics);
    let friction = PmcPath::new(&dynamics, &traj).friction().clone();
    let source = RobotPath::new(&path, &id, traj.duration(), friction).expect("the source");
    let limits = Limits::uniform(4, p.motor.peak_torque, Some(p.motor.max_speed));
    let through_fk = optimal(&source, &limits, &OptimalSettings::default()).expect("optimal");
    let rel = through_fk.bound / through_ik.bound - 1.0;
    eprintln!(
        "optimal at 2 Hz: {:.6} through the inverse kinematics, {:.6} through a spline of the motor angles ({:+.2e})",
        through_ik.bound, through_fk.bound, rel
    );
    assert!(rel.abs() < 2e-3, "{rel}");
}

#[test]
fn the_minimum_time_at_the_bound_is_the_cycle_time() {
    let p = PmcParams::default();
    let dynamics = Dynamics::new(&p);
    for f in [1.0, 3.0] {
        let traj = AdeptCycle::at_frequency(f).sample(1001).expect("the cycle");
        let source = PmcPath::new(&dynamics, &traj);
        let best = optimal_retiming(&dynamics, &p.motor, &traj, 40, 10.0).expect("optimal");
        let limits = Limits::uniform(4, best.bound * p.motor.peak_torque, None);
        let fastest =
            minimum_time(&source, &limits, &OptimalSettings::default()).expect("minimum time");
        let rel = fastest.time / traj.duration() - 1.0;
        eprintln!(
            "{f} Hz: lambda* {:.6}, the minimum time there {:.6} s against the cycle time {:.6} s ({rel:+.2e})",
            best.bound,
            fastest.time,
            traj.duration()
        );
        assert!(rel.abs() < 1e-2, "{rel}");
    }
}
