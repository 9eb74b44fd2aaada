//! Time-step scaling and retiming of a trajectory at fixed cycle time, eq. (1-2) of the paper
//! (`docs/theory.md`, *Time scaling*). Pure kinematics: poses stay, times move.
//!
//! The scaling function (eq. 1), with `n` Gaussian regions `(t_i, A_i, B_i)`:
//! `c(t) = 1 + sum_i A_i g_i(t)`, `g_i(t) = exp(-3 (t - t_i)^2 / B_i^2)`
//! (`2 B_i` is the width at which a region has fallen to `exp(-3)`, about 5 %, of `A_i`),
//! normalised (eq. 2) so that it integrates to the cycle time `T`:
//! `C_t(t) = c(t) T / int_0^T c`. The integrals are in closed form through `erf`.
//!
//! With `periodic = true` (the default for cycles) each Gaussian is wrapped around the cycle,
//! `g_i(t) = sum_k exp(-3 (t - t_i - kT)^2 / B_i^2)`, so that `C_t` and all its derivatives are
//! periodic and a periodic trajectory stays periodic and smooth across the wrap; with
//! `periodic = false` it is eq. (1) literally.
//!
//! Retiming: the new clock is `t'(t) = int_0^t C_t` (so `t'(T) = T`), and along it, exactly
//! (chain rule, no re-differentiation of samples):
//! `dx/dt' = x_dot / C_t`, `d2x/dt'2 = x_ddot / C_t^2 - x_dot C_t_dot / C_t^3`.

use crate::error::short;
use serde::{Deserialize, Serialize};

use crate::error::TrajectoryError;
use crate::kinematics::Pose;
use crate::trajectory::CartesianTrajectory;

/// Most regions of one scaling function (the paper has four; `auto` one per critical point).
pub const MAX_REGIONS: usize = 100;

/// Widest region, as a multiple of the cycle time: `B_i <= MAX_WIDTH_CYCLES T`. A wider
/// Gaussian is constant over the cycle to better than 1e-6 and the normalisation of eq. (2)
/// cancels it; it would also need `2 B / T` wrapped images per evaluation.
pub const MAX_WIDTH_CYCLES: f64 = 10.0;

/// Narrowest region, as a multiple of the cycle time: `B_i >= MIN_WIDTH_CYCLES T`. `C_t`'s
/// rates grow as `A_i / B_i` and `A_i / B_i^2`: below it they would overflow (a width of a
/// denormal number of seconds gives infinite rates, and `0 * inf` for a region of no
/// amplitude), and a narrower region would not be resolved by any controller's clock anyway.
pub const MIN_WIDTH_CYCLES: f64 = 1e-9;

/// Largest magnitude `|A_i|`: beyond it `C_t` spans more than 12 orders of magnitude over the
/// cycle, and the retimed rates overflow (or lose all precision) long before.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Reach of a Gaussian term, in widths `B_i`: beyond `sqrt(40/3)` widths it is below `e^-40`
/// of `A_i` and its integral's `erf` is exactly `+-1`. The number of wrapped images is chosen
/// with the same reach.
const REACH: f64 = 3.651_483_716_701_107;

/// `sqrt(pi/3) / 2`: `int exp(-3 s^2 / B^2) ds = B sqrt(pi/3)/2 erf(sqrt(3) s / B)`.
const HALF_SQRT_PI_3: f64 = 0.511_663_353_973_244_3;

/// The images `j` (in `-k..=k`, period `period`) of region `r` within [`REACH`] widths of `t`,
/// as an inclusive range, and the numbers of images beyond it before (`t` past them:
/// `erf = +1`) and after it (`erf = -1`).
fn window(period: f64, r: &GaussianRegion, k: i32, t: f64) -> (i64, i64, i64, i64) {
    let (k, d) = (i64::from(k), t - r.t_i);
    // Clamped to one image beyond either end before the conversion, so that the counts below
    // cannot overflow whatever `t` and `T` are.
    let bound = (k + 1) as f64;
    let lo = ((d - REACH * r.b_i) / period).ceil().clamp(-bound, bound) as i64;
    let hi = ((d + REACH * r.b_i) / period).floor().clamp(-bound, bound) as i64;
    let width = 2 * k + 1;
    (
        lo.max(-k),
        hi.min(k),
        (lo + k).clamp(0, width),
        (k - hi).clamp(0, width),
    )
}

