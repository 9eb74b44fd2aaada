//! Velocity scheduling (calls into `pmc-kin::timescale` and `pmc-ctrl::schedule`):
//! `pmc.TimeScaling`, `pmc.table1_regions`, the peak finders `pmc.find_peaks`,
//! `pmc.peak_width_at`, `pmc.critical_points`, `pmc.Schedule` and the methods
//! `Robot.schedule` and `Robot.max_frequency`.

use numpy::ndarray::ArrayD;
use numpy::prelude::*;
use numpy::{PyArray1, PyArrayDyn, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use pmc_ctrl::schedule::peaks;
use pmc_ctrl::schedule::smooth::SmoothSettings;
use pmc_ctrl::schedule::{self as sched, CriticalPoint, ScheduleSettings};
use pmc_kin::timescale::{self, GaussianRegion};
use pmc_kin::AdeptCycle;

use pmc_cli::pipeline::MAX_FREQUENCY_TOL;
use pmc_cli::scenario::{DEFAULT_F_MAX, DEFAULT_SAMPLES};

use crate::convert::{
    extract_vector, float_array, from_state, interruptible, keys_of, py_data, result_from,
    rows_property, settings_from_json, shape_str, state_of, to_result, to_results, value_error,
    vector_property, IntArg, OrInvalid, OrValueError,
};
use crate::dynamics::{dynamics, positive, sample_count};
use crate::robot::Robot;
use crate::trajectory::{CartesianTrajectory, JointTrajectory};
use pmc_cli::conditioning::{scan, DEFAULT_MAX_CONDITION};

/// Regions as a list of `(t_i, a_i, b_i)` tuples.
fn regions_to_py<'py>(py: Python<'py>, regions: &[GaussianRegion]) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, regions.iter().map(|r| (r.t_i, r.a_i, r.b_i)))
}

/// Regions from a sequence of `(t_i, a_i, b_i)` (or an array of shape (K, 3)).
fn regions_from_py(obj: &Bound<'_, PyAny>) -> PyResult<Vec<GaussianRegion>> {
    let arr = float_array(obj, "regions", "(K, 3) of (t_i, A_i, B_i)")?;
    let ro = arr.try_readonly().or_invalid()?;
    let view = ro.as_array();
    match view.shape() {
        [0] => Ok(Vec::new()),
        [_, 3] => {
            let v: Vec<f64> = view.iter().copied().collect();
            Ok(v.chunks_exact(3)
                .map(|c| GaussianRegion {
                    t_i: c[0],
                    a_i: c[1],
                    b_i: c[2],
                })
                .collect())
        }
        s => Err(value_error(format!(
            "regions: expected shape (K, 3) of (t_i, A_i, B_i), got {}",
            shape_str(s)
        ))),
    }
}

/// Apply `f` elementwise to a float (returns a float) or an array-like of any shape (returns an
/// array of that shape). Non-finite inputs are refused.
fn elementwise<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    f: impl Fn(f64) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    let finite = |v: f64, at: String| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(value_error(format!("{what}{at} = {v} is not finite")))
        }
    };
    if obj.cast::<PyUntypedArray>().is_err() {
        if let Ok(v) = obj.extract::<f64>() {
            return Ok(f(finite(v, String::new())?).into_pyobject(py)?.into_any());
        }
    }
    let arr = float_array(obj, what, "() or any shape")?;
    let ro = arr.try_readonly().or_invalid()?;
    let view = ro.as_array();
    if let Some((k, v)) = view.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(value_error(format!(
            "{what} is not finite at flat index {k}: {v}"
        )));
    }
    let out: ArrayD<f64> = view.mapv(f);
    if out.ndim() == 0 {
        return Ok(out
            .into_iter()
            .next()
            .unwrap_or(f64::NAN)
            .into_pyobject(py)?
            .into_any());
    }
    Ok(PyArrayDyn::from_owned_array(py, out).into_any())
}

