//! Conversions between Python objects (numpy arrays and array-likes) and the fixed-size
//! `nalgebra` vectors and matrices of the Rust crates, plus the error mapping.
//!
//! Every binding module (kinematics now, dynamics and control later) goes through these helpers,
//! so that all of `pmc` accepts the same inputs and reports the same errors:
//! - any array-like of a real numeric dtype (float, signed or unsigned integer) is accepted and
//!   converted to `float64`; booleans, complex numbers, strings and objects are refused;
//! - a wrong shape is a `ValueError` naming the argument, the expected shape and the shape given;
//! - every Rust error is a `ValueError` carrying the Rust message (prefixed by the row index for
//!   batch inputs).
//!
//! Nothing here computes anything about the robot.

use std::fmt::Display;

use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::prelude::*;
use numpy::{PyArray1, PyArrayDyn, PyUntypedArray};
use pmc_cli::error::{Classify, ErrorKind};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Largest number of samples a generated trajectory may ask for (keeps a typo from exhausting
/// memory, which would abort the interpreter instead of raising): the workspace's one limit,
/// [`pmc_kin::trajectory::MAX_SAMPLES`] (about 1 GB a trajectory).
pub const MAX_SAMPLES: usize = pmc_kin::trajectory::MAX_SAMPLES;

create_exception!(
    pmc,
    PmcError,
    PyValueError,
    "Base class of every error pmc raises (a ValueError, so `except ValueError` still catches it)."
);
create_exception!(
    pmc,
    UnreachablePoseError,
    PmcError,
    "A pose or trajectory sample out of the robot's reach, or a limb that cannot be assembled."
);
create_exception!(
    pmc,
    SingularPoseError,
    PmcError,
    "A pose at, or too near, a singularity of the robot."
);
create_exception!(
    pmc,
    InvalidSettingError,
    PmcError,
    "An invalid setting, argument, robot parameter or scenario (the message names it)."
);
create_exception!(
    pmc,
    SimulationDivergedError,
    PmcError,
    "A closed-loop simulation diverged (the message gives the time and the state)."
);
create_exception!(
    pmc,
    TrajectoryDataError,
    PmcError,
    "A malformed trajectory file or array: unreadable CSV, too short, time not increasing, NaN."
);
create_exception!(
    pmc,
    InfeasibleScheduleError,
    PmcError,
    "No schedule meets the cycle time and the bounds, or the optimiser failed."
);
create_exception!(
    pmc,
    LimitsExceededError,
    PmcError,
    "A strict run exceeded a motor limit (peak torque, speed or rated RMS torque)."
);
create_exception!(
    pmc,
    InternalError,
    PmcError,
    "A defect of pmc itself (a Rust panic caught at the binding boundary): please report it, with \
     the message and the call that raised it, at the project's issue tracker."
);
create_exception!(
    pmc,
    FileAccessError,
    PmcError,
    "A file could not be read or written, or an output could not be encoded."
);

/// The exception classes, by name, for the module to export.
pub fn add_exceptions(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PmcError", py.get_type::<PmcError>())?;
    m.add(
        "UnreachablePoseError",
        py.get_type::<UnreachablePoseError>(),
    )?;
    m.add("SingularPoseError", py.get_type::<SingularPoseError>())?;
    m.add("InvalidSettingError", py.get_type::<InvalidSettingError>())?;
    m.add(
        "SimulationDivergedError",
        py.get_type::<SimulationDivergedError>(),
    )?;
    m.add("TrajectoryDataError", py.get_type::<TrajectoryDataError>())?;
    m.add(
        "InfeasibleScheduleError",
        py.get_type::<InfeasibleScheduleError>(),
    )?;
    m.add("LimitsExceededError", py.get_type::<LimitsExceededError>())?;
    m.add("FileAccessError", py.get_type::<FileAccessError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_function(pyo3::wrap_pyfunction!(internal_error_from_panic, m)?)?;
    Ok(())
}

/// The one mapping of a Rust error to its Python exception: the class by its kind, the message
/// kept.
pub fn pmc_error(kind: ErrorKind, message: impl Display) -> PyErr {
    let m = message.to_string();
    match kind {
        ErrorKind::UnreachablePose => UnreachablePoseError::new_err(m),
        ErrorKind::SingularPose => SingularPoseError::new_err(m),
        ErrorKind::InvalidSetting => InvalidSettingError::new_err(m),
        ErrorKind::Diverged => SimulationDivergedError::new_err(m),
        ErrorKind::BadTrajectory => TrajectoryDataError::new_err(m),
        ErrorKind::InfeasibleSchedule => InfeasibleScheduleError::new_err(m),
        ErrorKind::LimitsExceeded => LimitsExceededError::new_err(m),
        ErrorKind::Io => FileAccessError::new_err(m),
        ErrorKind::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(m),
    }
}

/// An invalid argument or setting ([`InvalidSettingError`]) with this message.
pub fn value_error(message: impl Display) -> PyErr {
    pmc_error(ErrorKind::InvalidSetting, message)
}

/// Map a Rust error to its `pmc` exception ([`pmc_error`]).
pub trait OrValueError<T> {
    /// `Err(e)` becomes the exception of `e.kind()`, with `str(e)` as its message.
    fn or_value_error(self) -> PyResult<T>;
}

impl<T, E: Display + Classify> OrValueError<T> for Result<T, E> {
    fn or_value_error(self) -> PyResult<T> {
        self.map_err(|e| pmc_error(e.kind(), e))
    }
}

/// A Python integer argument of any size (a count such as `samples` or `cycles`, an index such
/// as `drive`): taken whole, so that `-1` or `2**70` reach [`IntArg::within`], which raises an
/// [`InvalidSettingError`] naming the argument, instead of pyo3's bare `OverflowError` from a
/// `usize` or `i64` argument. Anything `int()` accepts without loss (Python and numpy integers)
/// is an integer; anything else is pyo3's `TypeError` naming the argument.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IntArg(Result<i64, String>);

impl From<i64> for IntArg {
    fn from(v: i64) -> Self {
        IntArg(Ok(v))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for IntArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<i64>() {
            Ok(v) => Ok(IntArg(Ok(v))),
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) => {
                // Beyond 64 bits: kept as its decimal text (shortened if long) for the message.
                let text = obj.str()?.to_string();
                let shown = if text.len() > 40 {
                    format!(
                        "an integer of {} digits",
                        text.trim_start_matches('-').len()
                    )
                } else {
                    text
                };
                Ok(IntArg(Err(shown)))
            }
            Err(e) => Err(e),
        }
    }
}

impl IntArg {
    /// The value as a `usize` in `range`; otherwise an [`InvalidSettingError`]
    /// "`name` = value must be in lo..=hi".
    pub fn within(&self, name: &str, range: std::ops::RangeInclusive<usize>) -> PyResult<usize> {
        let refuse = |shown: &dyn Display| {
            let (lo, hi) = (range.start(), range.end());
            value_error(if *hi == usize::MAX {
                format!("{name} = {shown} must be at least {lo} and fit in 64 bits")
            } else {
                format!("{name} = {shown} must be in {lo}..={hi}")
            })
        };
        match &self.0 {
            Ok(v) => match usize::try_from(*v) {
                Ok(n) if range.contains(&n) => Ok(n),
                _ => Err(refuse(v)),
            },
            Err(shown) => Err(refuse(shown)),
        }
    }
}

/// A shape as Python prints it: `(3,)`, `(5, 4)`.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Convert an array-like to a `float64` numpy array. `what` names the argument and `expected`
/// the shape wanted, both for the error message.
pub fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    expected: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    let py = obj.py();
    let refuse = |detail: String| {
        value_error(format!(
            "{what}: expected a float array of shape {expected}, {detail}"
        ))
    };
    let np = numpy::get_array_module(py)?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        refuse(format!(
            "got an object numpy cannot convert to an array ({e})"
        ))
    })?;
    let arr = arr
        .cast_into::<PyUntypedArray>()
        .map_err(|_| refuse("numpy.asarray did not return an array".into()))?;
    let dtype = arr.dtype();
    if !matches!(dtype.kind(), b'f' | b'i' | b'u') {
        return Err(refuse(format!(
            "got dtype {dtype} (shape {})",
            shape_str(arr.shape())
        )));
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item("copy", false)?;
    let converted = arr.call_method("astype", (numpy::dtype::<f64>(py),), Some(&kwargs))?;
    converted.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
        refuse(format!(
            "got dtype {dtype} that does not convert to float64"
        ))
    })
}

