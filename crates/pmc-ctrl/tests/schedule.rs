//! Integration tests of velocity scheduling (`pmc_ctrl::schedule`, `docs/theory.md`, *Time scaling*,
//! paper section 4) on the default robot's Adept cycle at 1 Hz and 3 Hz (1001 samples):
//! - every method keeps the cycle time (1e-12) and the poses (bitwise);
//! - `optimal` is never worse than `none`, `table1`, `auto`, `optimized` in the largest
//!   peak-torque ratio on the same samples (up to a measured grid tolerance), its after-effort
//!   equals its reported bound, and `optimized` is no worse than the `auto` it starts from;
//! - the optimal re-timing cross-checked independently: its trajectory is a re-timing of the
//!   path (differences of its samples), full inverse dynamics on `after.joint` and on motor
//!   angles differenced over its clock give its bound, and random small monotone perturbations
//!   of its clock (same total time) never lower the peak ratio by more than the grid tolerance;
//! - critical points on synthetic curves (sums of Gaussians on a baseline): peak times, spans at
//!   the RMS level, the fraction and RMS filters, merging of coincident peaks across motors;
//! - `auto_regions` follows its documented rule; `max_frequency` with `none` equals
//!   `pmc_dyn::adept_frequency_limit`; invalid settings are named.

use std::sync::OnceLock;

use pmc_ctrl::schedule::optimal::REFINE_TOLERANCE;
use pmc_ctrl::schedule::{
    auto_regions, critical_points, evaluate, max_frequency, schedule, CriticalPoint, Method,
    Retiming, Schedule, ScheduleError, ScheduleSettings, Signal, DEFAULT_MIN_PROMINENCE,
};
use pmc_dyn::{adept_frequency_limit, torque_trajectory, Dynamics};
use pmc_kin::timescale::ScalingError;
use pmc_kin::{AdeptCycle, CartesianTrajectory, Joints, Motor, PmcParams, Pose};

// ------------------------------------------------------------------------------------ helpers

/// SplitMix64: a small seeded generator for reproducible perturbations.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

struct Robot {
    dynamics: Dynamics,
    motor: Motor,
}

fn robot() -> &'static Robot {
    static R: OnceLock<Robot> = OnceLock::new();
    R.get_or_init(|| {
        let p = PmcParams::default();
        Robot {
            dynamics: Dynamics::new(&p),
            motor: p.motor.clone(),
        }
    })
}

const METHODS: [Method; 5] = [
    Method::None,
    Method::Table1,
    Method::Auto,
    Method::Optimized,
    Method::Optimal,
];
const SAMPLES: usize = 1001;

fn settings(method: Method) -> ScheduleSettings {
    ScheduleSettings {
        method,
        ..ScheduleSettings::default()
    }
}

/// All five schedules of the Adept cycle at `f` (1 or 3 Hz), computed once.
fn schedules(f: f64) -> &'static [Schedule; 5] {
    static ONE: OnceLock<[Schedule; 5]> = OnceLock::new();
    static THREE: OnceLock<[Schedule; 5]> = OnceLock::new();
    let cell = if f == 1.0 {
        &ONE
    } else if f == 3.0 {
        &THREE
    } else {
        panic!("f = {f}")
    };
    cell.get_or_init(|| {
        let r = robot();
        let traj = AdeptCycle::at_frequency(f).sample(SAMPLES).unwrap();
        METHODS.map(|m| {
            schedule(&r.dynamics, &r.motor, &traj, &settings(m))
                .unwrap_or_else(|e| panic!("{m} at {f} Hz: {e}"))
        })
    })
}

/// The largest `|tau_m| / tau_peak` over the samples and motors, from the torques themselves.
fn peak_ratio(torque: &[Joints], motor: &Motor) -> f64 {
    torque.iter().fold(0.0_f64, |m, v| m.max(v.amax())) / motor.peak_torque
}

/// Grid tolerance (relative) on the peak-torque ratio of the optimal re-timing, whose `s_ddot`
/// is discrete (`u_k` constant over each step of the 1001-sample grid) where the Gaussian
/// schedules' is exact: O(grid step). Measured on the Adept cycle at 1 and 3 Hz: `optimal`
/// leads every other method by 18 % and more (no tolerance needed); the torques at the step
/// midpoints away from the rest points exceed the bound by 2.7e-4 (1 Hz) and 7.5e-4 (3 Hz);
/// the torques from differences of its samples stay below it; no random perturbation of its
/// clock lowered its peak (best +1.1e-3).
const GRID_TOL: f64 = 2e-3;

// --------------------------------------------------------------------------- all the methods