/// The normalised time-step scaling function ``C_t`` of eq. (1-2) over one cycle ``[0, T]``.
///
/// ``c(t) = 1 + sum_i A_i exp(-3 (t - t_i)^2 / B_i^2)``, normalised so that its integral over the
/// cycle is ``T``: ``C_t = c T / int_0^T c`` (closed form through erf). With ``periodic=True``
/// each Gaussian is wrapped around the cycle, so ``C_t`` is periodic and smooth across the wrap;
/// ``periodic=False`` is eq. (1) literally.
///
/// Parameters
/// ----------
/// period : float
///     Cycle time ``T`` (s).
/// regions : sequence of (t_i, a_i, b_i)
///     Centre ``t_i`` (s, in ``[0, T]``), magnitude ``A_i`` (-, negative to hasten) and half-width
///     ``B_i`` (s; the region spans about ``2 B_i`` at the 5 % level) of each region.
/// periodic : bool, default True
///     Wrap the Gaussians around the cycle.
///
/// Raises
/// ------
/// ValueError
///     A non-positive period or width, a centre outside the cycle, a non-finite magnitude, or a
///     ``C_t`` that is not positive somewhere (time would run backwards; the message names the
///     time and the region).
///
/// Examples
/// --------
/// >>> import pmc
/// >>> s = pmc.TimeScaling(1.0, pmc.table1_regions(1.0))
/// >>> round(s.new_time(1.0), 12)
/// 1.0
#[pyclass(module = "pmc._pmc", name = "TimeScaling", frozen)]
#[derive(Clone, Debug)]
pub struct TimeScaling {
    inner: timescale::TimeScaling,
}

#[pymethods]
impl TimeScaling {
    #[new]
    #[pyo3(signature = (period, regions, periodic = true))]
    fn py_new(period: f64, regions: &Bound<'_, PyAny>, periodic: bool) -> PyResult<Self> {
        let regions = regions_from_py(regions)?;
        Ok(TimeScaling {
            inner: timescale::TimeScaling::new(period, regions, periodic).or_value_error()?,
        })
    }

    /// ``C_t(t) = dt'/dt`` (-), eq. (2).
    ///
    /// Parameters
    /// ----------
    /// t : float or array_like
    ///     Original times (s), any shape.
    ///
    /// Returns
    /// -------
    /// float or numpy.ndarray
    ///     ``C_t`` at ``t``, shaped like ``t``.
    fn c_t<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        elementwise(t, "t", |t| self.inner.c_t(t))
    }

    /// ``dC_t/dt`` (1/s).
    ///
    /// Parameters
    /// ----------
    /// t : float or array_like
    ///     Original times (s), any shape.
    ///
    /// Returns
    /// -------
    /// float or numpy.ndarray
    ///     Shaped like ``t``.
    fn c_t_dot<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        elementwise(t, "t", |t| self.inner.c_t_dot(t))
    }

    /// The new clock ``t'(t) = int_0^t C_t`` (s), in closed form; ``t'(T) = T``.
    ///
    /// Parameters
    /// ----------
    /// t : float or array_like
    ///     Original times (s), any shape.
    ///
    /// Returns
    /// -------
    /// float or numpy.ndarray
    ///     New times (s), shaped like ``t``.
    fn new_time<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        elementwise(t, "t", |t| self.inner.new_time(t))
    }

    /// float: The normalisation factor ``T / int_0^T c`` of eq. (2) (-).
    #[getter]
    fn normalisation(&self) -> f64 {
        self.inner.normalisation()
    }

    /// float: Cycle time ``T`` (s).
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    /// bool: Whether the Gaussians wrap around the cycle.
    #[getter]
    fn periodic(&self) -> bool {
        self.inner.periodic()
    }

    /// list of (float, float, float): The regions ``(t_i, A_i, B_i)`` (s, -, s).
    #[getter]
    fn regions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        regions_to_py(py, self.inner.regions())
    }

    /// Retime a trajectory spanning exactly ``[0, T]``: the same poses at the new times
    /// ``t'(t_k)``, rates and accelerations by the exact chain rule
    /// (``x_dot / C_t``, ``x_ddot / C_t^2 - x_dot C_t_dot / C_t^3``).
    ///
    /// Parameters
    /// ----------
    /// trajectory : CartesianTrajectory
    ///     Starts at 0 and ends at ``T``.
    ///
    /// Returns
    /// -------
    /// CartesianTrajectory
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The trajectory does not span ``[0, T]``.
    fn retime(&self, trajectory: PyRef<'_, CartesianTrajectory>) -> PyResult<CartesianTrajectory> {
        Ok(self
            .inner
            .retime(trajectory.inner())
            .or_value_error()?
            .into())
    }

    /// The paper's discrete variant: each time step multiplied by ``C_t`` at its midpoint and the
    /// steps rescaled to add up to ``T``; rates and accelerations by finite differences.
    ///
    /// Parameters
    /// ----------
    /// trajectory : CartesianTrajectory
    ///     Starts at 0 and ends at ``T``.
    ///
    /// Returns
    /// -------
    /// CartesianTrajectory
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     The trajectory does not span ``[0, T]``.
    fn retime_discrete(
        &self,
        trajectory: PyRef<'_, CartesianTrajectory>,
    ) -> PyResult<CartesianTrajectory> {
        Ok(self
            .inner
            .retime_discrete(trajectory.inner())
            .or_value_error()?
            .into())
    }

    fn __repr__(&self) -> String {
        format!(
            "TimeScaling(period={} s, {} regions, periodic={})",
            self.inner.period(),
            self.inner.regions().len(),
            self.inner.periodic()
        )
    }
}

