//! Integration tests of the PMC's exact kinematics (`pmc_kin::kinematics`).
//!
//! Every check is against an independent statement of the math: eq. (3) of the paper as stated
//! in `docs/theory.md`, *Kinematics*, loop closure (`|E| = r`, `|P - E| = l`), finite differences,
//! or matrix identities. Random poses come from a seeded SplitMix64 generator so a failure is
//! reproducible; each failing assertion prints the pose.

use nalgebra::{Matrix4, Vector2};
use pmc_kin::kinematics::SINGULARITY_TOLERANCE;
use pmc_kin::*;
use std::f64::consts::PI;

// ------------------------------------------------------------------------------------ helpers

/// SplitMix64: tiny, seeded, good enough for sampling test poses.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn pose(&mut self, lo: [f64; 4], hi: [f64; 4]) -> Pose {
        Pose::new(
            self.uniform(lo[0], hi[0]),
            self.uniform(lo[1], hi[1]),
            self.uniform(lo[2], hi[2]),
            self.uniform(lo[3], hi[3]),
        )
    }
}

const MODES: [[AssemblyMode; 2]; 4] = [
    [AssemblyMode::Positive, AssemblyMode::Positive],
    [AssemblyMode::Positive, AssemblyMode::Negative],
    [AssemblyMode::Negative, AssemblyMode::Positive],
    [AssemblyMode::Negative, AssemblyMode::Negative],
];

fn params_with(modes: [AssemblyMode; 2]) -> PmcParams {
    let mut p = PmcParams::default();
    p.limb[0].assembly_mode = modes[0];
    p.limb[1].assembly_mode = modes[1];
    p
}

fn kin_with(modes: [AssemblyMode; 2]) -> Kinematics {
    Kinematics::new(&params_with(modes))
}

/// Default geometry with non-zero drive-axis heights and collar offsets (which the paper's
/// eq. (3) leaves out but the parameter file allows).
fn kin_with_offsets(modes: [AssemblyMode; 2]) -> Kinematics {
    let mut p = params_with(modes);
    p.limb[0].axis_height = 0.030;
    p.limb[0].collar_offset = [0.020, -0.010];
    p.limb[1].axis_height = -0.015;
    p.limb[1].collar_offset = [-0.025, 0.040];
    p.validate().unwrap();
    Kinematics::new(&p)
}

/// The box the random poses are drawn from: it covers the whole workspace of the default robot
/// (collar distance `k` in (0.2, 0.7) m, collar heights `z -/+ q phi / 2pi`).
const LO: [f64; 4] = [-0.72, -0.72, -0.75, -2.0 * PI];
const HI: [f64; 4] = [0.72, 0.72, 0.75, 2.0 * PI];

/// Margin that keeps a sample away from every singularity and from the `atan2` branch cut
/// (`|w_y| >= margin l`, `sin beta >= margin`, `|alpha| <= pi - margin`). For position round
/// trips 1e-3 suffices: the round-off of the closed forms stays far below 1e-10.
const MARGIN: f64 = 1e-3;
/// Finite differences need more room: the step must be small against the distance to the
/// singularity, which near the boundary is only ~ sin(beta)^2 / 5 m.
const FD_MARGIN: f64 = 0.05;

/// `sin beta_i = |D_i| / (r k_i)`.
fn sin_beta(kin: &Kinematics, limb: &LimbConfig) -> f64 {
    limb.cross.abs() / (kin.r * limb.collar.norm())
}

fn well_conditioned(kin: &Kinematics, cfg: &Configuration, margin: f64) -> bool {
    cfg.limbs.iter().all(|lc| {
        let alpha = lc.collar.y.atan2(lc.collar.x);
        sin_beta(kin, lc) >= margin
            && lc.forearm().y.abs() >= margin * kin.l
            && PI - alpha.abs() >= margin
    })
}

/// `n` random reachable poses of `kin`, away from singularities (rejection sampling; an `Err`
/// from `configuration` is simply skipped).
fn sample_poses(kin: &Kinematics, rng: &mut Rng, n: usize) -> Vec<Configuration> {
    sample_poses_with(kin, rng, n, MARGIN)
}

fn sample_poses_with(kin: &Kinematics, rng: &mut Rng, n: usize, margin: f64) -> Vec<Configuration> {
    let mut out = Vec::with_capacity(n);
    let mut tries = 0usize;
    while out.len() < n {
        tries += 1;
        assert!(
            tries < 200 * n,
            "rejection sampling found only {} of {n} poses",
            out.len()
        );
        let x = rng.pose(LO, HI);
        if let Ok(cfg) = kin.configuration(&x) {
            if well_conditioned(kin, &cfg, margin) {
                out.push(cfg);
            }
        }
    }
    out
}

fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// Distance between two sets of motor angles as drive outputs: `u_i` compared directly,
/// `theta_i` modulo a turn (IK returns the arm angle in its principal range).
fn drive_distance(kin: &Kinematics, a: &Joints, b: &Joints) -> f64 {
    let (da, db) = (kin.drive_outputs(a), kin.drive_outputs(b));
    let mut e = 0.0_f64;
    for i in 0..4 {
        let d = if i % 2 == 0 {
            da[i] - db[i]
        } else {
            wrap_pi(da[i] - db[i])
        };
        e = e.max(d.abs());
    }
    e
}

