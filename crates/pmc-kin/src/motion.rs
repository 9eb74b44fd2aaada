//! A re-timed motion in continuous time: the path of a trajectory run on a new clock, evaluated
//! exactly at any instant, and resampled uniformly at a controller's rate.
//!
//! A re-timing keeps the path and moves time along it. It is a [`Clock`]: a monotone map from
//! the new time `t` (s) to the original time `tau(t)` in `[0, T]`, with its rate
//! `tau_dot = dtau/dt` (-) and `tau_ddot = d2tau/dt2` (1/s). The motion on the new clock is, by
//! the chain rule, with `x(tau)` the original trajectory:
//! `x(t) = x(tau)`, `x_dot = x'(tau) tau_dot`, `x_ddot = x''(tau) tau_dot^2 + x'(tau) tau_ddot`.
//!
//! Clocks here:
//! - [`TimeScaling`]: the Gaussian time-step scaling of eq. (1-2), `dt/dtau = C_t(tau)`, so
//!   `tau_dot = 1/C_t` and `tau_ddot = -C_t_dot / C_t^3`; `tau(t)` by inverting the closed-form
//!   new clock (Newton, bracketed);
//! - [`SpeedProfile`]: a profile of the path speed given as `beta(s) = (ds/dsigma)^2` over the path
//!   parameter `s = tau/T` in `[0, 1]` and the normalised time `sigma = t/T`, piecewise linear
//!   between knots. Along each span the path acceleration `d2s/dsigma2 = beta'(s)/2` is constant
//!   (TOPP-RA's `ParametrizeConstAccel`), so `s(sigma)` is a quadratic in closed form.
//!
//! The original trajectory is evaluated by [`CartesianTrajectory::interpolate`] (quintic
//! Hermite on its samples' positions, velocities and accelerations): the path itself, not a
//! re-timed sampling of it.

use serde::{Deserialize, Serialize};

use crate::kinematics::Pose;
use crate::timescale::TimeScaling;
use crate::trajectory::CartesianTrajectory;
use crate::TrajectoryError;

/// The original time at one instant of the new clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockPoint {
    /// Original time `tau` (s).
    pub tau: f64,
    /// `dtau/dt` (-).
    pub rate: f64,
    /// `d2tau/dt2` (1/s).
    pub accel: f64,
}

/// A monotone re-timing of `[0, T]` onto itself.
pub trait Clock {
    /// Cycle time `T` (s), the same before and after.
    fn period(&self) -> f64;
    /// The original time at new time `t` in `[0, T]` (clamped).
    fn original_time(&self, t: f64) -> ClockPoint;
    /// The same, given the clock at a nearby instant `(t_near, point)` (sequential access: the
    /// previous sample), which an iterative inversion may start from. Same result.
    fn original_time_near(&self, t: f64, _near: Option<(f64, ClockPoint)>) -> ClockPoint {
        self.original_time(t)
    }
}

/// State carried between sequential evaluations of a motion: the path's interpolation interval
/// and the clock at the last instant. Start from `Hint::default()`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Hint {
    /// Interval of the path's samples used last.
    pub index: usize,
    /// The last instant and the clock there.
    pub clock: Option<(f64, ClockPoint)>,
}

impl Clock for TimeScaling {
    fn period(&self) -> f64 {
        TimeScaling::period(self)
    }

    fn original_time(&self, t: f64) -> ClockPoint {
        self.original_time_near(t, None)
    }

    fn original_time_near(&self, t: f64, near: Option<(f64, ClockPoint)>) -> ClockPoint {
        let guess =
            near.map(|(t0, c)| c.tau + c.rate * (t - t0) + 0.5 * c.accel * (t - t0).powi(2));
        let (tau, c, c_dot) = self.invert(t, guess);
        ClockPoint {
            tau,
            rate: 1.0 / c,
            accel: -c_dot / (c * c * c),
        }
    }
}

/// A path-speed profile `beta(s) = (ds/dsigma)^2` at knots `s_k` (`s_0 = 0`, `s_N = 1`),
/// linear in `s` between them: constant path acceleration `u_k = (beta_{k+1} - beta_k) / (2
/// (s_{k+1} - s_k))` along each span, over a cycle of `period` seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    period: f64,
    s: Vec<f64>,
    /// `ds/dsigma = sqrt(beta)` at the knots (-).
    sdot: Vec<f64>,
    /// Normalised time `sigma_k` at the knots (-), `sigma_0 = 0`, `sigma_N = 1` after scaling.
    sigma: Vec<f64>,
}

