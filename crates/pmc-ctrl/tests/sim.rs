//! The closed-loop simulator: the plant follows a perfect feed-forward to integrator accuracy,
//! RK4's order shows when the step is halved, divergence and unreachable references are errors;
//! invalid sweep settings fail before any run.

use pmc_ctrl::schedule::{Method, ScheduleSettings};
use pmc_ctrl::sim::{
    simulate, sweep, ControllerKind, ControllerSettings, SimError, SimulationSettings, SweepConfig,
    SweepSettings,
};
use pmc_dyn::{DynError, Dynamics};
use pmc_kin::{AdeptCycle, Joints, PmcParams};

fn setup() -> (PmcParams, Dynamics) {
    let p = PmcParams::default();
    let d = Dynamics::new(&p);
    (p, d)
}

fn final_state(
    params: &PmcParams,
    d: &Dynamics,
    kind: ControllerKind,
    fs: f64,
    substeps: usize,
    continuous: bool,
) -> (Joints, f64) {
    let traj = AdeptCycle::at_frequency(2.0).sample(2001).unwrap();
    let c = ControllerSettings {
        kind,
        sample_rate: fs,
        ..Default::default()
    };
    let s = SimulationSettings {
        cycles: 1,
        substeps,
        continuous_feed_forward: continuous,
        // These runs verify the plant and its integrator: no clamp may act on the torque.
        saturate: false,
        ..Default::default()
    };
    let r = simulate(params, d, &traj, &c, &s).unwrap();
    let n = r.history.t.len() - 1;
    let err = (0..=n)
        .map(|k| (r.history.psi[k] - r.history.psi_ref[k]).amax())
        .fold(0.0, f64::max);
    (r.history.psi[n], err)
}

#[test]
fn perfect_feed_forward_is_followed_to_integrator_accuracy() {
    let (p, d) = setup();
    let (_, e1) = final_state(&p, &d, ControllerKind::FeedForward, 2000.0, 1, true);
    let (_, e2) = final_state(&p, &d, ControllerKind::FeedForward, 4000.0, 1, true);
    eprintln!("open-loop error {e1} rad at 2 kHz, {e2} rad at 4 kHz");
    // Motor angles are tens of radians; the open-loop error stays at the integrator's level.
    assert!(e1 < 1e-6, "open-loop tracking error {e1} rad");
    assert!(
        e2 < e1 / 8.0,
        "halving the step cut the error only from {e1} to {e2}"
    );
}

#[test]
fn halving_the_integration_step_converges_at_fourth_order() {
    let (p, d) = setup();
    // A coarse controller period, so that the RK4 error stands well above round-off.
    let (a, _) = final_state(&p, &d, ControllerKind::Lqr, 400.0, 1, false);
    let (b, _) = final_state(&p, &d, ControllerKind::Lqr, 400.0, 2, false);
    let (c, _) = final_state(&p, &d, ControllerKind::Lqr, 400.0, 4, false);
    let ratio = (a - b).amax() / (b - c).amax();
    eprintln!(
        "differences {} {} ratio {ratio}",
        (a - b).amax(),
        (b - c).amax()
    );
    assert!((10.0..22.0).contains(&ratio), "Richardson ratio {ratio}");
}

#[test]
fn lqr_tracks_better_than_a_plain_pid_at_high_rate() {
    let (p, d) = setup();
    let traj = AdeptCycle::at_frequency(4.0).sample(1001).unwrap();
    // The controllers compared as the paper does, unclipped: at 4 Hz the cycle needs 4.9 N m of
    // the 3.82 N m motors, and saturated, the LQR falls behind and diverges.
    let s = SimulationSettings {
        cycles: 2,
        saturate: false,
        ..Default::default()
    };
    let lqr = simulate(
        &p,
        &d,
        &traj,
        &ControllerSettings {
            kind: ControllerKind::Lqr,
            ..Default::default()
        },
        &s,
    )
    .unwrap();
    let pid = simulate(
        &p,
        &d,
        &traj,
        &ControllerSettings {
            kind: ControllerKind::Pid,
            feed_forward: Some(false),
            ..Default::default()
        },
        &s,
    )
    .unwrap();
    let (el, ep) = (
        lqr.summary.tracking_error.position_max_mm,
        pid.summary.tracking_error.position_max_mm,
    );
    assert!(el < ep, "LQR {el} mm vs PID {ep} mm");
    // The observer's estimate stays close to the truth.
    let sv = lqr
        .history
        .sigma_v
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.amax()));
    assert!(
        lqr.summary.observer_error_max < 0.05 * sv,
        "observer error {} of {sv} m/s",
        lqr.summary.observer_error_max
    );
    assert!(lqr
        .summary
        .max_torque
        .iter()
        .all(|v| v.is_finite() && *v > 0.0));
}

