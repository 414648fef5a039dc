//! `decode --format parquet --out DIR`: a data lake of decoded frames, one
//! Parquet table per DBC message, Hive-partitioned so DuckDB, Spark or
//! pyarrow read a folder of decoded logs as one table per message:
//!
//! `DIR/message=<NAME>/date=<YYYY-MM-DD>/part-<N>.parquet`
//!
//! - `t`: the log time, INT64 `TIMESTAMP(NANOS, UTC)`; the date partition is
//!   its UTC date;
//! - one OPTIONAL column per signal in DBC order: INT64 for integral scaling,
//!   DOUBLE otherwise (value-table signals as their number); null where the
//!   frame does not carry the signal (multiplexing);
//! - units: the DBC unit of each signal is in the file's key-value metadata
//!   under `unit.<signal>` (Parquet schema elements have no metadata of their
//!   own; Arrow's per-field metadata would need the `arrow` crates).
//!
//! `N` is the first free number, so decoding several logs into one folder
//! adds files rather than overwriting. Rows are written in row groups of
//! [`ROW_GROUP_ROWS`].

use std::collections::HashMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ads_gateway::can::candump::LogRecord;
use ads_gateway::can::dbc::Message;
use ads_gateway::can::logformat::calendar::civil_from_days;
use anyhow::Context as _;
use parquet::basic::{LogicalType, Repetition, TimeUnit, Type as PhysicalType};
use parquet::data_type::{DoubleType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

use crate::decode::outcome::Outcome;
use crate::decode::signal_value::{has_integer_scaling, SignalValue};
use crate::decode::table::{file_safe, row_of};
use crate::decode::Sink;

/// Rows buffered per table before they are written as one row group.
pub const ROW_GROUP_ROWS: usize = 64 * 1024;

pub struct ParquetTables {
    dir: PathBuf,
    tables: HashMap<(String, i64), Table>,
}

/// One open `part-N.parquet` and its buffered rows.
struct Table {
    path: PathBuf,
    writer: SerializedFileWriter<File>,
    times: Vec<i64>,
    columns: Vec<Column>,
}

enum Column {
    Int { values: Vec<i64>, defined: Vec<i16> },
    Float { values: Vec<f64>, defined: Vec<i16> },
}

impl ParquetTables {
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self {
            dir: dir.to_owned(),
            tables: HashMap::new(),
        })
    }

    fn table_for(&mut self, message: &Message, day: i64) -> anyhow::Result<&mut Table> {
        let key = (message.name.clone(), day);
        if !self.tables.contains_key(&key) {
            let (year, month, date) = civil_from_days(day);
            let folder = self
                .dir
                .join(format!("message={}", file_safe(&message.name)))
                .join(format!("date={year:04}-{month:02}-{date:02}"));
            fs::create_dir_all(&folder)
                .with_context(|| format!("cannot create {}", folder.display()))?;
            let path = first_free_part(&folder);
            let table = Table::create(path, message)?;
            self.tables.insert(key.clone(), table);
        }
        self.tables.get_mut(&key).context("Parquet table vanished")
    }
}

