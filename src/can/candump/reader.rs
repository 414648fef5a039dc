//! A tolerant candump log reader: an iterator of records in which a malformed
//! line is an `Err(LineError)` item (with its line number), counted, and the
//! next item continues with the next line.
//!
//! Lines are read with a length cap ([`MAX_LINE_BYTES`]) so a file without
//! newlines cannot exhaust memory, and bytes that are not UTF-8 make a
//! malformed line rather than an I/O error. A read error is reported once and
//! ends the iteration.

use std::fs::File;
use std::io::{self, BufRead, BufReader};
use std::path::Path;

use super::error::{LineError, LineErrorKind};
use super::fast_parse::parse_common_line;
use super::parse::parse_log_line_ref;
use super::record::{LogLineRef, LogRecord, LogRecordRef};
use crate::can::capped_line::{read_capped_line, CappedLine};

/// Longest line kept; the longest valid candump line (CAN FD, 64 bytes, 9
/// decimals, a 15-character interface) is under 200 bytes.
pub const MAX_LINE_BYTES: usize = 1024;

/// Iterates over the records of a candump log.
#[derive(Debug)]
pub struct LogReader<R: BufRead> {
    input: R,
    line: Vec<u8>,
    line_number: usize,
    records: usize,
    malformed: usize,
    drop_reports: usize,
    reported_drops: u64,
    finished: bool,
}

impl LogReader<BufReader<File>> {
    /// Opens a log file.
    pub fn open(path: &Path) -> io::Result<Self> {
        Ok(Self::new(BufReader::new(File::open(path)?)))
    }
}

impl<R: BufRead> LogReader<R> {
    pub fn new(input: R) -> Self {
        Self {
            input,
            line: Vec::with_capacity(256),
            line_number: 0,
            records: 0,
            malformed: 0,
            drop_reports: 0,
            reported_drops: 0,
            finished: false,
        }
    }

    /// Malformed lines seen so far.
    pub fn malformed_count(&self) -> usize {
        self.malformed
    }

    /// Frame records returned so far.
    pub fn record_count(&self) -> usize {
        self.records
    }

    /// Lines read so far (the number of the last line read).
    pub fn line_number(&self) -> usize {
        self.line_number
    }

    /// `DROPCOUNT` lines seen so far.
    pub fn drop_report_count(&self) -> usize {
        self.drop_reports
    }

    /// Sum of the frames that `DROPCOUNT` lines say were dropped while the
    /// log was captured.
    pub fn reported_drops(&self) -> u64 {
        self.reported_drops
    }

    /// Reads the next line into `self.line` (without the line end). Returns
    /// `Ok(None)` at the end of input, `Ok(Some(true))` when the line was
    /// longer than [`MAX_LINE_BYTES`] (its rest is skipped).
    fn read_capped_line(&mut self) -> io::Result<Option<bool>> {
        match read_capped_line(&mut self.input, &mut self.line, MAX_LINE_BYTES)? {
            CappedLine::End => Ok(None),
            CappedLine::Line => Ok(Some(false)),
            CappedLine::TooLong => Ok(Some(true)),
        }
    }

    fn malformed(&mut self, kind: LineErrorKind) -> LineError {
        self.malformed += 1;
        LineError {
            line: self.line_number,
            kind,
        }
    }
}

