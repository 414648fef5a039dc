//! The paper's 20-s bias forecast against ours, on the same data.
//!
//! The paper (§5): "for the IMU drift estimation without astronomical
//! correction the forecast variations performed on the set of estimated
//! vectors ω̂^g and ω̂^a generated in the last sliding window with duration
//! of 20 seconds". Ours fits the straight line to the observer's own b̂ over
//! the last 20 s instead (`estimator::imu::bias_forecast`; the departure is
//! in the departures table of `estimator`).
//!
//! The paper's version, as the data allow it: ω̂^a between consecutive
//! star-tracker attitudes (1 s apart: the rotation vector of Λ_j⁻¹Λ_{j+1}
//! over 1 s), ω̂^g the compensated IMU increments over the same second (the
//! increments at the ends weighted by their overlap), a bias sample
//! b_l = ω̂^g_l − ω̂^a_l per second, and the least-squares line through the
//! last 20 of them (the same fit as ours) extrapolated over the maneuver.
//!
//! The scenario of `tests/estimator_bias_forecast.rs`: the paper's sensors
//! with a perfect calibration, a gyro bias ramping at 2e-3″/s² on every
//! axis, 300 s astro-corrected at 0.05 deg/s, then 40 s at 1.5 deg/s. What
//! is compared is the attitude drift each forecast's bias error makes over
//! the maneuver, ∫(b̂ − b) dt at the maneuver's outputs.
//!
//! `cargo test -p ads-gateway --test bias_forecast_paper -- --nocapture`
#![allow(clippy::unwrap_used)]

mod estimator_support;

use ads_gateway::estimator::attitude::rotation::rotation_vector_from_quaternion;
use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::imu::bias_forecast::{BiasForecaster, BiasLine};
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::Mode;
use estimator_support::{bias_ramp_maneuver, feed, Event, Sensors, ARCSEC, T_Q};
use nalgebra::Vector3;

const BIAS_SLOPE: f64 = 2e-3 * ARCSEC;
const QUIET_S: f64 = 300.0;
const MANEUVER_S: f64 = 40.0;
const WINDOW_S: f64 = 20.0;
/// The output period T_p (s).
const T_P: f64 = 1.0 / 8.0;

fn true_bias(t: f64) -> Vector3<f64> {
    Sensors::default().bias_body + Vector3::repeat(BIAS_SLOPE * t)
}

/// The IMU increment over [from, to]: each sample's increment (over
/// [tov − T_Q, tov]) weighted by its overlap with the interval.
fn increment_over(list: &[(f64, Event)], from: f64, to: f64) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    for (_, event) in list {
        if let Event::Imu(s) = event {
            let overlap = (s.tov.min(to) - (s.tov - T_Q).max(from)).max(0.0);
            sum += s.dtheta_g * (overlap / T_Q);
        }
    }
    sum
}

/// The paper's forecast: the line through b_l = ω̂^g_l − ω̂^a_l, one per
/// pair of consecutive star-tracker measurements inside the last 20 s.
fn paper_forecast(list: &[(f64, Event)]) -> BiasLine {
    let stars: Vec<_> = list
        .iter()
        .filter_map(|(_, e)| match e {
            Event::Star(m) if m.tov >= QUIET_S - WINDOW_S && m.tov <= QUIET_S => Some(*m),
            _ => None,
        })
        .collect();
    let mut forecaster = BiasForecaster::new(WINDOW_S, 1.0).unwrap();
    for pair in stars.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let dt = b.tov - a.tov;
        let omega_a = rotation_vector_from_quaternion(
            &(a.q_inertial_to_sensor.inverse() * b.q_inertial_to_sensor),
        ) / dt;
        let omega_g = increment_over(list, a.tov, b.tov) / dt;
        forecaster
            .push(0.5 * (a.tov + b.tov), omega_g - omega_a)
            .unwrap();
    }
    forecaster.fit().unwrap()
}

/// (drift of ours, drift of the paper's) over the maneuver (arcsec, per
/// axis): ∫(b̂ − b) dt at each inertial-only output of the maneuver.
fn drifts(seed: u64) -> (Vector3<f64>, Vector3<f64>, usize) {
    let (_, list) = bias_ramp_maneuver(QUIET_S, MANEUVER_S, BIAS_SLOPE, seed);
    let paper = paper_forecast(&list);
    let mut est = Estimator::new(EstimatorConfig::paper()).unwrap();
    let (mut ours, mut theirs, mut outputs) = (Vector3::zeros(), Vector3::zeros(), 0);
    for (_, event) in &list {
        feed(&mut est, event);
        while let Some(o) = est.poll_output() {
            let in_maneuver = o.tov > QUIET_S && o.tov <= QUIET_S + MANEUVER_S;
            if o.mode == Mode::InertialOnly && in_maneuver {
                let b = true_bias(o.tov);
                ours += (o.bias_g - b) * T_P;
                theirs += (paper.at(o.tov) - b) * T_P;
                outputs += 1;
            }
        }
    }
    (ours / ARCSEC, theirs / ARCSEC, outputs)
}

#[test]
fn our_forecast_of_b_hat_drifts_less_than_the_papers_rate_difference_forecast() {
    let (mut worst_ours, mut worst_paper) = (0.0f64, 0.0f64);
    for seed in 1..=3 {
        let (ours, paper, outputs) = drifts(seed);
        println!(
            "seed {seed}: drift from the bias error over the {MANEUVER_S}-s maneuver \
             ({outputs} outputs): ours {ours:.2?}″, the paper's ω̂^g − ω̂^a forecast {paper:.2?}″"
        );
        assert!(outputs as f64 >= 0.9 * MANEUVER_S / T_P);
        worst_ours = worst_ours.max(ours.abs().max());
        worst_paper = worst_paper.max(paper.abs().max());
    }
    println!("worst axis: ours {worst_ours:.2}″, the paper's {worst_paper:.2}″");
    assert!(worst_ours <= 2.0 * FOUND_WORST_OURS_ARCSEC, "{worst_ours}");
    let paper_band = FOUND_WORST_PAPER_ARCSEC / 2.0..=2.0 * FOUND_WORST_PAPER_ARCSEC;
    assert!(paper_band.contains(&worst_paper), "{worst_paper}");
    // Found 5.8x: the 1-s star-tracker rate differences carry 0.47″/s of
    // noise each (0.33″ per attitude), which 20 samples cannot average down
    // to what the observer's filtered b̂ holds.
    assert!(
        worst_paper > 2.0 * worst_ours,
        "{worst_paper} vs {worst_ours}"
    );
}

/// Worst per-axis drift from our forecast's bias error, seeds 1–3 (found
/// 2.50″, seed 1 y; 1.22–2.50″ over the nine axes).
const FOUND_WORST_OURS_ARCSEC: f64 = 2.50;
/// The same for the paper's version (found 14.52″, seed 1 x; 0.28–14.52″).
const FOUND_WORST_PAPER_ARCSEC: f64 = 14.52;
