//! Reading Vector ASC logs (the text trace of CANoe/CANalyzer), as
//! python-can's `ASCWriter` writes them and its `ASCReader` reads them:
//!
//! ```text
//! date Tue Nov 14 23:24:10.008 2023
//! base hex  timestamps absolute
//! internal events logged
//! Begin Triggerblock Tue Nov 14 23:24:10.008 2023
//!    0.000000 Start of measurement
//!    0.000813 1  100             Rx   d 8 E9 50 06 00 40 F6 FF FF
//!    0.001000 1  1234x           Tx   r 8
//!    0.002000 1  ErrorFrame
//!    0.003000 CANFD   1 Rx      110                                   1 0 d 32 00 01 ... 0 0 1000 0 0 0 0 0
//! End TriggerBlock
//! ```
//!
//! Times are seconds after the start of the trigger block (`timestamps
//! absolute`) or after the previous event (`timestamps relative`); the
//! block's date gives the Unix time of its start, to the millisecond (see
//! [`super::calendar`]). `base dec` switches ids, DLCs and data to decimal.
//!
//! Events other than CAN frames (statistics, chip states, J1939, markers)
//! are counted and skipped; a line that is a CAN frame but cannot be read is
//! an [`AscError`], counted and skipped; nothing here panics.

use std::io::BufRead;

use super::calendar::parse_asc_date;
use super::error::{AscError, LogError, Position};
use super::source::ChannelNames;
use crate::can::candump::LogRecord;
use crate::can::capped_line::{read_capped_line, CappedLine};
use crate::can::frame::{CanFrame, CanId, Timestamp, MAX_CLASSIC_LEN, MAX_FD_LEN};

/// Longest ASC line kept (a CAN FD line with 64 bytes and all its
/// trailing fields is under 500 bytes).
pub const MAX_ASC_LINE_BYTES: usize = 4096;
/// Longest text an error quotes.
const MAX_QUOTED: usize = 60;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Base {
    Hex,
    Dec,
}

impl Base {
    fn radix(self) -> u32 {
        match self {
            Base::Hex => 16,
            Base::Dec => 10,
        }
    }
}

/// Iterates over the CAN frames of an ASC log.
#[derive(Debug)]
pub struct AscReader<R: BufRead> {
    input: R,
    names: ChannelNames,
    line: Vec<u8>,
    line_number: usize,
    base: Base,
    relative_times: bool,
    block_start: Timestamp,
    last_event: Timestamp,
    malformed: usize,
    other_events: usize,
    finished: bool,
}

/// What one line turned out to be.
enum Line {
    Frame(LogRecord),
    /// Header, comment, or an event that is not a CAN frame.
    Other,
}

impl<R: BufRead> AscReader<R> {
    pub fn new(input: R, names: ChannelNames) -> Self {
        Self {
            input,
            names,
            line: Vec::with_capacity(256),
            line_number: 0,
            base: Base::Hex,
            relative_times: false,
            block_start: Timestamp::default(),
            last_event: Timestamp::default(),
            malformed: 0,
            other_events: 0,
            finished: false,
        }
    }

    /// Lines that could not be read, so far.
    pub fn malformed_count(&self) -> usize {
        self.malformed
    }

    /// Events that are not CAN frames (statistics, chip states, ...), skipped.
    pub fn other_event_count(&self) -> usize {
        self.other_events
    }

    fn error(&mut self, kind: AscError) -> LogError {
        self.malformed += 1;
        LogError::Asc {
            position: Position::Line(self.line_number),
            kind,
        }
    }

