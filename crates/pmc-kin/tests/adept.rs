//! Integration tests of the Adept test cycle (`pmc_kin::adept`, `docs/theory.md`, *The Adept cycle*):
//! the benchmark's geometry (25 mm up, 300 mm across with a 180° clockwise turn, 25 mm down,
//! the same path back), periodicity, rest at both ends of each half, smoothness, sampling, and
//! that the default cycle is well inside the default robot's workspace and motor limits.

use pmc_kin::*;
use std::f64::consts::PI;

/// The instants where a segment of the time law starts or ends, over one period.
fn breakpoints(c: &AdeptCycle) -> Vec<f64> {
    let period = c.period();
    let half = 0.5 * period;
    let dv = c.vertical_fraction * half;
    let lag = dv * (1.0 - c.overlap);
    let first = [0.0, lag, dv, half - dv, half - lag, half];
    first
        .iter()
        .chain(first.iter().map(|t| period - t).collect::<Vec<_>>().iter())
        .copied()
        .collect()
}

/// A dense grid over `[0, T]` plus the breakpoints and points just around them.
fn grid(c: &AdeptCycle, n: usize) -> Vec<f64> {
    let period = c.period();
    let mut t: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
    for b in breakpoints(c) {
        for d in [-1e-4, -1e-6, 0.0, 1e-6, 1e-4] {
            t.push(b + d * period);
        }
    }
    t
}

fn variants() -> Vec<AdeptCycle> {
    let mut out = Vec::new();
    for f in [0.5, 1.0, 2.0, 3.0, 4.0] {
        for overlap in [0.0, 0.25, 0.5, 0.9] {
            for vertical_fraction in [0.1, 0.3, 0.5] {
                let c = AdeptCycle {
                    frequency: f,
                    overlap,
                    vertical_fraction,
                    ..AdeptCycle::default()
                };
                // vertical_fraction 0.5 without overlap leaves no time for the horizontal move.
                if c.validate().is_ok() {
                    out.push(c);
                }
            }
        }
    }
    assert_eq!(out.len(), 5 * 4 * 3 - 5);
    out
}

/// A horizontal move of zero duration is rejected, not evaluated to NaN.
#[test]
fn degenerate_time_law_is_rejected() {
    let c = AdeptCycle {
        vertical_fraction: 0.5,
        overlap: 0.0,
        ..AdeptCycle::default()
    };
    assert!(
        matches!(
            c.validate(),
            Err(TrajectoryError::Invalid { key: "overlap", .. })
        ),
        "{:?}",
        c.validate()
    );
    assert!(matches!(
        c.sample(11),
        Err(TrajectoryError::Invalid { key: "overlap", .. })
    ));
    // Just inside: a short but finite horizontal move, finite everywhere.
    let c = AdeptCycle {
        vertical_fraction: 0.5,
        overlap: 1e-3,
        ..AdeptCycle::default()
    };
    let tr = c.sample(1001).unwrap();
    assert!(tr
        .xd()
        .iter()
        .chain(tr.xdd())
        .all(|v| v.iter().all(|x| x.is_finite())));
}

#[test]
fn the_default_cycle_is_the_benchmark() {
    let c = AdeptCycle::default();
    assert_eq!(c.width, 0.300);
    assert_eq!(c.height, 0.025);
    assert_eq!(c.turn, -PI);
    assert_eq!(c.frequency, 1.0);
}

