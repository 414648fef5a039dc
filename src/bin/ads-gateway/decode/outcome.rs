//! What decoding one log record gave: the thing both output formats of
//! `decode` render, and what the summary counts.

use ads_gateway::can::candump::LogRecord;
use ads_gateway::can::dbc::{Database, DecodeError, Message};
use ads_gateway::FrameKind;

use crate::decode::signal_value::ShownSignal;

#[derive(Debug)]
pub enum Outcome<'a> {
    /// A data frame of a known message, decoded.
    Decoded {
        message: &'a Message,
        signals: Vec<ShownSignal<'a>>,
    },
    /// A data frame whose id no DBC defines.
    Unknown,
    /// A data frame that could not be decoded (wrong length, bad multiplexor, ...).
    Failed {
        message: Option<&'a Message>,
        error: DecodeError,
    },
    /// A remote request (no data to decode).
    Remote {
        message: Option<&'a Message>,
        dlc: u8,
    },
    /// An error frame reported by the CAN controller.
    ErrorFrame,
}

impl<'a> Outcome<'a> {
    pub fn of(database: &'a Database, record: &LogRecord) -> Self {
        let frame = &record.frame;
        match frame.kind() {
            FrameKind::Error => return Outcome::ErrorFrame,
            FrameKind::Remote { dlc } => {
                return Outcome::Remote {
                    message: database.message_by_id(frame.id()),
                    dlc,
                }
            }
            FrameKind::Classic | FrameKind::Fd { .. } => {}
        }
        match database.decode(frame) {
            Ok(decoded) => Outcome::Decoded {
                message: decoded.message,
                signals: decoded
                    .signals
                    .iter()
                    .map(|&(signal, physical)| ShownSignal::new(signal, physical, frame.data()))
                    .collect(),
            },
            Err(DecodeError::UnknownId(_)) => Outcome::Unknown,
            Err(error) => Outcome::Failed {
                message: database.message_by_id(frame.id()),
                error,
            },
        }
    }
}

/// Counts for the summary printed at the end of `decode`.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Tally {
    pub frames: usize,
    pub decoded: usize,
    pub unknown: usize,
    pub decode_errors: usize,
    pub remote: usize,
    pub error_frames: usize,
}

impl Tally {
    pub fn count(&mut self, outcome: &Outcome<'_>) {
        self.frames += 1;
        match outcome {
            Outcome::Decoded { .. } => self.decoded += 1,
            Outcome::Unknown => self.unknown += 1,
            Outcome::Failed { .. } => self.decode_errors += 1,
            Outcome::Remote { .. } => self.remote += 1,
            Outcome::ErrorFrame => self.error_frames += 1,
        }
    }
}
