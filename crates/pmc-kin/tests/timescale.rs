//! Integration tests of the time scaling and retiming (`pmc_kin::timescale`, eq. 1-2 of the
//! paper, `docs/theory.md`, *Time scaling*):
//! - eq. (2): `int_0^T C_t = T` (closed form against Romberg, and `C_t` against eq. 2 written
//!   out here independently), for Table 1 and random region sets, periodic and not;
//! - the new clock `t'(t)`: monotone, `t'(0) = 0`, `t'(T) = T`, equal to Romberg of `C_t` on
//!   sub-intervals; `c_t_dot` against central differences of `c_t`;
//! - retiming the Adept cycle: same poses in the same order (bitwise), the cycle time kept,
//!   chain-rule velocities and accelerations against second-order non-uniform differences of
//!   the retimed samples (and the naive formula without the `C_t_dot` term fails the same check);
//! - periodicity across the wrap of a trajectory that is in motion at `t = 0`;
//! - `retime_discrete` (the paper's discrete variant): `T` exact, converging to `retime`;
//! - every invalid scaling gets its named error.

use pmc_kin::timescale::{
    romberg, table1_regions, GaussianRegion, ScalingError, TimeScaling, TABLE1,
};
use pmc_kin::{AdeptCycle, CartesianTrajectory, Pose};

// ------------------------------------------------------------------------------------ helpers

/// SplitMix64: a small seeded generator for reproducible random region sets.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A random valid region set for a cycle `period`: 1 to 6 regions, centres anywhere in
/// `[0, T]` (wrap included), widths `B` in `[b_min, 0.4] T`, magnitudes in `[-0.5, 1.2]`
/// (negative ones hasten), redrawn until `C_t > 0`.
fn random_regions(rng: &mut Rng, period: f64, b_min: f64, periodic: bool) -> Vec<GaussianRegion> {
    loop {
        let n = 1 + (rng.next_u64() % 6) as usize;
        let regions: Vec<GaussianRegion> = (0..n)
            .map(|_| GaussianRegion {
                t_i: rng.range(0.0, 1.0) * period,
                a_i: rng.range(-0.5, 1.2),
                b_i: rng.range(b_min, 0.4) * period,
            })
            .collect();
        if TimeScaling::new(period, regions.clone(), periodic).is_ok() {
            return regions;
        }
    }
}

/// Eq. (1) written out here independently: `1 + sum A_i exp(-3 (t - t_i)^2 / B_i^2)`, each
/// Gaussian wrapped over `images` periods either side when periodic.
fn eq1(regions: &[GaussianRegion], period: f64, periodic: bool, t: f64) -> f64 {
    let images: i32 = if periodic { 6 } else { 0 };
    let mut c = 1.0;
    for r in regions {
        for j in -images..=images {
            let d = t - r.t_i - j as f64 * period;
            c += r.a_i * (-3.0 * d * d / (r.b_i * r.b_i)).exp();
        }
    }
    c
}

/// The scalings exercised: Table 1 and 12 random sets, at three cycle times, periodic and not.
fn scalings(b_min: f64) -> Vec<TimeScaling> {
    let mut rng = Rng(0x5EED_0001);
    let mut out = Vec::new();
    for period in [1.0, 1.0 / 3.0, 2.5] {
        for periodic in [false, true] {
            out.push(TimeScaling::new(period, table1_regions(period), periodic).unwrap());
            for _ in 0..12 {
                out.push(
                    TimeScaling::new(
                        period,
                        random_regions(&mut rng, period, b_min, periodic),
                        periodic,
                    )
                    .unwrap(),
                );
            }
        }
    }
    out
}

/// The Adept cycle at `f`, sampled at `n` instants, shifted by `shift * T`: `x(t) = adept(t +
/// shift T)`. With `shift = 0` it is the plain cycle (at rest at the wrap); otherwise it starts
/// in motion and is still `T`-periodic.
fn adept(f: f64, n: usize, shift: f64) -> CartesianTrajectory {
    let c = AdeptCycle::at_frequency(f);
    if shift == 0.0 {
        return c.sample(n).unwrap();
    }
    let period = c.period();
    let t: Vec<f64> = (0..n)
        .map(|k| {
            if k == n - 1 {
                period
            } else {
                period * k as f64 / (n - 1) as f64
            }
        })
        .collect();
    let (mut x, mut xd, mut xdd) = (Vec::new(), Vec::new(), Vec::new());
    for &tk in &t {
        let (p, v, a) = c.pose(tk + shift * period);
        x.push(p);
        xd.push(v);
        xdd.push(a);
    }
    CartesianTrajectory::new(t, x, xd, xdd).unwrap()
}

