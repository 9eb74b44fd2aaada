//! Tests of the linear-control layer: Riccati solver, drive model and normalised variables,
//! LQR, observer, matrix exponential, PID.

use std::f64::consts::PI;

use faer::{c64, Mat};
use nalgebra::{DMatrix, Matrix2, Matrix4, SMatrix, Vector2, Vector4};

use pmc_ctrl::drive::*;
use pmc_ctrl::linalg::{
    expm, kappa_frobenius, lyapunov, lyapunov_kronecker, lyapunov_sign, to_dmatrix, to_faer,
};
use pmc_ctrl::lqr::*;
use pmc_ctrl::observer::*;
use pmc_ctrl::pid::*;
use pmc_ctrl::riccati::*;
use pmc_ctrl::CtrlError;
use pmc_dyn::Dynamics;
use pmc_kin::kinematics::drive_j_c;
use pmc_kin::{Kinematics, PmcParams, Pose};

// ------------------------------------------------------------------------------------ helpers

/// SplitMix64: a small seeded generator for reproducible random systems.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn mat(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.uniform())
    }
}

fn f(m: &DMatrix<f64>) -> Mat<f64> {
    to_faer(m)
}

fn nominal_pose() -> Pose {
    Pose::new(0.30, 0.30, -0.42, PI / 2.0)
}

/// Independent (nalgebra) residual of the CARE, relative as in `CareSolution::residual`.
fn residual_na(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let pbn = p * b + n;
    let rinv = r.clone().try_inverse().unwrap();
    let quad = &pbn * &rinv * pbn.transpose();
    let res = a.transpose() * p + p * a - &quad + q;
    res.norm() / ((a.transpose() * p).norm() + (p * a).norm() + quad.norm() + q.norm())
}

/// What rounding alone makes of the residual's evaluation, relative as `residual_na`:
/// `n eps (2 |A|'|P| + |PB+N| |R^-1| |B'P+N'| + |Q|)` (entrywise absolute values).
fn residual_floor(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let abs = |m: &DMatrix<f64>| m.abs();
    let pbn = p * b + n;
    let rinv = r.clone().try_inverse().unwrap();
    let quad = &pbn * &rinv * pbn.transpose();
    let floor = (abs(&a.transpose()) * abs(p) * 2.0
        + abs(&pbn) * abs(&rinv) * abs(&pbn.transpose())
        + abs(q))
    .norm();
    let scale = (a.transpose() * p).norm() + (p * a).norm() + quad.norm() + q.norm();
    a.nrows() as f64 * f64::EPSILON * floor / scale
}

// ------------------------------------------------------------------------------------ CARE

#[test]
fn care_random_stabilisable_systems() {
    let mut rng = Rng(0x5EED_2024);
    let mut worst: f64 = 0.0;
    let mut count = 0;
    let mut below_1e12 = 0;
    for &nx in &[1usize, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20] {
        for &m in &[1usize, 2, 3] {
            for trial in 0..6 {
                // A: random, shifted so that some systems are open-loop unstable.
                let shift = [0.0, 0.5, -0.5, 1.0, -1.0, 0.2][trial];
                let a = rng.mat(nx, nx) * 1.5 + DMatrix::identity(nx, nx) * shift;
                let b = rng.mat(nx, m);
                // [[Q, N], [N', R]] = W' W + eps I >= 0 with R > 0; N only for odd trials.
                let w = rng.mat(nx + m, nx + m);
                let mut big = w.transpose() * &w + DMatrix::identity(nx + m, nx + m) * 0.1;
                if trial % 2 == 0 {
                    big.view_mut((0, nx), (nx, m)).fill(0.0);
                    big.view_mut((nx, 0), (m, nx)).fill(0.0);
                }
                let q = big.view((0, 0), (nx, nx)).into_owned();
                let nmat = big.view((0, nx), (nx, m)).into_owned();
                let r = big.view((nx, nx), (m, m)).into_owned();
                let nf = f(&nmat);
                let sol = care(
                    f(&a).as_ref(),
                    f(&b).as_ref(),
                    f(&q).as_ref(),
                    f(&r).as_ref(),
                    Some(nf.as_ref()),
                )
                .unwrap_or_else(|e| panic!("n = {nx}, m = {m}, trial {trial}: {e}"));
                let p = to_dmatrix(sol.p.as_ref());
                let k = to_dmatrix(sol.k.as_ref());
                // Symmetric, positive semi-definite.
                assert_eq!((&p - p.transpose()).norm(), 0.0, "P not exactly symmetric");
                let pe = p.clone().symmetric_eigen().eigenvalues;
                assert!(pe.min() > -1e-10 * p.norm(), "P not PSD: {}", pe.min());
                // Residual, independently.
                let res = residual_na(&a, &b, &q, &r, &nmat, &p);
                let floor = residual_floor(&a, &b, &q, &r, &nmat, &p);
                if std::env::var("CARE_VERBOSE").is_ok() {
                    eprintln!(
                        "n {nx} m {m} trial {trial}: res {res:.2e} floor {floor:.2e} sign {} newton {} |P| {:.2e} min eig P {:.2e}",
                        sol.sign_iterations,
                        sol.newton_steps,
                        p.norm(),
                        pe.min()
                    );
                }
                assert!(res < 1e-10, "n = {nx}, m = {m}, trial {trial}: residual {res:.3e} (rounding floor {floor:.3e})");
                assert!((res - sol.residual).abs() < 1e-12);
                worst = worst.max(res);
                below_1e12 += (res < 1e-12) as usize;
                // K = R^-1 (B'P + N').
                let k_ref =
                    r.clone().try_inverse().unwrap() * (b.transpose() * &p + nmat.transpose());
                assert!((&k - &k_ref).norm() <= 1e-10 * k_ref.norm().max(1.0));
                // A - B K Hurwitz.
                let acl = &a - &b * &k;
                let ev = acl.complex_eigenvalues();
                assert!(
                    ev.iter().all(|z| z.re < 0.0),
                    "closed loop not Hurwitz: {ev}"
                );
                assert_eq!(sol.closed_loop_poles.len(), nx);
                count += 1;
            }
        }
    }
    eprintln!("{count} random CAREs (n = 1..20, m = 1..3): {below_1e12} with relative residual < 1e-12, worst {worst:.3e}");
    assert!(below_1e12 * 10 >= count * 9);
}

