//! Where a signal's bits live in the payload, and moving raw integers in and
//! out of them.
//!
//! DBC bit numbering ("sawtooth"): bit `k` of the payload is bit `k % 8` of
//! byte `k / 8`, bit 0 being the least significant bit of the byte.
//!
//! - Intel (`@1`, little-endian): the start bit is the signal's least
//!   significant bit; the following bits of the raw value occupy `start + 1`,
//!   `start + 2`, ... (crossing into the next byte after bit 7).
//! - Motorola (`@0`, big-endian): the start bit is the signal's *most*
//!   significant bit in sawtooth numbering (the cantools / Vector
//!   convention). Going towards less significant bits, the position moves down
//!   within a byte and from bit 0 of byte `n` to bit 7 of byte `n + 1`.
//!   Internally a Motorola layout is kept as a "linear" index `L` counting
//!   from the MSB of byte 0 (`L = 8 * byte + 7 - bit`), in which the signal
//!   is a contiguous run `msb_linear ..= msb_linear + size - 1`.
//!
//! Extraction and insertion work a byte at a time and never index outside
//! the slice they are given: a slice too short for the layout is reported
//! as `None` / `false`, not a panic.

use crate::can::frame::MAX_FD_LEN;

/// Bit order of a signal (DBC `@1` = Intel, `@0` = Motorola).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ByteOrder {
    /// Intel, `@1`: start bit is the least significant bit.
    LittleEndian,
    /// Motorola, `@0`: start bit is the most significant bit (sawtooth).
    BigEndian,
}

/// Number of bits a payload of the largest size (CAN FD, 64 bytes) holds.
pub const MAX_PAYLOAD_BITS: usize = MAX_FD_LEN * 8;

/// The bit positions of one signal, validated to lie within a 64-byte
/// payload and to be 1..=64 bits wide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BitLayout {
    byte_order: ByteOrder,
    start_bit: u16,
    size: u8,
    /// Intel: sawtooth position of the LSB. Motorola: linear index of the MSB.
    first: u16,
    bytes_needed: u8,
}

impl BitLayout {
    /// Validates a DBC layout `start_bit|size@order`.
    pub fn new(byte_order: ByteOrder, start_bit: u64, size: u64) -> Result<Self, String> {
        if size == 0 || size > 64 {
            return Err(format!("size {size} bits is not in 1..=64"));
        }
        if start_bit >= MAX_PAYLOAD_BITS as u64 {
            return Err(format!("start bit {start_bit} is beyond a 64-byte payload"));
        }
        let first = match byte_order {
            ByteOrder::LittleEndian => start_bit,
            ByteOrder::BigEndian => (start_bit / 8) * 8 + (7 - start_bit % 8),
        };
        let last = first + size - 1;
        if last >= MAX_PAYLOAD_BITS as u64 {
            return Err(format!(
                "start bit {start_bit} with {size} bits runs past the end of a 64-byte payload"
            ));
        }
        Ok(Self {
            byte_order,
            start_bit: start_bit as u16,
            size: size as u8,
            first: first as u16,
            bytes_needed: (last / 8 + 1) as u8,
        })
    }

    pub fn byte_order(&self) -> ByteOrder {
        self.byte_order
    }

    /// The start bit as written in the DBC.
    pub fn start_bit(&self) -> usize {
        usize::from(self.start_bit)
    }

    /// Width in bits, 1..=64.
    pub fn size(&self) -> usize {
        usize::from(self.size)
    }

    /// The payload must have at least this many bytes to hold the signal.
    pub fn bytes_needed(&self) -> usize {
        usize::from(self.bytes_needed)
    }

    /// Mask of the raw value's bits (`size` ones).
    pub fn value_mask(&self) -> u64 {
        low_bits_mask(self.size())
    }

    /// The raw bits (zero-extended), or `None` if `data` is too short.
    pub fn extract(&self, data: &[u8]) -> Option<u64> {
        if data.len() < self.bytes_needed() {
            return None;
        }
        Some(match self.byte_order {
            ByteOrder::LittleEndian => self.extract_intel(data),
            ByteOrder::BigEndian => self.extract_motorola(data),
        })
    }

