//! `decode` output formats and filters end to end:
//!
//! - `--format jsonl` of every kind of line (decoded, unknown id, decode
//!   error, remote request, error frame, CAN FD, `DROPCOUNT`) goes through
//!   `jq -c .` unchanged (jq is installed by scripts/test, like can-utils);
//! - `--id` / `--message` select frames, repeatable;
//! - `--format parquet` tables read back with pyarrow (an independent
//!   reader, tests/python/check_parquet.py) equal the jsonl values, units in
//!   the metadata; `--format csv` has one table per message with the jsonl
//!   values.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use ads_gateway::can::dbc::Database;
use serde_json::Value;

mod command_support;
use command_support::{repo, run};

fn decode(args: &[&str], log: &Path) -> Output {
    run(Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .arg("decode")
        .args(args)
        .arg(log))
}

fn json_lines(bytes: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(bytes)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON {l}: {e}")))
        .collect()
}

/// A log with one line of every kind `decode` reports.
fn every_kind_log(dir: &Path) -> PathBuf {
    let text = "(1700000000.000000) vcan0 100#C4207A0000E9FEFF\n\
                (1700000000.000100) vcan0 7A0#DEADBEEF\n\
                (1700000000.000200) vcan0 124#0010\n\
                (1700000000.000300) vcan0 100#R8\n\
                (1700000000.000400) vcan0 20000004#0004000000000000\n\
                DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)\n\
                (1700000000.000500) vcan0 1234ABCD##1000102030405060708090A0B\n\
                (1700000000.000600123) vcan0 7A1#R T\n";
    let path = dir.join("every-kind.log");
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("write: {e}"));
    path
}

#[test]
fn jsonl_of_every_frame_kind_goes_through_jq_unchanged() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let log = every_kind_log(dir.path());
    let ours = decode(&["--format", "jsonl"], &log).stdout;
    let mut jq = Command::new("jq")
        .arg("-c")
        .arg(".")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run jq (scripts/test installs it): {e}"));
    jq.stdin
        .take()
        .map(|mut stdin| stdin.write_all(&ours))
        .unwrap_or_else(|| panic!("no stdin for jq"))
        .unwrap_or_else(|e| panic!("writing to jq: {e}"));
    let through_jq = jq.wait_with_output().unwrap_or_else(|e| panic!("jq: {e}"));
    assert!(through_jq.status.success(), "jq rejected our output");
    let ours = json_lines(&ours);
    let jq_lines = json_lines(&through_jq.stdout);
    // jq holds numbers as doubles and prints `1700000000.000000` as
    // `1700000000`: the same value, so compare times as doubles.
    let time_as_f64 = |rows: &[Value]| -> Vec<Value> {
        rows.iter()
            .cloned()
            .map(|mut row| {
                if let Some(t) = row.get("t").and_then(Value::as_f64) {
                    row["t"] = serde_json::json!(t);
                }
                row
            })
            .collect()
    };
    assert_eq!(time_as_f64(&ours), time_as_f64(&jq_lines));
    assert_eq!(ours.len(), 8);
    let has = |pred: &dyn Fn(&Value) -> bool| ours.iter().filter(|v| pred(v)).count();
    assert_eq!(has(&|v| v["signals"].is_object()), 1);
    assert_eq!(has(&|v| v["message"].is_null() && v["data"].is_string()), 3);
    assert_eq!(has(&|v| v["error"].is_string()), 1);
    assert_eq!(has(&|v| v["remote"] == true), 2);
    assert_eq!(has(&|v| v["error_frame"] == true), 1);
    assert_eq!(has(&|v| v["fd"] == true), 1);
    // The DROPCOUNT report in its place, between the frames around it.
    assert_eq!(ours[5], serde_json::json!({"dropcount": 3}));
}