/// The collar heights `[h_1, h_2]` of a pose, as the notes write eq. (3d) with offsets.
fn collar_heights(kin: &Kinematics, x: &Pose) -> [f64; 2] {
    [kin.collar(0, x).y, kin.collar(1, x).y]
}

/// The pose whose collar heights are `h` (inverse of eq. 3d), keeping `x_c`, `y_c`.
fn pose_from_heights(kin: &Kinematics, x: &Pose, h: [f64; 2]) -> Pose {
    let g = &kin.limbs;
    let h1 = h[0] - g[0].collar_offset[1] + g[0].axis_height;
    let h2 = h[1] - g[1].collar_offset[1] + g[1].axis_height;
    Pose::new(x[0], x[1], 0.5 * (h1 + h2), (h2 - h1) / (2.0 * kin.c()))
}

fn cross2(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn rel(err: f64, scale: f64) -> f64 {
    err / scale.max(f64::MIN_POSITIVE)
}

// ------------------------------------------------------------------- inverse kinematics itself

/// IK against eq. (3c-d) as the notes restate it, written out independently here, and against
/// the loop closure of each limb, for both assembly modes.
#[test]
fn inverse_kinematics_matches_eq3_and_closes_the_loops() {
    let mut rng = Rng::new(1);
    for modes in MODES {
        let kin = kin_with(modes);
        let (r, l, p, q, g) = (kin.r, kin.l, kin.p, kin.q, kin.gear_ratio);
        for cfg in sample_poses(&kin, &mut rng, 500) {
            let x = cfg.pose;
            let (s1, s2) = (modes[0].sign(), modes[1].sign());
            let h1 = x[2] - q * x[3] / (2.0 * PI);
            let h2 = x[2] + q * x[3] / (2.0 * PI);
            let beta = |k: f64| ((r * r - l * l + k * k) / (2.0 * r * k)).acos();
            let theta1 = h1.atan2(x[1]) + s1 * beta(x[1].hypot(h1));
            let theta2 = 2.0 * PI - h2.atan2(x[0]) - s2 * beta(x[0].hypot(h2));
            let d = [x[0], theta1, x[1], theta2];
            for i in 0..4 {
                assert!(
                    (cfg.d[i] - d[i]).abs() < 1e-12,
                    "d[{i}] = {} vs eq. (3) {} at {x:?}",
                    cfg.d[i],
                    d[i]
                );
            }
            // Eq. (3b) repaired: Psi = (1/p) [[2pi, pG, 0, 0], [-2pi, pG, 0, 0], ...] d.
            let psi = [
                (2.0 * PI * d[0] + p * g * d[1]) / p,
                (-2.0 * PI * d[0] + p * g * d[1]) / p,
                (2.0 * PI * d[2] + p * g * d[3]) / p,
                (-2.0 * PI * d[2] + p * g * d[3]) / p,
            ];
            for i in 0..4 {
                assert!((cfg.psi[i] - psi[i]).abs() < 1e-9, "psi[{i}] at {x:?}");
            }
            for (i, lc) in cfg.limbs.iter().enumerate() {
                assert!(
                    (lc.elbow.norm() - r).abs() < 1e-13,
                    "|E| != r, limb {}",
                    i + 1
                );
                assert!(
                    (lc.forearm().norm() - l).abs() < 1e-13,
                    "|P - E| != l, limb {}",
                    i + 1
                );
                assert!((lc.collar.y - [h1, h2][i]).abs() < 1e-15);
                assert!((lc.collar.x - [x[1], x[0]][i]).abs() < 1e-15);
                // Assembly mode: D = E x P = -s r k sin(beta).
                assert!(
                    lc.cross * modes[i].sign() < 0.0,
                    "limb {} is not in mode {:?}",
                    i + 1,
                    modes[i]
                );
                assert!((lc.cross - cross2(&lc.elbow, &lc.collar)).abs() < 1e-15);
            }
        }
    }
}

// --------------------------------------------------------------------- IK then FK round trip

/// IK then FK returns the pose to 1e-10, for all four combinations of assembly modes, with and
/// without drive-axis heights and collar offsets: 4 x 2 x 1000 poses.
///
/// - `forward_near(psi, x_ref)` with `x_ref` anywhere within the half-gap between the two
///   candidate collar heights (`|w_y|`, the forearm's vertical extent) must give back `x`.
/// - `forward(psi)` follows its documented rule, which is checked exactly: per limb the two
///   candidates are the collar `P` and its mirror `P' = (a, 2 E_y - h)` about the elbow's
///   height; `forward` takes the lower one if it is of the limb's assembly mode, else the upper.
///   So it returns `x` when the collar is below the elbow, and also when it is above but the
///   mirror is of the other mode; otherwise it returns the mirror pose.
#[test]
fn ik_then_fk_round_trips_in_both_assembly_modes() {
    let mut rng = Rng::new(2);
    let mut worst = [0.0_f64; 3]; // forward_near, forward_near with a perturbed ref, forward
    let mut counts = [0usize; 3]; // forward returns x below / x above / the mirror
    for offsets in [false, true] {
        for modes in MODES {
            let kin = if offsets {
                kin_with_offsets(modes)
            } else {
                kin_with(modes)
            };
            for cfg in sample_poses(&kin, &mut rng, 1000) {
                let x = cfg.pose;
                let psi = kin.inverse(&x).unwrap();
                assert_eq!(psi, cfg.psi);

                let back = kin
                    .forward_near(&psi, &x)
                    .unwrap_or_else(|e| panic!("forward_near at {x:?}: {e}"));
                let e = (back.pose - x).amax();
                worst[0] = worst[0].max(e);
                assert!(
                    e < 1e-10,
                    "forward_near(inverse(x)) = {:?} != x = {x:?} ({e:e})",
                    back.pose
                );
                assert!((back.psi - psi).amax() < 1e-8 * psi.amax().max(1.0));

                // A reference pose off by up to 0.9 of the half-gap in both collar heights.
                let gap = cfg
                    .limbs
                    .iter()
                    .map(|lc| lc.forearm().y.abs())
                    .fold(f64::INFINITY, f64::min);
                let dz = rng.uniform(-0.45, 0.45) * gap;
                let dphi = rng.uniform(-0.45, 0.45) * gap / kin.c();
                let x_ref = x + Pose::new(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), dz, dphi);
                let back = kin.forward_near(&psi, &x_ref).unwrap();
                let e = (back.pose - x).amax();
                worst[1] = worst[1].max(e);
                assert!(
                    e < 1e-10,
                    "forward_near(psi, x_ref = {x_ref:?}) = {:?} != x = {x:?}",
                    back.pose
                );

                // The documented rule of `forward`.
                let h = collar_heights(&kin, &x);
                let mut expected = h;
                let mut ambiguous = false;
                let mut above = false;
                // With the reference at the mirror heights, `forward_near` must take each mirror
                // that is of the limb's mode and keep the collar where the mirror is not.
                let mut mirror_h = h;
                let mut expected_near = h;
                for (i, lc) in cfg.limbs.iter().enumerate() {
                    let mirror = Vector2::new(lc.collar.x, 2.0 * lc.elbow.y - lc.collar.y);
                    let c = cross2(&lc.elbow, &mirror);
                    ambiguous |= c.abs() < 1e-9;
                    let of_mode = c * kin.limbs[i].sign < 0.0;
                    mirror_h[i] = mirror.y;
                    if of_mode {
                        expected_near[i] = mirror.y;
                    }
                    if lc.forearm().y > 0.0 {
                        above = true;
                        if of_mode {
                            expected[i] = mirror.y;
                        }
                    }
                }
                if ambiguous {
                    continue;
                }
                let x_mirror = pose_from_heights(&kin, &x, mirror_h);
                match kin.forward_near(&psi, &x_mirror) {
                    Ok(fk) => {
                        let want = pose_from_heights(&kin, &x, expected_near);
                        assert!(
                            (fk.pose - want).amax() < 1e-10,
                            "forward_near(psi, mirror) = {:?}, expected {want:?}",
                            fk.pose
                        );
                        assert!(
                            drive_distance(&kin, &fk.psi, &psi) < 1e-10,
                            "forward_near returned other motor angles"
                        );
                    }
                    Err(KinError::Singular { .. }) if expected_near != h => {}
                    Err(e) => panic!("forward_near(psi, mirror of {x:?}): {e}"),
                }
                let x_expected = pose_from_heights(&kin, &x, expected);
                let is_x = expected == h;
                counts[if is_x && !above {
                    0
                } else if is_x {
                    1
                } else {
                    2
                }] += 1;
                match kin.forward(&psi) {
                    Ok(fk) => {
                        let e = (fk.pose - x_expected).amax();
                        if is_x {
                            worst[2] = worst[2].max(e);
                        }
                        assert!(
                            e < 1e-10,
                            "forward({psi:?}) = {:?}, expected {x_expected:?} (x = {x:?})",
                            fk.pose
                        );
                        // Whatever it returns has these motor angles.
                        assert!(drive_distance(&kin, &fk.psi, &psi) < 1e-10);
                    }
                    // The mirror pose may sit on a singularity of its own.
                    Err(KinError::Singular { .. }) if !is_x => {}
                    Err(e) => panic!("forward({psi:?}) at x = {x:?}: {e}"),
                }
            }
        }
    }
    println!(
        "round trip worst |dx|: forward_near {:e}, perturbed ref {:e}, forward {:e}",
        worst[0], worst[1], worst[2]
    );
    println!(
        "forward cases: collar below elbow {}, above with mirror of other mode {}, mirror taken {}",
        counts[0], counts[1], counts[2]
    );
    assert!(
        counts.iter().all(|&c| c > 50),
        "every branch of the rule must be exercised: {counts:?}"
    );
}

