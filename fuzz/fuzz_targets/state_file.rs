//! The state-file loader on arbitrary text: never a panic; a calibration it
//! accepts is one the chain can start with: the default pipeline built with
//! it runs the frames of tests/data/sample.log, encoding the calibration
//! frames, without a panic.
#![no_main]

use std::path::Path;

use ads_gateway::gateway::state_file;
use ads_gateway_fuzz::{default_pipeline, feed, sample_frames};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(calibration) = state_file::parse(text, Path::new("fuzz-state.json")) else {
        return;
    };
    let mut pipeline = default_pipeline(Some(calibration));
    feed(&mut pipeline, sample_frames());
});
