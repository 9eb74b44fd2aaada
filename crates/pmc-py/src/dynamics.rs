//! Dynamics methods of `pmc.Robot` (calls into `pmc-dyn`): inverse and forward dynamics, the mass
//! matrix, the motor checks and the Adept-cycle frequency limit.
//!
//! Every method builds `pmc_dyn::Dynamics` from the robot's parameters (cheap: the 11 bodies'
//! mass properties), with `DynOptions { coulomb, .. }` where Coulomb friction matters.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use pmc_dyn::{
    adept_frequency_limit, torque_trajectory, DynOptions, Dynamics, Limit, MotorCheck,
    TorqueBreakdown, Violation,
};
use pmc_kin::{AdeptCycle, Joints};

use pmc_cli::scenario::{DEFAULT_F_MAX, DEFAULT_SAMPLES};

use crate::convert::{
    matrices_to_py, result_from, rows_to_py, to_result, value_error, IntArg, OrValueError, Rows,
    MAX_SAMPLES,
};
use crate::robot::Robot;
use crate::trajectory::JointTrajectory;

/// The dynamic model of a robot, with or without Coulomb friction at the motors.
pub(crate) fn dynamics(robot: &Robot, coulomb: bool) -> Dynamics {
    Dynamics::with_options(
        robot.params(),
        DynOptions {
            coulomb,
            ..DynOptions::default()
        },
    )
}

/// Read several `(4,)` / `(N, 4)` arguments that must be batched alike (all single rows or all
/// `N` rows); the error names the argument that differs from the first.
pub(crate) fn rows_alike(args: &[(&Bound<'_, PyAny>, &str)]) -> PyResult<(Vec<Vec<Joints>>, bool)> {
    let mut out = Vec::with_capacity(args.len());
    let (first_obj, first) = args[0];
    let r0 = Rows::<4>::extract(first_obj, first)?;
    let (n, single) = (r0.rows.len(), r0.single);
    out.push(r0.rows);
    for &(obj, what) in &args[1..] {
        let r = Rows::<4>::extract(obj, what)?;
        if r.single != single || r.rows.len() != n {
            let want = if single {
                "(4,)".to_string()
            } else {
                format!("({n}, 4)")
            };
            let got = if r.single {
                "(4,)".to_string()
            } else {
                format!("({}, 4)", r.rows.len())
            };
            return Err(value_error(format!(
                "{what}: expected shape {want} like {first}, got {got}"
            )));
        }
        out.push(r.rows);
    }
    Ok((out, single))
}

/// Apply `f` to every sample `k`; a Rust error becomes a `ValueError`, prefixed by `sample k: `
/// for a batch.
pub(crate) fn per_sample<T, E: std::fmt::Display>(
    n: usize,
    single: bool,
    f: impl Fn(usize) -> Result<T, E>,
) -> PyResult<Vec<T>> {
    (0..n)
        .map(|k| {
            f(k).map_err(|e| {
                if single {
                    value_error(e)
                } else {
                    value_error(format!("sample {k}: {e}"))
                }
            })
        })
        .collect()
}

/// A `(4,)` array of per-motor values.
pub(crate) fn motors<'py>(py: Python<'py>, v: [f64; 4]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &v)
}

/// Refuse a non-finite entry of `(N, 4)` rows: `what[k]` and its values.
pub(crate) fn check_rows_finite(what: &str, rows: &[Joints]) -> PyResult<()> {
    match rows.iter().position(|r| !r.iter().all(|v| v.is_finite())) {
        Some(k) => Err(value_error(format!(
            "{what}[{k}] is not finite: {:?}",
            rows[k].as_slice()
        ))),
        None => Ok(()),
    }
}

/// A number of samples in `2..=MAX_SAMPLES`.
pub(crate) fn sample_count(samples: &IntArg) -> PyResult<usize> {
    samples.within("samples", 2..=MAX_SAMPLES)
}

/// A positive, finite value.
pub(crate) fn positive(key: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(value_error(format!(
            "{key} = {value} must be positive and finite"
        )))
    }
}

/// The top of a frequency-limit search, checked as the scenario's `dynamics.f_max` is
/// ([`pmc_kin::adept::frequency_out_of_range`]).
pub(crate) fn f_max_arg(f_max: f64) -> PyResult<f64> {
    match pmc_kin::adept::frequency_out_of_range(f_max) {
        None => Ok(f_max),
        Some(reason) => Err(value_error(format!(
            "f_max = {} {reason}",
            pmc_kin::error::short(f_max)
        ))),
    }
}

/// A limit's name as in the JSON output: ``peak_torque``, ``speed``, ``rms_torque``.
fn limit_name(limit: Limit) -> &'static str {
    match limit {
        Limit::PeakTorque => "peak_torque",
        Limit::Speed => "speed",
        Limit::RmsTorque => "rms_torque",
    }
}