/// 25 mm up, 300 mm across along a straight line, phi decreasing by exactly pi (clockwise seen
/// from above, Z up), 25 mm down; the place pose at T/2; the way back retraces the way out.
#[test]
fn geometry_up_across_turn_down() {
    for c in variants() {
        let period = c.period();
        let half = 0.5 * period;
        let pick = c.pick();
        let place = c.place();
        // The place pose: 300 mm away horizontally, same height, turned by -pi.
        let d = place - pick;
        assert!((d[0].hypot(d[1]) - 0.300).abs() < 1e-15, "{c:?}");
        assert!(d[2] == 0.0 && (d[3] + PI).abs() < 1e-15);
        let (x_half, v_half, a_half) = c.pose(half);
        assert!(
            (x_half - place).amax() < 1e-15,
            "pose(T/2) = {x_half:?}, place {place:?}"
        );
        assert!(v_half.amax() < 1e-12 && a_half.amax() < 1e-9);
        let (x0, _, _) = c.pose(0.0);
        assert_eq!(x0, pick);

        let (dir_c, dir_s) = (c.direction.cos(), c.direction.sin());
        let dv = c.vertical_fraction * half;
        let lag = dv * (1.0 - c.overlap);
        let (mut z_max, mut z_min) = (f64::MIN, f64::MAX);
        let mut prev_s = 0.0;
        let mut prev_phi = pick[3];
        let n = 4000;
        for k in 0..=n {
            let t = half * k as f64 / n as f64;
            let (x, v, _) = c.pose(t);
            let (back, v_back, _) = c.pose(period - t);
            // The way back is the way out reversed in time.
            assert!(
                (back - x).amax() < 1e-14 && (v_back + v).amax() < 1e-12,
                "t = {t}"
            );
            // Straight line along `direction`, progressing monotonically from 0 to 300 mm.
            let (ex, ey) = (x[0] - pick[0], x[1] - pick[1]);
            assert!(
                (ex * dir_s - ey * dir_c).abs() < 1e-15,
                "off the line at t = {t}"
            );
            let s = ex * dir_c + ey * dir_s;
            assert!(
                s >= prev_s - 1e-15 && s <= 0.300 + 1e-15,
                "t = {t}: s = {s}"
            );
            prev_s = s;
            // The turn: phi never increases on the way out (clockwise), and goes from phi_0 to
            // phi_0 - pi in proportion to the horizontal progress (a simultaneous turn).
            assert!(
                x[3] <= prev_phi + 1e-15 && v[3] <= 0.0,
                "phi increases at t = {t}"
            );
            prev_phi = x[3];
            assert!((x[3] - pick[3] - c.turn * s / 0.300).abs() < 1e-14);
            // Pure vertical motion before the horizontal one starts and after it ends.
            if t <= lag {
                assert!(
                    s == 0.0 && x[3] == pick[3],
                    "horizontal motion before t = {lag}: s = {s} at {t}"
                );
            }
            if t >= half - lag {
                assert!((s - 0.300).abs() < 1e-15 && (x[3] - place[3]).abs() < 1e-15);
            }
            // Up over [0, d_v], level until T/2 - d_v, then down.
            if t <= dv {
                assert!(v[2] >= 0.0);
            } else if t >= half - dv {
                assert!(v[2] <= 0.0);
            } else {
                assert!(
                    (x[2] - pick[2] - 0.025).abs() < 1e-15 && v[2] == 0.0,
                    "not at the top at t = {t}"
                );
            }
            z_max = z_max.max(x[2]);
            z_min = z_min.min(x[2]);
        }
        assert!(
            (z_max - pick[2] - 0.025).abs() < 1e-15 && (z_min - pick[2]).abs() < 1e-15,
            "{c:?}: z in [{z_min}, {z_max}]"
        );
        assert!((c.pose(0.25 * period).0[2] - pick[2] - 0.025).abs() < 1e-15);
        // Sharp corners without overlap: the motion stops completely at each corner.
        if c.overlap == 0.0 {
            for t in [dv, half - dv] {
                let (_, v, a) = c.pose(t);
                assert!(
                    v.amax() < 1e-12 && a.amax() < 1e-8,
                    "overlap 0: not at rest at the corner t = {t}: {v:?} {a:?}"
                );
            }
        } else {
            // With a blend the gripper is still moving at the corner.
            let (_, v, _) = c.pose(dv);
            assert!(
                v[0].abs() > 1e-3,
                "overlap {}: no blend at the corner",
                c.overlap
            );
        }
    }
}

