//! The star tracker (the paper's astronomical system, AS): Λ^a_m = Λ ∘ Λ^n
//! (eq. 1) with Λ^n = exp(n/2), n ~ N(0, σ²·I) a small rotation vector in the
//! sensor basis (S = B), i.e. σ per axis.
//!
//! Times of validity: measurement k is valid at run time
//! t_k = first_tov + k·period + jitter_k, jitter_k uniform in ±jitter, then
//! rounded to the whole vehicle µs (the bus carries µs), and the truth is
//! evaluated at exactly that rounded time. The defaults put t_k off the IMU
//! grid (0.3 s is 38.4 IMU periods), as for an unsynchronised tracker.
//!
//! Lock: above `max_rate_deg_s` the tracker reports ST_Valid = 0, with no
//! solution: quaternion (1, 0, 0, 0) and 0 stars (noise is still drawn, so
//! the random streams do not depend on the maneuver plan). Reported
//! quaternions have λ0 ≥ 0.

use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

use crate::scenario::StarTrackerConfig;
use crate::trajectory::Trajectory;
use crate::units::{arcsec_to_rad, DEG, US_PER_S};

#[derive(Debug, Clone, PartialEq)]
pub struct StarTrackerModel {
    period: f64,
    first_tov: f64,
    jitter: f64,
    noise_sigma_rad: f64,
    max_rate: f64,
    num_stars: [u8; 2],
}

/// One star-tracker measurement with its truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarMeasurement {
    pub k: u64,
    /// Time of validity on the vehicle time base (µs, not wrapped).
    pub tov_vehicle_us: u64,
    /// The same instant in run time (s).
    pub t_run: f64,
    /// Reported attitude, inertial → sensor (identity when invalid).
    pub q_measured: UnitQuaternion<f64>,
    pub valid: bool,
    pub num_stars: u8,
    /// The noise rotation vector n that was applied (rad).
    pub noise_rad: Vector3<f64>,
}

impl StarTrackerModel {
    pub fn new(config: &StarTrackerConfig) -> Self {
        Self {
            period: config.period_s,
            first_tov: config.first_tov_s,
            jitter: config.jitter_s,
            noise_sigma_rad: arcsec_to_rad(config.noise_arcsec),
            max_rate: config.max_rate_deg_s * DEG,
            num_stars: config.num_stars,
        }
    }

    /// Number of measurements in a run: every k whose latest possible time of
    /// validity is inside the run.
    pub fn count(&self, duration: f64) -> u64 {
        let last = (duration - self.jitter - self.first_tov) / self.period;
        if last < 0.0 {
            0
        } else {
            last.floor() as u64 + 1
        }
    }

    /// Measurement k. `noise_rng` and `timing_rng` are separate streams so
    /// that the noise sequence does not depend on the jitter settings.
    pub fn measure(
        &self,
        k: u64,
        trajectory: &Trajectory,
        vehicle_start_us: u64,
        noise_rng: &mut impl Rng,
        timing_rng: &mut impl Rng,
    ) -> StarMeasurement {
        let jitter = if self.jitter > 0.0 {
            timing_rng.random_range(-self.jitter..=self.jitter)
        } else {
            0.0
        };
        let stars = timing_rng.random_range(self.num_stars[0]..=self.num_stars[1]);
        let nominal = self.first_tov + k as f64 * self.period + jitter;
        let offset_us = (nominal * US_PER_S).round().max(0.0) as u64;
        let t_run = offset_us as f64 / US_PER_S;
        let noise_rad = Vector3::from_fn(|_, _| {
            self.noise_sigma_rad * noise_rng.sample::<f64, _>(StandardNormal)
        });
        let truth = trajectory.state(t_run);
        let valid = truth.omega_body.norm() <= self.max_rate;
        let q_measured = if valid {
            positive_scalar(truth.q_inertial_to_body * UnitQuaternion::from_scaled_axis(noise_rad))
        } else {
            UnitQuaternion::identity()
        };
        StarMeasurement {
            k,
            tov_vehicle_us: vehicle_start_us + offset_us,
            t_run,
            q_measured,
            valid,
            num_stars: if valid { stars } else { 0 },
            noise_rad,
        }
    }
}

/// The same rotation with λ0 ≥ 0.
pub fn positive_scalar(q: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioFile;
    use crate::units::rad_to_arcsec;
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;
    use rand_chacha::ChaCha20Rng;
    use std::path::Path;

    fn trajectory() -> Trajectory {
        let text = "name = \"t\"\nduration_s = 100\n[[segment]]\nkind = \"slew\"\naxis = [1, 0, 0]\nangle_deg = 90\npeak_rate_deg_s = 5\nmax_accel_deg_s2 = 1\n[[segment]]\nkind = \"hold\"\n";
        let s = ScenarioFile::parse(text, Path::new("t.toml"))
            .unwrap()
            .scenario;
        Trajectory::from_scenario(&s).unwrap()
    }

    #[test]
    fn times_of_validity_are_whole_us_near_the_nominal_grid() {
        let model = StarTrackerModel::new(&StarTrackerConfig::default());
        let traj = trajectory();
        let (mut a, mut b) = (ChaCha20Rng::seed_from_u64(1), ChaCha20Rng::seed_from_u64(2));
        for k in 0..50 {
            let m = model.measure(k, &traj, 1_000_000_000, &mut a, &mut b);
            let nominal = 0.3 + k as f64;
            assert!((m.t_run - nominal).abs() <= 0.002 + 1e-9);
            assert_abs_diff_eq!(m.t_run * 1e6, (m.t_run * 1e6).round(), epsilon = 1e-6);
            assert_eq!(
                m.tov_vehicle_us,
                1_000_000_000 + (m.t_run * 1e6).round() as u64
            );
        }
        assert_eq!(model.count(100.0), 100);
        assert_eq!(model.count(99.301), 99);
    }

    #[test]
    fn measured_attitude_is_truth_rotated_by_the_noise() {
        let model = StarTrackerModel::new(&StarTrackerConfig::default());
        let traj = trajectory();
        let (mut a, mut b) = (ChaCha20Rng::seed_from_u64(1), ChaCha20Rng::seed_from_u64(2));
        let m = model.measure(60, &traj, 0, &mut a, &mut b);
        assert!(m.valid);
        let truth = traj.state(m.t_run).q_inertial_to_body;
        let error = (truth.inverse() * m.q_measured).scaled_axis();
        let error = if error.norm() > 1.0 { -error } else { error };
        assert_abs_diff_eq!((error - m.noise_rad).norm(), 0.0, epsilon = 1e-15);
        assert!(rad_to_arcsec(m.noise_rad.norm()) < 3.0);
        assert!(m.q_measured.w >= 0.0);
    }

    #[test]
    fn tracker_loses_lock_above_the_rate_limit() {
        let model = StarTrackerModel::new(&StarTrackerConfig::default());
        let traj = trajectory();
        let (mut a, mut b) = (ChaCha20Rng::seed_from_u64(1), ChaCha20Rng::seed_from_u64(2));
        let all: Vec<StarMeasurement> = (0..40)
            .map(|k| model.measure(k, &traj, 0, &mut a, &mut b))
            .collect();
        let invalid: Vec<&StarMeasurement> = all.iter().filter(|m| !m.valid).collect();
        assert!(!invalid.is_empty());
        for m in &all {
            let fast = traj.state(m.t_run).omega_body.norm() > 2.0 * DEG;
            assert_eq!(m.valid, !fast);
        }
        for m in invalid {
            assert_eq!(m.num_stars, 0);
            assert_eq!(m.q_measured, UnitQuaternion::identity());
        }
    }
}
