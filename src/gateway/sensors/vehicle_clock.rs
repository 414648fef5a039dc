//! Unwrapping of the bus's 32-bit microsecond times of validity.
//!
//! Sensor messages carry their time of validity on one vehicle time base as
//! a `u32` count of microseconds, which wraps every 2^32 µs (≈ 71.6 min). A
//! single clock is shared by all sensors so that IMU and star-tracker times
//! stay on the same unwrapped base even when one of them is first seen after
//! a wrap. Each new value is placed at the unwrapped time nearest to the
//! last one seen (the difference is read as a signed 32-bit number), which is
//! unambiguous as long as consecutive times are less than 35 min apart.

/// Unwraps 32-bit microsecond times into a continuous `i64` count.
#[derive(Debug, Clone, Default)]
pub struct VehicleClock {
    /// The reference: the latest time, unless a later one was seen before.
    last: Option<(u32, i64)>,
    /// The time most recently unwrapped.
    latest: Option<(u32, i64)>,
}

impl VehicleClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// The unwrapped time (µs) of a raw 32-bit time of validity.
    pub fn unwrap_micros(&mut self, raw: u32) -> i64 {
        let unwrapped = match self.last {
            None => i64::from(raw),
            Some((last_raw, last_unwrapped)) => {
                let step = raw.wrapping_sub(last_raw) as i32;
                last_unwrapped + i64::from(step)
            }
        };
        // Only move the reference forward, so a late message (older time)
        // does not drag the reference back across a wrap.
        match self.last {
            Some((_, last_unwrapped)) if unwrapped < last_unwrapped => {}
            _ => self.last = Some((raw, unwrapped)),
        }
        self.latest = Some((raw, unwrapped));
        unwrapped
    }

    /// After a clock step back, make the time most recently unwrapped the
    /// reference (else it would stay at the time before the step).
    pub fn follow_latest(&mut self) {
        if self.latest.is_some() {
            self.last = self.latest;
        }
    }

    /// The unwrapped time in seconds.
    pub fn unwrap_seconds(&mut self, raw: u32) -> f64 {
        self.unwrap_micros(raw) as f64 * 1e-6
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continues_across_the_wrap() {
        let mut clock = VehicleClock::new();
        assert_eq!(clock.unwrap_micros(u32::MAX - 10), i64::from(u32::MAX) - 10);
        assert_eq!(clock.unwrap_micros(5), i64::from(u32::MAX) + 6);
        assert_eq!(
            clock.unwrap_micros(1_000_000),
            i64::from(u32::MAX) + 1_000_001
        );
    }

    #[test]
    fn a_late_message_before_the_wrap_stays_before_it() {
        let mut clock = VehicleClock::new();
        clock.unwrap_micros(u32::MAX - 10);
        clock.unwrap_micros(100);
        assert_eq!(clock.unwrap_micros(u32::MAX - 50), i64::from(u32::MAX) - 50);
        assert_eq!(clock.unwrap_micros(200), i64::from(u32::MAX) + 201);
    }
}
