//! The live gateway under faults, on a real `vcan0` (and a `vcan1` for the
//! outputs where a test needs one):
//!
//! - the output interface deleted and created again is reopened, and
//!   outputs flow again;
//! - SIGHUP reopens the log of `run` and of `log` (logrotate), and both
//!   still exit 0 with a summary on SIGTERM;
//! - SIGKILL mid-run leaves the state file intact and the log a prefix of
//!   what the bus carried (at most the unflushed tail lost);
//! - SIGKILL mid-save (the gateway frozen with SIGSTOP while its temporary
//!   state file exists, then killed) leaves the state saved before it, which
//!   a restart loads;
//! - CAN error frames on the bus are counted and disturb nothing;
//! - readiness goes to `$NOTIFY_SOCKET` (systemd `Type=notify`).
//!
//! `#[ignore]`d like the other vcan tests; run with `--ignored` inside
//! `scripts/vcan-run` (see README "Tests on a real vcan0"). Time limits only
//! guard against hangs.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use ads_gateway::can::candump::{LogReader, LogRecord};
use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::CanFrame;
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::state_file;
use common::child::{summary_value, Daemon, STARTUP_TIMEOUT};
use common::exe::{gateway_exe, quick_scenario, repo, sim_exe};
use common::vcan::{ip_link, take_vcan0, IFACE};
use nix::sys::signal::Signal;

const OUTPUT_IFACE: &str = "vcan1";

fn records(path: &Path) -> (Vec<LogRecord>, usize) {
    let mut reader = LogReader::open(path).unwrap();
    let records: Vec<LogRecord> = (&mut reader).filter_map(Result::ok).collect();
    (records, reader.malformed_count())
}

fn is_output(db: &Database, frame: &CanFrame) -> bool {
    db.message_by_id(frame.id())
        .is_some_and(|m| m.name.starts_with("ADS_"))
}

/// The emulator on quick.toml, in the background, for `duration_s` of
/// vehicle time at `speed` times real time.
fn emulator(dir: &Path, duration_s: &str, speed: &str) -> Daemon {
    let mut command = Command::new(sim_exe());
    command
        .args(["emulate", "--iface", IFACE, "--seed", "1", "--speed", speed])
        .args(["--duration", duration_s])
        .arg("--scenario")
        .arg(quick_scenario());
    Daemon::spawn("emulator", command, dir)
}

fn gateway(dir: &Path, extra: &[&str]) -> Daemon {
    let mut command = Command::new(gateway_exe());
    command
        .args(["run", "--iface", IFACE, "--log"])
        .arg(dir.join("gateway.log"))
        .args(extra);
    let mut gateway = Daemon::spawn("gateway", command, dir);
    gateway.wait_for("listening");
    gateway
}

/// `ads-gateway log` on vcan0, listening.
fn logger(dir: &Path, out: &Path) -> Daemon {
    let mut command = Command::new(gateway_exe());
    command.args(["log", "--iface", IFACE, "--out"]).arg(out);
    let mut logger = Daemon::spawn("logger", command, dir);
    logger.wait_for("listening");
    logger
}

/// Waits until `condition` holds (a hang guard only).
fn wait_until(what: &str, mut condition: impl FnMut() -> bool) {
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    while !condition() {
        assert!(Instant::now() < deadline, "never: {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn frames_in(path: &Path) -> usize {
    records(path).0.len()
}

/// Deletes vcan1 when dropped, so that a failed test leaves no stray interface.
struct DeleteVcan1;

impl Drop for DeleteVcan1 {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["link", "del", "dev", OUTPUT_IFACE])
            .status();
    }
}

fn create_vcan1() {
    ip_link(&["add", "dev", OUTPUT_IFACE, "type", "vcan"]);
    ip_link(&["set", "dev", OUTPUT_IFACE, "up"]);
}

