//! The producer side of the live gateway's bounded logging queue, sans-IO.
//!
//! The estimator loop hands every frame it sees and sends to a separate log
//! writer through a bounded queue and must never wait for it. So an entry
//! that finds the queue full is dropped and counted, and the loss is written
//! into the log itself, at the place where it happened, as a candump
//! `DROPCOUNT` entry: before the next entry that fits, the queue first
//! carries a [`LogEntry::Dropped`] report of what was lost since the last
//! report. The accounting here (queued, dropped, unreported, high-water mark)
//! is independent of the channel, which is any [`LogSink`]; the `run`
//! command plugs in a tokio channel, the tests a fixed-size buffer.

use crate::can::frame::{CanFrame, Timestamp};

/// Which way a logged frame went, so the writer can name its interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Read from the input interface.
    Received,
    /// Written to the output interface.
    Sent,
}

/// One item of the logging queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogEntry {
    Frame {
        time: Timestamp,
        direction: Direction,
        frame: CanFrame,
    },
    /// `dropped` entries were lost since the previous report; `total` since
    /// start (as a `DROPCOUNT` line counts them, wrapping at 2^32).
    Dropped { dropped: u32, total: u32 },
    /// The kernel dropped frames on the receiving socket (`SO_RXQ_OVFL`).
    KernelDropped { dropped: u32, total: u32 },
}

/// What a bounded channel did with an offered entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offer {
    /// Queued; `len_after` entries are now waiting.
    Accepted { len_after: usize },
    /// No room: the entry was not queued.
    Full,
    /// The consumer is gone: the entry was not queued.
    Closed,
}

/// A bounded channel that never blocks the producer.
pub trait LogSink {
    fn offer(&mut self, entry: LogEntry) -> Offer;
}

/// Figures of the logging queue, for the status frame and the exit summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogQueueStats {
    /// Entries queued (frames and reports).
    pub queued: u64,
    /// Entries lost because the queue was full or the writer gone.
    pub dropped: u64,
    /// Dropped entries not yet reported in the log.
    pub unreported: u64,
    /// The most entries ever waiting at once.
    pub high_water: usize,
}

/// The producer end of the queue, with its accounting.
#[derive(Debug)]
pub struct LogQueue<S> {
    sink: S,
    stats: LogQueueStats,
}

impl<S: LogSink> LogQueue<S> {
    pub fn new(sink: S) -> Self {
        Self {
            sink,
            stats: LogQueueStats::default(),
        }
    }

    pub fn stats(&self) -> LogQueueStats {
        self.stats
    }

    /// Offers `entry`, first reporting earlier losses if there were any.
    /// Returns whether `entry` was queued.
    pub fn push(&mut self, entry: LogEntry) -> bool {
        if self.stats.unreported > 0 && !self.report_losses() {
            self.lose_one();
            return false;
        }
        self.offer_counted(entry)
    }

    /// Tries to queue a report of the unreported losses (at exit, say).
    /// Returns whether nothing is left unreported.
    pub fn report_losses(&mut self) -> bool {
        if self.stats.unreported == 0 {
            return true;
        }
        let report = LogEntry::Dropped {
            dropped: saturate_u32(self.stats.unreported),
            // candump's counter is a __u32 that wraps.
            total: self.stats.dropped as u32,
        };
        match self.sink.offer(report) {
            Offer::Accepted { len_after } => {
                self.note_queued(len_after);
                self.stats.unreported = 0;
                true
            }
            Offer::Full | Offer::Closed => false,
        }
    }

    fn offer_counted(&mut self, entry: LogEntry) -> bool {
        match self.sink.offer(entry) {
            Offer::Accepted { len_after } => {
                self.note_queued(len_after);
                true
            }
            Offer::Full | Offer::Closed => {
                self.lose_one();
                false
            }
        }
    }

    fn note_queued(&mut self, len_after: usize) {
        self.stats.queued += 1;
        self.stats.high_water = self.stats.high_water.max(len_after);
    }

    fn lose_one(&mut self) {
        self.stats.dropped += 1;
        self.stats.unreported += 1;
    }

    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// Gives the sink back (dropping it closes a channel).
    pub fn into_sink(self) -> S {
        self.sink
    }
}

