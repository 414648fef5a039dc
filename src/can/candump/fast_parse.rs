//! The common candump line, `(SECS.FRAC) IFACE ID#DATA` with single spaces,
//! a 3- or 8-digit data-frame id and up to 8 data bytes, parsed straight from
//! the bytes: what candump, our writer and the simulator write, and the
//! replay hot path. Anything else (padding, comments, FD, remote and error
//! frames, separators, raw DLC, direction flags, every malformed line) is
//! `None` and goes to the full parser in [`super::parse`], which defines the
//! grammar; the unit tests check that both agree wherever this one answers.

use super::record::LogRecordRef;
use crate::can::frame::{CanFrame, CanId, Timestamp};

/// Most decimal digits of the seconds that surely fit an `i64`.
const MAX_SECS_DIGITS: usize = 18;

/// The record of a common frame line, or `None` to use the full parser.
pub fn parse_common_line(line: &[u8]) -> Option<LogRecordRef<'_>> {
    let rest = line.strip_prefix(b"(")?;
    let (secs, rest) = decimal(rest, MAX_SECS_DIGITS)?;
    let rest = rest.strip_prefix(b".")?;
    let (frac, frac_digits, rest) = fraction(rest)?;
    let rest = rest.strip_prefix(b") ")?;
    let iface_len = rest.iter().position(|&b| b == b' ')?;
    let (iface, rest) = rest.split_at(iface_len);
    if iface.is_empty() || !iface.iter().all(u8::is_ascii_graphic) {
        return None;
    }
    let rest = &rest[1..];
    let hash = rest.iter().position(|&b| b == b'#')?;
    let (id_text, data_text) = (&rest[..hash], &rest[hash + 1..]);
    let id = data_frame_id(id_text)?;
    if data_text.len() % 2 != 0 || data_text.len() > 16 {
        return None;
    }
    let mut data = [0u8; 8];
    for (slot, pair) in data.iter_mut().zip(data_text.chunks_exact(2)) {
        *slot = (nibble(pair[0])? << 4) | nibble(pair[1])?;
    }
    let frame = CanFrame::classic(id, &data[..data_text.len() / 2]).ok()?;
    let time = Timestamp {
        secs: i64::try_from(secs).ok()?,
        nanos: frac * 10u32.pow(9 - frac_digits),
    };
    // ASCII graphic bytes only, so this is the same text as the line's.
    let iface = std::str::from_utf8(iface).ok()?;
    Some(LogRecordRef { time, iface, frame })
}

/// Leading decimal digits (1 to `max_digits`) and what follows them.
fn decimal(text: &[u8], max_digits: usize) -> Option<(u64, &[u8])> {
    let digits = text.iter().take_while(|b| b.is_ascii_digit()).count();
    if digits == 0 || digits > max_digits {
        return None;
    }
    let value = text[..digits]
        .iter()
        .fold(0u64, |v, &b| v * 10 + u64::from(b - b'0'));
    Some((value, &text[digits..]))
}

/// 1 to 9 fraction digits: (value, digit count, rest).
fn fraction(text: &[u8]) -> Option<(u32, u32, &[u8])> {
    let (value, rest) = decimal(text, 9)?;
    let digits = (text.len() - rest.len()) as u32;
    Some((value as u32, digits, rest))
}

/// A data-frame id: 3 hex digits standard, 8 extended without flag bits.
fn data_frame_id(text: &[u8]) -> Option<CanId> {
    let value = text
        .iter()
        .try_fold(0u32, |v, &b| Some((v << 4) | u32::from(nibble(b)?)))?;
    match text.len() {
        3 => CanId::standard(u16::try_from(value).ok()?),
        8 => CanId::extended(value),
        _ => None,
    }
}

fn nibble(b: u8) -> Option<u8> {
    match b {
        b'0'..=b'9' => Some(b - b'0'),
        b'A'..=b'F' => Some(b - b'A' + 10),
        b'a'..=b'f' => Some(b - b'a' + 10),
        _ => None,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::candump::parse::parse_log_line_ref;
    use crate::can::candump::record::LogLineRef;

    #[test]
    fn common_lines_parse_as_the_full_parser_does() {
        let lines = [
            "(1436509052.249713) vcan0 110#0011223344556677",
            "(0000000012.000005) can0 7FF#",
            "(1.5) vcan0 000#ab",
            "(1436509052.123456789) vcan0 12345678#00112233",
            "(1436509052.249713) vcan0 1FFFFFFF#FF",
            "(999999999999999999.999999999) x 001#0102030405060708",
        ];
        for line in lines {
            let fast = parse_common_line(line.as_bytes()).unwrap();
            let LogLineRef::Frame(full) = parse_log_line_ref(line).unwrap() else {
                panic!("{line}: not a frame");
            };
            assert_eq!(fast, full, "{line}");
        }
    }

    #[test]
    fn everything_else_is_left_to_the_full_parser() {
        let lines = [
            "",
            "# comment",
            "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)",
            " (1436509052.249713) vcan0 110#00",
            "(1436509052.249713)  vcan0 110#00",
            "(1436509052.249713) vcan0 110#00 R",
            "(1436509052.249713) vcan0 110#00 ",
            "(1436509052.249713) vcan0 110#R",
            "(1436509052.249713) vcan0 110##5011223344",
            "(1436509052.249713) vcan0 20000004#0004000000000000",
            "(1436509052.249713) vcan0 110#00.11",
            "(1436509052.249713) vcan0 110#0011223344556677_9",
            "(1436509052.249713) vcan0 110#001122334455667788",
            "(1436509052.249713) vcan0 800#00",
            "(1436509052.249713) vcan0 1234#00",
            "(1436509052.249713) vcan0 110#0",
            "(1436509052.2497131234) vcan0 110#00",
            "(1436509052) vcan0 110#00",
            "(9999999999999999999.0) vcan0 110#00",
            "(1436509052.249713) vcän0 110#00",
            "(1436509052.249713) vcan0 11G#00",
        ];
        for line in lines {
            assert_eq!(parse_common_line(line.as_bytes()), None, "{line:?}");
        }
    }
}
