//! The off-line alignment and scale calibration running inside the core:
//! a quiet hold (to freeze the bias), then constant-rate scanning legs in
//! varied directions, with the paper's IMU errors.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::HealthFlags;
use estimator_support::*;
use nalgebra::Vector3;

#[test]
fn calibrates_alignment_and_scale_then_tracks_to_the_noise_floor() {
    let truth = calibration_legs();
    let sensors = Sensors {
        scale_error: 0.005,
        misalignment: Vector3::new(20.0, -15.0, 30.0) * ARCSEC,
        ..Sensors::default()
    };
    let events = events(&truth, &sensors, 760.0, 31);
    let mut est = Estimator::new(EstimatorConfig::paper()).unwrap();
    let mut outputs = Vec::new();
    let mut calibrations = Vec::new();
    for (_, event) in &events {
        feed(&mut est, event);
        while let Some(o) = est.poll_output() {
            outputs.push(o);
        }
        if let Some(c) = est.poll_calibration() {
            calibrations.push(c);
        }
    }
    let stats = est.stats();
    println!(
        "pairs {} (rejected {}), calibrations accepted {} rejected {}",
        stats.calibration_pairs,
        stats.calibration_pairs_rejected,
        stats.calibrations_accepted,
        stats.calibrations_rejected
    );
    let first = calibrations.first().copied().unwrap();
    let alignment_error = (Vector3::from(first.misalignment) - sensors.misalignment) / ARCSEC;
    let scale_error_pct = (first.scale_error - sensors.scale_error) * 100.0;
    println!(
        "first calibration at {:.0} s: alignment error {alignment_error:.3?} arcsec, scale error {scale_error_pct:.5} %",
        first.accepted_at
    );
    for c in &calibrations {
        println!(
            "  calibration {} at {:.0} s: Δ error {:.3?} arcsec, m error {:.5} %",
            c.count,
            c.accepted_at,
            (Vector3::from(c.misalignment) - sensors.misalignment) / ARCSEC,
            (c.scale_error - sensors.scale_error) * 100.0
        );
    }
    // The paper's ≈3″ and ≈0.025 % are 7× and 190× looser than the first
    // calibration here. today: (0.166, −0.085, 0.448)″, −0.00013 % (`cargo test -p ads-gateway
    // --test estimator_calibration -- --nocapture`).
    assert!(
        alignment_error.iter().all(|e| e.abs() <= 0.9),
        "{alignment_error:?}"
    );
    assert!(scale_error_pct.abs() <= 0.00026, "{scale_error_pct}");

    // The legs join with rate steps (the sim's profiles are C²; these are
    // not): away from the joins the estimator sees what it is designed for.
    let joins = truth.join_times();
    let interior: Vec<_> = outputs
        .iter()
        .copied()
        .filter(|o| joins.iter().all(|j| (o.tov - j).abs() > 3.0))
        .collect();
    let interior_after = attitude_rms_arcsec(&truth, &interior, first.accepted_at + 60.0, 760.0);
    let interior_bias = bias_rms_arcsec_s(&sensors, &interior, first.accepted_at + 60.0, 760.0);
    println!("away from the rate steps after calibration: attitude {interior_after:.3?} arcsec, bias {interior_bias:.4?} arcsec/s");
    let before = attitude_rms_arcsec(&truth, &outputs, 60.0, first.accepted_at);
    let after = attitude_rms_arcsec(&truth, &outputs, first.accepted_at + 60.0, 760.0);
    let bias_after = bias_rms_arcsec_s(&sensors, &outputs, first.accepted_at + 60.0, 760.0);
    println!("attitude RMS before calibration {before:.3?}, after {after:.3?} arcsec; bias after {bias_after:.4?} arcsec/s");
    // today: after (0.305, 0.286, 0.246)″, bias (0.0070, 0.0062, 0.0061)″/s;
    // away from the rate steps (0.113, 0.092, 0.107)″ (`cargo test -p ads-gateway --test
    // estimator_calibration -- --nocapture`). The paper's
    // 0.5″ is within 2× of the figure, so it stays the bound.
    assert!(after.iter().all(|&e| e <= 0.5), "{after:?}");
    assert!(
        interior_after.iter().all(|&e| e <= 0.23),
        "{interior_after:?}"
    );
    assert!(bias_after.iter().all(|&e| e <= 0.014), "{bias_after:?}");
    assert!(outputs
        .iter()
        .filter(|o| o.tov > first.accepted_at + 1.0)
        .all(|o| !o.health.contains(HealthFlags::CALIBRATION_INVALID)));
    assert!(outputs
        .iter()
        .filter(|o| o.tov < first.accepted_at - 1.0)
        .all(|o| o.health.contains(HealthFlags::CALIBRATION_INVALID)));
}