fn saturate_u32(n: u64) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::can::frame::CanId;

    /// A queue of fixed capacity whose consumer runs only when told.
    #[derive(Debug, Default)]
    struct FixedQueue {
        capacity: usize,
        items: Vec<LogEntry>,
        written: Vec<LogEntry>,
        closed: bool,
    }

    impl FixedQueue {
        fn drain(&mut self) {
            self.written.append(&mut self.items);
        }

        fn drain_one(&mut self) {
            if !self.items.is_empty() {
                let first = self.items.remove(0);
                self.written.push(first);
            }
        }
    }

    impl LogSink for FixedQueue {
        fn offer(&mut self, entry: LogEntry) -> Offer {
            if self.closed {
                Offer::Closed
            } else if self.items.len() == self.capacity {
                Offer::Full
            } else {
                self.items.push(entry);
                Offer::Accepted {
                    len_after: self.items.len(),
                }
            }
        }
    }

    fn frame(n: u8) -> LogEntry {
        LogEntry::Frame {
            time: Timestamp {
                secs: i64::from(n),
                nanos: 0,
            },
            direction: Direction::Received,
            frame: CanFrame::classic(CanId::Standard(0x100), &[n]).unwrap(),
        }
    }

    fn queue(capacity: usize) -> LogQueue<FixedQueue> {
        LogQueue::new(FixedQueue {
            capacity,
            ..FixedQueue::default()
        })
    }

    #[test]
    fn entries_pass_in_order_and_the_high_water_mark_is_kept() {
        let mut q = queue(8);
        for n in 0..5 {
            assert!(q.push(frame(n)));
        }
        q.sink.drain();
        assert!(q.push(frame(5)));
        let stats = q.stats();
        assert_eq!(stats.queued, 6);
        assert_eq!(stats.dropped, 0);
        assert_eq!(stats.high_water, 5);
        q.sink.drain();
        assert_eq!(q.sink.written, (0..6).map(frame).collect::<Vec<_>>());
    }

    #[test]
    fn losses_are_counted_and_reported_where_they_happened() {
        let mut q = queue(2);
        assert!(q.push(frame(0)));
        assert!(q.push(frame(1)));
        assert!(!q.push(frame(2)));
        assert!(!q.push(frame(3)));
        assert_eq!(q.stats().unreported, 2);
        q.sink.drain();
        assert!(q.push(frame(4)));
        assert_eq!(q.stats().unreported, 0);
        q.sink.drain();
        assert_eq!(
            q.sink.written,
            vec![
                frame(0),
                frame(1),
                LogEntry::Dropped {
                    dropped: 2,
                    total: 2
                },
                frame(4)
            ]
        );
        let stats = q.stats();
        assert_eq!(stats.dropped, 2);
        assert_eq!(stats.queued, 4);
        assert_eq!(stats.high_water, 2);
    }

    #[test]
    fn a_report_that_does_not_fit_is_itself_a_loss_of_the_entry() {
        let mut q = queue(2);
        assert!(q.push(frame(0)));
        assert!(q.push(frame(1)));
        assert!(!q.push(frame(2)));
        // Still full: the report cannot go, so frame 3 is lost too.
        assert!(!q.push(frame(3)));
        q.sink.drain_one();
        // Room for the report only: frame 4 is lost after it.
        assert!(!q.push(frame(4)));
        q.sink.drain();
        assert!(q.push(frame(5)));
        q.sink.drain();
        assert_eq!(
            q.sink.written,
            vec![
                frame(0),
                frame(1),
                LogEntry::Dropped {
                    dropped: 2,
                    total: 2
                },
                LogEntry::Dropped {
                    dropped: 1,
                    total: 3
                },
                frame(5)
            ]
        );
        assert_eq!(q.stats().dropped, 3);
    }

    #[test]
    fn losses_left_at_exit_can_be_reported_explicitly() {
        let mut q = queue(1);
        assert!(q.push(frame(0)));
        assert!(!q.push(frame(1)));
        assert!(!q.report_losses());
        q.sink.drain();
        assert!(q.report_losses());
        assert!(q.report_losses());
        q.sink.drain();
        assert_eq!(
            q.sink.written,
            vec![
                frame(0),
                LogEntry::Dropped {
                    dropped: 1,
                    total: 1
                }
            ]
        );
    }

    #[test]
    fn a_closed_queue_counts_every_entry_as_lost() {
        let mut q = queue(4);
        q.sink.closed = true;
        for n in 0..3 {
            assert!(!q.push(frame(n)));
        }
        assert_eq!(q.stats().dropped, 3);
        assert_eq!(q.stats().queued, 0);
    }
}
