//! The run loop of [`simulate`]: per control period measure, control, saturate, record and
//! integrate the plant by RK4 (the steps of the module's documentation).

use pmc_dyn::simulate::{split, state, State};
use pmc_dyn::{rk4_step, rk4_step_from, DynError, Dynamics};
use pmc_kin::{Configuration, Hint, Joints, Motion, Motor, PmcParams};

use super::controller::{Controller, Encoder};
use super::reference::{RefPoint, Reference, ReferenceSamples};
use super::result::Sample;
use super::stats::Statistics;
use super::{
    ControllerSettings, SimError, SimulationHistory, SimulationResult, SimulationSettings,
};

/// Simulate the robot tracking one cycle of `reference` (a Cartesian trajectory over
/// `[0, T]`, repeated `cycles` times) under `controller`.
pub fn simulate(
    params: &PmcParams,
    dynamics: &Dynamics,
    reference: &dyn Motion,
    controller: &ControllerSettings,
    settings: &SimulationSettings,
) -> Result<SimulationResult, SimError> {
    simulate_recording_every(params, dynamics, reference, controller, settings, 1)
}

/// [`simulate`], the histories (with `settings.record`) keeping only control periods `0,
/// every, 2 every, ..` (`every` >= 1; 0 counts as 1): what a decimated trace writes, in memory
/// that does not grow with the run's length. The summary is of every period all the same.
pub fn simulate_recording_every(
    params: &PmcParams,
    dynamics: &Dynamics,
    reference: &dyn Motion,
    controller: &ControllerSettings,
    settings: &SimulationSettings,
    every: usize,
) -> Result<SimulationResult, SimError> {
    controller.validate()?;
    settings.validate()?;
    let mut run = Run::new(
        params,
        dynamics,
        reference,
        controller,
        settings,
        every.max(1),
    )?;
    for k in 0..run.steps {
        // A few milliseconds of simulation between polls of the interrupt flag.
        if k % INTERRUPT_POLL_PERIODS == 0 && pmc_kin::interrupt::requested() {
            return Err(SimError::Interrupted);
        }
        run.period(k)?;
    }
    Ok(run.finish())
}

/// Control periods between polls of [`pmc_kin::interrupt`] (about 1 ms of computing).
const INTERRUPT_POLL_PERIODS: usize = 256;

/// Fewest control periods per cycle of the reference: below it the controller cannot follow
/// the cycle at all (and a summary of zero periods would read as perfect tracking).
pub const MIN_PERIODS_PER_CYCLE: f64 = 20.0;

/// Most control periods a run may take (a few minutes of computing at 1-4 us per period).
pub const MAX_PERIODS: f64 = 1.0e8;

/// Most control periods a run may record (its histories take about 420 bytes per period, so
/// this caps them near 2 GB; an allocation failure would abort, not return an error).
pub const MAX_RECORDED_PERIODS: f64 = 5.0e6;

/// The control periods of a run of `settings.cycles` cycles of `period` seconds: the length of
/// its full histories.
pub fn control_periods(
    controller: &ControllerSettings,
    settings: &SimulationSettings,
    period: f64,
) -> usize {
    (settings.cycles as f64 * period * controller.sample_rate).round() as usize
}

/// The checks of a run's size, before anything is allocated: at least
/// `MIN_PERIODS_PER_CYCLE` (20) control periods per cycle of `period` seconds, at most
/// [`MAX_PERIODS`] in the run and at most [`MAX_RECORDED_PERIODS`] recorded. [`simulate`] calls
/// it; a scenario or a sweep calls it earlier, before any other work, where the cycle time is
/// known.
pub fn check_run_size(
    controller: &ControllerSettings,
    settings: &SimulationSettings,
    period: f64,
) -> Result<(), SimError> {
    check_run_size_recording_every(controller, settings, period, 1)
}

/// [`check_run_size`] for a run that records every `every`-th control period
/// ([`simulate_recording_every`]).
pub fn check_run_size_recording_every(
    controller: &ControllerSettings,
    settings: &SimulationSettings,
    period: f64,
    every: usize,
) -> Result<(), SimError> {
    let fs = controller.sample_rate;
    if !(fs * period >= MIN_PERIODS_PER_CYCLE) {
        return Err(SimError::Invalid {
            key: "controller.sample_rate",
            value: fs,
            reason: "gives fewer than 20 control periods per cycle of the reference (Hz)",
        });
    }
    let periods = settings.cycles as f64 * period * fs;
    if settings.record && periods / every.max(1) as f64 > MAX_RECORDED_PERIODS {
        return Err(SimError::Invalid {
            key: "simulation.cycles x cycle time x controller.sample_rate",
            value: periods,
            reason: "control periods exceed the 5e6 that may be recorded (set simulation.record = false, record=False in Python, for the summary alone)",
        });
    }
    if !(periods <= MAX_PERIODS) {
        return Err(SimError::Invalid {
            key: "simulation.cycles x cycle time x controller.sample_rate",
            value: periods,
            reason: "control periods exceed the 1e8 a run may take",
        });
    }
    Ok(())
}

