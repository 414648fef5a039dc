//! Known-answer vectors for every layout kind of the DBC codec, against the
//! fixture `tests/data/dbc_layouts.dbc`.
//!
//! Two kinds of vectors:
//! - hand-computed ones, with the bit arithmetic written out in comments;
//! - vectors computed by python cantools 45.1 from the same fixture and
//!   committed here (the bytes in `CANTOOLS_VECTORS`), produced with
//!   ```text
//!   db = cantools.database.load_file('tests/data/dbc_layouts.dbc', strict=True)
//!   db.get_message_by_name(name).encode(values, strict=True).hex()
//!   ```
//!   No value in that table sits on an exact rounding half: cantools rounds
//!   halves to even (Python `round`), the codec rounds them away from zero
//!   (see `quantisation_rounds_half_away_from_zero`).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use ads_gateway::can::dbc::{
    ByteOrder, Database, DbcError, DecodeError, EncodeError, MuxRole, ValueType,
};
use ads_gateway::{CanFrame, CanId, FrameKind};
use approx::assert_abs_diff_eq;

fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dbc_layouts.dbc")
}

fn fixture() -> Database {
    Database::from_file(&fixture_path()).unwrap()
}

fn hex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap())
        .collect()
}

/// Encodes with the codec and checks the payload, then decodes the payload
/// and checks every value within half an LSB (floats: within their
/// precision).
fn assert_vector(database: &Database, message: &str, values: &[(&str, f64)], expected: &[u8]) {
    let frame = database.encode(message, values).unwrap();
    assert_eq!(
        frame.data(),
        expected,
        "{message}: encoded {:02X?}, expected {expected:02X?}",
        frame.data()
    );
    let decoded = database.decode(&frame).unwrap();
    assert_eq!(decoded.message.name, message);
    for (name, value) in values {
        let signal = decoded.message.signal(name).unwrap();
        let got = decoded.get(name).unwrap();
        let tolerance = match signal.value_type() {
            ValueType::Signed | ValueType::Unsigned => 0.5 * signal.factor.abs() + 1e-9,
            ValueType::Float32 => value.abs() * f64::from(f32::EPSILON),
            ValueType::Float64 => 0.0,
        };
        assert_abs_diff_eq!(got, *value, epsilon = tolerance);
    }
}

