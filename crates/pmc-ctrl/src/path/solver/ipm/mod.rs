//! A primal-dual interior-point method for `smooth`'s program in its own variables: the `K`
//! periodic B-spline coefficients `c` of `beta(s)` and a few scalars (`lambda`, the elastic
//! slack), with linear rows and a few convex sums over the collocation points (the cycle time
//! `sum_j w_j beta_j^(-1/2) <= 1`, and per joint the mean square torque `sum_j w_j tau_j^2
//! beta_j^(-1/2) <= 1`).
//!
//! A conic solver needs an epigraph variable and two cones per collocation point for the cycle
//! time, so its KKT system has tens of thousands of rows at 1,000 coefficients. Here the cycle
//! time and the RMS torques stay smooth convex functions of `c`, and every Newton step is a
//! system in `c` and the scalars only: the normal matrix `H + G' D G` (`H` the constraints'
//! curvature, `G` the linear rows, `D = Z S^-1`) is cyclically banded in `c`, because a point's
//! `beta` involves four consecutive coefficients, with a border for the scalars; each convex
//! sum adds a dense rank-one term `d_k grad f_k grad f_k'`, taken in by the
//! Sherman-Morrison-Woodbury identity. The banded part is factored by a banded Cholesky
//! factorisation with the last coefficients moved to the border (which removes the wrap), and
//! a dense Cholesky factorisation of the border's Schur complement.
//!
//! The method is Mehrotra's predictor-corrector on `g(x) + s = 0`, `s, z >= 0`, from a start
//! that satisfies the rows that hold there, which includes the floor `c_i >= min_beta` (so
//! every `beta` stays positive and the convex sums defined), with multipliers that start no
//! complementarity product below 1. It stops when the primal and dual residuals and the
//! complementarity `s'z` are within the tolerance it is given ([`TOLERANCE`] for a solution)
//! of their scale, and reports [`IpmError`] otherwise (the caller then asks a general conic
//! solver, which certifies infeasibility).
//!
//! Its parts: `normal` (the normal matrix and the passes over the linear rows that build it and
//! multiply by them), `factor` (its factorisation, the Woodbury correction and the refined
//! Newton solves); here, the iteration: the start, the residuals, the predictor-corrector
//! directions and the step.

mod factor;
mod normal;

use super::{ConvexSolver, Kind, Program, Solution, SolverError, Sum};
use factor::{factor_shifted, shifts, Factor, Woodbury};
use normal::{half_width, Normal, Runs};

/// Relative tolerance on the residuals and the complementarity gap (-), as clarabel's default
/// `tol_feas` and `tol_gap_rel`: what [`solve`] is given for a solution.
pub const TOLERANCE: f64 = 1e-8;

/// Most iterations (Mehrotra's method needs 15-40 on `smooth`'s programs).
pub const MAX_ITERATIONS: u32 = 100;

/// Iterations without a better iterate after which the best is returned, if it is within
/// [`ALMOST`].
const STALL: u32 = 4;

/// Iterations without a better iterate after which the method gives up.
const GIVE_UP: u32 = 12;

/// The looser tolerance of a stalled solve (-), as clarabel's `AlmostSolved` (its
/// `reduced_tol_*`, 5e-5) and a little tighter.
const ALMOST: f64 = 1e-6;

/// Fraction of the way to the boundary of `s, z >= 0` a step goes (-).
const STEP_FRACTION: f64 = 0.99;

/// Why the method stopped without a solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IpmError {
    /// The residuals were not within the tolerance after [`MAX_ITERATIONS`].
    #[error("no convergence in {iterations} iterations (primal residual {primal:.1e}, dual {dual:.1e}, gap {gap:.1e})")]
    NotConverged {
        /// Iterations made.
        iterations: u32,
        /// Largest primal residual `|g(x) + s|`.
        primal: f64,
        /// Largest dual residual `|q + J' z|`.
        dual: f64,
        /// Complementarity `s' z`.
        gap: f64,
    },
    /// The normal matrix was not positive definite (at this iteration).
    #[error("the Newton system is not positive definite at iteration {0}")]
    Singular(u32),
    /// A `beta` was not positive at the start or along every step.
    #[error("the start point is not in the domain (a beta <= 0)")]
    Domain,
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C), between two iterations.
    #[error("interrupted")]
    Interrupted,
}

