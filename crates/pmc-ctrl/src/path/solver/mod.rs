//! The convex solvers of the path-dynamics core, behind one trait: an algorithm builds a
//! [`Program`] and hands it to a [`ConvexSolver`], and never names the solver.
//!
//! # The program
//!
//! Variables `x`: the `K` coefficients `c` of a periodic uniform cubic B-spline `beta(s)`
//! first, then a few scalars (for `smooth`: the peak ratio `lambda` and an elastic slack).
//! Minimise `q' x` subject to
//! - linear rows `G x <= h` ([`LinearRows`]);
//! - convex sums `sum_j w_j phi(beta_j, tau_j) + l' x <= bound` ([`Sum`]), each term at one point with
//!   `beta_j = beta_j' c` (four consecutive coefficients, > 0) and `tau_j = tau_j' c + tau0_j`:
//!   `phi = beta^(-1/2)` ([`Kind::InvSqrt`], the time to cover the path) or
//!   `phi = tau^2 beta^(-1/2)` ([`Kind::SquareOverSqrt`], a squared torque weighted by time;
//!   jointly convex for `beta > 0`).
//!
//! # The solvers
//!
//! - [`ipm::Ipm`]: a primal-dual interior-point method in these variables, each Newton step a
//!   cyclically banded system in `c` (fast: about `K` unknowns);
//! - [`clarabel::Clarabel`]: the same program as a second-order cone program, solved by
//!   clarabel, which certifies infeasibility;
//! - [`Fallback`]: one solver, and another where the first fails (the default:
//!   [`default_solver`], the interior point, then clarabel).

pub mod clarabel;
pub mod ipm;

/// Linear rows `sum_e val_e x[col_e] <= rhs` (compressed by row).
#[derive(Clone, Debug, Default)]
pub struct LinearRows {
    start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    pub(crate) rhs: Vec<f64>,
}

impl LinearRows {
    /// Appends a row; entries with the same column are summed, zeros left out.
    pub fn push(&mut self, entries: &[(usize, f64)], rhs: f64) {
        if self.start.is_empty() {
            self.start.push(0);
        }
        let first = self.col.len();
        for &(j, v) in entries {
            if v == 0.0 {
                continue;
            }
            match self.col[first..].iter().position(|&c| c as usize == j) {
                Some(p) => self.val[first + p] += v,
                None => {
                    self.col.push(j as u32);
                    self.val.push(v);
                }
            }
        }
        self.start.push(self.col.len());
        self.rhs.push(rhs);
    }

    /// Keeps the first `rows` rows (all of them if there are fewer).
    pub fn truncate(&mut self, rows: usize) {
        if rows < self.len() {
            self.col.truncate(self.start[rows]);
            self.val.truncate(self.start[rows]);
            self.start.truncate(rows + 1);
            self.rhs.truncate(rows);
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rhs.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rhs.is_empty()
    }

    #[inline]
    pub(crate) fn row(&self, r: usize) -> (&[u32], &[f64]) {
        let (a, b) = (self.start[r], self.start[r + 1]);
        (&self.col[a..b], &self.val[a..b])
    }

    #[cfg(test)]
    pub(crate) fn dot(&self, r: usize, x: &[f64]) -> f64 {
        let (c, v) = self.row(r);
        c.iter().zip(v).map(|(&j, &a)| a * x[j as usize]).sum()
    }
}

/// One collocation point's term of a convex sum: `w phi(beta, tau)` with `beta = beta' x[idx]`
/// (> 0) and `tau = tau' x[idx] + tau0`.
#[derive(Clone, Debug)]
pub struct Term {
    /// The four coefficients involved (indices into `x`, all below `K`).
    pub idx: [usize; 4],
    /// `beta`'s weights on them (the B-spline basis at the point).
    pub beta: [f64; 4],
    /// `tau`'s weights on them (unused by [`Kind::InvSqrt`]).
    pub tau: [f64; 4],
    /// `tau`'s constant part.
    pub tau0: f64,
    /// Quadrature weight `w_j` (-).
    pub w: f64,
}

/// The function of a convex sum's terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `phi = beta^(-1/2)`: the time to cover the path, normalised.
    InvSqrt,
    /// `phi = tau^2 beta^(-1/2)`: a squared torque weighted by time (jointly convex for
    /// `beta > 0`).
    SquareOverSqrt,
}

