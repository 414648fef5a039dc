//! Unit tests of the state machine on a body at rest: mode transitions,
//! output order and timing, restarts. Physics accuracy is tested end to end
//! in `tests/estimator_*.rs`.
#![allow(clippy::unwrap_used, clippy::float_cmp)]

use super::*;
use crate::estimator::types::{
    AttitudeOutput, Calibration, HealthFlags, ImuSample, ImuStatus, MissingAxes, Mode,
    StarMeasurement,
};
use nalgebra::Vector3;

const T_Q: f64 = 1.0 / 128.0;

/// A body at rest at attitude `q`, perfect sensors.
struct Bench {
    estimator: Estimator,
    q: UnitQuaternion<f64>,
    seq: u64,
    t0: f64,
    outputs: Vec<AttitudeOutput>,
}

impl Bench {
    fn new() -> Bench {
        Bench {
            estimator: Estimator::new(EstimatorConfig::paper()).unwrap(),
            q: UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            seq: 0,
            t0: 100.0,
            outputs: Vec::new(),
        }
    }

    fn tov(&self, seq: u64) -> f64 {
        self.t0 + seq as f64 * T_Q
    }

    fn imu(&mut self, seq: u64) {
        let sample = ImuSample {
            seq,
            tov: self.tov(seq),
            dtheta_g: Vector3::zeros(),
            status: ImuStatus::Ok,
            missing: MissingAxes::None,
        };
        self.estimator.handle_imu(sample);
        self.drain();
    }

    fn star(&mut self, tov: f64) {
        self.estimator.handle_star(StarMeasurement {
            head: 0,
            tov,
            q_inertial_to_sensor: self.q,
            valid: true,
            num_stars: 10,
        });
        self.drain();
    }

    fn drain(&mut self) {
        while let Some(output) = self.estimator.poll_output() {
            self.outputs.push(output);
        }
    }

    /// IMU for `seconds`, with a star measurement each whole second when
    /// `stars` (delivered 0.1 s after its time of validity).
    fn run(&mut self, seconds: f64, stars: bool) {
        let n = (seconds / T_Q).round() as u64;
        for _ in 0..n {
            self.seq += 1;
            self.imu(self.seq);
            let t = self.tov(self.seq);
            let star_tov = (t - 0.1).floor();
            if stars && star_tov > self.t0 && (t - 0.1 - star_tov).abs() < 0.5 * T_Q {
                self.star(star_tov);
            }
        }
    }
}

#[test]
fn initialising_until_the_first_star_then_astro_corrected() {
    let mut bench = Bench::new();
    bench.run(3.0, false);
    assert_eq!(bench.estimator.mode(), Mode::Initialising);
    assert_eq!(bench.estimator.chain_state(), ChainState::Uninitialised);
    assert!(bench.outputs.is_empty(), "no output before initialisation");
    bench.run(3.0, true);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    assert_eq!(bench.estimator.stats().star_initialisations, 1);
    assert!(!bench.outputs.is_empty());
    let last = bench.outputs.last().unwrap();
    assert_eq!(last.mode, Mode::AstroCorrected);
    assert!(last.q_inertial_to_body.angle_to(&bench.q) < 1e-9);
}

#[test]
fn outputs_come_in_order_at_the_output_period_with_the_fixed_delay() {
    let mut bench = Bench::new();
    bench.run(6.0, true);
    let period = 16.0 * T_Q;
    for pair in bench.outputs.windows(2) {
        assert!((pair[1].tov - pair[0].tov - period).abs() < 1e-9);
    }
    // The newest output is exactly the delay behind the newest sample.
    let newest_imu = bench.tov(bench.seq);
    let delay = bench.estimator.output_delay();
    assert_eq!(delay, 20.0 * T_Q);
    let last = bench.outputs.last().unwrap().tov;
    assert!(newest_imu - last >= delay - 1e-9);
    assert!(newest_imu - last < delay + period);
}

#[test]
fn star_timeout_turns_astro_corrected_into_inertial_only_and_back() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    let timeout = bench.estimator.config().star_tracker.timeout_s;
    bench.run(timeout + 1.0, false);
    assert_eq!(bench.estimator.mode(), Mode::InertialOnly);
    let last = bench.outputs.last().unwrap();
    assert_eq!(last.mode, Mode::InertialOnly);
    assert!(last.health.contains(HealthFlags::ST_STALE));
    bench.run(2.0, true);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
}