#[test]
fn id_and_message_filters_select_frames_and_repeat() {
    let log = repo("tests/data/sample.log");
    let all = json_lines(&decode(&["--format", "jsonl"], &log).stdout);
    let ids = |rows: &[Value]| -> Vec<u64> {
        let mut ids: Vec<u64> = rows.iter().filter_map(|r| r["id"].as_u64()).collect();
        ids.dedup();
        ids.sort_unstable();
        ids.dedup();
        ids
    };
    let by_id = json_lines(
        &decode(
            &["--format", "jsonl", "--id", "0x100", "--id", "1952"],
            &log,
        )
        .stdout,
    );
    assert_eq!(ids(&by_id), vec![0x100, 0x7A0]);
    let expected = all
        .iter()
        .filter(|r| r["id"] == 0x100 || r["id"] == 0x7A0)
        .count();
    assert_eq!(by_id.len(), expected);

    let by_name = json_lines(
        &decode(
            &[
                "--format",
                "jsonl",
                "--message",
                "ST_Time",
                "--message",
                "IMU_Time",
            ],
            &log,
        )
        .stdout,
    );
    assert!(!by_name.is_empty());
    // ST_Time's 2-byte frame is a decode error of that message: kept too.
    assert!(by_name
        .iter()
        .all(|r| r["message"] == "ST_Time" || r["message"] == "IMU_Time"));
    let expected = all
        .iter()
        .filter(|r| r["message"] == "ST_Time" || r["message"] == "IMU_Time")
        .count();
    assert_eq!(by_name.len(), expected);

    let typo = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .args(["decode", "--message", "ST_Tme"])
        .arg(&log)
        .output()
        .unwrap_or_else(|e| panic!("cannot run ads-gateway: {e}"));
    assert!(!typo.status.success());
    assert!(String::from_utf8_lossy(&typo.stderr).contains("no such message"));
}

#[test]
fn parquet_lake_read_by_pyarrow_equals_the_jsonl_decode() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let log = repo("tests/data/golden/sensors.log");
    let lake = dir.path().join("lake");
    let lake_arg = lake.to_string_lossy().into_owned();
    decode(&["--format", "parquet", "--out", &lake_arg], &log);
    let jsonl = dir.path().join("decode.jsonl");
    std::fs::write(&jsonl, decode(&["--format", "jsonl"], &log).stdout)
        .unwrap_or_else(|e| panic!("write: {e}"));
    let units: BTreeMap<String, BTreeMap<String, String>> = Database::builtin_ads()
        .messages()
        .iter()
        .map(|m| {
            let signals = m
                .signals
                .iter()
                .map(|s| (s.name.clone(), s.unit.clone()))
                .collect();
            (m.name.clone(), signals)
        })
        .collect();
    let units_path = dir.path().join("units.json");
    std::fs::write(
        &units_path,
        serde_json::to_string(&units).unwrap_or_default(),
    )
    .unwrap_or_else(|e| panic!("write: {e}"));
    let output = run(Command::new("python3")
        .arg(repo("tests/python/check_parquet.py"))
        .arg(&lake)
        .arg(&jsonl)
        .arg(&units_path));
    let said = String::from_utf8_lossy(&output.stdout);
    // 10760 frames of 6 messages, all decodable.
    assert!(said.contains("checked 10760 rows"), "{said}");
    assert!(
        lake.join("message=IMU_Increment_XY/date=2023-11-14/part-0.parquet")
            .exists(),
        "Hive layout missing"
    );

    // A second decode into the same lake adds part-1, it does not overwrite.
    decode(&["--format", "parquet", "--out", &lake_arg], &log);
    assert!(lake
        .join("message=IMU_Increment_XY/date=2023-11-14/part-1.parquet")
        .exists());
}

#[test]
fn csv_tables_hold_the_jsonl_values() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let log = repo("tests/data/golden/sensors.log");
    let out = dir.path().join("csv");
    decode(&["--format", "csv", "--out", &out.to_string_lossy()], &log);
    let rows = json_lines(&decode(&["--format", "jsonl"], &log).stdout);
    let mut checked = 0;
    for name in ["IMU_Increment_XY", "IMU_Time"] {
        let text = std::fs::read_to_string(out.join(format!("{name}.csv")))
            .unwrap_or_else(|e| panic!("{name}.csv: {e}"));
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        assert_eq!(header[0], "t");
        let expected: Vec<&Value> = rows.iter().filter(|r| r["message"] == name).collect();
        let lines: Vec<&str> = lines.collect();
        assert_eq!(lines.len(), expected.len(), "{name}");
        for (line, row) in lines.iter().zip(&expected) {
            let cells: Vec<&str> = line.split(',').collect();
            let t: Value = serde_json::from_str(cells[0]).unwrap_or_default();
            assert_eq!(t, row["t"], "{name}: t");
            for (column, cell) in header.iter().zip(&cells).skip(1) {
                // Parsed the same way on both sides (serde_json's float
                // parsing is not exact, so text would differ in the last digit).
                let value: Value = serde_json::from_str(cell)
                    .unwrap_or_else(|e| panic!("{name}.{column}: `{cell}`: {e}"));
                assert_eq!(value, row["signals"][*column], "{name}.{column}");
                checked += 1;
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}