    fn parse_line(&mut self, text: &str) -> Result<Line, AscError> {
        let text = text.trim();
        // Header lines start with a word, events with their time.
        let lower = if text.starts_with(|c: char| c.is_ascii_digit()) {
            String::new()
        } else {
            text.to_ascii_lowercase()
        };
        if text.is_empty() || text.starts_with("//") || lower.ends_with("internal events logged") {
            return Ok(Line::Other);
        }
        if lower.starts_with("date ") {
            // `date <weekday> <date>`; the trigger block's date takes over.
            if let Some(start) = after_weekday(text, 1).and_then(parse_asc_date) {
                self.block_start = start;
                self.last_event = start;
            }
            return Ok(Line::Other);
        }
        if lower.starts_with("base ") {
            return self.parse_base(text).map(|()| Line::Other);
        }
        if lower.starts_with("begin triggerblock") {
            if let Some(start) = after_weekday(text, 2).and_then(parse_asc_date) {
                self.block_start = start;
                self.last_event = start;
            }
            return Ok(Line::Other);
        }
        if lower.starts_with("end triggerblock") {
            return Ok(Line::Other);
        }
        let mut fields = text.split_ascii_whitespace();
        let time_text = fields.next().unwrap_or_default();
        if !time_text.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(AscError::Unrecognised(quote(text)));
        }
        let offset = parse_seconds(time_text)?;
        let fields: Vec<&str> = fields.collect();
        let (channel, frame) = match fields.as_slice() {
            ["CANFD", channel, rest @ ..] if is_channel(channel) => {
                (channel_number(channel), self.parse_fd_frame(rest)?)
            }
            [channel, rest @ ..] if is_channel(channel) => match self.parse_classic(rest)? {
                Some(frame) => (channel_number(channel), frame),
                None => return self.other_event(),
            },
            _ => return self.other_event(),
        };
        let time = self.event_time(offset);
        Ok(Line::Frame(LogRecord {
            time,
            iface: self.names.name(channel),
            frame,
        }))
    }

    fn other_event(&mut self) -> Result<Line, AscError> {
        self.other_events += 1;
        Ok(Line::Other)
    }

    fn event_time(&mut self, offset: Timestamp) -> Timestamp {
        let base = if self.relative_times {
            self.last_event
        } else {
            self.block_start
        };
        let time = Timestamp::new(base.secs + offset.secs, base.nanos + offset.nanos);
        self.last_event = time;
        time
    }

    /// `base hex|dec [timestamps absolute|relative]`.
    fn parse_base(&mut self, text: &str) -> Result<(), AscError> {
        let words: Vec<String> = text
            .split_ascii_whitespace()
            .map(str::to_ascii_lowercase)
            .collect();
        let words: Vec<&str> = words.iter().map(String::as_str).collect();
        let (base, mode) = match words.as_slice() {
            ["base", base] => (*base, "absolute"),
            ["base", base, "timestamps", mode] => (*base, *mode),
            _ => return Err(AscError::BadBase(quote(text))),
        };
        self.base = match base {
            "hex" => Base::Hex,
            "dec" => Base::Dec,
            _ => return Err(AscError::BadBase(quote(text))),
        };
        self.relative_times = match mode {
            "absolute" => false,
            "relative" => true,
            _ => return Err(AscError::BadBase(quote(text))),
        };
        Ok(())
    }

    /// After `<time> <channel>`: `ErrorFrame`, `<id> Rx|Tx d <dlc> <data>...`
    /// or `<id> Rx|Tx r [<dlc>]`; `None` for other events on the channel.
    fn parse_classic(&self, fields: &[&str]) -> Result<Option<CanFrame>, AscError> {
        match fields {
            [first, ..] if first.eq_ignore_ascii_case("errorframe") => {
                // ASC keeps no error class or details of an error frame.
                Ok(Some(CanFrame::error(CanId::Extended(0), &[])?))
            }
            [id, dir, kind, rest @ ..] if is_direction(dir) => {
                let id = self.parse_id(id)?;
                match kind.to_ascii_lowercase().as_str() {
                    "d" => {
                        let (dlc_text, data) =
                            rest.split_first().ok_or(AscError::Incomplete("DLC"))?;
                        let dlc = self.parse_number(dlc_text, AscError::BadDlc)?;
                        let len = usize::try_from(dlc)
                            .unwrap_or(usize::MAX)
                            .min(MAX_CLASSIC_LEN);
                        let (bytes, n) = self.parse_data(data, len)?;
                        Ok(Some(CanFrame::classic(id, &bytes[..n])?))
                    }
                    "r" => {
                        let dlc = match rest.first() {
                            Some(text) if text.bytes().all(|b| b.is_ascii_hexdigit()) => {
                                self.parse_number(text, AscError::BadDlc)?
                            }
                            _ => 0,
                        };
                        let dlc =
                            u8::try_from(dlc).map_err(|_| AscError::BadDlc(dlc.to_string()))?;
                        Ok(Some(CanFrame::remote(id, dlc)?))
                    }
                    _ => Err(AscError::Incomplete("`d` or `r` after the direction")),
                }
            }
            [_, dir, ..] if is_direction(dir) => Err(AscError::Incomplete("frame type and DLC")),
            // A frame line cut or garbled after its id (other events on a
            // channel start with a word: `Statistic:`, `ChipStat:`, ...).
            [id, ..] if looks_like_id(id) => Err(AscError::Incomplete("direction")),
            _ => Ok(None),
        }
    }

    /// After `<time> CANFD`: `<channel> Rx|Tx <id> [<name>] <brs> <esi> <dlc>
    /// <length> <data>...` or `<channel> Rx|Tx ErrorFrame ...`.
    fn parse_fd_frame(&self, fields: &[&str]) -> Result<CanFrame, AscError> {
        let (dir, rest) = fields
            .split_first()
            .ok_or(AscError::Incomplete("direction"))?;
        if !is_direction(dir) {
            return Err(AscError::Incomplete("direction"));
        }
        let (id_text, rest) = rest.split_first().ok_or(AscError::Incomplete("CAN id"))?;
        if id_text.eq_ignore_ascii_case("errorframe") {
            return Ok(CanFrame::error(CanId::Extended(0), &[])?);
        }
        let id = self.parse_id(id_text)?;
        // An optional symbolic name sits between the id and the BRS digit.
        let rest = match rest.first() {
            Some(word) if !matches!(*word, "0" | "1") => &rest[1..],
            _ => rest,
        };
        let [brs, esi, dlc_text, len_text, data @ ..] = rest else {
            return Err(AscError::Incomplete("BRS, ESI, DLC and data length"));
        };
        let dlc = self.parse_number(dlc_text, AscError::BadDlc)?;
        let len: usize = len_text
            .parse()
            .ok()
            .filter(|&n| n <= MAX_FD_LEN)
            .ok_or_else(|| AscError::BadDlc(quote(len_text)))?;
        if len == 0 && dlc > 0 {
            // python-can's reading of a CANFD line without data: a remote request.
            let dlc = u8::try_from(dlc.min(8)).unwrap_or(8);
            return Ok(CanFrame::remote(id, dlc)?);
        }
        let (bytes, n) = self.parse_data(data, len)?;
        let flags = u8::from(*brs == "1") | (u8::from(*esi == "1") << 1);
        Ok(CanFrame::fd(id, &bytes[..n], flags)?)
    }

    /// `123`, `1234x` (extended), in the file's base.
    fn parse_id(&self, text: &str) -> Result<CanId, AscError> {
        let (digits, extended) = match text.strip_suffix(['x', 'X']) {
            Some(digits) => (digits, true),
            None => (text, false),
        };
        let value = u32::from_str_radix(digits, self.base.radix())
            .ok()
            .filter(|_| !digits.starts_with('+'))
            .ok_or_else(|| AscError::BadId(quote(text)))?;
        let id = if extended {
            CanId::extended(value)
        } else {
            u16::try_from(value).ok().and_then(CanId::standard)
        };
        id.ok_or_else(|| AscError::IdOutOfRange(quote(text)))
    }

    fn parse_number(&self, text: &str, error: fn(String) -> AscError) -> Result<u32, AscError> {
        u32::from_str_radix(text, self.base.radix())
            .ok()
            .filter(|_| !text.starts_with('+'))
            .ok_or_else(|| error(quote(text)))
    }

    /// The first `len` data bytes; later fields (durations, flags) are ignored.
    fn parse_data(
        &self,
        fields: &[&str],
        len: usize,
    ) -> Result<([u8; MAX_FD_LEN], usize), AscError> {
        let mut data = [0u8; MAX_FD_LEN];
        let len = len.min(MAX_FD_LEN);
        if fields.len() < len {
            return Err(AscError::MissingData {
                expected: len,
                found: fields.len(),
            });
        }
        for (slot, text) in data.iter_mut().zip(&fields[..len]) {
            *slot = u8::from_str_radix(text, self.base.radix())
                .ok()
                .filter(|_| !text.starts_with('+'))
                .ok_or_else(|| AscError::BadData(quote(text)))?;
        }
        Ok((data, len))
    }
}