/// Periodic to machine precision: `pose(t + kT) = pose(t)`, and the one-sided limits at the
/// wrap match (position, velocity and acceleration), vanishing as e^3, e^2, e.
#[test]
fn periodic_to_machine_precision() {
    for c in variants() {
        let period = c.period();
        let (x0, v0, a0) = c.pose(0.0);
        // Rest at the wrap, so the limits from either side must be (x0, 0, 0).
        assert!(v0.amax() == 0.0 && a0.amax() == 0.0);
        let (vmax, amax) = grid(&c, 2000)
            .iter()
            .fold((0.0_f64, 0.0_f64), |(v, a), &t| {
                let (_, vv, aa) = c.pose(t);
                (v.max(vv.amax()), a.max(aa.amax()))
            });
        for e in [1e-3, 1e-5, 1e-7, 1e-9] {
            let e = e * period;
            let (xl, vl, al) = c.pose(period - e); // t -> T from below
            let (xr, vr, ar) = c.pose(e); // t -> 0 from above
            let (xm, vm, am) = c.pose(-e);
            assert!(
                (xm - xl).amax() < 1e-15 && (vm - vl).amax() < 1e-12 && (am - al).amax() < 1e-9,
                "pose(-e) vs pose(T - e)"
            );
            // Position ~ jerk e^3 / 6, velocity ~ jerk e^2 / 2, acceleration ~ jerk e, with the
            // quintic's end jerk 60 / duration^3 bounded here through the peaks.
            let jerk = 20.0 * amax * amax / vmax; // generous bound on |x'''| for quintic segments
            for (xs, vs, as_) in [(xl, vl, al), (xr, vr, ar)] {
                assert!(
                    (xs - x0).amax() <= jerk * e.powi(3) + 1e-15,
                    "e = {e}: |dx| = {:e}",
                    (xs - x0).amax()
                );
                assert!(
                    vs.amax() <= jerk * e * e + 1e-15,
                    "e = {e}: |v| = {:e}",
                    vs.amax()
                );
                assert!(
                    as_.amax() <= 2.0 * jerk * e + 1e-12,
                    "e = {e}: |a| = {:e}",
                    as_.amax()
                );
            }
        }
        // Machine precision at the smallest step.
        let e = 1e-9 * period;
        assert!((c.pose(period - e).0 - x0).amax() < 1e-15);
        // Shifts by whole periods.
        for t in [0.0, 0.123 * period, 0.5 * period, 0.77 * period] {
            let (x, v, a) = c.pose(t);
            for k in [-3.0, -1.0, 1.0, 2.0, 5.0] {
                let (xk, vk, ak) = c.pose(t + k * period);
                let dt = 8.0 * f64::EPSILON * (t + k * period).abs().max(period); // time round-off
                assert!((xk - x).amax() <= vmax * dt + 1e-15, "t = {t}, k = {k}");
                assert!((vk - v).amax() <= amax * dt + 1e-12, "t = {t}, k = {k}");
                assert!((ak - a).amax() <= 1e-9 * amax, "t = {t}, k = {k}");
            }
        }
    }
}

/// Each half starts and ends at rest: zero velocity and acceleration at 0, T/2 and T.
#[test]
fn both_halves_start_and_end_at_rest() {
    for c in variants() {
        let period = c.period();
        let amax = grid(&c, 1000)
            .iter()
            .fold(0.0_f64, |m, &t| m.max(c.pose(t).2.amax()));
        for t in [0.0, 0.5 * period, period] {
            let (_, v, a) = c.pose(t);
            assert!(v.amax() < 1e-12, "{c:?}: velocity {v:?} at t = {t}");
            assert!(
                a.amax() < 1e-12 * amax.max(1.0),
                "{c:?}: acceleration {a:?} at t = {t}"
            );
        }
        // And it does move in between.
        assert!(c.pose(0.25 * period).1.amax() > 0.1);
    }
}