#[test]
fn care_scalar_closed_form() {
    for &(a, b, q, r) in &[
        (1.0f64, 2.0f64, 3.0f64, 0.5f64),
        (-1.0, 2.0, 3.0, 0.5),
        (0.0, 1.0, 1.0, 1.0),
        (3.0, 0.1, 10.0, 2.0),
        (-50.0, 7.0, 1e-3, 1e3),
    ] {
        // Stable form of (a + sqrt(a^2 + b^2 q / r)) r / b^2 (no cancellation for a << 0).
        let p_exact = q / ((a * a + b * b * q / r).sqrt() - a);
        assert!(
            (p_exact - (a + (a * a + b * b * q / r).sqrt()) * r / (b * b)).abs() < 1e-6 * p_exact
        );
        let m = |v: f64| Mat::from_fn(1, 1, |_, _| v);
        let sol = care(
            m(a).as_ref(),
            m(b).as_ref(),
            m(q).as_ref(),
            m(r).as_ref(),
            None,
        )
        .unwrap();
        let p = sol.p[(0, 0)];
        assert!(
            (p - p_exact).abs() <= 1e-14 * p_exact.abs().max(1e-300) * 4.0,
            "a = {a}: {p} vs {p_exact}"
        );
        let k_exact = b * p_exact / r;
        assert!((sol.k[(0, 0)] - k_exact).abs() <= 1e-13 * k_exact.abs());
        let pole = a - b * k_exact;
        assert!(
            (sol.closed_loop_poles[0].re - pole).abs() <= 1e-12 * pole.abs()
                && sol.closed_loop_poles[0].im == 0.0
        );
        // With a cross term: reduced a_r = a - b n / r, q_r = q - n^2 / r.
        let n = 0.3 * (q * r).sqrt();
        let (ar, qr) = (a - b * n / r, q - n * n / r);
        let p_exact = qr / ((ar * ar + b * b * qr / r).sqrt() - ar);
        let sol = care(
            m(a).as_ref(),
            m(b).as_ref(),
            m(q).as_ref(),
            m(r).as_ref(),
            Some(m(n).as_ref()),
        )
        .unwrap();
        assert!(
            (sol.p[(0, 0)] - p_exact).abs() <= 1e-13 * p_exact.abs(),
            "a = {a} with N: {} vs {p_exact}",
            sol.p[(0, 0)]
        );
        assert!((sol.k[(0, 0)] - (b * p_exact + n) / r).abs() <= 1e-12 * sol.k[(0, 0)].abs());
    }
}

#[test]
fn care_double_integrator_closed_form() {
    // A = [[0, 1], [0, 0]], B = [0; 1], Q = I, R = 1: P = [[sqrt 3, 1], [1, sqrt 3]], K = [1, sqrt 3].
    let a = Mat::from_fn(2, 2, |i, j| if i == 0 && j == 1 { 1.0 } else { 0.0 });
    let b = Mat::from_fn(2, 1, |i, _| if i == 1 { 1.0 } else { 0.0 });
    let q = Mat::<f64>::identity(2, 2);
    let r = Mat::<f64>::identity(1, 1);
    let (k, p, e) = lqr(a.as_ref(), b.as_ref(), q.as_ref(), r.as_ref(), None).unwrap();
    let s3 = 3f64.sqrt();
    let want = [[s3, 1.0], [1.0, s3]];
    for i in 0..2 {
        for j in 0..2 {
            assert!((p[(i, j)] - want[i][j]).abs() < 1e-14, "P = {p:?}");
        }
    }
    assert!((k[(0, 0)] - 1.0).abs() < 1e-14 && (k[(0, 1)] - s3).abs() < 1e-14);
    // Poles: s^2 + sqrt 3 s + 1 = 0.
    for z in &e {
        assert!(
            (z.re + s3 / 2.0).abs() < 1e-14 && (z.im.abs() - 0.5).abs() < 1e-14,
            "{z}"
        );
    }
}

