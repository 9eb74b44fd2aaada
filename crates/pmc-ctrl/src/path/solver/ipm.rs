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

use nalgebra::{DMatrix, DVector};

use super::{cyclic, ConvexSolver, Kind, LinearRows, Program, Solution, SolverError, Sum};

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

/// Steps of iterative refinement of each Newton system. One step leaves the optimum of
/// `tests::equals_clarabel_on_the_conic_form` 1.6e-7 from clarabel's (two: within 1e-7); on
/// `smooth`'s 1 Hz programs no step at all changes an iteration count or an optimum, and each
/// costs about 4 % of the time (`examples/smooth_speed` under callgrind).
const REFINEMENT_STEPS: usize = 2;

/// Residual of a Newton system (largest entry, relative to the right-hand side's) below which
/// its solve is not refined further (-). On `smooth`'s 1 Hz programs five solves in six are
/// below it unrefined, and the iterations and optima are those of two steps everywhere (as
/// they are at 1e-10; `examples/smooth_speed`); `tests::equals_clarabel_on_the_conic_form`
/// holds too.
const REFINEMENT_TOLERANCE: f64 = 1e-12;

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

/// The normal matrix `H + G' D G`: cyclically banded (half-width `p`) in the first `k`
/// variables, dense in the others. One flat array: the band (`N(i, (i + d) mod k)` at `i (p +
/// 1) + d`, `d <= p`), then the border (`N(i, k + b)` at `cb0 + i nb + b`), then the corner
/// (`N(k + a, k + b)`, `a <= b`, at `bb0 + a nb + b`).
struct Normal {
    k: usize,
    n: usize,
    p: usize,
    data: Vec<f64>,
    cb0: usize,
    bb0: usize,
}

impl Normal {
    fn new(k: usize, n: usize, p: usize) -> Self {
        let nb = n - k;
        let cb0 = k * (p + 1);
        let bb0 = cb0 + k * nb;
        Normal {
            k,
            n,
            p,
            data: vec![0.0; bb0 + nb * nb],
            cb0,
            bb0,
        }
    }

    fn clear(&mut self) {
        self.data.fill(0.0);
    }

    fn band(&self, i: usize, d: usize) -> f64 {
        self.data[i * (self.p + 1) + d]
    }

    fn cb(&self, i: usize, b: usize) -> f64 {
        self.data[self.cb0 + i * (self.n - self.k) + b]
    }

    fn bb(&self, a: usize, b: usize) -> f64 {
        self.data[self.bb0 + a * (self.n - self.k) + b]
    }

    /// Adds `v` to `N(i, j)` and `N(j, i)` (once if `i == j`).
    #[inline]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        let at = self.position(i, j);
        self.data[at] += v;
    }

    /// Where `N(i, j)` (and `N(j, i)`) is kept in `data`.
    fn position(&self, i: usize, j: usize) -> usize {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        match (i < k, j < k) {
            (true, true) => {
                let d = cyclic(j + k - i, k);
                if d <= p {
                    i * (p + 1) + d
                } else {
                    j * (p + 1) + (k - d)
                }
            }
            (true, false) => self.cb0 + i * nb + (j - k),
            (false, true) => self.cb0 + j * nb + (i - k),
            (false, false) => self.bb0 + (i.min(j) - k) * nb + (i.max(j) - k),
        }
    }

    /// `out = N v`.
    fn mul(&self, v: &[f64], out: &mut [f64]) {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        out.fill(0.0);
        for i in 0..k {
            for d in 0..=p {
                let a = self.band(i, d);
                let j = cyclic(i + d, k);
                out[i] += a * v[j];
                if d != 0 {
                    out[j] += a * v[i];
                }
            }
        }
        // The border by column: each scalar's sum in a register (adding into `out[k + b]` row
        // by row made one chain of dependent stores of all `k` rows).
        for b in 0..nb {
            let vb = v[k + b];
            let mut sum = 0.0;
            for i in 0..k {
                let a = self.cb(i, b);
                out[i] += a * vb;
                sum += a * v[i];
            }
            out[k + b] += sum;
        }
        for a in 0..nb {
            for b in a..nb {
                let x = self.bb(a, b);
                out[k + a] += x * v[k + b];
                if a != b {
                    out[k + b] += x * v[k + a];
                }
            }
        }
    }

    /// The whole matrix, dense (for small `k`, and for the tests).
    fn dense(&self) -> DMatrix<f64> {
        let (k, p, nb) = (self.k, self.p, self.n - self.k);
        let mut m = DMatrix::zeros(self.n, self.n);
        let mut put = |i: usize, j: usize, v: f64| {
            m[(i, j)] += v;
            if i != j {
                m[(j, i)] += v;
            }
        };
        for i in 0..k {
            for d in 0..=p {
                put(i, cyclic(i + d, k), self.band(i, d));
            }
            for b in 0..nb {
                put(i, k + b, self.cb(i, b));
            }
        }
        for a in 0..nb {
            for b in a..nb {
                put(k + a, k + b, self.bb(a, b));
            }
        }
        m
    }
}

