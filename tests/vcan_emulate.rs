//! `ads-sim emulate` on a real `vcan0`: the quick scenario played at ten
//! times real time while `ads-gateway log` records the bus. Every frame must
//! be delivered: the log holds exactly the frames `ads-sim generate` writes
//! to sensors.log for the same scenario and seed (same count, ids and data,
//! in the same order), and a second socket on vcan0 sees them all too.
//!
//! Runs the two real binaries: `ads-gateway` (this package) and `ads-sim`
//! (the `sim` package, built next to it by `cargo test --workspace`, as
//! `scripts/test` does). Needs `vcan0`: run it through `scripts/vcan-run`.
//! Without `vcan0` the test FAILS with a message saying so.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::HashSet;
use std::path::Path;
use std::process::Command;

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::Database;
use ads_gateway::{CanFrame, CanId};
use common::child::Logger;
use common::exe::{quick_scenario, sim_exe};
use common::monitor::Monitor;
use common::vcan::{require_vcan0, IFACE};

/// The ids of the sensor messages the emulator sends: those ads.dbc has the
/// IMU and the star tracker (ST) transmit.
fn sensor_ids() -> HashSet<CanId> {
    Database::builtin_ads()
        .messages()
        .iter()
        .filter(|m| matches!(m.transmitter.as_deref(), Some("IMU" | "ST")))
        .map(|m| m.id)
        .collect()
}

fn log_frames(path: &Path) -> Vec<CanFrame> {
    let mut reader = LogReader::open(path).unwrap();
    let frames: Vec<CanFrame> = reader.by_ref().map(|r| r.unwrap().frame).collect();
    assert_eq!(reader.malformed_count(), 0, "{}", path.display());
    frames
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn emulate_quick_at_speed_10_delivers_every_frame_in_order() {
    require_vcan0();
    let sim = sim_exe();
    let sensors = sensor_ids();
    assert!(!sensors.is_empty(), "ads.dbc has no IMU or ST messages");
    let dir = tempfile::tempdir().unwrap();
    // The reference: what generate writes for the same scenario and seed.
    let generated = dir.path().join("gen");
    let status = Command::new(&sim)
        .arg("generate")
        .arg("--scenario")
        .arg(quick_scenario())
        .arg("--out")
        .arg(&generated)
        .args(["--truth-every", "16"])
        .status()
        .unwrap();
    assert!(status.success(), "ads-sim generate failed: {status}");
    let expected = log_frames(&generated.join("sensors.log"));
    assert!(expected.len() > 30_000, "{} frames", expected.len());

    let bus_log = dir.path().join("bus.log");
    let logger = Logger::start(&bus_log);
    let watcher = {
        let sensors = sensors.clone();
        Monitor::start_filtered(expected.len(), move |f| sensors.contains(&f.id()))
    };
    let output = Command::new(&sim)
        .args(["emulate", "--iface", IFACE, "--speed", "10", "--scenario"])
        .arg(quick_scenario())
        .arg("--truth")
        .arg(dir.path().join("truth"))
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&output.stdout);
    eprintln!(
        "ads-sim emulate: {report}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        output.status.success(),
        "ads-sim emulate failed: {}",
        output.status
    );
    assert!(
        report.contains(&format!("sent {} frames", expected.len())),
        "{report}"
    );
    assert!(report.contains("jitter"), "{report}");

    let seen = watcher.frames();
    let (status, _) = logger.stop();
    assert!(status.success(), "logger exited with {status}");

    assert_eq!(seen.len(), expected.len());
    assert!(
        seen == expected,
        "the monitor saw other frames than generate wrote"
    );
    let logged: Vec<CanFrame> = log_frames(&bus_log)
        .into_iter()
        .filter(|f| sensors.contains(&f.id()))
        .collect();
    assert_eq!(
        logged.len(),
        expected.len(),
        "frames logged by ads-gateway log"
    );
    for (i, (got, want)) in logged.iter().zip(&expected).enumerate() {
        assert_eq!(
            (got.id(), got.data()),
            (want.id(), want.data()),
            "frame {i} differs"
        );
    }
    // emulate --truth wrote the same truth as generate.
    let a = std::fs::read(generated.join("truth.json")).unwrap();
    let b = std::fs::read(dir.path().join("truth/truth.json")).unwrap();
    let strip = |bytes: &[u8]| {
        String::from_utf8_lossy(bytes)
            .lines()
            .filter(|l| !l.contains("truth_csv_every_samples"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&a), strip(&b));
}