/// The interior-point method as a [`ConvexSolver`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Ipm;

impl ConvexSolver for Ipm {
    fn name(&self) -> &'static str {
        "ipm"
    }

    fn solve(
        &mut self,
        program: &Program,
        start: &[f64],
        tolerance: f64,
    ) -> Result<Solution, SolverError> {
        solve(program, start, tolerance).map_err(|e| match e {
            IpmError::Interrupted => SolverError::Interrupted,
            e => SolverError::Failed {
                solver: "ipm",
                status: e.to_string(),
            },
        })
    }
}

impl Sum {
    /// Value, and (if asked) the gradient added into `grad` (dense, length of `x`).
    #[inline]
    fn eval(&self, x: &[f64], mut grad: Option<&mut [f64]>) -> Option<f64> {
        let mut f = 0.0;
        for t in &self.terms {
            let beta: f64 = (0..4).map(|i| t.beta[i] * x[t.idx[i]]).sum();
            if !(beta > 0.0) {
                return None;
            }
            let g = 1.0 / beta.sqrt();
            match self.kind {
                Kind::InvSqrt => {
                    f += t.w * g;
                    if let Some(gr) = grad.as_deref_mut() {
                        let db = -0.5 * t.w * g / beta;
                        for i in 0..4 {
                            gr[t.idx[i]] += db * t.beta[i];
                        }
                    }
                }
                Kind::SquareOverSqrt => {
                    let tau: f64 = (0..4).map(|i| t.tau[i] * x[t.idx[i]]).sum::<f64>() + t.tau0;
                    f += t.w * tau * tau * g;
                    if let Some(gr) = grad.as_deref_mut() {
                        let (dt, db) = (2.0 * t.w * tau * g, -0.5 * t.w * tau * tau * g / beta);
                        for i in 0..4 {
                            gr[t.idx[i]] += dt * t.tau[i] + db * t.beta[i];
                        }
                    }
                }
            }
        }
        for &(j, l) in &self.linear {
            f += l * x[j];
            if let Some(gr) = grad.as_deref_mut() {
                gr[j] += l;
            }
        }
        Some(f - self.bound)
    }

    /// Whether every term's `beta` is positive at `x` (where [`Sum::eval`] has a value).
    #[inline]
    fn in_domain(&self, x: &[f64]) -> bool {
        self.terms.iter().all(|t| {
            let beta: f64 = (0..4).map(|i| t.beta[i] * x[t.idx[i]]).sum();
            beta > 0.0
        })
    }

    /// Adds `z` times the Hessian into the normal matrix.
    #[inline]
    fn add_hessian(&self, x: &[f64], z: f64, n: &mut Normal) {
        for t in &self.terms {
            let beta: f64 = (0..4).map(|i| t.beta[i] * x[t.idx[i]]).sum();
            let g = 1.0 / beta.sqrt();
            // Hessian of phi in (tau, beta): [[h_tt, h_tb], [h_tb, h_bb]].
            let (h_tt, h_tb, h_bb) = match self.kind {
                Kind::InvSqrt => (0.0, 0.0, 0.75 * g / (beta * beta)),
                Kind::SquareOverSqrt => {
                    let tau: f64 = (0..4).map(|i| t.tau[i] * x[t.idx[i]]).sum::<f64>() + t.tau0;
                    (
                        2.0 * g,
                        -tau * g / beta,
                        0.75 * tau * tau * g / (beta * beta),
                    )
                }
            };
            let s = z * t.w;
            for a in 0..4 {
                for b in a..4 {
                    // The cycle time's terms have no torque part (`h_tt = h_tb = 0`).
                    let v = match self.kind {
                        Kind::InvSqrt => h_bb * t.beta[a] * t.beta[b],
                        Kind::SquareOverSqrt => {
                            h_tt * t.tau[a] * t.tau[b]
                                + h_tb * (t.tau[a] * t.beta[b] + t.beta[a] * t.tau[b])
                                + h_bb * t.beta[a] * t.beta[b]
                        }
                    };
                    n.add(t.idx[a], t.idx[b], s * v);
                }
            }
        }
    }
}

