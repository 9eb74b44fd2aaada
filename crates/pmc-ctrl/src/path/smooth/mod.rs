//! `smooth`: the deployable optimum. The lowest peak torque over *smooth* re-timings of a fixed
//! path of a robot with `n` joints at exactly its duration, optionally with per-joint bounds on
//! the torque rate (N m/s), the joint jerk (rad/s^3), the joint speed (rad/s) and the RMS torque
//! (N m): a convex program, handed to a [`ConvexSolver`] (by default the structured
//! interior-point method of [`crate::path::solver::ipm`], the cycle time a convex sum, a banded
//! Newton system; where that does not converge, an infeasible program say, the second-order
//! cone program below by clarabel, which certifies infeasibility).
//!
//! # Layout
//!
//! - this module: the algorithm, the loop of solves (warm start, refinement, rescaled bounds,
//!   stopping rules) on the path dynamics of a [`PathProblem`];
//! - [`spline`]: `beta` as a [`PeriodicBSpline`]; [`clock`]: its clock ([`SplineClock`]), the
//!   original time at any new time;
//! - `program`: the rows, one function per kind of constraint;
//! - `solve`: one solve with the rows far from binding left out;
//! - [`dense`]: the dense check;
//! - [`settings`]: the limits ([`SmoothLimits`]) and options ([`SmoothOptions`]).
//!
//! The algorithm never names a solver: [`smooth_with`] takes any [`ConvexSolver`], and the
//! program ([`crate::path::solver::Program`]) is the one both solvers read. The split follows
//! what changes together: the rows change with the constraint kinds, the loop with the stopping
//! rules, the solvers with the numerics.
//!
//! # Path dynamics
//!
//! The path is the original trajectory with `s = t/T` in `[0, 1]` (as in [`mod@crate::path::optimal`]).
//! A re-timing is `s(sigma)` in normalised time `sigma = t/T` (cycle = 1), described by
//! `beta(s) = (ds/dsigma)^2` (1 on the original timing) and `u = d2s/dsigma2 = beta'(s)/2`
//! (`'` is `d/ds`). With the original joint speed `qp(s)` (rad/s) and acceleration `qpp(s)`
//! (rad/s^2) ([`crate::path::source`]), the chain rule gives, per joint `m`:
//! - joint speed `qdot_m = qp_m sqrt(beta)` (rad/s);
//! - joint acceleration `qddot_m = qpp_m beta + qp_m u / T` (rad/s^2);
//! - joint torque `tau_m = a_m u + b_m beta + c_m + f_m(qdot_m)` (N m), with
//!   `a = M(q) qp / T`, `b = M(q) qpp + C(q, qp) qp`, `c` gravity and external load, and `f`
//!   the joint friction ([`crate::path::Friction`]: viscous `D_m qdot`, plus smoothed Coulomb
//!   `tau_c,m tanh(qdot / w_c)`);
//! - time `t(s) = T int_0^s beta^(-1/2) ds` (s), so the cycle time is `T int_0^1 beta^(-1/2) ds`.
//!
//! `a`, `b`, `c`, `qp`, `qpp` are known on the path's samples ([`PathProblem`]);
//! between samples they are interpolated by cubic Hermite polynomials with second-order
//! finite-difference slopes (error O(h^3) for a smooth path, h the sample spacing), both in the
//! solver and in the dense check.
//!
//! # The program
//!
//! `beta(s)` is a periodic uniform cubic B-spline (C2 across the wrap) with `K` coefficients
//! `c_i` ([`PeriodicBSpline`]): `beta` and `beta'` are linear in `c`, so is each joint's torque
//! except for friction. The `M + 1` collocation points are `s_j = j / M`, `M = K *
//! collocation` (several per knot span, both ends included). Variables: `c` (K), `t_j` and `r_j`
//! (M + 1 each), `lambda`, and an elastic slack `e >= 0` of the rate rows. Minimise
//! `lambda + rho e` (`rho` = [`ELASTIC_WEIGHT`]) subject to
//! 1. torque: `|tau_m(s_j)| <= lambda tau_peak,m` at every collocation point and joint, friction
//!    linearised about the previous iterate's `beta` (tangent of `f(qp sqrt(beta))` in `beta`);
//! 2. cycle time: `t_j >= beta_j^(-1/2)` through two rotated second-order cones per point,
//!    `r_j^2 <= beta_j` and `t_j r_j >= 1`, and the trapezoidal rule `sum_j w_j t_j <= 1`
//!    (weights `1/M`, half at both ends: the periodic trapezoidal rule, spectrally accurate for
//!    a smooth periodic integrand);
//! 3. floor: every coefficient `c_i >= min_beta`, so `beta(s) >= min_beta` everywhere (a
//!    B-spline lies in the convex hull of its coefficients); and `lambda >= 0`, which the torque
//!    rows imply but the rows kept in one solve (see Solves) need not;
//! 4. speed (optional): `max_m (qp_m(s_j) / qdot_max,m)^2 beta_j <= 1` (linear); joint
//!    acceleration (optional): `|qpp_m beta_j + qp_m u_j / T| <= qddot_max,m` (linear in `c`:
//!    `beta` and `u = beta' / 2` are);
//! 5. torque rate (optional, `R_m` N m/s per joint): on every collocation interval,
//!    `|tau_m(s_{j+1}) - tau_m(s_j)| <= R_m dt_j + e R_m dt_j^0`, where `dt_j = T h (beta_j^(-1/2) +
//!    beta_{j+1}^(-1/2)) / 2` (trapezoid, `h = 1/M`) is replaced by its tangent at the previous
//!    iterate `beta^0`: `g(beta) ~ g0 (3/2 - beta / (2 beta^0))`, `g0 = beta^0^(-1/2)`. `g` is
//!    convex, so the tangent lies below it: a solution of the linearised program meets the rate
//!    bound of its own `dt_j` (a convex-concave procedure; with `dt_j` simply frozen, as a
//!    zero-order scheme would, this is not so). The mean rate over each collocation interval is
//!    what is bounded (on the collocation intervals, and on the dense intervals that refinement
//!    adds where the dense check sees more); the dense check measures it on intervals ten times
//!    finer;
//! 6. joint jerk (optional, `J_m` rad/s^3): the same with `qddot_m` in place of `tau_m`
//!    (`qddot` is linear in `c` too).
//! 7. RMS torque (optional, `tau_rms,m` N m per joint): the mean square
//!    over the cycle, `(1/T) int_0^T tau_m^2 dt = int_0^1 tau_m(s)^2 beta(s)^(-1/2) ds`
//!    (normalised time), at most `tau_rms,m^2` per joint. `tau^2 / r` is jointly convex in
//!    `(tau, r)` for `r > 0` and decreasing in `r`, and `sqrt(beta)` is concave, so
//!    `tau^2 beta^(-1/2)` is jointly convex in `(tau, beta)`: the constraint is convex, no
//!    linearisation needed (friction aside, as in 1.). In the program: `v_mj r_j >=
//!    (tau_mj / tau_rms,m)^2` (a rotated cone `(v + r, v - r, 2 tau / tau_rms,m)` in SOC(3)) with the
//!    same `r_j <= beta_j^(1/2)` as the cycle time, and the periodic trapezoid `sum_j w_j v_mj
//!    <= 1`. Sharing `r_j` is exact: both uses only want `r_j` larger, so at the optimum
//!    `r_j = beta_j^(1/2)` can always be taken, and `v >= tau^2 / r >= tau^2 beta^(-1/2)`
//!    makes the rows conservative, never optimistic. What is approximate is the trapezoid on
//!    the collocation points (against the dense grid's) and friction's linearisation; the dense
//!    check measures the RMS with the exact friction, and the bound given to the program is
//!    rescaled as the rate bounds are until the dense RMS is within [`RMS_TOLERANCE`].
//!
//! The elastic slack `e` keeps a linearisation that cannot meet the rate bound (the first one,
//! about the original timing, far from the answer) solvable; it is zero once the bound is met.
//!
//! # Iterations and exactness
//!
//! The program is solved repeatedly, each time linearising friction and the rate bounds about
//! the previous solution (the first about `beta = 1`). After each solve the exact cycle time of
//! the spline, `int_0^1 beta^(-1/2) ds` by adaptive Gauss-Legendre quadrature per knot span, is
//! computed and `beta` is scaled by its square, so that the cycle time is 1 (normalised; T in
//! seconds) to rounding (checked to 1e-9); all reported figures are after that scaling. Then
//! the solution is checked on a dense uniform grid of `dense_factor * M` intervals
//! ([`check_dense`]): peak `|tau_m| / tau_peak,m` with the exact (not linearised) friction, the
//! mean torque rate and jerk over each dense interval (its time from 3-point Gauss quadrature
//! of `beta^(-1/2)`), and the speed ratio. Where a dense point's torque ratio exceeds the
//! program's `lambda` by more than [`REFINE_TOLERANCE`] (the spline moving between collocation
//! points), every dense point of that collocation interval is added as a torque (and speed)
//! collocation point for the next solve (adding only the largest lets the bulge move to the next
//! dense point, a solve per move). Where a dense rate exceeds its limit by more than half the
//! tolerance (on the PMC's Adept cycle next to the rest points), a rate row is added on every dense
//! interval of that collocation interval, its time the trapezoid of the tangent of
//! `beta^(-1/2)` as above. No refinement is made while the friction linearisation error is
//! above [`REFINE_TOLERANCE`] of the bound (the excess then says as much about the
//! linearisation), and at most [`MAX_REFINEMENT_POINTS`] points are added in all. If the dense
//! rate still differs from its limit by more than half the tolerance when no rate row was
//! added and the program met its own bound (elastic slack zero), the bound given to the program
//! is rescaled by `limit / dense rate`, never above the limit (per-joint bounds as one scale and
//! per-joint weights, `limit_m = scale weight_m`: the scale is rescaled, the dense rate read as
//! `max_m rate_m / weight_m`). The iterations stop when nothing
//! was refined, the friction linearisation error at the new solution is below
//! [`FRICTION_TOLERANCE`] of the bound, with rate bounds the tangent of `beta^(-1/2)` is within
//! [`TANGENT_TOLERANCE`] of its value at the new solution at both ends of every rate row that
//! binds there (rate within 1 % of its bound: the binding rows were that little stricter than
//! the bound; no extra solve is needed to see that the linearisation settled, and a row that
//! does not bind neither moves the solution nor tightens with a new tangent), and each
//! rate bound is met on the dense grid: at most `1 + rate_tolerance` (1 %) times the limit and,
//! unless the program was given the limit itself, at least `1 - rate_tolerance`
//! times it. After `max_iterations` the last solution is returned with `converged = false` and
//! the figures reached, or [`PathError::Infeasible`] if its elastic slack is still above 1e-3
//! (the rate bound cannot be met; it names the first dense interval over the bound). With
//! `warm_start` (default) one solve on a quarter of the knots (2 collocation points per span,
//! linearised about `beta = 1`) gives the full problem its first linearisation point (carried
//! over to the full knots by quasi-interpolation) and its rate bounds; one coarse solve is
//! enough, since iterating further on the coarse problem saves no solve on the full one. With
//! refinement, the first solve on the full knots is a draft to a looser tolerance
//! (`DRAFT_TOLERANCE`, 1e-6): its solution is the next linearisation point and says where to
//! refine (where a dense point exceeds its `lambda` by [`DRAFT_REFINE_TOLERANCE`], less than
//! the tolerance itself, as the solution still moves), and the iterations do not stop at it.
//!
//! # Solves
//!
//! Each solve starts from a linearisation point (after the first). Rows far from binding there
//! are left out of the program ([`DROP_MARGIN`]: a torque row of the sign opposite to the
//! torque's, a speed row below half the maximum squared speed, a rate row below half its
//! bound), the solution is checked against every row left out, and violated rows are added and
//! the program solved again, so that every solve returns the solution of the whole program (to
//! `VIOLATION_TOLERANCE` of a row's scale, far below the solver's tolerances). Each is counted
//! in `iterations`.
//!
//! The program is the same for both solvers. [`crate::path::solver::ipm`] takes it in the coefficients,
//! `lambda` and `e` only: the cycle time `sum_j w_j beta_j^(-1/2) <= 1` and the RMS sums
//! `sum_j w_j (tau_mj / tau_rms,m)^2 beta_j^(-1/2) <= 1` stay convex functions, so that each
//! Newton step is a banded system in the coefficients (about 1,000 unknowns at 1,000 knots);
//! the conic form below needs two cones and two variables per collocation point for them
//! (5,004 variables and 21,000-39,000 constraint rows at 1,000 knots; 14-16 times slower
//! through cvxpy and clarabel in the same run, `tests/bench_smooth_vs_cvxpy.py`; 10-12 times
//! through the trait, `examples/smooth_solvers`). A conic solve
//! whose constraint matrix has the pattern of the previous one (rows kept from the previous
//! solve of the same rows stay in) reuses its solver through clarabel's data updates.
//! With `refine = false` no refinement point is added: the program keeps its collocation rows,
//! and without friction or rate bounds it is one solve of one fixed finite program (the one
//! `tests/test_smooth_cvxpy.py` formulates independently with cvxpy for the PMC).
//!
//! What is exact: the cycle time (to 1e-9 and better). What holds to discretisation error: the
//! torque bound between collocation points (reported as `bound`, measured on the dense grid;
//! `grid_bound` is the program's `lambda`), the rate bounds (mean rate over each dense interval,
//! within the tolerance), and the speed limit between collocation points (reported). The path
//! coefficients between the trajectory's samples are interpolated (see above).
//!
//! # Rest points
//!
//! Where the original motion is at rest (`qp = 0`, on the PMC's Adept cycle at `s = 0` and
//! `s = 0.5`) `a = 0` and the torque does not depend on `u`; `beta` needs no special treatment there
//! (it is a smooth spline bounded below), and the motion stays at rest there (`qdot = qp
//! sqrt(beta) = 0`) with the acceleration `qpp beta`. A path that moves at an end and is not
//! periodic ([`PathSource::periodic`]) is refused ([`PathError::Invalid`], naming the end):
//! `beta(0) = beta(1) > 0` would keep neither its speeds there nor rest.

