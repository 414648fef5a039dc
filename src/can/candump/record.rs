//! The things a candump log line can hold: a frame record, a `DROPCOUNT`
//! report, or nothing (blank line, comment).

use crate::can::frame::{CanFrame, Timestamp};

/// One frame of a candump log: when and where it was seen, and the frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogRecord {
    /// Receive time (Unix epoch for live captures).
    pub time: Timestamp,
    /// Interface name as written in the log (`vcan0`, `can1`, ...).
    pub iface: String,
    pub frame: CanFrame,
}

/// A frame record borrowing its interface name from the line it was read
/// from: what [`super::LogReader::next_record`] yields, so that reading a log
/// allocates nothing per line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogRecordRef<'a> {
    pub time: Timestamp,
    pub iface: &'a str,
    pub frame: CanFrame,
}

impl LogRecordRef<'_> {
    /// The owned record (allocates the interface name).
    pub fn to_record(&self) -> LogRecord {
        LogRecord {
            time: self.time,
            iface: self.iface.to_owned(),
            frame: self.frame,
        }
    }
}

/// A `DROPCOUNT:` line, as candump writes when the kernel reports
/// (`SO_RXQ_OVFL`) that frames were dropped on a socket because its receive
/// queue was full:
/// `DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 5)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DropCount {
    /// Frames dropped since the previous report.
    pub dropped: u32,
    /// The socket's name as candump prints it (the interface argument).
    pub socket: String,
    /// The socket's running drop counter (wraps at 2^32).
    pub total: u32,
}

/// Everything a log line can be, a frame's interface name borrowed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogLineRef<'a> {
    Frame(LogRecordRef<'a>),
    DropCount(DropCount),
    /// Blank line or `#` comment.
    Nothing,
}

/// Everything a log line can be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogLine {
    Frame(LogRecord),
    DropCount(DropCount),
    /// Blank line or `#` comment.
    Nothing,
}
