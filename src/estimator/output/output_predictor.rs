//! The current-time output: the estimate carried forward from the
//! integration front to the newest IMU sample, beside the delayed output.
//!
//! Not in the paper. Every output of the paper's pipeline is (D + n)·T_q old
//! when it leaves (156.25 ms with the defaults): the two-pass filter needs n
//! samples past a point and the output filter D more. A control loop wants
//! the attitude *now*. PX4's EKF2 solves the same problem with its output
//! predictor (`output_predictor.cpp`: `calculateOutputStates` integrates the
//! newest IMU delta angles, `correctOutputStates` compares the stored output
//! at the delayed fusion horizon with the filter and feeds a fraction of the
//! error back into every following delta angle). This is that idea, for the
//! attitude only, with two differences that the small state allows:
//!
//! - The target is exact, not fed back: Λ_target = Λ̂_front ∘ Π exp(î_s/2)
//!   over the samples s after the front, each î_s = k(Ŝ^Δ)ᵀ(ĩ_s − b̂T_q) the
//!   raw increment compensated with the m̂, Ŝ^Δ, b̂ in use *now* (paper §3's
//!   compensation, applied per sample instead of to the spline). It is
//!   recomputed whenever the front moves (a new main interval, a star-tracker
//!   correction); at most 3n + 2n + 1 samples lie between front and newest.
//! - The complementary correction is an offset that decays, not a delayed
//!   feedback: the output is Λ_out = Λ_target ∘ exp(δ/2). When the target
//!   jumps by a correction J (body frame), δ absorbs −J so Λ_out does not
//!   step, then δ ← δ·e^(−T_q/τ) per sample: the output reaches the target
//!   with the exact first-order time constant τ. PX4 must keep its gain
//!   below 0.5·T_q/delay because its error is measured one delay late; here
//!   the error is known at once, so there is no loop to destabilise.
//!
//! Time constant τ = T_p (the output period, 0.125 s by default): a
//! star-tracker correction step then reaches a control loop spread over the
//! same time as the delayed output's triangular FIR spreads it (D samples
//! either side), so the rate a derivative term sees is no larger than from
//! the delayed output; and e^(−T_s/τ) = e^(−8) of a correction is left when
//! the next measurement (T_s = 1 s) arrives, so corrections do not pile up.
//! A shorter τ would pass the observer's steps almost raw; a longer one
//! would leave the output behind its own estimate after each correction.
//!
//! Time of validity: the newest IMU sample's, so the output trails the
//! newest sample by zero IMU periods when it is formed. The rate is the
//! newest compensated increment over T_q (unsmoothed: the gyro's own noise,
//! 0.001″ per sample in the paper's IMU, i.e. 0.13″/s rms).
//!
//! Fixed capacity, no allocation: increments live in a ring of
//! [`PREDICTOR_RING`] samples.

use crate::estimator::attitude::rotation::{
    quaternion_from_rotation_vector, renormalised, rotation_vector_from_quaternion,
};
use crate::estimator::imu::compensation::Compensation;
use crate::estimator::types::Mode;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Raw increments kept between the front and the newest sample (≥ 3n + 2n +
/// the bridged gap, with n ≤ 8).
pub const PREDICTOR_RING: usize = 64;

/// One current-time output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentAttitude {
    /// Time of validity: the newest IMU sample's (s, vehicle time).
    pub tov: f64,
    /// Λ̂ at `tov`: inertial basis I to body basis B.
    pub q_inertial_to_body: UnitQuaternion<f64>,
    /// Angular rate of B with respect to I, in B (rad/s): the newest
    /// compensated increment over T_q.
    pub omega_body: Vector3<f64>,
    /// How far the output still is from its target, |δ| (rad): the part of
    /// the latest corrections not yet passed on.
    pub pending_correction: f64,
    /// Estimator mode when the output was formed.
    pub mode: Mode,
}

/// The integration front the prediction starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// Sequence number of the IMU sample at the front.
    pub seq: u64,
    /// Λ̂ at the front.
    pub q_inertial_to_body: UnitQuaternion<f64>,
}

/// The current-time predictor (see the module doc).
#[derive(Debug, Clone)]
pub struct OutputPredictor {
    imu_period: f64,
    /// e^(−T_q/τ): the offset kept per sample.
    decay_per_sample: f64,
    raw_g: [Vector3<f64>; PREDICTOR_RING],
    /// Newest sample pushed: (seq, tov).
    newest: Option<(u64, f64)>,
    /// Oldest sequence number the ring still holds contiguously.
    oldest_held: u64,
    anchor: Option<Anchor>,
    q_target: UnitQuaternion<f64>,
    /// δ: Λ_out = Λ_target ∘ exp(δ/2), body frame (rad).
    offset_body: Vector3<f64>,
    omega_body: Vector3<f64>,
}

