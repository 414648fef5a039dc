//! Pair building (paper §4): rates ω̂^g from bias-compensated IMU
//! increments and ω̂^a from star-tracker quaternions over the same
//! baseline, at the same time (see the module doc of
//! [`crate::estimator::calibration`] for why 10-s baselines).

use nalgebra::{UnitQuaternion, Vector3};

/// One pair of rates at the same moment: ω̂^g (IMU, in G, bias compensated)
/// and ω̂^a (AS, in A), both the mean over `duration` seconds centred on `tov`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatePair {
    /// Centre of the baseline (s).
    pub tov: f64,
    /// Mean IMU rate ω̂^g over the baseline, in G (rad/s).
    pub omega_g: Vector3<f64>,
    /// Mean star-tracker rate ω̂^a over the baseline, in A (rad/s).
    pub omega_a: Vector3<f64>,
    /// Averaging interval (s): the baseline N, or T_p for instantaneous rates.
    pub duration: f64,
}

/// Configuration of [`RatePairBuilder`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBuilderConfig {
    /// Baseline N between the two AS measurements of a pair (s; default 10).
    pub baseline: f64,
    /// IMU attitudes kept for AS measurements that arrive late (default 512,
    /// 4 s at 128 Hz).
    pub imu_history_samples: usize,
    /// An IMU time step longer than this is a gap (s; default 0.02).
    pub max_imu_step: f64,
    /// Consecutive AS measurements further apart than this restart the baseline
    /// (s; default 1.5).
    pub max_star_step: f64,
    /// The baseline restarts when the rate direction turns by more than this
    /// within it (rad; default 5°).
    pub max_direction_change: f64,
}

impl Default for PairBuilderConfig {
    fn default() -> Self {
        Self {
            baseline: 10.0,
            imu_history_samples: 512,
            max_imu_step: 0.02,
            max_star_step: 1.5,
            max_direction_change: 5.0f64.to_radians(),
        }
    }
}

/// Counters of the pair builder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairBuilderCounts {
    /// Pairs formed.
    pub pairs: u64,
    /// Baselines restarted for an IMU gap.
    pub imu_gaps: u64,
    /// Baselines restarted for a star-tracker gap.
    pub star_gaps: u64,
    /// Baselines restarted because the rate direction turned.
    pub direction_changes: u64,
    /// AS measurements older than the IMU history, or superseded while pending.
    pub stars_dropped: u64,
}

#[derive(Debug, Clone, Copy)]
struct Anchor {
    tov: f64,
    q_inertial_to_a: UnitQuaternion<f64>,
    q_inertial_to_g: UnitQuaternion<f64>,
}

/// Forms long-baseline rate pairs from bias-compensated IMU increments and AS
/// quaternions (see the module doc).
#[derive(Debug, Clone)]
pub struct RatePairBuilder {
    config: PairBuilderConfig,
    imu_times: Box<[f64]>,
    imu_attitudes: Box<[UnitQuaternion<f64>]>,
    /// Index of the oldest stored IMU attitude.
    head: usize,
    len: usize,
    /// Λ_g at the newest IMU sample (integral of the compensated increments).
    q_inertial_to_g: UnitQuaternion<f64>,
    pending_star: Option<(f64, UnitQuaternion<f64>)>,
    anchor: Option<Anchor>,
    previous_star: Option<(f64, UnitQuaternion<f64>)>,
    /// Rate of the first AS interval of the current baseline (in A).
    anchor_direction: Option<Vector3<f64>>,
    counts: PairBuilderCounts,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
/// Builder settings out of range.
pub enum PairBuilderConfigError {
    #[error("pair builder parameter `{0}` is out of range")]
    /// The named setting is out of its range.
    OutOfRange(&'static str),
}

impl RatePairBuilder {
    /// A builder; the settings are checked and the IMU history allocated.
    pub fn new(config: PairBuilderConfig) -> Result<Self, PairBuilderConfigError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(config.baseline) {
            return Err(PairBuilderConfigError::OutOfRange("baseline"));
        }
        if config.imu_history_samples < 2 {
            return Err(PairBuilderConfigError::OutOfRange("imu_history_samples"));
        }
        if !positive(config.max_imu_step) {
            return Err(PairBuilderConfigError::OutOfRange("max_imu_step"));
        }
        if !positive(config.max_star_step) {
            return Err(PairBuilderConfigError::OutOfRange("max_star_step"));
        }
        if !positive(config.max_direction_change) {
            return Err(PairBuilderConfigError::OutOfRange("max_direction_change"));
        }
        let capacity = config.imu_history_samples;
        Ok(Self {
            config,
            imu_times: vec![0.0; capacity].into_boxed_slice(),
            imu_attitudes: vec![UnitQuaternion::identity(); capacity].into_boxed_slice(),
            head: 0,
            len: 0,
            q_inertial_to_g: UnitQuaternion::identity(),
            pending_star: None,
            anchor: None,
            previous_star: None,
            anchor_direction: None,
            counts: PairBuilderCounts::default(),
        })
    }

    /// Pairs formed and baselines restarted.
    pub fn counts(&self) -> &PairBuilderCounts {
        &self.counts
    }

    /// Forgets the IMU history and the current baseline (IMU failure, re-init).
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.q_inertial_to_g = UnitQuaternion::identity();
        self.pending_star = None;
        self.restart_baseline();
    }

    fn restart_baseline(&mut self) {
        self.anchor = None;
        self.previous_star = None;
        self.anchor_direction = None;
    }

