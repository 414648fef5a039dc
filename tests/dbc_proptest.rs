//! Property tests of the DBC codec:
//! - random single-signal layouts (Intel/Motorola, any start bit, signed or
//!   unsigned, random factor/offset and range) round-trip random in-range
//!   values within half an LSB, and encoding touches no other payload bit;
//! - raw integers of every width 1..=64 round-trip exactly;
//! - IEEE float32/float64 signals round-trip exactly;
//! - random multi-signal messages round-trip through `Message::encode`;
//! - decoding arbitrary ids/kinds/lengths/bytes against `dbc/ads.dbc` and
//!   the layout fixture never panics and its errors are consistent;
//! - loading mutated DBC text never panics.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use ads_gateway::can::dbc::{Database, DecodeError, Signal, ValueType, ADS_DBC};
use ads_gateway::can::e2e;
use ads_gateway::can::frame::FD_LENGTHS;
use ads_gateway::{CanFrame, CanId};
use proptest::prelude::*;

const HEADER: &str = "VERSION \"\"\n\nNS_ :\n\tCM_\n\tSIG_VALTYPE_\n\nBS_:\n\nBU_: A\n\n";

/// A generated signal layout.
#[derive(Debug, Clone)]
struct Layout {
    motorola: bool,
    start_bit: usize,
    size: usize,
    signed: bool,
}

/// DBC start bit for a signal whose first stored bit (Intel: LSB; Motorola:
/// MSB) is at "linear" position `first` counted in the bit order's own
/// direction.
fn start_bit_for(motorola: bool, first: usize) -> usize {
    if motorola {
        (first / 8) * 8 + (7 - first % 8)
    } else {
        first
    }
}

/// (payload length, layout) with the signal inside the payload.
fn layout_strategy(max_size: usize) -> impl Strategy<Value = (usize, Layout)> {
    (
        1..FD_LENGTHS.len(),
        1..=max_size,
        any::<bool>(),
        any::<bool>(),
    )
        .prop_filter("signal wider than payload", |(len_index, size, _, _)| {
            *size <= FD_LENGTHS[*len_index] * 8
        })
        .prop_flat_map(|(len_index, size, motorola, signed)| {
            let len = FD_LENGTHS[len_index];
            (0..=len * 8 - size).prop_map(move |first| {
                (
                    len,
                    Layout {
                        motorola,
                        start_bit: start_bit_for(motorola, first),
                        size,
                        signed,
                    },
                )
            })
        })
}

fn signal_line(
    name: &str,
    layout: &Layout,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
) -> String {
    format!(
        " SG_ {name} : {}|{}@{}{} ({factor},{offset}) [{min}|{max}] \"\" A\n",
        layout.start_bit,
        layout.size,
        if layout.motorola { 0 } else { 1 },
        if layout.signed { '-' } else { '+' },
    )
}

fn single_signal_db(len: usize, line: &str, extra: &str) -> Database {
    let text = format!("{HEADER}BO_ 1 M: {len} A\n{line}\n{extra}");
    Database::parse(&text, "generated.dbc")
        .unwrap_or_else(|e| panic!("generated DBC does not load: {e}\n{text}"))
}

fn the_signal(database: &Database) -> &Signal {
    &database.messages()[0].signals[0]
}

/// Every payload bit outside the signal is as it was.
fn assert_only_signal_bits_changed(signal: &Signal, before: &[u8], after: &[u8]) {
    let occupied = signal.layout().occupancy();
    for bit in 0..before.len() * 8 {
        if occupied[bit / 64] & (1 << (bit % 64)) == 0 {
            let mask = 1u8 << (bit % 8);
            assert_eq!(
                before[bit / 8] & mask,
                after[bit / 8] & mask,
                "bit {bit} outside the signal changed"
            );
        }
    }
}

