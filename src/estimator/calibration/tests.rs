//! Tests of the calibration: exact and noisy data, the builder, typed rejections.
#![allow(clippy::unwrap_used)]

use super::*;
use crate::units::ARCSEC;
use approx::assert_abs_diff_eq;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const T_Q: f64 = 1.0 / 128.0;
const DEG: f64 = std::f64::consts::PI / 180.0;

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn gaussian_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng))
}

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = gaussian_vector(rng);
        if v.norm() > 1e-3 {
            return v.normalize();
        }
    }
}

fn truth_misalignment() -> Vector3<f64> {
    Vector3::new(22.0, -27.0, 18.0) * ARCSEC
}

/// Constant-rate scanning legs of `leg` seconds, directions random; the
/// leg changes fall on the IMU grid.
struct Scenario {
    legs: Vec<Vector3<f64>>,
    leg: f64,
}

impl Scenario {
    fn new(rng: &mut ChaCha8Rng, count: usize, leg: f64) -> Self {
        let legs = (0..count)
            .map(|_| random_unit(rng) * rng.random_range(0.2..0.9) * DEG)
            .collect();
        Self { legs, leg }
    }

    fn duration(&self) -> f64 {
        self.legs.len() as f64 * self.leg
    }

    fn leg_start(&self, k: usize) -> f64 {
        k as f64 * self.leg
    }

    /// Λ(t) for the piecewise-constant body rate, exactly.
    fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
        let mut q = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.1));
        q *= UnitQuaternion::from_scaled_axis(self.rate_integral_from_zero_per_leg(t));
        q
    }

    /// Rotation vector of the whole motion up to t, composed leg by leg.
    fn rate_integral_from_zero_per_leg(&self, t: f64) -> Vector3<f64> {
        let mut q = UnitQuaternion::identity();
        for (k, omega) in self.legs.iter().enumerate() {
            let start = self.leg_start(k);
            let end = self.leg_start(k + 1);
            let dt = t.min(end) - start;
            if dt <= 0.0 {
                break;
            }
            q *= UnitQuaternion::from_scaled_axis(omega * dt);
        }
        q.scaled_axis()
    }

    /// ∫ω over (t0, t1], split at the leg boundaries inside it.
    fn rate_integral(&self, t0: f64, t1: f64) -> Vector3<f64> {
        let mut integral = Vector3::zeros();
        for (k, omega) in self.legs.iter().enumerate() {
            let start = self.leg_start(k).max(t0);
            let end = if k + 1 == self.legs.len() {
                t1
            } else {
                self.leg_start(k + 1).min(t1)
            };
            if end > start {
                integral += omega * (end - start);
            }
        }
        integral
    }
}

struct Sensors {
    star_noise: f64,
    imu_noise: f64,
    star_period: f64,
    /// AS time of validity offset against the IMU grid (s).
    star_phase: f64,
    /// AS latency behind the IMU stream (s).
    star_latency: f64,
}

fn run_builder(
    scenario: &Scenario,
    sensors: &Sensors,
    m: f64,
    q_g_to_a: &UnitQuaternion<f64>,
    rng: &mut ChaCha8Rng,
    builder_config: PairBuilderConfig,
) -> (CalibrationAccumulator, RatePairBuilder) {
    let mut builder = RatePairBuilder::new(builder_config).unwrap();
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    let mut next_star = sensors.star_phase;
    let mut stars_due: Vec<(f64, UnitQuaternion<f64>)> = Vec::new();
    let samples = (scenario.duration() / T_Q).round() as u64;
    for s in 0..=samples {
        let t = s as f64 * T_Q;
        let exact = if s == 0 {
            Vector3::zeros()
        } else {
            scenario.rate_integral(t - T_Q, t)
        };
        let dtheta_g = q_g_to_a.transform_vector(&exact) * (1.0 + m)
            + gaussian_vector(rng) * sensors.imu_noise;
        if let Some(pair) = builder.push_imu(t, &dtheta_g) {
            let _ = accumulator.add(&pair);
        }
        // Stars are made up to 1 s ahead so that a negative latency can
        // deliver them before the IMU has reached their time of validity.
        while next_star <= t + 1.0 {
            let noise = UnitQuaternion::from_scaled_axis(gaussian_vector(rng) * sensors.star_noise);
            stars_due.push((next_star, scenario.attitude(next_star) * noise));
            next_star += sensors.star_period;
        }
        // Deliver the stars whose latency has elapsed.
        while let Some(&(star_tov, q)) = stars_due.first() {
            if star_tov + sensors.star_latency > t {
                break;
            }
            stars_due.remove(0);
            if let Some(pair) = builder.push_star(star_tov, &q) {
                let _ = accumulator.add(&pair);
            }
        }
    }
    (accumulator, builder)
}

