//! `score` against known answers: a perfect estimate (the truth encoded as
//! output frames) scores zero to within the DBC resolution, and a known
//! constant error scores exactly that error.

#![allow(clippy::unwrap_used)]

mod common;

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use ads_gateway::can::candump::LogWriter;
use ads_sim::bus_schedule::BusFrame;
use ads_sim::generate::{generate, GenerateOptions};
use ads_sim::score::{score_log, ScoreOptions, ScoreReport};
use ads_sim::simulation::Simulation;
use ads_sim::truth_files::TruthDir;
use ads_sim::truth_outputs::{truth_output_frames, TruthOutputOptions};
use common::scenario;

/// Attitude: a quaternion component is rounded to 2⁻³⁰, so |δq| ≤ 2·2⁻³¹ and
/// the rotation angle ≤ 2·|δq| = 2⁻²⁹ rad.
const ATTITUDE_RESOLUTION_ARCSEC: f64 = 1.862645149230957e-9 * 206_264.806_247_096_36;
/// Half an LSB of ADS_Rate* (0.01 arcsec/s), ADS_Align* (0.01), ADS_ScaleFactorError (1e-8);
/// for ADS_Bias* (0.004 arcsec/s since its range was widened) the bound is 1.25 LSB.
const RATE_HALF_LSB: f64 = 0.5e-2;
const BIAS_HALF_LSB: f64 = 0.5e-2;
const ALIGN_HALF_LSB: f64 = 0.5e-2;
const SCALE_HALF_LSB_PCT: f64 = 0.5e-8 * 100.0;

fn truth_dir(dir: &Path) -> TruthDir {
    let sim = Simulation::new(scenario("quick.toml")).unwrap();
    let options = GenerateOptions {
        progress: false,
        truth_every: 8,
        ..GenerateOptions::default()
    };
    generate(&sim, dir, &options).unwrap();
    TruthDir::load(dir).unwrap()
}

fn write_log(path: &Path, frames: &[BusFrame]) {
    let mut log = LogWriter::new(BufWriter::new(File::create(path).unwrap()));
    for f in frames {
        log.write_frame(f.timestamp(), "vcan0", &f.frame).unwrap();
    }
    log.flush().unwrap();
}

fn score(truth: &TruthDir, options: &TruthOutputOptions) -> ScoreReport {
    let frames = truth_output_frames(&truth.sim, options).unwrap();
    let log = truth.dir.join("outputs.log");
    write_log(&log, &frames);
    score_log(truth, &log, &ScoreOptions::default()).unwrap()
}

fn assert_all_below(v: Option<[f64; 3]>, bound: f64, what: &str) {
    let v = v.unwrap_or_else(|| panic!("{what} missing"));
    for k in 0..3 {
        assert!(v[k].abs() <= bound, "{what}[{k}] = {} > {bound}", v[k]);
    }
}

fn assert_all_equal(v: Option<[f64; 3]>, expected: [f64; 3], tolerance: f64, what: &str) {
    let v = v.unwrap_or_else(|| panic!("{what} missing"));
    for k in 0..3 {
        assert!(
            (v[k] - expected[k]).abs() <= tolerance,
            "{what}[{k}] = {} != {}",
            v[k],
            expected[k]
        );
    }
}

