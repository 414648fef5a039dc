//! Parsing one line of a candump `-l` log.
//!
//! The grammar is the one can-utils writes (`lib.c`, `snprintf_canframe`) and
//! reads (`parse_canframe`):
//!
//! ```text
//! (1436509052.249713) vcan0 110#0011223344556677      classical, 3-digit id
//! (1436509052.249713) vcan0 12345678#00112233         extended, 8-digit id
//! (1436509052.249713) vcan0 110##5001122334455667788  CAN FD: `##`, flags nibble, data
//! (1436509052.249713) vcan0 110#R   110#R5            remote request (optional DLC)
//! (1436509052.249713) vcan0 20000004#0004000000000000 error frame (CAN_ERR_FLAG in the id)
//! DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)
//! ```
//!
//! Accepted beyond what our writer produces, because other tools write it:
//! 1 to 9 decimals in the timestamp (candump writes 6), lower-case hex, `.`
//! between data bytes, a raw DLC suffix `_9`..`_F` after 8 data bytes (kept by
//! candump for "len8_dlc" frames; our frame type has no place for it, so it is
//! dropped), a trailing direction flag ` R`/` T` (`candump -x`), several
//! spaces between fields (candump pads interface names), blank lines and `#`
//! comments. Everything else is a [`ParseError`]. Nothing here panics: input is
//! only ever looked at through checked slicing.

use super::error::{quote, ParseError};
use super::record::{DropCount, LogLine, LogLineRef, LogRecord, LogRecordRef};
use crate::can::frame::{CanFrame, CanId, Timestamp, MAX_FD_LEN};

/// Error frame marker bit in a SocketCAN id (`CAN_ERR_FLAG`, linux/can.h).
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// Extended-frame marker bit (`CAN_EFF_FLAG`).
const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// Remote-request marker bit (`CAN_RTR_FLAG`).
const CAN_RTR_FLAG: u32 = 0x4000_0000;
/// Error class bits of an error frame id (`CAN_ERR_MASK`).
pub const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;

/// Parses one line; `Ok(None)` for lines that hold no frame (blank lines,
/// comments and `DROPCOUNT` reports).
pub fn parse_line(line: &str) -> Result<Option<LogRecord>, ParseError> {
    match parse_log_line(line)? {
        LogLine::Frame(record) => Ok(Some(record)),
        LogLine::DropCount(_) | LogLine::Nothing => Ok(None),
    }
}

/// Parses one line into whatever it holds, `DROPCOUNT` reports included.
pub fn parse_log_line(line: &str) -> Result<LogLine, ParseError> {
    Ok(match parse_log_line_ref(line)? {
        LogLineRef::Frame(record) => LogLine::Frame(record.to_record()),
        LogLineRef::DropCount(report) => LogLine::DropCount(report),
        LogLineRef::Nothing => LogLine::Nothing,
    })
}

/// As [`parse_log_line`], the interface name borrowed from `line` (no allocation).
pub fn parse_log_line_ref(line: &str) -> Result<LogLineRef<'_>, ParseError> {
    let line = line.trim();
    if line.is_empty() || line.starts_with('#') {
        return Ok(LogLineRef::Nothing);
    }
    if line.starts_with("DROPCOUNT:") {
        return parse_drop_count(line).map(LogLineRef::DropCount);
    }
    let mut fields = line.split_ascii_whitespace();
    let time_field = fields.next().ok_or(ParseError::MissingTimestamp)?;
    if !time_field.starts_with('(') {
        return Err(ParseError::MissingTimestamp);
    }
    let time = parse_timestamp(time_field)?;
    let iface = fields.next().ok_or(ParseError::MissingInterface)?;
    let frame = parse_frame(fields.next().ok_or(ParseError::MissingFrame)?)?;
    match (fields.next(), fields.next()) {
        (None, _) | (Some("R" | "T"), None) => {}
        (Some("R" | "T"), Some(extra)) | (Some(extra), _) => {
            return Err(ParseError::TrailingText(quote(extra)))
        }
    }
    Ok(LogLineRef::Frame(LogRecordRef { time, iface, frame }))
}

