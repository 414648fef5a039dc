//! The gateway's configuration: the shipped example documents every key with
//! its default, and `ads-gateway run` refuses a bad configuration with exit
//! status 2 and a message that names the key, the value and what was
//! expected — before it touches any socket, so these tests need no vcan0.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ads_gateway::gateway::config::GatewayConfig;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn example_path() -> PathBuf {
    repo().join("examples/gateway.toml")
}

/// Dotted key paths of every leaf value in a TOML table.
fn leaf_keys(prefix: &str, value: &toml::Value, out: &mut BTreeSet<String>) {
    match value {
        toml::Value::Table(table) => {
            for (key, value) in table {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                leaf_keys(&path, value, out);
            }
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

/// The defaults with every optional key set, so that none is left out of
/// the key list (TOML has no way to write "not set").
fn defaults_with_every_option_set() -> GatewayConfig {
    let mut config = GatewayConfig::default();
    config.bus.iface = Some("vcan0".into());
    config.bus.output_iface = Some("vcan1".into());
    config.state.file = Some("state.json".into());
    config.log.file = Some("bus.log".into());
    config
}

#[test]
fn the_example_parses_to_the_built_in_defaults() {
    let example = GatewayConfig::load(&example_path()).unwrap();
    assert_eq!(example, GatewayConfig::default());
    assert!(example.resolve().is_ok());
}

/// `examples/paper.toml` is the library's `EstimatorConfig::paper()`: the
/// file the README's observer figures are replayed with.
#[test]
fn the_paper_example_is_the_papers_configuration() {
    let paper = GatewayConfig::load(&repo().join("examples/paper.toml")).unwrap();
    assert_eq!(
        paper.estimator,
        ads_gateway::estimator::config::EstimatorConfig::paper()
    );
    assert_ne!(paper.estimator, GatewayConfig::default().estimator);
}

#[test]
fn the_example_names_every_key() {
    let text = std::fs::read_to_string(example_path()).unwrap();
    let example: toml::Value = toml::from_str(&text).unwrap();
    let mut present = BTreeSet::new();
    leaf_keys("", &example, &mut present);

    let all = toml::Value::try_from(defaults_with_every_option_set()).unwrap();
    let mut expected = BTreeSet::new();
    leaf_keys("", &all, &mut expected);
    assert!(expected.len() > 100, "only {} keys?", expected.len());

    // Keys whose default is "not set" must appear commented out, under their
    // own table header.
    let mut missing = Vec::new();
    for key in &expected {
        if present.contains(key) {
            continue;
        }
        let (table, leaf) = key.rsplit_once('.').unwrap();
        if !commented_key_under_table(&text, table, leaf) {
            missing.push(key.clone());
        }
    }
    assert!(missing.is_empty(), "keys not in the example: {missing:?}");

    // And nothing in the example that the configuration does not know (the
    // parse above would have failed, but say it plainly).
    let unknown: Vec<_> = present.difference(&expected).collect();
    assert!(
        unknown.is_empty(),
        "unknown keys in the example: {unknown:?}"
    );
}

fn commented_key_under_table(text: &str, table: &str, leaf: &str) -> bool {
    let header = format!("[{table}]");
    let mut in_table = false;
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_table = line == header;
        } else if in_table && line.starts_with(&format!("# {leaf} = ")) {
            return true;
        }
    }
    false
}

fn run_gateway(config_text: &str) -> (Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bad.toml");
    std::fs::write(&config, config_text).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .args(["run", "--iface", "vcan0", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    (output, dir)
}

fn assert_bad_config(output: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "stderr: {stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "`{needle}` not in: {stderr}");
    }
    assert!(
        !stderr.contains("listening"),
        "opened a socket with a bad configuration: {stderr}"
    );
}

#[test]
fn a_mapping_naming_a_signal_the_dbc_lacks_exits_2_naming_signal_and_dbc() {
    let dbc = repo().join("dbc/ads.dbc");
    let text = format!(
        "[dbc]\nfiles = [\"{}\"]\n\n[inputs.imu_z]\ndelta_angle_z = \"DeltaAngleW\"\n",
        dbc.display()
    );
    let (output, _dir) = run_gateway(&text);
    assert_bad_config(
        &output,
        &[
            "DeltaAngleW",
            "inputs.imu_z.delta_angle_z",
            "IMU_Increment_Z",
            &dbc.display().to_string(),
        ],
    );
}

#[test]
fn a_mapping_naming_a_message_the_built_in_dbc_lacks_exits_2() {
    let (output, _dir) = run_gateway("[outputs.pitch]\nmessage = \"ADS_Pitch\"\n");
    assert_bad_config(
        &output,
        &["ADS_Pitch", "outputs.pitch.message", "dbc/ads.dbc"],
    );
}

#[test]
fn an_unknown_key_exits_2_naming_it() {
    let (output, _dir) = run_gateway("[log]\nrate_limit = 5.0\n");
    assert_bad_config(&output, &["rate_limit", "bad.toml"]);
}

#[test]
fn an_unknown_estimator_key_exits_2_naming_it() {
    let (output, _dir) = run_gateway("[estimator.star_tracker]\nnoise = 0.3\n");
    assert_bad_config(&output, &["noise"]);
}

#[test]
fn a_bad_estimator_value_exits_2_naming_key_value_and_expectation() {
    let (output, _dir) = run_gateway("[estimator.star_tracker]\nnoise_arcsec = -0.33\n");
    assert_bad_config(
        &output,
        &["estimator.star_tracker.noise_arcsec", "-0.33", "> 0"],
    );
}

#[test]
fn a_bad_log_setting_exits_2_naming_it() {
    let (output, _dir) = run_gateway("[log]\nqueue_capacity = 0\n");
    assert_bad_config(
        &output,
        &["log.queue_capacity", "0", "1 to 16777216 frames"],
    );
}

#[test]
fn a_huge_log_queue_exits_2_instead_of_sizing_a_semaphore_with_it() {
    let (output, _dir) = run_gateway("[log]\nqueue_capacity = 3000000000000000000\n");
    assert_bad_config(
        &output,
        &["log.queue_capacity", "3000000000000000000", "1 to 16777216"],
    );
}

#[test]
fn out_of_range_times_exit_2_naming_key_value_and_range() {
    for (text, needles) in [
        (
            "[log]\nrate_limit_s = 1e12\n",
            ["log.rate_limit_s", "1000000000000", "0 to 86400 s"],
        ),
        (
            "[replay]\noutput_latency_s = nan\n",
            ["replay.output_latency_s", "NaN", "0 to 60 s"],
        ),
        (
            "[supervision]\nimu_timeout_s = 0.0\n",
            ["supervision.imu_timeout_s", "0", "0.001 to 60 s"],
        ),
        (
            "[supervision]\nimu_max_accel_deg_s2 = -1.0\n",
            ["supervision.imu_max_accel_deg_s2", "-1", "deg/s²"],
        ),
        (
            "[supervision]\nimu_restart_back_samples = 40000\n",
            [
                "supervision.imu_restart_back_samples",
                "40000",
                "2 to 32767",
            ],
        ),
    ] {
        let (output, _dir) = run_gateway(text);
        assert_bad_config(&output, &needles);
    }
}

#[test]
fn no_interface_at_all_exits_2() {
    let output = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .arg("run")
        .output()
        .unwrap();
    assert_bad_config(&output, &["bus.iface", "--iface"]);
}

#[test]
fn a_good_configuration_on_a_missing_interface_is_not_a_configuration_error() {
    let output = Command::new(env!("CARGO_BIN_EXE_ads-gateway"))
        .args(["run", "--iface", "nosuchcan0", "--config"])
        .arg(example_path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "stderr: {stderr}");
    assert!(stderr.contains("nosuchcan0"), "{stderr}");
}
