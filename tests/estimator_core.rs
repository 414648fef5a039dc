//! Unit-level tests of the whole estimator core against a small exact truth
//! (constant or slowly turning rate, exact increments, the paper's noise).
#![allow(clippy::unwrap_used, clippy::float_cmp)]

mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::machine::Estimator;
use ads_gateway::estimator::types::{AttitudeOutput, Calibration, HealthFlags, Mode};
use estimator_support::*;
use nalgebra::Vector3;

fn estimator() -> Estimator {
    Estimator::new(EstimatorConfig::paper()).unwrap()
}

/// An estimator that has been given the true (here: perfect) calibration.
fn calibrated_estimator(sensors: &Sensors) -> Estimator {
    calibrated_estimator_with(EstimatorConfig::paper(), sensors)
}

/// The same with `config`.
fn calibrated_estimator_with(config: EstimatorConfig, sensors: &Sensors) -> Estimator {
    let mut est = Estimator::new(config).unwrap();
    est.apply_calibration(Calibration {
        misalignment: sensors.misalignment.into(),
        scale_error: sensors.scale_error,
        accepted_at: 0.0,
        count: 1,
        ..Calibration::default()
    });
    est
}

/// Steady-state attitude RMS per axis over the single-axis prior σ: today
/// (1.147, 0.973, 1.014) (`cargo test -p ads-gateway --test estimator_core
/// -- --nocapture`); the bound is the prior σ with room for the finite
/// sample of 2400 outputs, 1.13× the worst axis.
const STEADY_ATTITUDE_OVER_PRIOR: f64 = 1.3;
/// Steady-state bias RMS (″/s): today 0.00524 worst axis (x) (`cargo test -p ads-gateway --test
/// estimator_core -- --nocapture`).
const STEADY_BIAS_RMS_ARCSEC_S: f64 = 0.011;

/// The slowly turning truth for 600 s with the perfect calibration: outputs,
/// attitude RMS 300-600 s over the prior σ per axis, bias RMS 300-600 s.
fn steady_state_run(
    config: EstimatorConfig,
) -> (Estimator, Vec<AttitudeOutput>, Vector3<f64>, Vector3<f64>) {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let events = events(&truth, &sensors, 600.0, 1);
    let mut est = calibrated_estimator_with(config, &sensors);
    let outputs = run(&mut est, &events);
    let steady = est.steady_state();
    let posterior = steady.posterior_sigma / ARCSEC;
    let prior = steady.prior_sigma / ARCSEC;
    let attitude = attitude_rms_arcsec(&truth, &outputs, 300.0, 600.0);
    let bias = bias_rms_arcsec_s(&sensors, &outputs, 300.0, 600.0);
    let bias_early = bias_rms_arcsec_s(&sensors, &outputs, 30.0, 60.0);
    println!(
        "attitude RMS {attitude:.4?} arcsec (analytic posterior {posterior:.4}, prior {prior:.4}); \
         bias RMS {bias:.5?} arcsec/s (30-60 s: {bias_early:.4?})"
    );
    (est, outputs, attitude / prior, bias)
}

#[test]
fn converges_and_holds_the_analytic_posterior() {
    let (est, outputs, attitude_over_prior, bias) = steady_state_run(EstimatorConfig::paper());
    let stats = *est.stats();
    println!("{stats:#?}");
    let (att_sigma, bias_sigma) = est.uncertainty().unwrap();
    println!(
        "covariance: attitude {:.4} arcsec, bias {:.5} arcsec/s",
        att_sigma / ARCSEC,
        bias_sigma / ARCSEC
    );
    assert_eq!(stats.star_initialisations, 1);
    assert!(stats.star_fused >= 595);
    let steady = est.steady_state();
    let posterior_over_prior = steady.posterior_sigma / steady.prior_sigma;
    for axis in 0..3 {
        // Between the posterior and the prior σ of the single-axis filter
        // (outputs are taken at all phases between updates), with margin for
        // the finite sample of 2400 outputs.
        assert!(
            attitude_over_prior[axis] < STEADY_ATTITUDE_OVER_PRIOR,
            "axis {axis}: {attitude_over_prior:?} x prior"
        );
        assert!(
            attitude_over_prior[axis] > 0.7 * posterior_over_prior,
            "axis {axis}: {attitude_over_prior:?} x prior"
        );
        assert!(
            bias[axis] < STEADY_BIAS_RMS_ARCSEC_S,
            "axis {axis}: {}",
            bias[axis]
        );
    }
    assert!(outputs
        .iter()
        .filter(|o| o.tov > 10.0)
        .all(|o| o.mode == Mode::AstroCorrected));
}

