//! The RMS objective (`smooth.objective = "rms_torque"`): the lowest RMS torque over smooth
//! re-timings at the cycle time, every motor within its peak torque, speed and the default
//! torque-rate bound. On the default robot's Adept cycle, as run at the schedule's rate: its RMS
//! torque is no higher than any other method's, its peak stays within the motors' peak torque,
//! and the highest frequency within the motors' rating (the thermal limit) is higher than
//! unscheduled.

use std::sync::OnceLock;

use pmc_ctrl::schedule::smooth::{Objective, SmoothSettings};
use pmc_ctrl::schedule::{frequency_limits, schedule, Effort, Method, Schedule, ScheduleSettings};
use pmc_dyn::Dynamics;
use pmc_kin::{AdeptCycle, PmcParams};

fn params() -> &'static (PmcParams, Dynamics) {
    static P: OnceLock<(PmcParams, Dynamics)> = OnceLock::new();
    P.get_or_init(|| {
        let p = PmcParams::default();
        let d = Dynamics::new(&p);
        (p, d)
    })
}

fn rms_settings() -> ScheduleSettings {
    ScheduleSettings {
        method: Method::Smooth,
        smooth: SmoothSettings {
            objective: Objective::RmsTorque,
            ..SmoothSettings::default()
        },
        ..ScheduleSettings::default()
    }
}

fn scheduled(f: f64, settings: &ScheduleSettings) -> Schedule {
    let (p, d) = params();
    let traj = AdeptCycle::at_frequency(f).sample(1001).unwrap();
    schedule(d, &p.motor, &traj, settings).unwrap()
}

/// The largest RMS torque over the motors against the rated torque, as run (-).
fn rms_ratio(e: &Effort) -> f64 {
    let (p, _) = params();
    e.rms_torque.iter().fold(0.0_f64, |a, &b| a.max(b)) / p.motor.rated_torque
}

#[test]
fn rms_objective_has_the_lowest_rms_torque_as_run() {
    let f = 3.0;
    let rms = scheduled(f, &rms_settings());
    let ours = rms_ratio(&rms.after.effort);
    eprintln!(
        "{f} Hz smooth rms_torque: RMS {ours:.5} of rated, peak {:.5} of peak torque, speed {:.4}",
        rms.after.effort.peak_torque_ratio, rms.after.effort.speed_ratio
    );
    assert!(rms.after.effort.peak_torque_ratio <= 1.0 + 3e-3);
    assert!(rms.after.effort.speed_ratio <= 1.0 + 1e-3);
    for method in [
        Method::None,
        Method::Table1,
        Method::Auto,
        Method::Optimized,
        Method::Optimal,
        Method::Smooth,
    ] {
        let other = scheduled(
            f,
            &ScheduleSettings {
                method,
                ..ScheduleSettings::default()
            },
        );
        let theirs = rms_ratio(&other.after.effort);
        eprintln!(
            "{f} Hz {method}: RMS {theirs:.5} of rated, peak {:.5}",
            other.after.effort.peak_torque_ratio
        );
        assert!(ours <= theirs, "{method}: {theirs} below {ours}");
    }
}

#[test]
fn rms_objective_raises_the_thermal_frequency_limit() {
    let (p, d) = params();
    let template = AdeptCycle::at_frequency(3.0);
    let search = |settings: &ScheduleSettings| {
        frequency_limits(d, &p.motor, &template, 401, settings, 6.0, 0.01).unwrap()
    };
    let none = search(&ScheduleSettings {
        method: Method::None,
        ..ScheduleSettings::default()
    });
    let rms = search(&rms_settings());
    eprintln!("unscheduled: {none:?}\nsmooth rms_torque: {rms:?}");
    let (f_none, f_rms) = (
        none.rms_torque_frequency.unwrap(),
        rms.rms_torque_frequency.unwrap(),
    );
    assert!(f_rms >= 3.1, "{f_rms}");
    assert!(f_rms > f_none * 1.05, "{f_rms} against {f_none}");
}
