//! Plain data types for CAN frames, independent of any socket or log format.
//!
//! Everything above the bus layer (codec, logs, sensor assembly) speaks in
//! these types; the SocketCAN layer converts to and from `socketcan` frames at
//! the edge. A frame holds its payload inline (`[u8; 64]`), so passing frames
//! around never allocates.

use std::fmt;

/// Largest payload of any frame (CAN FD).
pub const MAX_FD_LEN: usize = 64;
/// Largest payload of a classical CAN frame.
pub const MAX_CLASSIC_LEN: usize = 8;

/// CAN FD payload lengths allowed by the standard (DLC 0..=15).
pub const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// A CAN identifier: 11-bit standard or 29-bit extended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CanId {
    Standard(u16),
    Extended(u32),
}

impl CanId {
    /// A standard id, or `None` if it does not fit in 11 bits.
    pub fn standard(id: u16) -> Option<Self> {
        (id <= 0x7FF).then_some(CanId::Standard(id))
    }

    /// An extended id, or `None` if it does not fit in 29 bits.
    pub fn extended(id: u32) -> Option<Self> {
        (id <= 0x1FFF_FFFF).then_some(CanId::Extended(id))
    }

    /// The numeric id without any flag bit.
    pub fn raw(self) -> u32 {
        match self {
            CanId::Standard(id) => u32::from(id),
            CanId::Extended(id) => id,
        }
    }

    pub fn is_extended(self) -> bool {
        matches!(self, CanId::Extended(_))
    }
}

impl fmt::Display for CanId {
    /// candump style: 3 hex digits for standard ids, 8 for extended ids.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CanId::Standard(id) => write!(f, "{id:03X}"),
            CanId::Extended(id) => write!(f, "{id:08X}"),
        }
    }
}

/// What kind of frame this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FrameKind {
    /// Classical CAN data frame (0..=8 bytes).
    Classic,
    /// CAN FD data frame; `flags` as in candump (`0x1` BRS, `0x2` ESI).
    Fd { flags: u8 },
    /// Remote transmission request with the requested DLC (no payload).
    Remote { dlc: u8 },
    /// Error frame: the id carries the error class bits, the payload the details.
    Error,
}

/// Errors constructing a frame from untrusted parts.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("payload of {len} bytes is too long for a {kind} frame (max {max})")]
    TooLong {
        len: usize,
        kind: &'static str,
        max: usize,
    },
    #[error("{len} bytes is not a valid CAN FD length (0..8, 12, 16, 20, 24, 32, 48, 64)")]
    InvalidFdLength { len: usize },
    #[error("remote frame DLC {dlc} is larger than 8")]
    InvalidRemoteDlc { dlc: u8 },
}

/// One CAN frame: id, kind and payload held inline.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: CanId,
    kind: FrameKind,
    len: u8,
    data: [u8; MAX_FD_LEN],
}

impl CanFrame {
    /// A classical data frame with up to 8 bytes.
    pub fn classic(id: CanId, payload: &[u8]) -> Result<Self, FrameError> {
        if payload.len() > MAX_CLASSIC_LEN {
            return Err(FrameError::TooLong {
                len: payload.len(),
                kind: "classical CAN",
                max: MAX_CLASSIC_LEN,
            });
        }
        Ok(Self::with_payload(id, FrameKind::Classic, payload))
    }

    /// A CAN FD data frame; the length must be one of [`FD_LENGTHS`].
    pub fn fd(id: CanId, payload: &[u8], flags: u8) -> Result<Self, FrameError> {
        if payload.len() > MAX_FD_LEN {
            return Err(FrameError::TooLong {
                len: payload.len(),
                kind: "CAN FD",
                max: MAX_FD_LEN,
            });
        }
        if !FD_LENGTHS.contains(&payload.len()) {
            return Err(FrameError::InvalidFdLength { len: payload.len() });
        }
        Ok(Self::with_payload(id, FrameKind::Fd { flags }, payload))
    }

    /// A remote transmission request.
    pub fn remote(id: CanId, dlc: u8) -> Result<Self, FrameError> {
        if usize::from(dlc) > MAX_CLASSIC_LEN {
            return Err(FrameError::InvalidRemoteDlc { dlc });
        }
        Ok(Self::with_payload(id, FrameKind::Remote { dlc }, &[]))
    }

    /// An error frame (id = error class bits, payload = up to 8 detail bytes).
    pub fn error(id: CanId, payload: &[u8]) -> Result<Self, FrameError> {
        if payload.len() > MAX_CLASSIC_LEN {
            return Err(FrameError::TooLong {
                len: payload.len(),
                kind: "error",
                max: MAX_CLASSIC_LEN,
            });
        }
        Ok(Self::with_payload(id, FrameKind::Error, payload))
    }

    fn with_payload(id: CanId, kind: FrameKind, payload: &[u8]) -> Self {
        let mut data = [0u8; MAX_FD_LEN];
        data[..payload.len()].copy_from_slice(payload);
        Self {
            id,
            kind,
            len: payload.len() as u8,
            data,
        }
    }

    pub fn id(&self) -> CanId {
        self.id
    }

    pub fn kind(&self) -> FrameKind {
        self.kind
    }

    /// The payload (empty for remote frames).
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn is_data(&self) -> bool {
        matches!(self.kind, FrameKind::Classic | FrameKind::Fd { .. })
    }
}

impl fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CanFrame({}, {:?}, ", self.id, self.kind)?;
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        write!(f, ")")
    }
}

/// A point in time as seconds and nanoseconds since an epoch (the Unix epoch
/// for kernel receive timestamps; the log's own epoch for replays).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Timestamp {
    pub secs: i64,
    /// 0..1_000_000_000
    pub nanos: u32,
}

impl Timestamp {
    pub fn new(secs: i64, nanos: u32) -> Self {
        let carry = i64::from(nanos / 1_000_000_000);
        Self {
            secs: secs + carry,
            nanos: nanos % 1_000_000_000,
        }
    }

    pub fn from_micros(micros: i64) -> Self {
        Self {
            secs: micros.div_euclid(1_000_000),
            nanos: (micros.rem_euclid(1_000_000) * 1000) as u32,
        }
    }

    pub fn as_secs_f64(self) -> f64 {
        self.secs as f64 + f64::from(self.nanos) * 1e-9
    }

    pub fn as_micros(self) -> i64 {
        self.secs * 1_000_000 + i64::from(self.nanos / 1000)
    }
}

/// A frame with the time it was seen on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimedFrame {
    pub time: Timestamp,
    pub frame: CanFrame,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_rejects_nine_bytes() {
        let id = CanId::Standard(0x100);
        assert!(CanFrame::classic(id, &[0; 9]).is_err());
        assert_eq!(CanFrame::classic(id, &[1, 2]).map(|f| f.len()), Ok(2));
    }

    #[test]
    fn fd_rejects_odd_lengths() {
        let id = CanId::Standard(0x100);
        assert_eq!(
            CanFrame::fd(id, &[0; 9], 0),
            Err(FrameError::InvalidFdLength { len: 9 })
        );
        assert!(CanFrame::fd(id, &[0; 12], 1).is_ok());
    }

    #[test]
    fn id_display_is_candump_style() {
        assert_eq!(CanId::Standard(0x12).to_string(), "012");
        assert_eq!(CanId::Extended(0x12).to_string(), "00000012");
        assert_eq!(CanId::standard(0x800), None);
    }

    #[test]
    fn timestamp_from_negative_micros() {
        let t = Timestamp::from_micros(-1);
        assert_eq!((t.secs, t.nanos), (-1, 999_999_000));
        assert_eq!(t.as_micros(), -1);
    }
}
