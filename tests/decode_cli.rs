//! End-to-end tests of `ads-gateway decode` on the shipped sample log and on
//! hand-made logs: text identical to `cantools decode --single-line`, JSON
//! lines schema, reporting of bad lines, exit status.
//!
//! `tests/data/sample.log` was generated with python cantools by this script
//! (run from the repository root), then left as is:
//!
//! ```python
//! # 32 IMU samples at 128 Hz with IMU_Time every 16 samples, one star-tracker
//! # measurement, one frame of an id no DBC defines, one frame too short to
//! # decode and two malformed lines. E2E_CRC per the DBC comments
//! # (CRC-8/SAE-J1850 over [id & 0xFF, id >> 8] + payload with the CRC bits 0).
//! import math, cantools
//! db = cantools.database.load_file("dbc/ads.dbc")
//!
//! def crc8(data):
//!     crc = 0xFF
//!     for b in data:
//!         crc ^= b
//!         for _ in range(8):
//!             crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
//!     return crc ^ 0xFF
//!
//! def frame(name, counter, **signals):
//!     msg = db.get_message_by_name(name)
//!     payload = bytearray(msg.encode({"E2E_CRC": 0, "E2E_Counter": counter, **signals}))
//!     payload[0] = crc8(bytes([msg.frame_id & 0xFF, msg.frame_id >> 8]) + bytes(payload))
//!     return "%03X#%s" % (msg.frame_id, payload.hex().upper())
//!
//! t0, tov0, lines = 1700000000.0, 5_000_000, []
//! def line(t, text):
//!     lines.append("(%.6f) vcan0 %s" % (t, text))
//!
//! rate = (12.5, -7.25, 3.0)  # arcsec/s, body rates of a slow drift
//! imu_time_counter = 0
//! for k in range(32):
//!     t = t0 + k / 128
//!     dtheta = [round(w / 128 + 0.001 * math.sin(k + i), 4) for i, w in enumerate(rate)]
//!     line(t, frame("IMU_Increment_XY", k % 16, DeltaAngleX=dtheta[0], DeltaAngleY=dtheta[1]))
//!     line(t + 50e-6, frame("IMU_Increment_Z", k % 16, IMU_Status=0, DeltaAngleZ=dtheta[2], IMU_SampleIndex=1000 + k))
//!     if k % 16 == 0:
//!         line(t + 100e-6, frame("IMU_Time", imu_time_counter % 16, IMU_Time_SampleIndex=1000 + k,
//!                                 IMU_Time_TimeOfValidity=tov0 + round(k * 1e6 / 128)))
//!         imu_time_counter += 1
//!     if k == 8:
//!         line(t + 200e-6, "7A0#DEADBEEF")          # an id no DBC defines
//!         lines.append("this line is not a candump line")  # malformed
//!     if k == 20:
//!         # Star tracker: 20 deg about an axis tilted from z, inertial -> sensor.
//!         half = math.radians(20) / 2
//!         axis = (0.2, -0.3, math.sqrt(1 - 0.2**2 - 0.3**2))
//!         q = (math.cos(half),) + tuple(a * math.sin(half) for a in axis)
//!         for i, (suffix, value) in enumerate(zip("WXYZ", q)):
//!             line(t + 300e-6 + i * 20e-6, frame("ST_Quaternion_" + suffix, 0, **{"ST_Quat" + suffix: value}))
//!         line(t + 400e-6, frame("ST_Time", 0, ST_Valid=1, ST_NumStars=14,
//!                                ST_TimeOfValidity=tov0 + round(k * 1e6 / 128) - 2000))
//!         line(t + 500e-6, "124#0010")              # ST_Time with 2 bytes: a decode error
//!         lines.append("(1700000000.171875) vcan0 12#0011")  # malformed: 2-digit id
//!
//! open("tests/data/sample.log", "w").write("\n".join(lines) + "\n")
//! ```

#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::process::{Command, Output, Stdio};

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::Database;
use ads_gateway::can::e2e;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_ads-gateway");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn sample_log() -> String {
    format!("{ROOT}/tests/data/sample.log")
}

fn ads_gateway(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    input.write_all(stdin.unwrap_or("").as_bytes()).unwrap();
    drop(input);
    child.wait_with_output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).unwrap()
}