#[test]
fn every_method_keeps_cycle_time_and_poses() {
    for f in [1.0, 3.0] {
        let period = 1.0 / f;
        let cycle = AdeptCycle::at_frequency(f);
        let traj = cycle.sample(SAMPLES).unwrap();
        let rate = ScheduleSettings::default().sample_rate;
        for s in schedules(f) {
            let after = &s.after.cartesian;
            assert_eq!(s.cycle_time(), traj.duration());
            assert_eq!(after.t()[0], 0.0, "{}", s.method);
            assert_eq!(s.scheduled_cycle_time(), period, "{} at {f} Hz", s.method);
            // As run: uniform at the controller's rate, before and after at the same instants.
            let n = after.len();
            assert_eq!(n, (period * rate * (1.0 - 1e-12)).ceil() as usize + 1);
            assert_eq!(s.before.cartesian.t(), after.t());
            let h = period / (n - 1) as f64;
            assert!(after
                .t()
                .windows(2)
                .all(|w| (w[1] - w[0] - h).abs() < 1e-12));
            // Poses on the path: the original cycle at the original time of each sample.
            assert_eq!(s.t_original.len(), n);
            assert_eq!(s.c_t.len(), n);
            for k in (0..n).step_by(7) {
                let (x, _, _) = cycle.pose(s.t_original[k]);
                assert!((after.x()[k] - x).amax() < 1e-9, "{} sample {k}", s.method);
            }
            assert!(s.c_t.iter().all(|&c| c > 0.0 && c.is_finite()));
            // C_t is dt/dtau: the original clock advances by the trapezoid of 1/C_t.
            let e = (0..n - 1)
                .map(|k| {
                    let dtau = s.t_original[k + 1] - s.t_original[k];
                    let trapezoid = 0.5 * h * (1.0 / s.c_t[k] + 1.0 / s.c_t[k + 1]);
                    (dtau / trapezoid - 1.0).abs()
                })
                .fold(0.0, f64::max);
            // The optimal's path speed falls tenfold within a few samples after the rest points
            // (constant path acceleration over grid steps shorter than a sample): there, check
            // the clock at its knots instead.
            match &s.retiming {
                Retiming::Gaussian(_) => {
                    assert!(e < 1e-3, "{}: C_t vs the clock {e:.2e}", s.method)
                }
                Retiming::Spline(_) => unreachable!("no smooth schedule here"),
                Retiming::Profile(p) => {
                    for (sk, sigma) in p.knots().iter().zip(p.knot_times()) {
                        let c = s.retiming.original_time(sigma * period);
                        assert!((c.tau - sk * period).abs() < 1e-12 * period);
                    }
                }
            }
            // The effort is what the torques say.
            assert_eq!(
                s.after.effort.peak_torque_ratio,
                peak_ratio(&s.after.torque, &robot().motor)
            );
            match s.method {
                Method::None => {
                    assert_eq!(s.after, s.before);
                    assert!(
                        s.c_t.iter().all(|&c| c == 1.0)
                            && s.regions.is_empty()
                            && s.optimal_bound.is_none()
                    );
                }
                Method::Table1 => assert_eq!(s.regions, pmc_kin::timescale::table1_regions(period)),
                Method::Optimal => assert!(s.regions.is_empty() && s.optimal_bound.is_some()),
                _ => assert!(!s.regions.is_empty() && s.optimal_bound.is_none()),
            }
        }
    }
}

#[test]
fn optimal_is_never_worse() {
    let motor = &robot().motor;
    for f in [1.0, 3.0] {
        let s = schedules(f);
        let ratios: Vec<f64> = s
            .iter()
            .map(|s| peak_ratio(&s.after.torque, motor))
            .collect();
        let opt = ratios[4];
        let margin = ratios[..4]
            .iter()
            .map(|r| r - opt)
            .fold(f64::INFINITY, f64::min);
        eprintln!("{f} Hz peak ratios none {:.5} table1 {:.5} auto {:.5} optimized {:.5} optimal {:.5}; smallest lead {margin:.2e}", ratios[0], ratios[1], ratios[2], ratios[3], ratios[4]);
        eprintln!(
            "{f} Hz speed ratios {:?}",
            s.iter()
                .map(|s| s.after.effort.speed_ratio)
                .collect::<Vec<_>>()
        );
        for (m, r) in METHODS.iter().zip(&ratios).take(4) {
            assert!(
                opt <= r * (1.0 + GRID_TOL),
                "{f} Hz: optimal {opt} worse than {m} {r}"
            );
        }
        // It does cut the peaks, and more than the Gaussian schedules.
        assert!(
            opt < 0.9 * ratios[0],
            "{f} Hz: optimal {opt} vs none {}",
            ratios[0]
        );
        // Optimized starts from auto: never worse.
        assert!(
            ratios[3] <= ratios[2] * (1.0 + 1e-12),
            "{f} Hz: optimized {} vs auto {}",
            ratios[3],
            ratios[2]
        );
        // And within the motors' speed.
        assert!(
            s[4].after.effort.speed_ratio <= 1.0 + 1e-9,
            "{}",
            s[4].after.effort.speed_ratio
        );
    }
}

#[test]
fn optimal_effort_equals_its_bound() {
    let r = robot();
    for f in [1.0, 3.0] {
        let s = &schedules(f)[4];
        let bound = s.optimal_bound.unwrap();
        let effort = s.after.effort.peak_torque_ratio;
        // Independently: full inverse dynamics on the after-joint trajectory.
        let tau: Vec<Joints> = torque_trajectory(&r.dynamics, &s.after.joint)
            .unwrap()
            .iter()
            .map(|b| b.total)
            .collect();
        let full = peak_ratio(&tau, &r.motor);
        eprintln!("{f} Hz: bound {bound:.8}, effort {effort:.8}, full inverse dynamics {full:.8}, rel {:.2e}", (full - bound).abs() / bound);
        assert!((full - effort).abs() <= 1e-12 * bound);
        // As run (10 kHz, between the grid points too) the realising motion stays within the
        // refinement tolerance of its grid bound, and the bound is reached.
        assert!(
            full <= bound * (1.0 + 2.0 * REFINE_TOLERANCE) && full >= bound * (1.0 - 1e-3),
            "{f} Hz: {full} vs bound {bound}"
        );
    }
}