    /// Adds one IMU increment over (previous tov, `tov`], already compensated
    /// for the bias (rad, in G). Returns a pair when a pending AS measurement
    /// becomes covered and completes a baseline.
    pub fn push_imu(&mut self, tov: f64, dtheta_g: &Vector3<f64>) -> Option<RatePair> {
        if !(tov.is_finite() && dtheta_g.iter().all(|c| c.is_finite())) {
            self.counts.imu_gaps += 1;
            self.reset();
            return None;
        }
        match self.newest_imu_time() {
            Some(previous) if !(tov > previous && tov - previous <= self.config.max_imu_step) => {
                self.counts.imu_gaps += 1;
                self.reset();
                // The new sample only marks the start of the new history.
                self.store_imu(tov, UnitQuaternion::identity());
                return None;
            }
            Some(_) => {
                self.q_inertial_to_g *= UnitQuaternion::from_scaled_axis(*dtheta_g);
                self.q_inertial_to_g.renormalize_fast();
            }
            None => {
                // The first sample starts the history; its increment lies before it.
            }
        }
        let q = self.q_inertial_to_g;
        self.store_imu(tov, q);
        match self.pending_star {
            Some((star_tov, _)) if star_tov <= tov => {
                let (star_tov, q_star) = self.pending_star.take()?;
                self.process_star(star_tov, &q_star)
            }
            _ => None,
        }
    }

    /// Adds one valid AS measurement (I → A). Returns a pair when it completes
    /// a baseline.
    pub fn push_star(
        &mut self,
        tov: f64,
        q_inertial_to_a: &UnitQuaternion<f64>,
    ) -> Option<RatePair> {
        if !tov.is_finite() {
            self.counts.stars_dropped += 1;
            return None;
        }
        match self.newest_imu_time() {
            Some(newest) if tov > newest => {
                if self.pending_star.replace((tov, *q_inertial_to_a)).is_some() {
                    self.counts.stars_dropped += 1;
                }
                None
            }
            _ => self.process_star(tov, q_inertial_to_a),
        }
    }

    fn process_star(
        &mut self,
        tov: f64,
        q_inertial_to_a: &UnitQuaternion<f64>,
    ) -> Option<RatePair> {
        let Some(q_inertial_to_g) = self.imu_attitude_at(tov) else {
            self.counts.stars_dropped += 1;
            return None;
        };
        if let Some((previous_tov, q_previous)) = self.previous_star {
            let step = tov - previous_tov;
            if !(step > 0.0 && step <= self.config.max_star_step) {
                self.counts.star_gaps += 1;
                self.restart_baseline();
            } else if self.direction_changed(step, &q_previous, q_inertial_to_a) {
                self.counts.direction_changes += 1;
                self.restart_baseline();
            }
        }
        self.previous_star = Some((tov, *q_inertial_to_a));
        let Some(anchor) = self.anchor else {
            self.anchor = Some(Anchor {
                tov,
                q_inertial_to_a: *q_inertial_to_a,
                q_inertial_to_g,
            });
            return None;
        };
        let duration = tov - anchor.tov;
        if duration < self.config.baseline - 1e-3 {
            return None;
        }
        let omega_a = (anchor.q_inertial_to_a.inverse() * q_inertial_to_a).scaled_axis() / duration;
        let omega_g = (anchor.q_inertial_to_g.inverse() * q_inertial_to_g).scaled_axis() / duration;
        self.anchor = Some(Anchor {
            tov,
            q_inertial_to_a: *q_inertial_to_a,
            q_inertial_to_g,
        });
        self.anchor_direction = None;
        self.counts.pairs += 1;
        Some(RatePair {
            tov: anchor.tov + 0.5 * duration,
            omega_g,
            omega_a,
            duration,
        })
    }

    /// Compares the rate of the AS interval just completed with the first
    /// interval of the baseline.
    fn direction_changed(
        &mut self,
        step: f64,
        q_previous: &UnitQuaternion<f64>,
        q_current: &UnitQuaternion<f64>,
    ) -> bool {
        let interval_rate = (q_previous.inverse() * q_current).scaled_axis() / step;
        match self.anchor_direction {
            None => {
                self.anchor_direction = Some(interval_rate);
                false
            }
            Some(first) => first.angle(&interval_rate) > self.config.max_direction_change,
        }
    }

    /// Λ_g at `tov`, interpolated inside the IMU sample that contains it
    /// (constant rate within one sample).
    fn imu_attitude_at(&self, tov: f64) -> Option<UnitQuaternion<f64>> {
        let capacity = self.imu_times.len();
        let slot = |i: usize| (self.head + i) % capacity;
        if self.len == 0 || tov < self.imu_times[self.head] {
            return None;
        }
        for i in (1..self.len).rev() {
            let (earlier, later) = (slot(i - 1), slot(i));
            if tov >= self.imu_times[earlier] {
                let (t0, t1) = (self.imu_times[earlier], self.imu_times[later]);
                let fraction = ((tov - t0) / (t1 - t0)).clamp(0.0, 1.0);
                let q0 = self.imu_attitudes[earlier];
                let increment = (q0.inverse() * self.imu_attitudes[later]).scaled_axis();
                return Some(q0 * UnitQuaternion::from_scaled_axis(increment * fraction));
            }
        }
        // tov equals the oldest stored time.
        Some(self.imu_attitudes[self.head])
    }

    fn store_imu(&mut self, tov: f64, q: UnitQuaternion<f64>) {
        let capacity = self.imu_times.len();
        if self.len == capacity {
            self.head = (self.head + 1) % capacity;
            self.len -= 1;
        }
        let slot = (self.head + self.len) % capacity;
        self.imu_times[slot] = tov;
        self.imu_attitudes[slot] = q;
        self.len += 1;
    }

    fn newest_imu_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.imu_times[(self.head + self.len - 1) % self.imu_times.len()])
    }
}
