//! The live gateway end to end on a real `vcan0`:
//! `ads-sim emulate` → vcan0 → `ads-gateway run --log` → vcan0 → `ads-gateway log`.
//!
//! - no frame is lost between emulator, gateway and the independent logger
//!   (counts against `ads-sim generate`'s sensors.log of the same scenario and
//!   seed, and the gateway's own log against the logger's);
//! - every output the offline chain produces from the same data is on the bus;
//! - `ads-gateway replay` of the gateway's own log reproduces its output
//!   frames byte for byte (ids, data, order), and `ads-sim score` of the live
//!   outputs equals the score of the replayed ones;
//! - SIGTERM flushes everything: exit 0 and a complete log;
//! - a restart with the same `--state` starts with the persisted
//!   calibration, and a corrupt state file is reported, not fatal;
//! - the interface going down and up is logged and survived, with the
//!   estimator state kept.
//!
//! Needs vcan0, so it is `#[ignore]`d in a plain `cargo test` and runs (with `--ignored`) through
//! `scripts/vcan-run` (build the binaries on the host first:
//! `cargo build --workspace --bins`). The tests share vcan0 and run one at a
//! time. Time limits below only guard against hangs; nothing is judged by
//! speed.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ads_gateway::can::candump::{LogReader, LogRecord};
use ads_gateway::can::dbc::Database;
use ads_gateway::can::frame::{CanFrame, CanId};
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::state_file;
use ads_gateway::units::ARCSEC;
use common::child::{run_to_end, summary_value, Daemon};
use common::exe::{gateway_exe, quick_scenario, repo, sim_exe};
use common::vcan::{ip_link, take_vcan0, RecreateVcan0, IFACE};

const SPEED: &str = "10";
const SEED: &str = "1";
/// Guards against a hang only.
const RUN_TIMEOUT: Duration = Duration::from_secs(600);
const STALL_TIMEOUT: Duration = Duration::from_secs(15);