/// The regions of the paper's Table 1 for a cycle time ``T``.
///
/// Parameters
/// ----------
/// period : float
///     Cycle time ``T`` (s); centres and widths are Table 1's fractions of it.
///
/// Returns
/// -------
/// list of (float, float, float)
///     ``(t_i, A_i, B_i)`` (s, -, s): ``(0.15 T, 0.5, 0.15 T)``, ``(0.31 T, 0.3, 0.12 T)``,
///     ``(0.69 T, 0.3, 0.12 T)``, ``(0.85 T, 0.5, 0.15 T)``.
#[pyfunction]
pub fn table1_regions(py: Python<'_>, period: f64) -> PyResult<Bound<'_, PyList>> {
    regions_to_py(py, &timescale::table1_regions(positive("period", period)?))
}

/// A finite 1-D curve.
fn curve(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let x = extract_vector(obj, what)?;
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!("{what}[{k}] = {} is not finite", x[k])));
    }
    Ok(x)
}

/// Peaks of a sampled curve, with the semantics of ``scipy.signal.find_peaks`` (no conditions)
/// and ``scipy.signal.peak_prominences`` (no window).
///
/// Parameters
/// ----------
/// x : array_like, shape (N,)
///     The curve (finite).
///
/// Returns
/// -------
/// dict
///     ``peaks`` (int array, sample indices; the middle of a flat top, rounded down),
///     ``prominences`` (float array), ``left_bases`` and ``right_bases`` (int arrays).
///
/// Raises
/// ------
/// ValueError
///     ``x`` is not 1-D or has a non-finite value.
#[pyfunction]
pub fn find_peaks<'py>(py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let x = curve(x, "x")?;
    let p = peaks::find_peaks(&x);
    let ints = |f: fn(&peaks::Peak) -> usize| {
        PyArray1::from_vec(py, p.iter().map(|p| f(p) as i64).collect())
    };
    let d = PyDict::new(py);
    d.set_item("peaks", ints(|p| p.index))?;
    d.set_item(
        "prominences",
        PyArray1::from_vec(py, p.iter().map(|p| p.prominence).collect()),
    )?;
    d.set_item("left_bases", ints(|p| p.left_base))?;
    d.set_item("right_bases", ints(|p| p.right_base))?;
    Ok(d)
}

/// Width of a peak at an absolute level, searching no further than the peak's bases from
/// :func:`find_peaks` (``scipy.signal.peak_widths`` with ``rel_height = (x[peak] - level) /
/// prominence``).
///
/// Parameters
/// ----------
/// x : array_like, shape (N,)
///     The curve (finite).
/// peak : int
///     Index of a peak of ``x`` (one of ``find_peaks(x)["peaks"]``).
/// level : float
///     Absolute level, at most ``x[peak]``.
///
/// Returns
/// -------
/// tuple of float
///     ``(left_ip, right_ip)``: fractional sample indices where ``x`` crosses ``level``, linearly
///     interpolated (or the bases, if it stays above ``level`` down to them).
///
/// Raises
/// ------
/// ValueError
///     ``peak`` is not a peak of ``x``, ``level`` is above it or not finite.
#[pyfunction]
pub fn peak_width_at(x: &Bound<'_, PyAny>, peak: IntArg, level: f64) -> PyResult<(f64, f64)> {
    let x = curve(x, "x")?;
    let peak = peak.within("peak", 0..=x.len().saturating_sub(1))?;
    let found = peaks::find_peaks(&x);
    let Some(p) = found.iter().find(|p| p.index == peak) else {
        let list: Vec<usize> = found.iter().map(|p| p.index).collect();
        return Err(value_error(format!(
            "peak = {peak} is not a peak of x (find_peaks gives {list:?})"
        )));
    };
    if !(level.is_finite() && level <= p.height) {
        return Err(value_error(format!(
            "level = {level} must be finite and at most x[peak] = {}",
            p.height
        )));
    }
    Ok(peaks::width_at(&x, p, level))
}

/// A critical point as a `pmc.CriticalPoint`.
fn critical_point<'py>(py: Python<'py>, c: &CriticalPoint) -> PyResult<Bound<'py, PyAny>> {
    let d = PyDict::new(py);
    d.set_item("t", c.t)?;
    d.set_item(
        "motor",
        format!("psi_{}", pmc_dyn::MOTOR_IDS[c.motor.min(3)]),
    )?;
    d.set_item("height", c.height)?;
    d.set_item("rms", c.rms)?;
    d.set_item("prominence", c.prominence)?;
    d.set_item("span", PyTuple::new(py, c.span)?)?;
    result_from(py, "CriticalPoint", d.into_any())
}