/// Second-order non-uniform central difference of `y` over `t` at the interior samples
/// (index `k` of the result is sample `k + 1`); leading error `-(h0 h1 / 6) y'''`.
fn central(t: &[f64], y: &[Pose]) -> Vec<Pose> {
    (1..t.len() - 1)
        .map(|k| {
            let (h0, h1) = (t[k] - t[k - 1], t[k + 1] - t[k]);
            (y[k + 1] - y[k]) * (h0 / (h1 * (h0 + h1)))
                + (y[k] - y[k - 1]) * (h1 / (h0 * (h0 + h1)))
        })
        .collect()
}

/// Largest error over the interior samples `k` with `keep(k)`, per component relative to that
/// component's largest magnitude in `reference` (over all interior samples), then the worst
/// component. `approx[k - 1]` is at sample `k`, as [`central`] returns it.
fn rel_error_where(approx: &[Pose], reference: &[Pose], keep: impl Fn(usize) -> bool) -> f64 {
    let inner = &reference[1..reference.len() - 1];
    (0..4)
        .map(|c| {
            let scale = inner.iter().fold(0.0_f64, |m, v| m.max(v[c].abs()));
            let err = approx
                .iter()
                .zip(inner)
                .enumerate()
                .filter(|(k, _)| keep(k + 1))
                .fold(0.0_f64, |m, (_, (a, r))| m.max((a[c] - r[c]).abs()));
            err / scale
        })
        .fold(0.0, f64::max)
}

fn rel_error(approx: &[Pose], reference: &[Pose]) -> f64 {
    rel_error_where(approx, reference, |_| true)
}

/// The breakpoints of the default Adept cycle's time law (where the quintic segments start or
/// end: the jerk jumps there, so positions are C^2 but not C^3), as fractions of `T`, for the
/// cycle sampled `shift` (fraction of `T`) later.
fn breakpoints(shift: f64) -> Vec<f64> {
    let c = AdeptCycle::default();
    let half = 0.5;
    let dv = c.vertical_fraction * half;
    let lag = dv * (1.0 - c.overlap);
    let first = [0.0, lag, dv, half - dv, half - lag, half];
    first
        .iter()
        .chain(first.iter().map(|t| 1.0 - t).collect::<Vec<_>>().iter())
        .map(|b| (b - shift).rem_euclid(1.0))
        .collect()
}

/// Whether the original sample `k` of an `n`-sample cycle is within 3 sample steps of a
/// breakpoint (wrap included).
fn near_breakpoint(k: usize, n: usize, shift: f64) -> bool {
    let u = k as f64 / (n - 1) as f64;
    let h = 1.0 / (n - 1) as f64;
    breakpoints(shift).iter().any(|b| {
        let d = (u - b).rem_euclid(1.0);
        d.min(1.0 - d) <= 3.0 * h
    })
}

// --------------------------------------------------------------------------- eq. (2), the clock

