//! The latest snapshot, handed from the control loop to the HTTP side without the loop ever
//! waiting: the loop replaces it with a `try_lock` (when a reader holds the lock, the new
//! snapshot is kept and offered again at the loop's next tick), readers lock only to clone an
//! `Arc`. A reader may be a thread of low priority that the kernel deschedules while it holds
//! the lock; a blocking write (as a `tokio::sync::watch` sender's) would then keep the loop
//! waiting for it — a priority inversion.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, TryLockError};

/// The slot; shared as an `Arc` by the loop's [`Writer`] and the readers.
#[derive(Debug)]
pub struct Latest<T> {
    value: Mutex<Arc<T>>,
    closed: AtomicBool,
}

impl<T> Latest<T> {
    /// A slot holding `initial`, and its writer.
    pub fn new(initial: T) -> (Writer<T>, Arc<Latest<T>>) {
        let slot = Arc::new(Latest {
            value: Mutex::new(Arc::new(initial)),
            closed: AtomicBool::new(false),
        });
        let writer = Writer {
            slot: Arc::clone(&slot),
            waiting: None,
        };
        (writer, slot)
    }

    /// The value now (the lock is held only to clone the `Arc`).
    pub fn get(&self) -> Arc<T> {
        // A panic cannot leave an Arc half-written.
        Arc::clone(&self.value.lock().unwrap_or_else(|p| p.into_inner()))
    }

    /// Whether the writer is gone (the loop ended).
    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::Acquire)
    }
}

/// The loop's side: never blocks.
#[derive(Debug)]
pub struct Writer<T> {
    slot: Arc<Latest<T>>,
    /// A value a reader's lock kept out, offered again by [`Writer::retry`].
    waiting: Option<Arc<T>>,
}

impl<T> Writer<T> {
    /// Replaces the value if the lock is free now; otherwise keeps `value` for
    /// [`Writer::retry`] (a newer one replaces it). Returns whether it went in.
    pub fn set(&mut self, value: T) -> bool {
        self.waiting = Some(Arc::new(value));
        self.retry()
    }

    /// Offers the kept value again, if any; returns whether nothing is left waiting.
    pub fn retry(&mut self) -> bool {
        let Some(value) = self.waiting.take() else {
            return true;
        };
        match self.slot.value.try_lock() {
            Ok(mut v) => *v = value,
            Err(TryLockError::Poisoned(p)) => *p.into_inner() = value,
            Err(TryLockError::WouldBlock) => {
                self.waiting = Some(value);
                return false;
            }
        }
        true
    }
}

impl<T> Drop for Writer<T> {
    fn drop(&mut self) {
        self.slot.closed.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_read_lock_delays_the_value_to_the_next_retry_and_never_blocks() {
        let (mut w, slot) = Latest::new(0);
        assert!(w.set(1));
        assert_eq!(*slot.get(), 1);
        let guard = slot.value.lock().unwrap();
        assert!(!w.set(2), "the reader holds the lock: kept, not waited for");
        assert!(!w.set(3));
        assert!(!w.retry());
        drop(guard);
        assert!(w.retry());
        assert_eq!(*slot.get(), 3, "the newest kept value went in");
        assert!(w.retry(), "nothing left");
        assert!(!slot.is_closed());
        drop(w);
        assert!(slot.is_closed());
    }
}