/// `sum_j erf(sqrt(3) (t - t_i - j T) / B_i)` over the `2k + 1` images of region `r`, the ones
/// beyond [`REACH`] counted as exactly `+-1`.
fn erf_sum(period: f64, r: &GaussianRegion, k: i32, t: f64) -> f64 {
    let (lo, hi, before, after) = window(period, r, k, t);
    let mut sum = (before - after) as f64;
    for j in lo..=hi {
        let z = (t - r.t_i - j as f64 * period) / r.b_i;
        sum += libm::erf(SQRT_3 * z);
    }
    sum
}

/// `sqrt(3)`.
const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Most evaluations of a Gaussian term in the positivity check of [`TimeScaling::new`] (grid
/// points times wrapped terms): a bound on its time (about ten seconds), reached only by many
/// regions mixing very narrow and very wide ones.
pub const MAX_CHECK_TERMS: f64 = 2e9;

/// One slowed (A > 0) or hastened (A < 0) region of the scaling function.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianRegion {
    /// Centre `t_i` (s), in `[0, T]`.
    pub t_i: f64,
    /// Proportional magnitude `A_i` (-); negative allowed while `C_t` stays positive.
    pub a_i: f64,
    /// Half-width `B_i` (s): the region spans about `2 B_i` at the 5 % level.
    pub b_i: f64,
}

/// A scaling function is invalid.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ScalingError {
    /// The cycle time is not positive and finite.
    #[error("time scaling: cycle time T = {0} s must be positive and finite")]
    Period(f64),
    /// A region's width is not finite, narrower than [`MIN_WIDTH_CYCLES`] or wider than
    /// [`MAX_WIDTH_CYCLES`] cycles.
    #[error("time scaling: region {region}: B = {} s must be finite, at least {MIN_WIDTH_CYCLES:e} and at most {MAX_WIDTH_CYCLES} cycle times", short(*b_i))]
    Width {
        /// Region index (0-based).
        region: usize,
        /// Its `B_i`.
        b_i: f64,
    },
    /// More regions than [`MAX_REGIONS`].
    #[error("time scaling: {0} regions, more than the limit of {MAX_REGIONS}")]
    TooManyRegions(usize),
    /// The positivity check would take more than [`MAX_CHECK_TERMS`] evaluations.
    #[error("time scaling: checking C_t > 0 for {regions} regions (B from {b_min} to {b_max} s) would take {terms:.3e} evaluations, more than {MAX_CHECK_TERMS:e}: use fewer regions, or narrow ones less narrow")]
    TooCostly {
        /// Number of regions.
        regions: usize,
        /// Smallest `B_i` (s).
        b_min: f64,
        /// Largest `B_i` (s).
        b_max: f64,
        /// Evaluations the check would take.
        terms: f64,
    },
    /// The retimed trajectory is not valid: rates or accelerations that overflow where `C_t` is
    /// extreme.
    #[error("time scaling: the retimed trajectory is invalid ({source}): C_t ranges too widely for this trajectory")]
    Retimed {
        /// What is wrong with it (boxed: the error stays small).
        #[source]
        source: Box<TrajectoryError>,
    },
    /// A region's centre is outside the cycle.
    #[error("time scaling: region {region}: t_i = {} s is outside the cycle [0, {period}] s", short(*t_i))]
    Centre {
        /// Region index (0-based).
        region: usize,
        /// Its `t_i`.
        t_i: f64,
        /// The cycle time.
        period: f64,
    },
    /// A region's magnitude is not finite, or above [`MAX_MAGNITUDE`].
    #[error("time scaling: region {region}: A = {} must be finite and at most {MAX_MAGNITUDE:e} in magnitude", short(*a_i))]
    Magnitude {
        /// Region index (0-based).
        region: usize,
        /// Its `A_i`.
        a_i: f64,
    },
    /// `C_t` is not positive somewhere: time would run backwards (or stop).
    #[error("time scaling: C_t = {value:.6} <= 0 at t = {t:.6} s, near region {region} (t_i = {t_i} s, A = {a_i}): time would run backwards")]
    NotPositive {
        /// Where (s).
        t: f64,
        /// The value there.
        value: f64,
        /// The region with the most negative contribution there.
        region: usize,
        /// Its centre (s).
        t_i: f64,
        /// Its magnitude.
        a_i: f64,
    },
    /// The trajectory does not span the scaling's cycle.
    #[error(
        "time scaling: trajectory spans [{start}, {end}] s, but the scaling is for [0, {period}] s"
    )]
    Span {
        /// Trajectory start (s).
        start: f64,
        /// Trajectory end (s).
        end: f64,
        /// Cycle time (s).
        period: f64,
    },
}