impl SpeedProfile {
    /// Check a profile read from outside (a pickled schedule), whose fields serde fills without
    /// [`SpeedProfile::new`]'s checks: a positive finite cycle time, at least two knots, `sdot`
    /// and `sigma` one per knot, `s` and `sigma` finite and increasing, `sdot` finite and
    /// non-negative. The error names the field and the index.
    pub fn check(&self) -> Result<(), String> {
        let n = self.s.len();
        if !(self.period.is_finite() && self.period > 0.0) {
            return Err(format!(
                "period = {}: must be positive and finite",
                self.period
            ));
        }
        if n < 2 {
            return Err(format!("s: {n} knots, at least 2 needed"));
        }
        for (what, v) in [("sdot", &self.sdot), ("sigma", &self.sigma)] {
            if v.len() != n {
                return Err(format!("{what}: {} values for {n} knots", v.len()));
            }
        }
        for k in 0..n {
            if !(self.sdot[k].is_finite() && self.sdot[k] >= 0.0) {
                return Err(format!(
                    "sdot[{k}] = {}: must be finite and >= 0",
                    self.sdot[k]
                ));
            }
            for (what, v) in [("s", &self.s), ("sigma", &self.sigma)] {
                if !v[k].is_finite() || (k > 0 && !(v[k] > v[k - 1])) {
                    return Err(format!(
                        "{what}[{k}] = {}: must be finite and increasing",
                        v[k]
                    ));
                }
            }
        }
        Ok(())
    }

    /// Build from knots and `beta` at them. The profile is scaled uniformly in speed so that it
    /// runs the path in exactly `period` seconds (`sigma_N = 1`). `beta` must be non-negative
    /// and positive at one end of every span.
    pub fn new(period: f64, s: Vec<f64>, beta: &[f64]) -> Result<Self, TrajectoryError> {
        let n = s.len();
        if !(period.is_finite() && period > 0.0) {
            return Err(TrajectoryError::Profile {
                index: 0,
                reason: "the cycle time must be positive and finite",
            });
        }
        if n < 2 || beta.len() != n {
            return Err(TrajectoryError::LengthMismatch {
                what: "beta",
                got: beta.len(),
                expected: n,
            });
        }
        for k in 0..n {
            if !(s[k].is_finite() && beta[k].is_finite() && beta[k] >= 0.0) {
                return Err(TrajectoryError::Profile {
                    index: k,
                    reason: "s and beta must be finite and beta non-negative",
                });
            }
            if k > 0 && !(s[k] > s[k - 1]) {
                return Err(TrajectoryError::NonMonotonicTime {
                    index: k,
                    t_prev: s[k - 1],
                    t: s[k],
                });
            }
        }
        let sdot: Vec<f64> = beta.iter().map(|b| b.sqrt()).collect();
        let mut sigma = Vec::with_capacity(n);
        sigma.push(0.0);
        for k in 0..n - 1 {
            let v = sdot[k] + sdot[k + 1];
            if !(v > 0.0) {
                return Err(TrajectoryError::Profile {
                    index: k,
                    reason: "beta is zero at both ends of the span: the path would stop",
                });
            }
            sigma.push(sigma[k] + 2.0 * (s[k + 1] - s[k]) / v);
        }
        let total = sigma[n - 1];
        if !(total.is_finite() && total > 0.0) {
            return Err(TrajectoryError::Profile {
                index: 0,
                reason: "the profile's duration is not finite",
            });
        }
        // Running the same path in time `total` instead of 1: speeds scale by `total`.
        let mut p = SpeedProfile {
            period,
            s,
            sdot: sdot.iter().map(|v| v * total).collect(),
            sigma: sigma.iter().map(|v| v / total).collect(),
        };
        p.sigma[n - 1] = 1.0;
        Ok(p)
    }

    /// The knots `s_k` (-).
    pub fn knots(&self) -> &[f64] {
        &self.s
    }

    /// `beta_k` at the knots after the scaling to the cycle time (-).
    pub fn beta(&self) -> Vec<f64> {
        self.sdot.iter().map(|v| v * v).collect()
    }