fn critical_list<'py>(py: Python<'py>, points: &[CriticalPoint]) -> PyResult<Bound<'py, PyList>> {
    PyList::new(
        py,
        points
            .iter()
            .map(|c| critical_point(py, c))
            .collect::<PyResult<Vec<_>>>()?,
    )
}

/// The critical points of four per-motor curves: prominent peaks (prominence at least
/// ``min_prominence`` times the peak-to-peak range of their curve), higher than the motor's RMS
/// and at least ``fraction`` of the highest such peak over all motors, with their widths at the
/// RMS level; peaks of different motors that coincide are merged into the highest (the rule of
/// ``auto``). :func:`find_peaks` gives every peak, as scipy does; the prominence floor is what
/// keeps noise (a local maximum every few samples of a finely sampled curve) out.
///
/// Parameters
/// ----------
/// t : array_like, shape (N,)
///     Sample times (s), strictly increasing.
/// curves : array_like, shape (4, N)
///     Per-motor curves (e.g. ``abs(torque).T``), finite.
/// fraction : float, default 0.8
///     Keep peaks of at least this fraction of the highest peak, in [0, 1].
/// min_prominence : float, default 0.01
///     Keep peaks whose prominence is at least this fraction of the peak-to-peak range of their
///     curve, in [0, 1] (0 keeps every peak).
///
/// Returns
/// -------
/// list of CriticalPoint
///     In time order: ``t`` (s), ``motor`` (0-3), ``height``, ``rms``, ``prominence`` (the curve's
///     unit), ``span`` (``(left, right)``, s: where the peak crosses the RMS level); see
///     :class:`pmc.CriticalPoint`.
///
/// Raises
/// ------
/// ValueError
///     Wrong shapes, non-finite values, times not strictly increasing, ``fraction`` or
///     ``min_prominence`` outside [0, 1].
#[pyfunction]
#[pyo3(
    signature = (t, curves, fraction = 0.8, min_prominence = sched::DEFAULT_MIN_PROMINENCE),
    text_signature = "(t, curves, fraction=0.8, min_prominence=0.01)"
)]
pub fn critical_points<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    curves: &Bound<'py, PyAny>,
    fraction: f64,
    min_prominence: f64,
) -> PyResult<Bound<'py, PyList>> {
    let t = curve(t, "t")?;
    if t.len() < 2 || t.windows(2).any(|w| w[1] <= w[0]) {
        return Err(value_error(format!(
            "t: expected at least 2 strictly increasing times, got {} samples",
            t.len()
        )));
    }
    let arr = float_array(curves, "curves", "(4, N)")?;
    let ro = arr.try_readonly().or_invalid()?;
    let view = ro.as_array();
    let n = t.len();
    if view.shape() != [4, n] {
        return Err(value_error(format!(
            "curves: expected shape (4, {n}) (N from t), got {}",
            shape_str(view.shape())
        )));
    }
    let values: Vec<f64> = view.iter().copied().collect();
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "curves[{}, {}] = {} is not finite",
            k / n,
            k % n,
            values[k]
        )));
    }
    if !(0.0..=1.0).contains(&fraction) {
        return Err(value_error(format!(
            "fraction = {fraction} must be in [0, 1]"
        )));
    }
    if !(0.0..=1.0).contains(&min_prominence) {
        return Err(value_error(format!(
            "min_prominence = {min_prominence} must be in [0, 1]"
        )));
    }
    let c: [Vec<f64>; 4] = std::array::from_fn(|m| values[m * n..(m + 1) * n].to_vec());
    critical_list(
        py,
        &sched::critical_points(&t, &c, fraction, min_prominence),
    )
}

/// The arguments of a frequency search, checked: the settings, samples a trial, `f_max`, `tol`.
fn search_args(
    method: &str,
    settings: Option<&Bound<'_, PyDict>>,
    samples: &IntArg,
    (f_max, tol): (f64, f64),
) -> PyResult<(ScheduleSettings, usize, f64, f64)> {
    let s = settings_from(method, settings)?;
    let n = sample_count(samples)?;
    Ok((
        s,
        n,
        crate::dynamics::f_max_arg(f_max)?,
        positive("tol", tol)?,
    ))
}