pub mod clock;
pub mod dense;
mod program;
pub mod settings;
mod solve;
pub mod spline;

use std::collections::{BTreeMap, BTreeSet};

pub use clock::SplineClock;
pub use dense::{check_dense, DenseCheck};
pub use program::{DROP_MARGIN, ELASTIC_WEIGHT};
pub use settings::{all, Objective, SmoothLimits, SmoothOptions};
pub use solve::MAX_ROW_PASSES;
pub use spline::PeriodicBSpline;

use dense::{dense, DenseGrid, Found, Refine, Scale};
use program::{friction_tangent, Collocation};
use settings::Scaled;
use solve::{solve_once, Linearisation, Outcome, Setup, Warm};

use super::error::check_interrupt;
use super::solver::{default_solver, ConvexSolver, SolverError};
use super::{PathError, PathProblem, PathSource};

/// The friction linearisation has settled when its error at the new solution is at most this
/// fraction of the bound (-).
pub const FRICTION_TOLERANCE: f64 = 1e-4;

/// With rate bounds, the iterations have settled when the tangent of `beta^(-1/2)` in the rate
/// rows is at most this fraction below its value at the new solution (-): the rows were then
/// that little stricter than the rate bound, and a solve about the new solution would change
/// them by no more. The rate bound itself is checked on the dense grid regardless. At 5 % one
/// solve fewer is needed on the PMC's cycle at 1,000 knots with a rate bound (1 to 4 Hz: 61 to
/// 71 interior-point iterations against 91 to 103 at 1e-3), for dense bounds at most 9.5e-5
/// above those at 1e-3 (1 Hz, 20 N m/s: 0.048135 against 0.048131; `examples/smooth_sweep`).
pub const TANGENT_TOLERANCE: f64 = 5e-2;

