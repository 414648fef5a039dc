//! The `ads-sim` command line end to end: errors name the file and the field;
//! generate → truth-as-output → score --json gives one JSON object with the
//! documented keys and errors below the DBC resolution; an increment out of
//! the DBC range is an error, not a wrapped value.

#![allow(clippy::unwrap_used)]

mod common;

use common::cli::{generate_fails_on, run, stderr};
use common::scenario_path;

#[test]
fn unknown_field_is_reported_with_file_and_field() {
    let msg = generate_fails_on(
        "typo.toml",
        "name = \"t\"\nduration_s = 10\n[imu]\nnoise_arcsek = 1\n[[segment]]\nkind = \"hold\"\n",
    );
    assert!(
        msg.contains("typo.toml") && msg.contains("noise_arcsek"),
        "{msg}"
    );
}

#[test]
fn bad_value_is_reported_with_file_and_field() {
    let msg = generate_fails_on("bad.toml", "name = \"t\"\nduration_s = 10\n[[segment]]\nkind = \"scan\"\nduration_s = 10\naxis = [0, 0, 0]\nrate_deg_s = 1\nramp_s = 1\n");
    assert!(
        msg.contains("bad.toml") && msg.contains("segment #1 (scan).axis"),
        "{msg}"
    );
}

#[test]
fn increments_beyond_the_dbc_range_are_an_error() {
    // 70 deg/s is 1969 arcsec per 1/128-s sample; DeltaAngle* holds ±1677.
    let msg = generate_fails_on("fast.toml", "name = \"fast\"\nduration_s = 10\n[[segment]]\nkind = \"spline\"\naxis = [0, 0, 1]\nrate_knots = [[0, 0], [5, 70], [10, 0]]\n");
    assert!(
        msg.contains("IMU increment") && msg.contains("DBC range"),
        "{msg}"
    );
}

/// `ads-sim generate` of quick.toml into `out` with `extra` arguments.
fn generate_quick(out: &std::path::Path, extra: &[&str]) {
    let quick = scenario_path("quick.toml");
    let mut args = vec![
        "generate",
        "--scenario",
        quick.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let result = run(&args);
    assert!(result.status.success(), "{}", stderr(&result));
}

#[test]
fn generate_truth_as_output_and_score_json() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("run");
    generate_quick(
        &d,
        &["--seed", "3", "--duration", "90", "--truth-every", "16"],
    );
    let log = dir.path().join("perfect.log");
    let out = run(&[
        "truth-as-output",
        "--truth",
        d.to_str().unwrap(),
        "--out",
        log.to_str().unwrap(),
        "--calibration-at",
        "65",
        "--attitude-error-arcsec",
        "0.5,-1,2",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = run(&[
        "score",
        "--truth",
        d.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        stdout.trim().lines().count(),
        1,
        "exactly one JSON object: {stdout}"
    );
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["scenario"], "quick");
    assert_eq!(json["seed"], 3);
    assert_eq!(json["outputs"], 720);
    let all = json["attitude_rms_arcsec"]["all"].as_array().unwrap();
    for (k, expected) in [0.5, 1.0, 2.0].iter().enumerate() {
        assert!(
            (all[k].as_f64().unwrap() - expected).abs() < 4e-4,
            "{all:?}"
        );
    }
    assert!(json["post_calibration"]["attitude_rms_arcsec"]["astro"].is_array());
    assert!((json["calibrated_at_s"].as_f64().unwrap() - 65.0).abs() < 1e-3);
    // The table names the exclusion and the bias convention.
    let out = run(&[
        "score",
        "--truth",
        d.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("first 60 s") && table.contains("(1+m) S^Delta b^g"),
        "{table}"
    );
}

/// generate → true-calibration → score-state: the true calibration scores
/// zero on every parameter; a missing state file is an error naming it.
#[test]
fn score_state_of_the_true_calibration_is_zero() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("run");
    generate_quick(&d, &["--duration", "5"]);
    let state = dir.path().join("state.json");
    let (truth, state_arg) = (d.to_str().unwrap(), state.to_str().unwrap());
    let out = run(&["true-calibration", "--truth", truth, "--out", state_arg]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = run(&[
        "score-state",
        "--truth",
        truth,
        "--state",
        state_arg,
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["model"], "paper");
    for key in [
        "scale_per_axis_error_ppm",
        "nonorthogonality_error_arcsec",
        "misalignment_error_arcsec",
    ] {
        for v in json[key].as_array().unwrap() {
            assert!(v.as_f64().unwrap().abs() < 1e-6, "{key}: {json}");
        }
    }
    let missing = dir.path().join("none.json");
    let out = run(&[
        "score-state",
        "--truth",
        truth,
        "--state",
        missing.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("none.json"), "{}", stderr(&out));
}
