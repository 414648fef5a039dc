//! sensors.log: determinism, decodability, counters, time stamps, wraps, and
//! the noise statistics of the generated measurements.

#![allow(clippy::unwrap_used)]

mod common;

use ads_sim::generate::{generate, GenerateOptions, SENSORS_LOG};
use ads_sim::score::Unwrapper;
use ads_sim::simulation::Simulation;
use ads_sim::units::{rad_to_arcsec, US_PER_S};
use common::{decode_sensor_log, inline, scenario};
use nalgebra::{Quaternion, UnitQuaternion};

fn options() -> GenerateOptions {
    GenerateOptions {
        progress: false,
        ..GenerateOptions::default()
    }
}

#[test]
fn same_scenario_and_seed_give_byte_identical_files() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let c = tempfile::tempdir().unwrap();
    let sim = Simulation::new(scenario("quick.toml")).unwrap();
    generate(&sim, a.path(), &options()).unwrap();
    // A fresh simulation from the file again, not the same object.
    let again = Simulation::new(scenario("quick.toml")).unwrap();
    generate(&again, b.path(), &options()).unwrap();
    for name in ["sensors.log", "truth.csv", "truth.json"] {
        let x = std::fs::read(a.path().join(name)).unwrap();
        let y = std::fs::read(b.path().join(name)).unwrap();
        assert!(x == y, "{name} differs between two runs");
    }
    let other = Simulation::new(
        scenario("quick.toml")
            .with_overrides(Some(2), None)
            .unwrap(),
    )
    .unwrap();
    generate(&other, c.path(), &options()).unwrap();
    let x = std::fs::read(a.path().join("sensors.log")).unwrap();
    let z = std::fs::read(c.path().join("sensors.log")).unwrap();
    assert!(x != z, "seed 2 must give other noise");
}

#[test]
fn quick_log_decodes_pairs_and_crosses_both_wraps() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulation::new(scenario("quick.toml")).unwrap();
    let stats = generate(&sim, dir.path(), &options()).unwrap();
    let log = decode_sensor_log(&dir.path().join(SENSORS_LOG));
    assert_eq!(log.frames as u64, stats.frames);
    assert_eq!(log.imu.len() as u64, sim.imu_sample_count());
    assert_eq!(log.star.len(), 120);
    // Arrival times strictly increase.
    assert!(log.arrivals_us.windows(2).all(|w| w[1] > w[0]));
    // IMU: sample index +1 per sample (wrapping), counter +1 mod 16.
    for (i, pair) in log.imu.windows(2).enumerate() {
        assert_eq!(
            pair[1].sample_index,
            pair[0].sample_index.wrapping_add(1),
            "sample {i}"
        );
        assert_eq!(pair[1].counter, (pair[0].counter + 1) % 16);
    }
    assert!(
        log.imu
            .windows(2)
            .any(|p| p[1].sample_index < p[0].sample_index),
        "index wrap"
    );
    // IMU_Time: every 16 samples, exact µs, and the 32-bit counter wraps.
    assert_eq!(log.imu_time.len() as u64, sim.imu_sample_count() / 16);
    let start = sim.vehicle_start_us();
    let mut unwrap = Unwrapper::new(start);
    for (k, &(index, tov)) in log.imu_time.iter().enumerate() {
        let n = 16 * (k as u64 + 1);
        assert_eq!(index, 60000u16.wrapping_add((n - 1) as u16));
        assert_eq!(unwrap.unwrap(tov), start + n * 7812 + n / 2);
    }
    assert!(
        log.imu_time.windows(2).any(|p| p[1].1 < p[0].1),
        "time wrap"
    );
    // Star tracker: times off the IMU grid, near first_tov + k, counters per group.
    let mut unwrap = Unwrapper::new(start);
    for (k, star) in log.star.iter().enumerate() {
        let t = (unwrap.unwrap(star.tov_us) - start) as f64 / US_PER_S;
        assert!(
            (t - (0.3 + k as f64)).abs() <= 0.002 + 1e-9,
            "star {k} at {t}"
        );
        assert_eq!(star.counter, (k % 16) as u8);
        assert_eq!(star.valid, star.num_stars > 0);
    }
    assert!(
        log.star.iter().any(|s| !s.valid),
        "the slew must make the tracker lose lock"
    );
}

/// Sample σ and mean of a set of values.
fn sigma_and_mean(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (var.sqrt(), mean)
}