/// Most columns of a row that [`Runs`] groups (a rate row has nine; longer rows are taken one
/// by one).
const RUN_COLUMNS: usize = 12;

/// Pairs of entries of a row of [`RUN_COLUMNS`] entries.
const PAIRS: usize = RUN_COLUMNS * (RUN_COLUMNS + 1) / 2;

/// The linear rows as runs of consecutive rows on the same columns (one point's torque rows,
/// one interval's rate rows: up to `2 n` rows on the same five or nine columns), for the
/// passes over the rows: a run reads its columns' values once, keeps their sums in registers
/// across its rows (a kernel per row length, unrolled) and writes them once. Each sum still adds
/// the rows' terms in the rows' order, so every pass gives what one row after another gives, to
/// the bit.
struct Runs {
    /// Per run: its first row, the row after its last, and where its pairs' positions in the
    /// normal matrix start in `pos`; `u32::MAX` where its rows are taken one by one (a row
    /// without entries or longer than [`RUN_COLUMNS`], or two of its pairs at one position).
    runs: Vec<(u32, u32, u32)>,
    /// The positions in the normal matrix of every pair of entries (`a <= b`) of each run's
    /// columns, and of each row taken one by one, for [`Runs::add_rows`].
    pos: Vec<u32>,
}

/// Calls `$f::<N>($args)` for the row length `$n` (1 to [`RUN_COLUMNS`]).
macro_rules! by_length {
    ($n:expr, $f:ident, $($args:expr),*) => {
        match $n {
            1 => $f::<1>($($args),*),
            2 => $f::<2>($($args),*),
            3 => $f::<3>($($args),*),
            4 => $f::<4>($($args),*),
            5 => $f::<5>($($args),*),
            6 => $f::<6>($($args),*),
            7 => $f::<7>($($args),*),
            8 => $f::<8>($($args),*),
            9 => $f::<9>($($args),*),
            10 => $f::<10>($($args),*),
            11 => $f::<11>($($args),*),
            _ => $f::<12>($($args),*),
        }
    };
}

/// The pairs' positions of row `c` (`a <= b`), appended to `pos`.
fn pair_positions(c: &[u32], nm: &Normal, pos: &mut Vec<u32>) {
    for a in 0..c.len() {
        for b in a..c.len() {
            pos.push(nm.position(c[a] as usize, c[b] as usize) as u32);
        }
    }
}

impl Runs {
    fn new(rows: &LinearRows, nm: &Normal) -> Self {
        let (mut runs, mut pos) = (Vec::new(), Vec::new());
        let mut r = 0;
        while r < rows.len() {
            let c = rows.row(r).0;
            let mut end = r + 1;
            while end < rows.len() && rows.row(end).0 == c {
                end += 1;
            }
            let at = pos.len();
            pair_positions(c, nm, &mut pos);
            let mut seen = pos[at..].to_vec();
            seen.sort_unstable();
            seen.dedup();
            if (1..=RUN_COLUMNS).contains(&c.len()) && seen.len() == pos.len() - at {
                runs.push((r as u32, end as u32, at as u32));
            } else {
                pos.truncate(at);
                for row in r..end {
                    pair_positions(rows.row(row).0, nm, &mut pos);
                }
                runs.push((r as u32, end as u32, u32::MAX));
            }
            r = end;
        }
        Runs { runs, pos }
    }

