//! candump `-l` logs: the bus traffic format that `candump` writes,
//! `canplayer` replays and `cantools decode` reads.
//!
//! `(1436509052.249713) vcan0 110#0011223344556677`: receive time (Unix
//! epoch, 6 decimals as candump writes, 9 accepted), interface, frame. See
//! [`parse`] for the full grammar, [`LogReader`] for the tolerant reader (a
//! malformed line is an error value with its line number, counted, skipped)
//! and [`LogWriter`] for output that candump's tools accept.

pub mod error;
pub mod parse;
pub mod reader;
pub mod record;
pub mod writer;

pub use error::{LineError, LineErrorKind, ParseError};
pub use parse::{parse_line, parse_log_line};
pub use reader::LogReader;
pub use record::{DropCount, LogLine, LogRecord};
pub use writer::{CandumpFrame, CandumpTime, LogWriter, TimePrecision};