/// A motion crossed by small steps: `forward_near` seeded with the previous pose tracks it (the
/// use `forward_near` is for), along the Adept cycle, in every assembly mode.
#[test]
fn forward_near_tracks_the_adept_cycle_by_continuity() {
    for modes in MODES {
        let kin = kin_with(modes);
        let traj = AdeptCycle::default().sample(1001).unwrap();
        let mut prev = traj.x()[0];
        for x in traj.x() {
            let psi = kin.inverse(x).unwrap();
            let fk = kin.forward_near(&psi, &prev).unwrap();
            assert!(
                (fk.pose - x).amax() < 1e-10,
                "{modes:?}: {:?} vs {x:?}",
                fk.pose
            );
            prev = fk.pose;
        }
    }
}

// ------------------------------------------------------------------------------- Jacobians

/// `J` against central differences of `inverse`, column by column (relative 1e-6), and
/// `jacobian_inverse` against `J` (both products are the identity).
#[test]
fn jacobian_matches_central_differences_and_its_inverse() {
    let mut rng = Rng::new(3);
    let (mut worst_fd, mut worst_inv) = (0.0_f64, 0.0_f64);
    for (m, modes) in MODES.into_iter().enumerate() {
        let kin = if m % 2 == 0 {
            kin_with(modes)
        } else {
            kin_with_offsets(modes)
        };
        for cfg in sample_poses_with(&kin, &mut rng, 500, FD_MARGIN) {
            let x = cfg.pose;
            let j = kin.jacobian(&cfg);
            for c in 0..4 {
                // Steps that move a collar by ~1e-7 m (phi moves it by c = q / 2pi per rad).
                let h = if c == 3 { 1e-7 / kin.c() } else { 1e-7 };
                let mut dx = Pose::zeros();
                dx[c] = h;
                let (Ok(p), Ok(n)) = (kin.inverse(&(x + dx)), kin.inverse(&(x - dx))) else {
                    continue;
                };
                let fd = (p - n) / (2.0 * h);
                let col = j.column(c);
                let e = rel((fd - col).norm(), col.norm());
                worst_fd = worst_fd.max(e);
                assert!(
                    e < 1e-6,
                    "column {c} of J at {x:?}: analytic {col:?} vs central {fd:?} (rel {e:e})"
                );
            }
            let ji = kin.jacobian_inverse(&cfg);
            let cond = kin.condition_number(&cfg);
            let e = (j * ji - Matrix4::identity())
                .amax()
                .max((ji * j - Matrix4::identity()).amax());
            worst_inv = worst_inv.max(e / cond);
            assert!(
                e < 1e-13 * cond,
                "J J^-1 - I = {e:e} at {x:?}, cond {cond:e}"
            );
            // And against a general-purpose inverse.
            let lu = j.try_inverse().unwrap();
            assert!((lu - ji).amax() < 1e-12 * cond * ji.amax());
        }
    }
    println!("J vs central differences: worst relative column error {worst_fd:e}; |J J^-1 - I| / cond <= {worst_inv:e}");
}