#[test]
fn care_errors() {
    let eye = |n| Mat::<f64>::identity(n, n);
    let a = Mat::from_fn(2, 2, |i, j| if i == j { [1.0, -1.0][i] } else { 0.0 });
    let b = Mat::from_fn(2, 1, |i, _| if i == 1 { 1.0 } else { 0.0 });
    // Dimension mismatches, named.
    let b3 = Mat::<f64>::zeros(3, 1);
    match care(
        a.as_ref(),
        b3.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        None,
    ) {
        Err(CtrlError::DimensionMismatch {
            matrix: "B",
            rows: 3,
            cols: 1,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let e = care(
        a.as_ref(),
        b.as_ref(),
        eye(3).as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::DimensionMismatch { matrix: "Q", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("Q is 3x3, expected 2x2"), "{e}");
    let e = care(
        a.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(2).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::DimensionMismatch { matrix: "R", .. }),
        "{e}"
    );
    let n_bad = Mat::<f64>::zeros(2, 2);
    let e = care(
        a.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        Some(n_bad.as_ref()),
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::DimensionMismatch { matrix: "N", .. }),
        "{e}"
    );
    let a_rect = Mat::<f64>::zeros(2, 3);
    let e = care(
        a_rect.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::DimensionMismatch { matrix: "A", .. }),
        "{e}"
    );
    // R not positive definite.
    let r_neg = Mat::from_fn(1, 1, |_, _| -1.0);
    let e = care(
        a.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        r_neg.as_ref(),
        None,
    )
    .unwrap_err();
    assert!(matches!(e, CtrlError::RNotPositiveDefinite { .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with("R must be symmetric positive definite"),
        "{e}"
    );
    // Q indefinite, Q not symmetric, and with a cross weight Q - N R^-1 N' indefinite although
    // Q itself is positive definite: each named before the solve, not blamed on detectability.
    let q_indef = Mat::from_fn(2, 2, |i, j| [[1.0, 0.0], [0.0, -1.0]][i][j]);
    let q_asym = Mat::from_fn(2, 2, |i, j| [[1.0, 0.5], [0.0, 1.0]][i][j]);
    let n_big = Mat::from_fn(2, 1, |i, _| [2.0, 0.0][i]);
    for (q, n, matrix) in [
        (&q_indef, None, "Q"),
        (&q_asym, None, "Q"),
        (&eye(2), Some(&n_big), "Q - N R^-1 N'"),
    ] {
        for lqr_too in [false, true] {
            let e = if lqr_too {
                pmc_ctrl::lqr(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    eye(1).as_ref(),
                    n.map(|n| n.as_ref()),
                )
                .map(|_| ())
                .unwrap_err()
            } else {
                care(
                    a.as_ref(),
                    b.as_ref(),
                    q.as_ref(),
                    eye(1).as_ref(),
                    n.map(|n| n.as_ref()),
                )
                .map(|_| ())
                .unwrap_err()
            };
            assert!(
                matches!(e, CtrlError::QNotPositiveSemidefinite { matrix: m, .. } if m == matrix),
                "{e}"
            );
            assert!(
                e.to_string().starts_with(&format!(
                    "{matrix} must be symmetric positive semi-definite"
                )),
                "{e}"
            );
        }
    }
    let b2 = Mat::<f64>::identity(2, 2);
    let r_indef = Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 2.0 });
    let e = care(
        a.as_ref(),
        b2.as_ref(),
        eye(2).as_ref(),
        r_indef.as_ref(),
        None,
    )
    .unwrap_err();
    assert!(matches!(e, CtrlError::RNotPositiveDefinite { .. }), "{e}");
    let r_asym = Mat::from_fn(2, 2, |i, j| {
        if i == j {
            1.0
        } else if i < j {
            0.5
        } else {
            0.0
        }
    });
    let e = care(
        a.as_ref(),
        b2.as_ref(),
        eye(2).as_ref(),
        r_asym.as_ref(),
        None,
    )
    .unwrap_err();
    assert!(matches!(e, CtrlError::RNotPositiveDefinite { .. }), "{e}");
    let q_asym = Mat::from_fn(2, 2, |i, j| {
        if i == j {
            1.0
        } else if i < j {
            0.5
        } else {
            0.0
        }
    });
    let e = care(
        a.as_ref(),
        b.as_ref(),
        q_asym.as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::QNotPositiveSemidefinite { matrix: "Q", .. }),
        "{e}"
    );
    // Non-finite input.
    let mut a_nan = a.clone();
    a_nan[(1, 0)] = f64::NAN;
    match care(
        a_nan.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        None,
    ) {
        Err(CtrlError::NonFinite {
            matrix: "A",
            row: 1,
            col: 0,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    // Unstabilisable: the unstable mode 1 is not reached by B = [0; 1].
    let e = care(
        a.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(&e, CtrlError::NotStabilisable { eigenvalue, .. } if eigenvalue.starts_with("1.0000e0")),
        "{e}"
    );
    eprintln!("unstabilisable: {e}");
    // Undetectable on the imaginary axis: A = 0, B = 1, Q = 0 (Hamiltonian eigenvalues at 0).
    let z = Mat::<f64>::zeros(1, 1);
    let e = care(
        z.as_ref(),
        eye(1).as_ref(),
        z.as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, CtrlError::NotDetectable { matrix: "Q", .. }),
        "{e}"
    );
    // Undetectable oscillator: A = [[0, 1], [-1, 0]], B = [0; 1], Q = 0: eigenvalues +-i.
    let osc = Mat::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1.0, 0.0]][i][j]);
    let e = care(
        osc.as_ref(),
        b.as_ref(),
        Mat::<f64>::zeros(2, 2).as_ref(),
        eye(1).as_ref(),
        None,
    )
    .unwrap_err();
    assert!(
        matches!(&e, CtrlError::NotDetectable { matrix: "Q", eigenvalue, .. } if eigenvalue.ends_with("e0i")),
        "{e}"
    );
    eprintln!("oscillator: {e}");
    // The same oscillator seen through its position (Q = diag(1, 0)) is detectable, and
    // controllable through B: the CARE is solvable, so neither diagnosis fires.
    let q_pos = Mat::from_fn(2, 2, |i, j| if i == 0 && j == 0 { 1.0 } else { 0.0 });
    care(
        osc.as_ref(),
        b.as_ref(),
        q_pos.as_ref(),
        eye(1).as_ref(),
        None,
    )
    .expect("observable through the position");
    // Stable but unreachable is fine (stabilisable): A = diag(-1, 1), B = [0; 1].
    let a_stable_hidden = Mat::from_fn(2, 2, |i, j| [[-1.0, 0.0], [0.0, 1.0]][i][j]);
    care(
        a_stable_hidden.as_ref(),
        b.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        None,
    )
    .expect("the unreachable mode is stable");
    // With a cross weight the detectability test is on Q - N R^-1 N' and A - B R^-1 N': Q = I,
    // N = [1; 0], R = 1 leave Q_r = diag(0, 1), blind to the first state, whose mode of
    // A_r = A - B N' = diag(0, -1) (A = [[1, 0], [1, -1]], B = [1; 1]) is on the imaginary axis.
    let a2 = Mat::from_fn(2, 2, |i, j| [[1.0, 0.0], [1.0, -1.0]][i][j]);
    let b2 = Mat::from_fn(2, 1, |_, _| 1.0);
    let n2 = Mat::from_fn(2, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    let e = care(
        a2.as_ref(),
        b2.as_ref(),
        eye(2).as_ref(),
        eye(1).as_ref(),
        Some(n2.as_ref()),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            CtrlError::NotDetectable {
                matrix: "Q - N R^-1 N'",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn lyapunov_solvers() {
    let mut rng = Rng(42);
    for &n in &[1usize, 3, 7, 16, 17, 24] {
        let a = rng.mat(n, n) - DMatrix::identity(n, n) * (n as f64).sqrt() * 1.5;
        let w = rng.mat(n, n);
        let c = &w * w.transpose();
        let x = to_dmatrix(lyapunov(f(&a).as_ref(), f(&c).as_ref()).unwrap().as_ref());
        let res = (a.transpose() * &x + &x * &a + &c).norm() / c.norm();
        assert!(res < 1e-12, "n = {n}: {res:.3e}");
        if n <= 16 {
            let xs = to_dmatrix(
                lyapunov_sign(f(&a).as_ref(), f(&c).as_ref())
                    .unwrap()
                    .as_ref(),
            );
            assert!((xs - &x).norm() < 1e-11 * x.norm());
        } else {
            let xk = to_dmatrix(
                lyapunov_kronecker(f(&a).as_ref(), f(&c).as_ref())
                    .unwrap()
                    .as_ref(),
            );
            assert!((xk - &x).norm() < 1e-11 * x.norm());
        }
    }
}

// ------------------------------------------------------------------------------------ expm

#[test]
fn expm_known_cases() {
    // Rotation generator over a long time (exercises scaling and squaring): e^{[[0, w], [-w, 0]] t}.
    for &wt in &[0.1, 1.0, 5.0, 50.0, 300.0] {
        let a = Mat::from_fn(2, 2, |i, j| [[0.0, wt], [-wt, 0.0]][i][j]);
        let e = expm(a.as_ref());
        let want = [[wt.cos(), wt.sin()], [-wt.sin(), wt.cos()]];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (e[(i, j)] - want[i][j]).abs() < 1e-13 * wt.max(1.0),
                    "wt = {wt}: {:?}",
                    e
                );
            }
        }
    }
    // Jordan block: e^{[[a, b], [0, a]]} = e^a [[1, b], [0, 1]].
    let (av, bv) = (-3.0, 40.0);
    let e = expm(Mat::from_fn(2, 2, |i, j| [[av, bv], [0.0, av]][i][j]).as_ref());
    assert!(
        (e[(0, 0)] - av.exp()).abs() < 1e-15
            && (e[(0, 1)] - bv * av.exp()).abs() < 1e-13
            && e[(1, 0)] == 0.0
    );
    // Similarity to a diagonal matrix: S diag(l) S^-1.
    let s = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.5, 0.0, 1.0, -1.0, 0.3, 0.0, 2.0]);
    let sinv = s.clone().try_inverse().unwrap();
    let l = [-4.0f64, 0.5, 2.5];
    let a = &s * DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&l)) * &sinv;
    let want =
        &s * DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            3,
            l.iter().map(|v| v.exp()),
        )) * &sinv;
    let got = to_dmatrix(expm(f(&a).as_ref()).as_ref());
    assert!(
        (&got - &want).norm() < 1e-13 * want.norm(),
        "{}",
        (&got - &want).norm() / want.norm()
    );
    // Taylor series for random matrices of each Padé degree's range, and e^A e^-A = I.
    let mut rng = Rng(7);
    for &scale in &[1e-3, 0.1, 0.5, 1.5, 4.0, 20.0] {
        let a = rng.mat(5, 5) * scale;
        let e = to_dmatrix(expm(f(&a).as_ref()).as_ref());
        // Series on a / 2^s, then squared (s chosen so the series converges fast).
        let s = (a.norm() / 0.5).log2().ceil().max(0.0) as i32;
        let a_s = &a / 2f64.powi(s);
        let mut term = DMatrix::identity(5, 5);
        let mut sum = term.clone();
        for k in 1..40 {
            term = &term * &a_s / k as f64;
            sum += &term;
        }
        for _ in 0..s {
            sum = &sum * &sum;
        }
        assert!(
            (&e - &sum).norm() < 1e-12 * sum.norm(),
            "scale {scale}: {:.3e}",
            (&e - &sum).norm() / sum.norm()
        );
        let einv = to_dmatrix(expm(f(&(-&a)).as_ref()).as_ref());
        let id = &e * &einv;
        assert!((id - DMatrix::identity(5, 5)).norm() < 1e-11 * e.norm() * einv.norm() / 5.0);
    }
}