#[test]
fn exact_pairs_recover_misalignment_and_scale_to_1e_9() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
    let m = 0.005;
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    for k in 0..40 {
        let omega_a = random_unit(&mut rng) * rng.random_range(0.1..0.9) * DEG;
        let omega_g = q_g_to_a.transform_vector(&omega_a) * (1.0 + m);
        accumulator
            .add(&RatePair {
                tov: k as f64 * 10.0,
                omega_g,
                omega_a,
                duration: 10.0,
            })
            .unwrap();
    }
    let estimate = accumulator.solve().unwrap();
    assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
    assert_abs_diff_eq!(estimate.scale_error, m, epsilon = 1e-9);
    assert_abs_diff_eq!(
        estimate.compensation_scale() * (1.0 + m),
        1.0,
        epsilon = 1e-12
    );
    // S^Δ = exp([Δ×]) maps A to G and is I + [Δ×] to first order.
    let delta = truth_misalignment();
    let exact = *nalgebra::Rotation3::new(delta).matrix();
    assert_abs_diff_eq!(estimate.s_delta(), exact, epsilon = 1e-12);
    let first_order = Matrix3::identity() + delta.cross_matrix();
    assert_abs_diff_eq!(
        estimate.s_delta(),
        first_order,
        epsilon = delta.norm_squared()
    );
    assert!(estimate.s_delta()[(0, 1)] < 0.0 && delta.z > 0.0);
    let calibration = estimate.to_calibration(123.0, 1);
    assert_abs_diff_eq!(calibration.misalignment[1], delta.y, epsilon = 1e-9);
    assert_eq!(calibration.count, 1);
}

#[test]
fn exact_sensors_through_the_builder_recover_to_1e_9() {
    // Legs aligned with the baselines, AS at 1 Hz off the IMU grid and late.
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    let scenario = Scenario::new(&mut rng, 30, 20.0);
    let sensors = Sensors {
        star_noise: 0.0,
        imu_noise: 0.0,
        star_period: 1.0,
        star_phase: 0.0,
        star_latency: 0.3,
    };
    let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
    let (accumulator, builder) = run_builder(
        &scenario,
        &sensors,
        0.005,
        &q_g_to_a,
        &mut rng,
        PairBuilderConfig::default(),
    );
    assert_eq!(builder.counts().pairs, 59);
    let estimate = accumulator.solve().unwrap();
    assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
    assert_abs_diff_eq!(estimate.scale_error, 0.005, epsilon = 1e-9);
}

#[test]
fn stars_ahead_of_the_imu_and_between_samples_are_interpolated() {
    // AS 0.3 s *ahead* of the IMU stream (held pending) and 1/300 s off the
    // IMU grid (interpolated inside a sample). With m = 0 the IMU attitude
    // is the AS attitude seen through S^Δ for any motion, so even the
    // baselines that straddle a leg change by 1/300 s are exact.
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    let scenario = Scenario::new(&mut rng, 30, 20.0);
    let sensors = Sensors {
        star_noise: 0.0,
        imu_noise: 0.0,
        star_period: 1.0,
        star_phase: 1.0 / 300.0,
        star_latency: -0.3,
    };
    let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
    let (accumulator, builder) = run_builder(
        &scenario,
        &sensors,
        0.0,
        &q_g_to_a,
        &mut rng,
        PairBuilderConfig::default(),
    );
    assert_eq!(builder.counts().pairs, 59);
    assert_eq!(builder.counts().stars_dropped, 0);
    let estimate = accumulator.solve().unwrap();
    assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
    assert_abs_diff_eq!(estimate.scale_error, 0.0, epsilon = 1e-9);
}

