//! `PathProblem`: a path's dynamics given by their values on a grid, the form in which a
//! caller that computes them itself (a batched inverse dynamics, say) hands them over, and the
//! one the `smooth` program reads. Between the grid points every coefficient is interpolated by
//! a cubic Hermite polynomial with second-order finite-difference slopes (error `O(h^3)` for a
//! smooth path, `h` the spacing), the same in every algorithm and in every check.

use super::source::{amax, Known, PathSource, Points, FIELDS};
use super::{Friction, PathError};

/// The path dynamics on a grid (see [`super::source`] for the symbols).
#[derive(Clone, Debug, PartialEq)]
pub struct PathProblem {
    /// Grid `s_k` (-), strictly increasing from 0 to 1.
    s: Vec<f64>,
    /// `[a | b | c | qp | qpp]` at each grid point.
    values: Points,
    /// Their `d/ds` at each grid point (finite differences).
    slopes: Points,
    /// Duration `T` (s).
    duration: f64,
    /// The joints' friction.
    friction: Friction,
    /// A cycle run over and over ([`PathSource::periodic`]).
    periodic: bool,
}

/// One field of every grid point: `values[k * dof + m]` is joint `m` at point `k` (N m for
/// `a`, `b`, `c`; rad/s for `qp`; rad/s^2 for `qpp`).
#[derive(Clone, Copy, Debug)]
pub struct Fields<'a> {
    /// `a = M qp / T` (N m).
    pub a: &'a [f64],
    /// `b = M qpp + C(q, qp) qp` (N m).
    pub b: &'a [f64],
    /// `c = g(q)` plus any external load (N m).
    pub c: &'a [f64],
    /// Joint speed of the original timing `qp = q'(s) / T` (rad/s).
    pub qp: &'a [f64],
    /// Joint acceleration of the original timing `qpp = q''(s) / T^2` (rad/s^2).
    pub qpp: &'a [f64],
}

