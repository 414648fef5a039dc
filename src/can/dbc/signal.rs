//! One DBC signal: where its bits are, how raw integers map to physical
//! values, its range and value table, and its role in multiplexing.
//!
//! Physical value = raw · factor + offset (DBC `(factor,offset)`). Raw is an
//! integer of the signal's width (signed two's complement for `-`), or an
//! IEEE float32/float64 when `SIG_VALTYPE_` says so (scaling then applies to
//! the float as cantools does).
//!
//! Encoding quantises as raw = round((value − offset) / factor), rounding
//! half away from zero, after checking `[min|max]` on the physical value
//! (skipped when min = max = 0, as DBC tools do), then checks that raw fits
//! the bit width. All methods here are allocation-free on success, so a
//! `&Signal` resolved once at start-up can be used on hot paths.

use std::ops::RangeInclusive;

use super::bits::{low_bits_mask, BitLayout, ByteOrder};
use super::error::{DecodeError, EncodeError};

/// How the raw bits are interpreted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ValueType {
    /// Two's complement integer (`-` in the DBC).
    Signed,
    /// Unsigned integer (`+` in the DBC).
    Unsigned,
    /// IEEE 754 binary32 (`SIG_VALTYPE_ ... : 1`), 32 bits.
    Float32,
    /// IEEE 754 binary64 (`SIG_VALTYPE_ ... : 2`), 64 bits.
    Float64,
}

/// The signal's role in simple multiplexing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MuxRole {
    /// Always present.
    Plain,
    /// The multiplexor (`M`): its raw value selects the multiplexed signals.
    Multiplexor,
    /// Present only when the multiplexor's raw value equals this (`mNN`).
    Multiplexed(u64),
}

/// One signal of a message. Construct by loading a DBC
/// ([`super::Database::parse`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub name: String,
    pub factor: f64,
    pub offset: f64,
    /// Physical minimum from the DBC (`[min|max]`).
    pub min: f64,
    /// Physical maximum from the DBC. When `min == max == 0` there is no
    /// range check on encode.
    pub max: f64,
    pub unit: String,
    /// The `CM_ SG_` comment, if any.
    pub comment: Option<String>,
    pub receivers: Vec<String>,
    layout: BitLayout,
    value_type: ValueType,
    mux: MuxRole,
    /// `VAL_` entries (raw value, name), sorted by raw value.
    value_table: Vec<(i64, String)>,
}

/// The parts of a signal taken from the DBC, before validation.
#[derive(Debug, Clone)]
pub(crate) struct SignalParts {
    pub name: String,
    pub layout: BitLayout,
    pub value_type: ValueType,
    pub factor: f64,
    pub offset: f64,
    pub min: f64,
    pub max: f64,
    pub unit: String,
    pub comment: Option<String>,
    pub receivers: Vec<String>,
    pub mux: MuxRole,
    pub value_table: Vec<(i64, String)>,
}

impl Signal {
    /// Builds a signal; floats must be exactly 32/64 bits wide.
    pub(crate) fn from_parts(parts: SignalParts) -> Result<Self, String> {
        let width = parts.layout.size();
        match parts.value_type {
            ValueType::Float32 if width != 32 => {
                return Err(format!("float32 signal must be 32 bits wide, not {width}"))
            }
            ValueType::Float64 if width != 64 => {
                return Err(format!("float64 signal must be 64 bits wide, not {width}"))
            }
            _ => {}
        }
        if parts.mux == MuxRole::Multiplexor
            && matches!(parts.value_type, ValueType::Float32 | ValueType::Float64)
        {
            return Err("a multiplexor cannot be a float".to_string());
        }
        let mut value_table = parts.value_table;
        value_table.sort_by_key(|(raw, _)| *raw);
        Ok(Self {
            name: parts.name,
            factor: parts.factor,
            offset: parts.offset,
            min: parts.min,
            max: parts.max,
            unit: parts.unit,
            comment: parts.comment,
            receivers: parts.receivers,
            layout: parts.layout,
            value_type: parts.value_type,
            mux: parts.mux,
            value_table,
        })
    }

    pub fn layout(&self) -> &BitLayout {
        &self.layout
    }

    pub fn byte_order(&self) -> ByteOrder {
        self.layout.byte_order()
    }

    /// Start bit as written in the DBC.
    pub fn start_bit(&self) -> usize {
        self.layout.start_bit()
    }

    /// Width in bits.
    pub fn size(&self) -> usize {
        self.layout.size()
    }

    pub fn value_type(&self) -> ValueType {
        self.value_type
    }

    pub fn mux(&self) -> MuxRole {
        self.mux
    }

    pub fn is_multiplexor(&self) -> bool {
        self.mux == MuxRole::Multiplexor
    }

    /// Payload bytes needed to hold this signal.
    pub fn bytes_needed(&self) -> usize {
        self.layout.bytes_needed()
    }

    /// Whether encode checks the physical `[min, max]`.
    pub fn has_range(&self) -> bool {
        !(self.min == 0.0 && self.max == 0.0)
    }