/// A convex constraint `sum_j w_j phi(beta_j, tau_j) + l' x <= bound`: the terms, and a linear
/// part on a few variables (the objective's epigraph variable, say: `sum - rho <= 0`).
#[derive(Clone, Debug)]
pub struct Sum {
    /// The function of each term.
    pub kind: Kind,
    /// One term per collocation point.
    pub terms: Vec<Term>,
    /// The linear part `l' x`, as `(variable, l)` (empty for none).
    pub linear: Vec<(usize, f64)>,
    /// Upper bound on the sum.
    pub bound: f64,
}

impl Sum {
    /// `sum_j w_j phi(beta_j, tau_j)` at `x` (the terms, without the linear part); `None` where
    /// some `beta_j <= 0`.
    pub fn terms_value(&self, x: &[f64]) -> Option<f64> {
        let mut f = 0.0;
        for t in &self.terms {
            let beta: f64 = (0..4).map(|i| t.beta[i] * x[t.idx[i]]).sum();
            if !(beta > 0.0) {
                return None;
            }
            let phi = match self.kind {
                Kind::InvSqrt => 1.0,
                Kind::SquareOverSqrt => {
                    let tau: f64 = (0..4).map(|i| t.tau[i] * x[t.idx[i]]).sum::<f64>() + t.tau0;
                    tau * tau
                }
            };
            f += t.w * phi / beta.sqrt();
        }
        Some(f)
    }
}

/// The program: minimise `q' x` subject to the linear rows and the convex sums. The first `k`
/// variables are the periodic B-spline coefficients; the others (at most a few) are scalars.
#[derive(Clone, Debug)]
pub struct Program {
    /// Number of periodic B-spline coefficients `K` (the first variables).
    pub k: usize,
    /// Objective `q` (one entry per variable).
    pub q: Vec<f64>,
    /// Linear rows `G x <= h`.
    pub rows: LinearRows,
    /// Convex sums `f_k(x) <= bound_k`.
    pub sums: Vec<Sum>,
}

/// The solution and the iterations it took.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The variables at the optimum.
    pub x: Vec<f64>,
    /// Iterations made.
    pub iterations: u32,
}

/// Why a solver returned no solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// The program has no feasible point (certified by the solver).
    #[error("{solver}: the program is infeasible")]
    Infeasible {
        /// Which solver.
        solver: &'static str,
    },
    /// The solver stopped without a solution it certifies.
    #[error("{solver} failed: {status}")]
    Failed {
        /// Which solver.
        solver: &'static str,
        /// Its status, or what went wrong.
        status: String,
    },
    /// Stopped by an interrupt ([`pmc_kin::interrupt`], Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

/// A solver of [`Program`]s.
pub trait ConvexSolver {
    /// Its name, as errors report it (`ipm`, `clarabel`).
    fn name(&self) -> &'static str;

    /// Solves `program` from `start` (one value per variable, satisfying the floor rows
    /// strictly: every `beta > 0`; a solver may ignore it) to the relative `tolerance` on the
    /// residuals and the gap (a solver with tolerances of its own may ignore it).
    fn solve(
        &mut self,
        program: &Program,
        start: &[f64],
        tolerance: f64,
    ) -> Result<Solution, SolverError>;
}

/// `first`, and `second` wherever `first` fails (but not when interrupted).
pub struct Fallback<A, B> {
    /// Asked first.
    pub first: A,
    /// Asked where `first` fails.
    pub second: B,
}

impl<A: ConvexSolver, B: ConvexSolver> ConvexSolver for Fallback<A, B> {
    fn name(&self) -> &'static str {
        self.first.name()
    }

    fn solve(
        &mut self,
        program: &Program,
        start: &[f64],
        tolerance: f64,
    ) -> Result<Solution, SolverError> {
        match self.first.solve(program, start, tolerance) {
            Err(SolverError::Interrupted) => Err(SolverError::Interrupted),
            Err(err) => {
                if std::env::var_os("PMC_SMOOTH_VERBOSE").is_some() {
                    eprintln!("{err}; asking {}", self.second.name());
                }
                self.second.solve(program, start, tolerance)
            }
            ok => ok,
        }
    }
}

/// The interior-point method, and clarabel where it fails (an infeasible program, say: clarabel
/// certifies it).
pub fn default_solver() -> Fallback<ipm::Ipm, clarabel::Clarabel> {
    Fallback {
        first: ipm::Ipm,
        second: clarabel::Clarabel::default(),
    }
}

/// `j mod k`, without an integer division where `j < 2 k` (the wrap of a periodic index: a
/// division costs tens of cycles, and the normal matrix's assembly takes one per entry).
#[inline]
pub(crate) fn cyclic(j: usize, k: usize) -> usize {
    if j < k {
        j
    } else if j - k < k {
        j - k
    } else {
        j % k
    }
}
