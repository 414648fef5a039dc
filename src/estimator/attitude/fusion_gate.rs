//! When to fuse a star-tracker measurement, and the estimator's mode — kept
//! apart from the fusion math (the observer) in the manner of PX4 EKF2's
//! "control" logic.
//!
//! A measurement Λ^a_m valid at t_a is fused only if, in this order:
//! 1. the tracker flags it valid, with at least `min_stars` stars, and its
//!    quaternion and time are finite;
//! 2. it is not stale: t_a is within `max_age_s` of the newest IMU sample
//!    (either side) and after the last measurement used (star trackers do not
//!    travel back in time; a repeat is a duplicate);
//! 3. the body rate at t_a is below the maneuver threshold (paper §3: "the
//!    IMU astronomical correction is temporarily disabled when ω(t) ≥ 1
//!    deg/s");
//! 4. its innovation angle |φ| is within the gate: k·σ_i with σ_i the
//!    predicted per-axis innovation σ from the observer covariance, never
//!    tighter than a floor (the covariance model is not the whole truth).
//!
//! The maneuver detector follows the rate at the integration front; the
//! bias forecast starts when it enters a maneuver.

use crate::estimator::config::EstimatorConfig;
use crate::estimator::types::{Mode, StarMeasurement};
use nalgebra::Vector3;

/// Why a star-tracker measurement was not fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StarRejection {
    /// The tracker's own flag was 0.
    Invalid,
    /// Fewer stars than `min_stars`.
    TooFewStars,
    /// Non-finite time or quaternion.
    NonFinite,
    /// Too old, older than a measurement already used, or time of validity
    /// implausibly far ahead of the IMU.
    Stale,
    /// The body was maneuvering at t_a (astro-correction disabled).
    Maneuver,
    /// The innovation failed the gate.
    Innovation,
    /// Pending queue full (the IMU stopped while the tracker went on).
    Overflow,
}

/// The measurement checks, with their thresholds in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarChecks {
    /// Fewest stars a usable measurement has.
    pub min_stars: u8,
    /// Largest |t_a − newest IMU time| (s).
    pub max_age: f64,
    /// |ω| at or above which astro-correction is disabled (rad/s).
    pub maneuver_rate: f64,
    /// Gate width in predicted innovation σ.
    pub gate_sigma: f64,
    /// The gate is never narrower than this (rad).
    pub gate_floor: f64,
}

impl StarChecks {
    /// The checks of a configuration, in SI.
    pub fn from_config(config: &EstimatorConfig) -> StarChecks {
        StarChecks {
            min_stars: config.star_tracker.min_stars,
            max_age: config.star_tracker.max_age_s,
            maneuver_rate: config.maneuver_rate(),
            gate_sigma: config.star_tracker.innovation_gate_sigma,
            gate_floor: config.innovation_gate_floor(),
        }
    }

    /// Checks 1 and 2 (before any estimate is looked at).
    pub fn precheck(
        &self,
        measurement: &StarMeasurement,
        newest_imu_tov: Option<f64>,
        last_used_tov: Option<f64>,
    ) -> Result<(), StarRejection> {
        let q = measurement.q_inertial_to_sensor.quaternion();
        if !measurement.tov.is_finite() || !q.coords.iter().all(|c| c.is_finite()) {
            return Err(StarRejection::NonFinite);
        }
        if !measurement.valid {
            return Err(StarRejection::Invalid);
        }
        if measurement.num_stars < self.min_stars {
            return Err(StarRejection::TooFewStars);
        }
        if let Some(last) = last_used_tov {
            if measurement.tov <= last {
                return Err(StarRejection::Stale);
            }
        }
        if let Some(newest) = newest_imu_tov {
            // Too old to be compared with the stored estimates, or so far
            // ahead of the IMU that its time is not to be trusted (it would
            // otherwise wait in the pending queue indefinitely).
            if (newest - measurement.tov).abs() > self.max_age {
                return Err(StarRejection::Stale);
            }
        }
        Ok(())
    }

    /// Check 3: no astro-correction while maneuvering.
    pub fn rate_check(
        &self,
        omega_body_at_measurement: &Vector3<f64>,
    ) -> Result<(), StarRejection> {
        if omega_body_at_measurement.norm() >= self.maneuver_rate {
            Err(StarRejection::Maneuver)
        } else {
            Ok(())
        }
    }

    /// The gate on |φ| (rad) for a per-axis innovation σ (rad).
    pub fn gate_width(&self, innovation_sigma: f64) -> f64 {
        (self.gate_sigma * innovation_sigma).max(self.gate_floor)
    }

    /// Check 4.
    pub fn innovation_check(&self, angle: f64, innovation_sigma: f64) -> Result<(), StarRejection> {
        if angle <= self.gate_width(innovation_sigma) {
            Ok(())
        } else {
            Err(StarRejection::Innovation)
        }
    }
}

/// A change of the maneuver state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ManeuverEdge {
    /// |ω| reached the threshold.
    Started,
    /// |ω| fell below the threshold.
    Ended,
}

/// |ω| ≥ threshold ⇔ maneuvering (the paper's rule, no hysteresis: the rate
/// noise, ~0.1″/s, is 4 orders of magnitude below the 1 deg/s threshold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManeuverDetector {
    threshold: f64,
    maneuvering: bool,
}

impl ManeuverDetector {
    /// A detector for the threshold |ω| (rad/s), not maneuvering.
    pub fn new(threshold: f64) -> ManeuverDetector {
        ManeuverDetector {
            threshold,
            maneuvering: false,
        }
    }

    /// Whether the last rate was at or above the threshold.
    pub fn is_maneuvering(&self) -> bool {
        self.maneuvering
    }