#[test]
fn outputs_are_on_the_output_grid_with_the_stated_delay() {
    let truth = Truth::slowly_turning();
    let events = events(&truth, &Sensors::default(), 20.0, 2);
    let mut est = estimator();
    let delay = est.output_delay();
    assert_eq!(delay, 20.0 / 128.0);
    let mut newest_imu = f64::NEG_INFINITY;
    let mut previous: Option<f64> = None;
    for (_, event) in &events {
        if let Event::Imu(s) = event {
            newest_imu = s.tov;
        }
        feed(&mut est, event);
        while let Some(o) = est.poll_output() {
            // Output ToV = IMU point on the T_p grid; emitted exactly `delay`
            // after it.
            assert!(
                (o.tov * 8.0 - (o.tov * 8.0).round()).abs() < 1e-9,
                "tov {}",
                o.tov
            );
            assert!((newest_imu - o.tov - delay).abs() < 1e-9);
            if let Some(p) = previous {
                assert!((o.tov - p - 0.125).abs() < 1e-9);
            }
            previous = Some(o.tov);
        }
    }
    assert!(previous.unwrap() > 19.0);
}

#[test]
fn deterministic_bit_for_bit() {
    let truth = Truth::slowly_turning();
    let events = events(&truth, &Sensors::default(), 60.0, 3);
    let a = run(&mut estimator(), &events);
    let b = run(&mut estimator(), &events);
    assert_eq!(a.len(), b.len());
    assert!(a.iter().zip(&b).all(|(x, y)| x == y));
}

/// One second after a 60-s gap, the attitude RMS over the RMS at the gap's
/// end: today 0.099 (0.49″ against 4.95″) (`cargo test -p ads-gateway --test estimator_core --
/// --nocapture`).
const FIRST_SECOND_OVER_GAP_END: f64 = 0.2;
/// Seconds after the gap until the 5-s RMS is within 2× of the steady state:
/// today 2.9 s (`cargo test -p ads-gateway --test estimator_core -- --nocapture`).
const SETTLE_S: f64 = 6.0;
/// Bias RMS 330-400 s, after the bias step in the gap: today 0.0083″/s worst
/// axis (y) (`cargo test -p ads-gateway --test estimator_core -- --nocapture`).
const BIAS_AFTER_STEP_RMS_ARCSEC_S: f64 = 0.017;

/// What the 60-s gap run measures.
struct GapRun {
    outputs: Vec<AttitudeOutput>,
    /// Covariance attitude σ just before and after the first update after
    /// the gap (rad).
    sigma_around_first_update: (f64, f64),
    first_second_over_gap_end: f64,
    /// None: not within 2× of the steady state in 60 s.
    settle_s: Option<f64>,
    bias_after_step: Vector3<f64>,
}

