//! Small dense linear-algebra tools on [`faer::Mat<f64>`] for the control layer: conversions to
//! and from nalgebra, norms and the weighted Frobenius condition number, the matrix exponential
//! (Padé 13 with scaling and squaring), the Lyapunov equation, block-diagonal assembly.
//!
//! Everything here runs at design time (allocating, dynamic sizes). The per-sample runtime parts
//! of the controllers use fixed-size nalgebra types instead.

use faer::linalg::solvers::DenseSolveCore;
use faer::prelude::*;
use faer::Mat;

use crate::error::CtrlError;

/// Convert any nalgebra matrix (fixed or dynamic) to a faer `Mat<f64>`.
pub fn to_faer<R, C, S>(m: &nalgebra::Matrix<f64, R, C, S>) -> Mat<f64>
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Convert a faer matrix to a dynamic nalgebra `DMatrix<f64>`.
pub fn to_dmatrix(m: MatRef<'_, f64>) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Convert a faer matrix to a fixed-size nalgebra matrix; `None` if the shape differs.
pub fn to_smatrix<const R: usize, const C: usize>(
    m: MatRef<'_, f64>,
) -> Option<nalgebra::SMatrix<f64, R, C>> {
    if m.nrows() != R || m.ncols() != C {
        return None;
    }
    Some(nalgebra::SMatrix::<f64, R, C>::from_fn(|i, j| m[(i, j)]))
}

/// Frobenius norm `||A||_F = sqrt(sum a_ij^2)`.
pub fn frobenius(a: MatRef<'_, f64>) -> f64 {
    a.norm_l2()
}

/// Induced 1-norm (largest column sum of absolute values).
pub fn norm1(a: MatRef<'_, f64>) -> f64 {
    (0..a.ncols())
        .map(|j| (0..a.nrows()).map(|i| a[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `(A + A') / 2`.
pub fn symmetrize(a: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]))
}

/// Relative asymmetry `||A - A'||_F / ||A||_F` (0 for the zero matrix).
pub fn asymmetry(a: MatRef<'_, f64>) -> f64 {
    let n = frobenius(a);
    if n == 0.0 {
        return 0.0;
    }
    let d = Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] - a[(j, i)]);
    frobenius(d.as_ref()) / n
}