/// The iterate's residuals and the directions' workspace.
struct State {
    x: Vec<f64>,
    /// Slacks and multipliers, linear rows first, then the convex sums.
    s: Vec<f64>,
    z: Vec<f64>,
    /// `1 / s`, of this iteration's `s` (the directions and the normal matrix divide by `s`
    /// several times each: one division per row, then products).
    inv_s: Vec<f64>,
}

/// Solves the program from `x0`, which must satisfy the floor rows strictly (every `beta > 0`),
/// until the residuals and the gap are within `tolerance` (-) of their scale ([`TOLERANCE`]
/// for a solution, looser for a start).
pub fn solve(prog: &Program, x0: &[f64], tolerance: f64) -> Result<Solution, IpmError> {
    let (n, m) = (prog.q.len(), prog.rows.len() + prog.sums.len());
    let mut nm = Normal::new(prog.k, n, half_width(prog));
    let mut wk = Work::new(n, m, prog.sums.len(), Runs::new(&prog.rows, &nm));
    let mut st = start(prog, x0, &mut wk)?;
    let scale_q = 1.0 + prog.q.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let scale_b = 1.0 + prog.rows.rhs.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let mut best = (f64::INFINITY, x0.to_vec(), 0);
    for iteration in 0..MAX_ITERATIONS {
        if pmc_kin::interrupt::requested() {
            return Err(IpmError::Interrupted);
        }
        let r = residuals(prog, &st, &mut wk, (scale_q, scale_b))?;
        if r.merit <= tolerance {
            return Ok(Solution {
                x: st.x,
                iterations: iteration,
            });
        }
        if r.merit < best.0 {
            best = (r.merit, st.x.clone(), iteration);
        } else if iteration >= best.2 + STALL && best.0 <= ALMOST {
            // Progress stalled (rounding in the Newton systems near the end): the best
            // iterate, if nearly solved, as clarabel's `AlmostSolved`.
            return Ok(Solution {
                x: best.1,
                iterations: iteration,
            });
        } else if iteration >= best.2 + GIVE_UP {
            // No progress at all (an infeasible program, typically): the caller's conic
            // solver says why.
            return Err(IpmError::NotConverged {
                iterations: iteration,
                primal: r.primal,
                dual: r.dual,
                gap: r.gap,
            });
        }
        let mut step = Step {
            nm: &mut nm,
            iteration,
        };
        predictor_corrector(prog, &mut st, &mut wk, &mut step, r.gap)?;
    }
    Err(not_converged(prog, &st, &mut wk))
}

/// The workspace of [`solve`]: the rows' runs, constraint values and gradients, residuals,
/// directions.
struct Work {
    runs: Runs,
    g: Vec<f64>,
    grads: Vec<Vec<f64>>,
    dl: Vec<f64>,
    rd: Vec<f64>,
    rp: Vec<f64>,
    dx: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    dx_a: Vec<f64>,
    ds_a: Vec<f64>,
    dz_a: Vec<f64>,
    rc: Vec<f64>,
    w: Vec<f64>,
    acc: Vec<f64>,
}

impl Work {
    /// For `n` variables, `m` rows and sums, `mn` of them sums, the rows' `runs`.
    fn new(n: usize, m: usize, mn: usize, runs: Runs) -> Self {
        Work {
            runs,
            g: vec![0.0; m],
            grads: vec![vec![0.0; n]; mn],
            dl: vec![0.0; m - mn],
            rd: vec![0.0; n],
            rp: vec![0.0; m],
            dx: vec![0.0; n],
            ds: vec![0.0; m],
            dz: vec![0.0; m],
            dx_a: vec![0.0; n],
            ds_a: vec![0.0; m],
            dz_a: vec![0.0; m],
            rc: vec![0.0; m],
            w: vec![0.0; m + 2 * n],
            acc: vec![0.0; n],
        }
    }
}

