//! Unit conversions used only at the edges (scenario files, reports, DBC
//! scaling); everything inside the simulator is SI (rad, rad/s, s).

pub use ads_gateway::units::{ARCSEC, DEG};
/// Microseconds per second.
pub const US_PER_S: f64 = 1e6;
/// The vehicle time base on the bus is a 32-bit microsecond counter.
pub const VEHICLE_COUNTER_MODULUS_US: u64 = 1 << 32;

/// Radians to arcseconds.
pub fn rad_to_arcsec(rad: f64) -> f64 {
    rad / ARCSEC
}

/// Arcseconds to radians.
pub fn arcsec_to_rad(arcsec: f64) -> f64 {
    arcsec * ARCSEC
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn arcsec_round_trip() {
        assert_relative_eq!(rad_to_arcsec(arcsec_to_rad(0.33)), 0.33, epsilon = 1e-15);
        assert_relative_eq!(rad_to_arcsec(DEG), 3600.0, epsilon = 1e-9);
    }
}