/// `J_dot(cfg, xd)` against `(J(x + xd h) - J(x - xd h)) / 2h`.
#[test]
fn jacobian_dot_matches_central_difference_along_a_motion() {
    let mut rng = Rng::new(4);
    let mut worst = 0.0_f64;
    for (m, modes) in MODES.into_iter().enumerate() {
        let kin = if m % 2 == 1 {
            kin_with(modes)
        } else {
            kin_with_offsets(modes)
        };
        for cfg in sample_poses_with(&kin, &mut rng, 500, FD_MARGIN) {
            let x = cfg.pose;
            let xd = Pose::new(
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(-20.0, 20.0),
            );
            let h = 1e-7;
            let (Ok(cp), Ok(cn)) = (
                kin.configuration(&(x + xd * h)),
                kin.configuration(&(x - xd * h)),
            ) else {
                continue;
            };
            let fd = (kin.jacobian(&cp) - kin.jacobian(&cn)) / (2.0 * h);
            let jd = kin.jacobian_dot(&cfg, &xd);
            let e = rel((fd - jd).norm(), jd.norm());
            worst = worst.max(e);
            assert!(e < 1e-6, "J_dot at {x:?}, xd {xd:?}: rel {e:e}\n{jd}\n{fd}");
        }
    }
    println!("J_dot vs central difference: worst relative error {worst:e}");
}

// -------------------------------------------------------------------------- acceleration map

