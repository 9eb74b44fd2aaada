//! `pmc.retime` and `pmc.Retiming`: any robot's joint path re-timed at a duration, through
//! `pmc_ctrl::path::retime`. Here only the conversions live, and the adapters that call a
//! Python inverse dynamics from the core (per sample, or batched): the GIL is released for the
//! whole computation and taken again for each call of the callable.

use std::sync::{Mutex, OnceLock};

use numpy::prelude::*;
use numpy::{PyArray1, PyArrayDyn};
use pmc_ctrl::path::retime as core;
use pmc_ctrl::path::smooth::Objective;
use pmc_ctrl::path::{BatchDynamics, Dynamics, Friction, Limits, Method, RobotDynamics};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{
    extract_matrix, extract_vector, float_array, interruptible_calling, shape_str, value_error,
    vector_property,
};

/// A Python callable `f(q, qd, qdd) -> tau`, per sample or batched, and the first exception it
/// raised (to chain onto pmc's error).
struct Callable {
    f: Py<PyAny>,
    dof: usize,
    raised: Mutex<Option<PyErr>>,
}

impl Callable {
    /// `f(q, qd, qdd)` on arrays of `shape`, its result copied into `tau` once checked: the
    /// shape, finite values. An error is the row it concerns (batched), if known, and why.
    fn call(
        &self,
        shape: &[usize],
        args: [&[f64]; 3],
        tau: &mut [f64],
    ) -> Result<(), (Option<usize>, String)> {
        if pmc_kin::interrupt::requested() {
            return Err((None, "interrupted".into()));
        }
        Python::attach(|py| {
            let arrays = args
                .map(|v| {
                    let a = PyArray1::from_slice(py, v);
                    if shape.len() == 1 {
                        Ok(a.into_any())
                    } else {
                        a.reshape(shape.to_vec()).map(Bound::into_any)
                    }
                })
                .into_iter()
                .collect::<PyResult<Vec<_>>>()
                .map_err(|e| (None, e.to_string()))?;
            let out = self
                .f
                .bind(py)
                .call1(PyTuple::new(py, arrays).map_err(|e| (None, e.to_string()))?)
                .map_err(|e| {
                    let message = format!("the callable raised {e}");
                    if let Ok(mut r) = self.raised.lock() {
                        r.get_or_insert(e);
                    }
                    (None, message)
                })?;
            self.copy_result(&out, shape, tau)
        })
    }

    /// The callable's result `out` into `tau`, checked: a float64 array as returned, else
    /// numpy's conversion (its dtype checked), of `shape`, every value finite.
    fn copy_result(
        &self,
        out: &Bound<'_, PyAny>,
        shape: &[usize],
        tau: &mut [f64],
    ) -> Result<(), (Option<usize>, String)> {
        let got = match out.cast::<PyArrayDyn<f64>>() {
            Ok(a) => a.clone(),
            Err(_) => float_array(out, "inverse_dynamics's result", &shape_str(shape))
                .map_err(|e| (None, e.to_string()))?,
        };
        let ro = got.try_readonly().map_err(|e| (None, e.to_string()))?;
        let view = ro.as_array();
        if view.shape() != shape {
            return Err((
                None,
                format!(
                    "the callable returned shape {}, expected {}",
                    shape_str(view.shape()),
                    shape_str(shape)
                ),
            ));
        }
        for (i, (t, &v)) in tau.iter_mut().zip(view.iter()).enumerate() {
            if !v.is_finite() {
                let row = (shape.len() == 2).then_some(i / self.dof);
                let m = i % self.dof;
                return Err((row, format!("the callable returned tau[{m}] = {v}")));
            }
            *t = v;
        }
        Ok(())
    }
}

impl RobotDynamics for Callable {
    fn dof(&self) -> usize {
        self.dof
    }

    fn inverse_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), String> {
        self.call(&[self.dof], [q, qd, qdd], tau).map_err(|e| e.1)
    }
}

impl BatchDynamics for Callable {
    fn dof(&self) -> usize {
        self.dof
    }

