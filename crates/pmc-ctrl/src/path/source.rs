//! The path dynamics as the algorithms read them: at any path parameter `s` in `[0, 1]`, per
//! joint `m`, the coefficients of the torque in the path-speed variables, and the joint speed and
//! acceleration of the original timing.
//!
//! The path is `q(s)`, `s = t/T` on the original timing of duration `T` (s). A re-timing is
//! `s(sigma)` in normalised time `sigma = t'/T` (the new motion has the same duration `T`),
//! described by `beta(s) = (ds/dsigma)^2` (1 on the original timing) and
//! `u = d2s/dsigma2 = beta'(s)/2`. With `qp = q'(s)/T` (rad/s) and `qpp = q''(s)/T^2` (rad/s^2)
//! the joint speed and acceleration of the original timing, the chain rule gives
//! - joint speed `qdot_m = qp_m sqrt(beta)` (rad/s);
//! - joint acceleration `qddot_m = qpp_m beta + qp_m u / T` (rad/s^2);
//! - joint torque `tau_m = a_m u + b_m beta + c_m + f_m(qdot_m)` (N m), where, with the mass
//!   matrix `M(q)`, the velocity-product torque `C(q, qd) qd` and gravity `g(q)`,
//!   `a = M qp / T`, `b = M qpp + C(q, qp) qp`, `c = g` (plus any external load), and `f` the
//!   friction ([`super::Friction`]).
//!
//! `a`, `b`, `c` are what TOPP-RA's `JointTorqueConstraint` computes; here they are in
//! normalised time, so that a re-timing of the same duration is `beta = 1`.

use super::{Friction, PathError};

/// Where one point's coefficients sit in a row of [`PathSource::point`]'s output and of a
/// [`Points`] table: `[a | b | c | qp | qpp]`, `dof` values each.
pub const FIELDS: usize = 5;

/// A path with its dynamics: what every algorithm of the core reads.
pub trait PathSource: Sync {
    /// Number of joints `n`.
    fn dof(&self) -> usize;
    /// Duration `T` (s) of the original timing, and of every re-timing.
    fn duration(&self) -> f64;
    /// The path's own samples `s_k` (0 first, 1 last, strictly increasing): the grid an
    /// algorithm starts from.
    fn samples(&self) -> &[f64];
    /// The joints' friction.
    fn friction(&self) -> &Friction;
    /// Whether the path is a cycle (`q(1) = q(0)`, its speed and acceleration wrapping), run
    /// over and over: a re-timing that moves through the seam keeps its path speed there
    /// (`beta(0) = beta(1)`) instead of starting and ending at rest. `false` unless a source
    /// says so.
    fn periodic(&self) -> bool {
        false
    }
    /// The coefficients at `s` into `out` (`FIELDS * dof` values: `a`, `b`, `c` in N m, `qp` in
    /// rad/s, `qpp` in rad/s^2). `index` is the sample at or before `s`, for the error.
    fn point(&self, s: f64, index: usize, out: &mut [f64]) -> Result<(), PathError>;
}

/// The coefficients of a path at many points, one row of [`FIELDS`]` * dof` values per point.
#[derive(Clone, Debug, PartialEq)]
pub struct Points {
    dof: usize,
    data: Vec<f64>,
}

/// Rows already evaluated, by their exact `s` (bit pattern): a refined grid keeps most of its
/// points, and reads them here instead of evaluating the path again.
pub type Known<'a> = std::collections::HashMap<u64, &'a [f64], BitsHash>;

/// The hash of [`Known`]'s keys, bit patterns of `s`: splitmix64's finaliser (a few
/// multiplications and shifts, against SipHash's rounds; the keys are the algorithm's own grid
/// points, not input chosen to collide).
#[derive(Clone, Copy, Debug, Default)]
pub struct BitsHash;

impl std::hash::BuildHasher for BitsHash {
    type Hasher = BitsHasher;
    fn build_hasher(&self) -> BitsHasher {
        BitsHasher(0)
    }
}

/// The state of [`BitsHash`].
#[derive(Clone, Copy, Debug, Default)]
pub struct BitsHasher(u64);

impl std::hash::Hasher for BitsHasher {
    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 ^= v;
    }
}

