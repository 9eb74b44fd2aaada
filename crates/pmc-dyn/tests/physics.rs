//! The dynamics model checked by physics: power balance, zero net work over a closed cycle,
//! symmetric positive definite mass matrix, forward/inverse consistency, the f^2 scaling law,
//! static gravity against virtual work, RK4 energy conservation and its order.
//!
//! Energies here are computed independently of the torque code: body velocities come from
//! central differences of body positions and rotation angles in time, not from `T_i`.

use nalgebra::{Matrix4, Vector3};
use pmc_dyn::{simulate_open_loop, Dynamics, N_BODIES};
use pmc_kin::{AdeptCycle, Joints, Kinematics, PmcParams, Pose};

fn robot(gravity: bool, damping: bool) -> PmcParams {
    let mut p = PmcParams::default();
    if !gravity {
        p.gravity = [0.0; 3];
    }
    if !damping {
        p.motor.viscous_damping = 0.0;
    }
    p
}

/// The robot with every screw's, nut's and the peppermill's centre of mass moved off its axis
/// (the default has them on it, which the model exploits: this exercises the general path).
fn off_axis(mut p: PmcParams) -> PmcParams {
    for (i, limb) in p.limb.iter_mut().enumerate() {
        let s = if i == 0 { 1.0 } else { -1.0 };
        limb.screw_left.com = [0.01, 0.004 * s, -0.003];
        limb.screw_right.com = [-0.002, 0.003, 0.005 * s];
        limb.nut.com = [0.004, -0.006 * s, 0.008];
    }
    p.peppermill.com = [0.007, -0.004, p.peppermill.com[2]];
    p.validate().expect("off-axis robot is valid");
    p
}

/// Body centres of mass and rotation angles at pose `x`.
fn body_positions(dynamics: &Dynamics, x: &Pose) -> [(Vector3<f64>, f64); N_BODIES] {
    let cfg = dynamics.bodies.kin.configuration(x).unwrap();
    dynamics.bodies.poses(&cfg).map(|p| (p.com, p.angle))
}

/// Kinetic energy at time t of the cycle by central differences of body positions (step h).
fn kinetic_energy_fd(dynamics: &Dynamics, cycle: &AdeptCycle, t: f64, h: f64) -> f64 {
    let a = body_positions(dynamics, &cycle.pose(t - h).0);
    let b = body_positions(dynamics, &cycle.pose(t + h).0);
    let cfg = dynamics.bodies.kin.configuration(&cycle.pose(t).0).unwrap();
    let poses = dynamics.bodies.poses(&cfg);
    let mut ke = 0.0;
    for i in 0..N_BODIES {
        let v = (b[i].0 - a[i].0) / (2.0 * h);
        let w = (b[i].1 - a[i].1) / (2.0 * h);
        let body = &dynamics.bodies.bodies[i];
        let r = poses[i].rotation;
        let inertia = r * body.inertia * r.transpose();
        let k = poses[i].axis;
        ke += 0.5 * body.mass * v.norm_squared() + 0.5 * w * w * k.dot(&(inertia * k));
    }
    ke
}

fn potential_energy(dynamics: &Dynamics, x: &Pose) -> f64 {
    body_positions(dynamics, x)
        .iter()
        .zip(&dynamics.bodies.bodies)
        .map(|((c, _), b)| -b.mass * dynamics.gravity.dot(c))
        .sum()
}

fn torque_at(dynamics: &Dynamics, cycle: &AdeptCycle, t: f64) -> (Joints, Joints) {
    let (x, xd, xdd) = cycle.pose(t);
    let js = dynamics.bodies.kin.joint_state(&x, &xd, &xdd).unwrap();
    let tau = dynamics
        .inverse_dynamics(&js.psi, &js.psi_d, &js.psi_dd)
        .unwrap()
        .total;
    (tau, js.psi_d)
}

#[test]
fn power_balance_along_the_adept_cycle() {
    for params in [robot(true, true), off_axis(robot(true, true))] {
        power_balance(&params);
    }
}