// ------------------------------------------------------------------------------------ drive model

#[test]
fn drive_model_with_limb_inertia_equals_full_block() {
    let params = PmcParams::default();
    let kin = Kinematics::new(&params);
    let dynm = Dynamics::new(&params);
    for x in [
        nominal_pose(),
        Pose::new(0.18, 0.42, -0.40, 1.0),
        Pose::new(0.40, 0.25, -0.45, 2.2),
    ] {
        let full = dynm.mass_matrix(&kin.inverse(&x).unwrap()).unwrap();
        let models = DriveModels::new(&params, &DriveOptions::with_limb_inertia_at(x)).unwrap();
        for (i, dm) in models.drives.iter().enumerate() {
            let block: Matrix2<f64> = full.fixed_view::<2, 2>(2 * i, 2 * i).into_owned();
            assert!(
                (dm.m - block).norm() <= 1e-14 * block.norm(),
                "drive {i}: {} vs {block}",
                dm.m
            );
            // The rest of the robot adds inertia: M_limb positive semi-definite.
            let ev = dm.m_limb.symmetric_eigen().eigenvalues;
            assert!(ev.min() >= -1e-15 * block.norm(), "M_limb not PSD: {ev}");
            assert!(dm.m.cholesky().is_some());
            assert_eq!(dm.d, Matrix2::identity() * params.motor.viscous_damping);
        }
        // 4x4 blockdiag.
        let m4 = models.m();
        assert_eq!(m4.fixed_view::<2, 2>(0, 2).norm(), 0.0);
        assert_eq!(m4.fixed_view::<2, 2>(2, 2).into_owned(), models.drives[1].m);
    }
    // Without the option: the own bodies only, and the documented output-space form.
    let own = DriveModel::new(&params, 0, &DriveOptions::own_bodies()).unwrap();
    assert_eq!(own.m_limb, Matrix2::zeros());
    let i = own.inertia;
    let g = params.geometry.gear_ratio;
    let md = own.m_outputs();
    let jc = own.j_c();
    let screws = jc.transpose() * Matrix2::new(i.screw_left, 0.0, 0.0, i.screw_right) * jc;
    let want = screws + Matrix2::new(i.translating_mass, 0.0, 0.0, i.arm + g * g * i.nut);
    assert!((md - want).norm() <= 1e-12 * want.norm(), "{md} vs {want}");
    // Unreachable nominal pose is reported.
    let e = DriveModels::new(
        &params,
        &DriveOptions::with_limb_inertia_at(Pose::new(0.0, 0.0, -3.0, 0.0)),
    )
    .unwrap_err();
    assert!(matches!(e, CtrlError::Kinematics(_)), "{e}");
}

/// `kappa_F` ([`kappa_frobenius`]) of a nalgebra matrix.
fn kappa_f<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    a: &nalgebra::Matrix<f64, R, C, S>,
) -> f64 {
    kappa_frobenius(to_faer(a).as_ref())
}

#[test]
fn normalised_jacobians_are_isotropic_and_j_c_is_not() {
    let params = PmcParams::default();
    let (p0, g) = (params.geometry.p, params.geometry.gear_ratio);
    for &p in &[0.005, 0.02, p0, 0.2] {
        for &fr in &[0.5, 1.0, 2.0, 4.0, 10.0] {
            for k in [
                kappa_f(&j_p(p, fr)),
                kappa_f(&j_v(p)),
                kappa_f(&j_p4(p, fr)),
                kappa_f(&j_v4(p)),
            ] {
                assert!((k - 1.0).abs() < 1e-14, "p = {p}, f = {fr}: kappa = {k}");
            }
        }
    }
    let kin = Kinematics::new(&params);
    let jc = kin.j_c();
    let kc = kappa_f(&jc);
    let formula = ((2.0 * PI).powi(2) + (p0 * g).powi(2)) / (4.0 * PI * p0 * g);
    assert!((kc - formula).abs() < 1e-12 * formula, "{kc} vs {formula}");
    assert!(kc > 2.0, "J_C of the default robot: kappa_F = {kc}");
    assert!((kappa_f(&drive_j_c(p0, g)) - formula).abs() < 1e-12);
    assert!(kappa_f(&drive_j_c(0.01, g)) > 10.0);
    eprintln!("kappa_F: J_p = J_v = 1, J_C = {kc:.4}");
    // sigma_p = [2 pi f u, G p f theta] and sigma_v = sigma_p_dot / (2 pi f).
    let fr = 2.5;
    let norm = Normalisation::new(p0, fr).unwrap();
    let psi = kin.inverse(&nominal_pose()).unwrap();
    let d = kin.drive_outputs(&psi);
    let sp = norm.sigma_p(&psi);
    let want = Vector4::new(
        2.0 * PI * fr * d[0],
        g * p0 * fr * d[1],
        2.0 * PI * fr * d[2],
        g * p0 * fr * d[3],
    );
    assert!((sp - want).norm() < 1e-13 * want.norm());
    let psi_d = Vector4::new(3.0, -1.0, 0.5, 2.0);
    let sv = norm.sigma_v(&psi_d);
    assert!((sv - norm.sigma_p(&psi_d) / (2.0 * PI * fr)).norm() < 1e-15);
    assert!((norm.psi_from_sigma_p(&sp) - psi).norm() < 1e-12 * psi.norm());
    assert!((norm.psi_d_from_sigma_v(&sv) - psi_d).norm() < 1e-13);
    // Orderings.
    let s = norm.sigma(&psi, &psi_d);
    let x = to_drive_order(&s);
    assert_eq!(to_paper_order(&x), s);
    for i in 0..2 {
        let xi = norm.drive_state(i, &psi, &psi_d);
        assert_eq!(x.fixed_rows::<4>(4 * i).into_owned(), xi);
    }
}