impl OutputPredictor {
    /// A predictor for IMU period `imu_period` (s) and time constant
    /// `time_constant` (s); both positive (the estimator passes T_q and T_p,
    /// already range-checked in its configuration).
    pub fn new(imu_period: f64, time_constant: f64) -> OutputPredictor {
        OutputPredictor {
            imu_period,
            decay_per_sample: (-imu_period / time_constant).exp(),
            raw_g: [Vector3::zeros(); PREDICTOR_RING],
            newest: None,
            oldest_held: 0,
            anchor: None,
            q_target: UnitQuaternion::identity(),
            offset_body: Vector3::zeros(),
            omega_body: Vector3::zeros(),
        }
    }

    /// Forget everything (the attitude chain restarted).
    pub fn reset(&mut self) {
        self.newest = None;
        self.anchor = None;
        self.offset_body = Vector3::zeros();
    }

    /// The front the current target was built from.
    pub fn anchor(&self) -> Option<Anchor> {
        self.anchor
    }

    /// Take in the raw increment ĩ_s (in G) of sample `seq`, valid at `tov`,
    /// and carry the output forward with it. Samples must be contiguous
    /// (the estimator bridges or restarts before this is called).
    pub fn push(&mut self, seq: u64, tov: f64, raw_g: &Vector3<f64>, compensation: &Compensation) {
        match self.newest {
            Some((last, _)) if seq == last + 1 => {}
            _ => {
                // A new stream: nothing before it can be used.
                self.anchor = None;
                self.offset_body = Vector3::zeros();
                self.oldest_held = seq;
            }
        }
        self.raw_g[slot(seq)] = *raw_g;
        self.newest = Some((seq, tov));
        self.oldest_held = self
            .oldest_held
            .max((seq + 1).saturating_sub(PREDICTOR_RING as u64));
        let increment = self.compensated(raw_g, &compensation.g_to_body(), compensation);
        self.omega_body = increment / self.imu_period;
        if self.anchor.is_some() {
            self.q_target =
                renormalised(&(self.q_target * quaternion_from_rotation_vector(&increment)));
            self.offset_body *= self.decay_per_sample;
        }
    }

    /// The integration front moved (or was corrected): rebuild the target
    /// from it with the compensation in use, and absorb the jump into the
    /// offset so the output does not step. A first anchor (or one the ring
    /// cannot reach) starts the output at the target.
    pub fn rebase(&mut self, anchor: Anchor, compensation: &Compensation) {
        let Some((newest_seq, _)) = self.newest else {
            return;
        };
        if anchor.seq > newest_seq || anchor.seq + 1 < self.oldest_held {
            self.anchor = None;
            return;
        }
        let g_to_body = compensation.g_to_body();
        let mut q_target = anchor.q_inertial_to_body;
        for seq in anchor.seq + 1..=newest_seq {
            let increment = self.compensated(&self.raw_g[slot(seq)], &g_to_body, compensation);
            q_target *= quaternion_from_rotation_vector(&increment);
        }
        let q_target = renormalised(&q_target);
        if self.anchor.is_some() {
            let q_out = self.q_output();
            self.offset_body = rotation_vector_from_quaternion(&(q_target.inverse() * q_out));
        } else {
            self.offset_body = Vector3::zeros();
        }
        self.q_target = q_target;
        self.anchor = Some(anchor);
    }

    /// The current-time output at the newest sample, once anchored.
    pub fn current(&self, mode: Mode) -> Option<CurrentAttitude> {
        self.anchor?;
        let (_, tov) = self.newest?;
        Some(CurrentAttitude {
            tov,
            q_inertial_to_body: self.q_output(),
            omega_body: self.omega_body,
            pending_correction: self.offset_body.norm(),
            mode,
        })
    }

    fn q_output(&self) -> UnitQuaternion<f64> {
        renormalised(&(self.q_target * quaternion_from_rotation_vector(&self.offset_body)))
    }

    /// î = k(Ŝ^Δ)ᵀ(ĩ − b̂T_q), in B.
    /// `g_to_body` is `compensation.g_to_body()`, computed once per call of
    /// the caller (it inverts M̂ under the full gyro model).
    fn compensated(
        &self,
        raw_g: &Vector3<f64>,
        g_to_body: &Matrix3<f64>,
        compensation: &Compensation,
    ) -> Vector3<f64> {
        g_to_body * (raw_g - compensation.bias_g * self.imu_period)
    }
}

fn slot(seq: u64) -> usize {
    (seq % PREDICTOR_RING as u64) as usize
}

