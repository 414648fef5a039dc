//! Attitude of the body B with respect to the orbital frame O as roll φ₁, yaw
//! φ₂ and pitch φ₃ "in sequence 312" (paper §2).
//!
//! Mapping, following the index convention of the paper (angle φᵢ is a
//! rotation about axis i of the orbital frame of [`crate::estimator::output::orbit`], whose
//! axes are x along the velocity, y along the radius vector (zenith), z along
//! the negative orbit normal):
//! - roll  φ₁ about axis 1, x (velocity);
//! - yaw   φ₂ about axis 2, y (local vertical);
//! - pitch φ₃ about axis 3, z (orbit normal), positive nose (x) up.
//!
//! "312" is the order of the rotations turning O into B: first pitch φ₃ about
//! z, then roll φ₁ about the once-rotated x′, then yaw φ₂ about the twice-rotated
//! y″ (intrinsic rotations). With the project's convention
//! (`q_orbital_to_body.transform_vector(&v_body) = v_orbital`):
//!
//! ```text
//! q_orbital_to_body = q_z(φ₃) ∘ q_x(φ₁) ∘ q_y(φ₂),   R = R_z(φ₃) R_x(φ₁) R_y(φ₂)
//!
//!     | c₃c₂ − s₃s₁s₂   −s₃c₁   c₃s₂ + s₃s₁c₂ |
//! R = | s₃c₂ + c₃s₁s₂    c₃c₁   s₃s₂ − c₃s₁c₂ |
//!     | −c₁s₂             s₁      c₁c₂         |
//! ```
//! so φ₁ = atan2(R₃₂, √(R₁₂² + R₂₂²)) ∈ [−π/2, π/2], φ₂ = atan2(−R₃₁, R₃₃),
//! φ₃ = atan2(−R₁₂, R₂₂). The sequence is singular at φ₁ = ±90° (yaw and
//! pitch turn about the same axis); there only φ₃ ± φ₂ is defined and we
//! report φ₂ = 0. All angles in rad.
//!
//! The attitude to O from the estimator's Λ = `q_inertial_to_body` is
//! `q_orbital_to_body = q̃_inertial_to_orbital ∘ q_inertial_to_body`.
//!
//! ```
//! use ads_gateway::estimator::output::euler312::{angles_from_q_orbital_to_body, q_orbital_to_body_from_angles, RollYawPitch};
//!
//! let angles = RollYawPitch { roll: 0.1, yaw: -0.2, pitch: 0.3 };
//! let q_orbital_to_body = q_orbital_to_body_from_angles(&angles);
//! let back = angles_from_q_orbital_to_body(&q_orbital_to_body);
//! assert!((back.roll - 0.1).abs() < 1e-12 && (back.yaw + 0.2).abs() < 1e-12);
//! ```

use nalgebra::{UnitQuaternion, Vector3};

/// Below this |cos φ₁| the sequence is treated as singular (φ₂ := 0). Away
/// from it φ₂ keeps ~1e-16/|cos φ₁| rad precision, and φ₃ is taken from the
/// well-conditioned φ₃ ± φ₂ so that the rotation is always reproduced to
/// ~1e-15 rad.
const GIMBAL_LOCK_COS_ROLL: f64 = 1e-10;

/// Roll φ₁, yaw φ₂, pitch φ₃ of B relative to O, sequence 3-1-2 (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RollYawPitch {
    /// φ1: roll (rad).
    pub roll: f64,
    /// φ2: yaw (rad).
    pub yaw: f64,
    /// φ3: pitch (rad).
    pub pitch: f64,
}

impl RollYawPitch {
    /// `[roll, yaw, pitch]`, the layout of `AttitudeOutput::roll_yaw_pitch_orbital`.
    pub fn to_array(self) -> [f64; 3] {
        [self.roll, self.yaw, self.pitch]
    }
}

/// q_z(φ₃) ∘ q_x(φ₁) ∘ q_y(φ₂).
pub fn q_orbital_to_body_from_angles(angles: &RollYawPitch) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::z() * angles.pitch)
        * UnitQuaternion::from_scaled_axis(Vector3::x() * angles.roll)
        * UnitQuaternion::from_scaled_axis(Vector3::y() * angles.yaw)
}