    /// `out[r] = a_r x` for every row.
    fn mul(&self, rows: &LinearRows, x: &[f64], out: &mut [f64]) {
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            let c = rows.row(a).0;
            if at == u32::MAX {
                for (r, o) in (a..b).zip(&mut out[a..b]) {
                    let (c, v) = rows.row(r);
                    *o = c.iter().zip(v).map(|(&j, &a)| a * x[j as usize]).sum();
                }
            } else {
                let vals = &rows.val[rows.start[a]..rows.start[b]];
                by_length!(c.len(), mul_run, c, vals, x, &mut out[a..b]);
            }
        }
    }

    /// `out += A' z`, and with `size`, `size += |A|' |z|` (the size of the terms).
    fn add_transposed(
        &self,
        rows: &LinearRows,
        z: &[f64],
        out: &mut [f64],
        mut size: Option<&mut [f64]>,
    ) {
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            if at == u32::MAX {
                for r in a..b {
                    let (c, v) = rows.row(r);
                    for (&j, &a) in c.iter().zip(v) {
                        let t = a * z[r];
                        out[j as usize] += t;
                        if let Some(s) = size.as_deref_mut() {
                            s[j as usize] += t.abs();
                        }
                    }
                }
                continue;
            }
            let c = rows.row(a).0;
            let vals = &rows.val[rows.start[a]..rows.start[b]];
            match size.as_deref_mut() {
                Some(s) => by_length!(c.len(), add_sized_run, c, vals, &z[a..b], out, s),
                None => by_length!(c.len(), add_run, c, vals, &z[a..b], out),
            }
        }
    }

    /// Adds `G' D G` of the linear rows into the normal matrix.
    fn add_rows(&self, rows: &LinearRows, d: &[f64], nm: &mut Normal) {
        let (mut next, mut acc) = (0, [0.0; PAIRS]);
        for &(a, b, at) in &self.runs {
            let (a, b) = (a as usize, b as usize);
            if at == u32::MAX {
                for r in a..b {
                    let v = rows.row(r).1;
                    for x in 0..v.len() {
                        let dx = d[r] * v[x];
                        for &vy in &v[x..] {
                            nm.data[self.pos[next] as usize] += dx * vy;
                            next += 1;
                        }
                    }
                }
                continue;
            }
            let c = rows.row(a).0;
            let n = c.len();
            let pos = &self.pos[at as usize..at as usize + n * (n + 1) / 2];
            next = at as usize + pos.len();
            let vals = &rows.val[rows.start[a]..rows.start[b]];
            let io = (&mut nm.data[..], &mut acc);
            by_length!(n, rows_run, pos, vals, &d[a..b], io);
        }
    }
}

/// [`Runs::mul`] on one run of rows of `N` entries on the columns `c`.
#[inline]
fn mul_run<const N: usize>(c: &[u32], vals: &[f64], x: &[f64], out: &mut [f64]) {
    let xs: [f64; N] = std::array::from_fn(|t| x[c[t] as usize]);
    for (o, v) in out.iter_mut().zip(vals.as_chunks::<N>().0) {
        *o = v.iter().zip(&xs).map(|(&a, &x)| a * x).sum();
    }
}

/// [`Runs::add_transposed`] on one run, without the terms' size.
#[inline]
fn add_run<const N: usize>(c: &[u32], vals: &[f64], z: &[f64], out: &mut [f64]) {
    let mut acc: [f64; N] = std::array::from_fn(|t| out[c[t] as usize]);
    for (v, &zr) in vals.as_chunks::<N>().0.iter().zip(z) {
        for (s, &a) in acc.iter_mut().zip(v) {
            *s += a * zr;
        }
    }
    for (&j, &s) in c.iter().zip(&acc) {
        out[j as usize] = s;
    }
}