impl<R: BufRead> Iterator for AscReader<R> {
    type Item = Result<LogRecord, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.finished {
            let read = read_capped_line(&mut self.input, &mut self.line, MAX_ASC_LINE_BYTES);
            let read = match read {
                Ok(CappedLine::End) => {
                    self.finished = true;
                    return None;
                }
                Ok(read) => read,
                Err(e) => {
                    self.finished = true;
                    return Some(Err(LogError::Io {
                        position: Position::Line(self.line_number + 1),
                        kind: e.kind(),
                    }));
                }
            };
            self.line_number += 1;
            if read == CappedLine::TooLong {
                let text = String::from_utf8_lossy(&self.line).into_owned();
                return Some(Err(self.error(AscError::Unrecognised(quote(&text)))));
            }
            let line = std::mem::take(&mut self.line);
            let parsed = match std::str::from_utf8(&line) {
                Ok(text) => self.parse_line(text),
                // ASC is ASCII; German month names in dates may be Latin-1.
                Err(_) => self.parse_line(&String::from_utf8_lossy(&line)),
            };
            self.line = line;
            match parsed {
                Ok(Line::Frame(record)) => return Some(Ok(record)),
                Ok(Line::Other) => {}
                Err(kind) => return Some(Err(self.error(kind))),
            }
        }
        None
    }
}