    /// Back to not maneuvering (after a chain restart).
    pub fn reset(&mut self) {
        self.maneuvering = false;
    }

    /// Take the rate at the integration front; the edge, if any.
    pub fn update(&mut self, omega_body: &Vector3<f64>) -> Option<ManeuverEdge> {
        let now = omega_body.norm() >= self.threshold;
        let edge = match (self.maneuvering, now) {
            (false, true) => Some(ManeuverEdge::Started),
            (true, false) => Some(ManeuverEdge::Ended),
            _ => None,
        };
        self.maneuvering = now;
        edge
    }
}

/// What the mode is derived from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeInputs {
    /// An attitude exists (initialised from the tracker).
    pub initialised: bool,
    /// The attitude chain was broken (IMU gap too long, IMU failed) and not
    /// yet re-initialised.
    pub lost: bool,
    /// The body is maneuvering (astro-correction disabled).
    pub maneuvering: bool,
    /// Seconds since the last fused measurement's time of validity.
    pub star_age: Option<f64>,
    /// Star age beyond which the mode is inertial-only (s).
    pub star_timeout: f64,
}

/// The estimator mode (`ADS_Mode`).
pub fn mode(inputs: &ModeInputs) -> Mode {
    if inputs.lost {
        Mode::Degraded
    } else if !inputs.initialised {
        Mode::Initialising
    } else if inputs.maneuvering || inputs.star_age.is_none_or(|age| age > inputs.star_timeout) {
        Mode::InertialOnly
    } else {
        Mode::AstroCorrected
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::config::ARCSEC;
    use nalgebra::UnitQuaternion;

    fn checks() -> StarChecks {
        StarChecks::from_config(&EstimatorConfig::paper())
    }

    fn measurement(tov: f64) -> StarMeasurement {
        StarMeasurement {
            head: 0,
            tov,
            q_inertial_to_sensor: UnitQuaternion::identity(),
            valid: true,
            num_stars: 10,
        }
    }

    #[test]
    fn prechecks_in_order() {
        let c = checks();
        assert_eq!(
            c.precheck(&measurement(10.0), Some(10.1), Some(9.0)),
            Ok(())
        );
        let mut m = measurement(10.0);
        m.valid = false;
        assert_eq!(
            c.precheck(&m, Some(10.1), None),
            Err(StarRejection::Invalid)
        );
        let mut m = measurement(10.0);
        m.num_stars = 2;
        assert_eq!(
            c.precheck(&m, Some(10.1), None),
            Err(StarRejection::TooFewStars)
        );
        assert_eq!(
            c.precheck(&measurement(f64::NAN), None, None),
            Err(StarRejection::NonFinite)
        );
        assert_eq!(
            c.precheck(&measurement(10.0), Some(12.5), None),
            Err(StarRejection::Stale)
        );
        assert_eq!(
            c.precheck(&measurement(10.0), Some(10.1), Some(10.0)),
            Err(StarRejection::Stale)
        );
        // A measurement ahead of the IMU is fine (it waits for the IMU) …
        assert_eq!(c.precheck(&measurement(10.0), Some(9.5), None), Ok(()));
        // … unless implausibly far ahead.
        assert_eq!(
            c.precheck(&measurement(10.0), Some(7.5), None),
            Err(StarRejection::Stale)
        );
    }

    #[test]
    fn rate_gate_at_one_degree_per_second() {
        let c = checks();
        let just_below = Vector3::new(0.0, 0.0, 0.999f64.to_radians());
        let at = Vector3::new(0.0, 1.0f64.to_radians(), 0.0);
        assert_eq!(c.rate_check(&just_below), Ok(()));
        assert_eq!(c.rate_check(&at), Err(StarRejection::Maneuver));
    }

    #[test]
    fn innovation_gate_has_a_floor_and_scales_with_sigma() {
        let c = checks();
        assert_eq!(c.gate_width(0.1 * ARCSEC), 3.0 * ARCSEC);
        assert!((c.gate_width(10.0 * ARCSEC) - 60.0 * ARCSEC).abs() < 1e-18);
        assert_eq!(c.innovation_check(2.9 * ARCSEC, 0.1 * ARCSEC), Ok(()));
        assert_eq!(
            c.innovation_check(3.1 * ARCSEC, 0.1 * ARCSEC),
            Err(StarRejection::Innovation)
        );
    }

    #[test]
    fn maneuver_edges() {
        let mut d = ManeuverDetector::new(1f64.to_radians());
        assert_eq!(d.update(&Vector3::new(0.01, 0.0, 0.0)), None);
        assert_eq!(
            d.update(&Vector3::new(0.02, 0.0, 0.0)),
            Some(ManeuverEdge::Started)
        );
        assert!(d.is_maneuvering());
        assert_eq!(d.update(&Vector3::new(0.05, 0.0, 0.0)), None);
        assert_eq!(
            d.update(&Vector3::new(0.0, 0.001, 0.0)),
            Some(ManeuverEdge::Ended)
        );
    }

    #[test]
    fn mode_priorities() {
        let base = ModeInputs {
            initialised: true,
            lost: false,
            maneuvering: false,
            star_age: Some(0.5),
            star_timeout: 3.5,
        };
        assert_eq!(mode(&base), Mode::AstroCorrected);
        assert_eq!(
            mode(&ModeInputs {
                star_age: Some(4.0),
                ..base
            }),
            Mode::InertialOnly
        );
        assert_eq!(
            mode(&ModeInputs {
                maneuvering: true,
                ..base
            }),
            Mode::InertialOnly
        );
        assert_eq!(
            mode(&ModeInputs {
                initialised: false,
                star_age: None,
                ..base
            }),
            Mode::Initialising
        );
        assert_eq!(mode(&ModeInputs { lost: true, ..base }), Mode::Degraded);
    }
}
