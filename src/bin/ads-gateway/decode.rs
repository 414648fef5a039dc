//! `ads-gateway decode`: decode a candump log with DBC files, like
//! `cantools decode`, as text or JSON lines.
//!
//! Bad input never stops the run: a malformed log line is reported on stderr
//! with its line number and skipped, an undecodable frame is reported in the
//! output; a summary on stderr counts both. The exit status is non-zero only
//! when the log cannot be opened or read, or a DBC cannot be loaded.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::PathBuf;

use ads_gateway::can::candump::{LineError, LogReader};
use ads_gateway::can::dbc::Database;
use anyhow::Context as _;

use crate::outcome::{Outcome, Tally};
use crate::{decode_json, decode_text};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// One line per frame as `cantools decode --single-line` prints it.
    Text,
    /// One JSON object per line.
    Jsonl,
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
    /// candump log to read; `-` for standard input.
    #[arg(value_name = "LOG", default_value = "-")]
    pub log: String,
}

pub fn run(args: &DecodeArgs) -> anyhow::Result<()> {
    let database = load_database(&args.dbc)?;
    let mut bar = indicatif::ProgressBar::hidden();
    let (input, source): (Box<dyn BufRead>, &str) = if args.log == "-" {
        (Box::new(io::stdin().lock()), "<stdin>")
    } else {
        let file =
            File::open(&args.log).with_context(|| format!("cannot open log {}", args.log))?;
        bar = crate::progress::reading(&file, "decode");
        (
            Box::new(BufReader::new(bar.wrap_read(file))),
            args.log.as_str(),
        )
    };
    let mut reader = LogReader::new(input);
    let mut out = BufWriter::new(io::stdout().lock());
    let mut tally = Tally::default();
    let mut read_error = None;

    for item in reader.by_ref() {
        let record = match item {
            Ok(record) => record,
            Err(e) if e.is_malformed() => {
                report_malformed(source, &e);
                continue;
            }
            Err(e) => {
                read_error = Some(e);
                break;
            }
        };
        let outcome = Outcome::of(&database, &record);
        tally.count(&outcome);
        let line = match args.format {
            Format::Text => decode_text::render(&record, &outcome),
            Format::Jsonl => decode_json::render(&record, &outcome),
        };
        if !write_line(&mut out, &line)? {
            break; // the reader of our output went away (`| head`)
        }
    }
    flush_quietly_on_broken_pipe(&mut out)?;
    bar.finish_and_clear();
    eprintln!(
        "{}",
        summary(&tally, reader.malformed_count(), reader.reported_drops())
    );
    match read_error {
        Some(e) => Err(anyhow::anyhow!("reading {source} failed at {e}")),
        None => Ok(()),
    }
}

fn load_database(paths: &[PathBuf]) -> anyhow::Result<Database> {
    if paths.is_empty() {
        return Ok(Database::builtin_ads());
    }
    Database::from_files(paths).context("cannot load DBC")
}

fn report_malformed(source: &str, e: &LineError) {
    eprintln!("{source}:{}: skipped malformed line: {}", e.line, e.kind);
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
pub fn summary(tally: &Tally, malformed: usize, reported_drops: u64) -> String {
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
        "summary: {} frames ({}), {} malformed lines",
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
