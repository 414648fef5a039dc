//! Our candump writer's output is read by `python3 -m cantools decode`: every
//! frame line comes back with ` :: ` and, for ids of `dbc/ads.dbc`, the
//! message name. Needs python3 with cantools (scripts/test pip-installs it);
//! without them this test FAILS and says so.

#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::process::{Command, Stdio};

use ads_gateway::can::candump::{CandumpFrame, LogWriter};
use ads_gateway::{CanFrame, CanId, FrameKind, Timestamp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ADS_DBC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/dbc/ads.dbc");

/// `(id, name)` of every `BO_` line of the DBC.
fn dbc_messages() -> Vec<(u16, String)> {
    std::fs::read_to_string(ADS_DBC)
        .unwrap()
        .lines()
        .filter_map(|line| {
            let mut words = line.strip_prefix("BO_ ")?.split_whitespace();
            let id = words.next()?.parse().ok()?;
            let name = words.next()?.trim_end_matches(':').to_owned();
            Some((id, name))
        })
        .collect()
}

fn require_cantools() {
    let probe = Command::new("python3")
        .args(["-c", "import cantools"])
        .output();
    match probe {
        Err(e) => panic!("python3 not found ({e}): install python3 and `pip install cantools` (scripts/test does)"),
        Ok(out) if !out.status.success() => panic!(
            "python cantools is missing: `pip install cantools` (scripts/test does). python said: {}",
            String::from_utf8_lossy(&out.stderr)
        ),
        Ok(_) => {}
    }
}

fn cantools_decode(log: &[u8]) -> String {
    let mut child = Command::new("python3")
        .args(["-m", "cantools", "decode", "--single-line", ADS_DBC])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(log).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "cantools decode failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn cantools_decode_reads_every_line_we_write() {
    require_cantools();
    let messages = dbc_messages();
    assert!(
        messages.len() >= 20,
        "expected the ads.dbc messages, got {messages:?}"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(0x10_65);
    let mut frames: Vec<CanFrame> = messages
        .iter()
        .map(|(id, name)| {
            let mut data: [u8; 8] = rng.random();
            if name == "ADS_Status" {
                // Multiplexer ADS_StatusPage (bits 16..23) must name a defined page, 0..7.
                data[2] %= 8;
            }
            CanFrame::classic(CanId::Standard(*id), &data).unwrap()
        })
        .collect();
    // Frame kinds outside our DBC, which cantools must still parse (and call unknown).
    let other = CanId::Standard(0x7F0);
    frames.extend([
        CanFrame::classic(CanId::Extended(0x1234_5678), &[0xAB, 0xCD]).unwrap(),
        CanFrame::fd(other, &[0x5A; 12], 0x5).unwrap(),
        CanFrame::fd(other, &[0x11; 64], 0x1).unwrap(),
        CanFrame::remote(other, 0).unwrap(),
        CanFrame::remote(other, 4).unwrap(),
        CanFrame::classic(other, &[]).unwrap(),
        CanFrame::error(CanId::Extended(0x4), &[0, 4, 0, 0, 0, 0, 0, 0]).unwrap(),
    ]);

    let mut writer = LogWriter::new(Vec::new());
    for (i, frame) in frames.iter().enumerate() {
        let time = Timestamp::new(1_436_509_052 + i as i64, 249_713_000);
        writer.write_frame(time, "vcan0", frame).unwrap();
    }
    writer.write_drop_count("vcan0", 2, 2).unwrap();
    let log = writer.into_inner();
    let input = String::from_utf8(log.clone()).unwrap();
    let output = cantools_decode(&log);

    let in_lines: Vec<&str> = input.lines().collect();
    let out_lines: Vec<&str> = output.lines().collect();
    assert_eq!(
        out_lines.len(),
        in_lines.len(),
        "cantools output:\n{output}"
    );
    for (i, frame) in frames.iter().enumerate() {
        let (written, decoded) = (in_lines[i], out_lines[i]);
        assert!(written.ends_with(&CandumpFrame(frame).to_string()));
        if frame.kind() == FrameKind::Error {
            // cantools deliberately passes error frames through undecoded.
            assert_eq!(decoded, written);
            continue;
        }
        let rest = decoded
            .strip_prefix(written)
            .and_then(|r| r.strip_prefix(" :: "))
            .unwrap_or_else(|| panic!("cantools did not parse {written:?}: {decoded:?}"));
        if let Some((_, name)) = messages
            .iter()
            .find(|(id, _)| CanId::Standard(*id) == frame.id())
        {
            assert!(
                rest.starts_with(&format!("{name}(")),
                "{written:?} -> {decoded:?}"
            );
        }
    }
    // The DROPCOUNT line is not a frame for cantools: passed through as is.
    assert_eq!(out_lines.last(), in_lines.last());
}

/// The uncertainty signals of an output group (issue 10): the gateway's
/// encoder writes σ values, cantools decodes the same values from the log.
#[test]
fn cantools_decodes_the_uncertainty_of_an_output_group() {
    use ads_gateway::can::dbc::Database;
    use ads_gateway::estimator::types::{AttitudeOutput, HealthFlags, Mode};
    use ads_gateway::gateway::mapping::OutputMapping;
    use ads_gateway::gateway::output_encoder::OutputEncoder;
    use ads_gateway::units::ARCSEC;
    use nalgebra::{UnitQuaternion, Vector3};

    require_cantools();
    let db = Database::builtin_ads();
    let mut encoder = OutputEncoder::new(OutputMapping::default().resolve(&db, "ads.dbc").unwrap());
    let output = AttitudeOutput {
        tov: 100.0,
        q_inertial_to_body: UnitQuaternion::identity(),
        omega_body: Vector3::zeros(),
        bias_g: Vector3::zeros(),
        attitude_sigma_body: Vector3::new(0.0671, 0.25, 1234.5) * ARCSEC,
        bias_sigma_body: Vector3::new(0.0062, 0.0124, 5.0) * ARCSEC,
        roll_yaw_pitch_orbital: [0.0; 3],
        mode: Mode::AstroCorrected,
        health: HealthFlags::default(),
    };
    let mut frames = Vec::new();
    encoder.encode_attitude(&output, &mut frames).unwrap();
    let mut writer = LogWriter::new(Vec::new());
    for (i, frame) in frames.iter().enumerate() {
        writer
            .write_frame(Timestamp::new(1_000 + i as i64, 0), "vcan0", frame)
            .unwrap();
    }
    let decoded = cantools_decode(&writer.into_inner());
    let value = |signal: &str| -> f64 {
        let at = decoded
            .find(&format!("{signal}: "))
            .unwrap_or_else(|| panic!("{signal} not in {decoded}"));
        let rest = &decoded[at + signal.len() + 2..];
        let end = rest.find([' ', ',', ')']).unwrap();
        rest[..end].parse().unwrap()
    };
    // The bias σ on the wire includes the bias's own quantisation, LSB²/12
    // with the 0.004″/s LSB of ADS_Bias*.
    let on_wire = |sigma: f64| (sigma * sigma + 0.004f64.powi(2) / 12.0).sqrt();
    let expect = [
        ("ADS_AttSigmaX", 0.0671, 1e-4),
        ("ADS_AttSigmaY", 0.25, 1e-4),
        ("ADS_AttSigmaZ", 1234.5, 1e-4),
        ("ADS_BiasSigmaX", on_wire(0.0062), 2e-4),
        ("ADS_BiasSigmaY", on_wire(0.0124), 2e-4),
        ("ADS_BiasSigmaZ", on_wire(5.0), 2e-4),
    ];
    for (signal, want, lsb) in expect {
        let got = value(signal);
        assert!((got - want).abs() <= lsb, "{signal}: {got} vs {want}");
    }
    assert_eq!(encoder.clamped_values(), 0);
}
