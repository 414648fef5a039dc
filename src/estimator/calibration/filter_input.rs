//! Feeding the calibration filter in time order: the raw increments wait in
//! a fixed ring until a star-tracker measurement needs the filter at its
//! time of validity t_a (measurements reach the core ≈ 0.05–1 s after t_a,
//! after the increments that follow it). The increment that straddles t_a
//! is split in proportion to time (the rate is constant within one T_q to
//! far below the noise), so the update happens exactly at t_a.
//!
//! A measurement older than the filter's front is counted and dropped; a
//! gap in the increments (more than 2.5 T_q between times of validity: the
//! core bridges only short gaps with synthetic increments before this) loses
//! the filter's attitude, and the next measurement initialises it again
//! (bias and calibration, and their covariance, are kept).

use super::augmented_filter::CalibrationFilter;
use nalgebra::{UnitQuaternion, Vector3};

/// Increments kept: 2 s at 128 Hz, more than the core's star latency.
pub const INCREMENT_RING: usize = 256;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Increment {
    /// End of the increment's interval (s).
    tov: f64,
    /// Raw Δθ_m in G (rad).
    dtheta_g: Vector3<f64>,
    /// Its duration (s).
    duration: f64,
}

/// Counters of the filter input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FilterInputCounts {
    /// Measurements fused.
    pub updates: u64,
    /// Refused by the χ² gate.
    pub gated: u64,
    /// Older than the filter's front.
    pub late: u64,
    /// Attitude lost at an increment gap.
    pub gaps: u64,
}

/// The ring of raw increments and the filter it feeds.
#[derive(Debug, Clone)]
pub struct FilterInput {
    ring: [Increment; INCREMENT_RING],
    head: usize,
    len: usize,
    imu_period: f64,
    /// Time of validity of the last increment pushed.
    last_tov: Option<f64>,
    /// The filter's front (end of the last increment integrated).
    front_tov: Option<f64>,
    /// Time of validity of the last measurement that updated an attitude
    /// the filter already had (not one that initialised it).
    last_update_tov: Option<f64>,
    /// The filter.
    pub filter: CalibrationFilter,
    /// What happened to the inputs.
    pub counts: FilterInputCounts,
}

impl FilterInput {
    /// An empty ring in front of `filter`.
    pub fn new(filter: CalibrationFilter, imu_period: f64) -> FilterInput {
        FilterInput {
            ring: [Increment {
                tov: 0.0,
                dtheta_g: Vector3::zeros(),
                duration: 0.0,
            }; INCREMENT_RING],
            head: 0,
            len: 0,
            imu_period,
            last_tov: None,
            front_tov: None,
            last_update_tov: None,
            filter,
            counts: FilterInputCounts::default(),
        }
    }

    /// One raw increment over (tov − T_q, tov].
    pub fn push_imu(&mut self, tov: f64, dtheta_g: &Vector3<f64>) {
        if self
            .last_tov
            .is_some_and(|last| !(tov - last > 0.0 && tov - last <= 2.5 * self.imu_period))
        {
            self.break_chain();
        }
        self.last_tov = Some(tov);
        if self.len == INCREMENT_RING {
            self.integrate_oldest();
        }
        let slot = (self.head + self.len) % INCREMENT_RING;
        self.ring[slot] = Increment {
            tov,
            dtheta_g: *dtheta_g,
            duration: self.imu_period,
        };
        self.len += 1;
    }

    /// A measurement of head `head` (0-based) valid at `tov`, its configured
    /// mounting off (Λ^S_m ∘ q̃_BS): integrate up to it, then update.
    pub fn push_star(&mut self, tov: f64, head: usize, q_configured_body: &UnitQuaternion<f64>) {
        if self.front_tov.is_some_and(|front| tov < front) {
            self.counts.late += 1;
            return;
        }
        while self.len > 0 {
            let oldest = self.ring[self.head];
            if oldest.tov <= tov {
                self.integrate_oldest();
                continue;
            }
            let start = oldest.tov - oldest.duration;
            if start < tov {
                // Split the straddling increment at t_a.
                let fraction = (tov - start) / oldest.duration;
                self.filter
                    .propagate(&(oldest.dtheta_g * fraction), tov - start);
                let rest = &mut self.ring[self.head];
                rest.dtheta_g *= 1.0 - fraction;
                rest.duration = rest.tov - tov;
            }
            break;
        }
        // No increment reaches t_a yet: the measurement is ahead of the IMU
        // (at most by the tracker's latency); it is used at the front.
        self.front_tov = Some(tov);
        let had_attitude = self.filter.has_attitude();
        match self.filter.update(head, q_configured_body) {
            Ok(_) => {
                self.counts.updates += 1;
                self.last_update_tov = had_attitude.then_some(tov);
            }
            Err(_) => {
                self.counts.gated += 1;
                self.last_update_tov = None;
            }
        }
    }

    /// The filter's attitude and its 1σ per body axis (rad) if its last
    /// measurement, valid at `tov`, updated it (None if that measurement
    /// was gated, initialised the attitude, or was another).
    pub fn attitude_updated_at(&self, tov: f64) -> Option<(UnitQuaternion<f64>, Vector3<f64>)> {
        if self.last_update_tov != Some(tov) {
            return None;
        }
        let q = self.filter.q_inertial_to_body()?;
        Some((q, self.filter.attitude_sigma_body()))
    }

    fn integrate_oldest(&mut self) {
        let oldest = self.ring[self.head];
        self.head = (self.head + 1) % INCREMENT_RING;
        self.len -= 1;
        self.filter.propagate(&oldest.dtheta_g, oldest.duration);
        self.front_tov = Some(oldest.tov);
    }

    /// The increments stopped or jumped: drop what is buffered, lose the
    /// attitude (not the calibration).
    pub fn break_chain(&mut self) {
        self.len = 0;
        self.front_tov = None;
        self.last_tov = None;
        self.last_update_tov = None;
        if self.filter.has_attitude() {
            self.counts.gaps += 1;
        }
        self.filter.lose_attitude();
    }
}