#[test]
fn paper_scenario_noise_meets_the_targets() {
    // AS 0.33″ per axis at 1 Hz, IMU 0.001″ per sample at 128 Hz, 10 legs of
    // 60 s (600 s) at 0.2–0.9°/s, m = 0.005, Δ ≈ 20–30″. Several seeds: the
    // errors stay far inside 3″ / 0.025 % (and inside 0.002 %), and the
    // reported 1σ are consistent with the errors.
    let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
    let m = 0.005;
    let mut normalized_squares = Vec::new();
    let (mut delta_squares, mut scale_squares) = (Vec::new(), Vec::new());
    for seed in 0..6 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let scenario = Scenario::new(&mut rng, 10, 60.0);
        let sensors = Sensors {
            star_noise: 0.33 * ARCSEC,
            imu_noise: 0.001 * ARCSEC,
            star_period: 1.0,
            star_phase: 0.37,
            star_latency: 0.2,
        };
        let (accumulator, _) = run_builder(
            &scenario,
            &sensors,
            m,
            &q_g_to_a,
            &mut rng,
            PairBuilderConfig::default(),
        );
        let estimate = accumulator.solve().unwrap();
        let delta_error = (estimate.misalignment - truth_misalignment()) / ARCSEC;
        let scale_error_pct = (estimate.scale_error - m) * 100.0;
        eprintln!(
            "seed {seed}: Δ error {:.3?}″ (1σ {:.3?}″), m error {:.6}% (1σ {:.6}%), {} pairs",
            delta_error.as_slice(),
            (estimate.misalignment_std / ARCSEC).as_slice(),
            scale_error_pct,
            estimate.scale_error_std * 100.0,
            estimate.pair_count
        );
        for axis in 0..3 {
            // The paper's 3″ is 3× today's worst: 0.967″ (seed 3 x; `cargo test -p ads-gateway --lib calibration::tests::paper_scenario_noise -- --nocapture`).
            assert!(delta_error[axis].abs() < 2.0, "Δ error {delta_error:?}″");
            delta_squares.push(delta_error[axis].powi(2));
            normalized_squares
                .push((delta_error[axis] * ARCSEC / estimate.misalignment_std[axis]).powi(2));
        }
        // What 60° inertial maneuvers need is 0.002 % (paper: 0.025 %);
        // today's worst 0.000274 % (seed 1; `cargo test -p ads-gateway --lib calibration::tests::paper_scenario_noise -- --nocapture`).
        assert!(
            scale_error_pct.abs() < 0.00055,
            "m error {scale_error_pct}%"
        );
        scale_squares.push(scale_error_pct.powi(2));
        normalized_squares.push(((estimate.scale_error - m) / estimate.scale_error_std).powi(2));
    }
    // Against the module doc's prediction for 10 legs of ≈ 0.55°/s × 60 s:
    // σ_Δ ≈ 0.3″ per axis, σ_m ≈ 0.00012 %. The bounds leave room for the
    // 18 (6) samples' statistical spread of the RMS. today: Δ 0.325″,
    // m 0.000116 % (`cargo test -p ads-gateway --lib calibration::tests::paper_scenario_noise -- --nocapture`).
    let rms = |v: &[f64]| (v.iter().sum::<f64>() / v.len() as f64).sqrt();
    let (delta_rms, scale_rms) = (rms(&delta_squares), rms(&scale_squares));
    eprintln!("RMS over seeds: Δ {delta_rms:.3}″, m {scale_rms:.6}%");
    assert!(delta_rms < 0.5, "Δ RMS {delta_rms}″");
    assert!(scale_rms < 0.00025, "m RMS {scale_rms}%");
    // The 1σ figures are not optimistic: mean normalised square error
    // below 1 (≈ 1 for honest figures; they are pessimistic because
    // consecutive pairs share their end points, see the module doc).
    let mean = normalized_squares.iter().sum::<f64>() / normalized_squares.len() as f64;
    eprintln!("mean normalised squared error {mean:.3}");
    assert!(mean < 1.0, "1σ figures too optimistic: {mean}");
}

