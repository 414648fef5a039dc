//! Logs written by python-can (Vector ASC, Vector BLF, and candump with
//! python-can's ` R`/` T` direction suffix) go through `ads-gateway replay`
//! and `decode` exactly as the candump log they were converted from:
//!
//! - `tests/data/golden/sensors.log` is converted by
//!   `tests/python/convert_log.py` (`can.LogReader` → `can.Logger`);
//! - `replay` of each conversion writes the committed golden output log,
//!   byte for byte (the outputs depend on frame contents, not on log times);
//! - `decode --format jsonl` of each gives the same frames and signals as the
//!   candump log, with times within the millisecond the formats keep of the
//!   start time (ASC writes the start date to the millisecond and offsets to
//!   the microsecond; BLF the start to the millisecond and offsets in ns);
//! - damaged ASC and BLF files give counted, typed errors and exit status 0.
//!
//! Needs python3 with python-can (scripts/test installs it).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

mod command_support;
use command_support::{repo, run};

fn ads_gateway() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
}

/// The golden sensor log converted by python-can to `dir/sensors.<ext>`.
fn converted(dir: &Path, ext: &str) -> PathBuf {
    let out = dir.join(format!("sensors.{ext}"));
    run(Command::new("python3")
        .arg(repo("tests/python/convert_log.py"))
        .arg(repo("tests/data/golden/sensors.log"))
        .arg(&out));
    out
}

fn replay(log: &Path, out: &Path) -> String {
    let output = run(ads_gateway()
        .arg("replay")
        .arg(log)
        .args(["--iface", "vcan0", "--out"])
        .arg(out));
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn decode_jsonl(log: &Path, extra: &[&str]) -> Vec<Value> {
    let output = run(ads_gateway()
        .args(["decode", "--format", "jsonl"])
        .args(extra)
        .arg(log));
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON {l}: {e}")))
        .collect()
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

#[test]
fn python_can_asc_blf_and_candump_replay_to_the_golden_outputs() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let golden = read(&repo("tests/data/golden/outputs.log"));
    for ext in ["asc", "blf", "log"] {
        let log = converted(dir.path(), ext);
        let out = dir.path().join(format!("outputs-{ext}.log"));
        let summary = replay(&log, &out);
        assert!(
            summary.contains("frames read            10760"),
            "{ext}: {summary}"
        );
        assert!(
            summary.contains("malformed log lines    0"),
            "{ext}: {summary}"
        );
        assert!(
            read(&out) == golden,
            "replay of the python-can {ext} differs from tests/data/golden/outputs.log"
        );
    }
}

/// Nanoseconds of a JSON `t` (exact: from its decimal text).
fn t_nanos(row: &Value) -> i128 {
    let text = row["t"].to_string();
    let (secs, frac) = text.split_once('.').unwrap_or((&text, "0"));
    let secs: i128 = secs.parse().unwrap_or_else(|e| panic!("t {text}: {e}"));
    let frac = format!("{frac:0<9}");
    secs * 1_000_000_000 + frac[..9].parse::<i128>().unwrap_or(0)
}

#[test]
fn python_can_asc_and_blf_decode_to_the_frames_of_the_candump_log() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let reference = decode_jsonl(&repo("tests/data/golden/sensors.log"), &[]);
    assert_eq!(reference.len(), 10760);
    for ext in ["asc", "blf"] {
        let log = converted(dir.path(), ext);
        let rows = decode_jsonl(&log, &["--iface", "vcan0"]);
        assert_eq!(rows.len(), reference.len(), "{ext}");
        let mut worst_ns = 0;
        for (got, want) in rows.iter().zip(&reference) {
            for key in ["iface", "id", "message", "signals"] {
                assert_eq!(got[key], want[key], "{ext}: {key} of {want}");
            }
            let late_ns = t_nanos(want) - t_nanos(got);
            worst_ns = worst_ns.max(late_ns.abs());
        }
        // ASC: python-can writes the start date truncated to the millisecond
        // and offsets from the exact start, so times come out up to 1 ms early
        // (seen: 813000 ns, the start is 1700004250.008813 s). BLF: start to
        // the ms but offsets from that, in ns, via a float (seen: 400 ns).
        eprintln!("{ext}: times at most {worst_ns} ns off the candump log's");
        let bound = if ext == "asc" { 1_000_000 } else { 800 };
        assert!(worst_ns < bound, "{ext}: times off by {worst_ns} ns");
    }
}

