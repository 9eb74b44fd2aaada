//! Control (calls into `pmc-ctrl`): the Riccati solver `pmc.care` / `pmc.lqr`, the normalised
//! variables `pmc.j_p` / `pmc.j_v`, the C-drive models and state spaces, the closed-loop
//! simulation `Robot.simulate` (`pmc.SimulationResult`) and the frequency sweep `Robot.sweep`.

use faer::{c64, Mat};
use nalgebra::{Matrix2, SMatrix};
use numpy::prelude::*;
use numpy::{Complex64, PyArray1, PyArray2, PyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use pmc_ctrl::drive::{j_p as drive_j_p, j_v as drive_j_v};
use pmc_ctrl::schedule::{Method, ScheduleSettings};
use pmc_ctrl::sim::{self, ControllerSettings, SimulationSettings, SweepConfig, SweepSettings};
use pmc_ctrl::{DriveModel, DriveModels, DriveOptions, Normalisation};
use pmc_kin::AdeptCycle;

use pmc_cli::scenario::DEFAULT_SAMPLES;
use pmc_ctrl::schedule::DEFAULT_SAMPLE_RATE;

use crate::convert::{
    float_array, from_state, interruptible, keys_of, py_data, result_from, rows_property,
    settings_from_json, shape_str, state_of, to_result, to_results, value_error, vector_property,
    IntArg, OrInvalid, OrValueError,
};
use crate::dynamics::{dynamics, positive, sample_count};
use crate::robot::Robot;
use crate::schedule::Schedule;
use crate::trajectory::CartesianTrajectory;

/// A `UserWarning` when a controller at `rate` (Hz) reads a trajectory sampled more slowly: it
/// then runs the trajectory's interpolant between samples, not a planned motion.
fn warn_if_interpolated(
    py: Python<'_>,
    traj: &pmc_kin::CartesianTrajectory,
    rate: f64,
) -> PyResult<()> {
    let own = (traj.len() - 1) as f64 / traj.duration();
    if rate > own * (1.0 + 1e-9) {
        let message = std::ffi::CString::new(format!(
            "reference sampled at {own:.1} Hz, simulated at {rate:.1} Hz: between its samples \
             the controller reads their quintic Hermite interpolant; pass the Schedule itself \
             to run its exact clock at any rate"
        ))
        .map_err(|e| value_error(e.to_string()))?;
        // Level 2: the caller's line, past the binding's guard (pmc/_guard.py).
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyUserWarning>(),
            &message,
            2,
        )?;
    }
    Ok(())
}
use pmc_cli::conditioning::{scan, DEFAULT_MAX_CONDITION};

/// A 2-D float array as a faer matrix; `what` names it, `expected` its shape.
fn matrix(obj: &Bound<'_, PyAny>, what: &str, expected: &str) -> PyResult<Mat<f64>> {
    let arr = float_array(obj, what, expected)?;
    let ro = arr.try_readonly().or_invalid()?;
    let view = ro.as_array();
    match view.shape() {
        &[r, c] => Ok(Mat::from_fn(r, c, |i, j| view[[i, j]])),
        s => Err(value_error(format!(
            "{what}: expected a 2-D array of shape {expected}, got shape {}",
            shape_str(s)
        ))),
    }
}

/// A faer matrix as a numpy `(rows, cols)` array.
fn faer_to_py<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    if m.nrows() == 0 {
        return Ok(PyArray2::zeros(py, [0, m.ncols()], false));
    }
    PyArray2::from_vec2(py, &rows).or_invalid()
}

/// A fixed-size nalgebra matrix as a numpy `(R, C)` array.
fn smatrix_to_py<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect();
    PyArray2::from_vec2(py, &rows).or_invalid()
}

/// Complex eigenvalues as a numpy `complex128` array.
fn complex_to_py<'py>(
    py: Python<'py>,
    z: impl IntoIterator<Item = (f64, f64)>,
) -> Bound<'py, PyArray1<Complex64>> {
    PyArray1::from_vec(
        py,
        z.into_iter()
            .map(|(re, im)| Complex64::new(re, im))
            .collect(),
    )
}

