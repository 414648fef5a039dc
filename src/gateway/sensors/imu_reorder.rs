//! A small bounded reorder buffer for IMU samples: whole samples that
//! arrive out of order on the bus are put back in sequence order before they
//! are timed, checked and handed to the estimator.
//!
//! A sample is held by its sequence number (placed from its 16-bit index by
//! sensor assembly). The next sample in sequence leaves as soon as both its
//! frames are in, so an in-order stream is never delayed. A sample that is
//! missing or still incomplete is waited for until a sample more than
//! `depth` places later has arrived; then it is given up: released as half
//! a sample (only its Z frame came) or as missing, and the held samples
//! after it follow. A hole therefore holds release for at most
//! (`depth` + 1)·T_q of bus time (70.3 ms at the default depth 8), inside
//! the 156.25-ms output delay the estimator pays anyway; times of validity
//! are not affected.
//!
//! No allocation: a fixed ring of [`CAPACITY`] slots.

use crate::estimator::types::ImuStatus;

/// Slots of the ring; the largest depth ([`MAX_DEPTH`]) plus the sample
/// that overtook it fit.
pub const CAPACITY: usize = 16;

/// The largest reorder depth: the held window (depth + 1 samples, two
/// frames each, plus the wait for a lone XY frame) must stay inside the 32
/// frames after which the 4-bit E2E counter, by which a lone XY frame finds
/// its sample, comes round again.
pub const MAX_DEPTH: u16 = 12;

/// The Z frame of a sample: the axis it carries and the IMU's status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZHalf {
    pub z: f64,
    pub status: ImuStatus,
}

/// A sample waiting in the buffer: its Z frame, and its XY frame once in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldSample {
    pub seq: u64,
    pub counter: u8,
    pub z: ZHalf,
    pub xy: Option<[f64; 2]>,
}

/// What leaves the buffer, in sequence order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Released {
    /// A sample with its Z frame (and its XY frame unless `xy` is `None`).
    Held(HeldSample),
    /// No Z frame came for this sequence number in time.
    Missing { seq: u64 },
}

/// Why a Z frame was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Its sequence number was released already (a repeat, or too late).
    Late,
    /// A Z frame with this sequence number is held already.
    Repeated,
}

/// The buffer; see the module docs.
#[derive(Debug, Clone)]
pub struct ImuReorderBuffer {
    depth: u64,
    slots: [Option<HeldSample>; CAPACITY],
    /// The next sequence number to release.
    next: Option<u64>,
    /// The highest sequence number taken.
    newest: Option<u64>,
}

impl ImuReorderBuffer {
    /// `depth`: how many places late a sample may arrive (0 = none; at most
    /// [`MAX_DEPTH`], larger values are clamped: the configuration checks
    /// the range at load).
    pub fn new(depth: u16) -> Self {
        Self {
            depth: u64::from(depth.min(MAX_DEPTH)),
            slots: [None; CAPACITY],
            next: None,
            newest: None,
        }
    }

    fn slot(seq: u64) -> usize {
        (seq % CAPACITY as u64) as usize
    }

    /// Whether sample `seq` lies beyond the ring's window: then everything
    /// held is overtaken by more than any depth; release it with
    /// [`Self::pop_all`] before [`Self::insert`].
    pub fn is_beyond_window(&self, seq: u64) -> bool {
        self.next.is_some_and(|next| seq >= next + CAPACITY as u64)
    }

    /// Takes the Z frame of sample `seq`, with its XY frame if that came
    /// first. A sample ahead of the others makes the ones it overtook by
    /// more than the depth due (see [`Self::pop`]). Returns how many
    /// sequence numbers were skipped without a release: those before a
    /// sample beyond the window of an empty buffer (a long gap).
    pub fn insert(
        &mut self,
        seq: u64,
        counter: u8,
        z: ZHalf,
        xy: Option<[f64; 2]>,
    ) -> Result<u64, Refused> {
        let next = *self.next.get_or_insert(seq);
        if seq < next {
            return Err(Refused::Late);
        }
        let mut skipped = 0;
        if self.is_beyond_window(seq) {
            // Only reached with nothing held (the caller flushed): the
            // whole gap is missing, counted at once, not released one by one.
            self.slots = [None; CAPACITY];
            skipped = seq - next;
            self.next = Some(seq);
        }
        let slot = &mut self.slots[Self::slot(seq)];
        if slot.is_some_and(|h| h.seq == seq) {
            return Err(Refused::Repeated);
        }
        *slot = Some(HeldSample {
            seq,
            counter,
            z,
            xy,
        });
        self.newest = Some(self.newest.map_or(seq, |n| n.max(seq)));
        Ok(skipped)
    }

    /// Adds an XY frame to the held sample with this counter that lacks
    /// one; `false` when there is none.
    pub fn merge_xy(&mut self, counter: u8, xy: [f64; 2]) -> bool {
        let found = self
            .slots
            .iter_mut()
            .flatten()
            .find(|h| h.counter == counter && h.xy.is_none());
        match found {
            Some(held) => {
                held.xy = Some(xy);
                true
            }
            None => false,
        }
    }

    /// Whether sample `next` must go now: complete, or overtaken by more
    /// than the depth (or by as much as the ring holds).
    fn must_release(&self, next: u64) -> Option<bool> {
        let newest = self.newest?;
        if newest < next {
            return None;
        }
        let complete =
            self.slots[Self::slot(next)].is_some_and(|h| h.seq == next && h.xy.is_some());
        let overtaken = newest - next > self.depth;
        Some(complete || overtaken)
    }

