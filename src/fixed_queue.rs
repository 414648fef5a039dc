//! A fixed-capacity FIFO that drops its oldest item when full: the queues
//! between a sans-IO state machine and the caller polling it (estimator
//! outputs, released sensor samples), with no allocation after `new`.

/// `N` items of `T` at most, oldest first.
#[derive(Debug, Clone)]
pub struct FixedQueue<T: Copy, const N: usize> {
    items: [Option<T>; N],
    head: usize,
    len: usize,
}

impl<T: Copy, const N: usize> Default for FixedQueue<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy, const N: usize> FixedQueue<T, N> {
    pub fn new() -> Self {
        Self {
            items: [None; N],
            head: 0,
            len: 0,
        }
    }

    /// Appends; returns true when the oldest item had to be dropped.
    pub fn push(&mut self, item: T) -> bool {
        let dropped = self.len == N;
        if dropped {
            self.head = (self.head + 1) % N;
            self.len -= 1;
        }
        self.items[(self.head + self.len) % N] = Some(item);
        self.len += 1;
        dropped
    }

    /// The oldest item.
    pub fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        let item = self.items[self.head].take();
        self.head = (self.head + 1) % N;
        self.len -= 1;
        item
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_oldest_first_and_drops_the_oldest_when_full() {
        let mut q = FixedQueue::<u32, 3>::new();
        assert!(!q.push(1));
        assert!(!q.push(2));
        assert!(!q.push(3));
        assert!(q.push(4));
        assert_eq!(q.pop(), Some(2));
        assert_eq!(q.pop(), Some(3));
        assert_eq!(q.pop(), Some(4));
        assert_eq!(q.pop(), None);
    }
}