#[test]
fn drive_state_space_matches_closed_forms() {
    let params = PmcParams::default();
    for opt in [
        DriveOptions::own_bodies(),
        DriveOptions::with_limb_inertia_at(nominal_pose()),
    ] {
        let models = DriveModels::new(&params, &opt).unwrap();
        for &fr in &[1.0, 2.0, 4.0] {
            let robot = models.state_space(fr).unwrap();
            for (i, dm) in models.drives.iter().enumerate() {
                let ss = &robot.drives[i];
                let jv = j_v(dm.p);
                let minv = dm.m.try_inverse().unwrap();
                let a12 = Matrix2::identity() * 2.0 * PI * fr;
                let a22 = -jv * minv * dm.d * jv.try_inverse().unwrap();
                let b2 = jv * minv;
                assert!((ss.a12 - a12).norm() < 1e-12 * a12.norm());
                assert!((ss.a22 - a22).norm() < 1e-12 * a22.norm());
                assert!((ss.b2 - b2).norm() < 1e-12 * b2.norm());
                assert!(ss.a.fixed_view::<4, 2>(0, 0).norm() < 1e-12 * ss.a.norm());
                assert!(ss.b.fixed_view::<2, 2>(0, 0).norm() < 1e-12 * ss.b.norm());
            }
            // 8x8 paper order = T8 [[0, I], [0, -M^-1 D]] T8^-1 with T8 = blockdiag(J_p4, J_v4).
            let p = models.drives[0].p;
            let mut t8 = SMatrix::<f64, 8, 8>::zeros();
            t8.fixed_view_mut::<4, 4>(0, 0).copy_from(&j_p4(p, fr));
            t8.fixed_view_mut::<4, 4>(4, 4).copy_from(&j_v4(p));
            let minv = models.m().try_inverse().unwrap();
            let mut a0 = SMatrix::<f64, 8, 8>::zeros();
            a0.fixed_view_mut::<4, 4>(0, 4)
                .copy_from(&Matrix4::identity());
            a0.fixed_view_mut::<4, 4>(4, 4)
                .copy_from(&(-minv * models.d()));
            let mut b0 = SMatrix::<f64, 8, 4>::zeros();
            b0.fixed_view_mut::<4, 4>(4, 0).copy_from(&minv);
            let a = t8 * a0 * t8.try_inverse().unwrap();
            let b = t8 * b0;
            assert!((robot.a - a).norm() < 1e-12 * a.norm());
            assert!((robot.b - b).norm() < 1e-12 * b.norm());
            // Drive order is the permutation of paper order.
            let mut perm = SMatrix::<f64, 8, 8>::zeros(); // x_drive = perm * sigma_paper
            for (k, &pi) in PAPER_FROM_DRIVE.iter().enumerate() {
                perm[(k, pi)] = 1.0;
            }
            assert!(
                (perm * robot.a * perm.transpose() - robot.a_drive_order()).norm()
                    < 1e-12 * a.norm()
            );
            assert!((perm * robot.b - robot.b_drive_order()).norm() < 1e-12 * b.norm());
        }
    }
}

// ------------------------------------------------------------------------------------ LQR

#[test]
fn lqr_design_on_the_pmc() {
    let params = PmcParams::default();
    for opt in [
        DriveOptions::own_bodies(),
        DriveOptions::with_limb_inertia_at(nominal_pose()),
    ] {
        let models = DriveModels::new(&params, &opt).unwrap();
        for &fr in &[1.0, 2.0, 3.0, 4.0] {
            let w = LqrWeights::default();
            let ctrl = LqrController::from_models(&models, fr, &w).unwrap();
            for d in &ctrl.drives {
                assert!(d.residual < 1e-12, "residual {:.3e}", d.residual);
                // Closed loop stable, poles as documented: 20-80 Hz, damping 0.7-0.95.
                let acl = d.system.a - d.system.b * d.k;
                for z in acl.complex_eigenvalues().iter() {
                    assert!(z.re < 0.0);
                }
                for z in &d.poles {
                    let hz = z.norm() / (2.0 * PI);
                    let zeta = -z.re / z.norm();
                    assert!(
                        (20.0..80.0).contains(&hz) && (0.7..0.95).contains(&zeta),
                        "f = {fr}: pole {z} ({hz:.1} Hz, zeta {zeta:.2})"
                    );
                }
            }
            // The full 8x8 design in paper order equals the two independent designs.
            let robot = models.state_space(fr).unwrap();
            let mut q8 = SMatrix::<f64, 8, 8>::zeros();
            for k in 0..4 {
                q8[(k, k)] = w.q_p;
                q8[(4 + k, 4 + k)] = w.q_v;
            }
            let r4 = Matrix4::identity() * w.r;
            let (k8, _, e8) = lqr(
                to_faer(&robot.a).as_ref(),
                to_faer(&robot.b).as_ref(),
                to_faer(&q8).as_ref(),
                to_faer(&r4).as_ref(),
                None,
            )
            .unwrap();
            let k8 = to_dmatrix(k8.as_ref());
            let kb = DMatrix::from_fn(4, 8, |i, j| ctrl.k[(i, j)]);
            assert!(
                (&k8 - &kb).norm() < 1e-10 * kb.norm(),
                "{:.3e}",
                (&k8 - &kb).norm() / kb.norm()
            );
            assert_eq!(e8.len(), 8);
            // Zero blocks of K in paper order.
            assert_eq!(
                ctrl.k.fixed_view::<2, 2>(0, 2).norm() + ctrl.k.fixed_view::<2, 2>(2, 0).norm(),
                0.0
            );
            assert_eq!(
                ctrl.k.fixed_view::<2, 2>(0, 6).norm() + ctrl.k.fixed_view::<2, 2>(2, 4).norm(),
                0.0
            );
        }
    }
}

#[test]
fn lqr_control_law() {
    let params = PmcParams::default();
    let ctrl = LqrController::design(
        &params,
        2.0,
        &LqrWeights::default(),
        &DriveOptions::default(),
    )
    .unwrap();
    let psi = Vector4::new(1.0, -2.0, 0.5, 3.0);
    let psi_d = Vector4::new(10.0, -5.0, 2.0, 0.0);
    let psi_r = psi + Vector4::new(0.01, -0.02, 0.0, 0.005);
    let psi_d_r = psi_d + Vector4::new(0.1, 0.0, -0.3, 0.2);
    let tau_d = Vector4::new(0.1, 0.2, -0.3, 0.4);
    let tau = ctrl.torque_from_joints(&psi, &psi_d, &psi_r, &psi_d_r, &tau_d);
    let s = ctrl.norm.sigma(&psi, &psi_d);
    let sd = ctrl.norm.sigma(&psi_r, &psi_d_r);
    let want = ctrl.k * (sd - s) + tau_d;
    assert!((tau - want).norm() < 1e-12 * want.norm());
    // Per drive with the drive's own gain and state.
    for i in 0..2 {
        let ti = ctrl.drives[i].torque(
            &ctrl.norm.drive_state(i, &psi, &psi_d),
            &ctrl.norm.drive_state(i, &psi_r, &psi_d_r),
            &Vector2::new(tau_d[2 * i], tau_d[2 * i + 1]),
        );
        assert!((ti - Vector2::new(tau[2 * i], tau[2 * i + 1])).norm() < 1e-12 * tau.norm());
    }
    // Zero error: feed-forward only.
    assert_eq!(ctrl.torque(&s, &s, &tau_d), tau_d);
    // Bad weights.
    let bad = LqrWeights {
        r: 0.0,
        ..LqrWeights::default()
    };
    assert!(matches!(
        LqrController::design(&params, 2.0, &bad, &DriveOptions::default()),
        Err(CtrlError::Invalid { .. })
    ));
    assert!(matches!(
        LqrController::design(
            &params,
            -1.0,
            &LqrWeights::default(),
            &DriveOptions::default()
        ),
        Err(CtrlError::Invalid { .. })
    ));
}

// ------------------------------------------------------------------------------------ observer

