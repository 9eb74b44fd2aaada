//! The critical points of a motion (the peaks of its motors' curves that stand above their RMS)
//! and the `auto` rule that puts a Gaussian region on each.

use serde::{Deserialize, Serialize};

use pmc_kin::timescale::GaussianRegion;
use pmc_kin::Joints;

use super::peaks::{find_peaks, time_at, width_at, Peak};
use super::Evaluated;

/// The curve whose peaks are the critical points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Signal {
    /// Motor torque magnitude `|tau_m|`.
    Torque,
    /// Motor acceleration magnitude `|psi_dd_m|` (the paper's choice).
    Acceleration,
}

/// Default prominence floor of a critical point, as a fraction of the peak-to-peak range of its
/// motor's curve ([`critical_points`]).
pub const DEFAULT_MIN_PROMINENCE: f64 = 0.01;

/// A critical point: a peak of one motor's curve, standing above that curve's RMS.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticalPoint {
    /// Time of the peak (s).
    pub t: f64,
    /// Motor (0-3); after merging, the one with the highest peak.
    pub motor: usize,
    /// Peak value (N m or rad/s^2).
    pub height: f64,
    /// The motor curve's RMS (same unit).
    pub rms: f64,
    /// Prominence (same unit).
    pub prominence: f64,
    /// Where the peak crosses the RMS level, left and right (s).
    pub span: [f64; 2],
}

/// The critical points of per-motor curves `curves[m][k]` at times `t`: peaks (scipy
/// `find_peaks` semantics) that are prominent, higher than the motor's RMS and at least
/// `fraction` of the highest prominent peak over all motors; widths at the RMS level (scipy
/// `peak_widths` semantics, bounded by the peak's bases). Peaks of different motors that
/// coincide (centres closer than half the smaller span) are merged into the highest.
///
/// Prominent: with `y_m` motor `m`'s curve and `P_k` the prominence of its peak `k` (its height
/// above the higher of the lowest points between it and the nearest higher samples either
/// side), `P_k >= min_prominence (max y_m - min y_m)`. The floor is relative to the curve's own
/// range, so it depends neither on the units nor on the sampling: a finer sampling of the same
/// motion finds the same peaks. Rounding does not: a positions-only CSV, differentiated through
/// the spline, has a local maximum of the torques every few samples where they are nearly flat
/// once the sampling is fine, each a "peak" of scipy's `find_peaks` with a prominence of the
/// noise's size, and each narrow enough to make a region with a steep `C_t`. With the default
/// 1 %, on the Adept cycle at 1 Hz the floor is 3e-3 N m, the spline's noise at 100,001 samples
/// 2e-6 N m, and the floor changes nothing at 1001 samples (`tests/schedule.rs`). A real peak
/// with noise on it keeps its prominence (that of its highest sample); `min_prominence = 0`
/// keeps every peak.
pub fn critical_points(
    t: &[f64],
    curves: &[Vec<f64>; 4],
    fraction: f64,
    min_prominence: f64,
) -> Vec<CriticalPoint> {
    let peaks = prominent_peaks(curves, min_prominence);
    let mut all = candidates(t, curves, &peaks, fraction);
    all.sort_by(|a, b| a.t.total_cmp(&b.t));
    merge_coincident(all)
}

/// Each curve's peaks whose prominence is at least `min_prominence` of the curve's range.
fn prominent_peaks(curves: &[Vec<f64>; 4], min_prominence: f64) -> Vec<Vec<Peak>> {
    curves
        .iter()
        .map(|c| {
            let (lo, hi) = c
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            let floor = min_prominence * (hi - lo);
            let mut p = find_peaks(c);
            p.retain(|p| p.prominence >= floor);
            p
        })
        .collect()
}

/// The critical points of every motor, motor by motor: its `peaks` above its curve's RMS and
/// at least `fraction` of the highest over all motors, with their spans at the RMS level.
fn candidates(
    t: &[f64],
    curves: &[Vec<f64>; 4],
    peaks: &[Vec<Peak>],
    fraction: f64,
) -> Vec<CriticalPoint> {
    let mut all = Vec::new();
    let top = peaks.iter().flatten().fold(0.0_f64, |m, p| m.max(p.height));
    for (motor, (x, peaks)) in curves.iter().zip(peaks).enumerate() {
        let xs: Vec<Joints> = x.iter().map(|&v| Joints::new(v, 0.0, 0.0, 0.0)).collect();
        let rms = pmc_dyn::torques::rms(t, &xs)[0];
        for &p in peaks {
            if p.height <= rms || p.height < fraction * top {
                continue;
            }
            let (l, r) = width_at(x, &p, rms);
            all.push(CriticalPoint {
                t: t[p.index],
                motor,
                height: p.height,
                rms,
                prominence: p.prominence,
                span: [time_at(t, l), time_at(t, r)],
            });
        }
    }
    all
}

/// Critical points sorted by time, those that coincide with the previous one (centres closer
/// than half the smaller span) merged into it: the union of the spans, the point of the higher
/// peak-to-RMS ratio.
fn merge_coincident(all: Vec<CriticalPoint>) -> Vec<CriticalPoint> {
    let mut merged: Vec<CriticalPoint> = Vec::new();
    for c in all {
        if let Some(last) = merged.last_mut() {
            let half = 0.5 * (c.span[1] - c.span[0]).min(last.span[1] - last.span[0]);
            if (c.t - last.t).abs() < half {
                let span = [last.span[0].min(c.span[0]), last.span[1].max(c.span[1])];
                if c.height / c.rms > last.height / last.rms {
                    *last = c;
                }
                last.span = span;
                continue;
            }
        }
        merged.push(c);
    }
    merged
}

/// The `auto` rule: one region per critical point, centred on it, with
/// `A_i = gain (sqrt(peak/RMS) - 1)` (slowing by `1 + A` cuts an inertial peak by about
/// `(1 + A)^2`, which brings it to the RMS level for gain 1, before the normalisation of eq. 2
/// speeds the rest up) and `B_i = width_factor w_i`, `w_i` the peak's width at the RMS level
/// (the paper's "width of the peak evaluated at the RMS value").
///
/// The defaults (`gain` 1.5, `width_factor` 1.5, critical points within 80 % of the highest peak)
/// were chosen on the default robot's Adept cycle at 1 Hz by a coarse scan
/// (gain 0.5-2.5, width 0.5-2.5, fraction 0.5/0.8); narrower regions (`width_factor` <= 1) make
/// the peaks worse: the steep flanks of `C_t` add `-x_dot C_t_dot / C_t^3` to the accelerations.
pub fn auto_regions(points: &[CriticalPoint], gain: f64, width_factor: f64) -> Vec<GaussianRegion> {
    points
        .iter()
        .map(|c| GaussianRegion {
            t_i: c.t,
            a_i: gain * ((c.height / c.rms).sqrt() - 1.0),
            b_i: width_factor * (c.span[1] - c.span[0]),
        })
        .collect()
}

/// Per motor, the magnitude of `signal` at every sample of `ev`: the curves whose peaks are the
/// critical points.
pub(super) fn curves(ev: &Evaluated, signal: Signal) -> [Vec<f64>; 4] {
    let src: &[Joints] = match signal {
        Signal::Torque => &ev.torque,
        Signal::Acceleration => ev.joint.psi_dd(),
    };
    std::array::from_fn(|m| src.iter().map(|v| v[m].abs()).collect())
}