/// The normalised time-step scaling function `C_t` of eq. (2) over one cycle `[0, T]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawScaling", into = "RawScaling")]
pub struct TimeScaling {
    period: f64,
    regions: Vec<GaussianRegion>,
    periodic: bool,
    /// Number of images either side per region (periodic wrap), so truncation < 1e-17.
    images: Vec<i32>,
    /// `int_0^0`-offsets: per region, the sum over its images of `erf(-sqrt(3) c / B)` terms
    /// times `A B sqrt(pi/3)/2`, so that `int_0^t c` needs one erf per image.
    offsets: Vec<f64>,
    /// `T / int_0^T c`.
    norm: f64,
}

impl TimeScaling {
    /// Validate and normalise. `C_t > 0` is checked on a grid of 20 points per smallest
    /// half-width (at least 512 over the cycle) refined by golden-section search around the
    /// lowest grid value.
    pub fn new(
        period: f64,
        regions: Vec<GaussianRegion>,
        periodic: bool,
    ) -> Result<Self, ScalingError> {
        if !(period.is_finite() && period > 0.0) {
            return Err(ScalingError::Period(period));
        }
        if regions.len() > MAX_REGIONS {
            return Err(ScalingError::TooManyRegions(regions.len()));
        }
        for (region, r) in regions.iter().enumerate() {
            let (narrowest, widest) = (MIN_WIDTH_CYCLES * period, MAX_WIDTH_CYCLES * period);
            if !(r.b_i.is_finite() && r.b_i >= narrowest && r.b_i <= widest) {
                return Err(ScalingError::Width { region, b_i: r.b_i });
            }
            if !(r.t_i.is_finite() && r.t_i >= 0.0 && r.t_i <= period) {
                return Err(ScalingError::Centre {
                    region,
                    t_i: r.t_i,
                    period,
                });
            }
            if !(r.a_i.is_finite() && r.a_i.abs() <= MAX_MAGNITUDE) {
                return Err(ScalingError::Magnitude { region, a_i: r.a_i });
            }
        }
        let images: Vec<i32> = regions
            .iter()
            .map(|r| {
                if periodic {
                    // At most 38 (B <= 10 T, checked above).
                    (r.b_i / period * (40.0_f64 / 3.0).sqrt()).ceil() as i32 + 1
                } else {
                    0
                }
            })
            .collect();
        // `int_0^0 c = 0` exactly: the offsets are the same sums as `raw_all` makes at 0.
        let offsets = regions
            .iter()
            .zip(&images)
            .map(|(r, &k)| r.a_i * r.b_i * HALF_SQRT_PI_3 * erf_sum(period, r, k, 0.0))
            .collect();
        let mut s = TimeScaling {
            period,
            regions,
            periodic,
            images,
            offsets,
            norm: 1.0,
        };
        let total = s.raw_integral(period);
        s.norm = period / total;
        s.check_positive()?;
        Ok(s)
    }

    /// The identity scaling (`C_t = 1`).
    pub fn identity(period: f64) -> Result<Self, ScalingError> {
        Self::new(period, Vec::new(), true)
    }

    /// Cycle time `T` (s).
    pub fn period(&self) -> f64 {
        self.period
    }
    /// The regions.
    pub fn regions(&self) -> &[GaussianRegion] {
        &self.regions
    }
    /// Whether the Gaussians wrap around the cycle.
    pub fn periodic(&self) -> bool {
        self.periodic
    }
    /// The normalisation factor `T / int_0^T c` of eq. (2).
    pub fn normalisation(&self) -> f64 {
        self.norm
    }

    /// Unnormalised `c(t)` and its derivative. Only the images within [`REACH`] widths of `t`
    /// are summed: the others add less than `|A_i| e^-40` each, the truncation the number of
    /// wrapped images already makes.
    fn raw(&self, t: f64) -> (f64, f64) {
        let (mut c, mut cd) = (1.0, 0.0);
        for (r, &k) in self.regions.iter().zip(&self.images) {
            let (lo, hi, _, _) = window(self.period, r, k, t);
            for j in lo..=hi {
                // `z = d / B` first: `B * B` underflows for a narrow region (0/0 at its centre).
                let z = (t - r.t_i - j as f64 * self.period) / r.b_i;
                let g = (-3.0 * z * z).exp();
                if g > 0.0 {
                    c += r.a_i * g;
                    cd += r.a_i * g * (-6.0 * z / r.b_i);
                }
            }
        }
        (c, cd)
    }

