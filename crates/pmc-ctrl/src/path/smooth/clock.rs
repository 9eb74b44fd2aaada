//! The clock of a smooth re-timing: `beta(s)` ([`PeriodicBSpline`]) as a [`pmc_kin::Clock`],
//! the original time at any new time, for the motion as run at any rate.

use serde::{Deserialize, Serialize};

use pmc_kin::{Clock, ClockPoint};

use super::spline::PeriodicBSpline;

/// Table points per B-spline knot span for inverting the clock.
const TABLE_PER_SPAN: usize = 8;

/// The clock of a smooth path-speed profile `beta(s)` (a periodic cubic B-spline over the path
/// parameter `s = tau/T`, normalised time `sigma = t/T`, cycle time 1): `sigma(s) = int_0^s
/// beta^(-1/2)`. Inverted by Newton's method on a table of `sigma` at `TABLE_PER_SPAN` (8) points
/// per knot span, inside the bracket of its table interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplineClock {
    spline: PeriodicBSpline,
    period: f64,
    /// The spline's own cycle time `int_0^1 beta^(-1/2) ds` (-).
    total: f64,
    s: Vec<f64>,
    sigma: Vec<f64>,
}

impl SplineClock {
    /// The clock of `spline` over a cycle of `period` seconds; the spline runs the path in
    /// normalised time `spline.cycle_time()` (1 for a solution of `smooth`), scaled here to
    /// exactly 1.
    pub fn new(spline: PeriodicBSpline, period: f64) -> Self {
        let m = spline.knots() * TABLE_PER_SPAN;
        let s: Vec<f64> = (0..=m).map(|j| j as f64 / m as f64).collect();
        let mut sigma = spline.clock(&s);
        let total = sigma[m];
        for v in sigma.iter_mut() {
            *v /= total;
        }
        sigma[m] = 1.0;
        SplineClock {
            spline,
            period,
            total,
            s,
            sigma,
        }
    }

    /// The B-spline of `beta(s)`.
    pub fn spline(&self) -> &PeriodicBSpline {
        &self.spline
    }
}

impl Clock for SplineClock {
    fn period(&self) -> f64 {
        self.period
    }

    fn original_time(&self, t: f64) -> ClockPoint {
        self.invert(t, None)
    }

    /// Newton started from the clock at the previous instant, extrapolated to second order
    /// (inside the same table bracket, so the same answer to the same tolerance).
    fn original_time_near(&self, t: f64, near: Option<(f64, ClockPoint)>) -> ClockPoint {
        let guess = near.map(|(t0, c)| {
            let dt = t - t0;
            (c.tau + dt * (c.rate + 0.5 * dt * c.accel)) / self.period
        });
        self.invert(t, guess)
    }
}

impl SplineClock {
    /// The clock at new time `t` (s): `s` by Newton's method on `sigma(s) = t/T` inside the
    /// bracket of its table interval, from `guess` (a path parameter) if it lies in the bracket,
    /// else from the linear interpolation of the table.
    fn invert(&self, t: f64, guess: Option<f64>) -> ClockPoint {
        let total = self.total;
        let target = (t / self.period).clamp(0.0, 1.0);
        let n = self.s.len();
        let k = match self.sigma.binary_search_by(|v| v.total_cmp(&target)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let (mut lo, mut hi) = (self.s[k], self.s[k + 1]);
        // g(s) = sigma(s) - target, g' = beta^(-1/2) / total (the table is scaled to 1).
        let g = |s: f64| self.sigma[k] + self.spline.time(self.s[k], s) / total - target;
        let mut s = match guess {
            Some(g) if g > lo && g < hi => g,
            _ => lo + (target - self.sigma[k]) / (self.sigma[k + 1] - self.sigma[k]) * (hi - lo),
        };
        for _ in 0..30 {
            let f = g(s);
            if f > 0.0 {
                hi = s;
            } else {
                lo = s;
            }
            if f.abs() <= 1e-15 || hi - lo <= 1e-15 {
                break;
            }
            let (beta, _, _) = self.spline.eval(s);
            let next = s - f * beta.sqrt() * total;
            s = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
        }
        // Scaled to cycle time 1: beta -> beta total^2.
        let (beta, dbeta, _) = self.spline.eval(s);
        let (beta, dbeta) = (beta * total * total, dbeta * total * total);
        ClockPoint {
            tau: s * self.period,
            rate: beta.sqrt(),
            accel: 0.5 * dbeta / self.period,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequential_spline_clock_equals_the_clock_from_scratch() {
        // beta(s) = 1 + 0.6 sin(2 pi s) + 0.2 cos(6 pi s) in 50 periodic coefficients.
        let coefficients: Vec<f64> = (0..50)
            .map(|i| {
                let s = i as f64 / 50.0;
                let tau = std::f64::consts::TAU;
                1.0 + 0.6 * (tau * s).sin() + 0.2 * (3.0 * tau * s).cos()
            })
            .collect();
        let clock = SplineClock::new(PeriodicBSpline::new(coefficients).unwrap(), 0.5);
        let mut near = None;
        let (mut tau, mut rate, mut accel) = (0.0_f64, 0.0_f64, 0.0_f64);
        for k in 0..=5000 {
            let t = 0.5 * k as f64 / 5000.0;
            let fast = clock.original_time_near(t, near);
            near = Some((t, fast));
            let slow = clock.original_time(t);
            tau = tau.max((fast.tau - slow.tau).abs());
            rate = rate.max((fast.rate - slow.rate).abs() / slow.rate);
            accel = accel.max((fast.accel - slow.accel).abs());
        }
        // Both stop within 1e-15 of the normalised clock.
        assert!(
            tau <= 1e-14 && rate <= 1e-12 && accel <= 1e-10,
            "{tau:e} {rate:e} {accel:e}"
        );
    }
}
