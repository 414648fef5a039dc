//! What the fuzz targets share: the gateway chain built as `replay` builds
//! it from the default configuration (the built-in dbc/ads.dbc), the frames
//! of tests/data/sample.log, and a decoder that turns fuzzer bytes into a
//! sequence of CAN frames that mostly pass the DBC's E2E protection, so that
//! the fuzzer reaches sensor assembly and the estimator instead of stopping
//! at the CRC check.

use std::sync::OnceLock;

use ads_gateway::can::candump::{parse_line, LogRecord};
use ads_gateway::can::dbc::{Database, Message};
use ads_gateway::can::e2e;
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::config::{GatewayConfig, ResolvedConfig};
use ads_gateway::gateway::pipeline::{OutputFrame, Pipeline};
use ads_gateway::{CanFrame, CanId};

/// The chain `ads-gateway replay` runs with no `--config`.
pub fn default_pipeline(calibration: Option<Calibration>) -> Pipeline {
    pipeline_of(default_config().clone(), calibration)
        .expect("the default configuration builds a pipeline")
}

/// The default configuration, resolved against the built-in DBC once (the
/// DBC parse would otherwise dominate every execution).
pub fn default_config() -> &'static ResolvedConfig {
    static RESOLVED: OnceLock<ResolvedConfig> = OnceLock::new();
    RESOLVED.get_or_init(|| {
        GatewayConfig::default()
            .resolve()
            .expect("the default configuration resolves")
    })
}

/// The pipeline of a resolved configuration, or the estimator's refusal.
pub fn pipeline_of(
    resolved: ResolvedConfig,
    calibration: Option<Calibration>,
) -> Result<Pipeline, ads_gateway::estimator::machine::EstimatorError> {
    Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        calibration,
    )
}

/// Feeds `frames` through `pipeline`; returns how many output frames came.
pub fn feed(pipeline: &mut Pipeline, frames: &[CanFrame]) -> usize {
    let mut out: Vec<OutputFrame> = Vec::with_capacity(64);
    let mut total = 0;
    for frame in frames {
        out.clear();
        let _ = pipeline.handle_frame(frame, &mut out);
        total += out.len();
    }
    let _ = pipeline.status_report();
    total
}

/// The frames of tests/data/sample.log (a quarter second of IMU and star
/// tracker traffic with an unknown frame and a comment among them).
pub fn sample_frames() -> &'static [CanFrame] {
    static SAMPLE: OnceLock<Vec<CanFrame>> = OnceLock::new();
    SAMPLE.get_or_init(|| {
        include_str!("../../tests/data/sample.log")
            .lines()
            .filter_map(|line| parse_line(line).ok().flatten())
            .map(|record: LogRecord| record.frame)
            .collect()
    })
}

/// Turns fuzzer bytes into frames, nine bytes a frame: a selector byte,
/// then eight payload bytes (missing bytes are zero).
///
/// Selector bits 0..4 pick one of the `messages` (modulo their count) or,
/// for 15, a standard id from the payload's first two bytes. Bit 4 seals the
/// payload with a correct E2E CRC and a counter that runs on per message as
/// a sender's would, stepped by bits 5..7: 0 the next value, 1 the same
/// again (a repeat), 2 one skipped (a loss), 3 a jump by the payload's last
/// byte; unsealed, the bytes go out as they are (the seed corpus carries
/// real, correctly sealed frames this way). Bit 7 cuts the frame to the
/// length in the low nibble of the payload's last byte.
pub fn frames_from_bytes(messages: &[Message], data: &[u8]) -> Vec<CanFrame> {
    let mut counters = [0u8; 16];
    data.chunks(9)
        .filter_map(|chunk| {
            let selector = chunk[0];
            let mut payload = [0u8; 8];
            for (slot, byte) in payload.iter_mut().zip(&chunk[1..]) {
                *slot = *byte;
            }
            frame_of(messages, &mut counters, selector, payload)
        })
        .collect()
}

fn frame_of(
    messages: &[Message],
    counters: &mut [u8; 16],
    selector: u8,
    mut payload: [u8; 8],
) -> Option<CanFrame> {
    let pick = usize::from(selector & 0x0F);
    if pick == 15 || messages.is_empty() {
        let raw = u16::from_le_bytes([payload[0], payload[1]]) & 0x7FF;
        let id = CanId::standard(raw)?;
        return CanFrame::classic(id, &payload).ok();
    }
    let message = &messages[pick % messages.len()];
    let size = message.size.min(payload.len());
    if selector & 0x10 != 0 {
        if let (Some(crc), Some(counter)) =
            (message.signal("E2E_CRC"), message.signal("E2E_Counter"))
        {
            let step = match (selector >> 5) & 0x03 {
                0 => 1,
                1 => 0,
                2 => 2,
                _ => payload[7],
            };
            let value = counters[pick].wrapping_add(step);
            counters[pick] = value;
            e2e::seal(&mut payload[..size], message.id, crc, counter, value);
        }
    }
    let len = if selector & 0x80 != 0 {
        usize::from(payload[7] & 0x0F).min(size)
    } else {
        size
    };
    CanFrame::classic(message.id, &payload[..len]).ok()
}

/// The input messages of the default mapping: the messages of the built-in
/// DBC that the IMU and the star tracker send.
pub fn sensor_messages(database: &Database) -> Vec<Message> {
    database
        .messages()
        .iter()
        .filter(|m| matches!(m.transmitter.as_deref(), Some("IMU" | "ST")))
        .cloned()
        .collect()
}
