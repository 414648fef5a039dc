//! Attitude drift under coning: the core's integration (two-pass spline,
//! exact kinematics of the spline rate) with and without the coning
//! correction of `estimator::imu::coning`, against the classical 3-sample
//! rotation-vector algorithm (Miller 1983) run on the same increments.
//!
//! The increments come from the simulator's closed-form coning truth with a
//! perfect IMU (`sim/scenarios/coning*.toml`), so every arcsecond of error is
//! the integration's. Each chain starts from the true attitude at the first
//! interval and runs to the end of the 300-s scenario without any star
//! tracker; the figure is the final error about the cone axis (z).
#![allow(clippy::unwrap_used)]

use ads_gateway::estimator::attitude::mrp_kinematics::mrp_rate;
use ads_gateway::estimator::attitude::rotation::{
    quaternion_from_mrp, quaternion_from_rotation_vector, rotation_vector_from_quaternion,
};
use ads_gateway::estimator::imu::two_pass_filter::{QuinticSegment, TwoPassFilter};
use ads_gateway::units::ARCSEC;
use ads_sim::scenario::ScenarioFile;
use ads_sim::simulation::Simulation;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;

struct Drift {
    /// Final attitude error of each chain (arcsec, body frame).
    spline: Vector3<f64>,
    spline_corrected: Vector3<f64>,
    three_sample: Vector3<f64>,
    seconds: f64,
}

fn simulation(name: &str) -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("sim/scenarios")
        .join(name);
    Simulation::new(ScenarioFile::load(&path).unwrap()).unwrap()
}

/// The rotation over one spline segment: RK4 of the MRP kinematics from 0
/// at steps of T_q/4 (the cone period is 12.8 T_q at 10 Hz).
fn segment_rotation(spline: &QuinticSegment) -> UnitQuaternion<f64> {
    let steps = 32;
    let h = spline.duration / steps as f64;
    let mut sigma = Vector3::zeros();
    for k in 0..steps {
        let t = k as f64 * h;
        let f = |t: f64, s: &Vector3<f64>| mrp_rate(s, &spline.rate(t));
        let k1 = f(t, &sigma);
        let k2 = f(t + h / 2.0, &(sigma + k1 * (h / 2.0)));
        let k3 = f(t + h / 2.0, &(sigma + k2 * (h / 2.0)));
        let k4 = f(t + h, &(sigma + k3 * h));
        sigma += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    quaternion_from_mrp(&sigma)
}

/// Miller's 3-sample rotation vector of three successive increments.
fn three_sample_rotation(a: &[Vector3<f64>]) -> UnitQuaternion<f64> {
    let phi = a[0]
        + a[1]
        + a[2]
        + a[0].cross(&a[2]) * (33.0 / 80.0)
        + a[1].cross(&(a[2] - a[0])) * (57.0 / 80.0);
    quaternion_from_rotation_vector(&phi)
}

fn error_arcsec(truth: &UnitQuaternion<f64>, estimate: &UnitQuaternion<f64>) -> Vector3<f64> {
    rotation_vector_from_quaternion(&(truth.inverse() * estimate)) / ARCSEC
}

fn drift_of(name: &str) -> Drift {
    let sim = simulation(name);
    let t_q = sim.imu.period;
    let count = sim.imu_sample_count();
    let increments: Vec<Vector3<f64>> = (1..=count)
        .map(|n| sim.imu.exact_increment(&sim.trajectory, &sim.bias, n))
        .collect();
    let truth = |seq: u64| sim.truth(seq as f64 * t_q).q_inertial_to_body;

    // The spline chains, with and without the correction, over the whole
    // segments: from the first segment's start to the last one's end.
    let mut filter = TwoPassFilter::new(4, t_q).unwrap();
    let segments: Vec<_> = increments
        .iter()
        .zip(1u64..)
        .filter_map(|(increment, seq)| filter.push(seq, *increment).unwrap())
        .collect();
    let start_seq = segments[0].start_seq;
    let end_seq = segments[segments.len() - 1].start_seq + filter.samples_per_segment();
    let (mut plain, mut corrected) = (truth(start_seq), truth(start_seq));
    for segment in &segments {
        let dq = segment_rotation(&segment.spline);
        plain *= dq;
        corrected *= dq * quaternion_from_rotation_vector(&segment.coning_correction);
    }

    // Miller's chain over the same span of samples.
    let mut q = truth(start_seq);
    let span = &increments[start_seq as usize..end_seq as usize];
    for group in span.chunks_exact(3) {
        q *= three_sample_rotation(group);
    }
    let miller_end = start_seq + 3 * (span.len() as u64 / 3);
    let drift = Drift {
        spline: error_arcsec(&truth(end_seq), &plain),
        spline_corrected: error_arcsec(&truth(end_seq), &corrected),
        three_sample: error_arcsec(&truth(miller_end), &q),
        seconds: (end_seq - start_seq) as f64 * t_q,
    };
    eprintln!(
        "{name}, {:.1} s: spline {:.4?}, spline + correction {:.4?}, 3-sample {:.4?} arcsec",
        drift.seconds, drift.spline, drift.spline_corrected, drift.three_sample
    );
    drift
}

#[test]
fn high_frequency_coning_is_carried_by_the_correction() {
    let d = drift_of("coning-10hz.toml");
    // today (`cargo test -p ads-gateway --test coning_drift --
    // --nocapture`): spline alone −8.52″ about z in 300 s (it keeps ~86 % of
    // the −0.197″/s rectified rate; the rest is lost in the cubic fit),
    // with the correction −0.154″, Miller's 3-sample 0.074″.
    assert!(d.spline.z < -6.0, "{:?}", d.spline);
    assert!(d.spline_corrected.z.abs() < 0.3, "{:?}", d.spline_corrected);
    assert!(d.three_sample.z.abs() < 0.15, "{:?}", d.three_sample);
    // The y error (−3.22″ in both spline chains) is the cubic fit's offset
    // from the raw path at the last window centre: bounded, not a drift.
    assert!((d.spline_corrected.y - d.spline.y).abs() < 0.01);
}

#[test]
fn slow_coning_needs_no_correction() {
    let d = drift_of("coning.toml");
    // today: spline 0.0041″, with the correction −0.0005″, 3-sample
    // 0.0003″ about z in 300 s: at 1 Hz the spline follows the cone (`cargo test -p ads-gateway
    // --test coning_drift -- --nocapture`).
    assert!(d.spline.z.abs() < 0.008, "{:?}", d.spline);
    assert!(
        d.spline_corrected.z.abs() < 0.001,
        "{:?}",
        d.spline_corrected
    );
    assert!(d.three_sample.z.abs() < 0.0006, "{:?}", d.three_sample);
}
