//! The DBC loader on arbitrary text: never a panic; what it accepts decodes
//! a payload of every message (all ones, the message's size) and encodes
//! the values back without a panic either.
#![no_main]

use ads_gateway::can::dbc::Database;
use ads_gateway::CanFrame;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(database) = Database::parse(text, "fuzz.dbc") else {
        return;
    };
    for message in database.messages() {
        let payload = vec![0xFF; message.size];
        let frame = if message.is_fd {
            CanFrame::fd(message.id, &payload, 0)
        } else {
            CanFrame::classic(message.id, &payload)
        };
        let Ok(frame) = frame else { continue };
        let Ok(decoded) = database.decode(&frame) else {
            continue;
        };
        let values: Vec<(&str, f64)> = decoded
            .signals
            .iter()
            .map(|(s, v)| (s.name.as_str(), *v))
            .collect();
        let _ = database.encode(&message.name, &values);
    }
});
