//! The search for the highest cycle frequency within a limit.
//!
//! A limit is a ratio `r(f)` (peak torque over its rating, speed over the maximum, ...) that
//! grows with the cycle frequency `f`. Time-scaling a motion by `k` multiplies its speeds by `k`
//! and its inertial and velocity-product torques by `k^2`, so near the crossing `r(f) = 1` the
//! ratio behaves like a power `r ~ f^p`: `p = 1` for speed, `p = 2` for torque without gravity,
//! less with it. [`highest_frequency`] uses that law: it starts at a frequency the caller knows
//! (the cycle's own), predicts the crossing from the power law, then from the law `r = g + k
//! f^p` through the last two trials (a secant in `f^p`), and closes a bracket `[lo, hi]`
//! with `r(lo) <= 1 < r(hi)` and `hi - lo <= tol` by evaluations placed just either side of the
//! predicted crossing. A trial that does not bring the bracket in by half twice in a row is
//! followed by a bisection step, so the search ends for any ratio, monotone or not.

/// The lowest frequency a search up to `f_max` tries (Hz): `f_max / 1024`, but no lower than
/// the lowest cycle frequency pmc accepts ([`pmc_kin::adept::FREQUENCY_RANGE`]) nor above
/// `f_max`.
pub fn lowest_search_frequency(f_max: f64) -> f64 {
    (f_max / 1024.0)
        .max(pmc_kin::adept::FREQUENCY_RANGE.0)
        .min(f_max)
}

/// Most evaluations of the ratio in one [`highest_frequency`] search.
pub const MAX_SEARCH_STEPS: usize = 200;

/// How a search expects a ratio to grow with the frequency: `r ~ f^exponent` (2 for torque, 1
/// for speed); only the first prediction uses it.
pub const TORQUE_EXPONENT: f64 = 2.0;
/// The scaling exponent of a speed ratio.
pub const SPEED_EXPONENT: f64 = 1.0;

/// Where a search starts and what it expects of the ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchStart {
    /// The first frequency tried (Hz), e.g. the cycle's own; clamped into
    /// `[lowest_search_frequency(f_max), f_max]`.
    pub frequency: f64,
    /// The exponent `p` of `r ~ f^p` for the first prediction (-).
    pub exponent: f64,
}

/// One evaluated trial: its frequency (Hz) and ratio (-).
#[derive(Clone, Copy, Debug)]
struct Trial {
    f: f64,
    r: f64,
}

impl Trial {
    fn within(&self) -> bool {
        self.r <= 1.0
    }
}

/// The frequency at which the scaling law reaches `r = 1`: through `a` alone, the power law
/// `r = k f^p`; through `a` and `b`, the law `r = g + k f^p` (the torque of a time-scaled motion:
/// gravity `g` plus inertia and velocity products growing with `f^2`), exact for it. `None`
/// where the points give no growing law.
fn crossing(a: Trial, b: Option<Trial>, p: f64) -> Option<f64> {
    let usable = |t: &Trial| t.r.is_finite() && t.r > 0.0;
    if !usable(&a) {
        return None;
    }
    let c = match b {
        None => a.f * (-a.r.ln() / p).exp(),
        Some(b) if usable(&b) => {
            let (xa, xb) = (a.f.powf(p), b.f.powf(p));
            let k = (b.r - a.r) / (xb - xa);
            if !(k > 0.0) {
                return None;
            }
            let x = xa + (1.0 - a.r) / k;
            if !(x > 0.0) {
                return None;
            }
            x.powf(1.0 / p)
        }
        Some(_) => return None,
    };
    c.is_finite().then_some(c)
}