fn first_free_part(folder: &Path) -> PathBuf {
    (0..)
        .map(|n| folder.join(format!("part-{n}.parquet")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| folder.join("part-0.parquet"))
}

impl Table {
    fn create(path: PathBuf, message: &Message) -> anyhow::Result<Self> {
        let schema = Arc::new(schema_of(message)?);
        let units = message
            .signals
            .iter()
            .filter(|s| !s.unit.is_empty())
            .map(|s| KeyValue::new(format!("unit.{}", s.name), s.unit.clone()))
            .collect();
        let properties = WriterProperties::builder()
            .set_created_by(format!("ads-gateway {}", env!("CARGO_PKG_VERSION")))
            .set_key_value_metadata(Some(units))
            .build();
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let writer = SerializedFileWriter::new(file, schema, Arc::new(properties))
            .with_context(|| format!("cannot start {}", path.display()))?;
        let columns = message
            .signals
            .iter()
            .map(|s| {
                if has_integer_scaling(s) {
                    Column::Int {
                        values: Vec::new(),
                        defined: Vec::new(),
                    }
                } else {
                    Column::Float {
                        values: Vec::new(),
                        defined: Vec::new(),
                    }
                }
            })
            .collect();
        Ok(Self {
            path,
            writer,
            times: Vec::new(),
            columns,
        })
    }

    fn push(&mut self, t_nanos: i64, row: &[Option<SignalValue>]) {
        self.times.push(t_nanos);
        for (column, value) in self.columns.iter_mut().zip(row) {
            match (column, value) {
                (Column::Int { values, defined }, Some(v)) => {
                    values.push(match *v {
                        SignalValue::Integer(i) => i,
                        // Integral scaling beyond 2^53: saturating, as f64 holds it.
                        SignalValue::Float(f) => f as i64,
                    });
                    defined.push(1);
                }
                (Column::Float { values, defined }, Some(v)) => {
                    values.push(match *v {
                        SignalValue::Integer(i) => i as f64,
                        SignalValue::Float(f) => f,
                    });
                    defined.push(1);
                }
                (Column::Int { defined, .. } | Column::Float { defined, .. }, None) => {
                    defined.push(0)
                }
            }
        }
    }

    fn write_row_group(&mut self) -> anyhow::Result<()> {
        if self.times.is_empty() {
            return Ok(());
        }
        let context = || format!("cannot write {}", self.path.display());
        let mut group = self.writer.next_row_group().with_context(context)?;
        let mut t = group.next_column()?.context("no `t` column")?;
        t.typed::<Int64Type>()
            .write_batch(&self.times, None, None)
            .with_context(context)?;
        t.close().with_context(context)?;
        for column in &self.columns {
            let mut writer = group.next_column()?.context("fewer columns than signals")?;
            match column {
                Column::Int { values, defined } => {
                    writer
                        .typed::<Int64Type>()
                        .write_batch(values, Some(defined), None)
                }
                Column::Float { values, defined } => {
                    writer
                        .typed::<DoubleType>()
                        .write_batch(values, Some(defined), None)
                }
            }
            .with_context(context)?;
            writer.close().with_context(context)?;
        }
        group.close().with_context(context)?;
        self.times.clear();
        for column in &mut self.columns {
            match column {
                Column::Int { values, defined } => {
                    values.clear();
                    defined.clear();
                }
                Column::Float { values, defined } => {
                    values.clear();
                    defined.clear();
                }
            }
        }
        Ok(())
    }
}

fn schema_of(message: &Message) -> anyhow::Result<Type> {
    let mut fields = vec![Arc::new(
        Type::primitive_type_builder("t", PhysicalType::INT64)
            .with_repetition(Repetition::REQUIRED)
            .with_logical_type(Some(LogicalType::timestamp(true, TimeUnit::NANOS)))
            .build()?,
    )];
    for signal in &message.signals {
        let physical = if has_integer_scaling(signal) {
            PhysicalType::INT64
        } else {
            PhysicalType::DOUBLE
        };
        fields.push(Arc::new(
            Type::primitive_type_builder(&signal.name, physical)
                .with_repetition(Repetition::OPTIONAL)
                .build()?,
        ));
    }
    Ok(Type::group_type_builder("schema")
        .with_fields(fields)
        .build()?)
}

impl Sink for ParquetTables {
    fn frame(&mut self, record: &LogRecord, outcome: &Outcome<'_>) -> anyhow::Result<bool> {
        let Some((message, row)) = row_of(outcome) else {
            return Ok(true);
        };
        let t_nanos = record
            .time
            .secs
            .saturating_mul(1_000_000_000)
            .saturating_add(i64::from(record.time.nanos));
        let day = record.time.secs.div_euclid(86_400);
        let table = self.table_for(message, day)?;
        table.push(t_nanos, &row);
        if table.times.len() >= ROW_GROUP_ROWS {
            table.write_row_group()?;
        }
        Ok(true)
    }

    fn drops(&mut self, _dropped: u64) -> anyhow::Result<bool> {
        Ok(true)
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        for (_, mut table) in self.tables {
            table.write_row_group()?;
            let path = table.path.clone();
            table
                .writer
                .close()
                .with_context(|| format!("cannot finish {}", path.display()))?;
        }
        Ok(())
    }
}