#[test]
fn a_long_gap_degrades_until_the_next_star_reinitialises() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    let outputs_before = bench.outputs.len();
    // 20 samples missing: beyond the 16-sample bridge.
    bench.seq += 20;
    bench.imu(bench.seq);
    assert_eq!(bench.estimator.mode(), Mode::Degraded);
    assert_eq!(bench.estimator.chain_state(), ChainState::Lost);
    assert_eq!(bench.estimator.stats().imu_restarts, 1);
    assert_eq!(bench.outputs.len(), outputs_before);
    bench.run(3.0, true);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    assert_eq!(bench.estimator.stats().star_initialisations, 2);
    let first_after = &bench.outputs[outputs_before];
    assert!(first_after.health.contains(HealthFlags::IMU_GAP));
}

#[test]
fn a_short_gap_is_bridged_and_flagged() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    // Three samples missing (the next one is seq + 4): within the bridge.
    bench.seq += 3;
    bench.run(2.0, true);
    let stats = bench.estimator.stats();
    assert_eq!(stats.imu_bridged_samples, 3);
    assert_eq!(stats.imu_restarts, 0);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    assert!(bench
        .outputs
        .iter()
        .any(|o| o.health.contains(HealthFlags::OUTPUT_EXTRAPOLATED)));
}

#[test]
fn a_time_jump_restarts_the_chain() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    bench.t0 += 0.5;
    bench.seq += 1;
    bench.imu(bench.seq);
    assert_eq!(bench.estimator.stats().imu_time_jumps, 1);
    assert_eq!(bench.estimator.mode(), Mode::Degraded);
}

#[test]
fn duplicates_and_non_finite_samples_are_rejected_and_counted() {
    let mut bench = Bench::new();
    bench.run(1.0, false);
    bench.imu(bench.seq);
    bench.estimator.handle_imu(ImuSample {
        seq: bench.seq + 1,
        tov: f64::NAN,
        dtheta_g: Vector3::zeros(),
        status: ImuStatus::Ok,
        missing: MissingAxes::None,
    });
    let stats = bench.estimator.stats();
    assert_eq!(stats.imu_rejected_sequence, 1);
    assert_eq!(stats.imu_rejected_invalid, 1);
}

#[test]
fn poll_calibration_is_empty_without_an_accepted_calibration() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    assert!(bench.estimator.poll_calibration().is_none());
    let calibration = Calibration {
        misalignment: [0.0; 3],
        scale_error: 0.0,
        accepted_at: 0.0,
        count: 1,
        ..Calibration::default()
    };
    bench.estimator.apply_calibration(calibration);
    // Applied from outside: in use, not re-emitted.
    assert!(bench.estimator.poll_calibration().is_none());
    bench.run(1.0, true);
    let last = bench.outputs.last().unwrap();
    assert!(!last.health.contains(HealthFlags::CALIBRATION_INVALID));
}

#[test]
fn a_clock_step_back_reinitialises_cleanly() {
    let mut bench = Bench::new();
    bench.run(6.0, true);
    let outputs_before = bench.outputs.len();
    // The vehicle clock steps back by 80 s (emulator restarted), the
    // sequence numbers go on.
    bench.t0 -= 80.0;
    bench.run(4.0, true);
    let stats = bench.estimator.stats();
    assert_eq!(stats.clock_steps, 1);
    assert_eq!(stats.imu_restarts, 1);
    assert_eq!(stats.star_initialisations, 2);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    let after = &bench.outputs[outputs_before..];
    assert!(after.len() > 16, "outputs resume: {}", after.len());
    assert!(after.iter().all(|o| o.tov < 50.0));
    assert!(after.last().unwrap().q_inertial_to_body.angle_to(&bench.q) < 1e-9);
}

#[test]
fn a_clock_step_forward_reinitialises_cleanly() {
    let mut bench = Bench::new();
    bench.run(6.0, true);
    bench.t0 += 1000.0;
    bench.run(4.0, true);
    let stats = bench.estimator.stats();
    assert_eq!(stats.clock_steps, 1);
    assert_eq!(bench.estimator.mode(), Mode::AstroCorrected);
    assert!(bench.outputs.last().unwrap().tov > 1000.0);
}