fn json_lines(output: &Output) -> Vec<Value> {
    text(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}")))
        .collect()
}

fn cantools_single_line(log_path: &str) -> String {
    let log = std::fs::File::open(log_path).unwrap();
    let out = Command::new("python3")
        .args([
            "-m",
            "cantools",
            "decode",
            "--single-line",
            &format!("{ROOT}/dbc/ads.dbc"),
        ])
        .stdin(log)
        .output();
    match out {
        Err(e) => panic!("python3 not found ({e}): install python3 and `pip install cantools` (scripts/test does)"),
        Ok(out) if !out.status.success() => panic!(
            "python cantools failed or is missing (`pip install cantools`; scripts/test does): {}",
            text(&out.stderr)
        ),
        Ok(out) => text(&out.stdout),
    }
}

#[test]
fn sample_log_text_is_what_cantools_prints() {
    let ours = ads_gateway(&["decode", &sample_log()], None);
    assert!(ours.status.success());
    let theirs = cantools_single_line(&sample_log());
    let cantools_by_line: Vec<&str> = theirs.lines().collect();
    // Line numbers of the frame records, to align with cantools' line-per-line output.
    let record_lines: Vec<usize> = {
        let mut reader = LogReader::open(std::path::Path::new(&sample_log())).unwrap();
        let mut lines = Vec::new();
        while let Some(item) = reader.next() {
            if item.is_ok() {
                lines.push(reader.line_number());
            }
        }
        lines
    };
    let our_text = text(&ours.stdout);
    let our_lines: Vec<&str> = our_text.lines().collect();
    assert_eq!(our_lines.len(), record_lines.len());
    let differing: Vec<&str> = our_lines
        .iter()
        .zip(&record_lines)
        .filter(|(ours, &line)| **ours != cantools_by_line[line - 1])
        .map(|(ours, _)| *ours)
        .collect();
    // Only the undecodable frame differs: our error text is not cantools'.
    assert_eq!(
        differing,
        vec![
            "(1700000000.156750) vcan0 124#0010 :: message ST_Time needs 8 bytes, the frame has 2"
        ]
    );
}

#[test]
fn sample_log_jsonl_reports_unknown_ids_decode_errors_and_bad_lines() {
    let out = ads_gateway(&["decode", "--format", "jsonl", &sample_log()], None);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let objects = json_lines(&out);
    assert_eq!(objects.len(), 73);
    assert!(objects
        .iter()
        .all(|o| o["iface"] == "vcan0" && o["t"].is_f64()));

    let unknown: Vec<&Value> = objects.iter().filter(|o| o["message"].is_null()).collect();
    assert_eq!(unknown.len(), 1);
    assert_eq!(unknown[0]["id"], 0x7A0);
    assert_eq!(unknown[0]["data"], "DEADBEEF");
    assert!(unknown[0].get("signals").is_none());

    let failed: Vec<&Value> = objects
        .iter()
        .filter(|o| o.get("error").is_some())
        .collect();
    assert_eq!(failed.len(), 1);
    assert_eq!(failed[0]["message"], "ST_Time");
    assert_eq!(failed[0]["id"], 0x124);

    let first = &objects[0];
    assert_eq!(first["t"].as_f64(), Some(1_700_000_000.0));
    assert_eq!(first["id"], 256);
    assert_eq!(first["message"], "IMU_Increment_XY");
    let signals = first["signals"].as_object().unwrap();
    assert_eq!(signals.len(), 4);
    // Signals in DBC order (serde_json's map sorts keys, so look at the text).
    let first_line = text(&out.stdout).lines().next().unwrap().to_owned();
    let positions: Vec<usize> = ["E2E_CRC", "E2E_Counter", "DeltaAngleX", "DeltaAngleY"]
        .iter()
        .map(|name| first_line.find(&format!("\"{name}\": ")).unwrap())
        .collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{first_line}");
    assert!(
        signals["E2E_Counter"].is_u64(),
        "integral scaling gives integers"
    );
    // round(12.5 / 128 + 0.001 * sin(0), 4) from the generator.
    approx::assert_abs_diff_eq!(
        signals["DeltaAngleX"].as_f64().unwrap(),
        0.0977,
        epsilon = 2.5e-5
    );
    // A value-table signal is its number.
    let z = objects
        .iter()
        .find(|o| o["message"] == "IMU_Increment_Z")
        .unwrap();
    assert_eq!(z["signals"]["IMU_Status"], 0);

    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("sample.log:21: skipped malformed line"),
        "{stderr}"
    );
    assert!(
        stderr.contains("sample.log:53: skipped malformed line: bad CAN id `12`"),
        "{stderr}"
    );
    assert!(
        stderr.contains(
            "summary: 73 frames (71 decoded, 1 unknown id, 1 decode errors), 2 malformed lines"
        ),
        "{stderr}"
    );
}

