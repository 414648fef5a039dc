//! Our candump writer's output is read by can-utils: `log2long` parses each
//! line with the same `parse_canframe()` that `canplayer` uses to replay a log,
//! and prints it in candump's long form, which we compare with the frame we
//! wrote (id, length, bytes, remote/error marking). Needs `log2long` from the
//! Debian package `can-utils`; without it this test FAILS and says so.

#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::process::{Command, Stdio};

use ads_gateway::can::candump::LogWriter;
use ads_gateway::{CanFrame, CanId, FrameKind, Timestamp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn log2long(log: &[u8]) -> String {
    let child = Command::new("log2long")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match child {
        Ok(child) => child,
        Err(e) => panic!(
            "log2long not found ({e}): install can-utils (`apt-get install can-utils`), \
             which provides canplayer and log2long"
        ),
    };
    child.stdin.take().unwrap().write_all(log).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "log2long rejected our log: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// What `log2long` prints for a frame after the interface name, fields
/// separated by single spaces: `ID [LEN] BYTES...` (plus `remote request` or
/// `ERRORFRAME`); the ASCII column is dropped.
fn expected_long_form(frame: &CanFrame) -> String {
    let id = match frame.kind() {
        FrameKind::Error => format!("{:08X}", 0x2000_0000 | frame.id().raw()),
        _ => frame.id().to_string(),
    };
    let mut fields = vec![id];
    match frame.kind() {
        FrameKind::Remote { dlc } => {
            fields.push(format!("[{dlc}]"));
            fields.push("remote request".into());
        }
        kind => {
            let len = frame.len();
            // candump's long form gives CAN FD lengths two digits.
            fields.push(match kind {
                FrameKind::Fd { .. } => format!("[{len:02}]"),
                _ => format!("[{len}]"),
            });
            fields.extend(frame.data().iter().map(|b| format!("{b:02X}")));
            if kind == FrameKind::Error {
                fields.push("ERRORFRAME".into());
            }
        }
    }
    fields.join(" ")
}

/// Normalises a `log2long` line to `ID [LEN] BYTES...`: fields after the
/// interface, whitespace collapsed, the `'ascii'` column removed.
fn long_form_fields(line: &str) -> String {
    let without_ascii = match line.find('\'') {
        Some(i) => &line[..i],
        None => line,
    };
    without_ascii
        .split_whitespace()
        .skip(2) // timestamp, interface
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn can_utils_parse_every_frame_we_write_as_the_same_frame() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut frames = Vec::new();
    for _ in 0..200 {
        let id = if rng.random_bool(0.5) {
            CanId::Standard(rng.random_range(0..=0x7FF))
        } else {
            CanId::Extended(rng.random_range(0..=0x1FFF_FFFF))
        };
        let data: [u8; 64] = rng.random();
        let frame = match rng.random_range(0..4) {
            0 => CanFrame::classic(id, &data[..rng.random_range(0..=8)]),
            1 => {
                let len = ads_gateway::can::frame::FD_LENGTHS[rng.random_range(0..16)];
                CanFrame::fd(id, &data[..len], rng.random_range(0..=3))
            }
            2 => CanFrame::remote(id, rng.random_range(0..=8)),
            _ => CanFrame::error(CanId::Extended(rng.random_range(0..=0x1FF)), &data[..8]),
        };
        frames.push(frame.unwrap());
    }

    let mut writer = LogWriter::new(Vec::new());
    for (i, frame) in frames.iter().enumerate() {
        let time = Timestamp::new(1_700_000_000 + i as i64, 1000 * i as u32);
        writer.write_frame(time, "vcan0", frame).unwrap();
    }
    let log = writer.into_inner();
    let output = log2long(&log);
    let lines: Vec<&str> = output.lines().collect();
    assert_eq!(lines.len(), frames.len(), "log2long output:\n{output}");
    for (i, (frame, line)) in frames.iter().zip(&lines).enumerate() {
        assert!(
            line.starts_with(&format!("({:010}.{:06})  vcan0", 1_700_000_000 + i, i)),
            "{line:?}"
        );
        assert_eq!(
            long_form_fields(line),
            expected_long_form(frame),
            "{frame:?}"
        );
    }
}