/// Along the Adept cycle at 1-4 Hz: `joint_state` speeds are the central differences in time
/// of the IK positions, its accelerations those of its speeds, and `Psi_dd = J x_dd + J_dot x_d`,
/// `Psi_d = J x_d` hold; in every assembly mode.
#[test]
fn acceleration_map_along_the_adept_cycle() {
    let (mut w_v, mut w_a, mut w_map) = (0.0_f64, 0.0_f64, 0.0_f64);
    for modes in MODES {
        let kin = kin_with(modes);
        for f in [1.0, 2.0, 3.0, 4.0] {
            let cycle = AdeptCycle::at_frequency(f);
            let period = cycle.period();
            let n = 600;
            let states: Vec<(f64, JointState, Pose, Pose)> = (0..=n)
                .map(|k| {
                    let t = period * k as f64 / n as f64;
                    let (x, xd, xdd) = cycle.pose(t);
                    (t, kin.joint_state(&x, &xd, &xdd).unwrap(), xd, xdd)
                })
                .collect();
            let peak_v = states.iter().fold(0.0_f64, |m, s| m.max(s.1.psi_d.amax()));
            let peak_a = states.iter().fold(0.0_f64, |m, s| m.max(s.1.psi_dd.amax()));
            assert!(peak_v > 0.0 && peak_a > 0.0);
            let state_at = |t: f64| {
                let (x, xd, xdd) = cycle.pose(t);
                kin.joint_state(&x, &xd, &xdd).unwrap()
            };
            for (t, js, xd, xdd) in &states {
                // Speeds: central difference of positions, step 1e-6 T.
                let h = 1e-6 * period;
                let fd_v = (kin.inverse(&cycle.pose(t + h).0).unwrap()
                    - kin.inverse(&cycle.pose(t - h).0).unwrap())
                    / (2.0 * h);
                let e = (fd_v - js.psi_d).amax() / peak_v;
                w_v = w_v.max(e);
                assert!(
                    e < 1e-8,
                    "{modes:?} f = {f}, t = {t}: speed {:?} vs central {fd_v:?}",
                    js.psi_d
                );
                // Accelerations: central difference of speeds, step 1e-8 T (the quintic's jerk
                // jumps at segment ends; the error there is |jump| h / 4).
                let h = 1e-8 * period;
                let fd_a = (state_at(t + h).psi_d - state_at(t - h).psi_d) / (2.0 * h);
                let e = (fd_a - js.psi_dd).amax() / peak_a;
                w_a = w_a.max(e);
                assert!(
                    e < 1e-6,
                    "{modes:?} f = {f}, t = {t}: acc {:?} vs central {fd_a:?}",
                    js.psi_dd
                );
                // The maps in matrix form.
                let cfg = kin.configuration(&cycle.pose(*t).0).unwrap();
                let j = kin.jacobian(&cfg);
                let e_v = (j * xd - js.psi_d).amax() / peak_v;
                let e_a = (j * xdd + kin.jacobian_dot(&cfg, xd) * xd - js.psi_dd).amax() / peak_a;
                w_map = w_map.max(e_v).max(e_a);
                assert!(
                    e_v < 1e-12 && e_a < 1e-12,
                    "matrix form vs loop closure at t = {t}: {e_v:e}, {e_a:e}"
                );
            }
        }
    }
    println!("Adept cycle, relative to peaks: speed vs FD {w_v:e}, acc vs FD {w_a:e}, matrix form {w_map:e}");
}

/// `pose_rate` and `pose_acceleration` invert the velocity and acceleration maps.
#[test]
fn pose_rate_and_pose_acceleration_invert_the_maps() {
    let mut rng = Rng::new(5);
    let mut worst = 0.0_f64;
    for modes in MODES {
        let kin = kin_with_offsets(modes);
        for cfg in sample_poses_with(&kin, &mut rng, 500, FD_MARGIN) {
            let x = cfg.pose;
            let xd = Pose::new(
                rng.uniform(-3.0, 3.0),
                rng.uniform(-3.0, 3.0),
                rng.uniform(-3.0, 3.0),
                rng.uniform(-30.0, 30.0),
            );
            let xdd = Pose::new(
                rng.uniform(-50.0, 50.0),
                rng.uniform(-50.0, 50.0),
                rng.uniform(-50.0, 50.0),
                rng.uniform(-500.0, 500.0),
            );
            let js = kin.joint_state(&x, &xd, &xdd).unwrap();
            let cond = kin.condition_number(&cfg);
            let v = kin.pose_rate(&cfg, &js.psi_d);
            let a = kin.pose_acceleration(&cfg, &xd, &js.psi_dd);
            let (ev, ea) = ((v - xd).amax() / xd.amax(), (a - xdd).amax() / xdd.amax());
            worst = worst.max(ev / cond).max(ea / cond);
            assert!(ev < 1e-13 * cond, "pose_rate at {x:?}: {v:?} vs {xd:?}");
            assert!(
                ea < 1e-13 * cond,
                "pose_acceleration at {x:?}: {a:?} vs {xdd:?}"
            );
            // pose_acceleration with the pose rate recovered from the motors gives the same.
            let a2 = kin.pose_acceleration(&cfg, &v, &js.psi_dd);
            assert!((a2 - xdd).amax() / xdd.amax() < 1e-12 * cond);
        }
    }
    println!("inverse maps: worst relative error / cond {worst:e}");
}

// ---------------------------------------------------------------------------------- bad input

#[test]
fn non_finite_inputs_are_rejected() {
    let kin = Kinematics::new(&PmcParams::default());
    let x = AdeptCycle::default().pick();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for c in 0..4 {
            let mut y = x;
            y[c] = bad;
            assert!(
                matches!(
                    kin.configuration(&y),
                    Err(KinError::NonFinite { what: "pose", .. })
                ),
                "{y:?}"
            );
            assert!(matches!(kin.inverse(&y), Err(KinError::NonFinite { .. })));
            assert!(matches!(
                kin.joint_state(&y, &Pose::zeros(), &Pose::zeros()),
                Err(KinError::NonFinite { .. })
            ));
            assert!(matches!(
                kin.joint_state(&x, &y, &Pose::zeros()),
                Err(KinError::NonFinite {
                    what: "pose rate",
                    ..
                })
            ));
            assert!(matches!(
                kin.joint_state(&x, &Pose::zeros(), &y),
                Err(KinError::NonFinite {
                    what: "pose acceleration",
                    ..
                })
            ));
            let mut psi = kin.inverse(&x).unwrap();
            psi[c] = bad;
            assert!(matches!(
                kin.forward(&psi),
                Err(KinError::NonFinite {
                    what: "motor angles",
                    ..
                })
            ));
            assert!(matches!(
                kin.forward_near(&psi, &x),
                Err(KinError::NonFinite { .. })
            ));
        }
    }
}