#[test]
fn sample_log_frames_carry_valid_e2e_crcs() {
    let database = Database::builtin_ads();
    let mut checked = 0;
    for record in LogReader::open(std::path::Path::new(&sample_log()))
        .unwrap()
        .flatten()
    {
        let Some(message) = database.message_by_id(record.frame.id()) else {
            continue;
        };
        if record.frame.len() < message.size {
            continue; // the deliberately short frame
        }
        let crc = message.signal("E2E_CRC").unwrap();
        e2e::check(&record.frame, crc).unwrap();
        checked += 1;
    }
    assert_eq!(checked, 71);
}

#[test]
fn standard_input_is_read_for_dash_and_by_default() {
    let log = "(1.000000) vcan0 102#00000300E8030000\n";
    for args in [&["decode", "-"][..], &["decode"][..]] {
        let out = ads_gateway(args, Some(log));
        assert!(out.status.success());
        assert!(
            text(&out.stdout).contains(":: IMU_Time("),
            "{}",
            text(&out.stdout)
        );
        assert!(text(&out.stderr).contains("summary: 1 frames (1 decoded"));
    }
}

#[test]
fn exit_status_is_nonzero_only_for_unopenable_log_or_unloadable_dbc() {
    let garbage_only = ads_gateway(&["decode", "-"], Some("nothing here\n\u{0}\u{1}\n"));
    assert!(garbage_only.status.success());
    assert!(text(&garbage_only.stderr).contains("0 frames"));
    assert!(text(&garbage_only.stderr).contains("2 malformed lines"));

    let missing_log = ads_gateway(&["decode", "/nonexistent/x.log"], None);
    assert!(!missing_log.status.success());
    assert!(text(&missing_log.stderr).contains("cannot open log"));

    let missing_dbc = ads_gateway(
        &["decode", "--dbc", "/nonexistent/x.dbc", &sample_log()],
        None,
    );
    assert!(!missing_dbc.status.success());
    let not_a_dbc = ads_gateway(&["decode", "--dbc", &sample_log(), &sample_log()], None);
    assert!(!not_a_dbc.status.success());
    assert!(text(&not_a_dbc.stderr).contains("cannot load DBC"));
}

#[test]
fn several_dbc_files_decode_together_and_extended_ids_are_plain_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let extra = dir.path().join("extra.dbc");
    // 2147488308 = 0x80000000 | 0x1234: the DBC notation of extended id 0x1234.
    std::fs::write(
        &extra,
        "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: X\n\n\
         BO_ 2147488308 Extra_Message: 2 X\n \
         SG_ Extra_Value : 0|16@1- (0.5,10) [0|0] \"m\" X\n",
    )
    .unwrap();
    let ads = format!("{ROOT}/dbc/ads.dbc");
    let log = "(1.000000) can1 00001234#0300\n(2.000000) can1 102#00000300E8030000\n";
    let out = ads_gateway(
        &[
            "decode",
            "--dbc",
            &ads,
            "--dbc",
            extra.to_str().unwrap(),
            "--format",
            "jsonl",
        ],
        Some(log),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let objects = json_lines(&out);
    assert_eq!(objects.len(), 2);
    assert_eq!(objects[0]["id"], 0x1234);
    assert_eq!(objects[0]["extended"], true);
    assert_eq!(objects[0]["message"], "Extra_Message");
    assert_eq!(
        objects[0]["signals"]["Extra_Value"].as_f64(),
        Some(3.0 * 0.5 + 10.0)
    );
    assert_eq!(objects[1]["message"], "IMU_Time");
    assert_eq!(objects[1]["signals"]["IMU_Time_SampleIndex"], 3);
}
