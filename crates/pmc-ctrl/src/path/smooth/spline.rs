//! `beta(s) = (ds/dsigma)^2` (-) of `smooth` as a periodic uniform cubic B-spline on `[0, 1)`
//! (C2, also across the wrap), and its clock: the normalised time
//! `sigma(s) = int_0^s beta^(-1/2) ds` (multiply by the duration `T` for seconds), by adaptive
//! Gauss-Legendre quadrature on each knot span (`beta` is one cubic there).

use serde::{Deserialize, Serialize};

use crate::path::solver::cyclic;
use crate::path::PathError;

/// `beta` and `beta'` of a spline from its knot spans' cubics ([`PeriodicBSpline::span_cubic`]),
/// keeping the last span's: the dense check evaluates the spline 4 times per dense interval,
/// twenty intervals to a span.
pub(super) struct SpanCubics<'a> {
    spline: &'a PeriodicBSpline,
    span: usize,
    cubic: [f64; 4],
}

impl<'a> SpanCubics<'a> {
    pub(super) fn new(spline: &'a PeriodicBSpline) -> Self {
        SpanCubics {
            spline,
            span: usize::MAX,
            cubic: [0.0; 4],
        }
    }

    /// `(beta, beta')` at `s` (taken modulo 1), the derivative in `s`.
    #[inline]
    pub(super) fn at(&mut self, s: f64) -> (f64, f64) {
        let k = self.spline.knots();
        let (span, u) = span_of(k, s);
        if span != self.span {
            self.span = span;
            self.cubic = self.spline.span_cubic(span);
        }
        let c = &self.cubic;
        let beta = c[0] + u * (c[1] + u * (c[2] + u * c[3]));
        let d1 = (c[1] + u * (2.0 * c[2] + 3.0 * u * c[3])) * k as f64;
        (beta, d1)
    }

    /// `int_{s0}^{s1} beta^(-1/2) ds` by 3-point Gauss-Legendre quadrature.
    #[inline]
    pub(super) fn gauss3(&mut self, s0: f64, s1: f64) -> f64 {
        let h = s1 - s0;
        GL3.iter()
            .map(|&(x, w)| w / self.at(s0 + x * h).0.sqrt())
            .sum::<f64>()
            * h
    }
}

/// A periodic uniform cubic B-spline on `[0, 1)` (C2, also across the wrap) for
/// `beta(s) = (ds/dsigma)^2` (-): `K` coefficients, knots at `i / K`; on the span
/// `[k/K, (k+1)/K)` it is `sum_{i=0..3} c_{(k+i) mod K} B_i(K s - k)` with the uniform cubic
/// B-spline basis `B_i`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicBSpline {
    /// The coefficients `c_i` (-).
    pub coefficients: Vec<f64>,
}

/// Basis of one point: the first coefficient's index and the four weights of `beta`, `beta'`
/// and `beta''` (derivatives in `s`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Basis {
    pub(super) first: usize,
    pub(super) n0: [f64; 4],
    pub(super) n1: [f64; 4],
    pub(super) n2: [f64; 4],
}

impl Basis {
    #[inline]
    pub(super) fn index(&self, i: usize, k: usize) -> usize {
        cyclic(self.first + i, k)
    }
}

/// The knot span of `s` (taken modulo 1) on `k` uniform spans, and `s`'s coordinate on it in
/// `[0, 1]`.
#[inline]
fn span_of(k: usize, s: f64) -> (usize, f64) {
    let kf = k as f64;
    // `rem_euclid` is a call to `fmod`: only where `s` is outside [0, 1).
    let s = if (0.0..1.0).contains(&s) {
        s
    } else {
        s.rem_euclid(1.0)
    };
    let x = s * kf;
    let span = (x.floor() as usize).min(k - 1);
    (span, (x - span as f64).clamp(0.0, 1.0))
}

