//! The run loop of [`simulate`]: controller design, then per control period measure, control,
//! saturate, record and integrate the plant by RK4.

use nalgebra::Vector4;

use pmc_dyn::simulate::{split, state, State};
use pmc_dyn::{rk4_step, rk4_step_from, sort_violations, DynError, Dynamics, Limit, Violation};
use pmc_kin::{Hint, Joints, Motion, PmcParams};

use super::reference::{Reference, ReferenceSamples};
use super::stats::{RunPeaks, Stats};
use super::{
    ControllerKind, ControllerSettings, SimError, SimulationHistory, SimulationResult,
    SimulationSettings, SimulationSummary, TrackingError,
};
use crate::drive::{DriveModels, DriveOptions};
use crate::lqr::LqrController;
use crate::observer::{ObserverConfig, RobotObserver};
use crate::pid::{JointPid, PidConfig};

enum Controller {
    FeedForward,
    Pid(Box<JointPid>),
    Lqr(Box<(LqrController, RobotObserver)>),
}

/// Simulate the robot tracking one cycle of `reference` (a Cartesian trajectory over
/// `[0, T]`, repeated `cycles` times) under `controller`.
pub fn simulate(
    params: &PmcParams,
    dynamics: &Dynamics,
    reference: &dyn Motion,
    controller: &ControllerSettings,
    settings: &SimulationSettings,
) -> Result<SimulationResult, SimError> {
    controller.validate()?;
    settings.validate()?;
    let fs = controller.sample_rate;
    let period = reference.duration();
    let f = 1.0 / period;
    let h = 1.0 / fs;
    let refs = Reference {
        motion: reference,
        dynamics,
        period,
    };
    let mut samples = ReferenceSamples::new(&refs, h)?;
    let r0 = samples.get(&refs, 0, h)?;
    let options = if controller.limb_inertia {
        DriveOptions::with_limb_inertia_at(r0.x)
    } else {
        DriveOptions::own_bodies()
    };
    let mut poles = Vec::new();
    let mut ctrl = match controller.kind {
        ControllerKind::FeedForward => Controller::FeedForward,
        ControllerKind::Pid => {
            let config = PidConfig {
                sample_rate: fs,
                feed_forward: controller.uses_feed_forward(),
                ..controller.pid
            };
            poles.push([-config.omega_c(), 0.0]);
            Controller::Pid(Box::new(JointPid::design(params, &options, config)?))
        }
        ControllerKind::Lqr => {
            let models = DriveModels::new(params, &options)?;
            let lqr = LqrController::from_models(&models, f, &controller.lqr)?;
            poles = lqr
                .closed_loop_poles()
                .iter()
                .map(|z| [z.re, z.im])
                .collect();
            let config = ObserverConfig {
                sample_rate: fs,
                ..controller.observer
            };
            let observer =
                RobotObserver::new(&models.state_space(f)?, lqr.fastest_pole(), &config)?;
            Controller::Lqr(Box::new((lqr, observer)))
        }
    };
    let motor = &params.motor;
    let quantum = settings
        .encoder_counts
        .map(|c| 2.0 * std::f64::consts::PI / c.max(1) as f64);
    let measure = |psi: &Joints| match quantum {
        Some(q) => psi.map(|v| (v / q).round() * q),
        None => *psi,
    };
    let psi0 = r0.psi + Joints::from(settings.initial_error);
    let mut x: State = state(&psi0, &r0.psi_d);
    if let Controller::Lqr(b) = &mut ctrl {
        let (lqr, obs) = &mut **b;
        // The observer runs on the error dynamics of eq. (13), e = sigma - sigma_d with input
        // v = tau - tau_d: start from the measured position error and zero speed error.
        obs.reset(
            &(lqr.norm.sigma(&measure(&psi0), &r0.psi_d) - lqr.norm.sigma(&r0.psi, &r0.psi_d)),
        );
    }
    let steps = (settings.cycles as f64 * period * fs).round() as usize;
    let steady_from = ((settings.cycles - 1) as f64 * period * fs).round() as usize;
    let mut hist = if settings.record {
        SimulationHistory::with_capacity(steps)
    } else {
        SimulationHistory::default()
    };
    let mut tau_prev = r0.tau_d;
    let mut tau_d_prev = r0.tau_d;
    let mut psi_m_prev = measure(&psi0);
    let mut stats = Stats::default();
    let mut peaks = RunPeaks::default();
    let mut clipped_periods = 0_usize;
    for k in 0..steps {
        let t = k as f64 * h;
        let (psi, psi_d) = split(&x);
        let r = samples.get(&refs, k, h)?;
        let diverged = |reason: String| {
            SimError::Dynamics(DynError::Diverged {
                t,
                psi: psi.into(),
                psi_d: psi_d.into(),
                reason,
            })
        };
        let err = (r.psi - psi).amax();
        if !(err <= settings.max_tracking_error) {
            let clipped = if clipped_periods > 0 {
                format!(
                    ", with the torque clipped at the motors' {} N m peak torque in {:.1} % of the control periods so far (the motors cannot follow; saturate = false lifts the clip)",
                    motor.peak_torque,
                    100.0 * clipped_periods as f64 / k as f64
                )
            } else {
                String::new()
            };
            return Err(diverged(format!(
                "motor-angle error {err:.4} rad exceeds {} rad{clipped}",
                settings.max_tracking_error
            )));
        }
        let psi_m = measure(&psi);
        let speed_m = if k == 0 {
            r.psi_d
        } else {
            (psi_m - psi_m_prev) * fs
        };
        psi_m_prev = psi_m;
        let ff = if controller.uses_feed_forward() {
            r.tau_d
        } else {
            Joints::zeros()
        };
        let (mut tau, sv_hat) = match &mut ctrl {
            Controller::FeedForward => (r.tau_d, Vector4::zeros()),
            Controller::Pid(pid) => (
                pid.step(&psi_m, &speed_m, &r.psi, &r.psi_d, &r.tau_d),
                Vector4::zeros(),
            ),
            Controller::Lqr(b) => {
                let (lqr, obs) = &mut **b;
                let sp = lqr.norm.sigma_p(&psi_m);
                let sigma_d = lqr.norm.sigma(&r.psi, &r.psi_d);
                let e_p = sp - sigma_d.fixed_rows::<4>(0);
                // Observer of the speed error from the position error and v = tau - tau_d over
                // the last period (the linear model is the error model of eq. 13, which the
                // inverse-dynamics feed-forward makes accurate); sigma_v = sigma_v_d + e_v.
                let e_v = obs.step(&e_p, &(tau_prev - tau_d_prev));
                let sv = sigma_d.fixed_rows::<4>(4) + e_v;
                (lqr.torque_split(&sp, &sv, &sigma_d, &ff), sv)
            }
        };
        let over_torque = tau.iter().any(|v| v.abs() > motor.peak_torque);
        let tau_commanded = tau;
        if settings.saturate && over_torque {
            clipped_periods += 1;
        }
        if settings.saturate {
            tau = tau.map(|v| v.clamp(-motor.peak_torque, motor.peak_torque));
        }
        if !tau.iter().all(|v| v.is_finite()) {
            return Err(diverged(format!(
                "torque {:?} N m is not finite",
                tau.as_slice()
            )));
        }
        // The plant's configuration, as its dynamics sees it (also the first RK4 stage's).
        let cfg = dynamics
            .configuration(&psi)
            .map_err(|e| diverged(e.to_string()))?;
        let dx = cfg.pose - r.x;
        let pos_mm = 1e3 * dx.fixed_rows::<3>(0).norm();
        let ori_deg = dx[3].abs().to_degrees();
        peaks.add(t, &tau_commanded, &psi_d);
        if k >= steady_from {
            stats.add_peak_time(t, &tau);
            stats.add(
                &tau,
                &psi_d,
                &(r.psi - psi),
                pos_mm,
                ori_deg,
                over_torque,
                psi_d.iter().any(|v| v.abs() > motor.max_speed),
            );
        }
        if let Controller::Lqr(b) = &ctrl {
            let sv_true = b.0.norm.sigma_v(&psi_d);
            stats.observer = stats.observer.max((sv_hat - sv_true).amax());
            if settings.record {
                hist.sigma_v.push(sv_true);
            }
        } else if settings.record {
            hist.sigma_v.push(Vector4::zeros());
        }
        if settings.record {
            hist.t.push(t);
            hist.psi.push(psi);
            hist.psi_d.push(psi_d);
            hist.psi_ref.push(r.psi);
            hist.tau_ff.push(ff);
            hist.tau_fb.push(tau - ff);
            hist.tau_commanded.push(tau_commanded);
            hist.tau.push(tau);
            hist.sigma_v_hat.push(sv_hat);
            hist.position_error_mm.push(pos_mm);
            hist.orientation_error_deg.push(ori_deg);
            hist.pose.push(cfg.pose);
            hist.pose_ref.push(r.x);
        }
        // Plant over [t, t + h].
        let dt = h / settings.substeps as f64;
        for j in 0..settings.substeps {
            let ts = t + j as f64 * dt;
            x = if settings.continuous_feed_forward {
                let fb = tau - ff;
                let mut deriv = |tt: f64, s: &State| -> Result<State, SimError> {
                    let tau_t = fb + refs.at(tt, &mut Hint::default())?.tau_d;
                    dynamics.state_derivative(s, &tau_t).map_err(SimError::from)
                };
                rk4_step(&mut deriv, ts, &x, dt)
            } else {
                let mut deriv =
                    |_t: f64, s: &State| dynamics.state_derivative(s, &tau).map_err(SimError::from);
                let k1 = if j == 0 {
                    dynamics
                        .state_derivative_at(&cfg, &x, &tau)
                        .map_err(SimError::from)
                } else {
                    deriv(ts, &x)
                };
                k1.and_then(|k1| rk4_step_from(&mut deriv, ts, &x, &k1, dt))
            }
            .map_err(|e| diverged(e.to_string()))?;
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(diverged("state is not finite".into()));
        }
        tau_prev = tau;
        tau_d_prev = r.tau_d;
    }
    let n = stats.count.max(1) as f64;
    let rms_torque: [f64; 4] = (stats.sq_tau / n).map(f64::sqrt).into();
    let mut violations = Vec::new();
    for m in 0..4 {
        let checks = [
            (
                Limit::PeakTorque,
                peaks.torque_time[m],
                peaks.torque[m],
                motor.peak_torque,
            ),
            (
                Limit::Speed,
                peaks.speed_time[m],
                peaks.speed[m],
                motor.max_speed,
            ),
            (
                Limit::RmsTorque,
                stats.max_tau_time[m],
                rms_torque[m],
                motor.rated_torque,
            ),
        ];
        for (limit, t, value, rating) in checks {
            violations.extend(Violation::check(limit, m, t, value, rating));
        }
    }
    sort_violations(&mut violations);
    let summary = SimulationSummary {
        controller: controller.kind,
        sample_rate: fs,
        cycle_time: period,
        cycles: settings.cycles,
        max_torque: stats.max_tau.into(),
        rms_torque,
        max_speed: stats.max_speed.into(),
        tracking_error: TrackingError {
            position_max_mm: stats.pos_max,
            position_rms_mm: (stats.pos_sq / n).sqrt(),
            orientation_max_deg: stats.ori_max,
            orientation_rms_deg: (stats.ori_sq / n).sqrt(),
            joint_max_rad: stats.joint_max.into(),
        },
        torque_limit_fraction: stats.over_torque as f64 / n,
        speed_limit_fraction: stats.over_speed as f64 / n,
        saturate: settings.saturate,
        limits_ok: violations.is_empty(),
        violations,
        observer_error_max: stats.observer,
        closed_loop_poles: poles,
    };
    Ok(SimulationResult {
        history: hist,
        summary,
    })
}