/// Second-order central differences at the interior samples of a uniform grid of step `h`.
fn central<V>(h: f64, y: &[V]) -> Vec<V>
where
    V: Copy + std::ops::Sub<Output = V> + std::ops::Mul<f64, Output = V>,
{
    (1..y.len() - 1)
        .map(|k| (y[k + 1] - y[k - 1]) * (0.5 / h))
        .collect()
}

/// The optimal motion as run checked from its samples alone: it is a re-timing of the path
/// (velocities are the differences of its poses), and the torques from motor angles by inverse
/// kinematics of the poses, differenced twice over the 10 kHz clock, reach its bound and stay
/// within it (the differences smooth the steps of its piecewise-constant path acceleration).
#[test]
fn optimal_is_a_retiming_of_the_path_checked_from_its_samples() {
    let r = robot();
    let kin = &r.dynamics.bodies.kin;
    for f in [1.0, 3.0] {
        let s = &schedules(f)[4];
        let bound = s.optimal_bound.unwrap();
        let c = &s.after.cartesian;
        let n = c.len();
        let h = c.t()[1];
        let scale = |v: &[Pose]| v.iter().fold(0.0_f64, |m, p| m.max(p.amax()));
        let dv = central(h, c.x());
        let ev = (1..n - 1)
            .map(|k| (dv[k - 1] - c.xd()[k]).amax())
            .fold(0.0, f64::max)
            / scale(c.xd());
        let psi: Vec<Joints> = c.x().iter().map(|x| kin.inverse(x).unwrap()).collect();
        let psi_d = central(h, &psi);
        let psi_dd = central(h, &psi_d);
        let fd = (0..psi_dd.len())
            .map(|k| {
                r.dynamics
                    .inverse_dynamics(&psi[k + 2], &psi_d[k + 1], &psi_dd[k])
                    .unwrap()
                    .total
                    .amax()
            })
            .fold(0.0_f64, f64::max)
            / r.motor.peak_torque;
        eprintln!(
            "{f} Hz: optimal as run vs differences of its samples: velocity {ev:.2e}; \
             differenced torque over the bound {:+.2e}",
            fd / bound - 1.0
        );
        assert!(ev < 1e-3, "{f} Hz: velocity {ev:.2e}");
        assert!(
            (fd / bound - 1.0).abs() < 1e-2,
            "{f} Hz: differenced torque {fd} vs {bound}"
        );
    }
}

/// The optimal trajectory re-timed by a smooth monotone clock `t'' = g(t')` with `g(0) = 0`,
/// `g(T) = T`: `g(t) = t + sum_j a_j sin(2 pi j t / T)`, scaled so that `max |g' - 1| = delta`.
fn perturbed(c: &CartesianTrajectory, rng: &mut Rng, delta: f64) -> CartesianTrajectory {
    let period = c.duration();
    let a: Vec<f64> = (1..=6).map(|_| rng.uniform()).collect();
    let w = |j: usize| 2.0 * std::f64::consts::PI * j as f64 / period;
    let slope = |t: f64| {
        a.iter()
            .enumerate()
            .map(|(i, a)| a * w(i + 1) * (w(i + 1) * t).cos())
            .sum::<f64>()
    };
    let peak = (0..=4000)
        .map(|k| slope(period * k as f64 / 4000.0).abs())
        .fold(0.0, f64::max);
    let eps = delta / peak;
    let g = |t: f64| {
        t + eps
            * a.iter()
                .enumerate()
                .map(|(i, a)| a * (w(i + 1) * t).sin())
                .sum::<f64>()
    };
    let gd = |t: f64| 1.0 + eps * slope(t);
    let gdd = |t: f64| {
        -eps * a
            .iter()
            .enumerate()
            .map(|(i, a)| a * w(i + 1) * w(i + 1) * (w(i + 1) * t).sin())
            .sum::<f64>()
    };
    let n = c.len();
    let mut t: Vec<f64> = c.t().iter().map(|&t| g(t)).collect();
    t[0] = 0.0;
    t[n - 1] = period;
    let (mut xd, mut xdd) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let tk = c.t()[k];
        let (d1, d2) = (gd(tk), gdd(tk));
        xd.push(c.xd()[k] / d1);
        xdd.push(c.xdd()[k] / (d1 * d1) - c.xd()[k] * (d2 / (d1 * d1 * d1)));
    }
    CartesianTrajectory::new(t, c.x().to_vec(), xd, xdd).unwrap()
}

/// The best relative change of the peak-torque ratio over 100 random perturbations of the
/// schedule's clock (25 each of `max |g' - 1|` = 1e-3, 3e-3, 1e-2, 3e-2) within the motors'
/// speed, and how many were within it.
fn best_perturbation(s: &Schedule, rng: &mut Rng) -> (f64, usize) {
    let r = robot();
    let base = s.after.effort.peak_torque_ratio;
    let (mut best, mut tried) = (f64::INFINITY, 0);
    for delta in [1e-3, 3e-3, 1e-2, 3e-2] {
        for _ in 0..25 {
            let p = perturbed(&s.after.cartesian, rng, delta);
            assert_eq!(p.duration(), s.scheduled_cycle_time());
            let ev = evaluate(&r.dynamics, &r.motor, p).unwrap();
            if ev.effort.speed_ratio > 1.0 {
                continue; // the optimal is optimal within the speed limit only
            }
            tried += 1;
            best = best.min(ev.effort.peak_torque_ratio / base - 1.0);
        }
    }
    (best, tried)
}