/// Velocity and acceleration are continuous and are the derivatives of position and velocity:
/// central differences match the analytic values everywhere, including at and around every
/// segment boundary and across the wrap from T to 0.
#[test]
fn derivatives_are_continuous_and_consistent() {
    let (mut worst_v, mut worst_a) = (0.0_f64, 0.0_f64);
    for c in variants() {
        let period = c.period();
        let ts = grid(&c, 2000);
        let (mut vpk, mut apk) = (Pose::zeros(), Pose::zeros());
        for &t in &ts {
            let (_, v, a) = c.pose(t);
            vpk = vpk.zip_map(&v, |m, x| m.max(x.abs()));
            apk = apk.zip_map(&a, |m, x| m.max(x.abs()));
        }
        assert!(
            vpk.iter().chain(apk.iter()).all(|&p| p > 0.0),
            "every coordinate moves: {vpk:?} {apk:?}"
        );
        for &t in &ts {
            let (_, v, a) = c.pose(t);
            let h = 1e-6 * period;
            let fd_v = (c.pose(t + h).0 - c.pose(t - h).0) / (2.0 * h);
            // The acceleration has kinks (the quintic's jerk jumps at segment ends, and at the
            // wrap a(t) ~ |t|): there the central difference is off by |jump| h / 4, so a small step.
            let h = 1e-9 * period;
            let fd_a = (c.pose(t + h).1 - c.pose(t - h).1) / (2.0 * h);
            for i in 0..4 {
                let ev = (fd_v[i] - v[i]).abs() / vpk[i];
                let ea = (fd_a[i] - a[i]).abs() / apk[i];
                worst_v = worst_v.max(ev);
                worst_a = worst_a.max(ea);
                assert!(
                    ev < 1e-8,
                    "f = {}, overlap {}: v[{i}] at t = {t}: {} vs central {}",
                    c.frequency,
                    c.overlap,
                    v[i],
                    fd_v[i]
                );
                assert!(
                    ea < 1e-6,
                    "f = {}, overlap {}: a[{i}] at t = {t}: {} vs central {}",
                    c.frequency,
                    c.overlap,
                    a[i],
                    fd_a[i]
                );
            }
        }
        // No jumps: one-sided values 2 ns apart (relative to T) agree at every breakpoint.
        for b in breakpoints(&c) {
            let d = 1e-9 * period;
            let ((_, v1, a1), (_, v2, a2)) = (c.pose(b - d), c.pose(b + d));
            for i in 0..4 {
                assert!(
                    (v1[i] - v2[i]).abs() <= 4.0 * apk[i] * d + 1e-15,
                    "velocity jumps at t = {b}"
                );
                assert!(
                    (a1[i] - a2[i]).abs() <= 1e-6 * apk[i],
                    "acceleration jumps at t = {b}"
                );
            }
        }
    }
    println!("Adept cycle, central differences relative to each coordinate's peak: velocity {worst_v:e}, acceleration {worst_a:e}");
}

/// Time scaling: the cycle at frequency f is the 1 Hz cycle with time multiplied by f.
#[test]
fn frequency_is_a_pure_time_scaling() {
    let base = AdeptCycle::default();
    for f in [0.5, 2.0, 3.0, 4.0] {
        let c = AdeptCycle::at_frequency(f);
        for k in 0..=200 {
            let s = k as f64 / 200.0;
            let (x1, v1, a1) = base.pose(s);
            let (x, v, a) = c.pose(s / f);
            assert!((x - x1).amax() < 1e-14);
            assert!((v - v1 * f).amax() < 1e-12 * f);
            assert!((a - a1 * f * f).amax() < 1e-10 * f * f);
        }
    }
}

#[test]
fn sampling_hits_both_ends_exactly() {
    for f in [1.0, 3.0, 7.3, 0.9] {
        let c = AdeptCycle::at_frequency(f);
        let period = c.period();
        for n in [2, 3, 10, 1001, 2001] {
            let tr = c.sample(n).unwrap();
            assert_eq!(tr.len(), n);
            assert_eq!(tr.t()[0], 0.0);
            assert_eq!(tr.t()[n - 1], period, "f = {f}, n = {n}");
            assert_eq!(tr.duration(), period);
            for k in 0..n {
                if k > 0 {
                    assert!(tr.t()[k] > tr.t()[k - 1]);
                }
                assert!(
                    (tr.t()[k] - period * k as f64 / (n - 1) as f64).abs()
                        <= 2.0 * f64::EPSILON * period
                );
                let (x, v, a) = c.pose(tr.t()[k]);
                assert_eq!((tr.x()[k], tr.xd()[k], tr.xdd()[k]), (x, v, a));
            }
            // Closed: the last sample is the first.
            assert_eq!(tr.x()[n - 1], tr.x()[0]);
        }
        assert!(matches!(c.sample(1), Err(TrajectoryError::TooShort(1))));
        assert!(matches!(c.sample(0), Err(TrajectoryError::TooShort(0))));
    }
    let bad = AdeptCycle {
        vertical_fraction: 0.7,
        ..AdeptCycle::default()
    };
    assert!(matches!(
        bad.sample(10),
        Err(TrajectoryError::Invalid {
            key: "vertical_fraction",
            ..
        })
    ));
}