/// The scheduler's settings from ``method`` and keyword arguments with the keys of the scenario's
/// ``[schedule]`` table (``ScheduleSettings`` through serde: its defaults, its checks). The keys
/// of ``[schedule.smooth]`` may be given flat too (``knots=400``) or as ``smooth={...}``;
/// ``table1`` also takes the region objects of :func:`table1_regions`.
fn settings_from(method: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<ScheduleSettings> {
    let mut table = serde_json::Map::new();
    let mut smooth = serde_json::Map::new();
    let own = keys_of::<ScheduleSettings>();
    let smooth_keys = keys_of::<SmoothSettings>();
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let v = if key == "table1" && !value.is_none() {
                let r = regions_from_py(&value)?;
                serde_json::json!(r.iter().map(|r| [r.t_i, r.a_i, r.b_i]).collect::<Vec<_>>())
            } else {
                py_data(&value, &key)?
            };
            match v {
                serde_json::Value::Object(m) if key == "smooth" => smooth.extend(m),
                v if !own.contains(&key) && smooth_keys.contains(&key) => {
                    smooth.insert(key, v);
                }
                v => {
                    table.insert(key, v);
                }
            }
        }
    }
    table.insert("method".into(), method.into());
    if !smooth.is_empty() {
        table.insert("smooth".into(), smooth.into());
    }
    let settings: ScheduleSettings = settings_from_json("schedule settings", table.into())?;
    // A setting the method does not use is an error (the library's one check, as the CLI's).
    settings.check_used().or_value_error()?;
    Ok(settings)
}

/// The result of :meth:`Robot.schedule`: the trajectory before and after velocity scheduling at
/// the same cycle time, with its motor accelerations, torques and effort.
///
/// Every array is the motion as run: uniform in time at the ``sample_rate`` setting (default
/// 10 kHz, the controller's), exact at every sample; ``*_before`` and ``*_after`` are at the same
/// instants (``t_before == t_after``). Per-motor arrays have shape (N, 4) in the order 1L, 1R,
/// 2L, 2R. :meth:`at` evaluates the scheduled motion at any time, :meth:`resample` at any rate.
#[pyclass(module = "pmc._pmc", name = "Schedule", frozen)]
#[derive(Clone, Debug)]
pub struct Schedule {
    inner: sched::Schedule,
}

impl From<sched::Schedule> for Schedule {
    fn from(inner: sched::Schedule) -> Self {
        Schedule { inner }
    }
}

impl Schedule {
    /// The library's schedule.
    pub fn inner(&self) -> &sched::Schedule {
        &self.inner
    }
}