    /// Normalised times `sigma_k = t_k / T` of the knots (-).
    pub fn knot_times(&self) -> &[f64] {
        &self.sigma
    }

    /// `(s, ds/dsigma, d2s/dsigma2)` at normalised time `sigma` in `[0, 1]` (clamped).
    pub fn path_at(&self, sigma: f64) -> (f64, f64, f64) {
        let n = self.s.len();
        let sigma = sigma.clamp(0.0, 1.0);
        let k = match self.sigma.binary_search_by(|v| v.total_cmp(&sigma)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let ds = self.s[k + 1] - self.s[k];
        let u = (self.sdot[k + 1].powi(2) - self.sdot[k].powi(2)) / (2.0 * ds);
        let d = sigma - self.sigma[k];
        let s = (self.s[k] + self.sdot[k] * d + 0.5 * u * d * d).clamp(self.s[k], self.s[k + 1]);
        // The path speed of a span that comes to rest at its end is zero there, not the few
        // ulps below zero that rounding in `d` can leave (the clock never runs backwards).
        (s, (self.sdot[k] + u * d).max(0.0), u)
    }
}

impl Clock for SpeedProfile {
    fn period(&self) -> f64 {
        self.period
    }

    fn original_time(&self, t: f64) -> ClockPoint {
        let (s, sdot, sddot) = self.path_at(t / self.period);
        ClockPoint {
            tau: s * self.period,
            rate: sdot,
            accel: sddot / self.period,
        }
    }
}

/// A motion over one cycle `[0, T]` that can be evaluated at any instant: what a controller
/// samples as its reference.
pub trait Motion: Sync {
    /// Cycle time `T` (s).
    fn duration(&self) -> f64;
    /// Pose, rate and acceleration at time `t` in `[0, T]` (s; clamped). `hint` carries state
    /// between sequential calls (an interpolation interval); start it at 0.
    fn state_at(&self, t: f64, hint: &mut Hint) -> (Pose, Pose, Pose);
}

impl Motion for CartesianTrajectory {
    fn duration(&self) -> f64 {
        CartesianTrajectory::duration(self)
    }
    /// The quintic Hermite interpolant of the samples (exact at the samples).
    fn state_at(&self, t: f64, hint: &mut Hint) -> (Pose, Pose, Pose) {
        let (x, xd, xdd, k) = self.interpolate(t + self.t()[0], hint.index);
        hint.index = k;
        (x, xd, xdd)
    }
}

impl<C: Clock + Sync> Motion for Retimed<'_, C> {
    fn duration(&self) -> f64 {
        self.clock.period()
    }
    fn state_at(&self, t: f64, hint: &mut Hint) -> (Pose, Pose, Pose) {
        self.at(t, hint)
    }
}

/// A trajectory's path run on a new clock.
#[derive(Clone, Copy, Debug)]
pub struct Retimed<'a, C: Clock> {
    /// The original trajectory over `[0, T]`.
    pub path: &'a CartesianTrajectory,
    /// The re-timing.
    pub clock: &'a C,
}

impl<C: Clock> Retimed<'_, C> {
    /// Pose, rate and acceleration at new time `t` (s), exactly (chain rule on the path).
    /// `hint` carries the previous call's state (sequential access).
    pub fn at(&self, t: f64, hint: &mut Hint) -> (Pose, Pose, Pose) {
        let c = self.clock.original_time_near(t, hint.clock);
        hint.clock = Some((t, c));
        let (x, xp, xpp, k) = self.path.interpolate(c.tau, hint.index);
        hint.index = k;
        (x, xp * c.rate, xpp * (c.rate * c.rate) + xp * c.accel)
    }
}

impl<C: Clock + Sync> Retimed<'_, C> {
    /// The motion sampled uniformly at `rate` Hz (see [`resample`]).
    pub fn resample(&self, rate: f64) -> Result<CartesianTrajectory, TrajectoryError> {
        resample(self, rate)
    }
}

/// A motion sampled uniformly at `rate` Hz over `[0, T]`, both ends included (the number of
/// steps is `ceil(T rate)`, so the step is at most `1/rate`), each sample exact.
pub fn resample(motion: &dyn Motion, rate: f64) -> Result<CartesianTrajectory, TrajectoryError> {
    resample_with_clock(motion, rate).map(|(traj, _)| traj)
}