#[cfg(test)]
// The exact comparison is of an exactly representable time (12/128 s).
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::error_angle;
    use crate::estimator::imu::compensation::ScaleModel;

    const T_Q: f64 = 1.0 / 128.0;
    const TAU: f64 = 0.125;

    fn anchor(seq: u64, q_inertial_to_body: UnitQuaternion<f64>) -> Anchor {
        Anchor {
            seq,
            q_inertial_to_body,
        }
    }

    fn compensation() -> Compensation {
        Compensation::identity(ScaleModel::ExactInverse)
    }

    fn constant_rate() -> Vector3<f64> {
        Vector3::new(1e-3, -2e-3, 5e-4)
    }

    /// The exact attitude after `samples` samples at constant body rate.
    fn truth(q0: &UnitQuaternion<f64>, samples: u64) -> UnitQuaternion<f64> {
        q0 * quaternion_from_rotation_vector(&(constant_rate() * T_Q * samples as f64))
    }

    #[test]
    fn no_output_before_the_first_anchor() {
        let mut p = OutputPredictor::new(T_Q, TAU);
        p.push(0, 0.0, &constant_rate(), &compensation());
        assert!(p.current(Mode::AstroCorrected).is_none());
    }

    #[test]
    fn carries_the_front_to_the_newest_sample_exactly_at_constant_rate() {
        let mut p = OutputPredictor::new(T_Q, TAU);
        let c = compensation();
        let q0 = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
        let increment = constant_rate() * T_Q;
        for seq in 0..=12 {
            p.push(seq, seq as f64 * T_Q, &increment, &c);
        }
        p.rebase(anchor(0, q0), &c);
        let out = p.current(Mode::AstroCorrected).unwrap();
        assert_eq!(out.tov, 12.0 * T_Q);
        // Constant-axis rotation: the product of increments is exact.
        assert!(error_angle(&out.q_inertial_to_body, &truth(&q0, 12)) < 1e-14);
        for seq in 13..=40 {
            p.push(seq, seq as f64 * T_Q, &increment, &c);
        }
        let out = p.current(Mode::AstroCorrected).unwrap();
        assert!(error_angle(&out.q_inertial_to_body, &truth(&q0, 40)) < 1e-13);
        assert!((out.omega_body - constant_rate()).norm() < 1e-15);
    }

    #[test]
    fn a_corrected_front_moves_the_output_without_a_step_then_with_time_constant_tau() {
        let mut p = OutputPredictor::new(T_Q, TAU);
        let c = compensation();
        let zero = Vector3::zeros();
        for seq in 0..=8 {
            p.push(seq, seq as f64 * T_Q, &zero, &c);
        }
        p.rebase(anchor(0, UnitQuaternion::identity()), &c);
        // The front is corrected by 1e-6 rad about x.
        let jump = Vector3::new(1e-6, 0.0, 0.0);
        let corrected = quaternion_from_rotation_vector(&jump);
        let before = p.current(Mode::AstroCorrected).unwrap().q_inertial_to_body;
        p.rebase(anchor(4, corrected), &c);
        let after = p.current(Mode::AstroCorrected).unwrap();
        assert!(error_angle(&before, &after.q_inertial_to_body) < 1e-15);
        assert!((after.pending_correction - 1e-6).abs() < 1e-15);
        // After τ/T_q = 16 samples, e^−1 of the jump is left.
        for seq in 9..=24 {
            p.push(seq, seq as f64 * T_Q, &zero, &c);
        }
        let out = p.current(Mode::AstroCorrected).unwrap();
        let left = error_angle(&out.q_inertial_to_body, &corrected);
        assert!((left - 1e-6 * (-1.0f64).exp()).abs() < 1e-12, "left {left}");
    }

    #[test]
    fn a_broken_stream_drops_the_anchor() {
        let mut p = OutputPredictor::new(T_Q, TAU);
        let c = compensation();
        let zero = Vector3::zeros();
        p.push(0, 0.0, &zero, &c);
        p.push(1, T_Q, &zero, &c);
        p.rebase(anchor(0, UnitQuaternion::identity()), &c);
        assert!(p.current(Mode::AstroCorrected).is_some());
        p.push(5, 5.0 * T_Q, &zero, &c);
        assert!(p.current(Mode::AstroCorrected).is_none());
        // A front the ring no longer holds cannot anchor it.
        for seq in 6..6 + PREDICTOR_RING as u64 + 2 {
            p.push(seq, seq as f64 * T_Q, &zero, &c);
        }
        p.rebase(anchor(5, UnitQuaternion::identity()), &c);
        assert!(p.anchor().is_none());
    }

    #[test]
    fn the_bias_in_use_is_removed_from_every_increment() {
        let mut p = OutputPredictor::new(T_Q, TAU);
        let mut c = compensation();
        c.bias_g = Vector3::new(2e-5, 0.0, -1e-5);
        let raw = (constant_rate() + c.bias_g) * T_Q;
        for seq in 0..=20 {
            p.push(seq, seq as f64 * T_Q, &raw, &c);
        }
        p.rebase(anchor(0, UnitQuaternion::identity()), &c);
        let out = p.current(Mode::InertialOnly).unwrap();
        let q_true = truth(&UnitQuaternion::identity(), 20);
        assert!(error_angle(&out.q_inertial_to_body, &q_true) < 1e-14);
    }
}
