//! `ads-gateway decode`: decode a bus log (candump, Vector ASC or BLF) with
//! DBC files, like `cantools decode`: as text or JSON lines on stdout, or as
//! tables (CSV, Parquet) in a folder.
//!
//! Bad input never stops the run: a malformed log line (or BLF object) is
//! reported on stderr with its position and skipped, an undecodable frame is
//! reported in the output; a summary on stderr counts both. The exit status
//! is non-zero only when the log cannot be opened or read, a DBC cannot be
//! loaded, or the output cannot be written.

pub mod csv;
pub mod filter;
pub mod json;
pub mod outcome;
pub mod parquet;
pub mod signal_value;
pub mod table;
pub mod text;

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use ads_gateway::can::candump::LogRecord;
use ads_gateway::can::dbc::Database;
use ads_gateway::can::logformat::{LogError, LogSource, Position};
use anyhow::Context as _;

use crate::decode::filter::{parse_id, FrameFilter};
use crate::decode::outcome::{Outcome, Tally};
use crate::decode::{
    csv as decode_csv, json as decode_json, parquet as decode_parquet, text as decode_text,
};
use crate::input_format::InputArgs;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One line per frame as `cantools decode --single-line` prints it.
    Text,
    /// One JSON object per line (every frame, and `DROPCOUNT` reports).
    Jsonl,
    /// One CSV file per message in `--out DIR` (decoded frames only).
    Csv,
    /// Parquet tables in `--out DIR`, Hive-partitioned by message and date
    /// (decoded frames only).
    Parquet,
}

#[derive(Debug, clap::Args)]
pub struct DecodeArgs {
    /// DBC file to decode with; repeat for several (their ids must not
    /// overlap). Default: the built-in dbc/ads.dbc.
    #[arg(long = "dbc", value_name = "FILE")]
    pub dbc: Vec<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Folder for the tables of `--format csv|parquet` (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Only frames with this CAN id (`0x100` or `256`); repeatable.
    #[arg(long = "id", value_name = "ID", value_parser = parse_id)]
    pub ids: Vec<u32>,
    /// Only frames of this DBC message; repeatable (with `--id`: either).
    #[arg(long = "message", value_name = "NAME")]
    pub messages: Vec<String>,
    #[command(flatten)]
    pub input: InputArgs,
    /// Log to read; `-` for standard input.
    #[arg(value_name = "LOG", default_value = "-")]
    pub log: PathBuf,
}

/// Where decoded frames go.
pub trait Sink {
    /// One frame; `Ok(false)` when the reader of the output went away.
    fn frame(&mut self, record: &LogRecord, outcome: &Outcome<'_>) -> anyhow::Result<bool>;
    /// A `DROPCOUNT` report of `dropped` frames, before the next frame.
    fn drops(&mut self, dropped: u64) -> anyhow::Result<bool>;
    fn finish(self: Box<Self>) -> anyhow::Result<()>;
}

pub fn run(args: &DecodeArgs) -> anyhow::Result<()> {
    let database = load_database(&args.dbc)?;
    let filter = FrameFilter::new(&args.ids, &args.messages, &database)?;
    let source = args.log.display().to_string();
    let source = if source == "-" {
        "<stdin>".into()
    } else {
        source
    };
    let format = args.input.format_of(&args.log);
    let mut bar = indicatif::ProgressBar::hidden();
    let mut reader = if args.log == Path::new("-") {
        LogSource::open(&args.log, format, args.input.names())
            .with_context(|| format!("cannot open log {source}"))?
    } else {
        let file = File::open(&args.log).with_context(|| format!("cannot open log {source}"))?;
        bar = crate::progress::reading(&file, "decode");
        let input: Box<dyn BufRead> = Box::new(BufReader::new(bar.wrap_read(file)));
        LogSource::new(input, format, args.input.names())
    };
    let mut sink = open_sink(args)?;
    let mut tally = Tally::default();
    let mut read_error = None;
    let mut drops_seen = 0;

    loop {
        let item = reader.next();
        if reader.reported_drops() > drops_seen {
            let dropped = reader.reported_drops() - drops_seen;
            drops_seen = reader.reported_drops();
            if !sink.drops(dropped)? {
                break;
            }
        }
        let record = match item {
            None => break,
            Some(Ok(record)) => record,
            Some(Err(e)) if e.is_malformed() => {
                report_malformed(&source, reader.unit_name(), &e);
                continue;
            }
            Some(Err(e)) => {
                read_error = Some(e);
                break;
            }
        };
        if !filter.keeps(&record, &database) {
            continue;
        }
        let outcome = Outcome::of(&database, &record);
        tally.count(&outcome);
        if !sink.frame(&record, &outcome)? {
            break; // the reader of our output went away (`| head`)
        }
    }
    sink.finish()?;
    bar.finish_and_clear();
    eprintln!(
        "{}",
        summary(
            &tally,
            reader.malformed_count(),
            reader.unit_name(),
            reader.reported_drops()
        )
    );
    match read_error {
        Some(e) => Err(anyhow::anyhow!("reading {source} failed at {e}")),
        None => Ok(()),
    }
}

fn open_sink(args: &DecodeArgs) -> anyhow::Result<Box<dyn Sink>> {
    let out_dir = || -> anyhow::Result<&Path> {
        args.out
            .as_deref()
            .context("--format csv and parquet write tables: give the folder with --out DIR")
    };
    Ok(match args.format {
        Format::Text | Format::Jsonl => Box::new(LineSink {
            out: BufWriter::new(io::stdout().lock()),
            format: args.format,
        }),
        Format::Csv => Box::new(decode_csv::CsvTables::create(out_dir()?)?),
        Format::Parquet => Box::new(decode_parquet::ParquetTables::create(out_dir()?)?),
    })
}

/// Text or JSON lines on stdout.
struct LineSink {
    out: BufWriter<io::StdoutLock<'static>>,
    format: Format,
}

impl Sink for LineSink {
    fn frame(&mut self, record: &LogRecord, outcome: &Outcome<'_>) -> anyhow::Result<bool> {
        let line = match self.format {
            Format::Jsonl => decode_json::render(record, outcome),
            _ => decode_text::render(record, outcome),
        };
        write_line(&mut self.out, &line)
    }