fn poles_to_py<'py>(py: Python<'py>, z: &[c64]) -> Bound<'py, PyArray1<Complex64>> {
    complex_to_py(py, z.iter().map(|z| (z.re, z.im)))
}

/// A pair of float matrices (e.g. `(A, B)`).
type MatrixPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Two float matrices and a complex vector (`(P, K, poles)` / `(K, S, E)`).
type CareOutput<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<Complex64>>,
);

/// The arguments of `care` / `lqr` as faer matrices.
type CareArgs = (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>, Option<Mat<f64>>);

fn care_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    n: Option<&Bound<'_, PyAny>>,
) -> PyResult<CareArgs> {
    let a = matrix(a, "A", "(n, n)")?;
    let b = matrix(b, "B", "(n, m)")?;
    let q = matrix(q, "Q", "(n, n)")?;
    let r = matrix(r, "R", "(m, m)")?;
    let n = match n {
        Some(obj) if !obj.is_none() => Some(matrix(obj, "N", "(n, m)")?),
        _ => None,
    };
    Ok((a, b, q, r, n))
}

/// The stabilising solution of the continuous algebraic Riccati equation
/// ``A' P + P A - (P B + N) R^-1 (B' P + N') + Q = 0`` (pmc's own solver: matrix sign function of
/// the Hamiltonian, Newton-Kleinman polish), as ``scipy.linalg.solve_continuous_are(A, B, Q, R,
/// s=N)``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
/// B : array_like, shape (n, m)
/// Q : array_like, shape (n, n)
///     Symmetric state weight.
/// R : array_like, shape (m, m)
///     Symmetric positive definite input weight.
/// N : array_like, shape (n, m), optional
///     Cross weight (default zero).
///
/// Returns
/// -------
/// P : numpy.ndarray, shape (n, n)
///     The stabilising solution (symmetric).
/// K : numpy.ndarray, shape (m, n)
///     ``K = R^-1 (B' P + N')``; ``u = -K x`` is the optimal feedback.
/// poles : numpy.ndarray of complex, shape (n,)
///     Eigenvalues of ``A - B K`` (all with negative real part).
///
/// Raises
/// ------
/// ValueError
///     Wrong shapes (the message names the matrix and the shape expected), non-finite entries,
///     ``Q`` not symmetric positive semi-definite (with ``N``: ``Q - N R^-1 N'``), ``R`` not
///     symmetric positive definite (both checked before the solve, each with its own message),
///     or no stabilising solution (``(A, B)`` not stabilisable or ``(Q, A)`` not detectable).
#[pyfunction]
#[pyo3(name = "care", signature = (A, B, Q, R, N = None))]
#[allow(non_snake_case)]
pub fn py_care<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<CareOutput<'py>> {
    let (a, b, q, r, n) = care_args(A, B, Q, R, N)?;
    let s = pmc_ctrl::care(
        a.as_ref(),
        b.as_ref(),
        q.as_ref(),
        r.as_ref(),
        n.as_ref().map(|n| n.as_ref()),
    )
    .or_value_error()?;
    Ok((
        faer_to_py(py, &s.p)?,
        faer_to_py(py, &s.k)?,
        poles_to_py(py, &s.closed_loop_poles),
    ))
}

/// Linear-quadratic regulator, as python-control's ``K, S, E = control.lqr(A, B, Q, R, N)``:
/// minimises ``int (x' Q x + u' R u + 2 x' N u) dt`` under ``x_dot = A x + B u`` with ``u = -K x``.
///
/// Parameters
/// ----------
/// A, B, Q, R, N
///     As for :func:`care`.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n)
///     The gain.
/// S : numpy.ndarray, shape (n, n)
///     The Riccati solution.
/// E : numpy.ndarray of complex, shape (n,)
///     Closed-loop eigenvalues.
///
/// Raises
/// ------
/// ValueError
///     As for :func:`care`.
#[pyfunction]
#[pyo3(name = "lqr", signature = (A, B, Q, R, N = None))]
#[allow(non_snake_case)]
pub fn py_lqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    N: Option<&Bound<'py, PyAny>>,
) -> PyResult<CareOutput<'py>> {
    let (a, b, q, r, n) = care_args(A, B, Q, R, N)?;
    let (k, s, e) = pmc_ctrl::lqr(
        a.as_ref(),
        b.as_ref(),
        q.as_ref(),
        r.as_ref(),
        n.as_ref().map(|n| n.as_ref()),
    )
    .or_value_error()?;
    Ok((
        faer_to_py(py, &k)?,
        faer_to_py(py, &s)?,
        poles_to_py(py, &e),
    ))
}