/// The basis of the spline on `k` knots at `s` (taken modulo 1).
pub(super) fn basis(k: usize, s: f64) -> Basis {
    let kf = k as f64;
    let (span, u) = span_of(k, s);
    let (u2, u3, v) = (u * u, u * u * u, 1.0 - u);
    let n0 = [
        v * v * v / 6.0,
        (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0,
        (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0,
        u3 / 6.0,
    ];
    let n1 = [
        -0.5 * v * v * kf,
        (1.5 * u2 - 2.0 * u) * kf,
        (-1.5 * u2 + u + 0.5) * kf,
        0.5 * u2 * kf,
    ];
    let k2 = kf * kf;
    let n2 = [v * k2, (3.0 * u - 2.0) * k2, (1.0 - 3.0 * u) * k2, u * k2];
    Basis {
        first: span,
        n0,
        n1,
        n2,
    }
}

/// Gauss-Legendre nodes and weights on [0, 1], 5 points.
const GL5: [(f64, f64); 5] = [
    (0.046_910_077_030_668_004, 0.118_463_442_528_094_54),
    (0.230_765_344_947_158_45, 0.239_314_335_249_683_23),
    (0.5, 0.284_444_444_444_444_45),
    (0.769_234_655_052_841_6, 0.239_314_335_249_683_23),
    (0.953_089_922_969_332, 0.118_463_442_528_094_54),
];

/// Gauss-Legendre nodes and weights on [0, 1], 3 points.
const GL3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 0.277_777_777_777_777_8),
    (0.5, 0.444_444_444_444_444_4),
    (0.887_298_334_620_741_7, 0.277_777_777_777_777_8),
];

impl PeriodicBSpline {
    /// A spline from its coefficients: at least 4, all finite and positive.
    pub fn new(coefficients: Vec<f64>) -> Result<Self, PathError> {
        if coefficients.len() < 4 {
            return Err(PathError::Invalid {
                key: "spline coefficients".into(),
                value: coefficients.len() as f64,
                reason: "must be at least 4",
            });
        }
        if let Some(&c) = coefficients.iter().find(|c| !(**c > 0.0) || !c.is_finite()) {
            return Err(PathError::Invalid {
                key: "spline coefficient".into(),
                value: c,
                reason: "must be positive and finite",
            });
        }
        Ok(PeriodicBSpline { coefficients })
    }

    /// Number of coefficients (= knot spans) `K`.
    pub fn knots(&self) -> usize {
        self.coefficients.len()
    }

    /// `(beta, beta', beta'')` at `s` (taken modulo 1), derivatives in `s`.
    pub fn eval(&self, s: f64) -> (f64, f64, f64) {
        let k = self.knots();
        let bs = basis(k, s);
        let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for i in 0..4 {
            let c = self.coefficients[bs.index(i, k)];
            v += bs.n0[i] * c;
            d1 += bs.n1[i] * c;
            d2 += bs.n2[i] * c;
        }
        (v, d1, d2)
    }

    /// `beta` at `s` (taken modulo 1).
    pub fn beta(&self, s: f64) -> f64 {
        self.eval(s).0
    }

    /// `beta` on knot span `span` as a cubic in the span's own coordinate `u = s K - span` in
    /// `[0, 1]`: `[c0, c1, c2, c3]` with `beta = c0 + u (c1 + u (c2 + u c3))` (the uniform cubic
    /// B-spline's basis in power form), so that a quadrature on the span evaluates a polynomial
    /// instead of the basis at every node.
    fn span_cubic(&self, span: usize) -> [f64; 4] {
        let k = self.knots();
        let c = |i: usize| self.coefficients[cyclic(span + i, k)];
        let (p0, p1, p2, p3) = (c(0), c(1), c(2), c(3));
        [
            (p0 + 4.0 * p1 + p2) / 6.0,
            (p2 - p0) / 2.0,
            (p0 - 2.0 * p1 + p2) / 2.0,
            (-p0 + 3.0 * p1 - 3.0 * p2 + p3) / 6.0,
        ]
    }

