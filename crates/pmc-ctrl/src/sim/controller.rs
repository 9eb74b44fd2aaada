//! The controller between the measurement and the torque command: the [`Encoder`] that gives
//! the measured motor angles `psi_m`, and the [`Controller`] designed from the
//! [`ControllerSettings`], whose [`Controller::step`] turns `psi_m` and the reference at `t_k`
//! into the commanded torque `tau` (N m). For the LQR it holds the glue of the paper's
//! equations: the normalised states `sigma_p = J_p psi_m` and `sigma_d`, the minimum-order
//! observer of eq. (22) on the error model of eq. (13), and the control law with feed-forward
//! of eq. (17).

use nalgebra::Vector4;

use pmc_kin::{Joints, PmcParams};

use super::reference::RefPoint;
use super::{ControllerKind, ControllerSettings, SimError};
use crate::drive::{DriveModels, DriveOptions};
use crate::lqr::LqrController;
use crate::observer::{ObserverConfig, RobotObserver};
use crate::pid::{JointPid, PidConfig};

/// The motor encoders: the measured angles `psi_m` (rad), quantised to a number of counts per
/// motor turn, or ideal.
pub(super) struct Encoder {
    /// One count, `2 pi / counts` (rad); `None` for ideal angles.
    quantum: Option<f64>,
}

impl Encoder {
    /// Encoders of `counts` per motor turn (`None`: ideal angles).
    pub(super) fn new(counts: Option<u32>) -> Self {
        Encoder {
            quantum: counts.map(|c| 2.0 * std::f64::consts::PI / c.max(1) as f64),
        }
    }

    /// The measured motor angles `psi_m` (rad) of the true angles `psi` (rad).
    pub(super) fn measure(&self, psi: &Joints) -> Joints {
        match self.quantum {
            Some(q) => psi.map(|v| (v / q).round() * q),
            None => *psi,
        }
    }
}

/// What the controller commands for one control period.
pub(super) struct Command {
    /// Commanded torque `tau` (N m), before saturation.
    pub tau: Joints,
    /// Its feed-forward part (N m): `tau_d` if the feed-forward is applied, else zeros.
    pub tau_ff: Joints,
    /// Observer estimate of `sigma_v` (m/s; LQR only, else zeros).
    pub sigma_v_hat: Vector4<f64>,
}

/// A digital controller sampled at `f_s`, with its memory from one control period to the next.
pub(super) enum Controller {
    /// No feedback: the inverse-dynamics feed-forward `tau_d` alone (open loop).
    FeedForward,
    /// The independent joint PID, with the speed from the encoder's backward difference.
    Pid(Box<Pid>),
    /// The LQR of eq. (17) with the minimum-order observer.
    Lqr(Box<Lqr>),
}

/// The joint PID and the state of its speed measurement.
pub(super) struct Pid {
    pid: JointPid,
    /// Add `tau_d` (N m) to the PID's torque.
    feed_forward: bool,
    /// Sample rate `f_s` (Hz).
    sample_rate: f64,
    /// The previous measurement `psi_m` (rad); `None` before the first.
    psi_m_prev: Option<Joints>,
}

/// The LQR, its observer and the observer's input.
pub(super) struct Lqr {
    lqr: LqrController,
    observer: RobotObserver,
    /// Add `tau_d` (N m) to the feedback (eq. 17).
    feed_forward: bool,
    /// The torque `tau` (N m) applied over the last control period (before the run: `tau_d`).
    tau_prev: Joints,
    /// The reference's `tau_d` (N m) of the last control period; `v = tau_prev - tau_d_prev` is
    /// the input of the error model of eq. (13) that the observer runs on.
    tau_d_prev: Joints,
}

impl Controller {
    /// Design the controller of `settings` for a reference of cycle frequency `f` (Hz) that
    /// starts at `start`, the plant starting at the measured motor angles `psi_m0` (rad).
    /// Returns it with the closed-loop poles of its design (1/s, `[re, im]`): the LQR's, or the
    /// PID's placed pole (none for the feed-forward alone).
    pub(super) fn design(
        params: &PmcParams,
        settings: &ControllerSettings,
        f: f64,
        start: &RefPoint,
        psi_m0: &Joints,
    ) -> Result<(Self, Vec<[f64; 2]>), SimError> {
        let options = if settings.limb_inertia {
            DriveOptions::with_limb_inertia_at(start.x)
        } else {
            DriveOptions::own_bodies()
        };
        match settings.kind {
            ControllerKind::FeedForward => Ok((Controller::FeedForward, Vec::new())),
            ControllerKind::Pid => {
                let (pid, poles) = Pid::design(params, settings, &options)?;
                Ok((Controller::Pid(Box::new(pid)), poles))
            }
            ControllerKind::Lqr => {
                let (lqr, poles) = Lqr::design(params, settings, &options, f, start, psi_m0)?;
                Ok((Controller::Lqr(Box::new(lqr)), poles))
            }
        }
    }

    /// One control period: the measured motor angles `psi_m` (rad) and the reference `r` at
    /// `t_k` in, the torque command out.
    pub(super) fn step(&mut self, psi_m: &Joints, r: &RefPoint) -> Command {
        match self {
            Controller::FeedForward => Command {
                tau: r.tau_d,
                tau_ff: r.tau_d,
                sigma_v_hat: Vector4::zeros(),
            },
            Controller::Pid(pid) => pid.step(psi_m, r),
            Controller::Lqr(lqr) => lqr.step(psi_m, r),
        }
    }