/// The sample rate must be at least twice the frequency of the fastest closed-loop pole
/// (Nyquist), or the digital controller cannot realise its continuous design.
fn check_bandwidth(fs: f64, poles: &[[f64; 2]]) -> Result<(), SimError> {
    let fastest = poles
        .iter()
        .map(|p| p[0].hypot(p[1]))
        .fold(0.0_f64, f64::max);
    if fs < 2.0 * fastest / (2.0 * std::f64::consts::PI) {
        return Err(SimError::Invalid {
            key: "controller.sample_rate",
            value: fs,
            reason: "is below twice the frequency of the fastest closed-loop pole (Hz)",
        });
    }
    Ok(())
}

/// A run in progress: the plant's state `x` at the start of the next control period, what the
/// controller and the statistics remember, and the histories.
struct Run<'a> {
    motor: &'a Motor,
    dynamics: &'a Dynamics,
    controller: &'a ControllerSettings,
    settings: &'a SimulationSettings,
    refs: Reference<'a>,
    samples: ReferenceSamples,
    encoder: Encoder,
    ctrl: Controller,
    /// Closed-loop poles of the design (1/s, `[re, im]`).
    poles: Vec<[f64; 2]>,
    /// Control period `h = 1/f_s` (s).
    h: f64,
    /// Control periods in the run.
    steps: usize,
    /// Plant state `[psi; psi_d]` (rad, rad/s).
    x: State,
    stats: Statistics,
    hist: SimulationHistory,
    /// The histories keep every `record_every`-th control period.
    record_every: usize,
    /// Control periods so far whose commanded torque was clipped at the peak torque.
    clipped_periods: usize,
}

impl<'a> Run<'a> {
    /// Sample the reference, design the controller, and start the plant at the reference's
    /// start plus `settings.initial_error` with the reference's speed.
    fn new(
        params: &'a PmcParams,
        dynamics: &'a Dynamics,
        reference: &'a dyn Motion,
        controller: &'a ControllerSettings,
        settings: &'a SimulationSettings,
        record_every: usize,
    ) -> Result<Self, SimError> {
        let fs = controller.sample_rate;
        let period = reference.duration();
        check_run_size_recording_every(controller, settings, period, record_every)?;
        let h = 1.0 / fs;
        let refs = Reference {
            motion: reference,
            dynamics,
            period,
        };
        let mut samples = ReferenceSamples::new(&refs, h)?;
        let r0 = samples.get(&refs, 0, h)?;
        let encoder = Encoder::new(settings.encoder_counts);
        let psi0 = r0.psi + Joints::from(settings.initial_error);
        let (ctrl, poles) = Controller::design(
            params,
            controller,
            1.0 / period,
            &r0,
            &encoder.measure(&psi0),
        )?;
        check_bandwidth(fs, &poles)?;
        let steps = control_periods(controller, settings, period);
        let steady_from = ((settings.cycles - 1) as f64 * period * fs).round() as usize;
        let hist = if settings.record {
            SimulationHistory::with_capacity(steps.div_ceil(record_every))
        } else {
            SimulationHistory::default()
        };
        Ok(Run {
            motor: &params.motor,
            dynamics,
            controller,
            settings,
            refs,
            samples,
            encoder,
            ctrl,
            poles,
            h,
            steps,
            x: state(&psi0, &r0.psi_d),
            stats: Statistics::new(steady_from),
            hist,
            record_every,
            clipped_periods: 0,
        })
    }

    /// Control period `k`, `[t_k, t_k + h]`.
    fn period(&mut self, k: usize) -> Result<(), SimError> {
        let t = k as f64 * self.h;
        let (psi, psi_d) = split(&self.x);
        let r = self.samples.get(&self.refs, k, self.h)?;
        let diverged = |reason: String| diverged(t, &psi, &psi_d, reason);
        self.check_tracking(k, &psi, &r).map_err(diverged)?;
        let command = self.ctrl.step(&self.encoder.measure(&psi), &r);
        let tau = self.saturate(&command.tau).map_err(diverged)?;
        self.ctrl.applied(&tau, &r.tau_d);
        // The plant's configuration, as its dynamics sees it (also the first RK4 stage's).
        let cfg = self
            .dynamics
            .configuration(&psi)
            .map_err(|e| diverged(e.to_string()))?;
        let dx = cfg.pose - r.x;
        let sample = Sample {
            t,
            psi,
            psi_d,
            psi_ref: r.psi,
            tau_ff: command.tau_ff,
            tau_commanded: command.tau,
            tau,
            sigma_v_hat: command.sigma_v_hat,
            sigma_v: self.ctrl.sigma_v(&psi_d),
            position_error_mm: 1e3 * dx.fixed_rows::<3>(0).norm(),
            orientation_error_deg: dx[3].abs().to_degrees(),
            pose: cfg.pose,
            pose_ref: r.x,
        };
        self.stats.add(k, &sample, self.motor);
        if self.settings.record && k.is_multiple_of(self.record_every) {
            self.hist.push(&sample);
        }
        self.x = self
            .integrate(t, &cfg, &tau, &command.tau_ff)
            .map_err(|e| diverged(e.to_string()))?;
        if !self.x.iter().all(|v| v.is_finite()) {
            return Err(diverged("state is not finite".into()));
        }
        Ok(())
    }