    /// `int_{u0}^{u1} p(u)^(-1/2) du` of one span's cubic `p` ([`Self::span_cubic`]), adaptive
    /// Gauss-Legendre: halves until two halves agree with the whole to 1e-14.
    fn piece_time(p: &[f64; 4], u0: f64, u1: f64, whole: f64, depth: u32) -> f64 {
        let mid = 0.5 * (u0 + u1);
        let left = Self::gauss5(p, u0, mid);
        let right = Self::gauss5(p, mid, u1);
        let both = left + right;
        if depth == 0 || (both - whole).abs() <= 1e-14 * both.abs() {
            both
        } else {
            Self::piece_time(p, u0, mid, left, depth - 1)
                + Self::piece_time(p, mid, u1, right, depth - 1)
        }
    }

    fn gauss5(p: &[f64; 4], u0: f64, u1: f64) -> f64 {
        let h = u1 - u0;
        GL5.iter()
            .map(|&(x, w)| {
                let u = u0 + x * h;
                w / (p[0] + u * (p[1] + u * (p[2] + u * p[3]))).sqrt()
            })
            .sum::<f64>()
            * h
    }

    /// Normalised time `int_{s0}^{s1} beta^(-1/2) ds` for `0 <= s0 <= s1 <= 1` (-), by adaptive
    /// Gauss-Legendre quadrature on each knot span (`beta` is a cubic there); multiply by `T`
    /// for seconds.
    pub fn time(&self, s0: f64, s1: f64) -> f64 {
        let k = self.knots() as f64;
        let (s0, s1) = (s0.clamp(0.0, 1.0), s1.clamp(0.0, 1.0));
        if s1 <= s0 {
            return 0.0;
        }
        // Span by span (beta is one cubic on each): span j covers [j / K, (j + 1) / K].
        let last = self.knots() - 1;
        let (first, end) = (
            ((s0 * k).floor() as usize).min(last),
            ((s1 * k).floor() as usize).min(last),
        );
        let mut total = 0.0;
        for j in first..=end {
            let (u0, u1) = (
                (s0 * k - j as f64).clamp(0.0, 1.0),
                (s1 * k - j as f64).clamp(0.0, 1.0),
            );
            if u1 > u0 {
                let p = self.span_cubic(j);
                total += Self::piece_time(&p, u0, u1, Self::gauss5(&p, u0, u1), 12);
            }
        }
        total / k
    }

    /// The cycle time `int_0^1 beta^(-1/2) ds` (-, normalised: 1 is the original cycle time).
    pub fn cycle_time(&self) -> f64 {
        self.time(0.0, 1.0)
    }

    /// Normalised times `sigma(s_k) = int_0^{s_k} beta^(-1/2) ds` at increasing `s_k` in
    /// `[0, 1]` (the new clock; multiply by `T` for seconds).
    pub fn clock(&self, s: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(s.len());
        let (mut prev, mut acc) = (0.0, 0.0);
        for &x in s {
            acc += self.time(prev, x);
            prev = x.max(prev);
            out.push(acc);
        }
        out
    }

    /// Coefficients of a spline on `k` knots close to this one (the same if `k` is this
    /// spline's), each at least `floor`: the quasi-interpolant
    /// `(8 beta(x_i) - beta(x_i - 1/k) - beta(x_i + 1/k)) / 6` at the coefficient's centre
    /// `x_i = (i - 1) / k`, exact for a cubic.
    pub(super) fn on_knots(&self, k: usize, floor: f64) -> Vec<f64> {
        if k == self.knots() {
            return self.coefficients.iter().map(|&c| c.max(floor)).collect();
        }
        let h = 1.0 / k as f64;
        (0..k)
            .map(|i| {
                let x = (i as f64 - 1.0) * h;
                let v = (8.0 * self.beta(x) - self.beta(x - h) - self.beta(x + h)) / 6.0;
                v.max(floor)
            })
            .collect()
    }

    /// Multiplies every coefficient by `f`.
    pub(super) fn scale(&mut self, f: f64) {
        for c in self.coefficients.iter_mut() {
            *c *= f;
        }
    }
}
