//! Angle units used at the edges (configuration, DBC scaling, reports, tests).
//! Everything inside the crate is SI (rad, rad/s, s); these are the only
//! definitions of the conversion factors.

/// One arcsecond in radians.
pub const ARCSEC: f64 = std::f64::consts::PI / 648_000.0;
/// One degree in radians.
pub const DEG: f64 = std::f64::consts::PI / 180.0;