    /// The next sample in sequence order, if it is due; call until `None`.
    pub fn pop(&mut self) -> Option<Released> {
        let next = self.next?;
        if !self.must_release(next)? {
            return None;
        }
        Some(self.release(next))
    }

    /// Everything held, in sequence order, due or not (before the stream
    /// restarts); call until `None`, then [`Self::reset`].
    pub fn pop_all(&mut self) -> Option<Released> {
        let next = self.next?;
        if self.newest.is_none_or(|n| n < next) {
            return None;
        }
        Some(self.release(next))
    }

    fn release(&mut self, seq: u64) -> Released {
        self.next = Some(seq + 1);
        match self.slots[Self::slot(seq)].take() {
            Some(held) if held.seq == seq => Released::Held(held),
            other => {
                self.slots[Self::slot(seq)] = other;
                Released::Missing { seq }
            }
        }
    }

    /// Forget everything (the IMU restarted: its sequence starts afresh).
    pub fn reset(&mut self) {
        self.slots = [None; CAPACITY];
        self.next = None;
        self.newest = None;
    }

    /// Samples held (for the tests).
    #[cfg(test)]
    fn is_empty(&self) -> bool {
        self.slots.iter().flatten().next().is_none()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn z(index: u16) -> ZHalf {
        ZHalf {
            z: f64::from(index),
            status: ImuStatus::Ok,
        }
    }

    fn whole(b: &mut ImuReorderBuffer, seq: u64) {
        assert_eq!(
            b.insert(seq, (seq % 16) as u8, z(seq as u16), Some([0.0; 2])),
            Ok(0)
        );
    }

    fn drain(b: &mut ImuReorderBuffer) -> Vec<(u64, bool)> {
        std::iter::from_fn(|| b.pop())
            .map(|r| match r {
                Released::Held(h) => (h.seq, true),
                Released::Missing { seq } => (seq, false),
            })
            .collect()
    }

    #[test]
    fn an_in_order_sample_leaves_at_once() {
        let mut b = ImuReorderBuffer::new(8);
        whole(&mut b, 10);
        assert_eq!(drain(&mut b), [(10, true)]);
        whole(&mut b, 11);
        assert_eq!(drain(&mut b), [(11, true)]);
        assert!(b.is_empty());
    }

    #[test]
    fn reordered_samples_leave_in_sequence_order() {
        let mut b = ImuReorderBuffer::new(8);
        whole(&mut b, 10);
        drain(&mut b);
        whole(&mut b, 13);
        whole(&mut b, 12);
        assert_eq!(drain(&mut b), []);
        whole(&mut b, 11);
        assert_eq!(drain(&mut b), [(11, true), (12, true), (13, true)]);
    }

    #[test]
    fn a_hole_is_given_up_once_overtaken_by_more_than_the_depth() {
        let mut b = ImuReorderBuffer::new(2);
        whole(&mut b, 10);
        drain(&mut b);
        whole(&mut b, 12);
        whole(&mut b, 13);
        assert_eq!(drain(&mut b), []);
        whole(&mut b, 14);
        assert_eq!(
            drain(&mut b),
            [(11, false), (12, true), (13, true), (14, true)]
        );
        // Sample 11 comes after all: too late.
        assert_eq!(b.insert(11, 11, z(11), Some([0.0; 2])), Err(Refused::Late));
    }

    #[test]
    fn a_z_frame_waits_for_its_xy_frame_and_is_released_as_half_if_it_never_comes() {
        let mut b = ImuReorderBuffer::new(1);
        b.insert(5, 5, z(5), None).unwrap();
        assert_eq!(drain(&mut b), []);
        assert!(b.merge_xy(5, [1.0, 2.0]));
        assert_eq!(drain(&mut b), [(5, true)]);
        b.insert(6, 6, z(6), None).unwrap();
        whole(&mut b, 7);
        assert_eq!(drain(&mut b), []);
        whole(&mut b, 8);
        let released = [b.pop(), b.pop()];
        assert!(matches!(released[0], Some(Released::Held(h)) if h.seq == 6 && h.xy.is_none()));
        assert!(matches!(released[1], Some(Released::Held(h)) if h.seq == 7));
    }

    #[test]
    fn a_repeated_z_frame_is_refused() {
        let mut b = ImuReorderBuffer::new(8);
        b.insert(5, 5, z(5), None).unwrap();
        assert_eq!(b.insert(5, 5, z(5), None), Err(Refused::Repeated));
    }

    #[test]
    fn with_depth_zero_a_hole_is_given_up_by_the_next_sample() {
        let mut b = ImuReorderBuffer::new(0);
        whole(&mut b, 1);
        drain(&mut b);
        whole(&mut b, 3);
        assert_eq!(drain(&mut b), [(2, false), (3, true)]);
    }

    #[test]
    fn a_long_gap_is_skipped_at_once_once_the_buffer_is_flushed() {
        let mut b = ImuReorderBuffer::new(8);
        whole(&mut b, 1);
        drain(&mut b);
        whole(&mut b, 3);
        assert!(b.is_beyond_window(1000));
        let flushed: Vec<_> = std::iter::from_fn(|| b.pop_all()).collect();
        assert_eq!(flushed.len(), 2);
        assert_eq!(b.insert(1000, 8, z(1000), Some([0.0; 2])), Ok(996));
        assert_eq!(drain(&mut b), [(1000, true)]);
    }

    #[test]
    fn pop_all_flushes_what_is_held() {
        let mut b = ImuReorderBuffer::new(8);
        whole(&mut b, 1);
        drain(&mut b);
        whole(&mut b, 4);
        let flushed: Vec<_> = std::iter::from_fn(|| b.pop_all()).collect();
        assert_eq!(flushed.len(), 3);
        assert!(b.is_empty());
    }
}
