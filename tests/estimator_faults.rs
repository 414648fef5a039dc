//! Injected faults against the estimator core: star-tracker outliers (one
//! after a slew, a steady fraction), vehicle clock steps, a 5-s IMU outage
//! in a scan (re-convergence after the restart), and what the outputs'
//! health says about them. Inputs are synthesised with `estimator_support`.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod estimator_support;

use ads_gateway::estimator::attitude::rotation::quaternion_from_rotation_vector;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{AttitudeOutput, HealthFlags, Mode};
use estimator_support::*;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// 60 s of slow scanning, a 30-s slew at 3 deg/s, then slow scanning again
/// (400 s in all); uncalibrated scale error 0.5 % and misalignment, so the
/// slew leaves a real attitude error the observer must remove.
fn slew_scenario() -> (Legs, Sensors) {
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
    let legs = Legs::new(
        q0,
        &[
            (60.0, Vector3::new(0.05, 0.02, -0.03) * DEG),
            (30.0, Vector3::new(1.2, -2.4, 1.2) * DEG),
            (310.0, Vector3::new(-0.02, 0.05, 0.03) * DEG),
        ],
    );
    let sensors = Sensors {
        scale_error: 0.005,
        misalignment: Vector3::new(20.0, -15.0, 10.0) * ARCSEC,
        ..Sensors::default()
    };
    (legs, sensors)
}

/// Rotate the star-tracker measurement whose time of validity is the first
/// at or after `t` by `angle` about a fixed body axis.
fn corrupt_star_at(events: &mut [(f64, Event)], t: f64, angle: f64) -> f64 {
    let (_, event) = events
        .iter_mut()
        .find(|(_, e)| matches!(e, Event::Star(m) if m.tov >= t))
        .unwrap();
    let Event::Star(m) = event else {
        unreachable!()
    };
    let axis = Vector3::new(0.6, -0.64, 0.48);
    m.q_inertial_to_sensor *= quaternion_from_rotation_vector(&(axis * angle));
    m.tov
}

fn rms_and_bad_healthy(truth: &Legs, outputs: &[AttitudeOutput], from: f64) -> (f64, usize, usize) {
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut bad_healthy = 0usize;
    for o in outputs.iter().filter(|o| o.tov >= from) {
        let e = attitude_error(truth, o).norm() / ARCSEC;
        sum += e * e;
        n += 1;
        let healthy =
            o.mode == Mode::AstroCorrected && !o.health.contains(HealthFlags::ESTIMATE_UNCONVERGED);
        if healthy && e > 20.0 {
            bad_healthy += 1;
        }
    }
    ((sum / n as f64).sqrt(), n, bad_healthy)
}

/// The clean slew scenario's attitude RMS from 120 s or 180 s: today
/// 0.144″ and 0.145″ (`cargo test -p ads-gateway --test estimator_faults -- --nocapture`).
const CLEAN_SLEW_RMS_ARCSEC: f64 = 0.3;

fn estimator() -> Estimator {
    Estimator::new(EstimatorConfig::paper()).unwrap()
}

#[test]
fn one_outlier_after_a_slew_does_not_corrupt_the_rest_of_the_run() {
    let (legs, sensors) = slew_scenario();
    let clean_events = events(&legs, &sensors, 400.0, 3);
    let mut clean = estimator();
    let clean_outputs = run(&mut clean, &clean_events);
    let (clean_rms, _, _) = rms_and_bad_healthy(&legs, &clean_outputs, 120.0);

    let mut faulty_events = clean_events.clone();
    let t_outlier = corrupt_star_at(&mut faulty_events, 90.0, 30.0 * ARCSEC);
    let mut est = estimator();
    let outputs = run(&mut est, &faulty_events);
    let (rms, n, bad_healthy) = rms_and_bad_healthy(&legs, &outputs, 120.0);
    let stats = est.stats();
    println!(
        "outlier at {t_outlier:.3} s: RMS after 120 s {rms:.3}″ over {n} outputs (clean {clean_rms:.3}″), \
         {bad_healthy} healthy outputs > 20″ off; {stats:#?}"
    );
    // today: 0.146″ (clean 0.144″) (`cargo test -p ads-gateway --test estimator_faults --
    // --nocapture`).
    assert!(clean_rms < CLEAN_SLEW_RMS_ARCSEC, "clean {clean_rms}″");
    assert!(rms < 2.0 * clean_rms, "RMS {rms}″ vs clean {clean_rms}″");
    assert_eq!(bad_healthy, 0);
}

