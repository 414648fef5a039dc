//! Decoding arbitrary frames with the built-in dbc/ads.dbc: never a panic;
//! the E2E check gives a verdict on every frame of a message with a CRC;
//! and a decoded frame encodes back to values that decode the same
//! (decode ∘ encode ∘ decode = decode, bit for bit).
#![no_main]

use std::sync::OnceLock;

use ads_gateway::can::dbc::Database;
use ads_gateway::can::e2e;
use ads_gateway::{CanFrame, CanId};
use libfuzzer_sys::fuzz_target;

fn database() -> &'static Database {
    static DATABASE: OnceLock<Database> = OnceLock::new();
    DATABASE.get_or_init(Database::builtin_ads)
}

/// First byte: which message (or, past the DBC's, a raw id from the next
/// two bytes) and the frame kind; the rest: the payload.
fn frame_of(data: &[u8]) -> Option<CanFrame> {
    let (&selector, rest) = data.split_first()?;
    let messages = database().messages();
    let pick = usize::from(selector & 0x3F);
    let id = match messages.get(pick) {
        Some(message) => message.id,
        None => {
            let raw = u32::from_le_bytes([
                rest.first().copied().unwrap_or(0),
                rest.get(1).copied().unwrap_or(0),
                rest.get(2).copied().unwrap_or(0),
                0,
            ]);
            if selector & 0x40 != 0 {
                CanId::extended(raw & 0x1FFF_FFFF)?
            } else {
                CanId::standard((raw & 0x7FF) as u16)?
            }
        }
    };
    match selector >> 6 {
        0 | 1 => CanFrame::classic(id, &rest[..rest.len().min(8)]).ok(),
        2 => CanFrame::fd(id, &rest[..rest.len().min(64)], 0).ok(),
        _ => CanFrame::remote(id, rest.first().copied().unwrap_or(0) & 0x0F).ok(),
    }
}

fuzz_target!(|data: &[u8]| {
    let Some(frame) = frame_of(data) else {
        return;
    };
    let db = database();
    if let Some(crc) = db
        .message_by_id(frame.id())
        .and_then(|m| m.signal("E2E_CRC"))
    {
        let _ = e2e::check(&frame, crc);
    }
    let Ok(decoded) = db.decode(&frame) else {
        return;
    };
    let values: Vec<(&str, f64)> = decoded
        .signals
        .iter()
        .map(|(s, v)| (s.name.as_str(), *v))
        .collect();
    let Ok(encoded) = db.encode(&decoded.message.name, &values) else {
        return;
    };
    let again = db.decode(&encoded).expect("an encoded frame decodes");
    let bits = |d: &ads_gateway::can::dbc::DecodedMessage<'_>| -> Vec<(String, u64)> {
        d.signals
            .iter()
            .map(|(s, v)| (s.name.clone(), v.to_bits()))
            .collect()
    };
    assert_eq!(bits(&again), bits(&decoded), "{frame:?} -> {encoded:?}");
});