#[test]
fn unreachable_poses_name_their_limb() {
    let kin = Kinematics::new(&PmcParams::default());
    let (k_min, k_max) = (kin.l - kin.r, kin.r + kin.l);
    // Limb 1's collar is at (y, z - c phi), limb 2's at (x, z + c phi).
    let cases = [
        (Pose::new(0.30, 0.90, -0.40, 0.0), 1, (0.90_f64).hypot(0.40)), // limb 1 too far
        (Pose::new(0.90, 0.30, -0.40, 0.0), 2, (0.90_f64).hypot(0.40)), // limb 2 too far
        (Pose::new(0.30, 0.10, -0.10, 0.0), 1, (0.10_f64).hypot(0.10)), // limb 1 too close
        (Pose::new(0.05, 0.30, -0.10, 0.0), 2, (0.05_f64).hypot(0.10)), // limb 2 too close
        // Only the turn differs from a good pose: phi = 30 turns lifts collar 2 by 1.5 m.
        (
            Pose::new(0.30, 0.30, -0.40, 60.0 * PI),
            1,
            (0.30_f64).hypot(-0.40 - 1.5),
        ),
        (Pose::new(0.30, 0.30, 1e300, 0.0), 1, 1e300),
    ];
    for (x, limb, k) in cases {
        match kin.configuration(&x) {
            Err(KinError::Unreachable {
                limb: l,
                pose,
                k: kk,
                k_min: lo,
                k_max: hi,
            }) => {
                assert_eq!(l, limb, "{x:?}");
                assert_eq!(pose, <[f64; 4]>::from(x));
                // (hypot-free norms overflow to inf for a 1e300 m pose: still beyond k_max.)
                assert!(
                    (kk - k).abs() <= 1e-12 * k.max(1.0) || (k > 1e150 && kk > k_max),
                    "k = {kk} vs {k}"
                );
                assert!((lo - k_min).abs() < 1e-15 && (hi - k_max).abs() < 1e-15);
                let msg = kin.configuration(&x).unwrap_err().to_string();
                assert!(
                    msg.contains(&format!("limb {limb}")) && msg.contains("unreachable"),
                    "{msg}"
                );
            }
            other => panic!("{x:?}: expected Unreachable limb {limb}, got {other:?}"),
        }
    }
}

/// A pose whose limb-`limb` forearm is horizontal in its limb plane: elbow at in-plane angle
/// `vt`, collar at `E + (l cos eps, l sin eps)`; `eps = 0` is the parallel singularity.
/// The other limb's collar is at `(other_a, h)` with the same height `h` (phi = 0 then).
fn forearm_pose(kin: &Kinematics, limb: usize, vt: f64, eps: f64, other_a: f64) -> Pose {
    let e = Vector2::new(kin.r * vt.cos(), kin.r * vt.sin());
    let p = e + Vector2::new(kin.l * eps.cos(), kin.l * eps.sin());
    if limb == 1 {
        Pose::new(other_a, p.x, p.y, 0.0)
    } else {
        Pose::new(p.x, other_a, p.y, 0.0)
    }
}