fn outputs_sent_to_vcan1(path: &Path) -> usize {
    records(path)
        .0
        .iter()
        .filter(|r| r.iface == OUTPUT_IFACE)
        .count()
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn a_deleted_and_recreated_output_interface_is_reopened() {
    let _vcan0 = take_vcan0();
    let _vcan1 = DeleteVcan1;
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("gateway.log");
    create_vcan1();
    let config = dir.path().join("gateway.toml");
    std::fs::write(
        &config,
        format!("[bus]\noutput_iface = \"{OUTPUT_IFACE}\"\n"),
    )
    .unwrap();
    let config = config.display().to_string();
    let mut gateway = gateway(dir.path(), &["--config", &config]);
    // 60 s of vehicle time at twice real time: 30 s of outputs to work with.
    let emulator = emulator(dir.path(), "60", "2");

    wait_until("outputs on vcan1", || outputs_sent_to_vcan1(&log) > 0);
    ip_link(&["del", "dev", OUTPUT_IFACE]);
    gateway.wait_for("vcan1 disappeared");
    std::thread::sleep(Duration::from_secs(1));
    create_vcan1();
    gateway.wait_for("reopened vcan1");
    let after_reopen = outputs_sent_to_vcan1(&log);
    wait_until("outputs on vcan1 after the reopen", || {
        outputs_sent_to_vcan1(&log) > after_reopen + 100
    });
    drop(emulator);
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    assert!(
        stderr.contains("output went down/lost/reopened 0/1/1"),
        "{stderr}"
    );
    eprintln!(
        "{} output frames sent, {} not sent while vcan1 was away",
        summary_value(&stderr, "frames sent"),
        summary_value(&stderr, "frames not sent")
    );
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn sighup_reopens_the_log_of_run_and_of_log() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let gateway_log = dir.path().join("gateway.log");
    let logger_log = dir.path().join("logger.log");
    let mut logger = logger(dir.path(), &logger_log);
    let mut gateway = gateway(dir.path(), &[]);
    let emulator = emulator(dir.path(), "30", "2");

    wait_until("frames in both logs", || {
        frames_in(&gateway_log) > 100 && frames_in(&logger_log) > 100
    });
    // logrotate: rename, then SIGHUP.
    for log in [&gateway_log, &logger_log] {
        std::fs::rename(log, log.with_extension("log.1")).unwrap();
    }
    gateway.signal(Signal::SIGHUP);
    logger.signal(Signal::SIGHUP);
    gateway.wait_for("log reopened");
    logger.wait_for("log reopened");
    wait_until("frames in both new logs", || {
        gateway_log.exists()
            && logger_log.exists()
            && frames_in(&gateway_log) > 100
            && frames_in(&logger_log) > 100
    });
    assert!(gateway.is_running() && logger.is_running());
    drop(emulator);
    let (status, gateway_err) = gateway.terminate();
    assert!(status.success(), "gateway: {status}: {gateway_err}");
    let (status, logger_err) = logger.terminate();
    assert!(status.success(), "logger: {status}: {logger_err}");

    // Nothing lost at the rotation: the two files hold every frame the
    // gateway received and sent, each line whole.
    let (old, old_malformed) = records(&gateway_log.with_extension("log.1"));
    let (new, new_malformed) = records(&gateway_log);
    assert_eq!(old_malformed + new_malformed, 0);
    let written = summary_value(&gateway_err, "log frames written");
    assert_eq!((old.len() + new.len()) as u64, written, "{gateway_err}");
    let db = Database::builtin_ads();
    let received = old
        .iter()
        .chain(&new)
        .filter(|r| !is_output(&db, &r.frame))
        .count();
    assert_eq!(
        received as u64,
        summary_value(&gateway_err, "frames received")
    );
    let (old, _) = records(&logger_log.with_extension("log.1"));
    let (new, _) = records(&logger_log);
    assert!(!old.is_empty() && !new.is_empty());
}

fn known_calibration() -> Calibration {
    Calibration {
        misalignment: [1e-4, -7e-5, 1.5e-4],
        scale_error: 0.005,
        accepted_at: 4100.0,
        count: 3,
        ..Calibration::default()
    }
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn sigkill_mid_run_keeps_the_state_and_a_prefix_of_the_log() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state.json");
    state_file::save(&state, &known_calibration()).unwrap();
    let gateway_log = dir.path().join("gateway.log");
    let logger_log = dir.path().join("logger.log");
    let logger = logger(dir.path(), &logger_log);
    let state_arg = state.display().to_string();
    let mut gateway = gateway(dir.path(), &["--state", &state_arg]);
    gateway.wait_for("calibration loaded");
    let emulator = emulator(dir.path(), "30", "2");
    wait_until("frames in the gateway's log", || {
        frames_in(&gateway_log) > 2000
    });
    let stderr = gateway.kill();
    drop(emulator);
    let (status, _) = logger.terminate();
    assert!(status.success());

    assert_eq!(
        state_file::load(&state).unwrap(),
        known_calibration(),
        "{stderr}"
    );
    // The log: whole lines, but perhaps a torn last one; and what it holds
    // is what the bus carried, from the start, without a gap.
    let (logged, malformed) = records(&gateway_log);
    assert!(malformed <= 1, "{malformed} malformed lines");
    let db = Database::builtin_ads();
    let inputs: Vec<CanFrame> = logged
        .iter()
        .map(|r| r.frame)
        .filter(|f| !is_output(&db, f))
        .collect();
    let on_the_bus: Vec<CanFrame> = records(&logger_log)
        .0
        .iter()
        .map(|r| r.frame)
        .filter(|f| !is_output(&db, f))
        .collect();
    assert!(inputs.len() <= on_the_bus.len());
    assert!(
        inputs[..] == on_the_bus[..inputs.len()],
        "the gateway's log is not a prefix of what the bus carried"
    );
    eprintln!(
        "killed after {} input frames logged ({} on the bus by the end)",
        inputs.len(),
        on_the_bus.len()
    );
}

/// SIGKILL while the gateway saves an accepted calibration: paper.toml at
/// 20x past its first calibration (220 s), calibrations judged every second
/// and accepted at 5 % improvement, so that a save comes every few seconds.
/// Once a first save has made the state file, each save's temporary file
/// (`.state.json.tmp.<pid>.0`, state_file::save) is watched for; when it
/// appears the gateway is frozen (SIGSTOP), and if the file is still there
/// — the save between its creation and its rename — killed (SIGKILL). The
/// state file is then the one saved before, whole, and a restart loads it;
/// the torn temporary file stays a stray nobody reads.
#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn sigkill_mid_save_leaves_the_state_saved_before() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state.json");
    let config = dir.path().join("often.toml");
    std::fs::write(
        &config,
        "[estimator.calibration]\nattempt_interval_s = 1\nfilter_improvement_factor = 1.05\n",
    )
    .unwrap();
    let (state_arg, config_arg) = (state.display().to_string(), config.display().to_string());
    let gateway = gateway(
        dir.path(),
        &["--state", &state_arg, "--config", &config_arg],
    );
    let mut command = Command::new(sim_exe());
    command
        .args(["emulate", "--iface", IFACE, "--seed", "1", "--speed", "20"])
        .args(["--duration", "900", "--scenario"])
        .arg(repo().join("sim/scenarios/paper.toml"));
    let emulator = Daemon::spawn("emulator", command, dir.path());
    wait_until("a first calibration saved", || state.exists());
    let temporary = dir
        .path()
        .join(format!(".state.json.tmp.{}.0", gateway.pid()));
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    let mut missed = 0;
    let before = loop {
        assert!(
            Instant::now() < deadline,
            "no save caught in progress ({missed} seen too late): {}",
            gateway.stderr()
        );
        if !temporary.exists() {
            continue;
        }
        gateway.signal(Signal::SIGSTOP);
        if temporary.exists() {
            // Frozen mid-save: the state file is still the previous one.
            break state_file::load(&state).unwrap();
        }
        gateway.signal(Signal::SIGCONT);
        missed += 1;
    };
    let stderr = gateway.kill();
    drop(emulator);
    eprintln!("caught a save in progress after {missed} seen too late");
    assert!(temporary.exists(), "{stderr}");
    assert_eq!(state_file::load(&state).unwrap(), before, "{stderr}");
    let mut restarted = self::gateway(dir.path(), &["--state", &state_arg]);
    restarted.wait_for("calibration loaded");
    let (status, _) = restarted.terminate();
    assert!(status.success());
    assert_eq!(state_file::load(&state).unwrap(), before);
}

