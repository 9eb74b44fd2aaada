//! One solve of `smooth`'s program about a linearisation point, with the rows far from binding
//! there left out ([`super::program::DROP_MARGIN`]): the solution is checked against every row
//! left out, the violated ones are added and the program solved again, so that what is
//! returned solves the whole program (to [`VIOLATION_TOLERANCE`] of a row's scale).

use super::program::{
    acceleration_rows, base_program, jerk_weights, largest_torque_ratio, rate_rows, speed_rows,
    start, torque_rows, torque_tangents, Candidates, Collocation, Linear, RateBound, TorqueLevel,
};
use super::settings::Objective;
use crate::path::solver::{ConvexSolver, Program, SolverError};
use crate::path::Friction;

/// A row left out is violated when its residual at the solution exceeds this fraction of its
/// scale (-): far below the solver's tolerances on the bound.
const VIOLATION_TOLERANCE: f64 = 1e-7;

/// Solves with rows left out before all rows are put back (a bound on the passes, each of
/// which adds at least one row).
pub const MAX_ROW_PASSES: usize = 4;

/// A rate row binds when its rate at the solution is within this fraction of its bound (-):
/// only the tangents of binding rows decide whether the linearisation settled (a row that does
/// not bind does not move the solution, and a new tangent only loosens it).
const BINDING: f64 = 1e-2;

/// The linearisation point and the bounds of one solve.
pub(super) struct Linearisation<'a> {
    /// `beta` of the previous iterate at the points (> 0).
    pub(super) beta0: &'a [f64],
    /// The previous iterate's coefficients on the program's knots, if there is one: the rows
    /// far from binding there are left out of the first solve.
    pub(super) coefficients0: Option<&'a [f64]>,
    /// Per joint (N m/s, rad/s^3, N m), if bounded.
    pub(super) torque_rate: Option<&'a [f64]>,
    pub(super) jerk: Option<&'a [f64]>,
    pub(super) rms_torque: Option<&'a [f64]>,
    /// With [`Objective::RmsTorque`], the torque rows' fixed level `|tau_m| / tau_peak,m <=
    /// peak_level` (-).
    pub(super) peak_level: f64,
}

/// The fixed data of the solves of one run.
pub(super) struct Setup<'a> {
    pub(super) objective: Objective,
    pub(super) friction: &'a Friction,
    pub(super) period: f64,
    pub(super) peak: &'a [f64],
    pub(super) speed: Option<&'a [f64]>,
    pub(super) acceleration: Option<&'a [f64]>,
    pub(super) min_beta: f64,
    /// Collocation points (the first `np` points).
    pub(super) np: usize,
    pub(super) tolerance: f64,
}

/// What one solve returns.
pub(super) struct Outcome {
    pub(super) coefficients: Vec<f64>,
    /// The torque rows' level: `lambda` (the peak objective) or the fixed peak level.
    pub(super) lambda: f64,
    /// The objective's value: `lambda`, or the largest RMS sum `rho` (a mean-square ratio).
    pub(super) objective: f64,
    pub(super) slack: f64,
    pub(super) iterations: u32,
    /// Solves spent (1, or more when rows left out were violated).
    pub(super) solves: usize,
    /// Per point: an end of a rate row that binds at the solution (within [`BINDING`]).
    pub(super) binding: Vec<bool>,
}

/// What one solve leaves for the next of the same run: the rows kept, and the candidates'
/// storage (a megabyte at 1,000 knots: reused, not allocated and paged in again).
#[derive(Default)]
pub(super) struct Warm {
    /// Points, rate pairs and candidate rows of the last solve.
    shape: (usize, usize, usize),
    /// The candidate rows it kept.
    keep: Vec<bool>,
    cand: Candidates,
}

/// Every candidate row: torque, speed, rates.
fn candidates(
    st: &Setup<'_>,
    pts: &Collocation,
    pairs: &[(usize, usize)],
    lin: &Linearisation<'_>,
    tq: &[Linear],
    (level, cand): (TorqueLevel, &mut Candidates),
) {
    let m_int = st.np - 1;
    // Presized for 6 entries a row, an estimate (torque rows have 5, rate rows 9).
    let dof = st.peak.len();
    let rows_ahead = pts.len()
        * (2 * dof
            + usize::from(st.speed.is_some())
            + 2 * dof * usize::from(st.acceleration.is_some()))
        + 2 * dof
            * (m_int + pairs.len())
            * (usize::from(lin.torque_rate.is_some()) + usize::from(lin.jerk.is_some()));
    cand.clear(rows_ahead, 6 * rows_ahead);
    torque_rows(cand, pts, tq, st.peak, level);
    if let Some(w) = st.speed {
        speed_rows(cand, pts, w);
    }
    if let Some(a) = st.acceleration {
        acceleration_rows(cand, pts, st.period, a);
    }
    let intervals = || (0..m_int).map(|j| (j, j + 1)).chain(pairs.iter().copied());
    let bound = |limit| RateBound {
        period: st.period,
        beta0: lin.beta0,
        limit,
    };
    if let Some(r) = lin.torque_rate {
        rate_rows(cand, pts, intervals(), &bound(r), &|j, m| tq[j * dof + m]);
    }
    if let Some(jl) = lin.jerk {
        let acc = |j: usize, m: usize| jerk_weights(pts, st.period, j, m);
        rate_rows(cand, pts, intervals(), &bound(jl), &acc);
    }
}

