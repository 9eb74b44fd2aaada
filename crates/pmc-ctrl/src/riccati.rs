//! Continuous algebraic Riccati equation (CARE), written here on faer.
//!
//! Solves, for the stabilising `P = P'`,
//!
//! `A' P + P A - (P B + N) R^-1 (B' P + N') + Q = 0`,   `K = R^-1 (B' P + N')`,
//!
//! with `A` n x n, `B` n x m, `Q = Q'` n x n, `R = R' > 0` m x m and the cross weight `N` n x m
//! (eq. 15-16 of the paper, Matlab's `care`/`lqr`, scipy's `solve_continuous_are`), for an LQR
//! cost bounded below: `Q - N R^-1 N' >= 0` (`Q >= 0` without `N`), checked before the solve
//! ([`CtrlError::QNotPositiveSemidefinite`], [`CtrlError::RNotPositiveDefinite`]). "Stabilising"
//! means `A - B K` Hurwitz; it exists iff `(A, B)` is stabilisable and the Hamiltonian below has
//! no eigenvalue on the imaginary axis (e.g. `(Q - N R^-1 N', A - B R^-1 N')` detectable with
//! `Q - N R^-1 N' >= 0`).
//!
//! # Method
//! 1. **Cross-term reduction.** With `A_r = A - B R^-1 N'`, `Q_r = Q - N R^-1 N'` and
//!    `G = B R^-1 B'` the equation is `A_r' P + P A_r - P G P + Q_r = 0` (expand the product and
//!    regroup; the residual matrix is the same).
//! 2. **Matrix sign function of the Hamiltonian** `H = [[A_r, -G], [-Q_r, -A_r']]` (Roberts 1971;
//!    Byers 1987; Gardiner & Laub 1986): Newton's iteration `Z <- (Z/c + c Z^-1)/2` from `Z = H`,
//!    each inverse by faer's LU with partial pivoting, with determinant scaling
//!    `c = |det Z|^(1/2n)` (from the LU's diagonal, in logarithms) until the relative step is
//!    below 1e-2, then unscaled until it is below `sign_tolerance` (quadratic convergence), or
//!    below 1e-8 and no longer decreasing (rounding level of an ill-conditioned problem).
//!    `W = sign(H)` has `[I; P]` in the kernel of `W + I` (it spans H's stable invariant subspace:
//!    `H [I; P] = [I; P] (A_r - G P)`), so `P` is the least-squares solution of the overdetermined
//!    `[W12; W22 + I] P = -[W11 + I; W21]` (faer's column-pivoted QR), then symmetrised.
//! 3. **Newton–Kleinman polish** in defect-correction form: with `K = R^-1 (B'P + N')`,
//!    `A_c = A - B K` (= `A_r - G P`) and the residual `Res(P)`, solve the Lyapunov equation
//!    `A_c' D + D A_c + Res(P) = 0` and set `P <- P + D` (Newton's method on the Riccati map,
//!    whose derivative at `P` is `D -> A_c' D + D A_c`). Because the correction is small, its own
//!    rounding errors are relative to the correction: one to three steps bring the residual to
//!    rounding level. A step is kept only if it lowers the residual. The residual is evaluated
//!    in the factored form `A'P + PA - S R^-1 S' + Q`, `S = PB + N`, not as `P G P`: with a large
//!    `P` and weakly controllable directions (`|PB| << |P| |B|`) the latter loses orders of
//!    magnitude more to rounding (measured: a 10-state single-input case went from 9e-10 to
//!    2e-13 relative residual).
//! 4. **Checks**: `A - B K` Hurwitz (eigenvalues by faer's real Schur-based `eigenvalues`),
//!    `P` symmetric positive semi-definite (theory guarantees it as `Q_r >= 0`), and the
//!    relative residual below `residual_tolerance`.
//!
//! # Why this method
//! The sign function needs only LU factorisations and matrix products, which faer provides
//! robustly, whereas a Schur (Laub) method needs an ordered real Schur form that faer does not
//! expose; scaled Newton sign iteration converges in ~10 iterations for the small, well-separated
//! problems of this crate, and fails detectably (a singular iterate or no convergence) when the
//! Hamiltonian has imaginary-axis eigenvalues. The sign function's accuracy degrades with the
//! conditioning of the stable subspace, which is why the Newton–Kleinman polish follows: it is
//! quadratically convergent from the stabilising sign-function estimate and yields a residual at
//! rounding level. The Lyapunov equations of the polish are solved by the Kronecker-vectorised
//! dense LU for `n <= 16` (`n^2 <= 256` unknowns: exact and cheap at these sizes) and by Roberts'
//! sign iteration above ([`crate::linalg::lyapunov`]).

