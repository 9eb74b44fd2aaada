//! The factorisation of the normal matrix (a banded Cholesky factorisation of the interior, a
//! dense one of the border's Schur complement) and the Sherman-Morrison-Woodbury correction of
//! the convex sums' rank-one terms.

use nalgebra::{DMatrix, DVector};

use super::super::cyclic;
use super::normal::Normal;
use super::{inf_norm, State};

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

/// A factorisation of the normal matrix: either dense, or the banded interior (the first `k -
/// p` coefficients) with a dense Schur complement on the border (the last `p` coefficients
/// and the scalars).
pub(super) enum Factor {
    Dense(nalgebra::Cholesky<f64, nalgebra::Dyn>),
    Bordered(Bordered),
}

pub(super) struct Bordered {
    /// Interior size `k - p`, half-width `p`.
    pub(super) ni: usize,
    pub(super) p: usize,
    /// Banded Cholesky factor of the interior: `l[i (p + 1) + d] = L(i, i - d)`.
    pub(super) l: Vec<f64>,
    /// `1 / L(i, i)`.
    pub(super) inv: Vec<f64>,
    /// `A_IB` (interior rows, border columns), column-major `ni x nbt`.
    pub(super) aib: Vec<f64>,
    /// `X = A_II^-1 A_IB`, same layout.
    pub(super) x: Vec<f64>,
    pub(super) nbt: usize,
    pub(super) schur: nalgebra::Cholesky<f64, nalgebra::Dyn>,
}

impl Factor {
    /// Factors `N + reg I` (`reg >= 0`, a static regularisation that iterative refinement
    /// against `N` then takes out).
    pub(super) fn new(nm: &Normal, reg: f64) -> Option<Factor> {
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
    pub(super) fn solve(&self, r: &mut [f64]) {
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
pub(super) fn split(nm: &Normal, reg: f64) -> (Vec<f64>, Vec<f64>, DMatrix<f64>) {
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
pub(super) fn factorise(nm: &Normal) -> Option<Factor> {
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
pub(super) fn band_cholesky(a: &mut [f64], n: usize, p: usize) -> Option<Vec<f64>> {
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
pub(super) fn band_solve(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
    band_solve_columns(l, inv, n, p, &mut [r]);
}

/// [`band_solve`] of several columns, side by side: each column takes the same operations in
/// the same order as alone (the same values), but the columns' substitutions, each a chain of
/// dependent multiplications and subtractions, overlap.
pub(super) fn band_solve_columns(
    l: &[f64],
    inv: &[f64],
    n: usize,
    p: usize,
    cols: &mut [&mut [f64]],
) {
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
pub(super) fn band_solve_columns_by<const P: usize>(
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
pub(super) fn band_solve_any(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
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
pub(super) fn band_solve_any_forward(l: &[f64], inv: &[f64], n: usize, p: usize, r: &mut [f64]) {
    let w = p + 1;
    for i in 0..n {
        let mut s = r[i];
        for m in i.saturating_sub(p)..i {
            s -= l[i * w + (i - m)] * r[m];
        }
        r[i] = s * inv[i];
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
pub(super) struct Woodbury {
    pub(super) y: Vec<Vec<f64>>,
    /// The shifted variables (the columns `e_j` after the gradients).
    pub(super) shifted: Vec<usize>,
    pub(super) c: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
}

/// The shifts `(j, delta_j)` of the scalar variables whose diagonal in `N_s` is (numerically)
/// zero against the sums' rank-one terms there, `delta_j = sum_k d_k g_kj^2`.
pub(super) fn shifts(nm: &Normal, grads: &[Vec<f64>], st: &State, ml: usize) -> Vec<(usize, f64)> {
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
    pub(super) fn new(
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
    pub(super) fn u_dot(&self, grads: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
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
    pub(super) fn solve_refined(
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
    pub(super) fn solve(&self, f: &Factor, grads: &[Vec<f64>], r: &mut [f64]) {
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

/// Factors `nm` with the `shift` on its diagonal, leaving `nm` as it was.
pub(super) fn factor_shifted(nm: &mut Normal, shift: &[(usize, f64)]) -> Option<Factor> {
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
