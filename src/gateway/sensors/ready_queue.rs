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

/// Oldest first; when full, `push` drops the oldest and says so (the
/// assembler counts it as `unpolled_dropped`).
pub type ReadyQueue = FixedQueue<Ready, READY_CAPACITY>;
