//! Circular orbit and the standard orbital frame O (paper §2: "standard
//! orbital basis O and the orbit reference frame (ORF)"), for the roll/yaw/
//! pitch outputs of [`crate::estimator::output::euler312`].
//!
//! Orbit: Keplerian, circular, no perturbations (the J2 node drift, about
//! 2e-7 rad/s or 1°/day for a sun-synchronous orbit, would only move the ORF,
//! never the estimator's inertial attitude). Radius r = R_E + h with R_E = 6 378 137 m, mean motion
//! n = √(μ/r³) with μ = 3.986004418e14 m³/s², argument of latitude
//! u(t) = u₀ + n(t − t_epoch). The inertial position is
//! r·R_z(Ω)R_x(i)(cos u, sin u, 0)ᵀ (Ω the right ascension of the ascending
//! node, i the inclination), in the inertial basis I of the star tracker.
//!
//! ORF (the convention of the Russian literature the paper comes from, GOST
//! 20058 axes with the orbit as the "flight path"):
//! - x^o along the orbital velocity (transverse direction, circular orbit);
//! - y^o along the radius vector, away from the Earth (local vertical);
//! - z^o = x^o × y^o, along the negative orbit normal −h/|h|.
//!
//! Roll is about x^o, yaw about y^o, pitch about z^o (see `euler312`).
//! O rotates about −z^o at the orbit rate: ω_OI in O is (0, 0, −n).
//!
//! ```
//! use ads_gateway::estimator::output::orbit::CircularOrbit;
//!
//! let orbit = CircularOrbit::new(700e3, 98f64.to_radians(), 0.3, 0.0, 0.0).unwrap();
//! let q_inertial_to_orbital = orbit.q_inertial_to_orbital(120.0);
//! let zenith_inertial = q_inertial_to_orbital.transform_vector(&nalgebra::Vector3::y());
//! assert!((zenith_inertial - orbit.position_inertial(120.0).normalize()).norm() < 1e-12);
//! ```

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_1_SQRT_2;

/// Earth's gravitational parameter (m³/s², WGS-84/EGM).
pub const EARTH_MU: f64 = 3.986004418e14;
/// Earth's equatorial radius (m, WGS-84).
pub const EARTH_RADIUS: f64 = 6_378_137.0;

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
/// An orbit that cannot be built.
pub enum OrbitError {
    #[error("orbit parameter `{0}` is not finite")]
    /// The named element is not finite.
    NonFinite(&'static str),
    #[error("altitude {0} m is not above the Earth's surface")]
    /// Altitude (m) below the allowed minimum.
    AltitudeTooLow(f64),
}

/// A circular Keplerian orbit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircularOrbit {
    radius: f64,
    inclination: f64,
    raan: f64,
    argument_of_latitude_at_epoch: f64,
    epoch: f64,
    mean_motion: f64,
    /// R_z(Ω)R_x(i), fixed for the orbit.
    q_inertial_to_orbit_plane: UnitQuaternion<f64>,
}

impl CircularOrbit {
    /// `altitude` (m) above R_E, `inclination`, `raan` (right ascension of the
    /// ascending node) and `argument_of_latitude_at_epoch` (rad), `epoch` (s,
    /// vehicle time at which the argument of latitude has that value).
    pub fn new(
        altitude: f64,
        inclination: f64,
        raan: f64,
        argument_of_latitude_at_epoch: f64,
        epoch: f64,
    ) -> Result<Self, OrbitError> {
        for (name, value) in [
            ("altitude", altitude),
            ("inclination", inclination),
            ("raan", raan),
            (
                "argument_of_latitude_at_epoch",
                argument_of_latitude_at_epoch,
            ),
            ("epoch", epoch),
        ] {
            if !value.is_finite() {
                return Err(OrbitError::NonFinite(name));
            }
        }
        if altitude <= 0.0 {
            return Err(OrbitError::AltitudeTooLow(altitude));
        }
        let radius = EARTH_RADIUS + altitude;
        Ok(Self {
            radius,
            inclination,
            raan,
            argument_of_latitude_at_epoch,
            epoch,
            mean_motion: (EARTH_MU / (radius * radius * radius)).sqrt(),
            q_inertial_to_orbit_plane: UnitQuaternion::from_scaled_axis(Vector3::z() * raan)
                * UnitQuaternion::from_scaled_axis(Vector3::x() * inclination),
        })
    }

    /// Orbit radius (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Inclination (rad).
    pub fn inclination(&self) -> f64 {
        self.inclination
    }

    /// Right ascension of the ascending node (rad).
    pub fn raan(&self) -> f64 {
        self.raan
    }

    /// n = √(μ/r³) (rad/s).
    pub fn mean_motion(&self) -> f64 {
        self.mean_motion
    }

