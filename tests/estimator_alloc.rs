//! No heap allocation per IMU sample in steady state: a counting global
//! allocator wraps the system one, the estimator is warmed up (initialised,
//! converged, output filter full, calibration pairs accumulating), and then
//! 150 s of sensor data — 19200 IMU samples, 150 star-tracker measurements,
//! 1200 outputs polled, calibration pairs and a solved, accepted and applied
//! calibration — must not
//! allocate at all.
//!
//! The counting allocator is `tests/counting_allocator/`.
#![allow(clippy::unwrap_used)]

mod estimator_support;

mod counting_allocator;
use counting_allocator::{ALLOCATIONS, COUNTING};

use ads_gateway::estimator::config::{CalibrationMethod, EstimatorConfig};
use ads_gateway::estimator::machine::Estimator;
use estimator_support::*;
use nalgebra::Vector3;
use std::sync::atomic::Ordering;

#[test]
fn no_allocation_per_imu_sample_in_steady_state() {
    // Both calibration methods: the paper's rate pairs and the filter.
    for method in [CalibrationMethod::Quest, CalibrationMethod::Filter] {
        no_allocation_with(method);
    }
}

fn no_allocation_with(method: CalibrationMethod) {
    // A quiet hold (the calibration freezes its bias), then scanning legs in
    // varied directions (rate pairs, solve attempts every 10 s).
    // (The first 400 s of the calibration scenario.)
    let truth = calibration_legs();
    let sensors = Sensors {
        scale_error: 0.005,
        misalignment: Vector3::new(20.0, -15.0, 30.0) * ARCSEC,
        ..Sensors::default()
    };
    let all = events(&truth, &sensors, 400.0, 11);
    let split = all.partition_point(|(arrival, _)| *arrival < 250.0);
    let (warm_up, measured) = all.split_at(split);

    let mut config = EstimatorConfig::paper();
    config.calibration.method = method;
    let mut est = Estimator::new(config).unwrap();
    for (_, event) in warm_up {
        feed(&mut est, event);
        while est.poll_output().is_some() {}
    }
    let before = *est.stats();

    // The counter works: one deliberate allocation is seen.
    COUNTING.store(true, Ordering::SeqCst);
    std::hint::black_box(vec![0u8; 16]);
    COUNTING.store(false, Ordering::SeqCst);
    assert_eq!(ALLOCATIONS.swap(0, Ordering::SeqCst), 1);

    COUNTING.store(true, Ordering::SeqCst);
    let mut outputs = 0u64;
    for (_, event) in measured {
        feed(&mut est, event);
        while est.poll_output().is_some() {
            outputs += 1;
        }
    }
    COUNTING.store(false, Ordering::SeqCst);
    let allocations = ALLOCATIONS.load(Ordering::SeqCst);

    let after = *est.stats();
    let samples = after.imu_samples - before.imu_samples;
    let fused = after.star_fused - before.star_fused;
    let pairs = after.calibration_pairs - before.calibration_pairs;
    let attempts = after.calibrations_accepted + after.calibrations_rejected
        - before.calibrations_accepted
        - before.calibrations_rejected;
    println!(
        "{method:?}: {samples} IMU samples, {fused} star-tracker updates, {outputs} outputs, {pairs} calibration pairs, \
         {attempts} calibration attempts ({} accepted): {allocations} allocations",
        after.calibrations_accepted - before.calibrations_accepted
    );
    assert!(samples >= 19000);
    assert!(fused >= 140);
    assert!(outputs >= 1190);
    // The filter method forms no pairs.
    assert!(method == CalibrationMethod::Filter || pairs >= 10);
    assert!(attempts >= 1);
    assert_eq!(allocations, 0);
}