#[test]
fn asc_input_format_is_chosen_by_option_as_well_as_extension() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let asc = converted(dir.path(), "asc");
    let renamed = dir.path().join("sensors.txt");
    std::fs::copy(&asc, &renamed).unwrap_or_else(|e| panic!("copy: {e}"));
    let rows = decode_jsonl(&renamed, &["--input-format", "asc"]);
    assert_eq!(rows.len(), 10760);
    assert_eq!(rows[0]["iface"], "can0"); // ASC channel 1, python-can numbering
}

/// `decode` of a damaged file: exit 0, the summary's count of malformed
/// lines/objects, and stderr.
fn decode_damaged(path: &Path) -> (usize, String) {
    let output = ads_gateway()
        .args(["decode", "--format", "jsonl"])
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run ads-gateway: {e}"));
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(
        output.status.success(),
        "decode of {} failed: {stderr}",
        path.display()
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let malformed = stderr
        .lines()
        .find_map(|l| l.strip_prefix("summary: "))
        .and_then(|s| s.rsplit_once("), ").map(|(_, tail)| tail.to_owned()))
        .and_then(|tail| tail.split(' ').next().map(str::to_owned))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no summary in {stderr}"));
    (malformed, stderr)
}

#[test]
fn damaged_asc_lines_are_counted_and_skipped() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let asc = String::from_utf8_lossy(&read(&converted(dir.path(), "asc"))).into_owned();
    let mut damaged = String::new();
    for (i, line) in asc.lines().enumerate() {
        match i {
            100 => damaged.push_str(&line.replace(" d 8 ", " d 8 GG ")),
            200 => damaged.push_str(&line[..line.len() / 2]),
            300 => damaged.push_str("\u{1}\u{2} not ASC at all"),
            _ => damaged.push_str(line),
        }
        damaged.push('\n');
    }
    let path = dir.path().join("damaged.asc");
    std::fs::write(&path, damaged).unwrap_or_else(|e| panic!("write: {e}"));
    let (malformed, stderr) = decode_damaged(&path);
    assert_eq!(malformed, 3, "{stderr}");
    assert!(
        stderr.contains("damaged.asc:101: skipped malformed line: bad data byte `GG`"),
        "{stderr}"
    );
}

#[test]
fn damaged_blf_files_are_counted_errors_never_a_panic() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let blf = read(&converted(dir.path(), "blf"));
    let path = dir.path().join("damaged.blf");
    let write =
        |bytes: &[u8]| std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("write: {e}"));

    // Cut in the middle of the first container: the frames before are read.
    write(&blf[..blf.len() / 2]);
    let (malformed, stderr) = decode_damaged(&path);
    assert!(malformed >= 1, "{stderr}");

    // A flipped byte inside the compressed data: a bad container, the rest read.
    let mut flipped = blf.clone();
    flipped[144 + 32 + 100] ^= 0xFF;
    write(&flipped);
    let (malformed, stderr) = decode_damaged(&path);
    assert!(malformed >= 1, "{stderr}");

    // A container claiming 4 GiB: refused before anything is allocated.
    let mut huge = blf.clone();
    huge[144 + 8..144 + 12].copy_from_slice(&u32::MAX.to_le_bytes());
    write(&huge);
    let (malformed, stderr) = decode_damaged(&path);
    assert_eq!(malformed, 1, "{stderr}");
    assert!(
        stderr.contains("object size 4294967295 out of range"),
        "{stderr}"
    );

    // Not a BLF file at all.
    write(b"LOGX this is not a BLF file");
    let (malformed, stderr) = decode_damaged(&path);
    assert_eq!(malformed, 1, "{stderr}");
    assert!(stderr.contains("not a BLF file"), "{stderr}");
}