/// Inverse of [`q_orbital_to_body_from_angles`] (see the module doc for the ranges).
pub fn angles_from_q_orbital_to_body(q_orbital_to_body: &UnitQuaternion<f64>) -> RollYawPitch {
    let r = q_orbital_to_body.to_rotation_matrix();
    let r = r.matrix();
    let cos_roll = r[(0, 1)].hypot(r[(1, 1)]);
    let sin_roll = r[(2, 1)];
    let roll = sin_roll.atan2(cos_roll);
    // φ₃ ± φ₂ is well conditioned where φ₃ and φ₂ separately are not:
    // R₂₁ + R₁₃ = (1 + s₁) sin(φ₃ + φ₂), R₁₁ − R₂₃ = (1 + s₁) cos(φ₃ + φ₂),
    // R₂₁ − R₁₃ = (1 − s₁) sin(φ₃ − φ₂), R₁₁ + R₂₃ = (1 − s₁) cos(φ₃ − φ₂).
    let pitch_plus_sign_yaw = if sin_roll >= 0.0 {
        (r[(1, 0)] + r[(0, 2)]).atan2(r[(0, 0)] - r[(1, 2)])
    } else {
        (r[(1, 0)] - r[(0, 2)]).atan2(r[(0, 0)] + r[(1, 2)])
    };
    let yaw = if cos_roll < GIMBAL_LOCK_COS_ROLL {
        0.0
    } else {
        (-r[(2, 0)]).atan2(r[(2, 2)])
    };
    // Pitch from the well-conditioned combination, so that near the
    // singularity the rotation is reproduced even when φ₂, φ₃ are not.
    let pitch = wrap_to_pi(pitch_plus_sign_yaw - sin_roll.signum() * yaw);
    RollYawPitch { roll, yaw, pitch }
}

