//! Errors of the ASC and BLF readers, and [`LogError`], the error of any log
//! format with where in the file it was.

use std::fmt;
use std::io;

use crate::can::candump::LineError;
use crate::can::frame::FrameError;

/// What is wrong with one line of an ASC log.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AscError {
    #[error("bad time `{0}` (expected seconds like `1.234567`)")]
    BadTime(String),
    #[error("bad CAN id `{0}`")]
    BadId(String),
    #[error("CAN id `{0}` out of range (standard ids are at most 7FF, extended at most 1FFFFFFF)")]
    IdOutOfRange(String),
    #[error("bad DLC `{0}`")]
    BadDlc(String),
    #[error("bad data byte `{0}`")]
    BadData(String),
    #[error("the frame has {expected} data bytes by its DLC but the line has {found}")]
    MissingData { expected: usize, found: usize },
    #[error("incomplete frame line (missing {0})")]
    Incomplete(&'static str),
    #[error("not an ASC line: `{0}`")]
    Unrecognised(String),
    #[error("bad `base` line `{0}` (expected `base hex|dec timestamps absolute|relative`)")]
    BadBase(String),
    #[error(transparent)]
    Frame(#[from] FrameError),
}

/// What is wrong with part of a BLF file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BlfError {
    #[error("not a BLF file (no `LOGG` signature)")]
    NotBlf,
    #[error("file header size {0} out of range (144..={max})", max = super::blf::MAX_FILE_HEADER_BYTES)]
    BadFileHeaderSize(u32),
    #[error("no `LOBJ` signature where an object should start")]
    MissingObjectSignature,
    #[error("object size {size} out of range ({min}..={max} bytes)")]
    BadObjectSize { size: u32, min: u32, max: u32 },
    #[error("object header version {0} unknown (expected 1 or 2)")]
    UnknownHeaderVersion(u16),
    #[error("object header size {0} too small for its version")]
    BadHeaderSize(u16),
    #[error("log container compression method {0} unknown (expected 0 or 2)")]
    UnknownCompression(u16),
    #[error("log container is not valid zlib data")]
    BadZlib,
    #[error("log container unpacks to more than {max} bytes")]
    ContainerTooLarge { max: usize },
    #[error("object of type {kind} is {size} bytes, too short for its fields")]
    ObjectTooShort { kind: u32, size: usize },
    #[error("CAN id {0:#x} out of range (standard ids are at most 7FF)")]
    IdOutOfRange(u32),
    #[error("the file ends inside an object")]
    Truncated,
    #[error("{0} bytes that do not make an object at the end of the file")]
    TrailingBytes(usize),
    #[error(transparent)]
    Frame(#[from] FrameError),
}

/// Where in a log an error is: a 1-based line of a text log or a byte offset
/// of a binary one (for BLF objects inside compressed containers, the offset
/// of the container).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Position {
    Line(usize),
    Byte(u64),
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Position::Line(n) => write!(f, "line {n}"),
            Position::Byte(n) => write!(f, "byte {n}"),
        }
    }
}

/// An error of any log format, with its position.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LogError {
    #[error(transparent)]
    Candump(#[from] LineError),
    #[error("{position}: {kind}")]
    Asc { position: Position, kind: AscError },
    #[error("{position}: {kind}")]
    Blf { position: Position, kind: BlfError },
    #[error("{position}: read error: {kind}")]
    Io {
        position: Position,
        kind: io::ErrorKind,
    },
}

impl LogError {
    /// True for bad input (counted and skipped), false for a read error
    /// (which ends the log).
    pub fn is_malformed(&self) -> bool {
        match self {
            LogError::Candump(e) => e.is_malformed(),
            LogError::Io { .. } => false,
            LogError::Asc { .. } | LogError::Blf { .. } => true,
        }
    }

    pub fn position(&self) -> Position {
        match self {
            LogError::Candump(e) => Position::Line(e.line),
            LogError::Asc { position, .. }
            | LogError::Blf { position, .. }
            | LogError::Io { position, .. } => *position,
        }
    }

    /// What is wrong, without the position.
    pub fn description(&self) -> String {
        match self {
            LogError::Candump(e) => e.kind.to_string(),
            LogError::Asc { kind, .. } => kind.to_string(),
            LogError::Blf { kind, .. } => kind.to_string(),
            LogError::Io { kind, .. } => format!("read error: {kind}"),
        }
    }
}