/// `(SECONDS.FRACTION)` with 1 to 9 fraction digits.
fn parse_timestamp(field: &str) -> Result<Timestamp, ParseError> {
    let bad = || ParseError::BadTimestamp(quote(field));
    let inner = field
        .strip_prefix('(')
        .and_then(|f| f.strip_suffix(')'))
        .ok_or_else(bad)?;
    let (secs_text, frac_text) = inner.split_once('.').ok_or_else(bad)?;
    if !is_decimal(secs_text) || !is_decimal(frac_text) || frac_text.len() > 9 {
        return Err(bad());
    }
    // Digits only, so the only failure left is overflow of i64 / u32.
    let secs: i64 = secs_text.parse().map_err(|_| bad())?;
    let frac: u32 = frac_text.parse().map_err(|_| bad())?;
    let scale = 10u32.pow(9 - frac_text.len() as u32);
    Ok(Timestamp {
        secs,
        nanos: frac * scale,
    })
}

fn is_decimal(text: &str) -> bool {
    !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit())
}

/// The id part of a frame field, with the frame kind the id itself implies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ParsedId {
    Data(CanId),
    /// Error frame: the error class bits (CAN_ERR_FLAG removed).
    Error(u32),
}

/// `ID#DATA`, `ID##FDATA`, `ID#R[DLC]`.
fn parse_frame(field: &str) -> Result<CanFrame, ParseError> {
    let (id_text, rest) = field
        .split_once('#')
        .ok_or_else(|| ParseError::MissingIdDelimiter(quote(field)))?;
    let id = parse_id(id_text)?;
    if let Some(fd_rest) = rest.strip_prefix('#') {
        parse_fd_frame(id, fd_rest, field)
    } else if let Some(dlc_text) = rest.strip_prefix(['R', 'r']) {
        parse_remote_frame(id, dlc_text, field)
    } else {
        parse_classic_or_error_frame(id, rest, field)
    }
}

fn parse_id(text: &str) -> Result<ParsedId, ParseError> {
    let value = hex_value(text).ok_or_else(|| ParseError::BadId(quote(text)))?;
    let out_of_range = || ParseError::IdOutOfRange(quote(text));
    match text.len() {
        3 => u16::try_from(value)
            .ok()
            .and_then(CanId::standard)
            .map(ParsedId::Data)
            .ok_or_else(out_of_range),
        8 if value & CAN_ERR_FLAG != 0 => {
            if value & (CAN_EFF_FLAG | CAN_RTR_FLAG) != 0 {
                return Err(out_of_range());
            }
            Ok(ParsedId::Error(value & CAN_ERR_MASK))
        }
        8 => CanId::extended(value)
            .map(ParsedId::Data)
            .ok_or_else(out_of_range),
        _ => Err(ParseError::BadId(quote(text))),
    }
}

/// Value of 1 to 8 hex digits; `None` for anything else (no sign, no prefix).
fn hex_value(text: &str) -> Option<u32> {
    if text.is_empty() || text.len() > 8 {
        return None;
    }
    text.bytes()
        .try_fold(0u32, |acc, b| Some((acc << 4) | u32::from(hex_nibble(b)?)))
}

fn hex_nibble(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'a'..=b'f' => Some(b - b'a' + 10),
        b'A'..=b'F' => Some(b - b'A' + 10),
        _ => None,
    }
}

