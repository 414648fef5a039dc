//! Writing Vector ASC logs (`ads-gateway log --format asc`), in the layout
//! python-can's `ASCWriter` writes and CANoe reads (see [`super::asc`]).
//!
//! The trigger block starts at the first frame's time truncated to the
//! millisecond (what an ASC date holds), and event times are offsets from
//! that start, so reading the file back gives every time to the microsecond
//! (python-can offsets from the exact first time, which loses up to 1 ms).
//! Interfaces become channels 1, 2, ... in the order they first appear; all
//! frames are `Rx` (the logger receives).
//!
//! [`CandumpToAsc`] lets the candump-writing bus logger write ASC: it takes
//! the candump lines the logger writes and writes each as an ASC event
//! (`DROPCOUNT` lines become `//` comments, which ASC readers skip).

use std::io::{self, Write};

use super::calendar::format_asc_date;
use crate::can::candump::{parse_log_line, LogLine};
use crate::can::frame::{CanFrame, FrameKind, Timestamp};

/// Writes frames as an ASC log.
#[derive(Debug)]
pub struct AscWriter<W: Write> {
    out: W,
    start: Option<Timestamp>,
    channels: Vec<String>,
}

impl<W: Write> AscWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            start: None,
            channels: Vec::new(),
        }
    }

    pub fn write_frame(
        &mut self,
        time: Timestamp,
        iface: &str,
        frame: &CanFrame,
    ) -> io::Result<()> {
        let start = self.start_at(time)?;
        let channel = self.channel_of(iface);
        let offset_us = (time.as_micros() - start.as_micros()).max(0);
        let offset = format!("{}.{:06}", offset_us / 1_000_000, offset_us % 1_000_000);
        let id = frame.id();
        let id_text = if id.is_extended() {
            format!("{:X}x", id.raw())
        } else {
            format!("{:X}", id.raw())
        };
        let data = hex_bytes(frame.data());
        match frame.kind() {
            FrameKind::Error => writeln!(self.out, "{offset:>11} {channel}  ErrorFrame"),
            FrameKind::Remote { dlc } => {
                writeln!(
                    self.out,
                    "{offset:>11} {channel}  {id_text:<15} Rx   r {dlc:x}"
                )
            }
            FrameKind::Classic => writeln!(
                self.out,
                "{offset:>11} {channel}  {id_text:<15} Rx   d {:x} {data}",
                frame.len()
            ),
            FrameKind::Fd { flags } => {
                let brs = flags & 0x1;
                let esi = (flags >> 1) & 0x1;
                let dlc = fd_dlc(frame.len());
                // EDL, BRS, ESI bits of the ASC flags field (as python-can).
                let asc_flags = 0x1000 | (u32::from(brs) << 13) | (u32::from(esi) << 14);
                writeln!(
                    self.out,
                    "{offset:>11} CANFD {channel:>3} Rx   {id_text:>8}  {:>32} {brs} {esi} {dlc:x} {:>2} {data} {:>8} {:>4} {asc_flags:>8X} {:>8} {:>8} {:>8} {:>8} {:>8}",
                    "", frame.len(), 0, 0, 0, 0, 0, 0, 0
                )
            }
        }
    }

    /// A `//` comment line (after the header if a frame started it).
    pub fn write_comment(&mut self, text: &str) -> io::Result<()> {
        writeln!(self.out, "// {text}")
    }

    /// Ends the trigger block and flushes; returns the output.
    pub fn finish(mut self) -> io::Result<W> {
        if self.start.is_some() {
            writeln!(self.out, "End TriggerBlock")?;
        }
        self.out.flush()?;
        Ok(self.out)
    }

    /// The trigger block's start; writes the header at the first frame.
    fn start_at(&mut self, time: Timestamp) -> io::Result<Timestamp> {
        if let Some(start) = self.start {
            return Ok(start);
        }
        let start = Timestamp::new(time.secs, time.nanos / 1_000_000 * 1_000_000);
        let date = format_asc_date(start);
        writeln!(self.out, "date {date}")?;
        writeln!(self.out, "base hex  timestamps absolute")?;
        writeln!(self.out, "no internal events logged")?;
        writeln!(self.out, "// written by ads-gateway")?;
        writeln!(self.out, "Begin Triggerblock {date}")?;
        writeln!(self.out, "{:>11} Start of measurement", "0.000000")?;
        self.start = Some(start);
        Ok(start)
    }

    fn channel_of(&mut self, iface: &str) -> usize {
        match self.channels.iter().position(|c| c == iface) {
            Some(i) => i + 1,
            None => {
                self.channels.push(iface.to_owned());
                self.channels.len()
            }
        }
    }
}

