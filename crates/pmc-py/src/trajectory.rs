//! `pmc.CartesianTrajectory`, `pmc.JointTrajectory` and `pmc.adept_cycle` (calls into `pmc-kin`).

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayDyn};
use pmc_kin::AdeptCycle;
use pyo3::prelude::*;

use pmc_cli::scenario::DEFAULT_SAMPLES;

use crate::convert::{
    extract_vector, rows_property, value_error, vector_property, IntArg, OrValueError, Rows,
};

/// Four arrays: the constructor's arguments, for pickling.
type PyTuple4<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
);

/// A pose trajectory: sample times with poses, pose rates and pose accelerations.
///
/// Parameters
/// ----------
/// t : array_like, shape (N,)
///     Sample times (s), strictly increasing, N >= 2.
/// x : array_like, shape (N, 4)
///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad).
/// xd : array_like, shape (N, 4), optional
///     Pose rates (m/s, rad/s).
/// xdd : array_like, shape (N, 4), optional
///     Pose accelerations (m/s^2, rad/s^2).
///
/// Notes
/// -----
/// Give both ``xd`` and ``xdd`` or neither. With positions only, the derivatives come from a
/// cubic spline through the samples: periodic if the last pose equals the first (a closed
/// cycle), otherwise at rest at both ends (a pick-and-place move).
///
/// Raises
/// ------
/// ValueError
///     Wrong shapes or dtypes, lengths that differ, time not strictly increasing, fewer than two
///     samples, or a non-finite value (the message names the array and the sample).
#[pyclass(module = "pmc._pmc", name = "CartesianTrajectory", frozen)]
#[derive(Clone, Debug)]
pub struct CartesianTrajectory {
    pub(crate) inner: pmc_kin::CartesianTrajectory,
}

impl From<pmc_kin::CartesianTrajectory> for CartesianTrajectory {
    fn from(inner: pmc_kin::CartesianTrajectory) -> Self {
        CartesianTrajectory { inner }
    }
}

impl CartesianTrajectory {
    /// The Rust trajectory.
    pub fn inner(&self) -> &pmc_kin::CartesianTrajectory {
        &self.inner
    }
}

#[pymethods]
impl CartesianTrajectory {
    #[new]
    #[pyo3(signature = (t, x, xd = None, xdd = None))]
    fn py_new(
        t: &Bound<'_, PyAny>,
        x: &Bound<'_, PyAny>,
        xd: Option<&Bound<'_, PyAny>>,
        xdd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let t = extract_vector(t, "t")?;
        let x = Rows::<4>::extract_batch(x, "x")?;
        let inner = match (xd, xdd) {
            (None, None) => pmc_kin::CartesianTrajectory::from_positions(t, x),
            (Some(xd), Some(xdd)) => {
                let xd = Rows::<4>::extract_batch(xd, "xd")?;
                let xdd = Rows::<4>::extract_batch(xdd, "xdd")?;
                pmc_kin::CartesianTrajectory::new(t, x, xd, xdd)
            }
            _ => return Err(value_error(
                "CartesianTrajectory: give both xd and xdd, or neither (then a spline gives them)",
            )),
        };
        Ok(inner.or_value_error()?.into())
    }

    /// Read a trajectory from a CSV file.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     CSV with the header ``t,x,y,z,phi`` (positions only: derivatives from a cubic spline)
    ///     or ``t,x,y,z,phi,xd,yd,zd,phid,xdd,ydd,zdd,phidd``; SI units; ``#`` starts a comment.
    ///
    /// Returns
    /// -------
    /// CartesianTrajectory
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The file cannot be read or is malformed (the message names the file and the line).
    #[staticmethod]
    fn from_csv(path: PathBuf) -> PyResult<Self> {
        Ok(pmc_kin::CartesianTrajectory::from_csv_file(&path)
            .or_value_error()?
            .into())
    }

    /// Write the trajectory to a CSV file (full header, full precision), whole or not at all.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     Target file; it is replaced if it exists.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The file cannot be written.
    fn to_csv(&self, path: PathBuf) -> PyResult<()> {
        self.inner.write_csv(&path).or_value_error()
    }

    /// Pickle as the constructor's arguments (exact: the arrays are stored as they are).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, PyTuple4<'py>)> {
        let py = slf.py();
        let me = slf.get();
        Ok((
            slf.get_type().into_any(),
            (
                me.t(py)?.into_any(),
                me.x(py)?.into_any(),
                me.xd(py)?.into_any(),
                me.xdd(py)?.into_any(),
            ),
        ))
    }

    /// numpy.ndarray, shape (N,): Sample times (s); read-only.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, self.inner.t())
    }

    /// numpy.ndarray, shape (N, 4): Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad); read-only.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.x())
    }

    /// numpy.ndarray, shape (N, 4): Pose rates (m/s, m/s, m/s, rad/s); read-only.
    #[getter]
    fn xd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.xd())
    }

    /// numpy.ndarray, shape (N, 4): Pose accelerations (m/s^2, ..., rad/s^2); read-only.
    #[getter]
    fn xdd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.xdd())
    }

    /// float: Duration ``t[-1] - t[0]`` (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "CartesianTrajectory({} samples over {} s)",
            self.inner.len(),
            self.inner.duration()
        )
    }
}

