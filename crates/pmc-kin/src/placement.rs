//! Placement of the Adept cycle in the workspace: where to put the cycle so that the robot
//! reaches every pose of it, best conditioned.
//!
//! The cycle's *centre* `c = [x_c, y_c, z_c]` (m) is the middle of its horizontal move at the
//! pick height ([`AdeptCycle::centre`]); placing the cycle at `c` translates it rigidly
//! ([`AdeptCycle::centred_at`]), its shape, turn and gripper angle `phi` unchanged. A placement
//! is scored on `n` poses `x_k` of the cycle (the way out, `t_k = k T / (2 (n - 1))`; the way
//! back retraces it) by `(m, kappa_max)`, compared in that order:
//! - `m`: the poses missed, those out of reach or within [`crate::kinematics::SINGULARITY_TOLERANCE`]
//!   of a singularity, with a condition number above the caller's bound `kappa_bound`, or where
//!   `det(dPsi/dx)` changes sign from the pose before (a singularity crossed between them);
//! - `kappa_max = max_k kappa(dPsi/dx (x_k))`, the worst 2-norm condition number (-) of the
//!   Jacobian over the reached poses.
//!
//! The search runs over the box that can hold the centre of a reachable cycle
//! ([`search_box`]): each limb's collar must lie within `r + l` of its drive axis, so
//! `|x_c + o_2| < r + l`, `|y_c + o_1| < r + l` and the collar heights within `r + l` of the
//! axes (`o_i` the collar offsets; the heights move with `phi` by `q phi / (2 pi)`), on the side
//! of the axes where the cycle's own centre has its collars (below them for a hanging
//! peppermill: the mirror image above is the same linkage upside down, not the robot as
//! built). First a
//! coarse grid of [`GRID`]`^3` centres, then, from the best of them (or the cycle's own centre,
//! if better), a compass search: the six neighbours at `+-h` along each axis, moving to the best
//! that scores better, halving `h` (from half the grid's spacing) when none does, down to
//! [`STEP_MIN`]. The search scores [`SEARCH_SAMPLES`] poses; the winner and the cycle's own
//! centre are scored again on the `samples` poses of [`AdeptCycle::sample`] (the instants the
//! pipeline checks) and the better is kept, so that the placement is never worse conditioned
//! than the cycle's own on those samples.
//!
//! Cost, in kinematics evaluations (an inverse kinematics, a Jacobian, its SVD and determinant):
//! at most `(GRID^3 + 1 + 6 s) SEARCH_SAMPLES + 2 samples`, with `s` the compass steps (at most
//! [`MAX_STEPS`]), about `(729 + 1 + 6 * 30) * 33 + 2 * 1001 = 32,000` with the defaults; but a
//! placement's scoring stops at the pose where it can no longer beat the best so far, so that
//! most cost a few poses. [`Placement::evaluations`] counts them: 6,550 for the default robot
//! (`cargo test --release -p pmc-kin --test placement -- --nocapture`), kinematics only.

use crate::adept::AdeptCycle;
use crate::kinematics::{Kinematics, Pose};

/// Centres per axis of the coarse grid.
pub const GRID: usize = 9;

/// Poses of the way out scored during the search.
pub const SEARCH_SAMPLES: usize = 33;

/// Smallest compass step (m): the placement's resolution.
pub const STEP_MIN: f64 = 1e-4;

/// Most compass steps (moves and halvings together).
pub const MAX_STEPS: usize = 200;

/// The chosen placement of a cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// The centre `[x_c, y_c, z_c]` (m).
    pub centre: [f64; 3],
    /// The worst condition number over the caller's samples at that centre (-).
    pub worst_condition: f64,
    /// Whether it is the cycle's own centre (the search found none better).
    pub own: bool,
    /// Kinematics evaluations the search cost.
    pub evaluations: usize,
}

/// The box searched for the centre: `[min, max]` per axis (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchBox {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// No placement within the box reaches the whole cycle.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "no placement of the cycle within x in [{:.3}, {:.3}] m, y in [{:.3}, {:.3}] m, \
     z in [{:.3}, {:.3}] m (where both collars are within r + l = {reach:.3} m of their axes) \
     reaches all {samples} poses within the condition bound {bound:e}: the best, centred at \
     [{:.3}, {:.3}, {:.3}] m, misses {missed}",
    .within.min[0], .within.max[0], .within.min[1], .within.max[1], .within.min[2],
    .within.max[2], .best[0], .best[1], .best[2]
)]
pub struct NoPlacement {
    /// The box searched.
    pub within: SearchBox,
    /// `r + l` (m).
    pub reach: f64,
    /// Poses scored.
    pub samples: usize,
    /// The condition bound.
    pub bound: f64,
    /// The best centre found (m).
    pub best: [f64; 3],
    /// The poses it misses.
    pub missed: usize,
}