/// A scratch folder under target/, kept after the run for post-mortems.
fn work_dir(name: &str) -> PathBuf {
    let dir = gateway_exe()
        .parent()
        .unwrap()
        .join("vcan-gateway-test")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The emulator on quick.toml at the test speed.
fn emulate(duration_s: Option<&str>, truth: Option<&Path>) -> Command {
    emulate_scenario(&quick_scenario(), SPEED, duration_s, truth)
}

/// The emulator, pinned to one CPU when `taskset` is there: vcan delivers
/// frames through the per-CPU backlog of the sending CPU, so a sender that
/// migrates between CPUs can see two frames overtake each other.
fn emulate_scenario(
    scenario: &Path,
    speed: &str,
    duration_s: Option<&str>,
    truth: Option<&Path>,
) -> Command {
    let mut command = if Path::new("/usr/bin/taskset").exists() {
        let mut c = Command::new("/usr/bin/taskset");
        c.args(["-c", "0"]).arg(sim_exe());
        c
    } else {
        Command::new(sim_exe())
    };
    command
        .args([
            "emulate", "--iface", IFACE, "--speed", speed, "--seed", SEED,
        ])
        .arg("--scenario")
        .arg(scenario);
    if let Some(d) = duration_s {
        command.args(["--duration", d]);
    }
    if let Some(t) = truth {
        command.arg("--truth").arg(t);
    }
    command
}

/// `ads-sim generate` of `scenario` (its first `duration_s` seconds, or all
/// of it) into `dir/generated`: the frames the emulator sends for the same
/// scenario and seed, with their times.
fn generate(dir: &Path, scenario: &Path, duration_s: Option<&str>) -> Vec<LogRecord> {
    let mut command = Command::new(sim_exe());
    command
        .args(["generate", "--seed", SEED, "--iface", IFACE])
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(dir.join("generated"));
    if let Some(d) = duration_s {
        command.args(["--duration", d]);
    }
    run_to_end(command, "ads-sim generate");
    read_log(&dir.join("generated/sensors.log")).records
}

/// Emulates the first `duration_s` seconds of quick.toml, then stops the
/// gateway, which must exit 0; returns its stderr.
fn emulate_then_stop(gateway: Daemon, duration_s: &str) -> String {
    run_to_end(emulate(Some(duration_s), None), "ads-sim emulate");
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    stderr
}

fn start_gateway(dir: &Path, extra: &[&str], state: Option<&Path>) -> Daemon {
    let mut command = Command::new(gateway_exe());
    command
        .args(["run", "--iface", IFACE, "--log"])
        .arg(dir.join("gateway.log"))
        .args(extra);
    if let Some(s) = state {
        command.arg("--state").arg(s);
    }
    let mut gateway = Daemon::spawn("gateway", command, dir);
    gateway.wait_for("listening");
    gateway
}

fn start_logger(dir: &Path) -> Daemon {
    let mut command = Command::new(gateway_exe());
    command
        .args(["log", "--iface", IFACE, "--out"])
        .arg(dir.join("logger.log"));
    let mut logger = Daemon::spawn("logger", command, dir);
    logger.wait_for("listening");
    logger
}

struct Log {
    records: Vec<LogRecord>,
    drop_reports: usize,
    malformed: usize,
}

fn read_log(path: &Path) -> Log {
    let mut reader = LogReader::open(path).unwrap();
    let records: Vec<LogRecord> = (&mut reader).filter_map(Result::ok).collect();
    Log {
        records,
        drop_reports: reader.drop_report_count(),
        malformed: reader.malformed_count(),
    }
}

/// Output frames are the DBC's `ADS_*` messages; everything else is input.
fn is_output(db: &Database, frame: &CanFrame) -> bool {
    db.message_by_id(frame.id())
        .is_some_and(|m| m.name.starts_with("ADS_"))
}

fn split(db: &Database, log: &Log) -> (Vec<CanFrame>, Vec<CanFrame>) {
    log.records
        .iter()
        .map(|r| r.frame)
        .partition(|f| !is_output(db, f))
}

/// Frames as `ID#DATA` for readable failure messages.
fn show(frames: &[CanFrame]) -> Vec<String> {
    frames
        .iter()
        .map(|f| {
            let data: String = f.data().iter().map(|b| format!("{b:02X}")).collect();
            format!("{:03X}#{data}", f.id().raw())
        })
        .collect()
}

fn sorted(frames: &[CanFrame]) -> Vec<String> {
    let mut v = show(frames);
    v.sort();
    v
}

/// Waits until `path` holds at least `n` input frames (the gateway flushes its
/// log after every batch), or the time limit passes.
fn wait_for_inputs(db: &Database, path: &Path, n: usize) {
    let deadline = Instant::now() + RUN_TIMEOUT;
    let mut last = (0, Instant::now());
    while Instant::now() < deadline {
        let seen = split(db, &read_log(path)).0.len();
        if seen >= n {
            return;
        }
        // Nothing new for a long while: what is missing will not come.
        if seen != last.0 {
            last = (seen, Instant::now());
        } else if last.1.elapsed() > STALL_TIMEOUT {
            eprintln!("{}: {seen} of {n} input frames", path.display());
            return;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn replay(log: &Path, out: &Path, state: Option<&Path>) {
    let mut command = Command::new(gateway_exe());
    command.arg("replay").arg(log).arg("--out").arg(out);
    if let Some(s) = state {
        command.arg("--state").arg(s);
    }
    run_to_end(command, "ads-gateway replay");
}

fn score(truth: &Path, log: &Path) -> serde_json::Value {
    let mut command = Command::new(sim_exe());
    command
        .args(["score", "--json", "--truth"])
        .arg(truth)
        .arg("--log")
        .arg(log);
    serde_json::from_slice(&run_to_end(command, "ads-sim score").stdout).unwrap()
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn emulator_to_gateway_to_logger_loses_nothing_and_live_equals_replay() {
    let _vcan = take_vcan0();
    let db = Database::builtin_ads();
    let dir = work_dir("end-to-end");

    // The reference: the same scenario and seed, written straight to a log.
    let generated = generate(&dir, &quick_scenario(), None);
    let sent_by_emulator: Vec<CanFrame> = generated.iter().map(|r| r.frame).collect();
    replay(
        &dir.join("generated/sensors.log"),
        &dir.join("offline.log"),
        None,
    );
    let offline_outputs = split(&db, &read_log(&dir.join("offline.log"))).1;
    assert!(!offline_outputs.is_empty());

    let logger = start_logger(&dir);
    let gateway = start_gateway(&dir, &[], Some(&dir.join("state.json")));
    run_to_end(emulate(None, Some(&dir.join("truth"))), "ads-sim emulate");
    wait_for_inputs(&db, &dir.join("gateway.log"), sent_by_emulator.len());

    let (status, gateway_err) = gateway.terminate();
    assert!(status.success(), "gateway: {status}: {gateway_err}");
    // The gateway has written everything; give vcan a moment to deliver it.
    std::thread::sleep(Duration::from_millis(500));
    let (status, logger_err) = logger.terminate();
    assert!(status.success(), "logger: {status}: {logger_err}");
    eprintln!(
        "{}",
        &gateway_err[gateway_err.find("run summary").unwrap_or(0)..]
    );

    let gateway_log = read_log(&dir.join("gateway.log"));
    let logger_log = read_log(&dir.join("logger.log"));
    for (name, log) in [("gateway", &gateway_log), ("logger", &logger_log)] {
        assert_eq!(log.drop_reports, 0, "{name} log has DROPCOUNT lines");
        assert_eq!(log.malformed, 0, "{name} log has malformed lines");
    }
    for label in [
        "kernel drops",
        "log queue dropped",
        "frames not sent",
        "receive errors",
    ] {
        assert_eq!(summary_value(&gateway_err, label), 0, "{label}");
    }
    eprintln!(
        "log queue high water: {} entries",
        summary_value(&gateway_err, "log queue high water")
    );

    // Emulator → gateway: every frame, none twice.
    let (gateway_in, gateway_out) = split(&db, &gateway_log);
    assert_eq!(gateway_in.len(), sent_by_emulator.len());
    assert_eq!(sorted(&gateway_in), sorted(&sent_by_emulator));
    assert_eq!(
        summary_value(&gateway_err, "frames received") as usize,
        sent_by_emulator.len()
    );
    // Gateway → logger: the logger saw the same inputs in the same order,
    // and every output frame the gateway sent.
    let (logger_in, logger_out) = split(&db, &logger_log);
    assert_eq!(show(&logger_in), show(&gateway_in));
    assert_eq!(show(&logger_out), show(&gateway_out));
    assert_eq!(
        summary_value(&gateway_err, "frames sent") as usize,
        gateway_out.len()
    );

    // Live = replay of the gateway's own log, bit for bit.
    replay(&dir.join("gateway.log"), &dir.join("replay.log"), None);
    let replayed_out = split(&db, &read_log(&dir.join("replay.log"))).1;
    assert_eq!(show(&replayed_out), show(&gateway_out));

    // Every output the offline chain makes of the generated data is on the
    // bus; when the bus delivered the frames in the generator's order, the
    // outputs are the very same frames.
    let reordered = show(&gateway_in) != show(&sent_by_emulator);
    if reordered {
        eprintln!("note: vcan0 reordered some sensor frames; comparing output counts only");
        assert_eq!(gateway_out.len(), offline_outputs.len());
    } else {
        assert_eq!(show(&gateway_out), show(&offline_outputs));
    }

    // The score of the live run is the score of the replay.
    // Except what is read off the log's own time stamps (the live log is
    // stamped with the realtime clock, the replay with vehicle time): the
    // status cadence and the current-time output's latency.
    let live_score = score(&dir.join("truth"), &dir.join("gateway.log"));
    let replay_score = score(&dir.join("truth"), &dir.join("replay.log"));
    // Which clock each log is stamped on, as the score tells it.
    assert_eq!(live_score["log_clock"], "host");
    assert_eq!(replay_score["log_clock"], "replay");
    assert_eq!(
        without_log_time_figures(&live_score),
        without_log_time_figures(&replay_score)
    );
    assert_calibration_times_agree(&live_score, &replay_score);
    let problems = &live_score["problems"];
    for key in [
        "incomplete_groups",
        "stale_members",
        "crc_errors",
        "decode_errors",
    ] {
        assert_eq!(problems[key], 0, "score problem {key}: {live_score}");
    }
    assert_eq!(
        live_score["outputs"].as_u64(),
        Some(output_groups(&db, &offline_outputs))
    );
}

/// Output groups: one `ADS_Attitude_Time` frame completes each.
fn output_groups(db: &Database, outputs: &[CanFrame]) -> u64 {
    let time_id = db.message_by_name("ADS_Attitude_Time").unwrap().id;
    outputs.iter().filter(|f| f.id() == time_id).count() as u64
}

fn known_calibration() -> Calibration {
    Calibration {
        misalignment: [20.0 * ARCSEC, -15.0 * ARCSEC, 30.0 * ARCSEC],
        scale_error: 0.005,
        accepted_at: 4100.0,
        count: 3,
        ..Calibration::default()
    }
}

/// Decoded signals of one frame: (name, physical value).
type Signals = Vec<(String, f64)>;

fn decoded(db: &Database, frame: &CanFrame) -> Signals {
    db.decode(frame)
        .unwrap()
        .signals
        .iter()
        .map(|(s, v)| (s.name.clone(), *v))
        .collect()
}

fn signal(values: &[(String, f64)], name: &str) -> f64 {
    values
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no {name} in {values:?}"))
        .1
}

/// An integer signal (flags, counts, whole seconds) as an integer.
fn int_signal(values: &[(String, f64)], name: &str) -> i64 {
    let value = signal(values, name);
    assert_eq!(
        value.fract().abs().to_bits(),
        0f64.to_bits(),
        "{name} = {value}"
    );
    value as i64
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn a_restart_starts_with_the_persisted_calibration() {
    let _vcan = take_vcan0();
    let db = Database::builtin_ads();
    let dir = work_dir("restart");
    let state = dir.join("state.json");
    // quick.toml is too short to calibrate: persist a known calibration as a
    // previous run would have.
    state_file::save(&state, &known_calibration()).unwrap();

    let mut gateway = start_gateway(&dir, &[], Some(&state));
    gateway.wait_for("calibration loaded");
    let stderr = emulate_then_stop(gateway, "12");

    let (_, outputs) = split(&db, &read_log(&dir.join("gateway.log")));
    let (alignment, scale) = first_calibration_frames(&db, &outputs, &stderr);
    assert_frames_carry(&alignment, &scale, &known_calibration());

    // The replay with the same state file agrees.
    replay(
        &dir.join("gateway.log"),
        &dir.join("replay.log"),
        Some(&state),
    );
    let replayed = split(&db, &read_log(&dir.join("replay.log"))).1;
    assert_eq!(show(&replayed), show(&outputs));
    // Nothing was accepted, so the state file still holds what we wrote.
    assert_eq!(state_file::load(&state).unwrap(), known_calibration());
}

/// The signals of the first `ADS_Calibration_Alignment` and
/// `ADS_Calibration_Scale` frames of `outputs`; `stderr` (the gateway's) goes
/// into the failure message when one is missing.
fn first_calibration_frames(
    db: &Database,
    outputs: &[CanFrame],
    stderr: &str,
) -> (Signals, Signals) {
    let first = |name: &str| {
        let id = db.message_by_name(name).unwrap().id;
        let frame = outputs
            .iter()
            .find(|f| f.id() == id)
            .unwrap_or_else(|| panic!("no {name} frame: {stderr}"));
        decoded(db, frame)
    };
    (
        first("ADS_Calibration_Alignment"),
        first("ADS_Calibration_Scale"),
    )
}

/// The calibration the last valid `ADS_Calibration_*` pair of `outputs` carries.
fn last_sent_calibration(db: &Database, outputs: &[CanFrame]) -> Option<(Signals, Signals)> {
    let alignment_id = db.message_by_name("ADS_Calibration_Alignment").unwrap().id;
    let scale_id = db.message_by_name("ADS_Calibration_Scale").unwrap().id;
    let alignment = outputs
        .iter()
        .rev()
        .find(|f| f.id() == alignment_id)
        .map(|f| decoded(db, f))?;
    let scale = outputs
        .iter()
        .rev()
        .find(|f| f.id() == scale_id)
        .map(|f| decoded(db, f))?;
    (int_signal(&alignment, "ADS_CalibValid") == 1).then_some((alignment, scale))
}

/// The frames carry `c` (to half an LSB).
fn assert_frames_carry(alignment: &[(String, f64)], scale: &[(String, f64)], c: &Calibration) {
    assert_eq!(int_signal(alignment, "ADS_CalibValid"), 1);
    for (axis, name) in ["ADS_AlignX", "ADS_AlignY", "ADS_AlignZ"]
        .iter()
        .enumerate()
    {
        approx::assert_abs_diff_eq!(
            signal(alignment, name),
            c.misalignment[axis] / ARCSEC,
            epsilon = 0.005
        );
    }
    assert_eq!(int_signal(scale, "ADS_ScaleValid"), 1);
    approx::assert_abs_diff_eq!(
        signal(scale, "ADS_ScaleFactorError"),
        c.scale_error,
        epsilon = 0.5e-8
    );
    assert_eq!(
        int_signal(scale, "ADS_CalibrationCount"),
        i64::from(c.count % 256)
    );
    assert_eq!(
        int_signal(scale, "ADS_CalibrationTime"),
        (c.accepted_at as i64).rem_euclid(1 << 16)
    );
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn a_calibration_accepted_live_is_saved_and_used_after_a_restart() {
    let _vcan = take_vcan0();
    let db = Database::builtin_ads();
    let dir = work_dir("live-calibration");
    let state = dir.join("state.json");

    // The paper scenario's first calibration comes after about 360 s of
    // scans; 420 s of it at 20 times real time.
    let paper = repo().join("sim/scenarios/paper.toml");
    let gateway = start_gateway(&dir, &[], Some(&state));
    run_to_end(
        emulate_scenario(&paper, "20", Some("420"), None),
        "ads-sim emulate",
    );
    let expected_inputs = generate(&dir, &paper, Some("420")).len();
    wait_for_inputs(&db, &dir.join("gateway.log"), expected_inputs);
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");
    let accepted = summary_value(&stderr, "calibrations accepted");
    assert!(accepted >= 1, "{stderr}");
    // The state writer thread saved each, or a newer one that came while
    // it was still waiting; none failed.
    assert_eq!(
        summary_value(&stderr, "state saved") + summary_value(&stderr, "state saves superseded"),
        accepted,
        "{stderr}"
    );
    assert_eq!(summary_value(&stderr, "state save failures"), 0, "{stderr}");

    // What was saved is what the gateway last sent.
    let saved = state_file::load(&state).unwrap();
    let first_run = split(&db, &read_log(&dir.join("gateway.log"))).1;
    let (alignment, scale) = last_sent_calibration(&db, &first_run).unwrap();
    assert_frames_carry(&alignment, &scale, &saved);

    // A restart with the same state file sends it from the first output on.
    for name in ["gateway.log", "gateway.err"] {
        std::fs::rename(dir.join(name), dir.join(format!("first-run-{name}"))).unwrap();
    }
    let mut gateway = start_gateway(&dir, &[], Some(&state));
    gateway.wait_for("calibration loaded");
    let stderr = emulate_then_stop(gateway, "5");
    let second_run = split(&db, &read_log(&dir.join("gateway.log"))).1;
    let (alignment, scale) = first_calibration_frames(&db, &second_run, &stderr);
    assert_frames_carry(&alignment, &scale, &saved);
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn a_corrupt_state_file_is_reported_and_the_defaults_used() {
    let _vcan = take_vcan0();
    let db = Database::builtin_ads();
    let dir = work_dir("corrupt-state");
    let state = dir.join("state.json");
    std::fs::write(&state, "{\"version\": 1, \"calibration\": {\"misalign").unwrap();

    let gateway = start_gateway(&dir, &["--log-format", "json"], Some(&state));
    let stderr = emulate_then_stop(gateway, "5");

    // --log-format json: every diagnostic line is one JSON object.
    let diagnostics: Vec<serde_json::Value> = stderr
        .lines()
        .take_while(|l| !l.starts_with("run summary"))
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let corrupt = diagnostics
        .iter()
        .find(|d| {
            d["fields"]["message"]
                .as_str()
                .is_some_and(|m| m.contains("corrupt"))
        })
        .unwrap_or_else(|| panic!("no report of the corrupt state file: {stderr}"));
    assert_eq!(corrupt["level"], "WARN");

    let (_, outputs) = split(&db, &read_log(&dir.join("gateway.log")));
    let alignment_id = db.message_by_name("ADS_Calibration_Alignment").unwrap().id;
    let frame = outputs
        .iter()
        .find(|f| f.id() == alignment_id)
        .unwrap_or_else(|| panic!("no calibration frame: {stderr}"));
    assert_eq!(int_signal(&decoded(&db, frame), "ADS_CalibValid"), 0);
}

/// Plays the records in `records` onto vcan0 at `speed` × their log timing.
fn play(records: &[LogRecord], speed: f64) {
    use socketcan::{EmbeddedFrame, Socket, StandardId};
    pin_this_process_to_one_cpu();
    let socket = socketcan::CanSocket::open(IFACE).unwrap();
    let Some(first) = records.first() else { return };
    let t0 = first.time.as_secs_f64();
    let start = Instant::now();
    for record in records {
        let due = Duration::from_secs_f64((record.time.as_secs_f64() - t0) / speed);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        let CanId::Standard(raw) = record.frame.id() else {
            panic!("ads.dbc has standard ids only")
        };
        let id = StandardId::new(raw).unwrap();
        let frame = socketcan::CanFrame::new(id, record.frame.data()).unwrap();
        loop {
            match socket.write_frame(&frame) {
                Ok(()) => break,
                Err(e) if e.raw_os_error() == Some(nix::libc::ENOBUFS) => {
                    std::thread::sleep(Duration::from_millis(1))
                }
                Err(e) => panic!("writing to {IFACE}: {e}"),
            }
        }
    }
}

/// See [`emulate`]: a sender that stays on one CPU keeps vcan's order.
fn pin_this_process_to_one_cpu() {
    if Path::new("/usr/bin/taskset").exists() {
        let _ = Command::new("/usr/bin/taskset")
            .args(["-a", "-p", "-c", "0", &std::process::id().to_string()])
            .stdout(Stdio::null())
            .status();
    }
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn the_interface_going_down_and_away_is_survived_with_the_estimate_kept() {
    let _vcan = take_vcan0();
    let _recreate = RecreateVcan0;
    let db = Database::builtin_ads();
    let dir = work_dir("down-up");
    let records = generate(&dir, &quick_scenario(), Some("45"));
    let third = records.len() / 3;
    let (first, rest) = records.split_at(third);
    let (second, last) = rest.split_at(third);
    let log_path = dir.join("gateway.log");

    let mut gateway = start_gateway(&dir, &[], None);
    play(first, 10.0);
    wait_for_inputs(&db, &log_path, first.len());
    // Down and up: the socket stays bound and receives again.
    ip_link(&["set", "dev", IFACE, "down"]);
    gateway.wait_for("went down");
    std::thread::sleep(Duration::from_millis(300));
    ip_link(&["set", "dev", IFACE, "up"]);
    // The same stream goes on where it stopped: vehicle time continues.
    play(second, 10.0);
    wait_for_inputs(&db, &log_path, first.len() + second.len());
    gateway.wait_for("up again");
    // Deleted and created again: the socket must be opened anew.
    ip_link(&["delete", "dev", IFACE]);
    gateway.wait_for("disappeared");
    std::thread::sleep(Duration::from_millis(300));
    ip_link(&["add", "dev", IFACE, "type", "vcan"]);
    ip_link(&["set", "dev", IFACE, "up"]);
    gateway.wait_for("reopened");
    play(last, 10.0);
    wait_for_inputs(&db, &log_path, records.len());
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");

    let log = read_log(&log_path);
    let (inputs, outputs) = split(&db, &log);
    assert_eq!(inputs.len(), records.len(), "{stderr}");
    // Live = replay holds across the interruptions, but for the frames the
    // gateway made while the interface was down and could not send (counted
    // as not sent; a replay writes them all).
    replay(&log_path, &dir.join("replay.log"), None);
    let replayed = split(&db, &read_log(&dir.join("replay.log"))).1;
    let not_sent = summary_value(&stderr, "frames not sent") as usize;
    assert_eq!(
        unmatched_in_order(&replayed, &outputs),
        Some(not_sent),
        "live is not the replay less the {not_sent} frames not sent: {stderr}"
    );
    // The estimate was kept: the outputs are those of the uninterrupted
    // stream, as the offline chain makes them from the generated log.
    replay(
        &dir.join("generated/sensors.log"),
        &dir.join("offline.log"),
        None,
    );
    let offline = split(&db, &read_log(&dir.join("offline.log"))).1;
    // The attitude groups (delayed and current-time) of everything the
    // gateway made (the replay of its log, frames not sent included): while
    // the interface is away for longer than the status timer waits (1.05 s
    // of receive time), the timer sends status frames of its own, which the
    // uninterrupted offline stream has not.
    let outputs = attitude_groups(&db, &replayed);
    let offline = attitude_groups(&db, &offline);
    if show(&inputs) == show(&records.iter().map(|r| r.frame).collect::<Vec<_>>()) {
        assert_eq!(show(&outputs), show(&offline));
    } else {
        eprintln!("note: vcan0 reordered some sensor frames; comparing output counts only");
        assert_eq!(outputs.len(), offline.len(), "{stderr}");
    }
}

#[test]
#[ignore = "needs a real vcan0: scripts/test runs it through scripts/vcan-run with --ignored"]
fn an_overflowing_log_queue_is_counted_and_accounted_for_in_the_log() {
    use ads_gateway::can::candump::{parse_log_line, LogLine};
    let _vcan = take_vcan0();
    let db = Database::builtin_ads();
    let dir = work_dir("queue-overflow");
    // A queue of one entry: an output group (a dozen frames back to back)
    // overflows it unless the writer thread keeps pace frame by frame.
    let config = dir.join("tiny-queue.toml");
    std::fs::write(&config, "[log]\nqueue_capacity = 1\n").unwrap();
    let config_arg = config.display().to_string();
    let gateway = start_gateway(&dir, &["--config", &config_arg], None);
    run_to_end(emulate(Some("20"), None), "ads-sim emulate");
    std::thread::sleep(Duration::from_secs(1));
    let (status, stderr) = gateway.terminate();
    assert!(status.success(), "{stderr}");

    let text = std::fs::read_to_string(dir.join("gateway.log")).unwrap();
    let mut logged = 0u64;
    let mut queue_drops_reported = 0u64;
    let mut last_total = 0u32;
    let mut status_log_dropped = Vec::new();
    let status_id = db.message_by_name("ADS_Status").unwrap().id;
    for line in text.lines() {
        match parse_log_line(line).unwrap() {
            LogLine::Frame(record) => {
                logged += 1;
                if record.frame.id() == status_id {
                    let values = decoded(&db, &record.frame);
                    if values.iter().any(|(n, _)| n == "ADS_LogDropped") {
                        status_log_dropped.push(int_signal(&values, "ADS_LogDropped"));
                    }
                }
            }
            LogLine::DropCount(report) if report.socket == "log-queue" => {
                queue_drops_reported += u64::from(report.dropped);
                // The running total goes up by exactly what each line reports.
                assert_eq!(report.total, last_total + report.dropped, "{line}");
                last_total = report.total;
            }
            LogLine::DropCount(report) => panic!("kernel drops: {report:?}"),
            LogLine::Nothing => {}
        }
    }
    let received = summary_value(&stderr, "frames received");
    let sent = summary_value(&stderr, "frames sent");
    let dropped = summary_value(&stderr, "log queue dropped");
    eprintln!(
        "queue of 1: {dropped} of {} entries dropped, {logged} frames logged",
        received + sent
    );
    // Every frame seen or sent is either in the log or counted in a
    // DROPCOUNT line, and the summary says the same.
    assert_eq!(logged + queue_drops_reported, received + sent, "{stderr}");
    assert_eq!(queue_drops_reported, dropped, "{stderr}");
    // The status frames report the count as it grows.
    assert!(
        status_log_dropped.windows(2).all(|w| w[0] <= w[1]),
        "{status_log_dropped:?}"
    );
    assert!(status_log_dropped
        .last()
        .is_none_or(|&last| last as u64 <= dropped));
}

/// A score without the figures read off the log's time stamps.
fn without_log_time_figures(score: &serde_json::Value) -> serde_json::Value {
    let mut score = score.clone();
    if let Some(map) = score.as_object_mut() {
        map.remove("status_cadence");
        map.remove("log_clock");
        // When a calibration is accepted, read off the log time of its frames
        // less the latest output's offset (compared apart, below).
        map.remove("calibrated_at_s");
        if let Some(calibrations) = map.get_mut("calibrations").and_then(|c| c.as_array_mut()) {
            for calibration in calibrations {
                if let Some(c) = calibration.as_object_mut() {
                    c.remove("accepted_at_s");
                }
            }
        }
        if let Some(current) = map.get_mut("current_time").and_then(|c| c.as_object_mut()) {
            current.remove("latency_max_s");
            current.remove("latency_mean_s");
        }
    }
    score
}

/// The acceptance times the scores read off the two logs' time stamps agree
/// to within the output stream's lead over its time of validity (250 ms, the
/// 156.25-ms delay on the 125-ms grid) and some jitter: a live capture places
/// a calibration frame at the vehicle time of the output received before
/// it, a replay at the time of validity of the epoch it was sent with. The
/// default judges the calibration every second, so quick.toml's 120 s see
/// one accepted, at 119 s. today: 119.049 s live against 119.258 s replayed.
fn assert_calibration_times_agree(live: &serde_json::Value, replay: &serde_json::Value) {
    let times = |score: &serde_json::Value| {
        let mut times = vec![score["calibrated_at_s"].as_f64()];
        if let Some(calibrations) = score["calibrations"].as_array() {
            times.extend(calibrations.iter().map(|c| c["accepted_at_s"].as_f64()));
        }
        times
    };
    let (live, replay) = (times(live), times(replay));
    assert_eq!(live.len(), replay.len(), "{live:?} against {replay:?}");
    for (l, r) in live.iter().zip(&replay) {
        match (l, r) {
            (Some(l), Some(r)) => assert!((l - r).abs() < 0.3, "{live:?} against {replay:?}"),
            _ => assert_eq!(l, r, "{live:?} against {replay:?}"),
        }
    }
}

/// The frames of the attitude output groups, delayed and current-time: every
/// ADS_* output but the status and the calibration frames.
fn attitude_groups(db: &Database, frames: &[CanFrame]) -> Vec<CanFrame> {
    let in_group = |f: &CanFrame| {
        db.message_by_id(f.id()).is_some_and(|m| {
            m.name.starts_with("ADS_")
                && m.name != "ADS_Status"
                && !m.name.starts_with("ADS_Calibration")
        })
    };
    frames.iter().filter(|f| in_group(f)).copied().collect()
}

/// How many frames of `all` are not in `part`, when `part` is `all` with
/// some frames left out (order kept); `None` when it is not.
fn unmatched_in_order(all: &[CanFrame], part: &[CanFrame]) -> Option<usize> {
    let mut rest = part.iter().peekable();
    let mut unmatched = 0;
    for frame in all {
        if rest.peek() == Some(&frame) {
            rest.next();
        } else {
            unmatched += 1;
        }
    }
    rest.next().is_none().then_some(unmatched)
}