/// ``J_p = (p f / 2) [[1, -1], [1, 1]]`` of eq. (7) for one C-drive: ``sigma_p = J_p psi``.
///
/// Parameters
/// ----------
/// p : float
///     Screw lead (m/rev).
/// f : float
///     Cycle frequency (Hz).
///
/// Returns
/// -------
/// numpy.ndarray, shape (2, 2)
///     m/s per rad.
///
/// Raises
/// ------
/// ValueError
///     ``p`` or ``f`` not positive and finite.
#[pyfunction]
pub fn j_p(py: Python<'_>, p: f64, f: f64) -> PyResult<Bound<'_, PyArray2<f64>>> {
    Normalisation::new(p, f).or_value_error()?;
    smatrix_to_py(py, &drive_j_p(p, f))
}

/// ``J_v = (p / 4 pi) [[1, -1], [1, 1]]`` of eq. (8b) for one C-drive: ``sigma_v = J_v psi_d``.
///
/// Parameters
/// ----------
/// p : float
///     Screw lead (m/rev).
///
/// Returns
/// -------
/// numpy.ndarray, shape (2, 2)
///     m per rad.
///
/// Raises
/// ------
/// ValueError
///     ``p`` not positive and finite.
#[pyfunction]
pub fn j_v(py: Python<'_>, p: f64) -> PyResult<Bound<'_, PyArray2<f64>>> {
    Normalisation::new(p, 1.0).or_value_error()?;
    smatrix_to_py(py, &drive_j_v(p))
}

/// Drive options from an optional nominal pose.
fn drive_options(limb_inertia_at: Option<&Bound<'_, PyAny>>) -> PyResult<DriveOptions> {
    match limb_inertia_at {
        Some(obj) if !obj.is_none() => {
            let x = crate::convert::Rows::<4>::extract(obj, "limb_inertia_at")?;
            if !x.single {
                return Err(value_error(
                    "limb_inertia_at: expected one pose of shape (4,)",
                ));
            }
            Ok(DriveOptions::with_limb_inertia_at(x.rows[0]))
        }
        _ => Ok(DriveOptions::own_bodies()),
    }
}

/// `drive`: 0 (C-drive 1, along +X) or 1 (C-drive 2, along +Y).
fn drive_index(drive: &IntArg) -> PyResult<usize> {
    drive.within("drive", 0..=1)
}

fn m2<'py>(py: Python<'py>, m: &Matrix2<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    smatrix_to_py(py, m)
}

/// The result of :meth:`Robot.simulate`: time histories, one entry per control period (empty
/// with ``record=False``), and the summary of the last (steady-state) cycle.
///
/// Per-motor arrays have shape (N, 4), order 1L, 1R, 2L, 2R; ``sigma_v`` and ``sigma_v_hat`` are
/// in paper order ``[sv_1u, sv_1th, sv_2u, sv_2th]``.
#[pyclass(module = "pmc._pmc", name = "SimulationResult", frozen)]
#[derive(Clone, Debug)]
pub struct SimulationResult {
    inner: sim::SimulationResult,
}

#[pymethods]
impl SimulationResult {
    /// Rebuild from :meth:`__reduce__`'s state (pickling).
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(SimulationResult {
            inner: from_state("SimulationResult", state, crate::state::check_simulation)?,
        })
    }

    /// Pickle through serde (exact).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("_from_state")?;
        Ok((ctor, (state_of(&slf.get().inner)?,)))
    }

    /// numpy.ndarray, shape (N,): Control instants ``k / sample_rate`` (s).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.history.t)
    }
    /// numpy.ndarray, shape (N, 4): Motor angles of the plant (rad).
    #[getter]
    fn psi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.psi)
    }
    /// numpy.ndarray, shape (N, 4): Motor speeds of the plant (rad/s).
    #[getter]
    fn psi_d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.psi_d)
    }
    /// numpy.ndarray, shape (N, 4): Reference motor angles (rad).
    #[getter]
    fn psi_ref<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.psi_ref)
    }
    /// numpy.ndarray, shape (N, 4): Applied torque, held over each period (N m).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.tau)
    }
    /// numpy.ndarray, shape (N, 4): Commanded torque, before saturation (N m).
    #[getter]
    fn tau_commanded<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.tau_commanded)
    }
    /// numpy.ndarray, shape (N, 4): Feed-forward torque (N m; zeros without feed-forward).
    #[getter]
    fn tau_ff<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.tau_ff)
    }
    /// numpy.ndarray, shape (N, 4): Feedback torque ``tau - tau_ff`` (N m).
    #[getter]
    fn tau_fb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.tau_fb)
    }
    /// numpy.ndarray, shape (N, 4): True ``sigma_v = J_v psi_d`` (m/s; LQR only, else zeros).
    #[getter]
    fn sigma_v<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.sigma_v)
    }
    /// numpy.ndarray, shape (N, 4): Observer estimate of ``sigma_v`` (m/s; LQR only, else zeros).
    #[getter]
    fn sigma_v_hat<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.sigma_v_hat)
    }
    /// numpy.ndarray, shape (N,): Gripper position error (mm).
    #[getter]
    fn position_error_mm<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.history.position_error_mm)
    }
    /// numpy.ndarray, shape (N,): Gripper orientation error (deg).
    #[getter]
    fn orientation_error_deg<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.history.orientation_error_deg)
    }
    /// numpy.ndarray, shape (N, 4): Pose of the plant (m, rad), by forward kinematics.
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.pose)
    }
    /// numpy.ndarray, shape (N, 4): Reference pose (m, rad).
    #[getter]
    fn pose_ref<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.history.pose_ref)
    }
    /// SimulationSummary: Summary of the last cycle (:class:`pmc.SimulationSummary`), with the
    /// keys (and units) of ``pmc simulate --json``'s ``simulation`` object: peak and RMS torque,
    /// peak speed, the tracking error at the gripper, the fractions of control periods over
    /// peak torque and speed, whether the torque was clipped, the limit verdict and every
    /// violation (the commanded torque before saturation over the peak torque and the speed
    /// over the maximum speed at any control instant, the RMS of the applied torque over the
    /// last cycle over the rated torque), the observer's largest error and the closed-loop poles.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_result(py, "SimulationSummary", &self.inner.summary)
    }

    fn __len__(&self) -> usize {
        self.inner.history.t.len()
    }

    fn __repr__(&self) -> String {
        let s = &self.inner.summary;
        format!(
            "SimulationResult({} at {} Hz, {} cycles of {} s, position error max {:.4} mm)",
            s.controller, s.sample_rate, s.cycles, s.cycle_time, s.tracking_error.position_max_mm
        )
    }
}