/// The slowly turning truth for 400 s with the star tracker blind from
/// 200 s to 260 s; meanwhile the bias steps by 0.05″/s per axis: 3″ of error
/// by the end of the gap.
fn gap_run(config: EstimatorConfig) -> GapRun {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let mut all = events(&truth, &sensors, 400.0, 4);
    let bias_step = Vector3::new(0.05, -0.05, 0.05) * ARCSEC;
    for (_, e) in all.iter_mut() {
        if let Event::Imu(s) = e {
            if s.tov > 200.0 {
                s.dtheta_g += bias_step * T_Q;
            }
        }
    }
    all.retain(|(_, e)| !matches!(e, Event::Star(m) if m.tov > 200.0 && m.tov < 260.0));
    let mut est = calibrated_estimator_with(config, &sensors);
    let mut outputs = Vec::new();
    let mut sigma_around_first_update = None;
    for (_, event) in &all {
        let fused_before = est.stats().star_fused;
        let sigma_before = est.uncertainty().map(|u| u.0);
        feed(&mut est, event);
        if est.stats().star_fused > fused_before
            && est.front_attitude().is_some_and(|(t, _)| t > 260.0)
            && sigma_around_first_update.is_none()
        {
            sigma_around_first_update = sigma_before.zip(est.uncertainty().map(|u| u.0));
        }
        while let Some(o) = est.poll_output() {
            outputs.push(o);
        }
    }
    let steady = attitude_rms_arcsec(&truth, &outputs, 120.0, 200.0);
    let at_gap_end = attitude_rms_arcsec(&truth, &outputs, 259.0, 260.0);
    let first_second = attitude_rms_arcsec(&truth, &outputs, 261.5, 262.5);
    let settle_s = (0..600).map(|tenth| tenth as f64 * 0.1).find(|&after| {
        let rms = attitude_rms_arcsec(&truth, &outputs, 260.0 + after, 265.0 + after);
        (0..3).all(|a| rms[a] < 2.0 * steady[a])
    });
    let bias_after_step = bias_rms_arcsec_s(
        &Sensors {
            bias_body: sensors.bias_body + bias_step,
            ..sensors
        },
        &outputs,
        330.0,
        400.0,
    );
    println!(
        "steady {steady:.3?} arcsec; at gap end {at_gap_end:.3?}; first second after {first_second:.3?}; \
         5-s RMS within 2x steady {settle_s:?} s after the gap; bias RMS 330-400 s after the step: \
         {bias_after_step:.4?} arcsec/s"
    );
    GapRun {
        outputs,
        sigma_around_first_update: sigma_around_first_update.unwrap(),
        first_second_over_gap_end: first_second.norm() / at_gap_end.norm(),
        settle_s,
        bias_after_step,
    }
}

#[test]
fn reconverges_within_seconds_after_a_60_s_inertial_gap() {
    let r = gap_run(EstimatorConfig::paper());
    let (before, after) = r.sigma_around_first_update;
    let sigma_n = 0.33 * ARCSEC;
    let k_theta = before * before / (before * before + sigma_n * sigma_n);
    println!(
        "covariance σ {:.2} → {:.3} arcsec (K_θ {k_theta:.4}); first second / gap end {:.3}",
        before / ARCSEC,
        after / ARCSEC,
        r.first_second_over_gap_end
    );
    let inertial = r
        .outputs
        .iter()
        .filter(|o| o.tov > 204.0 && o.tov < 259.0)
        .all(|o| o.mode == Mode::InertialOnly && o.health.contains(HealthFlags::ST_STALE));
    assert!(inertial);
    assert!(k_theta > 0.9, "K_θ at the first update {k_theta}");
    assert!(after < 1.01 * sigma_n);
    assert!(
        r.first_second_over_gap_end < FIRST_SECOND_OVER_GAP_END,
        "{}",
        r.first_second_over_gap_end
    );
    assert!(
        r.settle_s.is_some_and(|s| s <= SETTLE_S),
        "{:?}",
        r.settle_s
    );
    assert!(
        r.bias_after_step
            .iter()
            .all(|&b| b < BIAS_AFTER_STEP_RMS_ARCSEC_S),
        "{:?}",
        r.bias_after_step
    );
}

