//! End-to-end protection of bus messages (in the spirit of AUTOSAR E2E):
//! a CRC-8 over the Data ID and the payload, and a rolling counter.
//!
//! CRC-8/SAE-J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, not
//! reflected; check value 0x4B for the ASCII bytes `123456789`. It covers the
//! Data ID — the CAN id as two bytes, little-endian (`[id & 0xFF, (id >> 8)
//! & 0xFF]`; for extended ids only the low 16 bits enter) — followed by every
//! payload byte, with the CRC signal's own bits set to 0. Because the CRC
//! bits are zeroed rather than skipped, the CRC signal may sit anywhere in
//! the payload, as the DBC says.
//!
//! The counter's sequence (loss, duplication, pairing of multi-frame groups)
//! is checked by sensor assembly; this module only writes it.

use crate::can::dbc::{DecodeError, EncodeError, Signal};
use crate::can::frame::{CanFrame, CanId, MAX_FD_LEN};

/// The CRC-8/SAE-J1850 generator polynomial (x^8 + x^4 + x^3 + x^2 + 1).
pub const CRC8_SAE_J1850_POLY: u8 = 0x1D;
const CRC8_INIT: u8 = 0xFF;
const CRC8_XOROUT: u8 = 0xFF;

/// Byte-wise lookup table of the polynomial, built at compile time.
const CRC8_TABLE: [u8; 256] = build_crc8_table();

const fn build_crc8_table() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut crc = byte as u8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ CRC8_SAE_J1850_POLY
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[byte] = crc;
        byte += 1;
    }
    table
}

/// E2E check failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum E2eError {
    #[error(
        "frame 0x{id}: E2E CRC mismatch: computed {expected:#04X}, frame carries {actual:#04X}"
    )]
    CrcMismatch { id: CanId, expected: u8, actual: u8 },
    #[error("frame 0x{id} is not a data frame")]
    NotDataFrame { id: CanId },
    #[error("frame 0x{id}: {source}")]
    Decode {
        id: CanId,
        #[source]
        source: DecodeError,
    },
    #[error("frame 0x{id}: {source}")]
    Encode {
        id: CanId,
        #[source]
        source: EncodeError,
    },
}

/// CRC-8/SAE-J1850 of `bytes`.
pub fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    crc8_update(CRC8_INIT, bytes) ^ CRC8_XOROUT
}

fn crc8_update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &byte in bytes {
        crc = CRC8_TABLE[usize::from(crc ^ byte)];
    }
    crc
}

/// The Data ID bytes that precede the payload in the CRC.
fn data_id(id: CanId) -> [u8; 2] {
    let raw = id.raw();
    [(raw & 0xFF) as u8, ((raw >> 8) & 0xFF) as u8]
}

/// The E2E CRC of a payload: over the Data ID and `payload`, with the bits
/// of `crc` (the message's CRC signal) taken as 0.
pub fn compute(id: CanId, payload: &[u8], crc: &Signal) -> u8 {
    let mut zeroed = [0u8; MAX_FD_LEN];
    let len = payload.len().min(MAX_FD_LEN);
    zeroed[..len].copy_from_slice(&payload[..len]);
    // The buffer holds 64 bytes, so any loaded signal fits; bits beyond the
    // payload are zero and outside the CRC anyway.
    let _ = crc.layout().insert(&mut zeroed, 0);
    let crc_state = crc8_update(CRC8_INIT, &data_id(id));
    crc8_update(crc_state, &zeroed[..len]) ^ CRC8_XOROUT
}

/// Writes the rolling counter (modulo the counter's width) and then the CRC
/// into a payload of the message. The payload must hold both signals (it
/// does when it is the message's own size); if it does not, the missing
/// signal is not written and [`check`] will reject the frame. Use
/// [`try_seal`] to get that as an error instead.
pub fn seal(
    frame_payload: &mut [u8],
    id: CanId,
    crc: &Signal,
    counter: &Signal,
    counter_value: u8,
) {
    let _ = try_seal(frame_payload, id, crc, counter, counter_value);
}

/// As [`seal`], reporting a payload too short for either signal.
pub fn try_seal(
    frame_payload: &mut [u8],
    id: CanId,
    crc: &Signal,
    counter: &Signal,
    counter_value: u8,
) -> Result<(), E2eError> {
    let rolled = u64::from(counter_value) & counter.layout().value_mask();
    counter
        .encode_raw_u64(rolled, frame_payload)
        .map_err(|source| E2eError::Encode { id, source })?;
    let value = compute(id, frame_payload, crc);
    crc.encode_raw_u64(u64::from(value), frame_payload)
        .map_err(|source| E2eError::Encode { id, source })
}