#[test]
fn a_drifting_rejected_set_gives_its_drift_and_an_outlier_breaks_it() {
    use super::star_fusion::RejectedSet;
    let drift = Vector3::new(2.0, -1.0, 0.5) * 1e-5;
    let offset = Vector3::new(1e-4, 0.0, -2e-4);
    let mut set = RejectedSet::new();
    for i in 0..5 {
        set.push(i as f64, offset + drift * i as f64, 5);
    }
    let (slope, per_noise) = set.consistent_drift(1e-6).unwrap();
    assert!((slope - drift).norm() < 1e-15);
    // 1/√Σ(t − t̄)² for t = 0..4.
    assert!((per_noise - 1.0 / 10f64.sqrt()).abs() < 1e-15);
    // One measurement 30″ off the line: inconsistent, the oldest is dropped.
    let mut set = RejectedSet::new();
    for i in 0..5 {
        let outlier = if i == 2 {
            Vector3::new(1.5e-4, 0.0, 0.0)
        } else {
            Vector3::zeros()
        };
        set.push(i as f64, offset + drift * i as f64 + outlier, 5);
    }
    assert!(set.consistent_drift(1.5e-5).is_none());
}

#[test]
fn half_samples_are_filled_from_the_fit_and_are_no_gap() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    let before = bench.estimator.front_attitude().unwrap().1;
    // Every other sample for 2 s lacks one axis pair or the other: the
    // non-finite values of the missing axes are not looked at.
    for k in 0..256u64 {
        bench.seq += 1;
        let missing = if k % 2 == 0 {
            MissingAxes::Z
        } else {
            MissingAxes::Xy
        };
        let mut dtheta_g = Vector3::zeros();
        for i in (0..3).filter(|&i| !missing.is_measured(i)) {
            dtheta_g[i] = f64::NAN;
        }
        bench.estimator.handle_imu(ImuSample {
            seq: bench.seq,
            tov: bench.tov(bench.seq),
            dtheta_g,
            status: ImuStatus::Ok,
            missing,
        });
        bench.drain();
    }
    let stats = bench.estimator.stats();
    assert_eq!(stats.imu_half_samples, 256);
    assert_eq!(stats.imu_rejected_invalid, 0);
    assert_eq!(stats.imu_gap_events, 0);
    assert_eq!(stats.imu_restarts, 0);
    // At rest, the fitted rate is zero: the attitude did not move (the
    // bench's sensors are perfect, so the fill is exact to rounding).
    let after = bench.estimator.front_attitude().unwrap().1;
    assert!(before.angle_to(&after) < 1e-12);
    assert!(bench
        .outputs
        .iter()
        .any(|o| o.health.contains(HealthFlags::OUTPUT_EXTRAPOLATED)));
    // A non-finite value on an axis that did arrive is still refused.
    bench.seq += 1;
    bench.estimator.handle_imu(ImuSample {
        seq: bench.seq,
        tov: bench.tov(bench.seq),
        dtheta_g: Vector3::new(f64::NAN, 0.0, 0.0),
        status: ImuStatus::Ok,
        missing: MissingAxes::Z,
    });
    assert_eq!(bench.estimator.stats().imu_rejected_invalid, 1);
}

#[test]
fn a_gap_of_sixteen_samples_is_bridged_and_seventeen_restart() {
    let mut bench = Bench::new();
    bench.run(4.0, true);
    // `run` sends seq + 1 next: 16 samples missing.
    bench.seq += 16;
    bench.run(2.0, true);
    assert_eq!(bench.estimator.stats().imu_bridged_samples, 16);
    assert_eq!(bench.estimator.stats().imu_restarts, 0);
    // 17 missing.
    bench.seq += 18;
    bench.imu(bench.seq);
    assert_eq!(bench.estimator.stats().imu_restarts, 1);
}

/// Seconds of star fixes from the first one until the bias σ of the
/// covariance is under `health.max_bias_sigma_arcsec_per_s`: the outputs
/// say ESTIMATE_UNCONVERGED until then, and never again on a body at rest.
fn seconds_until_converged(bench: &Bench, from: usize) -> Option<f64> {
    let after = &bench.outputs[from..];
    let first = after.first()?.tov;
    let converged = after
        .iter()
        .position(|o| !o.health.contains(HealthFlags::ESTIMATE_UNCONVERGED))?;
    assert!(
        after[converged..]
            .iter()
            .all(|o| !o.health.contains(HealthFlags::ESTIMATE_UNCONVERGED)),
        "once converged, a body at rest stays converged"
    );
    Some(after[converged].tov - first)
}

