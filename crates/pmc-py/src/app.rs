//! `pmc.Scenario`, `pmc.run` and `pmc.Report`: the application layer of `pmc-cli` (the same
//! scenario, pipeline and report as `pmc run`), exposed field by field. Nothing is computed here.

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};

use pmc_cli::pipeline::{self, NoProgress};

use crate::convert::{
    from_state, interruptible, py_data, settings_from_json, state_of, value_error, OrInvalid,
    OrValueError,
};
use crate::robot::Robot;
use crate::schedule::Schedule;
use crate::trajectory::{CartesianTrajectory, JointTrajectory};

/// A scenario: robot, trajectory, schedule, controller, simulation, sweep and outputs, as in a
/// ``pmc run`` TOML file (same keys, same defaults, same validation; unknown keys are errors).
///
/// Build one with :meth:`from_toml`, :meth:`from_toml_str` or :meth:`from_dict`; run it with
/// :func:`pmc.run`. Scenarios compare equal when every setting is equal, and pickle.
#[pyclass(module = "pmc._pmc", name = "Scenario", frozen, eq)]
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    inner: pmc_cli::Scenario,
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

#[pymethods]
impl Scenario {
    /// Read a scenario TOML file; relative input paths (``robot.file``, ``trajectory.path``) are
    /// resolved against the file's directory.
    ///
    /// Raises
    /// ------
    /// InvalidSettingError
    ///     A key is unknown or a value is invalid (the message names the file and the key).
    /// FileAccessError
    ///     The file cannot be read.
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        let inner = pmc_cli::Scenario::from_file(&path).or_value_error()?;
        Ok(Scenario { inner })
    }

    /// Parse scenario TOML text; relative input paths are resolved against ``base_dir``
    /// (default: the current directory).
    #[classmethod]
    #[pyo3(signature = (text, base_dir = None))]
    fn from_toml_str(
        _cls: &Bound<'_, PyType>,
        text: &str,
        base_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        let base = base_dir.unwrap_or_default();
        let inner = pmc_cli::Scenario::from_toml_str(text, "scenario", &base).or_value_error()?;
        Ok(Scenario { inner })
    }

    /// Build a scenario from a dict with the TOML's tables and keys, e.g.
    /// ``{"trajectory": {"kind": "adept", "frequency": 2.0}, "schedule": {"method": "smooth"}}``.
    #[classmethod]
    #[pyo3(signature = (data, base_dir = None))]
    fn from_dict(
        _cls: &Bound<'_, PyType>,
        data: &Bound<'_, PyDict>,
        base_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        // Read directly (numpy numbers accepted, every refusal naming its key path), typed once
        // through serde for the key path of a wrong type, then as TOML text for the file's own
        // checks and path resolution.
        let json = py_data(data.as_any(), "")?;
        settings_from_json::<pmc_cli::Scenario>("scenario", json.clone())?;
        let value: toml::Value = serde_path_to_error::deserialize(json).map_err(|e| {
            value_error(format!(
                "{} (TOML has no null: leave the key out instead)",
                crate::convert::path_message("scenario", &e)
            ))
        })?;
        let text = toml::to_string(&value).or_invalid()?;
        let base = base_dir.unwrap_or_default();
        let inner = pmc_cli::Scenario::from_toml_str(&text, "scenario", &base).or_value_error()?;
        Ok(Scenario { inner })
    }

    /// The scenario as TOML, every default filled in (what :func:`pmc.run` runs).
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml_string().or_value_error()
    }

    /// The scenario as a dict of the TOML's tables, every default filled in (through the TOML
    /// value, so that unset options are absent rather than ``None``).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = toml::Value::try_from(&self.inner).or_invalid()?;
        json_loads(py, &serde_json::to_string(&value).or_invalid()?)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("from_toml_str")?;
        Ok((ctor, (slf.get().to_toml()?,)))
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(trajectory={}, schedule={}, controller={}, sweep={})",
            match &self.inner.trajectory {
                pmc_cli::scenario::TrajectorySpec::Adept(a) => format!("adept {} Hz", a.frequency),
                pmc_cli::scenario::TrajectorySpec::Csv(c) => format!("csv {}", c.path.display()),
            },
            self.inner
                .schedule
                .as_ref()
                .map_or("none".to_string(), |s| s.settings.method.to_string()),
            self.inner
                .controller
                .as_ref()
                .map_or("none".to_string(), |c| format!("{:?}", c.kind)
                    .to_lowercase()),
            self.inner.sweep.is_some(),
        )
    }
}

