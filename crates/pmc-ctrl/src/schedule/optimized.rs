//! `optimized`: the Gaussian regions' `(t_i, A_i, B_i)` tuned by Nelder-Mead (argmin), from
//! `auto`'s regions, to minimise the largest peak-torque ratio `max_m max_k |tau_m| / tau_peak`.
//!
//! The search's cost is the peak on the trajectory's own samples, from the path's torque
//! coefficients ([`PathCoefficients`], one inverse kinematics and dynamics per sample, once):
//! on a Gaussian re-timing the path parameter `s = tau/T` runs at `ds/dsigma = 1/C_t` and
//! `d2s/dsigma2 = -T C_t_dot / C_t^3` (normalised time `sigma = t/T`), so at the samples
//! `tau = a u + b beta + c + f(qp / C_t)` with `beta = 1/C_t^2` and `u = -T C_t_dot / C_t^3`:
//! the inverse dynamics of the retimed samples, without re-solving the kinematics per trial.
//! The result is then evaluated as run by [`super::schedule`], like every method.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;

use pmc_kin::timescale::{GaussianRegion, TimeScaling};
use pmc_kin::Motor;

use super::smooth::PathCoefficients;
use super::{ScheduleError, ScheduleSettings};

/// The largest `|tau_m| / tau_peak` (-) over the samples of `path` retimed by `scaling`
/// (see the module documentation); infinity if a torque is not finite.
pub fn grid_peak_ratio(path: &PathCoefficients, scaling: &TimeScaling, peak_torque: f64) -> f64 {
    let period = path.period;
    let mut worst = 0.0_f64;
    for k in 0..path.s.len() {
        let (c, c_dot) = scaling.c_t_and_dot(path.s[k] * period);
        let rate = 1.0 / c;
        let beta = rate * rate;
        let u = -period * c_dot * rate * beta;
        let tau =
            path.a[k] * u + path.b[k] * beta + path.c[k] + path.friction(&(path.qp[k] * rate));
        let m = tau.amax();
        if !m.is_finite() {
            return f64::INFINITY;
        }
        worst = worst.max(m);
    }
    worst / peak_torque
}

/// Nelder-Mead over `(t_i/T, A_i, B_i/T)` of every region, from `start`, minimising
/// [`grid_peak_ratio`] on `path`, for at most `settings.max_iterations` iterations. Invalid
/// parameter sets (a `C_t` that is not positive, `B <= 0`) cost infinity; so does every trial
/// once an interrupt is asked for (the search then ends quickly, and the caller stops).
pub fn optimize_regions(
    path: &PathCoefficients,
    motor: &Motor,
    start: &[GaussianRegion],
    settings: &ScheduleSettings,
) -> Result<Vec<GaussianRegion>, ScheduleError> {
    if start.is_empty() {
        return Ok(Vec::new());
    }
    let period = path.period;
    let problem = Problem(|p: &[f64]| {
        if p.chunks(3).any(|c| !(c[2] > 0.0)) || pmc_kin::interrupt::requested() {
            return f64::INFINITY;
        }
        TimeScaling::new(period, to_regions(p, period), settings.periodic)
            .map_or(f64::INFINITY, |sc| {
                grid_peak_ratio(path, &sc, motor.peak_torque)
            })
    });
    let x0 = to_params(start, period);
    let solver = NelderMead::new(initial_simplex(&x0))
        .with_sd_tolerance(1e-7)
        .map_err(|e| ScheduleError::Optimiser(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(settings.max_iterations))
        .run()
        .map_err(|e| ScheduleError::Optimiser(e.to_string()))?;
    let best = res.state().get_best_param().cloned().unwrap_or(x0);
    Ok(to_regions(&best, period))
}

/// The search's cost as argmin reads it: `p` the parameters `(t_i/T, A_i, B_i/T)`, region after
/// region.
struct Problem<F: Fn(&[f64]) -> f64>(F);

impl<F: Fn(&[f64]) -> f64> CostFunction for Problem<F> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok((self.0)(p))
    }
}

/// The regions' parameters `(t_i/T, A_i, B_i/T)`, `T = period` (s).
fn to_params(regions: &[GaussianRegion], period: f64) -> Vec<f64> {
    regions
        .iter()
        .flat_map(|r| [r.t_i / period, r.a_i, r.b_i / period])
        .collect()
}

/// The regions of parameters `p` (see [`to_params`]), each centre wrapped into the cycle.
fn to_regions(p: &[f64], period: f64) -> Vec<GaussianRegion> {
    p.chunks(3)
        .map(|c| GaussianRegion {
            t_i: c[0].rem_euclid(1.0) * period,
            a_i: c[1],
            b_i: c[2] * period,
        })
        .collect()
}

/// The starting simplex around `x0`: `x0`, and one vertex per parameter, moved by 0.02 of the
/// cycle for a centre, by 15 % of `|A_i|` (at least 0.03) for a height, by 25 % for a width.
fn initial_simplex(x0: &[f64]) -> Vec<Vec<f64>> {
    let mut simplex = vec![x0.to_vec()];
    for i in 0..x0.len() {
        let mut x = x0.to_vec();
        x[i] += match i % 3 {
            0 => 0.02,
            1 => 0.15 * x0[i].abs().max(0.2),
            _ => 0.25 * x0[i],
        };
        simplex.push(x);
    }
    simplex
}
