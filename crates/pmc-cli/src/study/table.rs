//! The table of a study: one row per point (inputs, status, metrics, pmc version, robot hash,
//! store key), as typed columns.
//!
//! Columns, in order: `point` (index), one per parameter (its key; numbers or names), `status`
//! (`ok` or `failed`), `error`, with `placement = "auto"` the cycle's centre `placement_x_m`,
//! `placement_y_m`, `placement_z_m`, the [`Metrics`] flattened (per-motor figures suffixed `_1L`,
//! `_1R`, `_2L`, `_2R`; per-limit frequencies as `peak_torque_hz_*`, `speed_hz_*`,
//! `rms_torque_hz_*`), `pmc_version`, `robot_hash`, `key`. A missing value (a failed point's
//! metrics, a closed-loop figure without a controller, a limit not found) is empty.
//!
//! Written as CSV or (feature `parquet`, on with `cli`) as Parquet: `point` a required INT64,
//! numbers optional DOUBLE, flags optional BOOLEAN, text optional UTF-8 strings; missing values
//! are nulls.

use std::path::Path;

use super::{Metrics, Record, Status, Study, Value};
use crate::error::CliError;
use crate::MOTOR_IDS;

/// One column's cells.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Integers.
    Int(Vec<i64>),
    /// Numbers, some missing.
    Float(Vec<Option<f64>>),
    /// Booleans, some missing.
    Bool(Vec<Option<bool>>),
    /// Text, some missing.
    Text(Vec<Option<String>>),
}

/// Named columns of equal length.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Table {
    /// The columns, in order.
    pub columns: Vec<(String, Column)>,
}

/// The metric columns: name and how to read it.
type Getter = Box<dyn Fn(&Metrics) -> Cell>;
enum Cell {
    F(Option<f64>),
    B(bool),
    T(Option<String>),
}

fn metric_columns() -> Vec<(String, Getter)> {
    let mut cols: Vec<(String, Getter)> = vec![
        ("reachable".into(), Box::new(|m| Cell::B(m.reachable))),
        (
            "worst_condition".into(),
            Box::new(|m| Cell::F(Some(m.worst_condition))),
        ),
    ];
    type Arr = fn(&Metrics) -> &[f64; 4];
    let arrays: [(&str, Arr); 3] = [
        ("peak_torque_nm", |m| &m.peak_torque_nm),
        ("rms_torque_nm", |m| &m.rms_torque_nm),
        ("peak_speed_rad_s", |m| &m.peak_speed_rad_s),
    ];
    for (name, get) in arrays {
        for (i, id) in MOTOR_IDS.iter().enumerate() {
            cols.push((
                format!("{name}_{id}"),
                Box::new(move |m| Cell::F(Some(get(m)[i]))),
            ));
        }
    }
    cols.push(("limits_ok".into(), Box::new(|m| Cell::B(m.limits_ok))));
    cols.push((
        "max_frequency_unscheduled_hz".into(),
        Box::new(|m| Cell::F(m.max_frequency_unscheduled_hz)),
    ));
    cols.push((
        "max_frequency_scheduled_hz".into(),
        Box::new(|m| Cell::F(m.max_frequency_scheduled_hz)),
    ));
    for (i, limit) in ["peak_torque", "speed", "rms_torque"].iter().enumerate() {
        cols.push((
            format!("{limit}_hz_unscheduled"),
            Box::new(move |m| Cell::F(m.limit_unscheduled_hz[i])),
        ));
        cols.push((
            format!("{limit}_hz_scheduled"),
            Box::new(move |m| Cell::F(m.limit_scheduled_hz[i])),
        ));
    }
    cols.push((
        "limited_by_unscheduled".into(),
        Box::new(|m| Cell::T(m.limited_by_unscheduled.clone())),
    ));
    cols.push((
        "limited_by_scheduled".into(),
        Box::new(|m| Cell::T(m.limited_by_scheduled.clone())),
    ));
    cols.push((
        "tracking_error_max_mm".into(),
        Box::new(|m| Cell::F(m.tracking_error_max_mm)),
    ));
    cols.push((
        "tracking_error_rms_mm".into(),
        Box::new(|m| Cell::F(m.tracking_error_rms_mm)),
    ));
    cols.push((
        "max_applied_torque_nm".into(),
        Box::new(|m| Cell::F(m.max_applied_torque_nm)),
    ));
    cols
}

fn text(records: &[Record], f: impl Fn(&Record) -> Option<String>) -> Column {
    Column::Text(records.iter().map(f).collect())
}

