//! The optimal re-timing: the lowest peak torque reachable by any monotone re-parameterisation
//! of a fixed path with the same cycle time (Verscheure et al. 2009; TOPP-RA, Pham & Pham 2018).
//!
//! The path is the original trajectory with `s = t/T` in `[0, 1]`: `q(s) = Psi(sT)`,
//! `q' = T Psi_dot`, `q'' = T^2 Psi_ddot`. With `b = s_dot^2` and `u = s_ddot`, the motor torque
//! along any re-timing is, per motor `m`,
//! `tau_m = a_m(s) u + b_m(s) b + c_m(s) + f_m(s)`, with `a = I q'`, `b = I q'' + C(q, q') q'`,
//! `c` the gravity (and external-wrench) torque and `f` the friction at the motors.
//!
//! Friction is handled explicitly: viscous (and Coulomb) friction depends on `s_dot = sqrt(b)`,
//! which would make the constraints non-linear, so `f_m(s)` is evaluated on the previous speed
//! profile and held fixed while solving (a fixed-point iteration, started from the original
//! timing; at most three passes, stopping once a pass moves the bound by less than
//! [`BISECTION_TOLERANCE`] relative). The reported
//! torques of the result are evaluated afterwards by the full inverse dynamics, friction included.
//!
//! For a torque bound `lambda` (a fraction of the motors' peak torque), the minimum time to run
//! the path within it is found by TOPP-RA's two passes on the grid of the trajectory's samples,
//! with `b_{k+1} = b_k + 2 (s_{k+1} - s_k) u_k` and TOPP-RA's first-order interpolation (each
//! step's `u_k` keeps the torques within the bound at both `s_k` and `s_{k+1}`; with the
//! torques at `s_k` alone, the profile jumps between grid points where the samples never see it,
//! next to the rest points by orders of magnitude): a backward pass computes the controllable sets
//! `K_k` of `b_k` (2-variable linear programs, here solved exactly by Fourier-Motzkin elimination
//! of `u`), a forward pass takes the largest admissible `u_k` at every step. The minimum time
//! decreases with `lambda`; a bracketing search (Illinois regula falsi, bisection where the time
//! is unknown at one end) finds the `lambda*` at which it equals the cycle time
//! (rest to rest: `b_0 = b_N = 0`; motor speeds are kept within their maximum too). The result is
//! exact to the grid: no re-timing on this grid keeps every sample below `lambda*`.
//! `s_dot` is capped at 1000/T (1000 times the original speed) so that the programs stay bounded
//! where the path is at rest (`q' = 0`).

use pmc_kin::{CartesianTrajectory, Hint, Joints, Motion, Motor, SpeedProfile, TrajectoryError};

use super::ScheduleError;
use pmc_dyn::Dynamics;

/// `alpha u + beta b <= gamma`.
#[derive(Clone, Copy, Debug)]
struct Half {
    alpha: f64,
    beta: f64,
    gamma: f64,
}

/// The interval of `b` in `[lo, hi]` for which some `u` satisfies all constraints, by
/// Fourier-Motzkin elimination of `u`. Each constraint with `alpha != 0` is first normalised to
/// `u <= g/a - (b/a) beta` (an upper bound on `u`, `alpha > 0`) or `u >= ...` (a lower bound):
/// one division per constraint instead of two per pair, and a pair's own division only when it
/// tightens the interval (every pair of an upper and a lower bound is still checked).
fn feasible_b(cons: &[Half], mut lo: f64, mut hi: f64) -> Option<(f64, f64)> {
    // (gamma/alpha, beta/alpha) of the upper and the lower bounds on `u`.
    let mut upper = [(0.0, 0.0); MAX_CONSTRAINTS];
    let mut lower = [(0.0, 0.0); MAX_CONSTRAINTS];
    let (mut nu, mut nl) = (0, 0);
    for c in cons {
        if c.alpha > 0.0 {
            let ia = 1.0 / c.alpha;
            upper[nu] = (c.gamma * ia, c.beta * ia);
            nu += 1;
        } else if c.alpha < 0.0 {
            let ia = 1.0 / c.alpha;
            lower[nl] = (c.gamma * ia, c.beta * ia);
            nl += 1;
        } else if c.beta > 0.0 {
            hi = hi.min(c.gamma / c.beta);
        } else if c.beta < 0.0 {
            lo = lo.max(c.gamma / c.beta);
        } else if c.gamma < 0.0 {
            return None;
        }
    }
    for &(pg, pb) in &upper[..nu] {
        for &(ng, nb) in &lower[..nl] {
            // u <= pg - pb b and u >= ng - nb b: need k b <= r.
            let k = pb - nb;
            let r = pg - ng;
            if k > 0.0 {
                if r < k * hi {
                    hi = hi.min(r / k);
                }
            } else if k < 0.0 {
                if r < k * lo {
                    lo = lo.max(r / k);
                }
            } else if r < 0.0 {
                return None;
            }
        }
    }
    let tol = 1e-12 * hi.abs().max(lo.abs()).max(1e-300);
    if lo <= hi + tol {
        Some((lo.min(hi), hi))
    } else {
        None
    }
}

