//! "Log once per reason per interval": a sans-IO gate for log lines about
//! repeated events (bad frames, write retries), so a bus full of garbage
//! produces one line per reason every few seconds instead of one per frame,
//! and each line says how many like it were held back.
//!
//! The caller passes the time in (seconds on any monotonic base), so the gate
//! holds no clock and is tested without one. Keys are compared with `==` and
//! kept in a small vector: the gateway has a handful of reasons, and after
//! each reason's first occurrence no call allocates.

/// What to do with one occurrence of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// Write the line; `suppressed` occurrences of the same reason were held
    /// back since the previous line for it.
    Log { suppressed: u64 },
    /// Hold it back (it is counted towards the next line).
    Suppress,
}

impl Gate {
    pub fn should_log(self) -> bool {
        matches!(self, Gate::Log { .. })
    }
}

#[derive(Debug, Clone)]
struct ReasonState<K> {
    key: K,
    last_logged_s: f64,
    suppressed: u64,
}

/// One line per key per `interval_s`.
#[derive(Debug, Clone)]
pub struct RateLimitedLog<K> {
    interval_s: f64,
    reasons: Vec<ReasonState<K>>,
}

impl<K: PartialEq> RateLimitedLog<K> {
    /// `interval_s` ≤ 0 lets every occurrence through.
    pub fn new(interval_s: f64) -> Self {
        Self {
            interval_s,
            reasons: Vec::new(),
        }
    }

    /// Decides about one occurrence of `key` at time `now_s`.
    pub fn check(&mut self, key: K, now_s: f64) -> Gate {
        let interval_s = self.interval_s;
        match self.reasons.iter_mut().find(|r| r.key == key) {
            None => {
                self.reasons.push(ReasonState {
                    key,
                    last_logged_s: now_s,
                    suppressed: 0,
                });
                Gate::Log { suppressed: 0 }
            }
            Some(state) => {
                // A NaN elapsed time (a NaN `now_s`) counts as due, so it
                // never silences a reason for good.
                let elapsed = now_s - state.last_logged_s;
                let within = elapsed.partial_cmp(&interval_s) == Some(std::cmp::Ordering::Less);
                if interval_s <= 0.0 || !within {
                    let suppressed = state.suppressed;
                    state.last_logged_s = now_s;
                    state.suppressed = 0;
                    Gate::Log { suppressed }
                } else {
                    state.suppressed += 1;
                    Gate::Suppress
                }
            }
        }
    }

    /// Occurrences held back and not yet reported, per key (for a summary
    /// at exit).
    pub fn pending(&self) -> impl Iterator<Item = (&K, u64)> {
        self.reasons
            .iter()
            .filter(|r| r.suppressed > 0)
            .map(|r| (&r.key, r.suppressed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_occurrence_of_each_reason_is_logged() {
        let mut log = RateLimitedLog::new(10.0);
        assert_eq!(log.check("crc", 0.0), Gate::Log { suppressed: 0 });
        assert_eq!(log.check("decode", 0.1), Gate::Log { suppressed: 0 });
    }

    #[test]
    fn repeats_within_the_interval_are_held_back_and_counted() {
        let mut log = RateLimitedLog::new(10.0);
        assert!(log.check("crc", 0.0).should_log());
        for i in 1..=99 {
            assert_eq!(log.check("crc", f64::from(i) * 0.05), Gate::Suppress);
        }
        assert_eq!(log.pending().collect::<Vec<_>>(), vec![(&"crc", 99)]);
        assert_eq!(log.check("crc", 10.0), Gate::Log { suppressed: 99 });
        assert_eq!(log.pending().count(), 0);
        assert_eq!(log.check("crc", 10.5), Gate::Suppress);
        assert_eq!(log.check("crc", 20.0), Gate::Log { suppressed: 1 });
    }

    #[test]
    fn reasons_do_not_share_an_interval() {
        let mut log = RateLimitedLog::new(10.0);
        assert!(log.check(1u8, 0.0).should_log());
        assert_eq!(log.check(1u8, 1.0), Gate::Suppress);
        assert!(log.check(2u8, 1.0).should_log());
        assert_eq!(log.check(2u8, 2.0), Gate::Suppress);
        assert_eq!(log.check(1u8, 10.0), Gate::Log { suppressed: 1 });
        assert_eq!(log.check(2u8, 10.0), Gate::Suppress);
        assert_eq!(log.check(2u8, 11.0), Gate::Log { suppressed: 2 });
    }

    #[test]
    fn zero_interval_logs_everything() {
        let mut log = RateLimitedLog::new(0.0);
        for i in 0..5 {
            assert_eq!(
                log.check("x", f64::from(i) * 1e-9),
                Gate::Log { suppressed: 0 }
            );
        }
    }

    #[test]
    fn a_nan_time_does_not_silence_a_reason() {
        let mut log = RateLimitedLog::new(10.0);
        assert!(log.check("x", 0.0).should_log());
        assert!(log.check("x", f64::NAN).should_log());
        assert!(log.check("x", 1.0).should_log());
    }
}