/// Values and shape (row-major) of an array-like converted to `float64`.
fn values<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    expected: &str,
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let arr = float_array(obj, what, expected)?;
    let ro = arr.try_readonly().or_invalid()?;
    let view = ro.as_array();
    Ok((view.shape().to_vec(), view.iter().copied().collect()))
}

/// Rows of width `C` from an input of shape `(C,)` (one row) or `(N, C)` (a batch).
#[derive(Clone, Debug)]
pub struct Rows<const C: usize> {
    /// The rows.
    pub rows: Vec<SVector<f64, C>>,
    /// The input was a single `(C,)` row; outputs are then unbatched too.
    pub single: bool,
}

impl<const C: usize> Rows<C> {
    /// Read `(C,)` or `(N, C)`; anything else is a `ValueError` naming both shapes.
    pub fn extract(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Self> {
        let expected = format!("(N, {C}) or ({C},)");
        let (shape, v) = values(obj, what, &expected)?;
        let single = match shape.as_slice() {
            [c] if *c == C => true,
            [_, c] if *c == C => false,
            s => {
                return Err(value_error(format!(
                    "{what}: expected shape {expected}, got {}",
                    shape_str(s)
                )))
            }
        };
        Ok(Rows {
            rows: v
                .chunks_exact(C)
                .map(SVector::<f64, C>::from_row_slice)
                .collect(),
            single,
        })
    }

    /// Read exactly `(N, C)` (a trajectory's samples).
    pub fn extract_batch(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<SVector<f64, C>>> {
        let expected = format!("(N, {C})");
        let (shape, v) = values(obj, what, &expected)?;
        match shape.as_slice() {
            [_, c] if *c == C => Ok(v
                .chunks_exact(C)
                .map(SVector::<f64, C>::from_row_slice)
                .collect()),
            s => Err(value_error(format!(
                "{what}: expected shape {expected}, got {}",
                shape_str(s)
            ))),
        }
    }

    /// Apply a fallible Rust function to each row. An error is the `pmc` exception of its kind
    /// with the Rust message, prefixed by `what[k]: ` for a batch so that the failing row is
    /// known.
    pub fn try_map<T, E: Display + Classify>(
        &self,
        what: &str,
        f: impl Fn(&SVector<f64, C>) -> Result<T, E>,
    ) -> PyResult<Vec<T>> {
        self.rows
            .iter()
            .enumerate()
            .map(|(k, row)| {
                f(row).map_err(|e| {
                    if self.single {
                        pmc_error(e.kind(), e)
                    } else {
                        pmc_error(e.kind(), format!("{what}[{k}]: {e}"))
                    }
                })
            })
            .collect()
    }
}

/// A 1-D array `(N,)` (e.g. sample times).
pub fn extract_vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let (shape, v) = values(obj, what, "(N,)")?;
    match shape.as_slice() {
        [_] => Ok(v),
        s => Err(value_error(format!(
            "{what}: expected shape (N,), got {}",
            shape_str(s)
        ))),
    }
}

/// A 2-D array `(N, C)`, any `C` (a 1-D `(N,)` is one column): its shape and row-major values.
pub fn extract_matrix(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<([usize; 2], Vec<f64>)> {
    let (shape, v) = values(obj, what, "(N, n)")?;
    match shape.as_slice() {
        [r, c] if *c > 0 => Ok(([*r, *c], v)),
        [r] => Ok(([*r, 1], v)),
        s => Err(value_error(format!(
            "{what}: expected shape (N, n), got {}",
            shape_str(s)
        ))),
    }
}

/// A numpy array of the given shape from row-major values.
pub fn array_from_shape<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data).or_invalid()?;
    Ok(a.into_pyarray(py))
}

