//! The [`Program`] as a second-order cone program for clarabel: the convex sums through
//! epigraph variables and rotated cones, so that a general conic solver solves it and
//! certifies infeasibility where there is no feasible point.
//!
//! Per distinct `beta_j` of the sums' terms a variable `r_j` with `r_j^2 <= beta_j` (the cone
//! `(beta_j + 1, beta_j - 1, 2 r_j)` in SOC(3)); per term of a [`Kind::InvSqrt`] sum a `t_j`
//! with `t_j r_j >= 1` (`(t_j + r_j, t_j - r_j, 2)`), so `t_j >= beta_j^(-1/2)`; per term of a
//! [`Kind::SquareOverSqrt`] sum a `v_j` with `v_j r_j >= tau_j^2` (`(v_j + r_j, v_j - r_j,
//! 2 tau_j)`); and the sum's row `sum_j w_j t_j <= bound` (or of `v_j`). Sharing `r_j` between
//! sums is exact: every use only wants `r_j` larger, so `r_j = beta_j^(1/2)` at an optimum.
//!
//! A program whose constraint matrix has the pattern of the previous one reuses the solver
//! through clarabel's data updates (no new symbolic analysis of its KKT system).

use std::collections::HashMap;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::{ConvexSolver, Kind, Program, Solution, SolverError, Term};

/// Most iterations of one solve.
const MAX_ITERATIONS: u32 = 200;

/// clarabel as a [`ConvexSolver`], with the solver of the last program kept for the next one of
/// the same pattern. Its termination tolerances are clarabel's own (1e-8); the `tolerance` of
/// [`ConvexSolver::solve`] is not used.
#[derive(Default)]
pub struct Clarabel {
    cache: Option<Cached>,
}

/// A solver set up for one pattern of `A` and cones: a program with the same pattern is solved
/// by updating its data (`update_q`, `update_A`, `update_b`). Equilibration stays that of the
/// first program.
struct Cached {
    solver: DefaultSolver<f64>,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    cones: Vec<SupportedConeT<f64>>,
}

/// The conic form `A x + s = b`, `s` in the cones, minimise `q' x`.
struct Conic {
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

/// Triplets of `A` and `b`, one row at a time.
#[derive(Default)]
struct Triplets {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, entries: impl IntoIterator<Item = (usize, f64)>, rhs: f64) {
        let r = self.b.len();
        for (j, v) in entries {
            if v != 0.0 {
                self.i.push(r);
                self.j.push(j);
                self.v.push(v);
            }
        }
        self.b.push(rhs);
    }
}

/// The extra variables of the conic form: `r` per distinct `beta` expression, an epigraph
/// variable per term.
struct Layout {
    /// Per sum, per term: (its `r`, its epigraph variable).
    vars: Vec<Vec<(usize, usize)>>,
    /// Number of variables in all.
    n: usize,
}

fn layout(prog: &Program) -> (Layout, Vec<Option<(usize, usize)>>) {
    let mut n = prog.q.len();
    let mut by_beta: HashMap<([usize; 4], [u64; 4]), usize> = HashMap::new();
    // Per (sum, term) in order: the `r` it opens, if any (its cone comes before the term's).
    let mut opens = Vec::new();
    let mut vars = Vec::with_capacity(prog.sums.len());
    for (si, sum) in prog.sums.iter().enumerate() {
        let mut v = Vec::with_capacity(sum.terms.len());
        for (ti, t) in sum.terms.iter().enumerate() {
            let key = (t.idx, t.beta.map(f64::to_bits));
            let r = match by_beta.get(&key) {
                Some(&r) => {
                    opens.push(None);
                    r
                }
                None => {
                    by_beta.insert(key, n);
                    opens.push(Some((si, ti)));
                    n += 1;
                    n - 1
                }
            };
            v.push((r, n));
            n += 1;
        }
        vars.push(v);
    }
    (Layout { vars, n }, opens)
}

/// The cone rows of one term: `r^2 <= beta` if it opens `r`, then its own.
fn term_cones(kind: Kind, t: &Term, (r, e): (usize, usize), opens: bool, cones: &mut Triplets) {
    if opens {
        let beta = || (0..4).map(|i| (t.idx[i], -t.beta[i]));
        cones.push(beta(), 1.0);
        cones.push(beta(), -1.0);
        cones.push([(r, -2.0)], 0.0);
    }
    cones.push([(e, -1.0), (r, -1.0)], 0.0);
    cones.push([(e, -1.0), (r, 1.0)], 0.0);
    match kind {
        Kind::InvSqrt => cones.push([], 2.0),
        Kind::SquareOverSqrt => {
            cones.push((0..4).map(|i| (t.idx[i], -2.0 * t.tau[i])), 2.0 * t.tau0)
        }
    }
}

