//! Faults in what the sensors measure and send, decided per IMU sample and
//! per star-tracker measurement (by its time of validity in run time).
//!
//! - IMU spike: a CRC-valid increment carrying `size_arcsec` more about an
//!   axis, added after quantisation (the clean remainder carry is kept, so
//!   the spike is exactly the extra angle);
//! - IMU gap: the sample (and its IMU_Time) is not sent; its counter value
//!   is not used (the sensor was silent), the sample index skips it;
//! - IMU status: IMU_Status degraded / saturated / failed, values unchanged;
//! - star outlier: the reported attitude Λ_m ∘ exp(e/2), |e| = size;
//! - star dropout: not sent; loss of lock: ST_Valid = 0, identity, 0 stars;
//! - sensor restart: rolling counters start again at 0, the IMU sample
//!   index moves by `sample_index_step` (mod 2¹⁶);
//! - clock step: the sensor's times of validity on the bus move by `step_s`
//!   (the truth, and the bus arrival times, do not).

use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use super::config::{FaultsConfig, Sensor, ValueFault};
use super::{fault_rng, within, FaultIndex, Hits};
use crate::units::arcsec_to_rad;

/// What happens to one IMU sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSampleFaults {
    /// Not sent at all.
    pub dropped: bool,
    /// Extra angle (arcsec, G) to add.
    pub spike_arcsec: [f64; 3],
    /// IMU_Status raw value (0 = ok).
    pub status: u8,
    /// Offset to add to the sample index (mod 2¹⁶).
    pub sample_index_offset: i64,
    /// Restart the rolling counters before this sample.
    pub reset_counters: bool,
    /// Shift of the time of validity on the bus (µs).
    pub tov_step_us: i64,
}

/// What happens to one star-tracker measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StarFaults {
    pub dropped: bool,
    pub lost_lock: bool,
    /// Extra rotation vector (rad, sensor frame) applied to the measurement.
    pub outlier_rad: Option<Vector3<f64>>,
    pub reset_counter: bool,
    pub tov_step_us: i64,
}

/// Per-run state of the sensor faults.
#[derive(Debug, Clone)]
pub struct SensorFaults {
    config: FaultsConfig,
    index: FaultIndex,
    rngs: Vec<ChaCha20Rng>,
    /// Single-event value faults that already fired.
    fired: Vec<bool>,
    /// Restarts and clock steps already applied, per sensor.
    applied_imu: Vec<bool>,
    applied_star: Vec<bool>,
    imu_index_offset: i64,
    imu_tov_step_us: i64,
    star_tov_step_us: i64,
    pub hits: Vec<Hits>,
}