use faer::prelude::*;
use faer::{c64, Mat, Side};

use crate::error::CtrlError;
use crate::linalg::{all_finite, asymmetry, check_finite, frobenius, lyapunov, symmetrize};

/// Tuning of [`care_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CareOptions {
    /// Most iterations of the sign function (100).
    pub max_sign_iterations: usize,
    /// Stop the sign iteration when `||Z_k+1 - Z_k||_F <= sign_tolerance ||Z_k+1||_F` (1e-13).
    pub sign_tolerance: f64,
    /// Most Newton–Kleinman polishing steps (4; usually 1-2 are taken).
    pub max_newton_steps: usize,
    /// Largest accepted relative residual (1e-8); above it [`CtrlError::ResidualTooLarge`].
    pub residual_tolerance: f64,
    /// Largest accepted relative asymmetry of `Q` and `R` (1e-10).
    pub symmetry_tolerance: f64,
}

impl Default for CareOptions {
    fn default() -> Self {
        CareOptions {
            max_sign_iterations: 100,
            sign_tolerance: 1e-13,
            max_newton_steps: 4,
            residual_tolerance: 1e-8,
            symmetry_tolerance: 1e-10,
        }
    }
}

/// The stabilising solution of a CARE.
#[derive(Clone, Debug)]
pub struct CareSolution {
    /// `P = P'` (n x n), the stabilising solution.
    pub p: Mat<f64>,
    /// `K = R^-1 (B' P + N')` (m x n); `u = -K x` is the optimal feedback.
    pub k: Mat<f64>,
    /// Eigenvalues of `A - B K` (all with negative real part).
    pub closed_loop_poles: Vec<c64>,
    /// Relative Frobenius residual
    /// `||A'P + PA - (PB+N) R^-1 (B'P+N') + Q||_F / (||A'P||_F + ||PA||_F + ||(PB+N) R^-1 (B'P+N')||_F + ||Q||_F)`.
    pub residual: f64,
    /// Smallest eigenvalue of `P`.
    pub p_min_eigenvalue: f64,
    /// Sign-function iterations taken.
    pub sign_iterations: usize,
    /// Newton–Kleinman steps kept.
    pub newton_steps: usize,
}

/// Solve the CARE with default [`CareOptions`]; see the module documentation. `n` is the cross
/// weight `N` (n x m), `None` for zero.
pub fn care(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
) -> Result<CareSolution, CtrlError> {
    care_with(a, b, q, r, n, &CareOptions::default())
}

/// `(K, S, E)`: gain, Riccati solution and closed-loop eigenvalues, as python-control's `lqr`.
pub type LqrTriple = (Mat<f64>, Mat<f64>, Vec<c64>);

/// Linear-quadratic regulator, python-control's `K, S, E = lqr(A, B, Q, R, N)`: the gain `K`,
/// the Riccati solution `S = P` and the closed-loop eigenvalues `E` of `A - B K`.
pub fn lqr(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
) -> Result<LqrTriple, CtrlError> {
    let s = care(a, b, q, r, n)?;
    Ok((s.k, s.p, s.closed_loop_poles))
}

fn shape(
    matrix: &'static str,
    m: MatRef<'_, f64>,
    rows: usize,
    cols: usize,
    what: &str,
) -> Result<(), CtrlError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(CtrlError::DimensionMismatch {
            matrix,
            rows: m.nrows(),
            cols: m.ncols(),
            expected: format!("{rows}x{cols} ({what})"),
        });
    }
    Ok(())
}