    /// `int_0^t c` in closed form (erf). Beyond [`REACH`] widths an image's `erf` is exactly
    /// `+-1` (its argument is above 6 in magnitude), counted without evaluating it.
    fn raw_integral(&self, t: f64) -> f64 {
        self.raw_all(t, false).0
    }

    /// `(int_0^t c, c(t), c'(t), c''(t))` unnormalised, in one pass over the images
    /// (`with_rate`: also the last three, else `(1, 0, 0)`).
    fn raw_all(&self, t: f64, with_rate: bool) -> (f64, f64, f64, f64) {
        let (mut total, mut c, mut cd, mut cdd) = (t, 1.0, 0.0, 0.0);
        for ((r, &k), off) in self.regions.iter().zip(&self.images).zip(&self.offsets) {
            let scale = r.a_i * r.b_i * HALF_SQRT_PI_3;
            // The same sum as `erf_sum` (same terms, same order), with the rates alongside.
            let (lo, hi, before, after) = window(self.period, r, k, t);
            let mut sum = (before - after) as f64;
            for j in lo..=hi {
                let z = (t - r.t_i - j as f64 * self.period) / r.b_i;
                sum += libm::erf(SQRT_3 * z);
                if with_rate {
                    let g = (-3.0 * z * z).exp();
                    if g > 0.0 {
                        let ag = r.a_i * g;
                        c += ag;
                        cd += ag * (-6.0 * z / r.b_i);
                        cdd += ag * ((36.0 * z * z - 6.0) / r.b_i) / r.b_i;
                    }
                }
            }
            total += scale * sum - off;
        }
        (total, c, cd, cdd)
    }

    /// `(C_t(t), dC_t/dt)` (-, 1/s) in one pass over the regions.
    pub fn c_t_and_dot(&self, t: f64) -> (f64, f64) {
        let (c, cd) = self.raw(t);
        (c * self.norm, cd * self.norm)
    }

    /// `C_t(t)` (-), eq. (2).
    pub fn c_t(&self, t: f64) -> f64 {
        self.raw(t).0 * self.norm
    }

    /// `dC_t/dt` (1/s).
    pub fn c_t_dot(&self, t: f64) -> f64 {
        self.raw(t).1 * self.norm
    }

    /// The new clock `t'(t) = int_0^t C_t` (s), closed form; `t'(T) = T`.
    pub fn new_time(&self, t: f64) -> f64 {
        if t == self.period {
            return self.period;
        }
        self.raw_integral(t) * self.norm
    }

    /// The original time `tau` at new time `t` (s): the inverse of [`TimeScaling::new_time`],
    /// by Newton's method on `t'(tau) = t`, started from `guess` (a nearby solution; `t` itself
    /// if `None`) and kept inside a bisection bracket (`t'` is increasing with slope `C_t > 0`);
    /// converges to the float spacing of `T` in a few steps, at most 100.
    pub fn original_time_from(&self, t: f64, guess: Option<f64>) -> f64 {
        self.invert(t, guess).0
    }

