//! The release queue: scheduled packets ordered by release time, ties in arrival order.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A packet waiting for its release time.
#[derive(Debug, Clone)]
struct Scheduled<T> {
    /// Release time, µs since the caller's epoch.
    at_us: u64,
    /// Arrival order, to break ties FIFO.
    seq: u64,
    payload: T,
}

impl<T> Scheduled<T> {
    fn key(&self) -> (u64, u64) {
        (self.at_us, self.seq)
    }
}

impl<T> PartialEq for Scheduled<T> {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl<T> Eq for Scheduled<T> {}

impl<T> PartialOrd for Scheduled<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<T> Ord for Scheduled<T> {
    /// Reversed, so that `BinaryHeap` (a max-heap) pops the earliest first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key().cmp(&self.key())
    }
}

/// Min-queue on (release time, arrival order).
#[derive(Debug, Clone)]
pub(crate) struct ReleaseQueue<T> {
    heap: BinaryHeap<Scheduled<T>>,
    next_seq: u64,
}

impl<T> ReleaseQueue<T> {
    pub(crate) fn new() -> Self {
        Self {
            heap: BinaryHeap::new(),
            next_seq: 0,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.heap.len()
    }

    /// Schedule `payload` at `at_us`; returns its arrival order (for [`retime`](Self::retime)).
    pub(crate) fn push(&mut self, at_us: u64, payload: T) -> u64 {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.heap.push(Scheduled {
            at_us,
            seq,
            payload,
        });
        seq
    }

    /// Give the packets named in `new_times` (arrival order, new release time; sorted by
    /// arrival order) their new release times. Packets not held are skipped.
    pub(crate) fn retime(&mut self, new_times: &[(u64, u64)]) {
        if new_times.is_empty() {
            return;
        }
        let mut all = std::mem::take(&mut self.heap).into_vec();
        for s in &mut all {
            if let Ok(i) = new_times.binary_search_by_key(&s.seq, |&(seq, _)| seq) {
                s.at_us = new_times[i].1;
            }
        }
        self.heap = BinaryHeap::from(all);
    }

    /// Earliest release time.
    pub(crate) fn next_at(&self) -> Option<u64> {
        self.heap.peek().map(|s| s.at_us)
    }

    /// Remove and return the earliest packet if its release time is ≤ `now_us`.
    pub(crate) fn pop_due(&mut self, now_us: u64) -> Option<(u64, T)> {
        if self.next_at()? <= now_us {
            self.heap.pop().map(|s| (s.at_us, s.payload))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_by_time_then_arrival() {
        let mut q = ReleaseQueue::new();
        q.push(30, 'a');
        q.push(10, 'b');
        q.push(30, 'c');
        q.push(10, 'd');
        assert_eq!(q.next_at(), Some(10));
        assert_eq!(q.pop_due(9), None);
        let order: Vec<char> = (0..4)
            .filter_map(|_| q.pop_due(100))
            .map(|(_, p)| p)
            .collect();
        assert_eq!(order, vec!['b', 'd', 'a', 'c']);
        assert_eq!(q.len(), 0);
        assert_eq!(q.next_at(), None);
    }

    #[test]
    fn retime_moves_only_the_named_packets() {
        let mut q = ReleaseQueue::new();
        let a = q.push(100, 'a');
        let b = q.push(200, 'b');
        q.push(300, 'c');
        q.retime(&[(a, 400), (b, 50), (99, 1)]);
        let order: Vec<(u64, char)> = (0..3).filter_map(|_| q.pop_due(1_000)).collect();
        assert_eq!(order, vec![(50, 'b'), (300, 'c'), (400, 'a')]);
    }
}