/// Validated, reduced problem data.
struct Reduced {
    /// `A_r = A - B R^-1 N'`.
    ar: Mat<f64>,
    /// `G = B R^-1 B'`.
    g: Mat<f64>,
    /// `Q_r = Q - N R^-1 N'`.
    qr: Mat<f64>,
    /// The original `A`, `B`, `Q` (symmetrised) and `N` (zero if not given).
    a: Mat<f64>,
    b: Mat<f64>,
    q: Mat<f64>,
    n: Mat<f64>,
    /// Cholesky factor of `R`.
    llt: faer::linalg::solvers::Llt<f64>,
}

/// The state weight the checks are on: `Q`, or with a cross weight `N` the Schur complement
/// `Q - N R^-1 N'`.
fn state_weight_name(cross_weight: bool) -> &'static str {
    if cross_weight {
        "Q - N R^-1 N'"
    } else {
        "Q"
    }
}

fn validate_and_reduce(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    opts: &CareOptions,
) -> Result<Reduced, CtrlError> {
    let nx = a.nrows();
    if nx == 0 || a.ncols() != nx {
        return Err(CtrlError::DimensionMismatch {
            matrix: "A",
            rows: a.nrows(),
            cols: a.ncols(),
            expected: "square, at least 1x1".into(),
        });
    }
    let m = b.ncols();
    if b.nrows() != nx || m == 0 {
        return Err(CtrlError::DimensionMismatch {
            matrix: "B",
            rows: b.nrows(),
            cols: b.ncols(),
            expected: format!("{nx}xm with m >= 1 (n = {nx} from A)"),
        });
    }
    shape("Q", q, nx, nx, "n x n, n from A")?;
    shape("R", r, m, m, "m x m, m from the columns of B")?;
    if let Some(nm) = n {
        shape("N", nm, nx, m, "n x m, n from A, m from B")?;
    }
    check_finite("A", a)?;
    check_finite("B", b)?;
    check_finite("Q", q)?;
    check_finite("R", r)?;
    if let Some(nm) = n {
        check_finite("N", nm)?;
    }
    let qa = asymmetry(q);
    if qa > opts.symmetry_tolerance {
        return Err(CtrlError::QNotPositiveSemidefinite {
            matrix: "Q",
            reason: format!(
                "|Q - Q'|_F / |Q|_F = {qa:.3e} > {:.1e}",
                opts.symmetry_tolerance
            ),
        });
    }
    let ra = asymmetry(r);
    if ra > opts.symmetry_tolerance {
        return Err(CtrlError::RNotPositiveDefinite {
            reason: format!(
                "|R - R'|_F / |R|_F = {ra:.3e} > {:.1e}",
                opts.symmetry_tolerance
            ),
        });
    }
    let r = symmetrize(r);
    let q = symmetrize(q);
    let eig = r
        .as_ref()
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| CtrlError::RNotPositiveDefinite {
            reason: format!("eigenvalue computation failed: {e:?}"),
        })?;
    let (lo, hi) = (eig[0], eig[eig.len() - 1]);
    if !(lo > hi.abs() * 1e-14 && lo > 0.0) {
        return Err(CtrlError::RNotPositiveDefinite {
            reason: format!("eigenvalues range from {lo:.3e} to {hi:.3e}"),
        });
    }
    let llt = r
        .as_ref()
        .llt(Side::Lower)
        .map_err(|e| CtrlError::RNotPositiveDefinite {
            reason: format!("Cholesky factorisation failed: {e:?}"),
        })?;
    let nt = match n {
        Some(nm) => nm.transpose().to_owned(),
        None => Mat::zeros(m, nx),
    };
    let rinv_nt = llt.solve(&nt);
    let ar = a - b * &rinv_nt;
    let g = symmetrize((b * llt.solve(b.transpose().to_owned())).as_ref());
    let qr = match n {
        Some(nm) => symmetrize((&q - nm * &rinv_nt).as_ref()),
        None => q.clone(),
    };
    // The cost must be bounded below: Q >= 0 (with N: the Schur complement Q - N R^-1 N' >= 0),
    // checked here, before the solve, so that an indefinite weight is named as such instead of
    // surfacing as a Hamiltonian without a stabilising solution.
    let qr_eig = qr
        .as_ref()
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| CtrlError::NoConvergence {
            what: "eigenvalues of Q - N R^-1 N'",
            reason: format!("{e:?}"),
        })?;
    let qr_scale = qr_eig.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if qr_eig[0] < -1e-12 * qr_scale {
        let matrix = state_weight_name(n.is_some());
        return Err(CtrlError::QNotPositiveSemidefinite {
            matrix,
            reason: format!(
                "smallest eigenvalue {:.3e} < 0 (largest {:.3e})",
                qr_eig[0],
                qr_eig[qr_eig.len() - 1]
            ),
        });
    }
    Ok(Reduced {
        ar,
        g,
        qr,
        a: a.to_owned(),
        b: b.to_owned(),
        q,
        n: nt.transpose().to_owned(),
        llt,
    })
}

