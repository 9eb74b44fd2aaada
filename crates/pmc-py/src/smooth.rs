//! `Robot.smooth_problem` (calls into `pmc-ctrl::schedule::smooth`): the smooth re-timing's
//! program data and its Rust solution, for checking `smooth` against an independent formulation
//! of the same convex program (`tests/test_smooth_cvxpy.py`, `tests/bench_smooth_vs_cvxpy.py`).

use std::time::Instant;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use pmc_ctrl::schedule as sched;
use pmc_ctrl::schedule::smooth::{
    smooth_retiming, PathCoefficients, SmoothSettings, SmoothSolution,
};

use crate::convert::{rows_to_py, IntArg, OrValueError};
use crate::dynamics::{dynamics, motors};
use crate::robot::Robot;
use crate::trajectory::CartesianTrajectory;

/// The path coefficients as a dict of arrays: ``s`` (N,), ``a``, ``b``, ``c``, ``qp``, ``qpp``
/// (N, 4).
fn path_dict<'py>(py: Python<'py>, p: &PathCoefficients) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("s", PyArray1::from_slice(py, &p.s))?;
    d.set_item("a", rows_to_py(py, &p.a, false)?)?;
    d.set_item("b", rows_to_py(py, &p.b, false)?)?;
    d.set_item("c", rows_to_py(py, &p.c, false)?)?;
    d.set_item("qp", rows_to_py(py, &p.qp, false)?)?;
    d.set_item("qpp", rows_to_py(py, &p.qpp, false)?)?;
    Ok(d)
}

/// The solution's items of [`Robot::smooth_problem`]'s dict: the spline's coefficients, the
/// program's and the dense grid's bounds, the cycle time, the iterations, and the dense check.
fn solution_items(d: &Bound<'_, PyDict>, solution: &SmoothSolution) -> PyResult<()> {
    let py = d.py();
    d.set_item(
        "coefficients",
        PyArray1::from_slice(py, &solution.spline.coefficients),
    )?;
    d.set_item("grid_bound", solution.grid_bound)?;
    d.set_item("bound", solution.bound)?;
    d.set_item("cycle_time", solution.cycle_time)?;
    d.set_item("iterations", solution.iterations)?;
    d.set_item("solver_iterations", solution.solver_iterations)?;
    d.set_item("converged", solution.converged)?;
    d.set_item("peak_torque", motors(py, solution.check.peak_torque))?;
    d.set_item("speed_ratio", solution.check.speed_ratio)?;
    Ok(())
}

#[pymethods]
impl Robot {
    /// The smooth re-timing's convex program and its Rust solution, for an independent check
    /// (see ``pmc_ctrl::schedule::smooth``): ``beta(s) = (ds/dsigma)^2`` a periodic uniform cubic
    /// B-spline with ``knots`` coefficients, torque rows ``|a u + b beta + c + friction| <=
    /// lambda tau_peak`` (``u = beta'/2``) at the ``knots * collocation + 1`` collocation points
    /// ``s_j = j / M``, the cycle time ``sum_j w_j beta_j^(-1/2) <= 1`` (periodic trapezoid,
    /// ``w_j = 1/M``, halved at both ends), ``c_i >= min_beta``, optionally ``max_m qp_m^2 beta_j
    /// <= omega_max^2``; minimise ``lambda``. No rate bound.
    ///
    /// Parameters
    /// ----------
    /// cycle : CartesianTrajectory
    ///     The trajectory, spanning ``[0, T]``.
    /// knots : int, default 200
    ///     B-spline coefficients ``K``.
    /// collocation : int, default 2
    ///     Collocation points per knot span.
    /// speed_limit : bool, default False
    ///     Speed rows at the collocation points.
    /// refine : bool, default False
    ///     Let the solver add torque rows where the dense check exceeds the bound (then the
    ///     program is no longer the one described by ``collocation``).
    /// min_beta : float, default 1e-4
    ///     Floor on the coefficients.
    /// warm_start : bool, default True
    ///     Solve on a quarter of the knots first (changes nothing without friction and rates).
    /// coulomb : bool, default False
    ///     Include Coulomb friction (the program is then linearised: not one fixed program).
    ///
    /// Returns
    /// -------
    /// dict
    ///     ``path`` (dict: ``s`` (N,), ``a``, ``b``, ``c``, ``qp``, ``qpp`` (N, 4) at the
    ///     trajectory's samples), ``collocation`` (the same dict at the collocation points,
    ///     interpolated as the solver does: the coefficients of the program's rows), ``period``
    ///     (s), ``tau_peak`` (N m), ``max_speed`` (rad/s), ``damping``, ``coulomb``, ``knots``,
    ///     ``min_beta``, ``speed_limit``; the solution: ``coefficients`` (K,) (scaled by the
    ///     square of the exact cycle time of the program's spline, so that its cycle time is 1),
    ///     ``grid_bound`` (the program's ``lambda``), ``bound`` (dense grid), ``cycle_time``,
    ///     ``iterations``, ``solver_iterations``, ``converged``, ``peak_torque`` (4,) and
    ///     ``speed_ratio`` (dense grid), ``seconds`` (wall time of the Rust solve alone).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     An invalid setting, a trajectory not starting at 0, or no feasible re-timing.
    #[pyo3(
        signature = (cycle, knots = IntArg::from(200), collocation = IntArg::from(2), speed_limit = false, refine = false, min_beta = 1e-4, warm_start = true, coulomb = false),
        text_signature = "($self, cycle, knots=200, collocation=2, speed_limit=False, refine=False, min_beta=0.0001, warm_start=True, coulomb=False)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn smooth_problem<'py>(
        &self,
        py: Python<'py>,
        cycle: PyRef<'_, CartesianTrajectory>,
        knots: IntArg,
        collocation: IntArg,
        speed_limit: bool,
        refine: bool,
        min_beta: f64,
        warm_start: bool,
        coulomb: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let settings = SmoothSettings {
            knots: knots.within("knots", 0..=usize::MAX)?,
            collocation: collocation.within("collocation", 0..=usize::MAX)?,
            speed_limit,
            refine,
            min_beta,
            warm_start,
            ..SmoothSettings::default()
        };
        settings.validate().or_value_error()?;
        let model = dynamics(self, coulomb);
        let motor = &self.params().motor;
        let traj = cycle.inner();
        let (path, at_points, solution, seconds) = py
            .detach(|| {
                let input = sched::evaluate(&model, motor, traj.clone())?;
                let path = PathCoefficients::from_evaluated(&model, &input)?;
                let at_points = path.interpolated(&settings.collocation_points())?;
                let start = Instant::now();
                let solution = smooth_retiming(&path, motor, &settings)?;
                let seconds = start.elapsed().as_secs_f64();
                Ok::<_, sched::ScheduleError>((path, at_points, solution, seconds))
            })
            .or_value_error()?;
        let d = PyDict::new(py);
        d.set_item("path", path_dict(py, &path)?)?;
        d.set_item("collocation", path_dict(py, &at_points)?)?;
        d.set_item("period", path.period)?;
        d.set_item("tau_peak", motor.peak_torque)?;
        d.set_item("max_speed", motor.max_speed)?;
        d.set_item("damping", path.damping)?;
        d.set_item("coulomb", path.coulomb)?;
        d.set_item("knots", settings.knots)?;
        d.set_item("min_beta", min_beta)?;
        d.set_item("speed_limit", speed_limit)?;
        solution_items(&d, &solution)?;
        d.set_item("seconds", seconds)?;
        Ok(d)
    }
}
