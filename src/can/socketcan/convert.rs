//! Conversions between `socketcan` 4 frames and our [`CanFrame`], and from
//! the kernel's wire layout (`struct can_frame` / `struct canfd_frame`, the
//! bytes `recvmsg` returns on a CAN_RAW socket) to `socketcan` frames.
//!
//! The rest of the crate never sees a `socketcan` type: everything above the
//! bus layer speaks [`CanFrame`].
//!
//! CAN FD flags: `socketcan` forces `CANFD_FDF` (0x04) on every FD frame it
//! builds, whatever the kernel delivered, so that bit carries no information
//! here; it is dropped on the way in (the frame kind already says "FD") and
//! set again on the way out. The BRS (0x01) and ESI (0x02) bits pass through.

use socketcan::frame::{can_frame_default, canfd_frame_default};
use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanErrorFrame, CanFdFrame, CanRemoteFrame, EmbeddedFrame,
    ExtendedId, Id, StandardId,
};

use crate::can::frame::{CanFrame, CanId, FrameError};

/// Size of a classical `struct can_frame` (`CAN_MTU`).
pub const CAN_MTU: usize = 16;
/// Size of a `struct canfd_frame` (`CANFD_MTU`).
pub const CANFD_MTU: usize = 72;
/// `CANFD_FDF`: "this is an FD frame", implied by the frame kind.
const CANFD_FDF: u8 = 0x04;

/// Why a frame could not be converted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConvertError {
    #[error("CAN id {0:?} does not fit its format (11 or 29 bits)")]
    InvalidId(CanId),
    #[error("socketcan refused the frame {0}")]
    Rejected(String),
    #[error("{0} bytes from the socket are neither a CAN frame ({CAN_MTU}) nor a CAN FD frame ({CANFD_MTU})")]
    UnexpectedLength(usize),
    #[error(transparent)]
    Frame(#[from] FrameError),
}

fn to_socketcan_id(id: CanId) -> Result<Id, ConvertError> {
    match id {
        CanId::Standard(raw) => StandardId::new(raw).map(Id::Standard),
        CanId::Extended(raw) => ExtendedId::new(raw).map(Id::Extended),
    }
    .ok_or(ConvertError::InvalidId(id))
}

fn from_socketcan_id(id: Id) -> CanId {
    match id {
        Id::Standard(id) => CanId::Standard(id.as_raw()),
        Id::Extended(id) => CanId::Extended(id.as_raw()),
    }
}

/// Our frame as a `socketcan` frame, ready to write to a socket.
pub fn to_socketcan(frame: &CanFrame) -> Result<CanAnyFrame, ConvertError> {
    let rejected = || ConvertError::Rejected(format!("{frame:?}"));
    Ok(match frame.kind() {
        crate::FrameKind::Classic => {
            let id = to_socketcan_id(frame.id())?;
            CanAnyFrame::Normal(CanDataFrame::new(id, frame.data()).ok_or_else(rejected)?)
        }
        crate::FrameKind::Remote { dlc } => {
            let id = to_socketcan_id(frame.id())?;
            CanAnyFrame::Remote(
                CanRemoteFrame::new_remote(id, usize::from(dlc)).ok_or_else(rejected)?,
            )
        }
        crate::FrameKind::Error => CanAnyFrame::Error(
            CanErrorFrame::new_error(frame.id().raw(), frame.data()).map_err(|_| rejected())?,
        ),
        crate::FrameKind::Fd { flags } => {
            let id = to_socketcan_id(frame.id())?;
            let flags = FdFlags::from_bits_truncate(flags);
            CanAnyFrame::Fd(CanFdFrame::with_flags(id, frame.data(), flags).ok_or_else(rejected)?)
        }
    })
}

/// A `socketcan` frame as ours. Error frames keep their error class bits as
/// an extended id (the error flag itself is the frame kind).
pub fn from_socketcan(frame: &CanAnyFrame) -> Result<CanFrame, ConvertError> {
    Ok(match frame {
        CanAnyFrame::Normal(f) => CanFrame::classic(from_socketcan_id(f.id()), f.data())?,
        CanAnyFrame::Remote(f) => CanFrame::remote(from_socketcan_id(f.id()), f.dlc() as u8)?,
        CanAnyFrame::Error(f) => CanFrame::error(CanId::Extended(f.error_bits()), f.data())?,
        CanAnyFrame::Fd(f) => CanFrame::fd(
            from_socketcan_id(f.id()),
            f.data(),
            f.flags().bits() & !CANFD_FDF,
        )?,
    })
}

