//! `optimal`: the lowest peak torque reachable by any monotone re-parameterisation of a fixed
//! path within its duration (Verscheure et al. 2009; TOPP-RA, Pham & Pham 2018), for any number
//! of joints.
//!
//! In the variables of [`super::source`] (`beta = (ds/dsigma)^2`, here written `b`, and
//! `u = d2s/dsigma2`, normalised time), the torque along any re-timing is, per joint `m`,
//! `tau_m = a_m u + b_m b + c_m + f_m`. For a torque bound `lambda` (a fraction of each joint's
//! peak torque) the minimum time to run the path within it is found by TOPP-RA's two passes on a
//! grid, with `b_{k+1} = b_k + 2 (s_{k+1} - s_k) u_k` and TOPP-RA's first-order interpolation
//! extended by one collocation point (each step's `u_k` keeps the torques within the bound at
//! `s_k`, at the step's midpoint and at `s_{k+1}`; with `s_k` alone the profile jumps between
//! grid points where the samples never see it): a backward pass computes the controllable sets
//! `K_k` of `b_k` (2-variable linear programs, solved exactly by Fourier-Motzkin elimination of
//! `u`), a forward pass takes the largest admissible `u_k` at every step. The minimum time
//! decreases with `lambda`; a bracketing search (Illinois regula falsi, bisection where the time
//! is unknown at one end) finds the `lambda*` at which it equals the duration. The result is
//! exact to the grid: no re-timing on this grid keeps every point below `lambda*`. The search
//! starts from gravity and friction alone (`b = u = 0`) at its lower end, which bounds most
//! paths but not every one (a pendulum swinging from rest pushes its fall and brakes its rise
//! with less than gravity's torque at the ends): where no trial moved that end, the duration
//! is tried at it, and where it holds there the search goes on from 0.
//!
//! - **Friction** depends on `s_dot = sqrt(b)`, which would make the rows non-linear: `f_m(s)` is
//!   evaluated on the previous speed profile and held fixed while solving (a fixed point,
//!   started from the original timing on the samples' grid and from the coarser grid's profile
//!   on a refined one; at most three passes, stopping once a pass moves the bound by less than
//!   [`BISECTION_TOLERANCE`] relative).
//! - **Ends.** Where the path is at rest at both ends (`q' = 0`: a cycle from and back to a rest
//!   pose, or a move on a rest-to-rest time law) the path speed there is free (`b_0` and `b_N`
//!   each up to its bound: the joints stand still whatever it is). A periodic path that moves
//!   through its seam ([`PathSource::periodic`]: a cycle run over and over) keeps its path
//!   speed there, `b_0 = b_N`, the largest such profile (below). Any other path starts and ends
//!   at rest (`b_0 = b_N = 0`).
//! - **The seam.** At a bound `lambda` (friction fixed) and a seam value `v` (-), TOPP-RA's
//!   passes with `K_N` within `[0, v]` and from `b_0 = min(v, max K_0)` give a profile `P(v)`;
//!   its residual is `r(v) = v - min(b_0, b_N) >= 0`. Every step's rows are linear in
//!   `(b_k, b_{k+1})`, so the admissible profiles form a convex polytope and their end pairs
//!   `(b_0, b_N)` a convex polygon `Q`; the periodic seam values `{v : (v, v) in Q}` are an
//!   interval `[v_lo, v_hi]`, and `r = 0` exactly there (`b_0 = b_N = v`). The forward pass
//!   takes the largest `b_{k+1}` from the largest `b_k` (TOPP-RA's optimality argument), so
//!   `min(b_0, b_N)` is concave and nondecreasing in `v`: `r` is convex, piecewise linear, and
//!   `v_hi` its largest root. From `v_0 = min(b_max,0, b_max,N)` (the cap on `b` at the seam)
//!   each step takes the lower of the fixed-point step `v - r(v)` and the secant step through
//!   the last two `(v, r)`; for a convex `r` neither passes `v_hi`, so `v` decreases
//!   monotonically to it (the secant exactly on a linear piece of `r`). It stops at
//!   `r <= SEAM_TOLERANCE v` ([`SEAM_TOLERANCE`]): the profile is admissible, `b_0` and `b_N`
//!   agree to the tolerance, and every periodic profile lies below it. Each step costs a
//!   backward and a forward pass, as a rest-to-rest solve does; on the paths tried the first
//!   step from the cap lands on `v_hi` and the second confirms it. At most
//!   [`MAX_SEAM_ITERATIONS`] steps: a bound at which `v` does not settle counts as infeasible
//!   (the search moves its lower end there, so that the bound it returns is still one a
//!   periodic profile reaches), and [`minimum_time`] returns [`PathError::Infeasible`]. The
//!   search's lower end is 0, not gravity alone: a path moving through its seam may offset
//!   gravity by its path acceleration everywhere (a pendulum turning freely: bound 0). At
//!   `lambda*` the fastest profile is stretched uniformly to the duration, as for the other
//!   ends, unless the stretch (which scales the inertial torques, not gravity's) leaves the
//!   bound at the collocation points, as where the profile makes them cancel: then a bisection
//!   on the seam value (the passes with `K_N = {v}` from `b_0 = v`, slower as `v` falls) finds
//!   the periodic profile that takes the duration. A solve of a cycle moving through its seam
//!   costs about twice a rest-to-rest one (1.8 times the instructions on a two-link arm's
//!   circle of 200 samples, callgrind).
//! - **Speed and acceleration limits** are rows of the same programs: `qp_m^2 b <= qdot_max^2`
//!   bounds `b` at each point, `|qpp_m b + qp_m u / T| <= qddot_max,m` is linear in `(u, b)`.
//!   `s_dot` is also capped at `max_speedup` times the original speed, so that the programs stay
//!   bounded where the path is at rest.
//! - **Between grid points** the realising motion (constant `u_k` per step) is checked at six
//!   points of every step; steps where it exceeds the bound by more than [`REFINE_TOLERANCE`]
//!   are split, with their neighbours, and the problem solved again (at most
//!   [`MAX_REFINEMENTS`] times).

use pmc_kin::SpeedProfile;

use super::error::check_interrupt;
use super::source::{Known, PathSource, Points};
use super::{Limits, PathError};

/// Relative width of the bracket at which the bisection on the bound stops.
pub const BISECTION_TOLERANCE: f64 = 1e-6;

/// Relative excess of the torque over the bound, between grid points, above which a grid step
/// is split and the problem solved again.
pub const REFINE_TOLERANCE: f64 = 2e-3;

/// Most grid refinements (each splits the steps where the bound is exceeded between points).
pub const MAX_REFINEMENTS: usize = 6;

/// Most iterations on the seam value of a periodic path moving through its seam, each a
/// backward and a forward pass (see the module documentation).
pub const MAX_SEAM_ITERATIONS: usize = 40;

/// Relative residual `(v - min(b_0, b_N)) / v` of the seam value `v` at which the seam
/// iteration stops: the profile's `b_0` and `b_N` agree to it.
pub const SEAM_TOLERANCE: f64 = 1e-9;

/// Checkpoints inside each grid step, as fractions of the step, for the a-posteriori check.
const CHECKPOINTS: [f64; 6] = [0.125, 0.25, 0.375, 0.625, 0.75, 0.875];

/// Settings of [`optimal`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptimalSettings {
    /// Most steps of the search on the bound (each a TOPP-RA solve).
    pub iterations: u32,
    /// Cap on the path speed, as a multiple of the original timing's (-).
    pub max_speedup: f64,
}

impl Default for OptimalSettings {
    fn default() -> Self {
        OptimalSettings {
            iterations: 40,
            max_speedup: 10.0,
        }
    }
}