/// A dense point whose torque ratio exceeds the program's bound by more than this fraction is
/// added as a torque collocation point and the program solved again (-).
pub const REFINE_TOLERANCE: f64 = 1e-3;

/// After the draft (the first solve on the full knots, to `DRAFT_TOLERANCE`), a dense point
/// whose torque ratio exceeds the program's bound by more than this fraction is added (-): less
/// than [`REFINE_TOLERANCE`], since the solution still moves as the points are added (the bound
/// rises a little), and a bulge just below the tolerance at the draft can be above it at the
/// next solution, a solve more. On the PMC's Adept cycle (1 to 4 Hz; 200 and 1,000 knots;
/// with and without a rate bound) 3e-4 saves a solve at 1 Hz on 1,000 knots without a rate
/// bound (41 against 59 interior-point iterations) and costs at most two iterations elsewhere;
/// the dense bounds are lower in eleven of the sixteen cases (by up to 6.5e-4) and at most
/// 8.6e-5 higher in the others than with [`REFINE_TOLERANCE`] after the draft too
/// (`examples/smooth_sweep`).
pub const DRAFT_REFINE_TOLERANCE: f64 = 3e-4;

/// Most refinement points added in all (a cap on the program's growth).
pub const MAX_REFINEMENT_POINTS: usize = 20_000;

/// With an RMS bound, the dense grid's RMS torque (as `max_m rms_m / weight_m`, see
/// [`SmoothLimits`]) is at most `1 + RMS_TOLERANCE` times the bound (and, unless the program
/// was given the bound itself, at least `1 - RMS_TOLERANCE` times it) when the iterations stop.
pub const RMS_TOLERANCE: f64 = 1e-3;

/// With the RMS objective ([`Objective::RmsTorque`]), the torque rows' level
/// `|tau_m| / tau_peak,m <= PEAK_LEVEL` (-): a little below 1, so that the peak between the
/// collocation points (refinement brings it within [`REFINE_TOLERANCE`] of the level) and as
/// run stays within the limit. Where the dense grid still sees more than 1, the level is
/// lowered by `PEAK_LEVEL / dense peak` and the program solved again: the iterations stop with
/// the dense peak at most 1.
pub const PEAK_LEVEL: f64 = 0.999;

