//! Classical fourth-order Runge-Kutta with a fixed step, over any state-derivative function
//! `x_dot = f(t, x)` on a fixed-size state `SVector<f64, N>` (no heap allocation per step).
//! The derivative may fail (a state leaving the workspace), and the failure is passed on.

use nalgebra::SVector;

/// One RK4 step of length `h` from `(t, x)`:
/// `k1 = f(t, x)`, `k2 = f(t + h/2, x + h k1/2)`, `k3 = f(t + h/2, x + h k2/2)`,
/// `k4 = f(t + h, x + h k3)`, `x_next = x + h (k1 + 2 k2 + 2 k3 + k4) / 6`. Local error O(h^5),
/// global error O(h^4).
pub fn rk4_step<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    t: f64,
    x: &SVector<f64, N>,
    h: f64,
) -> Result<SVector<f64, N>, E> {
    let k1 = f(t, x)?;
    rk4_step_from(f, t, x, &k1, h)
}

/// [`rk4_step`] with the first stage `k1 = f(t, x)` already known (a caller that evaluated the
/// derivative at the step start for its own use).
pub fn rk4_step_from<const N: usize, E>(
    f: &mut impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    t: f64,
    x: &SVector<f64, N>,
    k1: &SVector<f64, N>,
    h: f64,
) -> Result<SVector<f64, N>, E> {
    let k2 = f(t + 0.5 * h, &(x + k1 * (0.5 * h)))?;
    let k3 = f(t + 0.5 * h, &(x + k2 * (0.5 * h)))?;
    let k4 = f(t + h, &(x + k3 * h))?;
    Ok(x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn harmonic_oscillator_converges_at_fourth_order() {
        // x'' = -x from (1, 0): exact x(t) = cos t.
        let run = |steps: usize| {
            let h = 2.0 / steps as f64;
            let mut x = Vector2::new(1.0, 0.0);
            let mut f = |_t: f64, s: &Vector2<f64>| -> Result<Vector2<f64>, ()> {
                Ok(Vector2::new(s[1], -s[0]))
            };
            for k in 0..steps {
                x = rk4_step(&mut f, k as f64 * h, &x, h).unwrap();
            }
            (x[0] - 2.0_f64.cos()).abs()
        };
        let ratio = run(50) / run(100);
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio}");
    }
}