/// Checks a frame's CRC signal against the CRC of its id and payload.
pub fn check(frame: &CanFrame, crc: &Signal) -> Result<(), E2eError> {
    let id = frame.id();
    if !frame.is_data() {
        return Err(E2eError::NotDataFrame { id });
    }
    let actual = crc
        .decode_bits(frame.data())
        .map_err(|source| E2eError::Decode { id, source })?;
    let expected = compute(id, frame.data(), crc);
    if actual == u64::from(expected) {
        Ok(())
    } else {
        Err(E2eError::CrcMismatch {
            id,
            expected,
            actual: actual as u8,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::dbc::Database;

    /// Bit-at-a-time reference, straight from the definition.
    fn crc8_bitwise(bytes: &[u8]) -> u8 {
        let mut crc = CRC8_INIT;
        for &byte in bytes {
            crc ^= byte;
            for _ in 0..8 {
                crc = if crc & 0x80 != 0 {
                    (crc << 1) ^ CRC8_SAE_J1850_POLY
                } else {
                    crc << 1
                };
            }
        }
        crc ^ CRC8_XOROUT
    }

    #[test]
    fn check_value() {
        assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
        assert_eq!(crc8_bitwise(b"123456789"), 0x4B);
    }

    #[test]
    fn table_matches_bitwise_reference() {
        let data: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for len in [0, 1, 2, 7, 8, 100, data.len()] {
            assert_eq!(crc8_sae_j1850(&data[..len]), crc8_bitwise(&data[..len]));
        }
    }

    /// Vectors cross-checked with python crcmod 1.7:
    /// `crcmod.mkCrcFun(0x11D, initCrc=0x00, rev=False, xorOut=0xFF)` (crcmod's
    /// `initCrc` is init XOR xorOut, so 0x00 here means init 0xFF) over
    /// `[id & 0xFF, id >> 8] + payload with byte 0 zeroed`.
    #[test]
    fn known_frames_cross_checked_with_crcmod() {
        let database = Database::builtin_ads();
        let z = database.message_by_name("IMU_Increment_Z").unwrap();
        let mut payload = [0xFF, 0x30, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC];
        let (crc, counter) = (
            z.signal("E2E_CRC").unwrap(),
            z.signal("E2E_Counter").unwrap(),
        );
        seal(&mut payload, z.id, crc, counter, 5);
        assert_eq!(payload, [0x55, 0x35, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC]);
        let xy = database.message_by_name("IMU_Increment_XY").unwrap();
        let payload = [0x00, 0x07, 0xEE, 0x00, 0x00, 0x80, 0x00, 0x00];
        assert_eq!(
            compute(xy.id, &payload, xy.signal("E2E_CRC").unwrap()),
            0x8E
        );
    }

    #[test]
    fn seal_then_check_and_detect_a_flipped_bit() {
        let database = Database::builtin_ads();
        let message = database.message_by_name("IMU_Increment_Z").unwrap();
        let crc = message.signal("E2E_CRC").unwrap();
        let counter = message.signal("E2E_Counter").unwrap();
        let mut payload = [0x5Au8, 0, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC];
        seal(&mut payload, message.id, crc, counter, 17);
        assert_eq!(counter.decode_raw(&payload).unwrap(), 1, "17 mod 16");
        // The CRC by its definition: id bytes then payload with byte 0 = 0.
        let mut covered = vec![0x01, 0x01];
        covered.push(0);
        covered.extend_from_slice(&payload[1..]);
        assert_eq!(payload[0], crc8_bitwise(&covered));
        let frame = CanFrame::classic(message.id, &payload).unwrap();
        assert_eq!(check(&frame, crc), Ok(()));
        for bit in 8..64 {
            let mut bad = payload;
            bad[bit / 8] ^= 1 << (bit % 8);
            let frame = CanFrame::classic(message.id, &bad).unwrap();
            assert!(matches!(
                check(&frame, crc),
                Err(E2eError::CrcMismatch { .. })
            ));
        }
        // The same payload under another id fails: the Data ID is covered.
        let frame = CanFrame::classic(CanId::Standard(0x100), &payload).unwrap();
        assert!(check(&frame, crc).is_err());
    }

    #[test]
    fn short_frame_is_an_error_not_a_panic() {
        let database = Database::builtin_ads();
        let message = database.message_by_name("IMU_Time").unwrap();
        let crc = message.signal("E2E_CRC").unwrap();
        let counter = message.signal("E2E_Counter").unwrap();
        let frame = CanFrame::classic(message.id, &[]).unwrap();
        assert!(matches!(check(&frame, crc), Err(E2eError::Decode { .. })));
        let mut short = [0u8; 1];
        assert!(try_seal(&mut short, message.id, crc, counter, 3).is_err());
        let remote = CanFrame::remote(message.id, 8).unwrap();
        assert!(matches!(
            check(&remote, crc),
            Err(E2eError::NotDataFrame { .. })
        ));
    }
}