/// The text after the first `skip` words and the weekday.
fn after_weekday(text: &str, skip: usize) -> Option<&str> {
    let mut rest = text;
    for _ in 0..=skip {
        rest = rest.trim_start().split_once(char::is_whitespace)?.1;
    }
    Some(rest.trim())
}

fn is_channel(text: &str) -> bool {
    !text.is_empty() && text.len() <= 4 && text.bytes().all(|b| b.is_ascii_digit())
}

/// The number of a field that [`is_channel`] accepted.
fn channel_number(text: &str) -> u32 {
    text.parse().unwrap_or(0)
}

fn looks_like_id(text: &str) -> bool {
    let digits = text.strip_suffix(['x', 'X']).unwrap_or(text);
    !digits.is_empty() && digits.len() <= 8 && digits.bytes().all(|b| b.is_ascii_hexdigit())
}

fn is_direction(text: &str) -> bool {
    text.eq_ignore_ascii_case("rx") || text.eq_ignore_ascii_case("tx")
}

/// `12.345678` (up to 9 decimals) as a duration from the epoch.
fn parse_seconds(text: &str) -> Result<Timestamp, AscError> {
    let bad = || AscError::BadTime(quote(text));
    let (secs, frac) = text.split_once('.').unwrap_or((text, ""));
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if secs.is_empty() || !digits(secs) || !digits(frac) || frac.len() > 9 || secs.len() > 12 {
        return Err(bad());
    }
    let secs: i64 = secs.parse().map_err(|_| bad())?;
    let nanos: u32 = if frac.is_empty() {
        0
    } else {
        frac.parse::<u32>().map_err(|_| bad())? * 10u32.pow(9 - frac.len() as u32)
    };
    Ok(Timestamp::new(secs, nanos))
}