/// The tolerances above catch a detuned observer: with both gains ×2 or
/// ×0.5 (`observer.gain_scale`) at least one of the steady-state and
/// reconvergence figures leaves its bound. today (`cargo test -p
/// ads-gateway --test estimator_core detuned -- --nocapture`): ×2 gives a
/// steady attitude RMS of (1.414, 1.344, 1.282)× the prior σ (tuned
/// (1.147, 0.973, 1.014)×) against the bound 1.3; ×0.5 keeps the steady
/// state (1.03× at worst: the constant bias here needs less gain than the
/// design random walk) but after the gap removes less of the error: first
/// second / gap end 0.418 (tuned 0.099, bound 0.2), and the 5-s RMS is not
/// within 2× of the steady state in 60 s (tuned 2.9 s, bound 6 s).
#[test]
fn detuned_observer_gains_break_the_core_tolerances() {
    for gain_scale in [2.0, 0.5] {
        let mut config = EstimatorConfig::paper();
        config.observer.gain_scale = gain_scale;
        println!("gains x{gain_scale}:");
        let (_, _, attitude_over_prior, bias) = steady_state_run(config.clone());
        let gap = gap_run(config);
        let mut broken = Vec::new();
        if attitude_over_prior
            .iter()
            .any(|&a| a >= STEADY_ATTITUDE_OVER_PRIOR)
        {
            broken.push(format!("steady attitude {attitude_over_prior:.3?} x prior"));
        }
        if bias.iter().any(|&b| b >= STEADY_BIAS_RMS_ARCSEC_S) {
            broken.push(format!("steady bias {bias:.5?} arcsec/s"));
        }
        if gap.first_second_over_gap_end >= FIRST_SECOND_OVER_GAP_END {
            broken.push(format!(
                "first second / gap end {:.3}",
                gap.first_second_over_gap_end
            ));
        }
        if !gap.settle_s.is_some_and(|s| s <= SETTLE_S) {
            broken.push(format!("settle {:?} s", gap.settle_s));
        }
        if gap
            .bias_after_step
            .iter()
            .any(|&b| b >= BIAS_AFTER_STEP_RMS_ARCSEC_S)
        {
            broken.push(format!("bias after the step {:.4?}", gap.bias_after_step));
        }
        println!("gains x{gain_scale}: beyond the tolerances: {broken:#?}");
        assert!(
            !broken.is_empty(),
            "gains x{gain_scale} pass every tolerance"
        );
    }
}

#[test]
fn short_imu_gap_is_bridged_and_flagged() {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let mut all = events(&truth, &sensors, 120.0, 5);
    // Drop 3 IMU samples at ~100 s.
    all.retain(|(_, e)| !matches!(e, Event::Imu(s) if (12800..12803).contains(&s.seq)));
    let mut est = calibrated_estimator(&sensors);
    let outputs = run(&mut est, &all);
    let stats = est.stats();
    assert_eq!(stats.imu_missing_samples, 3);
    assert_eq!(stats.imu_bridged_samples, 3);
    assert_eq!(stats.imu_restarts, 0);
    let flagged: Vec<f64> = outputs
        .iter()
        .filter(|o| o.health.contains(HealthFlags::IMU_GAP))
        .map(|o| o.tov)
        .collect();
    println!("flagged outputs {flagged:?}");
    assert!(!flagged.is_empty());
    assert!(flagged.iter().all(|t| (99.5..100.6).contains(t)));
    let around = attitude_rms_arcsec(&truth, &outputs, 99.0, 102.0);
    println!("attitude RMS around the gap {around:.3?} arcsec");
    // today: 0.129″ worst axis (y) (`cargo test -p ads-gateway --test estimator_core --
    // --nocapture`).
    assert!(around.iter().all(|&e| e < 0.26), "{around:?}");
}

#[test]
fn long_imu_gap_restarts_and_reinitialises_from_the_star_tracker() {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let mut all = events(&truth, &sensors, 160.0, 6);
    // 0.5 s of IMU silence at 100 s.
    all.retain(|(_, e)| !matches!(e, Event::Imu(s) if (12800..12864).contains(&s.seq)));
    let mut est = calibrated_estimator(&sensors);
    let mut outputs = Vec::new();
    let mut modes_after_gap = Vec::new();
    for (_, event) in &all {
        feed(&mut est, event);
        if let Event::Imu(s) = event {
            if s.seq > 12864 && s.seq < 12864 + 64 {
                modes_after_gap.push(est.mode());
            }
        }
        while let Some(o) = est.poll_output() {
            outputs.push(o);
        }
    }
    let stats = est.stats();
    assert_eq!(stats.imu_restarts, 1);
    assert_eq!(stats.star_initialisations, 2);
    assert!(modes_after_gap.contains(&Mode::Degraded));
    // No output claims to be valid inside the gap.
    assert!(!outputs.iter().any(|o| o.tov > 100.0 && o.tov < 100.5));
    let first_after = outputs.iter().find(|o| o.tov > 100.5).unwrap();
    assert!(first_after.health.contains(HealthFlags::IMU_GAP));
    let later = attitude_rms_arcsec(&truth, &outputs, 120.0, 160.0);
    let bias = bias_rms_arcsec_s(&sensors, &outputs, 120.0, 160.0);
    println!("after re-initialisation: attitude {later:.3?} arcsec, bias {bias:.4?} arcsec/s");
    // today: 0.144″ and 0.0055″/s worst axis (`cargo test -p ads-gateway --test estimator_core --
    // --nocapture`).
    assert!(later.iter().all(|&e| e < 0.3), "{later:?}");
    assert!(bias.iter().all(|&e| e < 0.011), "{bias:?}");
}