#[test]
fn no_nearby_clock_beats_the_optimal() {
    let mut rng = Rng(0xC10C);
    for f in [1.0, 3.0] {
        let (best, tried) = best_perturbation(&schedules(f)[4], &mut rng);
        // The test has teeth: the same perturbations do improve the unscheduled cycle.
        let (none, _) = best_perturbation(&schedules(f)[0], &mut rng);
        eprintln!("{f} Hz: {tried} perturbed clocks, best relative change of the peak ratio {best:+.2e} (of none: {none:+.2e})");
        assert!(tried >= 50);
        assert!(
            best > -GRID_TOL,
            "{f} Hz: a perturbed clock lowers the peak ratio by {best:.2e}"
        );
        assert!(
            none < -GRID_TOL,
            "{f} Hz: no perturbation improves none: {none:.2e}"
        );
    }
}

// --------------------------------------------------------------------------- critical points

/// `t` on [0, 1] (2001 samples) and four curves: `baseline + sum h exp(-(t - c)^2 / (2 s^2))`.
fn synthetic(bumps: [&[(f64, f64, f64)]; 4], baseline: f64) -> (Vec<f64>, [Vec<f64>; 4]) {
    let t: Vec<f64> = (0..=2000).map(|k| k as f64 / 2000.0).collect();
    let curves = bumps.map(|b| {
        t.iter()
            .map(|&t| {
                baseline
                    + b.iter()
                        .map(|&(c, h, s)| h * (-(t - c) * (t - c) / (2.0 * s * s)).exp())
                        .sum::<f64>()
            })
            .collect()
    });
    (t, curves)
}

/// Trapezoidal RMS over the samples.
fn rms(t: &[f64], x: &[f64]) -> f64 {
    let acc: f64 = (1..t.len())
        .map(|k| 0.5 * (x[k] * x[k] + x[k - 1] * x[k - 1]) * (t[k] - t[k - 1]))
        .sum();
    (acc / (t[t.len() - 1] - t[0])).sqrt()
}

/// The analytic span at `level` of an isolated bump `(c, h, s)` on `baseline`.
fn span(c: f64, h: f64, s: f64, baseline: f64, level: f64) -> [f64; 2] {
    let w = s * (2.0 * (h / (level - baseline)).ln()).sqrt();
    [c - w, c + w]
}

#[test]
fn critical_points_on_synthetic_curves() {
    let b = 0.5;
    let m0: &[(f64, f64, f64)] = &[(0.2, 4.0, 0.02), (0.6, 1.5, 0.02)];
    let m1: &[(f64, f64, f64)] = &[(0.2025, 3.2, 0.025), (0.85, 1.5, 0.06)];
    let m2: &[(f64, f64, f64)] = &[(0.4, 3.9, 0.02), (0.9, 0.1, 0.02)];
    let m3: &[(f64, f64, f64)] = &[(0.6, 3.8, 0.02)];
    let (t, curves) = synthetic([m0, m1, m2, m3], b);
    let r: Vec<f64> = curves.iter().map(|x| rms(&t, x)).collect();
    // The data is unambiguous: m0's 0.2 peak is the higher both absolutely and over its RMS.
    assert!((b + 4.0) / r[0] > (b + 3.2) / r[1]);
    // m2's 0.9 bump stands below m2's RMS; m0's 0.6 and m1's 0.85 peaks below 80 % of the top.
    assert!(b + 0.1 < r[2] && b + 1.5 < 0.8 * (b + 4.0) && b + 3.2 > 0.8 * (b + 4.0));
    let p = critical_points(&t, &curves, 0.8, DEFAULT_MIN_PROMINENCE);
    let got: Vec<(f64, usize)> = p.iter().map(|p| (p.t, p.motor)).collect();
    assert_eq!(got, vec![(0.2, 0), (0.4, 2), (0.6, 3)], "{p:#?}");
    // Heights, RMS, spans at the RMS level; the merged one spans both motors' spans.
    let check = |p: &CriticalPoint, h: f64, rms: f64, span: [f64; 2]| {
        assert!((p.height - h).abs() < 1e-12, "{p:?}");
        assert!((p.rms - rms).abs() < 1e-12, "{p:?} vs {rms}");
        assert!(
            (p.span[0] - span[0]).abs() < 1e-5 && (p.span[1] - span[1]).abs() < 1e-5,
            "{p:?} vs {span:?}"
        );
        assert!(p.prominence > 0.0 && p.prominence <= p.height);
    };
    let s0 = span(0.2, 4.0, 0.02, b, r[0]);
    let s1 = span(0.2025, 3.2, 0.025, b, r[1]);
    check(&p[0], b + 4.0, r[0], [s0[0].min(s1[0]), s0[1].max(s1[1])]);
    assert!(s1[1] > s0[1], "the merged span is wider than motor 0's own");
    check(&p[1], b + 3.9, r[2], span(0.4, 3.9, 0.02, b, r[2]));
    check(&p[2], b + 3.8, r[3], span(0.6, 3.8, 0.02, b, r[3]));
    // Fraction 0: every peak above its motor's RMS (m2's small bump still not); m0's 0.6 and
    // m3's 0.6 coincide and merge into m3's (higher over its RMS).
    let p = critical_points(&t, &curves, 0.0, DEFAULT_MIN_PROMINENCE);
    let got: Vec<(f64, usize)> = p.iter().map(|p| (p.t, p.motor)).collect();
    assert_eq!(got, vec![(0.2, 0), (0.4, 2), (0.6, 3), (0.85, 1)], "{p:#?}");
    // Fraction 1: only the top one.
    assert_eq!(
        critical_points(&t, &curves, 1.0, DEFAULT_MIN_PROMINENCE).len(),
        1
    );
}

