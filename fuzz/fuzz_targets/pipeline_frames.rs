//! Sensor assembly and the estimator core (the gateway's `Pipeline` with
//! the default configuration) fed arbitrary frame sequences, most of them
//! sensor messages of the built-in DBC sealed with a correct E2E counter
//! and CRC (see `frames_from_bytes`), so that arbitrary signal values, times
//! of validity, orderings and losses reach the estimator: never a panic (an
//! overflow, an index out of range, a failed debug assertion).
#![no_main]

use std::sync::OnceLock;

use ads_gateway::can::dbc::{Database, Message};
use ads_gateway_fuzz::{default_pipeline, feed, frames_from_bytes, sensor_messages};
use libfuzzer_sys::fuzz_target;

fn messages() -> &'static [Message] {
    static MESSAGES: OnceLock<Vec<Message>> = OnceLock::new();
    MESSAGES.get_or_init(|| sensor_messages(&Database::builtin_ads()))
}

fuzz_target!(|data: &[u8]| {
    let frames = frames_from_bytes(messages(), data);
    let mut pipeline = default_pipeline(None);
    feed(&mut pipeline, &frames);
});