/// At least one joint, and a positive finite duration (s).
fn check_scalars(dof: usize, duration: f64) -> Result<(), PathError> {
    if dof == 0 {
        return Err(PathError::Invalid {
            key: "joints".into(),
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(PathError::Invalid {
            key: "duration".into(),
            value: duration,
            reason: "must be positive and finite",
        });
    }
    Ok(())
}

/// The five fields checked (each `N x dof` long, every value finite) and interleaved point by
/// point into the `[a | b | c | qp | qpp]` table.
fn interleave(s: &[f64], dof: usize, fields: &Fields<'_>) -> Result<Points, PathError> {
    let n = s.len();
    let all = [fields.a, fields.b, fields.c, fields.qp, fields.qpp];
    let names = ["a", "b", "c", "qp", "qpp"];
    for (name, v) in names.iter().zip(&all) {
        if v.len() != n * dof {
            return Err(PathError::Invalid {
                key: format!("{name} (length)"),
                value: v.len() as f64,
                reason: "must be the grid's points times the joints",
            });
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(PathError::NonFinite {
                what: format!("{name}[{}]", i % dof),
                index: i / dof,
                s: s[i / dof],
            });
        }
    }
    let mut data = Vec::with_capacity(n * FIELDS * dof);
    for k in 0..n {
        for v in &all {
            data.extend_from_slice(&v[k * dof..(k + 1) * dof]);
        }
    }
    Ok(Points::from_data(dof, data))
}

impl PathProblem {
    /// From the values on the grid `s`, each field row-major (`N x dof`), checked: at least 3
    /// points, `s` from 0 to 1 strictly increasing, every value finite, `duration` positive.
    pub fn new(
        s: Vec<f64>,
        dof: usize,
        fields: Fields<'_>,
        duration: f64,
        friction: Friction,
    ) -> Result<Self, PathError> {
        check_grid(&s)?;
        check_scalars(dof, duration)?;
        friction.validate(dof)?;
        let values = interleave(&s, dof, &fields)?;
        let slopes = slopes(&s, &values);
        Ok(PathProblem {
            s,
            values,
            slopes,
            duration,
            friction,
            periodic: false,
        })
    }

    /// The same path dynamics, a cycle (`true`) or not ([`PathSource::periodic`]; a new
    /// problem is not).
    pub fn with_periodic(mut self, periodic: bool) -> Self {
        self.periodic = periodic;
        self
    }

    /// The same path dynamics from any source, evaluated at its samples (a cycle if the source
    /// is one).
    pub fn sample(source: &dyn PathSource) -> Result<Self, PathError> {
        Self::sample_at(source, source.samples().to_vec())
    }

    /// The same path dynamics from any source, evaluated on the grid `s` (from 0 to 1,
    /// increasing; errors name the source's sample at or before the point).
    pub fn sample_at(source: &dyn PathSource, s: Vec<f64>) -> Result<Self, PathError> {
        check_grid(&s)?;
        let samples = source.samples();
        let index = |x: f64| samples.partition_point(|&v| v <= x).saturating_sub(1);
        let points: Vec<(f64, usize)> = s.iter().map(|&x| (x, index(x))).collect();
        let values = Points::of(source, &points, &Known::default())?;
        let slopes = slopes(&s, &values);
        Ok(PathProblem {
            s,
            values,
            slopes,
            duration: source.duration(),
            friction: source.friction().clone(),
            periodic: source.periodic(),
        })
    }

    /// The grid `s_k`.
    pub fn grid(&self) -> &[f64] {
        &self.s
    }

    /// The values at the grid points.
    pub fn values(&self) -> &Points {
        &self.values
    }

    /// The largest original joint speed `max_k,m |qp|` (rad/s).
    pub fn peak_speed(&self) -> f64 {
        (0..self.s.len()).fold(0.0_f64, |m, k| m.max(amax(self.values.qp(k))))
    }

    /// The sample interval of `x` (clamped to `[0, 1]`): the last whose start is at most `x`.
    pub fn interval(&self, x: f64) -> usize {
        let x = x.clamp(0.0, 1.0);
        self.s
            .partition_point(|&v| v <= x)
            .clamp(1, self.s.len() - 1)
            - 1
    }

    /// The interpolated `[a | b | c | qp | qpp]` at `x` in sample interval `k` (or beyond its
    /// ends, at the path's), into `out`.
    #[inline]
    pub fn on(&self, k: usize, x: f64, out: &mut [f64]) {
        let s = &self.s;
        let h = s[k + 1] - s[k];
        let t = (x - s[k]) / h;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = (t3 - 2.0 * t2 + t) * h;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = (t3 - t2) * h;
        let (y0, y1) = (self.values.row(k), self.values.row(k + 1));
        let (d0, d1) = (self.slopes.row(k), self.slopes.row(k + 1));
        for (i, o) in out.iter_mut().enumerate() {
            *o = y0[i] * h00 + d0[i] * h10 + y1[i] * h01 + d1[i] * h11;
        }
    }
}

impl PathSource for PathProblem {
    fn dof(&self) -> usize {
        self.values.dof()
    }

    fn duration(&self) -> f64 {
        self.duration
    }

    fn samples(&self) -> &[f64] {
        &self.s
    }

    fn friction(&self) -> &Friction {
        &self.friction
    }

    fn periodic(&self) -> bool {
        self.periodic
    }

    fn point(&self, s: f64, _index: usize, out: &mut [f64]) -> Result<(), PathError> {
        self.on(self.interval(s), s.clamp(0.0, 1.0), out);
        Ok(())
    }
}

/// At least 3 points, from 0 to 1, strictly increasing.
pub(super) fn check_grid(s: &[f64]) -> Result<(), PathError> {
    let n = s.len();
    if n < 3 {
        return Err(PathError::Invalid {
            key: "path samples".into(),
            value: n as f64,
            reason: "must be at least 3",
        });
    }
    if s[0] != 0.0 || s[n - 1] != 1.0 {
        return Err(PathError::Invalid {
            key: "s".into(),
            value: if s[0] != 0.0 { s[0] } else { s[n - 1] },
            reason: "must run from 0 to 1",
        });
    }
    match s.windows(2).position(|w| !(w[1] > w[0])) {
        Some(k) => Err(PathError::Invalid {
            key: format!("s[{}]", k + 1),
            value: s[k + 1],
            reason: "must be strictly increasing",
        }),
        None => Ok(()),
    }
}

/// Second-order finite-difference slopes on a non-uniform grid (one-sided at the ends), of
/// every value of every row.
fn slopes(s: &[f64], y: &Points) -> Points {
    let n = s.len();
    let w = y.row(0).len();
    let mut d = Vec::with_capacity(n * w);
    for k in 0..n {
        let (i0, i1, i2) = if k == 0 {
            (0, 1, 2)
        } else if k == n - 1 {
            (n - 3, n - 2, n - 1)
        } else {
            (k - 1, k, k + 1)
        };
        // Derivative at s[k] of the parabola through the three points (Lagrange form).
        let (x0, x1, x2, x) = (s[i0], s[i1], s[i2], s[k]);
        let l0 = ((x - x1) + (x - x2)) / ((x0 - x1) * (x0 - x2));
        let l1 = ((x - x0) + (x - x2)) / ((x1 - x0) * (x1 - x2));
        let l2 = ((x - x0) + (x - x1)) / ((x2 - x0) * (x2 - x1));
        let (r0, r1, r2) = (y.row(i0), y.row(i1), y.row(i2));
        d.extend((0..w).map(|i| r0[i] * l0 + r1[i] * l1 + r2[i] * l2));
    }
    Points::from_data(y.dof(), d)
}
