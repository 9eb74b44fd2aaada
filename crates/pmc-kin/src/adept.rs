//! The Adept test cycle (`docs/theory.md`, *The Adept cycle*): 25 mm up, 300 mm across with a 180°
//! clockwise turn, 25 mm down, then the same path back, at `f` cycles per second.
//!
//! Time law. Each half cycle (duration `T/2`, `T = 1/f`) superposes three rest-to-rest segments,
//! each following the quintic `s(u) = 10u^3 - 15u^4 + 6u^5` (zero speed and acceleration at both
//! ends, so position, velocity and acceleration are continuous everywhere, including across the
//! wrap from `T` to `0`):
//! - up: `z` rises by `height` over `[0, d_v]`, with `d_v = vertical_fraction * T/2`;
//! - across: `x, y` move by `width` along `direction` and `phi` by `turn` over
//!   `[d_v (1 - overlap), T/2 - d_v (1 - overlap)]`;
//! - down: `z` falls by `height` over `[T/2 - d_v, T/2]`.
//!
//! `overlap` is the blend: the fraction of each vertical segment that runs while the horizontal
//! motion is under way (0: sharp corners, the motion stops at each corner; towards 1: the
//! horizontal motion spans the whole half cycle). The way back is the way out reversed in time,
//! `x(t) = x(T - t)` for `t` in `[T/2, T]`. All derivatives are analytic.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::error::TrajectoryError;
use crate::kinematics::Pose;
use crate::trajectory::{CartesianTrajectory, MAX_SAMPLES};

/// Parameters of the Adept test cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdeptCycle {
    /// Cycle frequency `f` (cycles per second, Hz); the cycle time is `T = 1/f`.
    pub frequency: f64,
    /// Pick pose `[x_c, y_c, z_c, phi]` where the cycle starts and ends (m, rad).
    pub start: [f64; 4],
    /// Direction of the horizontal move, angle from +X towards +Y (rad).
    pub direction: f64,
    /// Length of the horizontal move (m); 0.300 in the benchmark.
    pub width: f64,
    /// Height of the vertical moves (m); 0.025 in the benchmark.
    pub height: f64,
    /// Turn of the gripper during the horizontal move (rad); `-pi` (180° clockwise seen from above).
    pub turn: f64,
    /// Duration of each vertical segment as a fraction of the half cycle, in (0, 0.5].
    pub vertical_fraction: f64,
    /// Fraction of each vertical segment overlapping the horizontal move (corner blend), in [0, 1).
    pub overlap: f64,
    /// Time law of every segment.
    pub time_law: TimeLaw,
}

/// The rest-to-rest polynomial `s(u)`, `u` in `[0, 1]`, that every segment of the cycle follows.
///
/// The default is `quintic`: it is the time law of every figure in `docs/measurements.md`, and
/// the cycle's acceleration is already continuous (its jerk jumps at the segment ends).
/// `septic` also starts and ends every segment with zero jerk, so that the jerk of the whole
/// cycle is continuous, at the price of a 30 % higher peak acceleration of each segment
/// (largest second derivative 7.51 against 5.77, test `septic_is_jerk_continuous`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeLaw {
    /// `10u^3 - 15u^4 + 6u^5`: zero speed and acceleration at both ends.
    #[default]
    Quintic,
    /// `35u^4 - 84u^5 + 70u^6 - 20u^7` (the 4-5-6-7 polynomial): zero speed, acceleration and
    /// jerk at both ends.
    Septic,
}

impl Default for AdeptCycle {
    fn default() -> Self {
        // Centred on the default robot's workspace: the 300 mm move runs along the diagonal so
        // that both C-drives and both limbs share the work.
        let dir = PI / 4.0;
        let half = 0.150;
        AdeptCycle {
            frequency: 1.0,
            start: [
                0.30 - half * dir.cos(),
                0.30 - half * dir.sin(),
                -0.42,
                PI / 2.0,
            ],
            direction: dir,
            width: 0.300,
            height: 0.025,
            turn: -PI,
            vertical_fraction: 0.3,
            overlap: 0.5,
            time_law: TimeLaw::Quintic,
        }
    }
}

/// A rest-to-rest law `s(u)` from 0 to 1: `law(u)` (value, first and second derivative) inside
/// `(0, 1)`, at rest at 0 before and at 1 after.
fn rest_to_rest(u: f64, law: impl Fn(f64) -> (f64, f64, f64)) -> (f64, f64, f64) {
    if u <= 0.0 {
        (0.0, 0.0, 0.0)
    } else if u >= 1.0 {
        (1.0, 0.0, 0.0)
    } else {
        law(u)
    }
}

/// The rest-to-rest quintic on `[0, 1]`: value, first and second derivative.
fn quintic(u: f64) -> (f64, f64, f64) {
    rest_to_rest(u, |u| {
        let u2 = u * u;
        let u3 = u2 * u;
        (
            u3 * (10.0 - 15.0 * u + 6.0 * u2),
            30.0 * u2 * (1.0 - u) * (1.0 - u),
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
        )
    })
}

