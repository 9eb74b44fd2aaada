//! Motor limits: the violations of a motor check name the right motor, limit, time and excess
//! (checked against peaks computed here from the torques), and the Adept-cycle frequency limit
//! is found per limit (peak torque, speed, RMS torque) with the binding one the lowest.

use pmc_dyn::{
    adept_check, adept_frequency_limit, torque_trajectory, Dynamics, Limit, MotorCheck, Violation,
};
use pmc_kin::{AdeptCycle, Joints, PmcParams};

const SAMPLES: usize = 1001;

fn default_robot() -> (PmcParams, Dynamics) {
    let p = PmcParams::default();
    let d = Dynamics::new(&p);
    (p, d)
}

/// Per motor: the largest |tau| and its time, and the trapezoidal RMS, computed independently of
/// `MotorCheck`.
fn independent_peaks(t: &[f64], tau: &[Joints]) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let mut peak = [0.0; 4];
    let mut when = [0.0; 4];
    let mut sq = [0.0; 4];
    for m in 0..4 {
        for k in 0..t.len() {
            let v = tau[k][m].abs();
            if v > peak[m] {
                peak[m] = v;
                when[m] = t[k];
            }
            if k > 0 {
                sq[m] += 0.5 * (t[k] - t[k - 1]) * (tau[k][m].powi(2) + tau[k - 1][m].powi(2));
            }
        }
    }
    let duration = t[t.len() - 1] - t[0];
    (peak, when, sq.map(|s| (s / duration).sqrt()))
}

#[test]
fn violations_name_the_motor_limit_and_excess() {
    let (p, d) = default_robot();
    let motor = &p.motor;
    // At 1 Hz the default robot is well within every limit.
    let ok = adept_check(&d, motor, &AdeptCycle::default(), 1.0, SAMPLES).unwrap();
    assert!(ok.limits_ok && ok.violations().is_empty());

    // At 3 Hz: within peak torque and speed (3.53 Hz, 4.28 Hz), over the rated RMS torque.
    let cycle = AdeptCycle::at_frequency(3.0);
    let traj = cycle
        .sample(SAMPLES)
        .unwrap()
        .to_joint(&d.bodies.kin)
        .unwrap();
    let tau: Vec<Joints> = torque_trajectory(&d, &traj)
        .unwrap()
        .iter()
        .map(|b| b.total)
        .collect();
    let check = MotorCheck::new(motor, traj.t(), traj.psi_d(), &tau);
    let v = check.violations();
    assert!(!check.limits_ok);
    let (peak, when, rms) = independent_peaks(traj.t(), &tau);
    let want: Vec<usize> = (0..4).filter(|&m| rms[m] > motor.rated_torque).collect();
    assert!(!want.is_empty(), "RMS torques {rms:?} N m");
    assert!(peak.iter().all(|&x| x <= motor.peak_torque), "{peak:?}");
    assert!(v.iter().all(|x| x.limit == Limit::RmsTorque), "{v:?}");
    let mut got: Vec<usize> = v.iter().map(|x| x.motor).collect();
    got.sort();
    assert_eq!(got, want);
    for x in &v {
        let m = x.motor;
        assert!(
            (x.value - rms[m]).abs() <= 1e-12 * rms[m],
            "{x:?} vs {}",
            rms[m]
        );
        assert_eq!(x.rating, motor.rated_torque);
        assert!((x.ratio - rms[m] / motor.rated_torque).abs() < 1e-12);
        assert_eq!(x.t, when[m]);
    }
    // Worst first.
    assert!(v.windows(2).all(|w| w[0].ratio >= w[1].ratio));

    // Scaled by 1.5, the torques exceed peak torque too: the worst motor is the one with the
    // largest |tau|, at its time.
    let big: Vec<Joints> = tau.iter().map(|t| t * 1.5).collect();
    let check = MotorCheck::new(motor, traj.t(), traj.psi_d(), &big);
    let v = check.violations();
    let hardest = (0..4).max_by(|&a, &b| peak[a].total_cmp(&peak[b])).unwrap();
    let top = v
        .iter()
        .find(|x| x.limit == Limit::PeakTorque)
        .expect("peak torque violated");
    assert_eq!((top.motor, top.t), (hardest, when[hardest]));
    assert!((top.value - 1.5 * peak[hardest]).abs() < 1e-12);
    let text = top.to_string();
    assert!(
        text.starts_with(&format!("{} peak torque ", top.motor_id()))
            && text.contains(" > 3.820 N m"),
        "{text}"
    );
}

#[test]
fn violation_check_is_strict_and_rejects_nan() {
    assert!(Violation::check(Limit::Speed, 0, 0.0, 1.0, 1.0).is_none());
    let v = Violation::check(Limit::Speed, 3, 0.5, 2.0, 1.0).unwrap();
    assert_eq!((v.motor_id(), v.ratio), ("2R", 2.0));
    assert!(Violation::check(Limit::PeakTorque, 0, 0.0, f64::NAN, 1.0).is_some());
    assert_eq!(
        v.to_string(),
        "2R speed 2.0 rad/s > 1.0 rad/s (200 %) at t = 0.5000 s"
    );
}

#[test]
fn frequency_limit_per_limit_and_the_binding_one() {
    let (p, d) = default_robot();
    let motor = &p.motor;
    let template = AdeptCycle::default();
    let lim = adept_frequency_limit(&d, motor, &template, SAMPLES, 20.0).unwrap();
    eprintln!("{lim:?}");
    let ratio = |f: f64, l: Limit| {
        adept_check(&d, motor, &template, f, SAMPLES)
            .unwrap()
            .ratio(l)
    };
    // Each frequency brackets its own limit.
    for l in Limit::ALL {
        let f = lim.of(l).expect("within the limit at f_max / 1024");
        assert!(f < 20.0, "{l} not reached");
        assert!(
            ratio(f, l) <= 1.0 && ratio(f + 2e-3, l) > 1.0,
            "{l} at {f} Hz"
        );
    }
    // The binding limit is the one with the lowest frequency, measured: whichever it is.
    let lowest = Limit::ALL
        .into_iter()
        .min_by(|&a, &b| lim.of(a).unwrap().total_cmp(&lim.of(b).unwrap()))
        .unwrap();
    assert_eq!(lim.binding, Some(lowest));
    assert_eq!(lim.frequency(), lim.of(lowest));
    let over = adept_check(
        &d,
        motor,
        &template,
        lim.of(lowest).unwrap() + 2e-3,
        SAMPLES,
    )
    .unwrap();
    assert_eq!(lim.binding_motor, Some(over.worst_motor(lowest)));
    // Measured on the default robot (400 W motors: rated 1.27 N m, peak 3.82 N m, 628 rad/s):
    // RMS torque 2.783 Hz (2L first) < peak torque 3.533 Hz (2L) < speed 4.276 Hz. The motors
    // overheat on the cycle run back to back before they run out of peak torque.
    assert_eq!(lim.binding, Some(Limit::RmsTorque));
    assert_eq!(lim.binding_motor, Some(2));
    assert!(
        (lim.rms_torque_frequency.unwrap() - 2.783).abs() < 0.01,
        "{lim:?}"
    );

    // Nothing binds up to a low f_max.
    let low = adept_frequency_limit(&d, motor, &template, SAMPLES, 1.0).unwrap();
    assert_eq!(
        (low.binding, low.binding_motor, low.frequency()),
        (None, None, Some(1.0))
    );
}