/// The `socketcan` frame held by the bytes one `recvmsg` returned: a
/// `struct can_frame` (16 bytes) or `struct canfd_frame` (72 bytes), in
/// native byte order, as linux/can.h lays them out.
pub fn socketcan_from_kernel_bytes(bytes: &[u8]) -> Result<CanAnyFrame, ConvertError> {
    let can_id = |b: &[u8]| -> u32 {
        let mut word = [0u8; 4];
        word.copy_from_slice(&b[..4]);
        u32::from_ne_bytes(word)
    };
    match bytes.len() {
        CAN_MTU => {
            // can_id, can_dlc (len), __pad, __res0, len8_dlc, data[8]
            let mut raw = can_frame_default();
            raw.can_id = can_id(bytes);
            raw.can_dlc = bytes[4];
            raw.len8_dlc = bytes[7];
            raw.data.copy_from_slice(&bytes[8..CAN_MTU]);
            Ok(CanAnyFrame::from(socketcan::CanFrame::from(raw)))
        }
        CANFD_MTU => {
            // can_id, len, flags, __res0, __res1, data[64]
            let mut raw = canfd_frame_default();
            raw.can_id = can_id(bytes);
            raw.len = bytes[4];
            raw.flags = bytes[5];
            raw.data.copy_from_slice(&bytes[8..CANFD_MTU]);
            Ok(CanAnyFrame::Fd(CanFdFrame::from(raw)))
        }
        n => Err(ConvertError::UnexpectedLength(n)),
    }
}

/// Our frame from the bytes of one `recvmsg` (see [`socketcan_from_kernel_bytes`]).
pub fn from_kernel_bytes(bytes: &[u8]) -> Result<CanFrame, ConvertError> {
    from_socketcan(&socketcan_from_kernel_bytes(bytes)?)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::FD_LENGTHS;
    use proptest::prelude::*;

    /// The kernel's bytes for a frame, built field by field from linux/can.h.
    fn kernel_bytes(frame: &CanFrame) -> Vec<u8> {
        let mut id = match frame.id() {
            CanId::Standard(id) => u32::from(id),
            CanId::Extended(id) => id | 0x8000_0000,
        };
        let (mtu, len, flags) = match frame.kind() {
            crate::FrameKind::Classic => (CAN_MTU, frame.len() as u8, 0),
            crate::FrameKind::Remote { dlc } => {
                id |= 0x4000_0000;
                (CAN_MTU, dlc, 0)
            }
            crate::FrameKind::Error => {
                id = frame.id().raw() | 0x2000_0000;
                (CAN_MTU, 8, 0)
            }
            crate::FrameKind::Fd { flags } => (CANFD_MTU, frame.len() as u8, flags | CANFD_FDF),
        };
        let mut bytes = vec![0u8; mtu];
        bytes[..4].copy_from_slice(&id.to_ne_bytes());
        bytes[4] = len;
        bytes[5] = flags;
        bytes[8..8 + frame.len()].copy_from_slice(frame.data());
        bytes
    }

    fn any_id() -> impl Strategy<Value = CanId> {
        prop_oneof![
            (0u16..=0x7FF).prop_map(CanId::Standard),
            (0u32..=0x1FFF_FFFF).prop_map(CanId::Extended),
        ]
    }

    fn any_frame() -> impl Strategy<Value = CanFrame> {
        prop_oneof![
            (any_id(), prop::collection::vec(any::<u8>(), 0..=8))
                .prop_map(|(id, d)| CanFrame::classic(id, &d).unwrap()),
            (
                any_id(),
                prop::sample::select(FD_LENGTHS.to_vec()),
                0u8..=3,
                any::<[u8; 64]>()
            )
                .prop_map(|(id, n, f, d)| CanFrame::fd(id, &d[..n], f).unwrap()),
            (any_id(), 0u8..=8).prop_map(|(id, dlc)| CanFrame::remote(id, dlc).unwrap()),
            // The kernel always delivers 8 bytes with an error frame.
            (0u32..=0x1FFF_FFFF, any::<[u8; 8]>()).prop_map(|(c, d)| CanFrame::error(
                CanId::Extended(c),
                &d
            )
            .unwrap()),
        ]
    }

    proptest! {
        #[test]
        fn ours_to_socketcan_and_back_is_identity(frame in any_frame()) {
            let back = from_socketcan(&to_socketcan(&frame).unwrap()).unwrap();
            prop_assert_eq!(back, frame);
        }

        #[test]
        fn kernel_bytes_give_the_frame_they_encode(frame in any_frame()) {
            prop_assert_eq!(from_kernel_bytes(&kernel_bytes(&frame)).unwrap(), frame);
        }

        #[test]
        fn arbitrary_socket_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..100)) {
            let _ = from_kernel_bytes(&bytes);
        }
    }

    #[test]
    fn invalid_ids_and_lengths_are_errors() {
        let frame = CanFrame::classic(CanId::Standard(0x800), &[]).unwrap();
        assert_eq!(
            to_socketcan(&frame).unwrap_err(),
            ConvertError::InvalidId(CanId::Standard(0x800))
        );
        assert_eq!(
            from_kernel_bytes(&[0; 20]).unwrap_err(),
            ConvertError::UnexpectedLength(20)
        );
    }
}
