//! Running the `ads-sim` binary from a test: a command with its output, and
//! a scenario written to a scratch file that `generate` must reject.

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_ads-sim");

/// `ads-sim ARGS`, run to the end.
pub fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Writes `scenario_text` to `file_name` in a scratch folder, runs
/// `ads-sim generate` on it, asserts that it fails and returns its stderr.
pub fn generate_fails_on(file_name: &str, scenario_text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(file_name);
    std::fs::write(&file, scenario_text).unwrap();
    let out = run(&[
        "generate",
        "--scenario",
        file.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert!(!out.status.success(), "generate accepted {file_name}");
    stderr(&out)
}