/// Checks σ̂ against σ with the normal-theory standard error of the sample σ,
/// σ/sqrt(2(n−1)), and the mean against σ/sqrt(n), both at 5 standard errors.
fn assert_noise(values: &[f64], sigma: f64, what: &str) {
    let n = values.len() as f64;
    let (s, mean) = sigma_and_mean(values);
    let sigma_tolerance = 5.0 * sigma / (2.0 * (n - 1.0)).sqrt();
    let mean_tolerance = 5.0 * sigma / n.sqrt();
    println!("{what}: n = {n}, sigma = {s:.6} (configured {sigma}), mean = {mean:.2e}");
    assert!(
        (s - sigma).abs() < sigma_tolerance,
        "{what}: sigma {s} vs {sigma} ± {sigma_tolerance}"
    );
    assert!(
        mean.abs() < mean_tolerance,
        "{what}: mean {mean} vs 0 ± {mean_tolerance}"
    );
}

const NOISE_SCENARIO: &str = r#"
name = "noise"
duration_s = 200.0
[imu]
noise_arcsec = 0.001
scale_error = 0.005
misalignment_arcsec = [20.0, -15.0, 30.0]
[imu.bias]
constant_arcsec_s = [0.6, -0.45, 0.8]
random_walk_arcsec_s_per_sqrt_s = 1e-4
[star_tracker]
period_s = 0.05
first_tov_s = 0.013
jitter_s = 0.002
noise_arcsec = 0.33
[[segment]]
kind = "scan"
duration_s = 200.0
axis = [1.0, 0.0, 0.0]
rate_deg_s = 0.8
turn_axis = [0.0, 0.0, 1.0]
turn_rate_deg_s = 0.4
ramp_s = 20.0
"#;

#[test]
fn generated_noise_has_the_configured_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulation::new(inline(NOISE_SCENARIO)).unwrap();
    generate(&sim, dir.path(), &options()).unwrap();
    let log = decode_sensor_log(&dir.path().join(SENSORS_LOG));

    // Gyro: decoded increment − exact increment = noise + carried rounding
    // (the rounding adds 2·LSB²/12 of variance, 4e-4 of σ²).
    let mut gyro = Vec::new();
    for (i, sample) in log.imu.iter().enumerate() {
        let exact = sim
            .imu
            .exact_increment(&sim.trajectory, &sim.bias, i as u64 + 1);
        for k in 0..3 {
            gyro.push(sample.increment_arcsec[k] - rad_to_arcsec(exact[k]));
        }
    }
    assert_noise(&gyro, 0.001, "gyro increment noise (arcsec)");

    // Star tracker: rotation vector of truth⁻¹ ∘ measured at the decoded time of validity.
    let start = sim.vehicle_start_us();
    let mut unwrap = Unwrapper::new(start);
    let mut star = Vec::new();
    for m in &log.star {
        let t = (unwrap.unwrap(m.tov_us) - start) as f64 / US_PER_S;
        let [w, x, y, z] = m.q_wxyz;
        let measured = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let error = (sim.truth(t).q_inertial_to_body.inverse() * measured).scaled_axis();
        star.extend(error.iter().map(|e| rad_to_arcsec(*e)));
    }
    assert_eq!(star.len(), 3 * 4000);
    assert_noise(&star, 0.33, "star-tracker noise (arcsec)");
}

#[test]
fn carried_quantisation_keeps_the_summed_angle() {
    // Noise-free: the running sum of decoded increments stays within half an
    // LSB of the running sum of exact increments, for the whole run.
    let text = NOISE_SCENARIO.replace("noise_arcsec = 0.001", "noise_arcsec = 0.0");
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulation::new(inline(&text)).unwrap();
    generate(&sim, dir.path(), &options()).unwrap();
    let log = decode_sensor_log(&dir.path().join(SENSORS_LOG));
    // Sums in integer LSBs and compensated (Neumaier) floating point, so that
    // the check measures the simulator, not the test's own rounding.
    let lsb = 5e-5;
    let mut raw_sum = [0i64; 3];
    let mut exact_sum = [(0.0f64, 0.0f64); 3];
    let mut worst: f64 = 0.0;
    for (i, sample) in log.imu.iter().enumerate() {
        let exact = sim
            .imu
            .exact_increment(&sim.trajectory, &sim.bias, i as u64 + 1);
        for k in 0..3 {
            raw_sum[k] += (sample.increment_arcsec[k] / lsb).round() as i64;
            let (sum, compensation) = &mut exact_sum[k];
            let x = rad_to_arcsec(exact[k]);
            let t = *sum + x;
            *compensation += if sum.abs() >= x.abs() {
                (*sum - t) + x
            } else {
                (x - t) + *sum
            };
            *sum = t;
            let exact_total = *sum + *compensation;
            worst = worst.max((raw_sum[k] as f64 * lsb - exact_total).abs());
        }
    }
    println!("largest |sum of decoded - sum of exact| = {worst:e} arcsec");
    assert!(worst <= 0.5 * 5e-5 + 1e-9, "{worst}");
}