#[test]
fn coincident_means_closer_than_half_the_smaller_span() {
    let b = 0.2;
    let (s, h) = (0.02, 3.0);
    let zero: &[(f64, f64, f64)] = &[];
    // Half-span of one bump alone at its own RMS level.
    let (t, alone) = synthetic([&[(0.5, h, s)], zero, zero, zero], b);
    let p = critical_points(&t, &alone, 0.5, DEFAULT_MIN_PROMINENCE);
    assert_eq!(p.len(), 1);
    let half = 0.5 * (p[0].span[1] - p[0].span[0]);
    for (factor, merged) in [(0.8, true), (1.2, false)] {
        let d = (factor * half * 2000.0).round() / 2000.0; // on the grid
        let (t, curves) = synthetic([&[(0.5, h, s)], &[(0.5 + d, 0.9 * h, s)], zero, zero], b);
        let p = critical_points(&t, &curves, 0.5, DEFAULT_MIN_PROMINENCE);
        let half_min = p
            .iter()
            .map(|p| 0.5 * (p.span[1] - p.span[0]))
            .fold(f64::INFINITY, f64::min);
        if merged {
            assert_eq!(p.len(), 1, "d = {d}, half = {half}: {p:#?}");
            assert_eq!((p[0].t, p[0].motor), (0.5, 0));
        } else {
            assert_eq!(p.len(), 2, "d = {d}, half = {half}: {p:#?}");
            assert!(d >= half_min, "d = {d} vs {half_min}");
        }
    }
}

#[test]
fn auto_regions_follow_the_rule() {
    let b = 0.5;
    let (t, curves) = synthetic(
        [
            &[(0.2, 4.0, 0.02)],
            &[(0.4, 3.9, 0.03)],
            &[(0.7, 3.0, 0.05)],
            &[],
        ],
        b,
    );
    let p = critical_points(&t, &curves, 0.5, DEFAULT_MIN_PROMINENCE);
    assert_eq!(p.len(), 3);
    for (gain, width) in [(1.5, 1.5), (1.0, 0.7), (0.0, 2.0)] {
        let regions = auto_regions(&p, gain, width);
        assert_eq!(regions.len(), p.len());
        for (r, c) in regions.iter().zip(&p) {
            assert_eq!(r.t_i, c.t);
            assert!((r.a_i - gain * ((c.height / c.rms).sqrt() - 1.0)).abs() < 1e-15);
            assert!((r.b_i - width * (c.span[1] - c.span[0])).abs() < 1e-15);
        }
    }
    // In `schedule`: the regions of `auto` are the rule applied to the critical points of the
    // original torques, and those are `critical_points` of |tau|.
    for f in [1.0, 3.0] {
        let s = &schedules(f)[2];
        let d = ScheduleSettings::default();
        let r = robot();
        let traj = AdeptCycle::at_frequency(f).sample(SAMPLES).unwrap();
        let input = evaluate(&r.dynamics, &r.motor, traj.clone()).unwrap();
        let curves: [Vec<f64>; 4] =
            std::array::from_fn(|m| input.torque.iter().map(|v| v[m].abs()).collect());
        assert_eq!(
            s.critical_points,
            critical_points(traj.t(), &curves, d.critical_fraction, d.min_prominence)
        );
        assert_eq!(
            s.regions,
            auto_regions(&s.critical_points, d.auto_gain, d.auto_width)
        );
        assert!(!s.critical_points.is_empty());
        eprintln!(
            "{f} Hz: {} critical points at {:?}",
            s.critical_points.len(),
            s.critical_points.iter().map(|c| c.t).collect::<Vec<_>>()
        );
    }
}

#[test]
fn acceleration_signal_uses_motor_accelerations() {
    let r = robot();
    let traj = AdeptCycle::at_frequency(1.0).sample(SAMPLES).unwrap();
    let s = schedule(
        &r.dynamics,
        &r.motor,
        &traj,
        &ScheduleSettings {
            signal: Signal::Acceleration,
            ..settings(Method::Auto)
        },
    )
    .unwrap();
    let input = evaluate(&r.dynamics, &r.motor, traj.clone()).unwrap();
    let curves: [Vec<f64>; 4] =
        std::array::from_fn(|m| input.joint.psi_dd().iter().map(|v| v[m].abs()).collect());
    assert_eq!(
        s.critical_points,
        critical_points(traj.t(), &curves, 0.8, DEFAULT_MIN_PROMINENCE)
    );
}

/// The Adept cycle at 1 Hz sampled at `n` points, as a positions-only CSV written with `digits`
/// significant digits gives it: poses rounded so, derivatives from the spline.
fn positions_only(n: usize, digits: usize) -> CartesianTrajectory {
    let exact = AdeptCycle::at_frequency(1.0).sample(n).unwrap();
    let round = |v: f64| -> f64 { format!("{v:.*e}", digits - 1).parse().unwrap() };
    let x = exact.x().iter().map(|p| p.map(round)).collect();
    CartesianTrajectory::from_positions(exact.t().to_vec(), x).unwrap()
}

fn torque_curves(traj: &CartesianTrajectory) -> [Vec<f64>; 4] {
    let r = robot();
    let input = evaluate(&r.dynamics, &r.motor, traj.clone()).unwrap();
    std::array::from_fn(|m| input.torque.iter().map(|v| v[m].abs()).collect())
}