#[pymethods]
impl Schedule {
    /// Rebuild from :meth:`__reduce__`'s state (pickling).
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Schedule {
            inner: from_state("Schedule", state, crate::state::check_schedule)?,
        })
    }

    /// Pickle through serde (exact).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("_from_state")?;
        Ok((ctor, (state_of(&slf.get().inner)?,)))
    }

    /// str: The method (``none``, ``table1``, ``auto``, ``optimized`` or ``optimal``).
    #[getter]
    fn method(&self) -> String {
        self.inner.method.to_string()
    }

    /// list of (float, float, float): The Gaussian regions ``(t_i, A_i, B_i)`` (s, -, s); empty
    /// for ``none`` and ``optimal``.
    #[getter]
    fn regions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        regions_to_py(py, &self.inner.regions)
    }

    /// numpy.ndarray, shape (N,): ``C_t = dt/dtau`` at every sample (-): above 1 where the
    /// motion is slowed.
    #[getter]
    fn c_t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.c_t)
    }

    /// numpy.ndarray, shape (N,): The original time ``tau`` of every sample (s).
    #[getter]
    fn t_original<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.t_original)
    }

    /// Pose, pose rate and pose acceleration of the scheduled motion at time ``t`` (s), exact.
    ///
    /// Returns
    /// -------
    /// tuple of numpy.ndarray
    ///     ``(x, xd, xdd)``, each shape (4,): ``[x, y, z, phi]`` (m, rad) and its rates.
    fn at<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyTuple>> {
        use pmc_kin::Motion;
        if !t.is_finite() {
            return Err(value_error(format!(
                "t = {t}: must be finite (s; the motion is periodic, any finite time is on it)"
            )));
        }
        let (x, xd, xdd) = self
            .inner
            .motion()
            .state_at(t, &mut pmc_kin::Hint::default());
        let v = |p: pmc_kin::Pose| PyArray1::from_slice(py, p.as_slice());
        PyTuple::new(py, [v(x), v(xd), v(xdd)])
    }

    /// The scheduled motion sampled uniformly at ``rate`` Hz over the cycle, exact at every
    /// sample (for a simulator or drive running at that rate).
    fn resample(&self, rate: f64) -> PyResult<CartesianTrajectory> {
        pmc_kin::motion::resample(&self.inner.motion(), rate)
            .map(Into::into)
            .map_err(value_error)
    }

    /// numpy.ndarray, shape (N,): Sample times before scheduling (s); the same instants as
    /// ``t_after``.
    #[getter]
    fn t_before<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, self.inner.before.cartesian.t())
    }

    /// numpy.ndarray, shape (N,): Sample times after scheduling (s): uniform at the sample rate.
    #[getter]
    fn t_after<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, self.inner.after.cartesian.t())
    }

    /// numpy.ndarray, shape (N, 4): Motor torques before scheduling (N m).
    #[getter]
    fn torque_before<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.before.torque)
    }

    /// numpy.ndarray, shape (N, 4): Motor torques after scheduling (N m), at ``t_after``.
    #[getter]
    fn torque_after<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, &self.inner.after.torque)
    }

    /// numpy.ndarray, shape (N, 4): Motor accelerations before scheduling (rad/s^2).
    #[getter]
    fn psi_dd_before<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.before.joint.psi_dd())
    }

    /// numpy.ndarray, shape (N, 4): Motor accelerations after scheduling (rad/s^2), at ``t_after``.
    #[getter]
    fn psi_dd_after<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        rows_property(py, self.inner.after.joint.psi_dd())
    }

    /// CartesianTrajectory: The retimed trajectory (same poses, new times).
    #[getter]
    fn trajectory(&self) -> CartesianTrajectory {
        self.inner.after.cartesian.clone().into()
    }

    /// JointTrajectory: The retimed motor trajectory.
    #[getter]
    fn joint_trajectory(&self) -> JointTrajectory {
        self.inner.after.joint.clone().into()
    }

    /// Effort: Effort before scheduling (:class:`pmc.Effort`), with the serde keys of the library's ``Effort``:
    /// ``peak_torque``, ``rms_torque`` (N m), ``peak_acceleration``, ``rms_acceleration``
    /// (rad/s^2), ``peak_speed`` (rad/s), ``peak_jerk`` (rad/s^3), ``peak_torque_rate``
    /// (N m/s), lists of 4 (per motor); ``peak_torque_ratio``, ``speed_ratio`` (floats, worst
    /// motor over its rating).
    #[getter]
    fn effort_before<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_result(py, "Effort", &self.inner.before.effort)
    }

    /// Effort: Effort after scheduling, as :attr:`effort_before`.
    #[getter]
    fn effort_after<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_result(py, "Effort", &self.inner.after.effort)
    }

    /// float: Cycle time before (s).
    #[getter]
    fn cycle_time(&self) -> f64 {
        self.inner.cycle_time()
    }

    /// float: Cycle time after (s); equal to :attr:`cycle_time`.
    #[getter]
    fn scheduled_cycle_time(&self) -> f64 {
        self.inner.scheduled_cycle_time()
    }

    /// float or None: Relative cut of the worst motor's peak torque, ``1 - after / before``;
    /// None when the peak before is zero (nothing to cut), as ``null`` in the CLI's JSON.
    #[getter]
    fn peak_torque_reduction(&self) -> Option<f64> {
        self.inner.peak_torque_reduction()
    }

    /// float or None: Relative cut of the worst motor's peak acceleration; None for a
    /// motionless cycle (zero over zero).
    #[getter]
    fn peak_acceleration_reduction(&self) -> Option<f64> {
        self.inner.peak_acceleration_reduction()
    }

    /// str or None: Why :attr:`peak_torque_reduction` is None (``"nothing to cut: ..."``, the
    /// ``peak_torque_reduction_note`` of the CLI's JSON); None where there is a cut.
    #[getter]
    fn peak_torque_reduction_note(&self) -> Option<&'static str> {
        let e = (&self.inner.before.effort, &self.inner.after.effort);
        sched::cut_note(&e.0.peak_torque, &e.1.peak_torque)
    }

    /// str or None: Why :attr:`peak_acceleration_reduction` is None (a motionless cycle:
    /// ``"nothing to cut: ..."``); None where there is a cut.
    #[getter]
    fn peak_acceleration_reduction_note(&self) -> Option<&'static str> {
        let e = (&self.inner.before.effort, &self.inner.after.effort);
        sched::cut_note(&e.0.peak_acceleration, &e.1.peak_acceleration)
    }

    /// float or None: For ``optimal``, the optimal torque bound ``lambda*`` on its grid, as a
    /// fraction of the motors' peak torque (a grid figure: its motion as run reaches
    /// ``effort_after["peak_torque_ratio"]``, within 0.2 % of it).
    #[getter]
    fn optimal_bound(&self) -> Option<f64> {
        self.inner.optimal_bound
    }

    /// list of RateBound: For ``smooth``, each rate bound against the motion's peak rate as run
    /// (:class:`pmc.RateBound`): ``bound`` (``"torque_rate"`` in N m/s or ``"jerk"`` in
    /// rad/s^3), ``limit``, ``as_run``, ``ratio`` (-) and ``met`` (False where the re-timing could
    /// not keep it, e.g. on a coarse path); empty for the other methods and without a bound.
    #[getter]
    fn rate_bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_results(py, "RateBound", &self.inner.rate_bounds)
    }

    /// list of CriticalPoint: The critical points of the original trajectory (see :func:`critical_points`).
    #[getter]
    fn critical_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        critical_list(py, &self.inner.critical_points)
    }

    fn __repr__(&self) -> String {
        format!(
            "Schedule(method={}, {} regions, peak torque cut {} %, cycle time {} s)",
            self.inner.method,
            self.inner.regions.len(),
            self.peak_torque_reduction()
                .map_or("n/a".to_string(), |c| format!("{:.1}", 100.0 * c)),
            self.inner.scheduled_cycle_time()
        )
    }
}

