//! `pmc.StudyPlan` and `pmc.StudyStore`: the design studies of `pmc-cli` (`pmc study`), for
//! `pmc.study` (python/pmc/study.py) to run locally or map over a Dask cluster. A plan is the
//! checked study; its points run without the GIL and come back as the store's JSON records, which
//! any process can commit and from which the plan builds the table. Nothing is computed here.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use pmc_cli::pipeline::NoProgress;
use pmc_cli::study::table::{Column, Table};
use pmc_cli::study::{Record, RunOptions, Store, Study};

use crate::convert::{interruptible, value_error, OrInvalid, OrValueError};

/// A checked design study: the scenario TOML with its ``[study]`` section, its points drawn.
///
/// Build it from the TOML text and the directory its relative paths are resolved against (the
/// scenario file's). Pickles as that text, so that it ships to other processes.
#[pyclass(module = "pmc._pmc", name = "StudyPlan", frozen)]
pub struct StudyPlan {
    text: String,
    base_dir: PathBuf,
    study: Study,
}

#[pymethods]
impl StudyPlan {
    #[new]
    #[pyo3(signature = (text, base_dir = None))]
    fn new(text: String, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let base_dir = base_dir.unwrap_or_default();
        let scenario =
            pmc_cli::Scenario::from_toml_str(&text, "study", &base_dir).or_value_error()?;
        let study = Study::new(&scenario, "study").or_value_error()?;
        Ok(StudyPlan {
            text,
            base_dir,
            study,
        })
    }

    fn __len__(&self) -> usize {
        self.study.points.len()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String, PathBuf))> {
        let me = slf.get();
        Ok((
            slf.get_type().into_any(),
            (me.text.clone(), me.base_dir.clone()),
        ))
    }

    /// The parameter keys, in column order.
    #[getter]
    fn parameters(&self) -> Vec<String> {
        self.study
            .parameters
            .iter()
            .map(|p| p.key.clone())
            .collect()
    }

    /// The store key of every point, in point order.
    fn keys(&self) -> Vec<String> {
        (0..self.study.points.len())
            .map(|i| self.study.key(i))
            .collect()
    }

    /// Run the points at ``indices`` (all by default) on ``threads`` threads (default: one per
    /// core; every parallel section of a point runs on them), without the GIL; with ``store``, the points already there are read, the others
    /// committed as they finish. Returns their records (JSON text), in the order given. Ctrl-C
    /// raises ``KeyboardInterrupt`` (the finished points stay stored).
    #[pyo3(signature = (indices = None, threads = None, store = None))]
    fn run(
        &self,
        py: Python<'_>,
        indices: Option<Vec<usize>>,
        threads: Option<usize>,
        store: Option<PathBuf>,
    ) -> PyResult<Vec<String>> {
        let indices = indices.unwrap_or_else(|| (0..self.study.points.len()).collect());
        let options = RunOptions {
            threads: threads.unwrap_or(0),
            store,
        };
        let study = &self.study;
        let ran = interruptible(py, || {
            pmc_cli::study::run_points(study, &indices, &options, &NoProgress)
        })?;
        ran.records
            .iter()
            .map(|r| serde_json::to_string(r).or_invalid())
            .collect()
    }

    /// Run a batch of points on ``threads`` threads (default one), without the GIL and without
    /// a store: the work of one Dask task (the worker's threads run several at once). Every
    /// parallel section of a point runs on those threads. Returns their records (JSON text).
    #[pyo3(signature = (indices, threads = 1))]
    fn run_batch(
        &self,
        py: Python<'_>,
        indices: Vec<usize>,
        threads: usize,
    ) -> PyResult<Vec<String>> {
        if threads == 0 {
            return Err(value_error(
                "threads = 0: a batch runs on at least one thread",
            ));
        }
        let options = RunOptions {
            threads,
            store: None,
        };
        let study = &self.study;
        let ran = py
            .detach(|| pmc_cli::study::run_points(study, &indices, &options, &NoProgress))
            .or_value_error()?;
        ran.records
            .iter()
            .map(|r| serde_json::to_string(r).or_invalid())
            .collect()
    }

    /// The table of the records of every point, in point order, as a dict of columns (lists,
    /// ``None`` where a value is missing), in the order of ``pmc study``'s table.
    fn table<'py>(&self, py: Python<'py>, records: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
        if records.len() != self.study.points.len() {
            return Err(value_error(format!(
                "{} records for a study of {} points",
                records.len(),
                self.study.points.len()
            )));
        }
        let records: Vec<Record> = records
            .iter()
            .map(|r| serde_json::from_str(r).map_err(|e| value_error(format!("record: {e}"))))
            .collect::<PyResult<_>>()?;
        let table = Table::new(&self.study, &records);
        let out = PyDict::new(py);
        for (name, column) in &table.columns {
            match column {
                Column::Int(v) => out.set_item(name, v)?,
                Column::Float(v) => out.set_item(name, v)?,
                Column::Bool(v) => out.set_item(name, v)?,
                Column::Text(v) => out.set_item(name, v)?,
            }
        }
        Ok(out)
    }
}

/// A study's store, open and locked by this process until closed (or collected): one JSON record
/// per finished point (see ``docs/study.md``). A second open of the same store, here or in
/// another process, raises ``InvalidSettingError``.
#[pyclass(module = "pmc._pmc", name = "StudyStore")]
pub struct StudyStore {
    store: Option<Store>,
}

impl StudyStore {
    fn open(&self) -> PyResult<&Store> {
        self.store
            .as_ref()
            .ok_or_else(|| value_error("the study store is closed"))
    }
}

#[pymethods]
impl StudyStore {
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        Ok(StudyStore {
            store: Some(Store::open(&path).or_value_error()?),
        })
    }

    /// The record under ``key`` (JSON text), or ``None``.
    fn get(&self, key: &str) -> PyResult<Option<String>> {
        Ok(self
            .open()?
            .get(key)
            .and_then(|r| serde_json::to_string(&r).ok()))
    }

    /// Commit a record (JSON text, as ``StudyPlan.run`` returns), atomically.
    fn put(&self, record: &str) -> PyResult<()> {
        let record: Record =
            serde_json::from_str(record).map_err(|e| value_error(format!("record: {e}")))?;
        self.open()?.put(&record).or_value_error()
    }

    /// Release the lock.
    fn close(&mut self) {
        self.store = None;
    }
}
