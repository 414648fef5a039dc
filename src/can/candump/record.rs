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

/// Everything a log line can be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogLine {
    Frame(LogRecord),
    DropCount(DropCount),
    /// Blank line or `#` comment.
    Nothing,
}
