//! `pmc.Robot`: robot parameters and kinematics (calls into `pmc-kin`).

use std::path::PathBuf;

use pmc_kin::{Kinematics, PmcParams};
use pyo3::prelude::*;

use crate::convert::{matrices_to_py, rows_to_py, scalars_to_py, OrValueError, Rows};
use crate::trajectory::{CartesianTrajectory, JointTrajectory};

/// A Peppermill Carrier: its parameters (geometry, bodies, motors, payload, gravity) and its
/// exact kinematics, eq. (3) of the paper.
///
/// ``Robot()`` is the default robot (the commented file ``robots/pmc.toml`` of the project);
/// ``Robot.from_toml(path)`` and ``Robot.from_toml_str(text)`` read a user's robot.
///
/// Conventions (SI units, angles in radians):
///
/// - pose ``x = [x_c, y_c, z_c, phi]`` (m, m, m, rad): the gripper point and its turn about +Z;
/// - motor angles ``psi = [psi_1L, psi_1R, psi_2L, psi_2R]`` (rad).
///
/// Methods taking poses or motor angles accept one row of shape ``(4,)`` or a batch of shape
/// ``(N, 4)`` and return results batched the same way.
///
/// Examples
/// --------
/// >>> import pmc
/// >>> robot = pmc.Robot()
/// >>> psi = robot.inverse_kinematics([0.3, 0.3, -0.42, 0.0])
/// >>> robot.forward_kinematics(psi)  # doctest: +SKIP
/// array([ 0.3 ,  0.3 , -0.42,  0.  ])
#[pyclass(module = "pmc._pmc", name = "Robot", frozen)]
#[derive(Clone, Debug)]
pub struct Robot {
    /// All parameters, as read (later binding modules build their models from these).
    pub(crate) params: PmcParams,
    /// The kinematic model built from `params`.
    pub(crate) kin: Kinematics,
}

impl Robot {
    /// Wrap a validated parameter set.
    pub fn from_params(params: PmcParams) -> Self {
        let kin = Kinematics::new(&params);
        Robot { params, kin }
    }

    /// The parameters.
    pub fn params(&self) -> &PmcParams {
        &self.params
    }

    /// The kinematic model.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }
}

#[pymethods]
impl Robot {
    /// The default robot (``robots/pmc.toml``, compiled into the library).
    ///
    /// Returns
    /// -------
    /// Robot
    #[new]
    fn py_new() -> Self {
        Robot::from_params(PmcParams::default())
    }