    /// Writes the low `size` bits of `raw`, leaving all other payload bits as
    /// they were. Returns `false` (and writes nothing) if `data` is too short.
    pub fn insert(&self, data: &mut [u8], raw: u64) -> bool {
        if data.len() < self.bytes_needed() {
            return false;
        }
        let raw = raw & self.value_mask();
        match self.byte_order {
            ByteOrder::LittleEndian => self.insert_intel(data, raw),
            ByteOrder::BigEndian => self.insert_motorola(data, raw),
        }
        true
    }

    /// Occupied payload bits as a 512-bit set (sawtooth numbering), for
    /// overlap checks when a database is loaded.
    pub fn occupancy(&self) -> [u64; MAX_PAYLOAD_BITS / 64] {
        let mut set = [0u64; MAX_PAYLOAD_BITS / 64];
        for i in 0..self.size() {
            let pos = self.sawtooth_position(i);
            set[pos / 64] |= 1 << (pos % 64);
        }
        set
    }

    /// Sawtooth position of the `i`-th bit counted from the first stored bit
    /// (Intel: from the LSB; Motorola: from the MSB).
    fn sawtooth_position(&self, i: usize) -> usize {
        let first = usize::from(self.first);
        match self.byte_order {
            ByteOrder::LittleEndian => first + i,
            ByteOrder::BigEndian => {
                let linear = first + i;
                (linear / 8) * 8 + (7 - linear % 8)
            }
        }
    }

    fn extract_intel(&self, data: &[u8]) -> u64 {
        let size = self.size();
        let mut pos = usize::from(self.first);
        let mut raw = 0u64;
        let mut got = 0;
        while got < size {
            let bit = pos % 8;
            let take = (8 - bit).min(size - got);
            let chunk = (u64::from(data[pos / 8]) >> bit) & low_bits_mask(take);
            raw |= chunk << got;
            got += take;
            pos += take;
        }
        raw
    }

    fn insert_intel(&self, data: &mut [u8], raw: u64) {
        let size = self.size();
        let mut pos = usize::from(self.first);
        let mut put = 0;
        while put < size {
            let bit = pos % 8;
            let take = (8 - bit).min(size - put);
            let mask = (low_bits_mask(take) << bit) as u8;
            let chunk = (((raw >> put) & low_bits_mask(take)) << bit) as u8;
            let byte = &mut data[pos / 8];
            *byte = (*byte & !mask) | chunk;
            put += take;
            pos += take;
        }
    }

    fn extract_motorola(&self, data: &[u8]) -> u64 {
        let size = self.size();
        let mut linear = usize::from(self.first);
        let mut raw = 0u64;
        let mut got = 0;
        while got < size {
            let from_msb = linear % 8;
            let take = (8 - from_msb).min(size - got);
            let shift = 8 - from_msb - take;
            let chunk = (u64::from(data[linear / 8]) >> shift) & low_bits_mask(take);
            raw = (raw << take) | chunk;
            got += take;
            linear += take;
        }
        raw
    }

    fn insert_motorola(&self, data: &mut [u8], raw: u64) {
        let size = self.size();
        let mut linear = usize::from(self.first);
        let mut remaining = size;
        while remaining > 0 {
            let from_msb = linear % 8;
            let take = (8 - from_msb).min(remaining);
            let shift = 8 - from_msb - take;
            let chunk = (raw >> (remaining - take)) & low_bits_mask(take);
            let mask = (low_bits_mask(take) << shift) as u8;
            let byte = &mut data[linear / 8];
            *byte = (*byte & !mask) | ((chunk << shift) as u8);
            remaining -= take;
            linear += take;
        }
    }
}