fn parse_fd_frame(id: ParsedId, rest: &str, field: &str) -> Result<CanFrame, ParseError> {
    if rest.starts_with('#') {
        return Err(ParseError::CanXlUnsupported);
    }
    let ParsedId::Data(id) = id else {
        return Err(ParseError::InvalidCombination("error", "CAN FD"));
    };
    let flags = rest
        .bytes()
        .next()
        .and_then(hex_nibble)
        .ok_or_else(|| ParseError::BadFdFlags(quote(field)))?;
    // The flags digit is ASCII, so byte 1 is a char boundary.
    let data_text = rest.get(1..).unwrap_or_default();
    let (data, len) = parse_data(data_text, field)?;
    Ok(CanFrame::fd(id, &data[..len], flags)?)
}

fn parse_remote_frame(id: ParsedId, dlc_text: &str, field: &str) -> Result<CanFrame, ParseError> {
    let ParsedId::Data(id) = id else {
        return Err(ParseError::InvalidCombination("error", "remote requests"));
    };
    let bad = || ParseError::BadRemote(quote(field));
    let dlc = match dlc_text.as_bytes() {
        [] => 0,
        [digit @ b'0'..=b'8'] => digit - b'0',
        // candump keeps a raw DLC 9..15 of an 8-byte request as `R8_X`.
        [b'8', b'_', raw] if is_raw_dlc(*raw) => 8,
        _ => return Err(bad()),
    };
    Ok(CanFrame::remote(id, dlc)?)
}

fn parse_classic_or_error_frame(
    id: ParsedId,
    rest: &str,
    field: &str,
) -> Result<CanFrame, ParseError> {
    let (data_text, raw_dlc) = match rest.split_once('_') {
        Some((data, raw)) => (data, Some(raw)),
        None => (rest, None),
    };
    let (data, len) = parse_data(data_text, field)?;
    if let Some(raw) = raw_dlc {
        if len != 8 || !matches!(raw.as_bytes(), [b] if is_raw_dlc(*b)) {
            return Err(ParseError::BadRawDlc(quote(field)));
        }
    }
    match id {
        ParsedId::Data(id) => Ok(CanFrame::classic(id, &data[..len])?),
        ParsedId::Error(class) => Ok(CanFrame::error(CanId::Extended(class), &data[..len])?),
    }
}

/// A raw DLC digit above 8 (`9`..`F`).
fn is_raw_dlc(b: u8) -> bool {
    hex_nibble(b).is_some_and(|n| n > 8)
}

/// Hex byte pairs, each optionally preceded by `.`; at most 64 bytes (the
/// frame constructors then check the limit of the frame kind).
fn parse_data(text: &str, field: &str) -> Result<([u8; MAX_FD_LEN], usize), ParseError> {
    let bad = || ParseError::BadData(quote(field));
    let mut data = [0u8; MAX_FD_LEN];
    let mut len = 0;
    let mut bytes = text.bytes().peekable();
    loop {
        if bytes.peek() == Some(&b'.') {
            bytes.next();
        }
        let Some(high) = bytes.next() else { break };
        let low = bytes.next().ok_or_else(bad)?;
        let value = (hex_nibble(high).ok_or_else(bad)? << 4) | hex_nibble(low).ok_or_else(bad)?;
        let slot = data.get_mut(len).ok_or_else(bad)?;
        *slot = value;
        len += 1;
    }
    Ok((data, len))
}

/// `DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 5)`.
///
/// candump prints the counts with `%d`, so counts above 2^31 appear negative;
/// both spellings are read back as the same `u32`.
fn parse_drop_count(line: &str) -> Result<DropCount, ParseError> {
    let bad = || ParseError::BadDropCount(quote(line));
    let rest = line.strip_prefix("DROPCOUNT: dropped ").ok_or_else(bad)?;
    let (dropped_text, rest) = rest.split_once(' ').ok_or_else(bad)?;
    let rest = rest
        .strip_prefix("CAN frames on '")
        .or_else(|| rest.strip_prefix("CAN frame on '"))
        .ok_or_else(bad)?;
    let (socket, rest) = rest.rsplit_once("' socket (total drops ").ok_or_else(bad)?;
    let total_text = rest.strip_suffix(')').ok_or_else(bad)?;
    Ok(DropCount {
        dropped: parse_c_counter(dropped_text).ok_or_else(bad)?,
        socket: socket.to_owned(),
        total: parse_c_counter(total_text).ok_or_else(bad)?,
    })
}