#[test]
fn star_tracker_is_gated_while_maneuvering() {
    let truth =
        Truth::constant_rate(Vector3::new(1.2, 0.5, -0.3).normalize() * 1.5f64.to_radians());
    let sensors = Sensors::default();
    let events = events(&truth, &sensors, 30.0, 7);
    let mut est = estimator();
    let outputs = run(&mut est, &events);
    let stats = est.stats();
    // The first measurement initialises; the rest are gated.
    assert_eq!(stats.star_initialisations, 1);
    assert_eq!(stats.star_fused, 0);
    assert!(stats.star_gated_maneuver >= 25);
    assert!(outputs
        .iter()
        .all(|o| o.mode == Mode::InertialOnly && o.health.contains(HealthFlags::MANEUVER_GATING)));
    // Inertial propagation from the initial measurement: the bias (≈1″/s)
    // accumulates, nothing else.
    let late = attitude_rms_arcsec(&truth, &outputs, 25.0, 30.0);
    println!("inertial-only attitude error after 25-30 s: {late:.2?} arcsec");
    // today: |(21.05, 7.38, 14.34)″| = 26.5″ (`cargo test -p ads-gateway --test estimator_core --
    // --nocapture`).
    assert!(late.norm() < 40.0);
}

#[test]
fn bad_measurements_are_rejected_by_reason() {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let mut all = events(&truth, &sensors, 60.0, 8);
    for (_, e) in all.iter_mut() {
        if let Event::Star(m) = e {
            let k = (m.tov - sensors.star_first).round() as i64;
            match k {
                20 => m.valid = false,
                21 => m.num_stars = 1,
                22 => {
                    // A 1° outlier.
                    m.q_inertial_to_sensor *=
                        ads_gateway::estimator::attitude::rotation::quaternion_from_rotation_vector(
                            &Vector3::new(0.0, 1f64.to_radians(), 0.0),
                        )
                }
                _ => {}
            }
        }
    }
    // A duplicate of the measurement at k = 30.
    let duplicate = all
        .iter()
        .find(|(_, e)| matches!(e, Event::Star(m) if (m.tov - sensors.star_first - 30.0).abs() < 1e-6))
        .copied()
        .unwrap();
    all.push((duplicate.0 + 0.5, duplicate.1));
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut est = calibrated_estimator(&sensors);
    let outputs = run(&mut est, &all);
    let stats = est.stats();
    assert_eq!(stats.star_rejected_invalid, 1);
    assert_eq!(stats.star_rejected_few_stars, 1);
    assert_eq!(stats.star_rejected_innovation, 1);
    assert_eq!(stats.star_rejected_stale, 1);
    assert_eq!(stats.star_rejected_total(), 4);
    assert!(outputs
        .iter()
        .any(|o| o.health.contains(HealthFlags::ST_REJECTED)));
    let after = attitude_rms_arcsec(&truth, &outputs, 40.0, 60.0);
    println!("attitude RMS 40-60 s after the bad measurements: {after:.3?} arcsec");
    // today: (0.069, 0.136, 0.078)″ (`cargo test -p ads-gateway --test
    // estimator_core -- --nocapture`).
    assert!(after.iter().all(|&e| e < 0.27), "{after:?}");
}
