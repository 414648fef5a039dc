//! `python3 -m cantools decode dbc/ads.dbc < sensors.log` decodes every line
//! that `generate` writes, into the sensor messages, with the values we put
//! in. Needs python3 with cantools (scripts/test pip-installs it); without
//! them this test FAILS and says so.

#![allow(clippy::unwrap_used)]

mod common;

use std::io::Write;
use std::process::{Command, Stdio};

use ads_sim::generate::{generate, GenerateOptions, SENSORS_LOG};
use ads_sim::simulation::Simulation;
use common::{decode_sensor_log, scenario};

const ADS_DBC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../dbc/ads.dbc");

fn cantools_decode(log: &[u8]) -> String {
    let child = Command::new("python3")
        .args(["-m", "cantools", "decode", "--single-line", ADS_DBC])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = child.unwrap_or_else(|e| panic!("python3 not found ({e}): install python3 and `pip install cantools` (scripts/test does)"));
    // Feed stdin from a thread: cantools writes as it reads, and a full
    // stdout pipe would otherwise block both processes.
    let mut stdin = child.stdin.take().unwrap();
    let input = log.to_vec();
    let writer = std::thread::spawn(move || stdin.write_all(&input));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "cantools decode failed (is python cantools installed? `pip install cantools`): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn cantools_decodes_every_line_of_a_generated_sensor_log() {
    let dir = tempfile::tempdir().unwrap();
    let file = scenario("quick.toml")
        .with_overrides(None, Some(20.0))
        .unwrap();
    let sim = Simulation::new(file).unwrap();
    let options = GenerateOptions {
        progress: false,
        truth_every: 64,
        ..GenerateOptions::default()
    };
    generate(&sim, dir.path(), &options).unwrap();
    let path = dir.path().join(SENSORS_LOG);
    let log = std::fs::read(&path).unwrap();
    let input = String::from_utf8(log.clone()).unwrap();
    let output = cantools_decode(&log);
    let in_lines: Vec<&str> = input.lines().collect();
    let out_lines: Vec<&str> = output.lines().collect();
    assert_eq!(in_lines.len(), out_lines.len());
    let ours = decode_sensor_log(&path);
    let mut sample = 0;
    for (line, decoded) in in_lines.iter().zip(&out_lines) {
        assert!(decoded.starts_with(line), "{decoded}");
        let message = decoded.split(" :: ").nth(1).unwrap_or("");
        let known = [
            "IMU_Increment_XY(",
            "IMU_Increment_Z(",
            "IMU_Time(",
            "ST_Quaternion_",
            "ST_Time(",
        ];
        assert!(known.iter().any(|k| message.starts_with(k)), "{decoded}");
        if message.starts_with("IMU_Increment_Z(") {
            let index = ours.imu[sample].sample_index;
            assert!(
                message.contains(&format!("IMU_SampleIndex: {index}")),
                "{decoded}"
            );
            sample += 1;
        }
    }
    assert_eq!(sample, ours.imu.len());
}
