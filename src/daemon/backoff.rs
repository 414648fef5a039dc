//! Exponential back-off delays, sans-IO: the caller sleeps, this only says
//! how long. Used by the live gateway for write retries after `ENOBUFS` (a
//! full transmit queue drains in a few frame times, so start short) and for
//! reopening an interface that went away (no point hammering it).

use std::time::Duration;

/// Delays `initial, initial·2, initial·4, …` capped at `max`, for at most
/// `max_attempts` attempts (`None`: unlimited).
#[derive(Debug, Clone)]
pub struct Backoff {
    initial: Duration,
    max: Duration,
    max_attempts: Option<u32>,
    attempts: u32,
}

impl Backoff {
    pub fn new(initial: Duration, max: Duration, max_attempts: Option<u32>) -> Self {
        Self {
            initial,
            max: max.max(initial),
            max_attempts,
            attempts: 0,
        }
    }

    /// The delay before the next attempt, or `None` when the attempts are
    /// used up.
    pub fn next_delay(&mut self) -> Option<Duration> {
        if self.max_attempts.is_some_and(|n| self.attempts >= n) {
            return None;
        }
        let doublings = self.attempts.min(31);
        self.attempts += 1;
        let delay = self
            .initial
            .checked_mul(1u32 << doublings)
            .unwrap_or(self.max)
            .min(self.max);
        Some(delay)
    }

    /// Attempts made since the last success.
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// After a success: start again from the initial delay.
    pub fn reset(&mut self) {
        self.attempts = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn doubles_up_to_the_cap_and_stops_after_the_last_attempt() {
        let mut b = Backoff::new(MS, 5 * MS, Some(5));
        let delays: Vec<_> = std::iter::from_fn(|| b.next_delay()).collect();
        assert_eq!(delays, vec![MS, 2 * MS, 4 * MS, 5 * MS, 5 * MS]);
        assert_eq!(b.attempts(), 5);
        assert_eq!(b.next_delay(), None);
    }

    #[test]
    fn reset_starts_over() {
        let mut b = Backoff::new(MS, 100 * MS, Some(3));
        assert_eq!(b.next_delay(), Some(MS));
        assert_eq!(b.next_delay(), Some(2 * MS));
        b.reset();
        assert_eq!(b.attempts(), 0);
        assert_eq!(b.next_delay(), Some(MS));
    }

    #[test]
    fn unlimited_attempts_never_overflow() {
        let mut b = Backoff::new(MS, Duration::from_secs(2), None);
        let mut last = Duration::ZERO;
        for _ in 0..200 {
            match b.next_delay() {
                Some(d) => last = d,
                None => panic!("unlimited back-off ran out"),
            }
        }
        assert_eq!(last, Duration::from_secs(2));
    }
}