/// The start: `x0`, slacks and multipliers.
fn start(prog: &Program, x0: &[f64], wk: &mut Work) -> Result<State, IpmError> {
    let m = wk.g.len();
    let mut st = State {
        x: x0.to_vec(),
        s: vec![0.0; m],
        z: vec![0.0; m],
        inv_s: vec![0.0; m],
    };
    constraints(prog, &wk.runs, &st.x, &mut wk.g, &mut wk.grads).ok_or(IpmError::Domain)?;
    // Rows that hold at the start keep their slack (and hold throughout); the others start
    // at slack 1 (their residual then shrinks with every step).
    for (s, &gi) in st.s.iter_mut().zip(&wk.g) {
        *s = if gi < -1e-8 { -gi } else { 1.0 };
    }
    // Multipliers of 1, and of 1 / s where the slack is below 1, so that no product s_i z_i
    // starts below 1 (a nearly binding row starts no closer to its end of the central path
    // than the others): 1,045 interior-point iterations against 1,125 with multipliers of 1
    // over `examples/smooth_sweep` (61 against 66 on the 1 Hz program at 1,000 knots with a
    // rate bound, 41 against 45 without). Centring every product on the mean slack instead
    // leaves elastic programs (an unreachable rate bound in `tests/smooth.rs`) unsolved in 100
    // iterations.
    for (z, &s) in st.z.iter_mut().zip(&st.s) {
        *z = (1.0 / s).max(1.0);
    }
    Ok(st)
}

/// The residuals of an iterate and their merit against the tolerance.
struct Residuals {
    merit: f64,
    primal: f64,
    dual: f64,
    gap: f64,
}

/// The constraints at the iterate, the residuals (dual `q + J' z`, primal `g + s`) and the
/// merit, relative to `(scale_q, scale_b)`.
fn residuals(
    prog: &Program,
    st: &State,
    wk: &mut Work,
    (scale_q, scale_b): (f64, f64),
) -> Result<Residuals, IpmError> {
    constraints(prog, &wk.runs, &st.x, &mut wk.g, &mut wk.grads).ok_or(IpmError::Domain)?;
    let jt_size = dual_residual(prog, wk, &st.z);
    let (mut gap, mut primal) = (0.0, 0.0_f64);
    for (((rp, &g), &s), &z) in wk.rp.iter_mut().zip(&wk.g).zip(&st.s).zip(&st.z) {
        *rp = g + s;
        primal = if rp.abs() > primal { rp.abs() } else { primal };
        gap += s * z;
    }
    let obj: f64 = prog.q.iter().zip(&st.x).map(|(q, x)| q * x).sum();
    let dual = inf_norm(&wk.rd);
    // The dual residual against the size of its terms, as clarabel measures it.
    let scale_d = scale_q + jt_size;
    let merit = (primal / scale_b)
        .max(dual / scale_d)
        .max(gap / obj.abs().max(1.0));
    Ok(Residuals {
        merit,
        primal,
        dual,
        gap,
    })
}

/// The normal matrix of [`solve`] and the iteration (for errors).
struct Step<'a> {
    nm: &'a mut Normal,
    iteration: u32,
}

/// One step of Mehrotra's predictor-corrector from the iterate, whose gap is `gap`.
fn predictor_corrector(
    prog: &Program,
    st: &mut State,
    wk: &mut Work,
    step: &mut Step<'_>,
    gap: f64,
) -> Result<(), IpmError> {
    let (m, ml) = (wk.g.len(), prog.rows.len());
    let mu = gap / m as f64;
    for (v, &si) in st.inv_s.iter_mut().zip(&st.s) {
        *v = 1.0 / si;
    }
    // The normal matrix and its factorisation, shared by both directions.
    assemble(prog, st, &wk.runs, &mut wk.dl, step.nm);
    let singular = IpmError::Singular(step.iteration);
    let shift = shifts(step.nm, &wk.grads, st, ml);
    let factor = factor_shifted(step.nm, &shift).ok_or(singular.clone())?;
    let wood = Woodbury::new(&factor, &wk.grads, &shift, st, ml).ok_or(singular)?;
    let newton = Newton {
        prog,
        runs: &wk.runs,
        grads: &wk.grads,
        st,
        rd: &wk.rd,
        rp: &wk.rp,
        nm: step.nm,
        factor: &factor,
        wood: &wood,
    };
    // Predictor (affine scaling): r_c = s o z.
    for ((rc, &s), &z) in wk.rc.iter_mut().zip(&st.s).zip(&st.z) {
        *rc = s * z;
    }
    newton.direction(
        &wk.rc,
        &mut wk.w,
        (&mut wk.dx_a, &mut wk.ds_a, &mut wk.dz_a),
    );
    let (ds_a, dz_a) = (&wk.ds_a, &wk.dz_a);
    let (ap, ad) = (max_step(&st.s, ds_a), max_step(&st.z, dz_a));
    let mu_aff: f64 = (st.s.iter().zip(ds_a))
        .zip(st.z.iter().zip(dz_a))
        .map(|((&s, &ds), (&z, &dz))| (s + ap * ds) * (z + ad * dz))
        .sum::<f64>()
        / m as f64;
    let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
    // Corrector: r_c = s o z + ds_a o dz_a - sigma mu, the second-order term of the
    // affine step as far as it goes (the whole of it, when the affine step is short, sends
    // the unbounded directions far out).
    let target = sigma * mu;
    for ((rc, (&s, &z)), (&ds, &dz)) in
        (wk.rc.iter_mut().zip(st.s.iter().zip(&st.z))).zip(ds_a.iter().zip(dz_a))
    {
        *rc = s * z + ap * ds * ad * dz - target;
    }
    newton.direction(&wk.rc, &mut wk.w, (&mut wk.dx, &mut wk.ds, &mut wk.dz));
    take_step(prog, st, (&wk.dx, &wk.ds, &wk.dz), &mut wk.acc)
}