/// [`Runs::add_transposed`] on one run, with the terms' size.
#[inline]
fn add_sized_run<const N: usize>(
    c: &[u32],
    vals: &[f64],
    z: &[f64],
    out: &mut [f64],
    size: &mut [f64],
) {
    let mut acc: [f64; N] = std::array::from_fn(|t| out[c[t] as usize]);
    let mut abs: [f64; N] = std::array::from_fn(|t| size[c[t] as usize]);
    for (v, &zr) in vals.as_chunks::<N>().0.iter().zip(z) {
        for ((s, m), &a) in acc.iter_mut().zip(abs.iter_mut()).zip(v) {
            let t = a * zr;
            *s += t;
            *m += t.abs();
        }
    }
    for ((&j, &s), &m) in c.iter().zip(&acc).zip(&abs) {
        out[j as usize] = s;
        size[j as usize] = m;
    }
}

/// [`Runs::add_rows`] on one run: `d_r a_r a_r'` of each row into the pairs' positions `pos`.
#[inline]
fn rows_run<const N: usize>(
    pos: &[u32],
    vals: &[f64],
    d: &[f64],
    (data, acc): (&mut [f64], &mut [f64; PAIRS]),
) {
    for (s, &q) in acc.iter_mut().zip(pos) {
        *s = data[q as usize];
    }
    for (v, &dr) in vals.as_chunks::<N>().0.iter().zip(d) {
        let mut p = 0;
        for x in 0..N {
            let dx = dr * v[x];
            for &vy in &v[x..] {
                acc[p] += dx * vy;
                p += 1;
            }
        }
    }
    for (&s, &q) in acc.iter().zip(pos) {
        data[q as usize] = s;
    }
}

/// A factorisation of the normal matrix: either dense, or the banded interior (the first `k -
/// p` coefficients) with a dense Schur complement on the border (the last `p` coefficients
/// and the scalars).
enum Factor {
    Dense(nalgebra::Cholesky<f64, nalgebra::Dyn>),
    Bordered(Bordered),
}

struct Bordered {
    /// Interior size `k - p`, half-width `p`.
    ni: usize,
    p: usize,
    /// Banded Cholesky factor of the interior: `l[i (p + 1) + d] = L(i, i - d)`.
    l: Vec<f64>,
    /// `1 / L(i, i)`.
    inv: Vec<f64>,
    /// `A_IB` (interior rows, border columns), column-major `ni x nbt`.
    aib: Vec<f64>,
    /// `X = A_II^-1 A_IB`, same layout.
    x: Vec<f64>,
    nbt: usize,
    schur: nalgebra::Cholesky<f64, nalgebra::Dyn>,
}

impl Factor {
    /// Factors `N + reg I` (`reg >= 0`, a static regularisation that iterative refinement
    /// against `N` then takes out).
    fn new(nm: &Normal, reg: f64) -> Option<Factor> {
        let (k, p) = (nm.k, nm.p);
        if k <= 64 || k < 3 * p + 2 {
            let mut d = nm.dense();
            for i in 0..nm.n {
                d[(i, i)] += reg;
            }
            return nalgebra::Cholesky::new(d).map(Factor::Dense);
        }
        let ni = k - p;
        let nbt = p + (nm.n - k);
        let (mut l, aib, mut abb) = split(nm, reg);
        let inv = band_cholesky(&mut l, ni, p)?;
        let mut x = aib.clone();
        // A column of zeros (the elastic slack's, without rate rows) solves to zeros.
        let mut cols: Vec<&mut [f64]> = x
            .chunks_exact_mut(ni)
            .filter(|c| c.iter().any(|v| v.to_bits() != 0))
            .collect();
        band_solve_columns(&l, &inv, ni, p, &mut cols);
        // A_BB - A_IB' X, symmetric.
        for a in 0..nbt {
            for b in a..nbt {
                let s: f64 = (0..ni).map(|i| aib[a * ni + i] * x[b * ni + i]).sum();
                abb[(a, b)] -= s;
                if a != b {
                    abb[(b, a)] -= s;
                }
            }
        }
        let schur = nalgebra::Cholesky::new(abb)?;
        Some(Factor::Bordered(Bordered {
            ni,
            p,
            l,
            inv,
            aib,
            x,
            nbt,
            schur,
        }))
    }