fn quote(text: &str) -> String {
    match text.char_indices().nth(MAX_QUOTED) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text.to_owned(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::FrameKind;

    const PYTHON_CAN_ASC: &str = "date Tue Nov 14 23:24:10.008 2023\n\
        base hex  timestamps absolute\n\
        internal events logged\n\
        // version 9.0.0\n\
        Begin Triggerblock Tue Nov 14 23:24:10.008 2023\n\
        \x20  0.000000 Start of measurement\n\
        \x20  0.000813 1  100             Rx   d 8 E9 50 06 00 40 F6 FF FF\n\
        \x20  0.001000 2  1234x           Tx   r 3\n\
        \x20  0.002000 1  ErrorFrame\n\
        \x20  0.003000 CANFD   1 Rx      110                                   1 0 9 12 00 01 02 03 04 05 06 07 08 09 0A 0B        0    0     3000        0        0        0        0        0\n\
        \x20  0.004000 1  Statistic: D 0 R 0 XD 0 XR 0 E 0 O 0 B 0.00%\n\
        End TriggerBlock\n";

    fn read(text: &str) -> (Vec<Result<LogRecord, LogError>>, usize, usize) {
        let mut reader = AscReader::new(text.as_bytes(), ChannelNames::Numbered);
        let items: Vec<_> = reader.by_ref().collect();
        (items, reader.malformed_count(), reader.other_event_count())
    }

    #[test]
    fn python_can_output_is_read_with_absolute_times() {
        let (items, malformed, other) = read(PYTHON_CAN_ASC);
        // "Start of measurement" and the statistic line are events, not frames.
        assert_eq!((items.len(), malformed, other), (4, 0, 2));
        let records: Vec<LogRecord> = items.into_iter().map(Result::unwrap).collect();
        assert_eq!(records[0].time, Timestamp::new(1_700_004_250, 8_813_000));
        assert_eq!(records[0].iface, "can0");
        assert_eq!(
            records[0].frame.data(),
            &[0xE9, 0x50, 6, 0, 0x40, 0xF6, 0xFF, 0xFF]
        );
        assert_eq!(records[1].iface, "can1");
        assert_eq!(records[1].frame.id(), CanId::Extended(0x1234));
        assert_eq!(records[1].frame.kind(), FrameKind::Remote { dlc: 3 });
        assert_eq!(records[2].frame.kind(), FrameKind::Error);
        assert_eq!(records[3].frame.kind(), FrameKind::Fd { flags: 1 });
        assert_eq!(records[3].frame.len(), 12);
    }

    #[test]
    fn relative_times_and_decimal_base() {
        let text = "base dec timestamps relative\n\
                    1.5 1 256 Rx d 2 10 255\n\
                    0.25 1 256 Rx d 1 7\n";
        let (items, malformed, _) = read(text);
        assert_eq!(malformed, 0);
        let second = items[1].as_ref().unwrap();
        assert_eq!(second.time, Timestamp::new(1, 750_000_000));
        assert_eq!(second.frame.id(), CanId::Standard(256));
        assert_eq!(items[0].as_ref().unwrap().frame.data(), &[10, 255]);
    }

    #[test]
    fn malformed_frames_are_typed_counted_and_skipped() {
        let text = "1.0 1 800 Rx d 1 00\n\
                    1.0 1 100 Rx d 4 00 01\n\
                    1.0 1 10G Rx d 1 00\n\
                    1.0 1 100 Rx d 1 0x1\n\
                    1.0 1 100 Rx\n\
                    1.0 CANFD 1 Rx 100 1 0 9 11 00\n\
                    garbage here\n\
                    1.x 1 100 Rx d 0\n\
                    2.0 1 100 Rx d 0\n";
        let (items, malformed, _) = read(text);
        assert_eq!(malformed, 8);
        let kinds: Vec<AscError> = items
            .iter()
            .filter_map(|i| match i {
                Err(LogError::Asc { kind, .. }) => Some(kind.clone()),
                _ => None,
            })
            .collect();
        assert!(matches!(kinds[0], AscError::IdOutOfRange(_)));
        assert_eq!(
            kinds[1],
            AscError::MissingData {
                expected: 4,
                found: 2
            }
        );
        assert!(matches!(kinds[2], AscError::BadId(_)));
        assert!(matches!(kinds[3], AscError::BadData(_)));
        assert!(matches!(kinds[4], AscError::Incomplete(_)));
        assert!(matches!(kinds[5], AscError::MissingData { .. }));
        assert!(matches!(kinds[6], AscError::Unrecognised(_)));
        assert!(matches!(kinds[7], AscError::BadTime(_)));
        assert_eq!(items.last().unwrap().as_ref().unwrap().time.secs, 2);
        assert_eq!(items[0].as_ref().unwrap_err().position(), Position::Line(1));
    }

    #[test]
    fn fixed_channel_name_is_used_for_every_channel() {
        let text = "1.0 3 100 Rx d 0\n";
        let mut reader = AscReader::new(text.as_bytes(), ChannelNames::Fixed("vcan0".into()));
        assert_eq!(reader.next().unwrap().unwrap().iface, "vcan0");
    }
}