#[test]
fn horizontal_forearm_is_a_parallel_singularity() {
    // Limb 1 in the positive mode: elbow above the collar line (D = -l E_y < 0 needs E_y > 0).
    let kin = Kinematics::new(&PmcParams::default());
    let x = forearm_pose(&kin, 1, 0.5, 0.0, 0.35);
    assert!(
        matches!(
            kin.configuration(&x),
            Err(KinError::Singular {
                limb: 1,
                kind: Singularity::Parallel,
                ..
            })
        ),
        "{:?}",
        kin.configuration(&x)
    );
    // Limb 2 in the negative mode: elbow below (E_y < 0), forearm pointing +a.
    let kin = kin_with([AssemblyMode::Positive, AssemblyMode::Negative]);
    let x = forearm_pose(&kin, 2, -0.5, 0.0, 0.35);
    let e = kin.configuration(&x).unwrap_err();
    assert!(
        matches!(
            e,
            KinError::Singular {
                limb: 2,
                kind: Singularity::Parallel,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("limb 2") && e.to_string().contains("parallel"),
        "{e}"
    );
    // Phi enters limb 1's collar height with -q/2pi: tilt by a turn of the peppermill instead.
    let kin = Kinematics::new(&PmcParams::default());
    let mut x = forearm_pose(&kin, 1, 0.6, 0.0, 0.35);
    x[3] = 0.4;
    x[2] += kin.c() * 0.4;
    assert!(matches!(
        kin.configuration(&x),
        Err(KinError::Singular {
            limb: 1,
            kind: Singularity::Parallel,
            ..
        })
    ));
    // The tolerance: |w_y| = l sin(eps) below SINGULARITY_TOLERANCE l is singular, above is not.
    let kin = Kinematics::new(&PmcParams::default());
    let inside = forearm_pose(&kin, 1, 0.5, 0.5 * SINGULARITY_TOLERANCE, 0.35);
    assert!(matches!(
        kin.configuration(&inside),
        Err(KinError::Singular {
            kind: Singularity::Parallel,
            ..
        })
    ));
    let outside = forearm_pose(&kin, 1, 0.5, 2.0 * SINGULARITY_TOLERANCE, 0.35);
    let cfg = kin.configuration(&outside).unwrap();
    assert!((cfg.limbs[0].vartheta - 0.5).abs() < 1e-9);
}

#[test]
fn workspace_boundary_is_unreachable_or_singular() {
    let kin = Kinematics::new(&PmcParams::default());
    let (k_in, k_out) = (kin.l - kin.r, kin.r + kin.l);
    for (k, dir) in [(k_out, -0.6), (k_out, 0.4), (k_in, -0.9), (k_in, 1.2)] {
        let p = Vector2::new(k * f64::cos(dir), k * f64::sin(dir));
        let x = Pose::new(0.30, p.x, p.y, 0.0);
        match kin.configuration(&x) {
            Err(KinError::Unreachable { limb: 1, .. })
            | Err(KinError::Singular {
                limb: 1,
                kind: Singularity::Boundary,
                ..
            }) => {}
            other => panic!(
                "k = {k}: expected Unreachable or Singular Boundary on limb 1, got {other:?}"
            ),
        }
        // Within 1e-14 m of the boundary, inside the workspace: beta ~ 1e-7, a boundary singularity.
        let kk = if k == k_out { k - 1e-14 } else { k + 1e-14 };
        let x = Pose::new(0.30, kk * f64::cos(dir), kk * f64::sin(dir), 0.0);
        match kin.configuration(&x) {
            Err(KinError::Singular {
                limb: 1,
                kind: Singularity::Boundary,
                ..
            })
            | Err(KinError::Unreachable { limb: 1, .. }) => {}
            other => panic!("k = {kk}: expected a boundary singularity, got {other:?}"),
        }
        // 1e-6 m inside: beta ~ 2e-3, fine.
        let kk = if k == k_out { k - 1e-6 } else { k + 1e-6 };
        let x = Pose::new(0.30, kk * f64::cos(dir), kk * f64::sin(dir), 0.0);
        assert!(
            kin.configuration(&x).is_ok(),
            "k = {kk}: {:?}",
            kin.configuration(&x)
        );
    }
}

/// Garbage motor angles: never a panic, never a NaN. Every `Ok` is a finite pose whose IK gives
/// back the same drive outputs (arm angles modulo a turn); `NotAssemblable` does occur.
#[test]
fn forward_kinematics_of_garbage_motor_angles() {
    let mut rng = Rng::new(6);
    let specials = [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        5e-324,
        1.0,
        -1.0,
        1e6,
        -1e6,
        1e15,
        1e300,
        -1e300,
        f64::MAX,
        f64::MIN,
        PI,
        1e-8,
    ];
    let (mut ok, mut not_assemblable, mut other) = (0usize, 0usize, 0usize);
    let mut worst = 0.0_f64;
    for modes in MODES {
        let kin = kin_with(modes);
        let j_c = kin.j_c();
        for n in 0..3000 {
            let (psi, moderate) = match n % 3 {
                // Drive outputs spread over and beyond the workspace, arm angles over two turns.
                0 => {
                    let d = nalgebra::Vector4::new(
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-4.0 * PI, 4.0 * PI),
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-4.0 * PI, 4.0 * PI),
                    );
                    (j_c * d, true)
                }
                // Uniform motor angles.
                1 => (Joints::from_fn(|_, _| rng.uniform(-400.0, 400.0)), true),
                // Extreme values.
                _ => (
                    Joints::from_fn(|_, _| {
                        specials[(rng.next_u64() % specials.len() as u64) as usize]
                    }),
                    false,
                ),
            };
            let x_ref = rng.pose(LO, HI);
            for (which, result) in [
                ("forward", kin.forward(&psi)),
                ("forward_near", kin.forward_near(&psi, &x_ref)),
            ] {
                match result {
                    Ok(cfg) => {
                        ok += 1;
                        assert!(
                            cfg.pose
                                .iter()
                                .chain(cfg.psi.iter())
                                .chain(cfg.d.iter())
                                .all(|v| v.is_finite()),
                            "{psi:?} -> {cfg:?}"
                        );
                        // The configuration closes its loops: |E| = r, |P - E| = l, P at the pose,
                        // in the robot's assembly mode (D = E x P of sign -s).
                        for (i, lc) in cfg.limbs.iter().enumerate() {
                            assert!(
                                lc.cross * kin.limbs[i].sign < 0.0,
                                "{which}({psi:?}): limb {} in the other mode",
                                i + 1
                            );
                            let scale = lc.collar.norm().max(1.0);
                            assert!(
                                (lc.elbow.norm() - kin.r).abs() < 1e-12 * scale,
                                "{which}({psi:?}): |E| != r"
                            );
                            assert!(
                                (lc.forearm().norm() - kin.l).abs() < 1e-9 * scale,
                                "{which}({psi:?}): |P - E| != l"
                            );
                            assert!((lc.collar - kin.collar(i, &cfg.pose)).amax() < 1e-12 * scale);
                        }
                        if moderate {
                            // Its motor angles are the given ones (arm angles modulo a turn), and
                            // so are those of the IK of its pose.
                            let again = kin.inverse(&cfg.pose).unwrap_or_else(|e| {
                                panic!("{which}({psi:?}) = {:?}: IK fails: {e}", cfg.pose)
                            });
                            let e = drive_distance(&kin, &cfg.psi, &psi)
                                .max(drive_distance(&kin, &again, &psi));
                            worst = worst.max(e);
                            assert!(e < 1e-9, "{modes:?}: {which}({psi:?}) = {:?} has drive outputs {:?}, not {:?}", cfg.pose, kin.drive_outputs(&again), kin.drive_outputs(&psi));
                        }
                    }
                    Err(KinError::NotAssemblable { limb, psi: p, .. }) => {
                        not_assemblable += 1;
                        assert!(limb == 1 || limb == 2);
                        assert_eq!(Joints::from(p), psi);
                    }
                    Err(KinError::Singular { .. }) | Err(KinError::Unreachable { .. }) => {
                        other += 1
                    }
                    Err(e) => panic!("FK({psi:?}): unexpected {e:?}"),
                }
            }
        }
    }
    println!("garbage FK: {ok} Ok (worst drive-output round trip {worst:e}), {not_assemblable} NotAssemblable, {other} singular/unreachable");
    assert!(
        ok > 1000 && not_assemblable > 1000,
        "the fuzz must exercise both outcomes"
    );
}