/// Rows as `(N, C)`, or `(C,)` when `single`.
pub fn rows_to_py<'py, const C: usize>(
    py: Python<'py>,
    rows: &[SVector<f64, C>],
    single: bool,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let data: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    if single && rows.len() == 1 {
        array_from_shape(py, &[C], data)
    } else {
        array_from_shape(py, &[rows.len(), C], data)
    }
}

/// Matrices as `(N, R, C)`, or `(R, C)` when `single`; row-major as numpy expects (nalgebra
/// stores columns first).
pub fn matrices_to_py<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    mats: &[SMatrix<f64, R, C>],
    single: bool,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let data: Vec<f64> = mats
        .iter()
        .flat_map(|m| m.transpose().iter().copied().collect::<Vec<_>>())
        .collect();
    if single && mats.len() == 1 {
        array_from_shape(py, &[R, C], data)
    } else {
        array_from_shape(py, &[mats.len(), R, C], data)
    }
}

/// Scalars as a float, or as `(N,)` for a batch.
pub fn scalars_to_py<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if single && values.len() == 1 {
        Ok(values[0].into_pyobject(py)?.into_any())
    } else {
        Ok(values.into_pyarray(py).into_any())
    }
}

/// Mark an array read-only (for arrays exposed as properties: writing into a copy would be a
/// silent no-op, so it is refused instead).
pub fn read_only<'py, A>(arr: Bound<'py, A>) -> PyResult<Bound<'py, A>> {
    arr.as_any().getattr("flags")?.setattr("writeable", false)?;
    Ok(arr)
}

