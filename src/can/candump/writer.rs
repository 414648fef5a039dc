//! Writing candump `-l` logs that `canplayer` replays and `cantools decode`
//! reads.
//!
//! Output is exactly what candump writes: `(%010u.%06u) IFACE FRAME`, ids in
//! upper-case hex (3 digits standard, 8 extended), data as upper-case hex
//! pairs without separators, CAN FD as `ID##<flags nibble><data>`, remote
//! requests as `ID#R` or `ID#R<dlc>`, error frames with `CAN_ERR_FLAG` in an
//! 8-digit id, and `DROPCOUNT:` lines for kernel-reported drops. Six decimals
//! by default (canplayer reads the fraction as microseconds); nine on request.

use std::fmt;
use std::io::{self, Write};

use super::parse::{CAN_ERR_FLAG, CAN_ERR_MASK};
use super::record::LogRecord;
use crate::can::frame::{CanFrame, FrameKind, Timestamp};

/// How many decimals the timestamps get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimePrecision {
    /// Six decimals, as candump writes and canplayer expects.
    #[default]
    Micros,
    /// Nine decimals (nanoseconds, the kernel's resolution).
    Nanos,
}

/// A timestamp in candump notation without the parentheses
/// (`1436509052.249713`). Sub-resolution digits are truncated, as candump
/// truncates `struct timeval`.
#[derive(Debug, Clone, Copy)]
pub struct CandumpTime(pub Timestamp, pub TimePrecision);

impl fmt::Display for CandumpTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let CandumpTime(t, precision) = *self;
        match precision {
            TimePrecision::Micros => write!(f, "{:010}.{:06}", t.secs, t.nanos / 1000),
            TimePrecision::Nanos => write!(f, "{:010}.{:09}", t.secs, t.nanos),
        }
    }
}

/// A frame in candump notation (`110#0011223344556677`).
///
/// For CAN FD only the low nibble of the flags can be shown;
/// [`LogWriter::write_frame`] refuses frames with higher flag bits rather than
/// lose them silently.
#[derive(Debug, Clone, Copy)]
pub struct CandumpFrame<'a>(pub &'a CanFrame);

impl fmt::Display for CandumpFrame<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let frame = self.0;
        match frame.kind() {
            FrameKind::Error => write!(
                f,
                "{:08X}#",
                CAN_ERR_FLAG | (frame.id().raw() & CAN_ERR_MASK)
            )?,
            _ => write!(f, "{}#", frame.id())?,
        }
        match frame.kind() {
            FrameKind::Remote { dlc: 0 } => return f.write_str("R"),
            FrameKind::Remote { dlc } => return write!(f, "R{dlc:X}"),
            FrameKind::Fd { flags } => write!(f, "#{:X}", flags & 0x0F)?,
            FrameKind::Classic | FrameKind::Error => {}
        }
        frame.data().iter().try_for_each(|b| write!(f, "{b:02X}"))
    }
}

/// Writes frames as candump log lines to any `Write` (wrap files in a
/// `BufWriter`; [`flush`](Self::flush) before the program ends).
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    out: W,
    precision: TimePrecision,
    /// One formatted line, reused so writing a frame does not allocate.
    line: Vec<u8>,
}

impl<W: Write> LogWriter<W> {
    /// A writer with six decimals, as candump.
    pub fn new(out: W) -> Self {
        Self::with_precision(out, TimePrecision::Micros)
    }

    pub fn with_precision(out: W, precision: TimePrecision) -> Self {
        Self {
            out,
            precision,
            line: Vec::with_capacity(256),
        }
    }

    /// Appends one frame line.
    ///
    /// Fails with `InvalidInput` for what a candump log cannot hold: a time
    /// before the epoch, an interface name that is empty or contains
    /// whitespace, FD flags above `0xF`.
    pub fn write_frame(
        &mut self,
        time: Timestamp,
        iface: &str,
        frame: &CanFrame,
    ) -> io::Result<()> {
        check_time(time)?;
        check_iface(iface)?;
        if let FrameKind::Fd { flags } = frame.kind() {
            if flags > 0x0F {
                return Err(invalid_input(format!(
                    "CAN FD flags {flags:#04x} do not fit the single hex digit of a candump log"
                )));
            }
        }
        self.line.clear();
        push_line(&mut self.line, time, self.precision, iface, frame);
        self.out.write_all(&self.line)
    }

    pub fn write_record(&mut self, record: &LogRecord) -> io::Result<()> {
        self.write_frame(record.time, &record.iface, &record.frame)
    }

