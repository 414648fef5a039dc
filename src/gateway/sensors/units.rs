//! Conversion of DBC physical units to SI at the edge of the system.
//!
//! The DBC says in which unit a signal's physical value is (`"arcsec"`,
//! `"deg"`, `"us"` ...). The gateway converts to SI once, when a value
//! crosses the bus boundary, using the unit string of the signal itself — so
//! a sensor whose DBC uses degrees or microradians works without code changes.

pub use crate::units::{ARCSEC, DEG};

/// The SI factor of an angle unit (to radians), if known.
pub fn angle_to_rad(unit: &str) -> Option<f64> {
    match unit.trim() {
        "rad" => Some(1.0),
        "mrad" => Some(1e-3),
        "urad" | "µrad" => Some(1e-6),
        "deg" | "°" => Some(DEG),
        "arcmin" => Some(DEG / 60.0),
        "arcsec" | "\"" => Some(ARCSEC),
        "marcsec" | "mas" => Some(ARCSEC * 1e-3),
        _ => None,
    }
}

/// The SI factor of an angular-rate unit (to rad/s), if known.
pub fn rate_to_rad_s(unit: &str) -> Option<f64> {
    let unit = unit.trim();
    let (angle, per) = unit.split_once('/')?;
    let time = time_to_s(per)?;
    Some(angle_to_rad(angle)? / time)
}

/// The SI factor of a time unit (to seconds), if known.
pub fn time_to_s(unit: &str) -> Option<f64> {
    match unit.trim() {
        "s" => Some(1.0),
        "ms" => Some(1e-3),
        "us" | "µs" => Some(1e-6),
        "ns" => Some(1e-9),
        "h" => Some(3600.0),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn arcsec_per_second_in_rad_per_second() {
        let factor = rate_to_rad_s("arcsec/s");
        assert_relative_eq!(
            factor.unwrap_or(f64::NAN),
            4.84813681109536e-6,
            max_relative = 1e-12
        );
        assert_relative_eq!(rate_to_rad_s("deg/h").unwrap_or(f64::NAN), DEG / 3600.0);
    }

    #[test]
    fn unknown_units_are_none() {
        assert_eq!(angle_to_rad("furlong"), None);
        assert_eq!(rate_to_rad_s("arcsec"), None);
    }
}
