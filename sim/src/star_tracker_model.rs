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
//! Heads (`[[star_tracker.heads]]`): each head h reports
//! Λ^S_m = Λ ∘ q_BS ∘ exp(n/2) with its mounting q_BS (`q_body_to_sensor`)
//! and n ~ N(0, diag(σ_c², σ_c², σ_b²)) in its sensor basis (σ_b about the
//! boresight, sensor z); its own first time of validity and lock-loss
//! windows (ST_Valid = 0 inside them). A head's `mounting_error_arcsec` ε
//! turns its true mounting to exp(ε/2) ∘ q_BS (about body axes), unknown to
//! the gateway's configuration. Head 1 draws streams 3 and 4 as the
//! single tracker does; head h ≥ 2 draws [`head_streams`]. Without heads the
//! model is the paper's, unchanged draw for draw.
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
    /// σ per sensor axis (x, y cross-boresight, z boresight) (rad).
    noise_sigma_rad: Vector3<f64>,
    /// q_BS; `None`: S = B.
    q_body_to_sensor: Option<UnitQuaternion<f64>>,
    /// Run-time windows without lock (s).
    lock_loss: Vec<[f64; 2]>,
    max_rate: f64,
    num_stars: [u8; 2],
}

/// Noise and timing random streams of head `head` (0-based; head 0 uses
/// the single tracker's streams 3 and 4).
pub fn head_streams(head: usize) -> (u64, u64) {
    match head {
        0 => (3, 4),
        h => (16 + 2 * h as u64, 17 + 2 * h as u64),
    }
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
    /// The noise rotation vector n that was applied, in the sensor basis (rad).
    pub noise_rad: Vector3<f64>,
}

impl StarTrackerModel {
    /// Head 1 (the only one without `heads`).
    pub fn new(config: &StarTrackerConfig) -> Self {
        Self::head(config, 0)
    }

    /// How many heads the configuration has (1 without `heads`).
    pub fn head_count(config: &StarTrackerConfig) -> usize {
        config.heads.len().max(1)
    }

    /// Head `head` (0-based) of a checked configuration.
    pub fn head(config: &StarTrackerConfig, head: usize) -> Self {
        let mut model = Self {
            period: config.period_s,
            first_tov: config.first_tov_s,
            jitter: config.jitter_s,
            noise_sigma_rad: Vector3::repeat(arcsec_to_rad(config.noise_arcsec)),
            q_body_to_sensor: None,
            lock_loss: Vec::new(),
            max_rate: config.max_rate_deg_s * DEG,
            num_stars: config.num_stars,
        };
        if let Some(h) = config.heads.get(head) {
            let [w, x, y, z] = h.q_body_to_sensor;
            let configured = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            // The true mounting: the configured one turned by ε about body axes.
            let q = match h.mounting_error_arcsec {
                None => configured,
                Some(error) => {
                    UnitQuaternion::from_scaled_axis(Vector3::from(error).map(arcsec_to_rad))
                        * configured
                }
            };
            model.q_body_to_sensor = (q.angle() != 0.0).then_some(q);
            model.noise_sigma_rad = Vector3::new(
                arcsec_to_rad(h.cross_boresight_noise_arcsec),
                arcsec_to_rad(h.cross_boresight_noise_arcsec),
                arcsec_to_rad(h.boresight_noise_arcsec),
            );
            model.first_tov = h.first_tov_s.unwrap_or(config.first_tov_s);
            model.lock_loss = h.lock_loss.clone();
        }
        model
    }

    fn in_lock_loss(&self, t_run: f64) -> bool {
        self.lock_loss.iter().any(|w| (w[0]..w[1]).contains(&t_run))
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
        let noise_rad = Vector3::from_fn(|i, _| {
            self.noise_sigma_rad[i] * noise_rng.sample::<f64, _>(StandardNormal)
        });
        let truth = trajectory.state(t_run);
        let valid = truth.omega_body.norm() <= self.max_rate && !self.in_lock_loss(t_run);
        let q_inertial_to_sensor = match &self.q_body_to_sensor {
            None => truth.q_inertial_to_body,
            Some(q_bs) => truth.q_inertial_to_body * q_bs,
        };
        let q_measured = if valid {
            positive_scalar(q_inertial_to_sensor * UnitQuaternion::from_scaled_axis(noise_rad))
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
    fn a_mounted_head_sees_the_body_through_its_true_mounting_with_its_own_noise() {
        use crate::scenario::StarHeadConfig;
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let config = StarTrackerConfig {
            heads: vec![
                StarHeadConfig {
                    q_body_to_sensor: [1.0, 0.0, 0.0, 0.0],
                    cross_boresight_noise_arcsec: 1.0,
                    boresight_noise_arcsec: 8.0,
                    first_tov_s: None,
                    lock_loss: vec![],
                    mounting_error_arcsec: None,
                },
                StarHeadConfig {
                    // Boresight (sensor z) along body x.
                    q_body_to_sensor: [half, 0.0, half, 0.0],
                    cross_boresight_noise_arcsec: 1.0,
                    boresight_noise_arcsec: 8.0,
                    first_tov_s: Some(0.8),
                    lock_loss: vec![[50.0, 60.0]],
                    mounting_error_arcsec: Some([3.0, -4.0, 5.0]),
                },
            ],
            ..StarTrackerConfig::default()
        };
        let model = StarTrackerModel::head(&config, 1);
        let traj = trajectory();
        let (mut a, mut b) = (ChaCha20Rng::seed_from_u64(1), ChaCha20Rng::seed_from_u64(2));
        let mut about = Vec::new();
        for k in 0..100 {
            let m = model.measure(k, &traj, 0, &mut a, &mut b);
            assert!((m.t_run - (0.8 + k as f64)).abs() <= 0.002 + 1e-9);
            if (50.0..60.0).contains(&m.t_run) {
                assert!(!m.valid);
                continue;
            }
            if !m.valid {
                continue;
            }
            // The true mounting: the configured one turned by ε about body axes.
            let epsilon = Vector3::new(3.0, -4.0, 5.0).map(arcsec_to_rad);
            let q_bs = UnitQuaternion::from_scaled_axis(epsilon)
                * UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(half, 0.0, half, 0.0));
            let truth = traj.state(m.t_run).q_inertial_to_body * q_bs;
            let error = (truth.inverse() * m.q_measured).scaled_axis();
            let error = if error.norm() > 1.0 { -error } else { error };
            assert_abs_diff_eq!((error - m.noise_rad).norm(), 0.0, epsilon = 1e-14);
            about.push(rad_to_arcsec(m.noise_rad.z).abs());
        }
        // |n_z| of σ_b = 8″: its mean is 8·√(2/π) = 6.4″ (±0.7 for ~80 draws).
        let mean = about.iter().sum::<f64>() / about.len() as f64;
        assert!((4.5..8.5).contains(&mean), "mean |n_z| {mean}");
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