/// Result of the optimal re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimalRetiming {
    /// The optimal bound `lambda*`: peak torque over the joints' peak torque (-), on the grid.
    pub bound: f64,
    /// The re-timing: `beta_k = s_dot^2` at the grid points in normalised time (1 on the
    /// original timing), constant path acceleration between them; duration `T` exactly.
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

/// The optimal re-timing of `source`'s path within its duration (see the module
/// documentation), on the grid of its samples refined where the realising motion exceeds the
/// bound between grid points.
pub fn optimal(
    source: &dyn PathSource,
    limits: &Limits,
    settings: &OptimalSettings,
) -> Result<OptimalRetiming, PathError> {
    check(source, limits, settings)?;
    let period = source.duration();
    let mut grid: Vec<f64> = source.samples().to_vec();
    let input_points = grid.len();
    let mut previous = None;
    // The previous grid's path speed `s_dot` at its points, where a refined grid starts its
    // friction.
    let mut speeds: Option<Vec<f64>> = None;
    // The previous grid, whose points a refined one keeps.
    let mut coarser: Option<Grid> = None;
    for refinements in 0.. {
        let pd = {
            let mut known = Known::default();
            if let Some(g) = &coarser {
                g.remember(&mut known);
            }
            Grid::new(source, limits, grid, settings.max_speedup, &known)?
        };
        let coarse = coarser.as_ref().zip(speeds.as_deref());
        let (bound, b) = pd.solve(
            settings.iterations,
            previous,
            coarse.map(|(g, v)| (g.s.as_slice(), v)),
        )?;
        previous = Some(bound);
        speeds = Some(b.iter().map(|v| v.sqrt()).collect::<Vec<f64>>());
        let between = pd.between(&b);
        let worst = between.iter().copied().fold(0.0_f64, f64::max) / bound;
        // Split the steps over the bound and their neighbours (the profile moves there too).
        let hot = |k: usize| between[k] > bound * (1.0 + REFINE_TOLERANCE);
        let over: Vec<usize> = (0..between.len())
            .filter(|&k| hot(k) || (k > 0 && hot(k - 1)) || (k + 1 < between.len() && hot(k + 1)))
            .collect();
        if over.is_empty() || refinements == MAX_REFINEMENTS {
            let profile = SpeedProfile::new(period, pd.s, &b).map_err(|e| PathError::Solver {
                solver: "reachability",
                status: format!("its profile is not a re-timing: {e}"),
            })?;
            return Ok(OptimalRetiming {
                bound,
                between_ratio: worst,
                input_points,
                refinements,
                profile,
            });
        }
        grid = split_steps(&pd.s, &over);
        coarser = Some(pd);
    }
    unreachable!("the loop returns at MAX_REFINEMENTS")
}

/// The minimum time to run a path within its limits: TOPP-RA's own question.
#[derive(Clone, Debug, PartialEq)]
pub struct MinimumTime {
    /// The minimum time (s) on the grid of the path's samples.
    pub time: f64,
    /// The fastest re-timing: `beta_k = s_dot^2` at the samples, constant path acceleration
    /// between them; duration `time`.
    pub profile: SpeedProfile,
}

/// The minimum time to run `source`'s path with every joint within `limits` (torque, speed,
/// acceleration), between the ends of [`optimal`]'s (periodic for a cycle moving through its
/// seam), TOPP-RA's two passes at the torque limits themselves (`lambda = 1`) on the grid
/// of the path's samples, friction by the same fixed point on the speed profile as [`optimal`]'s.
/// The path speed is capped at `max_speedup` times the original timing's, which bounds it
/// where the path rests (a time below `duration / max_speedup` is not reached).
///
/// It certifies [`optimal`]'s bound: at `lambda*` times the torque limits the minimum time is
/// the duration (to the grid).
pub fn minimum_time(
    source: &dyn PathSource,
    limits: &Limits,
    settings: &OptimalSettings,
) -> Result<MinimumTime, PathError> {
    check(source, limits, settings)?;
    let grid = Grid::new(
        source,
        limits,
        source.samples().to_vec(),
        settings.max_speedup,
        &Known::default(),
    )?;
    let (time, b) = grid.fastest()?;
    let period = source.duration() * time;
    // The profile in the normalised time of its own duration: `s_dot` scales by `time`.
    let b: Vec<f64> = b.iter().map(|v| v * time * time).collect();
    let profile = SpeedProfile::new(period, grid.s, &b).map_err(|e| PathError::Solver {
        solver: "reachability",
        status: format!("its profile is not a re-timing: {e}"),
    })?;
    Ok(MinimumTime {
        time: period,
        profile,
    })
}

/// The checks [`optimal`] and [`minimum_time`] make of their arguments.
fn check(
    source: &dyn PathSource,
    limits: &Limits,
    settings: &OptimalSettings,
) -> Result<(), PathError> {
    limits.validate(source.dof())?;
    source.friction().validate(source.dof())?;
    let s = settings.max_speedup;
    if !(s.is_finite() && s > 0.0) {
        return Err(PathError::Invalid {
            key: "max_speedup".into(),
            value: s,
            reason: "must be positive and finite",
        });
    }
    Ok(())
}