#[test]
fn a_perfect_estimate_scores_zero_within_the_dbc_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_dir(dir.path());
    let report = score(
        &truth,
        &TruthOutputOptions {
            calibration_at_s: Some(70.0),
            ..TruthOutputOptions::default()
        },
    );
    println!("{}", report.table());
    assert_eq!(report.outputs, 960);
    // (120 − 0.301307 s) / 0.125 s: from the first valid tracker measurement to the last IMU sample.
    assert_eq!(report.expected_outputs, 957);
    assert!(report.counts.astro > 0 && report.counts.inertial > 0);
    for (name, triple) in [
        ("attitude rms", report.attitude_rms_arcsec),
        ("attitude max", report.attitude_max_arcsec),
    ] {
        for class in [triple.astro, triple.inertial, triple.all] {
            assert_all_below(class, ATTITUDE_RESOLUTION_ARCSEC, name);
        }
    }
    for class in [
        report.rate_rms_arcsec_s.astro,
        report.rate_rms_arcsec_s.inertial,
        report.rate_rms_arcsec_s.all,
    ] {
        assert_all_below(class, RATE_HALF_LSB, "rate rms");
    }
    assert_all_below(report.bias_rms_arcsec_s, BIAS_HALF_LSB, "bias rms");
    // ADS_Roll/Yaw/Pitch: 1e-5 deg LSB.
    assert_all_below(report.orbit_angles_rms_deg, 0.5e-5, "orbit angles rms");
    assert_all_below(report.alignment_error_arcsec, ALIGN_HALF_LSB, "alignment");
    assert!(report.scale_factor_error_pct.unwrap().abs() <= SCALE_HALF_LSB_PCT);
    let calibrated = report.calibrated_at_s.unwrap();
    assert!((calibrated - 70.0).abs() < 1e-3, "{calibrated}");
    let post = report.post_calibration.unwrap();
    assert!(post.outputs > 0 && post.outputs + report.pre_calibration.outputs == report.outputs);
    assert_all_below(
        post.attitude_max_arcsec.all,
        ATTITUDE_RESOLUTION_ARCSEC,
        "post attitude",
    );
    assert_eq!(
        report.problems.outputs_outside_run + report.problems.crc_errors,
        0
    );
}

#[test]
fn a_known_constant_error_scores_as_that_error() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_dir(dir.path());
    let attitude = [1.5, -2.0, 0.75];
    let rate = [0.25, -0.125, 0.5];
    // Many LSBs (0.004 arcsec/s) each.
    let bias = [0.1, -0.2, 0.05];
    let alignment = [2.0, -3.0, 1.0];
    let report = score(
        &truth,
        &TruthOutputOptions {
            attitude_error_arcsec: attitude,
            rate_error_arcsec_s: rate,
            bias_error_arcsec_s: bias,
            alignment_error_arcsec: alignment,
            scale_error_error: 2.5e-4,
            calibration_at_s: Some(30.0),
            ..TruthOutputOptions::default()
        },
    );
    let abs = |v: [f64; 3]| v.map(f64::abs);
    for class in [
        report.attitude_rms_arcsec.astro,
        report.attitude_rms_arcsec.inertial,
        report.attitude_rms_arcsec.all,
    ] {
        assert_all_equal(
            class,
            abs(attitude),
            ATTITUDE_RESOLUTION_ARCSEC,
            "attitude rms",
        );
    }
    assert_all_equal(
        report.attitude_max_arcsec.all,
        abs(attitude),
        ATTITUDE_RESOLUTION_ARCSEC,
        "attitude max",
    );
    assert_all_equal(
        report.rate_rms_arcsec_s.all,
        abs(rate),
        RATE_HALF_LSB,
        "rate rms",
    );
    assert_all_equal(
        report.bias_rms_arcsec_s,
        abs(bias),
        BIAS_HALF_LSB,
        "bias rms",
    );
    assert_all_equal(
        report.alignment_error_arcsec,
        alignment,
        ALIGN_HALF_LSB,
        "alignment",
    );
    assert!((report.scale_factor_error_pct.unwrap() - 0.025).abs() <= SCALE_HALF_LSB_PCT);
    // Signs: the attitude error is the body-frame rotation from truth to estimate.
    let post = report.post_calibration.unwrap();
    assert_all_equal(
        post.attitude_rms_arcsec.astro,
        abs(attitude),
        ATTITUDE_RESOLUTION_ARCSEC,
        "post",
    );
}

#[test]
fn a_time_of_validity_error_shows_as_the_apparent_time_offset() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_dir(dir.path());
    let perfect = score(&truth, &TruthOutputOptions::default());
    let offset = perfect.apparent_time_offset_s.unwrap();
    assert!(offset.abs() < 1e-6, "{offset}");
    let shifted = score(
        &truth,
        &TruthOutputOptions {
            time_shift_s: 0.0625,
            ..TruthOutputOptions::default()
        },
    );
    let offset = shifted.apparent_time_offset_s.unwrap();
    println!(
        "apparent time offset of a 62.5 ms shift: {:.4} ms",
        offset * 1e3
    );
    // First order in δ: the second-order term ε·δ²/2 is a few percent here at most.
    assert!((offset - 0.0625).abs() < 0.0625 * 0.02, "{offset}");
}