#[pymethods]
impl Robot {
    /// Velocity scheduling at fixed cycle time: keep the path and the cycle time, move time along
    /// the path so that the motors' torque peaks drop (the command line's ``[schedule]``).
    ///
    /// Parameters
    /// ----------
    /// cycle : CartesianTrajectory
    ///     The trajectory, spanning ``[0, T]``: a cycle run over and over if it closes (its last
    ///     sample's pose, rate and acceleration its first's: a re-timing may move through its
    ///     ends), else a move at rest at both ends; one that moves at an end and does not close
    ///     is an ``InvalidSettingError``.
    /// method : str, default "auto"
    ///     ``none``; ``table1`` (the paper's Table 1); ``auto`` (regions from the critical
    ///     points); ``optimized`` (the regions optimised by Nelder-Mead from ``auto``);
    ///     ``optimal`` (the lowest peak torque of any monotone re-timing, TOPP-RA on the samples);
    ///     ``smooth`` (the lowest peak torque of a C2 re-timing, torque rate bounded).
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors.
    /// max_condition : float, default 1e4
    ///     Largest condition number of the Jacobian ``d Psi / d x`` the cycle may reach (the
    ///     scenario's ``dynamics.max_condition``, checked as the command line checks it, with a
    ///     sign change of its determinant between samples: a singularity crossed).
    /// **settings
    ///     Any key of the scenario's ``[schedule]`` table, read by the same serde type
    ///     (``ScheduleSettings``) with the same defaults and checks: ``periodic``, ``signal``
    ///     (``"torque"`` or ``"acceleration"``), ``auto_gain``, ``auto_width``,
    ///     ``critical_fraction``, ``min_prominence`` (a critical point's prominence is at least
    ///     this fraction of its motor curve's peak-to-peak range), ``max_iterations``, ``bisection_iterations``, ``max_speedup``,
    ///     ``sample_rate`` (Hz, the as-run grid), ``table1`` (list of ``(t_i/T, A_i, B_i/T)`` or
    ///     the regions of :func:`table1_regions`); the ``[schedule.smooth]`` table as
    ///     ``smooth={...}`` or its keys flat: ``torque_rate_limit`` (N m/s),
    ///     ``relative_torque_rate_limit`` (when neither ``torque_rate_limit`` nor ``jerk_limit``
    ///     is set, the bound is this multiple of the unscheduled cycle's peak torque rate,
    ///     :data:`DEFAULT_RELATIVE_TORQUE_RATE`; None for no rate bound), ``jerk_limit``
    ///     (rad/s^3), ``knots``, ``collocation``, ``speed_limit``, ``rms_torque_limit`` (keep
    ///     every motor's RMS torque within its rated torque), ``objective``
    ///     (``"peak_torque"``, the default, or ``"rms_torque"``: the lowest RMS torque against
    ///     the rated torque, every motor within its peak torque). The defaults are the
    ///     scenario's (``pmc.Scenario.from_dict({...}).to_dict()["schedule"]`` lists them).
    ///
    /// Returns
    /// -------
    /// Schedule
    ///
    /// Raises
    /// ------
    /// InvalidSettingError
    ///     Unknown method or setting, a setting of the wrong type or out of range, a trajectory
    ///     not starting at 0, or moving at an end without closing.
    /// UnreachablePoseError
    ///     A sample out of reach.
    /// SingularPoseError
    ///     The cycle's condition number exceeds ``max_condition``, or it crosses a singularity.
    /// InfeasibleScheduleError
    ///     No feasible re-timing (e.g. a rate bound that cannot be met in the cycle time).
    #[pyo3(
        signature = (cycle, method = "auto", coulomb = false, max_condition = DEFAULT_MAX_CONDITION, **settings),
        text_signature = "($self, cycle, method='auto', coulomb=False, max_condition=10000.0, **settings)"
    )]
    fn schedule(
        &self,
        py: Python<'_>,
        cycle: PyRef<'_, CartesianTrajectory>,
        method: &str,
        coulomb: bool,
        max_condition: f64,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Schedule> {
        let s = settings_from(method, settings)?;
        let model = dynamics(self, coulomb);
        let motor = &self.params().motor;
        let traj = cycle.inner();
        interruptible(py, || scan(traj, self.kinematics(), max_condition))?;
        let inner = interruptible(py, || sched::schedule(&model, motor, traj, &s))?;
        Ok(Schedule { inner })
    }

    /// The highest Adept-cycle frequency at which the scheduled cycle keeps every motor within
    /// its peak torque and maximum speed (searched from the cycle's own frequency up to
    /// ``f_max``, to ``tol``), as the command line's ``max_frequency``.
    ///
    /// Parameters
    /// ----------
    /// method : str, default "none"
    ///     Scheduling method, as in :meth:`schedule`.
    /// samples : int, default 1001
    ///     Samples per trial cycle.
    /// f_max : float, default 20.0
    ///     Upper end of the search (Hz).
    /// tol : float, default 0.01
    ///     Tolerance of the bisection (Hz).
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors.
    /// **settings
    ///     Scheduler settings, as in :meth:`schedule`.
    ///
    /// Returns
    /// -------
    /// float or None
    ///     Frequency (Hz); ``f_max`` if never limited, None if limited even at ``f_max / 1024`` (at least 0.001 Hz).
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`schedule`; a non-positive ``f_max`` or ``tol``.
    #[pyo3(
        signature = (method = "none", samples = IntArg::from(DEFAULT_SAMPLES as i64), f_max = DEFAULT_F_MAX, tol = MAX_FREQUENCY_TOL, coulomb = false, **settings),
        text_signature = "($self, method='none', samples=1001, f_max=20.0, tol=0.01, coulomb=False, **settings)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn max_frequency(
        &self,
        py: Python<'_>,
        method: &str,
        samples: IntArg,
        f_max: f64,
        tol: f64,
        coulomb: bool,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Option<f64>> {
        let (s, n, f_max, tol) = search_args(method, settings, &samples, (f_max, tol))?;
        let model = dynamics(self, coulomb);
        let motor = &self.params().motor;
        interruptible(py, || {
            sched::max_frequency(&model, motor, &AdeptCycle::default(), n, &s, f_max, tol)
        })
    }

    /// The highest Adept-cycle frequency per limit of the cycle scheduled by ``method`` at every
    /// trial frequency, measured as run: within the peak torque, the maximum speed and the rated
    /// RMS torque (the thermal limit), and which limit binds, as the command line's
    /// ``max_frequency`` search reports them (``per limit``). With ``method="smooth"`` and
    /// ``objective="rms_torque"``, ``rms_torque_frequency`` is the highest continuous-duty rate.
    ///
    /// Parameters
    /// ----------
    /// method : str, default "none"
    ///     Scheduling method, as in :meth:`schedule`.
    /// samples : int, default 1001
    ///     Samples per trial cycle.
    /// f_max : float, default 20.0
    ///     Upper end of the search (Hz).
    /// tol : float, default 0.01
    ///     Tolerance of the bisection (Hz).
    /// coulomb : bool, default False
    ///     Include Coulomb friction at the motors.
    /// **settings
    ///     Scheduler settings, as in :meth:`schedule`.
    ///
    /// Returns
    /// -------
    /// FrequencyLimit
    ///     As :meth:`frequency_limit`: a trial at which the method's own bounds cannot hold
    ///     counts as over every limit.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     As for :meth:`schedule`; a non-positive ``f_max`` or ``tol``.
    #[pyo3(
        signature = (method = "none", samples = IntArg::from(DEFAULT_SAMPLES as i64), f_max = DEFAULT_F_MAX, tol = MAX_FREQUENCY_TOL, coulomb = false, **settings),
        text_signature = "($self, method='none', samples=1001, f_max=20.0, tol=0.01, coulomb=False, **settings)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn frequency_limits<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        samples: IntArg,
        f_max: f64,
        tol: f64,
        coulomb: bool,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (s, n, f_max, tol) = search_args(method, settings, &samples, (f_max, tol))?;
        let (model, motor) = (dynamics(self, coulomb), &self.params().motor);
        let cycle = AdeptCycle::default();
        let limit = interruptible(py, || {
            sched::frequency_limits(&model, motor, &cycle, n, &s, f_max, tol)
        })?;
        crate::dynamics::frequency_limit_result(py, &limit)
    }
}