/// The default cycle on the default robot at 1-4 Hz: every sample reachable; peak motor speeds
/// below the motor's maximum at 1-3 Hz (and, with the default G = 24, at 4 Hz too); motor
/// speeds scale exactly with f and accelerations with f^2 (a pure retiming of the same path).
#[test]
fn default_cycle_is_feasible_at_1_to_4_hz() {
    let p = PmcParams::default();
    let kin = Kinematics::new(&p);
    let n = 2001;
    let base = AdeptCycle::at_frequency(1.0)
        .sample(n)
        .unwrap()
        .to_joint(&kin)
        .unwrap();
    for f in [1.0, 2.0, 3.0, 4.0] {
        let tr = AdeptCycle::at_frequency(f).sample(n).unwrap();
        let j = tr.to_joint(&kin).unwrap_or_else(|e| panic!("{f} Hz: {e}"));
        let peak_v = JointTrajectory::peak(j.psi_d());
        let peak_a = JointTrajectory::peak(j.psi_dd());
        println!(
            "{f} Hz: peak motor speeds {:.1?} rad/s (max {}), peak accelerations {:.0?} rad/s^2",
            peak_v.as_slice(),
            p.motor.max_speed,
            peak_a.as_slice()
        );
        if f <= 3.0 {
            assert!(
                peak_v.amax() < p.motor.max_speed,
                "{f} Hz: peak motor speed {} >= {}",
                peak_v.amax(),
                p.motor.max_speed
            );
        }
        if f == 4.0 {
            assert!(
                peak_v.amax() < p.motor.max_speed,
                "4 Hz with G = {}: {}",
                p.geometry.gear_ratio,
                peak_v.amax()
            );
        }
        let vb = JointTrajectory::peak(base.psi_d());
        let ab = JointTrajectory::peak(base.psi_dd());
        assert!(
            (peak_v - vb * f).amax() < 1e-9 * peak_v.amax(),
            "speed must scale with f"
        );
        assert!(
            (peak_a - ab * f * f).amax() < 1e-9 * peak_a.amax(),
            "acceleration must scale with f^2"
        );
        for k in 0..n {
            assert!(
                (j.psi()[k] - base.psi()[k]).amax() < 1e-9,
                "same path at every frequency"
            );
        }
    }
}

/// Measured on the default robot (2001 samples): condition number of J (SI units) at most
/// 142.16, every `sin beta_i` at least 0.700, every forearm's vertical extent `|w_y|` at least
/// 0.936 l (far from the parallel singularity), every collar distance `k_i` at least 0.107 m
/// inside (|r - l|, r + l). Asserted: cond < 150, sin beta > 0.6, |w_y| > 0.9 l, margin > 0.1 m.
#[test]
fn default_cycle_is_well_inside_the_workspace() {
    let kin = Kinematics::new(&PmcParams::default());
    let tr = AdeptCycle::default().sample(2001).unwrap();
    let (mut cond, mut sin_beta, mut tilt, mut k_margin) = (0.0_f64, 1.0_f64, 1.0_f64, f64::MAX);
    for x in tr.x() {
        let cfg = kin
            .configuration(x)
            .unwrap_or_else(|e| panic!("{x:?}: {e}"));
        cond = cond.max(kin.condition_number(&cfg));
        for lc in &cfg.limbs {
            let k = lc.collar.norm();
            sin_beta = sin_beta.min(lc.cross.abs() / (kin.r * k));
            tilt = tilt.min(lc.forearm().y.abs() / kin.l);
            k_margin = k_margin.min((k - (kin.l - kin.r)).min(kin.r + kin.l - k));
        }
    }
    println!("default cycle: max cond {cond:.2}, min sin(beta) {sin_beta:.3}, min |w_y|/l {tilt:.3}, min k margin {k_margin:.3} m");
    assert!((1.0..150.0).contains(&cond), "condition number {cond}");
    assert!(
        sin_beta > 0.6 && tilt > 0.9 && k_margin > 0.1,
        "sin beta {sin_beta}, |w_y|/l {tilt}, k margin {k_margin}"
    );
}

/// Issue 11: `pmc cycle --samples 18446744073709551615` panicked with "capacity overflow", and
/// `--samples 1000000000` aborted on an allocation of 100 GB: both are refused by name.
#[test]
fn too_many_samples_are_refused_before_allocating() {
    use pmc_kin::trajectory::MAX_SAMPLES;
    let c = AdeptCycle::default();
    for n in [usize::MAX, 1_000_000_000, MAX_SAMPLES + 1] {
        let e = c.sample(n).unwrap_err();
        assert!(
            matches!(e, TrajectoryError::TooManySamples { key: "samples", .. }),
            "{e}"
        );
        assert!(e.to_string().contains(&format!("samples = {n}")), "{e}");
    }
}