/// A read-only `(N,)` array.
pub fn vector_property<'py>(py: Python<'py>, v: &[f64]) -> PyResult<Bound<'py, PyArray1<f64>>> {
    read_only(PyArray1::from_slice(py, v))
}

/// A read-only `(N, C)` array.
pub fn rows_property<'py, const C: usize>(
    py: Python<'py>,
    rows: &[SVector<f64, C>],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    read_only(rows_to_py(py, rows, false)?)
}

/// Map an error of the bindings' own plumbing (numpy conversions, shapes) to
/// [`InvalidSettingError`], keeping its message.
pub trait OrInvalid<T> {
    /// `Err(e)` becomes `InvalidSettingError(str(e))`.
    fn or_invalid(self) -> PyResult<T>;
}

impl<T, E: Display> OrInvalid<T> for Result<T, E> {
    fn or_invalid(self) -> PyResult<T> {
        self.map_err(value_error)
    }
}

/// Deepest nesting of lists and dicts [`py_data`] follows (a self-containing list would recurse
/// without end, and overflow the stack, which aborts the interpreter).
const MAX_DEPTH: usize = 32;

/// An object's `repr`, shortened for a message.
pub fn shown(obj: &Bound<'_, PyAny>) -> String {
    let text = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".into());
    if text.chars().count() > 60 {
        format!("{}...", text.chars().take(57).collect::<String>())
    } else {
        text
    }
}