impl Points {
    /// The coefficients of `source` at the points `(s, index)`, `index` the sample at or before
    /// `s` (for errors); rows found in `known` are copied, the others evaluated in parallel
    /// (rayon: the same values whatever the thread count), every value checked finite. The error
    /// is the one of the first point that fails.
    pub fn of(
        source: &dyn PathSource,
        points: &[(f64, usize)],
        known: &Known<'_>,
    ) -> Result<Self, PathError> {
        use rayon::prelude::*;
        let dof = source.dof();
        let w = FIELDS * dof;
        let mut data = vec![0.0; w * points.len()];
        let first_error = data
            .par_chunks_mut(w)
            .zip(points.par_iter())
            .map(|(row, &(x, index))| {
                if let Some(k) = known.get(&x.to_bits()) {
                    row.copy_from_slice(k);
                    return Ok(());
                }
                source.point(x, index, row)?;
                match row.iter().position(|v| !v.is_finite()) {
                    Some(j) => Err(PathError::NonFinite {
                        what: format!("{}[{}]", ["a", "b", "c", "qp", "qpp"][j / dof], j % dof),
                        index,
                        s: x,
                    }),
                    None => Ok(()),
                }
            })
            .collect::<Vec<_>>()
            .into_iter()
            .find(Result::is_err);
        match first_error {
            Some(Err(e)) => Err(e),
            _ => Ok(Points { dof, data }),
        }
    }

    /// Add every row to `known`, under its point's `s`.
    pub fn remember<'a>(&'a self, s: impl Iterator<Item = f64>, known: &mut Known<'a>) {
        for (k, x) in s.enumerate().take(self.len()) {
            known.insert(x.to_bits(), self.row(k));
        }
    }

    /// From rows of [`FIELDS`]` * dof` values (`data.len()` a multiple of it).
    pub(crate) fn from_data(dof: usize, data: Vec<f64>) -> Self {
        debug_assert!(dof > 0 && data.len().is_multiple_of(FIELDS * dof));
        Points { dof, data }
    }

    /// The row of point `k`: `[a | b | c | qp | qpp]`.
    #[inline]
    pub fn row(&self, k: usize) -> &[f64] {
        let w = FIELDS * self.dof;
        &self.data[k * w..(k + 1) * w]
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len() / (FIELDS * self.dof).max(1)
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    #[inline]
    fn field(&self, k: usize, f: usize) -> &[f64] {
        let w = FIELDS * self.dof;
        &self.data[k * w + f * self.dof..k * w + (f + 1) * self.dof]
    }

    /// `a` (N m) at point `k`.
    #[inline]
    pub fn a(&self, k: usize) -> &[f64] {
        self.field(k, 0)
    }

    /// `b` (N m) at point `k`.
    #[inline]
    pub fn b(&self, k: usize) -> &[f64] {
        self.field(k, 1)
    }

    /// `c` (N m) at point `k`.
    #[inline]
    pub fn c(&self, k: usize) -> &[f64] {
        self.field(k, 2)
    }

    /// `qp` (rad/s) at point `k`.
    #[inline]
    pub fn qp(&self, k: usize) -> &[f64] {
        self.field(k, 3)
    }

    /// `qpp` (rad/s^2) at point `k`.
    #[inline]
    pub fn qpp(&self, k: usize) -> &[f64] {
        self.field(k, 4)
    }

    /// Whether the path is at rest at its first and last points: every joint's `qp` there
    /// within `1e-9` of the largest over the points (a path that never moves is at rest).
    pub fn at_rest_at_ends(&self) -> bool {
        self.moving_end(1e-9).is_none()
    }

    /// The first end point (`0` or `len() - 1`) at which the path moves faster than
    /// `tolerance` (-) times its largest `|qp|` over the points, with its largest `|qp|` there
    /// (rad/s), if any.
    pub fn moving_end(&self, tolerance: f64) -> Option<(usize, f64)> {
        let n = self.len();
        let scale = (0..n).fold(0.0_f64, |m, k| m.max(amax(self.qp(k))));
        [0, n.saturating_sub(1)]
            .into_iter()
            .filter(|_| n > 0)
            .map(|k| (k, amax(self.qp(k))))
            .find(|&(_, v)| v > tolerance * scale)
    }
}

/// The largest `|x_m|`.
#[inline]
pub(crate) fn amax(x: &[f64]) -> f64 {
    x.iter().fold(0.0_f64, |m, v| m.max(v.abs()))
}
