//! `ads-gateway log` on a real `vcan0`:
//!
//! - a burst of N frames sent from another socket is logged exactly (same
//!   ids, data, kinds, order; no kernel drops), and `ads-gateway decode
//!   --format jsonl` of that log gives back the signal values the frames were
//!   encoded from (within half an LSB);
//! - `canplayer` replays that log (our writer's output) onto the bus and a
//!   second logger records the same frames again;
//! - the logger survives `vcan0` going down and up (no reopen needed, no frame
//!   after the "up" lost), and `vcan0` being deleted and re-created (reopen
//!   with back-off).
//!
//! Needs `vcan0` (run through `scripts/vcan-run`, as `scripts/test` does), root
//! (the down/up and delete/re-create tests use `ip link`), and `canplayer`
//! from can-utils. Without `vcan0` every test FAILS with a message saying how
//! to run it. The tests of this binary change vcan0, so they take turns.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use ads_gateway::can::candump::{LogReader, LogRecord};
use ads_gateway::can::dbc::Database;
use ads_gateway::can::socketcan::convert::to_socketcan;
use ads_gateway::{CanFrame, CanId, FrameKind};
use common::child::{run_to_end, Logger};
use common::exe::gateway_exe;
use common::monitor::Monitor;
use common::vcan::{ip_link, take_vcan0, vcan0_mtu, RecreateVcan0, IFACE};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use socketcan::{CanFdSocket, Socket};

/// Frames in the burst.
const BURST: usize = 20_000;