/// (message, physical values, payload hex).
type Vector = (&'static str, &'static [(&'static str, f64)], &'static str);

/// Python cantools' encoding of the fixture (see the module docs).
#[rustfmt::skip]
const CANTOOLS_VECTORS: &[Vector] = &[
    ("IntelMixed", &[("U4", 10.0), ("S12", -2.0), ("U16", 4660.0), ("S3", -3.0), ("Scaled", 12.34), ("Flag", 1.0)], "EAFF341205C60680"),
    ("IntelMixed", &[("U4", 0.0), ("S12", -2048.0), ("U16", 65535.0), ("S3", 3.0), ("Scaled", -332.68), ("Flag", 0.0)], "0080FFFF03008000"),
    ("IntelMixed", &[("U4", 15.0), ("S12", 2047.0), ("U16", 1.0), ("S3", -4.0), ("Scaled", 322.67), ("Flag", 1.0)], "FF7F010004FF7F80"),
    ("MotorolaMixed", &[("M_U8_7", 165.0), ("M_S12_11", -291.0), ("M_U10_29", 695.0), ("M_S5_33", -6.0), ("M_U20_44", 351955.0)], "A50EDD2B735579BC"),
    ("MotorolaMixed", &[("M_U8_7", 1.0), ("M_S12_11", 2047.0), ("M_U10_29", 1.0), ("M_S5_33", -16.0), ("M_U20_44", 524387.5)], "0107FF00121FFFFE"),
    ("MotorolaMixed", &[("M_U8_7", 128.0), ("M_S12_11", -1.0), ("M_U10_29", 512.0), ("M_S5_33", 15.0), ("M_U20_44", 100.0)], "800FFF2001E00000"),
    ("Floats32", &[("F32I", 1.5), ("F32M", -3.0)], "0000C03FC0000000"),
    ("Floats32", &[("F32I", -123.456), ("F32M", 6e+20)], "79E9F6C261821AB1"),
    ("Double", &[("F64I", std::f64::consts::PI)], "182D4454FB210940"),
    ("Double", &[("F64I", -1e-300)], "59F3F8C21F6EA581"),
    ("DoubleMotorola", &[("F64M", 1.0)], "3FF0000000000000"),
    ("DoubleMotorola", &[("F64M", -999.123456789)], "C08F38FCD6E9B9CB"),
    ("Muxed", &[("Page", 0.0), ("Common", 66.0), ("A0", 1234.5), ("B0", -7.0)], "0042A509F9000000"),
    ("Muxed", &[("Page", 1.0), ("Common", 255.0), ("A1", -123456789.0)], "01FFEB32A4F80000"),
    ("Muxed", &[("Page", 2.0), ("Common", 0.0), ("C2", 48879.0)], "0200BEEF00000000"),
    ("ExtendedJ1939", &[("Temperature", 85.0), ("EngineSpeed", 1234.625)], "7D00009526000000"),
    ("ExtendedSmall", &[("Word", -2.0)], "FEFF"),
    ("FdBig", &[("First", 17.0), ("Wide", 1.8364758544493066e+19), ("Mid", -1.234), ("LastMoto", -12345.0), ("LastIntel", 51966.0)], "11000000000000000038547698BADCFE000000000000000000000000000000B8EC3F0000000000000000000000000000000000000000000000000000CFC7FECA"),
    ("FdSmall", &[("Byte0", 126.0)], "7E00000000000000"),
    ("WithTable", &[("State", 2.0), ("Enabled", 1.0)], "82"),
    ("Signed64", &[("S64", -8.198552921648688e+16)], "2032547698BADCFE"),
];

#[test]
fn cantools_vectors_encode_and_decode() {
    let database = fixture();
    for (message, values, bytes) in CANTOOLS_VECTORS {
        assert_vector(&database, message, values, &hex(bytes));
    }
}

#[test]
fn hand_computed_intel_unsigned_signed_and_scaled() {
    // IntelMixed, 8 bytes, all @1 (LSB at the start bit, ascending):
    //   U4 = 10        -> raw 0xA at bits 0..3           byte0 low nibble  A
    //   S12 = -2       -> raw 0x1000 - 2 = 0xFFE, bits 4..15:
    //                     low nibble E -> byte0 high nibble, 0xFF -> byte1
    //   U16 = 0x1234   -> bits 16..31, little-endian      byte2 34, byte3 12
    //   S3 = -3        -> raw 8 - 3 = 5 = 0b101 at bits 32..34   byte4 05
    //   Scaled = 12.34 -> raw (12.34 - (-5)) / 0.01 = 1734 = 0x06C6, bits 40..55
    //                                                      byte5 C6, byte6 06
    //   Flag = 1       -> bit 63 = bit 7 of byte 7         byte7 80
    let database = fixture();
    let values = [
        ("U4", 10.0),
        ("S12", -2.0),
        ("U16", 4660.0),
        ("S3", -3.0),
        ("Scaled", 12.34),
        ("Flag", 1.0),
    ];
    assert_vector(
        &database,
        "IntelMixed",
        &values,
        &[0xEA, 0xFF, 0x34, 0x12, 0x05, 0xC6, 0x06, 0x80],
    );
    let message = database.message_by_name("IntelMixed").unwrap();
    let payload = [0xEA, 0xFF, 0x34, 0x12, 0x05, 0xC6, 0x06, 0x80];
    assert_eq!(message.signal("S12").unwrap().decode_raw(&payload), Ok(-2));
    assert_eq!(message.signal("S3").unwrap().decode_raw(&payload), Ok(-3));
    assert_eq!(
        message.signal("Scaled").unwrap().decode_raw(&payload),
        Ok(1734)
    );
}

#[test]
fn hand_computed_motorola_at_several_start_bits() {
    // MotorolaMixed, all @0: the start bit is the MSB in sawtooth numbering
    // (bit k = bit k%8 of byte k/8); lower bits go down within a byte, then
    // continue at bit 7 of the next byte.
    //   M_U8_7   7|8   = 0xA5: bits 7..0 of byte0                 byte0 A5
    //   M_S12_11 11|12 = -0x123 -> raw 0xEDD: MSB at bit 3 of byte1,
    //            bits 11..8 = E in byte1 bits 3..0, bits 7..0 = DD in byte2
    //                                                    byte1 0E, byte2 DD
    //   M_U10_29 29|10 = 0x2B7 = 10_1011_0111: MSB at bit 5 of byte3,
    //            top 6 bits 101011 = 0x2B in byte3 bits 5..0,
    //            low 4 bits 0111 in byte4 bits 7..4        byte3 2B, byte4 7_
    //   M_S5_33  33|5  = -6 -> raw 32 - 6 = 0b11010: MSB at bit 1 of byte4,
    //            11 in byte4 bits 1..0 (byte4 = 0x70 | 0x03 = 0x73),
    //            010 in byte5 bits 7..5 (0x40)
    //   M_U20_44 44|20 (0.5, 100) = 100 + 0.5 * 0xABCDE -> raw 0xABCDE
    //            = 1010_1011_1100_1101_1110: MSB at bit 4 of byte5,
    //            top 5 bits 10101 = 0x15 in byte5 bits 4..0 (0x40 | 0x15 = 0x55),
    //            next 8 bits 0111_1001 = 0x79 in byte6,
    //            low 7 bits 101_1110 in byte7 bits 7..1 = 0xBC
    let database = fixture();
    let values = [
        ("M_U8_7", 165.0),
        ("M_S12_11", -291.0),
        ("M_U10_29", 695.0),
        ("M_S5_33", -6.0),
        ("M_U20_44", 100.0 + 0.5 * f64::from(0xABCDE)),
    ];
    assert_vector(
        &database,
        "MotorolaMixed",
        &values,
        &[0xA5, 0x0E, 0xDD, 0x2B, 0x73, 0x55, 0x79, 0xBC],
    );
    let message = database.message_by_name("MotorolaMixed").unwrap();
    let signal = message.signal("M_S12_11").unwrap();
    assert_eq!(signal.byte_order(), ByteOrder::BigEndian);
    assert_eq!((signal.start_bit(), signal.size()), (11, 12));
}

#[test]
fn hand_computed_ieee_floats() {
    // 1.5f32 = 0x3FC00000: Intel at bit 0 -> bytes 00 00 C0 3F.
    // F32M 39|32@0 (factor 2, offset 1): physical -3.0 -> stored (-3-1)/2 =
    // -2.0f32 = 0xC0000000, MSB at bit 7 of byte4 -> bytes 4..7 = C0 00 00 00.
    let database = fixture();
    assert_vector(
        &database,
        "Floats32",
        &[("F32I", 1.5), ("F32M", -3.0)],
        &[0x00, 0x00, 0xC0, 0x3F, 0xC0, 0x00, 0x00, 0x00],
    );
    // 1.0f64 = 0x3FF0000000000000: Intel little-endian, Motorola big-endian.
    assert_vector(
        &database,
        "Double",
        &[("F64I", 1.0)],
        &[0, 0, 0, 0, 0, 0, 0xF0, 0x3F],
    );
    assert_vector(
        &database,
        "DoubleMotorola",
        &[("F64M", 1.0)],
        &[0x3F, 0xF0, 0, 0, 0, 0, 0, 0],
    );
    let message = database.message_by_name("Floats32").unwrap();
    assert_eq!(
        message.signal("F32I").unwrap().value_type(),
        ValueType::Float32
    );
}

#[test]
fn hand_computed_multiplexed_pages() {
    // Muxed: Page (M, bits 0..7) selects A0/B0 (m0), A1 (m1) or C2 (m2).
    // Page 0, Common 0x42, A0 = 1234.5 -> raw 2469 = 0x09A5 (bytes 2,3 = A5 09),
    // B0 = -7 -> 0xF9 in byte 4.
    let database = fixture();
    let payload = [0x00, 0x42, 0xA5, 0x09, 0xF9, 0, 0, 0];
    let frame = CanFrame::classic(CanId::Standard(21), &payload).unwrap();
    let decoded = database.decode(&frame).unwrap();
    let names: Vec<&str> = decoded
        .signals
        .iter()
        .map(|(s, _)| s.name.as_str())
        .collect();
    assert_eq!(names, ["Page", "Common", "A0", "B0"]);
    assert_abs_diff_eq!(decoded.get("A0").unwrap(), 1234.5);
    assert_abs_diff_eq!(decoded.get("B0").unwrap(), -7.0);
    // Same bytes with Page = 1: A1 is the 32-bit signed at bits 16..47.
    let payload = [0x01, 0x42, 0xA5, 0x09, 0xF9, 0, 0, 0];
    let frame = CanFrame::classic(CanId::Standard(21), &payload).unwrap();
    let decoded = database.decode(&frame).unwrap();
    let names: Vec<&str> = decoded
        .signals
        .iter()
        .map(|(s, _)| s.name.as_str())
        .collect();
    assert_eq!(names, ["Page", "Common", "A1"]);
    assert_abs_diff_eq!(decoded.get("A1").unwrap(), f64::from(0x00F9_09A5));
    // Page = 2: C2 is Motorola 23|16, bytes 2..3 big-endian = 0xA509.
    let payload = [0x02, 0x42, 0xA5, 0x09, 0xF9, 0, 0, 0];
    let frame = CanFrame::classic(CanId::Standard(21), &payload).unwrap();
    let decoded = database.decode(&frame).unwrap();
    assert_abs_diff_eq!(decoded.get("C2").unwrap(), f64::from(0xA509));
    let message = database.message_by_name("Muxed").unwrap();
    assert_eq!(message.mux_values(), [0, 1, 2]);
    assert_eq!(message.signal("A1").unwrap().mux(), MuxRole::Multiplexed(1));
}

#[test]
fn hand_computed_extended_ids() {
    // BO_ 2566844672 = 0x80000000 | 0x18FEF100: an extended id.
    // Temperature 85 degC -> raw 85 + 40 = 125 = 0x7D; EngineSpeed 1234.625 rpm
    // -> raw 9877 = 0x2695 at bits 24..39 -> bytes 3,4 = 95 26.
    let database = fixture();
    let message = database
        .message_by_id(CanId::Extended(0x18FE_F100))
        .unwrap();
    assert_eq!(message.name, "ExtendedJ1939");
    assert!(database.message_by_id(CanId::Standard(0x100)).is_none());
    let frame = database
        .encode(
            "ExtendedJ1939",
            &[("Temperature", 85.0), ("EngineSpeed", 1234.625)],
        )
        .unwrap();
    assert_eq!(frame.id(), CanId::Extended(0x18FE_F100));
    assert_eq!(frame.data(), [0x7D, 0, 0, 0x95, 0x26, 0, 0, 0]);
    // Extended 0x200 and standard 0x200 are different messages.
    let small = database.message_by_id(CanId::Extended(0x200)).unwrap();
    assert_eq!((small.name.as_str(), small.size), ("ExtendedSmall", 2));
    let standard = CanFrame::classic(CanId::Standard(0x200), &[0xFE, 0xFF]).unwrap();
    assert_eq!(
        database.decode(&standard).unwrap_err(),
        DecodeError::UnknownId(CanId::Standard(0x200))
    );
}

#[test]
fn hand_computed_fd_64_byte_message() {
    // FdBig (64 bytes, VFrameFormat StandardCAN_FD):
    //   First 0|8 = 0x11                                      byte0 11
    //   Wide 64|64 (unsigned 64) raw 0xFEDCBA9876543210, bytes 8..15 LE
    //   Mid 250|20@1- (0.001) = -1.234 -> raw -1234 = 0xFFB2E (20 bits);
    //       bit 250 = bit 2 of byte 31: byte31 = (0x2E << 2) & 0xFF = 0xB8,
    //       byte32 = (0xFFB2E >> 6) & 0xFF = 0xEC, byte33 = 0xFFB2E >> 14 = 0x3F
    //   LastMoto 487|16@0- = -12345 = 0xCFC7: MSB at bit 7 of byte 60 ->
    //       byte60 CF, byte61 C7
    //   LastIntel 496|16@1+ = 0xCAFE -> byte62 FE, byte63 CA
    let database = fixture();
    let message = database.message_by_name("FdBig").unwrap();
    assert!(message.is_fd);
    let mut payload = [0u8; 64];
    message
        .signal("Wide")
        .unwrap()
        .encode_raw_u64(0xFEDC_BA98_7654_3210, &mut payload)
        .unwrap();
    for (name, value) in [
        ("First", 17.0),
        ("Mid", -1.234),
        ("LastMoto", -12345.0),
        ("LastIntel", 51966.0),
    ] {
        message
            .signal(name)
            .unwrap()
            .encode(value, &mut payload)
            .unwrap();
    }
    let mut expected = [0u8; 64];
    expected[0] = 0x11;
    expected[8..16].copy_from_slice(&0xFEDC_BA98_7654_3210u64.to_le_bytes());
    expected[31..34].copy_from_slice(&[0xB8, 0xEC, 0x3F]);
    expected[60..64].copy_from_slice(&[0xCF, 0xC7, 0xFE, 0xCA]);
    assert_eq!(payload, expected);
    let wide = message.signal("Wide").unwrap();
    assert_eq!(wide.decode_bits(&payload), Ok(0xFEDC_BA98_7654_3210));
    assert!(matches!(
        wide.decode_raw(&payload),
        Err(DecodeError::RawTooLarge { .. })
    ));
    // Encoding the message gives an FD frame of 64 bytes.
    let frame = database.encode("FdBig", &[("First", 1.0)]).unwrap();
    assert_eq!(frame.kind(), FrameKind::Fd { flags: 0 });
    assert_eq!(frame.len(), 64);
    // An 8-byte message marked FD is sent as an FD frame too.
    let frame = database.encode("FdSmall", &[("Byte0", 1.0)]).unwrap();
    assert!(matches!(frame.kind(), FrameKind::Fd { .. }));
    // A shorter frame than the message size is refused.
    let short = CanFrame::fd(CanId::Standard(0x600), &[0; 48], 0).unwrap();
    assert_eq!(
        database.decode(&short).unwrap_err(),
        DecodeError::WrongLength {
            message: "FdBig".to_string(),
            expected: 64,
            actual: 48
        }
    );
}

#[test]
fn signed_64_bit_raw_round_trips_exactly() {
    let database = fixture();
    let signal = database
        .message_by_name("Signed64")
        .unwrap()
        .signal("S64")
        .unwrap();
    for raw in [i64::MIN, -0x0123_4567_89AB_CDEF, -1, 0, 1, i64::MAX] {
        let mut payload = [0u8; 8];
        signal.encode_raw(raw, &mut payload).unwrap();
        assert_eq!(payload, raw.to_le_bytes());
        assert_eq!(signal.decode_raw(&payload), Ok(raw));
    }
}

#[test]
fn value_tables_are_exposed() {
    let database = fixture();
    let state = database
        .message_by_name("WithTable")
        .unwrap()
        .signal("State")
        .unwrap();
    assert_eq!(state.value_name(2), Some("Running"));
    assert_eq!(state.value_name(7), Some("Fault"));
    assert_eq!(state.value_name(3), None);
    assert_eq!(state.raw_for_name("Starting"), Some(1));
    assert_eq!(state.value_table().len(), 4);
}

#[test]
fn quantisation_rounds_half_away_from_zero() {
    // A0 has factor 0.5: 0.25 -> raw 0.5 -> 1 (cantools would give 0),
    // 0.75 -> 1.5 -> 2; B0 (factor 1) -2.5 -> -3.
    let database = fixture();
    let message = database.message_by_name("Muxed").unwrap();
    let a0 = message.signal("A0").unwrap();
    let b0 = message.signal("B0").unwrap();
    let mut payload = [0u8; 8];
    a0.encode(0.25, &mut payload).unwrap();
    assert_eq!(a0.decode_raw(&payload), Ok(1));
    a0.encode(0.75, &mut payload).unwrap();
    assert_eq!(a0.decode_raw(&payload), Ok(2));
    b0.encode(-2.5, &mut payload).unwrap();
    assert_eq!(b0.decode_raw(&payload), Ok(-3));
    b0.encode(2.4999, &mut payload).unwrap();
    assert_eq!(b0.decode_raw(&payload), Ok(2));
}

#[test]
fn encode_errors_are_typed() {
    let database = fixture();
    assert_eq!(
        database.encode("NoSuchMessage", &[]).unwrap_err(),
        EncodeError::UnknownMessage("NoSuchMessage".to_string())
    );
    assert!(matches!(
        database.encode("IntelMixed", &[("Nope", 1.0)]),
        Err(EncodeError::UnknownSignal { .. })
    ));
    assert!(matches!(
        database.encode("IntelMixed", &[("U4", 1.0), ("U4", 2.0)]),
        Err(EncodeError::DuplicateSignal { .. })
    ));
    // [min|max] is checked on the physical value and named in the error.
    let err = database.encode("IntelMixed", &[("U4", 16.0)]).unwrap_err();
    assert_eq!(
        err,
        EncodeError::OutOfRange {
            signal: "U4".to_string(),
            value: 16.0,
            min: 0.0,
            max: 15.0
        }
    );
    assert!(err.to_string().contains("U4"));
    assert!(err.to_string().contains("[0, 15]"));
    assert!(matches!(
        database.encode("IntelMixed", &[("Scaled", f64::NAN)]),
        Err(EncodeError::OutOfRange { .. })
    ));
    // Without a range (min = max = 0) the bit width still limits the value.
    let s64 = database.message_by_name("Signed64").unwrap();
    assert!(s64.encode(&[("S64", 1e19)]).is_err());
    let a1 = database
        .message_by_name("Muxed")
        .unwrap()
        .signal("A1")
        .unwrap();
    let mut payload = [0u8; 8];
    assert!(matches!(
        a1.encode(2.0f64.powi(31), &mut payload),
        Err(EncodeError::NotRepresentable { .. })
    ));
    assert!(matches!(
        a1.encode(f64::INFINITY, &mut payload),
        Err(EncodeError::NotRepresentable { .. })
    ));
    a1.encode(2.0f64.powi(31) - 1.0, &mut payload).unwrap();
    assert!(matches!(
        a1.encode_raw(1 << 31, &mut payload),
        Err(EncodeError::RawOutOfRange { .. })
    ));
    // float32 overflow is not representable.
    let f32m = database
        .message_by_name("Floats32")
        .unwrap()
        .signal("F32I")
        .unwrap();
    assert!(matches!(
        f32m.encode(1e39, &mut payload),
        Err(EncodeError::NotRepresentable { .. })
    ));
    // A buffer too short for the signal.
    assert!(matches!(
        a1.encode(1.0, &mut [0u8; 4]),
        Err(EncodeError::BufferTooShort { .. })
    ));
}

#[test]
fn multiplexed_encode_needs_the_mux_value_and_only_its_signals() {
    let database = fixture();
    assert!(matches!(
        database.encode("Muxed", &[("Common", 1.0)]),
        Err(EncodeError::MuxValueMissing { .. })
    ));
    assert!(matches!(
        database.encode("Muxed", &[("Page", 1.0), ("A0", 1.0)]),
        Err(EncodeError::SignalNotInMux { mux_value: 1, .. })
    ));
    // Page 3 is inside the multiplexor's bit width but selects nothing.
    let message = database.message_by_name("Muxed").unwrap();
    let mut payload = [0u8; 8];
    assert!(message.encode_into(&[("Page", 2.0)], &mut payload).is_ok());
    let page = message.multiplexor().unwrap();
    page.encode_raw(3, &mut payload).unwrap();
    assert!(matches!(
        message.decode(&payload),
        Err(DecodeError::UnknownMuxValue { value: 3, .. })
    ));
    let unranged = format!(
        "{HEADER}BO_ 1 Mx: 2 A\n SG_ P M : 0|8@1+ (1,0) [0|0] \"\" A\n SG_ Q m0 : 8|8@1+ (1,0) [0|0] \"\" A\n"
    );
    let unranged = Database::parse(&unranged, "mux.dbc").unwrap();
    assert!(matches!(
        unranged.encode("Mx", &[("P", 3.0)]),
        Err(EncodeError::UnknownMuxValue { mux_value: 3, .. })
    ));
    // A missing signal is sent as raw 0.
    let frame = database.encode("Muxed", &[("Page", 2.0)]).unwrap();
    assert_eq!(frame.data(), [2, 0, 0, 0, 0, 0, 0, 0]);
}

#[test]
fn decode_errors_are_typed() {
    let database = fixture();
    let unknown = CanFrame::classic(CanId::Standard(0x7FF), &[0; 8]).unwrap();
    assert_eq!(
        database.decode(&unknown).unwrap_err(),
        DecodeError::UnknownId(CanId::Standard(0x7FF))
    );
    let short = CanFrame::classic(CanId::Standard(16), &[0; 7]).unwrap();
    assert!(matches!(
        database.decode(&short),
        Err(DecodeError::WrongLength {
            expected: 8,
            actual: 7,
            ..
        })
    ));
    // Longer than the message is accepted (extra bytes ignored).
    let long = CanFrame::classic(CanId::Extended(0x200), &[0xFE, 0xFF, 1, 2]).unwrap();
    assert_abs_diff_eq!(database.decode(&long).unwrap().get("Word").unwrap(), -2.0);
    let remote = CanFrame::remote(CanId::Standard(16), 8).unwrap();
    assert!(matches!(
        database.decode(&remote),
        Err(DecodeError::NotDataFrame { .. })
    ));
    let bad_page = CanFrame::classic(CanId::Standard(21), &[7, 0, 0, 0, 0, 0, 0, 0]).unwrap();
    assert!(matches!(
        database.decode(&bad_page),
        Err(DecodeError::UnknownMuxValue { value: 7, .. })
    ));
    let signal = database
        .message_by_name("IntelMixed")
        .unwrap()
        .signal("Flag")
        .unwrap();
    assert!(matches!(
        signal.decode(&[0; 7]),
        Err(DecodeError::DataTooShort { needed: 8, .. })
    ));
}

const HEADER: &str = "VERSION \"\"\n\nNS_ :\n\tCM_\n\nBS_:\n\nBU_: A\n\n";

#[test]
fn load_errors_name_the_file_and_the_cause() {
    let err = Database::parse("BO_ this is not a dbc", "broken.dbc").unwrap_err();
    assert!(matches!(err, DbcError::Parse { .. }));
    assert!(err.to_string().contains("broken.dbc"), "{err}");

    let beyond = format!("{HEADER}BO_ 1 Small: 2 A\n SG_ S : 12|8@1+ (1,0) [0|0] \"\" A\n");
    let err = Database::parse(&beyond, "beyond.dbc").unwrap_err();
    assert!(matches!(err, DbcError::InvalidSignal { .. }), "{err}");

    let overlap = format!(
        "{HEADER}BO_ 1 Two: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n SG_ Y : 7|8@1+ (1,0) [0|0] \"\" A\n"
    );
    let err = Database::parse(&overlap, "overlap.dbc").unwrap_err();
    assert!(err.to_string().contains("overlap"), "{err}");

    let too_big_id = format!("{HEADER}BO_ 2048 Big: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n");
    assert!(matches!(
        Database::parse(&too_big_id, "id.dbc"),
        Err(DbcError::InvalidMessage { .. })
    ));

    let float_width = format!(
        "{HEADER}BO_ 1 F: 8 A\n SG_ X : 0|16@1- (1,0) [0|0] \"\" A\n\nSIG_VALTYPE_ 1 X : 1;\n"
    );
    assert!(matches!(
        Database::parse(&float_width, "float.dbc"),
        Err(DbcError::InvalidSignal { .. })
    ));

    let twice = format!(
        "{HEADER}BO_ 1 A1: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n\nBO_ 1 A2: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n"
    );
    assert!(matches!(
        Database::parse(&twice, "twice.dbc"),
        Err(DbcError::DuplicateId { id: 1, .. })
    ));

    let missing = Database::from_file(Path::new("/nonexistent/none.dbc")).unwrap_err();
    assert!(matches!(missing, DbcError::Io { .. }));
}

#[test]
fn from_files_merges_and_refuses_duplicate_ids() {
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("other.dbc");
    std::fs::write(
        &other,
        format!("{HEADER}BO_ 1792 Other: 1 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n"),
    )
    .unwrap();
    let ads = Path::new(env!("CARGO_MANIFEST_DIR")).join("dbc/ads.dbc");
    let merged = Database::from_files(&[ads.clone(), other.clone()]).unwrap();
    assert!(merged.message_by_id(CanId::Standard(1792)).is_some());
    assert!(merged.message_by_name("IMU_Increment_XY").is_some());

    let clash = dir.path().join("clash.dbc");
    std::fs::write(
        &clash,
        format!("{HEADER}BO_ 256 Clash: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n"),
    )
    .unwrap();
    let err = Database::from_files(&[ads, clash]).unwrap_err();
    assert!(
        matches!(err, DbcError::DuplicateId { id: 256, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("clash.dbc"), "{err}");
}