    /// Appends a drop report exactly as candump does when the kernel's
    /// `SO_RXQ_OVFL` counter of `socket` moved by `dropped` to `total`.
    pub fn write_drop_count(&mut self, socket: &str, dropped: u32, total: u32) -> io::Result<()> {
        check_iface(socket)?;
        let plural = if dropped > 1 { "s" } else { "" };
        self.line.clear();
        writeln!(
            self.line,
            "DROPCOUNT: dropped {dropped} CAN frame{plural} on '{socket}' socket (total drops {total})"
        )?;
        self.out.write_all(&self.line)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn get_ref(&self) -> &W {
        &self.out
    }

    pub fn get_mut(&mut self) -> &mut W {
        &mut self.out
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

fn invalid_input(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

/// The line `(TIME) IFACE FRAME\n` appended to `line` byte by byte, the same
/// text as [`CandumpTime`] and [`CandumpFrame`] print: `write_frame` is on
/// the replay and bus-log hot paths, where the formatting machinery cost
/// more than the parse of the line (unit test: both forms agree).
fn push_line(
    line: &mut Vec<u8>,
    time: Timestamp,
    precision: TimePrecision,
    iface: &str,
    frame: &CanFrame,
) {
    line.push(b'(');
    push_decimal(line, time.secs.unsigned_abs(), 10);
    line.push(b'.');
    match precision {
        TimePrecision::Micros => push_decimal(line, u64::from(time.nanos / 1000), 6),
        TimePrecision::Nanos => push_decimal(line, u64::from(time.nanos), 9),
    }
    line.extend_from_slice(b") ");
    line.extend_from_slice(iface.as_bytes());
    line.push(b' ');
    match frame.kind() {
        FrameKind::Error => push_hex(line, CAN_ERR_FLAG | (frame.id().raw() & CAN_ERR_MASK), 8),
        _ if frame.id().is_extended() => push_hex(line, frame.id().raw(), 8),
        _ => push_hex(line, frame.id().raw(), 3),
    }
    line.push(b'#');
    match frame.kind() {
        FrameKind::Remote { dlc } => {
            line.push(b'R');
            if dlc != 0 {
                push_hex(line, u32::from(dlc), 1);
            }
        }
        kind => {
            if let FrameKind::Fd { flags } = kind {
                line.push(b'#');
                push_hex(line, u32::from(flags & 0x0F), 1);
            }
            for &b in frame.data() {
                push_hex(line, u32::from(b), 2);
            }
        }
    }
    line.push(b'\n');
}

const HEX_DIGITS: &[u8; 16] = b"0123456789ABCDEF";

/// Upper-case hex of `value`, zero-padded to at least `min_digits` (`{:0N X}`).
fn push_hex(line: &mut Vec<u8>, value: u32, min_digits: u32) {
    let needed = (32 - value.leading_zeros()).div_ceil(4).max(min_digits);
    for k in (0..needed).rev() {
        line.push(HEX_DIGITS[((value >> (4 * k)) & 0xF) as usize]);
    }
}

/// Decimal of `value`, zero-padded to at least `min_digits` (`{:0N}`).
fn push_decimal(line: &mut Vec<u8>, mut value: u64, min_digits: usize) {
    let mut digits = [0u8; 20];
    let mut start = digits.len();
    loop {
        start -= 1;
        digits[start] = b'0' + (value % 10) as u8;
        value /= 10;
        if value == 0 {
            break;
        }
    }
    let len = digits.len() - start;
    line.extend(std::iter::repeat_n(b'0', min_digits.saturating_sub(len)));
    line.extend_from_slice(&digits[start..]);
}

fn check_time(time: Timestamp) -> io::Result<()> {
    if time.secs < 0 || time.nanos >= 1_000_000_000 {
        return Err(invalid_input(format!(
            "time {}s + {}ns cannot be written to a candump log (before the epoch or not normalised)",
            time.secs, time.nanos
        )));
    }
    Ok(())
}

fn check_iface(iface: &str) -> io::Result<()> {
    if iface.is_empty() || iface.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err(invalid_input(format!(
            "interface name {iface:?} cannot be written to a candump log"
        )));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::CanId;

    fn line_of(frame: &CanFrame) -> String {
        let mut w = LogWriter::new(Vec::new());
        w.write_frame(Timestamp::new(1436509052, 249_713_999), "vcan0", frame)
            .unwrap();
        String::from_utf8(w.into_inner()).unwrap()
    }

    #[test]
    fn classic_frame_is_written_like_candump() {
        let f = CanFrame::classic(
            CanId::Standard(0x110),
            &[0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77],
        )
        .unwrap();
        assert_eq!(
            line_of(&f),
            "(1436509052.249713) vcan0 110#0011223344556677\n"
        );
    }

    #[test]
    fn every_frame_kind_has_candump_notation() {
        let std_id = CanId::Standard(0x12);
        let cases = [
            (CanFrame::classic(std_id, &[]).unwrap(), "012#"),
            (
                CanFrame::classic(CanId::Extended(0x12), &[0xAB]).unwrap(),
                "00000012#AB",
            ),
            (
                CanFrame::fd(std_id, &[1; 12], 0x5).unwrap(),
                "012##5010101010101010101010101",
            ),
            (CanFrame::remote(std_id, 0).unwrap(), "012#R"),
            (
                CanFrame::remote(CanId::Extended(0x12), 8).unwrap(),
                "00000012#R8",
            ),
            (
                CanFrame::error(CanId::Extended(0x4), &[0, 4, 0, 0, 0, 0, 0, 0]).unwrap(),
                "20000004#0004000000000000",
            ),
        ];
        for (frame, text) in cases {
            assert_eq!(CandumpFrame(&frame).to_string(), text);
        }
    }

    #[test]
    fn byte_by_byte_line_equals_the_display_forms() {
        let std_id = CanId::Standard(0x7FF);
        let frames = [
            CanFrame::classic(CanId::Standard(0), &[]).unwrap(),
            CanFrame::classic(std_id, &[0, 0x0F, 0xF0, 0xFF, 1, 2, 3, 4]).unwrap(),
            CanFrame::classic(CanId::Extended(0x1FFF_FFFF), &[0xAB]).unwrap(),
            CanFrame::fd(std_id, &[0xC3; 64], 0xF).unwrap(),
            CanFrame::remote(std_id, 0).unwrap(),
            CanFrame::remote(CanId::Extended(0x12), 8).unwrap(),
            CanFrame::error(CanId::Extended(0x1FFF_FFFF), &[0, 4, 0, 0, 0, 0, 0, 9]).unwrap(),
        ];
        let times = [
            Timestamp::new(0, 0),
            Timestamp::new(12, 999_999_999),
            Timestamp::new(1_436_509_052, 249_713_000),
            Timestamp::new(99_999_999_999, 1_000),
        ];
        for precision in [TimePrecision::Micros, TimePrecision::Nanos] {
            for time in times {
                for frame in &frames {
                    let mut fast = Vec::new();
                    push_line(&mut fast, time, precision, "vcan0", frame);
                    let slow = format!(
                        "({}) vcan0 {}\n",
                        CandumpTime(time, precision),
                        CandumpFrame(frame)
                    );
                    assert_eq!(String::from_utf8(fast).unwrap(), slow);
                }
            }
        }
    }

    #[test]
    fn nine_decimals_on_request_and_seconds_are_zero_padded() {
        let mut w = LogWriter::with_precision(Vec::new(), TimePrecision::Nanos);
        let f = CanFrame::classic(CanId::Standard(1), &[]).unwrap();
        w.write_frame(Timestamp::new(12, 5), "can0", &f).unwrap();
        assert_eq!(
            w.get_ref().as_slice(),
            b"(0000000012.000000005) can0 001#\n"
        );
    }

    #[test]
    fn drop_count_line_matches_candump() {
        let mut w = LogWriter::new(Vec::new());
        w.write_drop_count("vcan0", 1, 1).unwrap();
        w.write_drop_count("vcan0", 3, 4).unwrap();
        assert_eq!(
            String::from_utf8(w.into_inner()).unwrap(),
            "DROPCOUNT: dropped 1 CAN frame on 'vcan0' socket (total drops 1)\n\
             DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 4)\n"
        );
    }

    #[test]
    fn unwritable_input_is_refused() {
        let f = CanFrame::classic(CanId::Standard(1), &[]).unwrap();
        let mut w = LogWriter::new(Vec::new());
        let t = Timestamp::new(1, 0);
        assert!(w
            .write_frame(Timestamp { secs: -1, nanos: 0 }, "can0", &f)
            .is_err());
        assert!(w.write_frame(t, "", &f).is_err());
        assert!(w.write_frame(t, "can 0", &f).is_err());
        let fd = CanFrame::fd(CanId::Standard(1), &[], 0x10).unwrap();
        assert!(w.write_frame(t, "can0", &fd).is_err());
        assert!(w.get_ref().is_empty());
    }
}
