//! Errors from reading candump logs: what is wrong with one line
//! ([`ParseError`]) and where it was ([`LineError`]).
//!
//! A malformed line is an ordinary value: the reader returns it, counts it and
//! goes on with the next line. Nothing in this module panics.

use std::fmt;
use std::io;

use crate::can::frame::FrameError;

/// What is wrong with one log line.
///
/// Variants that quote the offending text keep at most
/// [`MAX_QUOTED_CHARS`] characters of it so an error about a huge line stays
/// small.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    #[error("expected a timestamp like `(1436509052.249713)` at the start of the line")]
    MissingTimestamp,
    #[error("bad timestamp `{0}` (expected `(SECONDS.FRACTION)` with 1 to 9 decimals)")]
    BadTimestamp(String),
    #[error("missing interface name after the timestamp")]
    MissingInterface,
    #[error("missing CAN frame after the interface name")]
    MissingFrame,
    #[error("unexpected text `{0}` after the frame")]
    TrailingText(String),
    #[error("no `#` between CAN id and data in `{0}`")]
    MissingIdDelimiter(String),
    #[error("bad CAN id `{0}` (expected 3 hex digits, or 8 for extended and error frames)")]
    BadId(String),
    #[error("CAN id `{0}` out of range (standard ids are at most 7FF, extended at most 1FFFFFFF)")]
    IdOutOfRange(String),
    #[error("bad data `{0}` (expected pairs of hex digits, optionally separated by `.`)")]
    BadData(String),
    #[error("bad CAN FD flags in `{0}` (expected one hex digit after `##`)")]
    BadFdFlags(String),
    #[error("bad remote frame `{0}` (expected `R` or `R0`..`R8`)")]
    BadRemote(String),
    #[error("bad raw DLC in `{0}` (expected `_9`..`_F` after 8 data bytes)")]
    BadRawDlc(String),
    #[error("{0} frames cannot be {1}")]
    InvalidCombination(&'static str, &'static str),
    #[error("CAN XL frames (`###`) are not supported")]
    CanXlUnsupported,
    #[error("bad DROPCOUNT line `{0}`")]
    BadDropCount(String),
    #[error(transparent)]
    Frame(#[from] FrameError),
}

/// Longest excerpt of the input that a [`ParseError`] quotes.
pub const MAX_QUOTED_CHARS: usize = 80;

/// Copies at most [`MAX_QUOTED_CHARS`] characters of `text` for an error message.
pub(crate) fn quote(text: &str) -> String {
    match text.char_indices().nth(MAX_QUOTED_CHARS) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text.to_owned(),
    }
}

/// Why a line could not be turned into a record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LineErrorKind {
    /// The line is text but not a valid candump log line.
    Parse(ParseError),
    /// The line is not valid UTF-8.
    NotUtf8,
    /// The line is longer than any candump line can be; the rest of it was skipped.
    TooLong { max: usize },
    /// Reading failed; the reader stops after reporting this.
    Io(io::ErrorKind),
}

impl fmt::Display for LineErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LineErrorKind::Parse(e) => e.fmt(f),
            LineErrorKind::NotUtf8 => write!(f, "line is not valid UTF-8"),
            LineErrorKind::TooLong { max } => write!(f, "line longer than {max} bytes"),
            LineErrorKind::Io(kind) => write!(f, "read error: {kind}"),
        }
    }
}

/// A bad line of a log, with its 1-based line number.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {kind}")]
pub struct LineError {
    pub line: usize,
    pub kind: LineErrorKind,
}

impl LineError {
    /// True for a malformed line (counted and skipped), false for a read error
    /// (which ends the log).
    pub fn is_malformed(&self) -> bool {
        !matches!(self.kind, LineErrorKind::Io(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quote_shortens_long_text_on_a_char_boundary() {
        let long = "é".repeat(200);
        let quoted = quote(&long);
        assert_eq!(quoted.chars().count(), MAX_QUOTED_CHARS + 3);
        assert_eq!(quote("abc"), "abc");
    }

    #[test]
    fn line_error_names_the_line() {
        let e = LineError {
            line: 7,
            kind: LineErrorKind::Parse(ParseError::MissingFrame),
        };
        assert_eq!(
            e.to_string(),
            "line 7: missing CAN frame after the interface name"
        );
        assert!(e.is_malformed());
    }
}