fn conic(prog: &Program) -> Conic {
    let (lay, opens) = layout(prog);
    let mut lin = Triplets::default();
    for r in 0..prog.rows.len() {
        let (c, v) = prog.rows.row(r);
        lin.push(
            c.iter().map(|&j| j as usize).zip(v.iter().copied()),
            prog.rows.rhs[r],
        );
    }
    for (sum, vars) in prog.sums.iter().zip(&lay.vars) {
        let terms = sum.terms.iter().zip(vars).map(|(t, &(_, e))| (e, t.w));
        lin.push(terms.chain(sum.linear.iter().copied()), sum.bound);
    }
    let n_lin = lin.b.len();
    let mut cones = Triplets::default();
    let mut n_cones = 0;
    let mut o = opens.iter();
    for (sum, vars) in prog.sums.iter().zip(&lay.vars) {
        for (t, &rv) in sum.terms.iter().zip(vars) {
            let opens = o.next().is_some_and(|x| x.is_some());
            n_cones += 1 + usize::from(opens);
            term_cones(sum.kind, t, rv, opens, &mut cones);
        }
    }
    lin.i.extend(cones.i.iter().map(|&r| r + n_lin));
    lin.j.extend_from_slice(&cones.j);
    lin.v.extend_from_slice(&cones.v);
    lin.b.extend_from_slice(&cones.b);
    let a = CscMatrix::new_from_triplets(lin.b.len(), lay.n, lin.i, lin.j, lin.v);
    let mut cone = Vec::with_capacity(1 + n_cones);
    cone.push(SupportedConeT::NonnegativeConeT(n_lin));
    cone.extend((0..n_cones).map(|_| SupportedConeT::SecondOrderConeT(3)));
    let mut q = prog.q.clone();
    q.resize(lay.n, 0.0);
    Conic {
        q,
        a,
        b: lin.b,
        cones: cone,
    }
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettings::<f64> {
        verbose: std::env::var_os("PMC_SMOOTH_VERBOSE").is_some(),
        max_iter: MAX_ITERATIONS,
        // Iterative refinement of each KKT solve to 1e-9 (clarabel's default, 1e-13, spends a
        // third of the time refining solves far below the 1e-8 termination tolerances; the
        // cvxpy cross-check still agrees to 3e-8). Not looser: without refinement, or to 1e-8,
        // the solver reports `Solved` 1e-4 above the optimum at 1,000 knots (against cvxpy:
        // `tests/bench_smooth_vs_cvxpy.py`).
        iterative_refinement_reltol: 1e-9,
        iterative_refinement_abstol: 1e-10,
        // Data updates (a reused solver) are refused after a presolve.
        presolve_enable: false,
        ..DefaultSettings::default()
    }
}

impl Clarabel {
    /// The solver for `c`: the cached one with its data updated where the pattern is its own,
    /// else a new one.
    fn solver_for(&mut self, c: &Conic) -> Result<&mut DefaultSolver<f64>, SolverError> {
        let reusable = self.cache.as_ref().is_some_and(|k| {
            k.colptr == c.a.colptr && k.rowval == c.a.rowval && k.cones == c.cones
        });
        let updated = reusable
            && self.cache.as_mut().is_some_and(|k| {
                k.solver.update_q(&c.q).is_ok()
                    && k.solver.update_A(&c.a).is_ok()
                    && k.solver.update_b(&c.b).is_ok()
            });
        if !updated {
            let p = CscMatrix::<f64>::zeros((c.q.len(), c.q.len()));
            let mut solver = DefaultSolver::new(&p, &c.q, &c.a, &c.b, &c.cones, settings())
                .map_err(|e| SolverError::Failed {
                    solver: "clarabel",
                    status: format!("setup: {e}"),
                })?;
            // Ctrl-C: asked between the solver's iterations.
            solver.set_termination_callback(|_| pmc_kin::interrupt::requested());
            self.cache = Some(Cached {
                solver,
                colptr: c.a.colptr.clone(),
                rowval: c.a.rowval.clone(),
                cones: c.cones.clone(),
            });
        }
        match self.cache.as_mut() {
            Some(k) => Ok(&mut k.solver),
            None => Err(SolverError::Failed {
                solver: "clarabel",
                status: "no solver".into(),
            }),
        }
    }
}

impl ConvexSolver for Clarabel {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(
        &mut self,
        program: &Program,
        _start: &[f64],
        _tolerance: f64,
    ) -> Result<Solution, SolverError> {
        let c = conic(program);
        let solver = self.solver_for(&c)?;
        solver.solve();
        let sol = &solver.solution;
        let failed = |status: String| SolverError::Failed {
            solver: "clarabel",
            status,
        };
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::CallbackTerminated => return Err(SolverError::Interrupted),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(SolverError::Infeasible { solver: "clarabel" })
            }
            other => {
                return Err(failed(format!(
                    "status {other:?} after {} iterations",
                    sol.iterations
                )))
            }
        }
        let n = program.q.len();
        if sol.x[..n].iter().any(|v| !v.is_finite()) {
            return Err(failed("a non-finite solution".into()));
        }
        Ok(Solution {
            x: sol.x[..n].to_vec(),
            iterations: sol.iterations,
        })
    }
}
