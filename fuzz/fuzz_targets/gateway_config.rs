//! The gateway configuration loader on arbitrary TOML: never a panic; what
//! it accepts resolves against the built-in DBC or is refused with an
//! error, and what resolves builds the chain (or the estimator refuses it)
//! and runs the frames of tests/data/sample.log through it. Allocation
//! sized by an unchecked number shows up as libFuzzer's malloc limit.
#![no_main]

use std::path::Path;

use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway_fuzz::{feed, pipeline_of, sample_frames};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = GatewayConfig::parse(text, Path::new("fuzz.toml")) else {
        return;
    };
    // DBC files named in the input would be read from this machine's disk
    // (/dev/zero never ends): the loader of the text is what is fuzzed here.
    if !config.dbc.files.is_empty() {
        return;
    }
    let Ok(resolved) = config.resolve() else {
        return;
    };
    let Ok(mut pipeline) = pipeline_of(resolved, None) else {
        return;
    };
    feed(&mut pipeline, sample_frames());
});
