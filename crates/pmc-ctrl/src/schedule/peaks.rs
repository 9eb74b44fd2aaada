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

/// Prominence and bases of the peak at `peak` (scipy's `_peak_prominences`, whole signal).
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

/// All peaks with their prominences.
pub fn find_peaks(x: &[f64]) -> Vec<Peak> {
    local_maxima(x)
        .into_iter()
        .map(|p| prominence(x, p))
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

    #[test]
    fn flat_tops_take_the_middle() {
        let x = [0.0, 2.0, 2.0, 2.0, 2.0, 0.0, 1.0, 1.0, 0.0];
        let p = local_maxima(&x);
        assert_eq!(p, vec![2, 6]);
    }
}