    /// Solves `N y = r` in place.
    fn solve(&self, r: &mut [f64]) {
        match self {
            Factor::Dense(c) => {
                let y = c.solve(&DVector::from_column_slice(r));
                r.copy_from_slice(y.as_slice());
            }
            Factor::Bordered(f) => {
                let (ni, nbt) = (f.ni, f.nbt);
                // r = (r_I, r_B) with r_B the last p coefficients then the scalars: the
                // variables' order is already interior, then border.
                let (ri, rb) = r.split_at_mut(ni);
                band_solve(&f.l, &f.inv, ni, f.p, ri);
                let mut yb = DVector::from_column_slice(rb);
                for a in 0..nbt {
                    let s: f64 = (0..ni).map(|i| f.aib[a * ni + i] * ri[i]).sum();
                    yb[a] -= s;
                }
                let yb = f.schur.solve(&yb);
                for a in 0..nbt {
                    let ya = yb[a];
                    for i in 0..ni {
                        ri[i] -= f.x[a * ni + i] * ya;
                    }
                }
                rb.copy_from_slice(yb.as_slice());
            }
        }
    }
}

/// The normal matrix (plus `reg` on the diagonal) as the interior band `L(i, i - d)` of the
/// first `k - p` coefficients, their coupling with the border (the last `p` coefficients and
/// the scalars) and the border's own block.
fn split(nm: &Normal, reg: f64) -> (Vec<f64>, Vec<f64>, DMatrix<f64>) {
    let (k, p) = (nm.k, nm.p);
    let ni = k - p;
    let nb = nm.n - k;
    let nbt = p + nb;
    // Interior band, as L(i, i - d).
    let mut l = vec![0.0; ni * (p + 1)];
    let mut aib = vec![0.0; ni * nbt];
    let mut abb = DMatrix::<f64>::zeros(nbt, nbt);
    // The interior's band: the normal matrix's own layout, shifted.
    for i in 0..ni {
        for d in 0..=p.min(ni - 1 - i) {
            l[(i + d) * (p + 1) + d] = nm.band(i, d);
        }
    }
    // Border index of a variable: coefficients k - p.. k, then the scalars.
    let border = |j: usize| if j < k { j - ni } else { p + (j - k) };
    let mut put = |i: usize, j: usize, v: f64| {
        let (i, j) = (i.min(j), i.max(j));
        match (i < ni, j < ni) {
            (true, true) => l[j * (p + 1) + (j - i)] += v,
            (true, false) => aib[border(j) * ni + i] += v,
            (false, _) => {
                let (a, b) = (border(i), border(j));
                abb[(a, b)] += v;
                if a != b {
                    abb[(b, a)] += v;
                }
            }
        }
    };
    for i in 0..k {
        for d in 0..=p {
            let v = nm.band(i, d);
            if i + d >= ni && v != 0.0 {
                put(i, cyclic(i + d, k), v);
            }
        }
        for b in 0..nb {
            put(i, k + b, nm.cb(i, b));
        }
    }
    for a in 0..nb {
        for b in a..nb {
            put(k + a, k + b, nm.bb(a, b));
        }
    }
    for i in 0..nm.n {
        put(i, i, reg);
    }
    (l, aib, abb)
}

