//! The statistics of a run and its summary: [`Statistics`] takes in every control period
//! ([`Sample`]): [`RunPeaks`] over the whole run (what the controller commands, and the
//! observer's error), [`Stats`] over the steady-state cycle (what the plant gets); at the end
//! [`Statistics::summary`] gives the [`SimulationSummary`] with the motors' limit violations.

use pmc_dyn::{sort_violations, Limit, Violation};
use pmc_kin::{Joints, Motor};

use super::result::Sample;
use super::{ControllerSettings, SimulationSettings, SimulationSummary, TrackingError};

/// Everything the summary of a run is computed from.
pub(super) struct Statistics {
    /// First control period of the steady-state (last) cycle.
    steady_from: usize,
    /// Over the whole run.
    peaks: RunPeaks,
    /// Over the steady-state cycle.
    steady: Stats,
    /// Largest observer error `|sigma_v_hat - sigma_v|` over the whole run (m/s; LQR only).
    observer: f64,
}

impl Statistics {
    /// No periods yet; the steady-state cycle starts at control period `steady_from`.
    pub(super) fn new(steady_from: usize) -> Self {
        Statistics {
            steady_from,
            peaks: RunPeaks::default(),
            steady: Stats::default(),
            observer: 0.0,
        }
    }

    /// Take in control period `k`.
    pub(super) fn add(&mut self, k: usize, s: &Sample, motor: &Motor) {
        self.peaks.add(s.t, &s.tau_commanded, &s.psi_d);
        if k >= self.steady_from {
            self.steady.add_peak_time(s.t, &s.tau);
            self.steady.add(s, motor);
        }
        if let Some(sv) = s.sigma_v {
            self.observer = self.observer.max((s.sigma_v_hat - sv).amax());
        }
    }

    /// The summary of the run: the statistics, the limit check against `motor`, and what was
    /// run (`controller`, `settings`, the reference's `cycle_time` (s) and the design's
    /// `closed_loop_poles` (1/s, `[re, im]`)).
    pub(super) fn summary(
        &self,
        motor: &Motor,
        controller: &ControllerSettings,
        settings: &SimulationSettings,
        cycle_time: f64,
        closed_loop_poles: Vec<[f64; 2]>,
    ) -> SimulationSummary {
        let stats = &self.steady;
        let n = stats.count.max(1) as f64;
        let rms_torque: [f64; 4] = (stats.sq_tau / n).map(f64::sqrt).into();
        let violations = self.violations(motor, &rms_torque);
        SimulationSummary {
            controller: controller.kind,
            sample_rate: controller.sample_rate,
            cycle_time,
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
            observer_error_max: self.observer,
            closed_loop_poles,
        }
    }

    /// Every motor over a limit, worst first: the commanded torque (before saturation) over the
    /// peak torque and the speed over the maximum speed at any control instant of the run; the
    /// RMS of the applied torque over the last cycle, `rms_torque` (N m), over the rated torque.
    fn violations(&self, motor: &Motor, rms_torque: &[f64; 4]) -> Vec<Violation> {
        let (peaks, stats) = (&self.peaks, &self.steady);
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
        violations
    }
}

/// Per motor over the whole run: the largest commanded `|tau|` (N m) and `|psi_d|` (rad/s) and
/// the time of each (s, first occurrence).
#[derive(Default)]
struct RunPeaks {
    torque: [f64; 4],
    torque_time: [f64; 4],
    speed: [f64; 4],
    speed_time: [f64; 4],
}

impl RunPeaks {
    fn add(&mut self, t: f64, tau_commanded: &Joints, psi_d: &Joints) {
        for m in 0..4 {
            if tau_commanded[m].abs() > self.torque[m] {
                self.torque[m] = tau_commanded[m].abs();
                self.torque_time[m] = t;
            }
            if psi_d[m].abs() > self.speed[m] {
                self.speed[m] = psi_d[m].abs();
                self.speed_time[m] = t;
            }
        }
    }
}

/// Over the steady-state cycle: the applied torque (largest and sum of squares, N m and
/// N^2 m^2), the largest speed (rad/s), the tracking errors (largest and sum of squares:
/// motor angles in rad, gripper position in mm, orientation in deg), and the number of
/// control periods over the peak torque (commanded) or the maximum speed.
#[derive(Default)]
struct Stats {
    count: usize,
    max_tau: Joints,
    /// Time of each motor's largest applied `|tau|` (s).
    max_tau_time: [f64; 4],
    sq_tau: Joints,
    max_speed: Joints,
    joint_max: Joints,
    pos_max: f64,
    pos_sq: f64,
    ori_max: f64,
    ori_sq: f64,
    over_torque: usize,
    over_speed: usize,
}

impl Stats {
    /// Note the time of a new largest applied `|tau|` (before [`Stats::add`] takes it in).
    fn add_peak_time(&mut self, t: f64, tau: &Joints) {
        for m in 0..4 {
            if tau[m].abs() > self.max_tau[m] {
                self.max_tau_time[m] = t;
            }
        }
    }

    /// Take in one control period of the steady-state cycle.
    fn add(&mut self, s: &Sample, motor: &Motor) {
        let (tau, psi_d) = (&s.tau, &s.psi_d);
        let err = s.psi_ref - s.psi;
        let (pos, ori) = (s.position_error_mm, s.orientation_error_deg);
        self.count += 1;
        self.max_tau = self.max_tau.zip_map(tau, |a, b| a.max(b.abs()));
        self.sq_tau += tau.component_mul(tau);
        self.max_speed = self.max_speed.zip_map(psi_d, |a, b| a.max(b.abs()));
        self.joint_max = self.joint_max.zip_map(&err, |a, b| a.max(b.abs()));
        self.pos_max = self.pos_max.max(pos);
        self.pos_sq += pos * pos;
        self.ori_max = self.ori_max.max(ori);
        self.ori_sq += ori * ori;
        let over_torque = s.tau_commanded.iter().any(|v| v.abs() > motor.peak_torque);
        self.over_torque += usize::from(over_torque);
        let over_speed = psi_d.iter().any(|v| v.abs() > motor.max_speed);
        self.over_speed += usize::from(over_speed);
    }
}