/// Exact ZOH discretisation of a drive: `x_k+1 = Ad x_k + Bd tau_k`.
fn discretise(ss: &DriveStateSpace, h: f64) -> (Matrix4<f64>, SMatrix<f64, 4, 2>) {
    let mut aug = Mat::<f64>::zeros(6, 6);
    for i in 0..4 {
        for j in 0..4 {
            aug[(i, j)] = ss.a[(i, j)] * h;
        }
        for j in 0..2 {
            aug[(i, 4 + j)] = ss.b[(i, j)] * h;
        }
    }
    let e = expm(aug.as_ref());
    (
        Matrix4::from_fn(|i, j| e[(i, j)]),
        SMatrix::<f64, 4, 2>::from_fn(|i, j| e[(i, 4 + j)]),
    )
}

#[test]
fn observer_matrices_match_the_derivation() {
    let params = PmcParams::default();
    let models =
        DriveModels::new(&params, &DriveOptions::with_limb_inertia_at(nominal_pose())).unwrap();
    let ss = models.drives[0].state_space(3.0).unwrap();
    let poles = [-900.0, -1300.0];
    for hold in [MeasurementHold::Zero, MeasurementHold::FirstOrder] {
        let obs = DriveObserver::new(&ss, poles, 5000.0, hold).unwrap();
        // U = A22 - L A12 = diag(poles), V = U L, Z = B2.
        assert!((obs.u - Matrix2::new(poles[0], 0.0, 0.0, poles[1])).norm() < 1e-12 * 1300.0);
        assert!((obs.v - obs.u * obs.l).norm() < 1e-12 * obs.v.norm());
        assert_eq!(obs.z, ss.b2);
        // kappa_dot from the plant equals U kappa + V sigma_p + Z tau for any state and torque.
        let x = Vector4::new(0.3, -0.2, 0.05, 0.7);
        let tau = Vector2::new(0.4, -1.1);
        let xd = ss.a * x + ss.b * tau;
        let sp = Vector2::new(x[0], x[1]);
        let sv = Vector2::new(x[2], x[3]);
        let kappa = sv - obs.l * sp;
        let kappa_dot_plant = Vector2::new(xd[2], xd[3]) - obs.l * Vector2::new(xd[0], xd[1]);
        let kd = obs.kappa_dot(&kappa, &sp, &tau);
        assert!((kd - kappa_dot_plant).norm() < 1e-12 * kd.norm().max(1.0));
        // Discretisation: Phi = diag(e^(lambda h)); ZOH input matrices in closed form for diagonal U.
        let h = obs.sample_time;
        let phi = Matrix2::new((poles[0] * h).exp(), 0.0, 0.0, (poles[1] * h).exp());
        assert!((obs.phi - phi).norm() < 1e-14);
        let w = Matrix2::new(
            ((poles[0] * h).exp() - 1.0) / poles[0],
            0.0,
            0.0,
            ((poles[1] * h).exp() - 1.0) / poles[1],
        );
        assert!((obs.gamma0 - w * obs.v).norm() < 1e-12 * (w * obs.v).norm());
        assert!((obs.gamma_z - w * obs.z).norm() < 1e-12 * (w * obs.z).norm());
        if hold == MeasurementHold::FirstOrder {
            // int_0^h e^(lambda (h - s)) s / h ds = (e^(lambda h) - 1 - lambda h) / (lambda^2 h).
            let w1 = Matrix2::from_fn(|i, j| {
                if i == j {
                    let l = poles[i];
                    ((l * h).exp() - 1.0 - l * h) / (l * l * h)
                } else {
                    0.0
                }
            });
            assert!((obs.gamma1 - w1 * obs.v).norm() < 1e-10 * (w1 * obs.v).norm());
        } else {
            assert_eq!(obs.gamma1, Matrix2::zeros());
        }
    }
}

/// Runs the linear drive plant with a torque excitation and an observer started with the wrong
/// `sigma_v`; returns (t, |error|) per sample and the initial error.
fn run_observer(hold: MeasurementHold, f_s: f64, pole: f64) -> (Vec<(f64, f64)>, f64) {
    let params = PmcParams::default();
    let models =
        DriveModels::new(&params, &DriveOptions::with_limb_inertia_at(nominal_pose())).unwrap();
    let ss = models.drives[1].state_space(2.0).unwrap();
    let h = 1.0 / f_s;
    let (ad, bd) = discretise(&ss, h);
    let mut obs = DriveObserver::new(&ss, [pole, pole], f_s, hold).unwrap();
    let mut x = Vector4::new(0.02, -0.01, 0.08, -0.05);
    obs.reset(&Vector2::new(x[0], x[1]), &Vector2::zeros());
    let e0 = Vector2::new(x[2], x[3]).norm();
    let mut out = vec![(0.0, e0)];
    let mut tau_prev = Vector2::zeros();
    for k in 1..=((0.02 * f_s) as usize) {
        x = ad * x + bd * tau_prev;
        let sp = Vector2::new(x[0], x[1]);
        let sv_hat = obs.step(&sp, &tau_prev);
        out.push((k as f64 * h, (sv_hat - Vector2::new(x[2], x[3])).norm()));
        let t = k as f64 * h;
        tau_prev = Vector2::new(
            0.05 * (2.0 * PI * 40.0 * t).sin(),
            -0.03 * (2.0 * PI * 25.0 * t).cos(),
        );
    }
    (out, e0)
}

#[test]
fn observer_converges_at_the_placed_rate() {
    // The error |sigma_v_hat - sigma_v| from a wrong start follows e0 exp(lambda t) up to the
    // discretisation bias of sigma_p's hold: O((lambda h)^2) for the first-order hold, about
    // |lambda| h / 2 of |sigma_v| for the zero-order hold (it acts as a half-sample delay of the
    // measurement, amplified by |L| ~ |lambda| / (2 pi f)).
    let pole = -600.0;
    let mut results = vec![];
    for (hold, f_s, bias_bound) in [
        (MeasurementHold::FirstOrder, 4000.0, 2e-3),
        (MeasurementHold::FirstOrder, 1000.0, 2e-2),
        (MeasurementHold::Zero, 4000.0, 600.0 / 4000.0),
        (MeasurementHold::Zero, 40000.0, 600.0 / 40000.0),
    ] {
        let (trace, e0) = run_observer(hold, f_s, pole);
        let mut worst_dev: f64 = 0.0;
        let mut worst_ratio_dev: f64 = 0.0;
        let mut floor: f64 = 0.0;
        for &(t, e) in &trace {
            let model = e0 * (pole * t).exp();
            worst_dev = worst_dev.max((e - model).abs() / e0);
            if model > 20.0 * bias_bound * e0 {
                // While the initial error dominates, it decays like exp(lambda t).
                worst_ratio_dev = worst_ratio_dev.max((e / model - 1.0).abs());
            }
            if t > 0.012 {
                floor = floor.max(e / e0);
            }
        }
        eprintln!(
            "{hold:?} hold at {f_s} Hz, pole {pole}/s: |e - e0 exp(lambda t)| <= {worst_dev:.2e} e0, ratio within {worst_ratio_dev:.2e} while e >> bias, error after 7 time constants {floor:.2e} e0"
        );
        results.push((hold, f_s, bias_bound, worst_dev, worst_ratio_dev));
    }
    for (hold, f_s, bias_bound, dev, ratio) in results {
        assert!(
            dev < bias_bound,
            "{hold:?} at {f_s} Hz: {dev} > {bias_bound}"
        );
        assert!(ratio < 0.1, "{hold:?} at {f_s} Hz: ratio {ratio}");
    }
}