/// The residual `Res(P) = A'P + PA - S R^-1 S' + Q`, `S = P B + N` (symmetrised), and the gain
/// `K = R^-1 S'`. Evaluated in this factored form rather than as `A_r'P + P A_r - P G P + Q_r`:
/// when `P` is large and `P B` much smaller than `|P| |B|` (weakly controllable directions), the
/// product `P G P` loses far more to rounding than `S K`, and the Newton correction can be no more
/// accurate than the residual it is computed from.
fn residual_and_gain(red: &Reduced, p: &Mat<f64>) -> (Mat<f64>, Mat<f64>) {
    let s = p * &red.b + &red.n;
    let k = red.llt.solve(s.transpose().to_owned());
    let atp = red.a.transpose() * p;
    let res = &atp + atp.transpose() - &s * &k + &red.q;
    (symmetrize(res.as_ref()), k)
}

/// The residual matrix `A'P + PA - (PB+N) R^-1 (B'P+N') + Q` (evaluated as in the solver, with
/// `S = PB + N` and `R^-1 S'` by Cholesky) and the relative Frobenius residual defined in
/// [`CareSolution::residual`]. The inputs are validated as by [`care`]; `P` must be n x n.
pub fn care_residual(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    p: MatRef<'_, f64>,
) -> Result<(Mat<f64>, f64), CtrlError> {
    let red = validate_and_reduce(a, b, q, r, n, &CareOptions::default())?;
    shape("P", p, a.nrows(), a.nrows(), "n x n, n from A")?;
    check_finite("P", p)?;
    let s = p * &red.b + &red.n;
    let k = red.llt.solve(s.transpose().to_owned());
    let atp = a.transpose() * p;
    let pa = p * a;
    let quad = &s * &k;
    let res = &atp + &pa - &quad + &red.q;
    let scale = frobenius(atp.as_ref())
        + frobenius(pa.as_ref())
        + frobenius(quad.as_ref())
        + frobenius(red.q.as_ref());
    let rel = if scale > 0.0 {
        frobenius(res.as_ref()) / scale
    } else {
        frobenius(res.as_ref())
    };
    Ok((res, rel))
}

