//! Golden replay: a small committed candump log of sensor frames goes
//! through `ads-gateway replay`, and the output frames must equal the
//! committed golden output byte for byte (PX4 EKF2's replay check). Any
//! change of the estimator's behaviour shows up here; when the change is
//! intended, regenerate the golden files with `scripts/update-golden` and say
//! why in the commit.

use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/golden")
        .join(name)
}

fn replay(input: &Path, out: &Path) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .arg("replay")
        .arg(input)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap_or_else(|e| panic!("cannot run ads-gateway: {e}"));
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "replay failed: {stderr}");
    stderr
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

#[test]
fn replay_of_the_golden_log_reproduces_the_golden_outputs() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let out = dir.path().join("outputs.log");
    let summary = replay(&data("sensors.log"), &out);
    let expected = read(&data("outputs.log"));
    let actual = read(&out);
    if actual != expected {
        let first_difference = expected
            .lines()
            .zip(actual.lines())
            .enumerate()
            .find(|(_, (e, a))| e != a);
        panic!(
            "replay output differs from tests/data/golden/outputs.log \
             ({} lines expected, {} produced); first difference: {:?}\n\
             If the change is intended, run scripts/update-golden.\nreplay said:\n{summary}",
            expected.lines().count(),
            actual.lines().count(),
            first_difference
        );
    }
    assert!(
        expected.lines().count() > 1000,
        "the golden output is suspiciously small"
    );
}

#[test]
fn two_replays_of_the_same_log_are_byte_identical() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let a = dir.path().join("a.log");
    let b = dir.path().join("b.log");
    replay(&data("sensors.log"), &a);
    replay(&data("sensors.log"), &b);
    assert_eq!(read(&a), read(&b));
}
