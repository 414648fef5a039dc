//! A short, fixed-capacity history of the attitude estimate at the IMU points
//! t_s, so that a star-tracker measurement, which is valid at an arbitrary
//! time t_a and arrives late, is compared with the estimate *at t_a*
//! (paper §3: the observer corrects at the AS time of validity, not at an assumed grid point).
//!
//! Between two stored points the attitude is interpolated with a cubic
//! Hermite curve of the body-frame rotation vector r(s) from the earlier
//! point, with r(0) = 0, r(1) = log(Λ̃_j ∘ Λ_j+1) and end slopes from the
//! stored rates (Bortz: ṙ ≈ ω + ½ r × ω). Points are 1/128 s apart, so the
//! interpolation error is far below a micro-arcsecond at the rates where
//! star-tracker corrections are allowed (< 1 deg/s).
//!
//! A correction of the current estimate is, by construction of the
//! transport Λ̂'(t) = Λ̂(t) ∘ R̃ ∘ ΔP ∘ R, a left multiplication of the whole
//! trajectory by one inertial-frame rotation; [`EstimateHistory::rotate_inertial`]
//! applies it to the stored points too, so that a later measurement that is
//! older than the latest correction still sees a consistent estimate.

use crate::estimator::attitude::rotation::{
    quaternion_from_rotation_vector, rotation_vector_from_quaternion,
};
use nalgebra::{UnitQuaternion, Vector3};

/// Points kept: 4 s at 128 Hz.
pub const HISTORY_CAPACITY: usize = 512;

/// One stored estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HistoryPoint {
    /// Time the estimate is of (s, vehicle time).
    pub time: f64,
    /// Λ̂ at `time`.
    pub q_inertial_to_body: UnitQuaternion<f64>,
    /// Compensated body rate ω̂ (rad/s).
    pub omega_body: Vector3<f64>,
}

/// Ring buffer of [`HistoryPoint`]s with strictly increasing times.
#[derive(Debug, Clone)]
pub struct EstimateHistory {
    points: [HistoryPoint; HISTORY_CAPACITY],
    /// Index of the oldest point.
    head: usize,
    len: usize,
}

impl Default for EstimateHistory {
    fn default() -> Self {
        Self::new()
    }
}