/// The result of :func:`pmc.run`: the summary (the same object as ``pmc run --json``), the
/// computed trajectories, the schedule if any, and writers of the outputs.
#[pyclass(module = "pmc._pmc", name = "Report", frozen)]
pub struct Report {
    inner: pipeline::Report,
}

#[pymethods]
impl Report {
    /// dict: The run's key figures, the object ``pmc run --json`` prints (its ``outputs`` lists
    /// the files written: none until :meth:`write_outputs`).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.summary_json()?)
    }

    /// The summary as JSON text (what ``pmc run --json`` prints).
    fn summary_json(&self) -> PyResult<String> {
        self.inner.summary.to_json().or_invalid()
    }

    /// str: The summary as the table ``pmc run`` prints.
    #[getter]
    fn text(&self) -> String {
        self.inner.summary.to_string()
    }

    /// Scenario: The scenario that was run.
    #[getter]
    fn scenario(&self) -> Scenario {
        Scenario {
            inner: self.inner.scenario.clone(),
        }
    }

    /// Robot: The robot of the run.
    #[getter]
    fn robot(&self) -> Robot {
        Robot::from_params(self.inner.trace.robot.clone())
    }

    /// CartesianTrajectory: The reference (the scheduled trajectory if the scenario schedules).
    #[getter]
    fn trajectory(&self) -> CartesianTrajectory {
        self.inner.trace.cartesian.clone().into()
    }

    /// JointTrajectory: Motor angles, speeds and accelerations along :attr:`trajectory`.
    #[getter]
    fn joint_trajectory(&self) -> JointTrajectory {
        self.inner.trace.joint.clone().into()
    }

    /// Schedule or None: The schedule, if the scenario has ``[schedule]``.
    #[getter]
    fn schedule(&self) -> Option<Schedule> {
        self.inner.trace.schedule.clone().map(Schedule::from)
    }

    /// Write the MCAP trace (every channel ``pmc run`` writes, with the scenario, robot and
    /// version as metadata) to ``path``, whole or not at all.
    ///
    /// The path must be a regular file or a new path, and not the robot file or the CSV
    /// trajectory of the run (``FileAccessError`` otherwise). Ctrl-C stops a large trace
    /// within milliseconds and leaves no file (``KeyboardInterrupt``); a write that completes
    /// returns normally.
    fn write_mcap(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let report = &self.inner;
        crate::convert::interruptible_write(py, || pipeline::write_mcap(report, Path::new(&path)))
    }

    /// Write the files the scenario's ``[output]`` asks for, as ``pmc run`` does, and return
    /// their paths.
    fn write_outputs(&self, py: Python<'_>) -> PyResult<Vec<PathBuf>> {
        let mut report = self.inner.clone();
        crate::convert::interruptible_write(py, || pipeline::write_outputs(&mut report))?;
        Ok(report.summary.outputs)
    }

    /// A report pickles as the scenario that produced it: unpickling (``pickle``, ``copy``,
    /// multiprocessing) runs :func:`pmc.run` on it again. Runs are deterministic, so the copy
    /// equals the original (its summary to the bit but the wall times, its trajectories
    /// exactly); it costs a run, and a CSV trajectory must still be readable where it is
    /// unpickled. (A `pipeline::Report` has no serde form to restore without running: its
    /// summary holds static motor names.)
    /// Rebuild from :meth:`__reduce__`'s state (pickling).
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Report {
            inner: from_state("Report", state, crate::state::check_report)?,
        })
    }

    /// Pickle through serde (exact): the scenario, the summary and every computed sample, so
    /// that the copy writes the same trace and outputs without running again.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("_from_state")?;
        Ok((ctor, (state_of(&slf.get().inner)?,)))
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        Report {
            inner: self.inner.clone(),
        }
    }

    fn __repr__(&self) -> String {
        format!("Report({})", self.inner.summary.trajectory.source)
    }
}

/// Run a scenario as ``pmc run`` does, without writing anything (see
/// :meth:`Report.write_outputs`, :meth:`Report.write_mcap`).
///
/// Raises
/// ------
/// PmcError
///     The subclass names the failure: ``UnreachablePoseError``, ``InvalidSettingError``,
///     ``SimulationDivergedError``, ``InfeasibleScheduleError``, ...
#[pyfunction]
pub fn run(py: Python<'_>, scenario: &Scenario) -> PyResult<Report> {
    let s = &scenario.inner;
    let inner = interruptible(py, || pipeline::compute(s, &NoProgress))?;
    Ok(Report { inner })
}