impl AdeptCycle {
    /// The centre of the cycle: the middle of its horizontal move at the pick height (m).
    pub fn centre(&self) -> [f64; 3] {
        let h = 0.5 * self.width;
        [
            self.start[0] + h * self.direction.cos(),
            self.start[1] + h * self.direction.sin(),
            self.start[2],
        ]
    }

    /// The same cycle translated so that its centre is at `c` (m).
    pub fn centred_at(&self, c: [f64; 3]) -> AdeptCycle {
        let now = self.centre();
        let mut out = self.clone();
        for i in 0..3 {
            out.start[i] += c[i] - now[i];
        }
        out
    }
}

/// A placement's score: poses missed, then the worst condition number.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Score {
    missed: usize,
    worst: f64,
}

impl Score {
    fn better_than(&self, other: &Score) -> bool {
        (self.missed, self.worst) < (other.missed, other.worst)
    }
}

/// The poses of `cycle` at the instants `t` (s), relative to its centre.
fn relative_poses(cycle: &AdeptCycle, t: impl Iterator<Item = f64>) -> Vec<Pose> {
    let c = cycle.centre();
    t.map(|t| {
        let (x, _, _) = cycle.pose(t);
        Pose::new(x[0] - c[0], x[1] - c[1], x[2] - c[2], x[3])
    })
    .collect()
}

/// `n` instants of the way out, `t_k = k T / (2 (n - 1))` (s).
fn way_out(cycle: &AdeptCycle, n: usize) -> impl Iterator<Item = f64> {
    let half = 0.5 * cycle.period();
    (0..n).map(move |k| half * k as f64 / (n - 1) as f64)
}

/// The instants of [`AdeptCycle::sample`] with `n` samples, `t_k = k T / (n - 1)` (s).
fn sample_instants(cycle: &AdeptCycle, n: usize) -> impl Iterator<Item = f64> {
    let period = cycle.period();
    let last = n - 1;
    (0..n).map(move |k| {
        if k == last {
            period
        } else {
            period * k as f64 / last as f64
        }
    })
}

/// No score: worse than any.
const WORST: Score = Score {
    missed: usize::MAX,
    worst: f64::INFINITY,
};

/// Score the poses `rel` translated to the centre `c`, adding the kinematics evaluations to
/// `evals`. Stops as soon as the score cannot end better than `cutoff` (both parts only grow
/// pose by pose), returning the partial score, which is no better than `cutoff` either.
fn score(
    kin: &Kinematics,
    rel: &[Pose],
    c: [f64; 3],
    bound: f64,
    cutoff: &Score,
    evals: &mut usize,
) -> Score {
    let shift = Pose::new(c[0], c[1], c[2], 0.0);
    let mut s = Score {
        missed: 0,
        worst: 1.0,
    };
    let mut last_det: Option<f64> = None;
    for x in rel {
        if !s.better_than(cutoff) {
            break;
        }
        *evals += 1;
        let Ok(cfg) = kin.configuration(&(x + shift)) else {
            s.missed += 1;
            last_det = None;
            continue;
        };
        let j = kin.jacobian(&cfg);
        let sv = j.svd_unordered(false, false).singular_values;
        let kappa = sv.max() / sv.min();
        let det = j.determinant();
        let crossed = last_det.is_some_and(|d| d * det < 0.0);
        if !(kappa <= bound) || crossed {
            s.missed += 1;
        } else {
            s.worst = s.worst.max(kappa);
        }
        last_det = Some(det);
    }
    s
}