/// `v0` (at the increasing points `s0`) interpolated linearly at the increasing points `s`.
fn interpolate(s0: &[f64], v0: &[f64], s: &[f64]) -> Vec<f64> {
    let mut k = 0;
    s.iter()
        .map(|&x| {
            while k + 2 < s0.len() && s0[k + 1] <= x {
                k += 1;
            }
            let w = ((x - s0[k]) / (s0[k + 1] - s0[k])).clamp(0.0, 1.0);
            v0[k] + w * (v0[k + 1] - v0[k])
        })
        .collect()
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

/// `alpha u + beta b <= gamma`.
#[derive(Clone, Copy, Debug)]
struct Half {
    alpha: f64,
    beta: f64,
    gamma: f64,
}

/// Scratch space of one solve: the rows of a step and their normalised bounds on `u`.
struct Scratch {
    rows: Vec<Half>,
    upper: Bounds,
    lower: Bounds,
    /// Every step's rows of the backward pass, which the forward pass reads again (the same
    /// bound, friction and next controllable set): step `k`'s are `steps[span[k]..span[k + 1]]`
    /// in the order the backward pass stores them (`span` indexed from the last step).
    steps: Vec<Half>,
    span: Vec<(usize, usize)>,
    /// The controllable sets `K_k` of the last backward pass.
    sets: Vec<(f64, f64)>,
}

impl Scratch {
    fn new(dof: usize) -> Self {
        let rows = 3 * 4 * dof + 4;
        Scratch {
            rows: Vec::with_capacity(rows),
            upper: Vec::with_capacity(rows),
            lower: Vec::with_capacity(rows),
            steps: Vec::new(),
            span: Vec::new(),
            sets: Vec::new(),
        }
    }

    /// Step `k`'s rows kept by the backward pass.
    fn step(&self, k: usize) -> &[Half] {
        let (a, b) = self.span[k];
        &self.steps[a..b]
    }
}

/// Bounds `u <= g - s b` (or `u >= g - s b`) as `(g, s)`.
type Bounds = Vec<(f64, f64)>;

/// The interval of `b` in `[lo, hi]` for which some `u` satisfies all rows, by Fourier-Motzkin
/// elimination of `u`. Each row with `alpha != 0` is first normalised to `u <= g/a - (b/a) beta`
/// (an upper bound on `u`, `alpha > 0`) or `u >= ...` (a lower bound): one division per row
/// instead of two per pair. The ends of the interval are then found by walking the envelopes
/// ([`envelope_end`]: a few passes over the rows instead of one over every pair of an upper
/// and a lower bound); where the walk does not end on a non-empty interval (an empty or
/// nearly empty set), every pair is checked ([`pairwise`]), which decides the tolerance.
/// `upper` and `lower` are workspaces.
fn feasible_b(
    rows: &[Half],
    (upper, lower): (&mut Bounds, &mut Bounds),
    mut lo: f64,
    mut hi: f64,
) -> Option<(f64, f64)> {
    upper.clear();
    lower.clear();
    for c in rows {
        if c.alpha > 0.0 {
            let ia = 1.0 / c.alpha;
            upper.push((c.gamma * ia, c.beta * ia));
        } else if c.alpha < 0.0 {
            let ia = 1.0 / c.alpha;
            lower.push((c.gamma * ia, c.beta * ia));
        } else if c.beta > 0.0 {
            hi = hi.min(c.gamma / c.beta);
        } else if c.beta < 0.0 {
            lo = lo.max(c.gamma / c.beta);
        } else if c.gamma < 0.0 {
            return None;
        }
    }
    let walked = envelope_end(upper, lower, hi, lo, 1.0)
        .and_then(|top| envelope_end(upper, lower, lo, top, -1.0).map(|bottom| (bottom, top)));
    let (lo, hi) = match walked {
        Some(ends) => ends,
        None => pairwise(upper, lower, lo, hi)?,
    };
    let tol = 1e-12 * hi.abs().max(lo.abs()).max(1e-300);
    if lo <= hi + tol {
        Some((lo.min(hi), hi))
    } else {
        None
    }
}

/// Most steps of [`envelope_end`]'s walk (one or two on the PMC's paths).
const MAX_WALK: usize = 16;

/// An end of the set of `b` where the lowest upper bound on `u`, `min_i (pg_i - pb_i b)`, is
/// at least the highest lower bound, `max_j (ng_j - nb_j b)`: the upper end (`dir = 1`), from
/// `from` down to no further than `limit`, or the lower end (`dir = -1`), from `from` up. At
/// `b`, the bounds that are lowest and highest there are the pair that binds first; if it is
/// violated at `b`, its crossing `b = (pg - ng) / (pb - nb)` is the next `b` (the difference of
/// the envelopes is concave, so the walk never passes the end). The crossing is the one a pair
/// check of that pair computes. `None` where the set looks empty beyond `limit`, or the walk
/// does not settle (the caller then checks every pair).
fn envelope_end(
    upper: &[(f64, f64)],
    lower: &[(f64, f64)],
    from: f64,
    limit: f64,
    dir: f64,
) -> Option<f64> {
    if upper.is_empty() || lower.is_empty() {
        return Some(from);
    }
    let mut b = from;
    for _ in 0..MAX_WALK {
        let (mut pg, mut pb, mut low) = (0.0, 0.0, f64::INFINITY);
        for &(g, s) in upper {
            let v = g - s * b;
            if v < low {
                (pg, pb, low) = (g, s, v);
            }
        }
        let (mut ng, mut nb, mut high) = (0.0, 0.0, f64::NEG_INFINITY);
        for &(g, s) in lower {
            let v = g - s * b;
            if v > high {
                (ng, nb, high) = (g, s, v);
            }
        }
        if !(low.is_finite() && high.is_finite()) {
            return None;
        }
        // The binding pair's row on b: k b <= r.
        let (k, r) = (pb - nb, pg - ng);
        if !(r < k * b) {
            return Some(b);
        }
        // Violated at b: its crossing lies beyond b in the walk's direction, or nothing does.
        if !(dir * k > 0.0) {
            return None;
        }
        let next = r / k;
        if !(dir * (b - next) > 0.0) || dir * (next - limit) < 0.0 {
            return None;
        }
        b = next;
    }
    None
}

/// The interval of `b` in `[lo, hi]` from every pair of an upper and a lower bound on `u`
/// (`u <= pg - pb b` and `u >= ng - nb b`: `(pb - nb) b <= pg - ng`); a pair's division only
/// when it tightens the interval. `None` where a pair of parallel bounds leaves no `u`.
fn pairwise(
    upper: &[(f64, f64)],
    lower: &[(f64, f64)],
    mut lo: f64,
    mut hi: f64,
) -> Option<(f64, f64)> {
    for &(pg, pb) in upper {
        for &(ng, nb) in lower {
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
    Some((lo, hi))
}

/// The admissible interval of `u` at a given `b`.
fn u_interval(rows: &[Half], b: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for c in rows {
        let v = (c.gamma - c.beta * b) / c.alpha;
        if c.alpha > 0.0 {
            hi = hi.min(v);
        } else if c.alpha < 0.0 {
            lo = lo.max(v);
        }
    }
    (lo, hi)
}

/// The path's coefficients on one grid: at the grid points, at the midpoint of every step
/// (collocation) and at the checkpoints inside each step (the a-posteriori check).
struct Grid<'a> {
    source: &'a dyn PathSource,
    limits: &'a Limits,
    /// Grid `s_k` in [0, 1].
    s: Vec<f64>,
    at: Points,
    /// At `(s_k + s_{k+1}) / 2`.
    mid: Points,
    /// At the checkpoints of step `k`: rows `6 k .. 6 k + 6`.
    check: Points,
    /// How the re-timing ends.
    ends: Ends,
    /// Upper bound on `b` at each point (speed limits and the cap).
    b_max: Vec<f64>,
}

/// Friction torques held fixed while solving (N m), at the grid points and step midpoints,
/// `dof` values per point.
struct Friction {
    at: Vec<f64>,
    mid: Vec<f64>,
}

/// A minimum-time profile on the grid.
struct Profile {
    b: Vec<f64>,
    time: f64,
}

/// The point a fraction `theta` into grid step `k`.
fn inside(s: &[f64], k: usize, theta: f64) -> f64 {
    s[k] + theta * (s[k + 1] - s[k])
}

/// Why a bound admits no profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stuck {
    /// The controllable sets empty at this grid point.
    At(usize),
    /// A periodic path's seam value did not settle in [`MAX_SEAM_ITERATIONS`].
    Seam,
}

/// How a re-timing on a [`Grid`] ends (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ends {
    /// The path is at rest at both ends (`q' = 0`): the path speed there is free.
    Free,
    /// From rest to rest: `b_0 = b_N = 0`.
    Rest,
    /// A cycle moving through its seam: `b_0 = b_N`, the largest such.
    Seam,
}

impl<'a> Grid<'a> {
    fn new(
        source: &'a dyn PathSource,
        limits: &'a Limits,
        s: Vec<f64>,
        max_speedup: f64,
        known: &Known<'_>,
    ) -> Result<Self, PathError> {
        let n = s.len();
        // The sample at or before each grid point (for errors).
        let samples = source.samples();
        let index = |x: f64| samples.partition_point(|&v| v <= x).saturating_sub(1);
        let at_s: Vec<(f64, usize)> = s.iter().map(|&x| (x, index(x))).collect();
        let mid_s: Vec<(f64, usize)> = (0..n - 1)
            .map(|k| (inside(&s, k, 0.5), index(s[k])))
            .collect();
        let check_s: Vec<(f64, usize)> = (0..n - 1)
            .flat_map(|k| CHECKPOINTS.iter().map(move |&th| (k, th)))
            .map(|(k, th)| (inside(&s, k, th), index(s[k])))
            .collect();
        let at = Points::of(source, &at_s, known)?;
        let mid = Points::of(source, &mid_s, known)?;
        let check = Points::of(source, &check_s, known)?;
        let b_cap = max_speedup * max_speedup;
        let b_max = (0..n)
            .map(|k| {
                let mut b = b_cap;
                for (m, &w) in at.qp(k).iter().enumerate() {
                    if w != 0.0 {
                        b = b.min((limits.speed_of(m) / w.abs()).powi(2));
                    }
                }
                b
            })
            .collect();
        let ends = if at.at_rest_at_ends() {
            Ends::Free
        } else if source.periodic() {
            Ends::Seam
        } else {
            Ends::Rest
        };
        Ok(Grid {
            source,
            limits,
            s,
            at,
            mid,
            check,
            ends,
            b_max,
        })
    }