/// One solve about a linearisation point by `solver` (see the module documentation).
pub(super) fn solve_once(
    st: &Setup<'_>,
    pts: &Collocation,
    pairs: &[(usize, usize)],
    lin: &Linearisation<'_>,
    warm: &mut Warm,
    solver: &mut dyn ConvexSolver,
) -> Result<Outcome, SolverError> {
    let k = pts.k;
    let tq = torque_tangents(pts, st.friction, lin.beta0);
    let x0 = linearisation_point(st, pts, lin, &tq);
    let rms_objective = st.objective == Objective::RmsTorque;
    let level = match st.objective {
        Objective::PeakTorque => TorqueLevel::Lambda(if x0[k] > 0.0 { x0[k] } else { 1.0 }),
        Objective::RmsTorque => TorqueLevel::Fixed(lin.peak_level),
    };
    let mut cand = std::mem::take(&mut warm.cand);
    candidates(st, pts, pairs, lin, &tq, (level, &mut cand));
    let shape = (pts.len(), pairs.len(), cand.len());
    let keep = rows_kept(&cand, lin, warm, shape, &x0);
    let prog = base_program(pts, st.np, &tq, lin.rms_torque, rms_objective, st.min_beta);
    let x_start = start(
        pts,
        lin.coefficients0,
        &tq,
        st.peak,
        st.min_beta,
        rms_objective.then_some(&prog),
    );
    let (x, keep, iterations, solves) =
        row_passes((prog, &cand, keep), &x_start, st.tolerance, solver)?;
    let binding = binding(&cand, &x, pts.len());
    *warm = Warm { shape, keep, cand };
    Ok(Outcome {
        binding,
        coefficients: x[..k].iter().map(|&c| c.max(st.min_beta)).collect(),
        lambda: match level {
            TorqueLevel::Lambda(_) => x[k],
            TorqueLevel::Fixed(l) => l,
        },
        objective: x[k],
        slack: x[k + 1].max(0.0),
        iterations,
        solves,
    })
}

/// The candidate rows in a solve: without a linearisation point every row; with one, the rows
/// far from binding there are left out until the solution violates them (farther than
/// `drop`, or `near` after a solve on these knots: [`super::program::DROP_MARGIN`]), and the
/// rows kept in the previous solve of the same rows stay (a solve that adds nothing keeps the
/// pattern).
fn rows_kept(
    cand: &Candidates,
    lin: &Linearisation<'_>,
    warm: &Warm,
    shape: (usize, usize, usize),
    x0: &[f64],
) -> Vec<bool> {
    let same_rows = warm.shape == shape;
    // A solve before on these knots: the linearisation point is its solution.
    let drop = if warm.keep.is_empty() {
        &cand.drop
    } else {
        &cand.near
    };
    (0..cand.len())
        .map(|r| {
            lin.coefficients0.is_none()
                || (same_rows && warm.keep[r])
                || cand.residual(r, x0) >= -drop[r]
        })
        .collect()
}

/// Solves the base program with the candidate rows marked in `keep`, adds the rows left out
/// that the solution violates and solves again, until none is (after [`MAX_ROW_PASSES`] with
/// every row): the solution, the rows kept, the solver's iterations and the solves.
fn row_passes(
    (mut prog, cand, mut keep): (Program, &Candidates, Vec<bool>),
    x_start: &[f64],
    tolerance: f64,
    solver: &mut dyn ConvexSolver,
) -> Result<(Vec<f64>, Vec<bool>, u32, usize), SolverError> {
    let base_rows = prog.rows.len();
    let (mut iterations, mut solves) = (0, 0);
    loop {
        prog.rows.truncate(base_rows);
        cand.append_to(&keep, &mut prog.rows);
        let sol = solver.solve(&prog, x_start, tolerance)?;
        iterations += sol.iterations;
        solves += 1;
        let violated: Vec<usize> = (0..cand.len())
            .filter(|&r| !keep[r] && cand.residual(r, &sol.x) > VIOLATION_TOLERANCE * cand.scale[r])
            .collect();
        if violated.is_empty() {
            return Ok((sol.x, keep, iterations, solves));
        }
        if solves >= MAX_ROW_PASSES {
            keep.iter_mut().for_each(|v| *v = true);
        } else {
            for r in violated {
                keep[r] = true;
            }
        }
    }
}

/// The linearisation point as a point of the program, for the rows left out: the previous
/// coefficients, `lambda` their largest linearised torque ratio, no elastic slack (all zero
/// without one).
fn linearisation_point(
    st: &Setup<'_>,
    pts: &Collocation,
    lin: &Linearisation<'_>,
    tq: &[Linear],
) -> Vec<f64> {
    let k = pts.k;
    let mut x0 = vec![0.0; k + 2];
    if let Some(c0) = lin.coefficients0 {
        x0[..k].copy_from_slice(c0);
        x0[k] = largest_torque_ratio(pts, tq, c0, st.peak);
    }
    x0
}

/// Per point: an end of a rate row that binds at `x`.
fn binding(cand: &Candidates, x: &[f64], points: usize) -> Vec<bool> {
    let mut binding = vec![false; points];
    for r in 0..cand.len() {
        if let Some((ja, jb)) = cand.interval[r] {
            if cand.residual(r, x) >= -BINDING * cand.scale[r] {
                binding[ja] = true;
                binding[jb] = true;
            }
        }
    }
    binding
}