/// Critical points agree to `dt` (s) in time and `rel` in height and span.
fn assert_same_points(a: &[CriticalPoint], b: &[CriticalPoint], dt: f64, rel: f64, what: &str) {
    let times = |p: &[CriticalPoint]| p.iter().map(|c| c.t).collect::<Vec<_>>();
    assert_eq!(a.len(), b.len(), "{what}: {:?} vs {:?}", times(a), times(b));
    for (p, q) in a.iter().zip(b) {
        assert_eq!(p.motor, q.motor, "{what}: {p:?} vs {q:?}");
        assert!((p.t - q.t).abs() <= dt, "{what}: {p:?} vs {q:?}");
        assert!(
            (p.height / q.height - 1.0).abs() <= rel,
            "{what}: {p:?} vs {q:?}"
        );
        let (wp, wq) = (p.span[1] - p.span[0], q.span[1] - q.span[0]);
        assert!((wp / wq - 1.0).abs() <= rel, "{what}: {p:?} vs {q:?}");
    }
}

/// A finer sampling of the same motion gives the same critical points and regions: the Adept
/// cycle at 1 Hz at 1001 samples; at 100,001 (analytic derivatives); the same with 0 or 1e-6 N m
/// at random added to every torque sample; and as a positions-only CSV written with 15
/// significant digits at 100,001 samples (derivatives from the spline: 2e-6 N m of torque
/// noise). Without the prominence floor the noisy curves have hundreds of
/// peaks, some of them "critical" where a torque is nearly flat (0.13 s), and `auto` on the CSV
/// raises the peak torque; with the floor every variant finds the four points of the coarse
/// cycle, `auto` the same regions, and it cuts the peak torque as much.
#[test]
fn critical_points_do_not_depend_on_the_sampling() {
    let r = robot();
    let d = ScheduleSettings::default();
    let points = |t: &[f64], curves: &[Vec<f64>; 4], floor: f64| {
        critical_points(t, curves, d.critical_fraction, floor)
    };
    let coarse = AdeptCycle::at_frequency(1.0).sample(SAMPLES).unwrap();
    let reference = points(coarse.t(), &torque_curves(&coarse), d.min_prominence);
    assert_eq!(reference.len(), 4, "{reference:#?}");
    // The floor changes nothing on the coarse cycle.
    assert_eq!(reference, points(coarse.t(), &torque_curves(&coarse), 0.0));
    let fine = AdeptCycle::at_frequency(1.0).sample(100_001).unwrap();
    let curves = torque_curves(&fine);
    // Sample times differ by up to half a coarse step (the peak is a sample of each grid).
    let (dt, rel) = (0.5e-3, 2e-3);
    assert_same_points(
        &reference,
        &points(fine.t(), &curves, d.min_prominence),
        dt,
        rel,
        "100,001 samples",
    );
    let mut rng = Rng(11);
    let noisy: [Vec<f64>; 4] = std::array::from_fn(|m| {
        curves[m]
            .iter()
            .map(|v| v + 1e-6 * rng.uniform().signum().max(0.0))
            .collect()
    });
    let all_peaks = pmc_ctrl::schedule::peaks::find_peaks(&noisy[0]).len();
    assert!(all_peaks > 300, "{all_peaks} peaks in the noise");
    // Without the floor, noise peaks on a nearly flat stretch at 0.13 s become critical.
    assert!(points(fine.t(), &noisy, 0.0).len() > reference.len());
    assert_same_points(
        &reference,
        &points(fine.t(), &noisy, d.min_prominence),
        dt,
        rel,
        "100,001 samples, 1e-6 N m noise",
    );
    let csv = positions_only(100_001, 15);
    let csv_curves = torque_curves(&csv);
    let noise = (0..4)
        .map(|m| {
            csv_curves[m]
                .iter()
                .zip(&curves[m])
                .fold(0.0_f64, |e, (a, b)| e.max((a - b).abs()))
        })
        .fold(0.0_f64, f64::max);
    eprintln!("positions-only, 100,001 samples: torque noise up to {noise:.2e} N m");
    // Without the floor: two narrow "critical points" in the noise at 0.13 s, and `auto` on
    // them raises the peak torque instead of cutting it (asserted below).
    assert!(points(csv.t(), &csv_curves, 0.0).len() > reference.len());
    let unfloored = ScheduleSettings {
        min_prominence: 0.0,
        ..settings(Method::Auto)
    };
    let s = schedule(&r.dynamics, &r.motor, &csv, &unfloored).unwrap();
    assert!(
        s.peak_torque_reduction().unwrap() < 0.0,
        "{}",
        s.peak_torque_reduction().unwrap()
    );
    assert_same_points(
        &reference,
        &points(csv.t(), &csv_curves, d.min_prominence),
        dt,
        rel,
        "positions only, 100,001 samples",
    );
    // `auto` on each: the same regions, to the tolerances, and the same cut.
    let auto = settings(Method::Auto);
    let coarse_auto = &schedules(1.0)[2];
    for (what, traj) in [("100,001 samples", &fine), ("positions only", &csv)] {
        let s = schedule(&r.dynamics, &r.motor, traj, &auto).unwrap();
        assert_eq!(s.regions.len(), coarse_auto.regions.len(), "{what}");
        for (a, b) in s.regions.iter().zip(&coarse_auto.regions) {
            assert!((a.t_i - b.t_i).abs() <= dt, "{what}: {a:?} vs {b:?}");
            assert!((a.a_i / b.a_i - 1.0).abs() <= rel, "{what}: {a:?} vs {b:?}");
            assert!((a.b_i / b.b_i - 1.0).abs() <= rel, "{what}: {a:?} vs {b:?}");
        }
        let (cut, coarse_cut) = (
            s.peak_torque_reduction().unwrap(),
            coarse_auto.peak_torque_reduction().unwrap(),
        );
        eprintln!("{what}: auto cuts the peak torque by {cut:.4} (1001 samples: {coarse_cut:.4})");
        assert!(
            cut > 0.0 && (cut - coarse_cut).abs() < 2e-3,
            "{what}: {cut} vs {coarse_cut}"
        );
    }
}