/// Samples per parallel task of [`resample_with_clock`]: a fixed size, so that the result does
/// not depend on the number of threads (each task starts its clock inversion afresh).
const RESAMPLE_CHUNK: usize = 1024;

/// [`resample`], with the clock at every sample as the motion's evaluation found it (the
/// identity, `tau = t`, for a motion without a re-timing), so that it is not inverted twice.
/// Chunks of `RESAMPLE_CHUNK` (1024) samples are evaluated in parallel (rayon), each sequentially
/// from a fresh [`Hint`].
pub fn resample_with_clock(
    motion: &dyn Motion,
    rate: f64,
) -> Result<(CartesianTrajectory, Vec<ClockPoint>), TrajectoryError> {
    use rayon::prelude::*;
    let period = motion.duration();
    let steps = uniform_steps(period, rate)?;
    let n = steps + 1;
    let time = |k: usize| {
        if k == steps {
            period
        } else {
            period * k as f64 / steps as f64
        }
    };
    let t: Vec<f64> = (0..n).map(time).collect();
    let zero = Pose::zeros();
    let identity = ClockPoint {
        tau: 0.0,
        rate: 1.0,
        accel: 0.0,
    };
    let (mut x, mut xd, mut xdd, mut clock) = (
        vec![zero; n],
        vec![zero; n],
        vec![zero; n],
        vec![identity; n],
    );
    x.par_chunks_mut(RESAMPLE_CHUNK)
        .zip(xd.par_chunks_mut(RESAMPLE_CHUNK))
        .zip(xdd.par_chunks_mut(RESAMPLE_CHUNK))
        .zip(clock.par_chunks_mut(RESAMPLE_CHUNK))
        .zip(t.par_chunks(RESAMPLE_CHUNK))
        .for_each(|((((x, xd), xdd), clock), t)| {
            let mut hint = Hint::default();
            for (i, &tk) in t.iter().enumerate() {
                (x[i], xd[i], xdd[i]) = motion.state_at(tk, &mut hint);
                clock[i] = match hint.clock {
                    Some((tc, c)) if tc == tk => c,
                    _ => ClockPoint {
                        tau: tk,
                        ..identity
                    },
                };
            }
        });
    Ok((CartesianTrajectory::new(t, x, xd, xdd)?, clock))
}

/// Largest number of samples a resampling may produce: [`crate::trajectory::MAX_SAMPLES`], a
/// guard against a sample rate or cycle time typed wrong by orders of magnitude.
pub const MAX_RESAMPLE: usize = crate::trajectory::MAX_SAMPLES;

