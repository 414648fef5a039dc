//! `ads-gateway check-config FILE`: a configuration is validated against its
//! DBC files without a CAN interface: exit 0 when usable, 2 with the key
//! named when not.

use std::path::Path;
use std::process::{Command, Output};

fn check(text: &str) -> (Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let path = dir.path().join("gateway.toml");
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("writing the config: {e}"));
    (check_path(&path), dir)
}

fn check_path(path: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .arg("check-config")
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run ads-gateway: {e}"))
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn the_example_configuration_is_ok() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/gateway.toml");
    let text = std::fs::read_to_string(example).unwrap_or_else(|e| panic!("{e}"));
    let (output, _dir) = check(&text);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(String::from_utf8_lossy(&output.stdout).contains(": ok"));
}

#[test]
fn a_signal_the_dbc_lacks_exits_2_naming_the_key() {
    let (output, _dir) = check("[inputs.imu_xy]\ndelta_angle_x = \"NoSuchSignal\"\n");
    assert_eq!(output.status.code(), Some(2));
    let err = stderr(&output);
    assert!(err.contains("inputs.imu_xy.delta_angle_x"), "{err}");
}

#[test]
fn a_value_out_of_range_exits_2_naming_the_key() {
    let (output, _dir) = check("[estimator.star_tracker]\nnoise_arcsec = -0.33\n");
    assert_eq!(output.status.code(), Some(2));
    let err = stderr(&output);
    assert!(err.contains("estimator.star_tracker.noise_arcsec"), "{err}");
}

#[test]
fn a_missing_file_exits_2() {
    let output = check_path(Path::new("/nonexistent/gateway.toml"));
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("/nonexistent/gateway.toml"));
}

/// A device given where a file belongs (as a config, and as its DBC) ends in
/// a size error naming it, not a read until memory runs out.
#[test]
fn an_endless_device_exits_2_naming_it() {
    let as_config = check_path(Path::new("/dev/zero"));
    let (as_dbc, _dir) = check("[dbc]\nfiles = [\"/dev/zero\"]\n");
    for output in [as_config, as_dbc] {
        assert_eq!(output.status.code(), Some(2));
        let err = stderr(&output);
        assert!(err.contains("/dev/zero") && err.contains("bytes"), "{err}");
    }
}