/// The interior-point tolerance of the warm-up on a quarter of the knots (-): its solution is
/// only where the full solve linearises first. On the PMC's Adept cycle (1 to 4 Hz; 200 and
/// 1,000 knots; with and without a rate bound) 1e-3 takes 3 % fewer interior-point iterations
/// than 1e-4 (1,045 against 1,079) with the same solves; at 1e-2 the 1 Hz programs at 1,000
/// knots need two solves more each (`examples/smooth_sweep`).
const WARM_UP_TOLERANCE: f64 = 1e-3;

/// The interior-point tolerance of the first solve on the full knots, a draft (-): its
/// solution is a linearisation point and says where to refine, and the iterations never stop
/// at it (without refinement, [`SmoothOptions::refine`] false, there is no draft: a program
/// without friction or rate bounds is then one solve). On the PMC's Adept cycle (1 to 4 Hz; 200
/// and 1,000 knots; with and without a rate bound) the draft at 1e-6 takes 1,045 interior-point
/// iterations against 1,118 at [`crate::path::solver::ipm::TOLERANCE`] (2 to 9 fewer a call; 41
/// against 45 at 1 Hz, 1,000 knots), with the same solves and dense bounds but at 1 Hz on 200
/// knots (7e-5 higher). At 1e-5 the draft refines elsewhere at 4 Hz on 1,000 knots and a solve
/// more follows (69 iterations against 51), at 1e-4 two more at 1 Hz on 1,000 knots (72 against
/// 41) (`examples/smooth_sweep`).
const DRAFT_TOLERANCE: f64 = 1e-6;

/// Elastic slack above which a run that did not converge is an error (the rate bound cannot be
/// met).
const SLACK_FAILURE: f64 = 1e-3;

/// Result of the smooth re-timing.
#[derive(Clone, Debug, PartialEq)]
pub struct Smooth {
    /// `beta(s) = (ds/dsigma)^2` (-), scaled to the duration exactly.
    pub spline: PeriodicBSpline,
    /// Largest `|tau_m| / tau_peak,m` over the joints on the dense grid, after the scaling (-).
    pub bound: f64,
    /// The program's `lambda` in the last solve (collocation points, linearised friction) (-);
    /// with the RMS objective the torque rows' fixed level (1, or a little less).
    pub grid_bound: f64,
    /// What was minimised.
    pub objective: Objective,
    /// With RMS ratings ([`SmoothLimits::rms_torque`]): the largest `rms_m / tau_rms,m` on the
    /// dense grid (-), the RMS objective's value.
    pub rms_ratio: Option<f64>,
    /// Duration of the returned spline, `int_0^1 beta^(-1/2) ds` (-, 1 to 1e-9).
    pub cycle_time: f64,
    /// Number of convex solves.
    pub iterations: usize,
    /// Solver iterations over all solves.
    pub solver_iterations: u32,
    /// Every rate bound holds on the dense grid within the tolerance and the bound settled.
    pub converged: bool,
    /// The dense check of the returned spline.
    pub check: DenseCheck,
    /// Per joint, the torque-rate bound given to the program in the last solve (N m/s): the
    /// limit, rescaled if the dense grid saw more than the collocation.
    pub effective_torque_rate: Option<Vec<f64>>,
    /// Per joint, the jerk bound given to the program in the last solve (rad/s^3).
    pub effective_jerk: Option<Vec<f64>>,
    /// Per joint, the RMS-torque bound given to the program in the last solve (N m).
    pub effective_rms_torque: Option<Vec<f64>>,
}

/// The smooth re-timing of a path (see the module documentation) by the default solver
/// ([`crate::path::solver::default_solver`]: the interior point, clarabel where it fails).
pub fn smooth(
    problem: &PathProblem,
    limits: &SmoothLimits,
    options: &SmoothOptions,
) -> Result<Smooth, PathError> {
    smooth_with(problem, limits, options, &mut default_solver())
}

/// The problem's fixed data: the limits as the rows read them.
struct Context<'a> {
    problem: &'a PathProblem,
    limits: &'a SmoothLimits,
    rate: Option<Scaled>,
    jerk: Option<Scaled>,
    rms: Option<Scaled>,
}

impl Context<'_> {
    fn scale(&self) -> Scale<'_> {
        Scale {
            torque: &self.limits.joints.torque,
            speed: self.limits.joints.speed.as_deref(),
            acceleration: self.limits.joints.acceleration.as_deref(),
        }
    }
}

/// The scales of the bounds given to the program (each bound `scale * weight_m`).
#[derive(Clone, Copy, Debug)]
struct Effective {
    rate: Option<f64>,
    jerk: Option<f64>,
    rms: Option<f64>,
    /// The torque rows' level under the RMS objective (-).
    peak: f64,
}

/// Where the iterations start.
#[derive(Clone)]
struct Start {
    /// Linearise about this `beta` first (about `beta = 1` if none).
    spline: Option<PeriodicBSpline>,
    effective: Effective,
    /// Solves and solver iterations spent before.
    solves: usize,
    solver_iterations: u32,
}

/// [`smooth`] with the given solver.
pub fn smooth_with(
    problem: &PathProblem,
    limits: &SmoothLimits,
    options: &SmoothOptions,
    solver: &mut dyn ConvexSolver,
) -> Result<Smooth, PathError> {
    options.validate()?;
    limits.validate(problem.dof())?;
    check_ends(problem)?;
    let ctx = Context {
        problem,
        limits,
        rate: limits.torque_rate.as_deref().map(Scaled::new),
        jerk: limits.jerk.as_deref().map(Scaled::new),
        rms: limits.rms_torque.as_deref().map(Scaled::new),
    };
    let limit = |s: &Option<Scaled>| s.as_ref().map(|s| s.limit);
    let mut start = Start {
        spline: None,
        effective: Effective {
            rate: limit(&ctx.rate),
            jerk: limit(&ctx.jerk),
            rms: limit(&ctx.rms),
            peak: PEAK_LEVEL,
        },
        solves: 0,
        solver_iterations: 0,
    };
    // Warm start: the same problem on a quarter of the knots gives the linearisation point
    // (friction, rates) and the rescaled rate bounds, so that the full problem usually needs
    // a single solve, two with rate bounds.
    if options.warm_start && options.knots >= 64 {
        let coarse = SmoothOptions {
            knots: options.knots / 4,
            collocation: 2,
            warm_start: false,
            max_iterations: 1,
            ..options.clone()
        };
        if let Ok((c, eff)) = Run::new(&ctx, &coarse, start.clone(), true).go(solver) {
            start = Start {
                spline: Some(c.spline),
                effective: eff,
                solves: c.iterations,
                solver_iterations: c.solver_iterations,
            };
        }
    }
    Run::new(&ctx, options, start, false)
        .go(solver)
        .map(|(s, _)| s)
}