/// The error after [`MAX_ITERATIONS`], with the last iterate's residuals.
fn not_converged(prog: &Program, st: &State, wk: &mut Work) -> IpmError {
    if constraints(prog, &wk.runs, &st.x, &mut wk.g, &mut wk.grads).is_none() {
        return IpmError::Domain;
    }
    wk.rd.copy_from_slice(&prog.q);
    add_jt(prog, &wk.runs, &wk.grads, &st.z, &mut wk.rd);
    IpmError::NotConverged {
        iterations: MAX_ITERATIONS,
        primal: (0..wk.g.len())
            .map(|i| (wk.g[i] + st.s[i]).abs())
            .fold(0.0, f64::max),
        dual: inf_norm(&wk.rd),
        gap: st.s.iter().zip(&st.z).map(|(s, z)| s * z).sum(),
    }
}

/// The dual residual `rd = q + J' z` (into `wk.rd`), and the size of its terms, `max_j sum_r
/// |J_rj z_r|` (`wk.acc` its workspace).
fn dual_residual(prog: &Program, wk: &mut Work, z: &[f64]) -> f64 {
    let ml = prog.rows.len();
    let (rd, acc) = (&mut wk.rd, &mut wk.acc);
    rd.copy_from_slice(&prog.q);
    acc.fill(0.0);
    wk.runs
        .add_transposed(&prog.rows, &z[..ml], rd, Some(&mut acc[..]));
    for (k, gk) in wk.grads.iter().enumerate() {
        let zk = z[ml + k];
        for ((o, a), &gi) in rd.iter_mut().zip(acc.iter_mut()).zip(gk) {
            *o += zk * gi;
            *a += (zk * gi).abs();
        }
    }
    inf_norm(acc)
}

/// The largest `|v_i|` (0 for an empty `v`; a NaN entry is passed over, as `f64::max` does).
fn inf_norm(v: &[f64]) -> f64 {
    v.iter()
        .fold(0.0_f64, |a, x| if x.abs() > a { x.abs() } else { a })
}

/// `g(x)` (linear rows `a x - b`, then the sums' `f_k - bound`) and the sums' gradients.
fn constraints(
    prog: &Program,
    runs: &Runs,
    x: &[f64],
    g: &mut [f64],
    grads: &mut [Vec<f64>],
) -> Option<()> {
    let ml = prog.rows.len();
    runs.mul(&prog.rows, x, &mut g[..ml]);
    for (gr, &b) in g.iter_mut().zip(&prog.rows.rhs) {
        *gr -= b;
    }
    for (k, sum) in prog.sums.iter().enumerate() {
        grads[k].fill(0.0);
        g[ml + k] = sum.eval(x, Some(&mut grads[k]))?;
    }
    Some(())
}

/// `out += J' z`.
fn add_jt(prog: &Program, runs: &Runs, grads: &[Vec<f64>], z: &[f64], out: &mut [f64]) {
    let ml = prog.rows.len();
    runs.add_transposed(&prog.rows, &z[..ml], out, None);
    for (k, gk) in grads.iter().enumerate() {
        let zk = z[ml + k];
        for (o, &gi) in out.iter_mut().zip(gk) {
            *o += zk * gi;
        }
    }
}

