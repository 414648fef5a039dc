//! The circular orbit and the orbital reference frame O (ORF) of the paper's
//! §2, for the truth roll φ1, yaw φ2, pitch φ3 (sequence 3-1-2).
//!
//! Orbit: radius r = R_E + h, mean motion n = sqrt(μ/r³), argument of
//! latitude u(t) = u₀ + n·t on the vehicle time base; the orbital plane is
//! placed by inclination i and node Ω: r̂ = R_z(Ω)·R_x(i)·(cos u, sin u, 0).
//!
//! ORF axes (Somov et al.'s convention): x_o along the orbital velocity,
//! y_o along the radius vector (local vertical, up), z_o = x_o × y_o (along
//! the negative orbit normal). `q_inertial_to_orbital` follows the same
//! convention as Λ: its `transform_vector` maps O coordinates to I.
//!
//! Angles: the body attitude with respect to O is
//! R_OB = R_z(φ3)·R_x(φ1)·R_y(φ2) (first pitch about z, then roll about the
//! new x, then yaw about the new y: axes 3, 1, 2; angle index = axis index),
//! so φ1 = asin(R₂₁), φ2 = atan2(−R₂₀, R₂₂), φ3 = atan2(−R₀₁, R₁₁).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::scenario::OrbitConfig;
use crate::units::DEG;

/// Earth's gravitational parameter (m³/s², WGS-84).
pub const MU_EARTH: f64 = 3.986_004_418e14;
/// Earth's equatorial radius (m, WGS-84).
pub const EARTH_RADIUS: f64 = 6_378_137.0;

#[derive(Debug, Clone, PartialEq)]
pub struct CircularOrbit {
    radius: f64,
    mean_motion: f64,
    arg_latitude_at_zero: f64,
    plane: Rotation3<f64>,
}

impl CircularOrbit {
    pub fn new(config: &OrbitConfig) -> Self {
        let radius = EARTH_RADIUS + config.altitude_km * 1e3;
        let plane = Rotation3::from_axis_angle(&Vector3::z_axis(), config.raan_deg * DEG)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), config.inclination_deg * DEG);
        Self {
            radius,
            mean_motion: (MU_EARTH / radius.powi(3)).sqrt(),
            arg_latitude_at_zero: config.arg_latitude_deg * DEG,
            plane,
        }
    }

    /// Orbital period (s).
    pub fn period(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.mean_motion
    }

    /// Mean motion n (rad/s): the rate of O about the orbit normal.
    pub fn mean_motion(&self) -> f64 {
        self.mean_motion
    }

    /// Unit orbit normal r × v in I (fixed for a circular orbit); O turns
    /// about it at n, so ω of O with respect to I is n·this.
    pub fn normal_inertial(&self) -> Vector3<f64> {
        self.plane * Vector3::z()
    }

    /// Position and velocity in I (m, m/s) at vehicle time t.
    pub fn position_velocity(&self, t_vehicle: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (s, c) = (self.arg_latitude_at_zero + self.mean_motion * t_vehicle).sin_cos();
        let position = self.plane * Vector3::new(c, s, 0.0) * self.radius;
        let velocity = self.plane * Vector3::new(-s, c, 0.0) * (self.radius * self.mean_motion);
        (position, velocity)
    }

    /// The ORF at vehicle time t: O → I.
    pub fn q_inertial_to_orbital(&self, t_vehicle: f64) -> UnitQuaternion<f64> {
        let (r, v) = self.position_velocity(t_vehicle);
        let x = v.normalize();
        let y = r.normalize();
        let z = x.cross(&y);
        let m = Matrix3::from_columns(&[x, y, z]);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
    }
}

/// Roll φ1, yaw φ2, pitch φ3 (rad) of B with respect to O, sequence 3-1-2.
pub fn roll_yaw_pitch_312(
    q_inertial_to_orbital: &UnitQuaternion<f64>,
    q_inertial_to_body: &UnitQuaternion<f64>,
) -> [f64; 3] {
    let r = (q_inertial_to_orbital.inverse() * q_inertial_to_body).to_rotation_matrix();
    let m = r.matrix();
    let roll = m[(2, 1)].clamp(-1.0, 1.0).asin();
    let yaw = (-m[(2, 0)]).atan2(m[(2, 2)]);
    let pitch = (-m[(0, 1)]).atan2(m[(1, 1)]);
    [roll, yaw, pitch]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn period_of_a_700_km_orbit() {
        let orbit = CircularOrbit::new(&OrbitConfig::default());
        assert_abs_diff_eq!(orbit.period(), 5926.0, epsilon = 2.0);
    }

    #[test]
    fn orbital_frame_is_velocity_up_and_minus_normal() {
        let orbit = CircularOrbit::new(&OrbitConfig::default());
        let q = orbit.q_inertial_to_orbital(1234.5);
        let (r, v) = orbit.position_velocity(1234.5);
        assert_abs_diff_eq!(
            (q.transform_vector(&Vector3::x()) - v.normalize()).norm(),
            0.0,
            epsilon = 1e-12
        );
        assert_abs_diff_eq!(
            (q.transform_vector(&Vector3::y()) - r.normalize()).norm(),
            0.0,
            epsilon = 1e-12
        );
        let normal = r.cross(&v).normalize();
        assert_abs_diff_eq!(
            (q.transform_vector(&Vector3::z()) + normal).norm(),
            0.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn orbital_frame_turns_about_the_normal_at_the_mean_motion() {
        let orbit = CircularOrbit::new(&OrbitConfig::default());
        let (r, v) = orbit.position_velocity(77.0);
        assert_abs_diff_eq!(
            (r.cross(&v).normalize() - orbit.normal_inertial()).norm(),
            0.0,
            epsilon = 1e-12
        );
        let (t, dt) = (300.0, 40.0);
        let turned = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(orbit.normal_inertial()),
            orbit.mean_motion() * dt,
        ) * orbit.q_inertial_to_orbital(t);
        assert_abs_diff_eq!(
            turned.angle_to(&orbit.q_inertial_to_orbital(t + dt)),
            0.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn angles_312_round_trip() {
        let orbital = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let (roll, yaw, pitch) = (0.1, -0.4, 0.7);
        let relative = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw);
        let body = orbital * relative;
        let got = roll_yaw_pitch_312(&orbital, &body);
        assert_abs_diff_eq!(got[0], roll, epsilon = 1e-12);
        assert_abs_diff_eq!(got[1], yaw, epsilon = 1e-12);
        assert_abs_diff_eq!(got[2], pitch, epsilon = 1e-12);
    }
}