#[pymethods]
impl Robot {
    /// The C-drive model ``M psi_dd + D psi_d = tau`` of eq. (10) for one drive.
    ///
    /// Parameters
    /// ----------
    /// drive : int
    ///     0 (C-drive 1, along +X; motors 1L, 1R) or 1 (C-drive 2, along +Y; motors 2L, 2R).
    /// limb_inertia_at : array_like, shape (4,), optional
    ///     Nominal pose (m, rad) at which the rest of the robot's inertia is reflected into the
    ///     drive (its diagonal block of the full mass matrix); default the drive's own bodies.
    ///
    /// Returns
    /// -------
    /// DriveModel
    ///     ``M`` (2, 2) (kg m^2), ``D`` (2, 2) (N m s/rad), and ``M_own``, ``M_limb`` (2, 2): the
    ///     drive's own bodies and the reflected rest (``M = M_own + M_limb``); see
    ///     :class:`pmc.DriveModel`.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     ``drive`` not 0 or 1; ``limb_inertia_at`` of the wrong shape or out of reach.
    #[pyo3(signature = (drive, limb_inertia_at = None))]
    fn drive_model<'py>(
        &self,
        py: Python<'py>,
        drive: IntArg,
        limb_inertia_at: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = DriveModel::new(
            self.params(),
            drive_index(&drive)?,
            &drive_options(limb_inertia_at)?,
        )
        .or_value_error()?;
        let d = PyDict::new(py);
        d.set_item("M", m2(py, &m.m)?)?;
        d.set_item("D", m2(py, &m.d)?)?;
        d.set_item("M_own", m2(py, &m.m_own)?)?;
        d.set_item("M_limb", m2(py, &m.m_limb)?)?;
        result_from(py, "DriveModel", d.into_any())
    }

    /// State-space form of both C-drives, eq. (12b), in paper order:
    /// ``sigma_dot = A sigma + B tau`` with ``sigma = [sigma_p (4); sigma_v (4)]`` (m/s).
    ///
    /// Parameters
    /// ----------
    /// frequency : float
    ///     Cycle frequency ``f`` (Hz) of the normalisation.
    /// limb_inertia_at : array_like, shape (4,), optional
    ///     As for :meth:`drive_model`.
    ///
    /// Returns
    /// -------
    /// A : numpy.ndarray, shape (8, 8)
    ///     1/s: ``[[0, 2 pi f I], [0, blockdiag(A22_1, A22_2)]]``.
    /// B : numpy.ndarray, shape (8, 4)
    ///     m/s^2 per N m: ``[[0], [blockdiag(B2_1, B2_2)]]``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     ``frequency`` not positive; ``limb_inertia_at`` invalid.
    #[pyo3(signature = (frequency, limb_inertia_at = None))]
    fn state_space<'py>(
        &self,
        py: Python<'py>,
        frequency: f64,
        limb_inertia_at: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MatrixPair<'py>> {
        let ss = DriveModels::new(self.params(), &drive_options(limb_inertia_at)?)
            .and_then(|m| m.state_space(frequency))
            .or_value_error()?;
        Ok((smatrix_to_py(py, &ss.a)?, smatrix_to_py(py, &ss.b)?))
    }

    /// State-space form of one C-drive, eq. (12b)/(19): ``x_dot = A x + B tau``,
    /// ``x = [sigma_p (2); sigma_v (2)]`` (m/s), ``tau = [tau_L, tau_R]`` (N m).
    ///
    /// Parameters
    /// ----------
    /// drive : int
    ///     0 or 1, as for :meth:`drive_model`.
    /// frequency : float
    ///     Cycle frequency ``f`` (Hz).
    /// limb_inertia_at : array_like, shape (4,), optional
    ///     As for :meth:`drive_model`.
    ///
    /// Returns
    /// -------
    /// A : numpy.ndarray, shape (4, 4)
    ///     ``[[0, 2 pi f I], [0, -J_v M^-1 D J_v^-1]]`` (1/s).
    /// B : numpy.ndarray, shape (4, 2)
    ///     ``[[0], [J_v M^-1]]`` (m/s^2 per N m).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`drive_model` and :meth:`state_space`.
    #[pyo3(signature = (drive, frequency, limb_inertia_at = None))]
    fn drive_state_space<'py>(
        &self,
        py: Python<'py>,
        drive: IntArg,
        frequency: f64,
        limb_inertia_at: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MatrixPair<'py>> {
        let ss = DriveModel::new(
            self.params(),
            drive_index(&drive)?,
            &drive_options(limb_inertia_at)?,
        )
        .and_then(|m| m.state_space(frequency))
        .or_value_error()?;
        Ok((smatrix_to_py(py, &ss.a)?, smatrix_to_py(py, &ss.b)?))
    }

    /// Closed-loop simulation (the command line's ``[controller]`` and ``[simulation]``): the full
    /// 11-body plant integrated by RK4, a digital controller sampled at ``sample_rate`` with a
    /// zero-order hold on the torque, the motor angles as the only measurement.
    ///
    /// Parameters
    /// ----------
    /// reference : Schedule or CartesianTrajectory
    ///     One cycle over ``[0, T]``, repeated ``cycles`` times. A :class:`Schedule` runs its
    ///     exact clock at the controller's own instants, at any ``sample_rate``: what was
    ///     planned is what is simulated. A trajectory is sampled; between its samples the
    ///     controller reads its quintic Hermite interpolant (exact at the samples), and a
    ///     ``UserWarning`` says so when ``sample_rate`` is above the trajectory's own rate.
    /// controller : str, default "lqr"
    ///     ``lqr`` (the paper's normalised-variable LQR with the minimum-order observer),
    ///     ``pid`` (independent joint PID, the baseline) or ``feedforward`` (open loop).
    /// coulomb : bool, default False
    ///     Coulomb friction at the motors of the plant (and the feed-forward).
    /// max_condition : float, default 1e4
    ///     Largest condition number of the Jacobian ``d Psi / d x`` the reference may reach,
    ///     as in :meth:`schedule`.
    /// **settings
    ///     Any key of the scenario's ``[controller]`` table (``sample_rate`` = 10000.0 Hz,
    ///     ``feed_forward``: default True for ``lqr``, False for ``pid``; ``limb_inertia``,
    ///     ``lqr``, ``observer``, ``pid`` as dicts of their tables) or of its ``[simulation]``
    ///     table (``cycles`` = 3, the summary is of the last; ``substeps`` = 1 RK4 step per
    ///     control period; ``saturate`` = True, clip the applied torque at the motors' peak
    ///     torque; ``encoder_counts``; ``initial_error`` (rad); ``max_tracking_error`` (rad);
    ///     ``record`` = True, keep the time histories; ``continuous_feed_forward``), with the
    ///     same defaults and checks. Unknown keys are errors.
    ///
    /// Returns
    /// -------
    /// SimulationResult
    ///
    /// Raises
    /// ------
    /// InvalidSettingError
    ///     An unknown key or an invalid setting.
    /// UnreachablePoseError
    ///     A reference out of reach.
    /// SingularPoseError
    ///     The reference's condition number exceeds ``max_condition``, or it crosses a
    ///     singularity.
    /// SimulationDivergedError
    ///     A diverging run (time and state).
    #[pyo3(
        signature = (reference, controller = "lqr", coulomb = false, max_condition = DEFAULT_MAX_CONDITION, **settings),
        text_signature = "($self, reference, controller='lqr', coulomb=False, max_condition=10000.0, **settings)"
    )]
    fn simulate(
        &self,
        py: Python<'_>,
        reference: &Bound<'_, PyAny>,
        controller: &str,
        coulomb: bool,
        max_condition: f64,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<SimulationResult> {
        let (ctrl, settings) = simulation_settings_from(controller, settings)?;
        let model = dynamics(self, coulomb);
        let params = self.params();
        let inner = if let Ok(s) = reference.cast::<Schedule>() {
            let s = s.get().inner();
            interruptible(py, || {
                scan(&s.after.cartesian, self.kinematics(), max_condition)
            })?;
            let motion = s.motion();
            interruptible(py, || {
                sim::simulate(params, &model, &motion, &ctrl, &settings)
            })?
        } else {
            let traj: PyRef<'_, CartesianTrajectory> = reference.extract().map_err(|_| {
                value_error(format!(
                    "reference: expected a Schedule or a CartesianTrajectory, got {}",
                    reference
                        .get_type()
                        .name()
                        .map_or("?".into(), |n| n.to_string())
                ))
            })?;
            let traj = traj.inner();
            warn_if_interpolated(py, traj, ctrl.sample_rate)?;
            interruptible(py, || scan(traj, self.kinematics(), max_condition))?;
            interruptible(py, || sim::simulate(params, &model, traj, &ctrl, &settings))?
        };
        Ok(SimulationResult { inner })
    }

    /// The paper's four configurations (PID, PID + VS, LQR, LQR + VS; Fig. 8) on the Adept cycle
    /// at every frequency, in parallel over the cores (the command line's ``[sweep]``).
    ///
    /// Parameters
    /// ----------
    /// frequencies : array_like, shape (K,)
    ///     Cycle frequencies (Hz).
    /// schedule : str, default "auto"
    ///     Scheduling method of the ``+ VS`` configurations (see :meth:`schedule`).
    /// samples : int, default 1001
    ///     Samples per cycle of the reference.
    /// cycles : int, default 3
    ///     Cycles per run; the summary is of the last.
    /// sample_rate : float, default 10000.0
    ///     Controller rate (Hz) of every configuration.
    /// coulomb : bool, default False
    ///     Coulomb friction at the motors.
    /// saturate : bool, default True
    ///     Clip the applied torque at the motors' peak torque (a run that then falls behind is
    ///     reported as failed).
    ///
    /// Returns
    /// -------
    /// list of SweepPoint
    ///     One per run, frequency-major, as the ``points`` of ``pmc sweep --json``:
    ///     ``frequency_hz``, ``config`` (str), ``summary`` (as :attr:`SimulationResult.summary`,
    ///     or None if the run failed), ``error`` (str or None); see :class:`pmc.SweepPoint`.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Unknown method, non-positive frequencies, invalid settings. A failing run is reported
    ///     in its entry, not raised.
    #[pyo3(
        signature = (frequencies, schedule = "auto", samples = IntArg::from(DEFAULT_SAMPLES as i64), cycles = IntArg::from(3), sample_rate = DEFAULT_SAMPLE_RATE, coulomb = false, saturate = true),
        text_signature = "($self, frequencies, schedule='auto', samples=1001, cycles=3, sample_rate=10000.0, coulomb=False, saturate=True)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn sweep<'py>(
        &self,
        py: Python<'py>,
        frequencies: &Bound<'py, PyAny>,
        schedule: &str,
        samples: IntArg,
        cycles: IntArg,
        sample_rate: f64,
        coulomb: bool,
        saturate: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let freqs = crate::convert::extract_vector(frequencies, "frequencies")?;
        for (k, &f) in freqs.iter().enumerate() {
            positive(&format!("frequencies[{k}]"), f)?;
        }
        let n = sample_count(&samples)?;
        positive("sample_rate", sample_rate)?;
        let cycles = cycles.within("cycles", 1..=usize::MAX)?;
        let method = schedule.parse::<Method>().map_err(value_error)?;
        let configs: Vec<SweepConfig> = SweepConfig::paper(method)
            .into_iter()
            .map(|mut c| {
                c.controller.sample_rate = sample_rate;
                c
            })
            .collect();
        let settings = SimulationSettings {
            cycles,
            saturate,
            ..SimulationSettings::default()
        };
        let model = dynamics(self, coulomb);
        let params = self.params();
        let settings = SweepSettings {
            template: AdeptCycle::default(),
            samples: n,
            frequencies: freqs,
            configs,
            schedule: ScheduleSettings::default(),
            simulation: settings,
        };
        let points = interruptible(py, || sim::sweep(params, &model, &settings, &|| {}))?;
        to_results(py, "SweepPoint", &points)
    }
}