/// The 4-5-6-7 polynomial and its first two derivatives.
fn septic(u: f64) -> (f64, f64, f64) {
    rest_to_rest(u, |u| {
        let u2 = u * u;
        let u3 = u2 * u;
        let w = 1.0 - u;
        (
            u2 * u2 * (35.0 - 84.0 * u + 70.0 * u2 - 20.0 * u3),
            140.0 * u3 * w * w * w,
            420.0 * u2 * w * w * (1.0 - 2.0 * u),
        )
    })
}

/// A segment starting at `t0` lasting `dur`: value, rate, acceleration at `t`.
fn segment(law: TimeLaw, t: f64, t0: f64, dur: f64) -> (f64, f64, f64) {
    let u = (t - t0) / dur;
    let (s, sd, sdd) = match law {
        TimeLaw::Quintic => quintic(u),
        TimeLaw::Septic => septic(u),
    };
    (s, sd / dur, sdd / (dur * dur))
}

/// The cycle frequencies pmc accepts (Hz): a cycle time from 1 ms to 1000 s. Below, a trace's
/// nanosecond clock and the sweep's control periods run out of range long before anything
/// physical is learnt; above, no pick-and-place drive is within orders of magnitude of the
/// torques. The bound of every frequency a user sets: the cycle's, a sweep's, and the top of the
/// frequency-limit searches (`dynamics.f_max`).
pub const FREQUENCY_RANGE: (f64, f64) = (1e-3, 1e3);

/// Why `frequency` (Hz) is not a cycle frequency pmc accepts, or `None` if it is one
/// (finite, within [`FREQUENCY_RANGE`]).
pub fn frequency_out_of_range(frequency: f64) -> Option<&'static str> {
    let (lo, hi) = FREQUENCY_RANGE;
    if !frequency.is_finite() {
        Some("must be finite")
    } else if !(lo..=hi).contains(&frequency) {
        Some("must be in [0.001, 1000] Hz (a cycle time from 1 ms to 1000 s)")
    } else {
        None
    }
}

impl AdeptCycle {
    /// The cycle at frequency `f` with the default geometry.
    pub fn at_frequency(frequency: f64) -> Self {
        AdeptCycle {
            frequency,
            ..Default::default()
        }
    }