    fn inverse_dynamics_batch(
        &self,
        rows: usize,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        tau: &mut [f64],
    ) -> Result<(), (Option<usize>, String)> {
        self.call(&[rows, self.dof], [q, qd, qdd], tau)
    }
}

/// Run `f` on one worker thread that keeps its Python thread state while `f` runs: the
/// callable's calls all hold the GIL, so that the core's parallel loops gain nothing from more
/// threads, and a thread without a thread state would create and destroy one at every call (ten
/// times the cost of the call itself, `tests/bench_retime.py`). Without a pool (none could be
/// started), on the current pool.
fn on_one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    static POOL: OnceLock<Option<rayon::ThreadPool>> = OnceLock::new();
    let pool = POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().ok());
    match pool {
        // The call's stop token goes with `f` to the pool's thread.
        Some(pool) => {
            let f = pmc_kin::interrupt::carry(f);
            pool.install(|| Python::attach(|py| py.detach(f)))
        }
        None => f(),
    }
}

/// A per-joint limit: a number for every joint, or one per joint (validated by the core).
fn per_joint(obj: Option<&Bound<'_, PyAny>>, what: &str, dof: usize) -> PyResult<Option<Vec<f64>>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(Some(vec![x; dof]));
    }
    extract_vector(obj, what).map(Some)
}

/// The dynamics of the call: the callable (per sample or batched) or `a`, `b`, `c`.
enum Given {
    Callable(Callable, bool),
    Coefficients([Vec<f64>; 3]),
}

impl Given {
    /// The core's re-timing of `request` on these dynamics, without the GIL (a callable's
    /// calls take it, on one thread), stoppable by Ctrl-C; errors mapped once, a callable's
    /// exception chained.
    fn retime(&self, py: Python<'_>, request: &core::Request<'_>) -> PyResult<core::Retiming> {
        match self {
            Given::Callable(f, false) => interruptible_calling(py, &f.raised, || {
                on_one_thread(|| core::retime(request, Dynamics::Robot(f)))
            }),
            Given::Callable(f, true) => interruptible_calling(py, &f.raised, || {
                on_one_thread(|| core::retime(request, Dynamics::Batch(f)))
            }),
            Given::Coefficients([a, b, c]) => interruptible_calling(py, &Mutex::new(None), || {
                core::retime(request, Dynamics::Coefficients { a, b, c })
            }),
        }
    }
}

/// `inverse_dynamics` or all of `a`, `b`, `c`, (N, n) each.
fn given(
    f: Option<Bound<'_, PyAny>>,
    vectorized: bool,
    abc: [Option<&Bound<'_, PyAny>>; 3],
    (rows, dof): (usize, usize),
) -> PyResult<Given> {
    match (f, abc) {
        (Some(f), [None, None, None]) if f.is_callable() => Ok(Given::Callable(
            Callable {
                f: f.unbind(),
                dof,
                raised: Mutex::new(None),
            },
            vectorized,
        )),
        (Some(f), [None, None, None]) => Err(value_error(format!(
            "inverse_dynamics: expected a callable f(q, qd, qdd) -> tau, got {}",
            f.get_type().name()?
        ))),
        (None, [Some(a), Some(b), Some(c)]) => {
            let read = |x: &Bound<'_, PyAny>, what: &str| -> PyResult<Vec<f64>> {
                let (shape, v) = extract_matrix(x, what)?;
                if shape != [rows, dof] {
                    return Err(value_error(format!(
                        "{what}: expected shape {}, got {}",
                        shape_str(&[rows, dof]),
                        shape_str(&shape)
                    )));
                }
                Ok(v)
            };
            Ok(Given::Coefficients([
                read(a, "a")?,
                read(b, "b")?,
                read(c, "c")?,
            ]))
        }
        _ => Err(value_error(
            "give either inverse_dynamics (a callable) or all of a, b and c",
        )),
    }
}