/// The DLC of a CAN FD payload length (a valid FD length).
fn fd_dlc(len: usize) -> usize {
    crate::can::frame::FD_LENGTHS
        .iter()
        .position(|&l| l >= len)
        .unwrap_or(15)
}

fn hex_bytes(data: &[u8]) -> String {
    let mut text = String::with_capacity(data.len() * 3);
    for (i, b) in data.iter().enumerate() {
        if i > 0 {
            text.push(' ');
        }
        text.push_str(&format!("{b:02X}"));
    }
    text
}

/// An [`io::Write`] that takes candump log lines and writes them as ASC.
#[derive(Debug)]
pub struct CandumpToAsc<W: Write> {
    asc: AscWriter<W>,
    pending: Vec<u8>,
}

/// Longest candump line buffered while waiting for its end.
const MAX_PENDING_BYTES: usize = 4096;

impl<W: Write> CandumpToAsc<W> {
    pub fn new(out: W) -> Self {
        Self {
            asc: AscWriter::new(out),
            pending: Vec::with_capacity(256),
        }
    }

    pub fn finish(self) -> io::Result<W> {
        self.asc.finish()
    }

    fn convert_line(&mut self, line: &[u8]) -> io::Result<()> {
        let invalid = |what: String| io::Error::new(io::ErrorKind::InvalidData, what);
        let text =
            std::str::from_utf8(line).map_err(|_| invalid("candump line not UTF-8".into()))?;
        match parse_log_line(text).map_err(|e| invalid(format!("candump line `{text}`: {e}")))? {
            LogLine::Frame(record) => {
                self.asc
                    .write_frame(record.time, &record.iface, &record.frame)
            }
            LogLine::DropCount(_) => self.asc.write_comment(text.trim()),
            LogLine::Nothing => Ok(()),
        }
    }
}

impl<W: Write> Write for CandumpToAsc<W> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        for &b in bytes {
            if b == b'\n' {
                let line = std::mem::take(&mut self.pending);
                self.convert_line(&line)?;
                self.pending = line;
                self.pending.clear();
            } else if self.pending.len() < MAX_PENDING_BYTES {
                self.pending.push(b);
            } else {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    "candump line too long",
                ));
            }
        }
        Ok(bytes.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.asc.out.flush()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::candump::{LogWriter, TimePrecision};
    use crate::can::frame::CanId;
    use crate::can::logformat::asc::AscReader;
    use crate::can::logformat::ChannelNames;

    #[test]
    fn frames_written_as_asc_read_back_to_the_microsecond() {
        let frames = [
            CanFrame::classic(CanId::Standard(0x100), &[1, 2, 3]).unwrap(),
            CanFrame::classic(CanId::Extended(0x1234), &[]).unwrap(),
            CanFrame::remote(CanId::Standard(0x7FF), 8).unwrap(),
            CanFrame::fd(CanId::Standard(0x110), &[7; 12], 0x1).unwrap(),
            CanFrame::error(CanId::Extended(0), &[]).unwrap(),
        ];
        let mut writer =
            LogWriter::with_precision(CandumpToAsc::new(Vec::new()), TimePrecision::Nanos);
        for (i, frame) in frames.iter().enumerate() {
            let time = Timestamp::new(1_700_004_250, 8_813_000 + i as u32 * 1_000_250);
            let iface = if i == 1 { "vcan1" } else { "vcan0" };
            writer.write_frame(time, iface, frame).unwrap();
        }
        writer.write_drop_count("vcan0", 2, 2).unwrap();
        let text = String::from_utf8(writer.into_inner().finish().unwrap()).unwrap();
        assert!(
            text.contains("Begin Triggerblock Tue Nov 14 23:24:10.008 2023"),
            "{text}"
        );
        assert!(text.ends_with("End TriggerBlock\n"), "{text}");
        let mut reader = AscReader::new(text.as_bytes(), ChannelNames::Numbered);
        let records: Vec<_> = reader.by_ref().map(Result::unwrap).collect();
        assert_eq!(reader.malformed_count(), 0, "{text}");
        assert_eq!(records.len(), frames.len());
        for (i, (record, frame)) in records.iter().zip(&frames).enumerate() {
            assert_eq!(&record.frame, frame, "{text}");
            // ASC keeps microseconds: 8_813_000 + i·1_000_250 ns, to the µs.
            let nanos = 8_813_000 + i as u32 * 1_000_250;
            assert_eq!(
                record.time,
                Timestamp::new(1_700_004_250, nanos / 1000 * 1000)
            );
        }
        assert_eq!(records[1].iface, "can1");
    }
}