fn raw_bounds(size: usize, signed: bool) -> (i128, i128) {
    if signed {
        (-(1i128 << (size - 1)), (1i128 << (size - 1)) - 1)
    } else {
        (0, (1i128 << size) - 1)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn physical_values_round_trip_within_half_an_lsb(
        (len, layout) in layout_strategy(40),
        factor_exp in -4.0f64..3.0,
        negative_factor in prop::bool::weighted(0.1),
        offset in -1e4f64..1e4,
        position in 0.0f64..=1.0,
        background in prop::collection::vec(any::<u8>(), 64),
    ) {
        let factor = 10f64.powf(factor_exp) * if negative_factor { -1.0 } else { 1.0 };
        let (lo, hi) = raw_bounds(layout.size, layout.signed);
        let (a, b) = (lo as f64 * factor + offset, hi as f64 * factor + offset);
        let (min, max) = (a.min(b), a.max(b));
        let database = single_signal_db(len, &signal_line("S", &layout, factor, offset, min, max), "");
        let signal = the_signal(&database);
        // Reload the limits as parsed, and pick a value inside them.
        let value = signal.min + position * (signal.max - signal.min);
        let before = background[..len].to_vec();
        let mut payload = before.clone();
        signal.encode(value, &mut payload).unwrap();
        assert_only_signal_bits_changed(signal, &before, &payload);
        let decoded = signal.decode(&payload).unwrap();
        prop_assert!(
            (decoded - value).abs() <= 0.5 * factor.abs(),
            "value {value}, decoded {decoded}, factor {factor}"
        );
        let raw = signal.decode_raw(&payload).unwrap();
        prop_assert!((lo..=hi).contains(&i128::from(raw)));
    }

    #[test]
    fn raw_integers_of_every_width_round_trip(
        (len, layout) in layout_strategy(64),
        raw_seed in any::<u64>(),
        background in prop::collection::vec(any::<u8>(), 64),
    ) {
        let database = single_signal_db(len, &signal_line("S", &layout, 1.0, 0.0, 0.0, 0.0), "");
        let signal = the_signal(&database);
        let bits = raw_seed & ads_gateway::can::dbc::low_bits_mask(layout.size);
        let before = background[..len].to_vec();
        let mut payload = before.clone();
        if layout.signed {
            let shift = 64 - layout.size;
            let raw = ((bits << shift) as i64) >> shift;
            signal.encode_raw(raw, &mut payload).unwrap();
            prop_assert_eq!(signal.decode_raw(&payload).unwrap(), raw);
        } else {
            signal.encode_raw_u64(bits, &mut payload).unwrap();
            prop_assert_eq!(signal.decode_bits(&payload).unwrap(), bits);
            if let Ok(raw) = i64::try_from(bits) {
                prop_assert_eq!(signal.decode_raw(&payload).unwrap(), raw);
            }
        }
        prop_assert_eq!(signal.decode_bits(&payload).unwrap(), bits);
        assert_only_signal_bits_changed(signal, &before, &payload);
        // One past the width is refused.
        let (lo, hi) = raw_bounds(layout.size, layout.signed);
        if let Ok(too_big) = i64::try_from(hi + 1) {
            prop_assert!(signal.encode_raw(too_big, &mut payload).is_err());
        }
        if let Ok(too_small) = i64::try_from(lo - 1) {
            prop_assert!(signal.encode_raw(too_small, &mut payload).is_err());
        }
    }

    #[test]
    fn floats_round_trip_exactly(
        double in any::<bool>(),
        motorola in any::<bool>(),
        first in 0usize..=(64 * 8 - 64),
        bits in any::<u64>(),
    ) {
        let size = if double { 64 } else { 32 };
        let layout = Layout { motorola, start_bit: start_bit_for(motorola, first), size, signed: true };
        let valtype = format!("SIG_VALTYPE_ 1 F : {};\n", if double { 2 } else { 1 });
        let database = single_signal_db(64, &signal_line("F", &layout, 1.0, 0.0, 0.0, 0.0), &valtype);
        let signal = the_signal(&database);
        prop_assert_eq!(signal.value_type(), if double { ValueType::Float64 } else { ValueType::Float32 });
        let value = if double {
            f64::from_bits(bits)
        } else {
            f64::from(f32::from_bits(bits as u32))
        };
        prop_assume!(value.is_finite());
        let mut payload = [0u8; 64];
        signal.encode(value, &mut payload).unwrap();
        let decoded = signal.decode(&payload).unwrap();
        prop_assert_eq!(decoded.to_bits(), value.to_bits());
    }

    #[test]
    fn multi_signal_messages_round_trip(
        specs in prop::collection::vec(
            (1usize..=32, any::<bool>(), any::<bool>(), 0usize..8, 0.0f64..=1.0),
            1..12,
        ),
    ) {
        // Each signal gets its own byte region (one spare byte so the start
        // can move inside it), so generated signals never overlap but still
        // sit at arbitrary bit offsets and cross byte boundaries.
        let mut lines = String::new();
        let mut region_start = 0;
        let mut positions = Vec::new();
        for (i, (size, motorola, signed, shift, position)) in specs.iter().enumerate() {
            let region_bytes = size.div_ceil(8) + 1;
            if region_start + region_bytes > 64 {
                break;
            }
            let first = region_start * 8 + shift.min(&(region_bytes * 8 - size));
            let layout = Layout { motorola: *motorola, start_bit: start_bit_for(*motorola, first), size: *size, signed: *signed };
            let (lo, hi) = raw_bounds(*size, *signed);
            lines.push_str(&signal_line(&format!("S{i}"), &layout, 0.25, -3.0, lo as f64 * 0.25 - 3.0, hi as f64 * 0.25 - 3.0));
            positions.push(*position);
            region_start += region_bytes;
        }
        let len = FD_LENGTHS.iter().copied().find(|&l| l >= region_start).unwrap();
        let database = single_signal_db(len, &lines, "");
        let message = &database.messages()[0];
        let names: Vec<String> = message.signals.iter().map(|s| s.name.clone()).collect();
        let values: Vec<(&str, f64)> = message
            .signals
            .iter()
            .zip(&positions)
            .zip(&names)
            .map(|((s, p), name)| (name.as_str(), s.min + p * (s.max - s.min)))
            .collect();
        let frame = database.encode("M", &values).unwrap();
        let decoded = database.decode(&frame).unwrap();
        prop_assert_eq!(decoded.signals.len(), values.len());
        for (name, value) in &values {
            let got = decoded.get(name).unwrap();
            prop_assert!((got - value).abs() <= 0.125, "{name}: {value} -> {got}");
        }
    }
}

fn fixture() -> Database {
    Database::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dbc_layouts.dbc"))
        .unwrap()
}

/// An arbitrary frame: any kind, any length that kind allows, any id
/// (half the time one the databases know).
fn frame_strategy(known_ids: Vec<CanId>) -> impl Strategy<Value = CanFrame> {
    let id = prop_oneof![
        prop::sample::select(known_ids),
        (0u16..=0x7FF).prop_map(CanId::Standard),
        (0u32..=0x1FFF_FFFF).prop_map(CanId::Extended),
    ];
    (
        id,
        0u8..4,
        0usize..=64,
        prop::collection::vec(any::<u8>(), 64),
        any::<u8>(),
    )
        .prop_map(|(id, kind, len, bytes, flags)| {
            let result = match kind {
                0 => CanFrame::classic(id, &bytes[..len % 9]),
                1 => {
                    let fd_len = FD_LENGTHS[len % FD_LENGTHS.len()];
                    CanFrame::fd(id, &bytes[..fd_len], flags & 3)
                }
                2 => CanFrame::remote(id, (len % 9) as u8),
                _ => CanFrame::error(id, &bytes[..len % 9]),
            };
            result.unwrap()
        })
}

fn check_decode_is_consistent(database: &Database, frame: &CanFrame) {
    match database.decode(frame) {
        Ok(decoded) => {
            assert_eq!(decoded.message.id, frame.id());
            assert!(frame.len() >= decoded.message.size);
            for (signal, value) in &decoded.signals {
                if matches!(signal.value_type(), ValueType::Signed | ValueType::Unsigned) {
                    assert!(value.is_finite(), "{}", signal.name);
                }
            }
        }
        Err(DecodeError::UnknownId(id)) => assert!(database.message_by_id(id).is_none()),
        Err(DecodeError::NotDataFrame { .. }) => assert!(!frame.is_data()),
        Err(DecodeError::WrongLength {
            expected, actual, ..
        }) => assert!(actual < expected),
        Err(DecodeError::UnknownMuxValue { .. }) => {
            assert!(database
                .message_by_id(frame.id())
                .unwrap()
                .multiplexor()
                .is_some())
        }
        Err(other) => panic!("unexpected error from a whole-frame decode: {other}"),
    }
    // Every signal of every message against this payload: errors allowed,
    // panics not.
    for message in database.messages() {
        let _ = message.decode(frame.data());
        for signal in &message.signals {
            let needed_ok = frame.len() >= signal.bytes_needed();
            assert_eq!(signal.decode(frame.data()).is_ok(), needed_ok);
            let _ = signal.decode_raw(frame.data());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    #[test]
    fn decoding_arbitrary_frames_never_panics(
        frame in frame_strategy({
            let mut ids: Vec<CanId> = Database::builtin_ads().messages().iter().map(|m| m.id).collect();
            ids.extend(fixture().messages().iter().map(|m| m.id));
            ids
        }),
    ) {
        let ads = Database::builtin_ads();
        check_decode_is_consistent(&ads, &frame);
        check_decode_is_consistent(&fixture(), &frame);
        if let Some(message) = ads.message_by_id(frame.id()) {
            let crc = message.signal("E2E_CRC").unwrap();
            let _ = e2e::check(&frame, crc);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn loading_mutated_dbc_text_never_panics(
        edits in prop::collection::vec((0.0f64..1.0, 0usize..40, prop::sample::select(
            vec!["", " ", "0", "9", "-", "|", "@", "(", ")", "[", "]", "\"", ":", ";", "M", "m1", "\n", "BO_ ", " SG_ ", "e", ".", "99999999999999999999"]
        )), 1..6),
    ) {
        let mut text = ADS_DBC.to_string();
        for (at, delete, insert) in edits {
            let mut start = ((text.len() as f64) * at) as usize;
            while !text.is_char_boundary(start) {
                start -= 1;
            }
            let mut end = (start + delete).min(text.len());
            while !text.is_char_boundary(end) {
                end -= 1;
            }
            text.replace_range(start..end, insert);
        }
        if let Ok(database) = Database::parse(&text, "mutated.dbc") {
            for message in database.messages() {
                prop_assert!(message.size <= 64);
                for signal in &message.signals {
                    prop_assert!(signal.bytes_needed() <= message.size);
                }
            }
        }
    }
}