fn power_balance(params: &PmcParams) {
    let dynamics = Dynamics::new(params);
    for f in [1.0, 2.0, 3.5] {
        let cycle = AdeptCycle::at_frequency(f);
        let period = cycle.period();
        let (h_v, h_e) = (1e-6 * period, 1e-4 * period);
        let energy = |t: f64| {
            kinetic_energy_fd(&dynamics, &cycle, t, h_v)
                + potential_energy(&dynamics, &cycle.pose(t).0)
        };
        let mut worst = 0.0_f64;
        let mut scale = 0.0_f64;
        for k in 0..200 {
            // Off the segment joins of the time law, where the jerk (so d2E/dt2) jumps and a
            // central difference straddling the join would be only first-order accurate.
            let t = period * (k as f64 + 0.37) / 200.0;
            let (tau, psi_d) = torque_at(&dynamics, &cycle, t);
            let power = tau.dot(&psi_d);
            // Fourth-order central difference.
            let de_dt = (8.0 * (energy(t + h_e) - energy(t - h_e))
                - (energy(t + 2.0 * h_e) - energy(t - 2.0 * h_e)))
                / (12.0 * h_e);
            let dissipated = params.motor.viscous_damping * psi_d.norm_squared();
            worst = worst.max((power - de_dt - dissipated).abs());
            scale = scale.max(power.abs());
        }
        assert!(
            worst < 1e-5 * scale,
            "f = {f}: power balance off by {worst} W (peak power {scale} W)"
        );
    }
}

#[test]
fn zero_net_work_over_a_closed_frictionless_cycle() {
    let dynamics = Dynamics::new(&robot(true, false));
    for f in [1.0, 3.0] {
        let cycle = AdeptCycle::at_frequency(f);
        let n = 4000;
        let period = cycle.period();
        let (mut work, mut gross) = (0.0, 0.0);
        for k in 0..n {
            // Midpoint rule on a periodic integrand: spectrally accurate.
            let t = period * (k as f64 + 0.5) / n as f64;
            let (tau, psi_d) = torque_at(&dynamics, &cycle, t);
            work += tau.dot(&psi_d) * period / n as f64;
            gross += tau.dot(&psi_d).abs() * period / n as f64;
        }
        assert!(
            work.abs() < 1e-9 * gross,
            "f = {f}: net work {work} J of gross {gross} J"
        );
    }
}

#[test]
fn mass_matrix_is_spd_and_forward_inverts_inverse() {
    for params in [robot(true, true), off_axis(robot(true, true))] {
        spd_and_inverse(&Dynamics::new(&params));
    }
}

fn spd_and_inverse(dynamics: &Dynamics) {
    let cycle = AdeptCycle::at_frequency(2.0);
    for k in 0..100 {
        let t = cycle.period() * k as f64 / 100.0;
        let (x, xd, xdd) = cycle.pose(t);
        let js = dynamics.bodies.kin.joint_state(&x, &xd, &xdd).unwrap();
        let m = dynamics.mass_matrix(&js.psi).unwrap();
        assert!((m - m.transpose()).amax() < 1e-15 * m.amax(), "asymmetric");
        let eig = m.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "not positive definite: {eig}");
        let tau = dynamics
            .inverse_dynamics(&js.psi, &js.psi_d, &js.psi_dd)
            .unwrap()
            .total;
        let back = dynamics.forward_dynamics(&js.psi, &js.psi_d, &tau).unwrap();
        let err = (back - js.psi_dd).amax() / js.psi_dd.amax().max(1.0);
        assert!(err < 1e-9, "forward(inverse) off by {err} (relative)");
    }
}