/// Smooth motion: legs whose rate vector also turns slowly (0.15°/s), joined
/// by 6-s C² (quintic smoothstep) blends; truth by RK4 on Λ̇ = ½Λ∘ω, IMU
/// increments by Simpson quadrature of the measured rate.
#[test]
fn smooth_turning_motion_with_paper_noise_meets_the_targets() {
    let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
    let m = 0.005;
    let mut rng = ChaCha8Rng::seed_from_u64(200);
    let legs: Vec<(Vector3<f64>, Vector3<f64>)> = (0..12)
        .map(|_| {
            let rate = random_unit(&mut rng) * rng.random_range(0.3..0.9) * DEG;
            (rate, random_unit(&mut rng))
        })
        .collect();
    let (leg, blend, turn_rate) = (60.0, 6.0, 0.15 * DEG);
    let leg_rate = |k: usize, t: f64| -> Vector3<f64> {
        let (rate, turn_axis) = legs[k.min(legs.len() - 1)];
        UnitQuaternion::from_scaled_axis(turn_axis * (turn_rate * (t - k as f64 * leg)))
            .transform_vector(&rate)
    };
    let rate = |t: f64| -> Vector3<f64> {
        let k = (t / leg) as usize;
        let into = t - k as f64 * leg;
        if k == 0 || into >= blend {
            return leg_rate(k, t);
        }
        let x = into / blend;
        let smooth = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
        leg_rate(k - 1, t) * (1.0 - smooth) + leg_rate(k, t) * smooth
    };
    let substeps = 8;
    let h = T_Q / substeps as f64;
    let mut q = *UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, -0.3)).quaternion();
    let mut builder = RatePairBuilder::new(PairBuilderConfig::default()).unwrap();
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    let samples = (legs.len() as f64 * leg / T_Q) as u64;
    for s in 0..=samples {
        let t = s as f64 * T_Q;
        let mut increment = Vector3::zeros();
        if s > 0 {
            let t0 = t - T_Q;
            for k in 0..substeps {
                let a = t0 + k as f64 * h;
                // Simpson on each substep for ∫ω; RK4 for Λ.
                increment += (rate(a) + rate(a + h / 2.0) * 4.0 + rate(a + h)) * (h / 6.0);
                let f = |t: f64, q: &nalgebra::Quaternion<f64>| {
                    q * nalgebra::Quaternion::from_imag(rate(t)) * 0.5
                };
                let k1 = f(a, &q);
                let k2 = f(a + h / 2.0, &(q + k1 * (h / 2.0)));
                let k3 = f(a + h / 2.0, &(q + k2 * (h / 2.0)));
                let k4 = f(a + h, &(q + k3 * h));
                q += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            }
            q = q.normalize();
        }
        let dtheta_g = q_g_to_a.transform_vector(&increment) * (1.0 + m)
            + gaussian_vector(&mut rng) * (0.001 * ARCSEC);
        if let Some(pair) = builder.push_imu(t, &dtheta_g) {
            let _ = accumulator.add(&pair);
        }
        if s % 128 == 0 {
            let noise =
                UnitQuaternion::from_scaled_axis(gaussian_vector(&mut rng) * (0.33 * ARCSEC));
            let q_star = UnitQuaternion::from_quaternion(q) * noise;
            if let Some(pair) = builder.push_star(t, &q_star) {
                let _ = accumulator.add(&pair);
            }
        }
    }
    let estimate = accumulator.solve().unwrap();
    let delta_error = (estimate.misalignment - truth_misalignment()) / ARCSEC;
    let scale_error_pct = (estimate.scale_error - m) * 100.0;
    eprintln!(
        "smooth: Δ error {:.3?}″ (1σ {:.3?}″), m error {:.6}% (1σ {:.6}%), {} pairs, {:?}",
        delta_error.as_slice(),
        (estimate.misalignment_std / ARCSEC).as_slice(),
        scale_error_pct,
        estimate.scale_error_std * 100.0,
        estimate.pair_count,
        builder.counts()
    );
    for axis in 0..3 {
        assert!(delta_error[axis].abs() < 3.0 * estimate.misalignment_std[axis] / ARCSEC);
    }
    assert!(scale_error_pct.abs() < 3.0 * estimate.scale_error_std * 100.0);
    assert!(scale_error_pct.abs() < 0.002);
}