impl Table {
    /// The table of a study's records, in point order (`records[i]` is point `i`).
    pub fn new(study: &Study, records: &[Record]) -> Table {
        let mut columns = vec![(
            "point".to_string(),
            Column::Int((0..records.len() as i64).collect()),
        )];
        for (j, p) in study.parameters.iter().enumerate() {
            let numeric = matches!(
                p.levels,
                super::Levels::Numbers(_) | super::Levels::Range { .. }
            );
            let cell = |r: &Record| r.inputs.get(j).map(|(_, v)| v.clone());
            let column = if numeric {
                Column::Float(
                    records
                        .iter()
                        .map(|r| match cell(r) {
                            Some(Value::Number(x)) => Some(x),
                            _ => None,
                        })
                        .collect(),
                )
            } else {
                text(records, |r| match cell(r) {
                    Some(Value::Name(s)) => Some(s),
                    _ => None,
                })
            };
            columns.push((p.key.clone(), column));
        }
        columns.push((
            "status".into(),
            text(records, |r| {
                Some(match r.status {
                    Status::Ok => "ok".into(),
                    Status::Failed => "failed".into(),
                })
            }),
        ));
        columns.push(("error".into(), text(records, |r| r.error.clone())));
        if study.placement == super::PlacementMode::Auto {
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                let cells = records
                    .iter()
                    .map(|r| r.metrics.as_ref().and_then(|m| m.placement_m).map(|c| c[i]));
                columns.push((
                    format!("placement_{axis}_m"),
                    Column::Float(cells.collect()),
                ));
            }
        }
        for (name, get) in metric_columns() {
            let cells: Vec<Option<Cell>> = records
                .iter()
                .map(|r| r.metrics.as_ref().map(&get))
                .collect();
            let column = match get(&Metrics::default()) {
                Cell::B(_) => Column::Bool(
                    cells
                        .into_iter()
                        .map(|c| match c {
                            Some(Cell::B(b)) => Some(b),
                            _ => None,
                        })
                        .collect(),
                ),
                Cell::T(_) => Column::Text(
                    cells
                        .into_iter()
                        .map(|c| match c {
                            Some(Cell::T(t)) => t,
                            _ => None,
                        })
                        .collect(),
                ),
                Cell::F(_) => Column::Float(
                    cells
                        .into_iter()
                        .map(|c| match c {
                            Some(Cell::F(x)) => x,
                            _ => None,
                        })
                        .collect(),
                ),
            };
            columns.push((name, column));
        }
        columns.push((
            "pmc_version".into(),
            text(records, |r| Some(r.version.clone())),
        ));
        columns.push((
            "robot_hash".into(),
            text(records, |r| Some(r.robot_hash.clone())),
        ));
        columns.push(("key".into(), text(records, |r| Some(r.key.clone()))));
        Table { columns }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |(_, c)| match c {
            Column::Int(v) => v.len(),
            Column::Float(v) => v.len(),
            Column::Bool(v) => v.len(),
            Column::Text(v) => v.len(),
        })
    }

    /// The table as CSV: a header line, then one line per row; numbers in Rust's shortest
    /// round-trip form, text quoted where it holds a comma, quote or line break.
    pub fn to_csv(&self) -> String {
        let quote = |s: &str| {
            if s.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        let header: Vec<String> = self.columns.iter().map(|(n, _)| quote(n)).collect();
        let mut out = header.join(",") + "\n";
        for i in 0..self.rows() {
            let cells: Vec<String> = self
                .columns
                .iter()
                .map(|(_, c)| match c {
                    Column::Int(v) => v[i].to_string(),
                    Column::Float(v) => v[i].map_or(String::new(), |x| x.to_string()),
                    Column::Bool(v) => v[i].map_or(String::new(), |b| b.to_string()),
                    Column::Text(v) => v[i].as_deref().map_or(String::new(), quote),
                })
                .collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }

    /// Write the table as Parquet (a `.parquet` path; needs the feature `parquet`) or CSV (any
    /// other).
    pub fn write(&self, path: &Path) -> Result<(), CliError> {
        match path.extension().and_then(|e| e.to_str()) {
            #[cfg(feature = "parquet")]
            Some("parquet") => self.write_parquet(path),
            #[cfg(not(feature = "parquet"))]
            Some("parquet") => Err(CliError::scenario(
                path.display().to_string(),
                "this build of pmc writes no Parquet (feature `parquet`); name a .csv table",
            )),
            _ => self.write_csv(path),
        }
    }

    /// Write the table as CSV, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), CliError> {
        pmc_kin::io::write_atomic(path, self.to_csv().as_bytes()).map_err(|e| CliError::io(path, e))
    }
}

#[cfg(feature = "parquet")]
impl Table {
    /// The Parquet schema: `point` a required INT64, numbers optional DOUBLE, flags optional
    /// BOOLEAN, text optional BYTE_ARRAY annotated as UTF-8 strings.
    fn parquet_schema(&self) -> parquet::errors::Result<parquet::schema::types::Type> {
        use parquet::basic::{LogicalType, Repetition, Type as Physical};
        use parquet::schema::types::Type;
        let fields = self
            .columns
            .iter()
            .map(|(name, c)| {
                let (physical, repetition) = match c {
                    Column::Int(_) => (Physical::INT64, Repetition::REQUIRED),
                    Column::Float(_) => (Physical::DOUBLE, Repetition::OPTIONAL),
                    Column::Bool(_) => (Physical::BOOLEAN, Repetition::OPTIONAL),
                    Column::Text(_) => (Physical::BYTE_ARRAY, Repetition::OPTIONAL),
                };
                let mut b =
                    Type::primitive_type_builder(name, physical).with_repetition(repetition);
                if matches!(c, Column::Text(_)) {
                    b = b.with_logical_type(Some(LogicalType::String));
                }
                b.build().map(std::sync::Arc::new)
            })
            .collect::<parquet::errors::Result<Vec<_>>>()?;
        Type::group_type_builder("study")
            .with_fields(fields)
            .build()
    }