    /// Every point evaluated on this grid, by its `s`.
    fn remember<'g>(&'g self, known: &mut Known<'g>) {
        let n = self.s.len();
        self.at.remember(self.s.iter().copied(), known);
        self.mid
            .remember((0..n - 1).map(|k| inside(&self.s, k, 0.5)), known);
        self.check.remember(
            (0..n - 1).flat_map(|k| CHECKPOINTS.iter().map(move |&th| inside(&self.s, k, th))),
            known,
        );
    }

    /// The rows on `(u_k, b_k)` of step `k`: the torque within `lambda` of each joint's limit
    /// at `s_k`, at the step's midpoint and at `s_{k+1}` (where `b = b_k + theta d2 u_k`), the
    /// acceleration limits at the same points, `b_{k+1}` in the next controllable set `next`,
    /// and the cap on `|u|`, appended to `out`.
    fn rows(
        &self,
        k: usize,
        lambda: f64,
        friction: &Friction,
        next: (f64, f64),
        out: &mut Vec<Half>,
    ) {
        let dof = self.source.dof();
        self.band(
            &self.at,
            k,
            &friction.at[k * dof..(k + 1) * dof],
            0.0,
            lambda,
            out,
        );
        if k + 1 < self.s.len() {
            let d2 = 2.0 * (self.s[k + 1] - self.s[k]);
            let mid = &friction.mid[k * dof..(k + 1) * dof];
            self.band(&self.mid, k, mid, 0.5 * d2, lambda, out);
            let end = &friction.at[(k + 1) * dof..(k + 2) * dof];
            self.band(&self.at, k + 1, end, d2, lambda, out);
            self.link(k, d2, next, out);
        }
    }

    /// At point `i` of `p`, `theta_d2` (`theta d2`) into its step, with friction `f`:
    /// `|alpha u + beta b + c_m + f_m| <= lambda tau_peak,m` for every joint, and the
    /// acceleration limits `|qp_m u / T + qpp_m b| <= qddot_max,m`, with `b` at the point
    /// `b_k + theta d2 u`, appended to `out`.
    fn band(
        &self,
        p: &Points,
        i: usize,
        f: &[f64],
        theta_d2: f64,
        lambda: f64,
        out: &mut Vec<Half>,
    ) {
        let limits = self.limits;
        let (a, b, c) = (p.a(i), p.b(i), p.c(i));
        let joints = a.iter().zip(b).zip(c).zip(f).zip(&limits.torque);
        for ((((&a, &b), &c), &f), &peak) in joints {
            let lim = lambda * peak;
            let (alpha, beta, c) = (a + theta_d2 * b, b, c + f);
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
        if let Some(acc) = &limits.acceleration {
            let inv_t = 1.0 / self.source.duration();
            let (qp, qpp) = (p.qp(i), p.qpp(i));
            for m in 0..self.source.dof() {
                let (alpha, beta) = (qp[m] * inv_t + theta_d2 * qpp[m], qpp[m]);
                out.push(Half {
                    alpha,
                    beta,
                    gamma: acc[m],
                });
                out.push(Half {
                    alpha: -alpha,
                    beta: -beta,
                    gamma: acc[m],
                });
            }
        }
    }

    /// Step `k`'s link to the next point (`d2 = 2 (s_{k+1} - s_k)`): `b_{k+1} = b_k + d2 u_k`
    /// in the next controllable set `next`, and the cap on `|u_k|`, appended to `out`.
    fn link(&self, k: usize, d2: f64, next: (f64, f64), out: &mut Vec<Half>) {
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

    /// Friction torques on a speed profile `sdot` at the grid points (midpoints: the speed of
    /// the step's linear `b`).
    fn friction(&self, sdot: &[f64]) -> Friction {
        let (n, dof) = (self.s.len(), self.source.dof());
        let fr = self.source.friction();
        let mut at = Vec::with_capacity(n * dof);
        for k in 0..n {
            at.extend(
                self.at
                    .qp(k)
                    .iter()
                    .enumerate()
                    .map(|(m, &q)| fr.torque(m, q * sdot[k])),
            );
        }
        let mut mid = Vec::with_capacity((n - 1) * dof);
        for k in 0..n - 1 {
            let w = (0.5 * (sdot[k].powi(2) + sdot[k + 1].powi(2))).sqrt();
            mid.extend(
                self.mid
                    .qp(k)
                    .iter()
                    .enumerate()
                    .map(|(m, &q)| fr.torque(m, q * w)),
            );
        }
        Friction { at, mid }
    }

    /// TOPP-RA at bound `lambda`: the minimum-time profile within the path's ends, or why the
    /// bound admits none.
    fn min_time(
        &self,
        lambda: f64,
        friction: &Friction,
        sc: &mut Scratch,
    ) -> Result<Profile, Stuck> {
        let n = self.s.len();
        match self.ends {
            Ends::Seam => self.periodic_min_time(lambda, friction, sc),
            Ends::Free | Ends::Rest => {
                let free = self.ends == Ends::Free;
                let end = if free { self.b_max[n - 1] } else { 0.0 };
                self.backward(lambda, friction, (0.0, end), sc)?;
                if sc.sets[0].0 > 0.0 {
                    return Err(Stuck::At(0));
                }
                // From the fastest controllable start, or from rest.
                self.forward(if free { sc.sets[0].1 } else { 0.0 }, sc)
            }
        }
    }

    /// The largest periodic profile at bound `lambda` (`b_0 = b_N`): the iteration on the seam
    /// value `v` of the module documentation, from the cap on `b` at the seam down, each step
    /// the lower of the fixed-point step `min(b_0, b_N)` and the secant step on the residual
    /// `r(v) = v - min(b_0, b_N)` through the last two values (convex, so that neither passes
    /// the largest root), until `r <= SEAM_TOLERANCE v`.
    fn periodic_min_time(
        &self,
        lambda: f64,
        friction: &Friction,
        sc: &mut Scratch,
    ) -> Result<Profile, Stuck> {
        let n = self.s.len();
        let mut v = self.b_max[0].min(self.b_max[n - 1]);
        // The previous seam value and its residual.
        let mut last: Option<(f64, f64)> = None;
        for _ in 0..MAX_SEAM_ITERATIONS {
            self.backward(lambda, friction, (0.0, v), sc)?;
            let (lo, hi) = sc.sets[0];
            let b0 = v.min(hi);
            if b0 < lo {
                // No start at or below v reaches the end at or below v.
                return Err(Stuck::At(0));
            }
            let p = self.forward(b0, sc)?;
            let next = p.b[0].min(p.b[n - 1]);
            let r = v - next;
            if r <= SEAM_TOLERANCE * v {
                return Ok(p);
            }
            let step = seam_step(v, next, last);
            last = Some((v, r));
            v = step;
        }
        Err(Stuck::Seam)
    }

    /// The profile `fastest` at bound `lambda` (its time at most 1) brought to the duration
    /// exactly: stretched uniformly (`b` times `time^2`: the inertial torques shrink, gravity's
    /// and friction's stay), or, for a cycle moving through its seam where the stretched
    /// profile leaves the bound at the collocation points (a profile whose path acceleration
    /// offsets gravity), the periodic profile of [`Self::periodic_in_duration`].
    fn to_duration(
        &self,
        lambda: f64,
        friction: &Friction,
        fastest: Profile,
        sc: &mut Scratch,
    ) -> Profile {
        let stretched = |mut p: Profile| {
            let stretch = p.time * p.time;
            for b in p.b.iter_mut() {
                *b *= stretch;
            }
            p.time = 1.0;
            p
        };
        if self.ends != Ends::Seam || fastest.time >= 1.0 {
            return stretched(fastest);
        }
        let uniform = stretched(Profile {
            b: fastest.b.clone(),
            time: fastest.time,
        });
        if self.collocation_peak(&uniform.b, friction) <= lambda * (1.0 + BISECTION_TOLERANCE) {
            return uniform;
        }
        stretched(self.periodic_in_duration(lambda, friction, fastest, sc))
    }

    /// The largest torque ratio of the profile `b` where the rows hold it: at both ends and
    /// the midpoint of every step, with the step's constant path acceleration, friction fixed.
    fn collocation_peak(&self, b: &[f64], friction: &Friction) -> f64 {
        let dof = self.source.dof();
        let (at, mid) = (&friction.at, &friction.mid);
        (0..self.s.len() - 1)
            .map(|k| {
                let u = (b[k + 1] - b[k]) / (2.0 * (self.s[k + 1] - self.s[k]));
                let b_mid = 0.5 * (b[k] + b[k + 1]);
                let start = self.ratio(&self.at, k, u, b[k], |m| at[k * dof + m]);
                let middle = self.ratio(&self.mid, k, u, b_mid, |m| mid[k * dof + m]);
                let end = self.ratio(&self.at, k + 1, u, b[k + 1], |m| at[(k + 1) * dof + m]);
                start.max(middle).max(end)
            })
            .fold(0.0_f64, f64::max)
    }

    /// A periodic profile at bound `lambda` that takes the duration, from the fastest one
    /// `fastest` (time below 1): the seam value `v` between 0 and the fastest's, by bisection
    /// on `time(v) = 1`, each trial the passes with `K_N = {v}` from `b_0 = v` (the largest
    /// profile through `v` at the seam, slower as `v` falls, none below the lowest periodic
    /// seam value). The uniform stretch of a fast periodic profile to the duration scales its
    /// inertial torques but not gravity's, so that where the profile makes them cancel (a
    /// pendulum turning freely) the stretched one leaves the bound. At most
    /// [`MAX_SEAM_ITERATIONS`] trials, to [`SEAM_TOLERANCE`] of `v`; the slowest profile found
    /// within the duration (`fastest` if none).
    fn periodic_in_duration(
        &self,
        lambda: f64,
        friction: &Friction,
        fastest: Profile,
        sc: &mut Scratch,
    ) -> Profile {
        let top = fastest.b[0];
        let (mut lo, mut hi) = (0.0, top);
        let mut best = fastest;
        for _ in 0..MAX_SEAM_ITERATIONS {
            if hi - lo <= SEAM_TOLERANCE * top {
                break;
            }
            let v = 0.5 * (lo + hi);
            let trial = self
                .backward(lambda, friction, (v, v), sc)
                .ok()
                .filter(|()| sc.sets[0].0 <= v && v <= sc.sets[0].1)
                .and_then(|()| self.forward(v, sc).ok());
            match trial {
                Some(p) if p.time <= 1.0 => {
                    hi = v;
                    best = p;
                }
                _ => lo = v,
            }
        }
        best
    }

    /// TOPP-RA's backward pass at bound `lambda`: the controllable sets `K_k` into `sc.sets`,
    /// from `K_N` within `end`, every step's rows kept in `sc` for the forward pass.
    fn backward(
        &self,
        lambda: f64,
        friction: &Friction,
        end: (f64, f64),
        sc: &mut Scratch,
    ) -> Result<(), Stuck> {
        let n = self.s.len();
        sc.sets.clear();
        sc.sets.resize(n, (0.0, 0.0));
        sc.rows.clear();
        self.rows(n - 1, lambda, friction, end, &mut sc.rows);
        let bounds = (&mut sc.upper, &mut sc.lower);
        sc.sets[n - 1] = feasible_b(&sc.rows, bounds, end.0, end.1).ok_or(Stuck::At(n - 1))?;
        sc.steps.clear();
        sc.span.clear();
        sc.span.resize(n, (0, 0));
        for k in (0..n - 1).rev() {
            // Step k's rows, kept for the forward pass.
            let start = sc.steps.len();
            self.rows(k, lambda, friction, sc.sets[k + 1], &mut sc.steps);
            let bounds = (&mut sc.upper, &mut sc.lower);
            sc.sets[k] =
                feasible_b(&sc.steps[start..], bounds, 0.0, self.b_max[k]).ok_or(Stuck::At(k))?;
            sc.span[k] = (start, sc.steps.len());
        }
        Ok(())
    }

    /// TOPP-RA's forward pass from `b_0 = b0` on the sets of the last [`Self::backward`]: the
    /// largest admissible `u_k` at every step, and the profile's time.
    fn forward(&self, b0: f64, sc: &Scratch) -> Result<Profile, Stuck> {
        let n = self.s.len();
        let mut b = vec![0.0; n];
        b[0] = b0;
        let mut time = 0.0;
        for k in 0..n - 1 {
            let (_, u_hi) = u_interval(sc.step(k), b[k]);
            let d2 = 2.0 * (self.s[k + 1] - self.s[k]);
            b[k + 1] = (b[k] + d2 * u_hi)
                .clamp(sc.sets[k + 1].0, sc.sets[k + 1].1)
                .max(0.0);
            let v = b[k].sqrt() + b[k + 1].sqrt();
            if v <= 0.0 {
                return Err(Stuck::At(k));
            }
            time += d2 / v;
        }
        Ok(Profile { b, time })
    }

    /// The largest torque ratio `max_m |tau_m| / tau_peak,m` at point `i` of `p`.
    fn ratio(&self, p: &Points, i: usize, u: f64, beta: f64, f: impl Fn(usize) -> f64) -> f64 {
        let (a, b, c) = (p.a(i), p.b(i), p.c(i));
        (0..self.source.dof())
            .map(|m| (a[m] * u + b[m] * beta + c[m] + f(m)).abs() / self.limits.torque[m])
            .fold(0.0_f64, f64::max)
    }
}

impl Grid<'_> {
    /// The lowest bound `lambda*` and its profile `b_k` (stretched to the duration exactly),
    /// friction by a fixed point on the speed profile. `near`: a bound known to be close (from
    /// a coarser grid), tried as a bracket first.
    fn solve(
        &self,
        iterations: u32,
        near: Option<f64>,
        coarser: Option<(&[f64], &[f64])>,
    ) -> Result<(f64, Vec<f64>), PathError> {
        let n = self.s.len();
        let mut sc = Scratch::new(self.source.dof());
        // Friction on the coarser grid's speed profile (interpolated), or on the original
        // timing first (s_dot = 1 in normalised time).
        let mut sdot: Vec<f64> = match coarser {
            Some((s0, v0)) => interpolate(s0, v0, &self.s),
            None => vec![1.0; n],
        };
        let mut best: Option<(f64, Profile)> = None;
        for pass in 0..3 {
            let friction = self.friction(&sdot);
            // Without friction the first pass is already exact.
            if pass > 0 && friction.at.iter().all(|&f| f == 0.0) {
                break;
            }
            let (bound, profile) = self.bound(
                &friction,
                iterations,
                best.as_ref().map(|b| b.0).or(near),
                best.is_some(),
                &mut sc,
            )?;
            let profile = self.to_duration(bound, &friction, profile, &mut sc);
            sdot = profile.b.iter().map(|b| b.sqrt()).collect();
            // The friction fixed point has settled once a pass moves the bound by less than
            // the bracket's tolerance: the next would move it less still.
            let settled = pass > 0
                && best
                    .as_ref()
                    .is_some_and(|(prev, _)| (bound - prev).abs() <= BISECTION_TOLERANCE * bound);
            best = Some((bound, profile));
            if settled {
                break;
            }
        }
        let Some((bound, profile)) = best else {
            unreachable!("the first pass always runs")
        };
        Ok((bound, profile.b))
    }

    /// The minimum time at the torque limits (normalised: 1 is the duration) and its profile
    /// `b_k` in the duration's normalised time, friction by a fixed point on the speed profile
    /// (at most three passes, until the time moves by less than [`BISECTION_TOLERANCE`]).
    fn fastest(&self) -> Result<(f64, Vec<f64>), PathError> {
        let mut sc = Scratch::new(self.source.dof());
        let mut sdot: Vec<f64> = vec![1.0; self.s.len()];
        let mut best: Option<Profile> = None;
        for pass in 0..3 {
            let friction = self.friction(&sdot);
            if pass > 0 && friction.at.iter().all(|&f| f == 0.0) {
                break;
            }
            let p = self
                .min_time(1.0, &friction, &mut sc)
                .map_err(|stuck| self.stuck(stuck))?;
            sdot = p.b.iter().map(|b| b.sqrt()).collect();
            let settled = best
                .as_ref()
                .is_some_and(|q| (p.time - q.time).abs() <= BISECTION_TOLERANCE * p.time);
            best = Some(p);
            if settled {
                break;
            }
        }
        let Some(p) = best else {
            unreachable!("the first pass always runs")
        };
        Ok((p.time, p.b))
    }

    /// The lowest bound at fixed friction, and its minimum-time profile (within the duration):
    /// a bracketing root-finding on `time(lambda) = 1` (the minimum time decreases with the
    /// bound), the Illinois variant of regula falsi where the time is known at both ends,
    /// bisection where it is not (an infeasible `lo`), each trial inside the bracket by at least
    /// half the tolerance. The bracket always holds an infeasible-or-slow `lo` and a feasible
    /// `hi`, and shrinks to [`BISECTION_TOLERANCE`]. `prev`: a bound known to be close (`later`:
    /// from the previous friction pass, else from a coarser grid), tried as a bracket first.
    fn bound(
        &self,
        friction: &Friction,
        iterations: u32,
        prev: Option<f64>,
        later: bool,
        sc: &mut Scratch,
    ) -> Result<(f64, Profile), PathError> {
        let (lo, hi, excess_lo) = self.bracket(friction, prev, later, sc);
        let (hi, mut profile) = self.feasible_top(hi, friction, sc)?;
        let mut br = Bracket {
            lo,
            hi,
            excess_lo,
            excess_hi: profile.time - 1.0,
            last_side: 0,
        };
        self.narrow(&mut br, &mut profile, (friction, iterations), sc)?;
        // A lower end no trial moved was never shown infeasible or slow (gravity alone need not
        // bound a path whose motion may offset it: a pendulum swinging from rest): where the
        // duration holds at it, the bound lies below, and the search goes on from 0.
        if br.lo == lo && lo > 0.0 {
            if let Ok(p) = self.min_time(lo, friction, sc) {
                if p.time <= 1.0 {
                    br = Bracket {
                        lo: 0.0,
                        hi: lo,
                        excess_lo: None,
                        excess_hi: p.time - 1.0,
                        last_side: 0,
                    };
                    profile = p;
                    self.narrow(&mut br, &mut profile, (friction, iterations), sc)?;
                }
            }
        }
        Ok((br.hi, profile))
    }

    /// Shrinks `br` to [`BISECTION_TOLERANCE`] (at most `iterations` trials), `profile` the
    /// minimum-time profile at its upper end.
    fn narrow(
        &self,
        br: &mut Bracket,
        profile: &mut Profile,
        (friction, iterations): (&Friction, u32),
        sc: &mut Scratch,
    ) -> Result<(), PathError> {
        for _ in 0..iterations {
            check_interrupt()?;
            if br.hi - br.lo <= BISECTION_TOLERANCE * br.hi {
                break;
            }
            let mid = br.trial();
            if let Some(p) = br.update(mid, self.min_time(mid, friction, sc)) {
                *profile = p;
            }
        }
        Ok(())
    }

    /// The search's first bracket `(lo, hi, time - 1 at lo if known)`: from the torques of
    /// gravity and friction alone (`b = u = 0`; 0 for a cycle moving through its seam, whose
    /// speed there never vanishes, so that its velocity terms may offset gravity) to those of
    /// the original timing (`b = 1`), or around `prev` where the bound just below it is
    /// infeasible or slow (`later`: a wider bracket).
    fn bracket(
        &self,
        friction: &Friction,
        prev: Option<f64>,
        later: bool,
        sc: &mut Scratch,
    ) -> (f64, f64, Option<f64>) {
        let n = self.s.len();
        let dof = self.source.dof();
        let ratio =
            |k: usize, beta: f64| self.ratio(&self.at, k, 0.0, beta, |m| friction.at[k * dof + m]);
        let floor = match self.ends {
            Ends::Seam => 0.0,
            Ends::Free | Ends::Rest => (0..n).map(|k| ratio(k, 0.0)).fold(0.0_f64, f64::max),
        };
        let original = (0..n).map(|k| ratio(k, 1.0)).fold(0.0_f64, f64::max);
        let mut lo = floor;
        let mut hi = original.max(lo) * (1.0 + 1e-9) + 1e-12;
        let mut excess_lo = None;
        // Later passes and finer grids only move the bound slightly: bracket the previous
        // one (checked below).
        let width = if later { 1e-2 } else { 2e-3 };
        if let Some(prev) = prev {
            let below = self.min_time(prev * (1.0 - width), friction, sc).ok();
            if below.as_ref().is_none_or(|p| p.time > 1.0) {
                lo = (prev * (1.0 - width)).max(floor);
                hi = hi.min(prev * (1.0 + width)).max(lo);
                excess_lo = below.filter(|_| lo > floor).map(|p| p.time - 1.0);
            }
        }
        (lo, hi, excess_lo)
    }

    /// The first `hi` at or above the given one that is feasible within the duration, and its
    /// profile. The original timing may not be (its speeds over the limits, or not at rest
    /// where the re-timing must start and end), and its torques may be no scale at all (a path
    /// without gravity at constant speed): after the first trial, `hi` grows from the largest
    /// torque any coefficient gives at `u = b = 1`, doubling, at most 40 times.
    fn feasible_top(
        &self,
        mut hi: f64,
        friction: &Friction,
        sc: &mut Scratch,
    ) -> Result<(f64, Profile), PathError> {
        let dof = self.source.dof();
        let scale = (0..self.s.len())
            .map(|k| {
                let (a, b, c) = (self.at.a(k), self.at.b(k), self.at.c(k));
                (0..dof)
                    .map(|m| (a[m].abs() + b[m].abs() + c[m].abs()) / self.limits.torque[m])
                    .fold(0.0_f64, f64::max)
            })
            .fold(0.0_f64, f64::max);
        let mut grow = 0;
        loop {
            match self.min_time(hi, friction, sc) {
                Ok(p) if p.time <= 1.0 => return Ok((hi, p)),
                outcome => {
                    grow += 1;
                    if grow > 40 {
                        return Err(self.infeasible(hi, outcome));
                    }
                    hi = (hi * 2.0).max(scale);
                }
            }
        }
    }

    /// Why the torque limits themselves admit no profile ([`Self::fastest`]).
    fn stuck(&self, stuck: Stuck) -> PathError {
        match stuck {
            Stuck::At(k) => PathError::Infeasible {
                index: k,
                s: self.s[k],
                reason: "the torque limits (with the speed and acceleration limits, if any) \
                         leave no path speed here"
                    .into(),
            },
            Stuck::Seam => PathError::Infeasible {
                index: 0,
                s: 0.0,
                reason: format!(
                    "the path speed at the seam of the cycle did not settle in \
                     {MAX_SEAM_ITERATIONS} iterations"
                ),
            },
        }
    }

    /// Why no torque bound up to `hi` lets the path run within the duration: the speed or
    /// acceleration limits, or the cap on the path speed (a torque bound so large does not bind),
    /// with the grid point where the controllable sets empty, or the time they need.
    fn infeasible(&self, hi: f64, outcome: Result<Profile, Stuck>) -> PathError {
        let what = match (
            self.limits.speed.is_some(),
            self.limits.acceleration.is_some(),
        ) {
            (true, true) => "the speed and acceleration limits",
            (true, false) => "the speed limits",
            (false, true) => "the acceleration limits",
            (false, false) => "the cap on the path speed (max_speedup)",
        };
        let (index, reason) = match outcome {
            Err(Stuck::At(k)) => (
                k,
                format!("{what} leave no path speed here, at any torque bound up to {hi:.3e} of the torque limits"),
            ),
            Err(Stuck::Seam) => (
                0,
                format!("the path speed at the seam of the cycle did not settle in {MAX_SEAM_ITERATIONS} iterations, at any torque bound up to {hi:.3e} of the torque limits"),
            ),
            Ok(p) => {
                // The slowest point: where the speed bound on `b` is lowest.
                let k = (0..self.b_max.len())
                    .min_by(|&i, &j| self.b_max[i].total_cmp(&self.b_max[j]))
                    .unwrap_or(0);
                (
                    k,
                    format!(
                        "{what} need {:.4} times the duration (slowest here), at any torque bound",
                        p.time
                    ),
                )
            }
        };
        PathError::Infeasible {
            index,
            s: self.s[index],
            reason,
        }
    }

    /// The largest torque ratio at the checkpoints inside each grid step of the realising
    /// motion of `b` (constant `u_k` per step), friction included.
    fn between(&self, b: &[f64]) -> Vec<f64> {
        let fr = self.source.friction();
        (0..self.s.len() - 1)
            .map(|k| {
                let ds = self.s[k + 1] - self.s[k];
                let u = (b[k + 1] - b[k]) / (2.0 * ds);
                CHECKPOINTS
                    .iter()
                    .enumerate()
                    .map(|(j, &theta)| {
                        let i = CHECKPOINTS.len() * k + j;
                        let beta = b[k] + 2.0 * theta * ds * u;
                        let w = beta.max(0.0).sqrt();
                        let qp = self.check.qp(i);
                        self.ratio(&self.check, i, u, beta, |m| fr.torque(m, qp[m] * w))
                    })
                    .fold(0.0_f64, f64::max)
            })
            .collect()
    }
}

