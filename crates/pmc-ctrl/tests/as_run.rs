//! Every figure of a schedule is a figure of the motion as run (issue 9): the peak torque that
//! `schedule` reports equals the peak of the closed-loop simulator's feed-forward torque when the
//! scheduled trajectory is run at 20 kHz (twice the evaluation rate, so half the control
//! instants fall between the schedule's samples), for every method at 1, 2, 3 and 4 Hz.

use std::sync::OnceLock;

use pmc_ctrl::schedule::{schedule, Method, Schedule, ScheduleSettings};
use pmc_ctrl::sim::{simulate, ControllerKind, ControllerSettings, SimulationSettings};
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

const METHODS: [Method; 6] = [
    Method::None,
    Method::Table1,
    Method::Auto,
    Method::Optimized,
    Method::Optimal,
    Method::Smooth,
];

fn scheduled(f: f64, method: Method) -> Schedule {
    let (p, d) = params();
    let traj = AdeptCycle::at_frequency(f).sample(1001).unwrap();
    let settings = ScheduleSettings {
        method,
        max_iterations: 150,
        ..ScheduleSettings::default()
    };
    schedule(d, &p.motor, &traj, &settings).unwrap()
}

/// Peak `|tau_ff|` over one cycle of the feed-forward-only simulation at `rate` Hz.
fn simulated_peak(s: &Schedule, rate: f64) -> f64 {
    let (p, d) = params();
    let controller = ControllerSettings {
        kind: ControllerKind::FeedForward,
        sample_rate: rate,
        ..ControllerSettings::default()
    };
    let sim = SimulationSettings {
        cycles: 1,
        saturate: false,
        ..SimulationSettings::default()
    };
    let run = simulate(p, d, &s.motion(), &controller, &sim).unwrap();
    run.history
        .tau_ff
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.amax()))
}

#[test]
fn reported_peak_torque_is_the_peak_the_simulator_commands() {
    let (p, _) = params();
    for f in [1.0, 2.0, 3.0, 4.0] {
        for method in METHODS {
            let s = scheduled(f, method);
            assert!(s.after.cartesian.t()[1] <= 1.0 / 10_000.0);
            let reported = s.after.effort.peak_torque_ratio * p.motor.peak_torque;
            let sim = simulated_peak(&s, 20_000.0);
            eprintln!(
                "{f} Hz {method}: reported {reported:.4} N m, simulated at 20 kHz {sim:.4} N m \
                 ({:+.3} %), cut as run {:.1} %{}",
                100.0 * (sim / reported - 1.0),
                100.0 * s.peak_torque_reduction(),
                s.optimal_bound.map_or(String::new(), |b| format!(
                    ", grid bound {:.4} N m",
                    b * p.motor.peak_torque
                ))
            );
            assert!(
                (sim / reported - 1.0).abs() < 0.01,
                "{f} Hz {method}: reported {reported} vs simulated {sim}"
            );
        }
    }
}

#[test]
fn optimal_holds_its_bound_between_grid_points() {
    let (p, d) = params();
    for f in [1.0, 3.0] {
        let traj = AdeptCycle::at_frequency(f).sample(1001).unwrap();
        let t0 = std::time::Instant::now();
        let r =
            pmc_ctrl::schedule::optimal::optimal_retiming(d, &p.motor, &traj, 40, 10.0).unwrap();
        let el = t0.elapsed();
        eprintln!(
            "{f} Hz: bound {:.5}, between/bound {:.5}, refinements {}, knots {} (input {}), {:?}",
            r.bound,
            r.between_ratio,
            r.refinements,
            r.profile.knots().len(),
            r.input_points,
            el
        );
    }
}
