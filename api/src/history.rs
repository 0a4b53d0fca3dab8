//! The history ring: the last 60 s of samples at 100 Hz, appended by the control loop
//! without ever waiting (a `try_lock`; the caller keeps what did not fit for next time) and
//! read by the HTTP side.

use crate::status::Sample;
use std::collections::VecDeque;
use std::sync::{Mutex, MutexGuard, TryLockError};

/// Seconds between history samples.
pub const PERIOD_S: f64 = 0.01;
/// Seconds of history kept.
pub const SPAN_S: f64 = 60.0;
/// Samples kept: [`SPAN_S`] / [`PERIOD_S`].
pub const CAPACITY: usize = 6_000;

/// The ring; share it as an `Arc`.
#[derive(Debug)]
pub struct History {
    samples: Mutex<VecDeque<Sample>>,
}

impl Default for History {
    fn default() -> Self {
        History::new()
    }
}

impl History {
    /// Empty.
    pub fn new() -> Self {
        History {
            samples: Mutex::new(VecDeque::with_capacity(CAPACITY)),
        }
    }

    fn lock(&self) -> MutexGuard<'_, VecDeque<Sample>> {
        // A panic while holding the lock cannot leave a VecDeque inconsistent.
        self.samples.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Moves `pending` (oldest first) into the ring if the lock is free right now; leaves it
    /// untouched and returns false if a reader holds it. Never blocks.
    pub fn try_append(&self, pending: &mut Vec<Sample>) -> bool {
        let mut q = match self.samples.try_lock() {
            Ok(q) => q,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => return false,
        };
        for s in pending.drain(..) {
            if q.len() >= CAPACITY {
                q.pop_front();
            }
            q.push_back(s);
        }
        true
    }

    /// The samples of the last `seconds` (by sample time, up to the newest), oldest first.
    pub fn last_seconds(&self, seconds: f64) -> Vec<Sample> {
        let q = self.lock();
        let Some(newest) = q.back().map(|s| s.t_s) else {
            return Vec::new();
        };
        // Half a period of slack so that N s hold N / PERIOD_S samples, not one fewer.
        let from = newest - seconds + PERIOD_S / 2.0;
        let start = q.partition_point(|s| s.t_s < from);
        q.range(start..).copied().collect()
    }

    /// At most `max` of the newest samples later than `t_s`, oldest first.
    pub fn since(&self, t_s: f64, max: usize) -> Vec<Sample> {
        let q = self.lock();
        let start = q
            .partition_point(|s| s.t_s <= t_s)
            .max(q.len().saturating_sub(max));
        q.range(start..).copied().collect()
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_wire::Mode;

    fn sample(t_s: f64) -> Sample {
        Sample {
            x_m_mm: Some(t_s),
            ..Sample::empty(t_s, Mode::Hc)
        }
    }

    #[test]
    fn the_ring_keeps_the_newest_60_s_and_answers_windows() {
        let h = History::new();
        let mut pending: Vec<Sample> = (0..7_000).map(|i| sample(i as f64 * PERIOD_S)).collect();
        assert!(h.try_append(&mut pending));
        assert!(pending.is_empty());
        assert_eq!(h.len(), CAPACITY);
        let all = h.last_seconds(60.0);
        assert_eq!(all.len(), CAPACITY);
        assert!((all[0].t_s - 10.0).abs() < 1e-9, "{}", all[0].t_s);
        let ten = h.last_seconds(10.0);
        assert_eq!(ten.len(), 1_000);
        assert!(ten.windows(2).all(|w| w[0].t_s < w[1].t_s));
        let newest = ten.last().unwrap().t_s;
        let after = h.since(newest - 0.05, 1_000);
        assert_eq!(after.len(), 5);
        assert_eq!(h.since(newest - 1.0, 3).len(), 3);
        assert!(h.since(newest, 10).is_empty());
    }

    #[test]
    fn a_held_lock_leaves_the_pending_samples_for_later() {
        let h = History::new();
        let mut pending = vec![sample(0.0)];
        let guard = h.lock();
        assert!(!h.try_append(&mut pending));
        drop(guard);
        assert_eq!(pending.len(), 1);
        assert!(h.try_append(&mut pending));
        assert_eq!(h.len(), 1);
    }
}