/// The next seam value after `v`, whose profile's `min(b_0, b_N)` is `next` (`r = v - next`),
/// `last` the previous value and its residual: the lower of the fixed-point step `next` and the
/// secant step through `(v0, r0)` and `(v, r)` (where the residuals differ by more than their
/// rounding), at least 0.
fn seam_step(v: f64, next: f64, last: Option<(f64, f64)>) -> f64 {
    let r = v - next;
    match last {
        Some((v0, r0)) if r0 - r > 64.0 * f64::EPSILON * v0 => {
            next.min(v - r * (v0 - v) / (r0 - r)).max(0.0)
        }
        _ => next,
    }
}

/// The bracket of [`Grid::bound`]'s search: `lo` infeasible or too slow (`excess_lo`, `time - 1`
/// there, when known), `hi` feasible within the duration (`excess_hi = time - 1 <= 0`), and
/// the side that moved last (`1`: `hi`, `-1`: `lo`), for the Illinois halving.
struct Bracket {
    lo: f64,
    hi: f64,
    excess_lo: Option<f64>,
    excess_hi: f64,
    last_side: i8,
}

impl Bracket {
    /// The next trial: regula falsi where the time is known at both ends, else the midpoint;
    /// at least half the tolerance inside the bracket.
    fn trial(&self) -> f64 {
        let (lo, hi) = (self.lo, self.hi);
        let margin = 0.5 * BISECTION_TOLERANCE * hi;
        match self.excess_lo {
            Some(e_lo) if e_lo > self.excess_hi => {
                let x = lo + (hi - lo) * e_lo / (e_lo - self.excess_hi);
                x.clamp(lo + margin, hi - margin)
            }
            _ => 0.5 * (lo + hi),
        }
    }