#[test]
fn without_calibration_there_is_no_post_calibration_block() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_dir(dir.path());
    let report = score(&truth, &TruthOutputOptions::default());
    assert!(report.post_calibration.is_none());
    assert!(report.alignment_error_arcsec.is_none());
    assert!(report.scale_factor_error_pct.is_none());
    assert!(report.calibrated_at_s.is_none());
    let json = serde_json::to_value(&report).unwrap();
    for key in [
        "scenario",
        "seed",
        "outputs",
        "expected_outputs",
        "attitude_rms_arcsec",
        "attitude_max_arcsec",
        "rate_rms_arcsec_s",
        "bias_rms_arcsec_s",
        "alignment_error_arcsec",
        "scale_factor_error_pct",
        "calibrated_at_s",
        "post_calibration",
    ] {
        assert!(json.get(key).is_some(), "key {key} missing");
    }
    assert!(json["alignment_error_arcsec"].is_null());
    assert_eq!(json["scenario"], "quick");
    for class in ["astro", "inertial", "all"] {
        assert!(json["attitude_rms_arcsec"][class].is_array());
    }
}

#[test]
fn a_truth_dir_that_does_not_match_its_csv_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    truth_dir(dir.path());
    let csv = dir.path().join("truth.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let last = lines.len() - 1;
    lines[last] = lines[last].replacen(",0.", ",0.1", 1);
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let msg = TruthDir::load(dir.path()).unwrap_err().to_string();
    assert!(msg.contains("does not match"), "{msg}");
}

/// The truth's output frames plus one ADS_Status frame of each page every
/// second, all log times shifted by `shift_us`, scored.
fn score_with_status(truth: &TruthDir, shift_us: u64) -> ScoreReport {
    let db = ads_gateway::can::dbc::Database::builtin_ads();
    let mut frames = truth_output_frames(&truth.sim, &TruthOutputOptions::default()).unwrap();
    let first_us = frames.iter().map(|f| f.arrival_us).min().unwrap();
    let last_us = frames.iter().map(|f| f.arrival_us).max().unwrap();
    let mut t_us = first_us;
    while t_us <= last_us {
        for page in 0u8..8 {
            let frame = db
                .encode("ADS_Status", &[("ADS_StatusPage", f64::from(page))])
                .unwrap();
            frames.push(BusFrame {
                arrival_us: t_us + u64::from(page),
                frame,
            });
        }
        t_us += 1_000_000;
    }
    frames.sort_by_key(|f| f.arrival_us);
    for f in &mut frames {
        f.arrival_us += shift_us;
    }
    let log = truth.dir.join("outputs-status.log");
    write_log(&log, &frames);
    score_log(truth, &log, &ScoreOptions::default()).unwrap()
}

/// A live capture is stamped on the host's clock, years from the scenario's
/// bus epoch: its status gaps are read on that clock (not as the years
/// between the two), and the current-time latency, host minus vehicle
/// clock, is not reported.
#[test]
fn a_live_capture_on_the_host_clock_keeps_its_status_cadence() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_dir(dir.path());
    let replay = score_with_status(&truth, 0);
    // Three years later, as the demo's capture on a 2026 host.
    let live = score_with_status(&truth, 3 * 365 * 86_400 * 1_000_000);
    assert_eq!(
        serde_json::to_value(replay.log_clock).unwrap(),
        serde_json::json!("replay")
    );
    assert_eq!(
        serde_json::to_value(live.log_clock).unwrap(),
        serde_json::json!("host")
    );
    let (r, l) = (
        replay.status_cadence.longest_gap_s.unwrap(),
        live.status_cadence.longest_gap_s.unwrap(),
    );
    // Frames every 1 s: both read about 1 s (the run's start and end
    // included), not years.
    assert!(r <= 1.25 && l <= 1.25, "replay {r} s, live {l} s");
    assert!((r - l).abs() < 0.2, "replay {r} s, live {l} s");
    assert_eq!(live.outputs, replay.outputs);
}