/// The arguments of [`retime`] as Python gave them (see its documentation).
struct Args<'a, 'py> {
    s: &'a Bound<'py, PyAny>,
    q: &'a Bound<'py, PyAny>,
    duration: f64,
    inverse_dynamics: Option<Bound<'py, PyAny>>,
    torque_limit: &'a Bound<'py, PyAny>,
    velocity_limit: Option<&'a Bound<'py, PyAny>>,
    acceleration_limit: Option<&'a Bound<'py, PyAny>>,
    torque_rate_limit: Option<&'a Bound<'py, PyAny>>,
    rms_torque_limit: Option<&'a Bound<'py, PyAny>>,
    objective: &'a str,
    periodic: bool,
    method: &'a str,
    vectorized: bool,
    abc: [Option<&'a Bound<'py, PyAny>>; 3],
    viscous_friction: Option<&'a Bound<'py, PyAny>>,
    coulomb_friction: Option<&'a Bound<'py, PyAny>>,
    coulomb_smoothing: f64,
    check_rate: f64,
}

impl Args<'_, '_> {
    /// Converts the arguments (the samples, then the request's settings, then the dynamics;
    /// the first bad one named) and re-times on the core.
    fn run(self, py: Python<'_>) -> PyResult<core::Retiming> {
        let s = extract_vector(self.s, "s")?;
        let (shape, q) = extract_matrix(self.q, "q")?;
        let request = self.request(&s, &q, shape[1])?;
        given(
            self.inverse_dynamics,
            self.vectorized,
            self.abc,
            (shape[0], shape[1]),
        )?
        .retime(py, &request)
    }

    /// The core's request on the samples `s` and `q` (`dof` joints): per-joint limits and
    /// friction (a number for every joint, or one per joint), the objective and the method by
    /// name; their values are validated by the core.
    fn request<'r>(&self, s: &'r [f64], q: &'r [f64], dof: usize) -> PyResult<core::Request<'r>> {
        let joint = |x, what| per_joint(x, what, dof);
        Ok(core::Request {
            s,
            q,
            dof,
            duration: self.duration,
            periodic: self.periodic,
            limits: Limits {
                torque: joint(Some(self.torque_limit), "torque_limit")?.unwrap_or_default(),
                speed: joint(self.velocity_limit, "velocity_limit")?,
                acceleration: joint(self.acceleration_limit, "acceleration_limit")?,
            },
            torque_rate: joint(self.torque_rate_limit, "torque_rate_limit")?,
            rms_torque: joint(self.rms_torque_limit, "rms_torque_limit")?,
            objective: objective(self.objective)?,
            friction: Friction {
                viscous: joint(self.viscous_friction, "viscous_friction")?.unwrap_or_default(),
                coulomb: joint(self.coulomb_friction, "coulomb_friction")?.unwrap_or_default(),
                coulomb_smoothing: self.coulomb_smoothing,
            },
            method: method(self.method)?,
            check_rate: self.check_rate,
        })
    }
}

/// The objective of a name.
fn objective(name: &str) -> PyResult<Objective> {
    [Objective::PeakTorque, Objective::RmsTorque]
        .into_iter()
        .find(|o| o.name() == name)
        .ok_or_else(|| {
            value_error(format!(
                "objective = {name:?}: must be one of [\"peak_torque\", \"rms_torque\"]"
            ))
        })
}

/// The method of a name.
fn method(name: &str) -> PyResult<Method> {
    Method::parse(name).ok_or_else(|| {
        value_error(format!(
            "method = {name:?}: must be one of {:?}",
            Method::ALL.map(Method::name)
        ))
    })
}