/// A path that is not periodic moves at an end, for `smooth`, where its largest `|qp|` there
/// is above this fraction of its largest over the path (-). A path sampled from a rest-to-rest
/// motion and splined through its samples keeps a small speed at its ends (4.3e-6 of its peak on
/// the two-link arm's quintic move of 201 samples, `tests/smooth_core.rs`): `beta` moves the
/// joints there by that little, and the path counts as at rest.
pub const MOVING_END: f64 = 1e-3;

/// `beta` is a periodic spline, bounded below: a re-timing of a cycle, or of a path at rest at
/// both ends (where `beta` does not move the joints). A path that moves at an end and is not a
/// cycle would be re-timed as if it were one (`beta(0) = beta(1)`, and neither the original
/// speeds at the ends nor rest there): an error naming the first moving end.
fn check_ends(problem: &PathProblem) -> Result<(), PathError> {
    match problem.values().moving_end(MOVING_END) {
        Some((k, speed)) if !problem.periodic() => Err(PathError::Invalid {
            key: format!(
                "the path's largest joint speed |qp| (rad/s) at s = {}",
                problem.grid()[k]
            ),
            value: speed,
            reason: "smooth re-times a cycle (periodic) or a path at rest at both ends; this \
                     path moves at an end and is not periodic (optimal re-times it from rest \
                     to rest)",
        }),
        _ => Ok(()),
    }
}

/// A rate bound is met: at most `(1 + tol)` times the limit, and either at least `(1 - tol)`
/// times it or the program given the limit itself (then the bound is not what binds).
fn met(limit: Option<f64>, effective: Option<f64>, value: f64, tol: f64) -> bool {
    match (limit, effective) {
        (Some(l), Some(e)) => value <= l * (1.0 + tol) && (value >= l * (1.0 - tol) || e >= l),
        _ => true,
    }
}

/// Rescales the program's rate bound by `limit / value` when the dense value is off by more
/// than half the tolerance, at most to the limit.
fn retarget(limit: Option<f64>, effective: Option<&mut f64>, value: f64, tol: f64) {
    if let (Some(l), Some(e)) = (limit, effective) {
        if value > 0.0 && (value / l - 1.0).abs() > 0.5 * tol {
            *e = (*e * l / value).min(l);
        }
    }
}

/// The figures of one iteration that the stopping rules and the result read.
struct Step {
    spline: PeriodicBSpline,
    lambda: f64,
    check: DenseCheck,
    slack: f64,
    /// The first dense interval whose rate exceeds its limit, if any.
    first_rate: Option<usize>,
    /// The first dense point of a collocation interval whose torque exceeds the rows' level.
    first_torque: Option<usize>,
}

/// The state of the iterations on one set of knots.
struct Run<'a> {
    ctx: &'a Context<'a>,
    opt: &'a SmoothOptions,
    warm_up: bool,
    /// The next solve is the draft (see [`DRAFT_TOLERANCE`]).
    draft: bool,
    pts: Collocation,
    grid: DenseGrid,
    /// Point index of each dense point in the program (collocation point `j` is dense point
    /// `j * dense_factor`).
    at_dense: BTreeMap<usize, usize>,
    /// Rate intervals added by refinement (pairs of point indices).
    pairs: Vec<(usize, usize)>,
    /// Collocation intervals already refined for the torque and for the rates.
    done_torque: BTreeSet<usize>,
    done_rate: BTreeSet<usize>,
    refinements: usize,
    beta0: Vec<f64>,
    coefficients0: Option<Vec<f64>>,
    solves: usize,
    solver_iterations: u32,
    eff: Effective,
    warm: Warm,
}

/// `scale * weight_m` per joint.
fn per_joint(scaled: &Option<Scaled>, scale: Option<f64>) -> Option<Vec<f64>> {
    match (scaled, scale) {
        (Some(s), Some(e)) => Some(s.weight.iter().map(|&w| e * w).collect()),
        _ => None,
    }
}

/// Friction's linearisation error at the new solution `beta1` (the largest, as a fraction of
/// each joint's peak torque), and the tangent of `g(beta) = beta^(-1/2)` at the ends of the
/// binding rate rows (relative; the tangent lies below `g`, so this is how much stricter than
/// the rate bound the rows were).
fn linearisation_errors(
    ctx: &Context<'_>,
    pts: &Collocation,
    b: (&[f64], &[f64]),
    binding: &[bool],
) -> (f64, f64) {
    let friction = ctx.problem.friction();
    let peak = &ctx.limits.joints.torque;
    let (mut friction_error, mut tangent_error) = (0.0_f64, 0.0_f64);
    for (j, ((&b0, &b1), &binds)) in b.0.iter().zip(b.1).zip(binding).enumerate() {
        let r1 = b1.sqrt();
        for (m, &qp) in pts.qp(j).iter().enumerate() {
            let (f0, df) = friction_tangent(friction, m, qp, b0);
            let exact = friction.torque(m, qp * r1);
            let lin = f0 + df * (b1 - b0);
            friction_error = friction_error.max((exact - lin).abs() / peak[m]);
        }
        if binds {
            let g = 1.0 / r1;
            tangent_error = tangent_error.max((g - (1.5 - b1 / (2.0 * b0)) / b0.sqrt()) / g);
        }
    }
    (friction_error, tangent_error)
}