#[test]
fn observer_exact_decay_at_rest() {
    // Plant at rest (sigma_p constant, no torque): the sampled error is exactly e0 exp(lambda t).
    let params = PmcParams::default();
    let models = DriveModels::new(&params, &DriveOptions::default()).unwrap();
    let ss = models.drives[0].state_space(1.0).unwrap();
    for hold in [MeasurementHold::Zero, MeasurementHold::FirstOrder] {
        let mut obs = DriveObserver::new(&ss, [-300.0, -700.0], 2000.0, hold).unwrap();
        let sp = Vector2::new(0.3, -0.1);
        obs.reset(&sp, &Vector2::new(0.2, 0.4));
        for k in 1..=40 {
            let sv = obs.step(&sp, &Vector2::zeros());
            let t = k as f64 / 2000.0;
            let want = Vector2::new(0.2 * (-300.0 * t).exp(), 0.4 * (-700.0 * t).exp());
            let scale = (obs.l * sp).norm();
            assert!(
                (sv - want).norm() < 1e-13 * scale,
                "k = {k}: {sv} vs {want}, {:.3e}",
                (sv - want).norm() / scale
            );
        }
    }
}

#[test]
fn observer_config_defaults_and_errors() {
    let cfg = ObserverConfig::default();
    // 5x the controller's fastest pole unless a tenth of the sampling rate is lower.
    assert_eq!(cfg.poles_for(100.0).unwrap(), [-500.0, -500.0]);
    let cap = 2.0 * PI * cfg.sample_rate * 0.1;
    assert_eq!(cfg.poles_for(1e4).unwrap(), [-cap, -cap]);
    let bad = ObserverConfig {
        poles: Some([-1.0, 2.0]),
        ..cfg
    };
    assert!(bad.poles_for(1.0).is_err());
    let params = PmcParams::default();
    let models = DriveModels::new(&params, &DriveOptions::default()).unwrap();
    let robot = models.state_space(2.0).unwrap();
    let ctrl = LqrController::from_models(&models, 2.0, &LqrWeights::default()).unwrap();
    let mut obs = RobotObserver::new(&robot, ctrl.fastest_pole(), &cfg).unwrap();
    let s = Sigma::from_iterator((0..8).map(|k| 0.01 * k as f64));
    obs.reset(&s);
    assert!((obs.estimate() - s).norm() < 1e-15);
    let sv = obs.step(&s.fixed_rows::<4>(0).into_owned(), &Vector4::zeros());
    assert_eq!(sv.len(), 4);
}

#[test]
fn lqr_with_observer_regulates_the_linear_model() {
    // Separation principle: LQR on (sigma_p, observed sigma_v) stabilises the linear drives.
    let params = PmcParams::default();
    let models =
        DriveModels::new(&params, &DriveOptions::with_limb_inertia_at(nominal_pose())).unwrap();
    let fr = 4.0;
    let ctrl = LqrController::from_models(&models, fr, &LqrWeights::default()).unwrap();
    let robot = models.state_space(fr).unwrap();
    let cfg = ObserverConfig {
        hold: MeasurementHold::FirstOrder,
        ..ObserverConfig::default()
    };
    let mut obs = RobotObserver::new(&robot, ctrl.fastest_pole(), &cfg).unwrap();
    let h = 1.0 / cfg.sample_rate;
    let disc = [
        discretise(&robot.drives[0], h),
        discretise(&robot.drives[1], h),
    ];
    let mut x = [
        Vector4::new(0.01, -0.02, 0.05, 0.0),
        Vector4::new(-0.01, 0.0, 0.0, 0.1),
    ];
    let mut tau = Vector4::zeros();
    let target = Sigma::zeros();
    let sp_of = |x: &[Vector4<f64>; 2]| Vector4::new(x[0][0], x[0][1], x[1][0], x[1][1]);
    obs.reset(&Sigma::from_iterator(
        sp_of(&x).iter().copied().chain([0.0; 4]),
    ));
    let e0 = x[0].norm() + x[1].norm();
    for _ in 0..((0.2 / h) as usize) {
        let sp = sp_of(&x);
        let sv = obs.step(&sp, &tau);
        tau = ctrl.torque_split(&sp, &sv, &target, &Vector4::zeros());
        for i in 0..2 {
            x[i] = disc[i].0 * x[i] + disc[i].1 * Vector2::new(tau[2 * i], tau[2 * i + 1]);
        }
    }
    let e = x[0].norm() + x[1].norm();
    assert!(e < 1e-4 * e0, "{e} vs {e0}");
}

// ------------------------------------------------------------------------------------ PID

#[test]
fn pid_gains_and_closed_loop() {
    let params = PmcParams::default();
    let cfg = PidConfig::default();
    let pid = JointPid::design(&params, &DriveOptions::default(), cfg).unwrap();
    let models = DriveModels::new(&params, &DriveOptions::default()).unwrap();
    let j = models.motor_inertia();
    let w = cfg.omega_c();
    let c = params.motor.viscous_damping;
    for i in 0..4 {
        let g = pid.gains[i];
        assert!((g.kp - 3.0 * j[i] * w * w).abs() < 1e-12 * g.kp);
        assert!((g.ki - j[i] * w.powi(3)).abs() < 1e-12 * g.ki);
        assert!((g.kd - (3.0 * j[i] * w - c)).abs() < 1e-12 * g.kd);
    }
    // Continuous check of the rule: J s^3 + (c + Kd) s^2 + Kp s + Ki = J (s + w)^3.
    let g = pid.gains[0];
    let coeffs = [(c + g.kd) / j[0], g.kp / j[0], g.ki / j[0]];
    assert!(
        (coeffs[0] - 3.0 * w).abs() < 1e-9 * w
            && (coeffs[1] - 3.0 * w * w).abs() < 1e-9 * w * w
            && (coeffs[2] - w.powi(3)).abs() < 1e-9 * w.powi(3)
    );

    // Sampled closed loop on one decoupled motor J psi_dd + c psi_d = tau (exact ZOH), both
    // derivative modes: a step of 0.1 rad settles, overshoot small.
    for mode in [
        DerivativeMode::MeasuredSpeed,
        DerivativeMode::FilteredError { filter_ratio: 10.0 },
    ] {
        let cfg = PidConfig {
            derivative: mode,
            ..PidConfig::default()
        };
        let mut pid = JointPid::new([g; 4], cfg).unwrap();
        let h = 1.0 / cfg.sample_rate;
        let mut aug = Mat::<f64>::zeros(3, 3);
        aug[(0, 1)] = h;
        aug[(1, 1)] = -c / j[0] * h;
        aug[(1, 2)] = h / j[0];
        let e = expm(aug.as_ref());
        let (mut psi, mut vel) = (0.0, 0.0);
        let mut peak: f64 = 0.0;
        for _ in 0..((0.15 / h) as usize) {
            let tau = pid.step(
                &Vector4::repeat(psi),
                &Vector4::repeat(vel),
                &Vector4::repeat(0.1),
                &Vector4::zeros(),
                &Vector4::zeros(),
            )[0];
            let (p2, v2) = (
                e[(0, 0)] * psi + e[(0, 1)] * vel + e[(0, 2)] * tau,
                e[(1, 0)] * psi + e[(1, 1)] * vel + e[(1, 2)] * tau,
            );
            psi = p2;
            vel = v2;
            peak = peak.max(psi);
        }
        assert!((psi - 0.1).abs() < 1e-4, "{mode:?}: psi = {psi}");
        assert!(peak < 0.1 * 1.35, "{mode:?}: overshoot {peak}");
    }
}