#[test]
fn divergence_and_unreachable_references_are_errors() {
    let (p, d) = setup();
    let traj = AdeptCycle::at_frequency(1.0).sample(501).unwrap();
    // A PID tuned far beyond what its sample rate allows goes unstable.
    let mut c = ControllerSettings {
        kind: ControllerKind::Pid,
        sample_rate: 1000.0,
        feed_forward: Some(false),
        ..Default::default()
    };
    c.pid.bandwidth_hz = 400.0;
    let s = SimulationSettings {
        cycles: 1,
        ..Default::default()
    };
    match simulate(&p, &d, &traj, &c, &s) {
        Err(SimError::Dynamics(DynError::Diverged { t, psi, .. })) => {
            assert!(t > 0.0 && psi.iter().all(|v| v.is_finite()))
        }
        other => panic!("expected divergence, got {other:?}"),
    }
    let far = AdeptCycle {
        start: [2.0, 2.0, -0.4, 0.0],
        ..AdeptCycle::at_frequency(1.0)
    }
    .sample(101)
    .unwrap();
    let e = simulate(&p, &d, &far, &ControllerSettings::default(), &s).unwrap_err();
    assert!(matches!(e, SimError::Reference { .. }), "{e}");
    assert!(e.to_string().contains("unreachable"), "{e}");
    let bad = SimulationSettings {
        cycles: 0,
        ..Default::default()
    };
    assert!(simulate(&p, &d, &traj, &ControllerSettings::default(), &bad).is_err());
}

#[test]
fn observer_poles_beyond_the_sample_rate_and_zero_encoder_counts_fail_up_front() {
    let (p, d) = setup();
    let traj = AdeptCycle::at_frequency(1.0).sample(101).unwrap();
    let s = SimulationSettings {
        cycles: 1,
        record: false,
        ..Default::default()
    };
    let mut c = ControllerSettings::default();
    // 10 kHz: |p| at most pi 1e4 = 31416 1/s.
    for (poles, refused) in [
        ([-1e12, -1.1e12], Some(0)),
        ([-100.0, -31_500.0], Some(1)),
        ([-100.0, -31_000.0], None),
    ] {
        c.observer.poles = Some(poles);
        let v = c.validate();
        match refused {
            Some(j) => {
                let e = v.unwrap_err().to_string();
                assert!(
                    e.contains(&format!("controller.observer.poles[{j}]"))
                        && e.contains("sample rate"),
                    "{e}"
                );
                // simulate refuses it the same way, before any period is run.
                let e = simulate(&p, &d, &traj, &c, &s).unwrap_err().to_string();
                assert!(e.contains(&format!("observer.poles[{j}]")), "{e}");
            }
            None => v.unwrap(),
        }
    }
    let counts = SimulationSettings {
        encoder_counts: Some(0),
        ..s.clone()
    };
    let e = simulate(&p, &d, &traj, &ControllerSettings::default(), &counts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("simulation.encoder_counts"), "{e}");
}

#[test]
fn invalid_sweep_settings_fail_before_any_run() {
    let (p, d) = setup();
    let valid = SweepSettings {
        template: AdeptCycle::default(),
        samples: 101,
        frequencies: vec![1.0, 2.0],
        configs: SweepConfig::paper(Method::Table1),
        schedule: ScheduleSettings::default(),
        simulation: SimulationSettings::default(),
    };
    assert_eq!(valid.validate(), Ok(()));
    let runs = std::sync::atomic::AtomicUsize::new(0);
    let count = || {
        runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let check = |settings: SweepSettings, names: &str| {
        let e = sweep(&p, &d, &settings, &count).unwrap_err();
        assert!(e.to_string().contains(names), "{e}");
    };
    check(
        SweepSettings {
            frequencies: vec![1.0, -2.0],
            ..valid.clone()
        },
        "sweep.frequencies: frequency -2: must be in [0.001, 1000] Hz",
    );
    check(
        SweepSettings {
            samples: 1,
            ..valid.clone()
        },
        "samples = 1",
    );
    let mut configs = valid.configs.clone();
    configs[1].controller.sample_rate = 0.0;
    check(
        SweepSettings {
            configs,
            ..valid.clone()
        },
        "sweep.configs[1] (PID + VS)",
    );
    check(
        SweepSettings {
            simulation: SimulationSettings {
                cycles: 0,
                ..Default::default()
            },
            ..valid.clone()
        },
        "simulation.cycles",
    );
    check(
        SweepSettings {
            schedule: ScheduleSettings {
                max_speedup: 1.0,
                ..Default::default()
            },
            ..valid
        },
        "max_speedup",
    );
    assert_eq!(runs.into_inner(), 0, "no run starts on invalid settings");
}