    /// [`TimeScaling::original_time_from`] with `C_t` and `dC_t/dt` (1/s) at the result,
    /// from the same evaluations as the Newton steps: one pass over the regions per step.
    pub fn invert(&self, t: f64, guess: Option<f64>) -> (f64, f64, f64) {
        let period = self.period;
        let t = t.clamp(0.0, period);
        let norm = self.norm;
        if self.regions.is_empty() || t == 0.0 || t == period {
            let (c, cd) = self.raw(t);
            return (t, c * norm, cd * norm);
        }
        let guess = guess.filter(|g| *g > 0.0 && *g < period);
        if let Some(tau) = guess {
            // Close to the solution (the previous sample's clock, extrapolated), one Newton
            // step settles it: `delta = -f / C_t` leaves an error in the new clock of
            // `C_t_dot delta^2 / 2 + C_t'' delta^3 / 6 + ...`. When the first two terms are
            // within the tolerance of the loop below and the step is a small fraction of the
            // narrowest region (so the rest of the series is smaller still), the step is the
            // answer; `C_t` and `C_t_dot` there are evaluated exactly (no erf needed).
            let (integral, raw_c, raw_cd, raw_cdd) = self.raw_all(tau, true);
            let (c, cd, cdd) = (raw_c * norm, raw_cd * norm, raw_cdd * norm);
            let delta = -(integral * norm - t) / c;
            let next = tau + delta;
            let narrowest = self.regions.iter().fold(f64::INFINITY, |m, r| m.min(r.b_i));
            let residual = delta * delta * (0.5 * cd.abs() + cdd.abs() * delta.abs() / 6.0);
            if residual <= 4.0 * f64::EPSILON * period
                && delta.abs() <= 1e-3 * narrowest
                && next > 0.0
                && next < period
            {
                let (c, cd) = self.raw(next);
                return (next, c * norm, cd * norm);
            }
        }
        let (mut lo, mut hi) = (0.0, period);
        let mut tau = guess.unwrap_or(t);
        for _ in 0..100 {
            let (integral, raw_c, raw_cd, _) = self.raw_all(tau, true);
            let (c, cd) = (raw_c * norm, raw_cd * norm);
            let f = integral * norm - t;
            if f > 0.0 {
                hi = tau;
            } else {
                lo = tau;
            }
            if f.abs() <= 4.0 * f64::EPSILON * period || hi - lo <= f64::EPSILON * period {
                return (tau, c, cd);
            }
            let next = tau - f / c;
            tau = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
        }
        // Not reached in practice (Newton in a bracket converges in a few steps); the last
        // step's `tau`, at which `C_t` is evaluated anew.
        let (c, cd) = self.raw(tau);
        (tau, c * norm, cd * norm)
    }