impl<R: BufRead> LogReader<R> {
    /// The next frame record, its interface name borrowed from the reader's
    /// line buffer: reading a log this way allocates nothing per line (the
    /// [`Iterator`] form allocates the name of every record).
    pub fn next_record(&mut self) -> Option<Result<LogRecordRef<'_>, LineError>> {
        // Classify the line first and keep only where the interface name
        // lies in it, so the borrow of the line buffer starts after the
        // counters are updated.
        let (time, frame, iface_at) = loop {
            if self.finished {
                return None;
            }
            let too_long = match self.read_capped_line() {
                Ok(None) => {
                    self.finished = true;
                    return None;
                }
                Ok(Some(too_long)) => too_long,
                Err(e) => {
                    self.finished = true;
                    return Some(Err(LineError {
                        line: self.line_number + 1,
                        kind: LineErrorKind::Io(e.kind()),
                    }));
                }
            };
            self.line_number += 1;
            if too_long {
                let max = MAX_LINE_BYTES;
                return Some(Err(self.malformed(LineErrorKind::TooLong { max })));
            }
            if let Some(record) = parse_common_line(&self.line) {
                let start = record.iface.as_ptr() as usize - self.line.as_ptr() as usize;
                break (record.time, record.frame, start..start + record.iface.len());
            }
            let Ok(text) = std::str::from_utf8(&self.line) else {
                return Some(Err(self.malformed(LineErrorKind::NotUtf8)));
            };
            match parse_log_line_ref(text) {
                Ok(LogLineRef::Frame(record)) => {
                    let start = record.iface.as_ptr() as usize - text.as_ptr() as usize;
                    break (record.time, record.frame, start..start + record.iface.len());
                }
                Ok(LogLineRef::DropCount(report)) => {
                    self.drop_reports += 1;
                    self.reported_drops += u64::from(report.dropped);
                }
                Ok(LogLineRef::Nothing) => {}
                Err(e) => return Some(Err(self.malformed(LineErrorKind::Parse(e)))),
            }
        };
        self.records += 1;
        // The name is a field of a line already checked to be UTF-8.
        let iface = std::str::from_utf8(&self.line[iface_at]).unwrap_or_default();
        Some(Ok(LogRecordRef { time, iface, frame }))
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<LogRecord, LineError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_record().map(|item| item.map(|r| r.to_record()))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::candump::ParseError;

    #[test]
    fn malformed_lines_are_reported_counted_and_skipped() {
        let log = "(1.000000) vcan0 100#01\n\
                   garbage\n\
                   \n\
                   DROPCOUNT: dropped 2 CAN frames on 'vcan0' socket (total drops 2)\n\
                   (2.000000) vcan0 100#0\n\
                   (3.000000) vcan0 101#02";
        let items: Vec<_> = LogReader::new(log.as_bytes()).collect();
        assert_eq!(items.len(), 4);
        assert!(items[0].is_ok());
        assert_eq!(
            items[1],
            Err(LineError {
                line: 2,
                kind: LineErrorKind::Parse(ParseError::MissingTimestamp)
            })
        );
        assert_eq!(items[2].as_ref().map_err(|e| e.line), Err(5));
        assert_eq!(items[3].as_ref().map(|r| r.frame.data()[0]), Ok(2));

        let mut reader = LogReader::new(log.as_bytes());
        reader.by_ref().for_each(drop);
        assert_eq!(reader.malformed_count(), 2);
        assert_eq!(reader.record_count(), 2);
        assert_eq!(reader.line_number(), 6);
        assert_eq!(reader.drop_report_count(), 1);
        assert_eq!(reader.reported_drops(), 2);
    }

    #[test]
    fn non_utf8_and_overlong_lines_are_malformed_not_fatal() {
        let mut log = b"(1.000000) vcan0 100#\xFF\n".to_vec();
        log.extend(std::iter::repeat_n(b'A', 5000));
        log.extend_from_slice(b"\n(2.000000) vcan0 100#\n");
        let items: Vec<_> = LogReader::new(log.as_slice()).collect();
        assert_eq!(items.len(), 3);
        assert_eq!(items[0].as_ref().unwrap_err().kind, LineErrorKind::NotUtf8);
        assert_eq!(
            items[1].as_ref().unwrap_err().kind,
            LineErrorKind::TooLong {
                max: MAX_LINE_BYTES
            }
        );
        assert_eq!(items[2].as_ref().map(|r| r.time.secs), Ok(2));
    }

    #[test]
    fn a_line_of_exactly_the_cap_is_kept() {
        let mut line = b"# ".to_vec();
        line.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES - 2));
        line.extend_from_slice(b"\r\n");
        assert_eq!(LogReader::new(line.as_slice()).count(), 0);
    }

    struct FailingReader;
    impl io::Read for FailingReader {
        fn read(&mut self, _: &mut [u8]) -> io::Result<usize> {
            Err(io::Error::other("disk on fire"))
        }
    }

    #[test]
    fn read_error_is_reported_once_then_iteration_ends() {
        let mut reader = LogReader::new(BufReader::new(FailingReader));
        let first = reader.next().unwrap().unwrap_err();
        assert_eq!(first.kind, LineErrorKind::Io(io::ErrorKind::Other));
        assert!(!first.is_malformed());
        assert!(reader.next().is_none());
        assert_eq!(reader.malformed_count(), 0);
    }
}