    /// The bracket after the trial `mid` and its outcome; the profile if `mid` is the new `hi`.
    /// Moving the same side twice halves the other side's excess (Illinois).
    fn update(&mut self, mid: f64, outcome: Result<Profile, Stuck>) -> Option<Profile> {
        match outcome {
            Ok(p) if p.time <= 1.0 => {
                self.hi = mid;
                self.excess_hi = p.time - 1.0;
                if self.last_side == 1 {
                    self.excess_lo = self.excess_lo.map(|e| 0.5 * e);
                }
                self.last_side = 1;
                Some(p)
            }
            other => {
                self.lo = mid;
                self.excess_lo = other.ok().map(|p| p.time - 1.0);
                if self.last_side == -1 {
                    self.excess_hi *= 0.5;
                }
                self.last_side = -1;
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pair of rows checked, as Fourier-Motzkin elimination states it: the reference
    /// for [`feasible_b`]'s walk along the envelopes.
    fn by_pairs(rows: &[Half], mut lo: f64, mut hi: f64) -> Option<(f64, f64)> {
        for c in rows.iter().filter(|c| c.alpha == 0.0) {
            if c.beta > 0.0 {
                hi = hi.min(c.gamma / c.beta);
            } else if c.beta < 0.0 {
                lo = lo.max(c.gamma / c.beta);
            } else if c.gamma < 0.0 {
                return None;
            }
        }
        for p in rows.iter().filter(|c| c.alpha > 0.0) {
            for n in rows.iter().filter(|c| c.alpha < 0.0) {
                // u <= (gp - bp b) / ap and u >= (gn - bn b) / an.
                let k = p.beta / p.alpha - n.beta / n.alpha;
                let r = p.gamma / p.alpha - n.gamma / n.alpha;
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
        (lo <= hi + tol).then_some((lo.min(hi), hi))
    }

    #[test]
    fn walking_the_envelopes_finds_the_pairs_interval() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut sc = Scratch::new(4);
        let (mut some, mut none) = (0, 0);
        for _ in 0..20_000 {
            // A step's rows as `Grid::rows` makes them: per point and joint a torque band
            // `|alpha u + beta b + c| <= lim`, then the next set and the cap on `|u|`.
            sc.rows.clear();
            for _ in 0..12 {
                let alpha = uniform() - 0.5;
                let beta = 2.0 * uniform() - 1.0;
                let c = 0.6 * uniform() - 0.3;
                let lim = 0.3 + 0.2 * uniform();
                sc.rows.push(Half {
                    alpha,
                    beta,
                    gamma: lim - c,
                });
                sc.rows.push(Half {
                    alpha: -alpha,
                    beta: -beta,
                    gamma: lim + c,
                });
            }
            let d2 = 0.002 + 0.01 * uniform();
            let (n0, n1) = (uniform(), 2.0 * uniform());
            let cap = 2.0 * 4.0 / d2;
            for (alpha, beta, gamma) in [(d2, 1.0, n1), (-d2, -1.0, -n0), (1.0, 0.0, cap)] {
                sc.rows.push(Half { alpha, beta, gamma });
            }
            sc.rows.push(Half {
                alpha: -1.0,
                beta: 0.0,
                gamma: cap,
            });
            let want = by_pairs(&sc.rows, 0.0, 4.0);
            let got = feasible_b(&sc.rows, (&mut sc.upper, &mut sc.lower), 0.0, 4.0);
            match (got, want) {
                (Some(g), Some(w)) => {
                    some += 1;
                    let scale = w.1.abs().max(1e-12);
                    assert!(
                        (g.0 - w.0).abs() <= 1e-12 * scale && (g.1 - w.1).abs() <= 1e-12 * scale,
                        "{g:?} against the pairs' {w:?}"
                    );
                }
                (None, None) => none += 1,
                other => panic!("{other:?}"),
            }
        }
        assert!(some > 1000 && none > 1000, "{some} feasible, {none} empty");
    }

    /// [`seam_step`]'s iteration on `min(b_0, b_N) = f(v)` from `v0` until the residual is
    /// within [`SEAM_TOLERANCE`]: the values visited.
    fn seam_iterates(f: impl Fn(f64) -> f64, v0: f64) -> Vec<f64> {
        let (mut v, mut last, mut seen) = (v0, None, vec![v0]);
        for _ in 0..MAX_SEAM_ITERATIONS {
            let next = f(v);
            let r = v - next;
            if r <= SEAM_TOLERANCE * v {
                break;
            }
            let step = seam_step(v, next, last);
            last = Some((v, r));
            v = step;
            seen.push(v);
        }
        seen
    }

    #[test]
    fn the_seam_steps_never_pass_the_largest_root_and_end_on_it() {
        // Concave, nondecreasing, f(v) = v up to the root 1.7 and below v above it (the residual
        // r = v - f convex, with a positive slope at the root, as on a polygon's edge): slopes
        // close to 1 (where the fixed-point step alone takes thousands of steps), a kink, a
        // curve (many pieces).
        let root = 1.7;
        type Case = (&'static str, Box<dyn Fn(f64) -> f64>);
        let cases: [Case; 4] = [
            (
                "slope 0.999",
                Box::new(move |v: f64| v.min(root + 0.999 * (v - root))),
            ),
            (
                "slope 0.5",
                Box::new(move |v: f64| v.min(root + 0.5 * (v - root))),
            ),
            (
                "two pieces",
                Box::new(move |v: f64| v.min(root + 0.99 * (v - root)).min(5.0 + 0.2 * (v - 5.0))),
            ),
            (
                "curved",
                Box::new(move |v: f64| {
                    let x = v - root;
                    v.min(v - 0.01 * x - 0.01 * x * x)
                }),
            ),
        ];
        for (name, f) in cases {
            let seen = seam_iterates(&f, 100.0);
            let end = *seen.last().expect("a value");
            eprintln!("{name}: {} seam values, the last {end:.12}", seen.len());
            assert!(seen.windows(2).all(|w| w[1] <= w[0]), "{name}: {seen:?}");
            // Not below the root but by the secant's rounding (there the profile is periodic,
            // its seam value that much lower).
            assert!(
                seen.iter().all(|&v| v >= root * (1.0 - 1e-7)),
                "{name}: passes the root: {seen:?}"
            );
            assert!(
                (end - root).abs() <= 1e-8 * root && seen.len() < MAX_SEAM_ITERATIONS,
                "{name}: {} steps to {end}",
                seen.len()
            );
        }
        // Linear pieces end in at most two secant steps after the first.
        assert!(seam_iterates(|v: f64| v.min(root + 0.999 * (v - root)), 100.0).len() <= 4);
    }

    /// One joint's coefficients, periodic in `s` (no robot: any such set is a path's), on
    /// `n + 1` points, a cycle.
    fn synthetic(n: usize, shape: [f64; 4]) -> crate::path::PathProblem {
        use std::f64::consts::TAU;
        let s: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
        let [a1, b1, c0, c1] = shape;
        let a: Vec<f64> = s.iter().map(|&x| 0.6 + a1 * (TAU * x).sin()).collect();
        let b: Vec<f64> = s.iter().map(|&x| b1 * (TAU * x).cos()).collect();
        let c: Vec<f64> = s.iter().map(|&x| c0 + c1 * (TAU * x + 0.4).cos()).collect();
        let qp: Vec<f64> = a.iter().map(|a| a * 2.0).collect();
        let qpp = vec![0.0; s.len()];
        let fields = crate::path::Fields {
            a: &a,
            b: &b,
            c: &c,
            qp: &qp,
            qpp: &qpp,
        };
        crate::path::PathProblem::new(s, 1, fields, 1.0, crate::path::Friction::none())
            .expect("the coefficients")
            .with_periodic(true)
    }

    /// Whether a profile with `b_0 = b_N = v` exists on `grid` at bound `lambda`.
    fn through(grid: &Grid, friction: &Friction, lambda: f64, v: f64, sc: &mut Scratch) -> bool {
        grid.backward(lambda, friction, (v, v), sc).is_ok()
            && sc.sets[0].0 <= v
            && v <= sc.sets[0].1
    }

    #[test]
    fn the_seam_value_is_the_largest_periodic_one_by_a_scan() {
        let limits = Limits::uniform(1, 1.0, None);
        let mut checked = 0;
        for shape in [
            [0.3, 0.4, 0.1, 0.5],
            [0.5, -0.3, 0.0, 0.8],
            [0.1, 0.9, 0.3, 0.2],
            [0.4, 0.0, -0.2, 0.6],
        ] {
            let problem = synthetic(120, shape);
            let grid = Grid::new(
                &problem,
                &limits,
                problem.samples().to_vec(),
                10.0,
                &Known::default(),
            )
            .expect("the grid");
            assert_eq!(grid.ends, Ends::Seam);
            let friction = grid.friction(&vec![1.0; grid.s.len()]);
            let mut sc = Scratch::new(1);
            let periodic = |lambda, v, sc: &mut Scratch| through(&grid, &friction, lambda, v, sc);
            for lambda in [0.6, 0.9, 1.3, 2.0] {
                let Ok(p) = grid.min_time(lambda, &friction, &mut sc) else {
                    continue;
                };
                let (b0, bn) = (p.b[0], p.b[p.b.len() - 1]);
                assert!(
                    (b0 - bn).abs() <= 1e-8 * b0,
                    "{shape:?} {lambda}: {b0} {bn}"
                );
                // The scan: 4000 seam values up to the cap; the largest periodic one.
                let cap = grid.b_max[0];
                let step = cap / 4000.0;
                let top = (0..=4000)
                    .map(|i| i as f64 * step)
                    .filter(|&v| periodic(lambda, v, &mut sc))
                    .fold(f64::NAN, f64::max);
                assert!(
                    (top - b0).abs() <= step * 1.000_001,
                    "{shape:?} at {lambda}: scan {top}, iteration {b0}"
                );
                // And sharply: just below the seam value periodic, just above not.
                assert!(
                    periodic(lambda, b0 * (1.0 - 1e-6), &mut sc),
                    "{shape:?} {lambda}"
                );
                assert!(
                    !periodic(lambda, b0 * (1.0 + 1e-6), &mut sc),
                    "{shape:?} {lambda}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 8, "{checked}");
    }
}