/// Re-time a robot's joint path at a fixed duration.
///
/// The samples ``q`` (rad) at ``s`` (path parameters or times, increasing) are joined by a C2
/// cubic spline. The original timing is a rest-to-rest quintic time law over ``duration``
/// (``periodic=False``) or, for a cycle whose last sample equals its first, the periodic spline
/// at the uniform timing of ``s``. ``method="smooth"`` (the default, the deployable one) finds
/// the lowest peak torque (as a fraction of ``torque_limit``) over smooth re-timings (a C2 path
/// speed, the torque-rate limit imposed), with ``optimal``'s bound beside it; ``"optimal"`` the
/// re-timing of the lowest peak within the duration, and its bound; ``"none"`` keeps the
/// original timing. The result is exact at any time (:meth:`Retiming.at`) and is measured as
/// run on a time grid at ``check_rate`` Hz.
///
/// Parameters
/// ----------
/// s : array_like, shape (N,)
///     Path parameters or times of the samples, strictly increasing (normalised to [0, 1]).
/// q : array_like, shape (N, n)
///     Joint positions (rad) of the ``n`` joints at the samples (N >= 4).
/// duration : float
///     Duration of the motion (s), before and after re-timing.
/// inverse_dynamics : callable, optional
///     ``f(q, qd, qdd) -> tau`` (N m), friction excluded: 1-D arrays of length n, or with
///     ``vectorized=True`` arrays (M, n) -> (M, n). Called with the GIL held.
/// torque_limit : float or array_like, shape (n,)
///     Peak torque of each joint (N m).
/// velocity_limit : float or array_like, optional
///     Joint speed limit (rad/s), imposed.
/// acceleration_limit : float or array_like, optional
///     Joint acceleration limit (rad/s^2), imposed.
/// torque_rate_limit : float or array_like, optional
///     Torque-rate limit (N m/s): imposed by ``smooth``, checked as run by all
///     (``margins["torque_rate"]``).
/// rms_torque_limit : float or array_like, optional
///     Rated (continuous) RMS torque of each joint (N m): a bound of ``smooth``, what the
///     ``rms_torque`` objective is measured against; checked as run by all
///     (``margins["rms_torque"]``).
/// objective : {"peak_torque", "rms_torque"}, default "peak_torque"
///     What ``smooth`` minimises: the peak-torque ratio, or the largest RMS torque against
///     ``rms_torque_limit`` with every joint within ``torque_limit`` (the thermal objective;
///     no ``bound`` is reported then).
/// periodic : bool, default False
///     The path is a cycle, run over and over (its last sample back at its first): where it
///     moves through its seam, the re-timing keeps its path speed across it
///     (``beta(0) = beta(1)``) instead of stopping there.
/// method : {"optimal", "smooth", "none"}, default "smooth"
///     How to re-time.
/// vectorized : bool, default False
///     ``inverse_dynamics`` takes and returns batches (M, n); it is then evaluated on a grid
///     four times finer than the samples and interpolated.
/// a, b, c : array_like, shape (N, n), optional
///     Instead of ``inverse_dynamics``: TOPP-RA's coefficients at the samples in the
///     normalised parameter ``p``, ``a = M q_p``, ``b = M q_pp + C(q, q_p) q_p``, ``c = g`` (N m).
/// viscous_friction, coulomb_friction : float or array_like, optional
///     Viscous damping (N m s/rad) and Coulomb torque (N m) per joint.
/// coulomb_smoothing : float, default 0.05
///     Speed (rad/s) over which Coulomb friction is smoothed (``tanh``).
/// check_rate : float, default 1000.0
///     Rate (Hz) of the time grid on which the motion is measured as run.
///
/// Returns
/// -------
/// Retiming
///     The motion, its bound and its figures as run.
///
/// Raises
/// ------
/// InvalidSettingError
///     A bad argument, or a callable that raised (chained), returned the wrong shape or a
///     non-finite torque: the message names the sample.
/// InfeasibleScheduleError
///     No re-timing within the duration keeps the speed or acceleration limits: the message
///     names the grid point.
#[pyfunction]
#[pyo3(
    signature = (s, q, duration, inverse_dynamics = None, *, torque_limit, velocity_limit = None,
        acceleration_limit = None, torque_rate_limit = None, rms_torque_limit = None,
        objective = Objective::default().name(), periodic = false, method = core::DEFAULT_METHOD.name(),
        vectorized = false, a = None, b = None, c = None, viscous_friction = None,
        coulomb_friction = None, coulomb_smoothing = core::DEFAULT_COULOMB_SMOOTHING, check_rate = core::DEFAULT_CHECK_RATE),
    text_signature = "(s, q, duration, inverse_dynamics=None, *, torque_limit, velocity_limit=None, acceleration_limit=None, torque_rate_limit=None, rms_torque_limit=None, objective='peak_torque', periodic=False, method='smooth', vectorized=False, a=None, b=None, c=None, viscous_friction=None, coulomb_friction=None, coulomb_smoothing=0.05, check_rate=1000.0)"
)]
#[allow(clippy::too_many_arguments)]
pub fn retime(
    py: Python<'_>,
    s: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    duration: f64,
    inverse_dynamics: Option<Bound<'_, PyAny>>,
    torque_limit: &Bound<'_, PyAny>,
    velocity_limit: Option<&Bound<'_, PyAny>>,
    acceleration_limit: Option<&Bound<'_, PyAny>>,
    torque_rate_limit: Option<&Bound<'_, PyAny>>,
    rms_torque_limit: Option<&Bound<'_, PyAny>>,
    objective: &str,
    periodic: bool,
    method: &str,
    vectorized: bool,
    a: Option<&Bound<'_, PyAny>>,
    b: Option<&Bound<'_, PyAny>>,
    c: Option<&Bound<'_, PyAny>>,
    viscous_friction: Option<&Bound<'_, PyAny>>,
    coulomb_friction: Option<&Bound<'_, PyAny>>,
    coulomb_smoothing: f64,
    check_rate: f64,
) -> PyResult<Retiming> {
    let args = Args {
        s,
        q,
        duration,
        inverse_dynamics,
        torque_limit,
        velocity_limit,
        acceleration_limit,
        torque_rate_limit,
        rms_torque_limit,
        objective,
        periodic,
        method,
        vectorized,
        abc: [a, b, c],
        viscous_friction,
        coulomb_friction,
        coulomb_smoothing,
        check_rate,
    };
    args.run(py).map(|inner| Retiming { inner })
}