    /// Read a robot from a TOML file.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     TOML file in the format of ``robots/pmc.toml``.
    ///
    /// Returns
    /// -------
    /// Robot
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The file cannot be read, does not parse, has an unknown or missing key, or a value out
    ///     of range; the message names the file, the key and the value.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        Ok(Robot::from_params(
            PmcParams::from_toml_file(&path).or_value_error()?,
        ))
    }

    /// Read a robot from TOML text.
    ///
    /// Parameters
    /// ----------
    /// text : str
    ///     TOML in the format of ``robots/pmc.toml``.
    ///
    /// Returns
    /// -------
    /// Robot
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The text does not parse, has an unknown or missing key, or a value out of range.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Ok(Robot::from_params(
            PmcParams::from_toml_str(text).or_value_error()?,
        ))
    }

    /// Write the robot's parameters to a TOML file, whole or not at all (a temporary file
    /// beside the target, then renamed over it).
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     Target file; it is replaced if it exists.
    ///
    /// Raises
    /// ------
    /// FileAccessError
    ///     The file cannot be written (the message names it); the target is then untouched.
    fn to_toml(&self, path: PathBuf) -> PyResult<()> {
        pmc_kin::io::write_atomic(&path, self.params.to_toml_string().as_bytes())
            .map_err(|e| pmc_cli::CliError::io(&path, e))
            .or_value_error()
    }

    /// The robot's parameters as TOML text (lossless: ``Robot.from_toml_str(robot.to_toml_str())``
    /// has the same values).
    ///
    /// Returns
    /// -------
    /// str
    fn to_toml_str(&self) -> String {
        self.params.to_toml_string()
    }

    /// Pickle through the parameters' TOML (lossless).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("from_toml_str")?;
        Ok((ctor, (slf.get().to_toml_str(),)))
    }

    /// str: Free-form name of the robot.
    #[getter]
    fn name(&self) -> String {
        self.params.name.clone()
    }

    /// float: Arm length ``r`` (m).
    #[getter]
    fn r(&self) -> f64 {
        self.params.geometry.r
    }

    /// float: Forearm length ``l`` (m).
    #[getter]
    fn l(&self) -> f64 {
        self.params.geometry.l
    }

    /// float: Lead ``p`` of the C-drive screws (m per revolution; the screws are ``+p`` and ``-p``).
    #[getter]
    fn p(&self) -> f64 {
        self.params.geometry.p
    }

    /// float: Lead ``q`` of the peppermill screws (m per revolution; ``+q`` and ``-q``).
    #[getter]
    fn q(&self) -> f64 {
        self.params.geometry.q
    }

    /// float: Gear reduction ``G`` from the nuts to the arm (dimensionless).
    #[getter]
    fn gear_ratio(&self) -> f64 {
        self.params.geometry.gear_ratio
    }

    /// float: Peak (instantaneous maximum) motor torque (N m).
    #[getter]
    fn motor_peak_torque(&self) -> f64 {
        self.params.motor.peak_torque
    }

    /// float: Continuous (rated) motor torque (N m).
    #[getter]
    fn motor_rated_torque(&self) -> f64 {
        self.params.motor.rated_torque
    }

    /// float: Maximum motor speed (rad/s).
    #[getter]
    fn motor_max_speed(&self) -> f64 {
        self.params.motor.max_speed
    }

    /// Inverse kinematics, eq. (3): motor angles at poses.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (4,) or (N, 4)
    ///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4,) or (N, 4)
    ///     Motor angles ``[psi_1L, psi_1R, psi_2L, psi_2R]`` (rad), batched like ``x``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Wrong shape or dtype; a non-finite pose; a pose out of reach or at a singularity (the
    ///     message names the limb and, for a batch, the row ``x[k]``).
    fn inverse_kinematics<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(x, "x")?;
        let psi = rows.try_map("x", |x| self.kin.inverse(x))?;
        Ok(rows_to_py(py, &psi, rows.single)?.into_any())
    }

    /// Forward kinematics in closed form: poses with given motor angles, in the robot's assembly
    /// mode (of two candidate collar heights, the one below the elbow when both are of that mode).
    ///
    /// Parameters
    /// ----------
    /// psi : array_like, shape (4,) or (N, 4)
    ///     Motor angles ``[psi_1L, psi_1R, psi_2L, psi_2R]`` (rad).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4,) or (N, 4)
    ///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad), batched like ``psi``.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     Wrong shape or dtype; non-finite angles; angles no pose of the assembly mode has.
    fn forward_kinematics<'py>(
        &self,
        py: Python<'py>,
        psi: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(psi, "psi")?;
        let x = rows.try_map("psi", |psi| self.kin.forward(psi).map(|c| c.pose))?;
        Ok(rows_to_py(py, &x, rows.single)?.into_any())
    }

    /// The Jacobian ``J = d psi / d x``, so that ``psi_dot = J @ x_dot``.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (4,) or (N, 4)
    ///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (4, 4) or (N, 4, 4)
    ///     ``J[i, j] = d psi_i / d x_j``: rad/m in the first three columns, rad/rad in the last.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`inverse_kinematics`.
    fn jacobian<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(x, "x")?;
        let j = rows.try_map("x", |x| {
            self.kin.configuration(x).map(|c| self.kin.jacobian(&c))
        })?;
        Ok(matrices_to_py(py, &j, rows.single)?.into_any())
    }

    /// The 2-norm condition number of the Jacobian (pose in m and rad); it grows without bound
    /// towards a singularity.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (4,) or (N, 4)
    ///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad).
    ///
    /// Returns
    /// -------
    /// float or numpy.ndarray, shape (N,)
    ///     Condition number (dimensionless, >= 1); a float for one pose.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`inverse_kinematics`.
    fn condition_number<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(x, "x")?;
        let c = rows.try_map("x", |x| {
            self.kin
                .configuration(x)
                .map(|c| self.kin.condition_number(&c))
        })?;
        scalars_to_py(py, c, rows.single)
    }

    /// The world pose of every body frame at gripper poses ``x``: the frames of the MCAP trace's
    /// ``/tf`` channel (:data:`pmc.FRAME_NAMES`, each with its parent), here all in the world
    /// frame. Screw frames sit on their drive axis (``x`` for drive 1, ``y`` for drive 2) and
    /// turn about it by their motor angle; arm and forearm frames sit at their proximal joint
    /// with the link along their second axis (lengths ``r`` and ``l``); the collar frames at
    /// the forearms' ends; the peppermill and gripper frames at the collar of limb 1, turning
    /// with ``phi``.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (4,) or (N, 4)
    ///     Poses ``[x_c, y_c, z_c, phi]`` (m, m, m, rad).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (15, 4, 4) or (N, 15, 4, 4)
    ///     Homogeneous transforms world <- frame (rotation, translation in m), in the order of
    ///     :data:`pmc.FRAME_NAMES`.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`inverse_kinematics`.
    fn body_frames<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rows = Rows::<4>::extract(x, "x")?;
        let bodies = pmc_dyn::BodySet::new(&self.params);
        let frames = rows.try_map("x", |x| self.kin.configuration(x))?;
        let n = pmc_cli::foxglove::FRAMES.len();
        let mut data = Vec::with_capacity(frames.len() * n * 16);
        for cfg in &frames {
            for f in pmc_cli::foxglove::world_frames(&bodies, cfg) {
                let h = f.rotation.to_homogeneous().append_translation(&f.origin);
                data.extend(h.transpose().iter().copied());
            }
        }
        let shape: &[usize] = if rows.single {
            &[n, 4, 4]
        } else {
            &[frames.len(), n, 4, 4]
        };
        Ok(crate::convert::array_from_shape(py, shape, data)?.into_any())
    }

    /// The motor-space trajectory of a Cartesian trajectory: inverse kinematics and the exact
    /// velocity and acceleration maps at every sample.
    ///
    /// Parameters
    /// ----------
    /// trajectory : CartesianTrajectory
    ///     Poses with their rates and accelerations.
    ///
    /// Returns
    /// -------
    /// JointTrajectory
    ///     Same sample times; motor angles (rad), speeds (rad/s) and accelerations (rad/s^2).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     A sample is out of reach or singular (the message names the sample and its time).
    fn joint_trajectory(
        &self,
        trajectory: PyRef<'_, CartesianTrajectory>,
    ) -> PyResult<JointTrajectory> {
        Ok(JointTrajectory::from(
            trajectory.inner.to_joint(&self.kin).or_value_error()?,
        ))
    }

    fn __repr__(&self) -> String {
        let g = &self.params.geometry;
        format!(
            "Robot(name={:?}, r={} m, l={} m, p={} m, q={} m, gear_ratio={})",
            self.params.name, g.r, g.l, g.p, g.q, g.gear_ratio
        )
    }
}
