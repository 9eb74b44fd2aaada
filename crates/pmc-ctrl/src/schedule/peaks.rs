//! Peaks of a sampled curve with the semantics of scipy's `signal.find_peaks`,
//! `peak_prominences` and `peak_widths` (no window), which the Python tests use as reference.

/// A peak of a sampled curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Sample index of the peak (the middle of a flat top, rounded down, as scipy).
    pub index: usize,
    /// Value at the peak.
    pub height: f64,
    /// Prominence: height above the higher of the two lowest points between the peak and the
    /// nearest higher samples on either side (or the ends).
    pub prominence: f64,
    /// Left base index (where the left minimum is).
    pub left_base: usize,
    /// Right base index.
    pub right_base: usize,
}

/// Local maxima (strictly higher than both neighbours, flat tops allowed), scipy's
/// `_local_maxima_1d`; the first and last samples are never peaks.
pub fn local_maxima(x: &[f64]) -> Vec<usize> {
    let mut peaks = Vec::new();
    if x.len() < 3 {
        return peaks;
    }
    let i_max = x.len() - 1;
    let mut i = 1;
    while i < i_max {
        if x[i - 1] < x[i] {
            let mut ahead = i + 1;
            while ahead < i_max && x[ahead] == x[i] {
                ahead += 1;
            }
            if x[ahead] < x[i] {
                peaks.push((i + ahead - 1) / 2);
                i = ahead;
            }
        }
        i += 1;
    }
    peaks
}

/// Prominence and bases of the peak at `peak` (scipy's `_peak_prominences`, whole signal): a
/// scan from the peak to the nearest higher sample on either side, so `O(n)` for one peak.
/// [`find_peaks`] gives the same for all peaks at once in `O(n)`.
pub fn prominence(x: &[f64], peak: usize) -> Peak {
    let h = x[peak];
    let (mut left_min, mut left_base) = (h, peak);
    let mut i = peak as isize;
    while i >= 0 && x[i as usize] <= h {
        if x[i as usize] < left_min {
            left_min = x[i as usize];
            left_base = i as usize;
        }
        i -= 1;
    }
    let (mut right_min, mut right_base) = (h, peak);
    let mut i = peak;
    while i < x.len() && x[i] <= h {
        if x[i] < right_min {
            right_min = x[i];
            right_base = i;
        }
        i += 1;
    }
    Peak {
        index: peak,
        height: h,
        prominence: h - left_min.max(right_min),
        left_base,
        right_base,
    }
}

/// For each of `peaks` (increasing indices), the lowest sample `(value, index)` of `x` between
/// the peak (included) and the nearest sample higher than it on one side (excluded; the end of
/// the curve if none): the left side if `leftward`, else the right. Ties go to the sample nearest
/// the peak, as [`prominence`]'s scan finds them.
///
/// One pass over the curve with a stack of samples of decreasing height, each holding the lowest
/// sample of the stretch since the one below it on the stack. A sample pops the ones not higher
/// than itself and takes their stretches' minima: every sample is pushed and popped once, so the
/// cost is `O(n)` for all peaks together, where one scan per peak costs `O(n)` each and `O(n^2)`
/// on a noisy curve (a local maximum every few samples). A non-finite sample is never popped and
/// never a minimum, as in the scan.
fn lowest_to_higher(x: &[f64], peaks: &[usize], leftward: bool) -> Vec<(f64, usize)> {
    let n = x.len();
    let mut out = vec![(f64::NAN, 0); peaks.len()];
    // (sample, lowest value of its stretch, where).
    let mut stack: Vec<(usize, f64, usize)> = Vec::new();
    let mut next = 0;
    for step in 0..n {
        let i = if leftward { step } else { n - 1 - step };
        let (mut low, mut at) = (x[i], i);
        while let Some(&(j, m, a)) = stack.last() {
            if !(x[j] <= x[i]) {
                break;
            }
            // The popped stretch is further from `i` than the current one: it wins only if
            // strictly lower.
            if m < low {
                (low, at) = (m, a);
            }
            stack.pop();
        }
        stack.push((i, low, at));
        let slot = if leftward {
            next
        } else {
            peaks.len().wrapping_sub(1 + next)
        };
        if next < peaks.len() && peaks[slot] == i {
            out[slot] = (low, at);
            next += 1;
        }
    }
    out
}