impl<'a> Run<'a> {
    fn new(ctx: &'a Context<'a>, opt: &'a SmoothOptions, start: Start, warm_up: bool) -> Self {
        let (k, problem) = (opt.knots, ctx.problem);
        let m_int = k * opt.collocation;
        let pts = Collocation::new(k, m_int, problem.dof(), |s, out| {
            problem.on(problem.interval(s), s.clamp(0.0, 1.0), out)
        });
        let block = opt.dense_factor;
        let grid = DenseGrid::new(problem, m_int * block);
        let beta0 = match &start.spline {
            Some(sp) => pts
                .s
                .iter()
                .map(|&s| sp.beta(s).max(opt.min_beta))
                .collect(),
            None => vec![1.0; pts.len()],
        };
        // The linearisation point's coefficients on these knots (the start's, carried over to
        // them), for the rows left out of a solve.
        let coefficients0 = start.spline.as_ref().map(|sp| sp.on_knots(k, opt.min_beta));
        Run {
            ctx,
            opt,
            warm_up,
            draft: !warm_up && opt.refine && opt.max_iterations > 1,
            at_dense: (0..=m_int).map(|j| (j * block, j)).collect(),
            pts,
            grid,
            pairs: Vec::new(),
            done_torque: BTreeSet::new(),
            done_rate: BTreeSet::new(),
            refinements: 0,
            beta0,
            coefficients0,
            solves: start.solves,
            solver_iterations: start.solver_iterations,
            eff: start.effective,
            warm: Warm::default(),
        }
    }

    /// The iterations, to convergence or `max_iterations`; the result and the bounds' scales
    /// of the last solve.
    fn go(mut self, solver: &mut dyn ConvexSolver) -> Result<(Smooth, Effective), PathError> {
        let mut last = None;
        let mut converged = false;
        for iteration in 1..=self.opt.max_iterations {
            check_interrupt()?;
            let (step, done) = self.iterate(iteration, solver)?;
            last = Some(step);
            if done {
                converged = true;
                break;
            }
        }
        let Some(step) = last else {
            return Err(PathError::Invalid {
                key: "smooth.max_iterations".into(),
                value: 0.0,
                reason: "must be at least 1",
            });
        };
        self.result(step, converged, solver.name())
    }

    /// The bounds of the next solve, per joint.
    fn bounds(&self) -> [Option<Vec<f64>>; 3] {
        let c = self.ctx;
        [
            per_joint(&c.rate, self.eff.rate),
            per_joint(&c.jerk, self.eff.jerk),
            per_joint(&c.rms, self.eff.rms),
        ]
    }

    /// One solve about the current linearisation point.
    fn solve(&mut self, solver: &mut dyn ConvexSolver) -> Result<Outcome, PathError> {
        let [rate, jerk, rms] = self.bounds();
        let lim = &self.ctx.limits.joints;
        let setup = Setup {
            objective: self.ctx.limits.objective,
            friction: self.ctx.problem.friction(),
            period: self.ctx.problem.duration(),
            peak: &lim.torque,
            speed: lim.speed.as_deref(),
            acceleration: lim.acceleration.as_deref(),
            min_beta: self.opt.min_beta,
            np: self.opt.knots * self.opt.collocation + 1,
            tolerance: if self.warm_up {
                WARM_UP_TOLERANCE
            } else if self.draft {
                DRAFT_TOLERANCE
            } else {
                super::solver::ipm::TOLERANCE
            },
        };
        let lin = Linearisation {
            beta0: &self.beta0,
            coefficients0: self.coefficients0.as_deref(),
            torque_rate: rate.as_deref(),
            jerk: jerk.as_deref(),
            rms_torque: rms.as_deref(),
            peak_level: self.eff.peak,
        };
        solve_once(&setup, &self.pts, &self.pairs, &lin, &mut self.warm, solver)
            .map_err(|e| self.solver_error(e, rms.as_deref()))
    }

    /// A solver's failure in the user's terms.
    fn solver_error(&self, e: SolverError, rms: Option<&[f64]>) -> PathError {
        match e {
            SolverError::Interrupted => PathError::Interrupted,
            SolverError::Failed { solver, status } => PathError::Solver { solver, status },
            SolverError::Infeasible { .. } => self.infeasible(rms),
        }
    }
}

/// Scales `spline` so that its exact cycle time is 1 (normalised).
fn unit_cycle(spline: &mut PeriodicBSpline, solver: &'static str) -> Result<(), PathError> {
    let time = spline.cycle_time();
    if !(time > 0.0) || !time.is_finite() {
        return Err(PathError::Solver {
            solver,
            status: format!("the solution's cycle time is {time}"),
        });
    }
    spline.scale(time * time);
    Ok(())
}