/// Most constraints of one grid step ([`PathDynamics::constraints`]: three torque bands of
/// eight half-planes, the next controllable set and the cap on `|u|`, two each).
const MAX_CONSTRAINTS: usize = 28;

/// The admissible interval of `u` at a given `b`.
fn u_interval(cons: &[Half], b: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for c in cons {
        let v = (c.gamma - c.beta * b) / c.alpha;
        if c.alpha > 0.0 {
            hi = hi.min(v);
        } else if c.alpha < 0.0 {
            lo = lo.max(v);
        }
    }
    (lo, hi)
}

/// The torque coefficients `tau = a u + b beta + c` at one point of the path, and the original
/// motor speed there.
#[derive(Clone, Copy, Debug)]
struct PathPoint {
    a: Joints,
    b: Joints,
    c: Joints,
    /// Original motor speeds (rad/s): `Psi_dot = qp sqrt(beta)`, for friction and speed limits.
    qp: Joints,
}

/// Torque-coefficient arrays along the path: at the grid points, and at the midpoint of every
/// grid step (collocation: the step's constant `u_k` must keep the torque within the bound there
/// too, not only at its ends).
struct PathDynamics {
    /// Grid `s_k` in [0, 1].
    s: Vec<f64>,
    at: Vec<PathPoint>,
    /// At `(s_k + s_{k+1}) / 2`.
    mid: Vec<PathPoint>,
    /// At the checkpoints inside each step (a-posteriori check).
    check: Vec<[PathPoint; 6]>,
    /// The path is at rest at both ends (`q' = 0`: a cycle from and back to a rest pose), so
    /// the path speed there is free; otherwise the motion starts and ends at rest (`b = 0`).
    free_ends: bool,
    /// Upper bound on `b` at each point (speed limits and the cap).
    b_max: Vec<f64>,
}

/// Friction torques held fixed while solving (N m), at the grid points and step midpoints.
struct Friction {
    at: Vec<Joints>,
    mid: Vec<Joints>,
}

/// A minimum-time profile on the grid.
struct Profile {
    b: Vec<f64>,
    time: f64,
}