#[test]
fn integral_of_c_t_is_the_cycle_time() {
    let mut worst = (0.0_f64, 0.0_f64);
    for s in scalings(0.03) {
        let period = s.period();
        let q = romberg(|t| s.c_t(t), 0.0, period, 1e-14);
        assert!(
            (q - period).abs() <= 1e-10 * period,
            "T = {period}, periodic {}: int C_t = {q}",
            s.periodic()
        );
        // The closed form just short of T (new_time(T) itself is T by construction).
        let closed = s.new_time(period * (1.0 - 1e-12)) + s.c_t(period) * period * 1e-12;
        assert!(
            (closed - period).abs() <= 1e-12 * period,
            "closed form {closed}"
        );
        // Eq. (2) written out: C_t = c(t) T / int_0^T c, with the integral by Romberg.
        let raw = romberg(
            |t| eq1(s.regions(), period, s.periodic(), t),
            0.0,
            period,
            1e-14,
        );
        assert!(
            (s.normalisation() - period / raw).abs() <= 1e-10,
            "normalisation {} vs {}",
            s.normalisation(),
            period / raw
        );
        for k in 0..=50 {
            let t = period * k as f64 / 50.0;
            let want = eq1(s.regions(), period, s.periodic(), t) * period / raw;
            let e = (s.c_t(t) - want).abs();
            worst.0 = worst.0.max(e);
            assert!(
                e <= 1e-10 * want,
                "C_t({t}) = {} vs eq. (2) {want}",
                s.c_t(t)
            );
        }
        worst.1 = worst.1.max((q - period).abs() / period);
    }
    // The normalisation does something: Table 1 takes ~0.2 T off the raw integral's excess.
    let s = TimeScaling::new(1.0, table1_regions(1.0), false).unwrap();
    assert!(s.normalisation() < 0.85, "{}", s.normalisation());
    eprintln!(
        "C_t vs eq. (2): {:.2e}; |int C_t - T| / T: {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn table1_is_the_papers() {
    assert_eq!(
        TABLE1,
        [
            (0.15, 0.5, 0.15),
            (0.31, 0.3, 0.12),
            (0.69, 0.3, 0.12),
            (0.85, 0.5, 0.15)
        ]
    );
    let r = table1_regions(0.5);
    assert_eq!(r.len(), 4);
    assert_eq!(
        r[1],
        GaussianRegion {
            t_i: 0.31 * 0.5,
            a_i: 0.3,
            b_i: 0.12 * 0.5
        }
    );
    // The region has fallen to exp(-3) (~5 %) of A at t_i +- B: "2 B_i is the width".
    let s = TimeScaling::new(
        1.0,
        vec![GaussianRegion {
            t_i: 0.5,
            a_i: 1.0,
            b_i: 0.1,
        }],
        false,
    )
    .unwrap();
    let excess = |t: f64| s.c_t(t) / s.normalisation() - 1.0;
    assert!((excess(0.5) - 1.0).abs() < 1e-14);
    assert!(
        (excess(0.4) - (-3.0_f64).exp()).abs() < 1e-14
            && (excess(0.6) - (-3.0_f64).exp()).abs() < 1e-14
    );
}

#[test]
fn new_clock_is_monotone_and_integrates_c_t() {
    let mut rng = Rng(7);
    let mut worst = 0.0_f64;
    for s in scalings(0.03) {
        let period = s.period();
        assert_eq!(s.new_time(0.0), 0.0);
        assert_eq!(s.new_time(period), period);
        // Strictly increasing on a fine grid.
        let n = 20_000;
        let mut prev = s.new_time(0.0);
        for k in 1..=n {
            let t = period * k as f64 / n as f64;
            let v = s.new_time(t);
            assert!(v > prev, "t'({t}) = {v} after {prev}");
            prev = v;
        }
        // Sub-intervals, against Romberg.
        for _ in 0..20 {
            let (a, b) = (rng.unit() * period, rng.unit() * period);
            let (a, b) = (a.min(b), a.max(b));
            let q = romberg(|t| s.c_t(t), a, b, 1e-14);
            let e = (s.new_time(b) - s.new_time(a) - q).abs();
            worst = worst.max(e / period);
            assert!(
                e <= 1e-10 * period,
                "[{a}, {b}]: {} vs Romberg {q}",
                s.new_time(b) - s.new_time(a)
            );
        }
    }
    eprintln!("t'(b) - t'(a) vs Romberg: {worst:.2e} T");
}

#[test]
fn c_t_dot_is_the_derivative_of_c_t() {
    // Fourth-order central difference, step 1e-3 of the narrowest half-width: truncation
    // ~ h^4 C^(5) / 30 and rounding ~ 1e-16 / h, both well below 1e-7 of the largest slope.
    let mut worst = 0.0_f64;
    for s in scalings(0.03) {
        let period = s.period();
        let b_min = s.regions().iter().fold(f64::INFINITY, |m, r| m.min(r.b_i));
        let h = 1e-3 * b_min;
        let slope = (0..=2000)
            .map(|k| s.c_t_dot(period * k as f64 / 2000.0).abs())
            .fold(0.0, f64::max);
        for k in 0..=400 {
            let t = period * k as f64 / 400.0;
            let fd = (8.0 * (s.c_t(t + h) - s.c_t(t - h))
                - (s.c_t(t + 2.0 * h) - s.c_t(t - 2.0 * h)))
                / (12.0 * h);
            let e = (s.c_t_dot(t) - fd).abs() / slope;
            worst = worst.max(e);
            assert!(
                e < 1e-7,
                "T = {period}, t = {t}: C_t_dot {} vs {fd}",
                s.c_t_dot(t)
            );
        }
    }
    eprintln!("C_t_dot vs differences: {worst:.2e} of the largest slope");
}

#[test]
fn periodic_scaling_wraps_smoothly_and_literal_one_does_not() {
    // A region near the start: its tail crosses t = 0.
    let r = vec![
        GaussianRegion {
            t_i: 0.05,
            a_i: 0.8,
            b_i: 0.2,
        },
        GaussianRegion {
            t_i: 0.47,
            a_i: -0.3,
            b_i: 0.08,
        },
    ];
    let p = TimeScaling::new(0.5, r.clone(), true).unwrap();
    assert!((p.c_t(0.0) - p.c_t(0.5)).abs() < 1e-14);
    assert!((p.c_t_dot(0.0) - p.c_t_dot(0.5)).abs() < 1e-12);
    let l = TimeScaling::new(0.5, r, false).unwrap();
    assert!((l.c_t(0.0) - l.c_t(0.5)).abs() > 0.1);
}

// ------------------------------------------------------------------------------------ retiming

#[test]
fn retiming_keeps_poses_order_and_cycle_time() {
    let mut rng = Rng(11);
    for f in [0.5, 1.0, 3.0, 4.5] {
        let traj = adept(f, 1001, 0.0);
        let period = traj.duration();
        for periodic in [false, true] {
            let mut sets = vec![table1_regions(period)];
            for _ in 0..4 {
                sets.push(random_regions(&mut rng, period, 0.05, periodic));
            }
            for regions in sets {
                let s = TimeScaling::new(period, regions, periodic).unwrap();
                let out = s.retime(&traj).unwrap();
                assert_eq!(out.len(), traj.len());
                // Bitwise the same poses, in the same order.
                assert!(out.x().iter().zip(traj.x()).all(|(a, b)| a
                    .iter()
                    .zip(b.iter())
                    .all(|(u, v)| u.to_bits() == v.to_bits())));
                assert_eq!(out.t()[0], 0.0);
                assert!((out.t()[out.len() - 1] - period).abs() <= 1e-12 * period);
                assert!(out.t().windows(2).all(|w| w[1] > w[0]));
                // The clock moved: the scaling is not a no-op.
                let moved = out
                    .t()
                    .iter()
                    .zip(traj.t())
                    .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
                assert!(moved > 1e-3 * period, "{moved}");
                // And each new time is t'(t_k).
                for (tn, &to) in out.t().iter().zip(traj.t()) {
                    assert_eq!(*tn, s.new_time(to));
                }
            }
        }
    }
}

#[test]
fn chain_rule_matches_differences_of_the_retimed_samples() {
    // 20001 samples; second-order non-uniform central differences over the new times.
    // Truncation ~ h^2/6 x^(3) with h ~ T/20000: about 1e-7 of the velocity and acceleration
    // scales (frequency-independent in relative terms); measured 2.2e-6 at worst (a random set
    // with narrow regions). Tolerance 1e-5 relative per component,
    // away from the time law's breakpoints. Within 3 samples of a breakpoint the jerk jumps and
    // the differences of the velocities are first order (error ~ jerk jump h / 4; measured
    // 1.7e-3): 5e-3 there.
    // The naive acceleration x_ddot / C^2 (no C_dot term) is off by more than 1e-2.
    const TOL: f64 = 1e-5;
    const TOL_BREAK: f64 = 5e-3;
    let mut rng = Rng(23);
    let mut worst = [0.0_f64, 0.0, 0.0, 0.0, f64::INFINITY];
    for f in [1.0, 3.0] {
        for shift in [0.0, 0.3] {
            let n = 20_001;
            let traj = adept(f, n, shift);
            let period = traj.duration();
            let smooth = |k: usize| !near_breakpoint(k, n, shift);
            for periodic in [false, true] {
                for regions in [
                    table1_regions(period),
                    random_regions(&mut rng, period, 0.05, periodic),
                ] {
                    let s = TimeScaling::new(period, regions, periodic).unwrap();
                    let out = s.retime(&traj).unwrap();
                    let dv = central(out.t(), out.x());
                    let da = central(out.t(), out.xd());
                    let ev = rel_error_where(&dv, out.xd(), smooth);
                    let ea = rel_error_where(&da, out.xdd(), smooth);
                    let (evb, eab) = (rel_error(&dv, out.xd()), rel_error(&da, out.xdd()));
                    let what = format!("f = {f}, shift {shift}, periodic {periodic}");
                    assert!(ev < TOL, "{what}: velocity error {ev:.2e}");
                    assert!(ea < TOL, "{what}: acceleration error {ea:.2e}");
                    assert!(
                        evb < TOL_BREAK && eab < TOL_BREAK,
                        "{what}: at the breakpoints {evb:.2e} {eab:.2e}"
                    );
                    // The check can fail: drop the -x_dot C_dot / C^3 term.
                    let naive: Vec<Pose> = traj
                        .t()
                        .iter()
                        .zip(traj.xdd())
                        .map(|(&t, a)| a / s.c_t(t).powi(2))
                        .collect();
                    let en = rel_error_where(&da, &naive, smooth);
                    assert!(en > 1e-2, "naive acceleration passes: {en:.2e}");
                    worst = [
                        worst[0].max(ev),
                        worst[1].max(ea),
                        worst[2].max(evb),
                        worst[3].max(eab),
                        worst[4].min(en),
                    ];
                }
            }
        }
    }
    eprintln!(
        "chain rule vs differences: velocity {:.2e}, acceleration {:.2e} (at breakpoints {:.2e}, {:.2e}); naive formula {:.2e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

/// Jumps across the wrap of a retimed cycle: `|v(0) - v(T)|` and `|a(0) - a(T)|` relative to
/// the largest velocity and acceleration, and the mismatch between the sample velocity at
/// `t' = 0` and the central difference across the wrap (`x[n-2]` at `t'[n-2] - T`, `x[0]`,
/// `x[1]`).
fn wrap_jumps(out: &CartesianTrajectory) -> (f64, f64, f64) {
    let n = out.len();
    let period = out.duration();
    let vmax = out.xd().iter().fold(0.0_f64, |m, v| m.max(v.amax()));
    let amax = out.xdd().iter().fold(0.0_f64, |m, v| m.max(v.amax()));
    let dv = (out.xd()[0] - out.xd()[n - 1]).amax() / vmax;
    let da = (out.xdd()[0] - out.xdd()[n - 1]).amax() / amax;
    let t = [out.t()[n - 2] - period, 0.0, out.t()[1]];
    let x = [out.x()[n - 2], out.x()[0], out.x()[1]];
    let d = central(&t, &x)[0];
    let dfd = (d - out.xd()[0]).amax() / vmax;
    (dv, da, dfd)
}

#[test]
fn periodic_scaling_keeps_the_cycle_periodic() {
    // One region straddling the wrap and one inside, asymmetric so that the literal eq. (1) has
    // C_t(0) != C_t(T).
    let regions = |p: f64| {
        vec![
            GaussianRegion {
                t_i: 0.04 * p,
                a_i: 0.8,
                b_i: 0.12 * p,
            },
            GaussianRegion {
                t_i: 0.55 * p,
                a_i: 0.4,
                b_i: 0.1 * p,
            },
        ]
    };
    for f in [1.0, 3.0] {
        // Plain cycle: at rest at the wrap, periodic either way (velocity and acceleration 0).
        let traj = adept(f, 4001, 0.0);
        let period = traj.duration();
        for periodic in [false, true] {
            let out = TimeScaling::new(period, regions(period), periodic)
                .unwrap()
                .retime(&traj)
                .unwrap();
            let (dv, da, _) = wrap_jumps(&out);
            assert!(
                dv < 1e-12 && da < 1e-12,
                "plain, periodic {periodic}: {dv:.2e} {da:.2e}"
            );
        }
        // Shifted cycle: in motion at the wrap.
        let traj = adept(f, 4001, 0.3);
        let n = traj.len();
        assert!(traj.xd()[0].amax() > 0.1 * traj.xd().iter().fold(0.0_f64, |m, v| m.max(v.amax())));
        assert!(
            (traj.x()[0] - traj.x()[n - 1]).amax() < 1e-12
                && (traj.xd()[0] - traj.xd()[n - 1]).amax() < 1e-9
        );
        let p = TimeScaling::new(period, regions(period), true)
            .unwrap()
            .retime(&traj)
            .unwrap();
        let (dv, da, dfd) = wrap_jumps(&p);
        assert!(
            dv < 1e-12 && da < 1e-10,
            "periodic: jumps {dv:.2e} {da:.2e}"
        );
        assert!(dfd < 1e-4, "periodic: difference across the wrap {dfd:.2e}");
        let l = TimeScaling::new(period, regions(period), false)
            .unwrap()
            .retime(&traj)
            .unwrap();
        let (dv, da, dfd) = wrap_jumps(&l);
        assert!(dv > 1e-2 && da > 1e-2, "literal: jumps {dv:.2e} {da:.2e}");
        assert!(dfd > 1e-3, "literal: difference across the wrap {dfd:.2e}");
    }
}

/// Largest difference between the discrete and the exact retiming per component (relative to
/// the exact one's largest magnitude), over the samples `k` with `keep(k)`.
fn rel_diff_where(a: &[Pose], b: &[Pose], keep: impl Fn(usize) -> bool) -> f64 {
    (0..4)
        .map(|c| {
            let scale = b.iter().fold(0.0_f64, |m, v| m.max(v[c].abs()));
            a.iter()
                .zip(b)
                .enumerate()
                .filter(|(k, _)| keep(*k))
                .fold(0.0_f64, |m, (_, (x, y))| m.max((x[c] - y[c]).abs()))
                / scale
        })
        .fold(0.0, f64::max)
}

/// `retime_discrete` against `retime` at n = 501, 2001, 8001 samples: `[t', v, a smooth, a all]`
/// errors, "smooth" leaving out the two end samples and the samples near the breakpoints.
fn discrete_errors(s: &TimeScaling, f: f64, shift: f64) -> Vec<[f64; 4]> {
    let period = 1.0 / f;
    [501, 2001, 8001]
        .iter()
        .map(|&n| {
            let traj = adept(f, n, shift);
            let d = s.retime_discrete(&traj).unwrap();
            let c = s.retime(&traj).unwrap();
            assert_eq!(d.t()[0], 0.0);
            assert_eq!(d.t()[n - 1], period, "T exactly");
            assert!(d.t().windows(2).all(|w| w[1] > w[0]));
            assert_eq!(d.x(), traj.x());
            let smooth = |k: usize| k >= 2 && k + 2 < n && !near_breakpoint(k, n, shift);
            let e = [
                d.t().iter().zip(c.t()).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs())) / period,
                rel_diff_where(d.xd(), c.xd(), |_| true),
                rel_diff_where(d.xdd(), c.xdd(), smooth),
                rel_diff_where(d.xdd(), c.xdd(), |_| true),
            ];
            eprintln!("f = {f}, shift {shift}, periodic {}, n = {n}: t' {:.2e}, v {:.2e}, a smooth {:.2e}, a all {:.2e}", s.periodic(), e[0], e[1], e[2], e[3]);
            e
        })
        .collect()
}

#[test]
fn discrete_variant_keeps_t_and_converges_to_retime() {
    // The Adept cycle is at rest at both ends. The new times and the velocities converge at
    // second order everywhere; the accelerations (differences of differences) at second order
    // away from the breakpoints and the ends, at first order next to them (the jerk jumps at
    // the breakpoints; the one-sided differences at the ends are first order).
    for periodic in [false, true] {
        for f in [1.0, 3.0] {
            let period = 1.0 / f;
            let s = TimeScaling::new(period, table1_regions(period), periodic).unwrap();
            let e = discrete_errors(&s, f, 0.0);
            for w in e.windows(2) {
                let (p, q) = (w[0], w[1]);
                // A 4x finer grid: second order cuts by ~16 (ask 8), first order by ~4 (ask 3).
                assert!(
                    q[0] < p[0] / 8.0
                        && q[1] < p[1] / 8.0
                        && q[2] < p[2] / 8.0
                        && q[3] < p[3] / 3.0,
                    "{q:.2?} after {p:.2?}"
                );
            }
            let q = e[2];
            assert!(
                q[0] < 1e-7 && q[1] < 1e-4 && q[2] < 1e-4 && q[3] < 2e-2,
                "{q:.2?}"
            );
        }
    }
}

#[test]
fn discrete_variant_in_motion_at_the_ends() {
    // A cycle in motion at t = 0: the same, except that at the two end samples the one-sided
    // first-order differences (as numpy.gradient's default edge order; documented) do not
    // converge for the acceleration (d2[0] -> x_ddot / 2), so "all" is only checked for t', v.
    let s = TimeScaling::new(1.0, table1_regions(1.0), true).unwrap();
    let e = discrete_errors(&s, 1.0, 0.3);
    for w in e.windows(2) {
        let (p, q) = (w[0], w[1]);
        assert!(
            q[0] < p[0] / 8.0 && q[2] < p[2] / 8.0 && q[1] < p[1] / 3.0,
            "{q:.2?} after {p:.2?}"
        );
    }
    assert!(
        e[2][3] > 0.1,
        "the end accelerations are expected off: {:.2e}",
        e[2][3]
    );
}

// -------------------------------------------------------------------------------------- errors

#[test]
fn bad_scalings_get_their_errors() {
    let r = |t_i, a_i, b_i| GaussianRegion { t_i, a_i, b_i };
    let ok = r(0.3, 0.5, 0.1);
    for periodic in [false, true] {
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(
                    TimeScaling::new(t, vec![ok], periodic),
                    Err(ScalingError::Period(_))
                ),
                "T = {t}"
            );
        }
        for b in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let e = TimeScaling::new(1.0, vec![ok, ok, r(0.5, 0.5, b)], periodic).unwrap_err();
            assert!(
                matches!(e, ScalingError::Width { region: 2, .. }),
                "B = {b}: {e}"
            );
            assert!(e.to_string().contains("region 2"), "{e}");
        }
        for t in [-1e-9, 1.0 + 1e-9, f64::NAN, f64::INFINITY, -3.0] {
            let e = TimeScaling::new(1.0, vec![ok, r(t, 0.5, 0.1)], periodic).unwrap_err();
            assert!(
                matches!(e, ScalingError::Centre { region: 1, .. }),
                "t_i = {t}: {e}"
            );
            assert!(e.to_string().contains("outside"), "{e}");
        }
        // The ends themselves are inside.
        assert!(TimeScaling::new(1.0, vec![r(0.0, 0.5, 0.1), r(1.0, 0.5, 0.1)], periodic).is_ok());
        for a in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = TimeScaling::new(1.0, vec![r(0.5, a, 0.1)], periodic).unwrap_err();
            assert!(
                matches!(e, ScalingError::Magnitude { region: 0, .. }),
                "A = {a}: {e}"
            );
        }
        // C_t <= 0: the region with the negative magnitude is named, wherever it is.
        for (i, t_i) in [(0usize, 0.5), (1, 0.2), (2, 0.8)] {
            let mut regions = vec![r(0.1, 0.3, 0.05), r(0.4, 0.3, 0.05), r(0.9, 0.3, 0.05)];
            regions.insert(i, r(t_i, -1.6, 0.07));
            let e = TimeScaling::new(1.0, regions, periodic).unwrap_err();
            match &e {
                ScalingError::NotPositive {
                    region,
                    t,
                    value,
                    t_i: ti,
                    a_i,
                    ..
                } => {
                    assert_eq!(*region, i, "{e}");
                    assert_eq!((*ti, *a_i), (t_i, -1.6));
                    assert!((t - t_i).abs() < 0.02 && *value <= 0.0, "{e}");
                }
                _ => panic!("expected NotPositive, got {e}"),
            }
            assert!(e.to_string().contains("backwards"), "{e}");
        }
        // Exactly zero at one point is not positive either.
        assert!(matches!(
            TimeScaling::new(1.0, vec![r(0.5, -1.0, 0.1)], periodic),
            Err(ScalingError::NotPositive { region: 0, .. })
        ));
        // A narrow dip between grid points is found.
        assert!(matches!(
            TimeScaling::new(1.0, vec![r(0.123_456_7, -1.2, 1e-4)], periodic),
            Err(ScalingError::NotPositive { region: 0, .. })
        ));
        // Negative magnitudes are allowed while C_t stays positive.
        assert!(TimeScaling::new(1.0, vec![r(0.5, -0.9, 0.1), r(0.2, 0.5, 0.1)], periodic).is_ok());
    }
    // At the wrap: the wrapped Gaussians of a region at t_i = T overlap near t = 0 only when
    // periodic; the dip there belongs to that region, not to the milder one elsewhere.
    let regions = vec![r(0.5, -0.2, 0.1), r(1.0, -0.7, 0.2), r(0.0, -0.7, 0.2)];
    let e = TimeScaling::new(1.0, regions.clone(), true).unwrap_err();
    assert!(
        matches!(e, ScalingError::NotPositive { region: 1 | 2, .. }),
        "{e}"
    );
    assert!(TimeScaling::new(1.0, regions, false).is_ok());
    let e = TimeScaling::new(1.0, vec![r(0.5, -0.2, 0.1), r(1.0, -1.3, 0.1)], true).unwrap_err();
    assert!(
        matches!(e, ScalingError::NotPositive { region: 1, .. }),
        "{e}"
    );
}