impl Run<'_> {
    /// One solve, its dense check, refinement and the bounds rescaled; the step, and whether
    /// the iterations stop there.
    fn iterate(
        &mut self,
        iteration: usize,
        solver: &mut dyn ConvexSolver,
    ) -> Result<(Step, bool), PathError> {
        let mut out = self.solve(solver)?;
        let draft = std::mem::take(&mut self.draft);
        self.solver_iterations += out.iterations;
        self.solves += out.solves;
        let (spline, errors) = self.scaled_solution(&mut out, solver.name())?;
        let excess = if draft {
            DRAFT_REFINE_TOLERANCE
        } else {
            REFINE_TOLERANCE
        };
        let (check, found) = self.check(&spline, out.lambda, excess);
        let block = self.opt.dense_factor;
        let (first_rate, first_torque) = (
            found.first_rate,
            found.torque_blocks.first().map(|b| b * block),
        );
        let (met, settled) = self.settle(iteration, &out, &check, found, errors);
        // Under the RMS objective the torque rows are elastic: a settled solution that needs
        // the slack cannot meet the peak limit, and no further solve will.
        let hopeless = self.ctx.limits.objective == Objective::RmsTorque
            && out.slack > SLACK_FAILURE
            && settled;
        self.beta0 = self.pts.beta_of(&spline, self.opt.min_beta);
        self.coefficients0 = Some(spline.coefficients.clone());
        let step = Step {
            spline,
            lambda: out.lambda,
            check,
            slack: out.slack,
            first_rate,
            first_torque,
        };
        Ok((step, !draft && ((met && settled) || hopeless)))
    }

    /// The solve's spline (its coefficients taken from `out`) scaled to the cycle time, and the
    /// linearisation's errors at the solution before the scaling: friction (a fraction of the
    /// joints' peak torque) and tangent (relative) ([`linearisation_errors`]).
    fn scaled_solution(
        &self,
        out: &mut Outcome,
        solver: &'static str,
    ) -> Result<(PeriodicBSpline, (f64, f64)), PathError> {
        let mut spline = PeriodicBSpline {
            coefficients: std::mem::take(&mut out.coefficients),
        };
        let beta1 = self.pts.beta_of(&spline, self.opt.min_beta);
        let errors = linearisation_errors(self.ctx, &self.pts, (&self.beta0, &beta1), &out.binding);
        unit_cycle(&mut spline, solver)?;
        Ok((spline, errors))
    }

    /// After a solve and its dense check: refinement (once the friction's linearisation has
    /// settled), the rate bounds rescaled; whether every bound is met on the dense grid, and
    /// whether the solution has settled (nothing refined, the linearisation within its
    /// tolerances).
    fn settle(
        &mut self,
        iteration: usize,
        out: &Outcome,
        check: &DenseCheck,
        found: Found,
        (friction_error, tangent_error): (f64, f64),
    ) -> (bool, bool) {
        let settled_friction = friction_error <= REFINE_TOLERANCE * out.lambda;
        let (before_points, before_pairs) = (self.pts.len(), self.pairs.len());
        if self.opt.refine && settled_friction && self.refinements < MAX_REFINEMENT_POINTS {
            self.refine(found);
        }
        let added = (
            self.pts.len() - before_points,
            self.pairs.len() - before_pairs,
        );
        let rated = self.ctx.rate.is_some() || self.ctx.jerk.is_some();
        let settled = added == (0, 0)
            && friction_error <= FRICTION_TOLERANCE * out.lambda
            && (!rated || tangent_error <= TANGENT_TOLERANCE);
        let met = self.rescale(check, out.slack, settled_friction, added.1 > 0);
        if std::env::var_os("PMC_SMOOTH_VERBOSE").is_some() {
            let errors = (friction_error / out.lambda, tangent_error);
            self.trace(iteration, out, check.bound, added, errors, (met, settled));
        }
        (met, settled)
    }

    /// One solve's figures on standard error (`PMC_SMOOTH_VERBOSE`): its iterations, bound,
    /// dense bound, the points and pairs it added, the linearisation's errors (friction relative
    /// to `lambda`, tangent) and the stopping rules.
    fn trace(
        &self,
        iteration: usize,
        out: &Outcome,
        dense: f64,
        (points, pairs): (usize, usize),
        (friction, tangent): (f64, f64),
        (met, settled): (bool, bool),
    ) {
        eprintln!(
            "smooth solve {iteration} (knots {}): {} solver iterations in {} passes, lambda {:.6} \
             objective {:.6} dense {dense:.6}, points +{points}, pairs +{pairs}, friction \
             {friction:.1e}, tangent {tangent:.1e}, met {met}, settled {settled}",
            self.opt.knots, out.iterations, out.solves, out.lambda, out.objective,
        );
    }

    /// The dense check of `spline`, and the blocks to refine against the program's bound
    /// `lambda` (a torque ratio above `lambda (1 + excess)`) and the rate limits.
    fn check(&self, spline: &PeriodicBSpline, lambda: f64, excess: f64) -> (DenseCheck, Found) {
        let tol = self.opt.rate_tolerance;
        fn threshold(s: &Option<Scaled>, tol: f64) -> Option<(f64, &[f64])> {
            s.as_ref()
                .map(|s| (s.limit * (1.0 + 0.5 * tol), s.weight.as_slice()))
        }
        let refine = Refine {
            block: self.opt.dense_factor,
            torque: lambda * (1.0 + excess),
            rate: threshold(&self.ctx.rate, tol),
            jerk: threshold(&self.ctx.jerk, tol),
        };
        let ctx = self.ctx;
        dense(ctx.problem, &self.grid, ctx.scale(), spline, Some(&refine))
    }
}