/// Sends frames back to back from a plain `socketcan` socket; waits only
/// while the interface's queue is full.
fn send_burst(frames: &[CanFrame]) {
    let socket = CanFdSocket::open(IFACE).unwrap();
    for frame in frames {
        let frame = to_socketcan(frame).unwrap();
        loop {
            match socket.write_frame(&frame) {
                Ok(()) => break,
                Err(e) if e.raw_os_error() == Some(libc::ENOBUFS) => {
                    std::thread::sleep(Duration::from_micros(100))
                }
                Err(e) => panic!("send failed: {e}"),
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Test traffic

/// A frame of the burst and, for ads.dbc messages, what it was encoded from.
struct Sent {
    frame: CanFrame,
    encoded_from: Option<(&'static str, Vec<(String, f64)>)>,
}

/// Sensor messages of ads.dbc with random in-range values, and now and then
/// an extended-id frame, a remote request and (when vcan0 takes them) a CAN
/// FD frame, none of which the DBC defines.
fn burst_traffic(count: usize, with_fd: bool) -> Vec<Sent> {
    const MESSAGES: [&str; 6] = [
        "IMU_Increment_XY",
        "IMU_Increment_Z",
        "IMU_Time",
        "ST_Quaternion_W",
        "ST_Quaternion_X",
        "ST_Time",
    ];
    let database = Database::builtin_ads();
    let mut rng = ChaCha8Rng::seed_from_u64(0xB0B5);
    (0..count)
        .map(|i| {
            let frame = match i % 100 {
                97 => CanFrame::classic(
                    CanId::Extended(0x1ABC_DE00 + (i % 256) as u32),
                    &[i as u8; 5],
                ),
                98 => CanFrame::remote(CanId::Standard(0x7E1), (i % 9) as u8),
                99 if with_fd => CanFrame::fd(CanId::Standard(0x7E0), &[i as u8; 12], 0x1),
                _ => {
                    let name = MESSAGES[i % MESSAGES.len()];
                    let message = database.message_by_name(name).unwrap();
                    let values: Vec<(String, f64)> = message
                        .signals
                        .iter()
                        .map(|s| {
                            let value = if s.factor.fract() == 0.0 {
                                rng.random_range(s.min as i64..=s.max as i64) as f64
                            } else {
                                rng.random_range(s.min..=s.max)
                            };
                            (s.name.clone(), value)
                        })
                        .collect();
                    let pairs: Vec<(&str, f64)> =
                        values.iter().map(|(n, v)| (n.as_str(), *v)).collect();
                    let frame = database.encode(name, &pairs).unwrap();
                    return Sent {
                        frame,
                        encoded_from: Some((name, values)),
                    };
                }
            };
            Sent {
                frame: frame.unwrap(),
                encoded_from: None,
            }
        })
        .collect()
}

fn numbered_frames(range: std::ops::Range<u32>) -> Vec<CanFrame> {
    range
        .map(|i| {
            CanFrame::classic(CanId::Standard(0x300 + (i % 16) as u16), &i.to_le_bytes()).unwrap()
        })
        .collect()
}

fn frames_of(records: &[LogRecord]) -> Vec<CanFrame> {
    records.iter().map(|r| r.frame).collect()
}

fn unix_secs_now() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs() as i64
}

fn decode_jsonl(log: &Path) -> Vec<Value> {
    let mut command = Command::new(gateway_exe());
    command.args(["decode", "--format", "jsonl"]).arg(log);
    String::from_utf8(run_to_end(command, "ads-gateway decode").stdout)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}

fn hex(data: &[u8]) -> String {
    data.iter().map(|b| format!("{b:02X}")).collect()
}

// ---------------------------------------------------------------------------
// Tests

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn burst_is_logged_exactly_decoded_back_and_replayed_by_canplayer() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let with_fd = vcan0_mtu() == 72;
    if !with_fd {
        eprintln!(
            "note: vcan0 has MTU {} (no CAN FD): the burst has no FD frames",
            vcan0_mtu()
        );
    }
    let sent = burst_traffic(BURST, with_fd);
    let sent_frames: Vec<CanFrame> = sent.iter().map(|s| s.frame).collect();
    let started = unix_secs_now();

    let logger = Logger::start(&dir.path().join("burst.log"));
    let monitor = Monitor::start(BURST);
    send_burst(&sent_frames);
    assert_eq!(
        monitor.frames(),
        sent_frames,
        "the bus itself lost or changed frames"
    );
    let (status, stderr) = logger.stop();
    assert!(status.success(), "logger exit status {status}");
    assert!(stderr.iter().any(|l| l.contains("SIGTERM: stopping")));

    let burst_log = dir.path().join("burst.log");
    let mut reader = LogReader::open(&burst_log).unwrap();
    let records: Vec<LogRecord> = reader.by_ref().map(|r| r.unwrap()).collect();
    let lost = BURST as i64 - records.len() as i64;
    eprintln!(
        "burst: {BURST} frames sent, {} logged, {lost} lost, {} reported dropped by the kernel",
        records.len(),
        reader.reported_drops()
    );
    assert_eq!(reader.malformed_count(), 0);
    assert_eq!(
        reader.reported_drops(),
        0,
        "the kernel dropped frames on the logger's socket"
    );
    assert_eq!(frames_of(&records), sent_frames);
    assert!(records.iter().all(|r| r.iface == IFACE));
    // Kernel receive times: from this run, in order.
    assert!(records.first().unwrap().time.secs >= started - 1);
    assert!(records.windows(2).all(|w| w[0].time <= w[1].time));

    // decode --format jsonl gives back what the frames were encoded from.
    let factors: std::collections::HashMap<String, f64> = Database::builtin_ads()
        .messages()
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(|s| (format!("{}.{}", m.name, s.name), s.factor))
        })
        .collect();
    let decoded = decode_jsonl(&burst_log);
    assert_eq!(decoded.len(), BURST);
    let mut values_checked = 0;
    for (object, sent) in decoded.iter().zip(&sent) {
        assert_eq!(object["id"], sent.frame.id().raw());
        match &sent.encoded_from {
            Some((name, values)) => {
                assert_eq!(object["message"], *name, "{object}");
                for (signal, asked) in values {
                    let got = object["signals"][signal].as_f64().unwrap();
                    let half_lsb = 0.5 * factors[&format!("{name}.{signal}")];
                    // Half an LSB is the encoder's rounding; the 1e-9 share of
                    // it absorbs the f64 rounding of value / factor * factor.
                    assert!(
                        (got - asked).abs() <= half_lsb * (1.0 + 1e-9),
                        "{name}.{signal}: encoded {asked}, decoded {got}"
                    );
                    values_checked += 1;
                }
            }
            None => {
                assert!(object["message"].is_null(), "{object}");
                match sent.frame.kind() {
                    FrameKind::Remote { dlc } => assert_eq!(object["dlc"], dlc),
                    _ => assert_eq!(object["data"], hex(sent.frame.data())),
                }
            }
        }
    }
    assert!(
        values_checked > 3 * BURST,
        "only {values_checked} values checked"
    );

    // canplayer replays our log; a second logger records the same frames.
    let replay_log = dir.path().join("replay.log");
    let replay_logger = Logger::start(&replay_log);
    let monitor = Monitor::start(BURST);
    let canplayer = Command::new("canplayer")
        .args(["-t", "-I"])
        .arg(&burst_log)
        .status()
        .unwrap_or_else(|e| {
            panic!("canplayer not found ({e}): install can-utils (`apt-get install can-utils`)")
        });
    assert!(
        canplayer.success(),
        "canplayer rejected our log: {canplayer}"
    );
    assert_eq!(
        monitor.frames(),
        sent_frames,
        "canplayer sent other frames than the log holds"
    );
    let (status, _) = replay_logger.stop();
    assert!(status.success());
    let (replayed, _) = records_of(&replay_log);
    assert_eq!(frames_of(&replayed), sent_frames);
}

/// Sends `frames` and waits until the bus has delivered them all.
fn send_and_wait(frames: &[CanFrame]) {
    let monitor = Monitor::start(frames.len());
    send_burst(frames);
    monitor.frames();
}

/// The log at `path` holds the frames `before` and then `after`, nothing
/// else, and no malformed line.
fn assert_log_holds(path: &Path, before: &[CanFrame], after: &[CanFrame]) {
    let (records, malformed) = records_of(path);
    assert_eq!(malformed, 0);
    assert_eq!(frames_of(&records), [before, after].concat());
}

fn records_of(path: &Path) -> (Vec<LogRecord>, usize) {
    let mut reader = LogReader::open(path).unwrap();
    let records = reader.by_ref().map(|r| r.unwrap()).collect();
    (records, reader.malformed_count())
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn logging_survives_vcan0_going_down_and_up() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let before = numbered_frames(0..100);
    let after = numbered_frames(100..200);

    let mut logger = Logger::start(&dir.path().join("downup.log"));
    send_and_wait(&before);
    ip_link(&["set", "dev", IFACE, "down"]);
    logger.wait_for("waiting for the interface to come back up");
    ip_link(&["set", "dev", IFACE, "up"]);
    send_and_wait(&after);
    let (status, stderr) = logger.stop();
    assert!(status.success());
    // The bound socket stayed usable: no reopen.
    assert!(
        !stderr.iter().any(|l| l.contains("reopening")),
        "{stderr:#?}"
    );
    assert!(
        stderr.iter().any(|l| l.contains("went_down=1 reopened=0")),
        "{stderr:#?}"
    );

    assert_log_holds(&dir.path().join("downup.log"), &before, &after);
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn logging_reopens_after_vcan0_is_deleted_and_recreated() {
    let _vcan0 = take_vcan0();
    let _restore = RecreateVcan0;
    let dir = tempfile::tempdir().unwrap();
    let before = numbered_frames(0..50);
    let after = numbered_frames(50..100);

    let mut logger = Logger::start(&dir.path().join("reopen.log"));
    send_and_wait(&before);
    ip_link(&["del", "dev", IFACE]);
    logger.wait_for("reopening");
    ip_link(&["add", "dev", IFACE, "type", "vcan"]);
    ip_link(&["set", "dev", IFACE, "up"]);
    logger.wait_for("reopened vcan0");
    send_and_wait(&after);
    let (status, _) = logger.stop();
    assert!(status.success());

    assert_log_holds(&dir.path().join("reopen.log"), &before, &after);
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn kernel_drops_are_logged_as_dropcount_lines_and_account_for_every_frame() {
    use nix::sys::signal::Signal;
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("drops.log");
    // The smallest receive queue the kernel allows (a few frames), and the
    // logger stopped while a burst comes: most of the burst is dropped.
    let mut logger = Logger::start_with(&log, &["--rcvbuf", "1"]);
    let burst = numbered_frames(0..300);
    logger.signal(Signal::SIGSTOP);
    send_and_wait(&burst);
    logger.signal(Signal::SIGCONT);
    // The kernel reports the drop counter with the next frame it queues, so
    // send frames one by one until one gets through and carries it.
    let mut sent = burst.clone();
    for i in 300..360 {
        let frame = numbered_frames(i..i + 1);
        send_burst(&frame);
        sent.extend(frame);
        if logger.says_within("kernel dropped", Duration::from_secs(2)) {
            break;
        }
    }
    let (status, _) = logger.stop();
    assert!(status.success());

    let mut reader = LogReader::open(&log).unwrap();
    let logged: Vec<CanFrame> = reader.by_ref().map(|r| r.unwrap().frame).collect();
    let dropped = reader.reported_drops();
    eprintln!(
        "drops: {} sent, {} logged, {dropped} reported dropped in {} DROPCOUNT lines",
        sent.len(),
        logged.len(),
        reader.drop_report_count()
    );
    assert!(reader.drop_report_count() >= 1, "no DROPCOUNT line");
    assert!(dropped > 0);
    // Every frame is either in the log or counted as dropped ...
    assert_eq!(logged.len() as u64 + dropped, sent.len() as u64);
    // ... and the logged ones are the sent ones, in order, minus the dropped.
    let mut remaining = sent.iter();
    for frame in &logged {
        assert!(
            remaining.any(|s| s == frame),
            "{frame:?} logged out of order or never sent"
        );
    }
}
