//! Cubic interpolating spline through samples `(t_k, y_k)`, for trajectories given by positions
//! only: first and second derivatives at the knots.

/// End conditions of the spline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SplineEnds {
    /// Zero first derivative at both ends (at rest).
    Clamped,
    /// Periodic: `y_0 = y_n` and equal first and second derivatives across the wrap.
    Periodic,
}

/// Solve a tridiagonal system `a_i m_{i-1} + b_i m_i + c_i m_{i+1} = d_i` (Thomas algorithm);
/// `a_0` and `c_{n-1}` are ignored.
fn thomas(a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut cp = vec![0.0; n];
    let mut dp = vec![0.0; n];
    cp[0] = c[0] / b[0];
    dp[0] = d[0] / b[0];
    for i in 1..n {
        let m = b[i] - a[i] * cp[i - 1];
        cp[i] = c[i] / m;
        dp[i] = (d[i] - a[i] * dp[i - 1]) / m;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = dp[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = dp[i] - cp[i] * x[i + 1];
    }
    x
}

/// First and second derivatives of the cubic spline through `(t, y)` at the knots.
/// `t` must be strictly increasing with at least two samples (checked by the caller).
pub fn spline_derivatives(t: &[f64], y: &[f64], ends: SplineEnds) -> (Vec<f64>, Vec<f64>) {
    let n = t.len() - 1; // intervals
    let h: Vec<f64> = (0..n).map(|i| t[i + 1] - t[i]).collect();
    let slope: Vec<f64> = (0..n).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    // Second derivatives m_0..m_n.
    let m: Vec<f64> = match ends {
        SplineEnds::Clamped => {
            let mut a = vec![0.0; n + 1];
            let mut b = vec![0.0; n + 1];
            let mut c = vec![0.0; n + 1];
            let mut d = vec![0.0; n + 1];
            b[0] = 2.0 * h[0];
            c[0] = h[0];
            d[0] = 6.0 * slope[0];
            for i in 1..n {
                a[i] = h[i - 1];
                b[i] = 2.0 * (h[i - 1] + h[i]);
                c[i] = h[i];
                d[i] = 6.0 * (slope[i] - slope[i - 1]);
            }
            a[n] = h[n - 1];
            b[n] = 2.0 * h[n - 1];
            d[n] = -6.0 * slope[n - 1];
            thomas(&a, &b, &c, &d)
        }
        SplineEnds::Periodic if n < 3 => vec![0.0; n + 1],
        SplineEnds::Periodic => {
            // Unknowns m_0..m_{n-1}, m_n = m_0; cyclic tridiagonal, by Sherman-Morrison.
            let mut a = vec![0.0; n];
            let mut b = vec![0.0; n];
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 0..n {
                let hp = if i == 0 { h[n - 1] } else { h[i - 1] };
                let sp = if i == 0 { slope[n - 1] } else { slope[i - 1] };
                a[i] = hp;
                b[i] = 2.0 * (hp + h[i]);
                c[i] = h[i];
                d[i] = 6.0 * (slope[i] - sp);
            }
            let (alpha, beta) = (c[n - 1], a[0]); // corner entries A[n-1][0], A[0][n-1]
            let gamma = -b[0];
            let mut bb = b.clone();
            bb[0] -= gamma;
            bb[n - 1] -= alpha * beta / gamma;
            let x = thomas(&a, &bb, &c, &d);
            let mut u = vec![0.0; n];
            u[0] = gamma;
            u[n - 1] = alpha;
            let z = thomas(&a, &bb, &c, &u);
            let fact = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
            let mut m: Vec<f64> = (0..n).map(|i| x[i] - fact * z[i]).collect();
            m.push(m[0]);
            m
        }
    };
    let mut d1 = vec![0.0; n + 1];
    for i in 0..n {
        d1[i] = slope[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
    }
    d1[n] = slope[n - 1] + h[n - 1] * (m[n - 1] + 2.0 * m[n]) / 6.0;
    (d1, m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_spline_reproduces_a_cubic_at_rest() {
        // y = 3t^2 - 2t^3 has y'(0) = y'(1) = 0: the clamped spline is exact.
        let t: Vec<f64> = (0..=20).map(|k| (k as f64 / 20.0).powf(1.3)).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t * t - 2.0 * t * t * t).collect();
        let (d1, d2) = spline_derivatives(&t, &y, SplineEnds::Clamped);
        for k in 0..t.len() {
            assert!((d1[k] - (6.0 * t[k] - 6.0 * t[k] * t[k])).abs() < 1e-10);
            assert!((d2[k] - (6.0 - 12.0 * t[k])).abs() < 1e-9);
        }
    }

    #[test]
    fn periodic_spline_converges_on_a_sine() {
        let n = 200;
        let t: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
        let w = 2.0 * std::f64::consts::PI;
        let y: Vec<f64> = t.iter().map(|t| (w * t).sin()).collect();
        let (d1, d2) = spline_derivatives(&t, &y, SplineEnds::Periodic);
        for k in 0..=n {
            assert!((d1[k] - w * (w * t[k]).cos()).abs() < 1e-4, "{k} {}", d1[k]);
            assert!((d2[k] + w * w * (w * t[k]).sin()).abs() < 1e-2);
        }
        assert!((d1[0] - d1[n]).abs() < 1e-12 && (d2[0] - d2[n]).abs() < 1e-12);
    }
}
