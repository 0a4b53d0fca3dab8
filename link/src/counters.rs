//! The link's event counters: relaxed atomics, read for statistics only.

use std::sync::atomic::{AtomicU64, Ordering};

/// Adds one to a counter; the new count.
pub(crate) fn bump(counter: &AtomicU64) -> u64 {
    counter.fetch_add(1, Ordering::Relaxed) + 1
}

/// A counter's value.
pub(crate) fn get(counter: &AtomicU64) -> u64 {
    counter.load(Ordering::Relaxed)
}