/// One iteration's Newton systems: the iterate, its residuals `rd` (dual) and `rp` (primal),
/// the normal matrix, its factorisation and the convex sums' rank-one terms.
struct Newton<'a> {
    prog: &'a Program,
    runs: &'a Runs,
    grads: &'a [Vec<f64>],
    st: &'a State,
    rd: &'a [f64],
    rp: &'a [f64],
    nm: &'a Normal,
    factor: &'a Factor,
    wood: &'a Woodbury,
}

impl Newton<'_> {
    /// The direction for the complementarity target `rc`: `N dx = -rd + J' ((rc - z o rp) /
    /// s)`, `ds = -rp - J dx`, `dz = -(rc + z o ds) / s`.
    /// `w` is a workspace of the rows' length (`s`, `z`) and twice the variables'.
    fn direction(
        &self,
        rc: &[f64],
        w: &mut [f64],
        (dx, ds, dz): (&mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (prog, st, rp) = (self.prog, self.st, self.rp);
        let m = st.s.len();
        let ml = prog.rows.len();
        let (w, rest) = w.split_at_mut(m);
        let (rhs, res) = rest.split_at_mut(dx.len());
        for (((w, &rc), &z), (&rp, &inv_s)) in
            (w.iter_mut().zip(rc).zip(&st.z)).zip(rp.iter().zip(&st.inv_s))
        {
            *w = (rc - z * rp) * inv_s;
        }
        for (d, &r) in dx.iter_mut().zip(self.rd) {
            *d = -r;
        }
        add_jt(prog, self.runs, self.grads, w, dx);
        // The sums' `D = z / s`, where their `w` was.
        for ((w, &z), &inv_s) in w[ml..].iter_mut().zip(&st.z[ml..]).zip(&st.inv_s[ml..]) {
            *w = z * inv_s;
        }
        let system = (self.nm, self.factor, self.grads, &w[ml..m]);
        self.wood.solve_refined(system, dx, (rhs, res));
        self.runs.mul(&prog.rows, dx, &mut ds[..ml]);
        for (d, &r) in ds.iter_mut().zip(rp) {
            *d = -r - *d;
        }
        for (k, gk) in self.grads.iter().enumerate() {
            ds[ml + k] = -rp[ml + k] - gk.iter().zip(dx.iter()).map(|(a, b)| a * b).sum::<f64>();
        }
        for (((dz, &rc), &z), (&ds, &inv_s)) in
            (dz.iter_mut().zip(rc).zip(&st.z)).zip(ds.iter().zip(&st.inv_s))
        {
            *dz = -(rc + z * ds) * inv_s;
        }
    }
}

/// Puts the normal matrix `H + G' D G` of the iterate into `nm` (`dl` a workspace of the
/// linear rows' length).
fn assemble(prog: &Program, st: &State, runs: &Runs, dl: &mut [f64], nm: &mut Normal) {
    let ml = prog.rows.len();
    nm.clear();
    for (k, sum) in prog.sums.iter().enumerate() {
        sum.add_hessian(&st.x, st.z[ml + k], nm);
    }
    for ((d, &z), &inv_s) in dl.iter_mut().zip(&st.z[..ml]).zip(&st.inv_s[..ml]) {
        *d = z * inv_s;
    }
    runs.add_rows(&prog.rows, dl, nm);
}

/// Moves the iterate along the direction: separate primal and dual steps, as in linear
/// programming (1,045 interior-point iterations against 1,206 with one step for both over
/// `examples/smooth_sweep`), the fraction [`STEP_FRACTION`] of the way to the boundary, the
/// primal one shortened to stay in the domain of the convex sums (`beta > 0`; the floor rows
/// should see to it). `trial` is a workspace of the variables' length.
fn take_step(
    prog: &Program,
    st: &mut State,
    (dx, ds, dz): (&[f64], &[f64], &[f64]),
    trial: &mut [f64],
) -> Result<(), IpmError> {
    let mut alpha = (STEP_FRACTION * max_step(&st.s, ds)).min(1.0);
    let alpha_d = (STEP_FRACTION * max_step(&st.z, dz)).min(1.0);
    loop {
        for (t, (&x, &d)) in trial.iter_mut().zip(st.x.iter().zip(dx)) {
            *t = x + alpha * d;
        }
        if prog.sums.iter().all(|s| s.in_domain(trial)) {
            break;
        }
        alpha *= 0.5;
        if alpha < 1e-12 {
            return Err(IpmError::Domain);
        }
    }
    st.x.copy_from_slice(trial);
    for (s, &d) in st.s.iter_mut().zip(ds) {
        *s += alpha * d;
    }
    for (z, &d) in st.z.iter_mut().zip(dz) {
        *z += alpha_d * d;
    }
    Ok(())
}