    /// The `VAL_` table: (raw value, name), sorted by raw value.
    pub fn value_table(&self) -> &[(i64, String)] {
        &self.value_table
    }

    /// The value-table name of a raw value, if it has one.
    pub fn value_name(&self, raw: i64) -> Option<&str> {
        self.value_table
            .binary_search_by_key(&raw, |(r, _)| *r)
            .ok()
            .and_then(|i| self.value_table.get(i))
            .map(|(_, name)| name.as_str())
    }

    /// The raw value of a value-table name, if the table has it.
    pub fn raw_for_name(&self, name: &str) -> Option<i64> {
        self.value_table
            .iter()
            .find(|(_, n)| n == name)
            .map(|(raw, _)| *raw)
    }

    /// The raw integers the bit width can hold (for floats: the bit patterns).
    pub fn raw_range(&self) -> RangeInclusive<i128> {
        let width = self.size();
        match self.value_type {
            ValueType::Signed => {
                let half = 1i128 << (width - 1);
                -half..=half - 1
            }
            ValueType::Unsigned | ValueType::Float32 | ValueType::Float64 => {
                0..=i128::from(low_bits_mask(width))
            }
        }
    }

    // ---- decoding ----

    /// The raw bit pattern, zero-extended (no sign extension).
    pub fn decode_bits(&self, data: &[u8]) -> Result<u64, DecodeError> {
        self.layout
            .extract(data)
            .ok_or_else(|| DecodeError::DataTooShort {
                signal: self.name.clone(),
                needed: self.bytes_needed(),
                actual: data.len(),
            })
    }

    /// The integer raw value, sign-extended for signed signals. For float
    /// signals this is the IEEE bit pattern. An unsigned 64-bit raw above
    /// `i64::MAX` is an error (use [`Signal::decode_bits`]).
    pub fn decode_raw(&self, data: &[u8]) -> Result<i64, DecodeError> {
        let bits = self.decode_bits(data)?;
        match self.value_type {
            ValueType::Signed => Ok(sign_extend(bits, self.size())),
            ValueType::Unsigned | ValueType::Float32 | ValueType::Float64 => i64::try_from(bits)
                .map_err(|_| DecodeError::RawTooLarge {
                    signal: self.name.clone(),
                    raw: bits,
                }),
        }
    }

    /// The physical value: raw · factor + offset.
    pub fn decode(&self, data: &[u8]) -> Result<f64, DecodeError> {
        let bits = self.decode_bits(data)?;
        Ok(self.bits_to_physical(bits))
    }

    /// Physical value of a raw bit pattern.
    pub fn bits_to_physical(&self, bits: u64) -> f64 {
        let raw = match self.value_type {
            ValueType::Signed => sign_extend(bits, self.size()) as f64,
            ValueType::Unsigned => bits as f64,
            ValueType::Float32 => f64::from(f32::from_bits(bits as u32)),
            ValueType::Float64 => f64::from_bits(bits),
        };
        raw * self.factor + self.offset
    }

    // ---- encoding ----

    /// Writes a physical value: checks `[min, max]` (unless both are 0),
    /// quantises, checks the bit width, and sets the signal's bits in `data`
    /// (other bits are kept).
    pub fn encode(&self, value: f64, data: &mut [u8]) -> Result<(), EncodeError> {
        let bits = self.physical_to_bits(value)?;
        self.write_bits(bits, data)
    }

    /// Writes an integer raw value (for float signals: the IEEE bit pattern),
    /// checked against the bit width only.
    pub fn encode_raw(&self, raw: i64, data: &mut [u8]) -> Result<(), EncodeError> {
        let bits = self.raw_to_bits(i128::from(raw))?;
        self.write_bits(bits, data)
    }

    /// Writes an unsigned raw value of up to 64 bits, checked against the
    /// bit width.
    pub fn encode_raw_u64(&self, raw: u64, data: &mut [u8]) -> Result<(), EncodeError> {
        let bits = self.raw_to_bits(i128::from(raw))?;
        self.write_bits(bits, data)
    }

    /// The raw bit pattern for a physical value (see [`Signal::encode`]).
    pub fn physical_to_bits(&self, value: f64) -> Result<u64, EncodeError> {
        self.check_range(value)?;
        let scaled = (value - self.offset) / self.factor;
        match self.value_type {
            ValueType::Signed | ValueType::Unsigned => {
                if !scaled.is_finite() {
                    return Err(self.not_representable(value, "not a finite number"));
                }
                // f64::round rounds half away from zero; `as i128` is exact
                // for every rounded value the width check can accept.
                self.raw_to_bits(scaled.round() as i128)
                    .map_err(|_| self.not_representable(value, &self.width_reason()))
            }
            ValueType::Float32 => {
                let narrowed = scaled as f32;
                if scaled.is_finite() && !narrowed.is_finite() {
                    return Err(self.not_representable(value, "overflows float32"));
                }
                Ok(u64::from(narrowed.to_bits()))
            }
            ValueType::Float64 => Ok(scaled.to_bits()),
        }
    }