    /// Check every parameter; the error names it.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        let bad = |key, value, reason| Err(TrajectoryError::Invalid { key, value, reason });
        if let Some(reason) = frequency_out_of_range(self.frequency) {
            return bad("frequency", self.frequency, reason);
        }
        for (v, k) in self
            .start
            .iter()
            .zip(["start[0]", "start[1]", "start[2]", "start[3]"])
        {
            if !v.is_finite() {
                return bad(k, *v, "is not finite");
            }
        }
        for (key, v) in [
            ("direction", self.direction),
            ("width", self.width),
            ("height", self.height),
            ("turn", self.turn),
        ] {
            if !v.is_finite() {
                return bad(key, v, "is not finite");
            }
        }
        if !(self.vertical_fraction > 0.0 && self.vertical_fraction <= 0.5) {
            return bad(
                "vertical_fraction",
                self.vertical_fraction,
                "must be in (0, 0.5]",
            );
        }
        if !(self.overlap >= 0.0 && self.overlap < 1.0) {
            return bad("overlap", self.overlap, "must be in [0, 1)");
        }
        // The horizontal move lasts T/2 (1 - 2 vertical_fraction (1 - overlap)): zero (and the
        // time law 0/0) for vertical_fraction = 0.5 without overlap.
        if self.vertical_fraction * (1.0 - self.overlap) >= 0.5 {
            return bad("overlap", self.overlap, "must be positive when vertical_fraction = 0.5: the horizontal move would take no time");
        }
        Ok(())
    }

    /// Cycle time `T = 1/f` (s).
    pub fn period(&self) -> f64 {
        1.0 / self.frequency
    }

    /// The pick pose (start and end of the cycle).
    pub fn pick(&self) -> Pose {
        Pose::from(self.start)
    }

    /// The place pose (reached at `T/2`).
    pub fn place(&self) -> Pose {
        let s = &self.start;
        Pose::new(
            s[0] + self.width * self.direction.cos(),
            s[1] + self.width * self.direction.sin(),
            s[2],
            s[3] + self.turn,
        )
    }

    /// Pose, pose rate and pose acceleration at time `t` (s), taken modulo `T`.
    pub fn pose(&self, t: f64) -> (Pose, Pose, Pose) {
        let period = self.period();
        let half = 0.5 * period;
        let mut t = t % period;
        if t < 0.0 {
            t += period;
        }
        // The way back is the way out reversed in time.
        let (tau, dir) = if t <= half {
            (t, 1.0)
        } else {
            (period - t, -1.0)
        };
        let dv = self.vertical_fraction * half;
        let lag = dv * (1.0 - self.overlap);
        let dh = half - 2.0 * lag;
        let law = self.time_law;
        let up = segment(law, tau, 0.0, dv);
        let down = segment(law, tau, half - dv, dv);
        let across = segment(law, tau, lag, dh);
        let (c, s) = (self.direction.cos(), self.direction.sin());
        let st = &self.start;
        let x = Pose::new(
            st[0] + self.width * c * across.0,
            st[1] + self.width * s * across.0,
            st[2] + self.height * (up.0 - down.0),
            st[3] + self.turn * across.0,
        );
        let rate = |k: usize| match k {
            1 => (self.width * c * across.1, self.width * c * across.2),
            2 => (self.width * s * across.1, self.width * s * across.2),
            3 => (self.height * (up.1 - down.1), self.height * (up.2 - down.2)),
            _ => (self.turn * across.1, self.turn * across.2),
        };
        let (vx, ax) = rate(1);
        let (vy, ay) = rate(2);
        let (vz, az) = rate(3);
        let (vp, ap) = rate(4);
        (
            x,
            Pose::new(vx, vy, vz, vp) * dir,
            Pose::new(ax, ay, az, ap),
        )
    }

    /// The cycle sampled at `samples` instants from `t = 0` to `t = T` inclusive.
    pub fn sample(&self, samples: usize) -> Result<CartesianTrajectory, TrajectoryError> {
        self.validate()?;
        if samples < 2 {
            return Err(TrajectoryError::TooShort(samples));
        }
        if samples > MAX_SAMPLES {
            return Err(TrajectoryError::TooManySamples {
                key: "samples",
                requested: samples,
                max: MAX_SAMPLES,
            });
        }
        let period = self.period();
        let n = samples - 1;
        let t: Vec<f64> = (0..=n)
            .map(|k| {
                if k == n {
                    period
                } else {
                    period * k as f64 / n as f64
                }
            })
            .collect();
        let (mut x, mut xd, mut xdd) = (
            Vec::with_capacity(samples),
            Vec::with_capacity(samples),
            Vec::with_capacity(samples),
        );
        for &tk in &t {
            let (p, v, a) = self.pose(tk);
            x.push(p);
            xd.push(v);
            xdd.push(a);
        }
        CartesianTrajectory::new(t, x, xd, xdd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_is_rest_to_rest() {
        assert_eq!(quintic(0.0), (0.0, 0.0, 0.0));
        assert_eq!(quintic(1.0), (1.0, 0.0, 0.0));
        let (s, _, _) = quintic(0.5);
        assert!((s - 0.5).abs() < 1e-15);
    }

    #[test]
    fn septic_is_jerk_continuous() {
        assert_eq!(septic(0.0), (0.0, 0.0, 0.0));
        assert_eq!(septic(1.0), (1.0, 0.0, 0.0));
        // Derivatives against central differences, and zero jerk at both ends.
        let h = 1e-5;
        for u in [0.1, 0.3, 0.5, 0.8] {
            let (s0, v0, a0) = septic(u);
            let (sp, vp, _) = septic(u + h);
            let (sm, vm, _) = septic(u - h);
            assert!(((sp - sm) / (2.0 * h) - v0).abs() < 1e-8);
            assert!(((vp - vm) / (2.0 * h) - a0).abs() < 1e-6);
            assert!(s0 > 0.0 && s0 < 1.0);
        }
        let jerk = |u: f64| (septic(u + h).2 - septic(u - h).2) / (2.0 * h);
        // The jerk 840 u (1 - u) (...) is 0.017 at u = 2e-5, against 42 at u = 0.1.
        assert!(jerk(2.0 * h).abs() < 0.05 && jerk(1.0 - 2.0 * h).abs() < 0.05);
        assert!(jerk(0.1).abs() > 30.0);
        // Peak accelerations: quintic 10/sqrt(3) = 5.774, septic 7.513.
        let peak = |f: fn(f64) -> (f64, f64, f64)| {
            (0..=10_000)
                .map(|k| f(k as f64 / 1e4).2.abs())
                .fold(0.0, f64::max)
        };
        assert!((peak(quintic) - 10.0 / 3f64.sqrt()).abs() < 1e-3);
        assert!((peak(septic) - 7.513).abs() < 1e-3, "{}", peak(septic));
        // The cycle with it: same poses at the segment ends, continuous.
        let c = AdeptCycle {
            time_law: TimeLaw::Septic,
            ..AdeptCycle::default()
        };
        let (x0, _, _) = c.pose(0.0);
        let (xh, _, _) = c.pose(0.5);
        assert!((x0 - AdeptCycle::default().pose(0.0).0).amax() < 1e-15);
        assert!((xh - AdeptCycle::default().pose(0.5).0).amax() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_named() {
        let c = AdeptCycle {
            frequency: -1.0,
            ..AdeptCycle::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("frequency"));
        let c = AdeptCycle {
            overlap: 1.0,
            ..AdeptCycle::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("overlap"));
        let mut c = AdeptCycle::default();
        c.start[2] = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("start[2]"));
    }
}