/// A Python value as plain data (a JSON value), read directly, not through `json.dumps`, so
/// that every refusal names `path` (the keyword argument or the key path, `smooth.knots`,
/// `trajectory.samples`) and the value: dicts with string keys, lists and tuples, strings,
/// booleans, None, and numbers, numpy scalars and 0-d arrays included (`np.int64(201)`,
/// `np.array(2.0)`); numpy arrays become lists. A NaN or infinite number is refused here,
/// since no setting takes one.
pub fn py_data(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<serde_json::Value> {
    py_data_at(obj, path, 0)
}

fn py_data_at(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<serde_json::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde_json::Value;
    let name = if path.is_empty() { "value" } else { path };
    if depth > MAX_DEPTH {
        return Err(value_error(format!(
            "{name}: nested deeper than {MAX_DEPTH} levels"
        )));
    }
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if obj.cast::<PyInt>().is_ok() {
        return int_data(obj, name);
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return float_data(f.value(), obj, name);
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return dict_data(d, path, name, depth);
    }
    if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let items = obj
            .try_iter()?
            .enumerate()
            .map(|(i, v)| py_data_at(&v?, &format!("{name}[{i}]"), depth + 1))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    if let Some(v) = numpy_data(obj, path, name, depth)? {
        return Ok(v);
    }
    if let Some(v) = protocol_number_data(obj, name)? {
        return Ok(v);
    }
    Err(value_error(format!(
        "{name} = {}: expected a number, string, bool, list or dict, got {}",
        shown(obj),
        obj.get_type().name()?
    )))
}

/// A dict with string keys, each value at the key path `path.key`.
fn dict_data(
    d: &Bound<'_, PyDict>,
    path: &str,
    name: &str,
    depth: usize,
) -> PyResult<serde_json::Value> {
    use pyo3::types::PyString;
    let mut map = serde_json::Map::new();
    for (k, v) in d.iter() {
        let Ok(key) = k.cast::<PyString>() else {
            return Err(value_error(format!(
                "{name}: key {} is not a string",
                shown(&k)
            )));
        };
        let key = key.to_str()?.to_owned();
        let sub = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        map.insert(key, py_data_at(&v, &sub, depth + 1)?);
    }
    Ok(serde_json::Value::Object(map))
}

/// numpy: a scalar or a 0-d array is its number, an array its nested list (of a numeric or
/// boolean dtype); `None` if `obj` is neither.
fn numpy_data(
    obj: &Bound<'_, PyAny>,
    path: &str,
    name: &str,
    depth: usize,
) -> PyResult<Option<serde_json::Value>> {
    use pyo3::types::{PyBool, PyFloat, PyInt};
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let kind = arr.dtype().kind();
        if !matches!(kind, b'f' | b'i' | b'u' | b'b') {
            return Err(value_error(format!(
                "{name} = {}: a numpy array of dtype {} is not a number or a list of numbers",
                shown(obj),
                arr.dtype()
            )));
        }
        return py_data_at(&obj.call_method0("tolist")?, path, depth + 1).map(Some);
    }
    if obj.hasattr("dtype")? && obj.hasattr("item")? {
        let item = obj.call_method0("item")?;
        if item.cast::<PyInt>().is_ok()
            || item.cast::<PyFloat>().is_ok()
            || item.cast::<PyBool>().is_ok()
        {
            return py_data_at(&item, path, depth + 1).map(Some);
        }
    }
    Ok(None)
}