    fn check_positive(&self) -> Result<(), ScalingError> {
        if self.regions.is_empty() {
            return Ok(());
        }
        let b_min = self.regions.iter().fold(f64::INFINITY, |m, r| m.min(r.b_i));
        let b_max = self.regions.iter().fold(0.0_f64, |m, r| m.max(r.b_i));
        let n = ((20.0 * self.period / b_min).ceil() as usize).clamp(512, 2_000_000);
        let terms: f64 = self.images.iter().map(|&k| (2 * k + 1) as f64).sum();
        if (n + 1) as f64 * terms > MAX_CHECK_TERMS {
            return Err(ScalingError::TooCostly {
                regions: self.regions.len(),
                b_min,
                b_max,
                terms: (n + 1) as f64 * terms,
            });
        }
        let h = self.period / n as f64;
        let raw = |t: f64| self.raw(t).0;
        // Lowest grid point (and region centre: a region narrower than the grid's 20 points per
        // smallest width, at its 2e6 points, is lowest there), then golden-section refinement
        // in its neighbourhood.
        let (mut t_min, mut v_min) = (0.0, f64::INFINITY);
        for t in (0..=n)
            .map(|k| k as f64 * h)
            .chain(self.regions.iter().map(|r| r.t_i))
        {
            let v = raw(t);
            if v < v_min {
                v_min = v;
                t_min = t;
            }
        }
        let w = h.min(b_min);
        let (mut a, mut b) = (t_min - w, t_min + w);
        if !self.periodic {
            a = a.max(0.0);
            b = b.min(self.period);
        }
        let g = 0.5 * (5.0_f64.sqrt() - 1.0);
        for _ in 0..60 {
            let (c, d) = (b - g * (b - a), a + g * (b - a));
            if raw(c) < raw(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let t = 0.5 * (a + b);
        let value = raw(t).min(v_min);
        if value <= 1e-9 {
            let t = if self.periodic {
                t.rem_euclid(self.period)
            } else {
                t
            };
            // Each region's contribution at t, wrapped images included (periodic).
            let part = |i: usize| -> f64 {
                let (r, k) = (&self.regions[i], self.images[i]);
                (-k..=k)
                    .map(|j| {
                        r.a_i
                            * (-3.0 * ((t - r.t_i - j as f64 * self.period) / r.b_i).powi(2)).exp()
                    })
                    .sum()
            };
            let region = (0..self.regions.len())
                .min_by(|&i, &j| part(i).total_cmp(&part(j)))
                .unwrap_or(0);
            let r = self.regions[region];
            return Err(ScalingError::NotPositive {
                t,
                value: value * self.norm,
                region,
                t_i: r.t_i,
                a_i: r.a_i,
            });
        }
        Ok(())
    }

    /// Retime a trajectory spanning exactly `[0, T]`: the same poses at `t'(t_k)`, velocities
    /// and accelerations by the exact chain rule. The cycle time is preserved (`t'(T) = T`).
    pub fn retime(&self, traj: &CartesianTrajectory) -> Result<CartesianTrajectory, ScalingError> {
        self.check_span(traj)?;
        let n = traj.len();
        let (mut t, mut xd, mut xdd) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for k in 0..n {
            let tk = traj.t()[k];
            let (c, cd) = self.raw(tk);
            let (c, cd) = (c * self.norm, cd * self.norm);
            let (v, a) = (traj.xd()[k], traj.xdd()[k]);
            t.push(self.new_time(tk));
            xd.push(v / c);
            xdd.push(a / (c * c) - v * (cd / (c * c * c)));
        }
        // C_t > 0 (checked) keeps time increasing; the rates may still overflow where C_t is
        // extreme, which `new` refuses.
        CartesianTrajectory::new(t, traj.x().to_vec(), xd, xdd).map_err(|e| ScalingError::Retimed {
            source: Box::new(e),
        })
    }

    /// The paper's discrete variant: each time step multiplied by `C_t` at its midpoint, the
    /// steps then rescaled so that they add up to exactly `T` (eq. 2 applied to the Riemann sum);
    /// velocities and accelerations by central finite differences of the retimed samples
    /// (one-sided at the ends), as one would do with the paper's time arrays. For comparison.
    pub fn retime_discrete(
        &self,
        traj: &CartesianTrajectory,
    ) -> Result<CartesianTrajectory, ScalingError> {
        self.check_span(traj)?;
        let n = traj.len();
        let t0 = traj.t();
        let steps: Vec<f64> = (1..n)
            .map(|k| (t0[k] - t0[k - 1]) * self.c_t(0.5 * (t0[k] + t0[k - 1])))
            .collect();
        let total: f64 = steps.iter().sum();
        let mut t = Vec::with_capacity(n);
        t.push(0.0);
        let mut acc = 0.0;
        for (k, s) in steps.iter().enumerate() {
            acc += s;
            t.push(if k + 2 == n {
                self.period
            } else {
                acc * self.period / total
            });
        }
        let x = traj.x().to_vec();
        let xd = finite_difference(&t, &x);
        let xdd = finite_difference(&t, &xd);
        CartesianTrajectory::new(t, x, xd, xdd).map_err(|e| ScalingError::Retimed {
            source: Box::new(e),
        })
    }

    fn check_span(&self, traj: &CartesianTrajectory) -> Result<(), ScalingError> {
        let (start, end) = (traj.t()[0], traj.t()[traj.len() - 1]);
        if start != 0.0 || (end - self.period).abs() > 1e-12 * self.period {
            return Err(ScalingError::Span {
                start,
                end,
                period: self.period,
            });
        }
        Ok(())
    }
}

/// Non-uniform central differences (second-order), one-sided at the ends.
fn finite_difference(t: &[f64], y: &[Pose]) -> Vec<Pose> {
    let n = t.len();
    let mut d = vec![Pose::zeros(); n];
    for k in 1..n - 1 {
        let (h0, h1) = (t[k] - t[k - 1], t[k + 1] - t[k]);
        d[k] = (y[k + 1] - y[k]) * (h0 / (h1 * (h0 + h1)))
            + (y[k] - y[k - 1]) * (h1 / (h0 * (h0 + h1)));
    }
    d[0] = (y[1] - y[0]) / (t[1] - t[0]);
    d[n - 1] = (y[n - 1] - y[n - 2]) / (t[n - 1] - t[n - 2]);
    d
}

/// Romberg integration of `f` over `[a, b]` to relative tolerance `tol` (the paper's scheme for
/// the integrals of eq. 2; here only a cross-check of the closed form).
pub fn romberg(f: impl Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let mut r = vec![vec![0.0; 25]; 25];
    let mut h = b - a;
    r[0][0] = 0.5 * h * (f(a) + f(b));
    for i in 1..25 {
        h *= 0.5;
        let m = 1usize << (i - 1);
        let s: f64 = (0..m).map(|k| f(a + (2 * k + 1) as f64 * h)).sum();
        r[i][0] = 0.5 * r[i - 1][0] + h * s;
        let mut p = 1.0;
        for j in 1..=i {
            p *= 4.0;
            r[i][j] = r[i][j - 1] + (r[i][j - 1] - r[i - 1][j - 1]) / (p - 1.0);
        }
        if i > 4 && (r[i][i] - r[i - 1][i - 1]).abs() <= tol * r[i][i].abs() {
            return r[i][i];
        }
    }
    r[24][24]
}

/// The paper's reported cut of the joint-acceleration peaks with its Table 1 at 1 Hz, same
/// cycle time, on its own (unpublished) robot parameters (-).
pub const PAPER_ACCELERATION_CUT: f64 = 0.35;

/// The paper's reported cut of the motor-torque peaks with its Table 1 at 1 Hz (-).
pub const PAPER_TORQUE_CUT: f64 = 0.30;

/// Table 1 of the paper: `(t_i/T, A_i, B_i/T)` of the four critical points at 1 Hz.
pub const TABLE1: [(f64, f64, f64); 4] = [
    (0.15, 0.5, 0.15),
    (0.31, 0.3, 0.12),
    (0.69, 0.3, 0.12),
    (0.85, 0.5, 0.15),
];

/// The regions of Table 1 for a cycle time `T` (centres and widths as fractions of `T`).
pub fn table1_regions(period: f64) -> Vec<GaussianRegion> {
    TABLE1
        .iter()
        .map(|&(t, a, b)| GaussianRegion {
            t_i: t * period,
            a_i: a,
            b_i: b * period,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integral_is_the_cycle_time_against_romberg() {
        for periodic in [false, true] {
            let s = TimeScaling::new(1.0, table1_regions(1.0), periodic).unwrap();
            let q = romberg(|t| s.c_t(t), 0.0, 1.0, 1e-14);
            assert!((q - 1.0).abs() < 1e-10, "periodic={periodic}: {q}");
            for t in [0.1, 0.37, 0.8] {
                let q = romberg(|u| s.c_t(u), 0.0, t, 1e-14);
                assert!((q - s.new_time(t)).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn periodic_scaling_is_periodic() {
        let s = TimeScaling::new(
            0.5,
            vec![GaussianRegion {
                t_i: 0.05,
                a_i: 0.8,
                b_i: 0.2,
            }],
            true,
        )
        .unwrap();
        assert!((s.c_t(0.0) - s.c_t(0.5)).abs() < 1e-14);
        assert!((s.c_t_dot(0.0) - s.c_t_dot(0.5)).abs() < 1e-12);
    }

    #[test]
    fn bad_scalings_are_named() {
        let r = |t_i, a_i, b_i| GaussianRegion { t_i, a_i, b_i };
        let e = TimeScaling::new(1.0, vec![r(0.2, 0.5, 0.1), r(0.5, 0.5, 0.0)], true).unwrap_err();
        assert!(matches!(e, ScalingError::Width { region: 1, .. }), "{e}");
        let e = TimeScaling::new(1.0, vec![r(1.2, 0.5, 0.1)], true).unwrap_err();
        assert!(matches!(e, ScalingError::Centre { region: 0, .. }), "{e}");
        let e = TimeScaling::new(1.0, vec![r(0.2, 0.5, 0.1), r(0.6, -1.5, 0.1)], true).unwrap_err();
        assert!(
            matches!(e, ScalingError::NotPositive { region: 1, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("backwards"));
        // Negative A allowed while C_t stays positive.
        assert!(TimeScaling::new(1.0, vec![r(0.6, -0.5, 0.1)], true).is_ok());
        assert!(TimeScaling::new(-1.0, vec![], true).is_err());
        assert!(TimeScaling::new(1.0, vec![r(0.5, f64::NAN, 0.1)], true).is_err());
    }
}

/// The serialised form of a [`TimeScaling`]: what defines it; deserialising rebuilds (and
/// validates) it with [`TimeScaling::new`], which is deterministic, so a round trip is exact.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScaling {
    period: f64,
    regions: Vec<GaussianRegion>,
    periodic: bool,
}

impl From<TimeScaling> for RawScaling {
    fn from(c: TimeScaling) -> Self {
        RawScaling {
            period: c.period,
            regions: c.regions,
            periodic: c.periodic,
        }
    }
}

impl TryFrom<RawScaling> for TimeScaling {
    type Error = ScalingError;
    fn try_from(r: RawScaling) -> Result<Self, ScalingError> {
        TimeScaling::new(r.period, r.regions, r.periodic)
    }
}
