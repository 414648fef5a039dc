//! Typed errors of the DBC codec: loading a database, decoding a frame,
//! encoding a message.
//!
//! Every failure of the codec on bad input is one of these values; nothing in
//! the codec panics on input. The errors name what was wrong (file, message,
//! signal, value, allowed range) so that a counted, rate-limited log line is
//! enough to find the cause.

use std::path::PathBuf;

use crate::can::frame::{CanId, FrameError};

/// Loading a DBC file into a [`super::Database`] failed.
#[derive(Debug, thiserror::Error)]
pub enum DbcError {
    #[error("cannot read DBC file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// `can-dbc` rejected the text; `message` is what it said.
    #[error("cannot parse DBC {source_name}: {message}")]
    Parse {
        source_name: String,
        message: String,
    },
    #[error("{source_name}: message {name}: {reason}")]
    InvalidMessage {
        source_name: String,
        name: String,
        reason: String,
    },
    #[error("{source_name}: signal {message}.{signal}: {reason}")]
    InvalidSignal {
        source_name: String,
        message: String,
        signal: String,
        reason: String,
    },
    #[error(
        "duplicate CAN id {id:#X}: message {second} ({second_source}) and {first} ({first_source})"
    )]
    DuplicateId {
        id: u32,
        first: String,
        first_source: String,
        second: String,
        second_source: String,
    },
    #[error("duplicate message name {name} ({first_source} and {second_source})")]
    DuplicateMessageName {
        name: String,
        first_source: String,
        second_source: String,
    },
    #[error("{source_name}: {what} is not supported by this codec")]
    Unsupported { source_name: String, what: String },
}

/// Decoding a frame or a signal failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("no message with CAN id 0x{0} in the database")]
    UnknownId(CanId),
    #[error("frame 0x{id} is a remote or error frame, not a data frame")]
    NotDataFrame { id: CanId },
    #[error("message {message} needs {expected} bytes, the frame has {actual}")]
    WrongLength {
        message: String,
        expected: usize,
        actual: usize,
    },
    #[error("signal {signal} needs {needed} bytes of data, got {actual}")]
    DataTooShort {
        signal: String,
        needed: usize,
        actual: usize,
    },
    #[error(
        "message {message}: multiplexor {multiplexor} has value {value}, which selects no signals"
    )]
    UnknownMuxValue {
        message: String,
        multiplexor: String,
        value: u64,
    },
    #[error("signal {signal}: raw value {raw} does not fit in an i64 (use decode_raw_u64)")]
    RawTooLarge { signal: String, raw: u64 },
}

/// Encoding a message or a signal failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    #[error("no message named {0} in the database")]
    UnknownMessage(String),
    #[error("message {message} has no signal named {signal}")]
    UnknownSignal { message: String, signal: String },
    #[error("signal {signal} given twice for message {message}")]
    DuplicateSignal { message: String, signal: String },
    /// The physical value is outside the signal's `[min|max]` from the DBC.
    #[error("signal {signal}: value {value} is out of range [{min}, {max}]")]
    OutOfRange {
        signal: String,
        value: f64,
        min: f64,
        max: f64,
    },
    /// The value cannot be stored in the signal's bits (NaN, overflow of the
    /// raw integer width, or of float32).
    #[error("signal {signal}: value {value} is not representable: {reason}")]
    NotRepresentable {
        signal: String,
        value: f64,
        reason: String,
    },
    /// A raw integer does not fit in the signal's bit width.
    #[error("signal {signal}: raw value {raw} does not fit in [{min}, {max}]")]
    RawOutOfRange {
        signal: String,
        raw: i128,
        min: i128,
        max: i128,
    },
    #[error(
        "message {message} is multiplexed: the value of multiplexor {multiplexor} is required"
    )]
    MuxValueMissing {
        message: String,
        multiplexor: String,
    },
    #[error("message {message}: multiplexor {multiplexor} = {mux_value} selects no signals")]
    UnknownMuxValue {
        message: String,
        multiplexor: String,
        mux_value: u64,
    },
    #[error("message {message}: signal {signal} is not sent when {multiplexor} = {mux_value}")]
    SignalNotInMux {
        message: String,
        signal: String,
        multiplexor: String,
        mux_value: u64,
    },
    #[error("signal {signal} needs {needed} bytes of data, the buffer has {actual}")]
    BufferTooShort {
        signal: String,
        needed: usize,
        actual: usize,
    },
    #[error(transparent)]
    Frame(#[from] FrameError),
}