fn random_direction(rng: &mut ChaCha20Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// Does value fault `f` hit an item valid at `t`? Draws from `rng` only in
/// its window.
fn value_hit(f: &ValueFault, fired: &mut bool, t: f64, rng: &mut ChaCha20Rng) -> bool {
    match f.end_s {
        None => {
            if !*fired && t >= f.start_s {
                *fired = true;
                true
            } else {
                false
            }
        }
        Some(end) => within(t, f.start_s, end) && rng.random::<f64>() < f.rate,
    }
}

fn value_direction(f: &ValueFault, rng: &mut ChaCha20Rng) -> Vector3<f64> {
    match f.axis {
        Some(a) => Vector3::from(a).normalize(),
        None => random_direction(rng),
    }
}

impl SensorFaults {
    pub fn new(config: &FaultsConfig, seed: u64) -> Self {
        let index = FaultIndex::new(config);
        Self {
            rngs: (0..index.total).map(|i| fault_rng(seed, i)).collect(),
            fired: vec![false; index.total],
            applied_imu: vec![false; index.total],
            applied_star: vec![false; index.total],
            hits: vec![Hits::default(); index.total],
            config: config.clone(),
            index,
            imu_index_offset: 0,
            imu_tov_step_us: 0,
            star_tov_step_us: 0,
        }
    }

    /// Restarts and clock steps due at `t` for `sensor` (each applied once).
    fn events(&mut self, sensor: Sensor, t: f64) -> (bool, i64) {
        let mut reset = false;
        let mut index_step = 0i64;
        for (i, r) in self.config.sensor_restart.iter().enumerate() {
            let n = self.index.sensor_restart + i;
            let applied = match sensor {
                Sensor::Imu => &mut self.applied_imu[n],
                Sensor::StarTracker => &mut self.applied_star[n],
            };
            if r.sensor == sensor && !*applied && t >= r.at_s {
                *applied = true;
                reset = true;
                index_step += i64::from(r.sample_index_step);
                self.hits[n].record(t);
            }
        }
        for (i, c) in self.config.clock_step.iter().enumerate() {
            let n = self.index.clock_step + i;
            let applied = match sensor {
                Sensor::Imu => &mut self.applied_imu[n],
                Sensor::StarTracker => &mut self.applied_star[n],
            };
            if c.sensors.contains(&sensor) && !*applied && t >= c.at_s {
                *applied = true;
                let step = (c.step_s * 1e6).round() as i64;
                match sensor {
                    Sensor::Imu => self.imu_tov_step_us += step,
                    Sensor::StarTracker => self.star_tov_step_us += step,
                }
                self.hits[n].record(t);
            }
        }
        (reset, index_step)
    }

    /// The faults of the IMU sample valid at run time `t`.
    pub fn imu_sample(&mut self, t: f64) -> ImuSampleFaults {
        let (reset, index_step) = self.events(Sensor::Imu, t);
        self.imu_index_offset += index_step;
        let mut out = ImuSampleFaults {
            reset_counters: reset,
            sample_index_offset: self.imu_index_offset,
            tov_step_us: self.imu_tov_step_us,
            ..ImuSampleFaults::default()
        };
        for (i, s) in self.config.imu_gap.iter().enumerate() {
            if within(t, s.start_s, s.end_s) {
                self.hits[self.index.imu_gap + i].record(t);
                out.dropped = true;
            }
        }
        if out.dropped {
            return out;
        }
        for (i, f) in self.config.imu_spike.iter().enumerate() {
            let n = self.index.imu_spike + i;
            if value_hit(f, &mut self.fired[n], t, &mut self.rngs[n]) {
                let e = value_direction(f, &mut self.rngs[n]) * f.size_arcsec;
                for k in 0..3 {
                    out.spike_arcsec[k] += e[k];
                }
                self.hits[n].record(t);
            }
        }
        for (i, f) in self.config.imu_status.iter().enumerate() {
            if within(t, f.start_s, f.end_s) {
                out.status = out.status.max(f.status.raw());
                self.hits[self.index.imu_status + i].record(t);
            }
        }
        out
    }

    /// The faults of the star-tracker measurement valid at run time `t`.
    pub fn star(&mut self, t: f64) -> StarFaults {
        let (reset, _) = self.events(Sensor::StarTracker, t);
        let mut out = StarFaults {
            reset_counter: reset,
            tov_step_us: self.star_tov_step_us,
            ..StarFaults::default()
        };
        for (i, s) in self.config.star_dropout.iter().enumerate() {
            if within(t, s.start_s, s.end_s) {
                self.hits[self.index.star_dropout + i].record(t);
                out.dropped = true;
            }
        }
        if out.dropped {
            return out;
        }
        for (i, s) in self.config.star_loss_of_lock.iter().enumerate() {
            if within(t, s.start_s, s.end_s) {
                self.hits[self.index.star_loss_of_lock + i].record(t);
                out.lost_lock = true;
            }
        }
        if out.lost_lock {
            return out;
        }
        for (i, f) in self.config.star_outlier.iter().enumerate() {
            let n = self.index.star_outlier + i;
            if value_hit(f, &mut self.fired[n], t, &mut self.rngs[n]) {
                let e = value_direction(f, &mut self.rngs[n]) * arcsec_to_rad(f.size_arcsec);
                out.outlier_rad = Some(out.outlier_rad.unwrap_or_default() + e);
                self.hits[n].record(t);
            }
        }
        out
    }
}

/// A star-tracker attitude with an outlier rotation applied.
pub fn apply_outlier(
    q_measured: &UnitQuaternion<f64>,
    outlier_rad: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    crate::star_tracker_model::positive_scalar(
        q_measured * UnitQuaternion::from_scaled_axis(*outlier_rad),
    )
}

/// Apply a signed step to the sample index (mod 2¹⁶).
pub fn offset_sample_index(index: u16, offset: i64) -> u16 {
    (i64::from(index) + offset).rem_euclid(65536) as u16
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use std::path::Path;

    fn faults(text: &str) -> SensorFaults {
        let f = FaultsConfig::parse_file(text, Path::new("f.toml")).unwrap();
        f.validate(100.0).unwrap();
        SensorFaults::new(&f, 3)
    }

    #[test]
    fn a_single_spike_hits_the_first_sample_at_or_after_its_time() {
        let mut f =
            faults("[[faults.imu_spike]]\nstart_s = 2.0\nsize_arcsec = 100\naxis = [0, 2, 0]\n");
        assert_eq!(f.imu_sample(1.99).spike_arcsec, [0.0; 3]);
        assert_eq!(f.imu_sample(2.0078125).spike_arcsec, [0.0, 100.0, 0.0]);
        assert_eq!(f.imu_sample(2.015625).spike_arcsec, [0.0; 3]);
        assert_eq!(f.hits[0].count, 1);
        assert_eq!(f.hits[0].first_s, Some(2.0078125));
    }

    #[test]
    fn outliers_at_a_rate_are_deterministic_and_of_the_given_size() {
        let text =
            "[[faults.star_outlier]]\nstart_s = 0\nend_s = 100\nrate = 0.1\nsize_arcsec = 30\n";
        let run = || {
            let mut f = faults(text);
            (0..1000)
                .filter_map(|k| f.star(k as f64 * 0.1).outlier_rad)
                .collect::<Vec<_>>()
        };
        let a = run();
        assert_eq!(a, run());
        // 1000 draws at 0.1: 100 expected, σ ≈ 9.5.
        assert!((70..=130).contains(&a.len()), "{}", a.len());
        for e in &a {
            approx::assert_relative_eq!(e.norm(), arcsec_to_rad(30.0), epsilon = 1e-15);
        }
    }

    #[test]
    fn gaps_dropouts_and_loss_of_lock_cover_their_windows() {
        let mut f = faults(
            "[[faults.imu_gap]]\nstart_s = 1\nend_s = 2\n[[faults.star_dropout]]\nstart_s = 1\nend_s = 2\n\
             [[faults.star_loss_of_lock]]\nstart_s = 3\nend_s = 4\n[[faults.imu_status]]\nstart_s = 5\nend_s = 6\nstatus = \"failed\"\n",
        );
        assert!(!f.imu_sample(0.99).dropped);
        assert!(f.imu_sample(1.0).dropped && f.imu_sample(1.99).dropped);
        assert!(!f.imu_sample(2.0).dropped);
        assert!(f.star(1.5).dropped && !f.star(2.5).dropped);
        assert!(f.star(3.5).lost_lock && !f.star(4.5).lost_lock);
        assert_eq!(f.imu_sample(5.5).status, 3);
        assert_eq!(f.imu_sample(6.5).status, 0);
    }

    #[test]
    fn restarts_and_clock_steps_take_effect_once_and_persist() {
        let mut f = faults(
            "[[faults.sensor_restart]]\nat_s = 10\nsensor = \"imu\"\nsample_index_step = -30000\n\
             [[faults.clock_step]]\nat_s = 20\nstep_s = -60\nsensors = [\"star_tracker\"]\n",
        );
        let before = f.imu_sample(9.0);
        assert_eq!(
            (before.reset_counters, before.sample_index_offset),
            (false, 0)
        );
        let at = f.imu_sample(10.0);
        assert_eq!((at.reset_counters, at.sample_index_offset), (true, -30000));
        let after = f.imu_sample(11.0);
        assert_eq!(
            (after.reset_counters, after.sample_index_offset),
            (false, -30000)
        );
        assert_eq!(after.tov_step_us, 0);
        assert_eq!(f.star(19.0).tov_step_us, 0);
        assert_eq!(f.star(20.5).tov_step_us, -60_000_000);
        assert_eq!(f.star(30.0).tov_step_us, -60_000_000);
        assert_eq!(offset_sample_index(100, -30000), 35636);
    }
}