    /// The table as a Parquet file (one row group, uncompressed, with `pmc_version` in its
    /// key-value metadata).
    pub fn to_parquet(&self) -> parquet::errors::Result<Vec<u8>> {
        use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
        use parquet::file::properties::WriterProperties;
        use parquet::file::writer::SerializedFileWriter;
        let props = WriterProperties::builder()
            .set_created_by(format!("pmc {}", crate::VERSION))
            .build();
        let schema = std::sync::Arc::new(self.parquet_schema()?);
        let mut out = Vec::new();
        let mut writer = SerializedFileWriter::new(&mut out, schema, std::sync::Arc::new(props))?;
        let mut group = writer.next_row_group()?;
        // Definition levels of an optional column: 1 where a value is present.
        fn split<T: Clone, U>(v: &[Option<T>], f: impl Fn(&T) -> U) -> (Vec<U>, Vec<i16>) {
            let values = v.iter().flatten().map(f).collect();
            (values, v.iter().map(|x| x.is_some() as i16).collect())
        }
        for (_, column) in &self.columns {
            let mut w = group
                .next_column()?
                .ok_or_else(|| parquet::errors::ParquetError::General("missing column".into()))?;
            match column {
                Column::Int(v) => {
                    w.typed::<Int64Type>().write_batch(v, None, None)?;
                }
                Column::Float(v) => {
                    let (values, def) = split(v, |x| *x);
                    w.typed::<DoubleType>()
                        .write_batch(&values, Some(&def), None)?;
                }
                Column::Bool(v) => {
                    let (values, def) = split(v, |x| *x);
                    w.typed::<BoolType>()
                        .write_batch(&values, Some(&def), None)?;
                }
                Column::Text(v) => {
                    let (values, def) = split(v, |s| ByteArray::from(s.as_str()));
                    w.typed::<ByteArrayType>()
                        .write_batch(&values, Some(&def), None)?;
                }
            }
            w.close()?;
        }
        group.close()?;
        writer.close()?;
        Ok(out)
    }

    /// Write the table as Parquet, atomically.
    pub fn write_parquet(&self, path: &Path) -> Result<(), CliError> {
        let bytes = self
            .to_parquet()
            .map_err(|e| CliError::scenario(path.display().to_string(), format!("parquet: {e}")))?;
        pmc_kin::io::write_atomic(path, &bytes).map_err(|e| CliError::io(path, e))
    }
}

#[cfg(all(test, feature = "parquet"))]
mod tests {
    use super::*;
    use parquet::file::reader::{FileReader, SerializedFileReader};

    #[test]
    fn parquet_reads_back_to_the_table() {
        let table = Table {
            columns: vec![
                ("point".into(), Column::Int(vec![0, 1, 2])),
                (
                    "geometry.gear_ratio".into(),
                    Column::Float(vec![Some(8.0), None, Some(0.1 + 0.2)]),
                ),
                (
                    "reachable".into(),
                    Column::Bool(vec![Some(true), None, Some(false)]),
                ),
                (
                    "error".into(),
                    Column::Text(vec![None, Some("a, \"b\"".into()), None]),
                ),
            ],
        };
        let path = std::env::temp_dir().join(format!("pmc-table-{}.parquet", std::process::id()));
        table.write(&path).unwrap();
        let reader = SerializedFileReader::new(std::fs::File::open(&path).unwrap()).unwrap();
        std::fs::remove_file(&path).ok();
        let meta = reader.metadata().file_metadata();
        assert_eq!(meta.num_rows(), 3);
        let names: Vec<&str> = meta
            .schema_descr()
            .columns()
            .iter()
            .map(|c| c.name())
            .collect();
        assert_eq!(
            names,
            ["point", "geometry.gear_ratio", "reachable", "error"]
        );
        let rows: Vec<String> = reader
            .get_row_iter(None)
            .unwrap()
            .map(|r| r.unwrap().to_string())
            .collect();
        assert_eq!(
            rows,
            [
                "{point: 0, geometry.gear_ratio: 8.0, reachable: true, error: null}",
                "{point: 1, geometry.gear_ratio: null, reachable: null, error: \"a, \"b\"\"}",
                "{point: 2, geometry.gear_ratio: 0.30000000000000004, reachable: false, error: null}",
            ]
        );
        assert_eq!(
            table.to_csv().lines().nth(2).unwrap(),
            "1,,,\"a, \"\"b\"\"\""
        );
    }
}