/// The controller's and the simulation's settings from ``controller`` (the kind) and keyword
/// arguments with the keys of the scenario's ``[controller]`` and ``[simulation]`` tables, each
/// routed to its table and read through serde (their defaults, their checks).
fn simulation_settings_from(
    controller: &str,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<(ControllerSettings, SimulationSettings)> {
    let mut ctrl = serde_json::Map::new();
    let mut sim = serde_json::Map::new();
    let ctrl_keys = keys_of::<ControllerSettings>();
    let sim_keys = keys_of::<SimulationSettings>();
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let v = py_data(&value, &key)?;
            if key != "kind" && ctrl_keys.contains(&key) {
                ctrl.insert(key, v);
            } else if sim_keys.contains(&key) {
                sim.insert(key, v);
            } else {
                return Err(value_error(format!(
                    "unknown simulation setting `{key}`: expected a key of [controller] ({}) or \
                     [simulation] ({})",
                    ctrl_keys
                        .iter()
                        .filter(|k| *k != "kind")
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", "),
                    sim_keys.join(", ")
                )));
            }
        }
    }
    ctrl.insert("kind".into(), controller.into());
    Ok((
        settings_from_json("controller settings", ctrl.into())?,
        settings_from_json("simulation settings", sim.into())?,
    ))
}
