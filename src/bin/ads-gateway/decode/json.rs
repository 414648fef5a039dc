//! The JSON-lines output of `decode`: exactly one JSON object per frame.
//!
//! ```text
//! {"t": 1436509052.249713, "iface": "vcan0", "id": 256, "message": "IMU_Increment_XY", "signals": {"E2E_CRC": 0, "DeltaAngleX": 12.3456, ...}}
//! {"t": 1436509052.249713, "iface": "vcan0", "id": 1904, "message": null, "data": "0011223344556677"}
//! {"t": 1436509052.249713, "iface": "vcan0", "id": 288, "message": "ST_Quaternion_W", "error": "message ST_Quaternion_W needs 8 bytes, the frame has 2", "data": "0011"}
//! ```
//!
//! - `t`: the log's time, with its decimals (6, or 9 when it has nanoseconds),
//!   so no precision is lost to a float.
//! - `id`: the number without flag bits; `"extended": true` marks 29-bit ids,
//!   `"fd": true` CAN FD frames.
//! - `signals`: physical values in DBC order; integers for integral scaling,
//!   value-table signals as their number; a non-finite float is `null`.
//! - `{"dropcount": N}`: a candump `DROPCOUNT` line (N frames dropped by the
//!   kernel while logging), in its place between the frames;
//! - remote requests: `"remote": true, "dlc": N`; error frames:
//!   `"error_frame": true` with the error class bits as `id`.
//!
//! The line is assembled by hand (keys in a fixed order, `", "` and `": "`
//! separators like Python's `json.dumps`), which keeps it allocation-light
//! and free of serialisation errors.

use std::fmt::Write as _;

use ads_gateway::can::candump::{LogRecord, TimePrecision};
use ads_gateway::{FrameKind, Timestamp};

use crate::decode::outcome::Outcome;
use crate::decode::signal_value::SignalValue;
use crate::decode::text::{precision_for, python_float_repr};

pub fn render(record: &LogRecord, outcome: &Outcome<'_>) -> String {
    let frame = &record.frame;
    let mut line = String::with_capacity(256);
    line.push_str("{\"t\": ");
    push_time(&mut line, record.time, precision_for(record));
    line.push_str(", \"iface\": ");
    push_string(&mut line, &record.iface);
    let _ = write!(line, ", \"id\": {}", frame.id().raw());
    if frame.id().is_extended() && frame.kind() != FrameKind::Error {
        line.push_str(", \"extended\": true");
    }
    if matches!(frame.kind(), FrameKind::Fd { .. }) {
        line.push_str(", \"fd\": true");
    }
    match outcome {
        Outcome::Decoded { message, signals } => {
            line.push_str(", \"message\": ");
            push_string(&mut line, &message.name);
            line.push_str(", \"signals\": {");
            for (i, shown) in signals.iter().enumerate() {
                if i > 0 {
                    line.push_str(", ");
                }
                push_string(&mut line, &shown.signal.name);
                line.push_str(": ");
                push_value(&mut line, shown.value);
            }
            line.push('}');
        }
        Outcome::Unknown => {
            line.push_str(", \"message\": null");
            push_data(&mut line, frame.data());
        }
        Outcome::Failed { message, error } => {
            push_message_name(&mut line, message.map(|m| m.name.as_str()));
            line.push_str(", \"error\": ");
            push_string(&mut line, &error.to_string());
            push_data(&mut line, frame.data());
        }
        Outcome::Remote { message, dlc } => {
            push_message_name(&mut line, message.map(|m| m.name.as_str()));
            let _ = write!(line, ", \"remote\": true, \"dlc\": {dlc}");
        }
        Outcome::ErrorFrame => {
            line.push_str(", \"error_frame\": true, \"message\": null");
            push_data(&mut line, frame.data());
        }
    }
    line.push('}');
    line
}

/// A `DROPCOUNT` report: `{"dropcount": 3}`, the frames the kernel dropped
/// while the log was captured, between the frames before and after it.
pub fn render_drops(dropped: u64) -> String {
    format!("{{\"dropcount\": {dropped}}}")
}

/// Seconds as a JSON number with exactly the log's decimals (no leading
/// zeros: those are not valid JSON).
pub fn push_time(line: &mut String, time: Timestamp, precision: TimePrecision) {
    let _ = match precision {
        TimePrecision::Micros => write!(line, "{}.{:06}", time.secs, time.nanos / 1000),
        TimePrecision::Nanos => write!(line, "{}.{:09}", time.secs, time.nanos),
    };
}

fn push_message_name(line: &mut String, name: Option<&str>) {
    line.push_str(", \"message\": ");
    match name {
        Some(name) => push_string(line, name),
        None => line.push_str("null"),
    }
}

fn push_data(line: &mut String, data: &[u8]) {
    line.push_str(", \"data\": \"");
    for b in data {
        let _ = write!(line, "{b:02X}");
    }
    line.push('"');
}

pub fn push_value(line: &mut String, value: SignalValue) {
    match value {
        SignalValue::Integer(i) => {
            let _ = write!(line, "{i}");
        }
        SignalValue::Float(f) if f.is_finite() => line.push_str(&python_float_repr(f)),
        SignalValue::Float(_) => line.push_str("null"),
    }
}

/// A JSON string literal (RFC 8259 escaping).
fn push_string(line: &mut String, text: &str) {
    line.push('"');
    for c in text.chars() {
        match c {
            '"' => line.push_str("\\\""),
            '\\' => line.push_str("\\\\"),
            '\n' => line.push_str("\\n"),
            '\r' => line.push_str("\\r"),
            '\t' => line.push_str("\\t"),
            c if u32::from(c) < 0x20 => {
                let _ = write!(line, "\\u{:04x}", u32::from(c));
            }
            c => line.push(c),
        }
    }
    line.push('"');
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ads_gateway::{CanFrame, CanId};

    fn record(frame: CanFrame, nanos: u32) -> LogRecord {
        LogRecord {
            time: Timestamp::new(3, nanos),
            iface: "vcan\"0".into(),
            frame,
        }
    }

    #[test]
    fn unknown_frame_line_is_valid_json_with_exact_time() {
        let frame = CanFrame::classic(CanId::Extended(0x1234), &[0xAB, 1]).unwrap();
        let line = render(&record(frame, 5), &Outcome::Unknown);
        assert_eq!(
            line,
            r#"{"t": 3.000000005, "iface": "vcan\"0", "id": 4660, "extended": true, "message": null, "data": "AB01"}"#
        );
        let parsed: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(parsed["id"], 4660);
    }

    #[test]
    fn error_and_remote_frames_are_marked() {
        let error = CanFrame::error(CanId::Extended(4), &[0; 8]).unwrap();
        let line = render(&record(error, 0), &Outcome::ErrorFrame);
        let parsed: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(parsed["error_frame"], true);
        assert_eq!(parsed["id"], 4);
        assert!(parsed.get("extended").is_none());
        assert_eq!(parsed["t"].as_f64(), Some(3.0));

        let remote = CanFrame::remote(CanId::Standard(0x7FF), 3).unwrap();
        let line = render(
            &record(remote, 0),
            &Outcome::Remote {
                message: None,
                dlc: 3,
            },
        );
        let parsed: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(parsed["dlc"], 3);
        assert!(parsed["message"].is_null());
    }

    #[test]
    fn control_characters_are_escaped() {
        let mut line = String::new();
        push_string(&mut line, "a\u{1}b\\");
        assert_eq!(line, r#""a\u0001b\\""#);
    }
}