/// First non-finite entry of `a`, as a [`CtrlError::NonFinite`] naming `name`.
pub fn check_finite(name: &'static str, a: MatRef<'_, f64>) -> Result<(), CtrlError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(CtrlError::NonFinite {
                    matrix: name,
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Whether every entry is finite.
pub fn all_finite(a: MatRef<'_, f64>) -> bool {
    check_finite("", a).is_ok()
}

/// Inverse by LU with partial pivoting; [`CtrlError::Singular`] if the result is not finite or
/// a pivot is exactly zero.
pub fn inverse(a: MatRef<'_, f64>, what: &'static str) -> Result<Mat<f64>, CtrlError> {
    let lu = a.partial_piv_lu();
    let u = lu.U();
    if (0..u.nrows()).any(|i| u[(i, i)] == 0.0) {
        return Err(CtrlError::Singular { what });
    }
    let inv = lu.inverse();
    if !all_finite(inv.as_ref()) {
        return Err(CtrlError::Singular { what });
    }
    Ok(inv)
}

/// The paper's condition number (section 5, after eq. 7) in the weighted Frobenius norm
/// `||A||_W = sqrt(tr(A A') / n)`: `kappa_F(A) = ||A||_W ||A^-1||_W = (1/n) ||A||_F ||A^-1||_F`.
/// It is 1 exactly for an isotropic matrix (a multiple of an orthogonal one) and larger otherwise;
/// `+inf` for a singular matrix.
pub fn kappa_frobenius(a: MatRef<'_, f64>) -> f64 {
    assert_eq!(
        a.nrows(),
        a.ncols(),
        "kappa_frobenius needs a square matrix"
    );
    let n = a.nrows() as f64;
    match inverse(a, "matrix") {
        Ok(inv) => frobenius(a) * frobenius(inv.as_ref()) / n,
        Err(_) => f64::INFINITY,
    }
}

/// Block-diagonal matrix of the given blocks.
pub fn blockdiag(blocks: &[MatRef<'_, f64>]) -> Mat<f64> {
    let rows: usize = blocks.iter().map(|b| b.nrows()).sum();
    let cols: usize = blocks.iter().map(|b| b.ncols()).sum();
    let mut out = Mat::<f64>::zeros(rows, cols);
    let (mut r, mut c) = (0, 0);
    for b in blocks {
        out.as_mut()
            .submatrix_mut(r, c, b.nrows(), b.ncols())
            .copy_from(b);
        r += b.nrows();
        c += b.ncols();
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Matrix exponential
// ---------------------------------------------------------------------------------------------

/// Padé coefficients `b_0..b_m` of degree 3, 5, 7, 9 and 13 (Higham 2005, table 10.4 of
/// "Functions of Matrices").
const PADE3: [f64; 4] = [120.0, 60.0, 12.0, 1.0];
const PADE5: [f64; 6] = [30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0];
const PADE7: [f64; 8] = [
    17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
];
const PADE9: [f64; 10] = [
    17643225600.0,
    8821612800.0,
    2075673600.0,
    302702400.0,
    30270240.0,
    2162160.0,
    110880.0,
    3960.0,
    90.0,
    1.0,
];
const PADE13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
/// Largest 1-norm for which the Padé approximant of degree 3, 5, 7, 9, 13 meets unit roundoff
/// in double precision (Higham 2005, table 2.3), as published.
#[allow(clippy::excessive_precision)]
const THETA: [f64; 5] = [
    1.495585217958292e-2,
    2.539398330063230e-1,
    9.504178996162932e-1,
    2.097847961257068,
    5.371920351148152,
];

/// Matrix exponential `e^A` by the scaling-and-squaring algorithm with Padé approximants of
/// degree 3, 5, 7, 9 or 13 (N. J. Higham, "The scaling and squaring method for the matrix
/// exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3): the lowest
/// degree `m` whose bound `theta_m` covers `||A||_1` is used; otherwise `A` is scaled by `2^-s`
/// so that `||A / 2^s||_1 <= theta_13`, `r_13(A / 2^s)` is formed from
/// `U = A sum b_odd A^(2k)`, `V = sum b_even A^(2k)`, `r = (V - U)^-1 (V + U)`, and squared `s`
/// times. Backward error at most unit roundoff in exact arithmetic of the approximant. A matrix
/// with a non-finite entry gives a matrix of NaN (at most 1024 squarings otherwise).
pub fn expm(a: MatRef<'_, f64>) -> Mat<f64> {
    assert_eq!(a.nrows(), a.ncols(), "expm needs a square matrix");
    let n = a.nrows();
    if n == 0 {
        return Mat::zeros(0, 0);
    }
    let norm = norm1(a);
    if !norm.is_finite() {
        // NaN in, NaN out (the callers check): scaling an infinite norm down would take
        // `i32::MAX` squarings.
        return Mat::from_fn(n, n, |_, _| f64::NAN);
    }
    let eye = Mat::<f64>::identity(n, n);
    for (k, coeffs) in [&PADE3[..], &PADE5[..], &PADE7[..], &PADE9[..]]
        .iter()
        .enumerate()
    {
        if norm <= THETA[k] {
            return pade_low(a, coeffs, &eye);
        }
    }
    let s = if norm > THETA[4] {
        (norm / THETA[4]).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    let scale = 2f64.powi(-s);
    let a_s = Mat::from_fn(n, n, |i, j| a[(i, j)] * scale);
    let mut r = pade13(a_s.as_ref(), &eye);
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// `(V - U)^-1 (V + U)`; the denominator is well conditioned for `||A||_1 <= theta_m`.
fn pade_solve(u: &Mat<f64>, v: &Mat<f64>) -> Mat<f64> {
    let num = v + u;
    let den = v - u;
    den.partial_piv_lu().solve(&num)
}

fn pade_low(a: MatRef<'_, f64>, b: &[f64], eye: &Mat<f64>) -> Mat<f64> {
    let a2 = a * a;
    // Even powers A^0, A^2, A^4, ... as needed.
    let m = b.len() - 1;
    let mut pow = vec![eye.clone(), a2.clone()];
    while 2 * pow.len() <= m + 1 {
        let next = pow.last().unwrap() * &a2;
        pow.push(next);
    }
    let n = a.nrows();
    let mut u_inner = Mat::<f64>::zeros(n, n);
    let mut v = Mat::<f64>::zeros(n, n);
    for (k, p) in pow.iter().enumerate() {
        if 2 * k < m {
            u_inner += Scale(b[2 * k + 1]) * p;
        }
        if 2 * k <= m {
            v += Scale(b[2 * k]) * p;
        }
    }
    let u = a * &u_inner;
    pade_solve(&u, &v)
}

fn pade13(a: MatRef<'_, f64>, eye: &Mat<f64>) -> Mat<f64> {
    let b = &PADE13;
    let a2 = a * a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_hi = Scale(b[13]) * &a6 + Scale(b[11]) * &a4 + Scale(b[9]) * &a2;
    let u_inner =
        &a6 * &u_hi + Scale(b[7]) * &a6 + Scale(b[5]) * &a4 + Scale(b[3]) * &a2 + Scale(b[1]) * eye;
    let u = a * &u_inner;
    let v_hi = Scale(b[12]) * &a6 + Scale(b[10]) * &a4 + Scale(b[8]) * &a2;
    let v =
        &a6 * &v_hi + Scale(b[6]) * &a6 + Scale(b[4]) * &a4 + Scale(b[2]) * &a2 + Scale(b[0]) * eye;
    pade_solve(&u, &v)
}

// ---------------------------------------------------------------------------------------------
// Lyapunov equation
// ---------------------------------------------------------------------------------------------

/// Largest order solved by the Kronecker-vectorised dense LU in [`lyapunov`] (`n^2 = 256`
/// unknowns); larger problems use the matrix-sign iteration.
pub const LYAPUNOV_KRONECKER_MAX: usize = 16;

/// Solve the continuous Lyapunov equation `A' X + X A + C = 0` (`C` symmetric, `A` with no two
/// eigenvalues summing to zero, e.g. Hurwitz). The result is symmetrised.
///
/// - `n <= 16`: vectorised, `(I (x) A' + A' (x) I) vec(X) = -vec(C)`, one dense LU with partial
///   pivoting of the `n^2 x n^2` matrix (exact up to the backward stability of LU).
/// - `n > 16`: Roberts' matrix-sign iteration (requires `A` Hurwitz), see [`lyapunov_sign`].
pub fn lyapunov(a: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<Mat<f64>, CtrlError> {
    if a.nrows() <= LYAPUNOV_KRONECKER_MAX {
        lyapunov_kronecker(a, c)
    } else {
        lyapunov_sign(a, c)
    }
}

/// `A' X + X A + C = 0` by the Kronecker form and dense LU (any `n`, cost `O(n^6)`).
pub fn lyapunov_kronecker(a: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<Mat<f64>, CtrlError> {
    let n = a.nrows();
    let nn = n * n;
    // Column-major vec: index i + n j. vec(A' X) = (I (x) A') vec X, vec(X A) = (A' (x) I) vec X.
    let kmat = Mat::from_fn(nn, nn, |r, s| {
        let (i, j) = (r % n, r / n);
        let (k, l) = (s % n, s / n);
        let mut v = 0.0;
        if j == l {
            v += a[(k, i)];
        }
        if i == k {
            v += a[(l, j)];
        }
        v
    });
    let rhs = Mat::from_fn(nn, 1, |r, _| -c[(r % n, r / n)]);
    let lu = kmat.partial_piv_lu();
    let u = lu.U();
    if (0..nn).any(|i| u[(i, i)] == 0.0) {
        return Err(CtrlError::Singular {
            what: "Lyapunov operator A' X + X A",
        });
    }
    let x = lu.solve(&rhs);
    let xm = Mat::from_fn(n, n, |i, j| x[(i + n * j, 0)]);
    if !all_finite(xm.as_ref()) {
        return Err(CtrlError::Singular {
            what: "Lyapunov operator A' X + X A",
        });
    }
    Ok(symmetrize(xm.as_ref()))
}

/// `A' X + X A + C = 0` for Hurwitz `A` by the matrix-sign iteration (J. D. Roberts 1980):
/// `sign([[A', C], [0, -A]]) = [[-I, 2X], [0, I]]`, computed blockwise by
/// `F <- (F/c + c F^-1)/2`, `G <- (G/c + c F^-1 G F^-T)/2` from `F = A'`, `G = C`, with
/// determinant scaling `c = |det F|^(1/n)`; `X = G_inf / 2`.
pub fn lyapunov_sign(a: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<Mat<f64>, CtrlError> {
    let n = a.nrows();
    let mut f = a.transpose().to_owned();
    let mut g = c.to_owned();
    let mut scaling = true;
    for _ in 0..100 {
        let lu = f.partial_piv_lu();
        let u = lu.U();
        let logdet: f64 = (0..n).map(|i| u[(i, i)].abs().ln()).sum();
        if !logdet.is_finite() {
            return Err(CtrlError::Singular {
                what: "Lyapunov sign iteration (A has an eigenvalue at 0)",
            });
        }
        let finv = lu.inverse();
        let cs = if scaling {
            (logdet / n as f64).exp()
        } else {
            1.0
        };
        let f_new = Scale(0.5 / cs) * &f + Scale(0.5 * cs) * &finv;
        let g_new = Scale(0.5 / cs) * &g + Scale(0.5 * cs) * (&finv * &g * finv.transpose());
        let diff = frobenius((&f_new - &f).as_ref());
        let size = frobenius(f_new.as_ref());
        f = f_new;
        g = g_new;
        if !all_finite(f.as_ref()) || !all_finite(g.as_ref()) {
            return Err(CtrlError::NoConvergence {
                what: "Lyapunov sign iteration",
                reason: "non-finite iterate".into(),
            });
        }
        if diff <= 1e-2 * size {
            scaling = false;
        }
        if diff <= 1e-13 * size {
            // F must converge to -I (A Hurwitz).
            let dev = frobenius((&f + Mat::<f64>::identity(n, n)).as_ref());
            if dev > 1e-6 * (n as f64).sqrt() {
                return Err(CtrlError::NoConvergence {
                    what: "Lyapunov sign iteration",
                    reason: format!("A is not Hurwitz (|sign(A') + I|_F = {dev:.3e})"),
                });
            }
            return Ok(symmetrize((Scale(0.5) * &g).as_ref()));
        }
    }
    Err(CtrlError::NoConvergence {
        what: "Lyapunov sign iteration",
        reason: "100 iterations".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_diagonal_and_nilpotent() {
        let a = Mat::from_fn(3, 3, |i, j| if i == j { [-1.0, 0.5, 7.0][i] } else { 0.0 });
        let e = expm(a.as_ref());
        for i in 0..3 {
            let want = a[(i, i)].exp();
            assert!(
                (e[(i, i)] - want).abs() <= 1e-14 * want,
                "{} vs {want}",
                e[(i, i)]
            );
        }
        // Nilpotent: e^N = I + N + N^2/2 exactly.
        let nmat = Mat::from_fn(3, 3, |i, j| if j == i + 1 { 3.0 } else { 0.0 });
        let e = expm(nmat.as_ref());
        assert!(
            (e[(0, 2)] - 4.5).abs() < 1e-14
                && (e[(0, 1)] - 3.0).abs() < 1e-14
                && (e[(0, 0)] - 1.0).abs() < 1e-15
        );
    }

    #[test]
    fn lyapunov_paths_agree() {
        let n = 5;
        let a = Mat::from_fn(n, n, |i, j| {
            if i == j {
                -2.0 - i as f64
            } else {
                0.3 * ((i * 7 + j * 3) % 5) as f64 - 0.6
            }
        });
        let c = Mat::from_fn(n, n, |i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let x1 = lyapunov_kronecker(a.as_ref(), c.as_ref()).unwrap();
        let x2 = lyapunov_sign(a.as_ref(), c.as_ref()).unwrap();
        let d = frobenius((&x1 - &x2).as_ref()) / frobenius(x1.as_ref());
        assert!(d < 1e-12, "{d}");
        let res = a.transpose() * &x1 + &x1 * &a + &c;
        assert!(frobenius(res.as_ref()) < 1e-13 * frobenius(c.as_ref()));
    }
}