/// Wraps an angle to (−π, π].
fn wrap_to_pi(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(std::f64::consts::TAU);
    if wrapped > std::f64::consts::PI {
        wrapped - std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// q_orbital_to_body = q̃_inertial_to_orbital ∘ q_inertial_to_body.
pub fn q_orbital_to_body(
    q_inertial_to_orbital: &UnitQuaternion<f64>,
    q_inertial_to_body: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    q_inertial_to_orbital.inverse() * q_inertial_to_body
}

/// Roll, yaw, pitch of B relative to O from the two inertial attitudes.
pub fn roll_yaw_pitch_orbital(
    q_inertial_to_orbital: &UnitQuaternion<f64>,
    q_inertial_to_body: &UnitQuaternion<f64>,
) -> RollYawPitch {
    angles_from_q_orbital_to_body(&q_orbital_to_body(
        q_inertial_to_orbital,
        q_inertial_to_body,
    ))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn assert_angles_eq(a: &RollYawPitch, b: &RollYawPitch, epsilon: f64) {
        assert_abs_diff_eq!(a.roll, b.roll, epsilon = epsilon);
        assert_abs_diff_eq!(a.yaw, b.yaw, epsilon = epsilon);
        assert_abs_diff_eq!(a.pitch, b.pitch, epsilon = epsilon);
    }

    #[test]
    fn single_axis_rotations_map_to_their_angle() {
        let pitch_only = UnitQuaternion::from_scaled_axis(Vector3::z() * 0.4);
        assert_angles_eq(
            &angles_from_q_orbital_to_body(&pitch_only),
            &RollYawPitch {
                roll: 0.0,
                yaw: 0.0,
                pitch: 0.4,
            },
            1e-15,
        );
        let roll_only = UnitQuaternion::from_scaled_axis(Vector3::x() * -0.3);
        assert_angles_eq(
            &angles_from_q_orbital_to_body(&roll_only),
            &RollYawPitch {
                roll: -0.3,
                yaw: 0.0,
                pitch: 0.0,
            },
            1e-15,
        );
        let yaw_only = UnitQuaternion::from_scaled_axis(Vector3::y() * 0.2);
        assert_angles_eq(
            &angles_from_q_orbital_to_body(&yaw_only),
            &RollYawPitch {
                roll: 0.0,
                yaw: 0.2,
                pitch: 0.0,
            },
            1e-15,
        );
    }

    #[test]
    fn rotation_order_is_pitch_then_roll_then_yaw() {
        // Pitch 90° turns x into y; a following roll about the new x (= old y)
        // turns the new z: the body z axis expressed in O.
        let angles = RollYawPitch {
            roll: FRAC_PI_2,
            yaw: 0.0,
            pitch: FRAC_PI_2,
        };
        let q = q_orbital_to_body_from_angles(&angles);
        // R_z(90°) R_x(90°) e_z = R_z(90°)(−e_y) = e_x.
        assert_abs_diff_eq!(
            q.transform_vector(&Vector3::z()),
            Vector3::x(),
            epsilon = 1e-15
        );
        // Matrix of the module doc, element by element.
        let a = RollYawPitch {
            roll: 0.3,
            yaw: -0.7,
            pitch: 1.1,
        };
        let r = *q_orbital_to_body_from_angles(&a)
            .to_rotation_matrix()
            .matrix();
        let (s1, c1) = a.roll.sin_cos();
        let (s2, c2) = a.yaw.sin_cos();
        let (s3, c3) = a.pitch.sin_cos();
        assert_abs_diff_eq!(r[(0, 0)], c3 * c2 - s3 * s1 * s2, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(0, 1)], -s3 * c1, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(0, 2)], c3 * s2 + s3 * s1 * c2, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(1, 0)], s3 * c2 + c3 * s1 * s2, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(1, 2)], s3 * s2 - c3 * s1 * c2, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(2, 1)], s1, epsilon = 1e-15);
        assert_abs_diff_eq!(r[(2, 2)], c1 * c2, epsilon = 1e-15);
    }

    #[test]
    fn round_trip_random_angles() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..10_000 {
            let angles = RollYawPitch {
                roll: rng.random_range(-1.5..1.5),
                yaw: rng.random_range(-PI + 1e-9..PI),
                pitch: rng.random_range(-PI + 1e-9..PI),
            };
            let back = angles_from_q_orbital_to_body(&q_orbital_to_body_from_angles(&angles));
            assert_angles_eq(&back, &angles, 1e-12);
        }
    }

    #[test]
    fn round_trip_near_the_singularity() {
        for roll in [
            FRAC_PI_2 - 1e-3,
            FRAC_PI_2 - 1e-6,
            -FRAC_PI_2 + 1e-6,
            FRAC_PI_2 - 1e-8,
        ] {
            let angles = RollYawPitch {
                roll,
                yaw: 0.3,
                pitch: -1.2,
            };
            let q = q_orbital_to_body_from_angles(&angles);
            let back = angles_from_q_orbital_to_body(&q);
            // Angle precision degrades like ε/cos φ₁, the rotation does not.
            let tolerance = 1e-15 / roll.cos() * 10.0;
            assert_angles_eq(&back, &angles, tolerance.max(1e-12));
            assert!(q_orbital_to_body_from_angles(&back).angle_to(&q) < 1e-14);
        }
    }

    #[test]
    fn at_the_singularity_the_rotation_is_reproduced() {
        for roll in [FRAC_PI_2, -FRAC_PI_2] {
            let angles = RollYawPitch {
                roll,
                yaw: 0.4,
                pitch: 0.9,
            };
            let q = q_orbital_to_body_from_angles(&angles);
            let back = angles_from_q_orbital_to_body(&q);
            assert_abs_diff_eq!(back.roll, roll, epsilon = 1e-7);
            assert_abs_diff_eq!(back.yaw, 0.0);
            // Only φ₃ + sin(φ₁)·φ₂ survives.
            assert_abs_diff_eq!(back.pitch, 0.9 + roll.signum() * 0.4, epsilon = 1e-7);
            assert!(q_orbital_to_body_from_angles(&back).angle_to(&q) < 1e-14);
        }
    }

    #[test]
    fn orbital_attitude_composes_inertial_attitudes() {
        let q_inertial_to_orbital = UnitQuaternion::from_scaled_axis(Vector3::new(0.5, -1.0, 2.0));
        let angles = RollYawPitch {
            roll: 0.05,
            yaw: -0.02,
            pitch: 0.1,
        };
        let q_inertial_to_body = q_inertial_to_orbital * q_orbital_to_body_from_angles(&angles);
        let back = roll_yaw_pitch_orbital(&q_inertial_to_orbital, &q_inertial_to_body);
        assert_angles_eq(&back, &angles, 1e-14);
        assert_abs_diff_eq!(back.to_array()[1], angles.yaw, epsilon = 1e-14);
    }
}