/// The result of :func:`retime`: the re-timed motion, exact at any time, its bound and its
/// figures as run (on a uniform time grid at ``check_rate``; per-joint arrays have shape (n,)).
#[pyclass(module = "pmc._pmc", name = "Retiming", frozen)]
pub struct Retiming {
    inner: core::Retiming,
}

#[pymethods]
impl Retiming {
    /// str: The method (``optimal``, ``smooth`` or ``none``).
    #[getter]
    fn method(&self) -> &'static str {
        self.inner.method.name()
    }

    /// float: Duration of the motion (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }

    /// int: Number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// float or None: The optimal bound ``lambda*`` (-): no re-timing within the duration keeps
    /// every joint's peak torque below ``lambda*`` times its limit; for ``optimal`` and
    /// ``smooth``, None for ``none``.
    #[getter]
    fn bound(&self) -> Option<f64> {
        self.inner.bound
    }

    /// float: The largest peak torque over its limit as run, over the joints (-).
    #[getter]
    fn peak_ratio(&self) -> f64 {
        self.inner.peak_ratio()
    }

    /// float or None: ``peak_ratio / bound - 1`` (-): how far the motion as run is above the
    /// bound; None without a bound.
    #[getter]
    fn distance_from_bound(&self) -> Option<f64> {
        self.inner.bound.map(|b| self.inner.peak_ratio() / b - 1.0)
    }

    /// int: Points of the time grid the figures were measured on.
    #[getter]
    fn check_points(&self) -> usize {
        self.inner.as_run.points
    }

    /// numpy.ndarray, shape (n,): Peak ``|tau|`` as run (N m), friction included.
    #[getter]
    fn peak_torque<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.peak_torque)
    }

    /// numpy.ndarray, shape (n,): Peak ``|tau|`` over the torque limit (-).
    #[getter]
    fn torque_ratio<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.torque_ratio)
    }

    /// numpy.ndarray, shape (n,): RMS torque as run (N m).
    #[getter]
    fn rms_torque<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.rms_torque)
    }

    /// numpy.ndarray, shape (n,): Peak ``|qd|`` (rad/s).
    #[getter]
    fn peak_speed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.peak_speed)
    }

    /// numpy.ndarray, shape (n,): Peak ``|qdd|`` (rad/s^2).
    #[getter]
    fn peak_acceleration<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.peak_acceleration)
    }

    /// numpy.ndarray, shape (n,): Peak ``|d tau/dt|`` between grid points (N m/s).
    #[getter]
    fn peak_torque_rate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        vector_property(py, &self.inner.as_run.peak_torque_rate)
    }

    /// dict of str to numpy.ndarray: ``1 - peak / limit`` per joint (-) of each limit given:
    /// ``torque`` always, ``velocity``, ``acceleration``, ``torque_rate``, ``rms_torque`` (of the
    /// RMS torque against its rating) when given; negative
    /// where the motion exceeds it.
    #[getter]
    fn margins<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner.margins;
        let d = PyDict::new(py);
        d.set_item("torque", vector_property(py, &m.torque)?)?;
        for (key, v) in [
            ("velocity", &m.speed),
            ("acceleration", &m.acceleration),
            ("torque_rate", &m.torque_rate),
            ("rms_torque", &m.rms_torque),
        ] {
            if let Some(v) = v {
                d.set_item(key, vector_property(py, v)?)?;
            }
        }
        Ok(d)
    }

    /// Joint positions, speeds and accelerations of the motion at ``t`` (s), exact.
    ///
    /// Parameters
    /// ----------
    /// t : float or array_like, shape (M,)
    ///     Times (s), clamped to ``[0, duration]``.
    ///
    /// Returns
    /// -------
    /// tuple of numpy.ndarray
    ///     ``(q, qd, qdd)`` (rad, rad/s, rad/s^2), each shape (n,), or (M, n) for an array.
    fn at<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let (times, single) = match t.extract::<f64>() {
            Ok(x) => (vec![x], true),
            Err(_) => (extract_vector(t, "t")?, false),
        };
        let sampled = self.inner.at_times(&times).map_err(value_error)?;
        motion_tuple(py, None, sampled, single)
    }

    /// The motion sampled uniformly at ``rate`` Hz from 0 to ``duration``, both included, exact.
    ///
    /// Returns
    /// -------
    /// tuple of numpy.ndarray
    ///     ``(t, q, qd, qdd)``: times (M,) (s) and (M, n) joint positions, speeds, accelerations.
    fn sample<'py>(&self, py: Python<'py>, rate: f64) -> PyResult<Bound<'py, PyTuple>> {
        let sampled = self.inner.sample(rate).map_err(value_error)?;
        let t = PyArray1::from_slice(py, &sampled.t).into_any();
        motion_tuple(py, Some(t), sampled, false)
    }

    fn __repr__(&self) -> String {
        let bound = self
            .inner
            .bound
            .map_or("None".into(), |b| format!("{b:.6}"));
        format!(
            "Retiming(method={:?}, duration={}, joints={}, bound={bound}, peak_ratio={:.6})",
            self.inner.method.name(),
            self.inner.duration,
            self.inner.dof(),
            self.inner.peak_ratio()
        )
    }
}

/// `(q, qd, qdd)` (or `(t, q, qd, qdd)`) of a sampled motion: (n,) each for one time, else
/// (M, n).
fn motion_tuple<'py>(
    py: Python<'py>,
    t: Option<Bound<'py, PyAny>>,
    m: core::Sampled,
    single: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let rows = m.t.len();
    let n = m.q.len().checked_div(rows).unwrap_or(0);
    let shape = if single { vec![n] } else { vec![rows, n] };
    let arr = |v: Vec<f64>| -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_vec(py, v).reshape(shape.clone())?.into_any())
    };
    let mut items: Vec<Bound<'py, PyAny>> = t.into_iter().collect();
    items.extend([arr(m.q)?, arr(m.qd)?, arr(m.qdd)?]);
    PyTuple::new(py, items)
}