#[test]
fn torques_scale_with_the_square_of_the_frequency() {
    let dynamics = Dynamics::new(&robot(false, false));
    let (c1, c3) = (AdeptCycle::at_frequency(1.0), AdeptCycle::at_frequency(3.0));
    for k in 0..50 {
        let s = k as f64 / 50.0;
        let (t1, _) = torque_at(&dynamics, &c1, s * c1.period());
        let (t3, _) = torque_at(&dynamics, &c3, s * c3.period());
        assert!(
            (t3 - t1 * 9.0).amax() < 1e-9 * t3.amax().max(1e-3),
            "phase {s}: {t1} vs {t3}"
        );
    }
}

#[test]
fn static_gravity_torque_matches_virtual_work() {
    for params in [robot(true, true), off_axis(robot(true, true))] {
        static_gravity(&Dynamics::new(&params));
    }
}

fn static_gravity(dynamics: &Dynamics) {
    let kin: &Kinematics = &dynamics.bodies.kin;
    let cycle = AdeptCycle::default();
    for k in 0..10 {
        let x = cycle.pose(cycle.period() * k as f64 / 10.0).0;
        let cfg = kin.configuration(&x).unwrap();
        // Generalised weight in pose space by central differences of the potential energy.
        let mut dv = Pose::zeros();
        for c in 0..4 {
            let mut e = Pose::zeros();
            e[c] = 1e-6;
            dv[c] = (potential_energy(dynamics, &(x + e)) - potential_energy(dynamics, &(x - e)))
                / 2e-6;
        }
        // Virtual work: tau . dPsi = dV with dPsi = J dx, so tau = J^-T dV/dx.
        let expected = kin.jacobian(&cfg).transpose().try_inverse().unwrap() * dv;
        let tau = dynamics
            .inverse_dynamics(&cfg.psi, &Joints::zeros(), &Joints::zeros())
            .unwrap();
        assert!(tau.velocity_product.amax() == 0.0 && tau.inertial.amax() == 0.0);
        assert!(
            (tau.total - expected).amax() < 1e-7 * expected.amax(),
            "{} vs {expected}",
            tau.total
        );
    }
}

#[test]
fn velocity_product_equals_coriolis_matrix_times_speed() {
    for params in [robot(true, true), off_axis(robot(true, true))] {
        velocity_product(&Dynamics::new(&params));
    }
}

fn velocity_product(dynamics: &Dynamics) {
    let cycle = AdeptCycle::at_frequency(3.0);
    for k in 0..20 {
        let (x, xd, xdd) = cycle.pose(cycle.period() * k as f64 / 20.0);
        let js = dynamics.bodies.kin.joint_state(&x, &xd, &xdd).unwrap();
        let cfg = dynamics.configuration(&js.psi).unwrap();
        let c: Matrix4<f64> = dynamics.coriolis_matrix_at(&cfg, &js.psi_d);
        let tau = dynamics.inverse_dynamics_at(&cfg, &js.psi_d, &js.psi_dd);
        let scale = tau.velocity_product.amax().max(1e-6);
        assert!((c * js.psi_d - tau.velocity_product).amax() < 1e-9 * scale);
    }
}

#[test]
fn twist_shaping_matches_body_motion_and_its_derivative() {
    let dynamics = Dynamics::new(&robot(true, true));
    let kin = &dynamics.bodies.kin;
    let cycle = AdeptCycle::at_frequency(2.0);
    let h = 1e-6;
    for k in 1..20 {
        let t = cycle.period() * k as f64 / 20.0;
        let (x, xd, xdd) = cycle.pose(t);
        let js = kin.joint_state(&x, &xd, &xdd).unwrap();
        let cfg = kin.configuration(&x).unwrap();
        let states = dynamics.bodies.states(&cfg);
        let (a, b) = (
            body_positions(&dynamics, &cycle.pose(t - h).0),
            body_positions(&dynamics, &cycle.pose(t + h).0),
        );
        let tdot = dynamics.bodies.twist_shaping_dot(&cfg, &states, &js.psi_d);
        let sa = dynamics
            .bodies
            .states(&kin.configuration(&cycle.pose(t - h).0).unwrap());
        let sb = dynamics
            .bodies
            .states(&kin.configuration(&cycle.pose(t + h).0).unwrap());
        for i in 0..N_BODIES {
            let twist = states[i].t_shape() * js.psi_d;
            let v = (b[i].0 - a[i].0) / (2.0 * h);
            let w = (b[i].1 - a[i].1) / (2.0 * h);
            let scale = twist.amax().max(1e-3);
            assert!(
                (twist.fixed_rows::<3>(3) - v).amax() < 1e-6 * scale,
                "body {i} velocity"
            );
            assert!(
                (twist.fixed_rows::<3>(0) - states[i].axis * w).amax() < 1e-6 * scale,
                "body {i} angular velocity"
            );
            let fd = (sb[i].t_shape() - sa[i].t_shape()) / (2.0 * h);
            assert!(
                (tdot[i] - fd).amax() < 1e-5 * fd.amax().max(1.0),
                "body {i} T_dot\n{}\n{fd}",
                tdot[i]
            );
        }
    }
}