/// Other integers (`__index__`) and reals (`__float__`: fractions, decimals); `None` if `obj`
/// is neither.
fn protocol_number_data(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Option<serde_json::Value>> {
    if obj.hasattr("__index__")? {
        if let Ok(i) = obj.call_method0("__index__") {
            return int_data(&i, name).map(Some);
        }
    }
    if obj.hasattr("__float__")? {
        if let Ok(f) = obj
            .call_method0("__float__")
            .and_then(|f| f.extract::<f64>())
        {
            return float_data(f, obj, name).map(Some);
        }
    }
    Ok(None)
}

fn int_data(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<serde_json::Value> {
    if let Ok(v) = obj.extract::<i64>() {
        return Ok(v.into());
    }
    if let Ok(v) = obj.extract::<u64>() {
        return Ok(v.into());
    }
    Err(value_error(format!(
        "{name} = {}: too large (beyond 64 bits)",
        shown(obj)
    )))
}

fn float_data(v: f64, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<serde_json::Value> {
    serde_json::Number::from_f64(v)
        .map(serde_json::Value::Number)
        .ok_or_else(|| value_error(format!("{name} = {}: must be finite", shown(obj))))
}

/// A settings value (`ScheduleSettings`, `ControllerSettings`, ...) from plain data with the
/// scenario TOML's keys, through serde: the same defaults, unknown keys and wrong types refused
/// with a message naming `what`, the key path and the value.
pub fn settings_from_json<T: serde::de::DeserializeOwned>(
    what: &str,
    value: serde_json::Value,
) -> PyResult<T> {
    serde_path_to_error::deserialize(value).map_err(|e| value_error(path_message(what, &e)))
}

/// `what: path: message` of a serde error with its key path (`what: message` at the top).
pub fn path_message<E: Display>(what: &str, e: &serde_path_to_error::Error<E>) -> String {
    let path = e.path().to_string();
    if path.is_empty() || path == "." {
        format!("{what}: {}", e.inner())
    } else {
        format!("{what}: {path}: {}", e.inner())
    }
}

/// The top-level keys of a settings type (those of its serialised default).
pub fn keys_of<T: serde::Serialize + Default>() -> Vec<String> {
    match serde_json::to_value(T::default()) {
        Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// A result as plain Python data (dicts, lists, floats, ints, strings, booleans, None) through
/// its serde serialisation: the one conversion of the result types, so that the keys are those
/// of the Rust types' serde names, the CLI's JSON keys with their units (`max_torque_nm`,
/// `t_s`, ...), and the numbers the same to the last bit (a NaN, which JSON has not, is None).
pub fn to_py_data<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).or_invalid()?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A result as an instance of its class in `pmc.results` (a frozen dataclass with the serde
/// keys as attributes, `to_dict()` and `from_dict()`), built from [`to_py_data`]'s plain data.
pub fn to_result<'py, T: serde::Serialize>(
    py: Python<'py>,
    class: &str,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    result_from(py, class, to_py_data(py, value)?)
}

/// A list of results, each an instance of `pmc.results.<class>`.
pub fn to_results<'py, T: serde::Serialize>(
    py: Python<'py>,
    class: &str,
    values: &[T],
) -> PyResult<Bound<'py, PyAny>> {
    let class = py.import("pmc.results")?.getattr(class)?;
    let items = values
        .iter()
        .map(|v| class.call_method1("from_dict", (to_py_data(py, v)?,)))
        .collect::<PyResult<Vec<_>>>()?;
    Ok(pyo3::types::PyList::new(py, items)?.into_any())
}

/// `pmc.results.<class>.from_dict(data)`: plain data (a dict) as its result class.
pub fn result_from<'py>(
    py: Python<'py>,
    class: &str,
    data: Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    py.import("pmc.results")?
        .getattr(class)?
        .call_method1("from_dict", (data,))
}

/// The pickled state of a result: its serde JSON (floats round-trip exactly).
pub fn state_of<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).or_invalid()
}

/// A result from its pickled state ([`state_of`]), then checked by `check` (lengths, finiteness,
/// the robot: what serde's types alone do not hold). Every refusal is an
/// [`InvalidSettingError`] "`what`: bad pickled state: `field.path`: reason".
pub fn from_state<T: serde::de::DeserializeOwned + serde::Serialize>(
    what: &str,
    state: &Bound<'_, PyAny>,
    check: impl FnOnce(&T) -> Result<(), String>,
) -> PyResult<T> {
    let refuse = |m: String| value_error(format!("{what}: bad pickled state: {m}"));
    let Ok(text) = state.cast::<pyo3::types::PyString>() else {
        return Err(refuse(format!(
            "expected the JSON text of __reduce__, got {} {}",
            state.get_type().name()?,
            shown(state)
        )));
    };
    let given: serde_json::Value =
        serde_json::from_str(text.to_str()?).map_err(|e| refuse(e.to_string()))?;
    let value: T = serde_path_to_error::deserialize(&given).map_err(|e| {
        let path = e.path().to_string();
        refuse(if path.is_empty() || path == "." {
            e.inner().to_string()
        } else {
            format!("{path}: {}", e.inner())
        })
    })?;
    // Keys serde skipped: what the value does not serialise back.
    let back = serde_json::to_value(&value).map_err(|e| refuse(e.to_string()))?;
    if let Some(key) = unknown_key(&given, &back, "") {
        return Err(refuse(format!("{key}: unknown key")));
    }
    check(&value).map_err(refuse)?;
    Ok(value)
}

/// The first key path of `given` that `back` (the value read from it, serialised again) does
/// not have: a key that deserialisation ignored.
fn unknown_key(given: &serde_json::Value, back: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value;
    match (given, back) {
        (Value::Object(g), Value::Object(b)) => g.iter().find_map(|(k, v)| {
            let sub = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            match b.get(k) {
                None => Some(sub),
                Some(bv) => unknown_key(v, bv, &sub),
            }
        }),
        (Value::Array(g), Value::Array(b)) => g
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (v, bv))| unknown_key(v, bv, &format!("{path}[{i}]"))),
        _ => None,
    }
}