// --------------------------------------------------------------------------- frequency, errors

#[test]
fn max_frequency_of_none_is_the_dynamics_limit() {
    let r = robot();
    let template = AdeptCycle::default();
    let tol = 1e-3;
    let f = max_frequency(
        &r.dynamics,
        &r.motor,
        &template,
        SAMPLES,
        &settings(Method::None),
        20.0,
        tol,
    )
    .unwrap()
    .unwrap();
    let lim = adept_frequency_limit(&r.dynamics, &r.motor, &template, SAMPLES, 20.0).unwrap();
    let want = lim
        .peak_torque_frequency
        .unwrap()
        .min(lim.speed_frequency.unwrap());
    eprintln!(
        "max_frequency(none) {f:.4} Hz; adept_frequency_limit torque {:?} speed {:?}",
        lim.peak_torque_frequency, lim.speed_frequency
    );
    assert!((f - want).abs() <= tol + 1e-12, "{f} vs {want}");
}

#[test]
fn bad_settings_are_named() {
    let r = robot();
    let traj = AdeptCycle::at_frequency(1.0).sample(201).unwrap();
    let bad = |s: ScheduleSettings| schedule(&r.dynamics, &r.motor, &traj, &s).unwrap_err();
    let base = settings(Method::Auto);
    for (s, key) in [
        (
            ScheduleSettings {
                auto_gain: -0.1,
                ..base.clone()
            },
            "auto_gain",
        ),
        (
            ScheduleSettings {
                auto_gain: f64::NAN,
                ..base.clone()
            },
            "auto_gain",
        ),
        (
            ScheduleSettings {
                auto_width: 0.0,
                ..base.clone()
            },
            "auto_width",
        ),
        (
            ScheduleSettings {
                auto_width: f64::INFINITY,
                ..base.clone()
            },
            "auto_width",
        ),
        (
            ScheduleSettings {
                critical_fraction: 1.5,
                ..base.clone()
            },
            "critical_fraction",
        ),
        (
            ScheduleSettings {
                critical_fraction: f64::NAN,
                ..base.clone()
            },
            "critical_fraction",
        ),
        (
            ScheduleSettings {
                min_prominence: -0.01,
                ..base.clone()
            },
            "min_prominence",
        ),
        (
            ScheduleSettings {
                min_prominence: f64::NAN,
                ..base.clone()
            },
            "min_prominence",
        ),
        (
            ScheduleSettings {
                bisection_iterations: 0,
                ..base.clone()
            },
            "bisection_iterations",
        ),
        (
            ScheduleSettings {
                bisection_iterations: 201,
                ..base.clone()
            },
            "bisection_iterations",
        ),
    ] {
        let e = bad(s);
        assert!(
            matches!(&e, ScheduleError::Invalid { key: k, .. } if *k == key),
            "{key}: {e}"
        );
        assert!(e.to_string().contains(key), "{e}");
    }
    // A bad Table 1 override: the region is named.
    let e = bad(ScheduleSettings {
        table1: Some(vec![[0.2, 0.5, 0.1], [0.5, 0.5, -0.1]]),
        ..settings(Method::Table1)
    });
    assert!(
        matches!(
            e,
            ScheduleError::Table1(ScalingError::Width { region: 1, .. })
        ),
        "{e}"
    );
    let e = bad(ScheduleSettings {
        table1: Some(vec![[0.5, -2.0, 0.1]]),
        ..settings(Method::Table1)
    });
    assert!(
        matches!(
            e,
            ScheduleError::Table1(ScalingError::NotPositive { region: 0, .. })
        ),
        "{e}"
    );
    assert!(e.to_string().starts_with("schedule.table1: "), "{e}");
    // A trajectory not starting at 0.
    let late = CartesianTrajectory::new(
        traj.t().iter().map(|t| t + 0.1).collect(),
        traj.x().to_vec(),
        traj.xd().to_vec(),
        traj.xdd().to_vec(),
    )
    .unwrap();
    for m in METHODS {
        let e = schedule(&r.dynamics, &r.motor, &late, &settings(m)).unwrap_err();
        assert!(
            matches!(e, ScheduleError::Scaling(ScalingError::Span { .. })),
            "{m}: {e}"
        );
    }
    // Method names.
    for m in METHODS {
        assert_eq!(m.to_string().parse::<Method>().unwrap(), m);
    }
    assert!("fastest".parse::<Method>().unwrap_err().contains("fastest"));
}

