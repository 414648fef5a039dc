//! One reader for every log format `decode` and `replay` accept: candump,
//! Vector ASC and Vector BLF, chosen by [`InputFormat`].

use std::fs::File;
use std::io::{self, BufRead, BufReader};
use std::path::Path;

use super::asc::AscReader;
use super::blf::BlfReader;
use super::error::LogError;
use crate::can::candump::{LogReader, LogRecord, LogRecordRef};

/// The format of a bus log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFormat {
    /// candump `-l` (also with python-can's ` R`/` T` direction suffix).
    Candump,
    /// Vector ASC text trace.
    Asc,
    /// Vector BLF binary log.
    Blf,
}

impl InputFormat {
    /// By file extension (`.asc`, `.blf`, any case); candump otherwise.
    pub fn from_path(path: &Path) -> Self {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("asc") => InputFormat::Asc,
            Some("blf") => InputFormat::Blf,
            _ => InputFormat::Candump,
        }
    }
}

/// How frames of logs that number channels (ASC, BLF) get an interface name.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum ChannelNames {
    /// Channel N is `can{N-1}` (python-can numbers channels from 0).
    #[default]
    Numbered,
    /// Every channel gets this name.
    Fixed(String),
}

impl ChannelNames {
    /// The interface name of 1-based channel `channel`.
    pub fn name(&self, channel: u32) -> String {
        match self {
            ChannelNames::Numbered => format!("can{}", channel.saturating_sub(1)),
            ChannelNames::Fixed(name) => name.clone(),
        }
    }
}

/// Bytes read from the input before it is parsed.
const READ_BUFFER_BYTES: usize = 1 << 16;

/// A log of any [`InputFormat`]: an iterator of records in which bad input
/// is an `Err` item (counted, and the next item goes on) and a read error
/// ends the log.
#[derive(Debug)]
pub struct LogSource<R: BufRead> {
    reader: Reader<R>,
    /// The last ASC/BLF record, lent out by [`LogSource::next_record`].
    held: Option<LogRecord>,
}

#[derive(Debug)]
enum Reader<R: BufRead> {
    Candump(LogReader<R>),
    Asc(AscReader<R>),
    Blf(BlfReader<R>),
}

impl LogSource<Box<dyn BufRead>> {
    /// Opens a file, or standard input for `-`.
    pub fn open(path: &Path, format: InputFormat, names: ChannelNames) -> io::Result<Self> {
        let input: Box<dyn BufRead> = if path == Path::new("-") {
            Box::new(BufReader::with_capacity(READ_BUFFER_BYTES, io::stdin()))
        } else {
            let file = File::open(path)?;
            Box::new(BufReader::with_capacity(READ_BUFFER_BYTES, file))
        };
        Ok(Self::new(input, format, names))
    }
}

impl<R: BufRead> LogSource<R> {
    pub fn new(input: R, format: InputFormat, names: ChannelNames) -> Self {
        let reader = match format {
            InputFormat::Candump => Reader::Candump(LogReader::new(input)),
            InputFormat::Asc => Reader::Asc(AscReader::new(input, names)),
            InputFormat::Blf => Reader::Blf(BlfReader::new(input, names)),
        };
        LogSource { reader, held: None }
    }

    /// The next record with its interface name borrowed: candump lines are
    /// parsed in place (nothing allocated per line, as
    /// [`LogReader::next_record`]); ASC and BLF records are read whole and
    /// lent from the source until the next call.
    pub fn next_record(&mut self) -> Option<Result<LogRecordRef<'_>, LogError>> {
        let item = match &mut self.reader {
            Reader::Candump(r) => return r.next_record().map(|i| i.map_err(LogError::from)),
            Reader::Asc(r) => r.next(),
            Reader::Blf(r) => r.next(),
        };
        match item? {
            Err(e) => Some(Err(e)),
            Ok(record) => {
                let held = self.held.insert(record);
                Some(Ok(LogRecordRef {
                    time: held.time,
                    iface: &held.iface,
                    frame: held.frame,
                }))
            }
        }
    }

    /// Bad lines or objects so far.
    pub fn malformed_count(&self) -> usize {
        match &self.reader {
            Reader::Candump(r) => r.malformed_count(),
            Reader::Asc(r) => r.malformed_count(),
            Reader::Blf(r) => r.malformed_count(),
        }
    }

    /// Frames the candump `DROPCOUNT` lines read so far say were dropped
    /// while logging (ASC and BLF have no such reports).
    pub fn reported_drops(&self) -> u64 {
        match &self.reader {
            Reader::Candump(r) => r.reported_drops(),
            Reader::Asc(_) | Reader::Blf(_) => 0,
        }
    }

    /// What a malformed item is called in messages: `line` or `object`.
    pub fn unit_name(&self) -> &'static str {
        match &self.reader {
            Reader::Candump(_) | Reader::Asc(_) => "line",
            Reader::Blf(_) => "object",
        }
    }
}

impl<R: BufRead> Iterator for LogSource<R> {
    type Item = Result<LogRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.reader {
            Reader::Candump(r) => r.next().map(|item| item.map_err(LogError::from)),
            Reader::Asc(r) => r.next(),
            Reader::Blf(r) => r.next(),
        }
    }
}
