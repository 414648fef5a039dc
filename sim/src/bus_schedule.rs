//! Bus arrival times of the sensor frames (the timestamps of sensors.log and
//! the schedule of `emulate`).
//!
//! A group (one IMU sample, one IMU_Time, one star-tracker measurement) is
//! released at its time of validity plus the sensor's latency. Groups go on
//! the bus whole and in release order (first come, first served; a tie goes
//! to the group released first by the caller), one frame every
//! `frame_spacing_us` (the time a classical frame occupies the bus); a group
//! released while the bus is busy waits. Times are whole microseconds since
//! the Unix epoch: bus epoch + vehicle time + latency.

use ads_gateway::can::frame::{CanFrame, Timestamp};

/// A frame with its bus arrival time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusFrame {
    /// Arrival time, µs since the Unix epoch.
    pub arrival_us: u64,
    pub frame: CanFrame,
}

impl BusFrame {
    /// The arrival time as a log timestamp.
    pub fn timestamp(&self) -> Timestamp {
        unix_us_to_timestamp(self.arrival_us)
    }
}

/// µs since the Unix epoch → `Timestamp`.
pub fn unix_us_to_timestamp(us: u64) -> Timestamp {
    Timestamp {
        secs: (us / 1_000_000) as i64,
        nanos: ((us % 1_000_000) * 1000) as u32,
    }
}

/// Serialises groups onto the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusScheduler {
    spacing_us: u64,
    /// Earliest time the next frame may start.
    free_at_us: u64,
}

impl BusScheduler {
    pub fn new(spacing_us: u64) -> Self {
        Self {
            spacing_us: spacing_us.max(1),
            free_at_us: 0,
        }
    }

    /// Arrival times for a group of `frames` released at `release_us`.
    pub fn place(&mut self, release_us: u64, frames: &[CanFrame], out: &mut Vec<BusFrame>) {
        let mut t = release_us.max(self.free_at_us);
        for frame in frames {
            out.push(BusFrame {
                arrival_us: t,
                frame: *frame,
            });
            t += self.spacing_us;
        }
        self.free_at_us = t;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ads_gateway::can::frame::CanId;

    #[test]
    fn groups_are_back_to_back_and_wait_for_a_busy_bus() {
        let f = CanFrame::classic(CanId::Standard(0x100), &[0; 8]).unwrap();
        let mut bus = BusScheduler::new(130);
        let mut out = Vec::new();
        bus.place(1000, &[f, f], &mut out);
        bus.place(1100, &[f], &mut out);
        bus.place(5000, &[f], &mut out);
        let times: Vec<u64> = out.iter().map(|b| b.arrival_us).collect();
        assert_eq!(times, [1000, 1130, 1260, 5000]);
    }

    #[test]
    fn timestamps_split_seconds_and_microseconds() {
        let t = unix_us_to_timestamp(1_700_001_000_123_456);
        assert_eq!((t.secs, t.nanos), (1_700_001_000, 123_456_000));
    }
}
