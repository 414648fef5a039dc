//! The 20-s bias forecast (paper §3 end: during a maneuver "estimation of the
//! SMR angular position continues using the forecast of the b̂ variation")
//! measured by what it is for: the attitude drift over an inertial-only
//! maneuver while the gyro bias drifts.
//!
//! Exact truth (`tests/estimator_support`): the paper's sensors with a
//! perfect calibration (so no scale or misalignment error turns into drift
//! at 1.5 deg/s), a gyro bias ramping at ḃ = 2e-3″/s² on every axis, 300 s
//! astro-corrected at 0.05 deg/s, then 40 s at 1.5 deg/s (star-tracker
//! correction refused, b̂ follows the forecast), then quiet again.
//!
//! What is asserted: over the maneuver b̂ moves at the true bias slope
//! (found 0.85–1.18×; with the forecast removed b̂ is held and the ratio is
//! 0, so the test fails), and the attitude drift the ramp adds at the end
//! of the maneuver (the same run without the ramp subtracted, so the
//! maneuver's own cost cancels) stays within 2× of the 2.3–3.0″ found. Most
//! of that is the observer's lag behind the ramp at the maneuver start,
//! δb̂·T, which no forecast of b̂ removes; holding b̂ would add ½ḃT² = 1.6″
//! per axis on top (computed, not measured: the core has no switch to hold
//! b̂). Before this test only the 30″ inertial bound of
//! `tests/estimator_sim.rs` covered the forecast.
//!
//! `cargo test -p ads-gateway --test estimator_bias_forecast -- --nocapture`
#![allow(clippy::unwrap_used)]

mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::Mode;
use estimator_support::{attitude_error, bias_ramp_maneuver, feed, ARCSEC, T_Q};
use nalgebra::Vector3;

/// Bias slope on every axis (rad/s²).
const BIAS_SLOPE: f64 = 2e-3 * ARCSEC;
const QUIET_S: f64 = 300.0;
const MANEUVER_S: f64 = 40.0;

/// The attitude error (arcsec) at the end of the maneuver (the last
/// inertial-only output), the rate at which b̂ moved over the maneuver
/// (rad/s², from the outputs' bias), and the number of inertial outputs.
fn drift_over_the_maneuver(seed: u64, bias_slope: f64) -> (Vector3<f64>, Vector3<f64>, usize) {
    let (truth, list) = bias_ramp_maneuver(QUIET_S, MANEUVER_S, bias_slope, seed);
    let mut est = Estimator::new(EstimatorConfig::paper()).unwrap();
    let mut last_inertial = None;
    let mut inertial = 0;
    let mut bias_first = None;
    let mut bias_rate = Vector3::zeros();
    for (_, event) in &list {
        feed(&mut est, event);
        while let Some(o) = est.poll_output() {
            let in_maneuver = o.tov > QUIET_S && o.tov <= QUIET_S + MANEUVER_S;
            if o.mode == Mode::InertialOnly && in_maneuver {
                inertial += 1;
                last_inertial = Some(attitude_error(&truth, &o) / ARCSEC);
                let first = *bias_first.get_or_insert((o.tov, o.bias_g));
                // b̂'s rate over the maneuver (rad/s²).
                bias_rate = (o.bias_g - first.1) / (o.tov - first.0).max(T_Q);
            }
        }
    }
    (last_inertial.unwrap(), bias_rate, inertial)
}

#[test]
fn the_forecast_carries_the_bias_along_its_ramp_through_a_maneuver() {
    let hold_term = 0.5 * BIAS_SLOPE * MANEUVER_S * MANEUVER_S / ARCSEC;
    let mut worst = 0.0f64;
    for seed in 1..=3 {
        // The same run without the ramp: what the maneuver itself costs (the
        // rate steps at the leg joins are not smooth), so that the
        // difference is the ramp's part of the drift alone.
        let (drift, bias_rate, inertial) = drift_over_the_maneuver(seed, BIAS_SLOPE);
        let (baseline, _, _) = drift_over_the_maneuver(seed, 0.0);
        let added = drift - baseline;
        let rate_ratio = bias_rate / BIAS_SLOPE;
        println!(
            "seed {seed}: error at the end of the {MANEUVER_S}-s maneuver {drift:.3?} arcsec, \
             without the ramp {baseline:.3?}: the ramp adds {added:.3?} ({inertial} inertial \
             outputs); holding b̂ would add {hold_term:.2} arcsec per axis; b̂ moved at \
             {rate_ratio:.3?} x the true bias slope"
        );
        assert!(inertial as f64 >= 0.9 * MANEUVER_S * 8.0);
        // The forecast carries b̂ along the ramp during the maneuver; with it
        // removed b̂ is held (ratio 0). Found 0.85-1.18 (see below).
        for k in 0..3 {
            assert!(
                (rate_ratio[k] - 1.0).abs() <= 2.0 * FOUND_WORST_SLOPE_ERROR,
                "{rate_ratio:?}"
            );
        }
        worst = worst.max(added.abs().max());
    }
    println!("worst axis {worst:.3} arcsec");
    assert!(worst <= 2.0 * FOUND_WORST_ADDED_DRIFT_ARCSEC, "{worst}");
}

/// Worst per-axis drift the ramp adds at the end of the maneuver, seeds 1–3
/// (found 3.02″, seed 1 y: most of it is the observer's lag behind the ramp
/// at the maneuver start, δb̂·T, which the forecast does not remove).
const FOUND_WORST_ADDED_DRIFT_ARCSEC: f64 = 3.03;
/// Worst |b̂ rate over the maneuver / true slope − 1|, seeds 1–3.
const FOUND_WORST_SLOPE_ERROR: f64 = 0.18;