#[test]
fn trajectory_must_span_the_cycle() {
    let s = TimeScaling::new(1.0, table1_regions(1.0), true).unwrap();
    let half = AdeptCycle::at_frequency(2.0).sample(101).unwrap();
    let slow = AdeptCycle::at_frequency(0.5).sample(101).unwrap();
    let one = AdeptCycle::at_frequency(1.0).sample(101).unwrap();
    let late = CartesianTrajectory::new(
        one.t().iter().map(|t| t + 0.01).collect(),
        one.x().to_vec(),
        one.xd().to_vec(),
        one.xdd().to_vec(),
    )
    .unwrap();
    let short = CartesianTrajectory::new(
        one.t()[..100].to_vec(),
        one.x()[..100].to_vec(),
        one.xd()[..100].to_vec(),
        one.xdd()[..100].to_vec(),
    )
    .unwrap();
    for (name, tr) in [
        ("T/2", &half),
        ("2T", &slow),
        ("late start", &late),
        ("short", &short),
    ] {
        for e in [
            s.retime(tr).unwrap_err(),
            s.retime_discrete(tr).unwrap_err(),
        ] {
            match e {
                ScalingError::Span { start, end, period } => {
                    assert_eq!(
                        (start, end, period),
                        (tr.t()[0], tr.t()[tr.len() - 1], 1.0),
                        "{name}"
                    );
                }
                other => panic!("{name}: expected Span, got {other}"),
            }
        }
    }
    assert!(s.retime(&one).is_ok() && s.retime_discrete(&one).is_ok());
    // The identity scaling changes nothing.
    let id = TimeScaling::identity(1.0).unwrap().retime(&one).unwrap();
    assert_eq!(id.t(), one.t());
    assert_eq!(id.xd(), one.xd());
    assert_eq!(id.xdd(), one.xdd());
}