    fn check_range(&self, value: f64) -> Result<(), EncodeError> {
        if self.has_range() && !(self.min..=self.max).contains(&value) {
            return Err(EncodeError::OutOfRange {
                signal: self.name.clone(),
                value,
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }

    fn raw_to_bits(&self, raw: i128) -> Result<u64, EncodeError> {
        let range = self.raw_range();
        if !range.contains(&raw) {
            return Err(EncodeError::RawOutOfRange {
                signal: self.name.clone(),
                raw,
                min: *range.start(),
                max: *range.end(),
            });
        }
        // Two's complement truncated to the width (the layout masks it).
        Ok(raw as u64)
    }

    fn write_bits(&self, bits: u64, data: &mut [u8]) -> Result<(), EncodeError> {
        if self.layout.insert(data, bits) {
            Ok(())
        } else {
            Err(EncodeError::BufferTooShort {
                signal: self.name.clone(),
                needed: self.bytes_needed(),
                actual: data.len(),
            })
        }
    }

    fn width_reason(&self) -> String {
        let range = self.raw_range();
        format!(
            "raw value outside [{}, {}] of a {}-bit {} field (factor {}, offset {})",
            range.start(),
            range.end(),
            self.size(),
            if self.value_type == ValueType::Signed {
                "signed"
            } else {
                "unsigned"
            },
            self.factor,
            self.offset
        )
    }

    fn not_representable(&self, value: f64, reason: &str) -> EncodeError {
        EncodeError::NotRepresentable {
            signal: self.name.clone(),
            value,
            reason: reason.to_string(),
        }
    }
}

/// Two's complement sign extension of the low `width` bits.
fn sign_extend(bits: u64, width: usize) -> i64 {
    if width >= 64 {
        bits as i64
    } else {
        let shift = 64 - width;
        ((bits << shift) as i64) >> shift
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_extension() {
        assert_eq!(sign_extend(0b111, 3), -1);
        assert_eq!(sign_extend(0b011, 3), 3);
        assert_eq!(sign_extend(0b100, 3), -4);
        assert_eq!(sign_extend(u64::MAX, 64), -1);
        assert_eq!(sign_extend(0x200_0000, 26), -(1 << 25));
    }

    fn signal(value_type: ValueType, size: u64, min: f64, max: f64) -> Signal {
        let layout =
            BitLayout::new(ByteOrder::LittleEndian, 0, size).unwrap_or_else(|e| panic!("{e}"));
        Signal::from_parts(SignalParts {
            name: "S".to_string(),
            layout,
            value_type,
            factor: 0.5,
            offset: 10.0,
            min,
            max,
            unit: String::new(),
            comment: None,
            receivers: Vec::new(),
            mux: MuxRole::Plain,
            value_table: vec![(2, "two".to_string()), (-1, "minus one".to_string())],
        })
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn raw_ranges_follow_the_width() {
        assert_eq!(signal(ValueType::Signed, 4, 0.0, 0.0).raw_range(), -8..=7);
        assert_eq!(signal(ValueType::Unsigned, 4, 0.0, 0.0).raw_range(), 0..=15);
        assert_eq!(
            signal(ValueType::Unsigned, 64, 0.0, 0.0).raw_range(),
            0..=i128::from(u64::MAX)
        );
    }

    #[test]
    fn range_check_is_skipped_only_for_zero_zero() {
        let unranged = signal(ValueType::Signed, 8, 0.0, 0.0);
        assert!(!unranged.has_range());
        let mut data = [0u8; 1];
        // Physical 70 -> raw (70 - 10) / 0.5 = 120, inside the 8-bit width.
        assert!(unranged.encode(70.0, &mut data).is_ok());
        assert_eq!(data, [120]);
        let ranged = signal(ValueType::Signed, 8, 0.0, 50.0);
        assert!(matches!(
            ranged.encode(70.0, &mut data),
            Err(EncodeError::OutOfRange { .. })
        ));
    }

    #[test]
    fn value_table_is_sorted_and_searchable() {
        let s = signal(ValueType::Signed, 8, 0.0, 0.0);
        assert_eq!(s.value_table()[0].0, -1);
        assert_eq!(s.value_name(-1), Some("minus one"));
        assert_eq!(s.value_name(0), None);
        assert_eq!(s.raw_for_name("two"), Some(2));
    }

    #[test]
    fn floats_need_their_exact_width() {
        let layout =
            BitLayout::new(ByteOrder::LittleEndian, 0, 16).unwrap_or_else(|e| panic!("{e}"));
        let parts = SignalParts {
            name: "F".to_string(),
            layout,
            value_type: ValueType::Float32,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
            unit: String::new(),
            comment: None,
            receivers: Vec::new(),
            mux: MuxRole::Plain,
            value_table: Vec::new(),
        };
        assert!(Signal::from_parts(parts).is_err());
    }
}