    /// 2π/n (s).
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.mean_motion
    }

    /// u(t) = u₀ + n(t − t_epoch), not wrapped (rad).
    pub fn argument_of_latitude(&self, t: f64) -> f64 {
        self.argument_of_latitude_at_epoch + self.mean_motion * (t - self.epoch)
    }

    /// Position in I (m).
    pub fn position_inertial(&self, t: f64) -> Vector3<f64> {
        let (sin_u, cos_u) = self.argument_of_latitude(t).sin_cos();
        self.q_inertial_to_orbit_plane
            .transform_vector(&Vector3::new(cos_u, sin_u, 0.0))
            * self.radius
    }

    /// Velocity in I (m/s).
    pub fn velocity_inertial(&self, t: f64) -> Vector3<f64> {
        let (sin_u, cos_u) = self.argument_of_latitude(t).sin_cos();
        self.q_inertial_to_orbit_plane
            .transform_vector(&Vector3::new(-sin_u, cos_u, 0.0))
            * (self.radius * self.mean_motion)
    }

    /// `q_inertial_to_orbital.transform_vector(&v_orbital) = v_inertial`.
    ///
    /// R_z(Ω)R_x(i)R_z(u) has columns (r̂, t̂, ĥ); the ORF axes (t̂, r̂, −ĥ) are
    /// those columns permuted by a half turn about (1, 1, 0)/√2.
    pub fn q_inertial_to_orbital(&self, t: f64) -> UnitQuaternion<f64> {
        let q_plane_to_radial =
            UnitQuaternion::from_scaled_axis(Vector3::z() * self.argument_of_latitude(t));
        let q_radial_to_orbital = UnitQuaternion::from_quaternion(Quaternion::new(
            0.0,
            FRAC_1_SQRT_2,
            FRAC_1_SQRT_2,
            0.0,
        ));
        self.q_inertial_to_orbit_plane * q_plane_to_radial * q_radial_to_orbital
    }

    /// Angular rate of O with respect to I, in O: (0, 0, −n) (rad/s).
    pub fn omega_orbital(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -self.mean_motion)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn sample_orbit() -> CircularOrbit {
        CircularOrbit::new(650e3, 97.9f64.to_radians(), 1.2, 0.4, 100.0).unwrap()
    }

    #[test]
    fn mean_motion_and_period_of_a_700_km_orbit() {
        let orbit = CircularOrbit::new(700e3, 0.0, 0.0, 0.0, 0.0).unwrap();
        let r: f64 = 7_078_137.0;
        assert_abs_diff_eq!(
            orbit.mean_motion(),
            (EARTH_MU / r.powi(3)).sqrt(),
            epsilon = 1e-18
        );
        // 2π√(r³/μ) = 5926.0 s for 700 km.
        assert_abs_diff_eq!(orbit.period(), 5926.0, epsilon = 1.0);
    }

    #[test]
    fn orbital_axes_are_velocity_zenith_and_negative_normal() {
        let orbit = sample_orbit();
        for t in [0.0, 100.0, 1234.5, 6000.0] {
            let q = orbit.q_inertial_to_orbital(t);
            let position = orbit.position_inertial(t);
            let velocity = orbit.velocity_inertial(t);
            let normal = position.cross(&velocity).normalize();
            assert_abs_diff_eq!(
                q.transform_vector(&Vector3::x()),
                velocity.normalize(),
                epsilon = 1e-14
            );
            assert_abs_diff_eq!(
                q.transform_vector(&Vector3::y()),
                position.normalize(),
                epsilon = 1e-14
            );
            assert_abs_diff_eq!(q.transform_vector(&Vector3::z()), -normal, epsilon = 1e-14);
        }
    }

    #[test]
    fn position_is_circular_and_starts_at_u0() {
        let orbit = sample_orbit();
        assert_abs_diff_eq!(orbit.argument_of_latitude(100.0), 0.4, epsilon = 1e-15);
        for t in [0.0, 500.0, 5000.0] {
            assert_abs_diff_eq!(
                orbit.position_inertial(t).norm(),
                orbit.radius(),
                epsilon = 1e-6
            );
            assert_abs_diff_eq!(
                orbit.position_inertial(t).dot(&orbit.velocity_inertial(t)),
                0.0,
                epsilon = 1e-3
            );
        }
        // Ascending node: at u = 0 the position is along (cos Ω, sin Ω, 0).
        let at_node = CircularOrbit::new(700e3, 0.9, 1.2, 0.0, 0.0).unwrap();
        assert_abs_diff_eq!(
            at_node.position_inertial(0.0).normalize(),
            Vector3::new(1.2f64.cos(), 1.2f64.sin(), 0.0),
            epsilon = 1e-15
        );
        // A quarter period later the latitude is the inclination.
        let quarter = at_node.period() / 4.0;
        let p = at_node.position_inertial(quarter).normalize();
        assert_abs_diff_eq!(p.z.asin(), 0.9, epsilon = 1e-12);
    }

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let orbit = sample_orbit();
        let (t, h) = (777.0, 1e-3);
        let numeric = (orbit.position_inertial(t + h) - orbit.position_inertial(t - h)) / (2.0 * h);
        assert_abs_diff_eq!(numeric, orbit.velocity_inertial(t), epsilon = 1e-4);
    }

    #[test]
    fn orbital_frame_rate_is_minus_n_about_z() {
        let orbit = sample_orbit();
        let (t, h) = (321.0, 0.5);
        let q0 = orbit.q_inertial_to_orbital(t);
        let q1 = orbit.q_inertial_to_orbital(t + h);
        // Λ(t+h) = Λ(t) ∘ exp(ω h / 2) with ω constant in O.
        let omega = (q0.inverse() * q1).scaled_axis() / h;
        assert_abs_diff_eq!(omega, orbit.omega_orbital(), epsilon = 1e-15);
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        assert_eq!(
            CircularOrbit::new(-1.0, 0.0, 0.0, 0.0, 0.0),
            Err(OrbitError::AltitudeTooLow(-1.0))
        );
        assert_eq!(
            CircularOrbit::new(700e3, f64::NAN, 0.0, 0.0, 0.0),
            Err(OrbitError::NonFinite("inclination"))
        );
    }
}