    /// The torque `tau` (N m, after saturation) applied over the period just commanded, with
    /// the reference's `tau_d` (N m): the LQR's observer takes `v = tau - tau_d` in at the next
    /// step.
    pub(super) fn applied(&mut self, tau: &Joints, tau_d: &Joints) {
        if let Controller::Lqr(lqr) = self {
            lqr.tau_prev = *tau;
            lqr.tau_d_prev = *tau_d;
        }
    }

    /// The plant's true `sigma_v = J_v psi_d` (m/s) of its motor speeds `psi_d` (rad/s), to
    /// compare with the observer's estimate (LQR only).
    pub(super) fn sigma_v(&self, psi_d: &Joints) -> Option<Vector4<f64>> {
        match self {
            Controller::Lqr(lqr) => Some(lqr.lqr.norm.sigma_v(psi_d)),
            _ => None,
        }
    }
}

/// The feed-forward part of the torque (N m): `tau_d` if it is applied, else zeros.
fn feed_forward_torque(feed_forward: bool, r: &RefPoint) -> Joints {
    if feed_forward {
        r.tau_d
    } else {
        Joints::zeros()
    }
}

impl Pid {
    /// The PID of `settings` on the drive models of `options`, and its placed pole (1/s,
    /// `[re, im]`).
    fn design(
        params: &PmcParams,
        settings: &ControllerSettings,
        options: &DriveOptions,
    ) -> Result<(Self, Vec<[f64; 2]>), SimError> {
        let feed_forward = settings.uses_feed_forward();
        let config = PidConfig {
            sample_rate: settings.sample_rate,
            feed_forward,
            ..settings.pid
        };
        let poles = vec![[-config.omega_c(), 0.0]];
        let pid = Pid {
            pid: JointPid::design(params, options, config)?,
            feed_forward,
            sample_rate: settings.sample_rate,
            psi_m_prev: None,
        };
        Ok((pid, poles))
    }

    /// `tau = PID(psi_ref - psi_m, psi_d_ref - psi_d_m) (+ tau_d)` with the speed `psi_d_m`
    /// (rad/s) from the backward difference of the measurements (the reference's speed at the
    /// first period).
    fn step(&mut self, psi_m: &Joints, r: &RefPoint) -> Command {
        let speed_m = match self.psi_m_prev {
            Some(prev) => (psi_m - prev) * self.sample_rate,
            None => r.psi_d,
        };
        self.psi_m_prev = Some(*psi_m);
        Command {
            tau: self.pid.step(psi_m, &speed_m, &r.psi, &r.psi_d, &r.tau_d),
            tau_ff: feed_forward_torque(self.feed_forward, r),
            sigma_v_hat: Vector4::zeros(),
        }
    }
}

impl Lqr {
    /// The LQR of `settings` on the drive models of `options` at cycle frequency `f` (Hz) and
    /// its observer, started at the reference's `start` and the measured `psi_m0` (rad); with
    /// the LQR's closed-loop poles (1/s, `[re, im]`).
    fn design(
        params: &PmcParams,
        settings: &ControllerSettings,
        options: &DriveOptions,
        f: f64,
        start: &RefPoint,
        psi_m0: &Joints,
    ) -> Result<(Self, Vec<[f64; 2]>), SimError> {
        let models = DriveModels::new(params, options)?;
        let lqr = LqrController::from_models(&models, f, &settings.lqr)?;
        let poles = lqr
            .closed_loop_poles()
            .iter()
            .map(|z| [z.re, z.im])
            .collect();
        let config = ObserverConfig {
            sample_rate: settings.sample_rate,
            ..settings.observer
        };
        let mut observer =
            RobotObserver::new(&models.state_space(f)?, lqr.fastest_pole(), &config)?;
        // The observer runs on the error dynamics of eq. (13), e = sigma - sigma_d with
        // input v = tau - tau_d: start from the measured position error and zero speed
        // error.
        observer.reset(
            &(lqr.norm.sigma(psi_m0, &start.psi_d) - lqr.norm.sigma(&start.psi, &start.psi_d)),
        );
        let lqr = Lqr {
            lqr,
            observer,
            feed_forward: settings.uses_feed_forward(),
            tau_prev: start.tau_d,
            tau_d_prev: start.tau_d,
        };
        Ok((lqr, poles))
    }

    /// Eq. (17) with `sigma_p = J_p psi_m` measured and `sigma_v` from the observer:
    /// `tau = K (sigma_d - sigma) + tau_d`.
    fn step(&mut self, psi_m: &Joints, r: &RefPoint) -> Command {
        let sp = self.lqr.norm.sigma_p(psi_m);
        let sigma_d = self.lqr.norm.sigma(&r.psi, &r.psi_d);
        let e_p = sp - sigma_d.fixed_rows::<4>(0);
        // Observer of the speed error from the position error and v = tau - tau_d over the last
        // period (the linear model is the error model of eq. 13, which the inverse-dynamics
        // feed-forward makes accurate); sigma_v = sigma_v_d + e_v.
        let e_v = self.observer.step(&e_p, &(self.tau_prev - self.tau_d_prev));
        let sv = sigma_d.fixed_rows::<4>(4) + e_v;
        let tau_ff = feed_forward_torque(self.feed_forward, r);
        Command {
            tau: self.lqr.torque_split(&sp, &sv, &sigma_d, &tau_ff),
            tau_ff,
            sigma_v_hat: sv,
        }
    }
}
