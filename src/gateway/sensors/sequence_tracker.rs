//! Rolling-counter supervision of one sensor message stream (AUTOSAR E2E
//! style): detects duplicates and lost messages from the 4-bit `E2E_Counter`.

/// What a new counter value says about the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceVerdict {
    /// First message seen, or the expected next one.
    InSequence,
    /// The same counter as the previous message: a repeated frame.
    Duplicate,
    /// `lost` messages are missing before this one (1..=14).
    Jump { lost: u8 },
}

/// Tracks the counter of one message id.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceTracker {
    last: Option<u8>,
    modulus: u8,
}

impl SequenceTracker {
    /// A tracker for a counter that counts `0..modulus` (16 for a 4-bit counter).
    pub fn new(modulus: u8) -> Self {
        Self {
            last: None,
            modulus: modulus.max(2),
        }
    }

    /// Judges `counter` against the previous one; a duplicate does not move
    /// the tracker, anything else becomes the new reference.
    pub fn observe(&mut self, counter: u8) -> SequenceVerdict {
        let counter = counter % self.modulus;
        let verdict = match self.last {
            None => SequenceVerdict::InSequence,
            Some(last) => {
                let step = (counter + self.modulus - last) % self.modulus;
                match step {
                    0 => SequenceVerdict::Duplicate,
                    1 => SequenceVerdict::InSequence,
                    n => SequenceVerdict::Jump { lost: n - 1 },
                }
            }
        };
        if verdict != SequenceVerdict::Duplicate {
            self.last = Some(counter);
        }
        verdict
    }

    /// Forget the history (after a bus outage the counter restarts freely).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_from_fifteen_to_zero() {
        let mut t = SequenceTracker::new(16);
        assert_eq!(t.observe(15), SequenceVerdict::InSequence);
        assert_eq!(t.observe(0), SequenceVerdict::InSequence);
    }

    #[test]
    fn detects_duplicates_and_losses() {
        let mut t = SequenceTracker::new(16);
        t.observe(3);
        assert_eq!(t.observe(3), SequenceVerdict::Duplicate);
        assert_eq!(t.observe(4), SequenceVerdict::InSequence);
        assert_eq!(t.observe(7), SequenceVerdict::Jump { lost: 2 });
        assert_eq!(t.observe(6), SequenceVerdict::Jump { lost: 14 });
    }
}
