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
//! timing; three passes change the bound by less than 1e-6 on the default robot). The reported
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
//! decreases with `lambda`; bisection finds the `lambda*` at which it equals the cycle time
//! (rest to rest: `b_0 = b_N = 0`; motor speeds are kept within their maximum too). The result is
//! exact to the grid: no re-timing on this grid keeps every sample below `lambda*`.
//! `s_dot` is capped at 1000/T (1000 times the original speed) so that the programs stay bounded
//! where the path is at rest (`q' = 0`).

use pmc_kin::{CartesianTrajectory, Joints, Motor, Pose};

use super::{Evaluated, ScheduleError};
use pmc_dyn::Dynamics;

/// `alpha u + beta b <= gamma`.
#[derive(Clone, Copy, Debug)]
struct Half {
    alpha: f64,
    beta: f64,
    gamma: f64,
}

/// The interval of `b` in `[lo, hi]` for which some `u` satisfies all constraints, by
/// Fourier-Motzkin elimination of `u`.
fn feasible_b(cons: &[Half], mut lo: f64, mut hi: f64) -> Option<(f64, f64)> {
    for c in cons.iter().filter(|c| c.alpha == 0.0) {
        if c.beta > 0.0 {
            hi = hi.min(c.gamma / c.beta);
        } else if c.beta < 0.0 {
            lo = lo.max(c.gamma / c.beta);
        } else if c.gamma < 0.0 {
            return None;
        }
    }
    for p in cons.iter().filter(|c| c.alpha > 0.0) {
        for n in cons.iter().filter(|c| c.alpha < 0.0) {
            // u <= (g_p - b_p b)/a_p and u >= (g_n - b_n b)/a_n: need k b <= r.
            let (ia, ib) = (1.0 / p.alpha, 1.0 / n.alpha);
            let k = p.beta * ia - n.beta * ib;
            let r = p.gamma * ia - n.gamma * ib;
            if k > 0.0 {
                hi = hi.min(r / k);
            } else if k < 0.0 {
                lo = lo.max(r / k);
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

/// Torque-coefficient arrays along the path.
struct PathDynamics {
    /// Grid `s_k` in [0, 1].
    s: Vec<f64>,
    a: Vec<Joints>,
    b: Vec<Joints>,
    c: Vec<Joints>,
    /// Original motor speeds (rad/s): `Psi_dot = qp sqrt(b)`, for friction and speed limits.
    qp: Vec<Joints>,
    /// Upper bound on `b` at each point (speed limits and the cap).
    b_max: Vec<f64>,
}

/// A minimum-time profile on the grid.
struct Profile {
    b: Vec<f64>,
    time: f64,
}

impl PathDynamics {
    fn new(dynamics: &Dynamics, motor: &Motor, before: &Evaluated) -> Result<Self, ScheduleError> {
        let j = &before.joint;
        let period = before.cartesian.duration();
        let n = j.len();
        let mut p = PathDynamics {
            s: Vec::with_capacity(n),
            a: Vec::with_capacity(n),
            b: Vec::with_capacity(n),
            c: Vec::with_capacity(n),
            qp: Vec::with_capacity(n),
            b_max: Vec::with_capacity(n),
        };
        let b_cap = 1e6; // s_dot at most 1000 times the original speed
        for k in 0..n {
            let cfg = dynamics
                .configuration(&j.psi()[k])
                .map_err(pmc_dyn::DynError::from)?;
            // In normalised time (cycle = 1): Psi_dot = psi_d_0 sqrt(b),
            // Psi_ddot = psi_dd_0 b + psi_d_0 u / T, so tau = (I psi_dd_0 + C psi_d_0) b
            // + (I psi_d_0 / T) u + gravity.
            let qp = j.psi_d()[k];
            let qpp = j.psi_dd()[k];
            let tb = dynamics.inverse_dynamics_at(&cfg, &qp, &qpp);
            p.s.push(j.t()[k] / period);
            p.a.push(dynamics.mass_matrix_at(&cfg) * qp / period);
            p.b.push(tb.inertial + tb.velocity_product);
            p.c.push(tb.gravity + tb.external);
            let w = qp.amax();
            p.b_max.push(if w > 0.0 {
                (motor.max_speed / w).powi(2).min(b_cap)
            } else {
                b_cap
            });
            p.qp.push(qp);
        }
        Ok(p)
    }

    fn constraints(
        &self,
        k: usize,
        lambda: f64,
        limit: f64,
        friction: &[Joints],
        next: (f64, f64),
        out: &mut Vec<Half>,
    ) {
        out.clear();
        let lim = lambda * limit;
        for m in 0..4 {
            let (a, b, c) = (self.a[k][m], self.b[k][m], self.c[k][m] + friction[k][m]);
            out.push(Half {
                alpha: a,
                beta: b,
                gamma: lim - c,
            });
            out.push(Half {
                alpha: -a,
                beta: -b,
                gamma: lim + c,
            });
        }
        if k + 1 < self.s.len() {
            let d2 = 2.0 * (self.s[k + 1] - self.s[k]);
            // TOPP-RA's first-order interpolation: the step's u_k must also keep the torques
            // within the bound at s_{k+1}, where b_{k+1} = b + d2 u. Without it the profile can
            // jump between grid points (huge u next to rest points) that the samples never see.
            for m in 0..4 {
                let (a, b, c) = (
                    self.a[k + 1][m] + d2 * self.b[k + 1][m],
                    self.b[k + 1][m],
                    self.c[k + 1][m] + friction[k + 1][m],
                );
                out.push(Half {
                    alpha: a,
                    beta: b,
                    gamma: lim - c,
                });
                out.push(Half {
                    alpha: -a,
                    beta: -b,
                    gamma: lim + c,
                });
            }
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

    /// TOPP-RA at bound `lambda`: the minimum-time profile, or `None` if infeasible.
    fn min_time(
        &self,
        lambda: f64,
        limit: f64,
        friction: &[Joints],
        scratch: &mut Vec<Half>,
    ) -> Option<Profile> {
        let n = self.s.len();
        let mut sets = vec![(0.0, 0.0); n];
        // Backward pass: controllable sets, K_N = {0}.
        self.constraints(n - 1, lambda, limit, friction, (0.0, 0.0), scratch);
        sets[n - 1] = feasible_b(scratch, 0.0, 0.0)?;
        for k in (0..n - 1).rev() {
            self.constraints(k, lambda, limit, friction, sets[k + 1], scratch);
            sets[k] = feasible_b(scratch, 0.0, self.b_max[k])?;
        }
        if sets[0].0 > 0.0 {
            return None;
        }
        // Forward pass: greedy largest u.
        let mut b = vec![0.0; n];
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

/// Result of the optimal re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimalRetiming {
    /// The optimal bound `lambda*`: peak torque over the motors' peak rating (-).
    pub bound: f64,
    /// `b_k = s_dot^2` at the grid points in normalised time (1 on the original timing).
    pub b: Vec<f64>,
    /// The re-timed trajectory: same poses, cycle time `T` exactly.
    pub trajectory: CartesianTrajectory,
}

/// The optimal re-timing of an evaluated trajectory (see the module documentation).
pub fn optimal_retiming(
    dynamics: &Dynamics,
    motor: &Motor,
    before: &Evaluated,
    iterations: u32,
) -> Result<OptimalRetiming, ScheduleError> {
    let path = PathDynamics::new(dynamics, motor, before)?;
    let n = path.s.len();
    let period = before.cartesian.duration();
    let limit = motor.peak_torque;
    let mut scratch = Vec::with_capacity(16);
    // Friction on the original timing first (s_dot = 1 in normalised time).
    let mut sdot: Vec<f64> = vec![1.0; n];
    let mut best: Option<(f64, Profile)> = None;
    for pass in 0..3 {
        let friction: Vec<Joints> = (0..n)
            .map(|k| dynamics.friction_torque(&(path.qp[k] * sdot[k])))
            .collect();
        // Without friction the first pass is already exact.
        if pass > 0 && friction.iter().all(|f| f.amax() == 0.0) {
            break;
        }
        // Lower bound: gravity and friction alone.
        let floor = (0..n)
            .map(|k| (path.c[k] + friction[k]).amax() / limit)
            .fold(0.0_f64, f64::max);
        let mut lo = floor;
        let mut hi = before.effort.peak_torque_ratio.max(lo) * (1.0 + 1e-9) + 1e-12;
        // Later passes only move the bound slightly: bracket the previous one (checked below).
        if let Some((prev, _)) = &best {
            if path
                .min_time(prev * 0.99, limit, &friction, &mut scratch)
                .is_none_or(|p| p.time > 1.0)
            {
                lo = (prev * 0.99).max(floor);
                hi = hi.min(prev * 1.01).max(lo);
            }
        }
        // Make sure hi is feasible within T (the original speeds may exceed the limit).
        let mut found = path
            .min_time(hi, limit, &friction, &mut scratch)
            .filter(|p| p.time <= 1.0);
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
            found = path
                .min_time(hi, limit, &friction, &mut scratch)
                .filter(|p| p.time <= 1.0);
        }
        let mut profile = found.expect("checked above");
        for _ in 0..iterations {
            if hi - lo <= 1e-10 * hi {
                break;
            }
            let mid = 0.5 * (lo + hi);
            match path.min_time(mid, limit, &friction, &mut scratch) {
                Some(p) if p.time <= 1.0 => {
                    hi = mid;
                    profile = p;
                }
                _ => lo = mid,
            }
        }
        // Stretch uniformly to exactly the cycle time (inertial terms only shrink).
        let stretch = profile.time * profile.time;
        for b in profile.b.iter_mut() {
            *b *= stretch;
        }
        profile.time = 1.0;
        sdot = profile.b.iter().map(|b| b.sqrt()).collect();
        best = Some((hi, profile));
    }
    let (bound, profile) = best.expect("three passes ran");
    let b = profile.b;
    // New clock and the re-timed trajectory: x' = x_dot T, x'' = x_ddot T^2 along s.
    let traj = &before.cartesian;
    let mut t = Vec::with_capacity(n);
    t.push(0.0);
    for k in 0..n - 1 {
        let d = path.s[k + 1] - path.s[k];
        let prev = t[k];
        t.push(prev + 2.0 * d * period / (b[k].sqrt() + b[k + 1].sqrt()));
    }
    let total = t[n - 1];
    for v in t.iter_mut() {
        *v *= period / total;
    }
    t[n - 1] = period;
    let (mut xd, mut xdd) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let u = if k + 1 < n {
            (b[k + 1] - b[k]) / (2.0 * (path.s[k + 1] - path.s[k]))
        } else {
            (b[k] - b[k - 1]) / (2.0 * (path.s[k] - path.s[k - 1]))
        };
        // b, u are in normalised time (cycle = 1); in seconds divide by T^2.
        let (bs, us) = (b[k] / (period * period), u / (period * period));
        let xp: Pose = traj.xd()[k] * period;
        let xpp: Pose = traj.xdd()[k] * (period * period);
        xd.push(xp * bs.sqrt());
        xdd.push(xpp * bs + xp * us);
    }
    let trajectory = CartesianTrajectory::new(t, traj.x().to_vec(), xd, xdd)?;
    Ok(OptimalRetiming {
        bound,
        b,
        trajectory,
    })
}
