//! What sensor assembly has released and the caller has not yet polled:
//! a fixed ring (no allocation), oldest first. One frame can release
//! several samples (a reordered run falling into place), so the assembler
//! answers with a queue polled in the quinn-proto manner rather than with
//! one return value.

use super::assembler::SensorEvent;
use super::reject::SensorError;
use crate::fixed_queue::FixedQueue;

/// Room for what one frame can release: a whole reorder window flushed by
/// an IMU restart plus the window after it, twice over.
pub const READY_CAPACITY: usize = 64;

pub type Ready = Result<SensorEvent, SensorError>;

#[derive(Debug, Clone, Default)]
pub struct ReadyQueue {
    items: FixedQueue<Ready, READY_CAPACITY>,
    /// Items overwritten because the caller did not poll.
    pub dropped: u64,
}

impl ReadyQueue {
    /// Appends; when full, the oldest item is dropped and counted.
    pub fn push(&mut self, item: Ready) {
        if self.items.push(item) {
            self.dropped += 1;
        }
    }

    /// The oldest item.
    pub fn pop(&mut self) -> Option<Ready> {
        self.items.pop()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::types::StarMeasurement;
    use nalgebra::UnitQuaternion;

    fn star(tov: f64) -> Ready {
        Ok(SensorEvent::Star(StarMeasurement {
            tov,
            q_inertial_to_sensor: UnitQuaternion::identity(),
            valid: true,
            num_stars: 9,
            head: 0,
        }))
    }

    #[test]
    fn pops_oldest_first_and_counts_what_overflowed() {
        let mut q = ReadyQueue::default();
        for i in 0..READY_CAPACITY + 2 {
            q.push(star(i as f64));
        }
        assert_eq!(q.dropped, 2);
        assert_eq!(q.pop(), Some(star(2.0)));
        let rest = std::iter::from_fn(|| q.pop()).count();
        assert_eq!(rest, READY_CAPACITY - 1);
        assert_eq!(q.pop(), None);
    }
}