/// Factors the normal matrix; where rounding has made it (numerically) indefinite, as it can
/// near the end when `D = Z S^-1` spans twenty orders of magnitude, with a static
/// regularisation of 1e-12, 1e-9, then 1e-6 of its largest diagonal entry.
fn factorise(nm: &Normal) -> Option<Factor> {
    Factor::new(nm, 0.0).or_else(|| {
        let (k, nb) = (nm.k, nm.n - nm.k);
        let diag = (0..k)
            .map(|i| nm.band(i, 0))
            .chain((0..nb).map(|a| nm.bb(a, a)))
            .fold(0.0_f64, f64::max);
        [1e-12, 1e-9, 1e-6]
            .iter()
            .find_map(|r| Factor::new(nm, r * diag))
    })
}

/// Cholesky factorisation in place of a symmetric positive definite band matrix of size `n`
/// and half-width `p`, stored as `a[i (p + 1) + d] = A(i, i - d)`; the reciprocals of the
/// factor's diagonal (so that the solves multiply: a division on their critical path made
/// them a tenth of `smooth`'s time), `None` if not positive definite.
fn band_cholesky(a: &mut [f64], n: usize, p: usize) -> Option<Vec<f64>> {
    let w = p + 1;
    let mut inv = vec![0.0; n];
    for i in 0..n {
        for d in (0..=p.min(i)).rev() {
            let j = i - d;
            // L(i, j) = (A(i, j) - sum_{m < j} L(i, m) L(j, m)) / L(j, j)
            let lo = i.saturating_sub(p);
            let mut s = a[i * w + d];
            for m in lo..j {
                s -= a[i * w + (i - m)] * a[j * w + (j - m)];
            }
            if d == 0 {
                if !(s > 0.0) || !s.is_finite() {
                    return None;
                }
                a[i * w] = s.sqrt();
                inv[i] = 1.0 / a[i * w];
            } else {
                a[i * w + d] = s * inv[j];
            }
        }
    }
    Some(inv)
}

/// Solves `L L' y = r` in place with the factor of [`band_cholesky`] and the reciprocals of
/// its diagonal.
fn band_solve(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
    band_solve_columns(l, inv, n, p, &mut [r]);
}

/// [`band_solve`] of several columns, side by side: each column takes the same operations in
/// the same order as alone (the same values), but the columns' substitutions, each a chain of
/// dependent multiplications and subtractions, overlap.
fn band_solve_columns(l: &[f64], inv: &[f64], n: usize, p: usize, cols: &mut [&mut [f64]]) {
    match p {
        1 => band_solve_columns_by::<1>(l, inv, n, cols),
        2 => band_solve_columns_by::<2>(l, inv, n, cols),
        3 => band_solve_columns_by::<3>(l, inv, n, cols),
        4 => band_solve_columns_by::<4>(l, inv, n, cols),
        _ => cols
            .iter_mut()
            .for_each(|c| band_solve_any(l, inv, n, p, c)),
    }
}

/// [`band_solve_columns`] for the half-width `P` (`smooth`'s is 3): away from the ends the
/// inner loops are unrolled, the terms subtracted in [`band_solve_any`]'s order (the same
/// values).
fn band_solve_columns_by<const P: usize>(
    l: &[f64],
    inv: &[f64],
    n: usize,
    cols: &mut [&mut [f64]],
) {
    if n <= 2 * P {
        return cols
            .iter_mut()
            .for_each(|c| band_solve_any(l, inv, n, P, c));
    }
    let w = P + 1;
    for c in cols.iter_mut() {
        band_solve_any_forward(l, inv, P, P, c);
    }
    for i in P..n {
        let li = &l[i * w..i * w + w];
        for c in cols.iter_mut() {
            let mut s = c[i];
            for d in (1..=P).rev() {
                s -= li[d] * c[i - d];
            }
            c[i] = s * inv[i];
        }
    }
    for c in cols.iter_mut() {
        for i in (n - P..n).rev() {
            let mut s = c[i];
            for m in (i + 1)..n {
                s -= l[m * w + (m - i)] * c[m];
            }
            c[i] = s * inv[i];
        }
    }
    for i in (0..n - P).rev() {
        for c in cols.iter_mut() {
            let mut s = c[i];
            for d in 1..=P {
                s -= l[(i + d) * w + d] * c[i + d];
            }
            c[i] = s * inv[i];
        }
    }
}