impl EstimateHistory {
    /// An empty history (capacity allocated once).
    pub fn new() -> EstimateHistory {
        EstimateHistory {
            points: [HistoryPoint {
                time: f64::NEG_INFINITY,
                q_inertial_to_body: UnitQuaternion::identity(),
                omega_body: Vector3::zeros(),
            }; HISTORY_CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// Forget every point.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    /// Points stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No point stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn get(&self, logical: usize) -> &HistoryPoint {
        &self.points[(self.head + logical) % HISTORY_CAPACITY]
    }

    /// The oldest point kept.
    pub fn oldest(&self) -> Option<&HistoryPoint> {
        (self.len > 0).then(|| self.get(0))
    }

    /// The newest point.
    pub fn newest(&self) -> Option<&HistoryPoint> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// Append a point; a time not after the newest one clears the history
    /// first (a restart), so times stay strictly increasing.
    pub fn push(&mut self, point: HistoryPoint) {
        if let Some(newest) = self.newest() {
            if point.time <= newest.time {
                self.clear();
            }
        }
        if self.len == HISTORY_CAPACITY {
            self.points[self.head] = point;
            self.head = (self.head + 1) % HISTORY_CAPACITY;
        } else {
            let index = (self.head + self.len) % HISTORY_CAPACITY;
            self.points[index] = point;
            self.len += 1;
        }
    }

    /// The estimate at `time`, interpolated; `None` outside the stored span.
    pub fn at(&self, time: f64) -> Option<HistoryPoint> {
        let oldest = self.oldest()?;
        let newest = self.newest()?;
        if !(time >= oldest.time && time <= newest.time) {
            return None;
        }
        // Binary search for the last point with t ≤ time.
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while lo < hi {
            let mid = (lo + hi).div_ceil(2);
            if self.get(mid).time <= time {
                lo = mid;
            } else {
                hi = mid - 1;
            }
        }
        let a = self.get(lo);
        if lo + 1 == self.len || a.time >= time {
            return Some(*a);
        }
        Some(interpolate(a, self.get(lo + 1), time))
    }

    /// Left-multiply every stored attitude by an inertial-frame rotation.
    pub fn rotate_inertial(&mut self, dq_inertial: &UnitQuaternion<f64>) {
        for i in 0..self.len {
            let index = (self.head + i) % HISTORY_CAPACITY;
            let p = &mut self.points[index];
            p.q_inertial_to_body = dq_inertial * p.q_inertial_to_body;
        }
    }
}

fn interpolate(a: &HistoryPoint, b: &HistoryPoint, time: f64) -> HistoryPoint {
    let dt = b.time - a.time;
    let s = (time - a.time) / dt;
    let r1 =
        rotation_vector_from_quaternion(&(a.q_inertial_to_body.inverse() * b.q_inertial_to_body));
    let m0 = a.omega_body * dt;
    let m1 = (b.omega_body + r1.cross(&b.omega_body) * 0.5) * dt;
    let s2 = s * s;
    let s3 = s2 * s;
    let r = m0 * (s3 - 2.0 * s2 + s) + r1 * (3.0 * s2 - 2.0 * s3) + m1 * (s3 - s2);
    HistoryPoint {
        time,
        q_inertial_to_body: a.q_inertial_to_body * quaternion_from_rotation_vector(&r),
        omega_body: a.omega_body * (1.0 - s) + b.omega_body * s,
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::error_angle;

    use crate::units::ARCSEC;

    /// Truth with a slowly turning rate: ω(t) = (a, b·cos t, c), integrated by
    /// small exact steps would be costly; use a rotation about a fixed axis
    /// composed with a fixed-axis spin, whose rate is known in closed form:
    /// Λ(t) = exp(e1·α t) ∘ exp(e2·β t), ω = Λ̃ Λ̇·2 = R(e2,βt)ᵀ e1 α + e2 β.
    fn truth(t: f64) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let alpha = 0.6f64.to_radians();
        let beta = 0.8f64.to_radians();
        let e1 = Vector3::new(0.0, 0.6, 0.8);
        let e2 = Vector3::new(1.0, 0.0, 0.0);
        let q2 = quaternion_from_rotation_vector(&(e2 * beta * t));
        let q = quaternion_from_rotation_vector(&(e1 * alpha * t)) * q2;
        let omega = q2.inverse_transform_vector(&(e1 * alpha)) + e2 * beta;
        (q, omega)
    }

    fn filled(count: usize) -> EstimateHistory {
        let mut h = EstimateHistory::new();
        for s in 0..count {
            let t = 100.0 + s as f64 / 128.0;
            let (q, omega) = truth(t);
            h.push(HistoryPoint {
                time: t,
                q_inertial_to_body: q,
                omega_body: omega,
            });
        }
        h
    }

    #[test]
    fn interpolates_between_points_to_micro_arcseconds() {
        let h = filled(300);
        let mut worst: f64 = 0.0;
        for i in 0..1000 {
            let t = 100.0 + 0.37 + i as f64 * 1.7e-3;
            let p = h.at(t).unwrap();
            worst = worst.max(error_angle(&p.q_inertial_to_body, &truth(t).0));
        }
        println!("worst interpolation error {:.3e} arcsec", worst / ARCSEC);
        assert!(worst < 1e-6 * ARCSEC);
    }

    #[test]
    fn exact_at_points_and_none_outside() {
        let h = filled(10);
        let t = 100.0 + 3.0 / 128.0;
        assert_eq!(h.at(t).unwrap().q_inertial_to_body, truth(t).0);
        assert!(h.at(99.0).is_none());
        assert!(h.at(100.0 + 10.0 / 128.0).is_none());
        assert!(h.at(100.0 + 9.0 / 128.0).is_some());
    }

    #[test]
    fn wraps_at_capacity_keeping_the_newest() {
        let h = filled(HISTORY_CAPACITY + 50);
        assert_eq!(h.len(), HISTORY_CAPACITY);
        assert_eq!(h.oldest().unwrap().time, 100.0 + 50.0 / 128.0);
        assert_eq!(
            h.newest().unwrap().time,
            100.0 + (HISTORY_CAPACITY + 49) as f64 / 128.0
        );
        let t = 100.0 + 300.5 / 128.0;
        assert!(error_angle(&h.at(t).unwrap().q_inertial_to_body, &truth(t).0) < 1e-6 * ARCSEC);
    }

    #[test]
    fn time_going_backwards_restarts() {
        let mut h = filled(20);
        h.push(HistoryPoint {
            time: 50.0,
            q_inertial_to_body: UnitQuaternion::identity(),
            omega_body: Vector3::zeros(),
        });
        assert_eq!(h.len(), 1);
    }

    #[test]
    fn inertial_rotation_applies_to_every_point() {
        let mut h = filled(40);
        let c = quaternion_from_rotation_vector(&Vector3::new(1e-5, 0.0, -2e-5));
        h.rotate_inertial(&c);
        let t = 100.0 + 17.25 / 128.0;
        let expected = c * truth(t).0;
        assert!(error_angle(&h.at(t).unwrap().q_inertial_to_body, &expected) < 1e-6 * ARCSEC);
    }
}