/// A motor-space trajectory: sample times with motor angles, speeds and accelerations.
///
/// Usually obtained from :meth:`Robot.joint_trajectory`.
///
/// Parameters
/// ----------
/// t : array_like, shape (N,)
///     Sample times (s), strictly increasing, N >= 2.
/// psi : array_like, shape (N, 4)
///     Motor angles ``[psi_1L, psi_1R, psi_2L, psi_2R]`` (rad).
/// psi_d : array_like, shape (N, 4)
///     Motor speeds (rad/s).
/// psi_dd : array_like, shape (N, 4)
///     Motor accelerations (rad/s^2).
///
/// Raises
/// ------
/// ValueError
///     Wrong shapes or dtypes, lengths that differ, time not strictly increasing, fewer than two
///     samples, or a non-finite value.
#[pyclass(module = "pmc._pmc", name = "JointTrajectory", frozen)]
#[derive(Clone, Debug)]
pub struct JointTrajectory {
    pub(crate) inner: pmc_kin::JointTrajectory,
}

impl From<pmc_kin::JointTrajectory> for JointTrajectory {
    fn from(inner: pmc_kin::JointTrajectory) -> Self {
        JointTrajectory { inner }
    }
}

impl JointTrajectory {
    /// The Rust trajectory.
    pub fn inner(&self) -> &pmc_kin::JointTrajectory {
        &self.inner
    }
}

#[pymethods]
impl JointTrajectory {
    #[new]
    fn py_new(
        t: &Bound<'_, PyAny>,
        psi: &Bound<'_, PyAny>,
        psi_d: &Bound<'_, PyAny>,
        psi_dd: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let t = extract_vector(t, "t")?;
        let psi = Rows::<4>::extract_batch(psi, "psi")?;
        let psi_d = Rows::<4>::extract_batch(psi_d, "psi_d")?;
        let psi_dd = Rows::<4>::extract_batch(psi_dd, "psi_dd")?;
        Ok(pmc_kin::JointTrajectory::new(t, psi, psi_d, psi_dd)
            .or_value_error()?
            .into())
    }

    /// Pickle as the constructor's arguments (exact).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, PyTuple4<'py>)> {
        let py = slf.py();
        let me = slf.get();
        Ok((
            slf.get_type().into_any(),
            (
                me.t(py)?.into_any(),
                me.psi(py)?.into_any(),
                me.psi_d(py)?.into_any(),
                me.psi_dd(py)?.into_any(),
            ),
        ))
    }

    /// numpy.ndarray, shape (N,): Sample times (s); read-only.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, self.inner.t())
    }

    /// numpy.ndarray, shape (N, 4): Motor angles ``[psi_1L, psi_1R, psi_2L, psi_2R]`` (rad); read-only.
    #[getter]
    fn psi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.psi())
    }

    /// numpy.ndarray, shape (N, 4): Motor speeds (rad/s); read-only.
    #[getter]
    fn psi_d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.psi_d())
    }

    /// numpy.ndarray, shape (N, 4): Motor accelerations (rad/s^2); read-only.
    #[getter]
    fn psi_dd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.psi_dd())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        let t = self.inner.t();
        format!(
            "JointTrajectory({} samples over {} s)",
            t.len(),
            t[t.len() - 1] - t[0]
        )
    }
}

/// The Adept test cycle: 25 mm up, 300 mm across with a 180° clockwise turn (seen from above),
/// 25 mm down, then the same path back, with blended corners and rest at both ends of each half.
///
/// Parameters
/// ----------
/// frequency : float
///     Cycle frequency ``f`` (Hz, cycles per second); the cycle time is ``T = 1 / f``.
/// samples : int, default 1001
///     Number of samples, from ``t = 0`` to ``t = T`` inclusive (>= 2).
/// time_law : {"quintic", "septic"}, default "quintic"
///     Rest-to-rest polynomial of every segment: ``septic`` (4-5-6-7) also has zero jerk at
///     the segment ends, so the cycle's jerk is continuous.
///
/// Returns
/// -------
/// CartesianTrajectory
///     Poses with their analytic rates and accelerations (pmc-kin's ``AdeptCycle`` on the
///     default robot's workspace).
///
/// Raises
/// ------
/// ValueError
///     A non-positive or non-finite frequency, or fewer than two samples.
#[pyfunction]
#[pyo3(
    signature = (frequency, samples = IntArg::from(DEFAULT_SAMPLES as i64), time_law = "quintic"),
    text_signature = "(frequency, samples=1001, time_law='quintic')"
)]
pub fn adept_cycle(
    frequency: f64,
    samples: IntArg,
    time_law: &str,
) -> PyResult<CartesianTrajectory> {
    let time_law = match time_law {
        "quintic" => pmc_kin::adept::TimeLaw::Quintic,
        "septic" => pmc_kin::adept::TimeLaw::Septic,
        _ => {
            return Err(value_error(format!(
                "time_law = {time_law:?} (expected \"quintic\" or \"septic\")"
            )))
        }
    };
    let n = crate::dynamics::sample_count(&samples)?;
    Ok(AdeptCycle {
        time_law,
        ..AdeptCycle::at_frequency(frequency)
    }
    .sample(n)
    .or_value_error()?
    .into())
}
