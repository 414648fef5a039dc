//! The golden sensor log (tests/data/golden/sensors.log, `scripts/update-golden`)
//! as timed frames, for the tests that feed it to a pipeline of their own.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::frame::TimedFrame;

pub fn golden() -> Vec<TimedFrame> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden/sensors.log");
    LogReader::open(&path)
        .unwrap()
        .map(|r| {
            let r = r.unwrap();
            TimedFrame {
                time: r.time,
                frame: r.frame,
            }
        })
        .collect()
}