/// Number of uniform steps of at most `1/rate` over `period`, validated.
pub fn uniform_steps(period: f64, rate: f64) -> Result<usize, TrajectoryError> {
    let steps = (period * rate * (1.0 - 1e-12)).ceil();
    if !(rate.is_finite() && rate > 0.0 && steps >= 1.0 && steps < MAX_RESAMPLE as f64) {
        return Err(TrajectoryError::SampleRate {
            rate,
            period,
            max_samples: MAX_RESAMPLE,
        });
    }
    Ok(steps as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timescale::GaussianRegion;
    use crate::AdeptCycle;

    #[test]
    fn gaussian_clock_inverts_the_new_clock() {
        let regions = vec![GaussianRegion {
            t_i: 0.3,
            a_i: 0.8,
            b_i: 0.1,
        }];
        let s = TimeScaling::new(1.0, regions, true).unwrap();
        for k in 0..=100 {
            let tau = k as f64 / 100.0;
            let t = s.new_time(tau);
            let c = Clock::original_time(&s, t);
            assert!((c.tau - tau).abs() < 1e-12, "{tau} {}", c.tau);
            assert!((c.rate * s.c_t(tau) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn sequential_clock_equals_the_clock_from_scratch() {
        // The one-step inversion from the previous sample (`original_time_near`, what a
        // resampling uses) against the bracketed Newton from scratch, at 10 kHz, on a wide, a
        // narrow (B = 2 ms) and a strongly slowing region, periodic or not.
        for (regions, periodic) in [
            (crate::timescale::table1_regions(1.0), true),
            (
                vec![
                    GaussianRegion {
                        t_i: 0.3,
                        a_i: 0.8,
                        b_i: 0.002,
                    },
                    GaussianRegion {
                        t_i: 0.95,
                        a_i: 5.0,
                        b_i: 0.2,
                    },
                ],
                true,
            ),
            (
                vec![GaussianRegion {
                    t_i: 0.5,
                    a_i: -0.6,
                    b_i: 0.05,
                }],
                false,
            ),
        ] {
            let s = TimeScaling::new(1.0, regions, periodic).unwrap();
            let mut near = None;
            let (mut worst_tau, mut worst_rate, mut worst_accel) = (0.0_f64, 0.0_f64, 0.0_f64);
            let accel_scale = (0..=1000)
                .map(|k| Clock::original_time(&s, k as f64 / 1000.0).accel.abs())
                .fold(0.0_f64, f64::max);
            for k in 0..=10_000 {
                let t = k as f64 / 10_000.0;
                let fast = s.original_time_near(t, near);
                near = Some((t, fast));
                let slow = Clock::original_time(&s, t);
                worst_tau = worst_tau.max((fast.tau - slow.tau).abs());
                worst_rate = worst_rate.max((fast.rate - slow.rate).abs() / slow.rate);
                worst_accel = worst_accel.max((fast.accel - slow.accel).abs() / accel_scale);
            }
            // Both stop within 4 eps T of the new clock; the rates then differ by that times
            // the slope of C_t (up to about 1e3 /s on the narrow region).
            assert!(worst_tau <= 1e-14, "tau {worst_tau:e}");
            assert!(worst_rate <= 1e-11, "rate {worst_rate:e}");
            assert!(worst_accel <= 1e-10, "accel {worst_accel:e}");
            eprintln!("tau {worst_tau:e}, rate {worst_rate:e}, accel {worst_accel:e}");
        }
    }

    #[test]
    fn speed_profile_keeps_the_cycle_time_and_is_continuous() {
        let s: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
        let beta: Vec<f64> = s.iter().map(|v| 1.0 + 0.5 * (6.0 * v).sin()).collect();
        let p = SpeedProfile::new(2.0, s, &beta).unwrap();
        assert_eq!(p.original_time(2.0).tau, 2.0);
        assert_eq!(p.original_time(0.0).tau, 0.0);
        // Speed continuous across knots; position monotone.
        let mut last = -1.0;
        for k in 0..=2000 {
            let c = p.original_time(2.0 * k as f64 / 2000.0);
            assert!(c.tau >= last);
            last = c.tau;
        }
        for (i, &sg) in p.knot_times().iter().enumerate().skip(1).take(8) {
            let (a, va, _) = p.path_at(sg - 1e-12);
            let (b, vb, _) = p.path_at(sg + 1e-12);
            assert!((a - b).abs() < 1e-9 && (va - vb).abs() < 1e-9, "knot {i}");
        }
        // Identity profile: beta = 1 everywhere is the original timing.
        let s: Vec<f64> = (0..=4).map(|k| k as f64 / 4.0).collect();
        let p = SpeedProfile::new(1.0, s, &[1.0; 5]).unwrap();
        let c = p.original_time(0.37);
        assert!((c.tau - 0.37).abs() < 1e-15 && (c.rate - 1.0).abs() < 1e-15 && c.accel == 0.0);
    }

    #[test]
    fn identity_retiming_reproduces_the_cycle() {
        let cycle = AdeptCycle::at_frequency(2.0);
        let traj = cycle.sample(1001).unwrap();
        let id = TimeScaling::identity(0.5).unwrap();
        let r = Retimed {
            path: &traj,
            clock: &id,
        };
        let dense = r.resample(10_000.0).unwrap();
        assert_eq!(dense.len(), 5001);
        let peak = dense.xdd().iter().fold(0.0_f64, |m, a| m.max(a.amax()));
        let mut worst = 0.0_f64;
        for k in (0..dense.len()).step_by(37) {
            let (x, xd, xdd) = cycle.pose(dense.t()[k]);
            assert!((dense.x()[k] - x).amax() < 1e-9);
            assert!((dense.xd()[k] - xd).amax() < 1e-6 * xd.amax().max(1.0));
            let e = (dense.xdd()[k] - xdd).amax();
            worst = worst.max(e);
        }
        // The path between samples is the quintic Hermite interpolant: 1.7e-10 of the peak here.
        assert!(worst < 1e-8 * peak, "{worst} of {peak}");
        assert!(r.resample(0.0).is_err());
        assert!(r.resample(f64::NAN).is_err());
        assert!(r.resample(1e12).is_err());
    }
}