impl Run<'_> {
    /// Refinement, for the next solve: torque rows at every dense point of a collocation
    /// interval where the bound is exceeded between its collocation points (adding only the
    /// largest lets the bulge move to the next dense point, a solve per move), rate rows on
    /// every dense interval of a collocation interval where a dense rate exceeds its limit.
    fn refine(&mut self, found: Found) {
        let block = self.opt.dense_factor;
        for b in found.torque_blocks {
            if self.done_torque.insert(b) {
                for d in b * block + 1..(b + 1) * block {
                    self.add(d);
                }
            }
        }
        for b in found.rate_blocks {
            if self.done_rate.insert(b) {
                for d in b * block..(b + 1) * block {
                    let (pa, pb) = (self.add(d), self.add(d + 1));
                    self.pairs.push((pa, pb));
                }
            }
        }
    }

    /// The program's point at dense point `d`, added if it is not one yet.
    fn add(&mut self, d: usize) -> usize {
        let (pts, grid, refinements) = (&mut self.pts, &self.grid, &mut self.refinements);
        *self.at_dense.entry(d).or_insert_with(|| {
            *refinements += 1;
            pts.push(grid.s(d), grid.coef.row(d.min(grid.intervals)))
        })
    }

    /// The stopping rules on the rate and RMS bounds, and their rescaling: whether every bound
    /// is met on the dense grid. The program met its bound (no slack) but the dense grid sees
    /// another rate (between collocation points where refinement cannot add rows, or a
    /// linearisation still moving): the bound given to the program is rescaled by `limit /
    /// dense value`, never above the limit. The RMS rows are the trapezoid on the collocation
    /// points of the linearised torque: the dense grid, exact friction, may see a little more or
    /// less; rescaled likewise.
    fn rescale(&mut self, check: &DenseCheck, slack: f64, settled: bool, refined: bool) -> bool {
        let tol = self.opt.rate_tolerance;
        let c = self.ctx;
        let limit = |s: &Option<Scaled>| s.as_ref().map(|s| s.limit);
        let value = |s: &Option<Scaled>, v: &[f64]| s.as_ref().map_or(0.0, |s| s.of(v));
        let (rate, jerk) = (
            value(&c.rate, &check.torque_rate),
            value(&c.jerk, &check.jerk),
        );
        let rate_ok = met(limit(&c.rate), self.eff.rate, rate, tol);
        let jerk_ok = met(limit(&c.jerk), self.eff.jerk, jerk, tol);
        if slack <= 1e-6 && !refined && settled {
            retarget(limit(&c.rate), self.eff.rate.as_mut(), rate, tol);
            retarget(limit(&c.jerk), self.eff.jerk.as_mut(), jerk, tol);
        }
        let bounds_ok = match c.limits.objective {
            Objective::PeakTorque => {
                let rms = value(&c.rms, &check.rms_torque);
                if slack <= 1e-6 && settled {
                    retarget(limit(&c.rms), self.eff.rms.as_mut(), rms, RMS_TOLERANCE);
                }
                met(limit(&c.rms), self.eff.rms, rms, RMS_TOLERANCE)
            }
            // The peak limit is a bound: the rows' level is lowered where the dense grid sees
            // more than 1.
            Objective::RmsTorque => {
                if check.bound > 1.0 && slack <= 1e-6 && !refined && settled {
                    self.eff.peak *= PEAK_LEVEL / check.bound;
                }
                check.bound <= 1.0
            }
        };
        rate_ok && jerk_ok && bounds_ok
    }

    /// The result of the last step: an error where its cycle time is not 1 or a rate bound
    /// cannot be met.
    fn result(
        self,
        step: Step,
        converged: bool,
        solver: &'static str,
    ) -> Result<(Smooth, Effective), PathError> {
        let cycle_time = step.spline.cycle_time();
        if !((cycle_time - 1.0).abs() <= 1e-9) {
            return Err(PathError::Solver {
                solver,
                status: format!("the scaled spline's cycle time is {cycle_time}, not 1"),
            });
        }
        let rms = self.ctx.limits.objective == Objective::RmsTorque;
        if (!converged || rms) && step.slack > SLACK_FAILURE && !self.warm_up {
            return Err(self.rate_infeasible(&step));
        }
        let [rate, jerk, rms] = self.bounds();
        let rms_ratio = self
            .ctx
            .rms
            .as_ref()
            .map(|s| s.of(&step.check.rms_torque) / s.limit);
        let smooth = Smooth {
            spline: step.spline,
            bound: step.check.bound,
            grid_bound: step.lambda,
            objective: self.ctx.limits.objective,
            rms_ratio,
            cycle_time,
            iterations: self.solves,
            solver_iterations: self.solver_iterations,
            converged,
            check: step.check,
            effective_torque_rate: rate,
            effective_jerk: jerk,
            effective_rms_torque: rms,
        };
        Ok((smooth, self.eff))
    }

    /// No re-timing within the duration meets the rate bounds (or, under the RMS objective, the
    /// peak torque): where the last solution exceeds them first.
    fn rate_infeasible(&self, step: &Step) -> PathError {
        let (c, tol) = (self.ctx, self.opt.rate_tolerance);
        let rate = c.rate.as_ref().map(|s| (s, s.of(&step.check.torque_rate)));
        if c.limits.objective == Objective::RmsTorque && step.check.bound > 1.0 {
            let index = step.first_torque.unwrap_or(0);
            return PathError::Infeasible {
                index,
                s: self.grid.s(index),
                reason: format!(
                    "no re-timing within the duration keeps every joint within its peak torque \
                     {:?} N m{} (best reached {:.4} of it) after {} solves (first exceeded on \
                     the dense grid of {} intervals)",
                    c.limits.joints.torque,
                    if c.rate.is_some() || c.jerk.is_some() {
                        " and the rate limits"
                    } else {
                        ""
                    },
                    step.check.bound,
                    self.solves,
                    self.grid.intervals
                ),
            };
        }
        let what = match (rate, &c.jerk) {
            (Some((s, v)), _) if v > s.limit * (1.0 + tol) => format!(
                "the torque-rate limit {} N m/s (best reached {v:.4} N m/s)",
                s.limit
            ),
            (_, Some(s)) => format!(
                "the jerk limit {} rad/s^3 (best reached {:.4e} rad/s^3)",
                s.limit,
                s.of(&step.check.jerk)
            ),
            _ => "the rate limits".to_string(),
        };
        let index = step.first_rate.unwrap_or(0);
        PathError::Infeasible {
            index,
            s: self.grid.s(index),
            reason: format!(
                "no re-timing within the duration meets {what} after {} solves (first exceeded \
                 on the dense grid of {} intervals)",
                self.solves, self.grid.intervals
            ),
        }
    }

    /// The solver certified the program infeasible: the speed, RMS and floor bounds cannot all
    /// hold within the duration. The point named is the collocation point whose speed limit
    /// allows the least `beta` (the tightest), or the first.
    fn infeasible(&self, rms: Option<&[f64]>) -> PathError {
        let lim = &self.ctx.limits.joints;
        let mut index = 0;
        if let Some(w) = &lim.speed {
            let ratio = |j: usize| {
                let qp = self.pts.qp(j);
                qp.iter()
                    .zip(w)
                    .fold(0.0_f64, |a, (&v, &l)| a.max((v / l).abs()))
            };
            let np = self.opt.knots * self.opt.collocation + 1;
            index = (0..np).fold(0, |b, j| if ratio(j) > ratio(b) { j } else { b });
        }
        let speed = match (lim.speed.is_some(), lim.acceleration.is_some()) {
            (true, true) => "the joint speeds and accelerations within their limits and ",
            (true, false) => "the joint speeds within their limits and ",
            (false, true) => "the joint accelerations within their limits and ",
            (false, false) => "",
        };
        let rms = match (self.ctx.limits.objective, rms) {
            (Objective::RmsTorque, _) => format!(
                "every joint's torque within its peak torque {:?} N m and ",
                lim.torque
            ),
            (Objective::PeakTorque, Some(r)) => {
                format!("every joint's RMS torque within {r:?} N m and ")
            }
            (Objective::PeakTorque, None) => String::new(),
        };
        PathError::Infeasible {
            index,
            s: self.pts.s[index],
            reason: format!(
                "no re-timing within the duration keeps {speed}{rms}beta >= min_beta = {}",
                self.opt.min_beta
            ),
        }
    }
}