/// Extreme regions are refused by name or harmless: a width so narrow that the rates would
/// overflow (`A / B`, `A / B^2`; `0 * inf` for a region of no amplitude) or a magnitude so large
/// that they do; the narrowest width allowed retimes with finite rates.
#[test]
fn extreme_regions_are_refused_or_harmless() {
    let traj = pmc_kin::AdeptCycle::default().sample(101).unwrap();
    let r = |t_i, a_i, b_i| GaussianRegion { t_i, a_i, b_i };
    for periodic in [true, false] {
        for (a, b) in [(0.5, 1e-200), (0.0, 5e-324), (0.5, 0.99e-9)] {
            let e = TimeScaling::new(1.0, vec![r(0.5, a, b)], periodic).unwrap_err();
            assert!(matches!(e, ScalingError::Width { region: 0, .. }), "{e}");
            assert!(e.to_string().contains("at least 1e-9"), "{e}");
        }
        let s = TimeScaling::new(1.0, vec![r(0.5, 0.5, 1e-9)], periodic).unwrap();
        let out = s.retime(&traj).unwrap();
        assert!(out.xdd().iter().all(|v| v.iter().all(|c| c.is_finite())));
        assert!([0.5 - 1e-9, 0.5, 0.5 + 5e-10]
            .iter()
            .all(|&t| s.c_t_dot(t).is_finite()));
        s.retime_discrete(&traj).unwrap();
        let e = TimeScaling::new(1.0, vec![r(0.5, 1e300, 0.1)], periodic).unwrap_err();
        assert!(
            matches!(e, ScalingError::Magnitude { region: 0, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("at most 1e6 in magnitude"), "{e}");
        let e = TimeScaling::new(1.0, vec![r(0.5, 0.5, 1e300)], periodic).unwrap_err();
        assert!(matches!(e, ScalingError::Width { region: 0, .. }), "{e}");
    }
    let many = vec![r(0.5, 0.1, 0.1); pmc_kin::timescale::MAX_REGIONS + 1];
    let e = TimeScaling::new(1.0, many, true).unwrap_err();
    assert!(matches!(e, ScalingError::TooManyRegions(101)), "{e}");
    // A narrow dip between the grid points of the positivity check is found at its centre.
    let e = TimeScaling::new(1.0, vec![r(0.123456789, -2.0, 1e-9)], true).unwrap_err();
    assert!(matches!(e, ScalingError::NotPositive { .. }), "{e}");
}