/// A controller error frame (`CAN_ERR_CRTL`, RX warning), as a CAN
/// controller reports it.
fn send_error_frames(n: usize) {
    use socketcan::{CanErrorFrame, CanFrame as SocketFrame, CanSocket, Socket};
    let socket = CanSocket::open(IFACE).unwrap();
    let error = CanErrorFrame::new_error(0x004, &[0, 0x04, 0, 0, 0, 0, 0, 0]).unwrap();
    for _ in 0..n {
        socket.write_frame(&SocketFrame::Error(error)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn error_frames_on_the_bus_are_counted_and_disturb_nothing() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    let gateway_log = dir.path().join("gateway.log");
    let gateway = gateway(dir.path(), &[]);
    let mut emulator = emulator(dir.path(), "10", "2");
    send_error_frames(200);
    wait_until("the emulator to finish", || !emulator.is_running());
    std::thread::sleep(Duration::from_millis(500));
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    assert_eq!(summary_value(&stderr, "bus error frames"), 200, "{stderr}");
    assert_eq!(summary_value(&stderr, "receive errors"), 0, "{stderr}");
    assert_eq!(summary_value(&stderr, "kernel drops"), 0, "{stderr}");
    // Every sensor frame the emulator sent went through the estimator: as
    // many sensor frames in the log as `ads-sim generate` makes of the
    // same scenario, and outputs came.
    let generated = dir.path().join("generated");
    let mut generate = Command::new(sim_exe());
    generate
        .args(["generate", "--seed", "1", "--iface", IFACE])
        .args(["--duration", "10"])
        .arg("--scenario")
        .arg(quick_scenario())
        .arg("--out")
        .arg(&generated);
    common::child::run_to_end(generate, "ads-sim generate");
    let expected = frames_in(&generated.join("sensors.log"));
    let db = Database::builtin_ads();
    let (logged, _) = records(&gateway_log);
    let sensor_frames = logged
        .iter()
        .filter(|r| !is_output(&db, &r.frame) && r.frame.kind() != ads_gateway::FrameKind::Error)
        .count();
    assert_eq!(sensor_frames, expected, "{stderr}");
    assert!(summary_value(&stderr, "outputs") > 0, "{stderr}");
}

/// The datagrams that came on `socket` within `wait`.
fn datagrams(socket: &std::os::unix::net::UnixDatagram, wait: Duration) -> Vec<String> {
    socket.set_read_timeout(Some(wait)).unwrap();
    let mut got = Vec::new();
    let mut buffer = [0u8; 512];
    while let Ok(n) = socket.recv(&mut buffer) {
        got.push(String::from_utf8_lossy(&buffer[..n]).into_owned());
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
    }
    got
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn readiness_is_notified_when_notify_socket_is_set() {
    let _vcan0 = take_vcan0();
    let dir = tempfile::tempdir().unwrap();
    // An abstract socket, as systemd's own: a path would have to be on a
    // file system that can hold sockets (the VM's shared tree cannot).
    use std::os::linux::net::SocketAddrExt as _;
    let name = format!("ads-gateway-notify-test-{}", std::process::id());
    let address = std::os::unix::net::SocketAddr::from_abstract_name(&name).unwrap();
    let socket = std::os::unix::net::UnixDatagram::bind_addr(&address).unwrap();
    let mut command = Command::new(gateway_exe());
    command
        .args(["run", "--iface", IFACE])
        .env("NOTIFY_SOCKET", format!("@{name}"));
    let mut gateway = Daemon::spawn("gateway", command, dir.path());
    gateway.wait_for("listening");
    let ready = datagrams(&socket, STARTUP_TIMEOUT);
    assert_eq!(ready, ["READY=1\nSTATUS=listening on vcan0"]);
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    assert_eq!(datagrams(&socket, STARTUP_TIMEOUT), ["STOPPING=1"]);
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn the_gateway_runs_as_an_unprivileged_user_without_capabilities() {
    let _vcan0 = take_vcan0();
    let setpriv = Path::new("/usr/bin/setpriv");
    assert!(setpriv.exists(), "needs setpriv (util-linux)");
    let dir = tempfile::tempdir().unwrap();
    // nobody must be able to write its log there.
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let log = dir.path().join("gateway.log");
    let mut command = Command::new(setpriv);
    command
        .args(["--reuid=65534", "--regid=65534", "--clear-groups"])
        .args(["--inh-caps=-all", "--bounding-set=-all", "--no-new-privs"])
        .arg(gateway_exe())
        .args(["run", "--iface", IFACE, "--log"])
        .arg(&log);
    let mut gateway = Daemon::spawn("gateway", command, dir.path());
    gateway.wait_for("listening");
    let emulator = emulator(dir.path(), "5", "2");
    wait_until("outputs sent as nobody", || {
        let db = Database::builtin_ads();
        records(&log).0.iter().any(|r| is_output(&db, &r.frame))
    });
    drop(emulator);
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    assert!(summary_value(&stderr, "frames sent") > 0, "{stderr}");
}