impl PathDynamics {
    /// The coefficients on the grid `s` (`s_0 = 0`, `s_N = 1`), at the midpoints of its steps
    /// and at the checkpoints, from the path itself (the trajectory's interpolant).
    fn new(
        dynamics: &Dynamics,
        motor: &Motor,
        path: &CartesianTrajectory,
        s: Vec<f64>,
        max_speedup: f64,
    ) -> Result<Self, ScheduleError> {
        let n = s.len();
        let point = |sk: f64| path_point(dynamics, path, sk);
        let at = s
            .iter()
            .map(|&sk| point(sk))
            .collect::<Result<Vec<_>, _>>()?;
        let inside = |k: usize, theta: f64| point(s[k] + theta * (s[k + 1] - s[k]));
        let mid = (0..n - 1)
            .map(|k| inside(k, 0.5))
            .collect::<Result<Vec<_>, _>>()?;
        let check = (0..n - 1)
            .map(|k| -> Result<[PathPoint; 6], ScheduleError> {
                let mut out = [at[k]; 6];
                for (o, &theta) in out.iter_mut().zip(&CHECKPOINTS) {
                    *o = inside(k, theta)?;
                }
                Ok(out)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let b_cap = max_speedup * max_speedup;
        let b_max = at
            .iter()
            .map(|p| {
                let w = p.qp.amax();
                if w > 0.0 {
                    (motor.max_speed / w).powi(2).min(b_cap)
                } else {
                    b_cap
                }
            })
            .collect();
        let scale = at.iter().fold(0.0_f64, |m, p| m.max(p.qp.amax()));
        let free_ends = at[0].qp.amax() <= 1e-9 * scale && at[n - 1].qp.amax() <= 1e-9 * scale;
        Ok(PathDynamics {
            s,
            at,
            mid,
            check,
            b_max,
            free_ends,
        })
    }

    /// The constraints on `(u_k, b_k)` of step `k`: the torque within `lambda * limit` at
    /// `s_k`, at the step's midpoint and at `s_{k+1}` (where `b = b_k + theta d2 u_k`, TOPP-RA's
    /// first-order interpolation extended by one collocation point), `b_{k+1}` in the next
    /// controllable set `next`, and the cap on `|u|`.
    fn constraints(
        &self,
        k: usize,
        lambda: f64,
        limit: f64,
        friction: &Friction,
        next: (f64, f64),
        out: &mut Vec<Half>,
    ) {
        out.clear();
        let lim = lambda * limit;
        // |alpha u + beta b + c_m| <= lim for every motor.
        let mut band = |p: &PathPoint, f: &Joints, theta_d2: f64| {
            for m in 0..4 {
                let (alpha, beta, c) = (p.a[m] + theta_d2 * p.b[m], p.b[m], p.c[m] + f[m]);
                out.push(Half {
                    alpha,
                    beta,
                    gamma: lim - c,
                });
                out.push(Half {
                    alpha: -alpha,
                    beta: -beta,
                    gamma: lim + c,
                });
            }
        };
        band(&self.at[k], &friction.at[k], 0.0);
        if k + 1 < self.s.len() {
            let d2 = 2.0 * (self.s[k + 1] - self.s[k]);
            band(&self.mid[k], &friction.mid[k], 0.5 * d2);
            band(&self.at[k + 1], &friction.at[k + 1], d2);
            out.push(Half {
                alpha: d2,
                beta: 1.0,
                gamma: next.1,
            });
            out.push(Half {
                alpha: -d2,
                beta: -1.0,
                gamma: -next.0,
            });
            let u_cap = 2.0 * self.b_max[k].max(self.b_max[k + 1]) / d2;
            out.push(Half {
                alpha: 1.0,
                beta: 0.0,
                gamma: u_cap,
            });
            out.push(Half {
                alpha: -1.0,
                beta: 0.0,
                gamma: u_cap,
            });
        }
    }

    /// Friction torques on a speed profile `sdot` at the grid points (midpoints: the speed of
    /// the step's linear `b`).
    fn friction(&self, dynamics: &Dynamics, sdot: &[f64]) -> Friction {
        let n = self.s.len();
        Friction {
            at: (0..n)
                .map(|k| dynamics.friction_torque(&(self.at[k].qp * sdot[k])))
                .collect(),
            mid: (0..n - 1)
                .map(|k| {
                    let w = (0.5 * (sdot[k].powi(2) + sdot[k + 1].powi(2))).sqrt();
                    dynamics.friction_torque(&(self.mid[k].qp * w))
                })
                .collect(),
        }
    }

    /// TOPP-RA at bound `lambda`: the minimum-time profile, or `None` if infeasible.
    fn min_time(
        &self,
        lambda: f64,
        limit: f64,
        friction: &Friction,
        scratch: &mut Vec<Half>,
    ) -> Option<Profile> {
        let n = self.s.len();
        let mut sets = vec![(0.0, 0.0); n];
        // Backward pass: controllable sets, K_N = {0} (or free when the path is at rest there).
        let end = if self.free_ends {
            self.b_max[n - 1]
        } else {
            0.0
        };
        self.constraints(n - 1, lambda, limit, friction, (0.0, end), scratch);
        sets[n - 1] = feasible_b(scratch, 0.0, end)?;
        for k in (0..n - 1).rev() {
            self.constraints(k, lambda, limit, friction, sets[k + 1], scratch);
            sets[k] = feasible_b(scratch, 0.0, self.b_max[k])?;
        }
        if sets[0].0 > 0.0 {
            return None;
        }
        // Forward pass: greedy largest u, from the fastest controllable start if it is free.
        let mut b = vec![0.0; n];
        if self.free_ends {
            b[0] = sets[0].1;
        }
        let mut time = 0.0;
        for k in 0..n - 1 {
            self.constraints(k, lambda, limit, friction, sets[k + 1], scratch);
            let (_, u_hi) = u_interval(scratch, b[k]);
            let d2 = 2.0 * (self.s[k + 1] - self.s[k]);
            b[k + 1] = (b[k] + d2 * u_hi)
                .clamp(sets[k + 1].0, sets[k + 1].1)
                .max(0.0);
            let v = b[k].sqrt() + b[k + 1].sqrt();
            if v <= 0.0 {
                return None;
            }
            time += d2 / v;
        }
        Some(Profile { b, time })
    }
}

/// The torque coefficients at path parameter `s` (-) of `path` (normalised time, cycle = 1):
/// `Psi_dot = psi_d_0 sqrt(beta)`, `Psi_ddot = psi_dd_0 beta + psi_d_0 u / T`, so
/// `tau = (I psi_dd_0 + C psi_d_0) beta + (I psi_d_0 / T) u + gravity`.
fn path_point(
    dynamics: &Dynamics,
    path: &CartesianTrajectory,
    s: f64,
) -> Result<PathPoint, ScheduleError> {
    let period = path.duration();
    let t = s * period;
    let (x, xd, xdd) = path.state_at(t, &mut Hint::default());
    let kin = &dynamics.bodies.kin;
    let cfg = kin
        .configuration(&x)
        .map_err(|source| TrajectoryError::Kinematics {
            index: 0,
            t,
            source,
        })?;
    let js = kin.joint_state_at(&cfg, &xd, &xdd);
    let (a, b, c) = super::torque_coefficients(dynamics, &cfg, &js.psi_d, &js.psi_dd, period);
    Ok(PathPoint {
        a,
        b,
        c,
        qp: js.psi_d,
    })
}

/// Result of the optimal re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimalRetiming {
    /// The optimal bound `lambda*`: peak torque over the motors' peak rating (-).
    pub bound: f64,
    /// The re-timing: `beta_k = s_dot^2` at the grid points in normalised time (1 on the
    /// original timing), constant path acceleration between them; cycle time `T` exactly.
    pub profile: SpeedProfile,
    /// Largest torque ratio between the grid points (at the checkpoints of every step) over
    /// the bound: at most `1 + REFINE_TOLERANCE` unless the refinements ran out.
    pub between_ratio: f64,
    /// Grid points of the input (its samples); the profile's knots are these and the points
    /// added by refinement.
    pub input_points: usize,
    /// Refinements made.
    pub refinements: usize,
}

/// Relative width of the bracket at which the bisection on the bound stops.
pub const BISECTION_TOLERANCE: f64 = 1e-6;

/// Relative excess of the torque over the bound, between grid points, above which a grid step
/// is split and the problem solved again.
pub const REFINE_TOLERANCE: f64 = 2e-3;

/// Most grid refinements (each splits the steps where the bound is exceeded between points).
pub const MAX_REFINEMENTS: usize = 6;

/// Checkpoints inside each grid step, as fractions of the step, for the a-posteriori check.
const CHECKPOINTS: [f64; 6] = [0.125, 0.25, 0.375, 0.625, 0.75, 0.875];

/// The optimal re-timing of a trajectory's path (see the module documentation), on the grid of
/// its samples refined where the realising motion (constant `u_k` per step) exceeds the bound
/// between grid points by more than [`REFINE_TOLERANCE`].
pub fn optimal_retiming(
    dynamics: &Dynamics,
    motor: &Motor,
    path: &CartesianTrajectory,
    iterations: u32,
    max_speedup: f64,
) -> Result<OptimalRetiming, ScheduleError> {
    let period = path.duration();
    let mut grid: Vec<f64> = path.t().iter().map(|t| t / period).collect();
    let input_points = grid.len();
    let mut previous = None;
    for refinements in 0.. {
        let pd = PathDynamics::new(dynamics, motor, path, grid, max_speedup)?;
        let (bound, b) = pd.solve(dynamics, motor.peak_torque, iterations, previous)?;
        previous = Some(bound);
        let between = pd.between(dynamics, &b, motor.peak_torque);
        let worst = between.iter().copied().fold(0.0_f64, f64::max) / bound;
        // Split the steps over the bound and their neighbours (the profile moves there too).
        let hot = |k: usize| between[k] > bound * (1.0 + REFINE_TOLERANCE);
        let over: Vec<usize> = (0..between.len())
            .filter(|&k| hot(k) || (k > 0 && hot(k - 1)) || (k + 1 < between.len() && hot(k + 1)))
            .collect();
        if over.is_empty() || refinements == MAX_REFINEMENTS {
            return Ok(OptimalRetiming {
                bound,
                between_ratio: worst,
                input_points,
                refinements,
                profile: SpeedProfile::new(period, pd.s, &b)?,
            });
        }
        grid = split_steps(&pd.s, &over);
    }
    unreachable!("the loop returns at MAX_REFINEMENTS")
}

/// The grid with the steps `over` (sorted) split at their midpoints.
fn split_steps(s: &[f64], over: &[usize]) -> Vec<f64> {
    let mut out = Vec::with_capacity(s.len() + over.len());
    let mut next = over.iter().peekable();
    for k in 0..s.len() {
        out.push(s[k]);
        if next.peek() == Some(&&k) {
            next.next();
            out.push(0.5 * (s[k] + s[k + 1]));
        }
    }
    out
}

impl PathDynamics {
    /// The lowest bound `lambda*` and its profile `b_k` (stretched to the cycle time exactly),
    /// friction by a fixed point on the speed profile. `near`: a bound known to be close (from
    /// a coarser grid), tried as a bracket first.
    fn solve(
        &self,
        dynamics: &Dynamics,
        limit: f64,
        iterations: u32,
        near: Option<f64>,
    ) -> Result<(f64, Vec<f64>), ScheduleError> {
        let n = self.s.len();
        let mut scratch = Vec::with_capacity(32);
        // Friction on the original timing first (s_dot = 1 in normalised time).
        let mut sdot: Vec<f64> = vec![1.0; n];
        let mut best: Option<(f64, Profile)> = None;
        for pass in 0..3 {
            let friction = self.friction(dynamics, &sdot);
            // Without friction the first pass is already exact.
            if pass > 0 && friction.at.iter().all(|f| f.amax() == 0.0) {
                break;
            }
            // Lower bound: gravity and friction alone; upper: the original timing (b = 1).
            let ratio = |k: usize, beta: f64| {
                (self.at[k].b * beta + self.at[k].c + friction.at[k]).amax() / limit
            };
            let floor = (0..n).map(|k| ratio(k, 0.0)).fold(0.0_f64, f64::max);
            let original = (0..n).map(|k| ratio(k, 1.0)).fold(0.0_f64, f64::max);
            let mut lo = floor;
            let mut hi = original.max(lo) * (1.0 + 1e-9) + 1e-12;
            // `time - 1` at `lo`, when known (the profile there is feasible but too slow).
            let mut excess_lo = None;
            // Later passes and finer grids only move the bound slightly: bracket the previous
            // one (checked below).
            let width = if best.is_some() { 1e-2 } else { 2e-3 };
            if let Some(prev) = best.as_ref().map(|b| b.0).or(near) {
                let below = self.min_time(prev * (1.0 - width), limit, &friction, &mut scratch);
                if below.as_ref().is_none_or(|p| p.time > 1.0) {
                    lo = (prev * (1.0 - width)).max(floor);
                    hi = hi.min(prev * (1.0 + width)).max(lo);
                    excess_lo = below.filter(|_| lo > floor).map(|p| p.time - 1.0);
                }
            }
            // Make sure hi is feasible within T (the original speeds may exceed the limit).
            let feasible = |hi: f64, scratch: &mut Vec<Half>| {
                self.min_time(hi, limit, &friction, scratch)
                    .filter(|p| p.time <= 1.0)
            };
            let mut found = feasible(hi, &mut scratch);
            let mut grow = 0;
            while found.is_none() {
                hi *= 2.0;
                grow += 1;
                if grow > 30 {
                    return Err(ScheduleError::Optimal(
                        "no torque bound lets the path run within the cycle time (motor speeds?)"
                            .into(),
                    ));
                }
                found = feasible(hi, &mut scratch);
            }
            let Some(mut profile) = found else {
                unreachable!("the loop above ends with a profile")
            };
            // Bracketing root-finding on `time(lambda) = 1` (the minimum time decreases with
            // the bound): the Illinois variant of regula falsi where the time is known at both
            // ends, bisection where it is not (an infeasible `lo`), each trial inside the bracket
            // by at least half the tolerance. The bracket always holds an infeasible-or-slow
            // `lo` and a feasible `hi`, as in bisection, and shrinks to the same tolerance.
            let mut excess_hi = profile.time - 1.0;
            let mut last_side = 0i8;
            for _ in 0..iterations {
                super::check_interrupt()?;
                if hi - lo <= BISECTION_TOLERANCE * hi {
                    break;
                }
                let margin = 0.5 * BISECTION_TOLERANCE * hi;
                let mid = match excess_lo {
                    Some(e_lo) if e_lo > excess_hi => {
                        let x = lo + (hi - lo) * e_lo / (e_lo - excess_hi);
                        x.clamp(lo + margin, hi - margin)
                    }
                    _ => 0.5 * (lo + hi),
                };
                match self.min_time(mid, limit, &friction, &mut scratch) {
                    Some(p) if p.time <= 1.0 => {
                        hi = mid;
                        excess_hi = p.time - 1.0;
                        profile = p;
                        if last_side == 1 {
                            excess_lo = excess_lo.map(|e| 0.5 * e);
                        }
                        last_side = 1;
                    }
                    other => {
                        lo = mid;
                        excess_lo = other.map(|p| p.time - 1.0);
                        if last_side == -1 {
                            excess_hi *= 0.5;
                        }
                        last_side = -1;
                    }
                }
            }
            // Stretch uniformly to exactly the cycle time (inertial terms only shrink).
            let stretch = profile.time * profile.time;
            for b in profile.b.iter_mut() {
                *b *= stretch;
            }
            profile.time = 1.0;
            sdot = profile.b.iter().map(|b| b.sqrt()).collect();
            // The friction fixed point has settled once a pass moves the bound by less than
            // the bracket's tolerance: the next would move it less still.
            let settled = pass > 0
                && best
                    .as_ref()
                    .is_some_and(|(prev, _)| (hi - prev).abs() <= BISECTION_TOLERANCE * hi);
            best = Some((hi, profile));
            if settled {
                break;
            }
        }
        let Some((bound, profile)) = best else {
            unreachable!("the first pass always runs")
        };
        Ok((bound, profile.b))
    }

    /// The largest torque ratio at the checkpoints inside each grid step of the realising
    /// motion of `b` (constant `u_k` per step), friction included.
    fn between(&self, dynamics: &Dynamics, b: &[f64], limit: f64) -> Vec<f64> {
        (0..self.s.len() - 1)
            .map(|k| {
                let ds = self.s[k + 1] - self.s[k];
                let u = (b[k + 1] - b[k]) / (2.0 * ds);
                CHECKPOINTS
                    .iter()
                    .zip(&self.check[k])
                    .map(|(&theta, p)| {
                        let beta = b[k] + 2.0 * theta * ds * u;
                        let f = dynamics.friction_torque(&(p.qp * beta.max(0.0).sqrt()));
                        (p.a * u + p.b * beta + p.c + f).amax() / limit
                    })
                    .fold(0.0_f64, f64::max)
            })
            .collect()
    }
}