/// Matrix sign function of `h` by scaled Newton iteration; returns the sign and the iteration
/// count.
fn sign_function(h: &Mat<f64>, opts: &CareOptions) -> Result<(Mat<f64>, usize), String> {
    let dim = h.nrows();
    let mut z = h.clone();
    let mut scaling = true;
    let mut prev_diff = f64::INFINITY;
    for it in 1..=opts.max_sign_iterations {
        let lu = z.partial_piv_lu();
        let u = lu.U();
        let logdet: f64 = (0..dim).map(|i| u[(i, i)].abs().ln()).sum();
        if !logdet.is_finite() {
            return Err(format!(
                "sign iteration {it}: the iterate is singular (Hamiltonian eigenvalue at 0)"
            ));
        }
        let zinv = faer::linalg::solvers::DenseSolveCore::inverse(&lu);
        let c = if scaling {
            (logdet / dim as f64).exp()
        } else {
            1.0
        };
        let z_new = Scale(0.5 / c) * &z + Scale(0.5 * c) * &zinv;
        if !all_finite(z_new.as_ref()) {
            return Err(format!("sign iteration {it}: non-finite iterate"));
        }
        let diff = frobenius((&z_new - &z).as_ref());
        let size = frobenius(z_new.as_ref());
        z = z_new;
        if diff <= opts.sign_tolerance * size {
            return Ok((z, it));
        }
        // Stagnation at the rounding level of an ill-conditioned problem: the quadratic decrease
        // has stopped while the step is already small; the Newton polish takes over from here.
        if !scaling && diff <= 1e-8 * size && diff >= 0.5 * prev_diff {
            return Ok((z, it));
        }
        if diff <= 1e-2 * size {
            scaling = false;
        }
        prev_diff = diff;
    }
    Err(format!(
        "sign iteration did not converge in {} iterations (Hamiltonian eigenvalues on or near the imaginary axis)",
        opts.max_sign_iterations
    ))
}

/// Relative rank threshold of the PBH tests: a smallest singular value below this fraction of
/// the matrix's norm is a lost rank. Rounding puts an exact loss at about 1e-16; a reachable
/// mode of a well-scaled system is many orders above.
const PBH_RANK_TOLERANCE: f64 = 1e-10;

/// Why the CARE has no stabilising solution, when the cause is structural: a mode of
/// `A_r = A - B R^-1 N'` with `Re lambda >= 0` (up to rounding) that `B` cannot reach
/// ([`CtrlError::NotStabilisable`]), or a mode on the imaginary axis that `Q_r` does not see
/// ([`CtrlError::NotDetectable`]: it puts an eigenvalue of the Hamiltonian on the axis; an unseen
/// mode strictly in the right half-plane does not prevent a stabilising solution), by the
/// Popov-Belevitch-Hautus rank tests on `[A_r - lambda I, B]` and `[A_r - lambda I; Q_r]`
/// (stabilisability of `(A, B)` and `(A_r, B)` are the same). `None` when both hold (the
/// failure is then numerical). Run only after a failure, so the solve pays nothing for it.
fn structural_cause(red: &Reduced, cost: &'static str) -> Option<CtrlError> {
    let nx = red.ar.nrows();
    let eigenvalues = red.ar.eigenvalues().ok()?;
    let a_scale = frobenius(red.ar.as_ref()).max(f64::MIN_POSITIVE);
    // Eigenvalues are accurate to about sqrt(eps) |A| for a defective (Jordan) mode.
    let axis = PBH_RANK_TOLERANCE.sqrt() * a_scale;
    // sigma_min of [A_r - lambda I, X] (columns appended: reachability) or of its dual
    // [A_r' - conj(lambda) I, X'] (rows appended: observability), relative to |[A_r, X]|.
    let margin = |lambda: &c64, x: &Mat<f64>, dual: bool| -> Option<f64> {
        let k = if dual { x.nrows() } else { x.ncols() };
        let m = Mat::<c64>::from_fn(nx, nx + k, |i, j| {
            if j < nx {
                let aij = if dual { red.ar[(j, i)] } else { red.ar[(i, j)] };
                let shift = if i == j {
                    if dual {
                        lambda.conj()
                    } else {
                        *lambda
                    }
                } else {
                    c64::new(0.0, 0.0)
                };
                c64::new(aij, 0.0) - shift
            } else if dual {
                c64::new(x[(j - nx, i)], 0.0)
            } else {
                c64::new(x[(i, j - nx)], 0.0)
            }
        });
        let sv = m.singular_values().ok()?;
        let scale = (a_scale.powi(2) + frobenius(x.as_ref()).powi(2)).sqrt();
        Some(sv.get(nx - 1).copied().unwrap_or(0.0) / scale.max(f64::MIN_POSITIVE))
    };
    let format = |l: &c64| format!("{:.4e}{:+.4e}i", l.re, l.im);
    for lambda in eigenvalues.iter().filter(|l| l.re >= -axis) {
        if let Some(m) = margin(lambda, &red.b, false) {
            if m < PBH_RANK_TOLERANCE {
                return Some(CtrlError::NotStabilisable {
                    eigenvalue: format(lambda),
                    margin: m,
                });
            }
        }
        if lambda.re.abs() > axis {
            continue;
        }
        if let Some(m) = margin(lambda, &red.qr, true) {
            if m < PBH_RANK_TOLERANCE {
                return Some(CtrlError::NotDetectable {
                    matrix: cost,
                    eigenvalue: format(lambda),
                    margin: m,
                });
            }
        }
    }
    None
}