#[test]
fn ten_percent_outliers_are_rejected() {
    let (legs, sensors) = slew_scenario();
    let mut events = events(&legs, &sensors, 400.0, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut corrupted = 0;
    for (_, e) in events.iter_mut() {
        if let Event::Star(m) = e {
            if rng.random::<f64>() < 0.1 {
                let axis = gaussian3(&mut rng).normalize();
                m.q_inertial_to_sensor *= quaternion_from_rotation_vector(&(axis * 30.0 * ARCSEC));
                corrupted += 1;
            }
        }
    }
    let mut est = estimator();
    let outputs = run(&mut est, &events);
    let (rms, n, bad_healthy) = rms_and_bad_healthy(&legs, &outputs, 120.0);
    let stats = est.stats();
    println!(
        "{corrupted} outliers: RMS after 120 s {rms:.3}″ over {n} outputs, {bad_healthy} healthy > 20″; {stats:#?}"
    );
    // today: 0.148″, 46 gate rejections for 50 outliers (the others fell
    // in the slew, where nothing is fused, or before the first fix)
    // (`cargo test -p ads-gateway --test estimator_faults -- --nocapture`).
    assert!(rms < 0.3, "RMS {rms}″");
    assert!(stats.star_outliers_rejected >= 40);
    assert_eq!(bad_healthy, 0);
}

#[test]
fn outliers_are_kept_out_of_the_calibration() {
    let truth = calibration_legs();
    let sensors = Sensors {
        scale_error: 0.005,
        misalignment: Vector3::new(20.0, -15.0, 30.0) * ARCSEC,
        ..Sensors::default()
    };
    let mut events = events(&truth, &sensors, 760.0, 31);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for (_, e) in events.iter_mut() {
        if let Event::Star(m) = e {
            if rng.random::<f64>() < 0.1 {
                let axis = gaussian3(&mut rng).normalize();
                m.q_inertial_to_sensor *= quaternion_from_rotation_vector(&(axis * 30.0 * ARCSEC));
            }
        }
    }
    let mut est = estimator();
    let mut calibrations = Vec::new();
    for (_, event) in &events {
        feed(&mut est, event);
        while est.poll_output().is_some() {}
        if let Some(c) = est.poll_calibration() {
            calibrations.push(c);
        }
    }
    let first = calibrations.first().copied().unwrap();
    let alignment_error = (Vector3::from(first.misalignment) - sensors.misalignment) / ARCSEC;
    let scale_error_pct = (first.scale_error - sensors.scale_error) * 100.0;
    println!(
        "with 10 % outliers: first calibration at {:.0} s, alignment error {alignment_error:.3?}″, \
         scale error {scale_error_pct:.5} %; {} outliers rejected",
        first.accepted_at,
        est.stats().star_outliers_rejected
    );
    // today: (0.205, 0.067, 0.451)″, scale −0.00007 %, first calibration at
    // 180 s as with clean data; 88 outliers rejected (`cargo test -p ads-gateway --test
    // estimator_faults -- --nocapture`).
    assert!(
        alignment_error.iter().all(|e| e.abs() <= 0.9),
        "{alignment_error:?}"
    );
    assert!(scale_error_pct.abs() <= 0.00015, "{scale_error_pct}");
}

/// The events with every time of validity from `at` (true time) on moved
/// by `step` (a vehicle clock step: IMU and star tracker together).
fn clock_stepped(events: &[(f64, Event)], at: f64, step: f64) -> Vec<(f64, Event)> {
    events
        .iter()
        .map(|(arrival, e)| {
            let mut e = *e;
            match &mut e {
                Event::Imu(s) if s.tov >= at => s.tov += step,
                Event::Star(m) if m.tov >= at => m.tov += step,
                _ => {}
            }
            (*arrival, e)
        })
        .collect()
}

/// Outputs back on the true time base: those after the jump of their time
/// of validity by ≈ `step` are moved back by it.
fn unstepped(outputs: &[AttitudeOutput], step: f64) -> Vec<AttitudeOutput> {
    let mut stepped = false;
    let mut previous = f64::NEG_INFINITY;
    outputs
        .iter()
        .map(|o| {
            if !stepped && (o.tov - previous - step).abs() < 0.5 * step.abs() {
                stepped = true;
            }
            previous = o.tov;
            AttitudeOutput {
                tov: if stepped { o.tov - step } else { o.tov },
                ..*o
            }
        })
        .collect()
}

/// A vehicle clock step at 150 s (after the slew, bias converged): counted,
/// the chain re-initialised from the first star on the new time base, the
/// error 30 s after the step within 2× the clean run's, no output flagged
/// healthy while more than 20″ off.
fn clock_step_ends_well(step: f64) -> (f64, f64, usize) {
    let (legs, sensors) = slew_scenario();
    let clean_events = events(&legs, &sensors, 400.0, 3);
    let mut clean = estimator();
    let clean_outputs = run(&mut clean, &clean_events);
    let (clean_rms, _, _) = rms_and_bad_healthy(&legs, &clean_outputs, 180.0);
    let mut est = estimator();
    let outputs = unstepped(
        &run(&mut est, &clock_stepped(&clean_events, 150.0, step)),
        step,
    );
    let (rms, n, _) = rms_and_bad_healthy(&legs, &outputs, 180.0);
    let (_, _, bad_healthy) = rms_and_bad_healthy(&legs, &outputs, 0.0);
    let stats = est.stats();
    println!(
        "clock step {step:+} s at 150 s: RMS from 180 s {rms:.3}″ over {n} outputs (clean {clean_rms:.3}″), \
         {bad_healthy} healthy > 20″; {stats:#?}"
    );
    assert_eq!(stats.clock_steps, 1);
    assert_eq!(stats.star_initialisations, 2);
    assert!(clean_rms < CLEAN_SLEW_RMS_ARCSEC, "clean {clean_rms}″");
    // Outputs from 180 s to 400 s, one per T_p = 0.125 s: 1760 at most.
    assert!(n >= 215 * 8, "{n} outputs from 180 s");
    (rms, clean_rms, bad_healthy)
}

#[test]
fn a_vehicle_clock_step_back_reinitialises_and_reconverges_within_30_s() {
    let (rms, clean_rms, bad_healthy) = clock_step_ends_well(-60.0);
    // today: 0.152″ from 30 s after the step (clean 0.145″) (`cargo test
    // -p ads-gateway --test estimator_faults clock_step -- --nocapture`).
    assert!(rms < 2.0 * clean_rms, "RMS {rms}″ vs clean {clean_rms}″");
    assert_eq!(bad_healthy, 0);
}

#[test]
fn a_vehicle_clock_step_forward_reinitialises_and_reconverges_within_30_s() {
    let (rms, clean_rms, bad_healthy) = clock_step_ends_well(60.0);
    // today: 0.152″ from 30 s after the step (clean 0.145″) (`cargo test
    // -p ads-gateway --test estimator_faults clock_step -- --nocapture`).
    assert!(rms < 2.0 * clean_rms, "RMS {rms}″ vs clean {clean_rms}″");
    assert_eq!(bad_healthy, 0);
}

/// 200 s of scanning at 0.85 deg/s (under the 1 deg/s maneuver threshold,
/// so the star tracker corrects throughout), no calibration error: the
/// error after an IMU outage is the restart's alone.
fn scan_scenario() -> (Legs, Sensors) {
    let q0 = UnitQuaternion::from_euler_angles(-0.4, 0.25, 0.7);
    let legs = Legs::new(q0, &[(200.0, Vector3::new(0.75, 0.0, 0.4) * DEG)]);
    (legs, Sensors::default())
}

/// The events without the IMU samples (and, with `stars_too`, without the
/// star-tracker measurements: a bus silence) valid in [from, to).
fn without_imu(events: &[(f64, Event)], from: f64, to: f64, stars_too: bool) -> Vec<(f64, Event)> {
    events
        .iter()
        .filter(|(_, e)| match e {
            Event::Imu(s) => !(from..to).contains(&s.tov),
            Event::Star(m) => !(stars_too && (from..to).contains(&m.tov)),
        })
        .copied()
        .collect()
}

/// Seconds from `end` until the error is under `bar` (″) for good (up to
/// the last output), and the worst error after `end`.
fn reconvergence(truth: &Legs, outputs: &[AttitudeOutput], end: f64, bar: f64) -> (f64, f64) {
    let after: Vec<(f64, f64)> = outputs
        .iter()
        .filter(|o| o.tov >= end)
        .map(|o| (o.tov, attitude_error(truth, o).norm() / ARCSEC))
        .collect();
    let worst = after.iter().map(|a| a.1).fold(0.0, f64::max);
    let back = after
        .iter()
        .rposition(|a| a.1 > bar)
        .map_or(after[0].0, |i| after[(i + 1).min(after.len() - 1)].0);
    (back - end, worst)
}

/// A 5-s IMU outage in a scan (100 s to 105 s): the chain restarts, keeps
/// b̂ (its covariance aged over the gap) and the calibration, and is
/// re-initialised from the first fix after it; the error is back under 2×
/// the clean run's RMS (over the same 60 s) within `bound_s`.
fn imu_outage_reconverges(config: EstimatorConfig, stars_too: bool, bound_s: f64) {
    let (legs, sensors) = scan_scenario();
    let clean_events = events(&legs, &sensors, 170.0, 23);
    let mut clean = Estimator::new(config.clone()).unwrap();
    let clean_outputs = run(&mut clean, &clean_events);
    let clean_rms = attitude_rms_arcsec(&legs, &clean_outputs, 105.0, 165.0).norm();
    let mut est = Estimator::new(config).unwrap();
    let outputs = run(
        &mut est,
        &without_imu(&clean_events, 100.0, 105.0, stars_too),
    );
    let stats = est.stats();
    assert_eq!(stats.imu_restarts, 1);
    assert_eq!(stats.star_initialisations, 2);
    let outputs: Vec<AttitudeOutput> = outputs.into_iter().filter(|o| o.tov < 165.0).collect();
    let (seconds, worst) = reconvergence(&legs, &outputs, 105.0, 2.0 * clean_rms);
    println!(
        "5-s IMU outage (stars too: {stars_too}): back under 2 × {clean_rms:.3}″ after {seconds:.2} s, \
         worst {worst:.3}″ after the outage"
    );
    assert!(seconds <= bound_s, "{seconds} s (bound {bound_s} s)");
}

// The bound is issue 9's 10-s bar, within 2× of the figures achieved.

#[test]
fn a_5_s_imu_outage_in_a_scan_reconverges_within_10_s() {
    // Achieved: 5.50 s to under 2 × 0.150″, worst 0.391″ after the outage.
    imu_outage_reconverges(EstimatorConfig::paper(), false, 10.0);
}

#[test]
fn a_5_s_bus_silence_in_a_scan_reconverges_within_10_s() {
    // Achieved: 5.50 s to under 2 × 0.150″, worst 0.391″ (the fixes lost
    // with the IMU would have been refused as stale anyway).
    imu_outage_reconverges(EstimatorConfig::paper(), true, 10.0);
}

#[test]
fn a_5_s_imu_outage_in_a_scan_reconverges_within_10_s_with_the_mekf() {
    let config = EstimatorConfig {
        kind: ads_gateway::estimator::config::EstimatorKind::Mekf,
        ..EstimatorConfig::paper()
    };
    // Achieved: 5.38 s to under 2 × 0.159″, worst 0.384″.
    imu_outage_reconverges(config, false, 10.0);
}