/// A `__u32` printed by C with `%d` or `%u`.
fn parse_c_counter(text: &str) -> Option<u32> {
    let digits = text.strip_prefix('-').unwrap_or(text);
    if !is_decimal(digits) {
        return None;
    }
    let value: i64 = text.parse().ok()?;
    if (-(1i64 << 31)..(1i64 << 32)).contains(&value) {
        Some(value as u32)
    } else {
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::{FrameError, FrameKind};

    fn frame_of(line: &str) -> CanFrame {
        parse_line(line).unwrap().unwrap().frame
    }

    #[test]
    fn classic_frame_with_timestamp_and_interface() {
        let r = parse_line("(1436509052.249713) vcan0 110#0011223344556677")
            .unwrap()
            .unwrap();
        assert_eq!(r.time, Timestamp::new(1436509052, 249_713_000));
        assert_eq!(r.iface, "vcan0");
        assert_eq!(r.frame.id(), CanId::Standard(0x110));
        assert_eq!(r.frame.kind(), FrameKind::Classic);
        assert_eq!(
            r.frame.data(),
            &[0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]
        );
    }

    #[test]
    fn nine_decimals_keep_nanoseconds_and_short_fractions_scale() {
        let r = parse_line("(1.123456789) can0 001#").unwrap().unwrap();
        assert_eq!(r.time, Timestamp::new(1, 123_456_789));
        let r = parse_line("(1.5) can0 001#").unwrap().unwrap();
        assert_eq!(r.time, Timestamp::new(1, 500_000_000));
        assert!(r.frame.is_empty());
    }

    #[test]
    fn extended_id_has_eight_digits() {
        let f = frame_of("(0.000000) can0 1FFFFFFF#AB");
        assert_eq!(f.id(), CanId::Extended(0x1FFF_FFFF));
        // An 8-digit id is extended even when small.
        assert_eq!(
            frame_of("(0.000000) can0 00000110#").id(),
            CanId::Extended(0x110)
        );
    }

    #[test]
    fn fd_frame_has_flags_nibble() {
        let f = frame_of("(0.000000) can0 123##5000102030405060708090A0B");
        assert_eq!(f.kind(), FrameKind::Fd { flags: 5 });
        assert_eq!(f.len(), 12);
        assert_eq!(f.data()[11], 0x0B);
        assert_eq!(
            frame_of("(0.000000) can0 123##1").kind(),
            FrameKind::Fd { flags: 1 }
        );
    }

    #[test]
    fn remote_frames_with_and_without_dlc() {
        assert_eq!(
            frame_of("(0.000000) can0 123#R").kind(),
            FrameKind::Remote { dlc: 0 }
        );
        assert_eq!(
            frame_of("(0.000000) can0 123#R5").kind(),
            FrameKind::Remote { dlc: 5 }
        );
        assert_eq!(
            frame_of("(0.000000) can0 123#r8_C").kind(),
            FrameKind::Remote { dlc: 8 }
        );
        assert!(matches!(
            parse_line("(0.000000) can0 123#R9"),
            Err(ParseError::BadRemote(_))
        ));
    }

    #[test]
    fn error_frame_id_carries_the_error_flag() {
        let f = frame_of("(0.000000) can0 20000004#0004000000000000");
        assert_eq!(f.kind(), FrameKind::Error);
        assert_eq!(f.id(), CanId::Extended(0x4));
        assert_eq!(f.data()[1], 0x04);
        assert_eq!(
            parse_line("(0.000000) can0 20000004##1"),
            Err(ParseError::InvalidCombination("error", "CAN FD"))
        );
    }

    #[test]
    fn tolerated_variants() {
        // Separators, lower case, padding spaces, CRLF, direction flag, raw DLC.
        let f = frame_of("(0.000000)   can0 1ab#01.02.ff\r\n");
        assert_eq!(f.id(), CanId::Standard(0x1AB));
        assert_eq!(f.data(), &[1, 2, 0xFF]);
        assert!(parse_line("(0.000000) can0 123#01 R").unwrap().is_some());
        assert_eq!(frame_of("(0.000000) can0 123#0102030405060708_F").len(), 8);
    }

    #[test]
    fn blank_comment_and_dropcount_lines_hold_no_frame() {
        assert_eq!(parse_line(""), Ok(None));
        assert_eq!(parse_line("   \t"), Ok(None));
        assert_eq!(parse_line("# a comment"), Ok(None));
        let line = "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 5)";
        assert_eq!(parse_line(line), Ok(None));
        assert_eq!(
            parse_log_line(line),
            Ok(LogLine::DropCount(DropCount {
                dropped: 3,
                socket: "vcan0".into(),
                total: 5
            }))
        );
        let single = "DROPCOUNT: dropped 1 CAN frame on 'any' socket (total drops -1)";
        assert_eq!(
            parse_log_line(single),
            Ok(LogLine::DropCount(DropCount {
                dropped: 1,
                socket: "any".into(),
                total: u32::MAX
            }))
        );
    }

    #[test]
    fn malformed_lines_are_typed_errors() {
        use ParseError::*;
        type Check = fn(&ParseError) -> bool;
        let cases: &[(&str, Check)] = &[
            ("vcan0 123#00", |e| matches!(e, MissingTimestamp)),
            ("(123) vcan0 123#00", |e| matches!(e, BadTimestamp(_))),
            ("(1.1234567890) vcan0 123#00", |e| {
                matches!(e, BadTimestamp(_))
            }),
            ("(+1.5) vcan0 123#00", |e| matches!(e, BadTimestamp(_))),
            ("(1.5)", |e| matches!(e, MissingInterface)),
            ("(1.5) vcan0", |e| matches!(e, MissingFrame)),
            ("(1.5) vcan0 12300", |e| matches!(e, MissingIdDelimiter(_))),
            ("(1.5) vcan0 12#00", |e| matches!(e, BadId(_))),
            ("(1.5) vcan0 +12#00", |e| matches!(e, BadId(_))),
            ("(1.5) vcan0 800#00", |e| matches!(e, IdOutOfRange(_))),
            ("(1.5) vcan0 80000000#00", |e| matches!(e, IdOutOfRange(_))),
            ("(1.5) vcan0 123#0", |e| matches!(e, BadData(_))),
            ("(1.5) vcan0 123#0G", |e| matches!(e, BadData(_))),
            ("(1.5) vcan0 123#001122334455667788", |e| {
                matches!(e, Frame(FrameError::TooLong { .. }))
            }),
            ("(1.5) vcan0 123##1001122334455667788", |e| {
                matches!(e, Frame(FrameError::InvalidFdLength { len: 9 }))
            }),
            ("(1.5) vcan0 123##", |e| matches!(e, BadFdFlags(_))),
            ("(1.5) vcan0 123###00", |e| matches!(e, CanXlUnsupported)),
            ("(1.5) vcan0 123#01_9", |e| matches!(e, BadRawDlc(_))),
            ("(1.5) vcan0 123#00 extra", |e| matches!(e, TrailingText(_))),
            ("(1.5) vcan0 123#00 R R", |e| matches!(e, TrailingText(_))),
            ("DROPCOUNT: lots", |e| matches!(e, BadDropCount(_))),
        ];
        for (line, is_expected) in cases {
            match parse_line(line) {
                Err(e) => assert!(is_expected(&e), "{line:?} gave {e:?}"),
                Ok(r) => panic!("{line:?} parsed as {r:?}"),
            }
        }
    }
}