    fn drops(&mut self, dropped: u64) -> anyhow::Result<bool> {
        match self.format {
            Format::Jsonl => write_line(&mut self.out, &decode_json::render_drops(dropped)),
            _ => Ok(true),
        }
    }

    fn finish(mut self: Box<Self>) -> anyhow::Result<()> {
        flush_quietly_on_broken_pipe(&mut self.out)
    }
}

fn load_database(paths: &[PathBuf]) -> anyhow::Result<Database> {
    if paths.is_empty() {
        return Ok(Database::builtin_ads());
    }
    Database::from_files(paths).context("cannot load DBC")
}

fn report_malformed(source: &str, unit: &str, e: &LogError) {
    let at = match e.position() {
        Position::Line(n) => format!("{n}"),
        Position::Byte(n) => format!("byte {n}"),
    };
    eprintln!(
        "{source}:{at}: skipped malformed {unit}: {}",
        e.description()
    );
}

/// Writes one line; `Ok(false)` when stdout was closed by its reader.
fn write_line(out: &mut impl Write, line: &str) -> anyhow::Result<bool> {
    match writeln!(out, "{line}") {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e).context("cannot write output"),
    }
}

fn flush_quietly_on_broken_pipe(out: &mut impl Write) -> anyhow::Result<()> {
    match out.flush() {
        Err(e) if e.kind() != io::ErrorKind::BrokenPipe => Err(e).context("cannot write output"),
        _ => Ok(()),
    }
}

/// `summary: 12 frames (9 decoded, 1 unknown id, 2 decode errors), 2 malformed lines`
pub fn summary(tally: &Tally, malformed: usize, unit: &str, reported_drops: u64) -> String {
    let mut parts = vec![
        format!("{} decoded", tally.decoded),
        format!("{} unknown id", tally.unknown),
        format!("{} decode errors", tally.decode_errors),
    ];
    if tally.remote > 0 {
        parts.push(format!("{} remote requests", tally.remote));
    }
    if tally.error_frames > 0 {
        parts.push(format!("{} error frames", tally.error_frames));
    }
    let mut text = format!(
        "summary: {} frames ({}), {} malformed {unit}s",
        tally.frames,
        parts.join(", "),
        malformed
    );
    if reported_drops > 0 {
        text.push_str(&format!(
            ", {reported_drops} frames dropped by the kernel while logging (DROPCOUNT)"
        ));
    }
    text
}