/// All peaks with their prominences, in `O(n)`: the same as [`prominence`] at every local
/// maximum.
pub fn find_peaks(x: &[f64]) -> Vec<Peak> {
    let maxima = local_maxima(x);
    let left = lowest_to_higher(x, &maxima, true);
    let right = lowest_to_higher(x, &maxima, false);
    maxima
        .iter()
        .zip(left.iter().zip(&right))
        .map(
            |(&index, (&(left_min, left_base), &(right_min, right_base)))| {
                let height = x[index];
                Peak {
                    index,
                    height,
                    prominence: height - left_min.max(right_min),
                    left_base,
                    right_base,
                }
            },
        )
        .collect()
}

/// Width of a peak at the absolute `level`, in fractional sample indices `(left, right)`, with
/// linear interpolation, searching no further than the peak's bases (scipy's `_peak_widths` with
/// `height = level`).
pub fn width_at(x: &[f64], peak: &Peak, level: f64) -> (f64, f64) {
    let mut i = peak.index;
    while peak.left_base < i && level < x[i] {
        i -= 1;
    }
    let mut left = i as f64;
    if x[i] < level {
        left += (level - x[i]) / (x[i + 1] - x[i]);
    }
    let mut i = peak.index;
    while i < peak.right_base && level < x[i] {
        i += 1;
    }
    let mut right = i as f64;
    if x[i] < level {
        right -= (level - x[i]) / (x[i - 1] - x[i]);
    }
    (left, right)
}

/// Time at a fractional sample index (linear between samples).
pub fn time_at(t: &[f64], index: f64) -> f64 {
    let k = (index.floor() as usize).min(t.len() - 2);
    t[k] + (index - k as f64) * (t[k + 1] - t[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scipy_documented_example() {
        // scipy.signal.peak_prominences docstring-like case.
        let x = [0.0, 1.0, 0.0, 3.0, 1.0, 2.0, 1.0, 0.0];
        let p = find_peaks(&x);
        assert_eq!(p.iter().map(|p| p.index).collect::<Vec<_>>(), vec![1, 3, 5]);
        assert_eq!(p[1].prominence, 3.0);
        assert_eq!(p[2].prominence, 1.0);
        assert_eq!((p[2].left_base, p[2].right_base), (4, 7));
        let (l, r) = width_at(&x, &p[1], 1.5);
        assert!(
            (l - 2.5).abs() < 1e-15 && (r - 3.75).abs() < 1e-15,
            "{l} {r}"
        );
    }

    /// A small deterministic generator (no dependency): uniform in [0, 1).
    fn uniform(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn all_at_once_equals_one_scan_per_peak() {
        let mut state = 7;
        for case in 0..400 {
            let n = 1 + case % 97;
            let mut x: Vec<f64> = (0..n).map(|_| uniform(&mut state)).collect();
            match case % 4 {
                // Few distinct levels: plateaus and equal minima (ties of the bases).
                1 => x.iter_mut().for_each(|v| *v = (*v * 4.0).floor()),
                // Clipped tops.
                2 => x.iter_mut().for_each(|v| *v = v.min(0.7)),
                // Non-finite samples stop a scan and are never a base.
                3 if n > 3 => {
                    x[n / 2] = f64::NAN;
                    x[n / 3] = f64::INFINITY;
                }
                _ => {}
            }
            let fast = find_peaks(&x);
            let slow: Vec<Peak> = local_maxima(&x)
                .into_iter()
                .map(|p| prominence(&x, p))
                .collect();
            assert_eq!(fast.len(), slow.len(), "case {case}: {x:?}");
            for (f, s) in fast.iter().zip(&slow) {
                assert_eq!(f.index, s.index, "case {case}");
                assert_eq!(f.left_base, s.left_base, "case {case}: {x:?}");
                assert_eq!(f.right_base, s.right_base, "case {case}: {x:?}");
                assert_eq!(
                    f.prominence.to_bits(),
                    s.prominence.to_bits(),
                    "case {case}"
                );
            }
        }
    }

    #[test]
    fn a_noisy_million_samples_in_linear_time() {
        // A hump with a local maximum every other sample: one scan per peak would take about
        // 1e11 steps here.
        let n = 1_000_000;
        let x: Vec<f64> = (0..n)
            .map(|k| {
                let u = k as f64 / n as f64;
                (std::f64::consts::PI * u).sin() + if k % 2 == 0 { 1e-5 } else { 0.0 }
            })
            .collect();
        let p = find_peaks(&x);
        assert!(p.len() > n / 3);
        let top = p.iter().fold(0.0_f64, |m, p| m.max(p.prominence));
        assert!(top > 0.99, "{top}");
    }

    #[test]
    fn flat_tops_take_the_middle() {
        let x = [0.0, 2.0, 2.0, 2.0, 2.0, 0.0, 1.0, 1.0, 0.0];
        let p = local_maxima(&x);
        assert_eq!(p, vec![2, 6]);
    }
}