/// The `optimal` bound `lambda*` is the reference every method is judged against: no method's
/// peak torque as run (uniform at 10 kHz, exact chain rule) is below it, `smooth` included, with
/// its default rate bound and with none. The tolerance is the bound's own grid convergence:
/// `lambda*` is exact for piecewise-constant path accelerations on its 1001-sample grid, and
/// the unbounded `smooth` (1000 knots) comes within 0.3 % of it from either side
/// (`no_rate_bound_approaches_optimal` in tests/smooth.rs checks the convergence).
#[test]
fn optimal_bound_is_below_every_method_as_run() {
    const BOUND_TOL: f64 = 5e-3;
    let r = robot();
    for f in [1.0, 3.0] {
        let s = schedules(f);
        let bound = s[4].optimal_bound.expect("optimal bound");
        let traj = AdeptCycle::at_frequency(f).sample(SAMPLES).unwrap();
        let smooth = |torque_rate: bool| {
            let mut settings = settings(Method::Smooth);
            if !torque_rate {
                settings.smooth.relative_torque_rate_limit = None;
                settings.smooth.torque_rate_limit = None;
            }
            schedule(&r.dynamics, &r.motor, &traj, &settings).expect("smooth")
        };
        let (smooth_default, smooth_free) = (smooth(true), smooth(false));
        let as_run: Vec<(String, f64)> = s
            .iter()
            .chain([&smooth_default, &smooth_free])
            .zip(METHODS.iter().map(|m| m.to_string()).chain([
                "smooth (default rate bound)".to_string(),
                "smooth (no rate bound)".to_string(),
            ]))
            .map(|(s, name)| (name, s.after.effort.peak_torque_ratio))
            .collect();
        eprintln!("{f} Hz: optimal bound {bound:.5}; as run {as_run:?}");
        for (name, ratio) in &as_run {
            assert!(
                bound <= ratio * (1.0 + BOUND_TOL),
                "{f} Hz: the optimal bound {bound} is above {name}'s {ratio} as run"
            );
        }
        // The unbounded smooth schedule does come that close (the tolerance is not slack).
        let free = as_run[6].1;
        assert!((free / bound - 1.0).abs() < 0.02, "{free} vs {bound}");
    }
}

/// A horizontal circle of radius 80 mm about the workspace's axis at z = -0.5 m, `turns` of it
/// at constant speed in 1 s (positions only, 201 samples): closed for whole turns, so that its
/// derivatives come from the periodic spline and it moves through its seam.
fn circle(turns: f64) -> CartesianTrajectory {
    let n = 201;
    let (t, x): (Vec<f64>, Vec<Pose>) = (0..n)
        .map(|k| {
            let t = k as f64 / (n - 1) as f64;
            let a = std::f64::consts::TAU * turns * t;
            (t, Pose::new(0.08 * a.cos(), 0.08 * a.sin(), -0.5, 0.0))
        })
        .unzip();
    CartesianTrajectory::from_positions(t, x).expect("the circle")
}

/// A closed trajectory moving through its seam is a cycle for every method: `optimal`'s bound
/// keeps the path speed at the seam (`b_0 = b_N > 0`, not from rest), and lies at or below
/// every method as run, `smooth` (whose spline is periodic) included, which comes within 2 %
/// of it.
#[test]
fn a_closed_trajectory_moving_through_its_seam_is_a_cycle() {
    let r = robot();
    let traj = circle(1.0);
    assert!(traj.is_closed() && traj.xd()[0].amax() > 0.1);
    let optimal = schedule(&r.dynamics, &r.motor, &traj, &settings(Method::Optimal)).unwrap();
    let bound = optimal.optimal_bound.expect("the bound");
    let Retiming::Profile(profile) = &optimal.retiming else {
        panic!("optimal's re-timing is a profile");
    };
    let beta = profile.beta();
    let (b0, bn) = (beta[0], beta[beta.len() - 1]);
    let mut free = settings(Method::Smooth);
    free.smooth.relative_torque_rate_limit = None;
    let smooth = schedule(&r.dynamics, &r.motor, &traj, &free).unwrap();
    let as_run = |s: &Schedule| s.after.effort.peak_torque_ratio;
    let none = schedule(&r.dynamics, &r.motor, &traj, &settings(Method::None)).unwrap();
    eprintln!(
        "circle: optimal bound {bound:.5} (seam beta {b0:.4} / {bn:.4}), as run: optimal {:.5}, \
         smooth {:.5}, none {:.5}",
        as_run(&optimal),
        as_run(&smooth),
        as_run(&none)
    );
    assert!(b0 > 0.1 && (b0 / bn - 1.0).abs() < 1e-3, "{b0} {bn}");
    for (name, s) in [("optimal", &optimal), ("smooth", &smooth), ("none", &none)] {
        assert!(
            bound <= as_run(s) * (1.0 + 5e-3),
            "{name}: {} below {bound}",
            as_run(s)
        );
    }
    assert!(
        as_run(&smooth) <= bound * 1.02,
        "{} against {bound}",
        as_run(&smooth)
    );
}

/// A trajectory that moves at an end and does not close is neither a cycle nor a move from
/// rest to rest: every method refuses it, naming the rate at its start.
#[test]
fn an_open_trajectory_moving_at_its_ends_is_refused() {
    let r = robot();
    let traj = circle(0.5);
    assert!(!traj.is_closed());
    // The open positions-only spline rests at both ends: accepted.
    assert_eq!(traj.moving_open_end(), None);
    let moving = CartesianTrajectory::new(
        traj.t().to_vec(),
        traj.x().to_vec(),
        traj.t()
            .iter()
            .map(|_| Pose::new(0.0, 0.1, 0.0, 0.0))
            .collect(),
        vec![Pose::zeros(); traj.len()],
    )
    .unwrap();
    assert_eq!(moving.moving_open_end(), Some((0, 0.1)));
    for m in [Method::None, Method::Auto, Method::Optimal, Method::Smooth] {
        let e = schedule(&r.dynamics, &r.motor, &moving, &settings(m)).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, ScheduleError::Invalid { value, .. } if value == 0.1)
                && msg.contains("t = 0")
                && msg.contains("does not close"),
            "{m}: {msg}"
        );
    }
    assert!(schedule(&r.dynamics, &r.motor, &traj, &settings(Method::Smooth)).is_ok());
}
