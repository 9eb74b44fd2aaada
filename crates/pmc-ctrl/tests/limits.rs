//! Limits of a closed-loop run: saturation at the motors' peak torque is the default, and the
//! violations name the motor, the limit, the time and the excess, as found independently from
//! the run's histories (commanded torque, speed, applied torque).

use pmc_ctrl::sim::{
    simulate, ControllerKind, ControllerSettings, SimulationResult, SimulationSettings,
};
use pmc_dyn::{Dynamics, Limit, Violation};
use pmc_kin::{AdeptCycle, Joints, PmcParams};

fn run(frequency: f64, saturate: bool) -> (PmcParams, SimulationResult) {
    let p = PmcParams::default();
    let d = Dynamics::new(&p);
    let traj = AdeptCycle::at_frequency(frequency).sample(1001).unwrap();
    let c = ControllerSettings {
        kind: ControllerKind::Lqr,
        ..Default::default()
    };
    let s = SimulationSettings {
        cycles: 2,
        saturate,
        ..Default::default()
    };
    let r = simulate(&p, &d, &traj, &c, &s).unwrap();
    (p, r)
}

/// Per motor: the largest |v| over the samples from `from` on, and its time (first occurrence).
fn peak(t: &[f64], v: &[Joints], from: usize) -> ([f64; 4], [f64; 4]) {
    let mut p = [0.0; 4];
    let mut when = [0.0; 4];
    for k in from..t.len() {
        for m in 0..4 {
            if v[k][m].abs() > p[m] {
                p[m] = v[k][m].abs();
                when[m] = t[k];
            }
        }
    }
    (p, when)
}

fn find(v: &[Violation], limit: Limit, motor: usize) -> Option<&Violation> {
    v.iter().find(|x| x.limit == limit && x.motor == motor)
}

/// Every violation of the run is the one found from its histories, and no other.
fn check_against_history(p: &PmcParams, r: &SimulationResult) {
    let h = &r.history;
    let s = &r.summary;
    let motor = &p.motor;
    let (tau_cmd, tau_cmd_t) = peak(&h.t, &h.tau_commanded, 0);
    let (speed, speed_t) = peak(&h.t, &h.psi_d, 0);
    // The RMS of the applied torque over the last cycle (the summary's window).
    let last = h.t.len() - (s.cycle_time * s.sample_rate).round() as usize;
    let n = (h.t.len() - last) as f64;
    let rms: Vec<f64> = (0..4)
        .map(|m| (h.tau[last..].iter().map(|v| v[m] * v[m]).sum::<f64>() / n).sqrt())
        .collect();
    let (_, applied_t) = peak(&h.t, &h.tau, last);
    let mut expected = 0;
    for m in 0..4 {
        for (limit, value, t, rating) in [
            (
                Limit::PeakTorque,
                tau_cmd[m],
                tau_cmd_t[m],
                motor.peak_torque,
            ),
            (Limit::Speed, speed[m], speed_t[m], motor.max_speed),
            (Limit::RmsTorque, rms[m], applied_t[m], motor.rated_torque),
        ] {
            match find(&s.violations, limit, m) {
                Some(v) => {
                    assert!(value > rating, "{v:?} but {value} <= {rating}");
                    assert!((v.value - value).abs() <= 1e-9 * value, "{v:?} vs {value}");
                    assert_eq!((v.t, v.rating), (t, rating), "{v:?}");
                    expected += 1;
                }
                None => assert!(value <= rating, "{limit} of motor {m}: {value} > {rating}"),
            }
        }
    }
    assert_eq!(s.violations.len(), expected);
    assert_eq!(s.limits_ok, s.violations.is_empty());
    assert!(s.violations.windows(2).all(|w| w[0].ratio >= w[1].ratio));
}

#[test]
fn default_run_saturates_at_peak_torque_and_reports_the_commanded_excess() {
    assert!(SimulationSettings::default().saturate);
    // Unscheduled, the cycle runs out of peak torque at 3.53 Hz; just above, saturation clips
    // and the loop still tracks (at 4 Hz, saturated, it falls behind and diverges).
    let (p, r) = run(3.6, true);
    let peak_torque = p.motor.peak_torque;
    let applied = r.history.tau.iter().fold(0.0_f64, |m, v| m.max(v.amax()));
    assert!(applied <= peak_torque, "applied {applied} N m");
    assert!(r.summary.max_torque.iter().all(|&v| v <= peak_torque));
    assert!(!r.summary.limits_ok);
    assert!(r.summary.torque_limit_fraction > 0.0);
    check_against_history(&p, &r);
    // The commanded torque is over peak torque; the worst motor is the one with the largest
    // commanded |tau| in the history.
    let (cmd, _) = peak(&r.history.t, &r.history.tau_commanded, 0);
    let worst = (0..4).max_by(|&a, &b| cmd[a].total_cmp(&cmd[b])).unwrap();
    let v = find(&r.summary.violations, Limit::PeakTorque, worst).expect("peak torque");
    assert!(v.ratio > 1.0 && v.value > peak_torque);
    eprintln!("{:#?}", r.summary.violations);
}

#[test]
fn without_saturation_the_applied_torque_is_the_commanded() {
    let (p, r) = run(4.0, false);
    assert_eq!(r.history.tau, r.history.tau_commanded);
    let applied = r.history.tau.iter().fold(0.0_f64, |m, v| m.max(v.amax()));
    assert!(applied > p.motor.peak_torque, "applied {applied} N m");
    assert!(!r.summary.limits_ok);
    check_against_history(&p, &r);
}

#[test]
fn a_run_within_limits_has_no_violations() {
    let (p, r) = run(1.0, true);
    assert!(r.summary.limits_ok, "{:?}", r.summary.violations);
    assert!(r.summary.violations.is_empty());
    // Within limits, saturation never acts: the applied torque is the commanded.
    assert_eq!(r.history.tau, r.history.tau_commanded);
    check_against_history(&p, &r);
}