/// The box that can hold the centre of a reachable `cycle`, on the side of the drive axes where
/// the cycle's own centre has its collars (see the module documentation).
pub fn search_box(kin: &Kinematics, cycle: &AdeptCycle) -> SearchBox {
    let reach = kin.r + kin.l;
    let [o1, o2] = [kin.limbs[0].collar_offset, kin.limbs[1].collar_offset];
    // Collar height of limb i at z = 0: offset - axis height -+ c phi, over the cycle's phi.
    let phis = [cycle.start[3], cycle.start[3] + cycle.turn];
    let mut heights = Vec::new();
    for (i, sign) in [(0, -1.0), (1, 1.0)] {
        let g = &kin.limbs[i];
        for phi in phis {
            heights.push(g.collar_offset[1] - g.axis_height + sign * kin.c() * phi);
        }
    }
    let hmin = heights.iter().copied().fold(f64::INFINITY, f64::min);
    let hmax = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let z = cycle.centre()[2];
    let (zmin, zmax) = if z + hmax <= 0.0 {
        (-reach - hmax, -hmin)
    } else if z + hmin >= 0.0 {
        (-hmax, reach - hmin)
    } else {
        (-reach - hmax, reach - hmin)
    };
    SearchBox {
        min: [-reach - o2[0], -reach - o1[0], zmin],
        max: [reach - o2[0], reach - o1[0], zmax],
    }
}

/// The best centre of the coarse grid over `b`, and its score.
fn coarse(
    kin: &Kinematics,
    rel: &[Pose],
    b: &SearchBox,
    bound: f64,
    evals: &mut usize,
) -> ([f64; 3], Score) {
    let at = |axis: usize, j: usize| {
        b.min[axis] + (b.max[axis] - b.min[axis]) * (j as f64 + 0.5) / GRID as f64
    };
    let mut best = ([0.0; 3], WORST);
    for i in 0..GRID {
        for j in 0..GRID {
            for k in 0..GRID {
                let c = [at(0, i), at(1, j), at(2, k)];
                let s = score(kin, rel, c, bound, &best.1, evals);
                if s.better_than(&best.1) {
                    best = (c, s);
                }
            }
        }
    }
    best
}

/// Compass search from `start`: the centre and its score.
fn refine(
    kin: &Kinematics,
    rel: &[Pose],
    start: ([f64; 3], Score),
    mut h: f64,
    bound: f64,
    evals: &mut usize,
) -> ([f64; 3], Score) {
    let mut best = start;
    for _ in 0..MAX_STEPS {
        if h < STEP_MIN {
            break;
        }
        let mut step: Option<([f64; 3], Score)> = None;
        for axis in 0..3 {
            for dir in [-1.0, 1.0] {
                let mut c = best.0;
                c[axis] += dir * h;
                let cutoff = step.map_or(best.1, |(_, s)| s);
                let s = score(kin, rel, c, bound, &cutoff, evals);
                if s.better_than(&cutoff) {
                    step = Some((c, s));
                }
            }
        }
        match step {
            Some(next) => best = next,
            None => h *= 0.5,
        }
    }
    best
}

/// Place `cycle` for the robot of `kin`: the centre, within [`search_box`], where every one of
/// `samples` poses of the cycle is reachable with a condition number at most `bound`, and the
/// worst condition number is lowest (see the module documentation). Either the cycle's own
/// centre or a better one; [`NoPlacement`] if no centre found reaches every pose.
pub fn place_cycle(
    kin: &Kinematics,
    cycle: &AdeptCycle,
    samples: usize,
    bound: f64,
) -> Result<Placement, NoPlacement> {
    let samples = samples.clamp(2, crate::trajectory::MAX_SAMPLES);
    let b = search_box(kin, cycle);
    let rel = relative_poses(cycle, way_out(cycle, SEARCH_SAMPLES));
    let own = cycle.centre();
    let mut evals = 0;
    let own_score = score(kin, &rel, own, bound, &WORST, &mut evals);
    let mut start = coarse(kin, &rel, &b, bound, &mut evals);
    let mut h = 0.5 * (b.max[0] - b.min[0]).max(b.max[2] - b.min[2]) / GRID as f64;
    if own_score.better_than(&start.1) {
        start = (own, own_score);
        h = 0.5 * STEP_MIN.max(0.1 * cycle.width.abs());
    }
    let best = refine(kin, &rel, start, h, bound, &mut evals);
    let full = relative_poses(cycle, sample_instants(cycle, samples));
    let own_full = score(kin, &full, own, bound, &WORST, &mut evals);
    let found = score(kin, &full, best.0, bound, &own_full, &mut evals);
    let (centre, s, is_own) = if found.better_than(&own_full) {
        (best.0, found, false)
    } else {
        (own, own_full, true)
    };
    if s.missed > 0 {
        return Err(NoPlacement {
            within: b,
            reach: kin.r + kin.l,
            samples,
            bound,
            best: centre,
            missed: s.missed,
        });
    }
    Ok(Placement {
        centre,
        worst_condition: s.worst,
        own: is_own,
        evaluations: evals,
    })
}