/// The highest frequency `f` in `(0, f_max]` with `ratio(f) <= 1`, for a ratio that grows with
/// `f`, to `tol` (Hz): the `lo` of a bracket `[lo, hi]`, `ratio(lo) <= 1 < ratio(hi)`, `hi - lo
/// <= tol`, found from `start` as the module doc describes. `Some(f_max)` if the ratio is within
/// at `f_max`; `None` if it is over even at [`lowest_search_frequency`]. A NaN ratio counts as
/// over. For a ratio that is not monotone, the crossing found is one near `start`.
pub fn highest_frequency<E>(
    mut ratio: impl FnMut(f64) -> Result<f64, E>,
    start: SearchStart,
    f_max: f64,
    tol: f64,
) -> Result<Option<f64>, E> {
    let lowest = lowest_search_frequency(f_max);
    // Floored at a few float spacings of f_max, so that the bracket can always close.
    let tol = tol.max(4.0 * f64::EPSILON * f_max);
    let first = if start.frequency.is_finite() {
        start.frequency.clamp(lowest, f_max)
    } else {
        lowest
    };
    let exponent = if start.exponent > 0.0 && start.exponent.is_finite() {
        start.exponent
    } else {
        TORQUE_EXPONENT
    };
    let mut trial = |f: f64| ratio(f).map(|r| Trial { f, r });
    let t0 = trial(first)?;
    let (mut lo, mut hi) = if t0.within() {
        (Some(t0), None)
    } else {
        (None, Some(t0))
    };
    let mut last: (Trial, Option<Trial>) = (t0, None);
    let mut steps = 1;
    // Expand from the start until the crossing is bracketed.
    while lo.is_none() || hi.is_none() {
        match (lo, hi) {
            (Some(l), None) if l.f >= f_max => return Ok(Some(f_max)),
            (None, Some(h)) if h.f <= lowest => return Ok(None),
            _ => {}
        }
        if steps >= MAX_SEARCH_STEPS {
            // Unreachable for a ratio evaluated at distinct frequencies: each step moves by a
            // factor of at least 1.1 between lowest and f_max, ratio 1024.
            return Ok(lo.map(|l| l.f));
        }
        let predicted = crossing(last.0, last.1, exponent);
        let f = match (lo, hi) {
            (Some(l), _) => {
                // Aim just past the crossing, so that the trial is likely over.
                let aim = predicted.map_or(2.0 * l.f, |c| c + 0.5 * tol);
                aim.clamp(1.1 * l.f, 16.0 * l.f).min(f_max)
            }
            (None, Some(h)) => {
                let aim = predicted.map_or(0.5 * h.f, |c| c - 0.5 * tol);
                aim.clamp(h.f / 16.0, h.f / 1.1).max(lowest)
            }
            (None, None) => unreachable!("the start is one of them"),
        };
        let t = trial(f)?;
        steps += 1;
        if t.within() {
            lo = Some(t);
        } else {
            hi = Some(t);
        }
        last = (t, Some(last.0));
    }
    let (mut lo, mut hi) = (lo.expect("bracketed"), hi.expect("bracketed"));
    // Close the bracket: a trial just beyond the predicted crossing on the side of the farther
    // end, so that it brings that end in; bisection after two trials that did not halve it.
    let mut slow = 0;
    while hi.f - lo.f > tol && steps < MAX_SEARCH_STEPS {
        let width = hi.f - lo.f;
        let mid = 0.5 * (lo.f + hi.f);
        let f = match crossing(lo, Some(hi), exponent) {
            Some(c) if slow < 2 => {
                let margin = (tol / 3.0).min(0.25 * width);
                let aim = if c - lo.f > hi.f - c {
                    c - margin
                } else {
                    c + margin
                };
                // Strictly inside, and not within a tenth of tol of either end.
                let inset = (0.1 * tol).min(0.25 * width);
                aim.clamp(lo.f + inset, hi.f - inset)
            }
            _ => mid,
        };
        if f <= lo.f || f >= hi.f {
            break;
        }
        let t = trial(f)?;
        steps += 1;
        if t.within() {
            lo = t;
        } else {
            hi = t;
        }
        slow = if hi.f - lo.f > 0.5 * width {
            slow + 1
        } else {
            0
        };
    }
    Ok(Some(lo.f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    /// Runs a search, returning the result and how many trials it took.
    fn search(
        ratio: impl Fn(f64) -> f64,
        start: f64,
        exponent: f64,
        f_max: f64,
        tol: f64,
    ) -> (Option<f64>, usize) {
        let mut n = 0;
        let found = highest_frequency::<Infallible>(
            |f| {
                n += 1;
                Ok(ratio(f))
            },
            SearchStart {
                frequency: start,
                exponent,
            },
            f_max,
            tol,
        )
        .unwrap();
        (found, n)
    }

    /// The answer is within `tol` below the true crossing, and within the limit.
    fn assert_found(found: Option<f64>, crossing: f64, tol: f64, ratio: impl Fn(f64) -> f64) {
        let f = found.expect("a frequency");
        assert!(ratio(f) <= 1.0, "ratio({f}) = {} over", ratio(f));
        assert!(
            f <= crossing && crossing - f <= tol,
            "{f} against {crossing}"
        );
    }

    #[test]
    fn a_torque_law_with_gravity_is_found_in_a_few_trials() {
        // r = (g + k f^2) / peak: 0.4 of the peak from gravity, crossing at 3.2 Hz.
        let k = 0.6 / 3.2f64.powi(2);
        let ratio = |f: f64| 0.4 + k * f * f;
        for start in [0.05, 1.0, 3.0, 4.0, 15.0] {
            let (found, n) = search(ratio, start, TORQUE_EXPONENT, 20.0, 1e-3);
            assert_found(found, 3.2, 1e-3, ratio);
            assert!(n <= 5, "{n} trials from {start} Hz");
        }
    }

    #[test]
    fn an_rms_law_is_found_in_a_few_trials() {
        // RMS of gravity and an f^2 part in quadrature, 1 at 2.78 Hz.
        let k = (1.0f64 - 0.3f64.powi(2)).sqrt() / 2.78f64.powi(2);
        let ratio = |f: f64| (0.09 + (k * f * f).powi(2)).sqrt();
        for start in [0.5, 1.0, 4.0] {
            let (found, n) = search(ratio, start, TORQUE_EXPONENT, 20.0, 1e-3);
            assert_found(found, 2.78, 1e-3, ratio);
            assert!(n <= 8, "{n} trials from {start} Hz");
        }
    }

    #[test]
    fn a_speed_law_is_found_in_three_trials() {
        let ratio = |f: f64| f / 4.276;
        let (found, n) = search(ratio, 1.0, SPEED_EXPONENT, 20.0, 1e-3);
        assert_found(found, 4.276, 1e-3, ratio);
        assert!(n <= 3, "{n} trials");
    }

    #[test]
    fn the_ends_of_the_range() {
        // Never over: f_max.
        let (found, _) = search(|f| f / 100.0, 1.0, 1.0, 20.0, 1e-3);
        assert_eq!(found, Some(20.0));
        // Over everywhere: None.
        let (found, _) = search(|f| 2.0 + f, 1.0, 1.0, 20.0, 1e-3);
        assert_eq!(found, None);
        // NaN counts as over.
        let (found, _) = search(|_| f64::NAN, 1.0, 1.0, 20.0, 1e-3);
        assert_eq!(found, None);
    }

    #[test]
    fn a_step_ratio_is_found_by_bisection() {
        // No slope to extrapolate from: a step at 2.5 Hz.
        let ratio = |f: f64| if f > 2.5 { 1.5 } else { 0.5 };
        let (found, n) = search(ratio, 1.0, 2.0, 20.0, 1e-3);
        assert_found(found, 2.5, 1e-3, ratio);
        assert!(n < 40, "{n} trials");
    }

    #[test]
    fn a_flat_then_steep_ratio_ends() {
        // Flat below 7 Hz (no prediction), then very steep.
        let ratio = |f: f64| {
            if f < 7.0 {
                0.2
            } else {
                0.2 + (f - 7.0).powi(6)
            }
        };
        let crossing = 7.0 + 0.8f64.powf(1.0 / 6.0);
        let (found, n) = search(ratio, 0.5, 2.0, 20.0, 1e-4);
        assert_found(found, crossing, 1e-4, ratio);
        assert!(n < MAX_SEARCH_STEPS, "{n} trials");
    }

    #[test]
    fn any_tolerance_ends() {
        let ratio = |f: f64| (f / 3.0).powi(2);
        let (found, n) = search(ratio, 1.0, 2.0, 20.0, 0.0);
        let f = found.unwrap();
        assert!(ratio(f) <= 1.0 && 3.0 - f < 1e-12, "{f}");
        assert!(n <= MAX_SEARCH_STEPS);
    }
}