#[test]
fn residual_bias_maps_into_the_result_as_predicted() {
    // A constant 0.02″/s bias error along +x, legs along x, y and z in turn
    // at 0.5°/s: the x legs see δb ∥ ω (a scale error δb/|ω| = 1.1e-5),
    // the y and z legs are tilted by δb/|ω|.
    let delta_b = Vector3::new(0.02, 0.0, 0.0) * ARCSEC;
    let rate = 0.5 * DEG;
    let q_g_to_a = UnitQuaternion::identity();
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    for k in 0..60 {
        let axis = [Vector3::x(), Vector3::y(), Vector3::z()][k % 3];
        let omega_a = axis * rate;
        let omega_g = q_g_to_a.transform_vector(&omega_a) + delta_b;
        accumulator
            .add(&RatePair {
                tov: k as f64 * 10.0,
                omega_g,
                omega_a,
                duration: 10.0,
            })
            .unwrap();
    }
    let estimate = accumulator.solve().unwrap();
    // Only the x legs see δb ∥ ω: m error δb/|ω| on a third of the weight.
    assert_abs_diff_eq!(estimate.scale_error, delta_b.x / rate / 3.0, epsilon = 1e-9);
    // The y and z legs are tilted about z and y by δb/|ω|; QUEST averages.
    let tilt = delta_b.x / rate;
    assert!(estimate.misalignment.norm() > 0.2 * tilt);
    assert!(estimate.misalignment.norm() < tilt);
}

#[test]
fn uninformative_and_inconsistent_pairs_are_rejected_and_counted() {
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    let slow = Vector3::x() * 0.01 * DEG;
    let fast = Vector3::x() * 2.0 * DEG;
    let normal = Vector3::y() * 0.5 * DEG;
    let pair = |omega_g: Vector3<f64>, omega_a: Vector3<f64>| RatePair {
        tov: 0.0,
        omega_g,
        omega_a,
        duration: 10.0,
    };
    assert!(matches!(
        accumulator.add(&pair(slow, slow)),
        Err(PairRejection::RateTooLow(_))
    ));
    assert!(matches!(
        accumulator.add(&pair(fast, fast)),
        Err(PairRejection::RateTooHigh(_))
    ));
    assert!(matches!(
        accumulator.add(&pair(normal * 1.2, normal)),
        Err(PairRejection::Inconsistent { .. })
    ));
    assert!(matches!(
        accumulator.add(&pair(Vector3::z() * 0.5 * DEG, normal)),
        Err(PairRejection::Inconsistent { .. })
    ));
    assert_eq!(
        accumulator.add(&pair(Vector3::new(f64::NAN, 0.0, 0.0), normal)),
        Err(PairRejection::NonFinite)
    );
    assert_eq!(
        accumulator.add(&RatePair {
            duration: 0.0,
            ..pair(normal, normal)
        }),
        Err(PairRejection::BadDuration(0.0))
    );
    assert_eq!(accumulator.pair_count(), 0);
    assert_eq!(
        *accumulator.rejected(),
        PairRejectionCounts {
            non_finite: 1,
            bad_duration: 1,
            too_slow: 1,
            too_fast: 1,
            inconsistent: 2
        }
    );
}