#[test]
fn pid_anti_windup_and_saturation() {
    let g = PidGains {
        kp: 1.0,
        ki: 100.0,
        kd: 0.0,
    };
    let cfg = PidConfig {
        integrator_limit: Some(0.5),
        output_limit: Some(2.0),
        ..PidConfig::default()
    };
    let mut pid = JointPid::new([g; 4], cfg).unwrap();
    let zero = Vector4::zeros();
    let mut tau = zero;
    for _ in 0..100000 {
        tau = pid.step(
            &zero,
            &zero,
            &Vector4::new(1.0, -1.0, 10.0, 0.0),
            &zero,
            &zero,
        );
    }
    // Integral action clamped to 0.5 N m, output to 2 N m.
    assert!((tau[0] - 1.5).abs() < 1e-12, "{tau}");
    assert!((tau[1] + 1.5).abs() < 1e-12);
    assert_eq!(tau[2], 2.0);
    assert_eq!(tau[3], 0.0);
    let i = pid.integral();
    assert!((g.ki * i[0] - 0.5).abs() < 1e-12 && g.ki * i[2] <= 0.5 + 1e-12);
    // Conditional integration without a clamp: while saturated the integrator stops.
    let cfg = PidConfig {
        output_limit: Some(2.0),
        ..PidConfig::default()
    };
    let mut pid = JointPid::new([g; 4], cfg).unwrap();
    for _ in 0..1000 {
        pid.step(&zero, &zero, &Vector4::repeat(10.0), &zero, &zero);
    }
    assert_eq!(pid.integral()[0], 0.0);
    // Feed-forward is added when enabled.
    let cfg = PidConfig {
        feed_forward: true,
        ..PidConfig::default()
    };
    let mut pid = JointPid::new(
        [PidGains {
            kp: 0.0,
            ki: 0.0,
            kd: 0.0,
        }; 4],
        cfg,
    )
    .unwrap();
    let ff = Vector4::new(0.1, 0.2, 0.3, 0.4);
    assert_eq!(pid.step(&zero, &zero, &zero, &zero, &ff), ff);
    assert!(JointPid::new(
        [g; 4],
        PidConfig {
            bandwidth_hz: -1.0,
            ..PidConfig::default()
        }
    )
    .is_err());
}

#[test]
fn python_control_naming_and_conversions() {
    // lqr returns (K, S, E) like python-control; c64 poles.
    let a = Mat::from_fn(1, 1, |_, _| 2.0);
    let b = Mat::from_fn(1, 1, |_, _| 1.0);
    let (k, s, e): (Mat<f64>, Mat<f64>, Vec<c64>) =
        lqr(a.as_ref(), b.as_ref(), b.as_ref(), b.as_ref(), None).unwrap();
    assert!((s[(0, 0)] - (2.0 + 5f64.sqrt())).abs() < 1e-14);
    assert!((k[(0, 0)] - s[(0, 0)]).abs() < 1e-14);
    assert!((e[0].re + 5f64.sqrt()).abs() < 1e-14);
    let m = Matrix2::new(1.0, 2.0, 3.0, 4.0);
    let fm = to_faer(&m);
    assert_eq!(
        pmc_ctrl::linalg::to_smatrix::<2, 2>(fm.as_ref()).unwrap(),
        m
    );
}

#[test]
fn care_matches_the_eigenvector_method() {
    // Independent solution: P = U2 U1^-1 from the stable eigenvectors of the Hamiltonian
    // (MacFarlane-Potter), with faer's complex eigendecomposition.
    use faer::linalg::solvers::DenseSolveCore;
    let mut rng = Rng(99);
    let mut worst: f64 = 0.0;
    for &nx in &[1usize, 2, 3, 4, 6, 8] {
        for &m in &[1usize, 2] {
            let a = rng.mat(nx, nx) * (1.5 / (nx as f64).sqrt());
            let b = rng.mat(nx, m);
            let w = rng.mat(nx, nx);
            let q = w.transpose() * &w + DMatrix::identity(nx, nx) * 0.1;
            let r = DMatrix::identity(m, m) * 0.5 + {
                let v = rng.mat(m, m);
                v.transpose() * v * 0.1
            };
            let sol = care(
                f(&a).as_ref(),
                f(&b).as_ref(),
                f(&q).as_ref(),
                f(&r).as_ref(),
                None,
            )
            .unwrap();
            let g = &b * r.clone().try_inverse().unwrap() * b.transpose();
            let mut h = DMatrix::zeros(2 * nx, 2 * nx);
            h.view_mut((0, 0), (nx, nx)).copy_from(&a);
            h.view_mut((0, nx), (nx, nx)).copy_from(&(-&g));
            h.view_mut((nx, 0), (nx, nx)).copy_from(&(-&q));
            h.view_mut((nx, nx), (nx, nx)).copy_from(&(-a.transpose()));
            let eig = f(&h).eigen().unwrap();
            let (u, s) = (eig.U(), eig.S());
            let stable: Vec<usize> = (0..2 * nx)
                .filter(|&i| s.column_vector()[i].re < 0.0)
                .collect();
            assert_eq!(stable.len(), nx);
            let u1 = Mat::<c64>::from_fn(nx, nx, |i, j| u[(i, stable[j])]);
            let u2 = Mat::<c64>::from_fn(nx, nx, |i, j| u[(nx + i, stable[j])]);
            let p_eig = &u2 * u1.partial_piv_lu().inverse();
            let p = to_dmatrix(sol.p.as_ref());
            let diff =
                DMatrix::from_fn(nx, nx, |i, j| p_eig[(i, j)].re - p[(i, j)]).norm() / p.norm();
            let imag = DMatrix::from_fn(nx, nx, |i, j| p_eig[(i, j)].im).norm() / p.norm();
            let pe_re = DMatrix::from_fn(nx, nx, |i, j| p_eig[(i, j)].re);
            let pe_re = (&pe_re + pe_re.transpose()) * 0.5;
            let zero = DMatrix::zeros(nx, m);
            let (res_ours, res_eig) = (
                residual_na(&a, &b, &q, &r, &zero, &p),
                residual_na(&a, &b, &q, &r, &zero, &pe_re),
            );
            eprintln!("n = {nx}, m = {m}: |P - P_eig| / |P| = {diff:.2e}; residual ours {res_ours:.2e}, eigenvector method {res_eig:.2e}");
            // Agreement to the accuracy of the less accurate method, and never worse than it.
            assert!(
                diff < 1e-9 && imag < 1e-11,
                "n = {nx}, m = {m}: |P_sign - P_eig| / |P| = {diff:.3e}, imag {imag:.3e}"
            );
            assert!(
                res_ours <= 10.0 * res_eig.max(1e-15),
                "ours {res_ours:.3e} vs eigenvector method {res_eig:.3e}"
            );
            worst = worst.max(diff);
        }
    }
    eprintln!("sign+Newton vs eigenvector method: worst relative difference {worst:.3e}");
}
