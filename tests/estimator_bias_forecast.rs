//! The 20-s bias forecast (paper §3 end: during a maneuver "estimation of the
//! SMR angular position continues using the forecast of the b̂ variation")
//! measured by what it is for: the attitude drift over an inertial-only
//! maneuver while the gyro bias drifts.
//!
//! Exact truth (`tests/estimator_support`): the paper's sensors with a
//! perfect calibration (so no scale or misalignment error turns into drift
//! at 1.5 deg/s), a gyro bias ramping at ḃ = 2e-3″/s² on every axis, 300 s
//! astro-corrected at 0.05 deg/s, then 40 s at 1.5 deg/s (star-tracker
//! correction refused, b̂ follows the forecast), then quiet again. Holding
//! b̂ at its value at the maneuver start would add ½ḃT² = 1.6″ of drift per
//! axis over T = 40 s on top of whatever the bias lag costs; the forecast's
//! straight line removes that term. The test fails if the forecast is
//! removed (b̂ held), which today only the 30″ inertial bound of
//! `tests/estimator_sim.rs` would notice.
//!
//! `cargo test -p ads-gateway --test estimator_bias_forecast -- --nocapture`
#![allow(clippy::unwrap_used)]

mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::Mode;
use estimator_support::{attitude_error, events, feed, Event, Legs, Sensors, ARCSEC, T_Q};
use nalgebra::{UnitQuaternion, Vector3};

/// Bias slope on every axis (rad/s²).
const BIAS_SLOPE: f64 = 2e-3 * ARCSEC;
const QUIET_S: f64 = 300.0;
const MANEUVER_S: f64 = 40.0;

/// The attitude error (arcsec) at the end of the maneuver (the last
/// inertial-only output), the rate at which b̂ moved over the maneuver
/// (rad/s², from the outputs' bias), and the number of inertial outputs.
fn drift_over_the_maneuver(seed: u64, bias_slope: f64) -> (Vector3<f64>, Vector3<f64>, usize) {
    let quiet = Vector3::new(0.0, 0.05f64.to_radians(), 0.0);
    let fast = Vector3::new(1.5f64.to_radians(), 0.0, 0.0);
    let truth = Legs::new(
        UnitQuaternion::from_euler_angles(0.2, -0.4, 1.1),
        &[(QUIET_S, quiet), (MANEUVER_S, fast), (100.0, quiet)],
    );
    let sensors = Sensors::default();
    let mut list = events(&truth, &sensors, QUIET_S + MANEUVER_S + 60.0, seed);
    // The ramp: ∫ ḃ t dt over each increment, (1 + m)S^Δ = I here.
    for (_, event) in list.iter_mut() {
        if let Event::Imu(sample) = event {
            let t_mid = sample.tov - 0.5 * T_Q;
            sample.dtheta_g += Vector3::repeat(bias_slope * t_mid * T_Q);
        }
    }
    let mut est = Estimator::new(EstimatorConfig::default()).unwrap();
    let mut last_inertial = None;
    let mut inertial = 0;
    let mut bias_first = None;
    let mut bias_last = Vector3::zeros();
    for (_, event) in &list {
        feed(&mut est, event);
        while let Some(o) = est.poll_output() {
            let in_maneuver = o.tov > QUIET_S && o.tov <= QUIET_S + MANEUVER_S;
            if o.mode == Mode::InertialOnly && in_maneuver {
                inertial += 1;
                last_inertial = Some(attitude_error(&truth, &o) / ARCSEC);
                let first = *bias_first.get_or_insert((o.tov, o.bias_g));
                // b̂'s rate over the maneuver (rad/s²).
                bias_last = (o.bias_g - first.1) / (o.tov - first.0).max(T_Q);
            }
        }
    }
    (last_inertial.unwrap(), bias_last, inertial)
}

#[test]
fn the_forecast_removes_the_bias_ramp_from_the_maneuver_drift() {
    let hold_term = 0.5 * BIAS_SLOPE * MANEUVER_S * MANEUVER_S / ARCSEC;
    let mut worst = 0.0f64;
    for seed in 1..=3 {
        // The same run without the ramp: what the maneuver itself costs (the
        // rate steps at the leg joins are not smooth), so that the
        // difference is the ramp's part of the drift alone.
        let (drift, bias_rate, inertial) = drift_over_the_maneuver(seed, BIAS_SLOPE);
        let (baseline, _, _) = drift_over_the_maneuver(seed, 0.0);
        let rate_ratio = bias_rate / BIAS_SLOPE;
        let added = drift - baseline;
        println!(
            "seed {seed}: error at the end of the {MANEUVER_S}-s maneuver {drift:.3?} arcsec, \
             without the ramp {baseline:.3?}: the ramp adds {added:.3?} ({inertial} inertial \
             outputs); holding b̂ would add {hold_term:.2} arcsec per axis; b̂ moved at \
             {rate_ratio:.3?} x the true bias slope"
        );
        // The forecast carries b̂ along the ramp during the maneuver; with it
        // removed b̂ is held (ratio 0). Found 0.98-1.0 (see below).
        for k in 0..3 {
            assert!(
                (rate_ratio[k] - 1.0).abs() <= 2.0 * FOUND_WORST_SLOPE_ERROR,
                "{rate_ratio:?}"
            );
        }
        assert!(inertial as f64 >= 0.9 * MANEUVER_S * 8.0);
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
const FOUND_WORST_SLOPE_ERROR: f64 = 0.1;
