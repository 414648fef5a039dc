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

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::socketcan::convert::from_socketcan;
use ads_gateway::{CanFrame, CanId};
use nix::sys::socket::{setsockopt, sockopt};
use socketcan::{CanFdSocket, Socket};

const GATEWAY: &str = env!("CARGO_BIN_EXE_ads-gateway");
const IFACE: &str = "vcan0";
/// Guards against a hang only (a frame or a log line that never comes); no
/// test judges speed.
const HANG_GUARD: Duration = Duration::from_secs(300);

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn quick_toml() -> PathBuf {
    repo().join("sim/scenarios/quick.toml")
}

fn ads_sim() -> PathBuf {
    let path = Path::new(GATEWAY).with_file_name("ads-sim");
    assert!(
        path.exists(),
        "ads-sim binary not found at {}: build the workspace first (cargo build --workspace, \
         or cargo test --workspace --no-run as scripts/test does, then the binary with --ignored)",
        path.display()
    );
    path
}

fn require_vcan0() {
    assert!(
        Path::new("/sys/class/net").join(IFACE).exists(),
        "vcan0 not found: run this test through scripts/vcan-run (see README)"
    );
}

/// Is this one of the sensor messages the emulator sends?
fn is_sensor_frame(frame: &CanFrame) -> bool {
    matches!(frame.id(), CanId::Standard(0x100..=0x102 | 0x120..=0x124))
}

fn log_frames(path: &Path) -> Vec<CanFrame> {
    let mut reader = LogReader::open(path).unwrap();
    let frames: Vec<CanFrame> = reader.by_ref().map(|r| r.unwrap().frame).collect();
    assert_eq!(reader.malformed_count(), 0, "{}", path.display());
    frames
}

/// A running `ads-gateway log`, with its stderr collected line by line.
struct Logger {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
    reader: Option<JoinHandle<()>>,
}

impl Logger {
    fn start(out: &Path) -> Self {
        let mut child = Command::new(GATEWAY)
            .args(["log", "--iface", IFACE, "--out"])
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                eprintln!("    [logger] {line}");
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut logger = Logger {
            child,
            lines,
            seen: Vec::new(),
            reader: Some(reader),
        };
        logger.wait_for("listening on vcan0");
        logger
    }

    fn wait_for(&mut self, needle: &str) {
        let deadline = Instant::now() + HANG_GUARD;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    let found = line.contains(needle);
                    self.seen.push(line);
                    if found {
                        return;
                    }
                }
                Err(e) => panic!(
                    "logger never said {needle:?} ({e}); it said:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    /// SIGTERM (the logger drains its socket and flushes), then wait.
    fn stop(mut self) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
        let status = self.child.wait().unwrap();
        if let Some(reader) = self.reader.take() {
            reader.join().unwrap();
        }
        assert!(status.success(), "logger exited with {status}");
    }
}

impl Drop for Logger {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Reads `count` sensor frames from vcan0 in a thread: when it has them all,
/// the kernel has delivered them to every socket, the logger's included.
fn monitor(count: usize) -> JoinHandle<Vec<CanFrame>> {
    let socket = CanFdSocket::open(IFACE).unwrap();
    // A big queue, so that the monitor itself never drops frames (root; the
    // TCG VM can be slow to schedule this thread).
    setsockopt(&socket, sockopt::RcvBufForce, &(16usize << 20)).unwrap();
    socket.set_read_timeout(HANG_GUARD).unwrap();
    std::thread::spawn(move || {
        let mut frames = Vec::with_capacity(count);
        while frames.len() < count {
            match socket.read_frame() {
                Ok(frame) => {
                    let frame = from_socketcan(&frame).unwrap();
                    if is_sensor_frame(&frame) {
                        frames.push(frame);
                    }
                }
                Err(e) => panic!("monitor: frame {} of {count} never came: {e}", frames.len()),
            }
        }
        frames
    })
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn emulate_quick_at_speed_10_delivers_every_frame_in_order() {
    require_vcan0();
    let sim = ads_sim();
    let dir = tempfile::tempdir().unwrap();

    // The reference: what generate writes for the same scenario and seed.
    let generated = dir.path().join("gen");
    let status = Command::new(&sim)
        .arg("generate")
        .arg("--scenario")
        .arg(quick_toml())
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
    let watcher = monitor(expected.len());
    let output = Command::new(&sim)
        .args(["emulate", "--iface", IFACE, "--speed", "10", "--scenario"])
        .arg(quick_toml())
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

    let seen = watcher.join().unwrap();
    logger.stop();

    assert_eq!(seen.len(), expected.len());
    assert!(
        seen == expected,
        "the monitor saw other frames than generate wrote"
    );
    let logged: Vec<CanFrame> = log_frames(&bus_log)
        .into_iter()
        .filter(is_sensor_frame)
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