fn smallest_real_part(poles: &[c64]) -> f64 {
    poles.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

fn hamiltonian_diagnostic(h: &Mat<f64>) -> String {
    match h.eigenvalues() {
        Ok(ev) => {
            let m = ev.iter().map(|z| z.re.abs()).fold(f64::INFINITY, f64::min);
            format!(
                "; smallest |Re| of the Hamiltonian's eigenvalues = {m:.3e} (|H|_F = {:.3e})",
                frobenius(h.as_ref())
            )
        }
        Err(_) => String::new(),
    }
}

/// Solve the CARE with explicit options; see the module documentation.
pub fn care_with(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    opts: &CareOptions,
) -> Result<CareSolution, CtrlError> {
    let red = validate_and_reduce(a, b, q, r, n, opts)?;
    let cost = state_weight_name(n.is_some());
    solve_reduced(a, b, q, r, n, &red, opts).map_err(|e| match e {
        CtrlError::NoStabilisingSolution { .. } => structural_cause(&red, cost).unwrap_or(e),
        e => e,
    })
}

/// The CARE of validated, cross-term-reduced data: sign function, Newton polish, checks.
fn solve_reduced(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    q: MatRef<'_, f64>,
    r: MatRef<'_, f64>,
    n: Option<MatRef<'_, f64>>,
    red: &Reduced,
    opts: &CareOptions,
) -> Result<CareSolution, CtrlError> {
    let nx = a.nrows();
    // Hamiltonian.
    let mut h = Mat::<f64>::zeros(2 * nx, 2 * nx);
    h.as_mut().submatrix_mut(0, 0, nx, nx).copy_from(&red.ar);
    h.as_mut().submatrix_mut(0, nx, nx, nx).copy_from(-&red.g);
    h.as_mut().submatrix_mut(nx, 0, nx, nx).copy_from(-&red.qr);
    h.as_mut()
        .submatrix_mut(nx, nx, nx, nx)
        .copy_from(-red.ar.transpose());
    let (w, sign_iterations) =
        sign_function(&h, opts).map_err(|reason| CtrlError::NoStabilisingSolution {
            reason: reason + &hamiltonian_diagnostic(&h),
        })?;
    // [W12; W22 + I] P = -[W11 + I; W21].
    let eye = Mat::<f64>::identity(nx, nx);
    let mut lhs = Mat::<f64>::zeros(2 * nx, nx);
    lhs.as_mut()
        .submatrix_mut(0, 0, nx, nx)
        .copy_from(w.as_ref().submatrix(0, nx, nx, nx));
    lhs.as_mut()
        .submatrix_mut(nx, 0, nx, nx)
        .copy_from(w.as_ref().submatrix(nx, nx, nx, nx) + &eye);
    let mut rhs = Mat::<f64>::zeros(2 * nx, nx);
    rhs.as_mut()
        .submatrix_mut(0, 0, nx, nx)
        .copy_from(-(w.as_ref().submatrix(0, 0, nx, nx) + &eye));
    rhs.as_mut()
        .submatrix_mut(nx, 0, nx, nx)
        .copy_from(-w.as_ref().submatrix(nx, 0, nx, nx));
    let mut p = symmetrize(lhs.col_piv_qr().solve_lstsq(&rhs).as_ref());
    if !all_finite(p.as_ref()) {
        return Err(CtrlError::NoStabilisingSolution {
            reason: "the stable invariant subspace of the Hamiltonian is not the graph of a matrix"
                .into(),
        });
    }
    let not_stabilising = |p: &Mat<f64>| -> Option<String> {
        let ac = &red.ar - &red.g * p;
        match ac.eigenvalues() {
            Ok(ev) => {
                let worst = smallest_real_part(&ev);
                if worst >= 0.0 {
                    Some(format!(
                        "A - B K has an eigenvalue with real part {worst:.3e} >= 0"
                    ))
                } else {
                    None
                }
            }
            Err(e) => Some(format!("eigenvalues of A - B K failed: {e:?}")),
        }
    };
    if let Some(reason) = not_stabilising(&p) {
        return Err(CtrlError::NoStabilisingSolution {
            reason: reason + &hamiltonian_diagnostic(&h),
        });
    }
    // Newton–Kleinman polish in defect-correction form.
    let (mut res, mut k) = residual_and_gain(red, &p);
    let mut res_norm = frobenius(res.as_ref());
    let mut newton_steps = 0;
    for _ in 0..opts.max_newton_steps {
        let pn = frobenius(p.as_ref()).max(f64::MIN_POSITIVE);
        if res_norm == 0.0 {
            break;
        }
        let ac = &red.a - &red.b * &k;
        let delta = match lyapunov(ac.as_ref(), res.as_ref()) {
            Ok(d) => d,
            Err(_) => break,
        };
        let p_new = symmetrize((&p + &delta).as_ref());
        let (res_new, k_new) = residual_and_gain(red, &p_new);
        let res_new_norm = frobenius(res_new.as_ref());
        if res_new_norm.is_nan() || res_new_norm >= res_norm {
            break;
        }
        let step = frobenius(delta.as_ref());
        p = p_new;
        res = res_new;
        k = k_new;
        res_norm = res_new_norm;
        newton_steps += 1;
        if step <= 4.0 * f64::EPSILON * pn {
            break;
        }
    }
    // Gain, closed loop, checks.
    let acl = a - b * &k;
    let closed_loop_poles = acl.eigenvalues().map_err(|e| CtrlError::NoConvergence {
        what: "closed-loop eigenvalues",
        reason: format!("{e:?}"),
    })?;
    // A matrix with entries near the float range (A = 1.8e308) gives poles that are not
    // finite: no solution in floating point (NaN would slip through the comparison below).
    if let Some(z) = closed_loop_poles
        .iter()
        .find(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return Err(CtrlError::NoStabilisingSolution {
            reason: format!(
                "A - B K has a non-finite eigenvalue {z:?} (entries of A, B, Q or R too large for floating point)"
            ),
        });
    }
    let worst = smallest_real_part(&closed_loop_poles);
    if worst >= 0.0 {
        return Err(CtrlError::NoStabilisingSolution {
            reason: format!("A - B K has an eigenvalue with real part {worst:.3e} >= 0"),
        });
    }
    let (_, residual) = care_residual(a, b, q, r, n, p.as_ref())?;
    if residual.is_nan() || residual > opts.residual_tolerance {
        return Err(CtrlError::ResidualTooLarge {
            residual,
            tolerance: opts.residual_tolerance,
        });
    }
    let p_eig = p
        .as_ref()
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|e| CtrlError::NoConvergence {
            what: "eigenvalues of P",
            reason: format!("{e:?}"),
        })?;
    let p_min_eigenvalue = p_eig[0];
    let p_norm = frobenius(p.as_ref());
    // Q - N R^-1 N' >= 0 was checked up front, and then the stabilising P is >= 0 in theory.
    let tol = 1e-10 * p_norm.max(f64::MIN_POSITIVE);
    if p_min_eigenvalue < -tol {
        return Err(CtrlError::NotPositiveSemidefinite {
            min_eigenvalue: p_min_eigenvalue,
            norm: p_norm,
        });
    }
    Ok(CareSolution {
        p,
        k,
        closed_loop_poles,
        residual,
        p_min_eigenvalue,
        sign_iterations,
        newton_steps,
    })
}
