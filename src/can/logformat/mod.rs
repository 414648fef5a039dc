//! Bus logs other tools write, read (and ASC written) next to candump:
//! Vector ASC ([`asc`], text) and Vector BLF ([`blf`], binary, zlib
//! containers), as python-can's `can.io.asc` / `can.io.blf` read and write
//! them. [`LogSource`] opens any of the three formats, picked by
//! [`InputFormat`] (file extension or an explicit choice), and yields the same
//! [`LogRecord`]s as the candump reader, so `decode` and `replay` treat every
//! format alike.
//!
//! Like the candump reader, every reader here turns bad input into a typed
//! error value with its position, counts it and goes on; only a read error of
//! the file itself ends a log.
//!
//! ASC and BLF number their channels (1, 2, ...) instead of naming
//! interfaces: channel N becomes interface `can{N-1}` (python-can's channel
//! numbering), unless [`ChannelNames::Fixed`] names them all.

pub mod asc;
pub mod asc_writer;
pub mod blf;
pub mod calendar;
pub mod error;
pub mod source;

#[doc(no_inline)]
pub use crate::can::candump::LogRecord;
pub use error::{AscError, BlfError, LogError, Position};
pub use source::{ChannelNames, InputFormat, LogSource};