#[test]
fn outputs_are_unconverged_until_the_bias_sigma_is_under_its_threshold() {
    let mut bench = Bench::new();
    bench.run(2.0, true);
    assert!(!bench.estimator.converged(), "one fix: the bias is unknown");
    let first = bench.outputs.first().unwrap();
    assert!(first.health.contains(HealthFlags::ESTIMATE_UNCONVERGED));
    bench.run(40.0, true);
    assert!(bench.estimator.converged());
    let (_, bias_sigma) = bench.estimator.uncertainty().unwrap();
    assert!(bias_sigma <= bench.estimator.config().health.max_bias_sigma());
    // From the prior 1″/s to 0.05″/s at 1 Hz with σ_n = 0.33″: measured
    // 7.75 s after the first output.
    let seconds = seconds_until_converged(&bench, 0).unwrap();
    assert!((4.0..16.0).contains(&seconds), "{seconds} s");
}

#[test]
fn a_restart_keeps_the_converged_bias_so_the_outputs_after_it_are_converged() {
    let mut bench = Bench::new();
    bench.run(40.0, true);
    let outputs_before = bench.outputs.len();
    bench.seq += 20;
    bench.imu(bench.seq);
    bench.run(3.0, true);
    assert_eq!(bench.estimator.stats().imu_restarts, 1);
    assert!(bench.estimator.converged());
    assert_eq!(seconds_until_converged(&bench, outputs_before), Some(0.0));
}

/// The bias σ of the filter in use after a restart, before (`None`) and
/// after a gap of `gap_samples` (beyond the bridge) from a converged state.
fn bias_sigma_across_a_gap(config: EstimatorConfig, gap_samples: u64) -> (f64, f64) {
    let mut bench = Bench {
        estimator: Estimator::new(config).unwrap(),
        ..Bench::new()
    };
    bench.run(40.0, true);
    let before = bench.estimator.uncertainty_per_axis().unwrap().1.max();
    bench.seq += gap_samples;
    bench.imu(bench.seq);
    assert_eq!(bench.estimator.stats().imu_restarts, 1);
    let after = bench.estimator.uncertainty_per_axis().unwrap().1.max();
    (before, after)
}

#[test]
fn a_restart_ages_the_kept_bias_covariance_over_the_gap() {
    let config = EstimatorConfig::paper();
    // The σ reported is the error model's (the gyro's own bias random walk).
    let rrw = config.error_model_noise().rate_random_walk;
    // 5 s without samples: the next one is 640 samples on, 639 are missing.
    let (before, after) = bias_sigma_across_a_gap(config.clone(), 640);
    let expected = (before * before + rrw * rrw * 639.0 * T_Q).sqrt();
    assert!(after > before, "{after} vs {before}");
    assert!(
        (after - expected).abs() <= 1e-9 * expected,
        "{after} vs {expected}"
    );
    let mekf = EstimatorConfig {
        kind: crate::estimator::config::EstimatorKind::Mekf,
        ..config
    };
    let (before, after) = bias_sigma_across_a_gap(mekf, 640);
    assert!(after > before, "MEKF: {after} vs {before}");
}

#[test]
fn a_looser_bias_threshold_converges_sooner_and_thresholds_are_range_checked() {
    let mut config = EstimatorConfig::paper();
    config.health.max_bias_sigma_arcsec_per_s = 0.2;
    let mut bench = Bench {
        estimator: Estimator::new(config.clone()).unwrap(),
        ..Bench::new()
    };
    bench.run(40.0, true);
    // Measured 2.75 s (0.05″/s: 7.75 s).
    let seconds = seconds_until_converged(&bench, 0).unwrap();
    assert!((1.4..5.5).contains(&seconds), "{seconds} s");
    config.health.max_bias_sigma_arcsec_per_s = -1.0;
    let err = Estimator::new(config).unwrap_err();
    assert!(err
        .to_string()
        .contains("health.max_bias_sigma_arcsec_per_s"));
}