/// [`band_solve`] for any half-width.
fn band_solve_any(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
    let w = p + 1;
    for i in 0..n {
        let mut s = r[i];
        for m in i.saturating_sub(p)..i {
            s -= l[i * w + (i - m)] * r[m];
        }
        r[i] = s * inv[i];
    }
    for i in (0..n).rev() {
        let mut s = r[i];
        for m in (i + 1)..(i + 1 + p).min(n) {
            s -= l[m * w + (m - i)] * r[m];
        }
        r[i] = s * inv[i];
    }
}

/// The forward substitution of [`band_solve_any`] on the first `n` rows.
fn band_solve_any_forward(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
    let w = p + 1;
    for i in 0..n {
        let mut s = r[i];
        for m in i.saturating_sub(p)..i {
            s -= l[i * w + (i - m)] * r[m];
        }
        r[i] = s * inv[i];
    }
}

/// Half-width of the band of the coefficients coupled by any row or term (cyclic distance).
fn half_width(prog: &Program) -> usize {
    let k = prog.k;
    let cyc = |a: usize, b: usize| {
        let d = (b + k - a) % k;
        d.min(k - d)
    };
    // The widest pair of coefficients (index below `k`) of a row or term.
    let span = |c: &[usize]| {
        let mut p = 0;
        for (a, &i) in c.iter().enumerate().filter(|&(_, &i)| i < k) {
            for &j in c[a + 1..].iter().filter(|&&j| j < k) {
                p = p.max(cyc(i, j));
            }
        }
        p
    };
    let mut cols = Vec::with_capacity(RUN_COLUMNS);
    let mut p = 0;
    for r in 0..prog.rows.len() {
        cols.clear();
        cols.extend(prog.rows.row(r).0.iter().map(|&j| j as usize));
        p = p.max(span(&cols));
    }
    for s in &prog.sums {
        for t in &s.terms {
            p = p.max(span(&t.idx));
        }
    }
    p.max(1)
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

/// The rank-`mn` correction of the convex sums' gradients: `N = N_s + U D U'`, `U` their
/// gradients, `D = z / s`; `N^-1 r = y - Y C^-1 U' y` with `y = N_s^-1 r`, `Y = N_s^-1 U`,
/// `C = D^-1 + U' Y`.
///
/// A scalar variable that only the sums' linear parts reach (the RMS objective's `rho`) has no
/// diagonal in `N_s`, which is then singular. Such a variable `j` is shifted ([`shifts`]): `N_s +
/// delta_j e_j e_j'` is factored, and `U` gains the column `e_j` with `D`'s entry `-delta_j`
/// (the same `N`).
struct Woodbury {
    y: Vec<Vec<f64>>,
    /// The shifted variables (the columns `e_j` after the gradients).
    shifted: Vec<usize>,
    c: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
}

/// The shifts `(j, delta_j)` of the scalar variables whose diagonal in `N_s` is (numerically)
/// zero against the sums' rank-one terms there, `delta_j = sum_k d_k g_kj^2`.
fn shifts(nm: &Normal, grads: &[Vec<f64>], st: &State, ml: usize) -> Vec<(usize, f64)> {
    let k = nm.k;
    (k..nm.n)
        .filter_map(|j| {
            let w: f64 = grads
                .iter()
                .enumerate()
                .map(|(a, g)| st.z[ml + a] * st.inv_s[ml + a] * g[j] * g[j])
                .sum();
            (w > 0.0 && nm.bb(j - k, j - k) < 1e-8 * w).then_some((j, w))
        })
        .collect()
}

impl Woodbury {
    fn new(
        f: &Factor,
        grads: &[Vec<f64>],
        shift: &[(usize, f64)],
        st: &State,
        ml: usize,
    ) -> Option<Woodbury> {
        let (mn, t) = (grads.len(), grads.len() + shift.len());
        let shifted: Vec<usize> = shift.iter().map(|&(j, _)| j).collect();
        if t == 0 {
            return Some(Woodbury {
                y: vec![],
                shifted,
                c: None,
            });
        }
        let n = st.x.len();
        let unit = |j: usize| {
            let mut v = vec![0.0; n];
            v[j] = 1.0;
            v
        };
        let y: Vec<Vec<f64>> = grads
            .iter()
            .cloned()
            .chain(shifted.iter().map(|&j| unit(j)))
            .map(|mut v| {
                f.solve(&mut v);
                v
            })
            .collect();
        let mut w = Woodbury {
            y,
            shifted,
            c: None,
        };
        let mut c = DMatrix::<f64>::zeros(t, t);
        for b in 0..t {
            let ub = w.u_dot(grads, &w.y[b]);
            for (a, v) in ub.into_iter().enumerate() {
                c[(a, b)] = v;
            }
        }
        for a in 0..mn {
            c[(a, a)] += st.s[ml + a] / st.z[ml + a];
        }
        for (i, &(_, delta)) in shift.iter().enumerate() {
            c[(mn + i, mn + i)] -= 1.0 / delta;
        }
        let lu = c.lu();
        if !lu.is_invertible() {
            return None;
        }
        w.c = Some(lu);
        Some(w)
    }

    /// `U' v`: the gradients', then the shifted unit columns' products with `v`.
    fn u_dot(&self, grads: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
        grads
            .iter()
            .map(|g| g.iter().zip(v).map(|(a, b)| a * b).sum())
            .chain(self.shifted.iter().map(|&j| v[j]))
            .collect()
    }

    /// Solves `N v = r` in place, `N = nm + U D U'`, with at most [`REFINEMENT_STEPS`] steps
    /// of iterative refinement against `N` itself (near the end `D` spans many orders of
    /// magnitude), until the residual is within [`REFINEMENT_TOLERANCE`] of `r`.
    /// `rhs` and `res` are workspaces of `r`'s length.
    fn solve_refined(
        &self,
        (nm, f, grads, d): (&Normal, &Factor, &[Vec<f64>], &[f64]),
        r: &mut [f64],
        (rhs, res): (&mut [f64], &mut [f64]),
    ) {
        rhs.copy_from_slice(r);
        let scale = inf_norm(rhs);
        self.solve(f, grads, r);
        for _ in 0..REFINEMENT_STEPS {
            nm.mul(r, res);
            for (g, &dk) in grads.iter().zip(d) {
                let gv: f64 = g.iter().zip(r.iter()).map(|(a, b)| a * b).sum();
                for (o, &gi) in res.iter_mut().zip(g) {
                    *o += dk * gv * gi;
                }
            }
            for (o, &b) in res.iter_mut().zip(rhs.iter()) {
                *o = b - *o;
            }
            if inf_norm(res) <= REFINEMENT_TOLERANCE * scale {
                break;
            }
            self.solve(f, grads, res);
            for (x, c) in r.iter_mut().zip(res.iter()) {
                *x += c;
            }
        }
    }

    /// Solves `N v = r` in place.
    fn solve(&self, f: &Factor, grads: &[Vec<f64>], r: &mut [f64]) {
        f.solve(r);
        if let Some(c) = &self.c {
            let u = DVector::from_vec(self.u_dot(grads, r));
            if let Some(w) = c.solve(&u) {
                for (k, yk) in self.y.iter().enumerate() {
                    for (ri, &yi) in r.iter_mut().zip(yk) {
                        *ri -= yi * w[k];
                    }
                }
            }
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

/// Factors `nm` with the `shift` on its diagonal, leaving `nm` as it was.
fn factor_shifted(nm: &mut Normal, shift: &[(usize, f64)]) -> Option<Factor> {
    let saved: Vec<(usize, f64)> = shift
        .iter()
        .map(|&(j, delta)| {
            let at = nm.position(j, j);
            let v = nm.data[at];
            nm.data[at] += delta;
            (at, v)
        })
        .collect();
    let factor = factorise(nm);
    for (at, v) in saved {
        nm.data[at] = v;
    }
    factor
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
    use super::super::Term;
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