/// The last resort of the binding boundary: a `pyo3_runtime.PanicException` (a Rust panic,
/// which is a `BaseException` that `except Exception` cannot catch) as an [`InternalError`]
/// with a bug-report hint. `pmc` calls it in one place, the wrapper that `pmc/_guard.py` puts
/// around every function and method of the extension.
#[pyfunction]
#[pyo3(name = "_internal_error_from_panic")]
fn internal_error_from_panic(py: Python<'_>, panic: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
    let message = panic.str().map(|s| s.to_string()).unwrap_or_default();
    let err = InternalError::new_err(format!(
        "internal error in pmc {} (a bug, not your input's fault): {message}. Please report it \
         with the call that raised it and this message.",
        env!("CARGO_PKG_VERSION")
    ));
    Ok(err.into_value(py).into_any())
}

/// Run a long computation without the GIL, stoppable by Ctrl-C: while it runs, SIGINT (and
/// SIGTERM) request a stop that its loops poll ([`pmc_cli::interrupt::InterruptGuard`]); it then
/// ends within milliseconds, and the interpreter's own handler (chained) raises
/// `KeyboardInterrupt` here. The call runs under its own [`pmc_kin::interrupt::Token`], so that
/// another call starting or ending meanwhile (another Python thread's) cannot erase its stop.
/// Errors map as [`OrValueError`] does.
pub fn interruptible<T, E>(py: Python<'_>, f: impl FnOnce() -> Result<T, E> + Send) -> PyResult<T>
where
    T: Send,
    E: Display + Classify + Send,
{
    let token = pmc_kin::interrupt::Token::new();
    let guard = pmc_cli::interrupt::InterruptGuard::install();
    let result = py.detach(|| token.scope(f));
    drop(guard);
    if token.requested() {
        // The interpreter's handler ran too: let it raise (KeyboardInterrupt by default).
        py.check_signals()?;
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(
            "interrupted",
        ));
    }
    result.or_value_error()
}

/// [`interruptible`] for a computation that calls back into Python (taking the GIL for each
/// call): the first exception a callback raised, kept in `raised`, becomes the `__cause__` of
/// the `pmc` error the computation's failure maps to; one that is not an `Exception`
/// (`KeyboardInterrupt`, `SystemExit`) is raised itself.
pub fn interruptible_calling<T, E>(
    py: Python<'_>,
    raised: &std::sync::Mutex<Option<PyErr>>,
    f: impl FnOnce() -> Result<T, E> + Send,
) -> PyResult<T>
where
    T: Send,
    E: Display + Classify + Send,
{
    let result = interruptible(py, f);
    let cause = raised.lock().ok().and_then(|mut r| r.take());
    result.map_err(|e| match cause {
        Some(c) if !c.is_instance_of::<pyo3::exceptions::PyException>(py) => c,
        Some(c) if !e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) => {
            e.set_cause(py, Some(c));
            e
        }
        _ => e,
    })
}

/// Write a file without the GIL, stoppable by Ctrl-C as [`interruptible`] is, but never both
/// kept and interrupted: a write stopped before its rename leaves no file and raises
/// `KeyboardInterrupt`; a write that completed returns normally, a Ctrl-C that came too late to
/// stop it dropped (the file is whole).
pub fn interruptible_write<E>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<(), E> + Send,
) -> PyResult<()>
where
    E: Display + Classify + Send,
{
    let token = pmc_kin::interrupt::Token::new();
    let guard = pmc_cli::interrupt::InterruptGuard::install();
    let result = py.detach(|| token.scope(f));
    drop(guard);
    let stopped = token.requested();
    match result {
        Ok(()) => {
            if stopped {
                // The interpreter's handler ran too; its KeyboardInterrupt is for a write that
                // is done.
                if let Err(e) = py.check_signals() {
                    if !e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                        return Err(e);
                    }
                }
            }
            Ok(())
        }
        Err(e) if stopped => {
            py.check_signals()?;
            Err(pmc_error(e.kind(), e))
        }
        Err(e) => Err(pmc_error(e.kind(), e)),
    }
}