#[test]
fn too_few_pairs_or_planar_directions_are_typed_rejections() {
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    let add = |accumulator: &mut CalibrationAccumulator, direction: Vector3<f64>| {
        let omega = direction.normalize() * 0.5 * DEG;
        accumulator
            .add(&RatePair {
                tov: 0.0,
                omega_g: omega,
                omega_a: omega,
                duration: 10.0,
            })
            .unwrap();
    };
    for k in 0..10 {
        add(
            &mut accumulator,
            Vector3::new((k as f64).cos(), (k as f64).sin(), 0.0),
        );
    }
    assert_eq!(
        accumulator.solve(),
        Err(CalibrationRejection::TooFewPairs { have: 10, need: 20 })
    );
    for k in 10..40 {
        add(
            &mut accumulator,
            Vector3::new((k as f64).cos(), (k as f64).sin(), 0.0),
        );
    }
    assert!(matches!(
        accumulator.solve(),
        Err(CalibrationRejection::IllConditioned { .. })
    ));
    for k in 0..20 {
        add(&mut accumulator, Vector3::new(0.0, (k as f64).cos(), 1.0));
    }
    assert!(accumulator.solve().is_ok());
    accumulator.clear();
    assert_eq!(accumulator.pair_count(), 0);
}

#[test]
fn noisy_pairs_beyond_the_precision_limits_are_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(34);
    let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
    for k in 0..40 {
        let omega_a = random_unit(&mut rng) * 0.1 * DEG;
        // 1e-4 rad of direction noise per pair (≈ 20″).
        let omega_g = omega_a + gaussian_vector(&mut rng) * (1e-4 * 0.1 * DEG);
        accumulator
            .add(&RatePair {
                tov: k as f64,
                omega_g,
                omega_a,
                duration: 10.0,
            })
            .unwrap();
    }
    assert!(matches!(
        accumulator.solve(),
        Err(CalibrationRejection::TooNoisy { .. })
    ));
}

#[test]
fn gaps_and_turns_restart_the_baseline() {
    let mut builder = RatePairBuilder::new(PairBuilderConfig::default()).unwrap();
    let omega = Vector3::z() * 0.5 * DEG;
    let mut pairs = 0;
    let mut t = 0.0;
    let mut q = UnitQuaternion::identity();
    // 25 s about z, then a turn to x for 25 s, with an IMU gap at 40 s.
    for s in 0..(50 * 128) {
        t = s as f64 * T_Q;
        let rate = if t < 25.0 {
            omega
        } else {
            Vector3::x() * 0.5 * DEG
        };
        if s > 0 {
            q *= UnitQuaternion::from_scaled_axis(rate * T_Q);
        }
        let skip = (40.0..40.1).contains(&t);
        if !skip && builder.push_imu(t, &(rate * T_Q)).is_some() {
            pairs += 1;
        }
        if s % 128 == 0 && builder.push_star(t, &q).is_some() {
            pairs += 1;
        }
    }
    let counts = *builder.counts();
    assert_eq!(counts.imu_gaps, 1);
    assert!(counts.direction_changes >= 1);
    // 0–20 s: two pairs; the turn at 25 s and the gap at 40 s leave 26–36 only.
    assert_eq!(pairs, 3, "{counts:?} at t = {t}");
    assert_eq!(counts.pairs, 3);
}

#[test]
fn bad_configurations_are_typed_errors() {
    let config = CalibrationThresholds {
        max_rate: 0.0,
        ..CalibrationThresholds::default()
    };
    assert_eq!(
        CalibrationAccumulator::new(config).err(),
        Some(CalibrationThresholdsError::OutOfRange("max_rate"))
    );
    let config = PairBuilderConfig {
        baseline: -1.0,
        ..PairBuilderConfig::default()
    };
    assert_eq!(
        RatePairBuilder::new(config).err(),
        Some(PairBuilderConfigError::OutOfRange("baseline"))
    );
}