#[test]
fn not_assemblable_cases_are_named() {
    let kin = Kinematics::new(&PmcParams::default());
    // x_c = u_1 = 2 m: limb 2's collar line is beyond the forearm's reach of any elbow.
    let psi = kin.motor_angles(&nalgebra::Vector4::new(2.0, 0.0, 0.3, 2.0 * PI - 0.2));
    let e = kin.forward(&psi).unwrap_err();
    assert!(
        matches!(e, KinError::NotAssemblable { limb: 2, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("limb 2"), "{e}");
    // Limb 1 in the positive mode with its arm pointing straight down (vartheta = -pi/2) and the
    // collar line at a = 0.3 m: both intersections have D = E x P = 0.25 * 0.3 > 0, the other
    // mode.
    let psi = kin.motor_angles(&nalgebra::Vector4::new(0.3, -PI / 2.0, 0.3, 2.0 * PI + 0.5));
    let e = kin.forward(&psi).unwrap_err();
    assert!(
        matches!(e, KinError::NotAssemblable { limb: 1, .. }),
        "{e:?}"
    );
    assert!(matches!(
        kin.forward_near(&psi, &Pose::new(0.3, 0.3, -0.4, 0.0)),
        Err(KinError::NotAssemblable { limb: 1, .. })
    ));
    // The same angles are fine in the negative mode.
    let neg = kin_with([AssemblyMode::Negative, AssemblyMode::Positive]);
    let cfg = neg.forward(&psi).unwrap();
    assert!(drive_distance(&neg, &cfg.psi, &psi) < 1e-12);
}

// ------------------------------------------------------------------------- condition number

#[test]
fn condition_number_on_the_cycle_and_towards_singularities() {
    let kin = Kinematics::new(&PmcParams::default());
    let traj = AdeptCycle::default().sample(2001).unwrap();
    for x in traj.x() {
        let cfg = kin.configuration(x).unwrap();
        let c = kin.condition_number(&cfg);
        assert!(c.is_finite() && c >= 1.0, "cond {c} at {x:?}");
        // Against a 2-norm condition number computed from scratch.
        let s = kin.jacobian(&cfg).svd(false, false).singular_values;
        assert!((c - s.max() / s.min()).abs() < 1e-9 * c);
    }

    // Towards the parallel singularity (forearm of limb 1 tilting to horizontal): grows ~ 1/eps.
    let mut prev = 0.0;
    let mut line = String::new();
    // Elbow at vartheta = 1.6 rad keeps the collar mid-workspace (k from 0.51 to 0.57 m).
    for eps in [0.3, 0.1, 0.03, 0.01, 3e-3, 1e-3, 1e-4, 1e-5] {
        let cfg = kin
            .configuration(&forearm_pose(&kin, 1, 1.6, eps, 0.35))
            .unwrap();
        let c = kin.condition_number(&cfg);
        line += &format!(" {eps:e}: {c:.3e};");
        assert!(
            c > prev,
            "cond must grow towards the parallel singularity:{line}"
        );
        prev = c;
    }
    let c1 = kin.condition_number(
        &kin.configuration(&forearm_pose(&kin, 1, 1.6, 1e-4, 0.35))
            .unwrap(),
    );
    let c2 = kin.condition_number(
        &kin.configuration(&forearm_pose(&kin, 1, 1.6, 1e-5, 0.35))
            .unwrap(),
    );
    assert!(
        (c2 / c1 - 10.0).abs() < 0.1,
        "cond ~ 1/eps near a parallel singularity: {c1:e} -> {c2:e}"
    );
    println!("parallel singularity:{line}");

    // Towards the outer boundary (arm and forearm aligned): grows ~ 1/sqrt(delta).
    let mut prev = 0.0;
    let mut line = String::new();
    let dir = -0.6_f64;
    for delta in [0.1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10] {
        let k = kin.r + kin.l - delta;
        let cfg = kin
            .configuration(&Pose::new(0.30, k * dir.cos(), k * dir.sin(), 0.0))
            .unwrap();
        let c = kin.condition_number(&cfg);
        line += &format!(" {delta:e}: {c:.3e};");
        assert!(c > prev, "cond must grow towards the boundary:{line}");
        prev = c;
    }
    assert!(prev > 1e5, "cond near the boundary:{line}");
    println!("boundary:{line}");
}