/// Largest step `a <= 1 / STEP_FRACTION` with `v + a dv >= 0`: the smallest `-v_i / dv_i`
/// over `dv_i < 0`. In four lanes, each dividing only where the lane's step so far would
/// cross zero (`v_i + a dv_i < 0`): a running minimum over `n` entries falls about `ln n`
/// times, so a handful of divisions replace `n` of them.
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    #[inline(always)]
    fn lane(a: &mut f64, vi: f64, di: f64) {
        if vi + *a * di < 0.0 {
            let r = -vi / di;
            if r < *a {
                *a = r;
            }
        }
    }
    let mut lanes = [1.0 / STEP_FRACTION; 4];
    let (vc, vt) = v.as_chunks::<4>();
    let (dc, dt) = dv.as_chunks::<4>();
    for (x, d) in vc.iter().zip(dc) {
        for l in 0..4 {
            lane(&mut lanes[l], x[l], d[l]);
        }
    }
    for (&x, &d) in vt.iter().zip(dt) {
        lane(&mut lanes[0], x, d);
    }
    lanes
        .iter()
        .fold(1.0 / STEP_FRACTION, |a, &r| if r < a { r } else { a })
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;

    use super::super::{LinearRows, Term};
    use super::*;

    /// A small program: minimise lambda over a periodic spline with K coefficients, beta at
    /// points with random-ish torque rows, the cycle time, floors.
    fn program(k: usize, points: usize) -> (Program, Vec<f64>) {
        let mut rows = LinearRows::default();
        let lam = k;
        let mut time = Vec::new();
        for j in 0..points {
            let s = j as f64 / points as f64;
            let x = s * k as f64;
            let span = x.floor() as usize;
            let u = x - span as f64;
            let v = 1.0 - u;
            let n0 = [
                v * v * v / 6.0,
                (3.0 * u * u * u - 6.0 * u * u + 4.0) / 6.0,
                (-3.0 * u * u * u + 3.0 * u * u + 3.0 * u + 1.0) / 6.0,
                u * u * u / 6.0,
            ];
            let idx = [span % k, (span + 1) % k, (span + 2) % k, (span + 3) % k];
            let b = (2.0 * std::f64::consts::PI * s).sin() + 1.5;
            for sign in [1.0, -1.0] {
                let e: Vec<(usize, f64)> = (0..4)
                    .map(|i| (idx[i], sign * b * n0[i]))
                    .chain([(lam, -1.0)])
                    .collect();
                rows.push(&e, -sign * 0.2 * (3.0 * s).cos());
            }
            time.push(Term {
                idx,
                beta: n0,
                tau: [0.0; 4],
                tau0: 0.0,
                w: 1.0 / points as f64,
            });
        }
        for i in 0..k {
            rows.push(&[(i, -1.0)], -1e-4);
        }
        let mut q = vec![0.0; k + 1];
        q[lam] = 1.0;
        let prog = Program {
            k,
            q,
            rows,
            sums: vec![Sum {
                kind: Kind::InvSqrt,
                terms: time,
                linear: Vec::new(),
                bound: 1.0,
            }],
        };
        let mut x0 = vec![1.2; k + 1];
        x0[lam] = 10.0;
        (prog, x0)
    }

    /// The same program as a second-order cone program for clarabel (as `smooth`'s conic
    /// form: `r_j^2 <= beta_j`, `t_j r_j >= 1`, `sum_j w_j t_j <= 1`); its optimal objective.
    fn clarabel_optimum(prog: &Program) -> f64 {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
        let n0 = prog.q.len();
        let terms = &prog.sums[0].terms;
        let np = terms.len();
        let (it, ir) = (n0, n0 + np);
        let n = n0 + 2 * np;
        let (mut ii, mut jj, mut vv, mut b) = (vec![], vec![], vec![], vec![]);
        let mut row = |entries: &[(usize, f64)], rhs: f64, b: &mut Vec<f64>| {
            for &(j, v) in entries {
                ii.push(b.len());
                jj.push(j);
                vv.push(v);
            }
            b.push(rhs);
        };
        for r in 0..prog.rows.len() {
            let (c, v) = prog.rows.row(r);
            let e: Vec<(usize, f64)> = c
                .iter()
                .map(|&j| j as usize)
                .zip(v.iter().copied())
                .collect();
            row(&e, prog.rows.rhs[r], &mut b);
        }
        let e: Vec<(usize, f64)> = terms
            .iter()
            .enumerate()
            .map(|(j, t)| (it + j, t.w))
            .collect();
        row(&e, prog.sums[0].bound, &mut b);
        let n_lin = b.len();
        for (j, t) in terms.iter().enumerate() {
            let e: Vec<(usize, f64)> = (0..4).map(|i| (t.idx[i], -t.beta[i])).collect();
            row(&e, 1.0, &mut b);
            row(&e, -1.0, &mut b);
            row(&[(ir + j, -2.0)], 0.0, &mut b);
            row(&[(it + j, -1.0), (ir + j, -1.0)], 0.0, &mut b);
            row(&[(it + j, -1.0), (ir + j, 1.0)], 0.0, &mut b);
            row(&[], 2.0, &mut b);
        }
        let a = CscMatrix::new_from_triplets(b.len(), n, ii, jj, vv);
        let mut cones = vec![SupportedConeT::NonnegativeConeT(n_lin)];
        cones.extend((0..2 * np).map(|_| SupportedConeT::SecondOrderConeT(3)));
        let mut q = prog.q.clone();
        q.resize(n, 0.0);
        let settings = DefaultSettings::<f64> {
            verbose: false,
            ..DefaultSettings::default()
        };
        let p = CscMatrix::<f64>::zeros((n, n));
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("setup");
        solver.solve();
        solver.solution.obj_val
    }

    #[test]
    fn equals_clarabel_on_the_conic_form() {
        for k in [40, 200] {
            let (prog, x0) = program(k, 3 * k);
            let ours = solve(&prog, &x0, TOLERANCE).expect("solves");
            let obj: f64 = prog.q.iter().zip(&ours.x).map(|(q, x)| q * x).sum();
            let theirs = clarabel_optimum(&prog);
            assert!(
                (obj - theirs).abs() <= 1e-7 * theirs.abs(),
                "k = {k}: {obj} against clarabel's {theirs}"
            );
        }
    }

    #[test]
    fn banded_and_dense_factorisations_agree() {
        let (prog, x0) = program(100, 300);
        let p = half_width(&prog);
        let mut nm = Normal::new(prog.k, prog.q.len(), p);
        for r in 0..prog.rows.len() {
            let (c, v) = prog.rows.row(r);
            for a in 0..c.len() {
                for b in a..c.len() {
                    nm.add(
                        c[a] as usize,
                        c[b] as usize,
                        (1.0 + r as f64 * 0.01) * v[a] * v[b],
                    );
                }
            }
        }
        prog.sums[0].add_hessian(&x0, 0.7, &mut nm);
        let dense = nm.dense();
        let f = Factor::new(&nm, 0.0).expect("positive definite");
        assert!(matches!(f, Factor::Bordered(_)));
        let r: Vec<f64> = (0..prog.q.len()).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut y = r.clone();
        f.solve(&mut y);
        let back = &dense * DVector::from_column_slice(&y);
        for i in 0..r.len() {
            assert!(
                (back[i] - r[i]).abs() < 1e-9,
                "{i}: {} vs {}",
                back[i],
                r[i]
            );
        }
    }

    #[test]
    fn solves_to_the_kkt_conditions_with_both_factorisations() {
        for k in [40, 200] {
            let (prog, x0) = program(k, 3 * k);
            let sol = solve(&prog, &x0, TOLERANCE).expect("solves");
            let x = &sol.x;
            // Feasible, the cycle time binding.
            // Within the tolerance of a stalled solve at worst.
            for r in 0..prog.rows.len() {
                assert!(prog.rows.dot(r, x) - prog.rows.rhs[r] <= ALMOST);
            }
            let t = prog.sums[0].eval(x, None).expect("domain");
            assert!(t.abs() < ALMOST, "cycle time constraint {t}");
            assert!(sol.iterations < 60, "{} iterations", sol.iterations);
        }
    }
}