#[test]
fn rk4_conserves_energy_to_fourth_order() {
    // Frictionless, weightless, unforced: kinetic energy is conserved.
    let dynamics = Dynamics::new(&robot(false, false));
    let x0 = AdeptCycle::default().pose(0.0).0 + Pose::new(0.1, 0.1, 0.02, 0.0);
    let cfg = dynamics.bodies.kin.configuration(&x0).unwrap();
    let xd0 = Pose::new(0.3, -0.2, 0.1, 2.0);
    let psi_d0 = dynamics.bodies.kin.jacobian(&cfg) * xd0;
    let e0 = dynamics.kinetic_energy_at(&cfg, &psi_d0);
    let drift = |dt: f64| {
        let steps = (0.2 / dt).round() as usize;
        let run = simulate_open_loop(
            &dynamics,
            &cfg.psi,
            &psi_d0,
            |_, _, _| Joints::zeros(),
            dt,
            steps,
        )
        .unwrap();
        let (psi, psi_d) = (run.psi[steps], run.psi_d[steps]);
        let c = dynamics.configuration(&psi).unwrap();
        (dynamics.kinetic_energy_at(&c, &psi_d) - e0).abs() / e0
    };
    let (e1, e2) = (drift(4e-3), drift(2e-3));
    assert!(e2 < 1e-6, "energy drift {e2}");
    let ratio = e1 / e2;
    assert!(
        (10.0..24.0).contains(&ratio),
        "halving the step cut the energy error by {ratio} ({e1} -> {e2})"
    );
}

#[test]
fn bad_input_gets_an_error() {
    let dynamics = Dynamics::new(&robot(true, true));
    let psi = dynamics
        .bodies
        .kin
        .inverse(&AdeptCycle::default().pick())
        .unwrap();
    let nan = Joints::new(0.0, f64::NAN, 0.0, 0.0);
    assert!(dynamics
        .inverse_dynamics(&psi, &nan, &Joints::zeros())
        .unwrap_err()
        .to_string()
        .contains("psi_d"));
    assert!(dynamics
        .inverse_dynamics(&nan, &Joints::zeros(), &Joints::zeros())
        .is_err());
    assert!(dynamics
        .forward_dynamics(&psi, &Joints::zeros(), &nan)
        .unwrap_err()
        .to_string()
        .contains("tau"));
    // Motor angles that no pose of this robot has.
    let far = psi + Joints::new(0.0, 0.0, 1000.0, -1000.0); // drive 2 moved 9.5 m
    let e = dynamics.mass_matrix(&far).unwrap_err().to_string();
    assert!(e.contains("limb"), "{e}");
    // A free fall leaves the workspace: the simulation stops with time and state.
    let e = simulate_open_loop(
        &dynamics,
        &psi,
        &Joints::zeros(),
        |_, _, _| Joints::zeros(),
        1e-3,
        5000,
    )
    .unwrap_err();
    assert!(e.to_string().contains("diverged at t ="), "{e}");
}