/// `n` low one-bits, for n in 0..=64.
pub fn low_bits_mask(n: usize) -> u64 {
    if n >= 64 {
        u64::MAX
    } else {
        (1u64 << n) - 1
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn intel_nibble_crossing_a_byte() {
        // 12 bits starting at bit 4: low nibble of the value in the high
        // nibble of byte 0, the remaining 8 bits in byte 1.
        let layout = BitLayout::new(ByteOrder::LittleEndian, 4, 12).unwrap();
        let mut data = [0u8; 2];
        assert!(layout.insert(&mut data, 0xABC));
        assert_eq!(data, [0xC0, 0xAB]);
        assert_eq!(layout.extract(&data), Some(0xABC));
    }

    #[test]
    fn motorola_start_bit_is_msb_in_sawtooth_numbering() {
        // 12 bits, start bit 7 (MSB of byte 0): byte 0 = bits 11..4, then the
        // high nibble of byte 1 = bits 3..0.
        let layout = BitLayout::new(ByteOrder::BigEndian, 7, 12).unwrap();
        let mut data = [0u8; 2];
        assert!(layout.insert(&mut data, 0xABC));
        assert_eq!(data, [0xAB, 0xC0]);
        assert_eq!(layout.bytes_needed(), 2);
        // Start bit 3 (bit 3 of byte 0): bits 11..8 in the low nibble of
        // byte 0, bits 7..0 in byte 1.
        let layout = BitLayout::new(ByteOrder::BigEndian, 3, 12).unwrap();
        let mut data = [0u8; 2];
        assert!(layout.insert(&mut data, 0xABC));
        assert_eq!(data, [0x0A, 0xBC]);
    }

    #[test]
    fn insert_keeps_neighbouring_bits() {
        let layout = BitLayout::new(ByteOrder::LittleEndian, 3, 3).unwrap();
        let mut data = [0xFF];
        assert!(layout.insert(&mut data, 0));
        assert_eq!(data, [0b1100_0111]);
        let layout = BitLayout::new(ByteOrder::BigEndian, 5, 3).unwrap();
        let mut data = [0xFF];
        assert!(layout.insert(&mut data, 0b010));
        assert_eq!(data, [0b1101_0111]);
    }

    #[test]
    fn full_64_bit_values() {
        let raw = 0x0123_4567_89AB_CDEF;
        let intel = BitLayout::new(ByteOrder::LittleEndian, 0, 64).unwrap();
        let mut data = [0u8; 8];
        assert!(intel.insert(&mut data, raw));
        assert_eq!(data, raw.to_le_bytes());
        assert_eq!(intel.extract(&data), Some(raw));
        let motorola = BitLayout::new(ByteOrder::BigEndian, 7, 64).unwrap();
        assert!(motorola.insert(&mut data, raw));
        assert_eq!(data, raw.to_be_bytes());
        assert_eq!(motorola.extract(&data), Some(raw));
    }

    #[test]
    fn short_data_is_refused_not_indexed() {
        let layout = BitLayout::new(ByteOrder::LittleEndian, 60, 8).unwrap();
        assert_eq!(layout.bytes_needed(), 9);
        assert_eq!(layout.extract(&[0; 8]), None);
        assert!(!layout.insert(&mut [0; 8], 1));
    }

    #[test]
    fn invalid_layouts() {
        assert!(BitLayout::new(ByteOrder::LittleEndian, 0, 0).is_err());
        assert!(BitLayout::new(ByteOrder::LittleEndian, 0, 65).is_err());
        assert!(BitLayout::new(ByteOrder::LittleEndian, 510, 4).is_err());
        // Motorola start bit 0 of the last byte: only one bit left.
        assert!(BitLayout::new(ByteOrder::BigEndian, 504, 2).is_err());
        assert!(BitLayout::new(ByteOrder::BigEndian, 504, 1).is_ok());
    }

    #[test]
    fn occupancy_follows_sawtooth() {
        let layout = BitLayout::new(ByteOrder::BigEndian, 1, 4).unwrap();
        // bits 1, 0 of byte 0, then 15, 14 of byte 1.
        let set = layout.occupancy();
        assert_eq!(set[0], (1 << 1) | (1 << 0) | (1 << 15) | (1 << 14));
    }
}