/// A `MotorCheck` as a `pmc.MotorCheck`, with its limit verdict and violations.
fn motor_check_dict<'py>(py: Python<'py>, c: &MotorCheck) -> PyResult<Bound<'py, PyAny>> {
    #[derive(serde::Serialize)]
    struct WithViolations<'a> {
        #[serde(flatten)]
        check: &'a MotorCheck,
        violations: Vec<Violation>,
    }
    to_result(
        py,
        "MotorCheck",
        &WithViolations {
            check: c,
            violations: c.violations(),
        },
    )
}

#[pymethods]
impl Robot {
    /// Inverse dynamics, eq. (4): the motor torques that produce given motor accelerations.
    ///
    /// ``tau = I(psi) psi_dd + C(psi, psi_d) psi_d - gamma - eta - delta`` over the robot's 11
    /// bodies (natural orthogonal complement), with gravity, viscous damping at the motors and,
    /// with ``coulomb=True``, smoothed Coulomb friction.
    ///
    /// Parameters
    /// ----------
    /// psi : array_like, shape (4,) or (N, 4)
    ///     Motor angles ``[psi_1L, psi_1R, psi_2L, psi_2R]`` (rad).
    /// psi_d : array_like, shape like ``psi``
    ///     Motor speeds (rad/s).
    /// psi_dd : array_like, shape like ``psi``
    ///     Motor accelerations (rad/s^2).
    /// parts : bool, default False
    ///     Return the split of the torques by origin instead of the total.
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors (``motor.coulomb_friction``).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4,) or (N, 4), or TorqueParts
    ///     Motor torques (N m), batched like ``psi``. With ``parts=True`` a
    ///     :class:`pmc.TorqueParts` of such arrays:
    ///     ``total = inertial + velocity_product + gravity + friction + external``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Wrong shapes (the arrays must be batched alike), non-finite values, or motor angles
    ///     no pose of the robot's assembly mode has (the message names the sample of a batch).
    #[pyo3(signature = (psi, psi_d, psi_dd, parts = false, coulomb = false))]
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        psi: &Bound<'py, PyAny>,
        psi_d: &Bound<'py, PyAny>,
        psi_dd: &Bound<'py, PyAny>,
        parts: bool,
        coulomb: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (v, single) = rows_alike(&[(psi, "psi"), (psi_d, "psi_d"), (psi_dd, "psi_dd")])?;
        let model = dynamics(self, coulomb);
        let out: Vec<TorqueBreakdown> = per_sample(v[0].len(), single, |k| {
            model.inverse_dynamics(&v[0][k], &v[1][k], &v[2][k])
        })?;
        let pick =
            |f: fn(&TorqueBreakdown) -> Joints| -> Vec<Joints> { out.iter().map(f).collect() };
        if !parts {
            return Ok(rows_to_py(py, &pick(|b| b.total), single)?.into_any());
        }
        let d = PyDict::new(py);
        d.set_item("total", rows_to_py(py, &pick(|b| b.total), single)?)?;
        d.set_item("inertial", rows_to_py(py, &pick(|b| b.inertial), single)?)?;
        d.set_item(
            "velocity_product",
            rows_to_py(py, &pick(|b| b.velocity_product), single)?,
        )?;
        d.set_item("gravity", rows_to_py(py, &pick(|b| b.gravity), single)?)?;
        d.set_item("friction", rows_to_py(py, &pick(|b| b.friction), single)?)?;
        d.set_item("external", rows_to_py(py, &pick(|b| b.external), single)?)?;
        result_from(py, "TorqueParts", d.into_any())
    }

    /// The mass matrix ``I(psi)`` of eq. (4), symmetric positive definite.
    ///
    /// Parameters
    /// ----------
    /// psi : array_like, shape (4,) or (N, 4)
    ///     Motor angles (rad).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4, 4) or (N, 4, 4)
    ///     ``I`` (kg m^2, i.e. N m per rad/s^2), batched like ``psi``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Wrong shape, non-finite angles, or angles no pose of the assembly mode has.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        psi: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(psi, "psi")?;
        let model = dynamics(self, false);
        let m = rows.try_map("psi", |p| model.mass_matrix(p))?;
        Ok(matrices_to_py(py, &m, rows.single)?.into_any())
    }

    /// Forward dynamics: the motor accelerations under given torques,
    /// ``psi_dd = I^-1 (tau - C psi_d + gamma + eta + delta)``.
    ///
    /// Parameters
    /// ----------
    /// psi : array_like, shape (4,) or (N, 4)
    ///     Motor angles (rad).
    /// psi_d : array_like, shape like ``psi``
    ///     Motor speeds (rad/s).
    /// tau : array_like, shape like ``psi``
    ///     Motor torques (N m).
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4,) or (N, 4)
    ///     Motor accelerations (rad/s^2), batched like ``psi``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`inverse_dynamics`.
    #[pyo3(signature = (psi, psi_d, tau, coulomb = false))]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        psi: &Bound<'py, PyAny>,
        psi_d: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        coulomb: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (v, single) = rows_alike(&[(psi, "psi"), (psi_d, "psi_d"), (tau, "tau")])?;
        let model = dynamics(self, coulomb);
        let out = per_sample(v[0].len(), single, |k| {
            model.forward_dynamics(&v[0][k], &v[1][k], &v[2][k])
        })?;
        Ok(rows_to_py(py, &out, single)?.into_any())
    }

    /// Motor checks along a trajectory: peak and RMS torque against the motor's peak and rated
    /// torque, peak speed against its maximum.
    ///
    /// Parameters
    /// ----------
    /// joint_trajectory : JointTrajectory
    ///     The motion (its times and speeds are used).
    /// torque : array_like, shape (N, 4), optional
    ///     Motor torques at its samples (N m); default the inverse dynamics of the trajectory.
    /// coulomb : bool, default False
    ///     Include Coulomb friction in the default torques.
    ///
    /// Returns
    /// -------
    /// MotorCheck
    ///     Peak and RMS torque, peak speed and their ratios over the ratings, per motor, the
    ///     hardest motor and every violation (attributes in :class:`pmc.MotorCheck`;
    ///     ``to_dict()`` gives the keys of the CLI's JSON).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     ``torque`` of the wrong shape or length, or not finite; a sample out of reach.
    #[pyo3(signature = (joint_trajectory, torque = None, coulomb = false))]
    fn motor_check<'py>(
        &self,
        py: Python<'py>,
        joint_trajectory: PyRef<'py, JointTrajectory>,
        torque: Option<&Bound<'py, PyAny>>,
        coulomb: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let traj = joint_trajectory.inner();
        let tau: Vec<Joints> = match torque {
            Some(obj) => {
                let tau = Rows::<4>::extract_batch(obj, "torque")?;
                if tau.len() != traj.len() {
                    return Err(value_error(format!(
                        "torque: expected shape ({}, 4) like the trajectory, got ({}, 4)",
                        traj.len(),
                        tau.len()
                    )));
                }
                check_rows_finite("torque", &tau)?;
                tau
            }
            None => torque_trajectory(&dynamics(self, coulomb), traj)
                .or_value_error()?
                .iter()
                .map(|b| b.total)
                .collect(),
        };
        motor_check_dict(
            py,
            &MotorCheck::new(&self.params().motor, traj.t(), traj.psi_d(), &tau),
        )
    }

    /// The Adept-cycle frequencies at which the motors run out, per limit: the highest frequency
    /// with every motor within its peak torque, within its maximum speed, and with its RMS torque
    /// over the cycle (run back to back) within its rated torque, the thermal limit (geometric
    /// scan up to ``f_max``, then bisection to 1e-3 Hz), and which limit binds, as ``pmc``'s
    /// command line reports them.
    ///
    /// Parameters
    /// ----------
    /// samples : int, default 1001
    ///     Samples per trial cycle.
    /// f_max : float, default 20.0
    ///     Upper end of the search (Hz).
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors.
    ///
    /// Returns
    /// -------
    /// FrequencyLimit
    ///     The highest frequency within peak torque, speed and rated RMS torque, the lowest of
    ///     them, and which limit and motor bind (attributes in :class:`pmc.FrequencyLimit`).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     ``samples < 2`` or a non-positive ``f_max``; the cycle out of reach.
    #[pyo3(
        signature = (samples = IntArg::from(DEFAULT_SAMPLES as i64), f_max = DEFAULT_F_MAX, coulomb = false),
        text_signature = "($self, samples=1001, f_max=20.0, coulomb=False)"
    )]
    fn frequency_limit<'py>(
        &self,
        py: Python<'py>,
        samples: IntArg,
        f_max: f64,
        coulomb: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = sample_count(&samples)?;
        let f_max = f_max_arg(f_max)?;
        let model = dynamics(self, coulomb);
        let motor = &self.params().motor;
        let limit = py
            .detach(|| adept_frequency_limit(&model, motor, &AdeptCycle::default(), n, f_max))
            .or_value_error()?;
        frequency_limit_result(py, &limit)
    }
}

/// A [`pmc_dyn::FrequencyLimit`] as a `pmc.FrequencyLimit`.
pub(crate) fn frequency_limit_result<'py>(
    py: Python<'py>,
    limit: &pmc_dyn::FrequencyLimit,
) -> PyResult<Bound<'py, PyAny>> {
    let d = PyDict::new(py);
    d.set_item("peak_torque_frequency", limit.peak_torque_frequency)?;
    d.set_item("speed_frequency", limit.speed_frequency)?;
    d.set_item("rms_torque_frequency", limit.rms_torque_frequency)?;
    d.set_item("frequency", limit.frequency())?;
    d.set_item("binding", limit.binding.map(limit_name))?;
    let name = |m: Option<usize>| m.map(|m| format!("psi_{}", pmc_dyn::MOTOR_IDS[m.min(3)]));
    d.set_item("binding_motor", name(limit.binding_motor))?;
    d.set_item("first_motor", name(limit.first_motor))?;
    result_from(py, "FrequencyLimit", d.into_any())
}
