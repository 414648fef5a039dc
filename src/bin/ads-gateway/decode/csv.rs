//! `decode --format csv --out DIR`: one CSV file per DBC message,
//! `DIR/<message>.csv`, with a header `t,<signal>,...` in DBC order; `t` is
//! the log time in Unix seconds with the log's decimals, values as in the
//! JSON output (integers for integral scaling, Python `repr` floats), empty
//! for signals the frame does not carry. Units are not in the CSV (the
//! Parquet output keeps them).

use std::collections::HashMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use ads_gateway::can::candump::LogRecord;
use ads_gateway::can::dbc::Message;
use anyhow::Context as _;

use crate::decode::json::{push_time, push_value};
use crate::decode::outcome::Outcome;
use crate::decode::table::{file_safe, row_of};
use crate::decode::text::precision_for;
use crate::decode::Sink;

pub struct CsvTables {
    dir: PathBuf,
    files: HashMap<String, BufWriter<File>>,
    line: String,
}

impl CsvTables {
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self {
            dir: dir.to_owned(),
            files: HashMap::new(),
            line: String::with_capacity(256),
        })
    }

    fn file_for(&mut self, message: &Message) -> anyhow::Result<&mut BufWriter<File>> {
        if !self.files.contains_key(&message.name) {
            let path = self.dir.join(format!("{}.csv", file_safe(&message.name)));
            let file =
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            let mut out = BufWriter::new(file);
            let mut header = String::from("t");
            for signal in &message.signals {
                header.push(',');
                header.push_str(&signal.name);
            }
            writeln!(out, "{header}")
                .with_context(|| format!("cannot write {}", path.display()))?;
            self.files.insert(message.name.clone(), out);
        }
        self.files
            .get_mut(&message.name)
            .context("CSV table vanished")
    }
}

impl Sink for CsvTables {
    fn frame(&mut self, record: &LogRecord, outcome: &Outcome<'_>) -> anyhow::Result<bool> {
        let Some((message, row)) = row_of(outcome) else {
            return Ok(true);
        };
        let mut line = std::mem::take(&mut self.line);
        line.clear();
        push_time(&mut line, record.time, precision_for(record));
        for value in row {
            line.push(',');
            if let Some(value) = value {
                push_value(&mut line, value);
            }
        }
        let result = writeln!(self.file_for(message)?, "{line}").context("cannot write CSV");
        self.line = line;
        result.map(|()| true)
    }

    fn drops(&mut self, _dropped: u64) -> anyhow::Result<bool> {
        Ok(true)
    }

    fn finish(self: Box<Self>) -> anyhow::Result<()> {
        for (name, mut out) in self.files {
            out.flush()
                .with_context(|| format!("cannot write the CSV of {name}"))?;
        }
        Ok(())
    }
}