    /// The motor-angle error against `max_tracking_error` at control period `k`: why the run
    /// diverged if it is beyond.
    fn check_tracking(&self, k: usize, psi: &Joints, r: &RefPoint) -> Result<(), String> {
        let errors = (r.psi - psi).abs();
        let worst = errors.imax();
        let err = errors[worst];
        let max = self.settings.max_tracking_error;
        if err <= max {
            return Ok(());
        }
        let clipped = if self.clipped_periods > 0 {
            format!(
                ", with the torque clipped at the motors' {} N m peak in {:.0} % of the control periods (the motors cannot follow this cycle; --no-saturate or saturate = false lifts the clip)",
                self.motor.peak_torque,
                100.0 * self.clipped_periods as f64 / k as f64
            )
        } else {
            String::new()
        };
        Err(format!(
            "motor {}'s angle error {err:.3} rad exceeds {max} rad{clipped}",
            pmc_dyn::MOTOR_IDS[worst]
        ))
    }

    /// The applied torque (N m): the commanded `tau` clipped at the motors' peak torque if
    /// `saturate` (counting the clipped periods); why the run diverged if it is not finite.
    fn saturate(&mut self, tau_commanded: &Joints) -> Result<Joints, String> {
        let peak = self.motor.peak_torque;
        let mut tau = *tau_commanded;
        if self.settings.saturate {
            if tau.iter().any(|v| v.abs() > peak) {
                self.clipped_periods += 1;
            }
            tau = tau.map(|v| v.clamp(-peak, peak));
        }
        if !tau.iter().all(|v| v.is_finite()) {
            return Err(format!("torque {:?} N m is not finite", tau.as_slice()));
        }
        Ok(tau)
    }

    /// The plant over `[t, t + h]` by `substeps` RK4 steps under the held torque `tau` (N m);
    /// the first stage reuses the configuration `cfg` at `t`. With `continuous_feed_forward`
    /// the feedback `tau - tau_ff` is held and the feed-forward evaluated at every stage.
    fn integrate(
        &self,
        t: f64,
        cfg: &Configuration,
        tau: &Joints,
        tau_ff: &Joints,
    ) -> Result<State, SimError> {
        let dynamics = self.dynamics;
        let dt = self.h / self.settings.substeps as f64;
        let mut x = self.x;
        for j in 0..self.settings.substeps {
            let ts = t + j as f64 * dt;
            x = if self.settings.continuous_feed_forward {
                let fb = tau - tau_ff;
                let mut deriv = |tt: f64, s: &State| -> Result<State, SimError> {
                    let tau_t = fb + self.refs.at(tt, &mut Hint::default())?.tau_d;
                    dynamics.state_derivative(s, &tau_t).map_err(SimError::from)
                };
                rk4_step(&mut deriv, ts, &x, dt)
            } else {
                let mut deriv =
                    |_t: f64, s: &State| dynamics.state_derivative(s, tau).map_err(SimError::from);
                let k1 = if j == 0 {
                    dynamics
                        .state_derivative_at(cfg, &x, tau)
                        .map_err(SimError::from)
                } else {
                    deriv(ts, &x)
                };
                k1.and_then(|k1| rk4_step_from(&mut deriv, ts, &x, &k1, dt))
            }?;
        }
        Ok(x)
    }

    /// The result: the histories and the summary.
    fn finish(self) -> SimulationResult {
        let summary = self.stats.summary(
            self.motor,
            self.controller,
            self.settings,
            self.refs.period,
            self.poles,
        );
        SimulationResult {
            history: self.hist,
            summary,
        }
    }
}

/// The run diverged at `t` (s) with the plant at motor angles `psi` (rad) and speeds `psi_d`
/// (rad/s).
fn diverged(t: f64, psi: &Joints, psi_d: &Joints, reason: String) -> SimError {
    SimError::Dynamics(DynError::Diverged {
        t,
        psi: (*psi).into(),
        psi_d: (*psi_d).into(),
        reason,
    })
}
